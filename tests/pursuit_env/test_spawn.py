"""Initial configurations: the grid-backed sampler draws what the quadratic rule drew,
starts clear the movers' tracks, and team sizes are checked up front."""

import math
import re
import time

import numpy as np
import pytest
from gymnasium.utils import seeding

import pursuit_env
from pursuit_env.geometry import EdgeSet, signed_distance_to_hull
from pursuit_env.scenarios import load_scenario
from pursuit_env.spawn import (
    MAX_PURSUERS,
    SpawnGrid,
    blocked_area,
    crowding,
    mover_track,
    packing_bound,
)
from tests.conftest import scene


def reference_starts(env, seed, movers="track"):
    """The rejection rule written out plainly: every placed robot tested, O(n^2).

    ``movers="start"`` tests moving obstacles where they stand at t = 0 only (the rule
    before tracks were kept clear); ``"track"`` their whole track.
    """
    p = env.params
    rng = seeding.np_random(seed)[0]
    n, r, clear = p.n_pursuers, p.radius, p.config.spawn_clearance
    sc = p.scenario
    if movers == "start":
        regions = [mo.vertices + np.array(mo.offset(0.0)) for mo in sc.moving_obstacles]
    else:
        regions = [mover_track(mo.vertices, mo.path) for mo in sc.moving_obstacles]
    edge_sets = (EdgeSet(sc.static_parts()), EdgeSet(regions))
    boxes = [p.pursuer_spawn] * n + [p.evader_spawn]
    for _ in range(200):
        pos = np.zeros((n + 1, 2))
        ok = True
        for i in [n, *range(n)]:
            b = boxes[i]
            for _ in range(200):
                q = np.array(
                    [
                        rng.uniform(b[0] + r[i], b[2] - r[i]),
                        rng.uniform(b[1] + r[i], b[3] - r[i]),
                    ]
                )
                if any(
                    es.n_polygons and es.distances(q[None])[0].min() < r[i] + clear
                    for es in edge_sets
                ):
                    continue
                placed = [n, *range(i)] if i < n else []
                if all(
                    math.dist(q, pos[j])
                    >= r[i] + r[j] + clear + (p.capture_radius if j == n else 0.0)
                    for j in placed
                ):
                    pos[i] = q
                    break
            else:
                ok = False
                break
        if not ok:
            continue
        if p.config.init != "any":
            inside = signed_distance_to_hull(pos[n], pos[:n]) <= 0.0
            if inside != (p.config.init == "encircled"):
                continue
        return pos, rng.bit_generator.state
    raise AssertionError("reference found no configuration")


@pytest.mark.parametrize(
    ("scenario", "kw"),
    [
        ("open", {}),
        ("dense", {}),
        ("two_obstacles", {}),
        ("corridor", {}),
        ("arena", {}),
        ("open", {"n_pursuers": 60}),
        ("dense", {"n_pursuers": 12, "init": "encircled"}),
        ("two_obstacles", {"init": "not_encircled"}),
        ("open", {"n_pursuers": 5, "pursuer_radius": [0.2, 0.5, 0.3, 0.1, 0.4]}),
    ],
)
def test_starts_without_movers_are_the_quadratic_rules(scenario, kw):
    env = pursuit_env.parallel_env(scenario=scenario, **kw)
    for seed in range(12):
        env.reset(seed=seed)
        want, state = reference_starts(env, seed)
        got = env.view("pursuer_0").positions
        assert got.tobytes() == want.tobytes(), (scenario, kw, seed)
        assert env.np_random.bit_generator.state == state


def test_dynamic_starts_keep_clear_of_the_movers_tracks():
    env = pursuit_env.parallel_env(scenario="dynamic")
    p = env.params
    tracks = EdgeSet([mover_track(mo.vertices, mo.path) for mo in p.scenario.moving_obstacles])
    changed = 0
    for seed in range(40):
        env.reset(seed=seed)
        pos = env.view("pursuer_0").positions
        assert pos.tobytes() == reference_starts(env, seed)[0].tobytes()
        gap = tracks.distances(pos)[0].min(axis=1) - p.radius
        assert gap.min() >= p.config.spawn_clearance
        changed += pos.tobytes() != reference_starts(env, seed, movers="start")[0].tobytes()
    assert changed >= 5  # the old rule put a robot on a track in several of 40 starts


def test_track_covers_every_offset():
    mo = load_scenario("dynamic").moving_obstacles[1]
    track = EdgeSet([mover_track(mo.vertices, mo.path)])
    for t in np.linspace(0.0, 90.0, 181):
        body = mo.vertices + np.array(mo.offset(t))
        assert track.distances(body)[0].max() <= 1e-9


def test_grid_finds_every_close_robot(rng):
    pts = rng.uniform(-5, 5, (400, 2))
    grid = SpawnGrid(0.9)
    for k, (x, y) in enumerate(pts[:300].tolist()):
        grid.add(k, x, y)
    for x, y in pts[300:].tolist():
        near = set(grid.near(x, y))
        close = {k for k in range(300) if math.dist((x, y), pts[k]) < 0.9}
        assert close <= near
    with pytest.raises(ValueError, match="cell must be a positive length"):
        SpawnGrid(0.0)


