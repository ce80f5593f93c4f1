"""Table rates across training seeds: the mean and the range of several runs' summaries.

A learned method's rate depends on the training seed as much as on the evaluation
seeds, so a row trained once says little (Agarwal et al. 2021, "Deep RL at the edge of
the statistical precipice"). Evaluate each training seed's checkpoints with the same
grid (``PURSUIT_CHECKPOINTS=<root of seed s> pursuit-eval ... --out results/seed-<s>``),
then::

    python -m eval.across_seeds results/seed-0 results/seed-1 results/seed-2

prints, per (method, evader, scenario, n), the mean strict success rate over the seeds,
its minimum and maximum, each seed's rate, the captured-at-all mean and the contacts;
``--out FILE`` also writes them as CSV.
"""

from __future__ import annotations

import argparse
import csv
import io
import statistics
import sys
from pathlib import Path

from pursuit_env.files import write_atomic

GROUP = ("method", "evader", "scenario", "n_pursuers")
COLUMNS = [*GROUP, "seeds", "success_mean", "success_min", "success_max", "success_each",
           "captured_mean", "contacts_total"]  # fmt: skip
"""``across_seeds.csv`` columns (rates as fractions)."""


def read_summary(folder: Path) -> list[dict[str, str]]:
    """The rows of ``folder/summary.csv``; ValueError naming the file if it is missing."""
    path = Path(folder) / "summary.csv"
    if not path.is_file():
        raise ValueError(f"{path} does not exist: run pursuit-eval with --out {folder} first")
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    missing = {"success_rate", "captures", "trials", "collisions", *GROUP} - set(
        rows[0] if rows else {}
    )
    if missing:
        raise ValueError(f"{path} is not a pursuit-eval summary (missing {sorted(missing)})")
    return rows


def across_seeds(folders: list[Path]) -> list[dict[str, object]]:
    """Per group present in every folder: mean, min, max of the success rate over them."""
    if len(folders) < 2:
        raise ValueError(f"give at least two result folders (one per training seed), got {folders}")
    tables = [{tuple(r[k] for k in GROUP): r for r in read_summary(f)} for f in folders]
    keys = sorted(set.intersection(*(set(t) for t in tables)))
    out: list[dict[str, object]] = []
    for key in keys:
        rows = [t[key] for t in tables]
        rates = [float(r["success_rate"]) for r in rows]
        captured = [int(r["captures"]) / int(r["trials"]) for r in rows]
        out.append(
            {
                **dict(zip(GROUP, key, strict=True)),
                "seeds": len(rows),
                "success_mean": statistics.fmean(rates),
                "success_min": min(rates),
                "success_max": max(rates),
                "success_each": " ".join(f"{x:.2f}" for x in rates),
                "captured_mean": statistics.fmean(captured),
                "contacts_total": sum(int(r["collisions"]) for r in rows),
            }
        )
    return out


def markdown(rows: list[dict[str, object]]) -> str:
    """A Markdown table: success mean [min, max] per row, in percent."""
    lines = ["| method | evader | seeds | success mean [min, max] | each seed | captured (mean) | contacts |",
             "|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in rows:
        lines.append(
            f"| {r['method']} | {r['evader']} | {r['seeds']} | "
            f"{100 * r['success_mean']:.0f} % [{100 * r['success_min']:.0f}, "
            f"{100 * r['success_max']:.0f}] | {r['success_each']} | "
            f"{100 * r['captured_mean']:.0f} % | {r['contacts_total']} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """``python -m eval.across_seeds DIR DIR ... [--out FILE]``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "folders", nargs="+", type=Path, help="pursuit-eval --out folders, one per seed"
    )
    ap.add_argument("--out", type=Path, default=None, help="also write this CSV")
    args = ap.parse_args(argv)
    try:
        rows = across_seeds(args.folders)
    except ValueError as exc:
        print(f"across_seeds: error: {exc}", file=sys.stderr)
        return 2
    print(markdown(rows))
    if args.out is not None:
        buf = io.StringIO(newline="")
        w = csv.DictWriter(buf, fieldnames=COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
        write_atomic(args.out, buf.getvalue())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
