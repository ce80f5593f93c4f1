"""The motion of a shuttling obstacle, one compiled function for every caller.

``scenarios.MovingObstacle.offset`` (pymunk's kinematic bodies, the views) and the
engine's per-world offsets (``rules.kernels.shuttle_offsets``) both call it.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def shuttle_offset(
    t: float, phase: float, length: float, speed: float, px: float, py: float
) -> tuple[float, float]:
    """A shuttling obstacle's translation [m] at time ``t`` [s] (a triangle wave).

    It runs from 0 to the path (``px``, ``py``) [m] of ``length`` [m] and back at
    ``speed`` [m/s], starting at ``phase`` of its cycle (0: offset 0, 0.5: the far end).
    """
    if length == 0.0 or speed == 0.0:
        return 0.0, 0.0
    s = (phase * 2.0 * length + speed * t) % (2.0 * length)
    f = (s if s <= length else 2.0 * length - s) / length
    return px * f, py * f
