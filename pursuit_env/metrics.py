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

import functools
import itertools
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from pursuit_env.geometry import (
    hull_list,
    py_hypot,
    py_square,
    signed_distance_to_hull,
    signed_distance_to_hull_batch,
    signed_distance_to_hull_list,
    signed_distance_to_hull_of,
    team_metrics,
)

if TYPE_CHECKING:
    from pursuit_env.scenarios.base import MovingObstacle

_SMALL = 12
"""Up to this many pursuers, plain Python beats numpy's per-call overhead."""


@functools.cache
def _pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.triu_indices(n, 1)


def capture_distance(positions: np.ndarray, radius: np.ndarray) -> float:
    """d_c [m]: min distance between a pursuer's body and the evader's (last row)."""
    if len(positions) <= _SMALL + 1:
        pts = positions.tolist()
        ex, ey = pts[-1]
        re = float(radius[-1])
        best = math.inf
        for (x, y), r in zip(pts[:-1], radius.tolist(), strict=False):
            d = math.hypot(x - ex, y - ey) - r
            if d < best:
                best = d
        return max(0.0, best - re)
    d = np.sqrt(((positions[:-1] - positions[-1]) ** 2).sum(axis=1))
    return float(max(0.0, (d - radius[:-1] - radius[-1]).min()))


def _min_pair_d2(pts: list[list[float]]) -> float:
    """Smallest squared distance [m^2] between two of ``pts`` (inf for fewer than 2)."""
    best = math.inf
    n = len(pts)
    for i in range(n):
        xi, yi = pts[i]
        for j in range(i + 1, n):
            d2 = (xi - pts[j][0]) ** 2 + (yi - pts[j][1]) ** 2
            if d2 < best:
                best = d2
    return best


def min_pursuer_distance(pursuers: np.ndarray) -> float:
    """D_p [m]: the smallest centre distance between two pursuers (inf for one)."""
    n = len(pursuers)
    if n < 2:
        return math.inf
    if n <= _SMALL:
        return math.sqrt(_min_pair_d2(pursuers.tolist()))
    i, j = _pairs(n)
    diff = pursuers[i] - pursuers[j]
    return float(math.sqrt((diff * diff).sum(axis=1).min()))


def step_metrics(
    positions: np.ndarray, radius: np.ndarray, pursuer_obstacle_dist: np.ndarray
) -> dict[str, float | bool]:
    """d_c, d_e, encircled, D_o, D_p for ``positions`` (evader last) [m].

    ``pursuer_obstacle_dist`` is the ``(n, P)`` array of centre-to-part distances.
    """
    d_o = float(pursuer_obstacle_dist.min()) if pursuer_obstacle_dist.size else math.inf
    if len(positions) > _SMALL + 1:
        pursuers = positions[:-1]
        d_e = signed_distance_to_hull(positions[-1], pursuers)
        return {
            "capture_distance": capture_distance(positions, radius),
            "encirclement_distance": d_e,
            "encircled": bool(d_e <= 0.0),
            "min_obstacle_distance": d_o,
            "min_pursuer_distance": min_pursuer_distance(pursuers),
        }
    # few robots: the plain-Python paths of the three functions above, on one list
    pts = positions.tolist()
    ex, ey = pts[-1]
    others = pts[:-1]
    d_e = signed_distance_to_hull_list(ex, ey, others)
    re = float(radius[-1])
    best = math.inf
    for (x, y), r in zip(others, radius.tolist(), strict=False):
        d = math.hypot(x - ex, y - ey) - r
        if d < best:
            best = d
    d_p2 = _min_pair_d2(others)
    return {
        "capture_distance": max(0.0, best - re),
        "encirclement_distance": d_e,
        "encircled": d_e <= 0.0,
        "min_obstacle_distance": d_o,
        "min_pursuer_distance": math.sqrt(d_p2),
    }


def step_metrics_batch(
    positions: np.ndarray, radius: np.ndarray, pursuer_obstacle_dist: np.ndarray
) -> dict[str, np.ndarray]:
    """``step_metrics`` of M worlds at once, the same bits: ``(M,)`` arrays [m].

    ``positions`` ``(M, n + 1, 2)`` (evader last), ``radius`` ``(n + 1,)``,
    ``pursuer_obstacle_dist`` ``(M, n, P)``. The batched env (``pursuit_env.batched``)
    computes its worlds' metrics here; the same float operations as the plain-Python
    path above, over arrays (``py_hypot``, ``py_square`` round as ``math.hypot`` and
    ``x * x`` do), and tested against it bit for bit; with more than ``_SMALL`` pursuers
    ``step_metrics`` itself (its numpy path), world by world.
    """
    n = positions.shape[1] - 1
    m = len(positions)
    if n > _SMALL:  # many pursuers: step_metrics' numpy path, world by world (its bits)
        one = [step_metrics(positions[k], radius, pursuer_obstacle_dist[k]) for k in range(m)]
        return {
            key: np.array([o[key] for o in one], dtype=bool if key == "encircled" else float)
            for key in ("capture_distance", "encirclement_distance", "encircled",
                        "min_obstacle_distance", "min_pursuer_distance")
        }  # fmt: skip
    r = radius
    pe, pp = positions[:, -1], positions[:, :n]
    d = py_hypot(pp[..., 0] - pe[:, None, 0], pp[..., 1] - pe[:, None, 1]) - r[:n]
    dc = np.maximum(0.0, d.min(axis=1) - r[n])
    if pursuer_obstacle_dist.size:
        d_o = pursuer_obstacle_dist.reshape(m, -1).min(axis=1)
    else:
        d_o = np.full(m, np.inf)
    if n >= 2:
        i, j = _pairs(n)
        d2 = py_square(pp[:, i, 0] - pp[:, j, 0]) + py_square(pp[:, i, 1] - pp[:, j, 1])
        d_p = np.sqrt(d2.min(axis=1))
    else:
        d_p = np.full(m, np.inf)
    de, ok = signed_distance_to_hull_batch(pe, pp)
    for k in np.flatnonzero(~ok).tolist():
        de[k] = signed_distance_to_hull_list(float(pe[k, 0]), float(pe[k, 1]), pp[k].tolist())
    return {
        "capture_distance": dc,
        "encirclement_distance": de,
        "encircled": de <= 0.0,
        "min_obstacle_distance": d_o,
        "min_pursuer_distance": d_p,
    }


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
    samples: int = 400,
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
    obstacles (which only overrates them). If some heading is neither blocked nor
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
    exit_t = np.minimum(tx, ty) / ve  # (D,) seconds to the boundary
    s = np.linspace(0.0, 1.0, samples)
    t = exit_t[:, None] * s[None, :]  # (D, S)
    path = pe[None, None, :] + ve * t[..., None] * u[:, None, :]  # (D, S, 2)
    px, py = path[..., 0], path[..., 1]
    free = np.ones(directions, dtype=bool)
    for i in range(len(pp)):  # one pursuer at a time: (D, S) arrays, not (D, S, n, 2)
        dx = px - pp[i, 0]
        dy = py - pp[i, 1]
        d = np.sqrt(dx * dx + dy * dy)
        free &= ~(d - reach[i] <= speed[i] * t).any(axis=1)
    if free.any() and (len(obstacles) or len(moving_obstacles)):
        free[free] = ~straight_run_blocked(
            pe, u[free], exit_t[free], ve, float(radius[-1]), obstacles, moving_obstacles
        )
    return bool(free.any())


