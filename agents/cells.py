"""Safe convex cells: Voronoi, buffered Voronoi and obstacle separators for one robot.

Controllers (B-ECBVC, OAVC, the evaders) build their cells here from what their
AgentView holds; the geometry primitives live in ``pursuit_env.geometry``.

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

from pursuit_env.geometry import (
    HalfPlane,
    Point,
    bisector_halfplane,
    clip_polygon,
    point_polygon_distance,
    separating_halfplane,
    swept_polygon,
)

_BOUNDS: dict[int, tuple[np.ndarray, float, float, float]] = {}


def _bounding_circle(part: np.ndarray) -> tuple[float, float, float]:
    """Centre [m] and radius [m] of a circle holding ``part`` (cached per array)."""
    hit = _BOUNDS.get(id(part))
    if hit is not None and hit[0] is part:
        return hit[1], hit[2], hit[3]
    cx, cy = (float(v) for v in part.mean(axis=0))
    r = float(np.sqrt(((part - (cx, cy)) ** 2).sum(axis=1)).max())
    if len(_BOUNDS) > 4096:
        _BOUNDS.clear()
    _BOUNDS[id(part)] = (part, cx, cy, r)
    return cx, cy, r


def _reach(poly: list[Point], px: float, py: float) -> float:
    return max(math.hypot(x - px, y - py) for x, y in poly) if poly else 0.0


def clip_robots(
    poly: list[Point],
    i: int,
    positions: np.ndarray,
    radii: np.ndarray,
    others: Sequence[int],
    buffer: bool = True,
    margin: float = 0.0,
    unbuffered: Sequence[int] = (),
) -> list[Point]:
    """Clip ``poly`` by robot i's Voronoi half-planes against the robots ``others``.

    Buffered (eq. 17: moved toward p_i by r_i, plus ``margin`` [m]) unless ``buffer`` is
    False or the robot is in ``unbuffered`` (the evader's bisector, eq. 17's a_ie row).
    """
    px, py = float(positions[i, 0]), float(positions[i, 1])
    order = sorted(others, key=lambda j: (positions[j, 0] - px) ** 2 + (positions[j, 1] - py) ** 2)
    ri = float(radii[i])
    reach = _reach(poly, px, py)
    unbuf = set(unbuffered)
    for j in order:
        qx, qy = float(positions[j, 0]), float(positions[j, 1])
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


def obstacle_halfplanes(
    p: Sequence[float],
    radius: float,
    parts: Sequence[np.ndarray],
    reach: float,
    moving: Sequence[np.ndarray] = (),
    moving_velocities: np.ndarray | None = None,
    horizon: float = 0.0,
    margin: float = 0.0,
) -> list[HalfPlane]:
    """Buffered separating half-planes (eq. 16, 17) to every obstacle that can matter.

    A static part at distance d from p [m] matters when d - radius < ``reach`` (the
    cell's farthest vertex). A moving obstacle is replaced by the region it sweeps
    over ``horizon`` seconds at its current velocity.
    """
    px, py = float(p[0]), float(p[1])
    out: list[HalfPlane] = []
    polys = list(parts)
    if len(moving):
        vel = np.zeros((len(moving), 2)) if moving_velocities is None else moving_velocities
        polys += [
            swept_polygon(m, float(v[0]) * horizon, float(v[1]) * horizon)
            for m, v in zip(moving, vel, strict=True)
        ]
    for part in polys:
        cx, cy, rr = _bounding_circle(part)
        if math.hypot(cx - px, cy - py) - rr - radius - margin > reach:
            continue
        d, _ = point_polygon_distance((px, py), part)
        if d - radius - margin > reach:
            continue
        out.append(separating_halfplane((px, py), part, radius + margin))
    return out


def clip_planes(poly: list[Point], planes: Sequence[HalfPlane]) -> list[Point]:
    """``poly`` intersected with each half-plane in turn ([] when empty)."""
    for nx, ny, c in planes:
        poly = clip_polygon(poly, nx, ny, c)
        if len(poly) < 3:
            return []
    return poly


def inside(poly: list[Point], x: float, y: float, tol: float = 1e-9) -> bool:
    """Whether (x, y) lies in the convex CCW polygon ``poly`` (within ``tol`` m)."""
    k = len(poly)
    if k < 3:
        return False
    ax, ay = poly[-1]
    for bx, by in poly:
        ex, ey = bx - ax, by - ay
        le = math.hypot(ex, ey)
        if le > 0 and (ex * (y - ay) - ey * (x - ax)) / le < -tol:
            return False
        ax, ay = bx, by
    return True


def segment_blocked(
    a: Sequence[float], b: Sequence[float], parts: Sequence[np.ndarray], clearance: float
) -> bool:
    """Whether segment a-b passes within ``clearance`` [m] of any convex part."""
    ax, ay, bx, by = float(a[0]), float(a[1]), float(b[0]), float(b[1])
    for part in parts:
        lo = part.min(axis=0) - clearance
        hi = part.max(axis=0) + clearance
        if max(ax, bx) < lo[0] or min(ax, bx) > hi[0] or max(ay, by) < lo[1] or min(ay, by) > hi[1]:
            continue
        if _segment_polygon_distance(ax, ay, bx, by, part) < clearance:
            return True
    return False


def _segment_polygon_distance(
    ax: float, ay: float, bx: float, by: float, poly: np.ndarray
) -> float:
    """Distance [m] between segment a-b and a convex polygon (0 if they meet)."""
    from pursuit_env.geometry import point_segment_distance

    k = len(poly)
    dx, dy = bx - ax, by - ay
    best = min(point_polygon_distance((ax, ay), poly)[0], point_polygon_distance((bx, by), poly)[0])
    if best == 0.0:
        return 0.0
    for i in range(k):
        cx, cy = poly[i]
        ex, ey = poly[(i + 1) % k][0] - cx, poly[(i + 1) % k][1] - cy
        den = dx * ey - dy * ex
        if den != 0.0:  # proper crossing of the two segments
            t = ((cx - ax) * ey - (cy - ay) * ex) / den
            u = ((cx - ax) * dy - (cy - ay) * dx) / den
            if 0.0 <= t <= 1.0 and 0.0 <= u <= 1.0:
                return 0.0
        best = min(best, point_segment_distance(cx, cy, ax, ay, bx, by)[0])
    return best
