"""What one robot knows (AgentView) and its observation vector (encode).

Observation vector of agent i (float32) for n pursuers, m evaders and
K = ``n_obstacle_obs``; the same length for pursuers and evaders. With one evader
(m = 1) its length is ``6 + 4 n + 3 K``:

=================  =====================================================  ==========
slice              content                                                unit
=================  =====================================================  ==========
``[0:2]``          own velocity v_i                                       m/s
``[2:4]``          own acceleration a_i (zero for single integrators)     m/s^2
``[4:6]``          own position relative to the spawn box's centre        m
``[6:6+4n]``       for each other robot j, in a fixed order (a pursuer:   m, m/s
                   the evader first, then the other pursuers by index;
                   the evader: the pursuers by index): p_j - p_i (2),
                   v_j - v_i (2)
``[6+4n:]``        the K nearest obstacle parts (static or moving)        m, flag
                   within ``sensing_range``, nearest first: q - p_i (2)
                   for the part's point q nearest to p_i, then 1.0;
                   zeros where fewer than K are in range
=================  =====================================================  ==========

With m > 1 evaders every robot has R = n + m - 1 other-robot slots and a presence
flag for each, appended at the end; length ``6 + 4 R + 3 K + R``:

=====================  =================================================  ==========
slice                  content                                            unit
=====================  =================================================  ==========
``[0:6]``              own velocity, acceleration, position (as above)    m/s, m/s^2, m
``[6:6+4R]``           each other robot j in a fixed order (a pursuer:    m, m/s
                       the evaders by index, then the other pursuers by
                       index; an evader: the pursuers by index, then the
                       other evaders by index): p_j - p_i (2), v_j - v_i
                       (2); zeros for a robot no longer in play (a
                       captured or escaped evader)
``[6+4R:6+4R+3K]``     the K nearest obstacle parts (as above)            m, flag
``[6+4R+3K:]``         one flag per other-robot slot, in slot order: 1.0  flag
                       while that robot is in play, else 0.0
=====================  =================================================  ==========
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from pursuit_env import geometry
from pursuit_env.geometry import EdgeSet
from pursuit_env.memo import PartsMemo


def read_only(a: np.ndarray) -> np.ndarray:
    """A float copy of ``a`` that cannot be written (views share it safely)."""
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


class computed_once:
    """``functools.cached_property`` without its lock, for frozen views.

    The first access computes the value and stores it in the instance dict, where every
    later access finds it (a non-data descriptor). Python 3.11's cached_property takes a
    class-wide lock on every first access, which costs about a tenth of a step's view
    handling at 8 pursuers and 2 evaders; a view is read by one thread.
    """

    def __init__(self, func: Any) -> None:
        self.func = func
        self.attrname = func.__name__
        self.__doc__ = func.__doc__

    def __set_name__(self, owner: type, name: str) -> None:
        self.attrname = name

    def __get__(self, obj: Any, objtype: type | None = None) -> Any:
        if obj is None:
            return self
        value = self.func(obj)
        obj.__dict__[self.attrname] = value
        return value


@dataclass(frozen=True)
class AgentView:
    """Everything one robot knows at one step (arrays are read-only; m, m/s, s).

    The per-agent arrays hold the robots this robot knows of: the pursuers in order
    (rows ``0 .. n_pursuers - 1``), then the evaders (rows ``evader_indices``); with one
    evader and full knowledge, row ``evader_index`` (= ``n_pursuers``, the last) is it.
    """

    agent: str
    """This robot's agent name, e.g. ``"pursuer_0"``."""
    index: int
    """This robot's index into the per-agent arrays."""
    role: str
    """``"pursuer"`` or ``"evader"``."""
    dynamics: str
    """This robot's dynamics: ``"single"``, ``"double"`` or ``"triple"``."""
    agent_names: tuple[str, ...]
    """Names of the robots in the arrays' rows: pursuers first, then evaders."""
    positions: np.ndarray
    """``(N, 2)`` positions [m]."""
    velocities: np.ndarray
    """``(N, 2)`` velocities [m/s]."""
    accelerations: np.ndarray
    """``(N, 2)`` accelerations [m/s^2] (zero for single integrators)."""
    radii: np.ndarray
    """``(N,)`` body radii [m]."""
    speed_limits: np.ndarray
    """``(N,)`` speed limits [m/s]."""
    accel_limits: np.ndarray
    """``(N,)`` acceleration limits [m/s^2]."""
    jerk_limits: np.ndarray
    """``(N,)`` jerk limits [m/s^3]."""
    obstacles: tuple[np.ndarray, ...]
    """Convex parts (CCW ``(k, 2)``, m) of the static obstacles."""
    obstacle_ids: tuple[int, ...]
    """For each part in ``obstacles``, the index of the obstacle it belongs to."""
    moving_obstacles: tuple[np.ndarray, ...]
    """Current convex polygons of the moving obstacles [m]."""
    moving_velocities: np.ndarray
    """``(M, 2)`` current velocities of the moving obstacles [m/s]."""
    capture_radius: float
    """r_c [m]: capture when the bodies are within it."""
    time: float
    """Episode time [s]."""
    dt: float
    """Replanning step [s]."""
    space_limit: tuple[float, float, float, float] | None
    """The box the evader escapes by leaving [m], or None."""
    spawn_box: tuple[float, float, float, float]
    """The scenario's spawn box [m]."""
    sensing_range: float
    """Range [m] of the obstacle entries in the observation vector."""
    n_obstacle_obs: int
    """Number K of obstacle entries in the observation vector."""

    @computed_once  # a view is frozen: computed once
    def n_pursuers(self) -> int:
        """Number of pursuers in this view (rows ``0 .. n_pursuers - 1``)."""
        return roles(self.agent_names)[0]

    @computed_once  # a view is frozen: computed once
    def evader_indices(self) -> tuple[int, ...]:
        """Rows of the evaders in this view, by evader index (after the pursuers)."""
        return roles(self.agent_names)[1]

    @computed_once  # a view is frozen: computed once
    def n_evaders(self) -> int:
        """Number of evaders in this view."""
        return len(self.evader_indices)

    @computed_once  # a view is frozen: computed once
    def evader_index(self) -> int:
        """Row of the first evader in this view (the evader when there is one)."""
        return self.evader_indices[0] if self.evader_indices else len(self.agent_names)

    @property
    def position(self) -> np.ndarray:
        """This robot's position [m]."""
        return self.positions[self.index]

    @property
    def velocity(self) -> np.ndarray:
        """This robot's velocity [m/s]."""
        return self.velocities[self.index]

    @property
    def acceleration(self) -> np.ndarray:
        """This robot's acceleration [m/s^2]."""
        return self.accelerations[self.index]

    @computed_once  # a view is frozen: computed once
    def radius(self) -> float:
        """This robot's body radius [m]."""
        return float(self.radii[self.index])

    @computed_once  # a view is frozen: computed once
    def speed_limit(self) -> float:
        """This robot's speed limit [m/s]."""
        return float(self.speed_limits[self.index])

    @property
    def evader_position(self) -> np.ndarray:
        """The evader's position [m]."""
        return self.positions[self.evader_index]

    @property
    def evader_positions(self) -> np.ndarray:
        """``(n_evaders, 2)`` evader positions [m], by evader index."""
        return self.positions[self.n_pursuers : self.n_pursuers + self.n_evaders]

    @property
    def pursuer_positions(self) -> np.ndarray:
        """``(n, 2)`` pursuer positions [m]."""
        return self.positions[: self.n_pursuers]

    def all_obstacle_parts(self) -> tuple[np.ndarray, ...]:
        """Static parts followed by the current moving polygons [m]."""
        return self.obstacles + self.moving_obstacles


