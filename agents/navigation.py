"""The navigation density phi(p) = exp(-g(p) / lambda) of the paper's Section IV.

g(p) approximates the length of the shortest collision-free path from p to the evader:
Dijkstra on an 8-connected grid whose nodes within r_i of a static obstacle are
blocked (metrication error of an 8-connected grid: at most 8 %). The grid is a fixed
lattice (spacing ``h``) anchored at the world origin; a field is computed for a
window of it around the evader and the pursuers and reused until the evader moves to
another lattice node or the window no longer covers what is needed. The field is a
pure function of (obstacles, r_i, h, window, evader node), so robots that ask for the
same one share it from a small cache: a computational shortcut, not communication;
every robot would compute the same numbers.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from pursuit_env.geometry import EdgeSet

_CACHE: OrderedDict[tuple, Field] = OrderedDict()
_CACHE_SIZE = 16
WINDOW_STEP = 4.0
"""Windows are snapped outward to multiples of this [m], so they change rarely."""


@dataclass(frozen=True)
class Field:
    """Geodesic distances [m] to the evader on a grid window (inf where blocked)."""

    x0: float
    """x of node (0, 0) [m]."""
    y0: float
    """y of node (0, 0) [m]."""
    h: float
    """Grid spacing [m]."""
    g: np.ndarray
    """``(ny, nx)`` distances [m]."""

    def covers(self, lo: Sequence[float], hi: Sequence[float]) -> bool:
        """Whether the window contains the box ``lo``-``hi`` [m]."""
        ny, nx = self.g.shape
        return (
            self.x0 <= lo[0]
            and self.y0 <= lo[1]
            and self.x0 + (nx - 1) * self.h >= hi[0]
            and self.y0 + (ny - 1) * self.h >= hi[1]
        )

    def lookup(self, pts: np.ndarray) -> np.ndarray:
        """G at points ``(k, 2)`` [m] (nearest node; inf outside the window)."""
        ny, nx = self.g.shape
        ix = np.rint((pts[:, 0] - self.x0) / self.h).astype(np.intp)
        iy = np.rint((pts[:, 1] - self.y0) / self.h).astype(np.intp)
        ok = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
        out = np.full(len(pts), np.inf)
        out[ok] = self.g[iy[ok], ix[ok]]
        return out


def _key(parts: Sequence[np.ndarray], radius: float, h: float) -> tuple:
    return (tuple(p.tobytes() for p in parts), round(radius, 9), round(h, 9))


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
    Returns a cached field when one for the same evader node covers the box.
    """
    base = _key(parts, radius, h)
    ex, ey = round(evader[0] / h), round(evader[1] / h)
    for key, field in reversed(_CACHE.items()):
        if key[0] == base and key[1] == (ex, ey) and field.covers(lo, hi):
            _CACHE.move_to_end(key)
            return field
    s = WINDOW_STEP
    wx0 = math.floor(min(lo[0], evader[0]) / s) * s
    wy0 = math.floor(min(lo[1], evader[1]) / s) * s
    wx1 = math.ceil(max(hi[0], evader[0]) / s) * s
    wy1 = math.ceil(max(hi[1], evader[1]) / s) * s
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
    g = _dijkstra(blocked, h, (ey - round(wy0 / h), ex - round(wx0 / h)))
    field = Field(float(wx0), float(wy0), float(h), g)
    _CACHE[(base, (ex, ey), (wx0, wy0, wx1, wy1))] = field
    while len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)
    return field


def _dijkstra(blocked: np.ndarray, h: float, source: tuple[int, int]) -> np.ndarray:
    """Shortest 8-connected path lengths [m] from ``source`` over free nodes."""
    ny, nx = blocked.shape
    idx = np.arange(nx * ny).reshape(ny, nx)
    free = ~blocked
    sj, si = source
    sj = int(np.clip(sj, 0, ny - 1))
    si = int(np.clip(si, 0, nx - 1))
    if blocked[sj, si]:  # evader hugging an obstacle: start from the nearest free node
        fj, fi = np.nonzero(free)
        if len(fj) == 0:
            return np.full((ny, nx), np.inf)
        k = int(np.argmin((fj - sj) ** 2 + (fi - si) ** 2))
        sj, si = int(fj[k]), int(fi[k])
    rows, cols, w = [], [], []
    for dj, di, cost in ((0, 1, h), (1, 0, h), (1, 1, h * math.sqrt(2)), (1, -1, h * math.sqrt(2))):
        a = idx[0 : ny - dj, max(0, -di) : nx - max(0, di)]
        b = idx[dj:ny, max(0, di) : nx - max(0, -di)]
        ok = free.ravel()[a.ravel()] & free.ravel()[b.ravel()]
        if dj == 1 and di != 0:  # no corner cutting past a blocked node
            ok &= free.ravel()[(a + nx).ravel()] & free.ravel()[(a + di).ravel()]
        rows.append(a.ravel()[ok])
        cols.append(b.ravel()[ok])
        w.append(np.full(int(ok.sum()), cost))
    r = np.concatenate(rows)
    c = np.concatenate(cols)
    graph = sp.csr_matrix((np.concatenate(w), (r, c)), shape=(nx * ny, nx * ny))
    dist = dijkstra(graph, directed=False, indices=int(idx[sj, si]))
    return dist.reshape(ny, nx)


def weighted_centroid(
    cell: list[tuple[float, float]], field: Field, scale: float, samples: int = 24
) -> tuple[float, float] | None:
    """Centroid [m] of a convex cell under phi = exp(-g / scale); None if no weight.

    The cell (CCW vertex list) is sampled on a ``samples x samples`` lattice over its
    bounding box; lattice points outside the cell or where g is inf weigh nothing.
    """
    arr = np.asarray(cell, dtype=float)
    lo, hi = arr.min(axis=0), arr.max(axis=0)
    u = (np.arange(samples) + 0.5) / samples
    gx, gy = np.meshgrid(lo[0] + u * (hi[0] - lo[0]), lo[1] + u * (hi[1] - lo[1]))
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    e = np.roll(arr, -1, axis=0) - arr
    rel = pts[:, None, :] - arr[None, :, :]
    inside = (e[None, :, 0] * rel[..., 1] - e[None, :, 1] * rel[..., 0] >= 0).all(axis=1)
    pts = pts[inside]
    if len(pts) == 0:
        return None
    g = field.lookup(pts)
    ok = np.isfinite(g)
    if not ok.any():
        return None
    w = np.exp(-(g[ok] - g[ok].min()) / scale)
    c = (pts[ok] * w[:, None]).sum(axis=0) / w.sum()
    return float(c[0]), float(c[1])


def clear_cache() -> None:
    """Drop every cached field."""
    _CACHE.clear()
