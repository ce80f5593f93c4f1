"""Cost of one B-ECBVC decision for all pursuers, beside the env step and simple_tag.

Usage: ``python benchmarks/controller_step.py [--steps 150] [--sizes 4,10,50,100]
[--evaders random,gp,mcp,pfp] [--against DIR --rounds 3 --team 4,1]``

For each team size n it runs closed-loop episodes in ``dense`` (n pursuers against a
random evader; seeds 0, 1, ... until 3 x ``--steps`` steps are timed) and times, per step: every pursuer's ``act`` (with the navigation
density, ``density="navigation"``, and without, ``"never"``), the evader's ``act`` and
``env.step``. It prints medians over steps [us], the closed loop's steps/s and its
speed-up over real time (dt = 0.24 s), MPE simple_tag's random-action steps/s at the
same n (package mpe2) and the ratios the issue asks for: closed loop / simple_tag at
n = 4, and cost(n) / cost(4). At n = 4 it also runs the loop on the plain-Python
reference of the compiled geometry (``agents/kernel.py``) and prints the speed-up.
A warm-up loop runs first (the first episodes of a process build caches).

Then, at n = 4 (and at n = 8 with m = 2 evaders), the closed loop against each of
``--evaders`` driven by the env
(``evader_policy=``, as ``pursuit-eval`` runs it): the pursuers' ``act``, the evader's
``act`` (timed inside the env's step), the rest of ``env.step`` and the loop [us], and
its speed-up over real time. ``--against DIR`` times that same loop, in fresh
processes taking turns round by round, on this checkout and on the one at ``DIR`` (a
checkout of another commit, its kernels built): the ratio of the two within each
round is what a busy machine leaves comparable; ``--team N,M`` runs that comparison at
N pursuers against M evaders (default 4,1; ``--team 8,2`` is the several-evader goal).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

import pursuit_env
from agents import make_policy


def _simple_tag(n: int, steps: int) -> float:
    from mpe2 import simple_tag_v3

    env = simple_tag_v3.parallel_env(
        num_good=1, num_adversaries=n, num_obstacles=2, max_cycles=10**9, continuous_actions=True
    )
    env.reset(seed=0)
    acts = [{a: env.action_space(a).sample() for a in env.agents} for _ in range(16)]
    t0 = time.perf_counter()
    for k in range(steps):
        env.step(acts[k % 16])
    return steps / (time.perf_counter() - t0)


def _closed_loop(n: int, density: str, steps: int, seeds: int = 3) -> dict[str, float]:
    """Medians over ``steps`` closed-loop steps per seed (new seeds while episodes end early:
    at n = 100 an episode is over in ~10 steps, and a few noisy samples are no median)."""
    pursue, evade, env_t, loop = [], [], [], []
    seed = -1
    while seed < 10 * seeds and (seed < seeds - 1 or len(loop) < steps * seeds):
        seed += 1
        env = pursuit_env.parallel_env(scenario="dense", n_pursuers=n, max_time=1e9)
        pol = {
            a: make_policy("becbvc", density=density, record_trace=False)
            for a in env.possible_agents[:-1]
        }
        pol["evader_0"] = make_policy("random")
        env.reset(seed=seed)
        for k, p in enumerate(pol.values()):
            p.reset(seed=seed * 100 + k)
        for _ in range(steps):
            if not env.agents:
                break
            t0 = time.perf_counter()
            acts = {a: pol[a].act(env.view(a)) for a in env.agents if a != "evader_0"}
            t1 = time.perf_counter()
            acts["evader_0"] = pol["evader_0"].act(env.view("evader_0"))
            t2 = time.perf_counter()
            env.step(acts)
            t3 = time.perf_counter()
            pursue.append(t1 - t0)
            evade.append(t2 - t1)
            env_t.append(t3 - t2)
            loop.append(t3 - t0)
    med = statistics.median
    return {
        "pursuers_us": med(pursue) * 1e6,
        "evader_us": med(evade) * 1e6,
        "env_us": med(env_t) * 1e6,
        "loop_us": med(loop) * 1e6,
    }


class _Timed:
    """A policy that times its inner policy's ``act`` (the env calls it inside step)."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.last = 0.0

    def reset(self, seed: int | None = None) -> None:
        self.inner.reset(seed=seed)

    def act(self, view: Any) -> np.ndarray:
        t0 = time.perf_counter()
        a = self.inner.act(view)
        self.last = time.perf_counter() - t0
        return a


