"""Reset (spawn) time and step time against the team size n.

Usage: ``python benchmarks/spawn_scale.py [--quick] [--sizes 100,300,1000]``

For each case it builds the env, times the first ``reset`` (which also builds the
observations' gather index) and then ``reset(seed=k)`` for a few seeds (median), and
``step`` with random actions (median over a few steps). Cases: ``open`` (its 20 m spawn
box) and an obstacle-free 100 m box (``--box``). ``--quick`` runs small sizes only
(n = 10, 100) with one seed each: a smoke test of the script.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import pursuit_env
from pursuit_env.scenarios import scenario_from_dict


def big_box(size: float) -> object:
    """An obstacle-free scenario whose spawn box is ``[0, size]^2`` [m]."""
    return scenario_from_dict({"spawn_box": [0, 0, size, size]}, name=f"box{size:g}")


def time_case(
    scenario: object, n: int, seeds: int, steps: int
) -> tuple[float, float, float, float]:
    """(env build, first reset, median of the other resets, median step) [s] for ``n``.

    The first reset also builds the observations' gather index (``pursuit_env.view``),
    once per env; the others are the spawn (and world) alone.
    """
    t0 = time.perf_counter()
    env = pursuit_env.parallel_env(scenario=scenario, n_pursuers=n, max_cycles=10**6)
    build = time.perf_counter() - t0
    resets = []
    for k in range(seeds + 1):
        t0 = time.perf_counter()
        env.reset(seed=k)
        resets.append(time.perf_counter() - t0)
    rng = np.random.default_rng(0)
    step_times = []
    for _ in range(steps):
        if not env.agents:
            env.reset(seed=seeds)
        acts = {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents}
        t0 = time.perf_counter()
        env.step(acts)
        step_times.append(time.perf_counter() - t0)
    step = statistics.median(step_times) if step_times else float("nan")
    return build, resets[0], statistics.median(resets[1:]), step


def main() -> None:
    """Print one line per case: scenario, n, build, reset and step times."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="n = 10, 100 only, one seed")
    ap.add_argument("--sizes", default="100,300,1000", help="team sizes, comma-separated")
    ap.add_argument("--box", type=float, default=100.0, help="side of the large box [m]")
    ap.add_argument("--seeds", type=int, default=3, help="resets timed per case")
    ap.add_argument("--steps", type=int, default=5, help="steps timed per case")
    ap.add_argument("--skip-open", default="1000", help="sizes not run in open (too many)")
    args = ap.parse_args()
    sizes = [10, 100] if args.quick else [int(s) for s in args.sizes.split(",")]
    seeds = 1 if args.quick else args.seeds
    steps = 2 if args.quick else args.steps
    skip = {int(s) for s in args.skip_open.split(",") if s}
    print(
        f"{'scenario':>10} {'n':>6} {'build [s]':>10} {'1st reset':>10} {'reset [s]':>10} "
        f"{'step [s]':>10}"
    )
    box = big_box(args.box)
    for n in sizes:
        cases = [("open", "open"), (f"box{args.box:g}", box)]
        for name, sc in cases:
            if name == "open" and n in skip:
                continue
            build, first, reset, step = time_case(sc, n, seeds, steps)
            print(
                f"{name:>10} {n:>6} {build:>10.4f} {first:>10.4f} {reset:>10.4f} {step:>10.4f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
