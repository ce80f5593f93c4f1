"""The controllers' compiled geometry (``agents/_kernel.c`` through cffi) behind a small API.

A robot's safe convex cell (its box cut by buffered Voronoi half-planes and obstacle
separators), the blocked-line test and the navigation-density centroid are the inner
loop of every B-ECBVC decision. In plain Python they cost ~150 us a pursuer in
``dense``; the C port of the same reference code (``agents/cells.py``,
``agents/geometry.py``, ``agents/navigation.py``) takes a few. Results agree
with the Python reference to round-off; ``tests/pursuit_env/test_kernel.py`` checks that on
random scenes. The evaders' steps (``agents/evaders.py``: GP's and PFP's velocity,
MCP's cell, centroid and velocity, the safe step) are ported operation for operation
and give the numpy reference's bits (``tests/agents/test_evaders_kernel.py``).

``AVAILABLE`` is False when the extension was not built (``pip install`` builds it
with the package; ``python agents/_kernel_build.py`` rebuilds it in place) or when the
environment variable ``PURSUIT_PURE_PYTHON=1`` asks for the reference code; callers
then take the Python path. Units: metres.
"""

from __future__ import annotations

import os
import struct
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from agents.geometry import polygon_centroid
from agents.partindex import index_for
from agents.quadrature import SUB_TRIANGLE_BARYCENTRES

try:  # the compiled extension, built by setup.py's cffi_modules
    from agents._ckernel import ffi, lib
except ImportError:  # pragma: no cover - exercised only without a compiler
    ffi = lib = None

_NEWEST = "pe_evader_batch"
"""The last function added to ``_kernel.c``: a build without it predates the source."""
if lib is not None and not hasattr(lib, _NEWEST):  # pragma: no cover - a stale build
    warnings.warn(
        f"agents._ckernel ({getattr(lib, '__file__', 'the built module')}) is older than "
        f"agents/_kernel.c (it has no {_NEWEST}): rebuild it with "
        "`python setup.py build_ext --inplace`; using the plain-Python path meanwhile",
        RuntimeWarning,
        stacklevel=1,
    )
    ffi = lib = None

AVAILABLE = lib is not None and os.environ.get("PURSUIT_PURE_PYTHON", "") != "1"
"""Whether callers use the compiled path."""

Point = tuple[float, float]
_CAP = 512
"""Most vertices a cell may have (a box of 4 gains at most one a half-plane)."""


class PackedParts:
    """Convex parts packed for the kernel: one vertex array, offsets, bounding circles.

    ``circles`` ``(P, 3)`` (centre x, y, radius [m]) culls parts; None: no culling
    (moving obstacles' swept regions). Built once per obstacle set: see ``packed``.
    """

    def __init__(self, parts: Sequence[np.ndarray], circles: np.ndarray | None = None) -> None:
        """Pack ``parts`` (CCW convex ``(k, 2)`` arrays, m)."""
        self.parts = tuple(parts)
        self.n = len(self.parts)
        arrs = [np.asarray(p, dtype=np.float64).reshape(-1, 2) for p in self.parts]
        self.verts = np.ascontiguousarray(np.vstack(arrs) if arrs else np.zeros((1, 2)))
        counts = [len(a) for a in arrs]
        self.offs = np.zeros(self.n + 1, dtype=np.intc)
        self.offs[1:] = np.cumsum(counts, dtype=np.intc) if counts else []
        self.c_verts = ffi.from_buffer("double[]", self.verts)
        self.c_offs = ffi.from_buffer("int[]", self.offs)
        self.c_circ = ffi.NULL
        if circles is not None:
            self.circ = np.ascontiguousarray(circles, dtype=np.float64).reshape(-1, 3)
            self.c_circ = ffi.from_buffer("double[]", self.circ if self.n else np.zeros(3))


def packed(parts: Sequence[np.ndarray]) -> PackedParts:
    """The PackedParts of a static obstacle set, kept on its ``partindex.PartIndex``.

    One cache per obstacle set (the PartIndex's, keyed on the sequence's identity) and
    the same bounding circles as the Python path's culling.
    """
    idx = index_for(parts)
    pk = idx.packed
    if pk is None:
        pk = idx.packed = PackedParts(idx.parts, np.column_stack([idx.centres, idx.radii]))
    return pk


