"""B-spline MPC inside the B-ECBVC for higher-order dynamics (the paper's Section V).

Each step the pursuer takes its B-ECBVC and target as the single-integrator law would
(``BECBVC.decide``), then plans a clamped uniform B-spline (degree 3 by default, spans
of dt) as a QP solved by OSQP (docs/mpc.md):

* variables: the control points Q_0..Q_N;
* equalities: the curve starts at the robot's position, velocity and acceleration
  (Q_0, V_0, A_0), and ends at rest (Q_{N-2} = Q_{N-1} = Q_N);
* every control point Q_1..Q_N inside the B-ECBVC less ``margin``: by the convex-hull
  property the whole curve stays in the cell (moving obstacles enter the cell as the
  region they sweep over the whole horizon, so the plan avoids their predicted path);
* velocity, acceleration and jerk control points inside the regular K-gon inscribed in
  each limit's disk: ``n_k . V_i <= v_max cos(pi / K)`` and so on, which guarantees the
  norm bounds for the whole curve (V_0 and A_0 are the measured state, not constrained);
* cost: ``w_jerk sum ||J_i||^2 + w_goal sum_{last 3} ||Q_i - target||^2``.

The first span is executed: its (constant, for a cubic) jerk is the triple
integrator's command; a double integrator gets the span's mean acceleration. The QP is
warm-started from the previous solution shifted by one span.

When the plan fails (the state already leaves the cell, the QP is infeasible, OSQP
fails), braking is not safe: a moving obstacle's swept region may have taken the
robot's place, and a stopped robot is run into. The fallbacks, in order (``trace``
records ``fallback``, why the first plan failed, and ``mode``, what ran):

1. ``safety``: the same QP in the safety cell (separators and buffers, no E: E is for
   pursuit, not for safety);
2. ``recover``: the recovery QP (``BSplinePlanner.plan(soft=True)``) in the safety
   cell: the dynamics limits stay hard, the cell rows get priced slacks, so the robot
   moves back into its safety cell, out of the movers' sweep, as fast as its
   speed/acceleration/jerk allow;
3. ``escape``: if OSQP fails even then, a velocity command at full speed toward the
   nearest point of the safety cell; ``brake`` only inside the safety cell or with no
   safety cell at all. Never an exception mid-episode.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import osqp
import scipy.sparse as sp

from agents.base import velocity_action
from agents.becbvc import BECBVC, Decision
from agents.bspline import derivative_maps, duration, evaluate
from agents.geometry import nearest_point_in_convex, point_in_convex
from agents.params import MAX_MARGIN, MAX_WEIGHT, integer, number
from pursuit_env import AgentView


class BSplinePlanner:
    """The QP above for one robot (see the module docstring).

    Args:
        n_ctrl: number of control points N + 1.
        degree: B-spline degree (>= 3 for jerk).
        sides: K of the inscribed polygons.
        w_jerk: weight of the jerk cost.
        w_goal: weight of the pull of the last control points to the target.
        margin: extra clearance inside the cell [m].
        w_slack: price per metre of a recovery plan's cell violation (``plan(soft=True)``),
            per free control point and half-plane.
    """

    def __init__(
        self,
        n_ctrl: int = 10,
        degree: int = 3,
        sides: int = 12,
        w_jerk: float = 1e-3,
        w_goal: float = 1.0,
        margin: float = 0.02,
        w_slack: float = 1e4,
    ) -> None:
        """See the class docstring."""
        degree = integer("degree", degree, 3, 10)  # >= 3: jerk is the command
        n_ctrl = integer("n_ctrl", n_ctrl, degree + 4, 200)
        sides = integer("sides", sides, 4, 256)
        # both weights > 0: w_jerk <= 0 makes the QP unbounded or flat, w_goal <= 0 pushes
        # the plan away from its target
        number("w_jerk", w_jerk, 0.0, MAX_WEIGHT, lo_open=True)
        number("w_goal", w_goal, 0.0, MAX_WEIGHT, lo_open=True)
        number("margin", margin, 0.0, MAX_MARGIN, unit="m")
        self.n_ctrl, self.degree, self.sides = int(n_ctrl), int(degree), int(sides)
        self.w_jerk, self.w_goal, self.margin = float(w_jerk), float(w_goal), float(margin)
        self.w_slack = float(w_slack)
        self.slack = 0.0
        """The largest cell violation [m] of the last recovery plan."""
        ang = 2 * np.pi * np.arange(self.sides) / self.sides
        self.normals = np.column_stack([np.cos(ang), np.sin(ang)])
        self._maps: dict[float, list[np.ndarray]] = {}
        self._structures: dict[tuple[float, ...], dict[str, Any]] = {}
        self._prev: np.ndarray | None = None
        self.status = "none"

    def horizon(self, h: float) -> float:
        """The plan's duration [s] for spans of ``h`` seconds."""
        return duration(self.n_ctrl, self.degree, h)

    def reset(self) -> None:
        """Drop the warm start."""
        self._prev = None

    def maps(self, h: float) -> list[np.ndarray]:
        """Q -> (Q, V, A, J) control-point maps for spans of ``h`` [s] (cached)."""
        key = round(h, 12)
        if key not in self._maps:
            self._maps[key] = derivative_maps(self.n_ctrl, self.degree, h, 3)
        return self._maps[key]

    def _structure(self, h: float, limits: tuple[float, float, float]) -> dict[str, Any]:
        """What does not change between plans with the same span and limits (cached)."""
        key = (round(h, 12), *limits)
        hit = self._structures.get(key)
        if hit is not None:
            return hit
        m = self.n_ctrl
        nz = m - 5
        _, d1, d2, d3 = self.maps(h)
        t_mat = np.zeros((m, nz))
        for i in range(3, m - 2):
            t_mat[i, i - 3] = 1.0
        t_mat[m - 2, nz - 1] = t_mat[m - 1, nz - 1] = 1.0
        shrink = math.cos(math.pi / self.sides)
        deriv, rows = [], []
        for mat, limit, sc, skip in (
            (d1, limits[0], h, 1),
            (d2, limits[1], h * h, 1),
            (d3, limits[2], h**3, 0),
        ):
            sub = mat[skip:] * sc
            rows.append(np.kron(sub @ t_mat, self.normals))
            deriv.append((sub, limit * sc * shrink))
        j_full = d3 * h**3
        j_lin = j_full @ t_mat
        w_all = 1e-2 * self.w_goal
        goal_weight = np.full(nz, self.w_goal + w_all)
        goal_weight[nz - 1] += 2 * self.w_goal  # Q_{N-2} = Q_{N-1} = Q_N: three times
        hess = self.w_jerk * j_lin.T @ j_lin + np.diag(goal_weight)
        p_mat = sp.triu(sp.csc_matrix(np.kron(2 * hess, np.eye(2))), format="csc")
        deriv_rows = np.vstack(rows)
        out = {
            "deriv": deriv,
            "deriv_rows": deriv_rows,
            "fixed_rows": ~np.any(deriv_rows != 0.0, axis=1),
            "j_lin": j_lin,
            "j_lin_fixed": j_full,
            "goal_weight": goal_weight,
            "p_mat": p_mat,
            "t_mat": t_mat,
        }
        self._structures[key] = out
        return out

    def plan(
        self,
        state: tuple[np.ndarray, np.ndarray, np.ndarray],
        planes: list[tuple[float, float, float]],
        target: tuple[float, float],
        limits: tuple[float, float, float],
        h: float,
        soft: bool = False,
    ) -> np.ndarray | None:
        """Control points ``(N + 1, 2)`` [m] of a safe, feasible plan, or None.

        ``state`` is (p, v, a) [m, m/s, m/s^2], ``planes`` the cell's half-planes
        ``n . x <= c``, ``limits`` (v_max, a_max, j_max), ``h`` the span [s]. The
        equalities are eliminated: Q_0..Q_2 follow from the state, Q_{N-1} and Q_N
        repeat Q_{N-2}; the QP is over Q_3..Q_{N-2}, relative to p and with the
        derivative rows scaled by h^k (well conditioned for OSQP).

        ``soft=True`` is the recovery plan for a robot whose state leaves the cell (a
        moving obstacle's swept region took its place): every cell row gets a slack
        ``s >= 0`` priced ``w_slack`` per metre in the cost, so the plan reaches the cell
        as soon as the dynamics limits (still hard) allow, and is None only if the
        solver fails.
        """
        p = np.asarray(state[0], dtype=float)
        planes = [(nx, ny, c - nx * p[0] - ny * p[1] - self.margin) for nx, ny, c in planes]
        fixed = self._fixed_points(state, h)
        if not soft and not _inside(planes, fixed[1:3]):  # the first span's hull
            self.status = "initial state leaves the cell"
            self._prev = None
            return None
        st = self._structure(h, limits)
        a_mat, lower, upper, n_deriv = self._constraints(planes, st, fixed, soft)
        p_mat, q_vec = self._cost(st, fixed, np.asarray(target, float) - p, len(planes), soft)
        x = self._solve(p_mat, q_vec, a_mat, lower, upper, n_deriv, soft)
        if x is None:
            return None
        ctrl = st["t_mat"] @ x.reshape(-1, 2) + fixed
        return ctrl + p

    def _fixed_points(
        self, state: tuple[np.ndarray, np.ndarray, np.ndarray], h: float
    ) -> np.ndarray:
        """``(N + 1, 2)``: Q_0 = 0, Q_1, Q_2 from (v0, a0) (relative to p [m]); others 0."""
        _, d1, d2, _ = self.maps(h)
        v0, a0 = (np.asarray(x, dtype=float) for x in state[1:])
        q0 = np.zeros(2)
        q1 = q0 + v0 / d1[0, 1]
        q2 = (a0 - d2[0, 0] * q0 - d2[0, 1] * q1) / d2[0, 2]
        fixed = np.zeros((self.n_ctrl, 2))
        fixed[1], fixed[2] = q1, q2
        return fixed

    def _constraints(
        self, planes: list[tuple[float, float, float]], st: dict, fixed: np.ndarray, soft: bool
    ) -> tuple[sp.csc_matrix, np.ndarray, np.ndarray, int]:
        """The QP's rows, A with lower and upper bounds, and the number of limit rows.

        The cell for every free point (with slacks when ``soft``), then the derivative
        limits.
        """
        nz = self.n_ctrl - 5  # free points Q_3 .. Q_{m-3}
        # derivative rows: fixed blocks on z, bounds shifted by the fixed points' share
        upper_d = np.concatenate(
            [bound - (sub @ fixed @ self.normals.T).ravel() for sub, bound in st["deriv"]]
        )
        deriv_rows = st["deriv_rows"]
        # rows without a free point (V_1 = 3 (Q_2 - Q_1) / h): the state alone decides
        # them, no plan can change them, and near full speed V_1 may lie just outside the
        # K-gon (whose sides are at v_max cos(pi / K)): such a row would only make the QP
        # infeasible, so it is dropped (the env still clips the speed to v_max)
        upper_d = np.where(st["fixed_rows"], np.inf, upper_d)
        n_s = nz * len(planes) if soft else 0  # one slack per free point and plane
        if planes:
            hmat = np.array([[nx, ny] for nx, ny, _ in planes])
            cvec = np.array([c for _, _, c in planes])
            cell_rows = np.kron(np.eye(nz), hmat)
            if soft:
                a_dense = np.block(
                    [
                        [cell_rows, -np.eye(n_s)],
                        [np.zeros((n_s, 2 * nz)), np.eye(n_s)],
                        [deriv_rows, np.zeros((len(deriv_rows), n_s))],
                    ]
                )
                upper = np.concatenate([np.tile(cvec, nz), np.full(n_s, np.inf), upper_d])
                lower = np.concatenate(
                    [np.full(n_s, -np.inf), np.zeros(n_s), np.full(len(upper_d), -np.inf)]
                )
            else:
                a_dense = np.vstack([cell_rows, deriv_rows])
                upper = np.concatenate([np.tile(cvec, nz), upper_d])
                lower = np.full(len(upper), -np.inf)
        else:
            a_dense, upper = deriv_rows, upper_d
            lower = np.full(len(upper), -np.inf)
        return sp.csc_matrix(a_dense), lower, upper, len(upper_d)

    def _cost(
        self, st: dict, fixed: np.ndarray, tgt: np.ndarray, n_planes: int, soft: bool
    ) -> tuple[sp.csc_matrix, np.ndarray]:
        """The QP's cost (P, q): jerk smoothness and the pull to the target.

        The last points (and, weakly, all) are pulled to ``tgt`` (relative to p [m]);
        with ``soft``, each metre of slack costs ``w_slack``.
        """
        grad = st["j_lin"].T @ (st["j_lin_fixed"] @ fixed) * self.w_jerk
        grad -= st["goal_weight"][:, None] * tgt
        p_mat = st["p_mat"]
        q_vec = 2 * grad.ravel()
        if soft:
            n_s = (self.n_ctrl - 5) * n_planes
            p_mat = sp.block_diag([p_mat, sp.csc_matrix((n_s, n_s))], format="csc")
            q_vec = np.concatenate([q_vec, np.full(n_s, self.w_slack)])
        return p_mat, q_vec

    def _solve(
        self,
        p_mat: sp.csc_matrix,
        q_vec: np.ndarray,
        a_mat: sp.csc_matrix,
        lower: np.ndarray,
        upper: np.ndarray,
        n_deriv: int,
        soft: bool,
    ) -> np.ndarray | None:
        """The free points ``(2 nz,)`` from OSQP, or None (``self.status`` says why).

        Solved with the bounds tightened by a tolerance, the answer accepted only within
        the true bounds (the limits hard, the cell up to its slack when ``soft``).
        """
        nz = self.n_ctrl - 5
        tol = 1e-3  # solve with bounds tightened by tol, accept within the true bounds
        solver = osqp.OSQP()
        solver.setup(
            p_mat,
            q_vec,
            a_mat,
            lower,
            upper - tol,
            eps_abs=1e-4,
            eps_rel=1e-4,
            max_iter=4000,
            polishing=False,
            verbose=False,
        )
        if not soft and self._prev is not None and len(self._prev) == 2 * nz:
            solver.warm_start(x=np.concatenate([self._prev[2:], self._prev[-2:]]))
        res = solver.solve(raise_error=False)
        self.status = str(res.info.status)
        if res.info.status_val not in (1, 2) or res.x is None or not np.all(np.isfinite(res.x)):
            self._prev = None
            return None
        x = res.x
        if soft:  # the limits must hold; the cell rows hold up to their slack
            viol = a_mat @ x - upper
            if np.any(viol[len(upper) - n_deriv :] > 0) or np.any(x[2 * nz :] < -tol):
                self.status = "violates constraints"
                self._prev = None
                return None
            self.slack = float(x[2 * nz :].max(initial=0.0))
            x = x[: 2 * nz]
        elif np.any(a_mat @ x > upper):  # an inaccurate answer that breaks a true bound
            self.status = "violates constraints"
            self._prev = None
            return None
        self._prev = x
        return x