def evader_step_metrics(
    positions: np.ndarray,
    radius: np.ndarray,
    n_pursuers: int,
    evader_rows: Sequence[int],
    pursuer_obstacle_dist: np.ndarray,
) -> tuple[dict[str, float | bool], np.ndarray, np.ndarray]:
    """``step_metrics`` over several evaders: the scalar metrics and d_c, d_e per evader.

    Each evader's d_c and d_e are ``step_metrics`` of the pursuers and that evader alone
    (the same numbers as with one evader). The scalars over the evaders ``evader_rows``
    (rows of ``positions``; at least one): ``capture_distance`` the largest d_c (every
    evader in play is within it), ``encirclement_distance`` the largest d_e,
    ``encircled`` every one of them inside the hull; D_o and D_p are the pursuers'.

    Returns:
        the scalar dict (``step_metrics``'s keys) and ``(len(evader_rows),)`` arrays of
        d_c and d_e [m].
    """
    out, dc, de = evader_metric_lists(
        positions, radius, n_pursuers, evader_rows, pursuer_obstacle_dist
    )
    return out, np.array(dc, dtype=float), np.array(de, dtype=float)


def evader_metric_lists(
    positions: np.ndarray,
    radius: np.ndarray,
    n_pursuers: int,
    evader_rows: Sequence[int],
    pursuer_obstacle_dist: np.ndarray,
) -> tuple[dict[str, float | bool], list[float], list[float]]:
    """``evader_step_metrics`` with d_c and d_e [m] as lists of Python floats (the env's).

    The same numbers: the scalar dict is ``evader_step_metrics``'s, and the lists hold
    the values of its arrays, by position in ``evader_rows``.
    """
    n = n_pursuers
    dc: list[float] = []
    de: list[float] = []
    if n > _SMALL:  # many pursuers: step_metrics' numpy path, once per evader
        pp, rp = positions[:n], radius[:n]
        one: dict[str, float | bool] = {}
        for e in evader_rows:
            one = step_metrics(
                np.vstack([pp, positions[e : e + 1]]), np.append(rp, radius[e]),
                pursuer_obstacle_dist,
            )  # fmt: skip
            dc.append(float(one["capture_distance"]))
            de.append(float(one["encirclement_distance"]))
        d_o, d_p = one["min_obstacle_distance"], one["min_pursuer_distance"]
    else:  # step_metrics' plain-Python path, the pursuers' hull and D_p computed once
        fast = team_metrics(positions, radius, n, evader_rows)  # compiled, same bits
        if fast is not None:
            dc, de, d_p2 = fast
        else:
            pts = positions.tolist()
            rad = radius.tolist()
            others = pts[:n]
            hull = hull_list(others)
            for e in evader_rows:
                ex, ey = pts[e]
                best = math.inf
                for (x, y), r in zip(others, rad, strict=False):
                    d = math.hypot(x - ex, y - ey) - r
                    if d < best:
                        best = d
                dc.append(max(0.0, best - rad[e]))
                de.append(signed_distance_to_hull_of(ex, ey, hull))
            d_p2 = _min_pair_d2(others)
        pod = pursuer_obstacle_dist
        d_o = float(pod.min()) if pod.size else math.inf
        d_p = math.sqrt(d_p2)
    worst_de = _array_max(de)
    out = {
        "capture_distance": _array_max(dc),
        "encirclement_distance": worst_de,
        "encircled": bool(worst_de <= 0.0),
        "min_obstacle_distance": d_o,
        "min_pursuer_distance": d_p,
    }
    return out, dc, de


def _array_max(values: list[float]) -> float:
    """``float(np.array(values).max())`` [m] of a non-empty list, in plain Python.

    The same value: a maximum is one of the values. Where numpy's choice could differ
    from Python's ``max`` (a NaN anywhere, or a largest value of 0, whose sign numpy's
    vector loops may pick differently among 0.0 and -0.0), numpy decides.
    """
    best = max(values)
    if best == 0.0 or math.isnan(sum(values)):
        return float(np.array(values).max())
    return best