_EMPTY: PackedParts | None = None


def _buffer(arr: np.ndarray) -> tuple[Any, Any]:
    """A C ``double[]`` over ``arr`` and the array it may be reused for.

    Over ``arr`` itself when it is C-contiguous float64 (then later calls with the same
    array reuse it: it sees the same memory); else over a copy, reused for nothing.
    """
    if arr is _LAST[0]:  # the step's positions, as another policy's workspace saw them
        return _LAST[1], arr
    if arr.flags.c_contiguous and arr.dtype == np.float64:
        c = ffi.from_buffer("double[]", arr)
        _LAST[0], _LAST[1] = arr, c  # held: its id cannot be reused while it is here
        return c, arr
    return ffi.from_buffer("double[]", np.ascontiguousarray(arr, dtype=np.float64)), None


_LAST: list[Any] = [None, None]
"""The array ``_buffer`` last viewed in place and its C view (shared by workspaces)."""


class Workspace:
    """Scratch buffers of one caller (a policy): cells, planes and the robot order."""

    def __init__(self) -> None:
        """Allocate for up to ``_CAP`` vertices and planes."""
        self.out = ffi.new("double[]", 2 * _CAP)
        self.work = ffi.new("double[]", 2 * _CAP)
        self.planes = ffi.new("double[]", 3 * _CAP)
        self.edges = ffi.new("double[]", 5 * _CAP)
        self.box = ffi.new("double[]", 2 * _CAP)
        self.centroid = ffi.new("double[2]")
        self.n_sep = ffi.new("int *")
        self.k_out = ffi.new("int *")
        self.order = ffi.new("char[]", 16 * 8)
        self.order_cap = 8
        self.k = 0
        """Vertex count of the last cell in ``out``."""
        self.pos_src: Any = None  # the arrays last passed, and their C views
        self.rad_src: Any = None
        self.parts_src: Any = None
        self.c_pos = self.c_rad = self.pk = None
        self.vec = ffi.new("double[2]")
        """A velocity or point [m/s, m] the evaders' functions return."""

    def __reduce__(self) -> tuple:
        """Pickled or copied as a fresh workspace: it holds scratch and C views only."""
        return (Workspace, ())

    def bind_positions(self, positions: np.ndarray) -> None:
        """Point the C view ``c_pos`` at ``positions`` (reused while the same array)."""
        if positions is not self.pos_src:  # one step's arrays serve all its decisions
            self.c_pos, self.pos_src = _buffer(positions)

    def bind(self, positions: np.ndarray, radii: np.ndarray, parts: Sequence[np.ndarray]) -> None:
        """Point the C views at ``positions``, ``radii`` and ``parts`` (reused while the same)."""
        if positions is not self.pos_src:
            self.c_pos, self.pos_src = _buffer(positions)
        if radii is not self.rad_src:
            self.c_rad, self.rad_src = _buffer(radii)
        if parts is not self.parts_src:
            self.pk = packed(parts)
            self.parts_src = parts

    def order_for(self, m: int) -> Any:
        """Scratch for ``m`` robots' sort order."""
        if m > self.order_cap:
            self.order_cap = 2 * m
            self.order = ffi.new("char[]", 16 * self.order_cap)
        return self.order


def _extra(extra: Sequence[np.ndarray]) -> PackedParts:
    """``extra`` packed (not kept: moving obstacles move), or the shared empty set."""
    if extra:
        return PackedParts(extra)
    global _EMPTY
    if _EMPTY is None:
        _EMPTY = PackedParts(())
    return _EMPTY


