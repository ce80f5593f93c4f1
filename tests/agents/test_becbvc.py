import math

import numpy as np
import pytest
import shapely

import pursuit_env
from agents import make_policy
from agents.becbvc import BECBVC
from agents.geometry import point_polygon_distance
from pursuit_env.metrics import straight_escape_exists
from tests.conftest import box, scene
from tests.trials import run

EVADERS = ["random", "gp", "mcp", "pfp"]


def _assert_safe(ep, env):
    r = env.params.radius[0]
    assert ep.collisions == 0, ep.collisions
    assert ep.min_obstacle_distance >= r
    assert ep.min_pursuer_distance >= 2 * r


# --- Fig. 8b: collision-free in dense, n in {4, 6, 8, 10}, every evader ------------------
@pytest.mark.parametrize("n", [4, 6, 8, 10])
@pytest.mark.parametrize("evader", EVADERS)
@pytest.mark.parametrize("seed", range(3))
def test_collision_free_in_dense_sample(n, evader, seed):
    ep, env = run("dense", evader, seed=1000 + seed, n_pursuers=n, max_time=60.0)
    _assert_safe(ep, env)


@pytest.mark.full
@pytest.mark.parametrize("n", [4, 6, 8, 10])
@pytest.mark.parametrize("evader", EVADERS)
def test_collision_free_in_dense_full(n, evader):
    for seed in range(40):
        ep, env = run("dense", evader, seed=seed, n_pursuers=n)
        _assert_safe(ep, env)


# --- Fig. 8a: capture from 40 configurations (20 encircled) in open and dense ---------------
@pytest.mark.parametrize("scenario", ["open", "dense"])
@pytest.mark.parametrize("init", ["encircled", "not_encircled"])
@pytest.mark.parametrize("evader", EVADERS)
@pytest.mark.parametrize("seed", range(2))
def test_capture_sample(scenario, init, evader, seed):
    ep, env = run(scenario, evader, seed=2000 + seed, init=init)
    assert ep.outcome == "captured", (ep.outcome, ep.steps)
    _assert_safe(ep, env)
    if init == "encircled":
        assert ep.encirclement_time == 0.0


@pytest.mark.full
@pytest.mark.parametrize("scenario", ["open", "dense"])
@pytest.mark.parametrize("evader", EVADERS)
def test_capture_full(scenario, evader):
    for init in ("encircled", "not_encircled"):
        for seed in range(20):
            ep, env = run(scenario, evader, seed=seed, init=init)
            assert ep.outcome == "captured", (init, seed, ep.outcome)
            _assert_safe(ep, env)


# --- Table I: 3 pursuers, two_obstacles, 20 configurations, default space limit -----------
PAPER_TABLE1 = {"random": 1.0, "gp": 1.0, "mcp": 1.0, "pfp": 0.9}


def _table1(evader, seeds):
    wins = total = 0
    for seed in seeds:
        ep, env = run("two_obstacles", evader, seed=seed)
        p = env.params
        start = ep.trajectory["positions"][0]
        if straight_escape_exists(
            start,
            p.speed,
            p.radius,
            p.capture_radius,
            p.space_limit,
            obstacles=p.scenario.static_parts(),
        ):
            continue  # no pursuer strategy can hold this one inside the limit
        total += 1
        wins += ep.success
    return wins, total


@pytest.mark.parametrize("evader", EVADERS)
def test_table1_sample(evader):
    wins, total = _table1(evader, range(8))
    assert total >= 6 and wins / total >= PAPER_TABLE1[evader]


@pytest.mark.full
@pytest.mark.parametrize("evader", EVADERS)
def test_table1_full(evader):
    wins, total = _table1(evader, range(20))
    assert total >= 18 and wins / total >= PAPER_TABLE1[evader]


# --- Fig. 12: the non-convex corridor against MCP ------------------------------------------
@pytest.mark.parametrize("seed", [0, 11])
def test_corridor_capture_sample(seed):
    ep, env = run("corridor", "mcp", seed=seed)
    assert ep.outcome == "captured", ep.outcome
    _assert_safe(ep, env)


