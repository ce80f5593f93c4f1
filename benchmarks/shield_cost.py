"""Per-act cost of the safety shield beside the learned actor it wraps.

Usage: ``python benchmarks/shield_cost.py [--method maddpg] [--evader random] [--episodes 5]``
(``--quick``: one episode of at most 20 steps, a smoke test)

Runs ``--episodes`` Table I episodes (``two_obstacles``, 3 pursuers, seeds 0, 1, ...)
with the shielded method (``make_policy(method, shield=True)``, the shipped checkpoint)
and times, per pursuer decision: the inner actor's ``act``, the safety cell
(``BECBVC.safety_cell``) and the rest of the shield (target, test, projection). Prints
the medians [us] and the shield's cost relative to the actor's. One warm-up episode
runs first.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import pursuit_env
from agents import make_policy
from agents.shield import shield_action
from eval.grid import checkpoint_for


def main() -> None:
    """Run the measurement and print it."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--method", default="maddpg")
    ap.add_argument("--evader", default="random")
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="1 episode, at most 20 steps")
    args = ap.parse_args()
    if args.quick:
        args.episodes = 1
    ckpt = checkpoint_for(args.method, args.evader)
    if ckpt is None:
        raise SystemExit(f"no shipped checkpoint for {args.method} against {args.evader}")
    env = pursuit_env.parallel_env(scenario="two_obstacles", n_pursuers=3)
    pols = {
        a: make_policy(args.evader)
        if a == "evader_0"
        else make_policy(args.method, shield=True, checkpoint=str(ckpt))
        for a in env.possible_agents
    }
    t_actor: list[float] = []
    t_cell: list[float] = []
    t_rest: list[float] = []
    interventions = steps = 0
    for ep in range(args.episodes + 1):
        env.reset(seed=ep)
        for k, p in enumerate(pols.values()):
            p.reset(seed=1000 * ep + k)
        for _ in range(20 if args.quick else 10**9):
            if not env.agents:
                break
            acts = {}
            for a in env.agents:
                view = env.view(a)
                pol = pols[a]
                if a == "evader_0":
                    acts[a] = pol.act(view)
                    continue
                t0 = time.perf_counter()
                u = np.asarray(pol.inner.act(view), np.float32)
                t1 = time.perf_counter()
                cell = pol.cells.safety_cell(view)
                t2 = time.perf_counter()
                out = shield_action(view, u, cell)
                t3 = time.perf_counter()
                acts[a] = out
                if ep > 0:
                    t_actor.append(t1 - t0)
                    t_cell.append(t2 - t1)
                    t_rest.append(t3 - t2)
                    steps += 1
                    interventions += not np.array_equal(out, u)
            env.step(acts)
    actor = statistics.median(t_actor) * 1e6
    cell = statistics.median(t_cell) * 1e6
    rest = statistics.median(t_rest) * 1e6
    print(f"{args.method} vs {args.evader}: {steps} decisions over {args.episodes} episodes")
    print(f"actor act      {actor:8.1f} us (median)")
    print(f"safety cell    {cell:8.1f} us")
    print(f"rest of shield {rest:8.1f} us")
    print(f"shield / actor {(cell + rest) / actor:8.2f}")
    print(f"interventions  {interventions / steps:8.1%} of decisions")


if __name__ == "__main__":
    main()
