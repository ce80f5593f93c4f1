import math

import numpy as np
import pytest
import shapely

import pursuit_env
from agents import make_policy
from agents.baselines import AreaMinimisation, ObstacleAwareVoronoi, SurroundHunt
from tests.conftest import box, scene
from tests.trials import FULL, run


def _env(positions, **kw):
    n = len(positions) - 1
    kw.setdefault("space_limit", (-10.0, -10.0, 10.0, 10.0))
    env = pursuit_env.parallel_env(scenario=kw.pop("scenario", "open"), n_pursuers=n, **kw)
    env.reset(seed=0, options={"positions": np.asarray(positions, float)})
    return env


def _vel(pol, view):
    return np.asarray(pol.act(view), float) * view.speed_limit


def test_am_heads_for_the_midpoint_of_the_shared_edge():
    pos = [[0.0, 0.0], [4.0, 7.0], [4.0, 1.0]]
    env = _env(pos)
    v = env.view("pursuer_0")
    # the evader's cell, computed independently with shapely half-planes
    q = shapely.box(-10, -10, 10, 10)
    e = np.array(pos[2])
    for p in pos[:2]:
        p = np.array(p)
        n = e - p
        mid = (e + p) / 2
        far = 100 * np.array([-n[1], n[0]]) / np.hypot(*n)
        half = shapely.Polygon([mid + far, mid - far, mid - far + 100 * n, mid + far + 100 * n])
        q = q.intersection(half)
    p0 = np.array(pos[0])
    bis = shapely.LineString(
        [(e + p0) / 2 + 50 * np.array([-1.0, 4.0]), (e + p0) / 2 - 50 * np.array([-1.0, 4.0])]
    )
    edge = q.exterior.intersection(bis.buffer(1e-9))
    mid = np.array(edge.centroid.coords[0])
    d = mid - p0
    assert _vel(AreaMinimisation(), v) == pytest.approx(0.3 * d / np.hypot(*d), abs=1e-6)


def test_am_without_a_shared_edge_goes_straight_at_the_evader():
    env = _env([[0.0, 0.0], [2.0, 0.0], [4.0, 0.0]])
    v = env.view("pursuer_0")
    assert AreaMinimisation().shared_edge(v) is None
    assert _vel(AreaMinimisation(), v) == pytest.approx([0.3, 0.0])


def _ring(angles_deg, r=5.0):
    pts = [[r * math.cos(math.radians(a)), r * math.sin(math.radians(a))] for a in angles_deg]
    return [*pts, [0.0, 0.0]]


def test_sh_equal_gaps_is_pure_approach():
    env = _env(_ring([10, 100, 190, 280]))
    for i in range(4):
        v = env.view(f"pursuer_{i}")
        e_r = v.position / np.hypot(*v.position)
        assert _vel(SurroundHunt(), v) == pytest.approx(-0.3 * e_r, abs=1e-6)  # actions are float32


def test_sh_unequal_gaps_turns_to_surround():
    with pytest.warns(UserWarning, match="Theorem 1"):
        env = _env(_ring([0, 20, 40]), pursuer_speed=0.2, evader_speed=0.3)
    v = env.view("pursuer_2")  # the last of the bunch, facing the 320 degree gap
    u = _vel(SurroundHunt(), v)
    e_r = v.position / np.hypot(*v.position)
    e_t = np.array([-e_r[1], e_r[0]])
    lam = 0.2 / 0.3
    phi = math.asin(lam)
    theta_i = math.radians(320) - 2 * phi
    theta_p = math.radians(20) - 2 * phi
    delta = 2 * abs(theta_i - theta_p) / (4 * math.pi)
    beta = (
        math.pi
        / 2
        * (1 - math.exp(-delta * math.sin(math.pi * (1 / 3) ** (math.log(2) / math.log(3)))))
    )
    assert u @ e_t == pytest.approx(0.2 * math.sin(beta), abs=1e-6)  # toward the big gap
    assert u @ e_r == pytest.approx(-0.2 * math.cos(beta), abs=1e-6)
    assert u @ e_t > abs(u @ e_r)  # surrounding dominates
    mid = _vel(SurroundHunt(), env.view("pursuer_1"))  # equal gaps on both sides
    e_r1 = env.view("pursuer_1").position / 5.0
    assert mid == pytest.approx(-0.2 * e_r1, abs=1e-6)  # actions are float32


def test_sh_slower_evader_blocks_a_half_plane():
    sh = SurroundHunt()
    assert sh._phi(1.2) == pytest.approx(math.pi / 2)
    assert SurroundHunt(slow_evader="clip")._phi(1.2) == pytest.approx(math.asin(1 - 1e-4))
    with pytest.raises(ValueError, match="slow_evader"):
        SurroundHunt(slow_evader="ignore")