@pytest.mark.full
def test_corridor_capture_full():
    for seed in range(20):
        ep, env = run("corridor", "mcp", seed=seed)
        assert ep.outcome == "captured", (seed, ep.outcome)
        _assert_safe(ep, env)


# --- the law, step by step ------------------------------------------------------------------
@pytest.mark.parametrize("scenario", ["dense", "two_obstacles", "corridor"])
def test_every_step_lands_in_the_cell_it_was_planned_in(scenario):
    ep, _ = run(scenario, "gp", seed=7, max_time=80.0)
    pos = ep.trajectory["positions"]
    for agent, trace in ep.traces.items():
        i = int(agent.split("_")[1])
        for k, rec in enumerate(trace):
            cell = rec["cell"]
            nxt = pos[k + 1, i]
            if rec["empty"]:
                continue
            poly = shapely.Polygon(cell)
            assert poly.buffer(1e-6).contains(shapely.Point(nxt)), (agent, k)


def test_no_chattering_near_the_centroid():
    # pursuer_0 starts about 30 steps from its cell's centroid and moves alone (the others
    # and the evader hold): it must approach at full speed, land on the centroid and stay
    # there; a law that always steps v_max dt would overshoot and oscillate about it
    env = pursuit_env.parallel_env(scenario="open", n_pursuers=4, space_limit=None)
    pos = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0], [5.0, 5.0]])
    env.reset(seed=0, options={"positions": pos})
    pol = BECBVC(density="uniform")
    step = env.view("pursuer_0").speed_limit * env.view("pursuer_0").dt  # v_max dt [m]
    gaps, moves = [], []
    for _ in range(80):
        v = env.view("pursuer_0")
        a = pol.act(v)
        dist = math.dist(pol.trace[-1]["target"], v.position)
        speed = np.hypot(*a) * v.speed_limit
        assert speed == pytest.approx(min(v.speed_limit, dist / v.dt), rel=1e-6, abs=1e-9)
        hold = {agent: np.zeros(2, dtype=np.float32) for agent in env.agents}
        env.step({**hold, "pursuer_0": a})
        assert env.agents, "the episode ended"
        gaps.append(dist)
        moves.append(float(np.linalg.norm(env.view("pursuer_0").position - v.position)))
    assert gaps[0] > 5 * step  # the approach is exercised: several full steps
    assert moves[0] == pytest.approx(step, rel=1e-6)
    arrived = next(k for k, g in enumerate(gaps) if g < step)
    assert 5 < arrived < 60
    # settled: it stays on the (fixed) centroid, with no step back and forth about it
    assert max(gaps[arrived + 10 :]) < 1e-6
    assert max(moves[arrived + 10 :]) < 1e-6


def test_shrink_paper_follows_eq15_and_min_never_exceeds_eq10():
    env = pursuit_env.parallel_env(scenario="open", n_pursuers=4, space_limit=None)
    pos = np.array([[0.0, 0.0], [8.0, 1.0], [7.0, 6.0], [1.0, 5.0], [4.0, 3.0]])
    env.reset(seed=0, options={"positions": pos})
    paper = BECBVC(shrink="paper", delta_floor=0.0)
    mini = BECBVC(shrink="min", delta_floor=0.0)
    v0 = env.view("pursuer_0")
    first = paper.decide(v0)
    assert first.encircled  # the evader starts inside the hull: E's recursion applies
    assert first.delta == pytest.approx((4.0, 3.0))  # eq. (10) first
    mini.decide(v0)
    env.step({a: np.array([0.5, 0.5]) if a != "evader_0" else np.zeros(2) for a in env.agents})
    v1 = env.view("pursuer_0")
    # eq. (14): farthest along x is pursuer 0 or 1 (|dx| = 4), along y pursuer 0 (|dy| = 3)
    dxs = np.abs(v0.positions[:4, 0] - 4.0)
    dys = np.abs(v0.positions[:4, 1] - 3.0)
    vx = abs(v1.velocities[int(np.argmax(np.abs(v1.positions[:4, 0] - 4.0))), 0])
    vy = abs(v1.velocities[int(np.argmax(np.abs(v1.positions[:4, 1] - 3.0))), 1])
    assert dxs.max() == 4.0 and dys.max() == 3.0
    d = min(vx, vy) * v1.dt
    gamma = 4.0 / 7.0
    second = paper.decide(v1)
    assert second.encircled
    assert second.delta == pytest.approx((4.0 - d * gamma, 3.0 - d * (1 - gamma)))
    ex = np.abs(v1.positions[:4] - v1.positions[4]).max(axis=0)
    got = mini.decide(v1).delta
    assert got[0] <= ex[0] + 1e-12 and got[1] <= ex[1] + 1e-12


