"""The loops of the rules over N worlds, compiled by numba.

One source for one world and for many: a loop over the worlds costs about a microsecond
at N = 1 and runs at array speed at N = 1024, where a numpy expression pays its call
overhead per operation (tens of microseconds a step at N = 1). numba compiles each
function on its first call and caches the machine code beside this file
(``__pycache__``); ``NUMBA_DISABLE_JIT=1`` runs the same functions as plain Python.

Outcome codes are ``pursuit_env.Outcome``'s values.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from pursuit_env.shuttle import shuttle_offset

RUNNING, CAPTURED, ESCAPED, TIMEOUT, COLLIDED = 0, 1, 2, 3, 4


@njit(cache=True)
def inside_box(x: float, y: float, limit: np.ndarray) -> bool:
    """Whether (x, y) [m] lies in the box ``limit`` (x0, y0, x1, y1), edges included.

    The escape test: an evader escapes when its centre is not inside (NaN is not).
    """
    return limit[0] <= x <= limit[2] and limit[1] <= y <= limit[3]


@njit(cache=True)
def outside_points(points: np.ndarray, limit: np.ndarray, out: np.ndarray) -> None:
    """``out[i]`` = point ``points[i]`` [m] is not ``inside_box`` (in place)."""
    for i in range(points.shape[0]):
        out[i] = not inside_box(points[i, 0], points[i, 1], limit)


@njit(cache=True)
def settle_worlds(
    n: int,
    settings: np.ndarray,
    present: np.ndarray,
    dc: np.ndarray,
    de: np.ndarray,
    positions: np.ndarray,
    time: np.ndarray,
    steps: np.ndarray,
    new_contacts: np.ndarray,
    metrics: np.ndarray,
    contacts: np.ndarray,
    rule_code: np.ndarray,
    times: np.ndarray,
    counts: np.ndarray,
    flags: np.ndarray,
    out: np.ndarray,
    table: np.ndarray,
    evtable: np.ndarray,
) -> int:
    """Captures, escapes, the outcome, every robot's flags and the infos of N worlds.

    The rules of ``pursuit_env.rules.outcome``, over arrays packed by ``rules.Record``:

    * ``settings``: capture radius r_c [m], ``max_time`` [s], ``max_cycles`` (< 0:
      none), ``end_on_contact`` (0 / 1), then the space limit (x0, y0, x1, y1) [m] if
      there is one;
    * ``time`` ``(N,)`` [s], ``steps`` ``(N,)``; ``metrics`` ``(5, N)``: d_c, d_e, D_o,
      D_p [m] and the encircled flag (every evader in play inside the hull);
      ``contacts`` ``(N, K + 1)``: contacts so far by kind, then their total;
      ``rule_code``: the scenario rules' outcome per world (0: none);
    * the record, updated: ``times`` ``(N, 1 + 2m)`` first encirclement, each evader's
      capture and encirclement time [s]; ``counts`` ``(N, 3)`` evaders captured,
      escaped, the outcome code; ``flags`` ``(N, 2m)`` captured, escaped so far;
    * written: ``out`` ``(N, 3m + 2 + 2(n + m))`` bool: captured and escaped now,
      terminated, truncated, each robot's terminated and truncated, leaving; the infos
      into ``table`` and ``evtable`` (``fill_info_row``).

    Returns how many evaders were captured or escaped in this step.
    """
    big, a = present.shape
    m = a - n
    capture_radius, max_time = settings[0], settings[1]
    max_cycles, end_on_contact = settings[2], settings[3] != 0.0
    has_limit = settings.shape[0] == 8
    limit = settings[4:]
    ended = 0
    for k in range(big):
        t = time[k]
        if metrics[4, k] != 0.0 and math.isinf(times[k, 0]):
            times[k, 0] = t
        left = False
        for j in range(m):
            here = present[k, n + j]
            cap = here and dc[k, j] <= capture_radius
            esc = False
            if here and not cap and has_limit:
                esc = not inside_box(positions[k, n + j, 0], positions[k, n + j, 1], limit)
            out[k, j] = cap
            out[k, m + j] = esc
            if here and de[k, j] <= 0.0 and math.isinf(times[k, 1 + m + j]):
                times[k, 1 + m + j] = t
            if cap:
                times[k, 1 + j] = t
                flags[k, j] = True
                counts[k, 0] += 1
            if esc:
                flags[k, m + j] = True
                counts[k, 1] += 1
            if cap or esc:
                ended += 1
            elif here:
                left = True
        code = RUNNING
        if t >= max_time - 1e-9 or (max_cycles >= 0 and steps[k] >= max_cycles):
            code = TIMEOUT
        if rule_code[k] != RUNNING:
            code = rule_code[k]
        if not left:
            code = CAPTURED if counts[k, 0] == m else ESCAPED
        if end_on_contact:
            for i in range(n):
                if new_contacts[k, i] > 0:
                    code = COLLIDED
        counts[k, 2] = code
        tr = code == TIMEOUT
        te = code != RUNNING and not tr
        out[k, 2 * m] = te
        out[k, 2 * m + 1] = tr
        base = 2 * m + 2
        for i in range(a):
            own = i >= n and (out[k, i - n] or out[k, m + i - n])
            out[k, base + i] = te or own or not present[k, i]
            out[k, base + a + i] = tr and not own and present[k, i]
        for j in range(m):
            out[k, base + 2 * a + j] = (out[k, j] or out[k, m + j]) and not (te or tr)
        fill_info_row(k, metrics, contacts, time, times, counts, dc, de, table, evtable)
    return ended


@njit(cache=True)
def combine_rewards(
    n: int,
    team: np.ndarray,
    per: np.ndarray,
    own: np.ndarray,
    present: np.ndarray,
    out: np.ndarray,
) -> None:
    """Every robot's reward from the summed terms of each kind (in place into ``out``).

    ``team`` ``(N, m)`` (or ``(0, 0)``: no team term): the pursuers share the sum over
    the evaders in play (in evader order), evader j gets minus its own; then the
    pursuers' ``per`` ``(N, n)`` and every robot's ``own`` ``(N, n + m)`` are added (each
    ``(0, 0)`` when there is no such term); robots out of play get 0.
    """
    big, a = out.shape
    m = a - n
    has_team = team.shape[0] > 0
    has_per = per.shape[0] > 0
    has_own = own.shape[0] > 0
    for k in range(big):
        shared = 0.0
        if has_team:
            for j in range(m):
                v = team[k, j] if present[k, n + j] else 0.0
                shared += v
                out[k, n + j] = -v
        else:
            for j in range(m):
                out[k, n + j] = 0.0
        for i in range(n):
            r = shared
            if has_per:
                r = r + per[k, i]
            out[k, i] = r
        for i in range(a):
            r = out[k, i]
            if has_own:
                r = r + own[k, i]
            out[k, i] = r if present[k, i] else 0.0


@njit(cache=True)
def fill_info_row(
    k: int,
    metrics: np.ndarray,
    contacts: np.ndarray,
    time: np.ndarray,
    times: np.ndarray,
    counts: np.ndarray,
    dc: np.ndarray,
    de: np.ndarray,
    table: np.ndarray,
    evtable: np.ndarray,
) -> None:
    """World ``k``'s infos: row k of ``table`` (``SCALAR_INFO_KEYS``) and of ``evtable``.

    Arguments as ``settle_worlds``'; ``evtable`` ``(N, 4, m)``: each evader's d_c, d_e
    [m], capture and encirclement time [s].
    """
    m = dc.shape[1]
    for c in range(5):
        table[k, c] = metrics[c, k]
    kinds = contacts.shape[1]  # K kinds, then the total
    for c in range(kinds):
        table[k, 5 + c] = contacts[k, c]
    c = 5 + kinds
    table[k, c] = time[k]
    table[k, c + 1] = counts[k, 2]
    table[k, c + 2] = times[k, 0]
    table[k, c + 3] = counts[k, 0]
    table[k, c + 4] = counts[k, 1]
    table[k, c + 5] = counts[k, 0] / m
    for j in range(m):
        evtable[k, 0, j] = dc[k, j]
        evtable[k, 1, j] = de[k, j]
        evtable[k, 2, j] = times[k, 1 + j]
        evtable[k, 3, j] = times[k, 1 + m + j]


@njit(cache=True)
def fill_info(
    rows: np.ndarray,
    metrics: np.ndarray,
    contacts: np.ndarray,
    time: np.ndarray,
    times: np.ndarray,
    counts: np.ndarray,
    dc: np.ndarray,
    de: np.ndarray,
    table: np.ndarray,
    evtable: np.ndarray,
) -> None:
    """``fill_info_row`` of the worlds ``rows``."""
    for k in rows:
        fill_info_row(k, metrics, contacts, time, times, counts, dc, de, table, evtable)


@njit(cache=True)
def _hull(pts: np.ndarray, n: int, order: np.ndarray, hull: np.ndarray, eps: float) -> int:
    """The convex hull of ``pts[:n]`` [m] into ``hull`` (CCW), its vertex count.

    Andrew's monotone chain over the distinct points in lexicographic order, a turn kept
    when its cross product exceeds ``eps`` [m^2]. With fewer than 3 distinct points, or
    only collinear ones, ``hull`` holds the lowest and the highest point (one point: 1)
    and the count is 1 or 2: the hull is a point or a segment.
    """
    u = 0
    for i in range(n):  # insertion sort by (x, y), exact duplicates dropped
        x, y = pts[i, 0], pts[i, 1]
        dup = False
        for j in range(u):
            if pts[order[j], 0] == x and pts[order[j], 1] == y:
                dup = True
                break
        if dup:
            continue
        j = u
        u += 1
        while j > 0:
            px, py = pts[order[j - 1], 0], pts[order[j - 1], 1]
            if px < x or (px == x and py < y):
                break
            order[j] = order[j - 1]
            j -= 1
        order[j] = i
    h = 0
    if u >= 3:
        for step in range(2):  # the lower chain, then the upper one
            lo = h
            for t in range(u):
                i = order[t] if step == 0 else order[u - 1 - t]
                x, y = pts[i, 0], pts[i, 1]
                while h - lo >= 2:
                    ox, oy = hull[h - 2, 0], hull[h - 2, 1]
                    ax, ay = hull[h - 1, 0], hull[h - 1, 1]
                    if (ax - ox) * (y - oy) - (ay - oy) * (x - ox) > eps:
                        break
                    h -= 1
                hull[h, 0] = x
                hull[h, 1] = y
                h += 1
            h -= 1  # each chain without its last point
        if h >= 3:
            return h
    if u == 0:
        return 0
    first, last = order[0], order[u - 1]
    hull[0, 0], hull[0, 1] = pts[first, 0], pts[first, 1]
    hull[1, 0], hull[1, 1] = pts[last, 0], pts[last, 1]
    return 1 if u == 1 else 2


@njit(cache=True)
def _hull_distance(x: float, y: float, hull: np.ndarray, h: int) -> float:
    """Signed distance [m] from (x, y) to the hull of ``_hull`` (negative inside).

    A point or a segment (``h`` 1 or 2) has no inside: the distance is >= 0.
    """
    if h == 1:
        return math.hypot(x - hull[0, 0], y - hull[0, 1])
    if h == 2:
        ax, ay = hull[0, 0], hull[0, 1]
        ex, ey = hull[1, 0] - ax, hull[1, 1] - ay
        ll = ex * ex + ey * ey
        t = 0.0 if ll <= 0.0 else ((x - ax) * ex + (y - ay) * ey) / ll
        t = min(max(t, 0.0), 1.0)
        return math.hypot(x - (ax + t * ex), y - (ay + t * ey))
    inside = True
    best2 = math.inf
    ax, ay = hull[h - 1, 0], hull[h - 1, 1]
    for i in range(h):
        bx, by = hull[i, 0], hull[i, 1]
        ex, ey = bx - ax, by - ay
        rx, ry = x - ax, y - ay
        if ex * ry - ey * rx < 0.0:
            inside = False
        t = min(max((rx * ex + ry * ey) / (ex * ex + ey * ey), 0.0), 1.0)
        dx, dy = rx - t * ex, ry - t * ey
        best2 = min(best2, dx * dx + dy * dy)
        ax, ay = bx, by
    best = math.sqrt(best2)
    return -best if inside else best


@njit(cache=True)
def team_metrics(
    worlds: np.ndarray,
    positions: np.ndarray,
    radius: np.ndarray,
    n: int,
    present: np.ndarray,
    obstacle_distances: np.ndarray,
    dc: np.ndarray,
    de: np.ndarray,
    metrics: np.ndarray,
    eps: float,
) -> None:
    """The paper's metrics (``pursuit_env.metrics``) of the worlds ``worlds``, in place.

    ``positions`` ``(N, n + m, 2)`` [m], the pursuers first; ``radius`` ``(n + m,)``
    [m]; ``present`` ``(N, n + m)`` the robots in play; ``obstacle_distances``
    ``(N, R, P)`` [m] centre-to-part distances whose first ``n`` rows are the
    pursuers'. Each evader in play gets its d_c (the gap between its body and the
    nearest pursuer's, >= 0) and d_e (its signed distance to the pursuers' convex hull)
    in ``dc`` / ``de`` ``(N, m)``; an evader out of play keeps its values. ``metrics``
    ``(5, N)`` (``rules.METRIC_KEYS``' order): the largest d_c and d_e of the evaders in
    play, D_o (the smallest pursuer-part distance), D_p (the smallest pursuer-pursuer
    centre distance; ``inf`` with nothing to measure) and encircled (the largest d_e <=
    0). A world with no evader in play keeps its ``metrics`` column.
    """
    a = positions.shape[1]
    m = a - n
    parts = obstacle_distances.shape[2]
    order = np.empty(max(n, 1), np.int64)
    hull = np.empty((2 * n + 2, 2))
    for w in range(worlds.shape[0]):
        k = worlds[w]
        pts = positions[k]
        d_o = math.inf
        for i in range(n):
            for q in range(parts):
                d_o = min(d_o, obstacle_distances[k, i, q])
        d2 = math.inf
        for i in range(n):
            for j in range(i + 1, n):
                dx, dy = pts[i, 0] - pts[j, 0], pts[i, 1] - pts[j, 1]
                d2 = min(d2, dx * dx + dy * dy)
        h = _hull(pts, n, order, hull, eps)
        worst_dc = -math.inf
        worst_de = -math.inf
        for j in range(m):
            e = n + j
            if not present[k, e]:
                continue
            ex, ey = pts[e, 0], pts[e, 1]
            best = math.inf
            for i in range(n):
                best = min(best, math.hypot(pts[i, 0] - ex, pts[i, 1] - ey) - radius[i])
            dc[k, j] = max(0.0, best - radius[e])
            de[k, j] = _hull_distance(ex, ey, hull, h) if h else math.inf
            worst_dc = max(worst_dc, dc[k, j])
            worst_de = max(worst_de, de[k, j])
        if worst_dc == -math.inf:
            continue
        metrics[0, k] = worst_dc
        metrics[1, k] = worst_de
        metrics[2, k] = d_o
        metrics[3, k] = math.sqrt(d2)
        metrics[4, k] = 1.0 if worst_de <= 0.0 else 0.0


@njit(cache=True)
def shuttle_offsets(
    worlds: np.ndarray, time: np.ndarray, shuttles: np.ndarray, out: np.ndarray
) -> None:
    """``out[k, j]`` = ``shuttle_offset`` of shuttle j at ``time[k]`` for the ``worlds``.

    ``shuttles`` ``(M, 5)``: each one's phase, length [m], speed [m/s] and path [m].
    """
    for w in range(worlds.shape[0]):
        k = worlds[w]
        for j in range(shuttles.shape[0]):
            s = shuttles[j]
            x, y = shuttle_offset(time[k], s[0], s[1], s[2], s[3], s[4])
            out[k, j, 0] = x
            out[k, j, 1] = y