def test_oavc_centroid_leans_to_the_evader_and_stays_in_the_cell():
    sc = scene(obstacles=[box(2, -1, 3, 1)])
    env = _env([[0.0, 0.0], [0.0, 6.0], [5.0, 0.5]], scenario=sc)
    v = env.view("pursuer_0")
    pol = ObstacleAwareVoronoi(sigma=1.0)
    cell = pol.cell(v)
    poly = shapely.Polygon(cell)
    assert poly.buffer(1e-9).contains(shapely.Point(v.position))
    assert max(x for x, _ in cell) == pytest.approx(2.0 - 0.3 - 1e-3)  # the buffered separator
    from agents.navigation import gaussian_centroid

    c = np.array(gaussian_centroid(cell, (5.0, 0.5), 1.0))
    plain = np.array(poly.centroid.coords[0])
    assert np.hypot(*(c - [5.0, 0.5])) < np.hypot(*(plain - [5.0, 0.5]))
    assert poly.buffer(1e-9).contains(shapely.Point(c))
    u = _vel(pol, v)
    assert np.hypot(*u) <= 0.3 + 1e-12
    nxt = v.position + u * v.dt
    assert poly.buffer(1e-9).contains(shapely.Point(nxt))


def test_baseline_parameters_are_checked():
    with pytest.raises(ValueError, match="sigma"):
        make_policy("oavc", sigma=0)
    with pytest.raises(ValueError, match="gain"):
        make_policy("oavc", gain=-1)


def test_baselines_run_in_the_env():
    for name in ("am", "sh", "oavc"):
        ep, _ = run("open", "gp", seed=0, pursuer=name, max_time=30.0)
        assert ep.steps > 0 and ep.outcome in ("captured", "escaped", "timeout")


def test_oavc_avoids_obstacles_in_dense():
    ep, env = run("dense", "mcp", seed=1, pursuer="oavc", max_time=60.0)
    assert ep.collisions == 0 and ep.min_obstacle_distance >= env.params.radius[0]


@pytest.mark.parametrize("seeds", [range(20) if FULL else range(8)])
def test_corridor_becbvc_captures_where_oavc_gets_stuck(seeds):
    stuck, rescued = 0, 0
    for seed in seeds:
        oavc, _ = run("corridor", "mcp", seed=seed, pursuer="oavc")
        if oavc.outcome == "timeout":
            stuck += 1
            ours, _ = run("corridor", "mcp", seed=seed)
            rescued += ours.outcome == "captured"
    assert stuck >= 1
    assert rescued > stuck / 2


COMPARISON = {
    "n_pursuers": 4,
    "pursuer_speed": 0.3,
    "evader_speed": 0.27,
    "capture_radius": 0.5,
    "pursuer_radius": 0.0,
    "evader_radius": 0.0,
}
"""The paper's Section VI-C.1 settings (v_e/v_p = 0.9, r_c = 0.5 m, r_i = 0)."""


def _wins(pursuer, evader, seeds, init):
    out = []
    for seed in seeds:
        ep, _ = run("open", evader, seed=seed, pursuer=pursuer, init=init, **COMPARISON)
        out.append(ep.success)
    return out


@pytest.mark.parametrize("seeds", [range(20) if FULL else range(5)])
def test_fig9_becbvc_at_least_sh_against_pfp_from_encircled_starts(seeds):
    # the paper's Fig. 9 starts encircled (t_c 8.5 s); from such starts on the same
    # seeds B-ECBVC captures at least as often as SH
    ours = _wins("becbvc", "pfp", seeds, "encircled")
    sh = _wins("sh", "pfp", seeds, "encircled")
    assert sum(ours) >= sum(sh)
    assert sum(ours) >= 0.9 * len(ours)


@pytest.mark.parametrize(
    "seeds", [list(range(20)) + list(range(20, 40)) if FULL else [0, 1, 2, 20, 21, 22]]
)
def test_fig10_becbvc_beats_am_against_mcp(seeds):
    # encircled (first 20) and non-encircled (next 20) starts, as in Fig. 8a's grid
    inits = ["encircled" if s < 20 else "not_encircled" for s in seeds]
    ours = [_wins("becbvc", "mcp", [s], i)[0] for s, i in zip(seeds, inits, strict=True)]
    am = [_wins("am", "mcp", [s], i)[0] for s, i in zip(seeds, inits, strict=True)]
    assert sum(ours) >= sum(am)
    not_enc = [k for k, i in enumerate(inits) if i == "not_encircled"]
    assert sum(ours[k] for k in not_enc) > sum(am[k] for k in not_enc)  # AM fails to encircle
