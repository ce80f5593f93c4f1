"""B-ECBVC pursuers: the paper's method (Sections III, IV), one Policy per robot.

Each step, pursuer i, from its own view and memory:

1. E (eqs. 7, 8, 10): the evader-centred box with half-sizes
   Δx = max_j |x_j − x_e|, Δy = max_j |y_j − y_e|; once the evader is encircled
   (d_e <= 0, Definition 1) E shrinks (eqs. 14, 15): D = min(D_X, D_Y), the
   x- (y-) displacement over the last step of the pursuer farthest along x (y),
   γ = Δx / (Δx + Δy), Δx ← Δx − Dγ, Δy ← Δy − D(1 − γ).

   ``shrink="paper"`` applies the recursion as written. It
   stalls (D is at most v_p dt |cos| a step, so E ends up larger than the team and
   pulls it outward; against MCP everyone settles, D → 0, E freezes), so the default
   ``shrink="min"`` takes Δ ← min(eq. 10, Δ − Dγ): E never lags the team. Both keep
   Δ >= ``delta_floor`` (default half the capture reach (r_c + r_i + r_e) / 2, below
   the capture distance: a floor above it stops every capture, none lets the box
   collapse to a line).
2. The B-ECBVC (eq. 17): E grown by β_i = r_i, the evader's bisector (unbuffered),
   every pursuer's bisector moved toward p_i by r_i, and a separating half-plane to
   every obstacle that can reach the cell (eq. 16 as corrected, closed form; OSQP with
   ``separator="qp"``), moved onto the obstacle and back by r_i. Moving obstacles are
   replaced by the region they sweep over the step (the MPC: its horizon), both ways
   along their velocity: a shuttle may reverse at the end of its track.
3. The target: the cell's centroid under the navigation density φ = exp(−g/λ),
   g the obstacle-aware shortest-path distance to the evader (Section IV): the
   straight-line distance while the robot sees the evader (exact there, and cheap),
   Dijkstra on a grid once an obstacle blocks the line. ``density="uniform"`` is
   Section III's φ = C (eq. 11), whose centroid law is eq. (13).
   An empty cell (E shrunk past the robot, or a separator cut it away): the point of
   the safety cell (all separators and buffers, no E) nearest the evader. A robot
   outside its safety cell (a moving obstacle's sweep took its place) heads for the
   point of that cell nearest to where it would stop (``stopping_point``) first.
   A pursuer whose straight line to the evader is blocked by an obstacle centres a
   window of E's size (at most ``blocked_window``) on itself instead
   (``blocked="navigate"``): E around the evader would
   cut off the way round (in the ``corridor``, pursuers mirrored the evader along the
   walls until timeout in 6 of 20 runs; with the window on the robot, 20 of 20 captures).
   ``blocked="paper"`` keeps E on the evader.
   ``intercept=T`` (> 0 s, off by default) centres the density on the evader's
   *predicted* position p̂_e = p_e + v_e τ instead (``aim_point``): v_e its observed
   velocity, τ the Apollonius interception time (when a pursuer running straight at
   v_p,max meets a constant-velocity evader within the capture reach), at most T, and
   the target is where the segment to p̂_e leaves the cell (``geometry.segment_exit``:
   a straight interception run), or the centroid when that point is under one step
   away. Only the target inside the cell moves: E (still centred on the real evader), the
   bisectors and the separators are unchanged, so every guarantee below holds as is.
4. The step (eq. 13): v_p,max toward the target, shortened to land on it when it is
   nearer than v_p,max dt (no chattering). Target and robot lie in the convex cell,
   so the whole step does: this is the collision-free guarantee. A double or triple
   integrator (without the MPC: ``agents.mpc``) tracks that velocity, and also no faster
   than it can stop at the target (``stopping_speed``); it has no such guarantee.

Several evaders (beyond the paper; docs/controllers.md "Several evaders"): each pursuer
is assigned one (``agents.assignment``: balanced, by obstacle-aware path length, the same
from every pursuer's view, recomputed when the robots in view change) and items 1 and 3
read only its sub-team (the pursuers assigned to that evader) and that evader
(``BECBVC.team``). Item 2's cell is still cut by every robot (buffered bisectors to all
pursuers, unbuffered to all evaders) and every obstacle, so item 4's guarantee holds
as is. With one evader nothing changes, bit for bit.

``policy.trace`` keeps, per step, the cell polygon, the target, E's bounds and the
phase ("encircling" or "capturing") for plotting, and (the plain law) ``recover``:
whether the robot headed back into its safety cell instead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from agents import kernel
from agents.assignment import TeamAssignment
from agents.base import velocity_action
from agents.cells import clip_robots, obstacle_halfplanes, segment_blocked, swept_regions
from agents.geometry import (
    bisector_halfplane,
    box_polygon,
    clip_halfplanes,
    clip_polygon,
    nearest_point_in_convex,
    point_in_convex,
    polygon_centroid,
    segment_exit,
)
from agents.navigation import euclidean_centroid, geodesic_field, weighted_centroid
from agents.params import MAX_LENGTH, MAX_MARGIN, choice, flag, number
from pursuit_env import AgentView
from pursuit_env.geometry import hull_distances, signed_distance_to_hull_list

DENSITIES = ("navigation", "grid", "uniform")
"""Densities of the centroid: see ``BECBVC``'s ``density`` argument."""
SAFETY_BOX = 1e3
"""Half-size [m] of the box that stands in for 'unbounded' in the safety cell."""
MAX_HORIZON = 1e6
"""Largest finite interception horizon accepted [s]."""
OUTSIDE_TOL = 1e-6
"""How far [m] outside its safety cell a robot must be before it heads back into it
first (round-off alone leaves a robot up to ~1e-12 m outside)."""


