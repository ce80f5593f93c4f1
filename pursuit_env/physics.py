"""The pymunk world: robot bodies, static and moving obstacles, and contact counts.

pymunk owns the bodies: robots are dynamic circles (infinite moment, no friction, no
bounce) whose velocity the dynamics sets; static obstacles are polygons on the static
body; moving obstacles are kinematic polygons that follow their shuttle exactly. Bodies
cannot pass through each other. Every contact that begins is counted by pair kind.
Imports neither pettingzoo nor the geometry of the controllers.

pymunk has no continuous collision detection: a body that moves too far in one
sub-step, or presses into a contact for several, can come out on the far side of a
thin obstacle or of another body. ``substeps_needed`` chooses the sub-step count that
keeps the worst penetration below half the depth at which that happens (see
docs/robustness.md).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pymunk

from pursuit_env import chipmunk
from pursuit_env.dynamics import substep_rows
from pursuit_env.scenarios import MovingObstacle

PURSUER, EVADER, STATIC, MOVING = 1, 2, 3, 4

CONTACT_KINDS = (
    "pursuer_obstacle",
    "pursuer_pursuer",
    "evader_obstacle",
    "pursuer_evader",
    "evader_evader",
)
"""Pair kinds of counted contacts (moving obstacles count as obstacles; two evaders touch
only with several evaders)."""

_PAIRS = {
    (PURSUER, STATIC): "pursuer_obstacle",
    (PURSUER, MOVING): "pursuer_obstacle",
    (PURSUER, PURSUER): "pursuer_pursuer",
    (EVADER, STATIC): "evader_obstacle",
    (EVADER, MOVING): "evader_obstacle",
    (PURSUER, EVADER): "pursuer_evader",
    (EVADER, EVADER): "evader_evader",
}


COLLISION_BIAS = pymunk.Space().collision_bias
"""pymunk's default penetration left after one second of correction (0.9^60)."""

SAFE_FRACTION = 0.5
"""Worst penetration allowed, as a fraction of the depth at which a body passes through."""

MAX_SUBSTEPS = 10_000
"""Most sub-steps per env step the env accepts; a configuration needing more is refused."""


def min_width(polygon: np.ndarray) -> float:
    """Width [m] of a convex polygon: its thickness across its thinnest direction.

    The smallest, over its edges, of the farthest vertex's distance from the edge's line.
    """
    pts = np.asarray(polygon, dtype=float)
    edge = np.roll(pts, -1, axis=0) - pts
    length = np.hypot(edge[:, 0], edge[:, 1])
    keep = length > 0
    rel = pts[None, :, :] - pts[keep][:, None, :]
    cross = edge[keep][:, None, 0] * rel[..., 1] - edge[keep][:, None, 1] * rel[..., 0]
    return float((np.abs(cross).max(axis=1) / length[keep]).min())


def penetration_bound(
    reach: float, press: float, dt: float, k: int, bias: float = COLLISION_BIAS
) -> float:
    """Worst depth [m] a body sinks into a contact with ``k`` sub-steps per step of ``dt``.

    pymunk removes a fraction ``c = 1 - bias**h`` of a penetration per sub-step of
    ``h = dt / k`` s. A body arriving with closing speed ``reach`` [m/s] sinks in by
    ``reach h`` once per env step (its command is set again each step), which at
    steady state gives ``reach h / (1 - bias**dt)``; one whose dynamics push it on by
    ``press`` [m/s] at every sub-step (double/triple integrators: ``min(a h, v)``)
    adds ``press h / c``.

    Args:
        reach: closing speed of the fastest pair [m/s].
        press: normal speed re-applied at every sub-step [m/s] (0 for single integrators).
        dt: env step [s].
        k: sub-steps per env step.
        bias: pymunk's collision bias (fraction of a penetration left after 1 s).
    """
    h = dt / k
    per_step = 1.0 - bias**dt
    depth = reach * h / per_step
    if press > 0.0:
        depth += press * h / (1.0 - bias**h)
    return depth