@functools.lru_cache(maxsize=256)
def roles(agent_names: tuple[str, ...]) -> tuple[int, tuple[int, ...]]:
    """``(number of pursuers, rows of the evaders)`` of a view's ``agent_names``.

    A view lists the robots its robot knows of: pursuers first, then evaders.
    """
    n = sum(1 for a in agent_names if a.startswith("pursuer_"))
    ev = tuple(i for i, a in enumerate(agent_names) if a.startswith("evader_"))
    return n, ev


_FIELDS = tuple(f.name for f in fields(AgentView))
_PLAIN = not hasattr(AgentView, "__post_init__") and "__slots__" not in AgentView.__dict__


def assemble_view(own: dict[str, Any], shared: dict[str, Any]) -> AgentView:
    """``AgentView(**own, **shared)``, built without the frozen dataclass ``__init__``.

    ``own`` and ``shared`` together must hold every field exactly once, in the field
    order (``own`` first): the instance dict is then the one ``__init__`` would write,
    for a fraction of its cost (it sets 23 attributes through ``object.__setattr__``).
    """
    if not _PLAIN:  # pragma: no cover - a future AgentView with checks or slots
        return AgentView(**own, **shared)
    v = object.__new__(AgentView)
    d = v.__dict__
    d.update(own)
    d.update(shared)
    return v


