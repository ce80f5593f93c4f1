"""The evader policies with several evaders in a view (hand-built AgentViews).

An evader's view holds the pursuers, then the evaders in play, its own row
``view.index``: the other evaders are robots to keep clear of (they cut MCP's cell and
bound every evader's step by buffered bisectors), the pursuers are the threat.
"""

import dataclasses
import functools
import math

import numpy as np
import pytest
import shapely

import pursuit_env
from agents import kernel, make_policy
from agents.evaders import safe_velocity
from pursuit_env.view import read_only

EVADERS = ("random", "gp", "mcp", "pfp")


@functools.lru_cache(maxsize=32)
def _template(scenario, space_limit):
    """A one-pursuer, one-evader view of ``scenario``: obstacles, dt, limits, radii."""
    env = pursuit_env.parallel_env(scenario=scenario, n_pursuers=1, space_limit=space_limit)
    env.reset(seed=0)
    return env.view("evader_0")


def multi_view(pursuers, evaders, own, scenario="open", ids=None, space_limit=None):
    """The view of evader ``own`` (0-based among ``evaders``) in a hand-built scene.

    Built from a one-evader env view of ``scenario`` (obstacles, dt, limits), with the
    robot arrays replaced: the pursuers, then the evaders (named ``evader_<ids[k]>``).
    """
    pursuers = np.asarray(pursuers, float).reshape(-1, 2)
    evaders = np.asarray(evaders, float).reshape(-1, 2)
    n, m = len(pursuers), len(evaders)
    base = _template(scenario, space_limit)
    ids = list(range(m)) if ids is None else list(ids)
    names = tuple(f"pursuer_{k}" for k in range(n)) + tuple(f"evader_{k}" for k in ids)

    def rows(arr):  # the pursuer's entry for pursuers, the evader's for evaders
        arr = np.asarray(arr)
        return read_only(np.concatenate([np.repeat(arr[:1], n), np.repeat(arr[-1:], m)]))

    return dataclasses.replace(
        base,
        agent=names[n + own],
        index=n + own,
        agent_names=names,
        positions=read_only(np.vstack([pursuers, evaders])),
        velocities=read_only(np.zeros((n + m, 2))),
        accelerations=read_only(np.zeros((n + m, 2))),
        radii=rows(base.radii),
        speed_limits=rows(base.speed_limits),
        accel_limits=rows(base.accel_limits),
        jerk_limits=rows(base.jerk_limits),
    )


def _step(view, action):
    """Where the action takes a single integrator this step [m]."""
    return view.position + np.asarray(action, float) * view.speed_limit * view.dt


def _bisector_slack(view, q, j, buffer):
    """How far [m] q lies inside its robot's side of the bisector to row j, less buffer."""
    p, o = view.position, view.positions[j]
    d = np.hypot(*(o - p))
    n = (o - p) / d
    return (n @ (p + o) / 2 - buffer) - n @ q


def _random_scene(rng, scenario, m):
    env = pursuit_env.parallel_env(scenario=scenario, n_pursuers=4)
    env.reset(seed=int(rng.integers(1000)))
    pos = env.view("evader_0").positions
    extra = pos[-1] + rng.normal(0.0, 1.5, (m - 1, 2))
    return pos[:-1], np.vstack([pos[-1:], extra])


@pytest.mark.parametrize("name", EVADERS)
@pytest.mark.parametrize("scenario", ["open", "dense", "dynamic"])
@pytest.mark.parametrize("m", [2, 3])
def test_every_policy_acts_finite_on_the_unit_disk(name, scenario, m):
    rng = np.random.default_rng(m * 7 + len(scenario))
    pol = make_policy(name)
    pol.reset(seed=3)
    for _ in range(4):
        pp, ee = _random_scene(rng, scenario, m)
        for own in range(m):
            v = multi_view(pp, ee, own, scenario=scenario, space_limit=(-30, -30, 50, 50))
            a = np.asarray(pol.act(v), float)
            assert a.shape == (2,) and np.isfinite(a).all()
            assert np.hypot(*a) <= 1.0 + 1e-6


