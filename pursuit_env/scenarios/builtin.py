"""The built-in arenas, each reproducing a setting of the paper (Section VI, VII).

Layouts are fixed: randomly shaped obstacles come from a fixed layout seed, so every
user sees the same ``dense`` map, and only the robots' initial configuration depends
on the episode seed (as in the paper, whose Fig. 5/8 use one obstacle map).
"""

from __future__ import annotations

import functools
import math

import numpy as np
import shapely

from pursuit_env import geometry
from pursuit_env.scenarios.base import MovingObstacle, Obstacle, Scenario

PASSAGE = 1.8
"""Narrowest gap between obstacles in generated layouts [m]: three robot diameters."""


def _rect(x0: float, y0: float, x1: float, y1: float) -> list[list[float]]:
    return [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]


def _random_convex(rng: np.random.Generator, cx: float, cy: float, radius: float) -> np.ndarray:
    """A convex polygon of 3-8 vertices around (cx, cy) with circumradius ~radius [m]."""
    while True:
        k = int(rng.integers(3, 9))
        ang = np.sort(rng.uniform(0.0, 2 * math.pi, k))
        # keep angular gaps below pi so the centre stays inside, radius jitter 20 %
        gaps = np.diff(np.concatenate([ang, ang[:1] + 2 * math.pi]))
        if gaps.max() >= 0.9 * math.pi:
            continue
        r = radius * rng.uniform(0.8, 1.0, k)
        pts = np.column_stack([cx + r * np.cos(ang), cy + r * np.sin(ang)])
        hull = geometry.convex_hull(pts)
        if len(hull) == k and geometry.is_convex(hull):
            return hull


def _jittered_layout(
    rng: np.random.Generator,
    xs: np.ndarray,
    ys: np.ndarray,
    jitter: float,
    r_range: tuple[float, float],
    keep_clear: list[shapely.Geometry],
) -> list[np.ndarray]:
    """Obstacles on a jittered grid, every pair at least PASSAGE apart [m]."""
    placed: list[np.ndarray] = []
    shapes: list[shapely.Geometry] = []
    for y in ys:
        for x in xs:
            for _ in range(200):
                cx = x + rng.uniform(-jitter, jitter)
                cy = y + rng.uniform(-jitter, jitter)
                poly = _random_convex(rng, cx, cy, rng.uniform(*r_range))
                shp = shapely.Polygon(poly)
                if all(shp.distance(o) >= PASSAGE for o in shapes) and all(
                    shp.distance(c) >= PASSAGE / 2 for c in keep_clear
                ):
                    placed.append(poly)
                    shapes.append(shp)
                    break
            else:  # pragma: no cover - the layout parameters leave room
                raise RuntimeError("could not place an obstacle with the required gap")
    return placed


@functools.cache
def open_scenario() -> Scenario:
    """No obstacles: the comparisons with AM and SH (Figs. 9, 10) and Fig. 8a."""
    return Scenario(
        name="open",
        description="obstacle-free unbounded plane; spawn box [0, 20]^2 (Figs. 8a, 9, 10)",
        defaults={"n_pursuers": 4},
    )


@functools.cache
def dense_scenario() -> Scenario:
    """25 random convex obstacles (3-8 vertices) in and around the spawn box (Fig. 5, 8)."""
    rng = np.random.default_rng(20240229)
    xs = np.linspace(0.5, 19.5, 5)
    polys = _jittered_layout(rng, xs, xs, 0.7, (0.7, 1.3), [])
    obstacles = tuple(Obstacle.make([p], f"rock {k}") for k, p in enumerate(polys))
    return Scenario(
        name="dense",
        obstacles=obstacles,
        description=(
            "25 convex obstacles of 3-8 vertices on a jittered 5 x 5 grid over the spawn "
            "box [0, 20]^2, every passage >= 1.8 m (Figs. 5, 7, 8b)"
        ),
        defaults={"n_pursuers": 4},
    )


@functools.cache
def two_obstacles_scenario() -> Scenario:
    """Three pursuers and two convex obstacles (Table I, the MADDPG comparison)."""
    a = Obstacle.make([_rect(5.0, 7.0, 8.0, 13.0)], "block")
    hexagon = [
        [14.0 + 2.0 * math.cos(k * math.pi / 3), 10.0 + 2.0 * math.sin(k * math.pi / 3)]
        for k in range(6)
    ]
    b = Obstacle.make([hexagon], "hexagon")
    return Scenario(
        name="two_obstacles",
        obstacles=(a, b),
        description="3 pursuers, a 3 x 6 m block and a hexagon in [0, 20]^2 (Table I)",
        defaults={"n_pursuers": 3},
    )