def _evader_loop(
    evader: str, steps: int, seeds: int = 3, n: int = 4, m: int = 1
) -> dict[str, float]:
    """Medians [us] of the closed loop with the env driving ``evader`` (seeds 0, 1, ...).

    With m > 1 evaders the env drives one policy per evader (by name: copies of one
    timed object would time only the first), and ``evader_us`` is inside ``env_us``.
    """
    pursue, evade, env_t, loop = [], [], [], []
    for seed in range(seeds):
        timed = _Timed(make_policy(evader))
        extra: dict[str, Any] = {"evader_policy": timed}
        if m > 1:
            extra = {"evader_policy": evader, "n_evaders": m}
        env = pursuit_env.parallel_env(scenario="dense", n_pursuers=n, max_time=1e9, **extra)
        pursuers = [a for a in env.possible_agents if a.startswith("pursuer_")]
        pol = {a: make_policy("becbvc", record_trace=False) for a in pursuers}
        env.reset(seed=seed)
        for k, p in enumerate(pol.values()):
            p.reset(seed=seed * 100 + k)
        for _ in range(steps):
            if not env.agents:
                break
            t0 = time.perf_counter()
            acts = {a: pol[a].act(env.view(a)) for a in env.agents if a in pol}
            t1 = time.perf_counter()
            env.step(acts)
            t2 = time.perf_counter()
            pursue.append(t1 - t0)
            evade.append(timed.last if m == 1 else math.nan)
            env_t.append(t2 - t1 - (timed.last if m == 1 else 0.0))
            loop.append(t2 - t0)
    med = statistics.median
    return {
        "pursuers_us": med(pursue) * 1e6,
        "evader_us": med(evade) * 1e6 if m == 1 else math.nan,
        "env_us": med(env_t) * 1e6,
        "loop_us": med(loop) * 1e6,
        "steps": len(loop),
    }


def _evader_rows(
    evaders: list[str], steps: int, n: int = 4, m: int = 1
) -> dict[str, dict[str, float]]:
    """``_evader_loop`` of each evader at n pursuers, m evaders, after a warm-up loop."""
    _evader_loop(evaders[0], min(steps, 100), seeds=1, n=n, m=m)
    return {e: _evader_loop(e, steps, n=n, m=m) for e in evaders}


