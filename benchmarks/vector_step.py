"""World-steps per second of ``vector_env`` beside VMAS ``simple_tag`` and SuperSuit, in one run.

Usage: ``python benchmarks/vector_step.py [--sizes 1,32,256,1024] [--repeats 3] [--seconds 1]``
(``--quick``: a few steps at small N, for CI).

For ``two_obstacles`` (n = 3 pursuers) and ``dense`` (n = 4), evader ``random`` and
``gp``, and N worlds, it times with uniformly random actions (drawn before timing):

* ``ours``: ``pursuit_env.vector_env(num_envs=N, ...)`` (the engine over N worlds);
* ``supersuit``: SuperSuit's ``concat_vec_envs_v1`` of N copies of our ParallelEnv
  (``pettingzoo_env_to_vec_env_v1``, ``num_cpus=0``);
* ``parallel`` (N = 1 only): our ParallelEnv itself;
* ``vmas``: VMAS ``simple_tag`` on the CPU with n adversaries, 1 prey and 2 landmarks,
  continuous actions, ``torch.set_num_threads(1)`` (skipped when vmas is not installed).

A world-step is one step of one world (N per batched step). Each figure is the median
over ``--repeats`` timed blocks of about ``--seconds``, the contenders of one (scenario,
N) taking turns block by block, so a slow spell of the shared machine hits all alike;
ratios are medians over rounds of the same-round ratios. Episodes restart as each
library does (ours and SuperSuit autoreset; simple_tag never ends). The resident memory
of a process holding ``vector_env(num_envs=1024, scenario="two_obstacles")`` after 100
steps is measured in a fresh interpreter. ``--features`` times, instead, the ``FEATURES`` keyword
sets (two evaders, moving obstacles, limited views with relay and noise) beside VMAS.
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np

import pursuit_env

N_PURSUERS = {"two_obstacles": 3, "dense": 4}


class _Timed:
    """A contender: ``step()`` advances ``n`` worlds by one step."""

    def __init__(self, n: int, step: Callable[[int], Any]) -> None:
        self.n, self._step, self.k = n, step, 0

    def block(self, seconds: float) -> float:
        """World-steps/s over one block of at least ``seconds`` (and 3 steps)."""
        steps, t0 = 0, time.perf_counter()
        while True:
            self._step(self.k)
            self.k += 1
            steps += 1
            busy = time.perf_counter() - t0
            if busy >= seconds and steps >= 3:
                return self.n * steps / busy


def _pool(rng: np.random.Generator, shape: tuple[int, ...]) -> list[np.ndarray]:
    return [rng.uniform(-1, 1, shape).astype(np.float32) for _ in range(8)]


FEATURES = {
    "n_evaders=2": {"scenario": "two_obstacles", "n_evaders": 2},
    "dynamic": {"scenario": "dynamic", "evader_policy": None},
    "limited views": {
        "scenario": "two_obstacles",
        "limited_views": True,
        "sensing_range": 3.0,
        "comm_range": 4.0,
        "position_noise": 0.05,
    },
}
"""``--features``: keyword sets beyond the default scenario, with the Random evader or (with
moving obstacles, where a scripted evader's safe step plans around each shuttle's sweep, ~1 ms
a world) the evader an agent given random actions, as VMAS's prey is."""


def ours(scenario: str, evader: str, n_worlds: int, **kw: Any) -> _Timed:
    """Our vector env (``kw``: more ``parallel_env`` keywords)."""
    venv = pursuit_env.vector_env(num_envs=n_worlds, scenario=scenario, evader_policy=evader, **kw)
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    pools = {a: _pool(rng, (n_worlds, 2)) for a in venv.possible_agents}

    def step(k: int) -> None:
        venv.step({a: pools[a][k % 8] for a in venv.possible_agents})

    t = _Timed(n_worlds, step)
    t.venv = venv  # type: ignore[attr-defined]
    return t


