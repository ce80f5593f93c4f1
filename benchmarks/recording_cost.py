"""What recording every trial costs: the grid's wall time with and without, and the disk.

Usage: ``python benchmarks/recording_cost.py [--trials 5] [--repeats 3] [--workers 1]``
(``--quick``: one B-ECBVC trial per evader, one repeat, a smoke test)

Runs Table I's grid (``eval.paper``: ``two_obstacles``, 3 pursuers, B-ECBVC and the
learned methods with and without the shield, every evader; ``--trials`` seeds per cell
instead of 20) in one process (``--workers 1``, the default: the recording is encoded and
written in the same process as the trials, the most it can cost; more: a pool, which
encodes in the workers and writes in the driver), with ``record=True`` and
``record=False`` in turn, ``--repeats`` times each, alternating. Prints the median wall
time of each, the slowdown, and the recordings' size per 1,000 trials [MB]. On a shared
machine the two wall times differ by more than the recording costs, so it also times the
recording itself: for every trial of the grid once more, the episode, then encoding its
recording (``eval.record.encode``) and writing it (``write_atomic``, with its fsync).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from eval.paper import experiments
from eval.record import RECORD_DIR, encode, record_name
from pursuit_env.files import write_atomic


def main() -> None:
    """Run the measurement and print it."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=5, help="seeds per cell")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--workers", type=int, default=1, help="worker processes of the grid")
    ap.add_argument("--quick", action="store_true", help="1 trial per evader, B-ECBVC only")
    args = ap.parse_args()
    from eval.grid import run_grid

    grid = next(e.grid for e in experiments() if e.key == "table1")
    grid = replace(grid, trials=args.trials)
    if args.quick:
        grid = replace(grid, methods=["becbvc"], trials=1)
        args.repeats = 1
    times: dict[bool, list[float]] = {True: [], False: []}
    size = n = 0
    with tempfile.TemporaryDirectory() as tmp:
        run_grid(grid, Path(tmp) / "warm", workers=args.workers, progress=False, record=False)
        for k in range(args.repeats):
            for record in (True, False) if k % 2 == 0 else (False, True):
                out = Path(tmp) / f"{record}{k}"
                t0 = time.perf_counter()
                rows = run_grid(grid, out, workers=args.workers, progress=False, record=record)
                times[record].append(time.perf_counter() - t0)
                if record:
                    files = list((out / RECORD_DIR).glob("*.npz"))
                    size, n = sum(f.stat().st_size for f in files), len(rows)
        from eval.grid import run_episode

        episode = recording = 0.0
        for spec in grid.specs():
            t0 = time.perf_counter()
            ep, env = run_episode(spec)
            t1 = time.perf_counter()
            row = {**{k: spec[k] for k in ("method", "evader", "scenario", "init", "seed")},
                   "n_pursuers": env.params.n_pursuers, "outcome": ep.outcome}  # fmt: skip
            write_atomic(Path(tmp) / record_name(row), encode(ep, env, row))
            episode += t1 - t0
            recording += time.perf_counter() - t1
    on, off = statistics.median(times[True]), statistics.median(times[False])
    print(f"Table I grid, {n} trials, workers={args.workers}, median of {args.repeats}:")
    print(f"  recorded {on:.1f} s, not recorded {off:.1f} s: {100 * (on / off - 1):+.1f} %")
    print(f"  recordings {size / 1e6:.2f} MB: {size / n * 1000 / 1e6:.1f} MB per 1,000 trials")
    print(f"  recording itself: {1000 * recording / n:.1f} ms per trial, "
          f"{100 * recording / episode:.1f} % of the episodes' {episode:.1f} s")  # fmt: skip


if __name__ == "__main__":
    main()
