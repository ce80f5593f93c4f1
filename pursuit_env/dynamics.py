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

import numpy as np

ORDER = {"single": 1, "double": 2, "triple": 3}


def clip_norm(x: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """Rows of ``x`` scaled onto the disk of radius ``limit`` where longer (in place)."""
    n = np.sqrt((x * x).sum(axis=1))
    scale = np.where(n > limit, limit / np.maximum(n, 1e-300), 1.0)
    x *= scale[:, None]
    return x


def substep_command(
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
    """Before one physics sub-step of ``h`` [s]: apply the commands ``u`` in place.

    Triple integrators integrate jerk into acceleration (clipped to ``accel`` [m/s^2]),
    double integrators take ``u * accel``; both integrate acceleration into velocity
    (clipped to ``speed`` [m/s]). Single integrators are given ``u * speed`` at the
    ``first`` sub-step only; after it their velocity is what the physics left (contacts).
    ``orders`` holds each row's integrator order (1, 2, 3).
    """
    single, double, triple = orders == 1, orders == 2, orders == 3
    if triple.any():
        acc[triple] += u[triple] * (jerk[triple] * h)[:, None]
        acc[triple] = clip_norm(acc[triple], accel[triple])
    if double.any():
        acc[double] = u[double] * accel[double][:, None]
    vel[~single] += acc[~single] * h
    vel[~single] = clip_norm(vel[~single], speed[~single])
    if first:
        vel[single] = u[single] * speed[single][:, None]