COMPUTED_ONCE = tuple(k for k, v in vars(AgentView).items() if isinstance(v, computed_once))
"""Names of ``AgentView``'s computed-once properties (their values live in the instance
dict once read)."""


def adopt_view(d: dict[str, Any]) -> AgentView:
    """An ``AgentView`` whose instance dict is ``d`` itself, built without ``__init__``.

    ``d`` must hold every field, and may hold computed-once values (``COMPUTED_ONCE``)
    that are right for these fields; the caller hands it over (no copy).
    """
    if not _PLAIN:  # pragma: no cover - a future AgentView with checks or slots
        extra = {k: d[k] for k in COMPUTED_ONCE if k in d}
        v = AgentView(**{f: d[f] for f in _FIELDS})
        v.__dict__.update(extra)
        return v
    v = object.__new__(AgentView)
    object.__setattr__(v, "__dict__", d)
    return v


OWN_SIZE = 6
"""Entries of the robot's own state: velocity (2), acceleration (2), position (2)."""
ROBOT_SIZE = 4
"""Entries per other robot: offset p_j - p_i (2), relative velocity v_j - v_i (2)."""
OBSTACLE_SIZE = 3
"""Entries per obstacle slot: offset q - p_i (2), presence flag (1)."""


def other_slots(n_pursuers: int, n_evaders: int = 1) -> int:
    """Other-robot slots R = n + m - 1 of an observation vector."""
    return n_pursuers + n_evaders - 1


def obs_size(n_pursuers: int, n_obstacle_obs: int, n_evaders: int = 1) -> int:
    """Length of the observation vector for n pursuers, K obstacle entries, m evaders."""
    r = other_slots(n_pursuers, n_evaders)
    flags = r if n_evaders > 1 else 0
    return OWN_SIZE + ROBOT_SIZE * r + OBSTACLE_SIZE * n_obstacle_obs + flags


def robot_entry(j: int) -> int:
    """Index of the j-th other robot's offset x [m]; its relative velocity follows at +2."""
    return OWN_SIZE + ROBOT_SIZE * j


def obstacle_entry(n_pursuers: int, j: int, n_evaders: int = 1) -> int:
    """Index of obstacle slot j's offset x [m]; its flag is at +2."""
    return OWN_SIZE + ROBOT_SIZE * other_slots(n_pursuers, n_evaders) + OBSTACLE_SIZE * j


def presence_entry(n_pursuers: int, n_obstacle_obs: int, n_evaders: int, j: int) -> int:
    """Index of the j-th other robot's presence flag (m > 1 only: m = 1 has none)."""
    if n_evaders < 2:
        raise ValueError(f"with n_evaders={n_evaders} the observation has no presence flags")
    return obstacle_entry(n_pursuers, n_obstacle_obs, n_evaders) + j


