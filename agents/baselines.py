"""The paper's scripted comparison methods (Section VI-C): AM, SH and OAVC.

How well each law is sourced (see also docs/errata.md):
AM follows a public implementation of Pierson et al. 2017; SH follows code whose
structure matches Fang et al. 2022's abstract (its constants are not verified against
the paper); OAVC is a reconstruction of Pierson & Rus 2017 from its title and the
standard obstacle-aware buffered Voronoi construction. Free parameters are exposed with
documented defaults. Like the paper, AM and SH ignore obstacles (compare them in
``open``); OAVC avoids them.

Several evaders: every method assigns the pursuers to the evaders as B-ECBVC does
(``agents.assignment``: balanced, by obstacle-aware path length, recomputed at a
capture). AM shrinks its assigned evader's cell in the Voronoi diagram of all robots
(Pierson, Wang & Schwager's multi-evader AM); SH runs its law on the sub-team around its
assigned evader; OAVC keeps its cell among all pursuers and centres the density on its
assigned evader. With one evader all three are unchanged.
"""

from __future__ import annotations

import math

import numpy as np

from agents import kernel
from agents.assignment import TeamAssignment
from agents.base import velocity_action
from agents.cells import clip_robots, obstacle_halfplanes, swept_regions
from agents.geometry import bisector_halfplane, box_polygon, clip_halfplanes, polygon_centroid
from agents.navigation import gaussian_centroid
from agents.params import MAX_LENGTH, MAX_MARGIN, MAX_WEIGHT, choice, number
from pursuit_env import AgentView


def _bounding_box(view: AgentView) -> tuple[float, float, float, float]:
    """The region Q an unbounded world is cut to [m].

    The space limit, else the spawn box grown by its own size; grown further to hold
    every robot.
    """
    lim = view.space_limit
    if lim is None:
        b = view.spawn_box
        w, h = b[2] - b[0], b[3] - b[1]
        lim = (b[0] - w, b[1] - h, b[2] + w, b[3] + h)
    lo = view.positions.min(axis=0) - 1.0
    hi = view.positions.max(axis=0) + 1.0
    return (
        min(lim[0], float(lo[0])),
        min(lim[1], float(lo[1])),
        max(lim[2], float(hi[0])),
        max(lim[3], float(hi[1])),
    )


class AreaMinimisation:
    """AM (Zhou et al. 2016; Pierson, Wang, Schwager 2017): shrink the evader's cell.

    The Voronoi diagram of all robots is cut to Q (the space limit; an unbounded world
    has no bounded cell otherwise). A pursuer whose cell shares an edge with the
    evader's moves at full speed to that edge's midpoint (normalised gradient descent
    on the evader cell's area); otherwise straight at the evader.

    Several evaders (the diagram holds every robot): ``assignment="balanced"`` (default)
    chases the evader ``agents.assignment`` gives it, as B-ECBVC does;
    ``assignment="nearest"`` is Pierson et al.'s rule as the public implementation reads
    it: the nearest evader whose cell shares an edge with the pursuer's, else the
    nearest evader. Both are the one-evader law with one evader.

    Args:
        edge_tol: smallest shared-edge length that counts as an edge [m] (a shared
            vertex does not).
        assignment: ``"balanced"`` or ``"nearest"`` (above).
    """

    def __init__(self, edge_tol: float = 1e-6, assignment: str = "balanced") -> None:
        """See the class docstring."""
        number("edge_tol", edge_tol, 0.0, 1.0, unit="m")
        choice("assignment", assignment, ("balanced", "nearest"))
        self.edge_tol = float(edge_tol)
        self.rule = assignment
        self.assignment = TeamAssignment()

    def reset(self, seed: int | None = None) -> None:
        """Forget the assignment (kept only with several evaders)."""
        self.assignment.reset()

    def edge_with(
        self, view: AgentView, e: int
    ) -> tuple[tuple[float, float], tuple[float, float]] | None:
        """The edge [m] of evader row ``e``'s cell on this pursuer's bisector, if any."""
        n = view.n_pursuers
        pos = view.positions.tolist()
        if view.n_evaders <= 1:
            cell = clip_robots(
                box_polygon(*_bounding_box(view)), n, pos, [0.0] * (n + 1), range(n), buffer=False
            )
        else:  # the evader's cell among every robot
            others = [j for j in range(len(pos)) if j != e]
            cell = clip_robots(
                box_polygon(*_bounding_box(view)), e, pos, [0.0] * len(pos), others, buffer=False
            )
        if not cell:
            return None
        nx, ny, c = bisector_halfplane(pos[e], pos[view.index])
        on = [v for v in cell if abs(nx * v[0] + ny * v[1] - c) < 1e-7 * max(1.0, abs(c))]
        if len(on) < 2:
            return None
        a, b = on[0], on[-1]
        if math.dist(a, b) < self.edge_tol:
            return None
        return (a[0], a[1]), (b[0], b[1])

    def chase(
        self, view: AgentView
    ) -> tuple[int, tuple[tuple[float, float], tuple[float, float]] | None]:
        """(view row of the evader this pursuer chases, the shared edge or None) [m]."""
        if view.n_evaders <= 1:
            return view.evader_index, self.edge_with(view, view.evader_index)
        if self.rule == "balanced":
            e = view.agent_names.index(self.assignment.evader_of(view))
            return e, self.edge_with(view, e)
        p = view.position
        rows = sorted(
            view.evader_indices,
            key=lambda k: (float(np.hypot(*(view.positions[k] - p))), k),
        )
        for k in rows:
            edge = self.edge_with(view, k)
            if edge is not None:
                return k, edge
        return rows[0], None

    def shared_edge(
        self, view: AgentView
    ) -> tuple[tuple[float, float], tuple[float, float]] | None:
        """The edge [m] of the chased evader's cell on this pursuer's bisector, if any."""
        return self.chase(view)[1]

    def act(self, view: AgentView) -> np.ndarray:
        """To the shared edge's midpoint, else at the evader."""
        e, edge = self.chase(view)
        if edge is None:
            pe = view.positions[e]
            d = pe - view.position
            n = float(np.hypot(d[0], d[1]))
            return velocity_action(view, d * (view.speed_limit / n) if n > 0 else np.zeros(2))
        (ax, ay), (bx, by) = edge
        mid = np.array([(ax + bx) / 2.0, (ay + by) / 2.0])
        d = mid - view.position
        n = float(np.hypot(d[0], d[1]))
        return velocity_action(view, d * (view.speed_limit / n) if n > 1e-12 else np.zeros(2))


