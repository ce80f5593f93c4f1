"""The controllers' compiled geometry (``agents/_kernel.c`` through cffi) behind a small API.

A robot's safe convex cell (its box cut by buffered Voronoi half-planes and obstacle
separators), the blocked-line test and the navigation-density centroid are the inner
loop of every B-ECBVC decision. In plain Python they cost ~150 us a pursuer in
``dense``; the C port of the same reference code (``agents/cells.py``,
``agents/geometry.py``, ``agents/navigation.py``) takes a few. Results agree
with the Python reference to round-off; ``tests/test_kernel.py`` checks that on
random scenes.

``AVAILABLE`` is False when the extension was not built (``pip install`` builds it
with the package; ``python agents/_kernel_build.py`` rebuilds it in place) or when the
environment variable ``PURSUIT_PURE_PYTHON=1`` asks for the reference code; callers
then take the Python path. Units: metres.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from agents.partindex import index_for
from agents.quadrature import SUB_TRIANGLE_BARYCENTRES

try:  # the compiled extension, built by setup.py's cffi_modules
    from agents._ckernel import ffi, lib
except ImportError:  # pragma: no cover - exercised only without a compiler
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
    if arr.flags.c_contiguous and arr.dtype == np.float64:
        return ffi.from_buffer("double[]", arr), arr
    return ffi.from_buffer("double[]", np.ascontiguousarray(arr, dtype=np.float64)), None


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
        self.order = ffi.new("char[]", 16 * 8)
        self.order_cap = 8
        self.k = 0
        """Vertex count of the last cell in ``out``."""
        self.pos_src: Any = None  # the arrays last passed, and their C views
        self.rad_src: Any = None
        self.parts_src: Any = None
        self.c_pos = self.c_rad = self.pk = None

    def order_for(self, m: int) -> Any:
        """Scratch for ``m`` robots' sort order."""
        if m > self.order_cap:
            self.order_cap = 2 * m
            self.order = ffi.new("char[]", 16 * self.order_cap)
        return self.order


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
    if positions is not ws.pos_src:  # one step's arrays serve all its decisions
        ws.c_pos, ws.pos_src = _buffer(positions)
    if radii is not ws.rad_src:
        ws.c_rad, ws.rad_src = _buffer(radii)
    if parts is not ws.parts_src:
        ws.pk = packed(parts)
        ws.parts_src = parts
    pk = ws.pk
    k_box = len(box)
    cb = ws.box
    for q, (x, y) in enumerate(box):
        cb[2 * q] = x
        cb[2 * q + 1] = y
    if extra:
        xp = PackedParts(extra)
    else:
        global _EMPTY
        if _EMPTY is None:
            _EMPTY = PackedParts(())
        xp = _EMPTY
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
    if k == 0:
        return []
    flat = ffi.unpack(ws.out, 2 * k)
    return list(zip(flat[0::2], flat[1::2], strict=True))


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
    """``navigation.weighted_centroid`` of the last cell in ``ws`` under ``field`` [m]."""
    global _BARY_C
    if _BARY_C is None:
        _BARY_C = ffi.new("double[]", [w for b in SUB_TRIANGLE_BARYCENTRES for w in b])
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
