"""B-spline MPC cost: QP solve time per pursuer per step, beside the env step.

Usage: ``python benchmarks/mpc_step.py [--seeds 3] [--steps 200]``

Closed-loop episodes in ``dynamic`` (4 triple-integrator pursuers, dt = 0.1 s) against
an MCP evader. Per step it times each pursuer's QP (``BSplinePlanner.plan``), each
pursuer's whole decision (cell, target and QP) and ``env.step``; it prints medians and
99th percentiles and the full closed-loop step against the 10 % of dt goal.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import pursuit_env
from agents import make_policy


def main() -> None:
    """Print the figures."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--quick", action="store_true", help="one seed, a few steps (CI smoke run)")
    args = ap.parse_args()
    if args.quick:
        args.seeds, args.steps = 1, 5
    qp, decide, env_t, loop = [], [], [], []
    fallbacks = decisions = 0
    for seed in range(args.seeds):
        env = pursuit_env.parallel_env(scenario="dynamic", max_time=1e9)
        pol = {
            a: make_policy("becbvc", dynamics="triple", record_trace=False)
            for a in env.possible_agents[:-1]
        }
        for p in pol.values():  # time the QP inside the decision
            inner = p.planner.plan

            def timed(*a, _inner=inner, **k):
                t0 = time.perf_counter()
                out = _inner(*a, **k)
                qp.append(time.perf_counter() - t0)
                return out

            p.planner.plan = timed
        pol["evader_0"] = make_policy("mcp")
        env.reset(seed=seed)
        for k, p in enumerate(pol.values()):
            p.reset(seed=seed * 10 + k)
        for _ in range(args.steps):
            if not env.agents:
                break
            t0 = time.perf_counter()
            acts = {}
            for a in env.agents:
                t1 = time.perf_counter()
                acts[a] = pol[a].act(env.view(a))
                if a != "evader_0":
                    decide.append(time.perf_counter() - t1)
            t2 = time.perf_counter()
            env.step(acts)
            t3 = time.perf_counter()
            env_t.append(t3 - t2)
            loop.append(t3 - t0)
        for a, p in pol.items():
            if a != "evader_0":
                fallbacks += p.fallbacks
        decisions += len(loop) * 4

    def stat(xs: list[float]) -> str:
        arr = np.array(xs) * 1e3
        return f"median {np.median(arr):6.2f} ms   p99 {np.percentile(arr, 99):6.2f} ms"

    print(f"QP solve, per pursuer per step     {stat(qp)}   ({len(qp)} solves)")
    print(f"decision (cell+target+QP), pursuer {stat(decide)}")
    print(f"env.step                           {stat(env_t)}")
    print(f"closed-loop step (4 pursuers)      {stat(loop)}")
    med = float(np.median(loop))
    print(
        f"closed loop = {100 * med / 0.1:.1f} % of the 0.1 s replanning period (goal < 10 %); "
        f"braking fallbacks {fallbacks}/{decisions} decisions"
    )


if __name__ == "__main__":
    main()