class SurroundHunt:
    """SH (Fang, Wang, Xie, Chen 2022): balance surrounding against hunting.

    In polar coordinates about the evader (r_i, alpha_i), sorted counter-clockwise,
    each pursuer blocks the half-angle phi_i = arcsin(lambda_i) of the escape
    directions, lambda_i = v_i / v_e (its Apollonius circle seen from the evader).
    ``theta_i = (alpha_{i+1} - alpha_i mod 2 pi) - phi_i - phi_{i+1}`` is the gap to the
    next pursuer; then ``delta_i = 2 |theta_i - theta_{i-1}| / (4 pi - phi_{i+1} +
    phi_{i-1})``, ``gamma_i = sin(pi (r_i / (r_{i-1} + r_i + r_{i+1}))^(ln 2 / ln 3))``,
    ``beta_i = (pi / 2)(1 - exp(-delta_i gamma_i))`` and
    ``u_i = v_i [sin beta_i sgn(theta_i - theta_{i-1}) e_theta - cos beta_i e_r]``:
    equal gaps give a pure approach, unequal ones turn the pursuer toward surrounding.

    The paper's setting has a slower evader (lambda_i >= 1), where the Apollonius circle
    no longer subtends an angle at the evader: a faster pursuer's region always holds
    the half-plane of directions toward it, so phi_i = pi / 2 there (``slow_evader=
    "half_plane"``, default); ``"clip"`` clips lambda to 1 - 1e-4 as the reference code.

    With several evaders the law runs on the pursuer's sub-team and its assigned evader
    (``agents.assignment.TeamAssignment.team_of``): the others are not in its ring.
    """

    def __init__(self, slow_evader: str = "half_plane") -> None:
        """See the class docstring."""
        choice("slow_evader", slow_evader, ("half_plane", "clip"))
        self.slow_evader = slow_evader
        self.assignment = TeamAssignment()

    def reset(self, seed: int | None = None) -> None:
        """Forget the assignment (kept only with several evaders)."""
        self.assignment.reset()

    def _phi(self, lam: float) -> float:
        if lam >= 1.0:
            return math.pi / 2 if self.slow_evader == "half_plane" else math.asin(1 - 1e-4)
        return math.asin(lam)

    def act(self, view: AgentView) -> np.ndarray:
        """The SH command of this pursuer."""
        if view.n_evaders > 1:
            view = self.assignment.team_of(view)
        n = view.n_pursuers
        pe = view.evader_position
        rel = view.positions[:n] - pe
        r = np.hypot(rel[:, 0], rel[:, 1])
        alpha = np.mod(np.arctan2(rel[:, 1], rel[:, 0]), 2 * math.pi)
        ve = float(view.speed_limits[-1])
        phi = np.array([self._phi(float(view.speed_limits[k]) / ve) for k in range(n)])
        i = view.index
        e_r = rel[i] / max(r[i], 1e-12)
        e_t = np.array([-e_r[1], e_r[0]])
        v = view.speed_limit
        if n == 1:
            return velocity_action(view, -v * e_r)
        order = list(np.argsort(alpha, kind="stable"))
        k = order.index(i)
        nxt, prv = order[(k + 1) % n], order[(k - 1) % n]

        def gap(a: int, b: int) -> float:  # from a to the next pursuer b, CCW
            return float(np.mod(alpha[b] - alpha[a], 2 * math.pi)) - phi[a] - phi[b]

        theta_i = gap(i, nxt)
        theta_p = gap(prv, i)
        delta = 2.0 * abs(theta_i - theta_p) / (4.0 * math.pi - phi[nxt] + phi[prv])
        share = r[i] / max(r[prv] + r[i] + r[nxt], 1e-12)
        gamma = math.sin(math.pi * share ** (math.log(2) / math.log(3)))
        beta = (math.pi / 2) * (1.0 - math.exp(-delta * gamma))
        sgn = float(np.sign(theta_i - theta_p))
        u = v * (math.sin(beta) * sgn * e_t - math.cos(beta) * e_r)
        return velocity_action(view, u)


