"""Scenario data: obstacles (convex parts), moving obstacles, spawn boxes, limits.

A scenario is the arena: what stands in the world and where robots may start. It says
nothing about controllers. Every length is in metres, every speed in m/s.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pursuit_env import geometry

Box = tuple[float, float, float, float]
"""An axis-aligned box ``(x_min, y_min, x_max, y_max)`` in metres."""


def check_box(value: Any, name: str) -> Box:
    """Validate a box ``(x_min, y_min, x_max, y_max)`` [m]; raise naming ``name``."""
    try:
        box = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be (x_min, y_min, x_max, y_max) in m, got {value!r}"
        ) from None
    if len(box) != 4 or not all(math.isfinite(v) for v in box):
        raise ValueError(
            f"{name} must be 4 finite numbers (x_min, y_min, x_max, y_max), got {value!r}"
        )
    if not (box[0] < box[2] and box[1] < box[3]):
        raise ValueError(f"{name} must have x_min < x_max and y_min < y_max, got {box}")
    return box  # type: ignore[return-value]


def grow_box(box: Box, factor: float = 1.0) -> Box:
    """The box grown by ``factor`` times its own width/height on every side."""
    w, h = box[2] - box[0], box[3] - box[1]
    return (box[0] - factor * w, box[1] - factor * h, box[2] + factor * w, box[3] + factor * h)


def _convex_part(vertices: Any, name: str) -> np.ndarray:
    try:
        pts = np.array(vertices, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: vertices must be [[x, y], ...] in m, got {vertices!r}") from None
    if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 3:
        raise ValueError(
            f"{name}: a convex part needs at least 3 vertices [[x, y], ...], got shape {pts.shape}"
        )
    if not np.all(np.isfinite(pts)):
        raise ValueError(f"{name}: vertices must be finite, got {pts.tolist()}")
    if not geometry.is_convex(pts):
        raise ValueError(
            f"{name}: polygon {pts.tolist()} is not convex; give a non-convex obstacle "
            "as several convex parts (parts = [[...], [...]])"
        )
    pts = geometry.as_ccw(pts)
    pts.setflags(write=False)
    return pts


@dataclass(frozen=True)
class Obstacle:
    """A static obstacle: one convex polygon, or a non-convex one as convex parts."""

    parts: tuple[np.ndarray, ...]
    """Convex parts, each a read-only CCW ``(k, 2)`` vertex array [m]."""
    name: str = ""
    """Label for messages and plots."""

    @classmethod
    def make(cls, parts: Sequence[Any], name: str = "obstacle") -> Obstacle:
        """Validate convex ``parts`` (vertex lists, m) and build the obstacle."""
        if len(parts) == 0:
            raise ValueError(f"{name}: an obstacle needs at least one convex part")
        return cls(tuple(_convex_part(p, f"{name} part {k}") for k, p in enumerate(parts)), name)


@dataclass(frozen=True)
class MovingObstacle:
    """A convex obstacle shuttling back and forth on a segment at constant speed.

    At time t its vertices are ``vertices + offset(t)``: the offset runs from 0 to
    ``path`` and back (a triangle wave), as the moving obstacles of the paper's Fig. 13.
    """

    vertices: np.ndarray
    """Read-only CCW ``(k, 2)`` vertex array at offset 0 [m]."""
    path: tuple[float, float]
    """Displacement from one end of the shuttle to the other [m]."""
    speed: float
    """Speed along the path [m/s]."""
    phase: float = 0.0
    """Where in the cycle it starts, in [0, 1): 0 at offset 0, 0.5 at ``path``."""
    name: str = ""
    """Label for messages and plots."""

    @classmethod
    def make(
        cls,
        vertices: Any,
        path: Sequence[float],
        speed: float,
        phase: float = 0.0,
        name: str = "moving obstacle",
    ) -> MovingObstacle:
        """Validate and build a shuttling obstacle (vertices m, path m, speed m/s)."""
        verts = _convex_part(vertices, name)
        try:
            pth = (float(path[0]), float(path[1]))
        except (TypeError, ValueError, IndexError):
            raise ValueError(f"{name}: path must be [dx, dy] in m, got {path!r}") from None
        if len(path) != 2 or not all(math.isfinite(v) for v in pth):
            raise ValueError(f"{name}: path must be [dx, dy] in m, got {path!r}")
        if not (math.isfinite(speed) and speed >= 0):
            raise ValueError(f"{name}: speed must be >= 0 m/s, got {speed!r}")
        if not (0.0 <= phase < 1.0):
            raise ValueError(f"{name}: phase must be in [0, 1), got {phase!r}")
        return cls(verts, pth, float(speed), float(phase), name)

    @property
    def length(self) -> float:
        """Length of the shuttle path [m]."""
        return math.hypot(*self.path)

    def offset(self, t: float) -> tuple[float, float]:
        """Translation [m] of the obstacle at time ``t`` [s]."""
        length = self.length
        if length == 0.0 or self.speed == 0.0:
            return 0.0, 0.0
        s = (self.phase * 2.0 * length + self.speed * t) % (2.0 * length)
        f = (s if s <= length else 2.0 * length - s) / length
        return self.path[0] * f, self.path[1] * f

    def velocity(self, t: float) -> tuple[float, float]:
        """Velocity [m/s] of the obstacle at time ``t`` [s] (right-continuous)."""
        length = self.length
        if length == 0.0 or self.speed == 0.0:
            return 0.0, 0.0
        s = (self.phase * 2.0 * length + self.speed * t) % (2.0 * length)
        sign = 1.0 if s < length else -1.0
        return sign * self.speed * self.path[0] / length, sign * self.speed * self.path[1] / length


@dataclass(frozen=True)
class Scenario:
    """An arena: static and moving obstacles, spawn boxes, space limit and defaults."""

    name: str
    """Scenario name (a built-in name or the file's stem)."""
    obstacles: tuple[Obstacle, ...] = ()
    """Static obstacles."""
    moving_obstacles: tuple[MovingObstacle, ...] = ()
    """Kinematic obstacles that shuttle on a segment."""
    spawn_box: Box = (0.0, 0.0, 20.0, 20.0)
    """Where robots start [m], unless the team's own box is given."""
    pursuer_spawn: Box | None = None
    """Where pursuers start [m] (default: ``spawn_box``)."""
    evader_spawn: Box | None = None
    """Where the evader starts [m] (default: ``spawn_box``)."""
    space_limit: Box | None = None
    """The evader escapes by leaving it [m]; None: the spawn box grown by its size."""
    unbounded: bool = False
    """True: no space limit at all (the evader never escapes)."""
    defaults: Mapping[str, Any] = field(default_factory=dict)
    """Environment settings this scenario suggests (e.g. ``n_pursuers``, ``dt``)."""
    description: str = ""
    """What the scenario reproduces."""

    def static_parts(self) -> list[np.ndarray]:
        """Every convex part of every static obstacle."""
        return [p for o in self.obstacles for p in o.parts]

    def resolved_space_limit(self) -> Box | None:
        """The space limit in force: explicit, none, or the grown spawn box."""
        if self.unbounded:
            return None
        if self.space_limit is not None:
            return self.space_limit
        return grow_box(self.spawn_box, 1.0)
