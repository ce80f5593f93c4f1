"""Controller geometry: cells, separators and nearest points (plain-Python references).

A robot's safe cell is its box cut by buffered Voronoi half-planes to its neighbours
(``bisector_halfplane``) and by max-margin separators from the obstacles
(``separating_halfplane``, the paper's eq. 16 as docs/errata.md corrects it). These are
the reference implementations: ``agents/kernel.py`` runs the compiled port
(``agents/_kernel.c``) of the same formulas and ``tests/pursuit_env/test_kernel.py`` compares the two.
Polygons are CCW vertex lists; all lengths are in metres. The env's own geometry
(hulls, d_e, batched point-polygon distances) is ``pursuit_env.geometry``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

Point = tuple[float, float]


def polygon_centroid(poly: np.ndarray | Sequence[Point]) -> tuple[float, float, float]:
    """Area [m^2] and area centroid ``(cx, cy)`` [m] of a simple polygon.

    Returns ``(area, cx, cy)`` with a non-negative area. A degenerate polygon (area
    below 1e-12 m^2) returns the mean of its vertices as the centroid.
    """
    pts = [(float(p[0]), float(p[1])) for p in poly]
    a2 = cx = cy = 0.0
    k = len(pts)
    for i in range(k):
        x0, y0 = pts[i]
        x1, y1 = pts[(i + 1) % k]
        c = x0 * y1 - x1 * y0
        a2 += c
        cx += (x0 + x1) * c
        cy += (y0 + y1) * c
    if abs(a2) < 2e-12:
        if k == 0:
            return 0.0, math.nan, math.nan
        return 0.0, sum(p[0] for p in pts) / k, sum(p[1] for p in pts) / k
    return abs(a2) / 2.0, cx / (3.0 * a2), cy / (3.0 * a2)


def _vertex_list(poly: np.ndarray | Sequence[Point]) -> list[Point]:
    """Vertices as a list of float pairs: Python arithmetic on numpy scalars is slow."""
    return poly.tolist() if isinstance(poly, np.ndarray) else list(poly)


def point_in_convex(
    px: float, py: float, poly: np.ndarray | Sequence[Point], tol: float = 0.0
) -> bool:
    """Whether point p lies in the CCW convex polygon (boundary included, ``tol`` m)."""
    pts = _vertex_list(poly)
    ax, ay = pts[-1]
    for bx, by in pts:
        ex, ey = bx - ax, by - ay
        cross = ex * (py - ay) - ey * (px - ax)
        if cross < 0.0 and (tol == 0.0 or cross < -tol * math.hypot(ex, ey)):
            return False
        ax, ay = bx, by
    return True


def point_polygon_distance(
    p: Sequence[float], poly: np.ndarray | Sequence[Point]
) -> tuple[float, Point]:
    """Distance [m] from p to a CCW convex polygon (0 inside) and its nearest point."""
    px, py = float(p[0]), float(p[1])
    pts = _vertex_list(poly)
    k = len(pts)
    if k == 1:
        return math.hypot(px - pts[0][0], py - pts[0][1]), (pts[0][0], pts[0][1])
    inside = k >= 3
    best2, bq = math.inf, (px, py)
    ax, ay = pts[-1] if k >= 3 else pts[0]
    for bx, by in pts if k >= 3 else pts[1:]:
        ex, ey = bx - ax, by - ay
        rx, ry = px - ax, py - ay
        if ex * ry - ey * rx < 0.0:
            inside = False
        ll = ex * ex + ey * ey
        t = 0.0 if ll <= 0.0 else (rx * ex + ry * ey) / ll
        t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
        qx, qy = ax + t * ex, ay + t * ey
        d2 = (px - qx) ** 2 + (py - qy) ** 2
        if d2 < best2:
            best2, bq = d2, (qx, qy)
        ax, ay = bx, by
    if inside:
        return 0.0, (px, py)
    return math.sqrt(best2), bq


# --------------------------------------------------------------------------- half-planes
HalfPlane = tuple[float, float, float]
"""``(nx, ny, c)``: the closed half-plane ``nx * x + ny * y <= c`` (n a unit vector)."""


def box_polygon(x0: float, y0: float, x1: float, y1: float) -> list[Point]:
    """The axis-aligned box as a CCW vertex list [m]."""
    return [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]


def clip_polygon(poly: list[Point], nx: float, ny: float, c: float) -> list[Point]:
    """Convex polygon (CCW vertex list) intersected with ``nx x + ny y <= c``.

    One Sutherland-Hodgman pass in plain Python (for polygons of about ten vertices,
    cheaper than a numpy or shapely call). Returns ``[]`` when nothing is left.
    """
    out: list[Point] = []
    k = len(poly)
    if k == 0:
        return out
    px, py = poly[-1]
    pv = nx * px + ny * py - c
    for qx, qy in poly:
        qv = nx * qx + ny * qy - c
        if qv <= 0.0:
            if pv > 0.0:
                t = pv / (pv - qv)
                out.append((px + t * (qx - px), py + t * (qy - py)))
            out.append((qx, qy))
        elif pv <= 0.0:
            t = pv / (pv - qv)
            out.append((px + t * (qx - px), py + t * (qy - py)))
        px, py, pv = qx, qy, qv
    return out


def clip_halfplanes(poly: list[Point], planes: list[HalfPlane]) -> list[Point]:
    """Convex polygon intersected with every half-plane in ``planes`` (may be [])."""
    for nx, ny, c in planes:
        poly = clip_polygon(poly, nx, ny, c)
        if len(poly) < 3:
            return []
    return poly


def bisector_halfplane(
    p: Sequence[float], q: Sequence[float], buffer: float = 0.0, tie: int = 1
) -> HalfPlane:
    """Voronoi half-plane of p against q, moved toward p by ``buffer`` [m].

    ``{x : n . x <= n . (p + q) / 2 - buffer}`` with ``n = (q - p) / ||q - p||`` (eq. 6 with
    the sign docs/errata.md corrects: a_ij = p_j - p_i). Coincident points have no bisector;
    the line through them with normal ``(tie, 0)`` splits them (``tie`` = +1 for one of
    the pair, -1 for the other) so both still get a valid cell.
    """
    dx, dy = q[0] - p[0], q[1] - p[1]
    d = math.hypot(dx, dy)
    if d < 1e-12:
        nx, ny = float(tie), 0.0
    else:
        nx, ny = dx / d, dy / d
    c = nx * (p[0] + q[0]) / 2.0 + ny * (p[1] + q[1]) / 2.0 - buffer
    return nx, ny, c


def separating_halfplane(
    p: Sequence[float],
    poly: np.ndarray | Sequence[Point],
    buffer: float = 0.0,
    nearest: tuple[float, Point] | None = None,
) -> HalfPlane:
    """Max-margin separator of point p from a convex obstacle, pushed onto it (eq. 16).

    Closed form of eq. (16) as docs/errata.md corrects it: the normal is the direction from p
    to the obstacle's nearest point q, and ``b = min_l n . psi_l`` moves the line onto the
    obstacle; ``buffer`` [m] then moves it back toward p (eq. 17: beta_io = r_i ||a_io||
    with ||n|| = 1). A point touching or inside the obstacle takes the outward normal of
    the edge it is least deep behind. Returns ``(nx, ny, c)``: keep ``n . x <= c``.
    ``nearest`` may pass ``point_polygon_distance(p, poly)`` when already known.
    """
    px, py = float(p[0]), float(p[1])
    pts = _vertex_list(poly)
    d, (qx, qy) = point_polygon_distance((px, py), pts) if nearest is None else nearest
    if d > 1e-9:
        nx, ny = (qx - px) / d, (qy - py) / d
    else:
        best = -math.inf
        nx = ny = 0.0
        ax, ay = pts[-1]
        for bx, by in pts:
            ex, ey = bx - ax, by - ay
            le = math.hypot(ex, ey)
            if le > 0.0:
                ox, oy = ey / le, -ex / le  # outward normal of a CCW edge
                s = ox * (px - ax) + oy * (py - ay)
                if s > best:
                    best, nx, ny = s, -ox, -oy
            ax, ay = bx, by
    c = min(nx * x + ny * y for x, y in pts)
    return nx, ny, c - buffer


def separating_halfplane_qp(p: Sequence[float], poly: np.ndarray, eps: float = 1e-9) -> HalfPlane:
    """Eq. (16) (corrected) solved as a QP by OSQP, then pushed onto the obstacle.

    ``min ||a||^2  s.t.  a . psi_l - b >= 1 (every vertex),  a . p - b <= -1``; the
    result is normalised and ``c = min_l n . psi_l``. The general path, kept to check
    the closed form (they agree to ~1e-9 at ``eps`` = 1e-9).
    """
    import osqp
    import scipy.sparse as sp

    verts = np.asarray(poly, dtype=float)
    m = len(verts)
    a_mat = np.zeros((m + 1, 3))
    a_mat[:m, :2] = verts
    a_mat[:m, 2] = -1.0
    a_mat[m, :2] = np.asarray(p, dtype=float)
    a_mat[m, 2] = -1.0
    lo = np.concatenate([np.ones(m), [-np.inf]])
    hi = np.concatenate([np.full(m, np.inf), [-1.0]])
    solver = osqp.OSQP()
    solver.setup(
        sp.csc_matrix(np.diag([2.0, 2.0, 0.0])),
        np.zeros(3),
        sp.csc_matrix(a_mat),
        lo,
        hi,
        eps_abs=eps,
        eps_rel=eps,
        max_iter=200000,
        polishing=True,
        verbose=False,
    )
    res = solver.solve(raise_error=False)
    a = np.asarray(res.x[:2], dtype=float)
    na = float(np.hypot(*a))
    if not np.all(np.isfinite(a)) or na == 0.0:
        raise ValueError(
            f"OSQP found no separator between {p} and the obstacle (status {res.info.status})"
        )
    nx, ny = a[0] / na, a[1] / na
    return nx, ny, float(min(nx * v[0] + ny * v[1] for v in verts))


def nearest_point_in_convex(p: Sequence[float], poly: list[Point]) -> Point:
    """The point of a convex polygon (CCW list) nearest to p [m] (p itself if inside)."""
    arr = np.asarray(poly, dtype=float)
    return point_polygon_distance(p, arr)[1]


def segment_exit(p: Sequence[float], a: Sequence[float], poly: list[Point]) -> Point:
    """The last point [m] of the segment p -> a inside a convex CCW polygon holding p.

    ``a`` itself when it lies inside; ``p`` when the polygon is degenerate. Each edge
    (u, w) bounds the half-plane left of it, cross(w - u, x - u) >= 0; along
    x = p + s (a - p) the largest s in [0, 1] keeping every one of them is taken.
    """
    px, py = float(p[0]), float(p[1])
    dx, dy = float(a[0]) - px, float(a[1]) - py
    s = 1.0
    k = len(poly)
    for i in range(k):
        ux, uy = poly[i]
        wx, wy = poly[(i + 1) % k]
        ex, ey = wx - ux, wy - uy
        slack = ex * (py - uy) - ey * (px - ux)  # >= 0: p inside this edge's half-plane
        rate = ex * dy - ey * dx  # d(slack)/ds
        if rate < 0.0:
            s = min(s, max(slack, 0.0) / -rate)
    return px + s * dx, py + s * dy
