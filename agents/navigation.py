"""The navigation density phi(p) = exp(-g(p) / lambda) of the paper's Section IV.

g(p) approximates the length of the shortest collision-free path from p to the evader:
Dijkstra on an 8-connected grid whose nodes within r_i of a static obstacle are
blocked (metrication error of an 8-connected grid: at most 8 %). The grid is a fixed
lattice (spacing ``h``) anchored at the world origin; a field is computed for a
window of it around the evader and the pursuers and reused until the evader moves to
another lattice node or the window no longer covers what is needed. The field is a
pure function of (obstacles, r_i, h, window, evader node), so robots that ask for the
same one share it from a small cache: a computational shortcut, not communication;
every robot would compute the same numbers. On the compiled path the field's Dijkstra
runs only as far as its readers need and resumes for the next one (``Field``,
``kernel.GridSearch``): the values read are the full field's, bit for bit.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Sequence
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from agents import kernel
from agents.quadrature import SUB_TRIANGLE_BARYCENTRES
from pursuit_env.geometry import EdgeSet
from pursuit_env.memo import PartsMemo

_CACHE: OrderedDict[tuple, Field] = OrderedDict()
_CACHE_SIZE = 16
WINDOW_STEP = 4.0
"""Windows are snapped outward to multiples of this [m], so they change rarely."""


class Field:
    """Geodesic distances [m] to the evader on a grid window (inf where blocked).

    With ``search`` (the compiled path's ``kernel.GridSearch``) the Dijkstra runs only
    as far as readers need: ``lookup`` (and ``kernel.grid_centroid``) first make the
    nodes they read final, ``g`` runs it to its end. No reader sees a tentative value, and every value
    read is the one the full field holds (the same bits: see ``GridSearch``). A read may
    advance the search, so one field is not to be read from several threads at once
    (nor is the cache).
    """

    __slots__ = ("_g", "h", "search", "shape", "x0", "y0")

    def __init__(self, x0: float, y0: float, h: float, g: np.ndarray, search: Any = None) -> None:
        """Node (0, 0) at (``x0``, ``y0``) [m], spacing ``h`` [m], distances ``g``.

        ``g`` ``(ny, nx)`` [m]: the full field, or ``search.g`` while ``search`` runs.
        """
        self.x0 = x0
        """x of node (0, 0) [m]."""
        self.y0 = y0
        """y of node (0, 0) [m]."""
        self.h = h
        """Grid spacing [m]."""
        self._g = g
        self.search = search
        """The search still filling ``g`` (None: ``g`` is complete)."""
        self.shape: tuple[int, int] = g.shape
        """``(ny, nx)``: the window's node counts."""

    @property
    def g(self) -> np.ndarray:
        """``(ny, nx)`` distances [m], the complete field (the search run to its end)."""
        if self.search is not None and not self.search.complete:
            self.search.finish()
        return self._g

    def covers(self, lo: Sequence[float], hi: Sequence[float]) -> bool:
        """Whether the window contains the box ``lo``-``hi`` [m]."""
        ny, nx = self.shape
        return (
            self.x0 <= lo[0]
            and self.y0 <= lo[1]
            and self.x0 + (nx - 1) * self.h >= hi[0]
            and self.y0 + (ny - 1) * self.h >= hi[1]
        )

    def lookup(self, pts: np.ndarray) -> np.ndarray:
        """G at points ``(k, 2)`` [m] (nearest node; inf outside the window)."""
        ny, nx = self.shape
        ix = np.rint((pts[:, 0] - self.x0) / self.h).astype(np.intp)
        iy = np.rint((pts[:, 1] - self.y0) / self.h).astype(np.intp)
        ok = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
        if self.search is not None and not self.search.complete:
            self.search.settle_nodes(iy[ok] * nx + ix[ok])
        out = np.full(len(pts), np.inf)
        out[ok] = self._g[iy[ok], ix[ok]]
        return out


_PART_BYTES: PartsMemo[tuple[bytes, ...]] = PartsMemo(
    lambda parts: tuple(np.asarray(p).tobytes() for p in parts)
)
_GRAPHS: OrderedDict[tuple, tuple[np.ndarray, sp.csr_matrix]] = OrderedDict()


def _key(parts: Sequence[np.ndarray], radius: float, h: float) -> tuple:
    """A hashable identity of (obstacles, r_i, h): the parts' bytes, memoised on them."""
    return (_PART_BYTES(parts), round(radius, 9), round(h, 9))


def geodesic_field(
    parts: Sequence[np.ndarray],
    radius: float,
    evader: Sequence[float],
    lo: Sequence[float],
    hi: Sequence[float],
    h: float = 0.4,
) -> Field:
    """The distance field to ``evader`` covering the box ``lo``-``hi`` [m].

    Nodes within ``radius`` [m] of a part of ``parts`` (convex CCW polygons) are blocked.
    Returns a cached field when one for the same evader node covers the box; the
    blocked mask and the grid graph of a window are cached too, so a new evader node
    costs one Dijkstra; on the compiled path it runs only as far as readers of the
    field need (``Field``).
    """
    base = _key(parts, radius, h)
    ex, ey = round(evader[0] / h), round(evader[1] / h)
    fast = kernel.AVAILABLE  # the compiled mask and Dijkstra (same field to round-off)
    for key, field in reversed(_CACHE.items()):
        if key[0] == base and key[1] == (ex, ey) and key[3] == fast and field.covers(lo, hi):
            _CACHE.move_to_end(key)
            return field
    s = WINDOW_STEP
    wx0 = math.floor(min(lo[0], evader[0]) / s) * s
    wy0 = math.floor(min(lo[1], evader[1]) / s) * s
    wx1 = math.ceil(max(hi[0], evader[0]) / s) * s
    wy1 = math.ceil(max(hi[1], evader[1]) / s) * s
    window = (wx0, wy0, wx1, wy1)
    gkey = (base, window, fast)
    graph = _GRAPHS.get(gkey)
    if graph is None:
        if fast:  # the mask and the search's graph of it
            mask = kernel.grid_mask(parts, radius, window, h)
            graph = (mask, kernel.GridGraph(mask))
        else:
            graph = _grid_graph(parts, radius, h, window)
        _GRAPHS[gkey] = graph
        while len(_GRAPHS) > _CACHE_SIZE:
            _GRAPHS.popitem(last=False)
    blocked, adjacency = graph  # compiled path: a kernel.GridGraph
    ny, nx = blocked.shape
    sj = int(min(max(ey - round(wy0 / h), 0), ny - 1))  # not np.clip: 10 us a call
    si = int(min(max(ex - round(wx0 / h), 0), nx - 1))
    if blocked[sj, si]:  # evader hugging an obstacle: start from the nearest free node
        fj, fi = np.nonzero(~blocked)
        if len(fj):
            k = int(np.argmin((fj - sj) ** 2 + (fi - si) ** 2))
            sj, si = int(fj[k]), int(fi[k])
    if fast:  # run only as far as the readers need (Field.search)
        search = kernel.GridSearch(adjacency, h, sj * nx + si)
        field = Field(float(wx0), float(wy0), float(h), search.g, search)
    else:
        g = dijkstra(adjacency, directed=False, indices=sj * nx + si).reshape(ny, nx)
        field = Field(float(wx0), float(wy0), float(h), g)
    _CACHE[(base, (ex, ey), window, fast)] = field
    while len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)
    return field


