"""The command-line tools refuse bad flags before they write anything.

Each refusal is one line on stderr naming the flag or value, exit code 2, and ``--out``
left as it was (not created, or its files unchanged). The reproducers run the console
scripts' modules in a subprocess; the generated family (every flag with each of its bad
values) calls ``main`` in this process.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TOOLS = {"pursuit-eval": "eval.cli", "pursuit-train": "training.cli", "pursuit-demo": "eval.demo"}


def _files(folder):
    """Every file under ``folder`` with its bytes (None when it does not exist)."""
    if not folder.exists():
        return None
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    """Scenario files that must be refused: broken TOML, NaN vertices in JSON."""
    d = tmp_path_factory.mktemp("scenes")
    (d / "broken.toml").write_text("spawn_box = [0, 0, 20\n")
    (d / "nan.json").write_text('{"obstacles": [{"vertices": [[0, 0], [NaN, 0], [1, 1]]}]}')
    (d / "tiny.toml").write_text(
        "spawn_box = [0, 0, 0.1, 0.1]\npursuer_spawn = [0, 0, 10, 20]\n"
        "evader_spawn = [10, 0, 20, 20]\nspace_limit = [-20, -20, 40, 40]\n"
    )
    return d


def _run(tool, args, cwd):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        [sys.executable, "-m", TOOLS[tool], *args],
        check=False,
        capture_output=True,
        text=True,
        cwd=cwd,
        env=env,
        timeout=120,
    )


def _check_refusal(tool, stderr, needle):
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith(f"{tool}"), lines[0]
    assert ": error: " in lines[0], lines[0]
    assert needle in lines[0], (needle, lines[0])


EVAL_CASES = [
    (["--pursuers", "0"], "n_pursuers must be an integer >= 1, got 0"),
    (["--pursuers", "-3"], "n_pursuers must be an integer >= 1, got -3"),
    (["--pursuers", "100000"], "MAX_PURSUERS"),
    (["--pursuers", "600"], "the largest n_pursuers that fits is"),
    (["--pursuers", "3,3"], "more than once"),
    (["--pursuers", ""], "--pursuers) is empty"),
    (["--max-time", "nan"], "max_time must be finite"),
    (["--max-time", "-1"], "max_time must be finite and > 0, got -1.0"),
    (["--max-time", "inf"], "max_time must be finite"),
    (["--max-time", "0"], "max_time must be finite and > 0, got 0.0"),
    (["--max-time", "1e308"], "max_time must be <= 1e+09"),
    (["--seed", "-1"], "seed must be an int >= 0, got -1"),
    (["--evaders-count", "1000"], "n_evaders=1000 cannot fit"),
    (["--evaders-count", "500"], "the largest n_evaders that fits is"),
    (["--scenario", "{d}/broken.toml"], "not valid TOML"),
    (["--scenario", "{d}/nan.json"], "obstacles[0].vertices[1][0] must be finite"),
    (["--scenario", "{d}/tiny.toml"], "spawn_box=(0.0, 0.0, 0.1, 0.1) is too small"),
    (["--workers", "0"], "workers must be an integer >= 1, got 0"),
    (["--workers", "-2"], "workers must be an integer >= 1, got -2"),
    (["--methods", ""], "methods (--methods) is empty"),
    (["--evaders", ""], "evaders (--evaders) is empty"),
    (["--scenario", ""], "scenarios (--scenario) is empty"),
    (["--methods", "becbvc,becbvc"], "'becbvc' more than once"),
    (["--trials", "0"], "trials must be an integer >= 1, got 0"),
]


@pytest.mark.parametrize(("args", "needle"), EVAL_CASES, ids=[" ".join(a) for a, _ in EVAL_CASES])
def test_pursuit_eval_refuses_before_writing(tmp_path, scenes, args, needle):
    out = tmp_path / "results" / "x"
    args = [a.format(d=scenes) for a in args]
    base = ["--scenario", "open", "--trials", "1", "--quiet", "--out", str(out)]
    r = _run("pursuit-eval", [*base, *args], tmp_path)
    assert r.returncode == 2, r.stderr
    _check_refusal("pursuit-eval", r.stderr, needle)
    assert not out.exists() and not out.parent.exists()


def test_pursuit_eval_refusal_leaves_an_existing_out_as_it_was(tmp_path):
    out = tmp_path / "x"
    out.mkdir()
    (out / "grid.json").write_text(json.dumps({"mine": 1}))
    (out / "notes.txt").write_text("keep")
    before = _files(out)
    r = _run("pursuit-eval", ["--pursuers", "0", "--out", str(out), "--overwrite"], tmp_path)
    assert r.returncode == 2
    _check_refusal("pursuit-eval", r.stderr, "n_pursuers must be an integer >= 1")
    assert _files(out) == before


TRAIN_CASES = [
    (["--pursuers", "0"], "n_pursuers must be an integer >= 1, got 0"),
    (["--pursuers", "100000"], "MAX_PURSUERS"),
    (["--max-time", "nan"], "max_time must be finite"),
    (["--max-time", "1e308"], "max_time must be <= 1e+09"),
    (["--seed", "-1"], "seed must be an int >= 0, got -1"),
    (["--scenario", "{d}/broken.toml"], "not valid TOML"),
    (["--seeds", "0,0"], "--seeds must be distinct integers >= 0"),
    (["--seeds", "0,1", "--workers", "0"], "workers must be an integer >= 1, got 0"),
    (["--steps", "0"], "steps must be an integer >= 1, got 0"),
    (["--algo", "mappo", "--num-envs", "0"], "num_envs must be an integer >= 1, got 0"),
    (["--algo", "sb3", "--max-time", "-1"], "max_time must be finite and > 0, got -1.0"),
    (["--config", "{d}/broken.toml"], "broken.toml: not JSON"),
    (["--config", "{d}/missing.json"], "missing.json: no such file"),
    (["--config", "{d}/nan.json"], "nan.json: not JSON (NaN is not a JSON number)"),
]


@pytest.mark.parametrize(("args", "needle"), TRAIN_CASES, ids=[" ".join(a) for a, _ in TRAIN_CASES])
def test_pursuit_train_refuses_before_writing(tmp_path, scenes, args, needle):
    out = tmp_path / "runs" / "x"
    args = [a.format(d=scenes) for a in args]
    r = _run("pursuit-train", ["--out", str(out), "--quiet", *args], tmp_path)
    assert r.returncode == 2, r.stderr
    _check_refusal("pursuit-train", r.stderr, needle)
    assert not out.exists() and not out.parent.exists()


DEMO_CASES = [
    (["--pursuers", "0"], "n_pursuers must be an integer >= 1, got 0"),
    (["--max-time", "inf"], "max_time must be finite"),
    (["--seed", "-1"], "seed must be an int >= 0, got -1"),
    (["--scenario", "{d}/nan.json"], "must be finite, got nan"),
    (["--fps", "0"], "fps must be an integer >= 1, got 0"),
    (["--save", "{out}/a.png"], "--save must name a .gif or .mp4 file"),
    (["--checkpoint", "{d}/nan.json"], "nan.json is not a readable torch file"),
    (["--checkpoint", "{d}"], "is not a training folder"),
]


@pytest.mark.parametrize(("args", "needle"), DEMO_CASES, ids=[" ".join(a) for a, _ in DEMO_CASES])
def test_pursuit_demo_refuses_before_running(tmp_path, scenes, args, needle):
    out = tmp_path / "videos"
    args = [a.format(d=scenes, out=out) for a in args]
    if "--save" not in args:
        args += ["--save", str(out / "a.gif")]
    r = _run("pursuit-demo", args, tmp_path)
    assert r.returncode == 2, r.stderr
    _check_refusal("pursuit-demo", r.stderr, needle)
    assert not out.exists()


# --- the generated family: every flag with each of its bad values, in this process -------

BAD_INTS = ["0", "-1", "-3", "1.5", "x", "", "nan", "1e3"]
BAD_TIMES = ["nan", "-1", "inf", "-inf", "0", "1e308", "x", ""]
BAD_NAMES = ["", ",", "nope", "a,a"]
EVAL_FLAGS = {
    "--pursuers": [*BAD_INTS, "3,3", "100000"],
    "--max-time": BAD_TIMES,
    "--seed": ["-1", "-5", "1.5", "x", ""],
    "--evaders-count": [*BAD_INTS, "1000"],
    "--trials": BAD_INTS,
    "--workers": BAD_INTS,
    "--methods": [*BAD_NAMES, "becbvc,becbvc"],
    "--evaders": [*BAD_NAMES, "gp,gp"],
    "--scenario": [*BAD_NAMES, "open,open", "missing.toml"],
    "--capture-deadline": ["nan", "-1", "inf", "x"],
}


def eval_flag_cases():
    """(flag, bad value) for every flag of ``EVAL_FLAGS``."""
    return [(f, v) for f, values in EVAL_FLAGS.items() for v in values]


def _call(main, argv, capsys):
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    return code, capsys.readouterr().err


@pytest.mark.parametrize(("flag", "value"), eval_flag_cases())
def test_generated_bad_eval_flags(tmp_path, capsys, flag, value):
    from eval.cli import main

    out = tmp_path / "x"
    base = ["--scenario", "open", "--trials", "1", "--quiet", "--out", str(out)]
    code, err = _call(main, [*base, f"{flag}={value}"], capsys)
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pursuit-eval: error: "), err
    assert not out.exists()


TRAIN_FLAGS = {
    "--pursuers": [*BAD_INTS, "100000"],
    "--max-time": BAD_TIMES,
    "--seed": ["-1", "1.5", "x"],
    "--steps": ["0", "-1", "x"],
    "--eval-episodes": ["0", "-2"],
    "--eval-every": ["-1"],
    "--body-margin": ["nan", "-1", "inf"],
    "--hard-starts": ["-0.5", "2", "nan"],
    "--evader": ["", "nope"],
    "--scenario": ["", "nope", "missing.json"],
}


def train_flag_cases():
    """(flag, bad value) for every flag of ``TRAIN_FLAGS``."""
    return [(f, v) for f, values in TRAIN_FLAGS.items() for v in values]


@pytest.mark.parametrize(("flag", "value"), train_flag_cases())
def test_generated_bad_train_flags(tmp_path, capsys, flag, value):
    from training.cli import main

    out = tmp_path / "x"
    code, err = _call(main, ["--out", str(out), "--quiet", f"{flag}={value}"], capsys)
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pursuit-train --algo maddpg: error: "), err
    assert not out.exists()
