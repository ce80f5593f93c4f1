"""Env steps per second with random actions, beside MPE simple_tag, in one run.

Usage: ``python benchmarks/env_step.py [--repeats 5] [--seconds 1.0] [--evaders 1]``

For n in {4, 10, 50} pursuers (+ 1 evader, or ``--evaders`` m) it times ``env.step`` with uniformly random
actions in our ``open``, ``two_obstacles`` and ``dense`` scenarios and in PettingZoo's
MPE ``simple_tag`` (package ``mpe2``: n adversaries, 1 good agent, 2 landmarks,
continuous actions), episodes restarted when they end (reset time excluded). Each
figure is the median over ``--repeats`` timed blocks, the envs of one n taking turns block by
block (a slow spell of the machine hits all alike); ratios are the median over blocks of
ours / simple_tag in the same round.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

import pursuit_env


class _Runner:
    """One env stepped with random actions, timed in blocks (episodes restarted)."""

    def __init__(self, make: Callable[[], Any]) -> None:
        self.env = make()
        self.env.reset(seed=0)
        rng = np.random.default_rng(0)
        agents = list(self.env.possible_agents)
        shape = (2,)
        if hasattr(self.env, "action_space"):
            shape = self.env.action_space(agents[0]).shape
        lo = -1 if shape == (2,) else 0
        self.pool = [
            {a: rng.uniform(lo, 1, shape).astype(np.float32) for a in agents} for _ in range(64)
        ]
        self.k = 0

    def block(self, seconds: float) -> float:
        """Steps/s over one block of ~``seconds`` of stepping (reset time excluded)."""
        env, steps, busy = self.env, 0, 0.0
        while busy < seconds:
            t0 = time.perf_counter()
            for _ in range(50):
                if not env.agents:
                    busy += time.perf_counter() - t0
                    env.reset(seed=self.k)
                    t0 = time.perf_counter()
                acts = self.pool[self.k % 64]
                env.step({a: acts[a] for a in env.agents})
                self.k += 1
                steps += 1
            busy += time.perf_counter() - t0
        return steps / busy


def main() -> None:
    """Print the table of steps/s and ratios."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=1.0)
    ap.add_argument("--sizes", default="4,10,50")
    ap.add_argument("--quick", action="store_true", help="one short round at n=4 (CI smoke run)")
    ap.add_argument("--evaders", type=int, default=1, help="evaders m in our envs (n_evaders)")
    args = ap.parse_args()
    if args.quick:
        args.repeats, args.seconds, args.sizes = 1, 0.05, "4"
    from mpe2 import simple_tag_v3

    sizes = [int(s) for s in args.sizes.split(",")]
    print(
        f"{'n':>4} {'simple_tag':>11} "
        + " ".join(f"{s:>15}" for s in ("open", "two_obstacles", "dense"))
    )
    scenarios = ("open", "two_obstacles", "dense")
    for n in sizes:
        runners = [
            _Runner(
                lambda n=n: simple_tag_v3.parallel_env(
                    num_good=1,
                    num_adversaries=n,
                    num_obstacles=2,
                    max_cycles=10**9,
                    continuous_actions=True,
                )
            )
        ] + [
            _Runner(
                lambda sc=sc, n=n: pursuit_env.parallel_env(
                    scenario=sc, n_pursuers=n, max_time=1e9, n_evaders=args.evaders
                )
            )
            for sc in scenarios
        ]
        for r in runners:  # warm-up
            r.block(args.seconds / 2)
        rates: list[list[float]] = [[] for _ in runners]
        for _ in range(args.repeats):  # round robin: a slow spell hits every env alike
            for i, r in enumerate(runners):
                rates[i].append(r.block(args.seconds))
        med = [statistics.median(x) for x in rates]
        ratios = [
            statistics.median(a / t for a, t in zip(rates[i], rates[0], strict=True))
            for i in range(1, len(runners))
        ]
        cells = " ".join(f"{v:8.0f} ({q:4.1f}x)" for v, q in zip(med[1:], ratios, strict=True))
        print(f"{n:>4} {med[0]:11.0f} {cells}", flush=True)
    print("steps/s, median of blocks; (median ratio to simple_tag in the same round)")


if __name__ == "__main__":
    main()
