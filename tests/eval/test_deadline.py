"""Success by a capture deadline (eval.deadline; ``pursuit-eval --capture-deadline``)."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from eval.cli import main
from eval.deadline import deadline_rows, meets, success_by_deadline


def _row(method, evader, success, t, seed=0):
    return {"method": method, "evader": evader, "scenario": "open", "n_pursuers": "4",
            "success": "1" if success else "0", "capture_time": str(t), "seed": str(seed)}  # fmt: skip


ROWS = [
    _row("a", "gp", True, 10.0),
    _row("a", "gp", True, 30.0),
    _row("a", "gp", False, 5.0),  # captured at 5 s after a contact: never a success
    _row("a", "gp", False, "nan"),
    _row("b", "gp", True, 20.0),
]


def test_the_curve_counts_successes_captured_by_each_deadline():
    curves = success_by_deadline(ROWS, [0.0, 9.9, 10.0, 29.0, 30.0, 1e9])
    assert np.array_equal(curves[("a", "gp")], [0.0, 0.0, 0.25, 0.25, 0.5, 0.5])
    assert np.array_equal(curves[("b", "gp")], [0.0, 0.0, 0.0, 1.0, 1.0, 1.0])
    assert meets(ROWS[0], 10.0) and not meets(ROWS[0], 9.99) and not meets(ROWS[2], 100.0)
    with pytest.raises(ValueError, match="deadlines"):
        success_by_deadline(ROWS, [-1.0])


def test_deadline_rows_and_bad_deadline():
    rows = {(r["method"], r["evader"]): r for r in deadline_rows(ROWS, 25.0)}
    assert rows[("a", "gp")]["met"] == 1 and rows[("a", "gp")]["trials"] == 4
    assert rows[("b", "gp")]["rate"] == 1.0
    for bad in (-1.0, float("inf"), float("nan")):
        with pytest.raises(ValueError, match="capture deadline"):
            deadline_rows(ROWS, bad)


def test_cli_writes_deadline_csv_that_follows_the_trials(tmp_path):
    out = tmp_path / "dl"
    args = ["--scenario", "open", "--methods", "direct", "--evaders", "gp", "--trials", "3",
            "--quiet", "--no-figures", "--out", str(out)]  # fmt: skip
    assert main([*args, "--capture-deadline", "1e6"]) == 0
    trials = list(csv.DictReader((out / "trials.csv").open()))
    dl = list(csv.DictReader((out / "deadline.csv").open()))
    assert int(dl[0]["met"]) == sum(r["success"] == "1" for r in trials)  # T large: all wins
    assert main([*args, "--resume", "--capture-deadline", "0"]) == 0
    assert next(csv.DictReader((out / "deadline.csv").open()))["met"] == "0"
    with pytest.raises(SystemExit):
        main([*args, "--resume", "--capture-deadline", "-3"])
