"""Integrator dynamics with norm limits, advanced inside the pymunk sub-steps.

An action is a command in the unit disk, scaled by the agent's limit:

===========  =========================  ======================================
dynamics     action means               state limits
===========  =========================  ======================================
``single``   velocity / v_max (eq. 1)   ||v|| <= v_max
``double``   acceleration / a_max       ||a|| <= a_max, ||v|| <= v_max
``triple``   jerk / j_max               ||j|| <= j_max, ||a|| <= a_max,
                                        ||v|| <= v_max
===========  =========================  ======================================

Within a step of dt the command is held; each sub-step of h = dt / substeps applies
``a <- clip(a + j h, a_max)`` (triple), ``v <- clip(v + a h, v_max)`` (double, triple)
and moves the bodies with v. Projection onto a disk is non-expansive, so the executed
change of a per sub-step never exceeds j_max h and that of v never exceeds a_max h.
After each sub-step, v is read back from pymunk, so a contact that stops a body also
stops its state.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

ORDER = {"single": 1, "double": 2, "triple": 3}


@njit(cache=True)
def _clip(x: float, y: float, limit: float) -> tuple[float, float]:
    """(x, y) scaled onto the disk of radius ``limit`` when longer."""
    n = math.sqrt(x * x + y * y)
    if n > limit:
        scale = limit / max(n, 1e-300)
        return x * scale, y * scale
    return x, y


@njit(cache=True)
def substep_rows(
    u: np.ndarray,
    vel: np.ndarray,
    acc: np.ndarray,
    orders: np.ndarray,
    speed: np.ndarray,
    accel: np.ndarray,
    jerk: np.ndarray,
    h: float,
    first: bool,
) -> None:
    """Before one physics sub-step of ``h`` [s]: apply the commands ``u`` ``(A, 2)`` in place.

    Triple integrators integrate jerk into acceleration (clipped to ``accel`` [m/s^2]),
    double integrators take ``u * accel``; both integrate acceleration into velocity
    (clipped to ``speed`` [m/s]). Single integrators are given ``u * speed`` at the
    ``first`` sub-step only; after it their velocity is what the physics left (contacts).
    ``orders`` holds each row's integrator order (1, 2, 3).
    """
    for i in range(u.shape[0]):
        o = orders[i]
        if o == 1:
            if first:
                vel[i, 0] = u[i, 0] * speed[i]
                vel[i, 1] = u[i, 1] * speed[i]
            continue
        if o == 3:
            gain = jerk[i] * h
            acc[i, 0], acc[i, 1] = _clip(
                acc[i, 0] + u[i, 0] * gain, acc[i, 1] + u[i, 1] * gain, accel[i]
            )
        else:
            acc[i, 0] = u[i, 0] * accel[i]
            acc[i, 1] = u[i, 1] * accel[i]
        vel[i, 0], vel[i, 1] = _clip(vel[i, 0] + acc[i, 0] * h, vel[i, 1] + acc[i, 1] * h, speed[i])