def parallel(scenario: str, evader: str) -> _Timed:
    """Our ParallelEnv (one world), restarted when an episode ends."""
    env = pursuit_env.parallel_env(scenario=scenario, evader_policy=evader)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    pools = {a: _pool(rng, (2,)) for a in env.possible_agents}

    def step(k: int) -> None:
        if not env.agents:
            env.reset()
        env.step({a: pools[a][k % 8] for a in env.agents})

    return _Timed(1, step)


def supersuit(scenario: str, evader: str, n_worlds: int) -> _Timed | None:
    """SuperSuit's concat_vec_envs_v1 of N copies of our ParallelEnv (None: not installed)."""
    if importlib.util.find_spec("supersuit") is None:
        return None
    import supersuit as ss

    env = pursuit_env.parallel_env(scenario=scenario, evader_policy=evader)
    venv = ss.concat_vec_envs_v1(
        ss.pettingzoo_env_to_vec_env_v1(env), n_worlds, num_cpus=0, base_class="gymnasium"
    )
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    pool = _pool(rng, (venv.num_envs, 2))

    def step(k: int) -> None:
        venv.step(pool[k % 8])

    return _Timed(n_worlds, step)


def vmas_tag(n: int, n_worlds: int) -> _Timed | None:
    """VMAS simple_tag on the CPU, one torch thread (None: vmas not installed)."""
    if importlib.util.find_spec("vmas") is None:
        return None
    import torch
    import vmas

    torch.set_num_threads(1)
    env = vmas.make_env(
        "simple_tag",
        num_envs=n_worlds,
        device="cpu",
        continuous_actions=True,
        num_good_agents=1,
        num_adversaries=n,
        num_landmarks=2,
        seed=0,
    )
    env.reset()
    gen = torch.Generator().manual_seed(0)
    pools = [
        [torch.rand((n_worlds, 2), generator=gen) * 2 - 1 for _ in env.agents] for _ in range(8)
    ]

    def step(k: int) -> None:
        env.step(pools[k % 8])

    return _Timed(n_worlds, step)


def _features(sizes: list[int], repeats: int, seconds: float, have_vmas: bool, cache: dict) -> None:
    """World-steps/s of each ``FEATURES`` keyword set beside VMAS simple_tag, in turns."""
    for name, kw in FEATURES.items():
        kw = dict(kw)
        scenario = kw.pop("scenario")
        evader = kw.pop("evader_policy", "random")
        n = N_PURSUERS.get(scenario, 3)
        for size in sizes:
            live = {"ours": ours(scenario, evader, size, **kw)}
            if have_vmas:
                if (n, size) not in cache:
                    cache[n, size] = vmas_tag(n, size)
                live["vmas"] = cache[n, size]
            for c in live.values():  # warm-up: every world's first pymunk space is built
                c.block(3 * seconds)
            rounds = [{k: c.block(seconds) for k, c in live.items()} for _ in range(repeats)]
            med = {k: statistics.median(r[k] for r in rounds) for k in live}
            rel = (
                f"{statistics.median(r['ours'] / r['vmas'] for r in rounds):.2f}"
                if "vmas" in med
                else "-"
            )
            eng = live["ours"].venv._engine  # type: ignore[attr-defined]
            free = eng.free_count / max(1, eng.free_count + eng.slow_count)
            vm = f"{med['vmas']:9.0f}" if "vmas" in med else f"{'-':>9}"
            print(
                f"{name:>13} {n:>2} {evader!s:>6} {size:>5} {med['ours']:9.0f} {'-':>9} {vm} "
                f"{rel:>9} {'-':>8} {free:5.2f}",
                flush=True,
            )


def _rss_child() -> None:
    """Print this process's resident memory [MB] holding N = 1024 worlds after 100 steps."""
    base = _vmrss_mb()
    t = ours("two_obstacles", "random", 1024)
    for _ in range(100):
        t.block(0.0)
    print(f"{base:.0f} {_vmrss_mb():.0f}")