def test_empty_cell_moves_to_the_safe_point_nearest_the_evader():
    sc = scene(obstacles=[box(4, -3, 5, 3)])
    env = pursuit_env.parallel_env(scenario=sc, n_pursuers=3, space_limit=None)
    pol = BECBVC(density="uniform", delta_floor=0.0, blocked="paper")
    # a step with the team close round the evader: E is eq. (10)'s small box, and
    # encircled, the recursion keeps it (no pursuer has moved: D = 0) at the next step
    tight = np.array([[5.5, -2.0], [8.5, -2.0], [7.0, 2.0], [7.0, 0.0]])
    env.reset(seed=0, options={"positions": tight})
    first = pol.decide(env.view("pursuer_0"))
    assert first.encircled and first.delta == pytest.approx((1.5, 2.0))
    pos = np.array([[2.0, 0.0], [8.0, 4.0], [8.0, -4.0], [7.0, 0.0]])
    env.reset(seed=0, options={"positions": pos})
    v = env.view("pursuer_0")  # E, 1.5 m x 2 m about p_e, lies past the wall from p_0
    a = pol.act(v)
    rec = pol.trace[-1]
    assert rec["empty"] is True
    tx, ty = rec["target"]
    part = v.obstacles[0]
    assert point_polygon_distance((tx, ty), part)[0] >= v.radius - 1e-6
    assert tx <= 4.0 - 0.3 + 1e-6  # stays on its side of the wall, never through it
    nxt = v.position + a * v.speed_limit * v.dt
    assert point_polygon_distance(nxt, part)[0] >= v.radius


def test_blocked_pursuer_heads_round_the_wall():
    # a wall between pursuer_0 and the evader, open at its north end (y = 3)
    sc = scene(obstacles=[box(4, -8, 5, 3)])
    env = pursuit_env.parallel_env(scenario=sc, n_pursuers=3, space_limit=None)
    pos = np.array([[2.0, -2.0], [8.0, 6.0], [8.0, -6.0], [7.0, -2.0]])
    env.reset(seed=0, options={"positions": pos})
    pol = BECBVC()
    a = pol.act(env.view("pursuer_0"))
    assert a[1] > 0.5  # north, toward the way round (the geodesic), not at the wall
    assert pol.trace[-1]["empty"] is False


def test_qp_separator_gives_the_same_decisions():
    env = pursuit_env.parallel_env(scenario="dense")
    env.reset(seed=3)
    a = BECBVC(separator="closed")
    b = BECBVC(separator="qp")
    for _ in range(5):
        acts = {}
        for agent in env.agents[:-1]:
            v = env.view(agent)
            ua, ub = a.act(v), b.act(v)
            a.reset()
            b.reset()
            np.testing.assert_allclose(ua, ub, atol=1e-4)
            acts[agent] = ua
        acts["evader_0"] = np.zeros(2)
        env.step(acts)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"shrink": "fast"}, "shrink"),
        ({"density": "gauss"}, "density"),
        ({"separator": "lp"}, "separator"),
        ({"density_scale": 0}, "density_scale"),
        ({"grid": -1}, "grid"),
        ({"delta_floor": -1}, "delta_floor"),
        ({"margin": math.nan}, "margin"),
        ({"blocked": "wait"}, "blocked"),
    ],
)
def test_bad_parameters(kw, match):
    with pytest.raises(ValueError, match=match):
        make_policy("becbvc", **kw)


