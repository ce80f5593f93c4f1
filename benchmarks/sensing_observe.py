"""Cost of ``SensingWorlds.observe`` against the one-world oracle's loop over the worlds.

Run from the repository root (docs/sensing.md, "Cost", quotes its output)::

    python benchmarks/sensing_observe.py            # --quick: a few calls at N = 1, 4

It takes the true states of ``dense`` worlds (n = 4 pursuers, 1 evader, the scenario's
static parts) at reset, seeds 0 .. 63 repeated up to N worlds, and times one step's
``observe`` of N = 1 and N = 1024 worlds: one ``SensingWorlds`` against N oracles
(tests/sensing_oracle.py, the one-world reference) observed one after the other; then ``limit`` of one view.
Each figure is the best of its timings (N = 1: 4000 calls, N = 1024: 5). Not collected
by pytest.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import pursuit_env
from pursuit_env.config import EnvConfig
from pursuit_env.engine import Worlds
from pursuit_env.sensing import SensingWorlds

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the oracle lives in tests/
from tests.sensing_oracle import SensingState as Oracle

CONFIG = {
    "scenario": "dense",
    "n_pursuers": 4,
    "limited_views": True,
    "sensing_range": 2.5,
    "comm_range": 6.0,
    "comm_hops": 2,
}


def _states(n_worlds: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(N, A, 2)`` positions [m], ``(N, A, P)`` part distances [m], presence."""
    worlds = Worlds(EnvConfig.from_kwargs(**CONFIG), 1)
    pos, odist = [], []
    for seed in range(min(n_worlds, 64)):
        worlds.reset_worlds(np.zeros(1, np.int64), seed, None)
        pos.append(worlds.pos[0].copy())
        odist.append(worlds.odist[0].copy())
    reps = -(-n_worlds // len(pos))
    pos_a = np.tile(np.array(pos), (reps, 1, 1))[:n_worlds]
    odist_a = np.tile(np.array(odist), (reps, 1, 1))[:n_worlds]
    return pos_a, odist_a, np.ones(pos_a.shape[:2], dtype=bool)


def _best(fn, repeat: int) -> float:
    """The least wall time [s] of ``repeat`` calls of ``fn``."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def bench(n_worlds: int, noise: float, repeat: int) -> tuple[float, float]:
    """Seconds per step of ``observe``: one SensingWorlds, and the oracles' loop."""
    pos, odist, present = _states(n_worlds)
    params = pursuit_env.parallel_env(**CONFIG, position_noise=noise).params
    worlds = SensingWorlds(params, n_worlds)
    worlds.start(range(n_worlds), [np.random.default_rng(k) for k in range(n_worlds)])
    oracles = [Oracle.start(params, np.random.default_rng(k)) for k in range(n_worlds)]
    rows = [np.flatnonzero(p) for p in present]
    worlds.observe(pos, odist, present)  # compiled (or loaded from the cache) first

    def loop() -> None:
        for k, oracle in enumerate(oracles):
            oracle.observe(pos[k], odist[k], rows[k])

    return _best(lambda: worlds.observe(pos, odist, present), repeat), _best(loop, repeat)


def bench_limit(noise: float, repeat: int) -> tuple[float, float]:
    """Seconds per view of ``limit`` (a ``dense`` reset, the 4 pursuers' full views)."""
    full = pursuit_env.parallel_env(scenario="dense", n_pursuers=4, sensing_range=2.5)
    full.reset(seed=3)
    env = Worlds(EnvConfig.from_kwargs(**CONFIG, position_noise=noise), 1)
    env.reset_worlds(np.zeros(1, np.int64), 3, None)
    worlds = SensingWorlds(env.params, 1)
    worlds.start([0], [np.random.default_rng(3)])
    oracle = Oracle.start(env.params, np.random.default_rng(3))
    pos, odist = full.robot_state()[0], env.odist[0].copy()
    worlds.observe(pos[None], odist[None], np.ones((1, len(pos)), dtype=bool))
    oracle.observe(pos, odist)
    views = [full.view(a) for a in full.possible_agents if a.startswith("pursuer")]

    def cut_worlds() -> None:
        for v in views:
            worlds.limit(0, v)

    def cut_oracle() -> None:
        for v in views:
            oracle.limit(v)

    return _best(cut_worlds, repeat) / len(views), _best(cut_oracle, repeat) / len(views)


def main() -> None:
    """Print the figures, one line per (N, sigma)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=20, help="timings per figure (best)")
    parser.add_argument("--quick", action="store_true", help="a few calls at N = 1 and 4")
    args = parser.parse_args()
    sizes = (1, 1024)
    if args.quick:
        args.repeat, sizes = 1, (1, 4)
    for n_worlds in sizes:
        for noise in (0.0, 0.05):
            repeat = args.repeat if n_worlds == 1 else max(3, args.repeat // 4)
            t_worlds, t_loop = bench(n_worlds, noise, repeat * (200 if n_worlds == 1 else 1))
            print(
                f"N = {n_worlds:4d}  sigma = {noise:.2f} m: SensingWorlds.observe "
                f"{t_worlds * 1e6:9.1f} us, oracle loop {t_loop * 1e6:9.1f} us "
                f"({t_loop / t_worlds:5.1f}x)"
            )
    for noise in (0.0, 0.05):
        t_worlds, t_oracle = bench_limit(noise, args.repeat * 200)
        print(
            f"limit, one view, sigma = {noise:.2f} m: SensingWorlds {t_worlds * 1e6:5.1f} us, "
            f"oracle {t_oracle * 1e6:5.1f} us"
        )


if __name__ == "__main__":
    main()