def _vmrss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")  # pragma: no cover - not Linux


def main() -> None:
    """Print the table of world-steps/s and ratios, then the memory figure."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sizes", default="1,32,256,1024")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=1.0)
    ap.add_argument("--scenarios", default="two_obstacles,dense")
    ap.add_argument("--evaders", default="random,gp")
    ap.add_argument("--quick", action="store_true", help="a few steps at small N (CI)")
    ap.add_argument(
        "--features", action="store_true", help="the FEATURES keyword sets against VMAS instead"
    )
    ap.add_argument("--rss-child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.rss_child:
        _rss_child()
        return
    if args.quick:
        args.sizes, args.repeats, args.seconds = "1,4", 1, 0.01
    sizes = [int(s) for s in args.sizes.split(",")]
    have_vmas = importlib.util.find_spec("vmas") is not None
    if not have_vmas:
        print("vmas is not installed: the simple_tag column is skipped")
    head = (
        f"{'scenario':>13} {'n':>2} {'evader':>6} {'N':>5} {'ours':>9} {'supersuit':>9} "
        f"{'vmas':>9} {'ours/vmas':>9} {'ours/ss':>8} {'free':>5}"
    )
    print(head)
    vmas_cache: dict[tuple[int, int], _Timed | None] = {}
    if args.features:
        _features(sizes, args.repeats, args.seconds, have_vmas, vmas_cache)
        return
    for scenario in args.scenarios.split(","):
        n = N_PURSUERS.get(scenario, 3)
        for evader in args.evaders.split(","):
            for size in sizes:
                contenders: dict[str, _Timed | None] = {
                    "ours": ours(scenario, evader, size),
                    "supersuit": supersuit(scenario, evader, size),
                }
                if size == 1:
                    contenders["parallel"] = parallel(scenario, evader)
                if have_vmas:
                    key = (n, size)
                    if key not in vmas_cache:
                        vmas_cache[key] = vmas_tag(n, size)
                    contenders["vmas"] = vmas_cache[key]
                live = {k: c for k, c in contenders.items() if c is not None}
                for c in live.values():  # warm-up
                    c.block(0.0)
                rounds: list[dict[str, float]] = []
                for _ in range(args.repeats):
                    rounds.append({k: c.block(args.seconds) for k, c in live.items()})
                med = {k: statistics.median(r[k] for r in rounds) for k in live}

                def ratio(a: str, b: str, rounds: list = rounds, med: dict = med) -> str:
                    if a not in med or b not in med:
                        return "-"
                    return f"{statistics.median(r[a] / r[b] for r in rounds):.2f}"

                eng = live["ours"].venv._engine  # type: ignore[attr-defined]
                # the share of world-steps on the free path
                free = f"{eng.free_count / max(1, eng.free_count + eng.slow_count):.2f}"
                cols = [
                    f"{med[k]:9.0f}" if k in med else f"{'-':>9}"
                    for k in ("ours", "supersuit", "vmas")
                ]
                print(
                    f"{scenario:>13} {n:>2} {evader:>6} {size:>5} {' '.join(cols)} "
                    f"{ratio('ours', 'vmas'):>9} {ratio('ours', 'supersuit'):>8} {free:>5}",
                    flush=True,
                )
                if "parallel" in med:
                    print(
                        f"{'':>13} {'':>2} {'':>6} {'':>5} parallel_env: {med['parallel']:.0f} "
                        f"world-steps/s, ours/parallel_env {ratio('ours', 'parallel')}",
                        flush=True,
                    )
    if args.quick:
        return
    out = subprocess.run(
        [sys.executable, __file__, "--rss-child"], capture_output=True, text=True, check=True
    )
    base, rss = out.stdout.split()
    print(
        f"resident memory (VmRSS) with vector_env(num_envs=1024, two_obstacles) after 100 "
        f"steps: {rss} MB (the interpreter with pursuit_env imported: {base} MB)"
    )


if __name__ == "__main__":
    main()