@functools.cache
def corridor_scenario() -> Scenario:
    """A long U-shaped (non-convex) corridor the evader starts in (Fig. 12)."""
    u = Obstacle.make(
        [
            _rect(3.0, 12.0, 17.0, 13.0),  # upper wall
            _rect(3.0, 7.0, 17.0, 8.0),  # lower wall
            _rect(16.0, 8.0, 17.0, 12.0),  # closed end
        ],
        "corridor",
    )
    return Scenario(
        name="corridor",
        obstacles=(u,),
        evader_spawn=(5.0, 8.8, 13.0, 11.2),
        description=(
            "non-convex U corridor (14 m long, 4 m wide, open to the west) made of three "
            "convex parts; the evader starts inside, pursuers anywhere in [0, 20]^2 "
            "(Fig. 12, OAVC comparison)"
        ),
        defaults={"n_pursuers": 3},
    )


@functools.cache
def dynamic_scenario() -> Scenario:
    """32 static obstacles and 2 moving ones shuttling horizontally (Fig. 13)."""
    rng = np.random.default_rng(20240301)
    xs = np.linspace(1.5, 22.5, 8)
    ys = np.array([1.0, 4.0, 10.0, 16.0])
    lanes = [shapely.box(0.0, 6.6, 24.0, 7.4), shapely.box(0.0, 12.6, 24.0, 13.4)]
    polys = _jittered_layout(rng, xs, ys, 0.2, (0.35, 0.5), lanes)
    obstacles = tuple(Obstacle.make([p], f"post {k}") for k, p in enumerate(polys))
    movers = (
        MovingObstacle.make(_rect(1.5, 6.6, 2.5, 7.4), (20.0, 0.0), 0.5, 0.0, "shuttle 0"),
        MovingObstacle.make(_rect(1.5, 12.6, 2.5, 13.4), (20.0, 0.0), 0.5, 0.5, "shuttle 1"),
    )
    return Scenario(
        name="dynamic",
        obstacles=obstacles,
        moving_obstacles=movers,
        spawn_box=(0.0, 0.0, 24.0, 20.0),
        description=(
            "32 static convex obstacles and 2 moving 1.0 x 0.8 m obstacles shuttling 20 m "
            "horizontally at 0.5 m/s in [0, 24] x [0, 20]; triple-integrator pursuers with "
            "v = 1.0 m/s, a = 2.0 m/s^2, j = 5.0 m/s^3, dt = 0.1 s (Fig. 13)"
        ),
        defaults={
            "n_pursuers": 4,
            "dynamics": "triple",
            "evader_dynamics": "single",
            "dt": 0.1,
            "pursuer_speed": 1.0,
            "pursuer_accel": 2.0,
            "pursuer_jerk": 5.0,
            "evader_speed": 0.6,
        },
    )


@functools.cache
def arena_scenario() -> Scenario:
    """The 16 m x 8 m lab with a corridor in the middle (Figs. 14, 15)."""
    walls = Obstacle.make(
        [
            _rect(-1.0, -1.0, 17.0, 0.0),
            _rect(-1.0, 8.0, 17.0, 9.0),
            _rect(-1.0, 0.0, 0.0, 8.0),
            _rect(16.0, 0.0, 17.0, 8.0),
        ],
        "walls",
    )
    lower = Obstacle.make([_rect(6.5, 0.0, 9.5, 3.0)], "lower block")
    upper = Obstacle.make([_rect(6.5, 5.0, 9.5, 8.0)], "upper block")
    return Scenario(
        name="arena",
        obstacles=(walls, lower, upper),
        spawn_box=(0.0, 0.0, 16.0, 8.0),
        pursuer_spawn=(0.5, 0.5, 5.5, 7.5),
        evader_spawn=(10.5, 0.5, 15.5, 7.5),
        space_limit=(0.0, 0.0, 16.0, 8.0),
        description=(
            "the 16 x 8 m lab of Section VII walled in, a 2 m wide, 3 m long corridor "
            "between two blocks in the middle; pursuers start west of it, the evader east"
        ),
        defaults={"n_pursuers": 4},
    )


BUILTIN = {
    "open": open_scenario,
    "dense": dense_scenario,
    "two_obstacles": two_obstacles_scenario,
    "corridor": corridor_scenario,
    "dynamic": dynamic_scenario,
    "arena": arena_scenario,
}
"""Built-in scenario factories by name."""
