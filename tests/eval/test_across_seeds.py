"""Rates across training seeds (eval.across_seeds) from pursuit-eval summaries."""

from __future__ import annotations

import csv

import pytest

from eval.across_seeds import across_seeds, main, markdown
from eval.summary import SUMMARY_COLUMNS


def _summary(folder, rows):
    folder.mkdir(parents=True)
    with (folder / "summary.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=SUMMARY_COLUMNS, restval="0")
        w.writeheader()
        for r in rows:
            w.writerow(r)


def _row(method, evader, rate, captures, trials=100, contacts=0):
    return {"method": method, "evader": evader, "scenario": "two_obstacles", "n_pursuers": 3,
            "trials": trials, "success_rate": rate, "captures": captures,
            "collisions": contacts}  # fmt: skip


def test_mean_and_range_over_seeds(tmp_path):
    for s, (r_gp, r_rand) in enumerate([(0.4, 0.8), (0.5, 0.9), (0.3, 0.7)]):
        rows = [_row("mappo", "gp", r_gp, 90, contacts=s), _row("mappo", "random", r_rand, 100)]
        if s == 0:
            rows.append(_row("sb3", "gp", 0.2, 80))  # only in one folder: left out
        _summary(tmp_path / f"seed-{s}", rows)
    rows = across_seeds([tmp_path / f"seed-{s}" for s in range(3)])
    by = {(r["method"], r["evader"]): r for r in rows}
    assert set(by) == {("mappo", "gp"), ("mappo", "random")}
    gp = by[("mappo", "gp")]
    assert gp["success_mean"] == pytest.approx(0.4)
    assert (gp["success_min"], gp["success_max"]) == (0.3, 0.5)
    assert gp["success_each"] == "0.40 0.50 0.30" and gp["contacts_total"] == 3
    assert gp["captured_mean"] == pytest.approx(0.9)
    assert "| mappo | gp | 3 | 40 % [30, 50] |" in markdown(rows)
    out = tmp_path / "across.csv"
    assert main([*(str(tmp_path / f"seed-{s}") for s in range(3)), "--out", str(out)]) == 0
    assert len(list(csv.DictReader(out.open()))) == 2


def test_bad_folders_are_named(tmp_path, capsys):
    _summary(tmp_path / "a", [_row("mappo", "gp", 0.5, 90)])
    with pytest.raises(ValueError, match="at least two"):
        across_seeds([tmp_path / "a"])
    assert main([str(tmp_path / "a"), str(tmp_path / "missing")]) == 2
    assert "missing/summary.csv does not exist" in capsys.readouterr().err