def robot_cell_in(
    ws: Workspace,
    box: Sequence[Point],
    i: int,
    positions: np.ndarray,
    radii: np.ndarray,
    m: int,
    buffered: bool,
    unbuffered: int,
    margin: float,
    parts: Sequence[np.ndarray],
    buf: float,
    extra: Sequence[np.ndarray] = (),
) -> int:
    """``robot_cell`` left in ``ws.out`` only: its vertex count (0: empty).

    For callers that read the cell through ``area_centroid``, ``centroid`` or
    ``nearest_in_cell`` and need no vertex list.
    """
    if positions is not ws.pos_src:  # ws.bind, inline: a decision's inner loop
        ws.c_pos, ws.pos_src = _buffer(positions)
    if radii is not ws.rad_src:
        ws.c_rad, ws.rad_src = _buffer(radii)
    if parts is not ws.parts_src:
        ws.pk = packed(parts)
        ws.parts_src = parts
    pk = ws.pk
    k_box = len(box)
    cb = ws.box
    if k_box == 4:  # a box: one slice assignment
        (x0, y0), (x1, y1), (x2, y2), (x3, y3) = box
        cb[0:8] = (x0, y0, x1, y1, x2, y2, x3, y3)
    else:
        q = 0
        for x, y in box:
            cb[q] = x
            cb[q + 1] = y
            q += 2
    xp = _extra(extra)
    k = lib.pe_cell(
        cb, k_box, ws.c_pos, ws.c_rad, m, i, int(buffered), unbuffered, margin,
        pk.c_verts, pk.c_offs, pk.c_circ, pk.n,
        xp.c_verts, xp.c_offs, xp.n,
        buf, ws.order if m <= ws.order_cap else ws.order_for(m),
        ws.work, ws.planes, _CAP, ws.out, _CAP, ws.n_sep,
    )  # fmt: skip
    if k < 0:
        raise RuntimeError(f"cell of robot {i} outgrew {_CAP} vertices")
    ws.k = k
    return k


def last_cell(ws: Workspace) -> list[Point]:
    """The last cell in ``ws`` as a CCW vertex list [m] (``[]`` when empty)."""
    if ws.k == 0:
        return []
    return list(struct.iter_unpack("dd", ffi.buffer(ws.out, 16 * ws.k)))  # (x, y) tuples


def robot_cell(
    ws: Workspace,
    box: Sequence[Point],
    i: int,
    positions: np.ndarray,
    radii: np.ndarray,
    m: int,
    buffered: bool,
    unbuffered: int,
    margin: float,
    parts: Sequence[np.ndarray],
    buf: float,
    extra: Sequence[np.ndarray] = (),
) -> list[Point]:
    """Robot i's safe convex cell [m] (``[]`` when empty).

    ``box`` (CCW) cut by its Voronoi half-planes against robots ``0..m-1`` (but i) and
    by the separators to ``parts`` and ``extra``, as ``cells.clip_robots`` followed by ``cells.obstacle_halfplanes`` (reach: the
    robot-cut cell's farthest vertex) and ``clip_halfplanes``. Voronoi half-planes are
    moved toward p_i by ``radii[i] + margin`` when ``buffered`` (not robot
    ``unbuffered``, -1: none); separators by ``buf``. ``extra`` (moving obstacles'
    swept regions) is not culled by bounding circle. ``[]`` when empty. The cell also
    stays in ``ws.out`` (``ws.k`` vertices) for ``centroid``.
    """
    k = robot_cell_in(
        ws, box, i, positions, radii, m, buffered, unbuffered, margin, parts, buf, extra
    )
    if k == 0:
        return []
    return list(struct.iter_unpack("dd", ffi.buffer(ws.out, 16 * k)))  # (x, y) tuples


def area_centroid(ws: Workspace) -> Point | None:
    """``geometry.polygon_centroid``'s centroid [m] of the last cell in ``ws``.

    None when its area is below 1e-12 m^2 (the reference then takes the vertex mean).
    """
    if not lib.pe_area_centroid(ws.out, ws.k, ws.vec):
        return None
    return ws.vec[0], ws.vec[1]


