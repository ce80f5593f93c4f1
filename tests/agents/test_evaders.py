import math

import numpy as np
import pytest
import shapely

import pursuit_env
from agents import make_policy
from tests.conftest import box, scene


def _view(positions, n, **kw):
    kw.setdefault("space_limit", None)
    env = pursuit_env.parallel_env(scenario=kw.pop("scenario", "open"), n_pursuers=n, **kw)
    env.reset(seed=0, options={"positions": np.asarray(positions, float)})
    return env, env.view("evader_0")


def _velocity(pol, view):
    return np.asarray(pol.act(view), float) * view.speed_limit


def test_gp_runs_away_from_the_nearest_pursuer():
    _, v = _view([[0, 0], [10, 1], [4, 0]], 2)
    vel = _velocity(make_policy("gp"), v)
    assert vel == pytest.approx([0.2, 0.0])  # away from (0, 0), the nearest


def test_mcp_heads_for_its_bounded_voronoi_centroid():
    lim = (-10.0, -10.0, 10.0, 10.0)
    _, v = _view([[-4, 0], [2, 0]], 1, space_limit=lim)
    cell = shapely.box(-1.0, -10.0, 10.0, 10.0)  # the half-plane x >= -1 inside the limit
    c = np.array(cell.centroid.coords[0])
    vel = _velocity(make_policy("mcp"), v)
    d = c - np.array([2.0, 0.0])
    assert vel == pytest.approx(0.2 * d / np.hypot(*d), abs=1e-9)


def test_pfp_formula_by_hand():
    pursuers = np.array([[0.0, 0.0], [6.0, 0.0]])
    pe = np.array([3.0, 4.0])
    _, v = _view([*pursuers, pe], 2)
    rel = pe - pursuers
    d = (rel / np.hypot(rel[:, 0], rel[:, 1])[:, None]).sum(axis=0) + pe
    vel = _velocity(make_policy("pfp"), v)
    assert vel == pytest.approx(0.2 * d / np.hypot(*d))
    d2 = 2.0 * (rel / np.hypot(rel[:, 0], rel[:, 1])[:, None] ** 2).sum(axis=0)
    vel2 = _velocity(make_policy("pfp", k_e=2.0, kappa=2.0, c=0.0), v)
    assert vel2 == pytest.approx(0.2 * d2 / np.hypot(*d2))
    # the + p_e term in the spawn box's frame: centre (10, 10) for [0, 20]^2
    d3 = (rel / np.hypot(rel[:, 0], rel[:, 1])[:, None]).sum(axis=0) + (pe - 10.0)
    vel3 = _velocity(make_policy("pfp", origin="spawn"), v)
    assert vel3 == pytest.approx(0.2 * d3 / np.hypot(*d3))


def test_random_is_piecewise_constant_and_seeded():
    env, _ = _view([[0, 0], [50, 50]], 1)
    pol = make_policy("random", hold=1.2)
    pol.reset(seed=4)
    heads = []
    for _ in range(10):
        heads.append(np.asarray(pol.act(env.view("evader_0"))))
        env.step({"pursuer_0": np.zeros(2), "evader_0": heads[-1]})
    assert all(np.allclose(heads[k], heads[0]) for k in range(5))  # 5 steps x 0.24 s = 1.2 s
    assert not np.allclose(heads[5], heads[0])
    assert all(np.hypot(*h) == pytest.approx(1.0) for h in heads)
    again = make_policy("random", hold=1.2)
    again.reset(seed=4)
    _, v2 = _view([[0, 0], [50, 50]], 1)
    assert np.allclose(again.act(v2), heads[0])


@pytest.mark.parametrize("evader", ["random", "gp", "mcp", "pfp"])
def test_evaders_respect_obstacles(evader):
    # a wall right behind the evader, pursuers pushing it there
    sc = scene(obstacles=[box(9, -10, 10, 30)])
    env = pursuit_env.parallel_env(scenario=sc, n_pursuers=3, space_limit=None, max_time=60)
    env.reset(seed=0, options={"positions": [[2, 8], [2, 10], [2, 12], [8.0, 10.0]]})
    pol = make_policy(evader)
    pol.reset(seed=1)
    for _ in range(200):
        if not env.agents:
            break
        acts = {a: np.array([0.2, 0.0]) for a in env.agents if a != "evader_0"}
        acts["evader_0"] = pol.act(env.view("evader_0"))
        _, _, _, _, infos = env.step(acts)
        assert infos["pursuer_0"]["contacts_evader_obstacle"] == 0
        ev = env.view("pursuer_0").positions[-1]
        assert ev[0] <= 9.0 - 0.3 + 1e-6


def test_evader_policies_by_name_in_the_env():
    for name in ("gp", "mcp", "pfp", "random"):
        env = pursuit_env.parallel_env(scenario="dense", evader_policy=name)
        env.reset(seed=0)
        before = env.view("evader_0").evader_position.copy()
        env.step({a: np.zeros(2) for a in env.agents})
        assert not np.array_equal(before, env.view("evader_0").evader_position)


@pytest.mark.parametrize(
    ("name", "kw", "match"),
    [
        ("pfp", {"origin": "moon"}, "origin"),
        ("pfp", {"k_e": math.inf}, "k_e"),
        ("random", {"hold": 0}, "hold"),
        ("random", {"speed_fraction": 2}, "speed_fraction"),
    ],
)
def test_bad_evader_parameters(name, kw, match):
    with pytest.raises(ValueError, match=match):
        make_policy(name, **kw)