def obstacle_slots(obs_dim: int, n_pursuers: int, n_evaders: int = 1) -> int | None:
    """K such that ``obs_size(n_pursuers, K, n_evaders) == obs_dim``; None if none."""
    r = other_slots(n_pursuers, n_evaders)
    rest = obs_dim - OWN_SIZE - ROBOT_SIZE * r - (r if n_evaders > 1 else 0)
    return rest // OBSTACLE_SIZE if rest >= 0 and rest % OBSTACLE_SIZE == 0 else None


def other_order(n_pursuers: int, n_evaders: int = 1) -> np.ndarray:
    """``(n + m, n + m - 1)`` indices: row i lists the robots agent i observes, in obs order.

    A pursuer: the evaders by index, then the other pursuers; an evader: the pursuers,
    then the other evaders (rows ``0 .. n-1`` are pursuers, ``n .. n+m-1`` evaders).
    """
    n, m = n_pursuers, n_evaders
    ev = list(range(n, n + m))
    rows = [ev + [j for j in range(n) if j != i] for i in range(n)]
    rows += [list(range(n)) + [k for k in ev if k != e] for e in ev]
    return np.array(rows, dtype=np.intp).reshape(n + m, n + m - 1)


def mask_absent(
    obs: np.ndarray, rows: np.ndarray, order: np.ndarray, present: np.ndarray
) -> np.ndarray:
    """``encode_rows``'s vectors with absent robots zeroed and presence flags appended.

    The layout for m > 1 evaders (module docstring): each other-robot slot of a robot not
    in play (``present`` False, ``(N,)`` bool) becomes zeros, and one flag per slot
    (1.0 in play, 0.0 not) follows the obstacle entries.

    Args:
        obs: ``(A, 6 + 4 R + 3 K)`` float32 vectors from ``encode_rows``.
        rows: ``(A,)`` robot rows the vectors belong to.
        order: ``(N, R)`` the slot order (``other_order``).
        present: ``(N,)`` bool, which robots are in play.
    """
    seen = present[order[rows]]  # (A, R)
    r = order.shape[1]
    if not seen.all():
        obs = obs.copy()
        block = obs[:, OWN_SIZE : OWN_SIZE + ROBOT_SIZE * r]  # a view: written through
        block[np.repeat(~seen, ROBOT_SIZE, axis=1)] = 0.0
    return np.concatenate([obs, seen.astype(np.float32)], axis=1)


_ZERO = np.zeros(1)
_ZERO_ONE = np.array([0.0, 1.0])
"""``flat``'s tail for ``RowEncoder``: the 0 of ``_gather_index`` (at 6 N + 2), then a 1
(at 6 N + 3: presence flags are 1 - 0)."""


@functools.lru_cache(maxsize=64)
def _gather_index(
    rows_b: bytes, order_b: bytes, big_n: int, n: int, k: int
) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (g, h) with obs = flat[g] - flat[h] for everything but obstacles.

    ``flat`` is [positions, velocities, accelerations (each N x 2, row-major), centre
    (2), 0]: one gather and one subtraction build every row's vector.
    """
    pos, vel, acc = 0, 2 * big_n, 4 * big_n
    centre, zero = 6 * big_n, 6 * big_n + 2
    width = 6 + 4 * n + 3 * k
    rows = np.frombuffer(rows_b, dtype=np.intp)
    order = np.frombuffer(order_b, dtype=np.intp).reshape(big_n, n)[rows]  # (A, n)
    g = np.full((len(rows), width), zero, dtype=np.intp)
    h = np.full((len(rows), width), zero, dtype=np.intp)
    c = np.arange(2)
    own = 2 * rows[:, None] + c  # (A, 2): x, y of the agent's own row
    g[:, 0:2], g[:, 2:4] = vel + own, acc + own
    g[:, 4:6], h[:, 4:6] = pos + own, centre + c
    other = 2 * order[:, :, None] + c  # (A, n, 2)
    col = 6 + 4 * np.arange(n)[:, None] + c  # (n, 2): each other robot's offset columns
    g[:, col], h[:, col] = pos + other, pos + own[:, None, :]
    g[:, col + 2], h[:, col + 2] = vel + other, vel + own[:, None, :]
    g.setflags(write=False)
    h.setflags(write=False)
    return g, h


@functools.lru_cache(maxsize=64)
def _gather_stacked(rows_b: bytes, order_b: bytes, big_n: int, n: int, k: int) -> np.ndarray:
    """``_gather_index``'s g above h, ``(2 len(rows), width)``: one gather for both."""
    g, h = _gather_index(rows_b, order_b, big_n, n, k)
    gh = np.concatenate([g, h])
    gh.setflags(write=False)
    return gh