@pytest.mark.parametrize("name", EVADERS)
def test_the_step_keeps_clear_of_the_other_evaders(name):
    # the pursuers push evader 0 at evaders 1 and 2 (0.64, 0.69 m away; r_e = 0.3 m,
    # a step 0.048 m: alone it would cross the bisector to evader 1 moved 0.3 m its way)
    pp = [[-3.0, 0.0], [-3.0, 0.5], [-3.0, -0.5]]
    ee = [[0.0, 0.0], [0.64, 0.0], [0.3, -0.62]]
    v = multi_view(pp, ee, 0, space_limit=(-20, -20, 40, 40))
    pol = make_policy(name)
    pol.reset(seed=0)
    q = _step(v, pol.act(v))
    for j in (4, 5):
        assert _bisector_slack(v, q, j, v.radius) >= -1e-9
    if name == "random":  # a random heading need not point at them
        return
    # alone it would have gone further toward them (the other evaders did bound it)
    alone = multi_view(pp, ee[:1], 0, space_limit=(-20, -20, 40, 40))
    pol.reset(seed=0)
    q_alone = _step(alone, pol.act(alone))
    assert min(_bisector_slack(v, q_alone, j, v.radius) for j in (4, 5)) < -1e-3


def test_safe_velocity_respects_buffered_bisectors_on_both_paths(monkeypatch):
    rng = np.random.default_rng(5)
    tried = 0
    while tried < 30:
        pp, ee = _random_scene(rng, "dense", 3)
        ee[1:] = ee[0] + (ee[1:] - ee[0]) * 0.5  # near enough to matter within a step
        if min(np.hypot(*(ee[a] - ee[b])) for a in range(3) for b in range(a)) < 0.62:
            continue
        tried += 1
        v = multi_view(pp, ee, int(rng.integers(3)), scenario="dense")
        want = rng.normal(0.0, 0.4, 2)
        out = {}
        for on in (True, False):
            monkeypatch.setattr(kernel, "AVAILABLE", on and kernel.lib is not None)
            out[on] = np.asarray(safe_velocity(v, want), float)
            q = v.position + out[on] * v.dt
            for j in v.evader_indices:
                if j != v.index:
                    assert _bisector_slack(v, q, j, v.radius + 1e-3) >= -1e-9
        np.testing.assert_allclose(out[True], out[False], atol=1e-9)


def test_mcp_heads_for_its_voronoi_centroid_cut_by_the_other_evaders():
    lim = (0.0, 0.0, 20.0, 20.0)
    pp = [[6.0, 10.0]]
    ee = [[12.0, 10.0], [12.0, 16.0]]  # the other evader cuts the cell at y = 13
    v = multi_view(pp, ee, 0, space_limit=lim)
    cell = shapely.box(9.0, 0.0, 20.0, 13.0)  # x >= 9 (the pursuer), y <= 13 (evader 1)
    c = np.array(cell.centroid.coords[0])
    a = np.asarray(make_policy("mcp").act(v), float)
    d = c - np.array(ee[0])
    np.testing.assert_allclose(a * v.speed_limit, v.speed_limit * d / np.hypot(*d), atol=1e-9)
    # without the other evader: the centroid of x >= 9 alone, another heading
    a1 = np.asarray(make_policy("mcp").act(multi_view(pp, ee[:1], 0, space_limit=lim)), float)
    assert np.hypot(*(a1 - a)) > 0.1


def _huddle(rng, m=3):
    """m evader positions around (10, 10), each 0.62-0.70 m from the next (r_e = 0.3 m)."""
    ang = 2 * np.pi * np.arange(m) / m + rng.uniform(0, 2 * np.pi)
    side = rng.uniform(0.62, 0.70)
    rad = side / (2 * np.sin(np.pi / m)) if m > 1 else 0.0
    return 10.0 + rad * np.column_stack([np.cos(ang), np.sin(ang)]) + rng.normal(0, 0.003, (m, 2))


def _pushers(ee):
    """One pursuer 1.2 m outside each evader, on the line from the group's centre."""
    out = ee - ee.mean(axis=0)
    return ee + 1.2 * out / np.hypot(out[:, 0], out[:, 1])[:, None]


@pytest.mark.parametrize("seed", range(6))
def test_mcp_step_stays_in_its_cell(seed):
    rng = np.random.default_rng(seed)
    lim = (-2.0, -2.0, 22.0, 22.0)
    ee = _huddle(rng)
    pp = np.vstack([_pushers(ee), rng.uniform(2, 18, (2, 2))])
    pol = make_policy("mcp")
    for own in range(3):
        v = multi_view(pp, ee, own, space_limit=lim)
        q = _step(v, pol.act(v))
        for j in range(len(v.agent_names)):  # the Voronoi cell among every robot
            if j != v.index:
                assert _bisector_slack(v, q, j, 0.0) >= -1e-9
        for j in v.evader_indices:  # and the other evaders' buffered bisectors
            if j != v.index:
                assert _bisector_slack(v, q, j, v.radius) >= -1e-9
        assert np.hypot(*(q - v.position)) > 0.01  # it does move


