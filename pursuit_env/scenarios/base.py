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
from pursuit_env.shuttle import shuttle_offset

Box = tuple[float, float, float, float]
"""An axis-aligned box ``(x_min, y_min, x_max, y_max)`` in metres."""


MAX_LENGTH = 1e6
"""Largest length or coordinate [m] accepted anywhere (1000 km): keeps every distance,
square and observation finite."""
MAX_SPEED = 1e4
"""Largest speed [m/s] accepted for a robot or a moving obstacle (10 km/s)."""


def is_real(value: Any) -> bool:
    """Whether ``value`` is a real number (Python or numpy int/float), not a bool or str."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_)
    )


def real(value: Any, name: str, limit: float = math.inf) -> float:
    """``value`` as a finite float with ``|value| <= limit``; raise ValueError naming ``name``."""
    if not is_real(value):
        raise ValueError(f"{name} must be a number, got {value!r} ({type(value).__name__})")
    try:
        v = float(value)
    except OverflowError:  # a Python int beyond the float range
        raise ValueError(f"{name} must be within +-{limit:g}, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if abs(v) > limit:
        raise ValueError(f"{name} must be within +-{limit:g}, got {value!r}")
    return v


def check_box(value: Any, name: str) -> Box:
    """Validate a box ``(x_min, y_min, x_max, y_max)`` [m]; raise naming ``name``."""
    if isinstance(value, (str, bytes, Mapping)) or not hasattr(value, "__len__"):
        raise ValueError(f"{name} must be (x_min, y_min, x_max, y_max) in m, got {value!r}")
    vals = list(value)
    if len(vals) != 4:
        raise ValueError(
            f"{name} must be 4 finite numbers (x_min, y_min, x_max, y_max), got {value!r}"
        )
    box = tuple(real(v, f"{name}[{k}]", MAX_LENGTH) for k, v in enumerate(vals))
    if not (box[0] < box[2] and box[1] < box[3]):
        raise ValueError(f"{name} must have x_min < x_max and y_min < y_max, got {box}")
    return box  # type: ignore[return-value]


def grow_box(box: Box, factor: float = 1.0) -> Box:
    """The box grown by ``factor`` times its own width/height on every side."""
    w, h = box[2] - box[0], box[3] - box[1]
    return (box[0] - factor * w, box[1] - factor * h, box[2] + factor * w, box[3] + factor * h)


def _convex_part(vertices: Any, name: str) -> np.ndarray:
    if isinstance(vertices, (str, bytes, Mapping)) or not hasattr(vertices, "__len__"):
        raise ValueError(f"{name}: vertices must be [[x, y], ...] in m, got {vertices!r}")
    rows = list(vertices)
    if len(rows) < 3:
        raise ValueError(
            f"{name}: a convex part needs at least 3 vertices [[x, y], ...], got {len(rows)}"
        )
    for k, row in enumerate(rows):
        if isinstance(row, (str, bytes, Mapping)) or not hasattr(row, "__len__") or len(row) != 2:
            raise ValueError(f"{name}[{k}] must be a vertex [x, y] in m, got {row!r}")
    pts = np.array(
        [
            [real(c, f"{name}[{k}][{j}]", MAX_LENGTH) for j, c in enumerate(row)]
            for k, row in enumerate(rows)
        ],
        dtype=float,
    )
    scale = float(np.ptp(pts, axis=0).max())
    # relative tolerance: a 1e-5 m square is as convex as a 1 m one
    if scale == 0.0 or not geometry.is_convex(pts, tol=1e-9 * scale * scale):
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
    def make(
        cls, parts: Sequence[Any], name: str = "obstacle", labels: Sequence[str] | None = None
    ) -> Obstacle:
        """Validate convex ``parts`` (vertex lists, m) and build the obstacle.

        ``labels`` name each part in error messages (default ``"<name> part <k>"``).
        """
        if isinstance(parts, (str, bytes, Mapping)) or not hasattr(parts, "__len__"):
            raise ValueError(f"{name}: parts must be a list of vertex lists, got {parts!r}")
        if len(parts) == 0:
            raise ValueError(f"{name}: an obstacle needs at least one convex part")
        if labels is None:
            labels = [f"{name} part {k}" for k in range(len(parts))]
        return cls(tuple(_convex_part(p, lab) for p, lab in zip(parts, labels, strict=True)), name)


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
        verts = _convex_part(vertices, f"{name}.vertices")
        if (
            isinstance(path, (str, bytes, Mapping))
            or not hasattr(path, "__len__")
            or len(path) != 2
        ):
            raise ValueError(f"{name}.path must be [dx, dy] in m, got {path!r}")
        pth = (
            real(path[0], f"{name}.path[0]", MAX_LENGTH),
            real(path[1], f"{name}.path[1]", MAX_LENGTH),
        )
        spd = real(speed, f"{name}.speed", MAX_SPEED)
        if spd < 0:
            raise ValueError(f"{name}.speed must be >= 0 m/s, got {speed!r}")
        ph = real(phase, f"{name}.phase")
        if not (0.0 <= ph < 1.0):
            raise ValueError(f"{name}.phase must be in [0, 1), got {phase!r}")
        return cls(verts, pth, spd, ph, name)

    @property
    def length(self) -> float:
        """Length of the shuttle path [m]."""
        return math.hypot(*self.path)

    def offset(self, t: float) -> tuple[float, float]:
        """Translation [m] of the obstacle at time ``t`` [s] (``shuttle.shuttle_offset``)."""
        return shuttle_offset(float(t), self.phase, self.length, self.speed, *self.path)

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
    source: str = ""
    """The file it was read from ("" for built-in and in-code scenarios)."""
    reward_terms: tuple[Any, ...] = ()
    """The scenario's own reward terms (``pursuit_env.rules.RewardTerm`` objects),
    added after the config's (in-code scenarios only: files hold data, not code)."""
    terminations: tuple[Any, ...] = ()
    """The scenario's own episode-end rules (``pursuit_env.rules.Termination``
    objects), applied after capture and escape, before the time limit."""

    @property
    def label(self) -> str:
        """How error messages name it: ``scenario file '<path>'`` or ``scenario <name>``."""
        return f"scenario file {self.source!r}" if self.source else f"scenario {self.name}"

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