def encode_rows(
    rows: np.ndarray,
    positions: np.ndarray,
    velocities: np.ndarray,
    accelerations: np.ndarray,
    order: np.ndarray,
    centre: np.ndarray,
    obstacle_dist: np.ndarray,
    obstacle_near: np.ndarray,
    sensing_range: float,
    k: int,
) -> np.ndarray:
    """Observation vectors ``(len(rows), obs_size)`` of the agents in ``rows``.

    ``obstacle_dist`` ``(len(rows), P)`` [m] and ``obstacle_near`` ``(len(rows), P, 2)``
    [m] are the distances to, and nearest points of, every obstacle part for each row.
    This is the one implementation (``RowEncoder``); ``encode`` and the env both call it.
    """
    return RowEncoder(rows, order, len(positions), k)(
        positions, velocities, accelerations, centre, obstacle_dist, obstacle_near, sensing_range
    )


class RowEncoder:
    """``encode_rows`` for fixed ``rows``, ``order``, robot count and K, built once.

    The env's rows change only when an evader leaves: it keeps one encoder until then,
    and each call does the per-step work of ``encode_rows`` (the same operations, the
    same bits; ``encode_rows`` itself builds one and calls it).

    With ``present`` (the m > 1 layout), a call returns ``mask_absent`` of those vectors
    instead, in the same pass: the gather reads 0 - 0 for each entry of a robot not in
    play and 1 - 0 or 0 - 0 for each presence flag (the same float32 values: +0.0, 1.0).

    Args:
        rows: ``(A,)`` robot rows to encode.
        order: ``(N, R)`` the slot order (``other_order``).
        n_robots: N, the rows of the state arrays.
        k: K, the obstacle entries per vector.
        present: ``(N,)`` bool, which robots are in play (None: ``encode_rows``' layout).
    """

    def __init__(
        self,
        rows: np.ndarray,
        order: np.ndarray,
        n_robots: int,
        k: int,
        present: np.ndarray | None = None,
    ) -> None:
        """Index the gathers of ``rows`` (see the class docstring)."""
        self.rows_i = np.array(rows, dtype=np.intp)  # its own copy: the caller's may change
        self.rows_i.setflags(write=False)
        order_i = np.ascontiguousarray(order, dtype=np.intp)
        self.rows_b = self.rows_i.tobytes()
        self.n = r = order.shape[1]
        self.k = k
        gh = _gather_stacked(self.rows_b, order_i.tobytes(), n_robots, r, k)
        if present is not None:  # mask_absent in the gather (see the class docstring)
            a = len(self.rows_i)
            zero, one = 6 * n_robots + 2, 6 * n_robots + 3
            seen = np.asarray(present, dtype=bool)[order_i[self.rows_i]]  # (A, R)
            gh = gh.copy()
            block = gh[:, OWN_SIZE : OWN_SIZE + ROBOT_SIZE * r]  # a view: written through
            block[np.tile(np.repeat(~seen, ROBOT_SIZE, axis=1), (2, 1))] = zero
            flags = np.full((2 * a, r), zero, dtype=np.intp)
            flags[:a][seen] = one
            gh = np.concatenate([gh, flags], axis=1)
            gh.setflags(write=False)
        self.gh = gh
        self._c: tuple[Any, Any, Any] | None = None  # (ffi, gh, rows_i) as cffi pointers

    def __getstate__(self) -> dict:
        """The state for pickle and copy: without the C pointers (rebuilt on first use)."""
        return {**self.__dict__, "_c": None}

    def __call__(
        self,
        positions: np.ndarray,
        velocities: np.ndarray,
        accelerations: np.ndarray,
        centre: np.ndarray,
        obstacle_dist: np.ndarray,
        obstacle_near: np.ndarray,
        sensing_range: float,
    ) -> np.ndarray:
        """The ``(A, 6 + 4 R + 3 K)`` float32 vectors (``encode_rows``'s arguments) [m]."""
        a = len(self.rows_i)
        n, k, gh = self.n, self.k, self.gh
        flat = np.concatenate((positions, velocities, accelerations, centre, _ZERO_ONE), axis=None)
        n_parts = obstacle_dist.shape[1]
        kernel = geometry.KERNEL
        if kernel is not None and n_parts <= 512:  # compiled: the same operations and bits
            ffi, lib = kernel
            c = self._c
            if c is None or c[0] is not ffi:
                c = (
                    ffi,
                    ffi.from_buffer("intptr_t[]", gh),
                    ffi.from_buffer("intptr_t[]", self.rows_i),
                )
                self._c = c
            width = gh.shape[1]
            out = np.empty((a, width), dtype=np.float32)
            pos = np.ascontiguousarray(positions, dtype=np.float64)
            dist = np.ascontiguousarray(obstacle_dist, dtype=np.float64)
            near = np.ascontiguousarray(obstacle_near, dtype=np.float64)
            take = min(k, n_parts) if k > 0 else 0
            lib.pe_encode(
                ffi.from_buffer("double[]", flat), c[1], a, width, c[2],
                ffi.from_buffer("double[]", pos), ffi.from_buffer("double[]", dist),
                ffi.from_buffer("double[]", near), n_parts, take, float(sensing_range),
                6 + 4 * n, ffi.from_buffer("float[]", out),
            )  # fmt: skip
            return out
        return _encode_numpy(self.rows_i, self.rows_b, positions, flat, gh, n, obstacle_dist,
                             obstacle_near, sensing_range, k)  # fmt: skip


