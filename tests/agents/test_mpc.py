import math

import numpy as np
import pytest
import shapely

import pursuit_env
from agents import make_policy
from agents.bspline import (
    clamped_knots,
    cubic_uniform_matrix,
    derivative_maps,
    duration,
    evaluate,
)
from agents.mpc import BECBVCMPC, BSplinePlanner
from tests.trials import FULL, run

EVADERS = ["random", "gp", "mcp", "pfp"]


def test_clamped_curve_ends_and_interior_matches_the_uniform_cubic_matrix(rng):
    q = rng.uniform(-5, 5, (12, 2))
    h = 0.3
    assert evaluate(q, 3, h, 0.0) == pytest.approx(q[0])
    assert evaluate(q, 3, h, duration(12, 3, h)) == pytest.approx(q[-1])
    knots = clamped_knots(12, 3, h)
    m = cubic_uniform_matrix()
    for span in range(6, 9):  # spans away from both clamped ends are uniform
        for s in (0.0, 0.25, 0.7):
            t = knots[span] + s * h
            closed = np.array([1, s, s * s, s**3]) @ m @ q[span - 3 : span + 1]
            assert evaluate(q, 3, h, t) == pytest.approx(closed)


@pytest.mark.parametrize("degree", [3, 4, 5])
def test_derivative_control_points_against_numerical_derivatives(rng, degree):
    q = rng.uniform(-5, 5, (11, 2))
    h = 0.2
    maps = derivative_maps(11, degree, h, 3)
    # interior uniform spans: V_i = (Q_{i+1} - Q_i) k / (k h) = (Q_{i+1} - Q_i) / h
    assert (maps[1] @ q)[5] == pytest.approx((q[6] - q[5]) / h)
    for t in (0.13, 0.55, 1.01):
        e = 1e-6
        for k in range(1, 4):
            num = (evaluate(q, degree, h, t + e, k - 1) - evaluate(q, degree, h, t - e, k - 1)) / (
                2 * e
            )
            assert evaluate(q, degree, h, t, k) == pytest.approx(num, rel=1e-5, abs=1e-4)


def _square(c):
    return [(1.0, 0.0, c), (-1.0, 0.0, c), (0.0, 1.0, c), (0.0, -1.0, c)]


def test_planned_curve_stays_in_the_cell_and_within_limits(rng):
    planner = BSplinePlanner()
    cell = [
        (1.0, 0.0, 2.0),
        (-1.0, 0.0, 2.0),
        (0.0, 1.0, 1.0),
        (0.0, -1.0, 3.0),
        (0.7071, 0.7071, 2.0),
    ]
    s = 2.0 / 0.7071  # the diagonal face x + y <= s
    poly = shapely.Polygon([(-2, -3), (2, -3), (2, s - 2), (s - 1, 1.0), (-2, 1)])
    h, lim = 0.3, (1.0, 2.0, 5.0)
    for _ in range(20):
        p = np.array([rng.uniform(-1.5, 1.0), rng.uniform(-2.5, 0.5)])
        v = rng.uniform(-0.3, 0.3, 2)
        ctrl = planner.plan((p, v, np.zeros(2)), cell, (5.0, 5.0), lim, h)
        assert ctrl is not None, planner.status
        for t in np.linspace(0, duration(len(ctrl), 3, h), 200):
            x = evaluate(ctrl, 3, h, t)
            assert poly.buffer(1e-6).contains(shapely.Point(x))
            for k, bound in ((1, lim[0]), (2, lim[1]), (3, lim[2])):
                assert np.hypot(*evaluate(ctrl, 3, h, t, k)) <= bound * (1 + 1e-4)
        assert evaluate(ctrl, 3, h, 0.0, 1) == pytest.approx(v, abs=1e-9)  # initial state


def test_infeasible_plan_takes_the_fallback_without_raising():
    planner = BSplinePlanner()
    # moving fast toward a face 1 cm away: no curve can stay in the cell
    assert planner.plan((np.zeros(2), np.array([1.0, 0.0]), np.zeros(2)), _square(0.01),
                        (0.0, 0.0), (1.0, 2.0, 5.0), 0.3) is None  # fmt: skip
    env = pursuit_env.parallel_env(scenario="dynamic")
    env.reset(seed=0)
    pol = make_policy("becbvc", dynamics="triple")
    assert isinstance(pol, BECBVCMPC)
    pol.planner.plan = lambda *a, **k: None  # a solver that always fails
    a = pol.act(env.view("pursuer_0"))
    assert a.shape == (2,) and np.all(np.isfinite(a))
    assert pol.trace[-1]["fallback"] is not None and pol.fallbacks == 1


def test_bad_planner_parameters():
    with pytest.raises(ValueError, match="degree"):
        BSplinePlanner(degree=2)
    with pytest.raises(ValueError, match="n_ctrl"):
        BSplinePlanner(n_ctrl=5)
    with pytest.raises(ValueError, match="span_steps"):
        BECBVCMPC(span_steps=0)


def _check_limits(ep, env):
    p = env.params
    n = p.n_pursuers
    vel = ep.trajectory["velocities"][:, :n]
    assert (np.hypot(vel[..., 0], vel[..., 1]) <= p.speed[:n] + 1e-9).all()


@pytest.mark.parametrize("evader", EVADERS)
@pytest.mark.parametrize("seed", range(3) if FULL else range(1))
def test_dynamic_scene_safe_capture_within_limits(evader, seed):
    ep, env = run("dynamic", evader, seed=seed, pursuer_kw={"dynamics": "triple"})
    assert ep.outcome == "captured", ep.outcome
    assert ep.collisions == 0
    assert ep.min_obstacle_distance >= env.params.radius[0]
    assert ep.min_pursuer_distance >= 2 * env.params.radius[0]
    _check_limits(ep, env)
    p = env.params
    acc = ep.trajectory["accelerations"][:, :4]
    assert (np.hypot(acc[..., 0], acc[..., 1]) <= p.accel[:4] + 1e-9).all()
    jerk = np.diff(acc, axis=0) / p.dt  # executed jerk, step by step
    assert (np.hypot(jerk[..., 0], jerk[..., 1]) <= p.jerk[:4] + 1e-6).all()
    assert np.hypot(acc[..., 0], acc[..., 1]).max() > 0.5  # the robots really accelerate
    # a smooth plan, not braking all the time
    fallbacks = sum(1 for t in ep.traces["pursuer_0"] if t["fallback"])
    assert fallbacks < 0.5 * len(ep.traces["pursuer_0"])
    assert math.isfinite(ep.capture_time)