def _grid_graph(
    parts: Sequence[np.ndarray], radius: float, h: float, window: tuple[float, ...]
) -> tuple[np.ndarray, sp.csr_matrix]:
    """Blocked mask and 8-connected adjacency (no corner cutting) of a grid window."""
    wx0, wy0, wx1, wy1 = window
    nx = round((wx1 - wx0) / h) + 1
    ny = round((wy1 - wy0) / h) + 1
    xs = wx0 + h * np.arange(nx)
    ys = wy0 + h * np.arange(ny)
    blocked = np.zeros((ny, nx), dtype=bool)
    for part in parts:
        bx0, by0 = part.min(axis=0) - radius
        bx1, by1 = part.max(axis=0) + radius
        i0, i1 = np.searchsorted(xs, [bx0, bx1])
        j0, j1 = np.searchsorted(ys, [by0, by1])
        if i0 >= i1 or j0 >= j1:
            continue
        gx, gy = np.meshgrid(xs[i0:i1], ys[j0:j1])
        d, _ = EdgeSet([part]).distances(np.column_stack([gx.ravel(), gy.ravel()]))
        blocked[j0:j1, i0:i1] |= (d[:, 0] < radius).reshape(gy.shape)
    idx = np.arange(nx * ny).reshape(ny, nx)
    free = (~blocked).ravel()
    rows, cols, w = [], [], []
    diag = h * math.sqrt(2)
    for dj, di, cost in ((0, 1, h), (1, 0, h), (1, 1, diag), (1, -1, diag)):
        a = idx[0 : ny - dj, max(0, -di) : nx - max(0, di)].ravel()
        b = idx[dj:ny, max(0, di) : nx - max(0, -di)].ravel()
        ok = free[a] & free[b]
        if dj == 1 and di != 0:  # no corner cutting past a blocked node
            ok &= free[a + nx] & free[a + di]
        rows.append(a[ok])
        cols.append(b[ok])
        w.append(np.full(int(ok.sum()), cost))
    adjacency = sp.csr_matrix(
        (np.concatenate(w), (np.concatenate(rows), np.concatenate(cols))), shape=(nx * ny, nx * ny)
    )
    return blocked, adjacency


