"""Where the trials of a grid run: a local process pool, or Ray tasks on a cluster.

Both take the trial function and stream its rows back to the driver, which alone writes
them (``write``), one as each trial finishes; ``advance(k)`` is told of every k finished
trials (the progress bar). An interrupt (Ctrl-C) stops the workers and propagates, what
was written stays.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import signal
import socket
import sys
from collections import deque
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any

from pursuit_env.lifetime import die_with_parent

Spec = dict[str, Any]
Row = dict[str, Any]

RAY_INSTALL = 'pip install -e ".[ray]"'
"""How to install the ``ray`` extra (from the repository root)."""

RAY_MAX_RETRIES = 3
"""Times Ray runs a task again whose worker died (a crash, a lost node); a trial that
raises is not retried, its error stops the grid as with the process pool."""


def _init_worker(parent: int) -> None:
    """Pool initializer: ignore Ctrl-C (the driver alone handles it), end with the driver.

    ``parent`` is the driver's pid (``pursuit_env.lifetime.die_with_parent``).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent(parent)


def pool_context() -> multiprocessing.context.BaseContext:
    """How the local pool starts its workers: the platform's default, unless Ray runs here.

    A live Ray driver holds gRPC threads, and a forked child inherits their locks
    mid-use (it crashed with SIGSEGV in gRPC's thread pool); then the workers are
    spawned instead (a fresh interpreter each, ~1 s to start).
    """
    ray = sys.modules.get("ray")
    if ray is not None and getattr(ray, "is_initialized", lambda: False)():
        return multiprocessing.get_context("spawn")
    return multiprocessing.get_context()


def run_process(
    fn: Callable[[Spec], Row],
    specs: Sequence[Spec],
    write: Callable[[Row], None],
    advance: Callable[[int], Any],
    workers: int,
) -> None:
    """Run ``fn`` on every spec in ``workers`` local processes (1: in this process).

    At most two trials per worker are queued at a time. On an interrupt or an error the
    queued trials are cancelled and the workers terminated (their running trials lost).
    """
    if workers <= 1:
        for s in specs:
            write(fn(s))
            advance(1)
        return
    before = {p.pid for p in multiprocessing.active_children()}
    pending: set[Future] = set()
    queue = deque(specs)
    ex = ProcessPoolExecutor(
        max_workers=workers,
        initializer=_init_worker,
        initargs=(os.getpid(),),
        mp_context=pool_context(),
    )
    try:
        while queue or pending:
            while queue and len(pending) < 2 * workers:
                pending.add(ex.submit(fn, queue.popleft()))
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                write(fut.result())
                advance(1)
    except BaseException:
        for fut in pending:
            fut.cancel()
        ex.shutdown(wait=False, cancel_futures=True)
        # the pool's workers ignore SIGINT and would finish their trials first: stop them
        for p in multiprocessing.active_children():
            if p.pid not in before:
                p.terminate()
        raise
    ex.shutdown(wait=True)


class BackendError(RuntimeError):
    """A backend that cannot run here: a Ray cluster that cannot be reached."""


def check_reachable(address: str, timeout: float = 5.0) -> None:
    """Raise BackendError unless something listens at a Ray ``address`` (``host:port``).

    Ray itself would retry a dead address for minutes; ``auto`` (a cluster that
    ``ray start`` made on this machine) is left to Ray, which says at once if there is none.

    Args:
        address: ``host:port``, optionally ``ray://host:port``, or ``auto``.
        timeout: Seconds to wait for the connection.
    """
    if address == "auto":
        return
    hostport = address.split("://", 1)[-1].rstrip("/")
    host, sep, port = hostport.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise BackendError(
            f"--address must be HOST:PORT (as `ray start --head` prints), got {address!r}"
        )
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as exc:
        raise BackendError(
            f"cannot reach a Ray cluster at {address} ({exc.strerror or exc}); "
            "start it with `ray start --head` there, or leave out --address for a local Ray"
        ) from None


