"""Safety among moving obstacles: the MPC's fallbacks and the dynamic scenario's trials.

The fast suite checks the recovery plan, the fallbacks of a robot whose safety cell
excludes it (a start inside a shuttle's sweep, built explicitly) and a seeded sample;
the full suite runs 200 configurations x 4 evaders for ``becbvc-mpc`` and ``becbvc``
on seeds that played no part in developing the fallbacks (docs/dynamic_obstacles.md).
"""

import math

import numpy as np
import pytest
import shapely

import pursuit_env
from agents import becbvc as becbvc_module
from agents import make_policy
from agents.becbvc import BECBVC, stopping_speed
from agents.bspline import duration, evaluate
from agents.geometry import point_in_convex
from agents.mpc import BECBVCMPC, BSplinePlanner
from eval.grid import Grid, run_grid
from eval.rollout import rollout
from pursuit_env.geometry import EdgeSet
from tests.conftest import box, scene

# pursuer_0 at rest 0.28 m above shuttle 0's lane, 1.04 m ahead of it: the shuttle's
# sweep over the MPC's 2.1 s horizon covers the robot's buffered position, so its
# safety cell excludes it (the old start rule, which tested the shuttle at t = 0 only,
# drew this start for seed 1004)
IN_SWEEP = [[3.54, 7.68], [14.82, 16.54], [3.24, 11.17], [6.72, 16.3], [0.32, 2.82]]
EVADERS = ["random", "gp", "mcp", "pfp"]
VERIFY_SEEDS = range(5000, 5200)


def _halfplanes_of_box(x0, y0, x1, y1):
    return [(1.0, 0.0, x1), (-1.0, 0.0, -x0), (0.0, 1.0, y1), (0.0, -1.0, -y0)]


def test_recovery_plan_reaches_the_cell_within_the_limits():
    planner = BSplinePlanner()
    cell = _halfplanes_of_box(0.4, -2.0, 3.0, 2.0)  # the robot at 0 is 0.4 m outside
    lim, h = (1.0, 2.0, 5.0), 0.3
    state = (np.zeros(2), np.array([0.0, 0.3]), np.zeros(2))
    assert planner.plan(state, cell, (2.0, 0.0), lim, h) is None
    assert planner.status == "initial state leaves the cell"
    ctrl = planner.plan(state, cell, (2.0, 0.0), lim, h, soft=True)
    assert ctrl is not None, planner.status
    inside = shapely.box(0.4 + planner.margin, -2.0, 3.0, 2.0).buffer(1e-6)
    ts = np.linspace(0, duration(len(ctrl), 3, h), 300)
    xs = np.array([evaluate(ctrl, 3, h, t) for t in ts])
    assert inside.contains(shapely.Point(xs[-1]))  # it ends in the cell
    entered = next(k for k, x in enumerate(xs) if inside.contains(shapely.Point(x)))
    assert ts[entered] < 1.2  # 0.4 m from rest with j = 5, a = 2: ~0.8 s
    assert np.all(xs[entered:, 0] >= 0.4 + planner.margin - 1e-6)  # and stays there
    for t in ts:
        for k, bound in ((2, lim[1]), (3, lim[2])):
            assert np.hypot(*evaluate(ctrl, 3, h, t, k)) <= bound * (1 + 1e-4)
        assert np.hypot(*evaluate(ctrl, 3, h, t, 1)) <= lim[0] * (1 + 1e-3)
    assert evaluate(ctrl, 3, h, 0.0, 1) == pytest.approx(state[1], abs=1e-9)


def _env(max_time=6.0):
    env = pursuit_env.parallel_env(scenario="dynamic", max_time=max_time)
    env.reset(seed=0, options={"positions": np.array(IN_SWEEP)})
    return env


def _sweep_gap(env, t):
    """Centre distance [m] of pursuer_0 to shuttle 0 at time t."""
    mo = env.params.scenario.moving_obstacles[0]
    body = EdgeSet([mo.vertices + np.array(mo.offset(t))])
    return float(body.distances(env.view("pursuer_0").positions[:1])[0].min())


class _Braking(BECBVCMPC):
    """The fallback this module replaces: brake whenever the plan in the cell fails."""

    def act(self, view):
        a = super().act(view)
        if self.trace[-1]["fallback"] is not None:
            from agents.base import velocity_action

            return velocity_action(view, np.zeros(2), tau=0.3)
        return a