def safe_point(
    ws: Workspace,
    step: float,
    target: Point,
    positions: np.ndarray,
    radii: np.ndarray,
    first: int,
    m: int,
    i: int,
    margin: float,
    parts: Sequence[np.ndarray],
    buf: float,
    extra: Sequence[np.ndarray] = (),
) -> Point | None:
    """The point nearest ``target`` [m] of a robot's one-step safe region (None: empty).

    The region is the box p +- ``step`` [m] around robot ``first + i`` cut by its
    Voronoi half-planes against robots ``first .. first + m - 1`` moved toward it by its
    radius + ``margin`` [m], and by the separators (buffer ``buf``, m) to ``parts`` and
    ``extra``: ``robot_cell`` on that box and rows, then ``nearest_in_cell``.
    """
    ws.bind(positions, radii, parts)
    pk = ws.pk
    xp = _extra(extra)
    pos = ws.c_pos + 2 * first if first else ws.c_pos
    rad = ws.c_rad + first if first else ws.c_rad
    k = lib.pe_safe_point(
        step, target[0], target[1], pos, rad, m, i, margin,
        pk.c_verts, pk.c_offs, pk.c_circ, pk.n, xp.c_verts, xp.c_offs, xp.n,
        buf, ws.order if m <= ws.order_cap else ws.order_for(m),
        ws.work, ws.planes, _CAP, ws.out, _CAP, ws.n_sep, ws.vec,
    )  # fmt: skip
    if k < 0:
        raise RuntimeError(f"safe region of robot {first + i} outgrew {_CAP} vertices")
    ws.k = k
    return (ws.vec[0], ws.vec[1]) if k else None


def gp_velocity(ws: Workspace, positions: np.ndarray, n: int, own: Point, vmax: float) -> Point:
    """GP's desired velocity [m/s]: ``vmax`` away from the nearest of pursuers 0..n-1.

    As ``evaders.GreedyEvader``'s numpy reference (the first of equally near ones;
    zero when on top of it). ``own`` is the evader's position [m].
    """
    ws.bind_positions(positions)
    lib.pe_gp_velocity(ws.c_pos, n, own[0], own[1], vmax, ws.vec)
    return ws.vec[0], ws.vec[1]


def pfp_velocity(
    ws: Workspace,
    positions: np.ndarray,
    n: int,
    own: Point,
    k_e: float,
    kappa: float,
    c: float,
    origin: Point,
    vmax: float,
) -> Point:
    """PFP's desired velocity [m/s] (eq. 22) from pursuers 0..n-1 of ``positions``.

    As ``evaders.PotentialFieldEvader``'s numpy reference: ``vmax`` along
    ``sum k_e (p_e - p_j) / max(||p_e - p_j||, 1e-9) ** kappa + c (p_e - origin)``.
    """
    ws.bind_positions(positions)
    lib.pe_pfp_velocity(
        ws.c_pos, n, own[0], own[1], k_e, kappa, c, origin[0], origin[1], vmax, ws.vec
    )
    return ws.vec[0], ws.vec[1]


def mcp_velocity(
    ws: Workspace,
    box: Sequence[Point],
    i: int,
    positions: np.ndarray,
    radii: np.ndarray,
    m: int,
    parts: Sequence[np.ndarray],
    buf: float,
    extra: Sequence[np.ndarray],
    vmax: float,
    dt: float,
) -> Point | None:
    """MCP's desired velocity [m/s]: toward its cell's area centroid (None: no cell).

    The cell: ``robot_cell(ws, box, i, positions, radii, m, False, -1, 0.0, parts, buf,
    extra)``, or without the obstacles when they cut it away; then ``toward`` its
    ``geometry.polygon_centroid`` at ``vmax`` [m/s] over a step ``dt`` [s]. ``box``
    has 4 vertices [m]. The cell stays in ``ws``.
    """
    if positions is not ws.pos_src:
        ws.c_pos, ws.pos_src = _buffer(positions)
    if radii is not ws.rad_src:
        ws.c_rad, ws.rad_src = _buffer(radii)
    if parts is not ws.parts_src:
        ws.pk = packed(parts)
        ws.parts_src = parts
    pk = ws.pk
    (x0, y0), (x1, y1), (x2, y2), (x3, y3) = box
    ws.box[0:8] = (x0, y0, x1, y1, x2, y2, x3, y3)
    xp = _extra(extra)
    rc = lib.pe_mcp_velocity(
        ws.box, ws.c_pos, ws.c_rad, m, i, pk.c_verts, pk.c_offs, pk.c_circ, pk.n,
        xp.c_verts, xp.c_offs, xp.n, buf, vmax, dt,
        ws.order if m <= ws.order_cap else ws.order_for(m),
        ws.work, ws.planes, _CAP, ws.out, _CAP, ws.n_sep, ws.k_out, ws.vec,
    )  # fmt: skip
    if rc == -1:
        raise RuntimeError(f"cell of robot {i} outgrew {_CAP} vertices")
    ws.k = ws.k_out[0]
    if rc == 0:
        return None
    if rc == -2:  # no area: the reference's vertex mean
        _, cx, cy = polygon_centroid(last_cell(ws))
        return toward(ws, (float(positions[i][0]), float(positions[i][1])), (cx, cy), vmax, dt)
    return ws.vec[0], ws.vec[1]


