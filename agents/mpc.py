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
warm-started from the previous solution shifted by one span. When it is infeasible or
OSQP fails, the robot brakes (a command toward zero velocity) and the trace says why:
never an exception mid-episode.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import osqp
import scipy.sparse as sp

from agents.base import velocity_action
from agents.becbvc import BECBVC
from agents.bspline import derivative_maps, duration, evaluate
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
    """

    def __init__(
        self,
        n_ctrl: int = 10,
        degree: int = 3,
        sides: int = 12,
        w_jerk: float = 1e-3,
        w_goal: float = 1.0,
        margin: float = 0.02,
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
        out = {
            "deriv": deriv,
            "deriv_rows": np.vstack(rows),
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
    ) -> np.ndarray | None:
        """Control points ``(N + 1, 2)`` [m] of a safe, feasible plan, or None.

        ``state`` is (p, v, a) [m, m/s, m/s^2], ``planes`` the cell's half-planes
        ``n . x <= c``, ``limits`` (v_max, a_max, j_max), ``h`` the span [s]. The
        equalities are eliminated: Q_0..Q_2 follow from the state, Q_{N-1} and Q_N
        repeat Q_{N-2}; the QP is over Q_3..Q_{N-2}, relative to p and with the
        derivative rows scaled by h^k (well conditioned for OSQP).
        """
        m = self.n_ctrl
        _, d1, d2, _ = self.maps(h)
        p, v0, a0 = (np.asarray(x, dtype=float) for x in state)
        tgt = np.asarray(target, float) - p
        planes = [(nx, ny, c - nx * p[0] - ny * p[1] - self.margin) for nx, ny, c in planes]
        # the fixed control points (relative to p): Q_0 = 0, then V_0 = v0, A_0 = a0
        q0 = np.zeros(2)
        q1 = q0 + v0 / d1[0, 1]
        q2 = (a0 - d2[0, 0] * q0 - d2[0, 1] * q1) / d2[0, 2]
        for q in (q1, q2):  # the first span's hull must lie in the cell
            if any(nx * q[0] + ny * q[1] > c + 1e-9 for nx, ny, c in planes):
                self.status = "initial state leaves the cell"
                self._prev = None
                return None
        nz = m - 5  # free points Q_3 .. Q_{m-3}
        st = self._structure(h, limits)
        fixed = np.zeros((m, 2))
        fixed[1], fixed[2] = q1, q2
        # derivative rows: fixed blocks on z, bounds shifted by the fixed points' share
        upper_d = np.concatenate(
            [bound - (sub @ fixed @ self.normals.T).ravel() for sub, bound in st["deriv"]]
        )
        if planes:
            hmat = np.array([[nx, ny] for nx, ny, _ in planes])
            cvec = np.array([c for _, _, c in planes])
            cell_rows = np.kron(np.eye(nz), hmat)
            a_dense = np.vstack([cell_rows, st["deriv_rows"]])
            upper = np.concatenate([np.tile(cvec, nz), upper_d])
        else:
            a_dense, upper = st["deriv_rows"], upper_d
        a_mat = sp.csc_matrix(a_dense)
        lower = np.full(len(upper), -np.inf)
        tol = 1e-3  # solve with bounds tightened by tol, accept within the true bounds
        # cost: jerk smoothness + pull of the last points (and, weakly, all) to the target
        grad = st["j_lin"].T @ (st["j_lin_fixed"] @ fixed) * self.w_jerk
        grad -= st["goal_weight"][:, None] * tgt
        p_mat = st["p_mat"]
        q_vec = 2 * grad.ravel()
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
        if self._prev is not None and len(self._prev) == 2 * nz:
            solver.warm_start(x=np.concatenate([self._prev[2:], self._prev[-2:]]))
        res = solver.solve(raise_error=False)
        self.status = str(res.info.status)
        if res.info.status_val not in (1, 2) or res.x is None or not np.all(np.isfinite(res.x)):
            self._prev = None
            return None
        x = res.x
        if np.any(a_mat @ x > upper):  # an inaccurate answer that breaks a true bound
            self.status = "violates constraints"
            self._prev = None
            return None
        self._prev = x
        ctrl = st["t_mat"] @ x.reshape(nz, 2) + fixed
        return ctrl + p


_PLANNER_KEYS = {"n_ctrl", "degree", "sides", "w_jerk", "w_goal", "plan_margin"}


class BECBVCMPC(BECBVC):
    """B-ECBVC with the B-spline MPC for ``double``/``triple`` dynamics (Section V).

    Takes BECBVC's parameters plus the planner's (``n_ctrl``, ``degree``, ``sides``,
    ``w_jerk``, ``w_goal``, ``plan_margin``) and ``span_steps``: knot spans of that many
    replanning steps (3: spans of 0.3 s and a 2.1 s horizon at dt = 0.1 s, long enough
    for a jerk-limited robot to get anywhere and stop; the first 0.1 s is executed).
    ``trace`` records ``plan`` (the control points) and ``fallback`` (None, or why the
    robot braked).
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
        """Plan in the cell and command the first span; brake if the QP fails."""
        h = view.dt * self.span_steps
        self.sweep_horizon = self.planner.horizon(h)
        i = view.index
        limits = (
            float(view.speed_limits[i]),
            float(view.accel_limits[i]),
            float(view.jerk_limits[i]),
        )
        reason = None
        try:
            d = self.decide(view)
            region = d["cell"] if d["cell"] else self.safety_cell(view)
            planes = _halfplanes(region) if region else []
            ctrl = None
            if planes:
                state = (view.position, view.velocity, view.acceleration)
                ctrl = self.planner.plan(state, planes, d["target"], limits, h)
            if ctrl is None:
                reason = f"qp: {self.planner.status}" if planes else "no safe region"
        except (ValueError, ArithmeticError, np.linalg.LinAlgError, RuntimeError) as exc:
            d = {
                "cell": [],
                "target": tuple(view.position),
                "delta": (0.0, 0.0),
                "encircled": False,
                "empty": True,
            }
            ctrl, reason = None, f"error: {exc}"
        if ctrl is None:
            self.fallbacks += 1
            self._record(view, d, plan=None, fallback=reason)
            return velocity_action(view, np.zeros(2), tau=max(h, 0.3))  # brake
        if view.dynamics == "triple":
            cmd = (self.planner.maps(h)[3] @ ctrl)[0] / limits[2]
        else:  # double: the mean acceleration over the first span
            k = self.planner.degree
            dv = evaluate(ctrl, k, h, h, derivative=1) - evaluate(ctrl, k, h, 0.0, derivative=1)
            cmd = dv / h / limits[1]
        self._record(view, d, plan=ctrl, fallback=None)
        n = float(np.hypot(cmd[0], cmd[1]))
        return (cmd / n if n > 1.0 else cmd).astype(np.float32)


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