def require_ray() -> Any:
    """The ``ray`` module; ImportError saying how to install it if it is missing."""
    try:
        import ray
    except ImportError:
        raise ImportError(
            f"--backend ray needs Ray, which is not installed: {RAY_INSTALL}"
        ) from None
    return ray


def _run_batch(fn: Callable[[Spec], Row], specs: list[Spec]) -> list[Row]:
    """One Ray task: the rows of a few trials, in order.

    The Ray worker running it ends when its own parent (the node's raylet) dies
    (``die_with_parent``), so a lost node or a killed local Ray leaves no worker behind.
    """
    die_with_parent()
    return [fn(s) for s in specs]


def default_batch(n_trials: int, cpus: int) -> int:
    """Trials per Ray task: 1, up to 4 when there are over 16 tasks per CPU even so.

    A task costs Ray a few ms, a trial 0.1-1 s: batching saves little, while the last
    tasks of a grid, when some CPUs are idle already, grow with the batch
    (docs/scaling.md has the measurements).
    """
    return max(1, min(4, n_trials // (16 * max(1, cpus))))


def run_ray(
    fn: Callable[[Spec], Row],
    specs: Sequence[Spec],
    write: Callable[[Row], None],
    advance: Callable[[int], Any],
    address: str | None = None,
    cpus: int | None = None,
    batch: int | None = None,
    key: Callable[[Row], Any] | None = None,
) -> None:
    """Run ``fn`` on every spec as Ray tasks of ``batch`` trials each.

    Joins the running Ray of this process, else the cluster at ``address`` (``auto``:
    the one ``ray start`` made on this machine), else starts a new local Ray with
    ``cpus`` CPUs (default: all cores). A Ray it joined or started, it leaves at the end
    (a local one stops). A task whose worker dies is run again (``RAY_MAX_RETRIES``); rows come back only
    from tasks that finished, and a row whose ``key`` was written already is dropped,
    so no trial is written twice. ``fn`` must be importable on the workers (a module
    function of this repository, installed there).

    Args:
        fn: The trial function, spec -> row.
        specs: The trials.
        write: Called with each row, in the driver.
        advance: Called with the number of trials of each finished task.
        address: A Ray cluster (``ray start --head`` prints it), or None.
        cpus: CPUs of a local Ray started here.
        batch: Trials per task (default: ``default_batch``).
        key: A row's identity, for the duplicate check (default: none).
    """
    ray = require_ray()
    started = False
    if not ray.is_initialized():
        kwargs: dict[str, Any] = {"logging_level": logging.WARNING}
        if address is None:
            # a new local Ray ("local": not one found through RAY_ADDRESS or `ray start`);
            # its workers inherit this process's environment and folder, so they import
            # this repository as the driver does
            kwargs.update(num_cpus=cpus, include_dashboard=False)
        else:
            check_reachable(address)
        try:
            ray.init(address=address or "local", **kwargs)
        except ConnectionError as exc:
            raise BackendError(f"cannot join the Ray cluster at {address}: {exc}") from None
        started = True
    try:
        n_cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))
        size = default_batch(len(specs), n_cpus) if batch is None else batch
        if size < 1:
            raise ValueError(f"batch must be >= 1 trial per task, got {size}")
        task = ray.remote(num_cpus=1, max_retries=RAY_MAX_RETRIES, retry_exceptions=False)(
            _run_batch
        )
        queue = deque(list(specs[i : i + size]) for i in range(0, len(specs), size))
        pending: dict[Any, int] = {}
        written: set[Any] = set()
        try:
            while queue or pending:
                while queue and len(pending) < 2 * n_cpus:
                    b = queue.popleft()
                    pending[task.remote(fn, b)] = len(b)
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    n = pending.pop(ref)
                    for row in ray.get(ref):
                        k = key(row) if key is not None else None
                        if k is not None and k in written:
                            continue
                        write(row)
                        if k is not None:
                            written.add(k)
                    advance(n)
        except BaseException:
            if not started:  # a Ray started here goes down with its tasks below
                for ref in pending:
                    ray.cancel(ref)
            raise
    finally:
        if started:
            ray.shutdown()
