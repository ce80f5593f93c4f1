"""CPU time per step of ``vector_env(num_envs=1)`` beside ``parallel_env``, in one process.

Usage: ``python benchmarks/vector_one_world.py [--scenarios two_obstacles,dense]
[--evaders random,gp] [--rounds 5] [--quick]``.

Both envs are the same engine at N = 1; the vector env adds the batched contract's
``(N,)`` arrays (rewards, flags, 21 info columns, the final rows). Each round steps the
two envs in turn, 40 blocks of 50 steps each (uniformly random actions drawn before
timing, episodes restarted as each env does: the vector env autoresets), and takes the
ratio of their summed CPU time (``time.process_time``, so a shared machine's other jobs
count less than in wall time). Printed: each round's ratio parallel / vector (1.0: the
same speed), their median, and the median CPU time per step of each [us].
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import pursuit_env

BLOCK = 50
"""Steps per timed block (the envs take turns block by block)."""


def _envs(scenario: str, evader: str, seed: int = 0) -> tuple:
    par = pursuit_env.parallel_env(scenario=scenario, evader_policy=evader)
    par.reset(seed=seed)
    vec = pursuit_env.vector_env(1, scenario=scenario, evader_policy=evader)
    vec.reset(seed=seed)
    return par, vec


def _actions(agents: list[str], count: int, seed: int) -> list[dict[str, np.ndarray]]:
    rng = np.random.default_rng(seed)
    return [{a: rng.uniform(-1.0, 1.0, 2).astype(np.float32) for a in agents} for _ in range(count)]


def measure(
    scenario: str, evader: str, rounds: int, blocks: int
) -> tuple[list[float], float, float]:
    """Per-round CPU-time ratios parallel / vector, and the median us per step of each."""
    par, vec = _envs(scenario, evader)
    pool = _actions(par.possible_agents, 64, seed=1)
    vpool = [{a: x[None] for a, x in acts.items()} for acts in pool]
    i = 0

    def run_par(n: int) -> float:
        nonlocal i
        t = time.process_time()
        for _ in range(n):
            if not par.agents:
                par.reset()
            par.step(pool[i % len(pool)])
            i += 1
        return time.process_time() - t

    def run_vec(n: int) -> float:
        nonlocal i
        t = time.process_time()
        for _ in range(n):
            vec.step(vpool[i % len(vpool)])
            i += 1
        return time.process_time() - t

    run_par(200)
    run_vec(200)  # warm-up: compiled kernels, caches
    ratios, per_par, per_vec = [], [], []
    for _ in range(rounds):
        tp = tv = 0.0
        for _ in range(blocks):
            tp += run_par(BLOCK)
            tv += run_vec(BLOCK)
        ratios.append(tp / tv)
        per_par.append(tp / (blocks * BLOCK) * 1e6)
        per_vec.append(tv / (blocks * BLOCK) * 1e6)
    return ratios, statistics.median(per_par), statistics.median(per_vec)


def main(argv: list[str] | None = None) -> int:
    """Print the table (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenarios", default="two_obstacles,dense", help="comma-separated")
    ap.add_argument("--evaders", default="random,gp", help="comma-separated scripted evaders")
    ap.add_argument("--rounds", type=int, default=5, help="timed rounds (default: %(default)s)")
    ap.add_argument("--quick", action="store_true", help="two short rounds (for CI)")
    args = ap.parse_args(argv)
    rounds, blocks = (2, 2) if args.quick else (args.rounds, 40)
    print(f"{'scenario':>13} {'evader':>7}  parallel/vector per round (median)   us/step par, vec")
    for scenario in args.scenarios.split(","):
        for evader in args.evaders.split(","):
            ratios, tp, tv = measure(scenario, evader, rounds, blocks)
            each = " ".join(f"{r:.3f}" for r in sorted(ratios))
            print(
                f"{scenario:>13} {evader:>7}  {each} ({statistics.median(ratios):.3f})"
                f"   {tp:.0f}, {tv:.0f}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