def toward(ws: Workspace, own: Point, target: Point, vmax: float, dt: float) -> Point:
    """The velocity [m/s] from ``own`` toward ``target`` [m] at ``vmax`` [m/s].

    It lands on ``target`` when that is nearer than one step ``dt`` [s] (zero when
    already there), as ``evaders.CentroidEvader``'s reference.
    """
    lib.pe_toward(own[0], own[1], target[0], target[1], vmax, dt, ws.vec)
    return ws.vec[0], ws.vec[1]


GIVEN, GP, PFP = 0, 1, 2
"""``evader_batch``'s kinds: the desired velocity given (Random), GP's, PFP's."""


def _c_doubles(arr: np.ndarray) -> Any:
    """A C ``double[]`` over ``arr`` (C-contiguous float64; a dummy when it is empty)."""
    return ffi.from_buffer("double[]", arr if arr.size else np.zeros(1))


def _c_bytes(mask: np.ndarray) -> Any:
    """A C ``unsigned char[]`` over a bool mask (copied unless C-contiguous bool)."""
    if mask.dtype != np.bool_ or not mask.flags.c_contiguous:
        mask = np.ascontiguousarray(mask, dtype=np.bool_)
    return ffi.from_buffer(
        "unsigned char[]", mask.view(np.uint8) if mask.size else np.zeros(1, np.uint8)
    )


class EvaderScratch:
    """``evader_batch``'s buffers for N worlds of up to ``n`` pursuers, reused each call.

    ``cmd`` ``(N, 2)`` commands, ``vel`` ``(N, 2)`` velocities [m/s] (the desired ones in
    for GIVEN; out: those of the worlds flagged 2), ``flag`` ``(N,)`` uint8.
    """

    def __init__(self, N: int, n: int) -> None:
        """Allocate for ``N`` worlds and ``n`` pursuers."""
        self.N, self.n = N, n
        self.cmd = np.zeros((N, 2))
        self.vel = np.zeros((N, 2))
        self.flag = np.zeros(max(N, 1), dtype=np.uint8)
        self._pack = np.zeros(2 * n + 2)
        self.c_cmd, self.c_vel = _c_doubles(self.cmd), _c_doubles(self.vel)
        self.c_flag = ffi.from_buffer("unsigned char[]", self.flag)
        self.c_pack = _c_doubles(self._pack)

    def __reduce__(self) -> tuple:
        """Copied or pickled as fresh buffers of the same size."""
        return (EvaderScratch, (self.N, self.n))


