"""B-ECBVC pursuers: the paper's method (Sections III, IV), one Policy per robot.

Each step, pursuer i, from its own view and memory:

1. E (eqs. 7, 8, 10): the evader-centred box with half-sizes
   Δx = max_j |x_j − x_e|, Δy = max_j |y_j − y_e|; once the evader is encircled
   (d_e <= 0, Definition 1) E shrinks (eqs. 14, 15): D = min(D_X, D_Y), the
   x- (y-) displacement over the last step of the pursuer farthest along x (y),
   γ = Δx / (Δx + Δy), Δx ← Δx − Dγ, Δy ← Δy − D(1 − γ).

   ``shrink="paper"`` applies the recursion as written. D is at most v_p dt |cos| a
   step, so that E can end up larger than the team and pull it outward, and it stops
   shrinking once the team settles (D → 0; docs/errata.md). The default
   ``shrink="min"`` takes Δ ← min(eq. 10, Δ − Dγ): E never lags the team. Both keep
   Δ >= ``delta_floor`` (default half the capture reach (r_c + r_i + r_e) / 2, below
   the capture distance: a floor above it would rule out capture, and without one the
   box can collapse to a line).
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
   cut off the way round the obstacle (docs/controllers.md has the corridor runs).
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
from typing import Any, NamedTuple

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


class Decision(NamedTuple):
    """One pursuer's decision for one step (``BECBVC.decide``: the module's items 1-3).

    Immutable (a NamedTuple: cheaper to build each step than a frozen dataclass).
    """

    cell: list[tuple[float, float]]
    """The B-ECBVC (eq. 17) as a CCW vertex list [m]; ``[]`` when it is empty."""
    target: tuple[float, float]
    """Where the robot heads this step [m]: the cell's centroid, the end of a straight
    interception run, or (empty cell) the safety cell's point nearest the evader."""
    aim: tuple[float, float]
    """The navigation density's centre [m]: the evader, or its predicted position
    (``intercept``)."""
    delta: tuple[float, float]
    """E's half-sizes (Δx, Δy) this step [m] (eqs. 10, 14, 15)."""
    encircled: bool
    """Whether the (sub-)team encircles its evader: d_e <= 0 (Definition 1)."""
    empty: bool
    """Whether ``cell`` is empty."""


def compiled_workspace(separator: str) -> kernel.Workspace | None:
    """The single choice between the compiled and the plain-Python geometry.

    A kernel workspace when the compiled kernel is in use (``kernel.AVAILABLE``) and the
    separators are the closed form (the kernel has no QP); else None, and every cell and
    centroid is computed by the plain-Python reference (``agents.cells``,
    ``agents.navigation``: the same cells and centroids to round-off).
    """
    return kernel.Workspace() if kernel.AVAILABLE and separator == "closed" else None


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


def _xy(team: TeamGeometry, row: int) -> tuple[float, float]:
    """Row ``row`` of ``team``'s positions as a point [m]."""
    x, y = team.positions[row]
    return x, y