def _child(
    tree: Path, evaders: list[str], steps: int, n: int = 4, m: int = 1
) -> dict[str, dict[str, float]]:
    """``_evader_rows`` in a fresh process importing the checkout at ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree), "PYTHONDONTWRITEBYTECODE": "1"}
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", ",".join(evaders)]
    cmd += ["--steps", str(steps), "--team", f"{n},{m}"]
    out = subprocess.run(cmd, env=env, cwd=tree, check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _print_evaders(title: str, rows: dict[str, dict[str, float]], dt: float) -> None:
    print(title)
    print(f"{'evader':>7} {'pursuers':>9} {'evader':>7} {'env':>7} {'loop':>7} {'x real':>7}")
    for e, r in rows.items():
        print(
            f"{e:>7} {r['pursuers_us']:>7.0f}us {r['evader_us']:>5.1f}us {r['env_us']:>5.0f}us "
            f"{r['loop_us']:>5.0f}us {1e6 / r['loop_us'] * dt:>7.0f}",
            flush=True,
        )


def _compare(
    other: Path, evaders: list[str], steps: int, rounds: int, dt: float, n: int = 4, m: int = 1
) -> None:
    """The per-evader loop on this checkout and on ``other``, in turns, round by round.

    Prints each round, then per evader the fastest round of each checkout (the one
    least disturbed by other load) and the median over rounds of the within-round ratio.
    """
    here = Path(__file__).resolve().parents[1]
    runs: dict[str, list[tuple[dict, dict]]] = {e: [] for e in evaders}
    for r in range(rounds):
        before = _child(other, evaders, steps, n, m)
        after = _child(here, evaders, steps, n, m)
        _print_evaders(f"round {r + 1}: {other} (n={n}, m={m})", before, dt)
        _print_evaders(f"round {r + 1}: {here} (n={n}, m={m})", after, dt)
        for e in evaders:
            runs[e].append((before[e], after[e]))
    print(f"{'evader':>7} {'loop ' + other.name:>16} {'loop here':>16} {'ratio':>6}  rounds")
    for e in evaders:
        b = min(x["loop_us"] for x, _ in runs[e])
        a = min(y["loop_us"] for _, y in runs[e])
        rs = [x["loop_us"] / y["loop_us"] for x, y in runs[e]]
        print(
            f"{e:>7} {b:>6.0f}us {1e6 / b * dt:>5.0f}x {a:>6.0f}us {1e6 / a * dt:>5.0f}x "
            f"{statistics.median(rs):>5.2f}x  {', '.join(f'{x:.2f}' for x in rs)}"
        )
    print("loop: the fastest round's median [us] and its x real time; ratio: median over rounds")


def _kernel(on: bool) -> None:
    """Switch the compiled geometry on or off (off: the plain-Python reference)."""
    import agents.kernel as ak
    import pursuit_env.geometry as pg

    loaded = pg.load_kernel() if on else None
    ak.AVAILABLE = on and ak.lib is not None
    pg.KERNEL = loaded


def main() -> None:
    """Print the table."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=150)
    ap.add_argument("--sizes", default="4,10,50,100")
    ap.add_argument("--no-reference", action="store_true", help="skip the plain-Python run at n=4")
    ap.add_argument("--quick", action="store_true", help="a few steps at n=4 (CI smoke run)")
    ap.add_argument(
        "--evaders", default="random,gp,mcp,pfp", help="env-driven evaders at n=4 ('' for none)"
    )
    ap.add_argument("--against", type=Path, help="also time them on the checkout at this path")
    ap.add_argument("--rounds", type=int, default=3, help="turns of --against")
    ap.add_argument(
        "--team", default="4,1", help="N,M: pursuers and evaders of --against (default 4,1)"
    )
    ap.add_argument("--child", help=argparse.SUPPRESS)  # one --against process: JSON out
    args = ap.parse_args()
    try:
        team_n, team_m = (int(x) for x in args.team.split(","))
    except ValueError:
        raise SystemExit(f"--team {args.team!r}: expected N,M (two integers)") from None
    if team_n < 1 or team_m < 1:
        raise SystemExit(f"--team {args.team!r}: N and M must be >= 1")
    if args.quick:
        args.steps, args.sizes = 5, "4"
    evaders = [e for e in args.evaders.split(",") if e]
    dt = 0.24
    if args.child:
        print(json.dumps(_evader_rows(args.child.split(","), args.steps, team_n, team_m)))
        return
    if args.against is not None:
        if not (args.against / "agents").is_dir():
            raise SystemExit(f"--against {args.against}: not a checkout (no agents/ in it)")
        if not evaders:
            raise SystemExit("--against times the per-evader loop: --evaders names none")
        _compare(args.against.resolve(), evaders, args.steps, args.rounds, dt, team_n, team_m)
        return
    sizes = [int(s) for s in args.sizes.split(",") if s]
    rows = {}
    print(
        f"{'n':>4} {'pursuers(density)':>18} {'pursuers(uniform)':>18} {'evader':>7} "
        f"{'env':>7} {'loop':>8} {'loop/s':>8} {'x real':>7} {'simple_tag/s':>12}"
    )
    _closed_loop(4, "navigation", 100, seeds=2)  # warm-up: caches, allocator, CPU clock
    _simple_tag(4, 500)
    for n in sizes:
        with_d = _closed_loop(n, "navigation", args.steps)
        without = _closed_loop(n, "uniform", args.steps)
        tag = _simple_tag(n, 2000 if n <= 10 else 100)
        rows[n] = (with_d, without, tag)
        rate = 1e6 / with_d["loop_us"]
        print(
            f"{n:>4} {with_d['pursuers_us']:>16.0f}us {without['pursuers_us']:>16.0f}us "
            f"{with_d['evader_us']:>5.0f}us {with_d['env_us']:>5.0f}us "
            f"{with_d['loop_us']:>6.0f}us {rate:>8.0f} {rate * dt:>7.0f} {tag:>12.0f}",
            flush=True,
        )
    if 4 in rows:
        w4, u4, tag4 = rows[4]
        print(
            f"closed loop (density) / simple_tag random loop at n=4: "
            f"{1e6 / w4['loop_us'] / tag4:.2f}x (goal >= 2)"
        )
        print(f"closed loop at n=4 runs {1e6 / w4['loop_us'] * dt:.0f}x real time (goal >= 1000)")
        if not args.no_reference:  # the same loop on the plain-Python path, in this run
            _kernel(False)
            ref = _closed_loop(4, "navigation", args.steps)
            _kernel(True)
            again = _closed_loop(4, "navigation", args.steps)
            print(
                f"plain-Python reference at n=4: loop {ref['loop_us']:.0f}us (pursuers "
                f"{ref['pursuers_us']:.0f}us, env {ref['env_us']:.0f}us); compiled, measured "
                f"again after it: {again['loop_us']:.0f}us -> {ref['loop_us'] / again['loop_us']:.2f}x"
            )
        for n in sizes:
            if n != 4:
                w, u, _ = rows[n]
                print(
                    f"pursuers' decision cost n={n} / n=4: density {w['pursuers_us'] / w4['pursuers_us']:.1f}x, "
                    f"uniform {u['pursuers_us'] / u4['pursuers_us']:.1f}x (goal at n=100: <= 40x)"
                )
    if evaders:
        rows_e = _evader_rows(evaders, args.steps)
        _print_evaders("n=4, the env driving each evader (evader_policy=):", rows_e, dt)
        slowest = max(rows_e.values(), key=lambda r: r["loop_us"])
        print(
            f"closed loop at n=4 against the slowest evader runs "
            f"{1e6 / slowest['loop_us'] * dt:.0f}x real time (goal >= 1000)"
        )
        rows_m = {e: _evader_loop(e, args.steps, n=8, m=2) for e in evaders}
        _print_evaders("n=8, m=2 evaders driven by the env (evader time inside env):", rows_m, dt)
        slowest = max(rows_m.values(), key=lambda r: r["loop_us"])
        print(
            f"closed loop at n=8, m=2 against the slowest evader runs "
            f"{1e6 / slowest['loop_us'] * dt:.0f}x real time (goal >= 500)"
        )
    print("medians over steps; each decision is all pursuers' act() calls of one step")


if __name__ == "__main__":
    main()
