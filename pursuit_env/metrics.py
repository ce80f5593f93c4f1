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
import math

import numpy as np

from pursuit_env.geometry import signed_distance_to_hull, signed_distance_to_hull_list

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


def straight_escape_exists(
    positions: np.ndarray,
    speed: np.ndarray,
    radius: np.ndarray,
    capture_radius: float,
    space_limit: tuple[float, float, float, float] | None,
    directions: int = 720,
    samples: int = 400,
) -> bool:
    """Whether the evader (last row) can leave the space limit by a straight run.

    It runs at v_e,max along one of ``directions`` headings; pursuer i intercepts if for
    some t before the exit it can be within capture reach of the evader's position
    then: ||p_e + v_e t u - p_i|| - (r_i + r_e + r_c) <= v_i t (obstacles ignored). If
    some heading is intercepted by no pursuer, no pursuit strategy can guarantee a
    capture within the limit from this configuration. False without a space limit.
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
    d = np.linalg.norm(path[:, :, None, :] - pp[None, None, :, :], axis=3)  # (D, S, n)
    caught = (d - reach[None, None, :] <= speed[:-1][None, None, :] * t[..., None]).any(axis=(1, 2))
    return bool((~caught).any())
