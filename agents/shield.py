"""A safety shield for learned pursuers: keep each step inside B-ECBVC's safety cell.

``ShieldedPolicy(inner)`` wraps any Policy (in practice a learned pursuer:
``make_policy("maddpg", shield=True, checkpoint=...)``). Each ``act``:

1. The inner action ``u`` (scaled onto the unit disk, as the env does).
2. Its *target* (``action_target``): for a single integrator the point it takes the
   robot to in one step, p + u v_max dt (eq. 1); for a double or triple integrator the
   point where the robot comes to rest if it reaches the velocity ``u`` drives toward
   over the step (``dynamics.substep_rows`` over one step) and then brakes:
   ``becbvc.stopping_point`` at that velocity, the stop-aware reasoning of B-ECBVC's
   plain law.
3. The robot's safety cell S (``BECBVC.safety_cell``: the buffered bisectors to the
   other pursuers, the evader's bisector, the obstacle separators of eq. 16 moved by
   r_i, moving obstacles' swept regions; no E). A target inside S keeps ``u`` unchanged.
4. Otherwise the target is replaced by the point of S nearest to it, and that point is
   turned back into an action by B-ECBVC's step law (``step_toward``: eq. 13, no faster
   than it can stop there): for a single integrator the exact inverse of 2.

A robot outside S (a moving obstacle's sweep took its place) heads, as B-ECBVC does,
for the point of S nearest to where it would stop; an empty S gives the action that
tracks zero velocity.

Guarantee, single integrator: the executed step goes from p to a point of S (checked
after the action is rounded to float32; ``u`` is shortened toward 0 if rounding put it
outside), and S is convex and holds p, so the whole step stays in the buffered cell;
with every pursuer doing so, by the argument of the paper's Theorem 2 no two pursuers'
bodies and no pursuer and obstacle overlap. Double and triple integrators: only the
target of the *command* is kept in S; the velocity reached within the step can differ
(acceleration and jerk limits), so the stopping point after the step is in S only when
the plain law's velocity is reachable within one step, and the cells of later steps
need not hold the braking path. No contact-free guarantee, as for B-ECBVC's plain law.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from agents.base import Policy, velocity_action
from agents.becbvc import (
    BECBVC,
    OUTSIDE_TOL,
    stopping_point,
    stopping_speed,
)
from agents.geometry import nearest_point_in_convex, point_in_convex
from agents.params import MAX_MARGIN, number
from pursuit_env import AgentView
from pursuit_env.batch import act_all
from pursuit_env.dynamics import ORDER, substep_rows

Point = tuple[float, float]

ROUND_TOL = 1e-10
"""How far [m] outside S the float32-rounded single-integrator target may lie; beyond
it a float32 neighbour of the action is taken (rounding an action of norm 1 moves its
target by up to ~1e-8 m per 0.1 m of step)."""


def unit_disk(action: np.ndarray) -> np.ndarray:
    """``action`` as float64 ``(2,)``, scaled onto the unit disk where longer (as the env)."""
    u = np.asarray(action, dtype=np.float64).reshape(2)
    n = math.hypot(float(u[0]), float(u[1]))
    return u / n if n > 1.0 else u


def reached_velocity(view: AgentView, u: np.ndarray) -> np.ndarray:
    """The velocity [m/s] the command ``u`` (unit disk) drives this robot toward in one step.

    ``dynamics.substep_rows`` over one sub-step of dt: u v_max for a single
    integrator, v + u a_max dt (double), v + clip(a + u j_max dt, a_max) dt (triple),
    clipped to v_max: the inverse of ``velocity_action``'s tracking law.
    """
    i = view.index
    vel = np.array([view.velocity], dtype=np.float64)
    acc = np.array([view.acceleration], dtype=np.float64)
    substep_rows(
        np.array([u], dtype=np.float64), vel, acc, np.array([ORDER[view.dynamics]]),
        np.array([view.speed_limits[i]], dtype=np.float64),
        np.array([view.accel_limits[i]], dtype=np.float64),
        np.array([view.jerk_limits[i]], dtype=np.float64), view.dt, True,
    )  # fmt: skip
    return vel[0]


def action_target(view: AgentView, action: np.ndarray) -> Point:
    """The point [m] the shield keeps in the safety cell for ``action``.

    Single integrator: where the action takes the robot in one step, p + u v_max dt
    (no contact). Double and triple: ``stopping_point`` of the robot moving at the
    ``reached_velocity`` of the action, i.e. where it comes to rest if it brakes from
    there (B-ECBVC's plain law commands exactly the velocity whose stopping point is
    its target).
    """
    u = unit_disk(action)
    p = view.position
    if view.dynamics == "single":
        s = float(view.speed_limits[view.index]) * view.dt
        return float(p[0]) + float(u[0]) * s, float(p[1]) + float(u[1]) * s
    vel = np.array(view.velocities, dtype=np.float64)
    vel[view.index] = reached_velocity(view, u)
    return stopping_point(dataclasses.replace(view, velocities=vel))


def step_toward(view: AgentView, target: Point) -> np.ndarray:
    """B-ECBVC's step toward ``target`` [m] (eq. 13) as an action (float32, unit disk).

    v_max toward it, landing on it when it is nearer than v_max dt; a double or triple
    integrator also no faster than it can stop there (``stopping_speed``).
    """
    p = view.position
    dx, dy = target[0] - float(p[0]), target[1] - float(p[1])
    dist = math.hypot(dx, dy)
    step = min(view.speed_limit * view.dt, dist)
    if view.dynamics != "single":
        step = min(step, stopping_speed(view, dist) * view.dt)
    k = step / (dist * view.dt) if dist > 1e-12 else 0.0
    return velocity_action(view, (dx * k, dy * k))


def shield_action(view: AgentView, action: np.ndarray, cell: list[Point]) -> np.ndarray:
    """``action`` made safe against the safety ``cell`` (CCW convex polygon) [m].

    Returns ``action`` itself (as float32) when its ``action_target`` lies in ``cell``;
    else the ``step_toward`` the point of ``cell`` nearest to that target (see the
    module docstring for the robot outside its cell and the empty cell).
    """
    a = np.asarray(action, dtype=np.float32).reshape(2)
    if not cell:
        return velocity_action(view, (0.0, 0.0))
    px, py = float(view.position[0]), float(view.position[1])
    if not point_in_convex(px, py, cell, OUTSIDE_TOL):  # back into S first
        return step_toward(view, nearest_point_in_convex(stopping_point(view), cell))
    tx, ty = action_target(view, a)
    if point_in_convex(tx, ty, cell):
        return a
    out = step_toward(view, nearest_point_in_convex((tx, ty), cell))
    if view.dynamics == "single":  # float32 rounding may leave S by ~1e-8 m
        out = _rounded_inside(view, out, cell)
    return out


def _rounded_inside(view: AgentView, out: np.ndarray, cell: list[Point]) -> np.ndarray:
    """``out`` with its single-integrator target in ``cell`` (within ``ROUND_TOL``).

    Else the float32 neighbour of ``out`` (one ulp per component) whose target is
    inside and nearest, else ``out`` shortened toward 0 (p is in the cell).
    """
    x, y = action_target(view, out)
    if point_in_convex(x, y, cell, ROUND_TOL):
        return out
    best, best_d = None, math.inf
    for cx in (np.nextafter(out[0], np.float32(-2)), out[0], np.nextafter(out[0], np.float32(2))):
        for cy in (
            np.nextafter(out[1], np.float32(-2)),
            out[1],
            np.nextafter(out[1], np.float32(2)),
        ):
            c = np.array([cx, cy], dtype=np.float32)
            x2, y2 = action_target(view, c)
            d = math.hypot(x2 - x, y2 - y)
            if d < best_d and point_in_convex(x2, y2, cell, ROUND_TOL):
                best, best_d = c, d
    if best is not None:
        return best
    for k in (1.0 - 1e-6, 1.0 - 1e-3, 0.5, 0.0):  # p is in S: shorter steps approach it
        c = (out.astype(np.float64) * k).astype(np.float32)
        x, y = action_target(view, c)
        if point_in_convex(x, y, cell, ROUND_TOL):
            return c
    return c


class ShieldedPolicy:
    """A Policy whose every action is kept inside B-ECBVC's safety cell (module docstring).

    Args:
        inner: the Policy to shield (e.g. a ``LearnedPursuer``).
        margin: extra clearance [m] of every buffer of the cell (``BECBVC``'s margin).

    ``interventions`` counts the steps of the current episode whose action the shield
    changed; ``steps`` all steps.
    """

    def __init__(self, inner: Policy, margin: float = 1e-3) -> None:
        """See the class docstring."""
        if not isinstance(inner, Policy):
            raise TypeError(f"inner must be a Policy (reset and act), got {type(inner).__name__}")
        number("margin", margin, 0.0, MAX_MARGIN, unit="m")
        self.inner = inner
        self.cells = BECBVC(margin=float(margin), record_trace=False)
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        """Reset the inner policy (with ``seed``) and the counters."""
        self.inner.reset(seed)
        self.cells.reset()
        self.interventions = 0
        self.steps = 0

    def act(self, view: AgentView) -> np.ndarray:
        """The inner policy's action, replaced where its target leaves the safety cell."""
        return self._shielded(view, self.inner.act(view))

    @classmethod
    def act_many(cls, policies: list[ShieldedPolicy], views: list[AgentView]) -> np.ndarray:
        """``(len, 2)``: each ``policies[i].act(views[i])``, the inner policies together.

        The inner policies act through ``pursuit_env.batch.act_all`` (a learned one runs
        every robot's row at once), then each action is shielded on its own view.
        """
        raws = act_all([p.inner for p in policies], views)
        acts = [p._shielded(v, r) for p, v, r in zip(policies, views, raws, strict=True)]
        return np.array(acts, dtype=np.float32).reshape(len(policies), 2)

    def _shielded(self, view: AgentView, inner_action: Any) -> np.ndarray:
        """``inner_action`` checked, then kept inside this robot's safety cell; counted."""
        raw = np.asarray(inner_action)
        if raw.shape != (2,) or raw.dtype.kind not in "fiu" or not np.isfinite(raw).all():
            raise ValueError(f"{type(self.inner).__name__} returned {raw!r}: not 2 finite numbers")
        a = raw.astype(np.float32)
        out = shield_action(view, a, self.cells.safety_cell(view))
        self.steps += 1
        if not np.array_equal(out, a):
            self.interventions += 1
        return out