@dataclass(frozen=True)
class TeamGeometry:
    """What every pursuer derives identically from the positions of one step."""

    positions: list[list[float]]
    """Positions as Python floats [m], the evader last."""
    d_e: float
    """Encirclement distance (eq. 2, signed) [m]."""
    extent: tuple[float, float]
    """eq. (10): max_j |x_j - x_e|, max_j |y_j - y_e| [m]."""
    farthest: tuple[int, int]
    """The pursuers attaining those maxima (i* and j* of eq. 14)."""
    bounds: tuple[float, float, float, float]
    """Bounding box of all positions (x0, y0, x1, y1) [m]."""


_TEAM: list[tuple[np.ndarray, TeamGeometry]] = []
TEAM_MEMO_SIZE = 4
"""Positions arrays whose ``team_geometry`` is kept (one per sub-team of a step)."""


def team_geometry(positions: np.ndarray, n: int) -> TeamGeometry:
    """d_e and E's extents for one step's positions ``(n + 1, 2)`` [m].

    A pure function of the positions: the views of one step share their positions
    array (and a sub-team's views theirs, ``agents.assignment.team_view``), so the result
    is memoised on it (the last ``TEAM_MEMO_SIZE`` arrays, held alive) and pursuers after
    the first reuse it (a computational shortcut; each would compute the same numbers).
    """
    for held, team in _TEAM:
        if held is positions:
            return team
    pos = positions.tolist()  # Python floats: a handful of numpy calls on 5 rows cost more
    xe, ye = pos[n]
    rx = [abs(q[0] - xe) for q in pos[:n]]
    ry = [abs(q[1] - ye) for q in pos[:n]]
    far = (rx.index(max(rx)), ry.index(max(ry)))  # the first maximum, as argmax
    xs, ys = [q[0] for q in pos], [q[1] for q in pos]
    d_e = hull_distances(positions, n, (n,))  # compiled (the same bits), or None
    team = TeamGeometry(
        positions=pos,
        d_e=signed_distance_to_hull_list(xe, ye, pos[:n]) if d_e is None else d_e[0],
        extent=(rx[far[0]], ry[far[1]]),
        farthest=far,
        bounds=(min(xs), min(ys), max(xs), max(ys)),
    )
    _TEAM.insert(0, (positions, team))
    del _TEAM[TEAM_MEMO_SIZE:]
    return team


_ROWS: list[tuple[np.ndarray, np.ndarray, int, int, tuple[np.ndarray, np.ndarray]]] = []