def _encode_numpy(
    rows_i: np.ndarray,
    rows_b: bytes,
    positions: np.ndarray,
    flat: np.ndarray,
    gh: np.ndarray,
    n: int,
    obstacle_dist: np.ndarray,
    obstacle_near: np.ndarray,
    sensing_range: float,
    k: int,
) -> np.ndarray:
    """``encode_rows`` in numpy (the reference of the compiled kernel)."""
    a = len(rows_i)
    n_parts = obstacle_dist.shape[1]
    both = flat.take(gh)  # one gather: the rows of flat[g], then those of flat[h]
    out = (both[:a] - both[a:]).astype(np.float32)
    if k > 0 and n_parts > 0:
        take = min(k, n_parts)
        starts, own = _obstacle_index(rows_b, take, n_parts)
        idx = np.argsort(obstacle_dist, axis=1, kind="stable")[:, :take]
        idx += starts  # flat index of each row's nearest parts
        flat_i = idx.reshape(-1)
        seen = obstacle_dist.reshape(-1).take(flat_i) <= sensing_range
        ob = np.empty((a * take, 3))
        xy = ob[:, 0:2]
        np.subtract(obstacle_near.reshape(-1, 2).take(flat_i, axis=0), positions.take(own), out=xy)
        xy *= seen[:, None]
        ob[:, 2] = seen
        out[:, 6 + 4 * n : 6 + 4 * n + 3 * take] = ob.reshape(a, 3 * take)
    return out


