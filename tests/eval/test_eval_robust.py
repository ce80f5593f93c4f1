"""Robustness of pursuit-eval's results files and output folder, and the escapable metric."""

import csv
import hashlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import pursuit_env
from eval import backends
from eval.cli import main
from eval.grid import (
    COLUMNS,
    Grid,
    TrialsFileError,
    TrialsWriter,
    drop_partial_line,
    read_trials,
    run_grid,
    run_trial,
)
from pursuit_env.metrics import straight_escape_exists
from pursuit_env.scenarios import MovingObstacle
from tests.conftest import sigint_default

GRID = Grid(["becbvc"], ["gp", "mcp"], ["open"], [3], trials=3, env={"max_time": 30.0})
ROOT = Path(__file__).resolve().parents[2]


def _read(path):
    with Path(path).open(newline="") as f:
        return list(csv.DictReader(f))


def _without_wall_time(rows):
    return sorted(tuple((k, v) for k, v in r.items() if k != "wall_time") for r in rows)


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """An uninterrupted run of GRID (workers=1)."""
    out = tmp_path_factory.mktemp("full") / "run"
    run_grid(GRID, out, workers=1, progress=False)
    return out


# --- A: a row cut off by a kill ------------------------------------------------------------


def test_row_cut_off_mid_write_is_dropped_and_resume_completes_the_grid(finished, tmp_path):
    part = tmp_path / "part"
    shutil.copytree(finished, part)
    trials = part / "trials.csv"
    lines = trials.read_bytes().splitlines(keepends=True)
    assert len(lines) == 1 + 6
    last = lines[3]
    # cut inside the 10th field: the trial's key (6 fields) and outcome are all there,
    # which an unchecked reader would count as a finished trial
    cut = [i for i, c in enumerate(last) if c == ord(",")][8] + 2
    trials.write_bytes(b"".join(lines[:3]) + last[:cut])
    with pytest.warns(UserWarning, match=r"trials\.csv: dropped a partial last line"):
        rows = run_grid(GRID, part, workers=2, resume=True, progress=False)
    data = trials.read_bytes()
    assert data.endswith(b"\n") and data.count(b"\n") == 1 + 6
    assert _without_wall_time(rows) == _without_wall_time(_read(finished / "trials.csv"))
    # the file stays resumable: a second --resume runs nothing and raises nothing
    again = run_grid(GRID, part, workers=1, resume=True, progress=False)
    assert len(again) == 6 and trials.read_bytes() == data


def test_resume_through_the_cli_after_a_cut_off_row(finished, tmp_path, capsys):
    part = tmp_path / "cli"
    shutil.copytree(finished, part)
    trials = part / "trials.csv"
    data = trials.read_bytes()
    trials.write_bytes(data[: len(data) - 40])  # the last row loses its end
    args = ["--scenario", "open", "--pursuers", "3", "--evaders", "gp,mcp", "--trials", "3",
            "--max-time", "30", "--workers", "1", "--quiet", "--no-figures", "--out", str(part)]  # fmt: skip
    with pytest.warns(UserWarning, match="partial last line"):
        assert main([*args, "--resume"]) == 0
    capsys.readouterr()
    assert _without_wall_time(_read(trials)) == _without_wall_time(_read(finished / "trials.csv"))


def _mutate(lines, how):
    """Break one line of a good trials.csv; returns the new lines and the bad line number."""
    lines = list(lines)
    row = lines[2].rstrip("\n").split(",")
    col = COLUMNS.index
    if how == "header":
        lines[0] = lines[0].replace("wall_time", "seconds")
        return lines, 1
    if how == "fields":
        lines[2] = ",".join(row[:-1]) + "\n"
    elif how == "int":
        row[col("steps")] = "many"
        lines[2] = ",".join(row) + "\n"
    elif how == "flag":
        row[col("success")] = "2"
        lines[2] = ",".join(row) + "\n"
    elif how == "float":
        row[col("capture_time")] = "soon"
        lines[2] = ",".join(row) + "\n"
    elif how == "outside":
        row[col("seed")] = "99"
        lines[2] = ",".join(row) + "\n"
    elif how == "duplicate":
        lines.append(lines[2])
        return lines, len(lines)
    elif how in CONTRADICTIONS:
        for k, v in CONTRADICTIONS[how][0].items():
            row[col(k)] = v
        lines[2] = ",".join(row) + "\n"
    return lines, 3


