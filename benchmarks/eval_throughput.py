"""pursuit-eval throughput: trials/s of the process pool and of a local Ray, in one run.

Usage: ``python benchmarks/eval_throughput.py [--trials 10] [--repeats 3] [--cpus 2]
[--batch 1,auto] [--quick]``

Runs Table I's grid (B-ECBVC, 3 pursuers, ``two_obstacles``, the four evaders, ``--trials``
seeds each) with ``--backend process`` (``--cpus`` workers) and with ``--backend ray`` on a
local Ray of ``--cpus`` CPUs, for each ``--batch`` (trials per Ray task; ``auto`` is the
default of ``eval.backends.default_batch``). Every run writes its own ``trials.csv`` in a
temporary folder. Each backend first runs a small warm-up grid (the pool's fork, Ray's
worker start and imports; timed and reported apart; the driver runs one trial first, so the
pool's forked workers start with every module imported), then the runs take turns, repeat by
repeat (a slow spell of the machine hits all alike). It prints the median trials/s, the
ratio to the process pool, and Ray's overhead per trial: (t_ray - t_process) / trials, in
ms and in % of the process pool's time per trial; beside the wall time, the CPU time of the
whole process tree (driver, workers, and Ray's raylet, GCS and agents), less sensitive to
other jobs on the machine; and, apart, what one Ray task costs (tasks of an empty trial
function). ``--quick`` (for CI): 2 seeds, one
repeat. Without Ray installed only the process pool runs.
"""

from __future__ import annotations

import argparse
import logging
import os
import statistics
import tempfile
import time
from pathlib import Path

from eval.backends import RAY_INSTALL
from eval.grid import EVADERS, Grid, run_grid, run_trial


def _grid(trials: int, seed: int = 0) -> Grid:
    return Grid(["becbvc"], list(EVADERS), ["two_obstacles"], [3], trials=trials, seed=seed)


def _tree_cpu() -> float:
    """CPU seconds of this process, its reaped children and its live descendants (Linux).

    The pool's workers are reaped at its shutdown; Ray's (and its raylet, GCS and agents)
    live on, read from ``/proc``.
    """
    t = os.times()
    total = t.user + t.system + t.children_user + t.children_system
    tick = os.sysconf("SC_CLK_TCK")
    parent: dict[int, int] = {}
    cpu: dict[int, float] = {}
    for d in Path("/proc").glob("[0-9]*"):
        try:
            f = (d / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        parent[int(d.name)] = int(f[1])
        cpu[int(d.name)] = (int(f[11]) + int(f[12])) / tick
    me = os.getpid()
    for pid, seconds in cpu.items():
        q = parent.get(pid)
        while q is not None and q > 1 and q != me:
            q = parent.get(q)
        if q == me and pid != me:
            total += seconds
    return total


def _run(
    grid: Grid, root: Path, name: str, cpus: int, backend: str, batch: int | None
) -> tuple[float, float]:
    """Wall time and CPU time [s] of one run of ``grid`` into a fresh folder."""
    out = Path(tempfile.mkdtemp(dir=root, prefix=f"{name}-"))
    c0 = _tree_cpu()
    t0 = time.perf_counter()
    rows = run_grid(grid, out, workers=cpus, progress=False, backend=backend, batch=batch)
    dt = time.perf_counter() - t0
    dc = _tree_cpu() - c0
    assert len(rows) == len(grid.specs()), (name, len(rows))
    return dt, dc


def _empty_trial(spec: dict) -> dict:
    return spec


def _ray_cost_per_task(n: int) -> float:
    """Seconds per task of ``n`` empty trials (batch 1) through ``run_ray``, in the driver."""
    from eval import backends

    specs = [{"k": k} for k in range(n)]
    got: list[dict] = []
    t0 = time.perf_counter()
    backends.run_ray(_empty_trial, specs, got.append, lambda k: None, batch=1)
    dt = time.perf_counter() - t0
    assert len(got) == n
    return dt / n


def main() -> None:
    """Print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=10, help="seeds per evader")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--cpus", type=int, default=2, help="pool workers and local Ray CPUs")
    ap.add_argument("--batch", default="1,auto", help="trials per Ray task, comma-separated")
    ap.add_argument("--quick", action="store_true", help="2 seeds, 1 repeat (CI)")
    args = ap.parse_args()
    if args.quick:
        args.trials, args.repeats = 2, 1
    batches = [None if b == "auto" else int(b) for b in args.batch.split(",") if b]
    grid = _grid(args.trials)
    n = len(grid.specs())
    warm = _grid(1, seed=1000)
    try:
        import ray
    except ImportError:
        ray = None
        print(f"ray is not installed ({RAY_INSTALL}): the process pool only")
    runs: dict[str, tuple[str, int | None]] = {"process": ("process", None)}
    if ray is not None:
        for b in batches:
            runs[f"ray batch={b or 'auto'}"] = ("ray", b)
    times: dict[str, list[tuple[float, float]]] = {k: [] for k in runs}
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        t0 = time.perf_counter()
        run_trial(warm.specs()[0])  # the driver imports all a trial needs: forks inherit it
        _run(warm, root, "warm", args.cpus, "process", None)
        print(
            f"process pool warm-up ({len(warm.specs())} trials): {time.perf_counter() - t0:.1f} s"
        )
        if ray is not None:
            t0 = time.perf_counter()
            ray.init(
                address="local", num_cpus=args.cpus, include_dashboard=False,
                logging_level=logging.WARNING,
            )  # fmt: skip
            t1 = time.perf_counter()
            _run(warm, root, "warm", args.cpus, "ray", None)
            print(f"ray.init: {t1 - t0:.1f} s, warm-up ({len(warm.specs())} trials): "
                  f"{time.perf_counter() - t1:.1f} s")  # fmt: skip
            per_task = _ray_cost_per_task(200 if args.quick else 1000)
            print(f"Ray's cost of one task (empty trials, batch 1): {1000 * per_task:.1f} ms")
        try:
            for _ in range(args.repeats):
                for name, (backend, b) in runs.items():
                    times[name].append(_run(grid, root, "run", args.cpus, backend, b))
        finally:
            if ray is not None:
                ray.shutdown()
    wall = {k: statistics.median(w for w, _ in v) for k, v in times.items()}
    cpu = {k: statistics.median(c for _, c in v) for k, v in times.items()}
    print(f"{n} trials (two_obstacles, 3 pursuers, 4 evaders x {args.trials} seeds), "
          f"{args.cpus} CPUs, median of {args.repeats}:")  # fmt: skip
    for name in times:
        t, c = wall[name], cpu[name]
        line = f"  {name:16s} {n / t:6.2f} trials/s ({t:5.1f} s), {c / n:.3f} CPU-s/trial"
        if name != "process":
            over = (t - wall["process"]) / n
            line += (f"; ratio to process {wall['process'] / t:5.3f}, overhead per trial "
                     f"{1000 * over:+5.1f} ms ({100 * over / (wall['process'] / n):+5.1f} %), "
                     f"CPU {100 * (c / cpu['process'] - 1):+5.1f} %")  # fmt: skip
        print(line)


if __name__ == "__main__":
    main()