def evader_batch(
    kind: int,
    scratch: EvaderScratch,
    positions: np.ndarray,
    present: np.ndarray,
    live: np.ndarray,
    obstacle_distances: np.ndarray,
    n: int,
    robot: int,
    vmax: float,
    dt: float,
    buf: float,
    reach: float,
    pfp: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0),
) -> int:
    """One evader's step in N worlds into ``scratch``; returns how many are flagged 2.

    ``positions`` ``(N, R, 2)`` [m] (pursuers rows ``0 .. n - 1``, evader ``robot``),
    ``present`` ``(N, R)`` and ``live`` ``(N,)`` bool, ``obstacle_distances``
    ``(N, P)`` [m]. ``kind`` GIVEN takes the desired velocities in ``scratch.vel``
    [m/s]; GP and PFP (``pfp``: k_e, kappa, c and the origin [m]) compute them at
    ``vmax`` [m/s] as ``gp_velocity`` / ``pfp_velocity`` do over the pursuers in play.
    The safe step is taken where nothing lies within ``reach`` [m] (distances less
    ``buf`` [m]; step ``dt`` [s]), and ``scratch.cmd`` gets ``velocity_action``'s command
    (float32 values as float64). ``scratch.flag``: 0 not live (command zeros), 1 done,
    2 the caller's exact safe step is needed (``scratch.vel`` holds the desired
    velocity, the command is zeros).
    """
    pos = np.ascontiguousarray(positions, dtype=np.float64)
    N, R = pos.shape[0], pos.shape[1]
    if N != scratch.N or n > scratch.n:
        raise ValueError(f"scratch for {scratch.N} worlds, {scratch.n} pursuers; got {N}, {n}")
    odist = np.ascontiguousarray(obstacle_distances, dtype=np.float64)
    k_e, kappa, c, ox, oy = pfp
    return lib.pe_evader_batch(
        kind, N, R, n, robot, _c_doubles(pos), _c_bytes(present), _c_bytes(live),
        _c_doubles(odist), odist.shape[1] if odist.ndim == 2 else 0, vmax, dt, buf, reach,
        k_e, kappa, c, ox, oy, scratch.c_pack, scratch.c_vel, scratch.c_flag, scratch.c_cmd,
    )  # fmt: skip


def py_hypot(x: float, y: float) -> float:
    """``math.hypot(x, y)`` as the kernel computes it (the batched commands' norm)."""
    return lib.pe_py_hypot(x, y)


def segment_blocked(
    a: Sequence[float], b: Sequence[float], parts: Sequence[np.ndarray], clearance: float
) -> bool:
    """Whether segment a-b passes within ``clearance`` [m] of any part.

    As ``cells.segment_blocked_py``.
    """
    pk = packed(parts)
    ax, ay, bx, by = float(a[0]), float(a[1]), float(b[0]), float(b[1])
    hit = lib.pe_segment_blocked(ax, ay, bx, by, pk.c_verts, pk.c_offs, pk.c_circ, pk.n, clearance)
    return bool(hit)


def centroid(ws: Workspace, target: Sequence[float], scale: float) -> Point | None:
    """``navigation.euclidean_centroid`` of the last cell in ``ws`` [m] (None: no mass)."""
    if not lib.pe_euclidean_centroid(
        ws.out, ws.k, float(target[0]), float(target[1]), scale, ws.edges, ws.centroid
    ):
        return None
    return ws.centroid[0], ws.centroid[1]


def euclidean_centroid(
    ws: Workspace, cell: Sequence[Point], target: Sequence[float], scale: float
) -> Point | None:
    """``navigation.euclidean_centroid`` of ``cell`` (CCW, m) through the kernel."""
    k = len(cell)
    if k > _CAP:
        raise ValueError(f"cell has {k} vertices, the kernel takes at most {_CAP}")
    for q, (x, y) in enumerate(cell):
        ws.out[2 * q] = x
        ws.out[2 * q + 1] = y
    ws.k = k
    return centroid(ws, target, scale)


_BARY_C: Any = None


def grid_centroid(ws: Workspace, field: Any, scale: float) -> Point | None:
    """``navigation.weighted_centroid`` of the last cell in ``ws`` under ``field`` [m].

    When ``field.search`` (a ``GridSearch``) has not ended, the search first settles
    the nodes the rule reads (their g is then final: the same sums as on the full
    field).
    """
    global _BARY_C
    if _BARY_C is None:
        _BARY_C = ffi.new("double[]", [w for b in SUB_TRIANGLE_BARYCENTRES for w in b])
    search = getattr(field, "search", None)
    if search is not None and not search.complete:
        ok = lib.pe_grid_centroid_search(
            ws.out, ws.k, search.c, field.x0, field.y0, scale, _BARY_C, ws.centroid
        )
        search._after()
        return (ws.centroid[0], ws.centroid[1]) if ok else None
    g = field.g if field.g.flags.c_contiguous else np.ascontiguousarray(field.g)
    ny, nx = g.shape
    ok = lib.pe_grid_centroid(
        ws.out, ws.k, ffi.from_buffer("double[]", g), nx, ny,
        field.x0, field.y0, field.h, scale, _BARY_C, ws.centroid,
    )  # fmt: skip
    return (ws.centroid[0], ws.centroid[1]) if ok else None