def _inside(planes: list[tuple[float, float, float]], points: np.ndarray) -> bool:
    """Whether every point lies in every half-plane ``n . x <= c`` (to 1e-9 m)."""
    return not any(nx * q[0] + ny * q[1] > c + 1e-9 for q in points for nx, ny, c in planes)


_PLANNER_KEYS = {"n_ctrl", "degree", "sides", "w_jerk", "w_goal", "plan_margin", "w_slack"}


class BECBVCMPC(BECBVC):
    """B-ECBVC with the B-spline MPC for ``double``/``triple`` dynamics (Section V).

    Takes BECBVC's parameters plus the planner's (``n_ctrl``, ``degree``, ``sides``,
    ``w_jerk``, ``w_goal``, ``plan_margin``) and ``span_steps``: knot spans of that many
    replanning steps (3: spans of 0.3 s and a 2.1 s horizon at dt = 0.1 s, long enough
    for a jerk-limited robot to get anywhere and stop; the first 0.1 s is executed).
    ``trace`` records ``plan`` (the control points, None without one), ``fallback`` (None,
    or why the plan in the B-ECBVC failed) and ``mode`` (``plan``, ``safety``,
    ``recover``, ``escape`` or ``brake``: the module docstring's fallbacks).
    """

    def __init__(self, span_steps: int = 3, **params: Any) -> None:
        """See the class docstring."""
        params.pop("dynamics", None)
        span_steps = integer("span_steps", span_steps, 1, 100)
        self.span_steps = int(span_steps)
        planner = {k: params.pop(k) for k in list(params) if k in _PLANNER_KEYS}
        if "plan_margin" in planner:
            number("plan_margin", planner["plan_margin"], 0.0, MAX_MARGIN, unit="m")
            planner["margin"] = planner.pop("plan_margin")
        super().__init__(**params)
        self.planner = BSplinePlanner(**planner)

    def reset(self, seed: int | None = None) -> None:
        """Forget the recursion, the trace and the warm start."""
        super().reset(seed)
        if hasattr(self, "planner"):
            self.planner.reset()
        self.fallbacks = 0

    def act(self, view: AgentView) -> np.ndarray:
        """Plan in the cell; on failure fall back as the class docstring says."""
        h = view.dt * self.span_steps
        self.sweep_horizon = self.planner.horizon(h)
        i = view.index
        limits = (
            float(view.speed_limits[i]),
            float(view.accel_limits[i]),
            float(view.jerk_limits[i]),
        )
        state = (view.position, view.velocity, view.acceleration)
        reason, mode, ctrl, safe = None, "plan", None, None
        try:
            d = self.decide(view)
            if d.cell:
                ctrl = self.planner.plan(state, _halfplanes(d.cell), d.target, limits, h)
                if ctrl is None:
                    reason = f"qp: {self.planner.status}"
            else:
                reason = "empty cell"
            if ctrl is None:
                safe = self.safety_cell(view)
                planes = _halfplanes(safe) if safe else []
                mode = "safety"
                ctrl = self.planner.plan(state, planes, d.target, limits, h) if planes else None
                if ctrl is None and planes:
                    mode = "recover"
                    ctrl = self.planner.plan(state, planes, d.target, limits, h, soft=True)
                if ctrl is None:
                    reason += f"; {'no safety cell' if not planes else self.planner.status}"
        except (ValueError, ArithmeticError, np.linalg.LinAlgError, RuntimeError) as exc:
            here = tuple(view.position)  # no decision: the trace records the robot's place
            d = Decision(
                cell=[], target=here, aim=here, delta=(0.0, 0.0), encircled=False, empty=True
            )
            ctrl, reason = None, f"error: {exc}"
        if reason is not None:
            self.fallbacks += 1
        if ctrl is None:
            mode, v_des = self._escape_velocity(view, safe)
            self._record(view, d, plan=None, fallback=reason, mode=mode)
            return velocity_action(view, v_des, tau=max(h, 0.3))
        if view.dynamics == "triple":
            cmd = (self.planner.maps(h)[3] @ ctrl)[0] / limits[2]
        else:  # double: the mean acceleration over the first span
            k = self.planner.degree
            dv = evaluate(ctrl, k, h, h, derivative=1) - evaluate(ctrl, k, h, 0.0, derivative=1)
            cmd = dv / h / limits[1]
        self._record(view, d, plan=ctrl, fallback=reason, mode=mode)
        n = float(np.hypot(cmd[0], cmd[1]))
        return (cmd / n if n > 1.0 else cmd).astype(np.float32)

    @staticmethod
    def _escape_velocity(
        view: AgentView, safe: list[tuple[float, float]] | None
    ) -> tuple[str, np.ndarray]:
        """The last resort when no plan exists: (mode, desired velocity [m/s]).

        Outside its safety cell the robot heads for the cell's nearest point at full
        speed ("escape"): every half-plane it breaks is broken less at each point of
        that segment, and it keeps every one it meets. Inside it (or with no cell)
        it brakes ("brake").
        """
        p = (float(view.position[0]), float(view.position[1]))
        if safe and not point_in_convex(p[0], p[1], safe, 1e-9):
            q = nearest_point_in_convex(p, safe)
            dx, dy = q[0] - p[0], q[1] - p[1]
            dist = math.hypot(dx, dy)
            if dist > 1e-12:
                vmax = float(view.speed_limits[view.index])
                return "escape", np.array([dx, dy]) * (vmax / dist)
        return "brake", np.zeros(2)


def _halfplanes(poly: list[tuple[float, float]]) -> list[tuple[float, float, float]]:
    """The edges of a convex CCW polygon as half-planes ``n . x <= c`` (unit n)."""
    out = []
    ax, ay = poly[-1]
    for bx, by in poly:
        ex, ey = bx - ax, by - ay
        le = math.hypot(ex, ey)
        if le > 1e-12:
            nx, ny = ey / le, -ex / le  # outward normal of a CCW edge
            out.append((nx, ny, nx * ax + ny * ay))
        ax, ay = bx, by
    return out
