"""The vector env's worlds split over processes: ``vector_env(num_envs, workers=W)``.

Usage: ``python benchmarks/vector_workers.py [--num-envs 128] [--workers 1,2]
[--policy becbvc] [--rounds 5] [--block 20]`` (``--quick``: a few steps at N = 4, for CI).

For each W it times blocks of ``--block`` steps of ``vector_env(num_envs=N,
scenario="two_obstacles", n_pursuers=3, pursuer_policy=P, workers=W)`` (the evader as
the agent, uniformly random actions drawn before timing, episodes autoresetting): what
an evader's training against P steps. The contenders take turns block by block, so the
ratio to W = 1 is taken side by side; figures are medians over ``--rounds`` blocks.
Each contender is first checked to give the same observations as W = 1 (bit for bit).
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any

import numpy as np

import pursuit_env

KW: dict[str, Any] = {"scenario": "two_obstacles", "n_pursuers": 3}


def main(argv: list[str] | None = None) -> list[dict[str, Any]]:
    """Run the benchmark; returns one row per W (world-steps/s, ratio to the first W)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--num-envs", type=int, default=128, help="worlds N (default 128)")
    ap.add_argument("--workers", default="1,2", help="comma-separated W (default 1,2)")
    ap.add_argument("--policy", default="becbvc", help="pursuer_policy (default becbvc)")
    ap.add_argument("--rounds", type=int, default=5, help="timed blocks per W (default 5)")
    ap.add_argument("--block", type=int, default=20, help="steps per block (default 20)")
    ap.add_argument("--quick", action="store_true", help="a few steps at N = 4 (CI)")
    a = ap.parse_args(argv)
    if a.quick:
        a.num_envs, a.rounds, a.block = 4, 1, 2
    ws = [int(x) for x in a.workers.split(",")]
    n = a.num_envs
    envs = {w: pursuit_env.vector_env(n, workers=w, pursuer_policy=a.policy, **KW) for w in ws}
    rng = np.random.default_rng(0)
    blocks = [rng.uniform(-1, 1, (a.block, n, 2)).astype(np.float32) for _ in range(a.rounds)]
    first = None
    for w, env in envs.items():  # the same worlds, bit for bit
        obs, _ = env.reset(seed=0)
        obs, *_ = env.step({"evader_0": blocks[0][0]})
        if first is None:
            first = obs["evader_0"]
        elif not np.array_equal(first, obs["evader_0"]):
            raise SystemExit(f"workers={w} gave other observations than workers={ws[0]}")
    times: dict[int, list[float]] = {w: [] for w in ws}
    for block in blocks:
        for w, env in envs.items():
            t0 = time.perf_counter()
            for act in block:
                env.step({"evader_0": act})
            times[w].append(time.perf_counter() - t0)
    for env in envs.values():
        env.close()
    rows = []
    base = statistics.median(times[ws[0]])
    print(f"vector_env(num_envs={n}, pursuer_policy={a.policy!r}, workers=W), two_obstacles")
    print(f"| W | world-steps/s | ratio to W = {ws[0]} |")
    print("|---|---|---|")
    for w in ws:
        med = statistics.median(times[w])
        row = {"workers": w, "steps_per_s": n * a.block / med, "ratio": base / med}
        rows.append(row)
        print(f"| {w} | {row['steps_per_s']:.0f} | {row['ratio']:.2f} |")
    return rows


if __name__ == "__main__":
    main()
