"""Evader escape policies of the paper's Section VI-A: Random, GP, MCP, PFP.

Every evader keeps clear of obstacles with its own separating hyperplanes: its step
is confined to the convex region the buffered (r_e) separators of nearby obstacles
leave around it (moving obstacles by the region they sweep over the step), so a
desired velocity into an obstacle slides along it. The space limit is not an
obstacle: leaving it is how the evader escapes.
"""

from __future__ import annotations

import math

import numpy as np

from agents import kernel
from agents.base import velocity_action
from agents.cells import clip_robots, obstacle_halfplanes, swept_regions
from agents.geometry import box_polygon, clip_halfplanes, nearest_point_in_convex, polygon_centroid
from agents.params import MAX_WEIGHT, choice, number
from pursuit_env import AgentView

_WS: list[kernel.Workspace] = []


def _workspace() -> kernel.Workspace:
    """The evaders' shared kernel scratch (single-threaded, nothing kept between calls)."""
    if not _WS:
        _WS.append(kernel.Workspace())
    return _WS[0]


def safe_velocity(view: AgentView, v: np.ndarray, margin: float = 1e-3) -> np.ndarray:
    """``v`` [m/s] shortened so the evader's step stays clear of every obstacle."""
    px, py = float(view.position[0]), float(view.position[1])
    step = view.speed_limit * view.dt + 1e-6
    if not view.obstacles and not view.moving_obstacles:
        return v
    box = box_polygon(px - step, py - step, px + step, py + step)
    tx, ty = px + float(v[0]) * view.dt, py + float(v[1]) * view.dt
    if kernel.AVAILABLE:  # the compiled path: the same region (reach: the box's corner)
        ws = _workspace()
        swept = swept_regions(view.moving_obstacles, view.moving_velocities, view.dt)
        pos = view.positions[view.index : view.index + 1]
        rad = view.radii[view.index : view.index + 1]
        safe = kernel.robot_cell(
            ws, box, 0, pos, rad, 1, False, -1, 0.0, view.obstacles, view.radius + margin, swept
        )
        if not safe:
            return np.zeros(2)
        qx, qy = kernel.nearest_in_cell(ws, tx, ty)
        return np.array([(qx - px) / view.dt, (qy - py) / view.dt])
    planes = obstacle_halfplanes(
        (px, py),
        view.radius,
        view.obstacles,
        math.sqrt(2) * step,
        view.moving_obstacles,
        view.moving_velocities,
        view.dt,
        margin,
    )
    safe = clip_halfplanes(box, planes)
    if not safe:
        return np.zeros(2)
    qx, qy = nearest_point_in_convex((tx, ty), safe)
    return np.array([(qx - px) / view.dt, (qy - py) / view.dt])


def _unit(d: np.ndarray) -> np.ndarray:
    n = float(np.hypot(d[0], d[1]))
    return d / n if n > 1e-12 else np.zeros(2)


class RandomEvader:
    """Random escape: piecewise-constant headings at full speed.

    Every ``hold`` seconds the evader draws a new heading uniformly in [0, 2 pi) from
    its own seeded generator and runs at ``speed_fraction`` of its speed limit.

    Args:
        hold: how long a heading is kept [s].
        speed_fraction: fraction of v_e,max to run at, in (0, 1].
    """

    vector_kind = "random"
    """The batched env (``pursuit_env.batched``) steps this exact class vectorised."""
    safe_velocity = staticmethod(safe_velocity)
    """The obstacle-safe shortening of a velocity every evader's step goes through."""

    def __init__(self, hold: float = 2.0, speed_fraction: float = 1.0) -> None:
        """See the class docstring."""
        number("hold", hold, 0.0, 1e6, lo_open=True, unit="s")
        number("speed_fraction", speed_fraction, 0.0, 1.0, lo_open=True)
        self.hold = float(hold)
        self.speed_fraction = float(speed_fraction)
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        """Reseed and forget the current heading."""
        self.rng = np.random.default_rng(seed)
        self._until = -math.inf
        self._heading = 0.0

    def act(self, view: AgentView) -> np.ndarray:
        """Keep the heading until ``hold`` elapses, then draw a new one."""
        if view.time >= self._until:
            self._heading = float(self.rng.uniform(0.0, 2.0 * math.pi))
            self._until = view.time + self.hold - 1e-9
        v = self.speed_fraction * view.speed_limit
        d = np.array([v * math.cos(self._heading), v * math.sin(self._heading)])
        return velocity_action(view, safe_velocity(view, d))


class GreedyEvader:
    """GP (eq. 21 with the sign of the text): away from the nearest pursuer.

    ``v = v_e,max (p_e - p_g) / ||p_e - p_g||``, p_g the nearest pursuer. Eq. (21) as
    printed has ``p_g - p_e``, which runs *into* the pursuer; the text says away.
    """

    vector_kind = "gp"
    """The batched env (``pursuit_env.batched``) steps this exact class vectorised."""
    safe_velocity = staticmethod(safe_velocity)
    """The obstacle-safe shortening of a velocity every evader's step goes through."""

    def reset(self, seed: int | None = None) -> None:
        """Nothing to forget."""

    def act(self, view: AgentView) -> np.ndarray:
        """Full speed away from the nearest pursuer."""
        pe = view.evader_position
        pp = view.pursuer_positions
        g = int(np.argmin(((pp - pe) ** 2).sum(axis=1)))
        d = _unit(pe - pp[g]) * view.speed_limit
        return velocity_action(view, safe_velocity(view, d))


