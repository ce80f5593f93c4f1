"""The cost of scripted pursuers' decisions in ``vector_env`` (``pursuer_policy=``).

Usage: ``python benchmarks/vector_pursuers.py [--num-envs 16] [--policies still,direct,sh,becbvc,mappo]
[--rounds 5] [--block 20]`` (``--quick``: a few steps at N = 2, for CI).

For each policy P it times blocks of ``--block`` steps, random evader actions (drawn
before timing), episodes autoresetting, of

* "engine": ``vector_env(num_envs=N, scenario="two_obstacles", n_pursuers=3,
  pursuer_policy=P)``, the pursuers deciding inside the engine;
* "by hand": N ``parallel_env`` of the same keywords with the pursuers as agents, each
  pursuer's policy asked ``act(env.view(agent))`` by the caller (what ``eval.rollout``
  does), stepped one after the other;

and, once, "no decisions": ``vector_env`` with the pursuers as agents given zero actions
(the step without any pursuer decision). Per row: ms per batched step (N world-steps),
the time inside the pursuers' decisions per world-step (views, ``act``, the command
check: ``Worlds.pursuers.actions`` timed) and per decision (/ n), and their share of the
step. ``still`` is a policy that returns zeros: its decision time is the engine's own
cost of a decision (the view and the check). The contenders take turns block by block;
figures are medians over ``--rounds`` blocks.
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings
from typing import Any

import numpy as np

import pursuit_env
from pursuit_env.registry import make_registered_policy

KW: dict[str, Any] = {"scenario": "two_obstacles", "n_pursuers": 3}


class Still:
    """A pursuer that stands still: a decision that costs nothing but its call."""

    def reset(self, seed: int | None = None) -> None:
        """Nothing to reset."""

    def act(self, view: Any) -> np.ndarray:
        """Zeros (2,)."""
        return np.zeros(2)


def _policy(name: str) -> Any:
    return Still() if name == "still" else name


def _make(name: str) -> Any:
    return Still() if name == "still" else make_registered_policy(name)


class _Engine:
    """``vector_env`` with ``pursuer_policy``; the decisions' time accumulated."""

    def __init__(self, n_envs: int, name: str) -> None:
        self.venv = pursuit_env.vector_env(n_envs, **KW, pursuer_policy=_policy(name))
        self.decide = 0.0
        pursuers = self.venv._engine.pursuers
        inner = pursuers.actions

        def timed(worlds: Any, out: np.ndarray) -> None:
            t0 = time.perf_counter()
            inner(worlds, out)
            self.decide += time.perf_counter() - t0

        pursuers.actions = timed

    def reset(self, seed: int) -> None:
        self.venv.reset(seed=seed)

    def step(self, ev: np.ndarray) -> None:
        self.venv.step({"evader_0": ev})


class _ByHand:
    """N ParallelEnvs, the pursuers' policies asked ``act(env.view(a))`` by the caller."""

    def __init__(self, n_envs: int, name: str) -> None:
        self.envs = [pursuit_env.parallel_env(**KW) for _ in range(n_envs)]
        self.pols = [[_make(name) for _ in range(3)] for _ in range(n_envs)]
        self.decide = 0.0

    def _start(self, k: int, seed: int | None) -> None:
        env = self.envs[k]
        env.reset(seed=seed)
        rng = env.np_random
        for pol in self.pols[k]:
            pol.reset(seed=int(rng.integers(2**31)))

    def reset(self, seed: int) -> None:
        for k in range(len(self.envs)):
            self._start(k, seed + k)

    def step(self, ev: np.ndarray) -> None:
        for k, env in enumerate(self.envs):
            t0 = time.perf_counter()
            acts = {
                f"pursuer_{i}": p.act(env.view(f"pursuer_{i}")) for i, p in enumerate(self.pols[k])
            }
            self.decide += time.perf_counter() - t0
            acts["evader_0"] = ev[k]
            env.step(acts)
            if not env.agents:
                self._start(k, None)


class _NoDecisions:
    """``vector_env`` with the pursuers as agents, given zeros."""

    def __init__(self, n_envs: int) -> None:
        self.venv = pursuit_env.vector_env(n_envs, **KW)
        self.zeros = np.zeros((n_envs, 2))
        self.decide = 0.0

    def reset(self, seed: int) -> None:
        self.venv.reset(seed=seed)

    def step(self, ev: np.ndarray) -> None:
        acts = dict.fromkeys(("pursuer_0", "pursuer_1", "pursuer_2"), self.zeros)
        acts["evader_0"] = ev
        self.venv.step(acts)


def _time(c: Any, evs: np.ndarray) -> tuple[float, float]:
    """Seconds for the block and inside the decisions."""
    c.decide = 0.0
    t0 = time.perf_counter()
    for ev in evs:
        c.step(ev)
    return time.perf_counter() - t0, c.decide


def main(argv: list[str] | None = None) -> list[dict[str, Any]]:
    """Run the comparison; print a Markdown table and return its rows."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--num-envs", type=int, default=16)
    ap.add_argument("--policies", default="still,direct,sh,becbvc,mappo")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--block", type=int, default=20, help="steps per timed block")
    ap.add_argument("--quick", action="store_true", help="a few steps at N = 2 (CI)")
    a = ap.parse_args(argv)
    if a.quick:
        a.num_envs, a.rounds, a.block, a.policies = 2, 1, 2, "still,sh,mappo"
    warnings.simplefilter("ignore")
    n_envs, n = a.num_envs, KW["n_pursuers"]
    rng = np.random.default_rng(0)
    rows = []
    base = _NoDecisions(n_envs)
    base.reset(0)
    for name in a.policies.split(","):
        cs = {"engine": _Engine(n_envs, name), "by hand": _ByHand(n_envs, name), "none": base}
        for c in cs.values():
            c.reset(0)
            _time(c, rng.uniform(-1, 1, (2, n_envs, 2)))  # warm-up
        res: dict[str, list[tuple[float, float]]] = {k: [] for k in cs}
        for r in range(a.rounds):
            evs = rng.uniform(-1, 1, (a.block, n_envs, 2))
            order = list(cs) if r % 2 == 0 else list(cs)[::-1]
            for k in order:
                res[k].append(_time(cs[k], evs))
        for k in ("engine", "by hand") if name != a.policies.split(",")[0] else cs:
            tot = statistics.median(t for t, _ in res[k]) / a.block
            dec = statistics.median(d for _, d in res[k]) / a.block
            rows.append({
                "policy": name if k != "none" else "(no decisions)", "how": k, "N": n_envs,
                "ms_per_step": 1e3 * tot, "decide_us_per_world_step": 1e6 * dec / n_envs,
                "decide_us_per_decision": 1e6 * dec / n_envs / n,
                "share": dec / tot if tot else 0.0,
            })  # fmt: skip
    print("| policy | how | N | ms / step | decisions µs / world-step | µs / decision | share |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['policy']} | {r['how']} | {r['N']} | {r['ms_per_step']:.2f} | "
              f"{r['decide_us_per_world_step']:.0f} | {r['decide_us_per_decision']:.0f} | "
              f"{r['share']:.2f} |")  # fmt: skip
    return rows


if __name__ == "__main__":
    main()
