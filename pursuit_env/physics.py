"""The pymunk world: robot bodies, static and moving obstacles, and contact counts.

pymunk owns the bodies: robots are dynamic circles (infinite moment, no friction, no
bounce) whose velocity the dynamics sets; static obstacles are polygons on the static
body; moving obstacles are kinematic polygons that follow their shuttle exactly. Bodies
cannot pass through each other. Every contact that begins is counted by pair kind.
Imports neither pettingzoo nor the geometry of the controllers.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pymunk

try:  # pymunk's own cffi binding: the same C calls its properties make, minus the wrapper
    from pymunk._chipmunk import lib as _cp
except ImportError:  # pragma: no cover - another pymunk build
    _cp = None

from pursuit_env.scenarios import MovingObstacle

PURSUER, EVADER, STATIC, MOVING = 1, 2, 3, 4

CONTACT_KINDS = (
    "pursuer_obstacle",
    "pursuer_pursuer",
    "evader_obstacle",
    "pursuer_evader",
)
"""Pair kinds of counted contacts (moving obstacles count as obstacles)."""

_PAIRS = {
    (PURSUER, STATIC): "pursuer_obstacle",
    (PURSUER, MOVING): "pursuer_obstacle",
    (PURSUER, PURSUER): "pursuer_pursuer",
    (EVADER, STATIC): "evader_obstacle",
    (EVADER, MOVING): "evader_obstacle",
    (PURSUER, EVADER): "pursuer_evader",
}


class World:
    """A pymunk Space holding n pursuers, one evader and the obstacles.

    Args:
        radius: body radius per agent [m]; the last agent is the evader.
        static_parts: convex CCW polygons [m] of the static obstacles.
        moving: shuttling obstacles.
        substeps: fixed physics sub-steps per env step.
    """

    def __init__(
        self,
        radius: np.ndarray,
        static_parts: Sequence[np.ndarray],
        moving: Sequence[MovingObstacle],
        substeps: int,
    ) -> None:
        """Build the space (see the class docstring for the arguments)."""
        self.n_agents = len(radius)
        self.substeps = int(substeps)
        self.moving = tuple(moving)
        self.space = pymunk.Space(threaded=False)
        self.space.gravity = (0.0, 0.0)
        self.space.collision_slop = 1e-3
        self.bodies: list[pymunk.Body] = []
        self._owner: dict[pymunk.Shape, int] = {}
        for i, r in enumerate(radius):
            body = pymunk.Body(1.0, float("inf"))
            shape = pymunk.Circle(body, float(r))
            shape.collision_type = EVADER if i == self.n_agents - 1 else PURSUER
            shape.friction = 0.0
            shape.elasticity = 0.0
            self.space.add(body, shape)
            self.bodies.append(body)
            self._owner[shape] = i
        for part in static_parts:
            shape = pymunk.Poly(self.space.static_body, [tuple(v) for v in part])
            shape.collision_type = STATIC
            shape.friction = 0.0
            shape.elasticity = 0.0
            self.space.add(shape)
        self.moving_bodies: list[pymunk.Body] = []
        for mo in self.moving:
            body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            shape = pymunk.Poly(body, [tuple(v) for v in mo.vertices])
            shape.collision_type = MOVING
            shape.friction = 0.0
            shape.elasticity = 0.0
            self.space.add(body, shape)
            self.moving_bodies.append(body)
        self.contacts = dict.fromkeys(CONTACT_KINDS, 0)
        self.agent_contacts = np.zeros(self.n_agents, dtype=np.int64)
        self.n_contacts = 0
        for (a, b), kind in _PAIRS.items():
            self.space.on_collision(a, b, begin=self._begin, data=kind)
        self.time = 0.0
        self._cbodies = [b._body for b in self.bodies] if _cp is not None else None

    def _begin(self, arbiter: pymunk.Arbiter, space: pymunk.Space, kind: str) -> None:
        self.contacts[kind] += 1
        self.n_contacts += 1
        for shape in arbiter.shapes:
            i = self._owner.get(shape)
            if i is not None:
                self.agent_contacts[i] += 1

    def place(self, positions: np.ndarray, t: float = 0.0) -> None:
        """Put the robots at ``positions`` [m] at rest and the movers at time ``t`` [s]."""
        for body, p in zip(self.bodies, positions, strict=True):
            body.position = (float(p[0]), float(p[1]))
            body.velocity = (0.0, 0.0)
        self.time = float(t)
        self._place_movers(self.time)
        self.space.reindex_shapes_for_body(self.space.static_body)
        for body in self.moving_bodies:
            self.space.reindex_shapes_for_body(body)

    def _place_movers(self, t: float) -> None:
        for body, mo in zip(self.moving_bodies, self.moving, strict=True):
            body.position = mo.offset(t)
            body.velocity = mo.velocity(t)

    def positions(self) -> np.ndarray:
        """Robot positions ``(N, 2)`` [m]."""
        if self._cbodies is not None:
            get = _cp.cpBodyGetPosition
            return np.array([(q.x, q.y) for q in map(get, self._cbodies)])
        return np.array([tuple(b.position) for b in self.bodies])

    def velocities(self) -> np.ndarray:
        """Robot body velocities ``(N, 2)`` [m/s] (after contacts)."""
        if self._cbodies is not None:
            get = _cp.cpBodyGetVelocity
            return np.array([(q.x, q.y) for q in map(get, self._cbodies)])
        return np.array([tuple(b.velocity) for b in self.bodies])

    def set_velocities(self, v: np.ndarray) -> None:
        """Set every robot's body velocity [m/s] for the next sub-steps."""
        if self._cbodies is not None:
            put = _cp.cpBodySetVelocity
            for body, vxy in zip(self._cbodies, v.tolist(), strict=True):
                put(body, vxy)
            return
        for body, (vx, vy) in zip(self.bodies, v.tolist(), strict=True):
            body.velocity = (vx, vy)

    def substep(self, h: float) -> None:
        """Advance the space by one sub-step of ``h`` seconds."""
        if self.moving_bodies:
            self._place_movers(self.time)
        self.space.step(h)
        self.time += h

    def substeps_of(self, k: int, h: float) -> None:
        """``k`` sub-steps of ``h`` seconds (same result as ``substep`` k times).

        Without moving obstacles, once pymunk has checked the bodies (its first step),
        the loop calls chipmunk's ``cpSpaceStep`` directly with the space locked as
        ``Space.step`` does; nothing is added or removed during a step, so pymunk's
        deferred add/remove and post-step queues, the only other work of
        ``Space.step``, stay empty.
        """
        sp = self.space
        if self.moving_bodies or _cp is None or sp._bodies_to_check or sp._post_step_callbacks:
            for _ in range(k):
                self.substep(h)
            return
        step, ptr = _cp.cpSpaceStep, sp._space
        sp._locked = True
        try:
            for _ in range(k):
                step(ptr, h)
        finally:
            sp._locked = False
        self.time += k * h

    def mover_offsets(self, t: float | None = None) -> np.ndarray:
        """Translation of each moving obstacle at time ``t`` (default now) ``(M, 2)`` [m]."""
        t = self.time if t is None else t
        return np.array([mo.offset(t) for mo in self.moving]).reshape(-1, 2)
