import itertools

import pytest
import shapely

import pursuit_env
from agents.geometry import point_polygon_distance
from pursuit_env import geometry
from pursuit_env.scenarios import load_scenario
from tests.conftest import SCENARIOS


def test_dense_layout_matches_its_description():
    sc = load_scenario("dense")
    parts = sc.static_parts()
    assert 20 <= len(parts) <= 30
    assert all(3 <= len(p) <= 8 and geometry.is_convex(p) for p in parts)
    shapes = [shapely.Polygon(p) for p in parts]
    gaps = [a.distance(b) for a, b in itertools.combinations(shapes, 2)]
    assert min(gaps) >= 1.8 - 1e-9  # three robot diameters
    inside = [s for s in shapes if shapely.box(0, 0, 20, 20).intersects(s)]
    assert len(inside) >= 20  # in and around the spawn box


def test_dynamic_has_32_static_and_2_moving():
    sc = load_scenario("dynamic")
    assert len(sc.obstacles) == 32 and len(sc.moving_obstacles) == 2
    assert all(abs(m.path[1]) == 0 and m.path[0] > 0 for m in sc.moving_obstacles)
    env = pursuit_env.parallel_env(scenario="dynamic")
    assert env.params.dt == 0.1 and env.params.dynamics[0] == "triple"
    assert env.params.speed[0] == 1.0 and env.params.accel[0] == 2.0 and env.params.jerk[0] == 5.0


def test_corridor_is_non_convex_from_convex_parts():
    sc = load_scenario("corridor")
    (u,) = sc.obstacles
    assert len(u.parts) == 3
    union = shapely.union_all([shapely.Polygon(p) for p in u.parts])
    assert union.convex_hull.area > union.area * 1.5


def test_table1_and_arena_defaults():
    assert pursuit_env.parallel_env(scenario="two_obstacles").n_pursuers == 3
    assert len(load_scenario("two_obstacles").obstacles) == 2
    arena = pursuit_env.parallel_env(scenario="arena")
    assert arena.params.space_limit == (0.0, 0.0, 16.0, 8.0)


def test_default_space_limit_is_grown_spawn_box():
    env = pursuit_env.parallel_env(scenario="open")
    assert env.params.space_limit == (-20.0, -20.0, 40.0, 40.0)
    assert pursuit_env.parallel_env(scenario="open", space_limit=None).params.space_limit is None


def test_explicit_keywords_beat_scenario_defaults():
    env = pursuit_env.parallel_env(scenario="dynamic", dt=0.2, n_pursuers=6)
    assert env.params.dt == 0.2 and env.n_pursuers == 6


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_initial_configurations_are_collision_free(scenario):
    env = pursuit_env.parallel_env(scenario=scenario)
    p = env.params
    for seed in range(25):
        _, infos = env.reset(seed=seed)
        view = env.view("pursuer_0")
        pos = view.positions
        n = p.n_pursuers
        info = infos["pursuer_0"]
        assert info["capture_distance"] > p.capture_radius
        assert info["min_pursuer_distance"] >= 2 * p.radius[0]
        for i in range(n + 1):
            for part in view.all_obstacle_parts():
                assert point_polygon_distance(pos[i], part)[0] >= p.radius[i]
            box = p.evader_spawn if i == n else p.pursuer_spawn
            assert box[0] <= pos[i, 0] <= box[2] and box[1] <= pos[i, 1] <= box[3]


@pytest.mark.parametrize("init", ["encircled", "not_encircled"])
@pytest.mark.parametrize("scenario", ["open", "dense"])
def test_init_modes(scenario, init):
    env = pursuit_env.parallel_env(scenario=scenario, init=init)
    for seed in range(20):
        _, infos = env.reset(seed=seed)
        assert infos["pursuer_0"]["encircled"] == int(init == "encircled")


def test_example_scenario_file_runs():
    env = pursuit_env.parallel_env(scenario="examples/two_rooms.toml")
    assert env.n_pursuers == 4
    env.reset(seed=0)
    pos = env.view("evader_0").positions
    assert (pos[:4, 0] <= 10).all() and pos[4, 0] >= 14
    assert len(env.view("evader_0").moving_obstacles) == 1