def substeps_needed(
    radius: np.ndarray,
    speed: np.ndarray,
    accel: np.ndarray,
    single: np.ndarray,
    parts: Sequence[np.ndarray],
    mover_speed: float,
    dt: float,
    minimum: int,
) -> int:
    """Fewest sub-steps >= ``minimum`` that keep bodies from passing through.

    Two features can be passed through: an obstacle part of width w by a body of
    radius r once its centre sinks ``r + w / 2`` in, and another body once the pair
    sinks ``r_i + r_j``. The rule takes the smallest radii, the thinnest part and the
    fastest bodies (plus the fastest moving obstacle against obstacles) and asks that
    ``penetration_bound`` stay within ``SAFE_FRACTION`` of each feature. Configurations
    that already meet it keep ``minimum``.

    Args:
        radius: body radius per robot [m].
        speed: speed limit per robot [m/s].
        accel: acceleration limit per robot [m/s^2].
        single: per robot, True for single-integrator dynamics.
        parts: every obstacle part (static and moving), convex vertex arrays [m].
        mover_speed: the fastest moving obstacle's speed [m/s] (0 without).
        dt: env step [s].
        minimum: the configured ``physics_substeps``.

    Raises:
        ValueError: when more than ``MAX_SUBSTEPS`` would be needed, naming dt and speeds.
    """
    r = np.sort(np.asarray(radius, dtype=float))
    v = np.sort(np.asarray(speed, dtype=float))[::-1]
    checks = []  # (closing speed [m/s], depth [m] at which it passes through, what)
    width = min((min_width(p) for p in parts), default=math.inf)
    if math.isfinite(width):
        checks.append(
            (v[0] + mover_speed, r[0] + width / 2, f"an obstacle part {width:.3g} m wide")
        )
    if len(r) > 1 and r[0] + r[1] > 0:
        checks.append((v[0] + v[1], r[0] + r[1], "another body"))
    if not checks:
        return minimum
    acc = np.asarray(accel, dtype=float)[~np.asarray(single)]
    spd = np.asarray(speed, dtype=float)[~np.asarray(single)]

    def failing(k: int) -> list[tuple[float, float, str]]:
        h = dt / k
        press = float(np.minimum(acc * h, spd).max()) if len(acc) else 0.0
        return [c for c in checks if penetration_bound(c[0], press, dt, k) > SAFE_FRACTION * c[1]]

    def ok(k: int) -> bool:
        return not failing(k)

    if ok(minimum):
        return minimum
    worst = failing(MAX_SUBSTEPS)
    if worst:
        _, depth, what = worst[0]
        raise ValueError(
            f"dt={dt} s with speed limits up to {v[0]} m/s (pursuer_speed, evader_speed"
            f"{', moving obstacle speed' if mover_speed else ''}) would need more than "
            f"{MAX_SUBSTEPS} pymunk sub-steps per step to keep a body (radius {r[0]} m) "
            f"from passing through {what} (it passes once {depth:.3g} m deep); lower dt "
            "or the speeds, or use larger bodies / thicker obstacles"
        )
    lo, hi = minimum, MAX_SUBSTEPS  # ok(hi), not ok(lo): the smallest k with ok(k)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if ok(mid):
            hi = mid
        else:
            lo = mid
    return hi