CONTRADICTIONS = {
    "escaped_but_success": (
        {"outcome": "escaped", "success": "1", "collisions": "0", "capture_time": "nan"},
        "success=1, outcome=escaped, collisions=0: success is 1 exactly when captured",
    ),
    "success_with_contacts": (
        {
            "outcome": "captured",
            "success": "1",
            "collisions": "2",
            "capture_time": "10.0",
            "evaders_captured": "1",
            "captured_fraction": "1.0",
        },
        "success=1, outcome=captured, collisions=2",
    ),
    "running": ({"outcome": "running"}, "outcome=running: not a finished trial's outcome"),
    "time_without_capture": (
        {"outcome": "timeout", "success": "0", "capture_time": "12.0"},
        "capture_time=12.0, outcome=timeout",
    ),
    "fraction": (
        {
            "n_evaders": "1",
            "evaders_captured": "0",
            "captured_fraction": "0.5",
            "outcome": "timeout",
            "success": "0",
            "capture_time": "nan",
        },
        "captured_fraction=0.5, evaders_captured=0, n_evaders=1",
    ),
    "more_caught_than_evaders": (
        {
            "n_evaders": "1",
            "evaders_captured": "2",
            "outcome": "timeout",
            "success": "0",
            "capture_time": "nan",
        },
        "evaders_captured=2, n_evaders=1",
    ),
    "negative_steps": ({"steps": "-4"}, "steps=-4: must be >= 0"),
}


@pytest.mark.parametrize(
    ("how", "match"),
    [
        ("header", "header .* is not"),
        ("fields", f"{len(COLUMNS) - 1} fields, expected {len(COLUMNS)}"),
        ("int", "steps must be an integer, got 'many'"),
        ("flag", "success must be 0 or 1, got '2'"),
        ("float", "capture_time must be a number, got 'soon'"),
        ("outside", "not one of this grid's trials"),
        ("duplicate", "is already on line 3"),
        *((how, rf"{re.escape(m)}.*contradicts itself") for how, (_, m) in CONTRADICTIONS.items()),
    ],
)
def test_resume_rejects_a_bad_row_naming_file_and_line(finished, tmp_path, how, match):
    out = tmp_path / how
    shutil.copytree(finished, out)
    trials = out / "trials.csv"
    lines, bad = _mutate(trials.read_text().splitlines(keepends=True), how)
    trials.write_text("".join(lines))
    before = trials.read_bytes()
    with pytest.raises(TrialsFileError, match=rf"{trials}:{bad}: .*{match}"):
        run_grid(GRID, out, workers=1, resume=True, progress=False)
    assert trials.read_bytes() == before  # left as it was


def test_a_bad_row_through_the_cli_is_one_line_and_exit_2(finished, tmp_path, capsys):
    out = tmp_path / "bad"
    shutil.copytree(finished, out)
    trials = out / "trials.csv"
    trials.write_text(trials.read_text().replace(",gp,", ",gq,", 1))
    args = ["--scenario", "open", "--pursuers", "3", "--evaders", "gp,mcp", "--trials", "3",
            "--max-time", "30", "--quiet", "--no-figures", "--out", str(out), "--resume"]  # fmt: skip
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"pursuit-eval: error: {trials}:2: ")


