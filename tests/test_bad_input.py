import json
import math

import numpy as np
import pytest

import pursuit_env
from tests.conftest import box, scene


def _snapshot(env):
    return (env.state().copy(), env.view("pursuer_0").time, env._world.positions().copy())


def _same(a, b):
    return np.array_equal(a[0], b[0]) and a[1] == b[1] and np.array_equal(a[2], b[2])


@pytest.fixture
def env():
    e = pursuit_env.parallel_env(scenario="dense")
    e.reset(seed=0)
    e.step({a: np.array([0.3, 0.1]) for a in e.agents})
    return e


def good(env):
    return {a: np.array([0.5, -0.5], dtype=np.float32) for a in env.agents}


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (lambda a: a.pop("pursuer_1"), r"missing \['pursuer_1'\]"),
        (lambda a: a.update(pursuer_9=np.zeros(2)), r"unknown or extra \['pursuer_9'\]"),
        (lambda a: a.update(ghost=np.zeros(2)), "ghost"),
        (lambda a: a.update(pursuer_0=np.array([np.nan, 0.0])), "pursuer_0 must be finite"),
        (lambda a: a.update(evader_0=np.array([np.inf, 0.0])), "evader_0 must be finite"),
        (lambda a: a.update(pursuer_2=np.zeros(3)), r"pursuer_2 must have shape \(2,\)"),
        (lambda a: a.update(pursuer_2=np.zeros((1, 2))), r"shape \(1, 2\)"),
        (lambda a: a.update(pursuer_3="fast"), "pursuer_3"),
        (lambda a: a.update(pursuer_3=None), "pursuer_3"),
    ],
)
def test_bad_actions_raise_and_leave_state(env, change, match):
    before = _snapshot(env)
    acts = good(env)
    change(acts)
    with pytest.raises(ValueError, match=match):
        env.step(acts)
    assert _same(before, _snapshot(env))
    env.step(good(env))  # and the env still works
    assert env.view("pursuer_0").time > before[1]


def test_actions_not_a_dict(env):
    with pytest.raises(ValueError, match="dict"):
        env.step([np.zeros(2)] * 5)


def test_long_commands_are_scaled_onto_the_unit_disk():
    e = pursuit_env.parallel_env(scenario="open", n_pursuers=1, space_limit=None)
    e.reset(seed=0, options={"positions": [[0.0, 0.0], [10.0, 10.0]]})
    e.step({"pursuer_0": np.array([30.0, 40.0]), "evader_0": np.zeros(2)})
    v = e.view("pursuer_0").velocity
    assert np.hypot(*v) == pytest.approx(0.3)
    np.testing.assert_allclose(v, [0.18, 0.24])


def test_step_after_episode_end():
    e = pursuit_env.parallel_env(scenario="open", max_time=0.48)
    e.reset(seed=0)
    e.step(good(e))
    e.step(good(e))
    assert e.agents == []
    with pytest.raises(RuntimeError, match="finished episode"):
        e.step({})


def test_unknown_agent_view(env):
    with pytest.raises(ValueError, match="unknown agent 'pursuer_7'"):
        env.view("pursuer_7")


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_pursuers": 0}, "n_pursuers must be an integer >= 1, got 0"),
        ({"n_pursuers": 2.5}, "n_pursuers"),
        ({"pursuer_radius": -0.1}, r"pursuer_radius must be finite and >= 0, got -0.1"),
        ({"evader_radius": -1}, "evader_radius"),
        ({"pursuer_radius": [0.3, 0.3]}, r"n_pursuers=4 values, got 2"),
        ({"pursuer_radius": [0.3, 0.3, -0.3, 0.3]}, r"pursuer_radius\[2\]"),
        ({"pursuer_speed": 0}, "pursuer_speed must be finite and > 0, got 0"),
        ({"evader_speed": math.nan}, "evader_speed"),
        ({"dt": -0.24}, "dt"),
        ({"max_time": 0}, "max_time"),
        ({"capture_radius": -1}, "capture_radius"),
        ({"dynamics": "quadruple"}, "dynamics must be one of"),
        ({"init": "surrounded"}, "init must be one of"),
        ({"init": "encircled", "n_pursuers": 2}, "n_pursuers >= 3"),
        ({"space_limit": (0, 0, -1, 5)}, "space_limit must have x_min < x_max"),
        ({"space_limit": "big"}, "space_limit"),
        ({"scenario": "moon"}, r"scenario='moon' is neither a built-in scenario"),
        ({"scenario": "/no/such/file.toml"}, "cannot read the file"),
        ({"render_mode": "ascii"}, "render_mode"),
        ({"evader_policy": "teleport"}, "unknown policy 'teleport'"),
        ({"evader_policy": 42}, "evader_policy must be"),
        ({"physics_substeps": 0}, "physics_substeps"),
        ({"max_cycles": 0}, "max_cycles"),
    ],
)
def test_invalid_configuration(kwargs, match):
    with pytest.raises(ValueError, match=match):
        pursuit_env.parallel_env(**kwargs)