def nearest_in_cell(ws: Workspace, x: float, y: float) -> Point:
    """The point of the last cell in ``ws`` nearest to (x, y) [m] (itself if inside)."""
    lib.pe_point_polygon(x, y, ws.out, ws.k, ws.centroid, ws.centroid + 1)
    return ws.centroid[0], ws.centroid[1]


def grid_mask(parts: Sequence[np.ndarray], radius: float, window: Sequence[float], h: float) -> Any:
    """``navigation._grid_graph``'s blocked mask ``(ny, nx)`` (bool) of a grid window.

    Nodes at ``(x0 + h i, y0 + h j)`` [m] within ``radius`` [m] of a part are blocked.
    """
    x0, y0, x1, y1 = window
    nx = round((x1 - x0) / h) + 1
    ny = round((y1 - y0) / h) + 1
    pk = packed(parts)
    out = np.zeros((ny, nx), dtype=np.uint8)
    lib.pe_grid_mask(
        pk.c_verts, pk.c_offs, pk.n, radius, x0, y0, h, nx, ny, ffi.from_buffer("unsigned char[]", out)
    )  # fmt: skip
    return out.view(bool)


def grid_dijkstra(blocked: np.ndarray, h: float, source: int) -> np.ndarray:
    """Shortest 8-connected path lengths [m] from node ``source`` (row-major index).

    Over the free nodes of ``blocked`` (no corner cutting; inf where unreachable), as
    ``scipy.sparse.csgraph.dijkstra`` on ``navigation._grid_graph``'s adjacency.
    """
    ny, nx = blocked.shape
    mask = np.ascontiguousarray(blocked, dtype=np.uint8)
    g = np.empty((ny, nx))
    cap = 8 * nx * ny + 8
    keys = np.empty(cap)
    nodes = np.empty(cap, dtype=np.intc)
    rc = lib.pe_grid_dijkstra(
        ffi.from_buffer("unsigned char[]", mask), nx, ny, h, source,
        ffi.from_buffer("double[]", g), ffi.from_buffer("double[]", keys),
        ffi.from_buffer("int[]", nodes), cap,
    )  # fmt: skip
    if rc != 0:
        raise RuntimeError("grid Dijkstra: heap overflow")
    return g


def _bytes(blocked: np.ndarray) -> np.ndarray:
    """``blocked`` as C-contiguous bytes (a view of a contiguous bool mask, no copy)."""
    if blocked.dtype == np.bool_ and blocked.flags.c_contiguous:
        return blocked.view(np.uint8)
    return np.ascontiguousarray(blocked, dtype=np.uint8)


