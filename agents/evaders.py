"""Evader escape policies of the paper's Section VI-A: Random, GP, MCP, PFP.

Every evader keeps clear of obstacles with its own separating hyperplanes: its step
is confined to the convex region the buffered (r_e) separators of nearby obstacles
leave around it (moving obstacles by the region they sweep over the step), so a
desired velocity into an obstacle slides along it. The space limit is not an
obstacle: leaving it is how the evader escapes.

With several evaders, a view holds the pursuers, then the evaders in play (this one at
``view.index``). The pursuers are the threat (GP runs from the nearest, PFP sums over
them); the other evaders are robots to keep clear of: they cut MCP's Voronoi cell like
any robot, and every evader's step also stays on its side of the bisector to each,
moved toward it by its radius (buffered Voronoi cells are disjoint, so evaders that
all keep to theirs never meet). One policy object may drive several evaders: what it
remembers (Random's heading) is kept by agent name. With one evader the actions are
those of the one-evader code, bit for bit.

Every policy runs on the compiled kernel (``agents.kernel``: the cell, its centroid,
GP's and PFP's velocity and the safe step, each in one call) and falls back to the
numpy reference here when it is not built; the two give the same bits
(``tests/test_evaders_kernel.py``).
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
from pursuit_env.view import roles

_WS: list[kernel.Workspace] = []


def _workspace() -> kernel.Workspace:
    """The evaders' shared kernel scratch (single-threaded, nothing kept between calls)."""
    if not _WS:
        _WS.append(kernel.Workspace())
    return _WS[0]


def _peers(view: AgentView) -> tuple[int, int, int]:
    """``(first, m, i)``: the view's evader rows and this robot's place among them.

    The evaders are rows ``first .. first + m - 1`` (they follow the pursuers) and this
    robot is the ``i``-th of them; ``(index, 1, 0)`` when it is the only one (or not
    an evader).
    """
    rows = roles(view.agent_names)[1]
    m = len(rows)
    if m > 1 and view.index in rows and rows[-1] - rows[0] == m - 1:
        return rows[0], m, view.index - rows[0]
    return view.index, 1, 0


def safe_velocity(view: AgentView, v: np.ndarray, margin: float = 1e-3) -> np.ndarray:
    """``v`` [m/s] shortened so the evader's step stays clear of every obstacle.

    And of the other evaders in the view: the step also stays on this evader's side of
    the bisector to each, moved toward it by its radius + ``margin`` [m] (their
    buffered Voronoi cells are disjoint, so evaders that all keep to theirs never meet).
    """
    if kernel.AVAILABLE:
        out = _safe(view, float(v[0]), float(v[1]), margin)
        return v if out is None else np.array(out)
    return _safe_py(view, v, margin)


def _safe(
    view: AgentView, vx: float, vy: float, margin: float = 1e-3
) -> tuple[float, float] | None:
    """``safe_velocity`` on the compiled path (None: ``v`` unchanged, nothing to avoid)."""
    first, m, i = _peers(view)
    if m == 1 and not view.obstacles and not view.moving_obstacles:
        return None
    pos = view.positions
    own = pos[view.index]
    px, py = float(own[0]), float(own[1])
    dt = view.dt
    step = float(view.speed_limits[view.index]) * dt + 1e-6
    ws = _workspace()
    swept = swept_regions(view.moving_obstacles, view.moving_velocities, dt)
    buf = float(view.radii[view.index]) + margin
    q = kernel.safe_point(
        ws, step, (px + vx * dt, py + vy * dt), pos, view.radii, first, m, i, margin,
        view.obstacles, buf, swept,
    )  # fmt: skip
    if q is None:
        return 0.0, 0.0
    return (q[0] - px) / dt, (q[1] - py) / dt


def _safe_py(view: AgentView, v: np.ndarray, margin: float = 1e-3) -> np.ndarray:
    """``safe_velocity`` in plain Python (the reference of the compiled path)."""
    first, m, i = _peers(view)
    if m == 1 and not view.obstacles and not view.moving_obstacles:
        return v
    px, py = float(view.position[0]), float(view.position[1])
    step = view.speed_limit * view.dt + 1e-6
    box = box_polygon(px - step, py - step, px + step, py + step)
    tx, ty = px + float(v[0]) * view.dt, py + float(v[1]) * view.dt
    if m > 1:  # the other evaders' buffered bisectors
        others = [first + j for j in range(m) if j != i]
        box = clip_robots(box, view.index, view.positions, view.radii, others, True, margin)
        if not box:
            return np.zeros(2)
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