def test_an_escape_counted_as_a_success_would_change_the_summary(finished, tmp_path):
    """The reproducer: the contradictory row is refused, not counted."""
    out = tmp_path / "lie"
    shutil.copytree(finished, out)
    trials = out / "trials.csv"
    rows = _read(trials)
    k = next(i for i, r in enumerate(rows) if r["outcome"] != "captured")
    lines = trials.read_text().splitlines(keepends=True)
    row = lines[k + 1].rstrip("\n").split(",")
    row[COLUMNS.index("outcome")], row[COLUMNS.index("success")] = "escaped", "1"
    lines[k + 1] = ",".join(row) + "\n"
    trials.write_text("".join(lines))
    with pytest.raises(TrialsFileError, match=rf"{trials}:{k + 2}: success=1, outcome=escaped"):
        read_trials(trials)


def _resume_cli(out):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    args = ["--scenario", "open", "--pursuers", "3", "--evaders", "gp,mcp", "--trials", "3",
            "--max-time", "30", "--quiet", "--no-figures", "--out", str(out), "--resume"]  # fmt: skip
    return subprocess.run(
        [sys.executable, "-m", "eval.cli", *args],
        check=False, capture_output=True, text=True, env=env, timeout=120,
    )  # fmt: skip


@pytest.mark.parametrize("kind", ["random_bytes", "folder", "nul_bytes"])
def test_resume_of_an_unreadable_trials_csv_is_one_line_naming_the_file(finished, tmp_path, kind):
    out = tmp_path / kind
    shutil.copytree(finished, out)
    trials = out / "trials.csv"
    trials.unlink()
    if kind == "random_bytes":
        trials.write_bytes(np.random.default_rng(29).bytes(4096))
    elif kind == "nul_bytes":
        trials.write_bytes(b"method,evader\x00\xff\n" * 3)
    else:
        trials.mkdir()
    before = {p.name: (p.is_file() and p.read_bytes()) for p in out.iterdir()}
    r = _resume_cli(out)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"pursuit-eval: error: {trials}"), r.stderr
    assert "Traceback" not in r.stderr
    assert {p.name: (p.is_file() and p.read_bytes()) for p in out.iterdir()} == before
    with pytest.raises(TrialsFileError, match=re.escape(str(trials))):
        read_trials(trials)


def test_a_trials_csv_folder_is_refused_without_resume_too(finished, tmp_path, capsys):
    out = tmp_path / "dir"
    shutil.copytree(finished, out)
    (out / "trials.csv").unlink()
    (out / "trials.csv").mkdir()
    args = ["--scenario", "open", "--pursuers", "3", "--evaders", "gp,mcp", "--trials", "3",
            "--max-time", "30", "--quiet", "--no-figures", "--out", str(out), "--overwrite"]  # fmt: skip
    assert main(args) == 2
    _one_error_line(capsys, str(out / "trials.csv"), "is not a file")
    assert (out / "trials.csv").is_dir()


def test_writer_writes_whole_lines_with_one_write_each(tmp_path, monkeypatch):
    path = tmp_path / "trials.csv"
    calls = []
    real = os.write
    monkeypatch.setattr(os, "write", lambda fd, data: calls.append(bytes(data)) or real(fd, data))
    w = TrialsWriter(path)
    row = dict.fromkeys(COLUMNS, "x") | {"wall_time": 0.5, "seed": 3}
    w.write(row)
    w.write(row | {"seed": 4})
    w.close()
    assert len(calls) == 3 and all(c.endswith(b"\n") and c.count(b"\n") == 1 for c in calls)
    assert path.read_bytes() == b"".join(calls)


def test_writer_drops_a_partial_header(tmp_path):
    path = tmp_path / "trials.csv"
    path.write_text("method,evader,scen")  # killed while writing the header
    with pytest.warns(UserWarning, match="18 bytes"):
        TrialsWriter(path).close()
    assert path.read_text().splitlines() == [",".join(COLUMNS)]
    assert drop_partial_line(path) == 0 and read_trials(path) == []


# --- B: unusable --out folders, Ctrl-C ----------------------------------------------------