@pytest.mark.parametrize("braking", [False, True])
def test_robot_outside_its_cell_moves_out_of_the_movers_way(braking):
    env = _env()
    pols = {
        a: make_policy("random") if a == "evader_0" else (_Braking() if braking else BECBVCMPC())
        for a in env.possible_agents
    }
    for k, pol in enumerate(pols.values()):
        pol.reset(seed=k)
    p0 = pols["pursuer_0"]
    gaps, inside = [], []
    while env.agents and env.view("pursuer_0").time < 4.0:
        v = env.view("pursuer_0")
        acts = {a: pols[a].act(env.view(a)) for a in env.agents}
        safe = p0.safety_cell(v)
        inside.append(bool(safe) and point_in_convex(*v.position.tolist(), safe, 1e-9))
        env.step(acts)
        gaps.append(_sweep_gap(env, env.view("pursuer_0").time))
    first = p0.trace[0]
    assert "initial state leaves the cell" in first["fallback"]
    assert not inside[0]
    if braking:  # the old fallback: the shuttle runs into the stopped robot
        assert min(gaps) < env.params.radius[0]
        return
    assert first["mode"] == "recover"
    assert np.linalg.norm(env.view("pursuer_0").positions[0] - IN_SWEEP[0]) > 0.1
    assert any(inside[:15])  # back in its safety cell within 1.5 s
    assert min(gaps) >= env.params.radius[0]


def test_without_any_plan_the_robot_heads_for_its_safety_cell():
    env = _env()
    pol = BECBVCMPC()
    pol.reset(seed=0)
    pol.planner.plan = lambda *a, **k: None  # a solver that always fails
    v = env.view("pursuer_0")
    a = pol.act(v)
    assert pol.trace[-1]["mode"] == "escape"
    assert np.hypot(*a) > 0.5  # a real command, not a brake
    safe = pol.safety_cell(v)
    from agents.geometry import nearest_point_in_convex

    q = np.array(nearest_point_in_convex(tuple(v.position), safe)) - v.position
    # at rest, a triple integrator's jerk is the direction it will move in
    assert np.dot(a, q) / (np.linalg.norm(a) * np.linalg.norm(q)) > 0.99
    # inside its safety cell with no plan, it brakes
    env2 = pursuit_env.parallel_env(scenario="dynamic")
    env2.reset(seed=3)
    pol.reset(seed=0)
    pol.planner.plan = lambda *a, **k: None
    pol.act(env2.view("pursuer_0"))
    assert pol.trace[-1]["mode"] == "brake"


@pytest.mark.parametrize("method", ["becbvc-mpc", "becbvc"])
@pytest.mark.parametrize("evader", EVADERS)
def test_start_inside_the_sweep_has_no_contact(method, evader):
    env = _env(max_time=8.0)
    pols = {
        a: make_policy(evader) if a == "evader_0" else make_policy(method)
        for a in env.possible_agents
    }
    opts = {"positions": np.array(IN_SWEEP)}
    reset = env.reset
    env.reset = lambda seed=None, options=None: reset(seed=seed, options=opts)
    ep = rollout(env, pols, seed=1)
    assert ep.collisions == 0
    assert ep.min_obstacle_distance >= env.params.radius[0]


@pytest.mark.full
def test_dynamic_scenario_has_no_contact_over_200_configurations(tmp_path):
    grid = Grid(
        methods=["becbvc-mpc", "becbvc"],
        evaders=EVADERS,
        scenarios=["dynamic"],
        trials=len(VERIFY_SEEDS),
        seed=VERIFY_SEEDS[0],
    )
    rows = run_grid(grid, tmp_path, progress=False)
    assert len(rows) == 2 * 4 * len(VERIFY_SEEDS)
    r_i = pursuit_env.parallel_env(scenario="dynamic").params.radius[0]
    bad = [r for r in rows if int(r["collisions"]) or float(r["min_obstacle_distance"]) < r_i]
    assert not bad, [(r["method"], r["evader"], r["seed"]) for r in bad]


class _OneWay(BECBVCMPC):
    """The sweep this module replaces: only ahead of the shuttle, at its current velocity."""

    def _movers(self, view):
        h = self.sweep_horizon
        return view.moving_obstacles, view.moving_velocities, h