def test_unknown_keyword_lists_valid_ones():
    with pytest.raises(TypeError, match=r"unknown keyword argument\(s\) \['n_pursers'\]"):
        pursuit_env.parallel_env(n_pursers=4)


def test_non_convex_polygon_as_one_obstacle():
    notch = [[0, 0], [4, 0], [4, 4], [2, 1], [0, 4]]
    with pytest.raises(ValueError, match=r"is not convex; give a non-convex obstacle as several"):
        scene(obstacles=[notch])


def test_spawn_box_without_free_configuration():
    sc = scene(obstacles=[box(-1, -1, 6, 6)], spawn_box=[0, 0, 5, 5])
    with pytest.raises(ValueError, match=r"spawn box .* found no collision-free configuration"):
        pursuit_env.parallel_env(scenario=sc).reset(seed=0)
    tiny = scene(spawn_box=[0, 0, 1.5, 1.5])
    with pytest.raises(ValueError, match="no collision-free configuration"):
        pursuit_env.parallel_env(scenario=tiny, n_pursuers=6).reset(seed=0)


@pytest.mark.parametrize(
    ("text", "suffix", "match"),
    [
        ("spawn_box = [0, 0, 20", ".toml", "not valid TOML"),
        ('{"obstacles": [', ".json", "not valid JSON"),
        ("spawn_box = [0, 0, 20, 20]\nwalls = 3", ".toml", r"unknown key\(s\) \['walls'\]"),
        ("[[obstacles]]\nname = 'x'", ".toml", "exactly one of 'vertices' or 'parts'"),
        ("[[obstacles]]\nvertices = [[0, 0], [1, 0]]", ".toml", "at least 3 vertices"),
        ("[[moving_obstacles]]\nvertices = [[0,0],[1,0],[1,1]]\nspeed = 1", ".toml", "'path'"),
        ("spawn_box = [0, 0, 20]", ".toml", "spawn_box must be 4 finite numbers"),
        ("[defaults]\nwarp = 9", ".toml", r"unknown key\(s\) \['warp'\] in defaults"),
    ],
)
def test_unreadable_or_invalid_scenario_file(tmp_path, text, suffix, match):
    path = tmp_path / f"bad{suffix}"
    path.write_text(text)
    with pytest.raises(ValueError, match=match):
        pursuit_env.parallel_env(scenario=str(path))


def test_binary_garbage_scenario_file(tmp_path):
    path = tmp_path / "garbage.json"
    path.write_bytes(bytes(range(256)))
    with pytest.raises(ValueError, match=r"garbage\.json"):
        pursuit_env.parallel_env(scenario=str(path))


def test_faster_evader_warns():
    with pytest.warns(UserWarning, match="Theorem 1"):
        pursuit_env.parallel_env(evader_speed=0.3, pursuer_speed=0.3)


def test_bad_reset_positions():
    e = pursuit_env.parallel_env(scenario="open")
    with pytest.raises(ValueError, match=r"options\['positions'\] must be a finite \(5, 2\)"):
        e.reset(seed=0, options={"positions": np.zeros((4, 2))})


def test_scripted_evader_bad_output():
    class Broken:
        def reset(self, seed=None):
            pass

        def act(self, view):
            return np.array([np.nan, 1.0])

    e = pursuit_env.parallel_env(scenario="open", evader_policy=Broken())
    e.reset(seed=0)
    before = e.state().copy()
    with pytest.raises(ValueError, match=r"evader_policy .* returned"):
        e.step({a: np.zeros(2) for a in e.agents})
    assert np.array_equal(before, e.state())


def test_json_example_equals_toml_example():
    a = pursuit_env.load_scenario("examples/two_rooms.toml")
    b = pursuit_env.load_scenario("examples/two_rooms.json")
    assert json.dumps(a.defaults) == json.dumps(b.defaults)
    assert len(a.obstacles) == len(b.obstacles) == 2
    assert all(
        np.array_equal(p, q)
        for oa, ob in zip(a.obstacles, b.obstacles, strict=True)
        for p, q in zip(oa.parts, ob.parts, strict=True)
    )