class World:
    """A pymunk Space holding n pursuers, m evaders and the obstacles.

    Args:
        radius: body radius per agent [m]: the pursuers, then the evaders.
        static_parts: convex CCW polygons [m] of the static obstacles.
        moving: shuttling obstacles.
        substeps: fixed physics sub-steps per env step.
        n_pursuers: the number of pursuers n (default: every agent but the last).
    """

    def __init__(
        self,
        radius: np.ndarray,
        static_parts: Sequence[np.ndarray],
        moving: Sequence[MovingObstacle],
        substeps: int,
        n_pursuers: int | None = None,
    ) -> None:
        """Build the space (see the class docstring for the arguments)."""
        self.n_agents = len(radius)
        n = self.n_agents - 1 if n_pursuers is None else int(n_pursuers)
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
            shape.collision_type = EVADER if i >= n else PURSUER
            shape.friction = 0.0
            shape.elasticity = 0.0
            self.space.add(body, shape)
            self.bodies.append(body)
            self._owner[shape] = i
        ground = self.space.static_body
        statics = []
        for part in static_parts:  # friction and elasticity: pymunk's defaults, 0
            shape = pymunk.Poly(ground, np.asarray(part, dtype=float).tolist())
            shape.collision_type = STATIC
            statics.append(shape)
        self.space.add(*statics)
        self.moving_bodies: list[pymunk.Body] = []
        for mo in self.moving:
            body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            shape = pymunk.Poly(body, np.asarray(mo.vertices, dtype=float).tolist())
            shape.collision_type = MOVING
            shape.friction = 0.0
            shape.elasticity = 0.0
            self.space.add(body, shape)
            self.moving_bodies.append(body)
        self.contacts = dict.fromkeys(CONTACT_KINDS, 0)
        self.agent_contacts = np.zeros(self.n_agents, dtype=np.int64)
        self.n_contacts = 0
        self.begun: list[tuple[int, int, int]] = []
        """The contacts begun since the engine last read them: (kind index into
        ``CONTACT_KINDS``, robot a, robot b or -1 for an obstacle), in pymunk's order."""
        for (a, b), kind in _PAIRS.items():
            self.space.on_collision(a, b, begin=self._begin, data=kind)
        self.time = 0.0
        self._cbodies = chipmunk.handles(self.bodies)

    def __getstate__(self) -> dict:
        """The state for pickle and copy (pymunk copies the space), without C handles.

        The bodies' C handles belong to this world's bodies; a copy takes its own.
        """
        state = self.__dict__.copy()
        state["_cbodies"] = None
        return state

    def __setstate__(self, state: dict) -> None:
        """Restore a pickled or copied world and take its own bodies' C handles."""
        self.__dict__.update(state)
        self._cbodies = chipmunk.handles(self.bodies)

    def _begin(self, arbiter: pymunk.Arbiter, space: pymunk.Space, kind: str) -> None:
        self.contacts[kind] += 1
        self.n_contacts += 1
        who = []
        for shape in arbiter.shapes:
            i = self._owner.get(shape)
            if i is not None:
                self.agent_contacts[i] += 1
                who.append(i)
        who.sort()
        self.begun.append((CONTACT_KINDS.index(kind), who[0], who[1] if len(who) > 1 else -1))

    def remove(self, i: int) -> None:
        """Take robot ``i``'s body out of the space (a captured or escaped evader).

        The body object stays in ``bodies``: its position no longer changes, velocities
        set on it move nothing, and it touches nothing.
        """
        body = self.bodies[i]
        if body.space is not None:
            self.space.remove(body, *body.shapes)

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

    def sync(self, positions: np.ndarray, t: float) -> None:
        """Move the robots to ``positions`` [m] and the movers to time ``t`` [s].

        A space that lagged behind (the engine integrated contact-free steps without
        it) catches up. Velocities are left alone: every step sets them before the
        space moves.
        """
        if self._cbodies is not None:
            chipmunk.set_positions(self._cbodies, positions)
        else:
            for body, (x, y) in zip(self.bodies, positions.tolist(), strict=True):
                body.position = (x, y)
        self.time = float(t)
        if self.moving_bodies:
            self._place_movers(self.time)

    def _place_movers(self, t: float) -> None:
        for body, mo in zip(self.moving_bodies, self.moving, strict=True):
            body.position = mo.offset(t)
            body.velocity = mo.velocity(t)

    def positions(self) -> np.ndarray:
        """Robot positions ``(N, 2)`` [m]."""
        if self._cbodies is not None:
            return chipmunk.positions(self._cbodies)
        return np.array([tuple(b.position) for b in self.bodies])

    def velocities(self) -> np.ndarray:
        """Robot body velocities ``(N, 2)`` [m/s] (after contacts)."""
        if self._cbodies is not None:
            return chipmunk.velocities(self._cbodies)
        return np.array([tuple(b.velocity) for b in self.bodies])

    def set_velocities(self, v: np.ndarray) -> None:
        """Set every robot's body velocity [m/s] for the next sub-steps."""
        if self._cbodies is not None:
            chipmunk.set_velocities(self._cbodies, v)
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
        the space is stepped by ``chipmunk.step_space`` (``cpSpaceStep`` as
        ``Space.step`` calls it, without its bookkeeping; see ``pursuit_env.chipmunk``).
        """
        if self.moving_bodies or not chipmunk.step_space(self.space, k, h):
            for _ in range(k):
                self.substep(h)
            return
        self.time += k * h

    def advance(
        self,
        u: np.ndarray,
        old: np.ndarray,
        vel: np.ndarray,
        acc: np.ndarray,
        orders: np.ndarray,
        speed: np.ndarray,
        accel: np.ndarray,
        jerk: np.ndarray,
        dt: float,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One env step of ``dt`` [s] under commands ``u``: new positions, velocities, accels.

        ``old`` [m], ``vel`` and ``acc`` are the bodies' state before the step (not
        modified); ``orders``,
        ``speed``, ``accel`` and ``jerk`` are per robot (``dynamics.substep_rows``).
        Single-integrator velocities are the step's mean, (end - start) / dt.
        """
        k = self.substeps
        h = dt / k
        if (orders == 1).all():
            self.set_velocities(u * speed[:, None])
            self.substeps_of(k, h)
            pos = self.positions()
            return pos, (pos - old) / dt, acc
        vel, acc = vel.copy(), acc.copy()
        for j in range(k):
            substep_rows(u, vel, acc, orders, speed, accel, jerk, h, j == 0)
            self.set_velocities(vel)
            self.substep(h)
            vel = self.velocities()
        pos = self.positions()
        single = orders == 1
        vel[single] = (pos[single] - old[single]) / dt
        return pos, vel, acc

    def mover_offsets(self, t: float | None = None) -> np.ndarray:
        """Translation of each moving obstacle at time ``t`` (default now) ``(M, 2)`` [m]."""
        t = self.time if t is None else t
        return np.array([mo.offset(t) for mo in self.moving]).reshape(-1, 2)
