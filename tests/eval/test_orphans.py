"""No orphans: worker processes end when the process that started them is killed.

Each test starts a real parent in a subprocess, waits for its workers, SIGKILLs the
parent and checks that no worker is left a few seconds later (read from /proc).
"""

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")


def _stat(pid):
    """(state, ppid) of a live process, or None when it is gone (a zombie counts as gone)."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    state, ppid = text.rsplit(")", 1)[1].split()[:2]
    return None if state in ("Z", "X") else (state, int(ppid))


def _children(pid):
    """Pids of the live processes whose parent is ``pid``."""
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            st = _stat(int(d.name))
            if st is not None and st[1] == pid:
                out.append(int(d.name))
    return out


def _start(args):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen(
        [sys.executable, *args],
        cwd=ROOT,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def _wait_for_children(parent, count, timeout=90.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        kids = _children(parent.pid)
        if len(kids) >= count:
            return kids
        assert parent.poll() is None, "the parent ended before its workers started"
        time.sleep(0.1)
    pytest.fail(f"the parent did not start {count} workers in {timeout} s")


def _kill_and_check(parent, kids, within=5.0):
    os.kill(parent.pid, signal.SIGKILL)
    parent.wait(timeout=10)
    end = time.monotonic() + within
    while time.monotonic() < end:
        left = [k for k in kids if _stat(k) is not None]
        if not left:
            return
        time.sleep(0.1)
    for k in left:  # do not leave them to the next test
        os.kill(k, signal.SIGKILL)
    pytest.fail(f"workers {left} outlived their killed parent by {within} s")


def test_pursuit_eval_pool_workers_end_with_a_killed_parent(tmp_path):
    parent = _start(
        ["-m", "eval.cli", "--scenario", "open", "--evaders", "mcp", "--trials", "40",
         "--workers", "2", "--quiet", "--no-figures", "--out", str(tmp_path / "run")]
    )  # fmt: skip
    try:
        kids = _wait_for_children(parent, 2)
        time.sleep(1.0)  # the workers are running trials
        _kill_and_check(parent, kids)
    finally:
        if parent.poll() is None:
            parent.kill()


def test_pursuit_train_seed_workers_end_with_a_killed_parent(tmp_path):
    parent = _start(
        ["-m", "training.cli", "--seeds", "0,1", "--workers", "2", "--steps", "1000000",
         "--eval-every", "0", "--quiet", "--out", str(tmp_path / "runs")]
    )  # fmt: skip
    try:
        kids = _wait_for_children(parent, 2)
        time.sleep(1.0)
        _kill_and_check(parent, kids)
    finally:
        if parent.poll() is None:
            parent.kill()


CHILD = """
import multiprocessing, os, sys, time
from pursuit_env import lifetime
if sys.argv[1] == "poll":  # no prctl: the watching thread alone must end the child
    lifetime.set_parent_death_signal = lambda sig=None: False
def child(parent):
    lifetime.die_with_parent(parent, poll=0.2)
    time.sleep(120)
if __name__ == "__main__":
    ctx = multiprocessing.get_context("fork")
    ps = [ctx.Process(target=child, args=(os.getpid(),)) for _ in range(2)]
    for p in ps:
        p.start()
    time.sleep(120)
"""


@pytest.mark.parametrize("how", ["prctl", "poll"])
def test_die_with_parent_ends_the_worker(tmp_path, how):
    script = tmp_path / "parent.py"
    script.write_text(textwrap.dedent(CHILD))
    parent = _start([str(script), how])
    try:
        kids = _wait_for_children(parent, 2, timeout=30)
        time.sleep(0.5)  # die_with_parent has run
        _kill_and_check(parent, kids, within=3.0)
    finally:
        if parent.poll() is None:
            parent.kill()


def test_a_worker_whose_parent_is_already_gone_ends_at_once():
    script = textwrap.dedent(
        """
        import os, sys, time
        from pursuit_env.lifetime import die_with_parent
        die_with_parent(parent=os.getppid() + 10**6)  # not its parent: as if it had died
        time.sleep(30)
        """
    )
    r = subprocess.run(
        [sys.executable, "-c", script],
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        check=False,
        timeout=20,
    )
    assert r.returncode == -signal.SIGKILL


def test_poll_must_be_positive():
    from pursuit_env.lifetime import die_with_parent

    with pytest.raises(ValueError, match="poll must be a number of seconds > 0, got 0"):
        die_with_parent(poll=0)
