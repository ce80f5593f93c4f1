"""TorchRL: the env as a TorchRL env, its specs checked, a rollout of 100 steps.

    python examples/torchrl_rollout.py [--scripted-evader gp] [--batched 64]

Two wrappers. ``PettingZooWrapper`` (TorchRL's own) on one ``parallel_env``: batch size
``()``, infos under each group (``("pursuer", "info", "capture_distance")``...). With
``--batched N``, ``pursuit_env.wrappers.torchrl.PursuitTorchRLEnv``: N worlds stepped
in one call (``batch_size=(N,)``), infos once per world under ``("info", key)``. Both
have the groups ``pursuer`` and, when the evader is a learning agent (no
``--scripted-evader``), ``evader``, and the global state under ``"state"``.
"""

from __future__ import annotations

import argparse

from torchrl.envs import EnvBase
from torchrl.envs.libs.pettingzoo import PettingZooWrapper
from torchrl.envs.utils import check_env_specs

import pursuit_env
from pursuit_env.wrappers.torchrl import PursuitTorchRLEnv


def make(scripted_evader: str | None = None, seed: int = 0) -> PettingZooWrapper:
    """The Table I setting as a TorchRL env (global state under ``"state"``)."""
    kwargs = {"evader_policy": scripted_evader} if scripted_evader else {}
    env = pursuit_env.parallel_env(scenario="two_obstacles", n_pursuers=3, **kwargs)
    return PettingZooWrapper(env=env, return_state=True, use_mask=False, seed=seed)


def make_batched(num_envs: int, scripted_evader: str | None = None, seed: int = 0) -> EnvBase:
    """``num_envs`` worlds of the Table I setting as one TorchRL env, world k seeded seed + k."""
    kwargs = {"evader_policy": scripted_evader} if scripted_evader else {}
    env = PursuitTorchRLEnv(num_envs, scenario="two_obstacles", n_pursuers=3, **kwargs)
    env.set_seed(seed)
    return env


def main(argv: list[str] | None = None) -> None:
    """Check the specs and print what a 100-step random rollout saw."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scripted-evader", default=None, help="e.g. gp (default: an agent)")
    parser.add_argument("--batched", type=int, default=0, help="N worlds in one env (0: one)")
    args = parser.parse_args(argv)
    env = (
        make_batched(args.batched, args.scripted_evader)
        if args.batched
        else make(args.scripted_evader)
    )
    check_env_specs(env)
    td = env.rollout(100, break_when_any_done=False)
    if args.batched:  # once per world
        outcome = td["next", "info", "outcome"]
    else:  # every pursuer's copy of the infos: the first one's
        outcome = td["next", "pursuer", "info", "outcome"][..., 0]
    print("groups:", list(env.group_map), "rollout batch:", tuple(td.batch_size))
    print("captures:", int(outcome.eq(int(pursuit_env.Outcome.CAPTURED)).sum()))


if __name__ == "__main__":
    main()
