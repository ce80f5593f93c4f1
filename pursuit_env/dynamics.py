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
