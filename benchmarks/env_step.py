"""Env steps per second with random actions, beside MPE simple_tag, in one run.

Usage: ``python benchmarks/env_step.py [--repeats 5] [--seconds 1.0]``

For n in {4, 10, 50} pursuers (+ 1 evader) it times ``env.step`` with uniformly random
actions in our ``open``, ``two_obstacles`` and ``dense`` scenarios and in PettingZoo's
MPE ``simple_tag`` (package ``mpe2``: n adversaries, 1 good agent, 2 landmarks,
continuous actions), episodes restarted when they end (reset time excluded). Each
figure is the median over ``--repeats`` timed blocks; ratios are ours / simple_tag.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

import pursuit_env


def _rate(make: Callable[[], Any], seconds: float, repeats: int) -> float:
    """Median steps/s of ``make()``'s env over ``repeats`` blocks of ~``seconds``."""
    env = make()
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    agents = list(env.possible_agents)
    pool = [{a: rng.uniform(-1, 1, 2).astype(np.float32) for a in agents} for _ in range(64)]
    if hasattr(env, "action_space") and env.action_space(agents[0]).shape != (2,):
        shape = env.action_space(agents[0]).shape
        pool = [{a: rng.uniform(0, 1, shape).astype(np.float32) for a in agents} for _ in range(64)]
    rates = []
    k = 0
    for _ in range(repeats + 1):  # the first block warms up
        steps, busy = 0, 0.0
        while busy < seconds:
            t0 = time.perf_counter()
            for _ in range(50):
                if not env.agents:
                    busy += time.perf_counter() - t0
                    env.reset(seed=k)
                    t0 = time.perf_counter()
                acts = pool[k % 64]
                env.step({a: acts[a] for a in env.agents})
                k += 1
                steps += 1
            busy += time.perf_counter() - t0
        rates.append(steps / busy)
    return statistics.median(rates[1:])


def main() -> None:
    """Print the table of steps/s and ratios."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=1.0)
    ap.add_argument("--sizes", default="4,10,50")
    args = ap.parse_args()
    from mpe2 import simple_tag_v3

    sizes = [int(s) for s in args.sizes.split(",")]
    print(
        f"{'n':>4} {'simple_tag':>11} "
        + " ".join(f"{s:>15}" for s in ("open", "two_obstacles", "dense"))
    )
    for n in sizes:
        tag = _rate(
            lambda n=n: simple_tag_v3.parallel_env(
                num_good=1,
                num_adversaries=n,
                num_obstacles=2,
                max_cycles=10**9,
                continuous_actions=True,
            ),
            args.seconds,
            args.repeats,
        )
        ours = {
            sc: _rate(
                lambda sc=sc, n=n: pursuit_env.parallel_env(
                    scenario=sc, n_pursuers=n, max_time=1e9
                ),
                args.seconds,
                args.repeats,
            )
            for sc in ("open", "two_obstacles", "dense")
        }
        cells = " ".join(f"{v:8.0f} ({v / tag:4.1f}x)" for v in ours.values())
        print(f"{n:>4} {tag:11.0f} {cells}", flush=True)
    print("steps/s, median of blocks; (ratio to simple_tag at the same n)")


if __name__ == "__main__":
    main()
