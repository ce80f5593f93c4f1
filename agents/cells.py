"""Safe convex cells: Voronoi, buffered Voronoi and obstacle separators for one robot.

Controllers (B-ECBVC, OAVC, the evaders) build their cells here from what their
AgentView holds; the geometry primitives live in ``agents.geometry`` (and the compiled
port in ``agents.kernel``).

Only half-planes that can cut the cell are built: robots are taken nearest first and
the scan stops once a robot's bisector lies beyond the cell's farthest vertex (a robot
at distance d puts its buffered bisector at d/2 - r_i from p_i), obstacles likewise
(a separator lies at the obstacle's distance minus r_i). That keeps the cost of one
cell flat in the number of robots, and the cell exact.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from agents import kernel
from agents.geometry import (
    HalfPlane,
    bisector_halfplane,
    clip_polygon,
    point_polygon_distance,
    separating_halfplane,
    separating_halfplane_qp,
)
from agents.partindex import index_for
from pursuit_env.geometry import Point, point_segment_distance, swept_polygon


def _reach(poly: list[Point], px: float, py: float) -> float:
    return max(math.hypot(x - px, y - py) for x, y in poly) if poly else 0.0


def clip_robots(
    poly: list[Point],
    i: int,
    positions: np.ndarray | Sequence[Point],
    radii: Sequence[float],
    others: Sequence[int],
    buffer: bool = True,
    margin: float = 0.0,
    unbuffered: Sequence[int] = (),
) -> list[Point]:
    """Clip ``poly`` by robot i's Voronoi half-planes against the robots ``others``.

    Buffered (eq. 17: moved toward p_i by r_i, plus ``margin`` [m]) unless ``buffer`` is
    False or the robot is in ``unbuffered`` (the evader's bisector, eq. 17's a_ie row).
    """
    pos = positions.tolist() if isinstance(positions, np.ndarray) else positions
    px, py = pos[i]
    if len(others) > 16:  # numpy pays off once there are many robots
        arr = np.asarray(pos)
        idx = np.asarray(others, dtype=np.intp)
        d2 = ((arr[idx] - (px, py)) ** 2).sum(axis=1)
        order = idx[np.argsort(d2, kind="stable")].tolist()
    else:
        order = sorted(others, key=lambda j: (pos[j][0] - px) ** 2 + (pos[j][1] - py) ** 2)
    ri = float(radii[i])
    reach = _reach(poly, px, py)
    unbuf = set(unbuffered)
    for j in order:
        qx, qy = pos[j]
        d = math.hypot(qx - px, qy - py)
        b = 0.0 if (not buffer or j in unbuf) else ri + margin
        if d / 2.0 - b > reach:
            break
        nx, ny, c = bisector_halfplane((px, py), (qx, qy), b, tie=1 if i < j else -1)
        poly = clip_polygon(poly, nx, ny, c)
        if len(poly) < 3:
            return []
        reach = _reach(poly, px, py)
    return poly


def swept_regions(
    moving: Sequence[np.ndarray], velocities: np.ndarray | None, horizon: float
) -> list[np.ndarray]:
    """The regions moving obstacles sweep over ``horizon`` [s] at their velocities [m/s]."""
    if not len(moving):
        return []
    vel = np.zeros((len(moving), 2)) if velocities is None else velocities
    return [
        swept_polygon(m, float(v[0]) * horizon, float(v[1]) * horizon)
        for m, v in zip(moving, vel, strict=True)
    ]


def obstacle_halfplanes(
    p: Sequence[float],
    radius: float,
    parts: Sequence[np.ndarray],
    reach: float,
    moving: Sequence[np.ndarray] = (),
    moving_velocities: np.ndarray | None = None,
    horizon: float = 0.0,
    margin: float = 0.0,
    solver: str = "closed",
) -> list[HalfPlane]:
    """Buffered separating half-planes (eq. 16, 17) to every obstacle that can matter.

    A static part at distance d from p [m] matters when d - radius < ``reach`` (the
    cell's farthest vertex). A moving obstacle is replaced by the region it sweeps
    over ``horizon`` seconds at its current velocity.
    """
    px, py = float(p[0]), float(p[1])
    out: list[HalfPlane] = []
    buf = radius + margin
    index = index_for(parts)
    candidates = [index.vertices[k] for k in index.near(px, py, reach + buf)]
    candidates += [r.tolist() for r in swept_regions(moving, moving_velocities, horizon)]
    for pts in candidates:
        near = point_polygon_distance((px, py), pts)
        if near[0] - buf > reach:
            continue
        if solver == "qp":  # eq. (16) solved by OSQP: the general path, same answer
            nx, ny, c = separating_halfplane_qp((px, py), np.asarray(pts))
            out.append((nx, ny, c - buf))
        else:
            out.append(separating_halfplane((px, py), pts, buf, nearest=near))
    return out


def segment_blocked(
    a: Sequence[float], b: Sequence[float], parts: Sequence[np.ndarray], clearance: float
) -> bool:
    """Whether segment a-b passes within ``clearance`` [m] of any convex part.

    Through the compiled kernel when it is built (``agents.kernel``), else
    ``segment_blocked_py``.
    """
    if kernel.AVAILABLE:
        return kernel.segment_blocked(a, b, parts, clearance)
    return segment_blocked_py(a, b, parts, clearance)


def segment_blocked_py(
    a: Sequence[float], b: Sequence[float], parts: Sequence[np.ndarray], clearance: float
) -> bool:
    """``segment_blocked`` in plain Python (the reference of the compiled kernel)."""
    ax, ay, bx, by = float(a[0]), float(a[1]), float(b[0]), float(b[1])
    index = index_for(parts)
    half = 0.5 * math.hypot(bx - ax, by - ay)
    for k in index.near(0.5 * (ax + bx), 0.5 * (ay + by), half + clearance):
        cx, cy, rr = index.circles[k]
        if point_segment_distance(cx, cy, ax, ay, bx, by)[0] > rr + clearance:
            continue
        if _segment_polygon_distance(ax, ay, bx, by, index.vertices[k]) < clearance:
            return True
    return False


def _segment_polygon_distance(
    ax: float, ay: float, bx: float, by: float, pts: list[Point]
) -> float:
    """Distance [m] between segment a-b and a convex polygon (0 if they meet)."""
    dx, dy = bx - ax, by - ay
    best = min(point_polygon_distance((ax, ay), pts)[0], point_polygon_distance((bx, by), pts)[0])
    if best == 0.0:
        return 0.0
    cx, cy = pts[-1]
    for x, y in pts:
        ex, ey = x - cx, y - cy
        den = dx * ey - dy * ex
        if den != 0.0:  # proper crossing of the two segments
            t = ((cx - ax) * ey - (cy - ay) * ex) / den
            u = ((cx - ax) * dy - (cy - ay) * dx) / den
            if 0.0 <= t <= 1.0 and 0.0 <= u <= 1.0:
                return 0.0
        best = min(best, point_segment_distance(cx, cy, ax, ay, bx, by)[0])
        cx, cy = x, y
    return best
