"""pursuit-eval --backend ray: the same results as the process pool, worker deaths retried."""

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from eval import backends
from eval.cli import main
from eval.grid import Grid, TrialsWriter, read_trials, row_key, run_grid, run_trial
from tests.conftest import sigint_default

GRID = Grid(["becbvc"], ["gp", "mcp"], ["open"], [3], trials=4, env={"max_time": 30.0})
ARGS = ["--scenario", "open", "--pursuers", "3", "--evaders", "gp,mcp", "--trials", "4",
        "--max-time", "30", "--quiet", "--no-figures"]  # fmt: skip


def _without_wall_time(rows):
    return sorted(tuple((k, str(v)) for k, v in r.items() if k != "wall_time") for r in rows)


# --- without Ray (fast suite) ---------------------------------------------------------------


def test_ray_backend_without_ray_says_how_to_install(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    assert main([*ARGS, "--backend", "ray", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'pip install -e ".[ray]"' in err[0]
    assert not (tmp_path / "r").exists()  # nothing started, nothing written
    with pytest.raises(ImportError, match=r"pip install -e \"\.\[ray\]\""):
        run_grid(GRID, tmp_path / "g", backend="ray", progress=False)


def test_backend_options_are_checked(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main([*ARGS, "--address", "10.0.0.1:6379", "--out", str(tmp_path / "a")])
    assert "--address and --batch need --backend ray" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main([*ARGS, "--backend", "slurm", "--out", str(tmp_path / "a")])
    assert "invalid choice: 'slurm'" in capsys.readouterr().err
    with pytest.raises(ValueError, match="unknown backend 'slurm'"):
        run_grid(GRID, tmp_path / "b", backend="slurm", progress=False)


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.full
def test_batch_below_one_is_refused(local_ray):
    with pytest.raises(ValueError, match="batch must be >= 1 trial per task, got 0"):
        backends.run_ray(run_trial, GRID.specs(), print, print, batch=0)


def test_an_unreachable_cluster_address_is_an_error_at_once():
    port = _free_port()  # closed again: nothing listens there
    with pytest.raises(
        backends.BackendError, match=f"cannot reach a Ray cluster at 127.0.0.1:{port}"
    ):
        backends.check_reachable(f"127.0.0.1:{port}", timeout=2.0)
    with pytest.raises(backends.BackendError, match="--address must be HOST:PORT"):
        backends.check_reachable("headnode")
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen()
        backends.check_reachable(f"127.0.0.1:{server.getsockname()[1]}", timeout=2.0)
        backends.check_reachable(f"ray://127.0.0.1:{server.getsockname()[1]}", timeout=2.0)


@pytest.mark.full
def test_unreachable_address_through_the_cli_is_one_line_and_exit_2(tmp_path):
    pytest.importorskip("ray")
    port = _free_port()
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    # a fresh process: this one may have a Ray running already (which run_ray would join)
    r = subprocess.run([sys.executable, "-m", "eval.cli", *ARGS, "--backend", "ray",
                        "--address", f"127.0.0.1:{port}", "--out", str(tmp_path / "r")],
                       env=env, capture_output=True, text=True, timeout=120, check=False)  # fmt: skip
    assert r.returncode == 2, r.stderr[-1000:]
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("pursuit-eval: error: cannot reach a Ray cluster")


@pytest.mark.parametrize(
    ("n", "cpus", "want"),
    [(1, 2, 1), (40, 2, 1), (64, 2, 2), (100, 2, 3), (1000, 2, 4), (1000, 64, 1)],
)
def test_default_batch_is_one_unless_there_are_many_tasks_per_cpu(n, cpus, want):
    assert backends.default_batch(n, cpus) == want


# --- with a local Ray (full suite) -----------------------------------------------------------


@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip("ray")
    ray.init(address="local", num_cpus=2, include_dashboard=False, logging_level="warning")
    yield ray
    ray.shutdown()


@pytest.mark.full
def test_same_summary_csv_on_both_backends(local_ray, tmp_path, capsys):
    assert main([*ARGS, "--workers", "2", "--out", str(tmp_path / "process")]) == 0
    assert main([*ARGS, "--backend", "ray", "--out", str(tmp_path / "ray")]) == 0
    assert main([*ARGS, "--backend", "ray", "--batch", "3", "--out", str(tmp_path / "b3")]) == 0
    want = (tmp_path / "process" / "summary.csv").read_text()
    assert want.count("\n") == 1 + 2
    assert (tmp_path / "ray" / "summary.csv").read_text() == want
    assert (tmp_path / "b3" / "summary.csv").read_text() == want
    rows = _without_wall_time(read_trials(tmp_path / "process" / "trials.csv"))
    assert _without_wall_time(read_trials(tmp_path / "ray" / "trials.csv")) == rows


@pytest.mark.full
@pytest.mark.parametrize("batch", [1, 3])
def test_a_killed_ray_worker_loses_no_trial_and_duplicates_none(local_ray, tmp_path, batch):
    marker = tmp_path / "killed"
    victim = 5  # the trial whose worker dies, once

    def trial_killing_its_worker_once(spec):  # a closure: Ray ships it by value
        if spec["seed"] == victim and spec["evader"] == "gp" and not marker.exists():
            marker.touch()
            os._exit(1)  # the worker process dies mid-trial, as in a crash
        return run_trial(spec)

    grid = Grid(["becbvc"], ["gp", "mcp"], ["open"], [3], trials=6, env={"max_time": 30.0})
    specs = grid.specs()
    path = tmp_path / "trials.csv"
    writer = TrialsWriter(path)
    finished = []
    try:
        backends.run_ray(trial_killing_its_worker_once, specs, writer.write, finished.append,
                         batch=batch, key=row_key)  # fmt: skip
    finally:
        writer.close()
    assert marker.exists()  # the worker really died
    keys = {row_key({**s, "n_pursuers": 3}) for s in specs}
    rows = read_trials(path, keys)  # raises on a duplicate or a stranger
    assert {row_key(r) for r in rows} == keys and len(rows) == len(specs)
    assert sum(finished) == len(specs)  # the progress bar counted each trial once
    expected = [run_trial(s) for s in specs if s["seed"] in (victim - 1, victim)]
    got = [r for r in rows if int(r["seed"]) in (victim - 1, victim)]
    assert _without_wall_time(got) == _without_wall_time(expected)


@pytest.mark.full
def test_interrupted_ray_run_keeps_its_rows_and_resume_completes(local_ray, tmp_path):
    done = []

    def stop_after_three(row):
        done.append(row)
        if len(done) == 3:
            raise KeyboardInterrupt  # as Ctrl-C in the driver

    out = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        run_grid(GRID, out, backend="ray", batch=1, progress=False, on_row=stop_after_three)
    kept = read_trials(out / "trials.csv")
    assert len(kept) == 3
    rows = run_grid(GRID, out, backend="ray", resume=True, progress=False)
    assert len(rows) == 8 and rows[:3] == kept
    process = run_grid(GRID, tmp_path / "process", workers=2, progress=False)
    assert _without_wall_time(rows) == _without_wall_time(process)


@pytest.mark.full
def test_ctrl_c_on_a_ray_run_exits_130_and_resume_completes(tmp_path):
    pytest.importorskip("ray")
    out = tmp_path / "sig"
    args = ["--scenario", "open", "--evaders", "mcp", "--trials", "20", "--backend", "ray",
            "--workers", "2", "--batch", "1", "--quiet", "--no-figures", "--out", str(out)]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    proc = subprocess.Popen([sys.executable, "-m", "eval.cli", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True, preexec_fn=sigint_default)  # noqa: PLW1509  # fmt: skip
    trials = out / "trials.csv"
    deadline = time.time() + 180
    while time.time() < deadline and (not trials.exists() or len(read_trials(trials)) < 2):
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C: the whole foreground group
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err.decode()[-1500:]
    kept = read_trials(trials)
    assert 2 <= len(kept) < 20
    r = subprocess.run([sys.executable, "-m", "eval.cli", *args, "--resume"], env=env,
                       capture_output=True, timeout=300, check=False)  # fmt: skip
    assert r.returncode == 0, r.stderr.decode()[-1500:]
    assert sorted(int(x["seed"]) for x in read_trials(trials)) == list(range(20))


@pytest.mark.full
def test_paper_experiments_on_ray_give_the_process_pool_summary(tmp_path):
    pytest.importorskip("ray")
    from eval.paper import run_paper

    kw = {"only": ["fig13"], "progress": False}
    run_paper(tmp_path / "process", workers=2, **kw)
    run_paper(tmp_path / "ray", workers=2, backend="ray", **kw)
    a = (tmp_path / "process" / "fig13" / "summary.csv").read_text()
    b = (tmp_path / "ray" / "fig13" / "summary.csv").read_text()
    assert a == b and a.count("\n") == 5  # header + one row per evader


def test_the_local_pool_spawns_its_workers_while_ray_runs_here(monkeypatch):
    """Forking a process with live gRPC threads (a Ray driver) crashed the child."""
    import multiprocessing
    import sys
    import types

    fake = types.ModuleType("ray")
    fake.is_initialized = lambda: True
    monkeypatch.setitem(sys.modules, "ray", fake)
    assert backends.pool_context().get_start_method() == "spawn"
    default = multiprocessing.get_context().get_start_method()
    fake.is_initialized = lambda: False
    assert backends.pool_context().get_start_method() == default
    monkeypatch.delitem(sys.modules, "ray")
    assert backends.pool_context().get_start_method() == default
