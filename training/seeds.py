"""Several training seeds of one trainer, in local processes or as Ray tasks.

``pursuit-train --algo A --seeds 0,1,2 [--backend process|ray] [--address ADDR]`` trains
one run per seed into ``OUT/seed-<s>/`` (each a complete checkpoint folder, resumable on
its own), then writes the aggregate ``OUT/curve.csv`` (per evaluation step: the mean,
min and max across seeds of the periodic success rate and capture time) and
``OUT/curve.png`` (the mean with the min-max band).

The process backend runs up to ``workers`` seeds at a time on this machine; the Ray
backend submits one task per seed (one CPU each) to a local Ray, or to the cluster at
``address``, and Ray schedules them. A seed's run is deterministic whichever backend ran it.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from pursuit_env.files import write_atomic
from pursuit_env.lifetime import die_with_parent

RAY_INSTALL = 'pip install -e ".[ray]"'
"""How to install the ``ray`` extra (from the repository root)."""


def parse_seeds(text: str) -> list[int]:
    """``"0,1,2"`` -> ``[0, 1, 2]``; ValueError naming ``--seeds`` on anything else."""
    try:
        seeds = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise ValueError(f"--seeds must be integers separated by commas, got {text!r}") from None
    if not seeds or len(set(seeds)) != len(seeds) or min(seeds) < 0:
        raise ValueError(f"--seeds must be distinct integers >= 0, got {text!r}")
    return seeds


def seed_args(args: Any, seed: int) -> Any:
    """A copy of the trainer's settings for one seed, writing to ``out/seed-<seed>``."""
    return dataclasses.replace(args, seed=seed, out=str(Path(args.out) / f"seed-{seed}"))


def _train_one(train: Callable[..., Path], args: Any, resume: bool) -> str:
    return str(train(args, resume=resume, progress=False))


def _train_one_ray(train: Callable[..., Path], args: Any, resume: bool) -> str:
    """``_train_one`` as a Ray task: its worker ends when its raylet dies (``die_with_parent``)."""
    die_with_parent()
    return _train_one(train, args, resume)


def run_seeds(
    train: Callable[..., Path],
    args: Any,
    seeds: Sequence[int],
    resume: bool = False,
    backend: str = "process",
    address: str | None = None,
    workers: int | None = None,
) -> list[Path]:
    """Train ``args`` once per seed (see the module docstring); returns the run folders."""
    runs = [seed_args(args, s) for s in seeds]
    if backend == "process":
        workers = min(len(runs), workers or os.cpu_count() or 1)
        if workers <= 1:
            outs = [_train_one(train, a, resume) for a in runs]
        else:
            pool = ProcessPoolExecutor(
                max_workers=workers, initializer=die_with_parent, initargs=(os.getpid(),)
            )
            with pool as ex:
                outs = list(ex.map(_train_one, [train] * len(runs), runs, [resume] * len(runs)))
    elif backend == "ray":
        outs = _run_ray(train, runs, resume, address)
    else:
        raise ValueError(f"--backend must be 'process' or 'ray', got {backend!r}")
    folders = [Path(o) for o in outs]
    aggregate(folders, Path(args.out))
    return folders


def _run_ray(train: Callable[..., Path], runs: list[Any], resume: bool, address: str | None):
    try:
        import ray
    except ImportError:
        raise ImportError(f"--backend ray needs Ray: {RAY_INSTALL}") from None
    started = not ray.is_initialized()
    if started:
        ray.init(address=address or "local", include_dashboard=False, log_to_driver=False)
    try:
        task = ray.remote(num_cpus=1, max_retries=2)(_train_one_ray)
        return ray.get([task.remote(train, a, resume) for a in runs])
    finally:
        if started:
            ray.shutdown()


def aggregate(folders: Sequence[Path], out: Path) -> Path:
    """Write ``out/curve.csv`` and ``curve.png``: mean, min, max across the seeds' curves.

    Only evaluation steps every seed reached are kept (a shorter run cuts the curve).
    """
    curves = []
    for f in folders:
        path = f / "curve.csv"
        if not path.exists():
            raise FileNotFoundError(f"{path}: the run wrote no curve (--eval-every 0?)")
        curves.append({int(r["step"]): r for r in csv.DictReader(path.open())})
    steps = sorted(set.intersection(*(set(c) for c in curves))) if curves else []
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for step in steps:
        row: dict[str, Any] = {"step": step, "seeds": len(curves)}
        for key in ("success_rate", "capture_time"):
            vals = [float(c[step][key]) for c in curves]
            finite = [v for v in vals if not math.isnan(v)]
            row[f"{key}_mean"] = sum(finite) / len(finite) if finite else math.nan
            row[f"{key}_min"] = min(finite) if finite else math.nan
            row[f"{key}_max"] = max(finite) if finite else math.nan
        rows.append(row)
    fields = ["step", "seeds"] + [
        f"{k}_{s}" for k in ("success_rate", "capture_time") for s in ("mean", "min", "max")
    ]
    buf = io.StringIO(newline="")
    w = csv.DictWriter(buf, fieldnames=fields)
    w.writeheader()
    w.writerows(rows)
    write_atomic(out / "curve.csv", buf.getvalue())
    _plot(rows, out / "curve.png")
    return out / "curve.csv"


def _plot(rows: list[dict[str, Any]], png: Path) -> None:
    if not rows:
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = [r["step"] for r in rows]
    fig, ax = plt.subplots(figsize=(5, 3))
    ax.fill_between(
        s,
        [r["success_rate_min"] for r in rows],
        [r["success_rate_max"] for r in rows],
        alpha=0.25,
        label="min-max",
    )
    ax.plot(s, [r["success_rate_mean"] for r in rows], "o-", label=f"mean of {rows[0]['seeds']}")
    ax.set_xlabel("env steps")
    ax.set_ylabel("success rate (eval)")
    ax.set_ylim(-0.05, 1.05)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(png, dpi=80)
    plt.close(fig)