def _first_evader_rows(
    positions: np.ndarray, radii: np.ndarray, n: int, first: int
) -> tuple[np.ndarray, np.ndarray]:
    """``positions`` and ``radii`` [m] cut to the rows of the n pursuers and row ``first``.

    The views of one step share their arrays, so the cut is memoised on them (the last
    ``TEAM_MEMO_SIZE``, held alive) and every pursuer's kernel call reads the same
    arrays (a computational shortcut: each would cut the same rows).
    """
    for pos, rad, nn, ff, cut in _ROWS:
        if pos is positions and rad is radii and nn == n and ff == first:
            return cut
    rows = [*range(n), first]
    cut = (positions[rows], radii[rows])
    for a in cut:  # shared by the step's pursuers: nobody may write it
        a.setflags(write=False)
    _ROWS.insert(0, (positions, radii, n, first, cut))
    del _ROWS[TEAM_MEMO_SIZE:]
    return cut


def intercept_time(
    rel: tuple[float, float],
    velocity: tuple[float, float],
    speed: float,
    reach: float,
    cap: float,
) -> float:
    """Apollonius interception time [s] of a constant-velocity evader, at most ``cap``.

    The smallest τ >= 0 with ||rel + velocity τ|| <= speed τ + reach: when a pursuer
    that runs straight at ``speed`` [m/s] can first be within ``reach`` [m] of an
    evader at ``rel`` [m] (relative to the pursuer) moving at ``velocity`` [m/s]
    (squaring gives A τ^2 − b τ − c = 0, A = speed^2 − |velocity|^2, b = 2 (rel ·
    velocity − speed reach), c = |rel|^2 − reach^2). 0 when it is already within reach;
    ``cap`` [s] when the evader is at least as fast and runs away (no interception).
    """
    rx, ry = rel
    vx, vy = velocity
    c = rx * rx + ry * ry - reach * reach
    if c <= 0.0:
        return 0.0
    a = speed * speed - (vx * vx + vy * vy)
    b = 2.0 * (rx * vx + ry * vy - speed * reach)
    if a > 0.0:  # the pursuer is faster: exactly one positive root (c > 0)
        tau = (b + math.sqrt(b * b + 4.0 * a * c)) / (2.0 * a)
    elif a == 0.0:  # equal speeds: b tau + c = 0
        tau = -c / b if b < 0.0 else math.inf
    else:  # a faster evader: the smaller positive root, if it comes closer at all
        disc = b * b + 4.0 * a * c
        tau = (b + math.sqrt(disc)) / (2.0 * a) if b < 0.0 and disc >= 0.0 else math.inf
    return min(max(tau, 0.0), cap)


def stopping_time(view: AgentView) -> float:
    """A bound [s] on the time this robot needs to stop from its limits' worst state.

    0 for a single integrator (it sets its velocity); v_max / a_max for a double
    integrator; v_max / a_max + a_max / j_max for a triple one (the acceleration must
    first turn round at the jerk limit). A robot that steps toward its cell's centroid
    but cannot stop within a step must keep clear of where a moving obstacle can be
    until it has stopped.
    """
    if view.dynamics == "single":
        return 0.0
    i = view.index
    v, a = float(view.speed_limits[i]), float(view.accel_limits[i])
    t = v / a
    if view.dynamics == "triple":
        t += a / float(view.jerk_limits[i])
    return t


def stopping_speed(view: AgentView, dist: float) -> float:
    """The speed [m/s] from which this robot can still stop within ``dist`` [m].

    Braking at a_max after a delay τ (one step dt, plus a_max / j_max for a triple
    integrator, whose acceleration turns round at the jerk limit) covers s τ + s^2 / 2a;
    this is the s at which that equals ``dist``. A double or triple integrator that
    chased its target at the single-integrator law's speed overshot it by up to
    v^2 / 2a + v a / j (0.45 m at v = 1, a = 2, j = 5 m/s^3), into whatever lies beyond
    its cell.
    """
    i = view.index
    a = float(view.accel_limits[i])
    tau = view.dt
    if view.dynamics == "triple":
        tau += a / float(view.jerk_limits[i])
    return a * (math.sqrt(tau * tau + 2.0 * max(dist, 0.0) / a) - tau)


def stopping_point(view: AgentView) -> tuple[float, float]:
    """Where [m] this robot would about come to rest if it braked now.

    Its position for a single integrator; else the position moved along its velocity v
    by |v| (τ + |v| / 2 a_max), τ as in ``stopping_speed``.
    """
    px, py = float(view.position[0]), float(view.position[1])
    if view.dynamics == "single":
        return px, py
    i = view.index
    vx, vy = float(view.velocity[0]), float(view.velocity[1])
    a = float(view.accel_limits[i])
    tau = view.dt
    if view.dynamics == "triple":
        tau += a / float(view.jerk_limits[i])
    ahead = tau + math.hypot(vx, vy) / (2.0 * a)
    return px + vx * ahead, py + vy * ahead


