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
    capture_radius: float,
    limit: np.ndarray,
    max_time: float,
    max_cycles: int,
    end_on_contact: bool,
    present: np.ndarray,
    dc: np.ndarray,
    de: np.ndarray,
    positions: np.ndarray,
    time: np.ndarray,
    steps: np.ndarray,
    new_contacts: np.ndarray,
    encircled: np.ndarray,
    rule_code: np.ndarray,
    captured: np.ndarray,
    escaped: np.ndarray,
    t_capture: np.ndarray,
    t_encircle: np.ndarray,
    first_enc: np.ndarray,
    n_captured: np.ndarray,
    n_escaped: np.ndarray,
    outcome: np.ndarray,
    cap_now: np.ndarray,
    esc_now: np.ndarray,
    term: np.ndarray,
    trunc: np.ndarray,
    robot_term: np.ndarray,
    robot_trunc: np.ndarray,
    leave: np.ndarray,
    metrics: np.ndarray,
    contacts: np.ndarray,
    n_contacts: np.ndarray,
    table: np.ndarray,
) -> int:
    """Captures, escapes, the outcome and every robot's flags of N worlds (in place).

    The rules of ``pursuit_env.rules.outcome``. ``limit``: the space limit (x0, y0, x1,
    y1) [m], or an empty array for none; ``max_cycles`` < 0: none; ``rule_code``: the
    scenario rules' outcome per world (0: none). The record arrays (``captured`` to
    ``outcome``) are updated; ``cap_now`` to ``leave`` are written, and each world's
    infos into ``table`` (``fill_info_row``: ``metrics`` ``(5, N)``, ``contacts``
    ``(N, K)`` and ``n_contacts`` ``(N,)`` so far). Returns how many evaders were
    captured or escaped in this step.
    """
    big, a = present.shape
    m = a - n
    has_limit = limit.shape[0] == 4
    ended = 0
    for k in range(big):
        t = time[k]
        if encircled[k] and math.isinf(first_enc[k]):
            first_enc[k] = t
        left = False
        for j in range(m):
            here = present[k, n + j]
            cap = here and dc[k, j] <= capture_radius
            esc = False
            if here and not cap and has_limit:
                x = positions[k, n + j, 0]
                y = positions[k, n + j, 1]
                esc = not inside_box(x, y, limit)
            cap_now[k, j] = cap
            esc_now[k, j] = esc
            if here and de[k, j] <= 0.0 and math.isinf(t_encircle[k, j]):
                t_encircle[k, j] = t
            if cap:
                t_capture[k, j] = t
                captured[k, j] = True
                n_captured[k] += 1
            if esc:
                escaped[k, j] = True
                n_escaped[k] += 1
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
            code = CAPTURED if n_captured[k] == m else ESCAPED
        if end_on_contact:
            for i in range(n):
                if new_contacts[k, i] > 0:
                    code = COLLIDED
        outcome[k] = code
        tr = code == TIMEOUT
        te = code != RUNNING and not tr
        term[k] = te
        trunc[k] = tr
        for i in range(a):
            own = i >= n and (cap_now[k, i - n] or esc_now[k, i - n])
            robot_term[k, i] = te or own or not present[k, i]
            robot_trunc[k, i] = tr and not own and present[k, i]
        for j in range(m):
            leave[k, j] = (cap_now[k, j] or esc_now[k, j]) and not (te or tr)
        fill_info_row(
            k, metrics, contacts, n_contacts, time, outcome, first_enc, n_captured, n_escaped,
            m, table,
        )  # fmt: skip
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
    n_contacts: np.ndarray,
    time: np.ndarray,
    outcome: np.ndarray,
    first_enc: np.ndarray,
    n_captured: np.ndarray,
    n_escaped: np.ndarray,
    m: int,
    table: np.ndarray,
) -> None:
    """World ``k``'s one-number infos into row k of ``table`` (``SCALAR_INFO_KEYS``).

    ``metrics`` ``(5, N)``: d_c, d_e, D_o, D_p [m] and the encircled flag.
    """
    for c in range(5):
        table[k, c] = metrics[c, k]
    kinds = contacts.shape[1]
    for c in range(kinds):
        table[k, 5 + c] = contacts[k, c]
    c = 5 + kinds
    table[k, c] = n_contacts[k]
    table[k, c + 1] = time[k]
    table[k, c + 2] = outcome[k]
    table[k, c + 3] = first_enc[k]
    table[k, c + 4] = n_captured[k]
    table[k, c + 5] = n_escaped[k]
    table[k, c + 6] = n_captured[k] / m


@njit(cache=True)
def fill_info(
    rows: np.ndarray,
    metrics: np.ndarray,
    contacts: np.ndarray,
    n_contacts: np.ndarray,
    time: np.ndarray,
    outcome: np.ndarray,
    first_enc: np.ndarray,
    n_captured: np.ndarray,
    n_escaped: np.ndarray,
    m: int,
    table: np.ndarray,
) -> None:
    """``fill_info_row`` of the worlds ``rows``."""
    for k in rows:
        fill_info_row(
            k, metrics, contacts, n_contacts, time, outcome, first_enc, n_captured, n_escaped,
            m, table,
        )  # fmt: skip