def _step_action(view: AgentView, vx: float, vy: float) -> np.ndarray:
    """The action of desired velocity (vx, vy) [m/s] made safe (compiled path)."""
    out = _safe(view, vx, vy)
    return velocity_action(view, (vx, vy) if out is None else out)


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
        """Reseed and forget every evader's heading."""
        self.rng = np.random.default_rng(seed)
        self._headings: dict[str, tuple[float, float]] = {}
        """Per evader (by agent name): (time until which it holds [s], heading [rad])."""

    def act(self, view: AgentView) -> np.ndarray:
        """Keep the heading until ``hold`` elapses, then draw a new one.

        One generator serves every evader this policy drives, drawing in the order they
        ask; each keeps its own heading and clock.
        """
        until, heading = self._headings.get(view.agent, (-math.inf, 0.0))
        if view.time >= until:
            heading = float(self.rng.uniform(0.0, 2.0 * math.pi))
            until = view.time + self.hold - 1e-9
            self._headings[view.agent] = (until, heading)
        v = self.speed_fraction * float(view.speed_limits[view.index])
        d = (v * math.cos(heading), v * math.sin(heading))
        if kernel.AVAILABLE:
            return _step_action(view, d[0], d[1])
        return velocity_action(view, _safe_py(view, np.array(d)))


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
        """Full speed away from the nearest pursuer (standing still when it knows none)."""
        n = roles(view.agent_names)[0]
        if kernel.AVAILABLE:
            if n == 0:
                return _step_action(view, 0.0, 0.0)
            own = view.positions[view.index]
            vmax = float(view.speed_limits[view.index])
            vx, vy = kernel.gp_velocity(
                _workspace(), view.positions, n, (float(own[0]), float(own[1])), vmax
            )
            return _step_action(view, vx, vy)
        pe = view.position
        pp = view.pursuer_positions
        if n == 0:
            return velocity_action(view, _safe_py(view, np.zeros(2)))
        g = int(np.argmin(((pp - pe) ** 2).sum(axis=1)))
        d = _unit(pe - pp[g]) * view.speed_limit
        return velocity_action(view, _safe_py(view, d))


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
        own = view.positions[view.index]
        px, py = float(own[0]), float(own[1])
        box = box_polygon(
            min(lim[0], px - 1.0),
            min(lim[1], py - 1.0),
            max(lim[2], px + 1.0),
            max(lim[3], py + 1.0),
        )
        i = view.index
        m = len(view.agent_names)  # every robot it knows of: pursuers and other evaders
        if not kernel.AVAILABLE:
            return self._act_py(view, box, i, m)
        swept = swept_regions(view.moving_obstacles, view.moving_velocities, view.dt)
        buf = float(view.radii[i]) + 1e-3
        vmax = float(view.speed_limits[i])
        v = kernel.mcp_velocity(
            _workspace(), box, i, view.positions, view.radii, m, view.obstacles, buf, swept,
            vmax, view.dt,
        )  # fmt: skip
        if v is None:
            return velocity_action(view, (0.0, 0.0))
        return _step_action(view, v[0], v[1])

    def _act_py(
        self, view: AgentView, box: list[tuple[float, float]], i: int, m: int
    ) -> np.ndarray:
        """``act`` in plain Python (the reference of the compiled path)."""
        pe = view.position
        others = [j for j in range(m) if j != i]
        cell = clip_robots(box, i, view.positions, view.radii, others, buffer=False)
        if cell:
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
        return velocity_action(view, _safe_py(view, v))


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
        if self.origin == "world":
            ox, oy = 0.0, 0.0
        else:
            b = view.spawn_box
            ox, oy = (b[0] + b[2]) / 2, (b[1] + b[3]) / 2
        n = roles(view.agent_names)[0]
        if kernel.AVAILABLE:
            own = view.positions[view.index]
            vx, vy = kernel.pfp_velocity(
                _workspace(), view.positions, n, (float(own[0]), float(own[1])),
                self.k_e, self.kappa, self.c, (ox, oy), float(view.speed_limits[view.index]),
            )  # fmt: skip
            return _step_action(view, vx, vy)
        pe = view.position
        rel = pe - view.pursuer_positions
        dist = np.maximum(np.hypot(rel[:, 0], rel[:, 1]), 1e-9)
        d = (self.k_e * rel / dist[:, None] ** self.kappa).sum(axis=0)
        d = d + self.c * (pe - np.array([ox, oy]))
        v = _unit(d) * view.speed_limit
        return velocity_action(view, _safe_py(view, v))
