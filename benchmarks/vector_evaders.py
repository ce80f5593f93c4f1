"""World-steps per second of ``vector_env`` against N ParallelEnvs in a loop, m evaders.

Usage: ``python benchmarks/vector_evaders.py [--num-envs 64] [--evaders 1,2] [--rounds 7]
[--block 150]`` (``--quick``: a few steps at N = 4, for CI).

For each evader count m it builds ``vector_env(num_envs=N, scenario="two_obstacles",
n_evaders=m, evader_policy="random")`` ("fast": the engine over N worlds) and N
``parallel_env`` of the same keywords stepped one after the other ("loop": the engine at
N = 1, N times), and times blocks of ``--block`` steps with uniformly random pursuer actions (drawn before
timing), episodes autoresetting. The contenders take turns block by block (the order
alternating each round), so a slow spell of the shared machine hits all alike. A
world-step is one step of one world (N per batched step); each figure is the median over
``--rounds`` blocks, the ratio the median of same-round ratios.
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

import numpy as np

import pursuit_env

BACKENDS = ("loop", "fast")


class _Loop:
    """N ParallelEnvs stepped one after the other, with their own autoreset."""

    def __init__(self, n_envs: int, **kw: object) -> None:
        self.envs = [pursuit_env.parallel_env(**kw) for _ in range(n_envs)]
        self.possible_agents = self.envs[0].possible_agents

    def reset(self, seed: int) -> None:
        for k, env in enumerate(self.envs):
            env.reset(seed=seed + k)

    def step(self, acts: dict[str, np.ndarray]) -> None:
        for k, env in enumerate(self.envs):
            env.step({a: acts[a][k] for a in env.agents})
            if not env.agents:
                env.reset()


def main(argv: list[str] | None = None) -> dict[tuple[int, str], float]:
    """Run the comparison; print and return the median world-steps/s per (m, backend)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--num-envs", type=int, default=64)
    ap.add_argument("--evaders", default="1,2", help="comma-separated evader counts m")
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--block", type=int, default=150, help="steps per timed block")
    ap.add_argument("--quick", action="store_true", help="a few steps at N = 4 (CI)")
    args = ap.parse_args(argv)
    if args.quick:
        args.num_envs, args.rounds, args.block = 4, 2, 3
    n_envs, block = args.num_envs, args.block
    counts = [int(x) for x in args.evaders.split(",")]
    warnings.simplefilter("ignore")  # e.g. the evader-speed note of the env
    runs: dict[tuple[int, str], tuple[object, np.random.Generator]] = {}
    rates: dict[tuple[int, str], list[float]] = {}
    for m in counts:
        for b in BACKENDS:
            kw = {"scenario": "two_obstacles", "n_evaders": m, "evader_policy": "random"}
            if b == "fast":
                venv: object = pursuit_env.vector_env(num_envs=n_envs, **kw)
            else:
                venv = _Loop(n_envs, **kw)
            venv.reset(seed=0)
            runs[m, b] = (venv, np.random.default_rng(0))
            rates[m, b] = []
    for r in range(args.rounds):
        for m in counts:
            for b in BACKENDS if r % 2 == 0 else BACKENDS[::-1]:
                venv, rng = runs[m, b]
                agents = venv.possible_agents  # type: ignore[attr-defined]
                acts = [{a: rng.uniform(-1, 1, (n_envs, 2)) for a in agents} for _ in range(block)]
                t0 = time.perf_counter()
                for a in acts:
                    venv.step(a)  # type: ignore[attr-defined]
                rates[m, b].append(block * n_envs / (time.perf_counter() - t0))
    out = {}
    for m in counts:
        lo, fa = (statistics.median(rates[m, b]) for b in BACKENDS)
        pairs = zip(rates[m, "loop"], rates[m, "fast"], strict=True)
        ratio = statistics.median(f / x for x, f in pairs)
        out[m, "loop"], out[m, "fast"] = lo, fa
        print(
            f"n_evaders={m}: loop {lo:.0f}, fast {fa:.0f} world-steps/s, fast/loop {ratio:.2f}x "
            f"(N={n_envs}, medians of {args.rounds} blocks of {block} steps)"
        )
    return out


if __name__ == "__main__":
    main()