def _grown_box(
    centre: tuple[float, float], delta: tuple[float, float], radius: float
) -> list[tuple[float, float]]:
    """E (half-sizes ``delta`` about ``centre``) grown by the robot's ``radius`` [m]."""
    cx, cy = centre
    dx, dy = delta
    return box_polygon(cx - dx - radius, cy - dy - radius, cx + dx + radius, cy + dy + radius)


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
    this is the s at which that equals ``dist``. At the single-integrator law's speed v
    a double or triple integrator would overshoot its target by up to v^2 / 2a + v a / j
    [m], into whatever lies beyond its cell.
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
            lone chaser hovers just outside capture (docs/controllers.md, "λ").
        grid: grid spacing of the navigation function [m].
        separator: ``"closed"`` (exact closed form) or ``"qp"`` (OSQP, eq. 16).
        margin: extra clearance added to every buffer [m], against round-off.
        record_trace: keep the per-step trace.
        blocked: ``"navigate"`` (default: a robot that cannot see the evader centres its
            window on itself) or ``"paper"`` (E always on the evader).
        blocked_window: half-size of that window [m], at most E's (default: E's). A
            smaller window leaves fewer obstacles to separate (a cheaper step);
            docs/controllers.md has its measured cost and success.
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
        self._ws = compiled_workspace(self.separator)  # None: the plain-Python geometry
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

    # ------------------------------------------------------------------ E
    def _box(self, view: AgentView, team: TeamGeometry, encircled: bool) -> tuple[float, float]:
        """Half-sizes (Δx, Δy) of E this step [m] (eqs. 10, 14, 15).

        ``team`` is ``team_geometry`` of ``view``.
        """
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

        E is centred on the (assigned) evader; ``centre`` [m] moves it (a blocked robot's
        window).
        """
        if centre is None:
            team = self.team(view)
            centre = _xy(team_geometry(team.positions, team.n_pursuers), team.n_pursuers)
        return self._cut(view, _grown_box(centre, delta, view.radius))[0]

    def safety_cell(self, view: AgentView) -> list[tuple[float, float]]:
        """Separators and buffers without E (for when the B-ECBVC is empty) [m]."""
        px, py = view.position
        b = SAFETY_BOX
        return self._cut(view, box_polygon(px - b, py - b, px + b, py + b))[0]

    def _cut(
        self, view: AgentView, box: list[tuple[float, float]]
    ) -> tuple[list[tuple[float, float]], kernel.Workspace | None]:
        """``box`` cut by every robot's bisector and every obstacle's separator.

        The bisectors to the pursuers are buffered (moved toward this robot by r_i), those
        to the evaders not; every obstacle that can reach the cell gets a separator. None of
        it depends on which evader this robot chases. Returns the cell (CCW, [m]; ``[]`` if
        empty) and the kernel workspace that now holds it (compiled path), else None.

        Compiled (``compiled_workspace``): ``box`` is first cut by the bisectors to every
        evader but the first (none with one evader), then the kernel cuts it by the
        pursuers, the first evader (if any) and the obstacles. The plain-Python reference cuts by
        every robot (``clip_robots``), then by the separators: the same half-planes, so the
        same cell to round-off.
        """
        i = view.index
        n = view.n_pursuers
        ws = self._ws
        if ws is not None:
            evaders = view.evader_indices
            if len(evaders) > 1:
                px, py = float(view.position[0]), float(view.position[1])
                for k in evaders[1:]:
                    qx, qy = float(view.positions[k, 0]), float(view.positions[k, 1])
                    box = clip_polygon(
                        box, *bisector_halfplane((px, py), (qx, qy), 0.0, 1 if i < k else -1)
                    )
                    if len(box) < 3:
                        return [], None
                pos_rows, rad_rows = _first_evader_rows(view.positions, view.radii, n, evaders[0])
            else:  # the view's own rows: the pursuers, then the evader if there is one
                pos_rows, rad_rows = view.positions, view.radii
            swept = swept_regions(*self._movers(view))
            poly = kernel.robot_cell(
                ws, box, i, pos_rows, rad_rows, n + min(len(evaders), 1), True, n,
                self.margin, view.obstacles, view.radius + self.margin, swept,
            )  # fmt: skip
            return poly, ws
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
            return [], None
        px, py = pos[i]
        reach = max(math.hypot(x - px, y - py) for x, y in poly)
        return clip_halfplanes(poly, self._obstacle_planes(view, reach)), None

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
        drives the evader into it; docs/controllers.md compares clamping p̂_e onto the
        limit); and when an obstacle lies on the
        evader's straight run to p̂_e (within r_e) or on this robot's line to it
        (within r_i): a straight-line prediction and the straight-line density mean
        nothing there. Callers use it only while the robot sees the evader
        (``decide``).
        """
        return self._aim(view, team_geometry(view.positions, view.n_pursuers))

    def _aim(self, view: AgentView, team: TeamGeometry) -> tuple[float, float]:
        """``aim_point`` with ``team`` = ``team_geometry`` of ``view``."""
        pos = team.positions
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
        team: TeamGeometry,
        poly: list[tuple[float, float]],
        ws: kernel.Workspace | None,
        blocked: bool,
        aim: tuple[float, float],
    ) -> tuple[float, float]:
        """The centroid [m] of the non-empty cell ``poly`` under the density in force.

        The density (module docstring, item 3) is centred on ``aim`` [m].         ``team`` is ``team_geometry`` of ``view``; ``ws`` the kernel workspace holding
        ``poly`` (``_cut``), whose centroids are then computed there, else None.
        """
        c = None
        if self.density != "uniform":
            pe = (aim[0], aim[1])
            parts = view.obstacles
            if self.density == "navigation" and not blocked:  # the line is free
                if ws is not None:
                    c = kernel.centroid(ws, pe, self._lambda(view))
                else:
                    c = euclidean_centroid(poly, pe, self._lambda(view))
            else:
                bx0, by0, bx1, by1 = team.bounds  # the window: cell and robots, +2 m
                xs, ys = [x for x, _ in poly], [y for _, y in poly]
                lo = (min(min(xs), bx0) - 2.0, min(min(ys), by0) - 2.0)
                hi = (max(max(xs), bx1) + 2.0, max(max(ys), by1) + 2.0)
                field = geodesic_field(parts, view.radius, pe, lo, hi, self.grid)
                if ws is not None:
                    c = kernel.grid_centroid(ws, field, self._lambda(view))
                else:
                    c = weighted_centroid(poly, field, self._lambda(view))
        if c is None:
            _, cx, cy = polygon_centroid(poly)
            c = (cx, cy)
        return c

    def decide(self, view: AgentView) -> Decision:
        """Items 1-3 of the module docstring: E, the cell and the target this step.

        Advances E's recursion (call it once per step). See ``Decision`` for the fields.
        """
        team = self.team(view)  # E, the density, capture: the sub-team and its evader
        return self._decide(view, team, team_geometry(team.positions, team.n_pursuers))

    def _decide(self, view: AgentView, team: AgentView, geo: TeamGeometry) -> Decision:
        """``decide`` with ``team`` = ``self.team(view)`` and ``geo`` its ``team_geometry``."""
        encircled = geo.d_e <= 0.0
        delta = self._box(team, geo, encircled)
        pos = geo.positions  # Python floats: numpy scalars are slow in arithmetic
        p = pos[team.index]
        pe = pos[team.n_pursuers]
        blocked = bool(view.obstacles) and segment_blocked(p, pe, view.obstacles, view.radius)
        if blocked and self.blocked == "navigate":
            half = min(max(delta), self.blocked_window)  # around the robot: the way round
            # is not cut off, and a local window keeps the obstacles to separate few
            poly, ws = self._cut(view, _grown_box((p[0], p[1]), (half, half), view.radius))
        else:
            poly, ws = self._cut(view, _grown_box((pe[0], pe[1]), delta, view.radius))
        empty = not poly
        # the interception aim only while the robot sees the evader: a blocked robot
        # follows the geodesic to where the evader is (a straight-line τ means nothing)
        aim = (pe[0], pe[1]) if blocked else self._aim(team, geo)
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
                target = self._target(team, geo, poly, ws, blocked, aim)
        elif not empty:
            target = self._target(team, geo, poly, ws, blocked, aim)
        else:
            safe = self.safety_cell(view)
            target = nearest_point_in_convex(team.evader_position, safe) if safe else (p[0], p[1])
        return Decision(
            cell=poly, target=target, aim=aim, delta=delta, encircled=encircled, empty=empty
        )

    def _record(self, view: AgentView, d: Decision, **extra: Any) -> None:
        if not self.record_trace:
            return
        pe = self.team(view).evader_position
        p = view.position
        dx, dy = d.delta
        poly = d.cell
        self.trace.append(
            {
                "time": view.time,
                "cell": np.asarray(poly, dtype=float).reshape(-1, 2),
                "target": (float(d.target[0]), float(d.target[1])),
                "box": (float(pe[0] - dx), float(pe[1] - dy), float(pe[0] + dx), float(pe[1] + dy)),
                "phase": "capturing" if d.encircled else "encircling",
                "empty": d.empty,
                "in_cell": bool(poly) and point_in_convex(float(p[0]), float(p[1]), poly, 1e-6),
                **extra,
            }
        )

    def act(self, view: AgentView) -> np.ndarray:
        """The pursuer's action this step (see the module docstring)."""
        if view.n_evaders == 0:  # no evader in the view: hold (brake) in place
            return velocity_action(view, (0.0, 0.0))
        team = self.team(view)
        geo = team_geometry(team.positions, team.n_pursuers)
        d = self._decide(view, team, geo)
        p = geo.positions[team.index]
        target = d.target
        poly = d.cell
        recover = False
        if not (poly and point_in_convex(p[0], p[1], poly, OUTSIDE_TOL)):
            # outside its B-ECBVC: is it outside the safety cell too (a mover's sweep
            # took its place)? Then the way to the target may cross the excluded region:
            # it first goes back into the safety cell, to the point nearest to where it
            # would stop (a robot already on its way out keeps going)
            safe = self.safety_cell(view)
            if safe and not point_in_convex(p[0], p[1], safe, OUTSIDE_TOL):
                target = nearest_point_in_convex(stopping_point(view), safe)
                d = d._replace(target=target)
                recover = True
        dx, dy = target[0] - p[0], target[1] - p[1]
        dist = math.hypot(dx, dy)
        step = min(view.speed_limit * view.dt, dist)  # eq. (13), landing on the target when near
        if view.dynamics != "single":  # no faster than it can stop at the target
            step = min(step, stopping_speed(view, dist) * view.dt)
        k = step / (dist * view.dt) if dist > 1e-12 else 0.0
        self._record(view, d, recover=recover)
        return velocity_action(view, (dx * k, dy * k))