def cell_quadrature(
    cell: list[tuple[float, float]],
) -> tuple[list[tuple[float, float]], list[float]]:
    """Quadrature points [m] and weights [m^2] of a convex CCW cell.

    A fan of triangles from the first vertex, each split into 9 equal sub-triangles
    represented by their centroids: exact for the area and the centroid (linear
    integrands), a 9-point midpoint rule a triangle for the density. Plain Python:
    at these sizes it is twice as fast as the numpy version.
    """
    x0, y0 = cell[0]
    pts: list[tuple[float, float]] = []
    ws: list[float] = []
    m = len(SUB_TRIANGLE_BARYCENTRES)
    for k in range(1, len(cell) - 1):
        x1, y1 = cell[k]
        x2, y2 = cell[k + 1]
        a = 0.5 * abs((x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)) / m
        for b0, b1, b2 in SUB_TRIANGLE_BARYCENTRES:
            pts.append((b0 * x0 + b1 * x1 + b2 * x2, b0 * y0 + b1 * y1 + b2 * y2))
            ws.append(a)
    return pts, ws


def _centroid(
    pts: list[tuple[float, float]], ws: list[float], g: list[float], scale: float
) -> tuple[float, float] | None:
    finite = [v for v in g if v < math.inf]
    if not finite:
        return None
    gm = min(finite)
    sw = sx = sy = 0.0
    for (x, y), w, gg in zip(pts, ws, g, strict=True):
        if gg < math.inf:
            f = w * math.exp((gm - gg) / scale)
            sw += f
            sx += f * x
            sy += f * y
    if not sw > 0.0:
        return None
    return sx / sw, sy / sw


def weighted_centroid(
    cell: list[tuple[float, float]], field: Field, scale: float
) -> tuple[float, float] | None:
    """Centroid [m] of a convex cell under phi = exp(-g / scale), g from ``field``.

    None when no quadrature point carries weight (the cell lies outside the field or
    in blocked nodes only).
    """
    pts, ws = cell_quadrature(cell)
    return _centroid(pts, ws, field.lookup(np.asarray(pts)).tolist(), scale)


_GL = [(0.5 * (1.0 + x), 0.5 * w) for x, w in zip(*np.polynomial.legendre.leggauss(5), strict=True)]
"""5-point Gauss-Legendre nodes and weights on [0, 1]."""


