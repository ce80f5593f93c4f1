"""The environment's planar geometry: polygons, hulls and d_e, batched point-polygon distances.

The controllers' geometry (cells, separators, centroids) is ``agents.geometry``; it uses
the primitives here that both layers need (hulls, point-segment distances, swept regions).

Pure functions: arrays or tuples in, arrays or floats out. All lengths are in metres.
Polygons are ``(k, 2)`` arrays of vertices in counter-clockwise (CCW) order unless a
function says otherwise. At the sizes this project works with (a handful of points, a
polygon of ten vertices) per-call overhead dominates, so small routines are plain
Python over floats and the batched ones (many points against many edges) are numpy.

Two shapely traps, for code that reaches for shapely instead of these functions:
``shapely.voronoi_polygons`` returns cells in input order only with ``ordered=True``
(GEOS >= 3.12), and it extends cells to cover the envelope but never clips them to it:
intersect each cell with the region you care about.
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Sequence

import numpy as np

EPS = 1e-12
"""Tolerance for orientation tests on coordinates of order 1-100 m."""

Point = tuple[float, float]


# --------------------------------------------------------------------------- polygons
def signed_area(poly: np.ndarray | Sequence[Point]) -> float:
    """Signed area of a simple polygon [m^2]: positive when the vertices run CCW."""
    pts = np.asarray(poly, dtype=float)
    x, y = pts[:, 0], pts[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def is_convex(poly: np.ndarray | Sequence[Point], tol: float = 1e-9) -> bool:
    """Whether a polygon (either orientation) is strictly convex and simple.

    Collinear consecutive vertices are tolerated (cross product within ``tol``);
    fewer than three vertices, zero area or a self-intersecting star are not convex.
    """
    pts = np.asarray(poly, dtype=float)
    if pts.ndim != 2 or pts.shape[0] < 3 or pts.shape[1] != 2:
        return False
    if not np.all(np.isfinite(pts)):
        return False
    d = np.roll(pts, -1, axis=0) - pts
    cross = d[:, 0] * np.roll(d[:, 1], -1) - d[:, 1] * np.roll(d[:, 0], -1)
    if np.all(cross >= -tol):
        sign = 1.0
    elif np.all(cross <= tol):
        sign = -1.0
    else:
        return False
    if abs(signed_area(pts)) < tol:
        return False
    # total turning must be exactly one revolution (rules out stars whose turns agree)
    ang = np.arctan2(d[:, 1], d[:, 0])
    turn = np.diff(np.concatenate([ang, ang[:1]]))
    turn = (turn + np.pi) % (2 * np.pi) - np.pi
    return bool(abs(abs(turn.sum()) - 2 * np.pi) < 1e-6) and sign != 0.0


def as_ccw(poly: np.ndarray | Sequence[Point]) -> np.ndarray:
    """Copy of a polygon's vertices as a float ``(k, 2)`` array in CCW order."""
    pts = np.array(poly, dtype=float)
    if signed_area(pts) < 0:
        pts = pts[::-1].copy()
    return pts


def convex_hull(points: np.ndarray | Sequence[Point]) -> np.ndarray:
    """Convex hull of 2-D points (Andrew's monotone chain), CCW, no repeated vertex.

    Degenerate inputs keep their dimension: one distinct point gives a ``(1, 2)``
    array, collinear points give the two extreme points ``(2, 2)``.
    """
    raw = points.tolist() if isinstance(points, np.ndarray) else [list(p) for p in points]
    return np.array(hull_list(raw), dtype=float).reshape(-1, 2)


def hull_list(raw: list[list[float]]) -> list[tuple[float, float]]:
    """``convex_hull`` on a list of [x, y] [m], returning a list of (x, y) (hot path)."""
    pts = sorted(set(map(tuple, raw)))
    if len(pts) <= 2:
        return pts
    lower: list[Point] = []
    for p in pts:
        while len(lower) >= 2:
            (ox, oy), (ax, ay) = lower[-2], lower[-1]
            if (ax - ox) * (p[1] - oy) - (ay - oy) * (p[0] - ox) > EPS:
                break
            lower.pop()
        lower.append(p)
    upper: list[Point] = []
    for p in reversed(pts):
        while len(upper) >= 2:
            (ox, oy), (ax, ay) = upper[-2], upper[-1]
            if (ax - ox) * (p[1] - oy) - (ay - oy) * (p[0] - ox) > EPS:
                break
            upper.pop()
        upper.append(p)
    hull = lower[:-1] + upper[:-1]
    if len(hull) < 3:  # all collinear
        return [pts[0], pts[-1]]
    return hull


