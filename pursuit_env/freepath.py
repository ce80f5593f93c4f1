"""The engine's free path, compiled: commands, reach, the no-contact test, free sub-steps.

One loop over the worlds (numba, like ``pursuit_env.rules.kernels``): at N = 1 it costs
a microsecond where the same numpy expressions pay their call overhead per operation,
and at N = 1024 it runs at array speed. ``pursuit_env.engine`` documents the test; the
dynamics are ``dynamics.substep_rows``, the function pymunk's slow path applies too.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from pursuit_env.dynamics import substep_rows


@njit(cache=True)
def unit_commands(u: np.ndarray) -> None:
    """Scale each command of ``u`` ``(N, A, 2)`` longer than 1 onto the unit disk, in place.

    A finite command so large that its length overflows is divided by its largest
    component first.
    """
    for k in range(u.shape[0]):
        for i in range(u.shape[1]):
            x, y = u[k, i, 0], u[k, i, 1]
            if x * x + y * y <= 1.0:
                continue
            norm = math.hypot(x, y)
            if not math.isfinite(norm):
                big = max(abs(x), abs(y))
                x, y = x / big, y / big
                norm = math.hypot(x, y)
            u[k, i, 0] = x / max(norm, 1.0)
            u[k, i, 1] = y / max(norm, 1.0)


@njit(cache=True)
def plan_step(
    u: np.ndarray,
    pos: np.ndarray,
    vel: np.ndarray,
    acc: np.ndarray,
    odist: np.ndarray,
    onear: np.ndarray,
    present: np.ndarray,
    clean: np.ndarray,
    orders: np.ndarray,
    speed: np.ndarray,
    accel: np.ndarray,
    jerk: np.ndarray,
    radius: np.ndarray,
    dt: float,
    substeps: int,
    static_parts: int,
    mover_travel: np.ndarray,
    margin: float,
    new_pos: np.ndarray,
    new_vel: np.ndarray,
    new_acc: np.ndarray,
    passed: np.ndarray,
) -> int:
    """Test every world for a possible contact this step and integrate the free ones.

    ``u`` ``(N, A, 2)`` unit-disk commands; ``pos``, ``vel``, ``acc`` ``(N, A, 2)`` the
    state [m, m/s, m/s^2]; ``odist`` ``(N, A, P)`` / ``onear`` ``(N, A, P, 2)`` each
    centre's distance [m] and nearest point on every part (the first ``static_parts``
    static, then one per moving obstacle, which travels at most ``mover_travel`` [m] in
    the step); ``present`` ``(N, A)`` the robots in play (the others touch nothing);
    ``clean`` ``(N,)`` worlds without a cached contact. ``passed[k]``: world k can have
    no contact (every gap stays above ``margin`` [m]); a world that passed and is clean
    is free: its new state goes to ``new_pos``, ``new_vel``, ``new_acc`` with chipmunk's
    contact-free float operations (the others' rows are left alone). Returns how many
    worlds are free.

    Each body's travel is bounded by its reach: ``|u| v_max dt`` for a single
    integrator, ``v_max dt`` for the others (they clip their speed), grown by 1e-9
    relative (round-off). A single integrator moves along the straight segment
    ``u v_max dt``; its distance to a static convex part (or two of them, their centre
    distance) is convex along it, so it stays above ``f(0) + min(0, f'(0))``.
    """
    big, a = pos.shape[0], pos.shape[1]
    parts = odist.shape[2]
    h = dt / substeps
    reach = np.empty(a)
    disp = np.empty((a, 2))
    free = 0
    for k in range(big):
        for i in range(a):
            step = speed[i] * dt
            if orders[i] == 1:
                mag = math.hypot(u[k, i, 0], u[k, i, 1])
                reach[i] = (mag * step) * (1.0 + 1e-9) + 1e-12
            else:
                reach[i] = step * (1.0 + 1e-9) + 1e-12
            disp[i, 0] = u[k, i, 0] * step
            disp[i, 1] = u[k, i, 1] * step
        ok = True
        for i in range(a):
            if not ok:
                break
            if not present[k, i]:
                continue
            straight = orders[i] == 1
            for q in range(parts):
                d = odist[k, i, q]
                if q >= static_parts:
                    bound = d - reach[i] - mover_travel[q - static_parts]
                elif straight:
                    dot = (pos[k, i, 0] - onear[k, i, q, 0]) * disp[i, 0] + (
                        pos[k, i, 1] - onear[k, i, q, 1]
                    ) * disp[i, 1]
                    bound = d + min(dot, 0.0) / max(d, 1e-300)
                else:
                    bound = d - reach[i]
                if not bound - radius[i] > margin:
                    ok = False
                    break
        for i in range(a):
            if not ok:
                break
            if not present[k, i]:
                continue
            for j in range(i + 1, a):
                if not present[k, j]:
                    continue
                rx = pos[k, i, 0] - pos[k, j, 0]
                ry = pos[k, i, 1] - pos[k, j, 1]
                d = math.hypot(rx, ry)
                if orders[i] == 1 and orders[j] == 1:
                    dot = rx * (disp[i, 0] - disp[j, 0]) + ry * (disp[i, 1] - disp[j, 1])
                    bound = d + min(dot, 0.0) / max(d, 1e-300)
                else:
                    bound = d - (reach[i] + reach[j])
                if not bound - (radius[i] + radius[j]) > margin:
                    ok = False
                    break
        passed[k] = ok
        if not (ok and clean[k]):
            continue
        free += 1
        v = vel[k].copy()
        ac = acc[k].copy()
        p = pos[k].copy()
        for s in range(substeps):
            substep_rows(u[k], v, ac, orders, speed, accel, jerk, h, s == 0)
            for i in range(a):
                vx, vy = v[i, 0] + 0.0, v[i, 1] + 0.0
                p[i, 0] = p[i, 0] + vx * h
                p[i, 1] = p[i, 1] + vy * h
                v[i, 0] = vx * 1.0 + 0.0
                v[i, 1] = vy * 1.0 + 0.0
        for i in range(a):
            new_pos[k, i, 0], new_pos[k, i, 1] = p[i, 0], p[i, 1]
            if orders[i] == 1:
                new_vel[k, i, 0] = (p[i, 0] - pos[k, i, 0]) / dt
                new_vel[k, i, 1] = (p[i, 1] - pos[k, i, 1]) / dt
            else:
                new_vel[k, i, 0], new_vel[k, i, 1] = v[i, 0], v[i, 1]
            new_acc[k, i, 0], new_acc[k, i, 1] = ac[i, 0], ac[i, 1]
    return free