TINY = ["--scenario", "open", "--evaders", "mcp", "--trials", "1", "--max-time", "2",
        "--workers", "1", "--quiet", "--no-figures"]  # fmt: skip


def _one_error_line(capsys, *needles):
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("pursuit-eval: error: ")
    for n in needles:
        assert n in lines[0]
    return lines[0]


def test_out_is_a_file(tmp_path, capsys):
    f = tmp_path / "results.txt"
    f.write_text("mine")
    assert main([*TINY, "--out", str(f)]) == 2
    _one_error_line(capsys, str(f), "is a file, not a folder")
    assert f.read_text() == "mine"


def test_out_under_a_file(tmp_path, capsys):
    f = tmp_path / "results.txt"
    f.write_text("mine")
    assert main([*TINY, "--out", str(f / "run")]) == 2
    _one_error_line(capsys, str(f / "run"), "cannot create the output folder", "Not a directory")


def test_out_in_an_unwritable_folder(capsys):
    # The tests run as root, for whom chmod does not take write permission away. /proc is a
    # folder in which nobody, root included, can create a file (the kernel's procfs
    # answers ENOENT), so it is unwritable for every user.
    if os.access("/proc", os.F_OK) is False:
        pytest.skip("no /proc here")
    assert main([*TINY, "--out", "/proc"]) == 2
    _one_error_line(capsys, "cannot write into the output folder /proc")


def test_out_with_a_corrupt_grid_json(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "grid.json").write_text('{"methods": ["becbvc"], "evad')  # cut off
    assert main([*TINY, "--out", str(out), "--resume"]) == 2
    _one_error_line(capsys, str(out / "grid.json"), "not a readable grid definition")
    assert (out / "grid.json").read_text() == '{"methods": ["becbvc"], "evad'
    assert main([*TINY, "--out", str(out), "--overwrite"]) == 0  # --overwrite replaces it
    assert len(_read(out / "trials.csv")) == 1


def _worker_pid(spec):
    time.sleep(0.05)
    return {"pid": os.getpid(), "sigint": signal.getsignal(signal.SIGINT) == signal.SIG_IGN}


def test_pool_workers_ignore_sigint_only_the_driver_handles_it():
    # Python's own handler, as in a terminal (a job started with & inherits SIGINT ignored)
    saved = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        rows = []
        sent = set()

        def write(row):
            rows.append(row)
            if row["pid"] not in sent:  # Ctrl-C as a terminal sends it, to the worker itself
                sent.add(row["pid"])
                os.kill(row["pid"], signal.SIGINT)

        backends.run_process(_worker_pid, [{}] * 12, write, lambda k: None, workers=2)
        assert len(rows) == 12 and all(r["sigint"] for r in rows)
        assert len(sent) == 2 and os.getpid() not in sent
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # the driver's
    finally:
        signal.signal(signal.SIGINT, saved)


def test_ctrl_c_with_a_pool_no_worker_traceback_and_resume_completes(tmp_path):
    out = tmp_path / "sig"
    args = ["--scenario", "open", "--evaders", "mcp", "--trials", "14", "--workers", "2",
            "--quiet", "--no-figures", "--out", str(out)]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    # its own process group, as a shell gives a foreground job: Ctrl-C reaches every
    # process of the group, the workers too
    proc = subprocess.Popen([sys.executable, "-m", "eval.cli", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True, preexec_fn=sigint_default)  # noqa: PLW1509  # fmt: skip
    trials = out / "trials.csv"
    deadline = time.time() + 120
    while time.time() < deadline and (not trials.exists() or len(_read(trials)) < 2):
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGINT)
    t0 = time.time()
    _, err = proc.communicate(timeout=60)
    err = err.decode()
    assert proc.returncode == 130, err[-800:]
    assert time.time() - t0 < 20
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err[-800:]
    kept = read_trials(trials)  # whole, valid rows only
    assert 2 <= len(kept) < 14
    assert main([*args, "--resume"]) == 0
    rows = read_trials(trials)
    assert sorted(int(r["seed"]) for r in rows) == list(range(14))


