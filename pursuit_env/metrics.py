"""The paper's metrics at one step, from positions and obstacle distances.

===========================  =========================================================
info key                     meaning
===========================  =========================================================
``capture_distance``         d_c (eq. 3): min over pursuers of the distance between the
                             bodies, max(0, ||p_i - p_e|| - r_i - r_e) [m]
``encirclement_distance``    d_e (eq. 2): signed distance [m] from p_e to the convex
                             hull of the pursuers, negative inside
``encircled``                Definition 1: d_e <= 0
``min_obstacle_distance``    D_o: min over pursuers and obstacle parts of the distance
                             from the centre p_i to the obstacle [m]; safe is >= r_i
``min_pursuer_distance``     D_p: min over pursuer pairs of ||p_i - p_j|| [m]; safe is
                             >= r_i + r_j (2 r_i)
===========================  =========================================================

D_o and D_p are centre distances, as the paper's Fig. 7 and Fig. 8b plot them against
r_i and 2 r_i; d_c is between bodies, as eq. (3) defines it. Values with nothing to
measure (no obstacle, one pursuer) are ``inf``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from pursuit_env.geometry import EPS
from pursuit_env.rules.kernels import team_metrics

if TYPE_CHECKING:
    from pursuit_env.scenarios.base import MovingObstacle

_ONE = np.zeros(1, np.int64)
"""The world index of a one-world call of ``team_metrics``."""


def step_metrics(
    positions: np.ndarray, radius: np.ndarray, pursuer_obstacle_dist: np.ndarray
) -> dict[str, float | bool]:
    """d_c, d_e, encircled, D_o, D_p for ``positions`` (evader last) [m].

    ``pursuer_obstacle_dist`` is the ``(n, P)`` array of centre-to-part distances [m].
    One world of ``rules.kernels.team_metrics``, the env's own metrics.
    """
    out, _, _ = evader_step_metrics(
        positions, radius, len(positions) - 1, [len(positions) - 1], pursuer_obstacle_dist
    )
    return out


def evader_step_metrics(
    positions: np.ndarray,
    radius: np.ndarray,
    n_pursuers: int,
    evader_rows: Sequence[int],
    pursuer_obstacle_dist: np.ndarray,
) -> tuple[dict[str, float | bool], np.ndarray, np.ndarray]:
    """``step_metrics`` over several evaders: the scalar metrics and d_c, d_e per evader.

    Each evader's d_c and d_e are measured against the pursuers alone (the same numbers
    as with one evader). The scalars over the evaders ``evader_rows`` (rows of
    ``positions`` [m]; at least one): ``capture_distance`` the largest d_c (every evader
    in play is within it), ``encirclement_distance`` the largest d_e, ``encircled``
    every one of them inside the hull; D_o and D_p are the pursuers'.

    Returns:
        the scalar dict (``step_metrics``'s keys) and ``(len(evader_rows),)`` arrays of
        d_c and d_e [m].
    """
    n = int(n_pursuers)
    rows = [int(e) for e in evader_rows]
    if not rows:
        raise ValueError("evader_rows must name at least one evader")
    pos = np.ascontiguousarray(np.vstack([positions[:n], positions[rows]]), dtype=np.float64)[None]
    rad = np.ascontiguousarray(np.append(radius[:n], radius[rows]), dtype=np.float64)
    pod = np.asarray(pursuer_obstacle_dist, dtype=np.float64).reshape(n, -1)[None]
    m = len(rows)
    dc, de = np.full((1, m), math.inf), np.full((1, m), math.inf)
    rows5 = np.zeros((5, 1))
    team_metrics(_ONE, pos, rad, n, np.ones((1, n + m), bool), pod, dc, de, rows5, EPS)
    out: dict[str, float | bool] = {
        "capture_distance": float(rows5[0, 0]),
        "encirclement_distance": float(rows5[1, 0]),
        "encircled": bool(rows5[4, 0]),
        "min_obstacle_distance": float(rows5[2, 0]),
        "min_pursuer_distance": float(rows5[3, 0]),
    }
    return out, dc[0], de[0]


def capture_distance(positions: np.ndarray, radius: np.ndarray) -> float:
    """d_c [m]: min distance between a pursuer's body and the evader's (last row)."""
    n = len(positions) - 1
    return float(step_metrics(positions, radius, np.zeros((n, 0)))["capture_distance"])


def min_pursuer_distance(pursuers: np.ndarray) -> float:
    """D_p [m]: the smallest centre distance between two pursuers (inf for one)."""
    pts = np.vstack([pursuers, np.zeros((1, 2))])
    rad = np.zeros(len(pts))
    return float(step_metrics(pts, rad, np.zeros((len(pursuers), 0)))["min_pursuer_distance"])


def _point_segment_distance(p: np.ndarray, s0: np.ndarray, s1: np.ndarray) -> np.ndarray:
    """Distances [m] from points ``p`` to segments ``s0``-``s1`` (broadcast, last axis xy)."""
    d = s1 - s0
    dd = (d * d).sum(axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(dd > 0, ((p - s0) * d).sum(axis=-1) / dd, 0.0)
    t = np.clip(t, 0.0, 1.0)
    q = s0 + t[..., None] * d
    return np.sqrt(((p - q) ** 2).sum(axis=-1))


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def segment_polygon_distance(a: np.ndarray, b: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Distances [m] from segments ``a``-``b`` (each ``(D, 2)``) to a convex polygon.

    ``poly`` is a CCW ``(k, 2)`` vertex array [m]; 0 where a segment touches, crosses or
    lies inside it.
    """
    a = np.asarray(a, dtype=float)[:, None, :]  # (D, 1, 2)
    b = np.asarray(b, dtype=float)[:, None, :]
    p0 = np.asarray(poly, dtype=float)[None, :, :]  # (1, k, 2)
    p1 = np.roll(p0, -1, axis=1)
    # a proper crossing of the segment and an edge; touching is caught by the distances
    o1 = _cross(b - a, p0 - a)
    o2 = _cross(b - a, p1 - a)
    o3 = _cross(p1 - p0, a - p0)
    o4 = _cross(p1 - p0, b - p0)
    crossing = ((o1 * o2 < 0) & (o3 * o4 < 0)).any(axis=1)
    inside = (o3 >= 0).all(axis=1)  # ``a`` inside the CCW polygon
    d = np.minimum.reduce(
        [
            _point_segment_distance(a, p0, p1),
            _point_segment_distance(b, p0, p1),
            _point_segment_distance(p0, a, b),
            _point_segment_distance(p1, a, b),
        ]
    ).min(axis=1)
    return np.where(crossing | inside, 0.0, d)


def _turnarounds(mover: MovingObstacle, horizon: float) -> list[float]:
    """Times in (0, horizon) [s] at which a shuttling obstacle turns back."""
    length, v = mover.length, mover.speed
    if length == 0.0 or v == 0.0:
        return []
    # s(t) = 2 L phase + v t reaches a multiple of L at each end of the path
    s0 = 2.0 * length * mover.phase
    k = math.floor(s0 / length) + 1
    out = []
    while (t := (k * length - s0) / v) < horizon:
        out.append(t)
        k += 1
    return out


def straight_run_blocked(
    start: np.ndarray,
    heading: np.ndarray,
    exit_time: np.ndarray,
    speed: float,
    radius: float,
    obstacles: Sequence[np.ndarray] = (),
    moving_obstacles: Sequence[MovingObstacle] = (),
) -> np.ndarray:
    """Which straight runs a body meets an obstacle on before ``exit_time``.

    The body (radius ``radius`` [m]) starts at ``start`` [m] at time 0 and runs at
    ``speed`` [m/s] along each unit ``heading`` (``(D, 2)``) until ``exit_time``
    (``(D,)``, s). A run is blocked if the body comes closer than its radius to a static
    convex part (``obstacles``: CCW ``(k, 2)`` vertex arrays [m]) or to a moving obstacle
    where that obstacle is at the same time: its shuttle is known in advance, so between
    two turnarounds the run is a straight segment in the obstacle's frame and the test is
    exact (no sampling), the same as for a static part.

    Returns:
        ``(D,)`` bool array, True where the run is blocked.
    """
    start = np.asarray(start, dtype=float)
    heading = np.asarray(heading, dtype=float)
    exit_time = np.asarray(exit_time, dtype=float)
    blocked = np.zeros(len(heading), dtype=bool)
    end = start[None, :] + speed * exit_time[:, None] * heading
    a = np.broadcast_to(start, end.shape)
    for part in obstacles:
        blocked |= segment_polygon_distance(a, end, part) < radius
    horizon = float(exit_time.max()) if len(exit_time) else 0.0
    for mover in moving_obstacles:
        times = [0.0, *_turnarounds(mover, horizon), horizon]
        for ta, tb in itertools.pairwise(times):
            live = exit_time > ta  # runs still going in this piece
            if not live.any():
                break
            tb_d = np.minimum(tb, exit_time[live])
            oa = np.array(mover.offset(ta))
            # the offset at the piece's end, from its constant velocity on the piece
            vel = np.array(mover.velocity(0.5 * (ta + tb)))
            ob = oa[None, :] + (tb_d - ta)[:, None] * vel[None, :]
            ra = start[None, :] + speed * ta * heading[live] - oa[None, :]
            rb = start[None, :] + speed * tb_d[:, None] * heading[live] - ob
            hit = segment_polygon_distance(ra, rb, mover.vertices) < radius
            blocked[np.flatnonzero(live)[hit]] = True
    return blocked


def straight_escape_exists(
    positions: np.ndarray,
    speed: np.ndarray,
    radius: np.ndarray,
    capture_radius: float,
    space_limit: tuple[float, float, float, float] | None,
    directions: int = 720,
    *,
    obstacles: Sequence[np.ndarray] = (),
    moving_obstacles: Sequence[MovingObstacle] = (),
) -> bool:
    """Whether the evader (last row) can leave the space limit by a straight run.

    It runs at v_e,max along one of ``directions`` headings from time 0 until its centre
    leaves the limit. A heading is blocked if its body (r_e) meets an obstacle on the way:
    a static convex part of ``obstacles`` (CCW vertex arrays [m], e.g.
    ``Scenario.static_parts()``) or one of ``moving_obstacles`` where it is at that time
    (``straight_run_blocked``; the episode starts at time 0). Pursuer i intercepts if for
    some t before the exit it can be within capture reach of the evader's position then:
    ||p_e + v_e t u - p_i|| - (r_i + r_e + r_c) <= v_i t, pursuers going straight through
    obstacles (which only overrates them). That test is exact over every t in [0, T]: squared,
    it is a quadratic g(t) <= 0 whose least value on [0, T] is at an end (or, for a pursuer
    slower than the evader, at its vertex). If some heading is neither blocked nor
    intercepted, no pursuit strategy can guarantee a capture within the limit from this
    configuration. False without a space limit. With no obstacles given, obstacles are
    ignored (the result of earlier versions).
    """
    if space_limit is None:
        return False
    pe = positions[-1]
    pp = positions[:-1]
    ve = float(speed[-1])
    reach = radius[:-1] + radius[-1] + capture_radius
    x0, y0, x1, y1 = space_limit
    ang = np.linspace(0.0, 2 * np.pi, directions, endpoint=False)
    u = np.column_stack([np.cos(ang), np.sin(ang)])  # (D, 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(
            u[:, 0] > 0,
            (x1 - pe[0]) / u[:, 0],
            np.where(u[:, 0] < 0, (x0 - pe[0]) / u[:, 0], np.inf),
        )
        ty = np.where(
            u[:, 1] > 0,
            (y1 - pe[1]) / u[:, 1],
            np.where(u[:, 1] < 0, (y0 - pe[1]) / u[:, 1], np.inf),
        )
    exit_t = np.maximum(np.minimum(tx, ty) / ve, 0.0)  # (D,) seconds to the boundary
    free = np.ones(directions, dtype=bool)
    for i in range(len(pp)):  # exact: g(t) = |a + v_e t u|^2 - (reach + v_i t)^2 <= 0?
        a = pe - pp[i]
        vi = float(speed[i])
        qa = ve * ve - vi * vi
        qb = ve * (u @ a) - reach[i] * vi  # (D,)
        qc = float(a @ a - reach[i] * reach[i])
        low = np.minimum(qc, (qa * exit_t + 2.0 * qb) * exit_t + qc)  # the ends t = 0, T
        if qa > 0.0:  # convex (v_i < v_e): the vertex too, where it lies inside (0, T)
            tv = -qb / qa
            inside = (tv > 0.0) & (tv < exit_t)
            low = np.where(inside, np.minimum(low, qc - qb * qb / qa), low)
        free &= ~(low <= 0.0)
    if free.any() and (len(obstacles) or len(moving_obstacles)):
        free[free] = ~straight_run_blocked(
            pe, u[free], exit_t[free], ve, float(radius[-1]), obstacles, moving_obstacles
        )
    return bool(free.any())


def escapable(params: Any, positions: np.ndarray) -> bool:
    """Whether some evader of a start can run straight out (``straight_escape_exists``).

    ``params``: the env's resolved ``Params``; ``positions`` ``(n + m, 2)`` [m]. Each
    evader is tested against every pursuer, the scenario's static parts and moving
    obstacles (at their start). The ``escapable`` column of ``pursuit-eval`` and the start
    rule ``init="escapable"``.
    """
    n = params.n_pursuers
    sc = params.scenario
    for e in range(n, params.n_agents):
        keep = [*range(n), e]
        if straight_escape_exists(
            positions[keep], params.speed[keep], params.radius[keep], params.capture_radius,
            params.space_limit, obstacles=sc.static_parts(), moving_obstacles=sc.moving_obstacles,
        ):  # fmt: skip
            return True
    return False