@pytest.mark.parametrize("name", EVADERS)
def test_evaders_driven_together_never_touch(name):
    """Three evaders 1-10 cm apart, one policy each, each pushed at the others by its own
    pursuer, stepped as single integrators for 40 steps: their bodies never overlap."""
    closest = math.inf
    for seed in range(5):
        rng = np.random.default_rng(seed)
        ee = _huddle(rng)
        pols = [make_policy(name) for _ in range(3)]
        for k, p in enumerate(pols):
            p.reset(seed=seed * 10 + k)
        for _ in range(40):
            pp = _pushers(ee)
            views = [multi_view(pp, ee, k, space_limit=(-20, -20, 40, 40)) for k in range(3)]
            r_e = views[0].radius
            ee = np.array([_step(views[k], pols[k].act(views[k])) for k in range(3)])
            gaps = [np.hypot(*(ee[a] - ee[b])) - 2 * r_e for a in range(3) for b in range(a)]
            closest = min(closest, *gaps)
            assert min(gaps) >= -1e-9
    if name == "gp":  # they ran at each other: the bisectors stopped them
        assert closest < 0.01


def test_random_keeps_a_heading_per_agent_name():
    pol = make_policy("random", hold=1.0)
    pol.reset(seed=2)
    pp = [[-8.0, 0.0]]
    ee = [[0.0, 0.0], [5.0, 5.0]]
    a0 = np.asarray(pol.act(multi_view(pp, ee, 0)), float)
    a1 = np.asarray(pol.act(multi_view(pp, ee, 1)), float)
    assert not np.allclose(a0, a1)  # each its own draw
    # evader_0 leaves: evader_1 moves to evader_0's row and keeps its own heading
    v = multi_view(pp, ee[1:], 0, ids=[1])
    assert v.agent == "evader_1" and v.index == 1
    np.testing.assert_allclose(pol.act(v), a1)
    # one generator, drawing in the order the evaders ask: as one evader at a time
    again = make_policy("random", hold=1.0)
    again.reset(seed=2)
    rng = np.random.default_rng(2)
    first, second = rng.uniform(0.0, 2.0 * math.pi, 2)
    assert np.asarray(again.act(multi_view(pp, ee, 0)), float) == pytest.approx(
        [math.cos(first), math.sin(first)]
    )
    assert np.asarray(again.act(multi_view(pp, ee, 1)), float) == pytest.approx(
        [math.cos(second), math.sin(second)]
    )


def test_the_pursuers_are_the_threat():
    # GP runs from the nearest pursuer, not from the nearer other evader
    v = multi_view([[-3.0, 0.0]], [[0.0, 0.0], [0.0, 1.0]], 0, space_limit=(-20, -20, 40, 40))
    a = np.asarray(make_policy("gp").act(v), float)
    assert a[0] > 0.9
    # PFP: the same sum over the pursuers with or without a far other evader
    pp = [[-3.0, 0.0], [0.0, -4.0]]
    far = multi_view(pp, [[1.0, 1.0], [15.0, 15.0]], 0, space_limit=(-20, -20, 40, 40))
    alone = multi_view(pp, [[1.0, 1.0]], 0, space_limit=(-20, -20, 40, 40))
    pol = make_policy("pfp")
    np.testing.assert_allclose(pol.act(far), pol.act(alone))


@pytest.mark.parametrize("name", ["gp", "pfp", "mcp"])
def test_no_pursuer_in_view(name):
    v = multi_view(np.zeros((0, 2)), [[0.0, 0.0], [1.5, 0.0]], 1, space_limit=(-5, -5, 25, 25))
    assert v.n_pursuers == 0
    a = np.asarray(make_policy(name).act(v), float)
    assert a.shape == (2,) and np.isfinite(a).all() and np.hypot(*a) <= 1.0 + 1e-6


@pytest.mark.parametrize("name", EVADERS)
def test_compiled_and_reference_paths_agree_with_several_evaders(name, monkeypatch):
    if kernel.lib is None:
        pytest.skip("extension not built")
    rng = np.random.default_rng(11)
    for scenario in ("open", "dense", "dynamic"):
        pp, ee = _random_scene(rng, scenario, 3)
        for own in range(3):
            v = multi_view(pp, ee, own, scenario=scenario, space_limit=(-30, -30, 50, 50))
            out = []
            for on in (True, False):
                monkeypatch.setattr(kernel, "AVAILABLE", on)
                pol = make_policy(name)
                pol.reset(seed=4)
                out.append(np.asarray(pol.act(v), float))
            np.testing.assert_allclose(out[0], out[1], atol=1e-6)