class GridGraph:
    """The 8-connected graph of a blocked mask, as ``GridSearch`` walks it.

    ``moves`` ``(ny, nx)`` (bytes): bit e set when step e (``_kernel.c``'s PE_DI,
    PE_DJ) from a free node reaches a free node in the grid, a diagonal only where both
    orthogonal neighbours are free (``grid_dijkstra``'s edges). ``comp``: None, or
    after ``label`` the ``(ny, nx)`` (int) labels of the free nodes' connected
    components (-1 where blocked); two free nodes share a label exactly when a path
    joins them. Built once per mask; labelled once a search was asked for a node it
    could not reach (rare: most masks are never labelled).
    """

    def __init__(self, blocked: np.ndarray) -> None:
        """The graph of ``blocked`` (bool ``(ny, nx)``, True: blocked)."""
        ny, nx = blocked.shape
        self.shape = (ny, nx)
        self.mask = _bytes(blocked)
        self.moves = np.empty((ny, nx), dtype=np.uint8)
        pad = np.empty((nx + 2) * (ny + 2), dtype=np.uint8)
        self.c_mask = ffi.from_buffer("unsigned char[]", self.mask)
        self.c_moves = ffi.from_buffer("unsigned char[]", self.moves)
        lib.pe_grid_moves(
            self.c_mask, nx, ny, self.c_moves, ffi.from_buffer("unsigned char[]", pad)
        )
        self.comp: np.ndarray | None = None
        self.c_comp: Any = ffi.NULL
        self.n_components = -1
        """How many components the free nodes form (-1 until ``label``)."""

    def label(self) -> np.ndarray:
        """``comp``, computed on the first call; searches started later use it."""
        if self.comp is None:
            ny, nx = self.shape
            comp = np.empty((ny, nx), dtype=np.intc)
            queue = np.empty(nx * ny, dtype=np.intc)
            c_comp = ffi.from_buffer("int[]", comp)
            self.n_components = lib.pe_grid_components(
                self.c_mask, self.c_moves, nx, ny, c_comp, ffi.from_buffer("int[]", queue)
            )
            self.comp, self.c_comp = comp, c_comp
        return self.comp


class GridSearch:
    """``grid_dijkstra`` from ``source`` as a search that runs only as far as asked.

    The compiled search keeps its distances, settled flags and bucket queue here and
    resumes where it stopped. A settled node's distance is final, as is that of a
    blocked node or, when ``graph`` is labelled, of one outside the source's component
    (inf); asking for an unreachable node of an unlabelled graph runs the search to its
    end and labels the graph for later searches. Each final value is the bits of
    ``grid_dijkstra``'s field (the least left-to-right sum over paths, whatever order
    nodes of equal distance settle in; ``_kernel.c``). ``settle_nodes``
    runs the search until the nodes asked for are final, ``finish`` to
    its end. ``g`` ``(ny, nx)`` [m] holds final values only at those nodes until
    ``complete``.
    """

    def __init__(self, graph: GridGraph, h: float, source: int) -> None:
        """Start at node ``source`` (row-major) of ``graph``; ``h``: grid spacing [m]."""
        ny, nx = graph.shape
        n = nx * ny
        self.graph = graph
        self.g = np.empty((ny, nx))
        self.done = np.empty(n, dtype=np.uint8)
        links = np.empty(2 * n, dtype=np.intc)
        c = ffi.new("pe_dijk *")
        self._views = (
            ffi.from_buffer("double[]", self.g),
            ffi.from_buffer("unsigned char[]", self.done),
            ffi.from_buffer("int[]", links),
        )  # held: the struct points into them
        c.blocked, c.moves, c.comp = graph.c_mask, graph.c_moves, graph.c_comp
        c.g, c.done, c.next = self._views
        c.prev = c.next + n
        c.nx, c.ny, c.h, c.source = nx, ny, float(h), int(source)
        lib.pe_dijk_start(c)
        self.c = c
        """The C state (``pe_dijk *``)."""

    def _after(self) -> None:
        """Label the graph once a search missed a node (for the searches after it)."""
        if self.c.missed and self.graph.comp is None:
            self.graph.label()

    @property
    def complete(self) -> bool:
        """Whether the search has ended (every value of ``g`` final)."""
        return self.c.count == 0

    @property
    def source(self) -> int:
        """The source node (row-major index)."""
        return self.c.source

    def settle_nodes(self, idx: np.ndarray) -> None:
        """Make final the nodes ``idx`` (row-major indices; negative ones skipped)."""
        if not self.complete and len(idx):
            arr = np.ascontiguousarray(idx, dtype=np.intc)
            lib.pe_dijk_settle_nodes(self.c, ffi.from_buffer("int[]", arr), len(arr))
            self._after()

    def finish(self) -> np.ndarray:
        """Run the search to its end; ``g``, then ``grid_dijkstra``'s field [m]."""
        if not self.complete:
            lib.pe_dijk_finish(self.c)
        return self.g
