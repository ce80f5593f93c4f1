"""PS-PPO training throughput on the native SB3 VecEnv vs SuperSuit's, side by side.

Usage: ``python benchmarks/ppo_throughput.py [--steps 20000] [--rounds 2] [--quick]``

Trains ``pursuit-train --algo sb3``'s setting (Table I: 3 pursuers, ``two_obstacles``,
random evader, ``n_envs`` worlds) for ``--steps`` joint env steps with each vec env in
turn, alternating for ``--rounds`` rounds, and prints env steps/s while training (env,
acting and PPO updates all included) and the ratio native / SuperSuit within each round.
No periodic evaluation runs, so the figures are training alone.
"""

from __future__ import annotations

import argparse
import tempfile
import time

from training import sb3


def _run(vec_env: str, steps: int, n_envs: int) -> float:
    with tempfile.TemporaryDirectory() as out:
        args = sb3.SB3Args(
            out=out, steps=steps, n_envs=n_envs, vec_env=vec_env, eval_every=0, seed=0
        )
        t = time.perf_counter()
        sb3.train(args, progress=False)
        return steps / (time.perf_counter() - t)


def main() -> None:
    """Print the table."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--n-envs", type=int, default=16)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--quick", action="store_true", help="one short round (CI smoke run)")
    args = ap.parse_args()
    if args.quick:
        args.steps, args.n_envs, args.rounds = 600, 2, 1
    print(f"{'round':>5} {'supersuit steps/s':>18} {'native steps/s':>15} {'native/ss':>9}")
    for r in range(args.rounds):
        ss = _run("supersuit", args.steps, args.n_envs)
        nat = _run("native", args.steps, args.n_envs)
        print(f"{r + 1:>5} {ss:>18.0f} {nat:>15.0f} {nat / ss:>9.2f}")


if __name__ == "__main__":
    main()