# --- C: escapable with obstacles -----------------------------------------------------------


def _start(scenario, seed, n=None):
    kw = {"scenario": scenario} | ({"n_pursuers": n} if n else {})
    env = pursuit_env.parallel_env(**kw)
    env.reset(seed=seed)
    return env, env.view(env.possible_agents[0]).positions.copy()


def test_arena_walls_block_every_straight_escape():
    # The walls stand on the space limit: the evader's body meets them before its centre
    # leaves, so no straight run escapes, wherever the pursuers are.
    for seed in range(6):
        env, pos = _start("arena", seed)
        p = env.params
        sc = p.scenario
        args = (pos, p.speed, p.radius, p.capture_radius, p.space_limit)
        far = pos.copy()
        far[:-1] = [-100.0, -100.0]  # pursuers too far away to intercept anything
        assert straight_escape_exists(far, *args[1:])  # obstacles ignored: "escapable"
        assert not straight_escape_exists(far, *args[1:], obstacles=sc.static_parts())
        assert not straight_escape_exists(*args, obstacles=sc.static_parts())


def test_arena_grid_reports_no_escapable_configuration():
    g = Grid(["direct"], ["random"], ["arena"], [None], trials=3, env={"max_time": 0.5})
    rows = [run_trial(s) for s in g.specs()]
    assert [r["escapable"] for r in rows] == [0, 0, 0]


def test_an_obstacle_blocks_only_the_headings_it_covers():
    pos = np.array([[-50.0, -50.0], [0.0, 0.0]])  # one far pursuer, the evader at 0
    speed, radius = np.array([1.0, 1.0]), np.array([0.3, 0.3])
    limit = (-10.0, -10.0, 10.0, 10.0)
    box = lambda x0, y0, x1, y1: np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    ring = [box(-11, -11, 11, -9), box(-11, 9, 11, 11), box(-11, -9, -9, 9), box(9, -9, 11, 9)]
    assert straight_escape_exists(pos, speed, radius, 0.2, limit)
    assert not straight_escape_exists(pos, speed, radius, 0.2, limit, obstacles=ring)
    # a gap in the east wall, wide enough for the body (0.6 m): that heading escapes
    gap = [*ring[:3], box(9, -9, 11, -0.5), box(9, 0.5, 11, 9)]
    assert straight_escape_exists(pos, speed, radius, 0.2, limit, obstacles=gap)
    # a gap narrower than the body does not let it through
    slit = [*ring[:3], box(9, -9, 11, -0.25), box(9, 0.25, 11, 9)]
    assert not straight_escape_exists(pos, speed, radius, 0.2, limit, obstacles=slit)


def test_open_scene_unchanged_by_the_obstacle_argument():
    for seed in range(8):
        env, pos = _start("open", seed, n=3)
        p = env.params
        args = (pos, p.speed, p.radius, p.capture_radius, p.space_limit)
        assert not p.scenario.static_parts()
        assert straight_escape_exists(*args) == straight_escape_exists(
            *args, obstacles=p.scenario.static_parts(), moving_obstacles=()
        )