class CentroidEvader:
    """MCP (eq. 20): toward the centroid of the evader's own Voronoi cell.

    The cell is among all robots, clipped by the evader's obstacle separators and
    bounded by the space limit (an un-encircled evader's Voronoi cell is unbounded,
    docs/errata.md); with no space limit, by the spawn box grown by its own size.
    The evader runs at v_e,max and lands on the centroid when it is nearer than a step.
    """

    def reset(self, seed: int | None = None) -> None:
        """Nothing to forget."""

    def act(self, view: AgentView) -> np.ndarray:
        """Toward the centroid of the bounded Voronoi cell."""
        lim = view.space_limit
        if lim is None:
            b = view.spawn_box
            w, h = b[2] - b[0], b[3] - b[1]
            lim = (b[0] - w, b[1] - h, b[2] + w, b[3] + h)
        pe = view.evader_position
        box = box_polygon(
            min(lim[0], pe[0] - 1.0),
            min(lim[1], pe[1] - 1.0),
            max(lim[2], pe[0] + 1.0),
            max(lim[3], pe[1] + 1.0),
        )
        n = view.n_pursuers
        if kernel.AVAILABLE:  # the compiled path: the same cell
            ws = _workspace()
            swept = swept_regions(view.moving_obstacles, view.moving_velocities, view.dt)
            args = (ws, box, n, view.positions, view.radii, n + 1, False, -1, 0.0)
            cell = kernel.robot_cell(*args, view.obstacles, view.radius + 1e-3, swept)
            if not cell:  # obstacles may have cut it away: then the robots' cell alone
                cell = kernel.robot_cell(*args, (), 0.0)
        else:
            cell = clip_robots(box, n, view.positions, view.radii, range(n), buffer=False)
        if cell and not kernel.AVAILABLE:
            reach = max(math.hypot(x - pe[0], y - pe[1]) for x, y in cell)
            planes = obstacle_halfplanes(
                pe, view.radius, view.obstacles, reach, view.moving_obstacles,
                view.moving_velocities, view.dt, 1e-3,
            )  # fmt: skip
            cell = clip_halfplanes(cell, planes) or cell
        if not cell:
            return velocity_action(view, np.zeros(2))
        _, cx, cy = polygon_centroid(cell)
        d = np.array([cx - pe[0], cy - pe[1]])
        dist = float(np.hypot(d[0], d[1]))
        step = min(view.speed_limit * view.dt, dist)
        v = d * (step / (dist * view.dt)) if dist > 1e-12 else np.zeros(2)
        return velocity_action(view, safe_velocity(view, v))


class PotentialFieldEvader:
    """PFP (eq. 22): repulsion from every pursuer plus the ``+ p_e`` term.

    ``d = sum_i k_e (p_e - p_i) / ||p_e - p_i||^kappa + c (p_e - origin)``,
    ``v = v_e,max d / ||d||``. The printed law is kappa = 1 (r_i read as the distance
    ||p_e - p_i||: the sum is then the gradient of the total distance to the pursuers),
    c = 1 and the origin of the world frame, so ``+ p_e`` pushes the evader radially
    away from (0, 0), the corner of the default spawn box [0, 20]^2. After the
    normalisation a common gain would cancel: k_e only matters against that term.

    Args:
        k_e: repulsion gain (no value is printed; 1 by default).
        kappa: distance exponent of the repulsion (1 as printed; 2, 3 classic APF).
        c: weight of the ``+ p_e`` term (1 as printed; 0 removes it).
        origin: the frame origin of the ``+ p_e`` term [m]; ``"world"`` is (0, 0),
            ``"spawn"`` the spawn box's centre.
    """

    vector_kind = "pfp"
    """The batched env (``pursuit_env.batched``) steps this exact class vectorised."""
    safe_velocity = staticmethod(safe_velocity)
    """The obstacle-safe shortening of a velocity every evader's step goes through."""

    def __init__(
        self, k_e: float = 1.0, kappa: float = 1.0, c: float = 1.0, origin: str = "world"
    ) -> None:
        """See the class docstring."""
        choice("origin", origin, ("world", "spawn"))
        number("k_e", k_e, -MAX_WEIGHT, MAX_WEIGHT)
        number("kappa", kappa, 0.0, 10.0)  # dist ** kappa: larger overflows
        number("c", c, -MAX_WEIGHT, MAX_WEIGHT)
        self.k_e, self.kappa, self.c, self.origin = float(k_e), float(kappa), float(c), origin

    def reset(self, seed: int | None = None) -> None:
        """Nothing to forget."""

    def act(self, view: AgentView) -> np.ndarray:
        """Full speed along the potential's direction."""
        pe = view.evader_position
        rel = pe - view.pursuer_positions
        dist = np.maximum(np.hypot(rel[:, 0], rel[:, 1]), 1e-9)
        d = (self.k_e * rel / dist[:, None] ** self.kappa).sum(axis=0)
        if self.origin == "world":
            o = np.zeros(2)
        else:
            b = view.spawn_box
            o = np.array([(b[0] + b[2]) / 2, (b[1] + b[3]) / 2])
        d = d + self.c * (pe - o)
        v = _unit(d) * view.speed_limit
        return velocity_action(view, safe_velocity(view, v))
