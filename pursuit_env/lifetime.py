"""Worker processes end when the process that started them dies.

``die_with_parent()`` is called first thing in every worker the project starts: the
trial pool of ``pursuit-eval`` (``eval.backends``), each trial batch of its Ray backend,
and the seed pool of ``pursuit-train --seeds`` (``training.seeds``). Without it a SIGKILL
of the parent leaves the workers running, adopted by init. Two mechanisms, so that
neither a missing ``prctl`` nor a race at start-up leaves one behind:

* on Linux, ``prctl(PR_SET_PDEATHSIG, SIGKILL)``: the kernel kills the worker the moment
  its parent (the thread that forked it) exits;
* everywhere, a daemon thread that checks every ``poll`` seconds whether the parent is
  still the one the worker started with, and ends the worker if not. It also catches a
  parent that died before the ``prctl`` call.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import sys
import threading

PR_SET_PDEATHSIG = 1
"""``prctl`` option: the signal this process gets when its parent dies (linux/prctl.h)."""

_watching: set[int] = set()
"""Processes (by pid) whose parent-watching thread has started (one per process)."""


def set_parent_death_signal(sig: int = signal.SIGKILL) -> bool:
    """Ask the Linux kernel to send ``sig`` to this process when its parent dies.

    Returns:
        True if set; False where there is no ``prctl`` (not Linux) or it failed.
    """
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _watch(parent: int, poll: float) -> None:
    """Kill this process once its parent is no longer ``parent`` (checked every ``poll`` s)."""
    stop = threading.Event()
    while not stop.wait(poll):
        if os.getppid() != parent:
            os.kill(os.getpid(), signal.SIGKILL)


def die_with_parent(parent: int | None = None, poll: float = 1.0) -> None:
    """Make this (worker) process end when its parent process dies.

    Safe to call more than once (the watching thread starts once per process).

    Args:
        parent: The parent's pid as the parent saw it (``os.getpid()`` there, passed to
            the worker); None takes ``os.getppid()`` now. If the parent is already gone
            (the worker's parent is no longer ``parent``) the worker ends at once.
        poll: Seconds between the watching thread's checks of the parent (> 0).
    """
    if not poll > 0:
        raise ValueError(f"poll must be a number of seconds > 0, got {poll!r}")
    expected = os.getppid() if parent is None else int(parent)
    set_parent_death_signal(signal.SIGKILL)
    if os.getppid() != expected:  # died before the kernel was told: end now
        os.kill(os.getpid(), signal.SIGKILL)
    pid = os.getpid()
    if pid in _watching:
        return
    _watching.add(pid)
    t = threading.Thread(target=_watch, args=(expected, poll), name="die-with-parent", daemon=True)
    t.start()
