"""TorchRL: wrap the env with ``PettingZooWrapper``, check its specs, roll out 100 steps.

    python examples/torchrl_rollout.py [--scripted-evader gp]

Two modes: the evader as a learning agent (groups ``pursuer`` and ``evader``), or the
evader driven by a scripted policy (``evader_policy=``; one group ``pursuer``). Infos
become TorchRL entries under each group (``("pursuer", "info", "capture_distance")``...).
"""

from __future__ import annotations

import argparse

from torchrl.envs.libs.pettingzoo import PettingZooWrapper
from torchrl.envs.utils import check_env_specs

import pursuit_env


def make(scripted_evader: str | None = None, seed: int = 0) -> PettingZooWrapper:
    """The Table I setting as a TorchRL env (global state under ``"state"``)."""
    kwargs = {"evader_policy": scripted_evader} if scripted_evader else {}
    env = pursuit_env.parallel_env(scenario="two_obstacles", n_pursuers=3, **kwargs)
    return PettingZooWrapper(env=env, return_state=True, use_mask=False, seed=seed)


def main(argv: list[str] | None = None) -> None:
    """Check the specs and print what a 100-step random rollout saw."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scripted-evader", default=None, help="e.g. gp (default: an agent)")
    args = parser.parse_args(argv)
    env = make(args.scripted_evader)
    check_env_specs(env)
    td = env.rollout(100, break_when_any_done=False)
    print("groups:", list(env.group_map), "rollout batch:", tuple(td.batch_size))
    print("captures:", int(td["next", "pursuer", "info", "outcome"].eq(1).any(-1).sum()))


if __name__ == "__main__":
    main()