def test_a_moving_obstacle_blocks_where_it_is_when_the_evader_passes():
    pos = np.array([[-50.0, -50.0], [0.0, 0.0]])
    speed, radius = np.array([1.0, 1.0]), np.array([0.3, 0.3])
    limit = (-10.0, -10.0, 10.0, 10.0)
    box = lambda x0, y0, x1, y1: [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
    ring = [np.array(box(-11, -11, 11, -9)), np.array(box(-11, 9, 11, 11)),
            np.array(box(-11, -9, -9, 9)), np.array(box(9, -9, 11, -0.5)),
            np.array(box(9, 0.5, 11, 9))]  # fmt: skip
    # a door across the gap at x = 5 that moves up out of the way at 1 m/s from t = 0:
    # the evader (1 m/s) reaches x = 5 at t ~ 4.7 s, when the door is 4.7 m up: gone
    door = MovingObstacle.make(box(4.5, -1, 5.5, 1), path=(0.0, 8.0), speed=1.0)
    assert straight_escape_exists(pos, speed, radius, 0.2, limit, obstacles=ring,
                                  moving_obstacles=[door])  # fmt: skip
    # a slow door (0.1 m/s) is still in the way then
    slow = MovingObstacle.make(box(4.5, -1, 5.5, 1), path=(0.0, 8.0), speed=0.1)
    assert not straight_escape_exists(pos, speed, radius, 0.2, limit, obstacles=ring,
                                      moving_obstacles=[slow])  # fmt: skip
    # a door that comes down into the way, and back, in time to block
    late = MovingObstacle.make(box(4.5, 6, 5.5, 8), path=(0.0, -6.0), speed=1.25)
    assert not straight_escape_exists(pos, speed, radius, 0.2, limit, obstacles=ring,
                                      moving_obstacles=[late])  # fmt: skip


def test_users_are_told_what_ran(tmp_path, monkeypatch):
    """A requested cell that cannot run is refused up front (exit 2, nothing written) unless
    --skip-unavailable; the learned checkpoints are named in grid.json, report.md and the
    console; a resume with other checkpoints is refused."""
    base = ["--scenario", "two_obstacles", "--pursuers", "3", "--trials", "1", "--quiet",
            "--no-figures"]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PURSUIT_CHECKPOINTS": str(tmp_path / "none")}
    out = tmp_path / "refused"
    r = subprocess.run([sys.executable, "-m", "eval.cli", *base, "--methods", "mappo,becbvc",
                        "--evaders", "gp", "--out", str(out)], env=env, capture_output=True,
                       text=True, timeout=300, check=False)  # fmt: skip
    assert r.returncode == 2 and not out.exists()
    assert r.stderr.count("\n") == 1 and "mappo against gp" in r.stderr
    assert "--skip-unavailable" in r.stderr
    out = tmp_path / "skipped"
    r = subprocess.run([sys.executable, "-m", "eval.cli", *base, "--methods", "mappo,becbvc",
                        "--evaders", "gp", "--skip-unavailable", "--out", str(out)], env=env,
                       capture_output=True, text=True, timeout=300, check=False)  # fmt: skip
    assert r.returncode == 0 and "skipping (unavailable): mappo against gp" in r.stderr
    assert {row["method"] for row in _read(out / "trials.csv")} == {"becbvc"}
    # the shipped checkpoints: named, hashed, kept
    env.pop("PURSUIT_CHECKPOINTS")
    out = tmp_path / "learned"
    r = subprocess.run([sys.executable, "-m", "eval.cli", *base, "--methods", "mappo",
                        "--evaders", "gp", "--out", str(out)], env=env, capture_output=True,
                       text=True, timeout=300, check=False)  # fmt: skip
    assert r.returncode == 0, r.stderr
    meta = json.loads((out / "grid.json").read_text())
    c = meta["checkpoints"]["mappo"]["gp"]
    assert hashlib.sha256(Path(c["path"]).read_bytes()).hexdigest() == c["sha256"]
    assert f"checkpoint: mappo against gp: {c['path']} (sha256 {c['sha256'][:16]})" in r.stdout
    assert c["sha256"] in (out / "report.md").read_text()
    meta["checkpoints"]["mappo"]["gp"]["sha256"] = "0" * 64  # as if run with another one
    (out / "grid.json").write_text(json.dumps(meta))
    r = subprocess.run([sys.executable, "-m", "eval.cli", *base, "--methods", "mappo",
                        "--evaders", "gp", "--resume", "--out", str(out)], env=env,
                       capture_output=True, text=True, timeout=300, check=False)  # fmt: skip
    assert r.returncode == 2 and "other checkpoints" in r.stderr
