"""MADDPG training throughput: env steps per second, and where the time goes.

Usage: ``python benchmarks/train_throughput.py [--steps 6000]``

Trains Table I's setting (3 pursuers, ``two_obstacles``, random evader) for ``--steps``
steps (updates from step 2000, one round every 4 steps, batch 256) and reports env
steps/s over the whole run and the share of wall time spent in ``env.step`` (with the
scripted evader), in ``MADDPG.update`` and in acting.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from training import maddpg


def main() -> None:
    """Print the figures."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=6000)
    ap.add_argument("--quick", action="store_true", help="a few hundred steps (CI smoke run)")
    args = ap.parse_args()
    if args.quick:
        args.steps = 300
    spent = {"env": 0.0, "update": 0.0, "act": 0.0}
    real_update = maddpg.MADDPG.update
    real_act = maddpg.MADDPG.act
    real_make_env = maddpg.make_env

    def update(self, batch):
        t = time.perf_counter()
        out = real_update(self, batch)
        spent["update"] += time.perf_counter() - t
        return out

    def act(self, obs):
        t = time.perf_counter()
        out = real_act(self, obs)
        spent["act"] += time.perf_counter() - t
        return out

    def make_env(a):
        env = real_make_env(a)
        real_step = env.step

        def step(actions):
            t = time.perf_counter()
            out = real_step(actions)
            spent["env"] += time.perf_counter() - t
            return out

        env.step = step
        return env

    maddpg.MADDPG.update = update
    maddpg.MADDPG.act = act
    maddpg.make_env = make_env
    with tempfile.TemporaryDirectory() as tmp:
        a = maddpg.Args(steps=args.steps, eval_every=0, out=str(Path(tmp) / "run"))
        t0 = time.perf_counter()
        maddpg.train(a, progress=False)
        total = time.perf_counter() - t0
    print(f"{args.steps} env steps in {total:.1f} s: {args.steps / total:.0f} steps/s")
    for k, v in spent.items():
        print(f"  {k:7s} {v:6.1f} s  {100 * v / total:5.1f} %")
    rest = total - sum(spent.values())
    print(f"  other   {rest:6.1f} s  {100 * rest / total:5.1f} %  (buffer, noise, logging, setup)")


if __name__ == "__main__":
    main()
