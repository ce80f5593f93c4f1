"""Training throughput of MADDPG and MAPPO: env steps per second, and where the time goes.

Usage: ``python benchmarks/train_throughput.py [--algo maddpg|mappo] [--steps S]
[--num-envs 128] [--quick]``

Both train Table I's setting (3 pursuers, ``two_obstacles``, random evader; ``--evader``
another) with no periodic evaluation and report env steps/s over the whole run and the
seconds and share of wall time spent in each part:

* ``--algo maddpg`` (default): ``--steps`` (6000) steps of one env (updates from step
  2000, one round every 4 steps, batch 256); ``env`` is ``env.step`` with the scripted
  evader, ``update`` ``MADDPG.update``, ``act`` the actors' forward passes.
* ``--algo mappo``: ``--steps`` (default 10 rollouts) env steps on ``--num-envs`` worlds
  of the batched env, 64 steps per rollout; ``env`` is ``venv.step``,
  ``act`` the actor's and critic's forward passes while collecting (``MAPPO.act``,
  ``MAPPO.value``), ``update`` ``MAPPO.update`` (5 epochs x 2 minibatches).

``--quick`` (CI smoke run) runs both for a few hundred steps.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from training import maddpg, mappo


def _timed(owner: object, name: str, spent: dict[str, float], key: str) -> None:
    """Replace ``owner.name`` by a wrapper adding its run time to ``spent[key]``."""
    real = getattr(owner, name)

    def wrapper(*args, **kwargs):
        t = time.perf_counter()
        out = real(*args, **kwargs)
        spent[key] += time.perf_counter() - t
        return out

    setattr(owner, name, wrapper)


def run_maddpg(steps: int, evader: str) -> tuple[int, float, dict[str, float]]:
    spent = {"env": 0.0, "act": 0.0, "update": 0.0}
    _timed(maddpg.MADDPG, "update", spent, "update")
    _timed(maddpg.MADDPG, "act", spent, "act")
    real_make_env = maddpg.make_env

    def make_env(a):
        env = real_make_env(a)
        _timed(env, "step", spent, "env")
        return env

    maddpg.make_env = make_env
    with tempfile.TemporaryDirectory() as tmp:
        a = maddpg.Args(steps=steps, evader=evader, eval_every=0, out=str(Path(tmp) / "run"))
        t0 = time.perf_counter()
        maddpg.train(a, progress=False)
        return steps, time.perf_counter() - t0, spent


def run_mappo(
    steps: int, num_envs: int, n_steps: int, evader: str
) -> tuple[int, float, dict[str, float]]:
    spent = {"env": 0.0, "act": 0.0, "update": 0.0}
    _timed(mappo.MAPPO, "update", spent, "update")
    _timed(mappo.MAPPO, "act", spent, "act")
    _timed(mappo.MAPPO, "value", spent, "act")
    real_make_vec_env = mappo.make_vec_env

    def make_vec_env(a):
        venv = real_make_vec_env(a)
        _timed(venv, "step", spent, "env")
        return venv

    mappo.make_vec_env = make_vec_env
    rollout = num_envs * n_steps
    steps = max(rollout, steps // rollout * rollout)
    with tempfile.TemporaryDirectory() as tmp:
        a = mappo.MAPPOArgs(
            steps=steps,
            num_envs=num_envs,
            n_steps=n_steps,
            evader=evader,
            eval_every=0,
            out=str(Path(tmp) / "run"),
        )
        t0 = time.perf_counter()
        mappo.train(a, progress=False)
        return steps, time.perf_counter() - t0, spent


def report(algo: str, steps: int, total: float, spent: dict[str, float]) -> None:
    print(f"{algo}: {steps} env steps in {total:.1f} s: {steps / total:.0f} steps/s")
    for k, v in spent.items():
        print(f"  {k:7s} {v:6.1f} s  {100 * v / total:5.1f} %")
    rest = total - sum(spent.values())
    print(f"  other   {rest:6.1f} s  {100 * rest / total:5.1f} %  (buffers, logging, setup)")


def main() -> None:
    """Print the figures."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--algo", choices=["maddpg", "mappo"], default="maddpg")
    ap.add_argument("--steps", type=int, default=None)
    ap.add_argument("--num-envs", type=int, default=128, help="MAPPO's worlds")
    ap.add_argument("--evader", default="random")
    ap.add_argument("--quick", action="store_true", help="both, a few hundred steps (CI)")
    args = ap.parse_args()
    if args.quick:
        report("maddpg", *run_maddpg(300, args.evader))
        report("mappo", *run_mappo(256, 8, 32, args.evader))
    elif args.algo == "maddpg":
        report("maddpg", *run_maddpg(args.steps or 6000, args.evader))
    else:
        steps = args.steps or 10 * 64 * args.num_envs
        report("mappo", *run_mappo(steps, args.num_envs, 64, args.evader))


if __name__ == "__main__":
    main()
