"""The per-robot Policy protocol and helpers shared by controllers.

One Policy object per robot: the methods are distributed, so a robot decides from its
own AgentView and its own memory only.
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np

from pursuit_env import AgentView


@runtime_checkable
class Policy(Protocol):
    """A controller for one robot."""

    def reset(self, seed: int | None = None) -> None:
        """Forget the previous episode; seed any randomness."""

    def act(self, view: AgentView) -> np.ndarray:
        """An action in the robot's action space: Box(-1, 1, (2,))."""


def velocity_action(
    view: AgentView, v_des: np.ndarray | tuple[float, float], tau: float | None = None
) -> np.ndarray:
    """The action that tracks a desired velocity ``v_des`` [m/s] under any dynamics.

    ``single``: the velocity itself, normalised by the speed limit. ``double``: the
    acceleration ``(v_des - v) / tau``; ``triple``: the jerk that drives the acceleration
    toward that value in ``tau``. ``tau`` defaults to the step dt [s]. The result is
    scaled onto the unit disk.
    """
    i = view.index
    if view.dynamics == "single":
        vm = float(view.speed_limits[i])
        ux, uy = float(v_des[0]) / vm, float(v_des[1]) / vm
        n = math.hypot(ux, uy)
        if n > 1.0:
            ux, uy = ux / n, uy / n
        return np.array([ux, uy], dtype=np.float32)
    v_des = np.asarray(v_des, dtype=float)
    tau = view.dt if tau is None else tau
    if view.dynamics == "double":
        u = (v_des - view.velocity) / tau / view.accel_limits[i]
    else:
        a_des = (v_des - view.velocity) / tau
        a_des_n = np.linalg.norm(a_des)
        if a_des_n > view.accel_limits[i]:
            a_des = a_des * (view.accel_limits[i] / a_des_n)
        u = (a_des - view.acceleration) / tau / view.jerk_limits[i]
    n = float(np.hypot(u[0], u[1]))
    if n > 1.0:
        u = u / n
    return u.astype(np.float32)
