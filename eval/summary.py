"""Statistics of a trial grid: success rates with Wilson intervals, times, margins."""

from __future__ import annotations

import csv
import io
import math
import statistics
from collections import defaultdict
from pathlib import Path
from typing import Any

from pursuit_env.files import write_atomic

GROUP = ("method", "evader", "scenario", "n_pursuers")
SUMMARY_COLUMNS = [
    *GROUP,
    "trials",
    "successes",
    "success_rate",
    "success_ci_low",
    "success_ci_high",
    "escapable",
    "winnable_success_rate",
    "captures",
    "capture_time_mean",
    "capture_time_std",
    "encirclements",
    "encirclement_time_mean",
    "encirclement_time_std",
    "min_obstacle_distance",
    "min_pursuer_distance",
    "collisions",
    "n_evaders",
    "captured_fraction_mean",
]
"""``summary.csv`` columns, each described in docs/eval.md (the last two also in
docs/multi_evader.md, "Evaluation")."""


def wilson_interval(
    successes: int, trials: int, z: float = 1.959963984540054
) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (95 % by default)."""
    if trials <= 0:
        return math.nan, math.nan
    p = successes / trials
    z2 = z * z
    den = 1.0 + z2 / trials
    centre = (p + z2 / (2 * trials)) / den
    half = z / den * math.sqrt(p * (1 - p) / trials + z2 / (4 * trials * trials))
    return max(0.0, centre - half), min(1.0, centre + half)


def _f(v: str) -> float:
    return float(v) if v not in ("", "nan") else math.nan


def _mean_std(xs: list[float]) -> tuple[float, float]:
    if not xs:
        return math.nan, math.nan
    return statistics.fmean(xs), statistics.pstdev(xs) if len(xs) > 1 else 0.0


def summarise(rows: list[dict[str, str]]) -> list[dict[str, Any]]:
    """One summary row per (method, evader, scenario, n_pursuers), in sorted order."""
    groups: dict[tuple[str, ...], list[dict[str, str]]] = defaultdict(list)
    for r in rows:
        groups[tuple(r[k] for k in GROUP)].append(r)
    out = []
    for key in sorted(groups, key=lambda k: (k[2], int(k[3]), k[0], k[1])):
        rs = sorted(groups[key], key=lambda r: (r["init"], int(r["seed"])))
        n = len(rs)
        wins = sum(int(r["success"]) for r in rs)
        lo, hi = wilson_interval(wins, n)
        winnable = [r for r in rs if r.get("escapable", "0") != "1"]
        tc = [_f(r["capture_time"]) for r in rs if r["outcome"] == "captured"]
        te = [_f(r["encirclement_time"]) for r in rs if not math.isnan(_f(r["encirclement_time"]))]
        tcm, tcs = _mean_std(tc)
        tem, tes = _mean_std(te)
        out.append(
            {
                **dict(zip(GROUP, key, strict=True)),
                "trials": n,
                "successes": wins,
                "success_rate": wins / n,
                "success_ci_low": lo,
                "success_ci_high": hi,
                "escapable": n - len(winnable),
                "winnable_success_rate": (
                    sum(int(r["success"]) for r in winnable) / len(winnable)
                    if winnable
                    else math.nan
                ),
                "captures": len(tc),
                "capture_time_mean": tcm,
                "capture_time_std": tcs,
                "encirclements": len(te),
                "encirclement_time_mean": tem,
                "encirclement_time_std": tes,
                "min_obstacle_distance": min(_f(r["min_obstacle_distance"]) for r in rs),
                "min_pursuer_distance": min(_f(r["min_pursuer_distance"]) for r in rs),
                "collisions": sum(int(r["collisions"]) for r in rs),
                "n_evaders": max(int(r.get("n_evaders", "1")) for r in rs),
                "captured_fraction_mean": statistics.fmean(_fraction(r) for r in rs),
            }
        )
    return out


def _fraction(row: dict[str, str]) -> float:
    """A trial's fraction of evaders captured (a row without the column: one evader)."""
    if "captured_fraction" in row:
        return _f(row["captured_fraction"])
    return float(row["outcome"] == "captured")


def write_summary(rows: list[dict[str, Any]], path: Path) -> None:
    """Write ``summary.csv`` (floats with 6 significant digits).

    Through a temporary file in the same folder, replaced at once: never half-written.
    """
    buf = io.StringIO(newline="")
    w = csv.DictWriter(buf, fieldnames=SUMMARY_COLUMNS)
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    write_atomic(path, buf.getvalue())


def success_table(summary: list[dict[str, Any]]) -> str:
    """A plain-text table: success rate [95 % CI] per method (rows) and evader (columns)."""
    lines = []
    by_setting: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in summary:
        by_setting[(r["scenario"], str(r["n_pursuers"]))].append(r)
    for (scenario, n), rs in by_setting.items():
        evaders = sorted({r["evader"] for r in rs})
        methods = sorted({r["method"] for r in rs})
        n_ev = max(int(r.get("n_evaders", 1)) for r in rs)
        several = f", {n_ev} evaders (success: all captured)" if n_ev > 1 else ""
        lines.append(f"{scenario}, {n} pursuers{several}: success rate [95% Wilson CI] (trials)")
        lines.append(f"{'method':16s}" + "".join(f"{e:>24s}" for e in evaders))
        for m in methods:
            cells = []
            for e in evaders:
                hit = [r for r in rs if r["method"] == m and r["evader"] == e]
                if hit:
                    r = hit[0]
                    cells.append(
                        f"{100 * r['success_rate']:5.1f}% [{100 * r['success_ci_low']:3.0f},"
                        f"{100 * r['success_ci_high']:4.0f}] ({r['trials']})"
                    )
                else:
                    cells.append("-")
            lines.append(f"{m:16s}" + "".join(f"{c:>24s}" for c in cells))
        if several:  # the mean fraction of evaders captured per trial
            lines.append(f"{'(mean captured)':16s}")
            for m in methods:
                fr = []
                for e in evaders:
                    hit = [r for r in rs if r["method"] == m and r["evader"] == e]
                    fr.append(f"{100 * hit[0]['captured_fraction_mean']:5.1f}%" if hit else "-")
                lines.append(f"{m:16s}" + "".join(f"{c:>24s}" for c in fr))
        lines.append("")
    return "\n".join(lines)