# --------------------------------------------------------------------------- distances
def point_segment_distance(
    px: float, py: float, ax: float, ay: float, bx: float, by: float
) -> tuple[float, float, float]:
    """Distance [m] from point p to segment ab and the nearest point ``(qx, qy)``."""
    dx, dy = bx - ax, by - ay
    ll = dx * dx + dy * dy
    t = 0.0 if ll <= 0.0 else ((px - ax) * dx + (py - ay) * dy) / ll
    t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
    qx, qy = ax + t * dx, ay + t * dy
    return math.hypot(px - qx, py - qy), qx, qy


def signed_distance_to_hull(p: Sequence[float], points: np.ndarray) -> float:
    """Signed distance [m] from p to the convex hull of ``points`` (the paper's d_e).

    Negative inside the hull (minus the distance to its boundary), positive outside
    (the distance to the hull), zero on the boundary. Eq. (2) as printed gives 0 for
    every point inside (the minimum of ||p - p_e|| over the hull is 0 there); the
    signed distance keeps its sign convention and also says how deep the evader is.
    A hull of one point or of collinear points has no interior: the result is the
    (non-negative) distance to that point or segment.
    """
    raw = points.tolist() if isinstance(points, np.ndarray) else [list(q) for q in points]
    return signed_distance_to_hull_list(float(p[0]), float(p[1]), raw)


def signed_distance_to_hull_list(px: float, py: float, raw: list[list[float]]) -> float:
    """``signed_distance_to_hull((px, py), points)`` [m] with the points as a list of [x, y].

    The same computation, for callers that already hold the points as Python floats.
    """
    return signed_distance_to_hull_of(px, py, hull_list(raw))


def signed_distance_to_hull_of(px: float, py: float, hull: list[tuple[float, float]]) -> float:
    """``signed_distance_to_hull_list`` [m] given the hull itself (``hull_list``'s result).

    For several points against one hull (several evaders): the hull is built once.
    """
    k = len(hull)
    if k == 1:
        return math.hypot(px - hull[0][0], py - hull[0][1])
    if k == 2:
        return point_segment_distance(px, py, *hull[0], *hull[1])[0]
    inside = True
    best2 = math.inf
    ax, ay = hull[-1]
    for bx, by in hull:
        ex, ey = bx - ax, by - ay
        rx, ry = px - ax, py - ay
        if ex * ry - ey * rx < 0.0:
            inside = False
        ll = ex * ex + ey * ey
        t = (rx * ex + ry * ey) / ll
        t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
        dx, dy = rx - t * ex, ry - t * ey
        d2 = dx * dx + dy * dy
        if d2 < best2:
            best2 = d2
        ax, ay = bx, by
    best = math.sqrt(best2)
    return -best if inside else best


def hull_distances(positions: np.ndarray, n: int, rows: Sequence[int]) -> list[float] | None:
    """Signed distances [m] of ``rows`` of ``positions`` to the hull of its first ``n``.

    ``signed_distance_to_hull_of`` of ``hull_list`` of the first ``n`` rows ``(N, 2)``
    [m], in C: the same operations in the same order, so the same bits (tested). None
    when the kernel is not built, the hull has no interior (fewer than 3 distinct or
    only collinear points: a distance to a point or a segment) or a coordinate is not
    finite: the caller computes it in Python.
    """
    if KERNEL is None:
        return None
    ffi, lib = KERNEL
    pts = np.ascontiguousarray(positions, dtype=np.float64)
    m = len(rows)
    ints = ffi.new("intptr_t[]", [*rows, *range(n)])  # the rows, then the sort's scratch
    out = ffi.new("double[]", 4 * n + m)  # the hull, then the distances
    k = lib.pe_hull_distances(
        ffi.from_buffer("double[]", pts), n, ints, m, EPS, ints + m, out, out + 4 * n
    )
    if k < 3:
        return None
    return ffi.unpack(out + 4 * n, m)


