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