def test_packing_bound_admits_a_square_packing_and_refuses_more():
    # k x k robots on a square lattice of pitch d fit a box of side (k - 1) d + 2 r
    r, c = 0.3, 0.2
    d = 2 * r + c
    for k in (1, 2, 5, 20):
        side = (k - 1) * d + 2 * r
        assert packing_bound((0, 0, side, side), r, c) >= k * k
    # a hexagonal packing beats the square one, but never by more than 2 / sqrt(3)
    assert packing_bound((0, 0, 100, 100), r, c) < 2 / math.sqrt(3) * (100 / d + 1) ** 2 + 1
    assert packing_bound((0, 0, 1, 1), 0.0, 0.0) == math.inf


def test_team_that_cannot_fit_fails_at_once_naming_the_box():
    t0 = time.perf_counter()
    with pytest.raises(
        ValueError, match=r"n_pursuers=2000 cannot fit pursuer_spawn=\(0.0, 0.0, 20"
    ):
        pursuit_env.parallel_env(scenario="open", n_pursuers=2000)
    with pytest.raises(ValueError, match=r"n_pursuers=10000 \(pursuer_spawn=\(0.0, 0.0, 20"):
        pursuit_env.parallel_env(scenario="open", n_pursuers=10_000)
    assert time.perf_counter() - t0 < 0.5
    with pytest.raises(ValueError, match=rf"n_pursuers=1000000 .* more than .*={MAX_PURSUERS}"):
        pursuit_env.parallel_env(scenario=scene(spawn_box=[0, 0, 1e5, 1e5]), n_pursuers=10**6)
    # the bound is not the sampler's: a team it admits still starts
    env = pursuit_env.parallel_env(scenario="open", n_pursuers=300)
    env.reset(seed=0)


def test_thousand_pursuers_in_a_large_box_reset_fast_and_clear():
    sc = scene(spawn_box=[0, 0, 100, 100])
    env = pursuit_env.parallel_env(scenario=sc, n_pursuers=1000)
    env.reset(seed=1)  # the first reset also builds the observations' gather index
    t0 = time.perf_counter()
    env.reset(seed=0)
    assert time.perf_counter() - t0 < 1.0
    pos = env.view("pursuer_0").positions
    p = env.params
    q = pos[:-1]
    gaps = np.hypot(*(q[:, None] - q[None]).transpose(2, 0, 1)) - p.radius[:-1] * 2
    np.fill_diagonal(gaps, np.inf)
    assert gaps.min() >= p.config.spawn_clearance
    assert np.all((q >= 0.3) & (q <= 99.7))


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [({"n_evaders": 500}, "n_evaders"), ({"n_pursuers": 600}, "n_pursuers")],
)
def test_a_crowded_spawn_box_is_refused_at_once_naming_the_largest_that_fits(kwargs, key):
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=rf"the largest {key} that fits is \d+") as exc:
        pursuit_env.parallel_env(**kwargs)
    assert time.perf_counter() - t0 < 1.0
    best = int(re.search(rf"the largest {key} that fits is (\d+)", str(exc.value)).group(1))
    assert 1 <= best < kwargs[key]
    pursuit_env.parallel_env(**{key: best})  # the value named is accepted
    with pytest.raises(ValueError, match="too many for random starts"):
        pursuit_env.parallel_env(**{key: best + 1})


def test_crowding_counts_the_obstacles_in_the_box():
    box = (0.0, 0.0, 10.0, 10.0)
    wall = np.array([[2.0, -5.0], [4.0, -5.0], [4.0, 5.0], [2.0, 5.0]])  # half inside
    assert blocked_area([wall], box) == pytest.approx(10.0)
    free = crowding(50, box, 0.3, 0.8)
    assert crowding(50, box, 0.3, 0.8, blocked_area([wall], box)) > free > 0
    assert crowding(0, box, 0.3, 0.8) == 0.0


@pytest.mark.parametrize(("scenario", "n"), [("two_obstacles", 3), ("open", 2), ("dense", 4)])
def test_escapable_starts_are_escapable_and_the_rest_mostly_not(scenario, n):
    """init="escapable": every start lets some evader run straight out (the eval's
    ``escapable`` column), in the single env and each world of the vector env."""
    from pursuit_env.metrics import escapable

    env = pursuit_env.parallel_env(scenario=scenario, n_pursuers=n, init="escapable")
    p = env.unwrapped.params
    for seed in range(12):
        env.reset(seed=seed)
        assert escapable(p, env.unwrapped.robot_state()[0])
    plain = pursuit_env.parallel_env(scenario=scenario, n_pursuers=n)
    share = 0
    for seed in range(40):
        plain.reset(seed=seed)
        share += escapable(p, plain.unwrapped.robot_state()[0])
    assert share < 30  # the rule changes the starts: most random ones are not escapable
    vec = pursuit_env.vector_env(num_envs=3, scenario=scenario, n_pursuers=n, init="escapable")
    vec.reset(seed=1)
    for k in range(3):
        assert escapable(p, vec.view(k, "pursuer_0").positions)  # a full view: every robot


def test_escapable_starts_need_a_space_limit():
    with pytest.raises(ValueError, match="init='escapable' needs a space_limit"):
        pursuit_env.parallel_env(scenario="open", init="escapable", space_limit=None)