def euclidean_centroid(
    cell: list[tuple[float, float]], target: tuple[float, float], scale: float
) -> tuple[float, float] | None:
    """Centroid [m] of a convex CCW cell under phi = exp(-||p - target|| / scale).

    The navigation density where every point of the cell sees the evader directly:
    there the shortest collision-free path is the straight line, g is exact.

    Integrated in polar coordinates about ``target`` over the signed triangles
    (target, v_k, v_k+1): the radial integrals are closed-form, e.g.
    int_0^R e^(-r/l) r dr = l^2 (1 - e^(-u) (1 + u)) with u = R / l, and only the
    angle is sampled (composite 5-point Gauss-Legendre, finer where the edge is far
    relative to l). The constant terms sum to 2 pi l^2 (target inside) or 0 over the
    closed polygon and are taken exactly, and everything is scaled by e^(u_min), so a
    cell tens of metres long or far from the evader keeps full precision: a fixed
    point rule misplaced the centroid by metres once the cell outgrew l.
    """
    tx, ty = target
    k = len(cell)
    if k < 3:
        return None
    lam = float(scale)
    edges = []
    total = 0.0
    hmin = math.inf
    for i in range(k):
        ax, ay = cell[i][0] - tx, cell[i][1] - ty
        bx, by = cell[(i + 1) % k][0] - tx, cell[(i + 1) % k][1] - ty
        cross = ax * by - ay * bx
        sweep = math.atan2(cross, ax * bx + ay * by)
        ex, ey = bx - ax, by - ay
        ll = ex * ex + ey * ey
        if ll <= 0.0 or sweep == 0.0:
            continue
        h = abs(cross) / math.sqrt(ll)  # distance from the target to the edge's line
        t = -(ax * ex + ay * ey) / ll  # foot of the perpendicular, as a + t (b - a)
        fx, fy = ax + t * ex, ay + t * ey
        tc = min(1.0, max(0.0, t))
        dseg = math.hypot(ax + tc * ex, ay + tc * ey)  # the target to the segment
        hmin = min(hmin, dseg)
        edges.append((math.atan2(ay, ax), sweep, h, math.atan2(fy, fx), dseg))
        total += sweep
    winding = 2.0 * math.pi * round(total / (2.0 * math.pi))
    if not edges:
        return None
    u_min = 0.0 if winding else hmin / lam
    m = mx = my = 0.0
    for th0, sweep, h, thn, dseg in edges:
        if dseg / lam - u_min > 25.0:  # below e^-25 of the largest term: nothing to add
            continue
        uh = h / lam
        pieces = max(1, math.ceil(abs(sweep) * math.sqrt(1.0 + uh) / 1.6))
        dth = sweep / pieces
        for q in range(pieces):
            base = th0 + q * dth
            for x, w in _GL:
                th = base + x * dth
                c = math.cos(th - thn)
                if c <= 1e-12:
                    continue
                u = uh / c
                e = math.exp(u_min - u) * w * dth
                m += e * (1.0 + u)
                r2 = e * (u * u + 2.0 * u + 2.0)
                mx += r2 * math.cos(th)
                my += r2 * math.sin(th)
    mass = winding * math.exp(u_min) - m if winding else -m
    if not mass > 0.0:
        return None
    return tx - lam * mx / mass, ty - lam * my / mass


def gaussian_centroid(
    cell: list[tuple[float, float]], target: tuple[float, float], sigma: float
) -> tuple[float, float] | None:
    """Centroid [m] of a convex cell under the Gaussian exp(-||p - target||^2 / 2 sigma^2)."""
    pts, ws = cell_quadrature(cell)
    tx, ty = target
    g = [(x - tx) ** 2 + (y - ty) ** 2 for x, y in pts]
    return _centroid(pts, ws, g, 2.0 * sigma * sigma)


def clear_cache() -> None:
    """Drop every cached field and grid graph."""
    _CACHE.clear()
    _GRAPHS.clear()
