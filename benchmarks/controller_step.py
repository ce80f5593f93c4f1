"""Cost of one B-ECBVC decision for all pursuers, beside the env step and simple_tag.

Usage: ``python benchmarks/controller_step.py [--steps 150] [--sizes 4,10,50,100]``

For each team size n it runs closed-loop episodes in ``dense`` (n pursuers against a
random evader; seeds 0, 1, ... until 3 x ``--steps`` steps are timed) and times, per step: every pursuer's ``act`` (with the navigation
density, ``density="navigation"``, and without, ``"never"``), the evader's ``act`` and
``env.step``. It prints medians over steps [us], the closed loop's steps/s and its
speed-up over real time (dt = 0.24 s), MPE simple_tag's random-action steps/s at the
same n (package mpe2) and the ratios the issue asks for: closed loop / simple_tag at
n = 4, and cost(n) / cost(4). At n = 4 it also runs the loop on the plain-Python
reference of the compiled geometry (``agents/kernel.py``) and prints the speed-up.
A warm-up loop runs first (the first episodes of a process build caches).
"""

from __future__ import annotations

import argparse
import statistics
import time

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
    args = ap.parse_args()
    if args.quick:
        args.steps, args.sizes = 5, "4"
    sizes = [int(s) for s in args.sizes.split(",")]
    dt = 0.24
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
    print("medians over steps; each decision is all pursuers' act() calls of one step")


if __name__ == "__main__":
    main()
