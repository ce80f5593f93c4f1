"""``vector_env``, and its worlds split over processes: ``vector_env(num_envs, workers=W)``.

``num_envs`` worlds are cut into ``W`` contiguous shards (sizes as even as possible,
the first ones one larger). Shard 0 is an ordinary ``PursuitVectorEnv`` in the calling
process; shards 1 .. W-1 are each a ``PursuitVectorEnv`` in a worker process of their own
(a fresh ``python`` running ``pursuit_env.shards.serve`` over a socket pair with
``multiprocessing.connection``: nothing of the caller's main module is re-run, so no
``if __name__ == "__main__"`` guard is needed). A ``step`` sends every worker its rows of
the actions, steps shard 0 meanwhile, then joins the replies: on a 2-core machine with
``W = 2`` both cores step worlds (and the scripted side's decisions in them) at once.

The result is the unsplit env's, bit for bit: world k is seeded ``seed + k`` and steps
alone (the engine's rules are per world), so shard j, holding worlds ``o_j .. o_j + n_j - 1``,
is reset with seed ``seed + o_j``. Everything a ``PursuitVectorEnv`` returns is the
shards' rows concatenated in world order: ``obs``, rewards, flags, infos (with
``final_observation`` and ``final_state``), ``state()``, ``active``, ``done``,
``reset_infos``; ``view(k, agent)`` and ``render(k)`` ask the shard holding world k.

Bad actions are refused (ValueError naming the agent and the world) before any shard
moves. An error inside a worker is raised here with its type and message (and the
worker's traceback as its cause). Policy objects given as ``evader_policy`` /
``pursuer_policy`` are pickled to the workers (a registered name needs nothing); one
that cannot be pickled is refused naming the field. The workers ignore Ctrl-C (the
caller's process handles it) and end with ``close()``, or with the caller's process.
"""

from __future__ import annotations

import pickle
import signal
import socket
import subprocess
import sys
import traceback
import weakref
from multiprocessing.connection import Connection
from typing import Any

import numpy as np

from pursuit_env.checks import check_seed
from pursuit_env.vector import PursuitVectorEnv, check_actions, check_mask, check_steppable


def shard_sizes(num_envs: int, workers: int) -> list[int]:
    """The worlds of each shard: ``workers`` sizes as even as possible, summing to ``num_envs``."""
    base, extra = divmod(num_envs, workers)
    return [base + (j < extra) for j in range(workers)]


