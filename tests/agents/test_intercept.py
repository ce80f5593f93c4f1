"""B-ECBVC's interception option (``BECBVC(intercept=T)``, variant ``becbvc-intercept``)."""

import dataclasses
import math

import numpy as np
import pytest
import shapely
import shapely.geometry

import pursuit_env
from agents import kernel, make_policy
from agents.base import velocity_action
from agents.becbvc import BECBVC, intercept_time
from agents.geometry import point_in_convex, segment_exit
from eval.grid import METHODS
from eval.paper import COMPARISON


class ConstantVelocityEvader:
    """A scripted evader: the same velocity [m/s] every step (a straight runner)."""

    def __init__(self, velocity):
        self.velocity = np.asarray(velocity, dtype=float)

    def reset(self, seed=None):
        pass

    def act(self, view):
        return velocity_action(view, self.velocity)


def _episode(pursuer_kw, evader, seed, scenario="open", steps=None, **env_kw):
    """Actions ``(T, n, 2)`` of the pursuers and the final info of one closed-loop run."""
    env = pursuit_env.parallel_env(scenario=scenario, n_pursuers=4, **env_kw)
    pols = {
        a: evader if a == "evader_0" else BECBVC(record_trace=False, **pursuer_kw)
        for a in env.possible_agents
    }
    _, infos = env.reset(seed=seed)
    for p in pols.values():
        p.reset(seed=seed)
    out, info, k = [], infos[env.possible_agents[0]], 0
    while env.agents and (steps is None or k < steps):
        acts = {a: pols[a].act(env.view(a)) for a in env.agents}
        out.append(np.stack([acts[a] for a in env.agents if a != "evader_0"]))
        _, _, _, _, infos = env.step(acts)
        info = infos[env.possible_agents[0]]
        k += 1
    return np.array(out), info


@pytest.mark.parametrize("fast", [True, False])
@pytest.mark.parametrize(("scenario", "evader", "seed"), [("open", "pfp", 1), ("dense", "mcp", 2)])
def test_intercept_off_or_still_evader_is_bitwise_the_default(
    scenario, evader, seed, fast, monkeypatch
):
    monkeypatch.setattr(kernel, "AVAILABLE", fast and kernel.AVAILABLE)
    default, _ = _episode({}, make_policy(evader), seed, scenario, steps=80)
    off, _ = _episode({"intercept": 0.0}, make_policy(evader), seed, scenario, steps=80)
    assert len(default) == 80
    assert np.array_equal(default, off)
    # an evader that does not move: v_e = 0, so p̂_e = p_e and the law is the paper's
    still = ConstantVelocityEvader((0.0, 0.0))
    d0, _ = _episode({}, still, seed, scenario, steps=60)
    d1, _ = _episode(
        {"intercept": math.inf}, ConstantVelocityEvader((0.0, 0.0)), seed, scenario, steps=60
    )
    assert np.array_equal(d0, d1)


@pytest.mark.skipif(not kernel.AVAILABLE, reason="the compiled kernel is not built")
@pytest.mark.parametrize(("scenario", "evader"), [("open", "pfp"), ("dense", "mcp")])
def test_compiled_and_python_paths_take_the_same_aim(scenario, evader, monkeypatch):
    env_kw = dict(COMPARISON) if scenario == "open" else {}

    def run(fast, kw):
        monkeypatch.setattr(kernel, "AVAILABLE", fast)
        acts, _ = _episode(kw, make_policy(evader), 4, scenario, 60, **env_kw)
        return acts

    fast, slow = run(True, {"intercept": math.inf}), run(False, {"intercept": math.inf})
    assert len(fast) == len(slow) > 20
    np.testing.assert_allclose(fast, slow, atol=1e-7)
    default = run(True, {})
    k = min(len(default), len(fast))
    assert not np.allclose(default[:k], fast[:k], atol=1e-6)  # the aim did move


@pytest.mark.parametrize("fast", [True, False])
def test_target_stays_in_the_cell_over_random_views(fast, monkeypatch):
    monkeypatch.setattr(kernel, "AVAILABLE", fast and kernel.AVAILABLE)
    rng = np.random.default_rng(7)
    checked = moved = 0
    for seed in range(12):
        env = pursuit_env.parallel_env(
            scenario=("dense", "open", "two_obstacles")[seed % 3],
            n_pursuers=4,
            **({"space_limit": None} if seed % 4 == 0 else {}),
        )
        env.reset(seed=seed)
        for _ in range(3):
            for _ in range(int(rng.integers(1, 15))):
                env.step({a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents})
                if not env.agents:
                    break
            if not env.agents:
                break
            for a in env.agents:
                if a == "evader_0":
                    continue
                view = env.view(a)
                vel = np.array(view.velocities)
                vel[-1] = rng.normal(0.0, 0.3, 2)  # any, also faster than the pursuer
                view = dataclasses.replace(view, velocities=vel)
                pol = BECBVC(intercept=float(rng.choice([1.0, 10.0, math.inf])), record_trace=False)
                d = pol.decide(view)
                if d.empty:
                    continue
                tx, ty = d.target
                assert math.isfinite(d.aim[0]) and math.isfinite(d.aim[1])
                assert point_in_convex(tx, ty, d.cell, 1e-7), (seed, a, d.target)
                checked += 1
                moved += d.aim != tuple(view.evader_position.tolist())
    assert checked > 60 and moved > 20