class EdgeSet:
    """Edges of many convex polygons packed for batched point-polygon distances.

    ``polygons`` are CCW convex ``(k, 2)`` arrays. ``distances(points)`` returns the
    ``(A, P)`` array of distances [m] from each of A points to each polygon (0 inside)
    and the ``(A, P, 2)`` nearest points, in one numpy pass over all edges. Polygons
    are padded to the same edge count by repeating their last edge, which changes
    neither a minimum nor an inside test.
    """

    def __init__(self, polygons: Sequence[np.ndarray]) -> None:
        """Pack the edges of ``polygons`` (CCW convex vertex arrays, m)."""
        self.n_polygons = len(polygons)
        kmax = max((len(p) for p in polygons), default=1)
        self.kmax = kmax
        a = np.zeros((self.n_polygons, kmax, 2))
        e = np.zeros((self.n_polygons, kmax, 2))
        for k, poly in enumerate(polygons):
            v = np.asarray(poly, float)
            m = len(v)
            a[k, :m] = v
            e[k, :m] = np.roll(v, -1, axis=0) - v
            a[k, m:] = a[k, m - 1]
            e[k, m:] = e[k, m - 1]
        self.ax, self.ay = a[..., 0].ravel(), a[..., 1].ravel()
        self.ex, self.ey = e[..., 0].ravel(), e[..., 1].ravel()
        ll = self.ex**2 + self.ey**2
        self.inv_ll = np.where(ll > 0, 1.0 / np.maximum(ll, 1e-300), 0.0)

    def shifted(self, offsets: np.ndarray) -> EdgeSet:
        """The same polygons translated by per-polygon ``offsets`` ``(P, 2)`` [m]."""
        out = EdgeSet.__new__(EdgeSet)
        out.__dict__.update(self.__dict__)
        out.ax = self.ax + np.repeat(offsets[:, 0], self.kmax)
        out.ay = self.ay + np.repeat(offsets[:, 1], self.kmax)
        out._c = None
        return out

    _c: tuple | None = None
    """The edge arrays as cffi pointers (built on first use by the compiled path)."""

    def __getstate__(self) -> dict:
        """The state for pickle and copy: without the C pointers (rebuilt on first use)."""
        state = self.__dict__.copy()
        state.pop("_c", None)
        return state

    def distances(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distances ``(A, P)`` [m] and nearest points ``(A, P, 2)`` [m].

        Through the compiled kernel when it is built (the same operations in the same
        order: the same bits, tested), else ``distances_numpy``.
        """
        if KERNEL is None:
            return self.distances_numpy(points)
        pts = np.ascontiguousarray(points, dtype=float).reshape(-1, 2)
        a, p = len(pts), self.n_polygons
        if p == 0:
            return np.zeros((a, 0)), np.zeros((a, 0, 2))
        ffi, lib = KERNEL
        if self._c is None:
            self._c = tuple(
                ffi.from_buffer("double[]", np.ascontiguousarray(v))
                for v in (self.ax, self.ay, self.ex, self.ey, self.inv_ll)
            )
        dist = np.empty((a, p))
        near = np.empty((a, p, 2))
        lib.pe_edge_distances(
            ffi.from_buffer("double[]", pts), a, p, self.kmax, *self._c,
            ffi.from_buffer("double[]", dist), ffi.from_buffer("double[]", near),
        )  # fmt: skip
        return dist, near

    def distances_numpy(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``distances`` in numpy (the reference of the compiled kernel)."""
        pts = np.asarray(points, float).reshape(-1, 2)
        a, p, k = len(pts), self.n_polygons, self.kmax
        if p == 0:
            return np.zeros((a, 0)), np.zeros((a, 0, 2))
        ex, ey = self.ex, self.ey
        px, py = pts[:, 0:1], pts[:, 1:2]
        rx = px - self.ax  # (A, E) point relative to each edge start
        ry = py - self.ay
        # the same float operations as the textbook formulas, in place (fewer temporaries)
        t = rx * ex  # t = (rx ex + ry ey) / |e|^2, clipped to the edge
        tmp = ry * ey
        t += tmp
        t *= self.inv_ll
        _clip(t, 0.0, 1.0, out=t)
        dx = np.multiply(t, ex, out=tmp)  # point minus its nearest point on the edge
        np.subtract(rx, dx, out=dx)
        dy = np.multiply(t, ey, out=t)
        np.subtract(ry, dy, out=dy)
        cross = ex * ry  # >= 0 on the inner side of every edge: inside
        np.multiply(ey, rx, out=rx)
        cross -= rx
        d2 = np.multiply(dx, dx, out=ry)
        np.multiply(dy, dy, out=rx)
        d2 += rx
        inside = _all_rows(cross >= 0.0, a * p, k).reshape(a, p)
        j = d2.reshape(a * p, k).argmin(axis=1)
        j += _row_starts(a * p, k)
        dist = np.sqrt(d2.reshape(-1).take(j)).reshape(a, p)
        near = np.empty((a, p, 2))
        near[..., 0] = px - dx.reshape(-1).take(j).reshape(a, p)
        near[..., 1] = py - dy.reshape(-1).take(j).reshape(a, p)
        if inside.any():
            dist[inside] = 0.0
            near[inside] = np.broadcast_to(pts[:, None, :], (a, p, 2))[inside]
        return dist, near


def load_kernel() -> tuple | None:
    """``(ffi, lib)`` of the compiled geometry (``_kernel.c``), or None.

    None when it was not built or ``PURSUIT_PURE_PYTHON=1`` asks for the reference code.
    """
    if os.environ.get("PURSUIT_PURE_PYTHON", "") == "1":
        return None
    try:
        from pursuit_env._ckernel import ffi, lib
    except ImportError:  # pragma: no cover - built by pip install (setup.py)
        return None
    return ffi, lib


KERNEL = load_kernel()
"""The compiled kernel ``(ffi, lib)``, or None (pure Python: no compiler, or
``PURSUIT_PURE_PYTHON=1``). Read it as ``geometry.KERNEL`` at call time."""


try:  # the ufunc np.clip dispatches to, called without np.clip's Python wrapper
    from numpy._core.umath import clip as _clip
except ImportError:  # pragma: no cover - another numpy layout
    _clip = np.clip

_PACKED = {1: np.uint8, 2: np.uint16, 4: np.uint32, 8: np.uint64}


def _all_rows(flags: np.ndarray, rows: int, k: int) -> np.ndarray:
    """``flags.reshape(rows, k).all(axis=1)`` for a C-contiguous bool array.

    numpy reduces a short last axis slowly; when k is 1, 2, 4 or a multiple of 8 each
    row's bytes (0 or 1) are read as unsigned integers instead: all true exactly when
    every word equals the word of ones.
    """
    if k in _PACKED or k % 8 == 0:
        word = _PACKED.get(k, np.uint64)
        size = np.dtype(word).itemsize
        ones = int.from_bytes(b"\x01" * size, "little")
        packed = flags.reshape(rows, k).view(word) == ones
        return packed[:, 0] if packed.shape[1] == 1 else packed.all(axis=1)
    return flags.reshape(rows, k).all(axis=1)


def _row_starts(rows: int, k: int) -> np.ndarray:
    """``arange(rows) * k``: the flat index of each row's first element (read-only).

    Kept for the small sizes of the env's step; large batches (grids) get a fresh one.
    """
    return _small_row_starts(rows, k) if rows <= 4096 else np.arange(rows) * k


@functools.lru_cache(maxsize=64)
def _small_row_starts(rows: int, k: int) -> np.ndarray:
    out = np.arange(rows) * k
    out.setflags(write=False)
    return out


def swept_polygon(poly: np.ndarray, dx: float, dy: float) -> np.ndarray:
    """The region a moving obstacle sweeps over one step [m].

    The convex hull of a convex polygon and its translate by (dx, dy).
    """
    base = np.asarray(poly, dtype=float)
    return convex_hull(np.vstack([base, base + np.array([dx, dy])]))


# --------------------------------------------------------------------------- batched
# CPython's math.hypot over arrays (the scripted evaders' batched form matches their
# act() bit for bit with it).

_SPLIT = 134217729.0  # 2**27 + 1: Veltkamp's split of a double into two halves


def py_hypot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``math.hypot(x, y)`` elementwise, bit for bit (CPython 3.8+'s ``vector_norm``).

    Python's ``math.hypot`` is not libm's ``hypot`` (which ``np.hypot`` calls): it scales
    by a power of two, squares exactly (Dekker's product), sums with compensation and
    applies one differential correction; the results differ in the last bit now and
    then. This is the same sequence of float operations on arrays. Finite inputs [m];
    subnormal magnitudes go through ``math.hypot`` itself.
    """
    ax = np.abs(np.asarray(x, dtype=np.float64))
    ay = np.abs(np.asarray(y, dtype=np.float64))
    big = np.maximum(ax, ay)
    zero = big == 0.0
    if zero.any():  # hypot(0, 0) = 0; computed on (1, 0) below, without 0 / 0
        ax, big = np.where(zero, 1.0, ax), np.where(zero, 1.0, big)
    _, e = np.frexp(big)
    scale = np.ldexp(1.0, -e)
    csum = np.ones_like(big)
    frac1 = np.zeros_like(big)
    frac2 = np.zeros_like(big)
    for v in (ax, ay):
        xs = v * scale
        hi, lo = _two_prod(xs, xs)
        s = csum + hi
        frac2 = frac2 + ((csum - s) + hi)
        frac1 = frac1 + lo
        csum = s
    h = np.sqrt(csum - 1.0 + (frac1 + frac2))
    hi, lo = _two_prod(-h, h)
    s = csum + hi
    frac2 = frac2 + ((csum - s) + hi)
    frac1 = frac1 + lo
    csum = s
    xc = csum - 1.0 + (frac1 + frac2)
    h = h + xc / (2.0 * h)
    out = h / scale
    if zero.any():
        out[zero] = 0.0
    tiny = (big < 2.0**-1021) & (big > 0.0)
    if tiny.any():  # pragma: no cover - subnormal distances do not occur in a scene
        pairs = zip(ax[tiny].tolist(), ay[tiny].tolist(), strict=True)
        out[tiny] = [math.hypot(a, b) for a, b in pairs]
    return out


def _two_prod(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(a b, its exact rounding error)`` by Dekker's product (what ``fma`` would give)."""
    p = a * b
    t = _SPLIT * a
    ah = t - (t - a)
    al = a - ah
    t = _SPLIT * b
    bh = t - (t - b)
    bl = b - bh
    err = ((ah * bh - p) + ah * bl + al * bh) + al * bl
    return p, err