class ObstacleAwareVoronoi:
    """OAVC (Pierson & Rus 2017), reconstructed: to the evader-weighted centroid.

    The cell is the pursuer's buffered Voronoi cell among the pursuers only (moved in
    by r_i), cut to Q (the space limit, as for AM) and by a buffered separating
    half-plane to every nearby obstacle (its collision-free guarantee, as in the
    B-ECBVC). The density is a Gaussian belief about the evader, N(p_e, sigma^2 I);
    the pursuer moves with ``sat(k (C - p))`` toward the weighted centroid C, at most at
    its speed limit. With several evaders the density is centred on the pursuer's
    assigned evader (``agents.assignment``); the cell is unchanged.

    Args:
        sigma: width of the Gaussian at the evader [m].
        gain: proportional gain k [1/s].
        margin: extra clearance added to the buffers [m].
    """

    def __init__(self, sigma: float = 1.0, gain: float = 1.0, margin: float = 1e-3) -> None:
        """See the class docstring."""
        number("sigma", sigma, 0.0, MAX_LENGTH, lo_open=True, unit="m")
        number("gain", gain, 0.0, MAX_WEIGHT, lo_open=True, unit="1/s")
        number("margin", margin, 0.0, MAX_MARGIN, unit="m")
        self.sigma, self.gain, self.margin = float(sigma), float(gain), float(margin)
        self._ws: kernel.Workspace | None = None
        self.assignment = TeamAssignment()

    def reset(self, seed: int | None = None) -> None:
        """Forget the assignment (kept only with several evaders)."""
        self.assignment.reset()

    def cell(self, view: AgentView) -> list[tuple[float, float]]:
        """The obstacle-aware buffered Voronoi cell [m]."""
        n = view.n_pursuers
        i = view.index
        if kernel.AVAILABLE:  # the compiled path: the same cell (robots: the pursuers)
            if self._ws is None:
                self._ws = kernel.Workspace()
            swept = swept_regions(view.moving_obstacles, view.moving_velocities, view.dt)
            x0, y0, x1, y1 = _bounding_box(view)
            return kernel.robot_cell(
                self._ws, box_polygon(x0, y0, x1, y1), i, view.positions, view.radii, n, True,
                -1, self.margin, view.obstacles, view.radius + self.margin, swept,
            )  # fmt: skip
        pos = view.positions.tolist()
        poly = clip_robots(
            box_polygon(*_bounding_box(view)), i, pos, view.radii, [j for j in range(n) if j != i],
            margin=self.margin,
        )  # fmt: skip
        if not poly:
            return []
        px, py = pos[i]
        reach = max(math.hypot(x - px, y - py) for x, y in poly)
        planes = obstacle_halfplanes(
            (px, py), view.radius, view.obstacles, reach, view.moving_obstacles,
            view.moving_velocities, view.dt, self.margin,
        )  # fmt: skip
        return clip_halfplanes(poly, planes)

    def act(self, view: AgentView) -> np.ndarray:
        """``sat(k (C - p))`` toward the Gaussian-weighted centroid of the cell."""
        poly = self.cell(view)
        if not poly:
            return velocity_action(view, np.zeros(2))
        q = view.evader_position
        if view.n_evaders > 1:
            q = view.positions[view.agent_names.index(self.assignment.evader_of(view))]
        pe = (float(q[0]), float(q[1]))
        c = gaussian_centroid(poly, pe, self.sigma)
        if c is None:
            _, cx, cy = polygon_centroid(poly)
            c = (cx, cy)
        p = view.position
        u = self.gain * np.array([c[0] - p[0], c[1] - p[1]])
        # never overshoot the centroid in one step (it and p lie in the convex cell)
        lim = min(view.speed_limit, math.hypot(u[0], u[1]), math.dist(c, p) / view.dt)
        nu = float(np.hypot(u[0], u[1]))
        return velocity_action(view, u * (lim / nu) if nu > 1e-12 else np.zeros(2))
