"""benchmarks/controller_step.py: the per-evader loop and its --against comparison run.

A few steps only (``--quick``); the figures come from full runs (docs/performance.md).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "benchmarks" / "controller_step.py"


def _run(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy"}
    return subprocess.run(
        [sys.executable, str(SCRIPT), *args],
        check=False,
        capture_output=True,
        text=True,
        timeout=300,
        cwd=cwd,
        env=env,
    )


def test_against_another_checkout_times_each_evader_in_turns(tmp_path):
    proc = _run(
        "--quick", "--against", str(ROOT), "--rounds", "1", "--evaders", "mcp,gp", cwd=tmp_path
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = proc.stdout
    assert out.count("round 1:") == 2  # both checkouts, one round
    rows = [line.split() for line in out.splitlines()]
    summary = {r[0]: r for r in rows if r and r[0] in ("mcp", "gp") and r[-1][-1].isdigit()}
    assert set(summary) == {"mcp", "gp"}
    for r in summary.values():  # loop [us] and x real time of each checkout, then the ratio
        assert r[1].endswith("us") and r[3].endswith("us") and r[5].endswith("x")
        assert float(r[1][:-2]) > 0 and float(r[3][:-2]) > 0


def test_against_a_path_that_is_no_checkout_is_refused(tmp_path):
    proc = _run("--quick", "--against", str(tmp_path / "nowhere"), cwd=tmp_path)
    assert proc.returncode != 0
    assert "nowhere" in proc.stderr and "not a checkout" in proc.stderr


def test_against_another_checkout_at_eight_pursuers_and_two_evaders(tmp_path):
    proc = _run(
        "--quick", "--against", str(ROOT), "--rounds", "1", "--evaders", "gp", "--team", "8,2",
        cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = proc.stdout
    assert out.count("round 1:") == 2 and out.count("(n=8, m=2)") == 2
    rows = [line.split() for line in out.splitlines()]
    per_round = [r for r in rows if r and r[0] == "gp" and r[2] == "nanus"]  # env-timed evaders
    summary = [r for r in rows if r and r[0] == "gp" and r[2].endswith("x")]
    assert len(per_round) == 2 and len(summary) == 1
    assert float(summary[0][1][:-2]) > 0 and float(summary[0][3][:-2]) > 0


def test_a_bad_team_is_refused(tmp_path):
    for bad in ("8", "8,x", "0,2"):
        proc = _run("--quick", "--against", str(ROOT), "--team", bad, cwd=tmp_path)
        assert proc.returncode != 0 and "--team" in proc.stderr, bad
