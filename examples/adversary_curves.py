"""Plot the learned evaders' training curves (docs/adversary.md).

The escape rate of each MAPPO evader's training episodes (one point per rollout, a running
mean of 10) against env steps, for every training folder in ``checkpoints/evaders/``::

    python examples/adversary_curves.py [--root checkpoints/evaders] [--out FILE.png]
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt

ROOT = Path(__file__).resolve().parents[1]


def curve(folder: Path, window: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """(env steps, running-mean escape rate) of one training folder's ``logs/progress.csv``."""
    cfg = json.loads((folder / "config.json").read_text())
    per_rollout = int(cfg["num_envs"]) * int(cfg["n_steps"])
    with (folder / "logs" / "progress.csv").open() as f:
        col = [r["train/episode_success"] for r in csv.DictReader(f)]
    y = np.array([float(v) if v else np.nan for v in col])
    ok = ~np.isnan(y)
    ones = np.ones(window)
    mean = np.convolve(np.where(ok, y, 0.0), ones, "same") / np.maximum(
        np.convolve(ok, ones, "same"), 1
    )
    return (np.arange(len(y)) + 1) * per_rollout, mean


def main(argv: list[str] | None = None) -> int:
    """Write the figure; returns 0."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", default=str(ROOT / "checkpoints" / "evaders"), help="folders")
    ap.add_argument("--out", default=str(ROOT / "docs" / "img" / "adversary_training.png"),
                    help="the PNG to write")  # fmt: skip
    args = ap.parse_args(argv)
    fig, ax = plt.subplots(figsize=(6, 3.4))
    for folder in sorted(p for p in Path(args.root).iterdir() if (p / "config.json").is_file()):
        opponent = json.loads((folder / "config.json").read_text())["opponent"]
        x, y = curve(folder)
        ax.plot(x / 1e6, y, label=f"against {opponent}")
    ax.set_xlabel("env steps [millions]")
    ax.set_ylabel("escape rate, training episodes")
    ax.set_title("MAPPO evaders on escapable starts (10-rollout mean)", fontsize=10)
    ax.set_ylim(0, 1)
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
