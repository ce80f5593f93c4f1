import csv
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from eval.cli import main
from eval.grid import COLUMNS, Grid, GridMismatchError, available, run_grid
from eval.summary import SUMMARY_COLUMNS, summarise, wilson_interval
from tests.conftest import sigint_default

TINY = ["--scenario", "open", "--methods", "becbvc,direct,maddpg",
        "--evaders", "gp,random",
        "--trials", "3", "--max-time", "40", "--workers", "2", "--quiet"]  # fmt: skip


def _read(path):
    with Path(path).open(newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize(
    ("k", "n", "lo", "hi"),
    [
        (0, 10, 0.0, 0.27753),  # textbook Wilson values (z = 1.96)
        (10, 10, 0.72247, 1.0),
        (5, 10, 0.23659, 0.76341),
        (19, 20, 0.76389, 0.99111),
        (81, 263, 0.25529, 0.36621),  # worked by hand: centre 0.31075, half 0.05546
    ],
)
def test_wilson_interval_known_values(k, n, lo, hi):
    got = wilson_interval(k, n)
    assert got == pytest.approx((lo, hi), abs=1e-4)


def test_wilson_interval_empty():
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


def test_tiny_grid_through_the_cli(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("PURSUIT_CHECKPOINTS", str(tmp_path / "none"))  # maddpg: unavailable
    assert not available("maddpg")
    out = tmp_path / "run"
    assert main([*TINY, "--out", str(out)]) == 2 and not out.exists()  # refused up front
    assert "cannot run maddpg against gp" in capsys.readouterr().err
    assert main([*TINY, "--skip-unavailable", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "success rate" in printed and "becbvc" in printed
    rows = _read(out / "trials.csv")
    assert list(rows[0]) == COLUMNS
    assert len(rows) == 2 * 2 * 3  # an unavailable method is reported, not run
    assert {r["method"] for r in rows} == {"becbvc", "direct"}
    # the same seeds for every method
    seeds = {
        m: sorted((r["evader"], r["seed"]) for r in rows if r["method"] == m)
        for m in ("becbvc", "direct")
    }
    assert seeds["becbvc"] == seeds["direct"]
    summary = _read(out / "summary.csv")
    assert list(summary[0]) == SUMMARY_COLUMNS and len(summary) == 4
    report = (out / "report.md").read_text()
    assert "Unavailable" in report and "maddpg" in report
    pngs = sorted(out.glob("*.png"))
    assert len(pngs) >= 5
    assert all(p.stat().st_size > 5000 for p in pngs)
    for png in pngs:
        assert f"({png.name})" in report


def test_resume_after_interruption_gives_the_same_summary(tmp_path):
    grid = Grid(["becbvc"], ["gp", "mcp"], ["open"], [4], trials=4, env={"max_time": 40.0})
    full = tmp_path / "full"
    run_grid(grid, full, workers=1, progress=False)
    part = tmp_path / "part"
    run_grid(grid, part, workers=1, progress=False)
    lines = (part / "trials.csv").read_text().splitlines(keepends=True)
    (part / "trials.csv").write_text("".join(lines[:4]))  # as if stopped after 3 trials
    with pytest.raises(GridMismatchError, match="--resume"):
        run_grid(grid, part, workers=1, progress=False)
    rows = run_grid(grid, part, workers=2, resume=True, progress=False)
    assert len(rows) == 8
    a = [dict(r) for r in summarise(_read(full / "trials.csv"))]
    b = [dict(r) for r in summarise(rows)]
    assert a == b


def test_ctrl_c_keeps_finished_trials_and_resume_completes(tmp_path):
    out = tmp_path / "sig"
    cmd = [sys.executable, "-m", "eval.cli", "--scenario", "open", "--evaders", "mcp",
           "--trials", "12", "--workers", "1", "--quiet", "--out", str(out)]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    proc = subprocess.Popen(
        cmd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        preexec_fn=sigint_default,  # noqa: PLW1509 - signal() only
    )
    trials = out / "trials.csv"
    deadline = time.time() + 120
    while time.time() < deadline and (not trials.exists() or len(_read(trials)) < 2):
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    kept = _read(trials)
    assert proc.returncode == 130, err.decode()[-500:]
    assert 2 <= len(kept) < 12
    assert main(["--scenario", "open", "--evaders", "mcp", "--trials", "12", "--workers", "2",
                 "--quiet", "--no-figures", "--out", str(out), "--resume"]) == 0  # fmt: skip
    assert len(_read(trials)) == 12


def test_folder_with_another_grid_is_not_mixed(tmp_path):
    out = tmp_path / "x"
    run_grid(Grid(["becbvc"], ["gp"], ["open"], [4], trials=1, env={"max_time": 5.0}), out,
             workers=1, progress=False)  # fmt: skip
    other = Grid(["becbvc"], ["mcp"], ["open"], [4], trials=1, env={"max_time": 5.0})
    with pytest.raises(GridMismatchError, match="another grid"):
        run_grid(other, out, workers=1, progress=False, resume=True)
    run_grid(other, out, workers=1, progress=False, overwrite=True)
    assert {r["evader"] for r in _read(out / "trials.csv")} == {"mcp"}


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--methods", "becbvc,telepathy"], "unknown method.*telepathy.*valid"),
        (["--evaders", "gp,ghost"], "unknown evader.*ghost.*valid"),
        (["--scenario", "mars"], "unknown scenario.*mars.*valid"),
        (["--pursuers", "four"], "--pursuers must be integers"),
    ],
)
def test_bad_names_list_the_valid_ones(tmp_path, capsys, args, match):
    with pytest.raises(SystemExit):
        main([*args, "--out", str(tmp_path / "bad")])
    import re

    assert re.search(match, capsys.readouterr().err)


def test_human_evader_follows_the_keys():
    import pursuit_env
    from agents.human import HumanEvader

    held: set[str] = set()
    pol = HumanEvader(keys=lambda: held)
    env = pursuit_env.parallel_env(scenario="open", n_pursuers=1)
    env.reset(seed=0, options={"positions": [[0.0, 0.0], [10.0, 10.0]]})
    v = env.view("evader_0")
    assert np.allclose(pol.act(v), 0.0)
    held |= {"up", "right"}
    a = pol.act(v)
    assert a == pytest.approx([math.sqrt(0.5), math.sqrt(0.5)])
