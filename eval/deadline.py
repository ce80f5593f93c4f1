"""Success against a capture deadline: the paper's "MPE with a time constraint" as a curve.

A trial meets deadline T when it is a success (captured, no pursuer contact) with capture
time t_c <= T [s]. ``success_by_deadline`` gives, per (method, evader), the fraction of
trials that meet each deadline, from the ``trials.csv`` rows of any grid; the curve rises
from 0 to the plain success rate at ``max_time``. ``pursuit-eval`` draws it as
``deadline.png`` and, with ``--capture-deadline T``, adds the rate at T to the summary.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pursuit_env.files import write_atomic

Rows = list[dict[str, str]]


def meets(row: dict[str, str], deadline: float) -> bool:
    """Whether a trial is a success captured no later than ``deadline`` [s]."""
    if row["success"] != "1":
        return False
    t = float(row["capture_time"]) if row["capture_time"] not in ("", "nan") else math.nan
    return t <= deadline


def success_by_deadline(
    rows: Rows, deadlines: Sequence[float]
) -> dict[tuple[str, str], np.ndarray]:
    """``(method, evader) -> (len(deadlines),)`` fraction of trials meeting each deadline."""
    if any(not (isinstance(d, (int, float)) and d >= 0) for d in deadlines):
        raise ValueError(f"deadlines must be numbers >= 0 [s], got {list(deadlines)!r}")
    groups: dict[tuple[str, str], list[dict[str, str]]] = {}
    for r in rows:
        groups.setdefault((r["method"], r["evader"]), []).append(r)
    return {
        key: np.array([float(np.mean([meets(r, d) for r in rs])) for d in deadlines])
        for key, rs in sorted(groups.items())
    }


def deadline_grid(rows: Rows, points: int = 61) -> np.ndarray:
    """Deadlines [s] from 0 to the longest capture time in ``rows`` (at least 1 s)."""
    times = [float(r["capture_time"]) for r in rows if r["success"] == "1"]
    top = max([1.0, *times])
    return np.linspace(0.0, top, points)


DEADLINE_COLUMNS = ["method", "evader", "scenario", "n_pursuers", "deadline", "trials", "met",
                    "rate"]  # fmt: skip
"""``deadline.csv`` columns (``pursuit-eval --capture-deadline T``)."""


def deadline_rows(rows: Rows, deadline: float) -> list[dict[str, object]]:
    """Per (method, evader, scenario, n): the trials meeting ``deadline`` [s] and the rate."""
    if not (isinstance(deadline, (int, float)) and deadline >= 0 and math.isfinite(deadline)):
        raise ValueError(f"capture deadline must be a finite number >= 0 [s], got {deadline!r}")
    groups: dict[tuple[str, str, str, str], list[dict[str, str]]] = {}
    for r in rows:
        groups.setdefault((r["method"], r["evader"], r["scenario"], r["n_pursuers"]), []).append(r)
    out: list[dict[str, object]] = []
    for (m, e, s, n), rs in sorted(groups.items()):
        met = sum(meets(r, deadline) for r in rs)
        out.append({"method": m, "evader": e, "scenario": s, "n_pursuers": n,
                    "deadline": deadline, "trials": len(rs), "met": met,
                    "rate": met / len(rs)})  # fmt: skip
    return out


def write_deadline(rows: Rows, deadline: float, path: Path) -> None:
    """Write ``deadline_rows`` to ``path`` (CSV, replaced at once: never half-written)."""
    buf = io.StringIO(newline="")
    w = csv.DictWriter(buf, fieldnames=DEADLINE_COLUMNS)
    w.writeheader()
    for r in deadline_rows(rows, deadline):
        w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    write_atomic(path, buf.getvalue())