def test_trace_is_plottable(tmp_path):
    from eval.plots import plot_trajectory

    ep, env = run("dense", "mcp", seed=1, max_time=30.0)
    rec = ep.traces["pursuer_0"][0]
    assert {"cell", "target", "box", "phase", "empty"} <= set(rec)
    assert rec["phase"] in ("encircling", "capturing")
    fig = plot_trajectory(ep, env.params.scenario)
    out = tmp_path / "traj.png"
    fig.savefig(out)
    assert out.stat().st_size > 5000


def test_paper_shrink_is_available_and_safe():
    ep, env = run("open", "mcp", seed=3, pursuer_kw={"shrink": "paper"}, max_time=120.0)
    _assert_safe(ep, env)


def _brute_centroid(cell, target, lam, n=2500):
    c = np.asarray(cell, float)
    xs = np.linspace(c[:, 0].min(), c[:, 0].max(), n)
    ys = np.linspace(c[:, 1].min(), c[:, 1].max(), n)
    x, y = np.meshgrid(xs, ys)
    inside = np.ones_like(x, bool)
    for i in range(len(c)):
        a, b = c[i], c[(i + 1) % len(c)]
        inside &= (b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0]) >= 0
    g = np.hypot(x - target[0], y - target[1])
    w = np.exp(-(g - g[inside].min()) / lam) * inside
    return np.array([(w * x).sum() / w.sum(), (w * y).sum() / w.sum()])


@pytest.mark.parametrize(
    ("cell", "target", "lam"),
    [
        ([(0, 0), (2, 0), (2, 2), (0, 2)], (1.0, 1.0), 1.0),  # target inside
        ([(0, 0), (2, 0), (2, 2), (0, 2)], (3.0, 1.0), 0.5),
        ([(1.4, -10), (20, -10), (20, 20), (1.4, 20)], (0.0, 3.0), 0.5),  # 30 m cell
        ([(10, 10), (12, 10), (11, 13)], (0.0, 0.0), 0.5),
        ([(40, 0), (41, 0), (41, 1)], (0.0, 0.0), 0.3),  # e^-133: no underflow
    ],
)
def test_navigation_centroid_matches_brute_force(cell, target, lam):
    from agents.navigation import euclidean_centroid

    c = np.array(euclidean_centroid(cell, target, lam))
    # the brute-force grid's own error is ~ its spacing / 4 (30 m / 2500 / 4 = 3 mm)
    spacing = max(np.ptp(np.asarray(cell, float), axis=0)) / 2500
    assert np.allclose(c, _brute_centroid(cell, target, lam), atol=max(1e-3, spacing))


def _targets(env, **kw):
    """Every pursuer's first target [m] under a fresh ``becbvc`` with ``kw``."""
    names = [a for a in env.agents if a.startswith("pursuer")]
    return np.array([make_policy("becbvc", **kw).decide(env.view(a)).target for a in names])


@pytest.mark.parametrize(
    ("env_kw", "reach"),
    [
        ({"capture_radius": 0.5, "pursuer_radius": 0.0, "evader_radius": 0.0}, 0.5),
        ({}, 1.0 + 0.3 + 0.3),  # the paper's r_c, r_i, r_e
    ],
)
def test_default_density_scale_is_a_third_of_the_capture_reach(env_kw, reach):
    env = pursuit_env.parallel_env(scenario="open", **env_kw)
    env.reset(seed=0)
    default = _targets(env)
    np.testing.assert_allclose(default, _targets(env, density_scale=reach / 3), atol=1e-9)
    # and the scale matters here: another one moves the targets
    assert np.abs(default - _targets(env, density_scale=reach)).max() > 1e-3