def test_intercept_time_solves_the_apollonius_meeting():
    rng = np.random.default_rng(3)
    for _ in range(200):
        rel = tuple(rng.uniform(-10, 10, 2))
        vel = tuple(rng.uniform(-0.3, 0.3, 2))
        speed, reach = 0.5, float(rng.uniform(0, 1))
        tau = intercept_time(rel, vel, speed, reach, math.inf)
        gap = math.hypot(rel[0] + vel[0] * tau, rel[1] + vel[1] * tau) - (speed * tau + reach)
        if math.hypot(*rel) <= reach:
            assert tau == 0.0
        else:  # met exactly at tau, and not before
            assert abs(gap) < 1e-9
            t = tau * 0.99
            assert math.hypot(rel[0] + vel[0] * t, rel[1] + vel[1] * t) > speed * t + reach
    assert intercept_time((10.0, 0.0), (0.2, 0.0), 0.3, 0.0, 5.0) == 5.0  # capped
    assert (
        intercept_time((10.0, 0.0), (0.4, 0.0), 0.3, 0.0, math.inf) == math.inf
    )  # a faster runner
    assert intercept_time((10.0, 0.0), (-0.4, 0.0), 0.3, 0.0, math.inf) == pytest.approx(10 / 0.7)


class StraightRunner:
    """A scripted evader: from its first step on, one constant velocity [m/s].

    The heading is away from the pursuers' mean position turned by ``turn`` [rad]: a
    run off at an angle, where aiming at the evader ends in a tail chase.
    """

    def __init__(self, turn):
        self.turn = turn
        self.velocity = None

    def reset(self, seed=None):
        self.velocity = None

    def act(self, view):
        if self.velocity is None:
            away = view.evader_position - view.pursuer_positions.mean(axis=0)
            th = math.atan2(away[1], away[0]) + self.turn
            self.velocity = view.speed_limit * np.array([math.cos(th), math.sin(th)])
        return velocity_action(view, self.velocity)


@pytest.mark.parametrize(("seed", "turn"), [(0, 0.8), (1, -1.0), (2, 1.2)])
def test_intercepting_pursuers_catch_a_straight_runner_sooner(seed, turn):
    """A constant-velocity evader at 0.9 v_p, running off at an angle: leading wins time."""
    env_kw = {**COMPARISON, "space_limit": None, "max_time": 400.0, "init": "not_encircled"}
    _, info0 = _episode({}, StraightRunner(turn), seed, **env_kw)
    _, info1 = _episode({"intercept": math.inf}, StraightRunner(turn), seed, **env_kw)
    assert pursuit_env.is_success(info1)
    t0 = info0["time"] if pursuit_env.is_success(info0) else math.inf
    assert info1["time"] < 0.8 * t0, (info1["time"], t0)


def test_intercept_parameter_is_checked():
    for bad in (-1.0, math.nan, "5", True, -math.inf):
        with pytest.raises(ValueError, match="intercept"):
            BECBVC(intercept=bad)
    with pytest.raises(ValueError, match="uniform"):
        BECBVC(intercept=2.0, density="uniform")
    assert BECBVC(intercept=math.inf).intercept == math.inf
    assert METHODS["becbvc-intercept"] == ("becbvc", {"intercept": math.inf})


@pytest.mark.full
@pytest.mark.parametrize("scenario", ["dense", "open"])
@pytest.mark.parametrize("evader", ["pfp", "mcp"])
def test_becbvc_intercept_has_zero_contacts(scenario, evader):
    from eval.grid import Grid, run_trial

    grid = Grid(["becbvc-intercept"], [evader], [scenario], [4], trials=100, seed=0)
    rows = [run_trial(s) for s in grid.specs()]
    assert len(rows) == 100
    assert sum(int(r["collisions"]) for r in rows) == 0
    assert min(float(r["min_obstacle_distance"]) for r in rows) > 0.3  # r_i


def test_segment_exit_is_the_last_point_of_the_segment_inside_the_cell():
    rng = np.random.default_rng(7)
    for _ in range(300):
        pts = rng.uniform(-3, 3, (8, 2))
        hull = shapely.MultiPoint([tuple(q) for q in pts]).convex_hull
        poly = list(shapely.geometry.polygon.orient(hull, 1.0).exterior.coords)[:-1]
        p = np.asarray(hull.representative_point().coords[0])
        a = rng.uniform(-8, 8, 2)
        x, y = segment_exit(p, a, poly)
        assert point_in_convex(x, y, poly, 1e-9)
        s = np.linspace(0.0, 1.0, 2001)  # brute force: the last sample inside
        inside = [point_in_convex(*(p + t * (a - p)), poly, 1e-9) for t in s]
        last = s[max(i for i, ok in enumerate(inside) if ok)]
        got = np.hypot(x - p[0], y - p[1]) / max(np.hypot(*(a - p)), 1e-12)
        assert abs(got - last) <= 1e-3 + 1e-9, (got, last)
    square = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
    assert segment_exit((0.5, 0.5), (0.7, 0.6), square) == (0.7, 0.6)  # inside: itself
    assert segment_exit((0.5, 0.5), (3.5, 0.5), square) == pytest.approx((1.0, 0.5))