@functools.lru_cache(maxsize=64)
def _obstacle_index(rows_b: bytes, take: int, n_parts: int) -> tuple[np.ndarray, np.ndarray]:
    """``(a, 1)`` flat offsets of each row's parts and ``(a * take, 2)`` own-position cells.

    The second indexes ``positions`` (N x 2) at each obstacle entry's own robot row.
    """
    rows = np.frombuffer(rows_b, dtype=np.intp)
    starts = (np.arange(len(rows)) * n_parts)[:, None]
    own = np.repeat(2 * rows, take)[:, None] + np.arange(2)
    starts.setflags(write=False)
    own.setflags(write=False)
    return starts, own


_static_edges: PartsMemo[EdgeSet] = PartsMemo(EdgeSet, maxsize=32)
"""The packed edges of a view's static parts (every view of one env shares them)."""


def encode(
    view: AgentView, n_pursuers: int | None = None, n_evaders: int | None = None
) -> np.ndarray:
    """The observation vector of ``view``'s robot (see the module docstring table).

    ``n_pursuers`` and ``n_evaders`` fix the layout: the env's n and m. By default they
    are read from the view's ``agent_names`` (one more than the largest index of each
    role), which is the env's n and m while its highest-numbered robots are in play.
    Robots missing from the view are encoded as absent (zeros, flag 0; m > 1 only).
    """
    names = view.agent_names
    n_view, ev_rows = view.n_pursuers, view.evader_indices
    ids = [int(a.rsplit("_", 1)[1]) for a in names]
    n = max((ids[i] for i in range(n_view)), default=-1) + 1 if n_pursuers is None else n_pursuers
    m = max((ids[i] for i in ev_rows), default=0) + 1 if n_evaders is None else n_evaders
    full = len(names) == n + m
    if m == 1 and full:
        return _encode_view(view, np.array([view.index]), view.positions, view.velocities,
                            view.accelerations, other_order(view.n_pursuers))  # fmt: skip
    # scatter the view's rows into the env's n + m rows; absent ones stay zero
    slot = [ids[i] if i < n_view else n + ids[i] for i in range(len(names))]
    big = n + m
    pos, vel, acc = np.zeros((big, 2)), np.zeros((big, 2)), np.zeros((big, 2))
    pos[slot], vel[slot], acc[slot] = view.positions, view.velocities, view.accelerations
    present = np.zeros(big, bool)
    present[slot] = True
    rows = np.array([slot[view.index]])
    order = other_order(n, m)
    out = mask_absent(_encode_view(view, rows, pos, vel, acc, order)[None], rows, order, present)
    return out[0, : -order.shape[1]] if m == 1 else out[0]  # m = 1: no flags


def _encode_view(
    view: AgentView,
    rows: np.ndarray,
    positions: np.ndarray,
    velocities: np.ndarray,
    accelerations: np.ndarray,
    order: np.ndarray,
) -> np.ndarray:
    """``encode_rows`` of one view's robot (``rows`` its row in ``positions``)."""
    point = view.position[None, :]
    dist, near = _static_edges(view.obstacles).distances(point)
    if view.moving_obstacles:  # they move: packed afresh, after the static parts
        d2, q2 = EdgeSet(view.moving_obstacles).distances(point)
        dist, near = np.concatenate([dist, d2], axis=1), np.concatenate([near, q2], axis=1)
    box = view.spawn_box
    centre = np.array([(box[0] + box[2]) / 2, (box[1] + box[3]) / 2])
    return encode_rows(
        rows,
        positions,
        velocities,
        accelerations,
        order,
        centre,
        dist,
        near,
        view.sensing_range,
        view.n_obstacle_obs,
    )[0]


__all__ = [
    "OBSTACLE_SIZE",
    "OWN_SIZE",
    "ROBOT_SIZE",
    "AgentView",
    "RowEncoder",
    "assemble_view",
    "encode",
    "encode_rows",
    "mask_absent",
    "obs_size",
    "obstacle_entry",
    "obstacle_slots",
    "other_order",
    "other_slots",
    "presence_entry",
    "read_only",
    "robot_entry",
    "roles",
]