def serve(fd: int) -> None:
    """A worker process's life: on socket ``fd``, build its shard, then answer requests.

    It reads ``(num_envs, autoreset, kwargs)``, builds ``PursuitVectorEnv`` of them, and
    answers until ``close`` or the end of the connection. Ctrl-C is left to the caller.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    conn = Connection(fd)
    try:
        num_envs, autoreset, kwargs = conn.recv()
        env = PursuitVectorEnv(num_envs, autoreset=autoreset, **kwargs)
    except BaseException as exc:  # noqa: BLE001 - reported to the caller, who raises it
        conn.send(("error", _portable(exc), traceback.format_exc()))
        return
    conn.send(("ok", None))
    while True:
        try:
            cmd, args = conn.recv()
        except (EOFError, OSError):
            break
        if cmd == "close":
            env.close()
            conn.send(("ok", None))
            break
        try:
            conn.send(("ok", _HANDLERS[cmd](env, *args)))
        except BaseException as exc:  # noqa: BLE001 - reported to the caller, who raises it
            conn.send(("error", _portable(exc), traceback.format_exc()))


_WORKER = "import sys; from pursuit_env.shards import serve; serve(int(sys.argv[1]))"
"""A worker process's program (``python -c``): nothing of the caller's main module runs."""


def _portable(exc: BaseException) -> BaseException:
    """``exc`` if it survives pickling, else a RuntimeError with its type and message."""
    try:
        pickle.loads(pickle.dumps(exc))
    except Exception:  # noqa: BLE001 - any exception that does not travel
        return RuntimeError(f"{type(exc).__name__}: {exc}")
    return exc


def _do_reset(env: PursuitVectorEnv, seed: Any, options: Any, mask: Any) -> tuple:
    obs, infos = env.reset(seed=seed, options=options, mask=mask)
    return obs, infos, env.state(), env.active, env.done


def _do_step(env: PursuitVectorEnv, u: np.ndarray) -> tuple:
    agents = env.possible_agents
    res = env.step({a: u[i] for i, a in enumerate(agents)})
    return (*res, env.state(), env.active, env.done)


_HANDLERS = {
    "reset": _do_reset,
    "step": _do_step,
    "view": lambda env, k, agent: env.view(k, agent),
    "render": lambda env, k: env.render(k),
    "reset_infos": lambda env: env.reset_infos,
    "map": lambda env, fn, data: env.map_worlds(fn, data),
}


def _stop(procs: list[Any], conns: list[Any]) -> None:
    """End the workers (the finalizer of a ShardedVectorEnv and its ``close``)."""
    for conn in conns:
        try:
            conn.send(("close", ()))
        except (OSError, ValueError):
            pass
    for proc, conn in zip(procs, conns, strict=True):
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)
        conn.close()


class ShardedVectorEnv:
    """``num_envs`` worlds of ``PursuitVectorEnv`` stepped by ``workers`` processes (module doc)."""

    def __init__(self, num_envs: int, workers: int, autoreset: bool = True, **kwargs: Any) -> None:
        """Build shard 0 here and shards 1 .. ``workers`` - 1 in worker processes.

        ``workers``: an integer in ``[2, num_envs]``. Keywords are ``vector_env``'s.
        """
        if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)):
            raise TypeError(f"workers must be an integer >= 1, got {workers!r}")
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
            raise TypeError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if not 2 <= workers <= num_envs:
            raise ValueError(
                f"workers must be in [2, num_envs={num_envs}] for a split env, got {workers} "
                "(workers=1 is the plain vector env)"
            )
        for field in ("evader_policy", "pursuer_policy"):
            pol = kwargs.get(field)
            if pol is not None and not isinstance(pol, str):
                try:
                    pickle.dumps(pol)
                except Exception as exc:  # noqa: BLE001 - any failure to pickle
                    raise ValueError(
                        f"{field} {pol!r} cannot be sent to a worker process "
                        f"({type(exc).__name__}: {exc}); pass a registered name or workers=1"
                    ) from None
        sizes = shard_sizes(int(num_envs), int(workers))
        self._local = PursuitVectorEnv(sizes[0], autoreset=autoreset, **kwargs)
        self.offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
        """Shard j holds worlds ``offsets[j] .. offsets[j + 1] - 1``."""
        self.sizes = sizes
        self._procs: list[Any] = []
        self._conns: list[Any] = []
        self._closer = weakref.finalize(self, _stop, self._procs, self._conns)
        try:
            for n_j in sizes[1:]:
                here, there = socket.socketpair()
                fd = there.fileno()
                cmd = [sys.executable, "-c", _WORKER, str(fd)]
                proc = subprocess.Popen(cmd, pass_fds=(fd,))
                there.close()
                self._procs.append(proc)
                self._conns.append(Connection(here.detach()))
                self._conns[-1].send((n_j, autoreset, kwargs))
            for conn in self._conns:
                self._reply(conn)
        except BaseException:
            self.close()
            raise
        first = self._local
        self.num_envs = int(num_envs)
        self.workers = int(workers)
        self.config = first.config
        self.params = first.params
        self.possible_agents: list[str] = list(first.possible_agents)
        self.agents: list[str] = list(self.possible_agents)
        self.n_pursuers = first.n_pursuers
        self.state_space = first.state_space
        self.render_mode = first.render_mode
        self.autoreset = autoreset
        self.active = {a: np.ones(self.num_envs, bool) for a in self.possible_agents}
        """Agent -> ``(N,)`` bool: as ``PursuitVectorEnv.active``."""
        self.done = np.zeros(self.num_envs, bool)
        """``(N,)`` bool: as ``PursuitVectorEnv.done``."""
        self._state: list[np.ndarray] = []
        self._reset_done = False

    # ------------------------------------------------------------------ plumbing
    def _reply(self, conn: Any) -> Any:
        """The worker's answer on ``conn``, or its error raised here."""
        try:
            msg = conn.recv()
        except (EOFError, OSError) as exc:
            raise RuntimeError(f"a vector-env worker process ended unexpectedly ({exc})") from None
        if msg[0] == "error":
            raise msg[1] from RuntimeError(f"in the worker process:\n{msg[2]}")
        return msg[1]

    def _ask_all(self, cmd: str, per_shard: list[tuple]) -> list[Any]:
        """Send ``cmd`` with ``per_shard[j]`` to every worker, run shard 0 here, join replies."""
        for conn, args in zip(self._conns, per_shard[1:], strict=True):
            conn.send((cmd, args))
        first: Any = None
        error: BaseException | None = None
        try:
            first = _HANDLERS[cmd](self._local, *per_shard[0])
        except BaseException as exc:  # noqa: BLE001 - raised after the workers answered
            error = exc
        replies: list[Any] = []
        for conn in self._conns:  # collect every answer, so the pipes stay in step
            try:
                replies.append(self._reply(conn))
            except BaseException as exc:  # noqa: BLE001 - the first error is raised
                error = error or exc
        if error is not None:
            raise error
        return [first, *replies]

    def _shard_of(self, k: Any, name: str) -> tuple[int, int]:
        """(shard, row in the shard) of world ``k``; a ValueError naming ``name`` if no world."""
        if (
            isinstance(k, bool)
            or not isinstance(k, (int, np.integer))
            or not 0 <= k < self.num_envs
        ):
            raise ValueError(f"{name} must be an integer in [0, {self.num_envs}), got {k!r}")
        k = int(k)
        j = int(np.searchsorted(self.offsets, k, side="right") - 1)
        return j, int(k - self.offsets[j])

    def _ask_one(self, j: int, cmd: str, *args: Any) -> Any:
        if j == 0:
            return _HANDLERS[cmd](self._local, *args)
        self._conns[j - 1].send((cmd, args))
        return self._reply(self._conns[j - 1])

    # ------------------------------------------------------------------ spaces
    def observation_space(self, agent: str) -> Any:
        """The single-world observation space of ``agent``."""
        return self._local.observation_space(agent)

    def action_space(self, agent: str) -> Any:
        """The single-world action space of ``agent``: Box(-1, 1, (2,))."""
        return self._local.action_space(agent)

    # ------------------------------------------------------------------ episodes
    def reset(
        self, seed: int | None = None, options: dict | None = None, mask: Any = None
    ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """``PursuitVectorEnv.reset`` of all ``num_envs`` worlds (world k seeded ``seed + k``)."""
        m = check_mask(mask, self.num_envs, self._reset_done)
        seed = check_seed(seed)
        args = []
        for j in range(self.workers):
            lo, hi = self.offsets[j], self.offsets[j + 1]
            s = None if seed is None else int(seed) + int(lo)
            args.append((s, options, None if m is None else m[lo:hi]))
        parts = self._ask_all("reset", args)
        self._reset_done = True
        self._take([p[2:] for p in parts])
        return self._cat([p[0] for p in parts]), self._cat([p[1] for p in parts])

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """``PursuitVectorEnv.step``: bad input raises before any world moves."""
        check_steppable(self._reset_done, self.done)
        u = check_actions(actions, self.possible_agents, self.num_envs)
        args = [(u[:, lo:hi],) for lo, hi in zip(self.offsets[:-1], self.offsets[1:], strict=True)]
        parts = self._ask_all("step", args)
        self._take([p[5:] for p in parts])
        return tuple(self._cat([p[i] for p in parts]) for i in range(5))  # type: ignore[return-value]

    def _take(self, tails: list[tuple]) -> None:
        """Keep the shards' states, ``active`` and ``done`` of the last reset or step."""
        self._state = [t[0] for t in tails]
        for a in self.possible_agents:
            self.active[a][:] = np.concatenate([t[1][a] for t in tails])
        self.done[:] = np.concatenate([t[2] for t in tails])

    @staticmethod
    def _cat(parts: list[Any]) -> Any:
        """The shards' results joined in world order (dicts key by key, arrays on axis 0)."""
        if isinstance(parts[0], dict):
            return {key: ShardedVectorEnv._cat([p[key] for p in parts]) for key in parts[0]}
        return np.concatenate(parts)

    # ------------------------------------------------------------------ extras
    @property
    def reset_infos(self) -> dict[str, np.ndarray]:
        """The reset infos of each world's current episode (key -> ``(N,)`` array)."""
        return self._cat([self._ask_one(j, "reset_infos") for j in range(self.workers)])

    def view(self, k: int, agent: str) -> Any:
        """World ``k``'s AgentView of robot ``agent`` (a copy, from the shard holding it)."""
        j, row = self._shard_of(k, "k")
        return self._ask_one(j, "view", row, agent)

    def state(self) -> np.ndarray:
        """``(N, state_dim)`` float32: every world's ``state()``."""
        if not self._reset_done:
            raise RuntimeError("call reset() before state()")
        return np.concatenate(self._state)

    def map_worlds(self, fn: Any, data: list) -> list:
        """``PursuitVectorEnv.map_worlds``: each shard runs ``fn`` on its worlds at once."""
        if not self._reset_done:
            raise RuntimeError("call reset() before map_worlds()")
        if len(data) != self.num_envs:
            raise ValueError(
                f"data must hold one item per world ({self.num_envs}), got {len(data)}"
            )
        cuts = zip(self.offsets[:-1], self.offsets[1:], strict=True)
        parts = self._ask_all("map", [(fn, list(data[lo:hi])) for lo, hi in cuts])
        return [x for part in parts for x in part]

    def render(self, index: int = 0) -> np.ndarray | None:
        """Draw world ``index`` (an HxWx3 uint8 array with ``render_mode='rgb_array'``)."""
        j, row = self._shard_of(index, "index")
        return self._ask_one(j, "render", row)

    def close(self) -> None:
        """End the worker processes and release shard 0; safe to call more than once."""
        self._closer()
        self._local.close()


def vector_env(
    num_envs: int, autoreset: bool = True, workers: int = 1, **kwargs: Any
) -> PursuitVectorEnv | ShardedVectorEnv:
    """``num_envs`` worlds of ``parallel_env(**kwargs)`` stepped as one (see the module).

    ``autoreset``: reset ended worlds inside ``step`` (default) or wait for
    ``reset(mask=...)`` (see ``PursuitVectorEnv``). ``workers``: processes that step the
    worlds; 1 (default) steps them all here, ``W`` > 1 splits them into W shards, one
    here and one in each of W - 1 worker processes (``pursuit_env.shards``: the same
    results bit for bit, on W cores).
    """
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    if workers == 1:
        return PursuitVectorEnv(num_envs, autoreset=autoreset, **kwargs)
    return ShardedVectorEnv(num_envs, workers, autoreset=autoreset, **kwargs)


__all__ = ["ShardedVectorEnv", "serve", "shard_sizes", "vector_env"]
