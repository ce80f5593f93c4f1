"""Clamped uniform B-splines: evaluation and derivative control points as linear maps.

A degree-k B-spline with control points Q_0..Q_N (N + 1 >= k + 1) on the clamped
uniform knot vector (k + 1 knots at 0, uniform spans of ``h`` seconds, k + 1 knots at
the end) starts at Q_0 and ends at Q_N. Its derivative is a degree-(k - 1) B-spline
whose control points are ``V_i = k (Q_{i+1} - Q_i) / (u_{i+k+1} - u_{i+1})`` on the knot
vector without its first and last knot (Piegl & Tiller, eq. 3.8); repeating gives
acceleration and jerk control points. Every map is a matrix acting on the stacked
control points, so constraints on them are linear (the QP of ``agents.mpc``), and the
convex-hull property bounds the whole curve: on each span the curve (and each
derivative) lies in the convex hull of that span's k + 1 (k, k - 1, ...) control points.
"""

from __future__ import annotations

import numpy as np


def clamped_knots(n_ctrl: int, degree: int, h: float) -> np.ndarray:
    """The clamped uniform knot vector [s] for ``n_ctrl`` control points."""
    if n_ctrl < degree + 1:
        raise ValueError(f"need at least degree + 1 = {degree + 1} control points, got {n_ctrl}")
    inner = n_ctrl - degree - 1
    return np.concatenate(
        [np.zeros(degree), h * np.arange(inner + 2, dtype=float), np.full(degree, h * (inner + 1))]
    )


def derivative_matrix(knots: np.ndarray, degree: int, n_ctrl: int) -> np.ndarray:
    """``(n_ctrl - 1, n_ctrl)`` map from control points to derivative control points."""
    d = np.zeros((n_ctrl - 1, n_ctrl))
    for i in range(n_ctrl - 1):
        span = knots[i + degree + 1] - knots[i + 1]
        d[i, i], d[i, i + 1] = -degree / span, degree / span
    return d


def derivative_maps(n_ctrl: int, degree: int, h: float, order: int) -> list[np.ndarray]:
    """Matrices taking Q to the control points of derivatives 0..order."""
    knots = clamped_knots(n_ctrl, degree, h)
    maps = [np.eye(n_ctrl)]
    k, m, u = degree, n_ctrl, knots
    for _ in range(order):
        maps.append(derivative_matrix(u, k, m) @ maps[-1])
        u, k, m = u[1:-1], k - 1, m - 1
    return maps


def basis(knots: np.ndarray, degree: int, t: float) -> np.ndarray:
    """Values of every basis function N_{j,degree} at time ``t`` [s] (Cox-de Boor)."""
    n = len(knots) - degree - 1
    t = float(np.clip(t, knots[degree], knots[n]))
    # the span index: the last j with knots[j] <= t < knots[j+1] (the end belongs to the last)
    span = int(np.searchsorted(knots, t, side="right") - 1)
    span = min(span, n - 1)
    values = np.zeros(len(knots) - 1)
    values[span] = 1.0
    for k in range(1, degree + 1):
        nxt = np.zeros(len(knots) - 1 - k)
        for j in range(len(nxt)):
            a = knots[j + k] - knots[j]
            b = knots[j + k + 1] - knots[j + 1]
            left = (t - knots[j]) / a * values[j] if a > 0 else 0.0
            right = (knots[j + k + 1] - t) / b * values[j + 1] if b > 0 else 0.0
            nxt[j] = left + right
        values = nxt
    return values[:n]


def evaluate(ctrl: np.ndarray, degree: int, h: float, t: float, derivative: int = 0) -> np.ndarray:
    """The curve's ``derivative``-th derivative at ``t`` [s] (m, m/s, m/s^2, ...)."""
    ctrl = np.asarray(ctrl, dtype=float)
    m = len(ctrl)
    maps = derivative_maps(m, degree, h, derivative)
    knots = clamped_knots(m, degree, h)
    for _ in range(derivative):
        knots = knots[1:-1]
    return basis(knots, degree - derivative, t) @ (maps[derivative] @ ctrl)


def duration(n_ctrl: int, degree: int, h: float) -> float:
    """The time the curve spans [s]."""
    return h * (n_ctrl - degree)


def cubic_uniform_matrix() -> np.ndarray:
    """The uniform cubic B-spline basis matrix M: p(s) = [1 s s^2 s^3] M [Q_m..Q_{m+3}]."""
    return np.array([[1, 4, 1, 0], [-3, 0, 3, 0], [3, -6, 3, 0], [-1, 3, -3, 1]]) / 6.0