class BECBVC:
    """One B-ECBVC pursuer (see the module docstring for the law).

    Args:
        shrink: ``"min"`` (default: Δ ← min(eq. 10, Δ − Dγ)) or ``"paper"`` (eq. 15
            as printed).
        delta_floor: smallest half-size of E [m]; default (r_c + r_i + r_e) / 2.
        density: ``"navigation"`` (default: φ = exp(−g/λ), g the straight-line
            distance to the evader when the robot sees it, else the grid geodesic),
            ``"grid"`` (always the grid geodesic) or ``"uniform"`` (φ = C, eq. 11).
        density_scale: λ [m] in φ = exp(−g / λ). The paper prints exp(−g) without
            g's unit. Default (None): λ = (r_c + r_i + r_e) / 3, a third of the
            capture reach (0.53 m at the paper's radii). Why it scales with the reach:
            a pursuer beside the evader moves to a centroid about d/2 + 1.2 λ away
            from it, so it settles at d ≈ 2.4 λ; that must lie inside the reach or a
            lone chaser hovers just outside capture (Fig. 9's r_c = 0.5 m, r_i = 0:
            λ = 0.5 m left 2 of 20 captures, λ = reach / 3 twelve).
        grid: grid spacing of the navigation function [m].
        separator: ``"closed"`` (exact closed form) or ``"qp"`` (OSQP, eq. 16).
        margin: extra clearance added to every buffer [m], against round-off.
        record_trace: keep the per-step trace.
        blocked: ``"navigate"`` (default: a robot that cannot see the evader centres its
            window on itself) or ``"paper"`` (E always on the evader).
        blocked_window: half-size of that window [m], at most E's (default: E's). 4 m
            cuts the decision cost at n = 4 in ``dense`` by ~40 % (fewer obstacles
            to separate) but lost 1 of 38 GP and 1 of 19 PFP Table I runs.
        intercept: the largest prediction horizon T [s] of the interception aim
            (``aim_point``); 0 (default) aims at the evader itself, the paper's law,
            bitwise; ``inf``: no cap. Needs a non-uniform density (φ = C has no centre).
    """

    def __init__(
        self,
        shrink: str = "min",
        delta_floor: float | None = None,
        density: str = "navigation",
        density_scale: float | None = None,
        grid: float = 0.4,
        separator: str = "closed",
        margin: float = 1e-3,
        record_trace: bool = True,
        blocked: str = "navigate",
        blocked_window: float = math.inf,
        intercept: float = 0.0,
    ) -> None:
        """See the class docstring."""
        choice("shrink", shrink, ("min", "paper"))
        choice("density", density, tuple(DENSITIES))
        choice("separator", separator, ("closed", "qp"))
        if density_scale is not None:
            number("density_scale", density_scale, 0.0, MAX_LENGTH, lo_open=True, unit="m")
        number("grid", grid, 0.0, 100.0, lo_open=True, unit="m")
        if delta_floor is not None:
            number("delta_floor", delta_floor, 0.0, MAX_LENGTH, unit="m")
        number("margin", margin, 0.0, MAX_MARGIN, unit="m")
        flag("record_trace", record_trace)
        choice("blocked", blocked, ("navigate", "paper"))
        number("intercept", intercept, 0.0, MAX_HORIZON, unit="s", allow_inf=True)
        if intercept > 0.0 and density == "uniform":
            raise ValueError(
                f"intercept={intercept!r} needs a non-uniform density (it moves the density's "
                "centre), got density='uniform'"
            )
        number(
            "blocked_window",
            blocked_window,
            0.0,
            MAX_LENGTH,
            lo_open=True,
            unit="m",
            allow_inf=True,
        )
        self.shrink = shrink
        self.delta_floor = None if delta_floor is None else float(delta_floor)
        self.density = density
        self.density_scale = None if density_scale is None else float(density_scale)
        self.grid = float(grid)
        self.separator = separator
        self.margin = float(margin)
        self.record_trace = record_trace
        self.blocked = blocked
        self.blocked_window = float(blocked_window)
        self.intercept = float(intercept)
        self.reset()

    sweep_horizon: float | None = None
    """How far ahead [s] moving obstacles' swept regions reach (None: one step dt plus
    the robot's ``stopping_time``: 0 for a single integrator)."""

    def reset(self, seed: int | None = None) -> None:
        """Forget E's recursion and the trace."""
        self._delta: tuple[float, float] | None = None
        self._capturing = False
        self.trace: list[dict[str, Any]] = []
        self._pos_view: AgentView | None = None
        self._pos: list[list[float]] = []
        self._ws = kernel.Workspace() if kernel.AVAILABLE else None
        self._ws_cell: list[tuple[float, float]] | None = None  # the cell held in _ws
        self.assignment = TeamAssignment()  # several evaders: which one, by name
        self._chasing: str | None = None  # the evader E's recursion belongs to (by name)

    def team(self, view: AgentView) -> AgentView:
        """The view E, the density and the capture logic read (``view`` itself for one evader).

        With several evaders: ``view`` cut to this robot's sub-team and its assigned
        evader (``agents.assignment``), the evader last. The cells always use the whole
        ``view``: every robot and obstacle cuts them.
        """
        if view.n_evaders <= 1:
            return view
        return self.assignment.team_of(view)

    def _positions(self, view: AgentView) -> list[list[float]]:
        """The view's positions as Python floats (numpy scalars are slow in loops)."""
        if self._pos_view is not view:
            self._team = team_geometry(view.positions, view.n_pursuers)
            self._pos = self._team.positions
            self._pos_view = view
        return self._pos

    # ------------------------------------------------------------------ E
    def _box(self, view: AgentView, encircled: bool) -> tuple[float, float]:
        """Half-sizes (Δx, Δy) of E this step [m] (eqs. 10, 14, 15)."""
        self._positions(view)
        team = self._team
        dx10, dy10 = team.extent
        floor = self.delta_floor
        if floor is None:
            floor = 0.5 * (view.capture_radius + view.radius + float(view.radii[-1]))
        chasing = view.agent_names[view.evader_index]
        if chasing != self._chasing:
            if self._chasing is not None:  # another evader (re-assignment): a new recursion
                self._delta, self._capturing = None, False
            self._chasing = chasing
        if not encircled or self._delta is None or not self._capturing:
            dx, dy = dx10, dy10
        else:
            px, py = self._delta
            vel = view.velocities
            d_x = abs(float(vel[team.farthest[0], 0])) * view.dt  # D_X: farthest along x
            d_y = abs(float(vel[team.farthest[1], 1])) * view.dt  # D_Y: farthest along y
            d = min(d_x, d_y)  # eq. (14)
            gamma = px / (px + py) if px + py > 0 else 0.5
            dx, dy = px - d * gamma, py - d * (1.0 - gamma)  # eq. (15)
            if self.shrink == "min":
                dx, dy = min(dx, dx10), min(dy, dy10)
        dx, dy = max(dx, floor), max(dy, floor)
        self._capturing = encircled
        self._delta = (dx, dy)
        return dx, dy

    # ------------------------------------------------------------------ cell
    def _movers(self, view: AgentView) -> tuple[tuple[np.ndarray, ...], np.ndarray, float]:
        """(bodies, velocities, horizon) whose swept regions stand for the movers.

        A moving obstacle covers, over the horizon h, the region it sweeps at its current
        velocity v; but a shuttle reverses at the ends of its track, at a time the view
        does not tell, and comes back over the place it left. So each body is moved back
        by v h and swept over 2 h: the hull of its positions between -v h and +v h, every
        place it can reach within h moving along its line at speed |v|.
        """
        h = self.sweep_horizon
        if h is None:
            h = view.dt + stopping_time(view)
        bodies, vel = view.moving_obstacles, view.moving_velocities
        if not len(bodies):
            return bodies, vel, h
        back = tuple(b - v * h for b, v in zip(bodies, vel, strict=True))
        return back, vel, 2.0 * h

    def _obstacle_planes(self, view: AgentView, reach: float) -> list[tuple[float, float, float]]:
        p = view.position
        r = view.radius
        bodies, vel, h = self._movers(view)
        return obstacle_halfplanes(
            p, r, view.obstacles, reach, bodies, vel, h, self.margin, self.separator
        )

    def cell(
        self,
        view: AgentView,
        delta: tuple[float, float],
        centre: tuple[float, float] | None = None,
    ) -> list[tuple[float, float]]:
        """The B-ECBVC (eq. 17) of this robot for E's half-sizes ``delta`` [m].

        E is centred on the (assigned) evader; ``centre`` moves it (a blocked robot's
        window).
        """
        if centre is None:
            team = self.team(view)
            cx, cy = self._positions(team)[team.n_pursuers]
        else:
            cx, cy = centre
        r = view.radius
        dx, dy = delta
        return self._clip(view, box_polygon(cx - dx - r, cy - dy - r, cx + dx + r, cy + dy + r))

    def safety_cell(self, view: AgentView) -> list[tuple[float, float]]:
        """Separators and buffers without E (for when the B-ECBVC is empty)."""
        px, py = view.position
        b = SAFETY_BOX
        return self._clip(view, box_polygon(px - b, py - b, px + b, py + b))

    def _clip(self, view: AgentView, box: list[tuple[float, float]]) -> list[tuple[float, float]]:
        """``box`` cut by every bisector (buffered but the evaders') and separator."""
        i = view.index
        n = view.n_pursuers
        if view.n_evaders > 1:
            return self._clip_multi(view, box)
        if self._ws is not None and self.separator == "closed":  # the compiled path
            swept = swept_regions(*self._movers(view))
            poly = kernel.robot_cell(
                self._ws, box, i, view.positions, view.radii, n + 1, True, n, self.margin,
                view.obstacles, view.radius + self.margin, swept,
            )  # fmt: skip
            self._ws_cell = poly
            return poly
        pos = self._positions(view)
        poly = clip_robots(
            box,
            i,
            pos,
            view.radii,
            [j for j in range(n + 1) if j != i],
            margin=self.margin,
            unbuffered=(n,),
        )
        if not poly:
            return []
        px, py = pos[i]
        reach = max(math.hypot(x - px, y - py) for x, y in poly)
        return clip_halfplanes(poly, self._obstacle_planes(view, reach))

    def _clip_multi(
        self, view: AgentView, box: list[tuple[float, float]]
    ) -> list[tuple[float, float]]:
        """``_clip`` with several evaders: every evader's bisector (unbuffered) cuts too.

        Compiled: ``box`` is first cut by the bisectors to every evader but the first
        (unbuffered), then the kernel cuts it by the pursuers, the first evader and the
        obstacles (the same half-planes as the reference below, so the same cell to
        round-off). The reference: ``clip_robots`` over every robot. Neither depends on
        which evader this robot chases.
        """
        i = view.index
        n = view.n_pursuers
        first, *rest = view.evader_indices
        if self._ws is not None and self.separator == "closed":
            px, py = float(view.position[0]), float(view.position[1])
            for k in rest:
                qx, qy = float(view.positions[k, 0]), float(view.positions[k, 1])
                box = clip_polygon(
                    box, *bisector_halfplane((px, py), (qx, qy), 0.0, 1 if i < k else -1)
                )
                if len(box) < 3:
                    self._ws_cell = None
                    return []
            pos_rows, rad_rows = _first_evader_rows(view.positions, view.radii, n, first)
            swept = swept_regions(*self._movers(view))
            poly = kernel.robot_cell(
                self._ws, box, i, pos_rows, rad_rows, n + 1, True, n,
                self.margin, view.obstacles, view.radius + self.margin, swept,
            )  # fmt: skip
            self._ws_cell = poly
            return poly
        self._ws_cell = None
        pos = view.positions.tolist()
        poly = clip_robots(
            box,
            i,
            pos,
            view.radii,
            [j for j in range(len(pos)) if j != i],
            margin=self.margin,
            unbuffered=view.evader_indices,
        )
        if not poly:
            return []
        px, py = pos[i]
        reach = max(math.hypot(x - px, y - py) for x, y in poly)
        return clip_halfplanes(poly, self._obstacle_planes(view, reach))

    # ------------------------------------------------------------------ target
    def _lambda(self, view: AgentView) -> float:
        """λ [m] of the navigation density (``density_scale``, default reach / 3)."""
        if self.density_scale is not None:
            return self.density_scale
        reach = view.capture_radius + view.radius + float(view.radii[view.evader_index])
        return max(reach, 1e-3) / 3.0

    def aim_point(self, view: AgentView) -> tuple[float, float]:
        """Where [m] the density is centred: the evader, or its predicted position.

        With ``intercept`` = T > 0: p̂_e = p_e + v_e τ, v_e the evader's observed
        velocity and τ = ``intercept_time`` (the Apollonius interception time of this
        pursuer at v_p,max against a constant-velocity evader, within the capture reach
        r_c + r_i + r_e), at most T: the pursuer leads the evader by the time it needs
        to reach it (the interception point on the Apollonius circle), and stops
        leading once within reach (τ = 0).

        It falls back to p_e (the paper's law) when the evader's velocity is zero or
        no interception exists (a faster evader running away, T = inf); when p̂_e lies
        outside the space limit (the prediction is an escape, and aiming at the limit
        drives the evader into it: clamping p̂_e onto the limit lost 2 more of 20
        held-out MCP runs than falling back); and when an obstacle lies on the
        evader's straight run to p̂_e (within r_e) or on this robot's line to it
        (within r_i): a straight-line prediction and the straight-line density mean
        nothing there. Callers use it only while the robot sees the evader
        (``decide``).
        """
        pos = self._positions(view)
        ex, ey = pos[view.n_pursuers]
        if self.intercept <= 0.0:
            return ex, ey
        ve = view.velocities[view.evader_index]
        vx, vy = float(ve[0]), float(ve[1])
        if vx == 0.0 and vy == 0.0:
            return ex, ey
        px, py = pos[view.index]
        re = float(view.radii[view.evader_index])
        reach = view.capture_radius + view.radius + re
        tau = intercept_time((ex - px, ey - py), (vx, vy), view.speed_limit, reach, self.intercept)
        if not 0.0 < tau < math.inf:
            return ex, ey
        ax, ay = ex + vx * tau, ey + vy * tau
        lim = view.space_limit
        if lim is not None and not (lim[0] <= ax <= lim[2] and lim[1] <= ay <= lim[3]):
            return ex, ey  # a predicted escape: aiming at the limit only drives it there
        parts = view.obstacles
        if parts and (
            segment_blocked((ex, ey), (ax, ay), parts, re)
            or segment_blocked((px, py), (ax, ay), parts, view.radius)
        ):
            return ex, ey
        return ax, ay

    def _target(
        self,
        view: AgentView,
        poly: list[tuple[float, float]],
        blocked: bool,
        aim: tuple[float, float] | None = None,
    ) -> tuple[float, float]:
        """The cell's centroid under the density in force (module docstring, item 3).

        The density is centred on ``aim`` [m] (default: the evader's position).
        """
        c = None
        if self.density != "uniform":
            pe = self._positions(view)[view.n_pursuers] if aim is None else aim
            pe = (pe[0], pe[1])
            parts = view.obstacles
            if self.density == "navigation" and not blocked:  # the line is free
                if self._ws is not None and poly is self._ws_cell:
                    c = kernel.centroid(self._ws, pe, self._lambda(view))
                else:
                    c = euclidean_centroid(poly, pe, self._lambda(view))
            else:
                self._positions(view)
                bx0, by0, bx1, by1 = self._team.bounds  # the window: cell and robots, +2 m
                xs, ys = [x for x, _ in poly], [y for _, y in poly]
                lo = (min(min(xs), bx0) - 2.0, min(min(ys), by0) - 2.0)
                hi = (max(max(xs), bx1) + 2.0, max(max(ys), by1) + 2.0)
                field = geodesic_field(parts, view.radius, pe, lo, hi, self.grid)
                if self._ws is not None and poly is self._ws_cell:
                    c = kernel.grid_centroid(self._ws, field, self._lambda(view))
                else:
                    c = weighted_centroid(poly, field, self._lambda(view))
        if c is None:
            _, cx, cy = polygon_centroid(poly)
            c = (cx, cy)
        return c

    def decide(self, view: AgentView) -> dict[str, Any]:
        """Items 1-3 of the module docstring: E, the cell and the target this step.

        Returns ``cell`` (CCW vertex list, [] if empty), ``target`` (m), ``aim`` (the
        density's centre, m: the evader unless ``intercept``), ``delta`` (E's
        half-sizes, m), ``encircled`` and ``empty``.
        """
        team = self.team(view)  # E, the density, capture: the sub-team and its evader
        self._positions(team)
        encircled = self._team.d_e <= 0.0
        delta = self._box(team, encircled)
        pos = self._positions(team)  # Python floats: numpy scalars are slow in arithmetic
        p = pos[team.index]
        pe = pos[team.n_pursuers]
        blocked = bool(view.obstacles) and segment_blocked(p, pe, view.obstacles, view.radius)
        if blocked and self.blocked == "navigate":
            half = min(max(delta), self.blocked_window)  # around the robot: the way round
            # is not cut off, and a local window keeps the obstacles to separate few
            poly = self.cell(view, (half, half), centre=(float(p[0]), float(p[1])))
        else:
            poly = self.cell(view, delta)
        empty = not poly
        # the interception aim only while the robot sees the evader: a blocked robot
        # follows the geodesic to where the evader is (a straight-line τ means nothing)
        aim = (pe[0], pe[1]) if blocked else self.aim_point(team)
        if (
            aim != (pe[0], pe[1])  # an interception aim (intercept > 0, not a fallback)
            and not empty
            and point_in_convex(p[0], p[1], poly, OUTSIDE_TOL)
        ):
            # head straight for it, as far as the cell goes: the predicted point lies
            # past the bisector with the evader, where the cell's mass nearest to it
            # is off to one side along that bisector (a centroid there slides sideways)
            target = segment_exit(p, aim, poly)
            if math.hypot(target[0] - p[0], target[1] - p[1]) < view.speed_limit * view.dt:
                target = self._target(team, poly, blocked, aim)
        elif not empty:
            target = self._target(team, poly, blocked, aim)
        else:
            safe = self.safety_cell(view)
            target = nearest_point_in_convex(team.evader_position, safe) if safe else (p[0], p[1])
        return {
            "cell": poly,
            "target": target,
            "aim": aim,
            "delta": delta,
            "encircled": encircled,
            "empty": empty,
        }

    def _record(self, view: AgentView, d: dict[str, Any], **extra: Any) -> None:
        if not self.record_trace:
            return
        pe = self.team(view).evader_position
        p = view.position
        dx, dy = d["delta"]
        poly = d["cell"]
        self.trace.append(
            {
                "time": view.time,
                "cell": np.asarray(poly, dtype=float).reshape(-1, 2),
                "target": (float(d["target"][0]), float(d["target"][1])),
                "box": (float(pe[0] - dx), float(pe[1] - dy), float(pe[0] + dx), float(pe[1] + dy)),
                "phase": "capturing" if d["encircled"] else "encircling",
                "empty": d["empty"],
                "in_cell": bool(poly) and point_in_convex(float(p[0]), float(p[1]), poly, 1e-6),
                **extra,
            }
        )

    def act(self, view: AgentView) -> np.ndarray:
        """The pursuer's action this step (see the module docstring)."""
        if view.n_evaders == 0:  # no evader in the view: hold (brake) in place
            return velocity_action(view, (0.0, 0.0))
        d = self.decide(view)
        team = self.team(view)
        p = self._positions(team)[team.index]
        target = d["target"]
        poly = d["cell"]
        recover = False
        if not (poly and point_in_convex(p[0], p[1], poly, OUTSIDE_TOL)):
            # outside its B-ECBVC: is it outside the safety cell too (a mover's sweep
            # took its place)? Then the way to the target may cross the excluded region:
            # it first goes back into the safety cell, to the point nearest to where it
            # would stop (a robot already on its way out keeps going)
            safe = self.safety_cell(view)
            if safe and not point_in_convex(p[0], p[1], safe, OUTSIDE_TOL):
                target = nearest_point_in_convex(stopping_point(view), safe)
                d = {**d, "target": target}
                recover = True
        dx, dy = target[0] - p[0], target[1] - p[1]
        dist = math.hypot(dx, dy)
        step = min(view.speed_limit * view.dt, dist)  # eq. (13), landing on the target when near
        if view.dynamics != "single":  # no faster than it can stop at the target
            step = min(step, stopping_speed(view, dist) * view.dt)
        k = step / (dist * view.dt) if dist > 1e-12 else 0.0
        self._record(view, d, recover=recover)
        return velocity_action(view, (dx * k, dy * k))