def _behind_a_shuttle():
    """One triple-integrator pursuer right behind a shuttle that turns back at t = 6 s.

    The shuttle runs +x over 3 m; the evader stands still beyond the track's end, so
    the pursuer wants to follow the shuttle.
    """
    mover = {"vertices": box(5, 9.6, 6, 10.4), "path": [3, 0], "speed": 0.5}
    sc = scene(moving=[mover], spawn_box=[0, 0, 20, 20])
    env = pursuit_env.parallel_env(
        scenario=sc, n_pursuers=1, dynamics="triple", evader_dynamics="single",
        pursuer_speed=1.0, pursuer_accel=2.0, pursuer_jerk=5.0, evader_speed=0.01,
        dt=0.1, max_time=12.0, space_limit=None,
    )  # fmt: skip
    opts = {"positions": np.array([[4.6, 10.0], [18.0, 10.0]])}
    reset = env.reset
    env.reset = lambda seed=None, options=None: reset(seed=seed, options=opts)
    return env


@pytest.mark.parametrize("one_way", [False, True])
def test_pursuer_behind_a_shuttle_survives_its_reversal(one_way):
    env = _behind_a_shuttle()
    pols = {"pursuer_0": _OneWay() if one_way else BECBVCMPC(), "evader_0": make_policy("random")}
    ep = rollout(env, pols, seed=0)
    if one_way:  # the shuttle comes back over the place it left, onto the pursuer
        assert ep.collisions > 0
    else:
        assert ep.collisions == 0
        assert ep.min_obstacle_distance >= env.params.radius[0]


@pytest.mark.parametrize("stop_aware", [True, False])
def test_plain_becbvc_behind_a_shuttle(stop_aware, monkeypatch):
    if not stop_aware:  # the single-integrator law's speed, tracked by a triple integrator
        monkeypatch.setattr(becbvc_module, "stopping_speed", lambda view, dist: math.inf)
    env = _behind_a_shuttle()
    ep = rollout(env, {"pursuer_0": BECBVC(), "evader_0": make_policy("random")}, seed=0)
    if stop_aware:
        assert ep.collisions == 0
        assert ep.min_obstacle_distance >= env.params.radius[0]
    else:  # it overshoots its targets into the shuttle's way
        assert ep.collisions > 0


@pytest.mark.parametrize("dynamics", ["double", "triple"])
def test_stopping_speed_stops_within_the_distance(dynamics):
    env = pursuit_env.parallel_env(
        scenario="open", dynamics=dynamics, pursuer_speed=1.0, pursuer_accel=2.0,
        pursuer_jerk=5.0, dt=0.1,
    )  # fmt: skip
    env.reset(seed=0)
    view = env.view("pursuer_0")
    a_max, j_max, h = 2.0, 5.0, 1e-4
    for dist in (0.02, 0.1, 0.4, 1.0):
        s = stopping_speed(view, dist)
        assert s > 0
        # from speed s at zero acceleration: one step dt as it is, then the hardest
        # braking the limits allow (the triple integrator's acceleration ramps down at
        # the jerk limit)
        x, v, a, t = 0.0, s, 0.0, 0.0
        while v > 0:
            if t >= view.dt:
                a = -a_max if dynamics == "double" else max(a - j_max * h, -a_max)
            v += a * h
            x += max(v, 0.0) * h
            t += h
        assert x <= dist * (1 + 1e-3) + 1e-4
        assert stopping_speed(view, 4 * dist) > s  # and it grows with the distance


def test_plain_becbvc_outside_its_safety_cell_goes_back_the_shortest_way():
    # pursuer_0 0.2 m above shuttle 0's body: inside the region the shuttle can reach
    # before the robot stops, so its safety cell excludes it; its target lies away to
    # the side, but it first climbs straight out of the lane
    pos = [[2.9, 7.6], *IN_SWEEP[1:]]
    env = pursuit_env.parallel_env(scenario="dynamic")
    env.reset(seed=0, options={"positions": np.array(pos)})
    pol = BECBVC()
    pol.reset(seed=0)
    v = env.view("pursuer_0")
    a = pol.act(v)
    rec = pol.trace[-1]
    assert rec["recover"] and not rec["in_cell"]
    tx, ty = rec["target"]
    assert abs(tx - 2.9) < 1e-6 and 7.4 + 0.3 < ty < 7.8  # straight up, just out
    assert a[1] > 0.9 and abs(a[0]) < 0.1  # at rest, the jerk points where it goes
    # and the pursuers that are inside their safety cells are not diverted
    pol1 = BECBVC()
    pol1.reset(seed=0)
    pol1.act(env.view("pursuer_1"))
    assert not pol1.trace[-1]["recover"]
