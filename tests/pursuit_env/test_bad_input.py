import json
import math
from pathlib import Path

import numpy as np
import pytest

import pursuit_env
from pursuit_env.scenarios import scenario_from_dict
from tests.conftest import box, scene


def _snapshot(env):
    return (env.state().copy(), env.view("pursuer_0").time, env.robot_state()[0])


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
        ({"max_cycles": 10**180}, r"max_cycles must be an integer <= 9007199254740992"),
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
    sc = scene(obstacles=[box(-1, -1, 6, 6)], spawn_box=[0, 0, 5, 5])  # all obstacle
    with pytest.raises(ValueError, match=r"n_pursuers=4 and n_evaders=1 are too many for random"):
        pursuit_env.parallel_env(scenario=sc)  # refused when made, before any draw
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


# ---------------------------------------------------------------- refusals, round 2
def _twin_states_equal(a, b):
    return np.array_equal(a.state(), b.state()) and np.array_equal(
        a.view("pursuer_0").positions, b.view("pursuer_0").positions
    )


def test_step_before_reset_is_a_clear_runtime_error():
    e = pursuit_env.parallel_env(scenario="open")
    with pytest.raises(RuntimeError, match=r"before reset\(\)"):
        e.step({a: np.zeros(2) for a in e.possible_agents})


def test_aec_bad_action_is_refused_at_its_own_turn_and_nothing_is_buffered():
    bad, twin = pursuit_env.env(scenario="dense"), pursuit_env.env(scenario="dense")
    for e in (bad, twin):
        e.reset(seed=0)
    assert bad.agent_selection == "pursuer_0"
    with pytest.raises(ValueError, match="action of pursuer_0 must be finite"):
        bad.step(np.array([np.nan, 0.0]))
    assert bad.agent_selection == "pursuer_0"  # the turn stays; a valid action may follow
    rng = np.random.default_rng(0)
    for _ in range(3 * len(bad.agents)):  # three full cycles of valid actions
        act = rng.uniform(-1, 1, 2)
        for e in (bad, twin):
            e.step(act)
    assert bad.agent_selection == twin.agent_selection
    np.testing.assert_array_equal(bad.state(), twin.state())
    for agent in bad.agents:
        np.testing.assert_array_equal(bad.observe(agent), twin.observe(agent))


@pytest.mark.parametrize("bad", [[np.inf, 0], "fast", None, [0.1, 0.2, 0.3], [True, False]])
def test_aec_refuses_at_the_last_agent_too(bad):
    e = pursuit_env.env(scenario="open")
    e.reset(seed=0)
    for _ in range(len(e.agents) - 1):
        e.step(np.zeros(2))
    last = e.agent_selection
    with pytest.raises(ValueError, match=f"action of {last}"):
        e.step(bad)
    e.step(np.zeros(2))  # the retry with a valid action completes the cycle
    assert e.agent_selection == "pursuer_0"


def test_huge_finite_actions_are_scaled_not_zeroed():
    a, b = (pursuit_env.parallel_env(scenario="open") for _ in range(2))
    a.reset(seed=0)
    b.reset(seed=0)
    huge = {x: np.array([-1.7e308, 1.7e308]) for x in a.agents}
    a.step(huge)
    b.step({x: np.array([-1.0, 1.0]) for x in b.agents})
    assert _twin_states_equal(a, b)
    assert np.hypot(*a.view("pursuer_0").velocity) == pytest.approx(0.3)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"dt": "0.3"}, r"dt must be a number, got '0.3'"),
        ({"spawn_clearance": "5"}, "spawn_clearance must be a number"),
        ({"pursuer_radius": True}, "pursuer_radius must be a number, got True"),
        ({"evader_radius": np.bool_(True)}, "evader_radius must be a number"),
        ({"space_limit": "1234"}, "space_limit must be"),
        ({"space_limit": (100, 100, 100.001, 100.001)}, "does not overlap the evader's spawn"),
        ({"pursuer_speed": 1e308}, r"pursuer_speed must be <= 10000"),
        ({"dt": 1e308}, "dt must be <= 10000"),
        ({"max_time": 1e300}, "max_time must be <="),
        ({"pursuer_radius": 1e300}, "pursuer_radius must be <="),
        ({"space_limit": (0, 0, 1e300, 1e300)}, r"space_limit\[2\] must be within"),
        ({"reward_capture": 1e300}, "reward_capture must be within"),
        ({"reward_capture": "10"}, "reward_capture must be a number"),
        ({"n_pursuers": 10**6}, r"n_pursuers=1000000 .* more than"),
        ({"n_pursuers": 10**180}, r"more than MAX_PURSUERS"),
        ({"n_pursuers": np.float64(3.0)}, "n_pursuers must be an integer"),
        ({"evader_policy_kwargs": ["hold", 1]}, "evader_policy_kwargs must be None or a dict"),
        ({"physics_substeps": 10**6}, "physics_substeps must be an integer <="),
    ],
)
def test_inputs_accepted_before_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        pursuit_env.parallel_env(**kwargs)


@pytest.mark.parametrize(
    ("value", "twin"),
    [(np.float32(1.0), 1.0), (np.int64(3), 3), (np.float64(0.5), 0.5), (2, 2.0)],
)
def test_numpy_scalars_for_reward_weights_behave_as_floats(value, twin):
    envs = [
        pursuit_env.parallel_env(scenario="dense", reward_progress=v, reward_capture=v)
        for v in (value, twin)
    ]
    rewards = []
    for e in envs:
        e.reset(seed=1)
        _, rew, *_ = e.step({a: np.array([0.5, 0.5]) for a in e.agents})
        rewards.append(rew)
    assert rewards[0] == rewards[1]


def _scene_file(tmp_path, text, suffix=".toml", bom=False, name="scene"):
    path = tmp_path / f"{name}{suffix}"
    path.write_bytes((b"\xef\xbb\xbf" if bom else b"") + text.encode())
    return str(path)


SCENE_TOML = """spawn_box = [0, 0, 20, 20]
[[obstacles]]
name = "block"
vertices = [[5, 5], [7, 5], [7, 7], [5, 7]]
"""


@pytest.mark.parametrize("suffix", [".toml", ".json"])
def test_byte_order_mark_before_a_valid_file_is_fine(tmp_path, suffix):
    data = {"spawn_box": [0, 0, 20, 20], "obstacles": [{"vertices": box(5, 5, 7, 7)}]}
    text = SCENE_TOML if suffix == ".toml" else json.dumps(data)
    with_bom = pursuit_env.load_scenario(_scene_file(tmp_path, text, suffix, True, "a"))
    plain = pursuit_env.load_scenario(_scene_file(tmp_path, text, suffix, False, "b"))
    assert with_bom.spawn_box == plain.spawn_box
    assert np.array_equal(with_bom.obstacles[0].parts[0], plain.obstacles[0].parts[0])


def test_tiny_square_is_convex():
    sc = scene(obstacles=[box(3, 3, 3 + 1e-5, 3 + 1e-5)])
    assert sc.obstacles[0].parts[0].shape == (4, 2)
    env = pursuit_env.parallel_env(scenario=sc)
    env.reset(seed=0)


def test_spawn_box_smaller_than_a_body_is_refused(tmp_path):
    path = _scene_file(tmp_path, "spawn_box = [0, 0, 20, 0.25]")
    with pytest.raises(ValueError, match=rf"scenario file '{path}': spawn_box=.* too small"):
        pursuit_env.parallel_env(scenario=path)


@pytest.mark.parametrize("suffix", [".toml", ".json"])
@pytest.mark.parametrize(
    ("key", "box"),
    [
        ("spawn_box", [0, 0, 0.1, 0.1]),
        ("pursuer_spawn", [0, 0, 0.5, 20]),
        ("evader_spawn", [10, 0, 20, 0.59]),
    ],
)
def test_every_spawn_box_smaller_than_a_body_is_refused(tmp_path, suffix, key, box):
    """The same rule for each box, even a spawn_box no team starts in."""
    data = {
        "spawn_box": [0, 0, 20, 20],
        "pursuer_spawn": [0, 0, 10, 20],
        "evader_spawn": [10, 0, 20, 20],
        "space_limit": [-20, -20, 40, 40],
        key: box,
    }
    if suffix == ".json":
        text = json.dumps(data)
    else:
        text = "\n".join(f"{k} = {v}" for k, v in data.items())
    path = _scene_file(tmp_path, text, suffix)
    with pytest.raises(ValueError, match=rf"scenario file '{path}': {key}=.* too small for"):
        pursuit_env.parallel_env(scenario=path)
    data[key] = [box[0], box[1], box[0] + 0.7, box[1] + 20]  # a body fits: accepted
    text = (
        json.dumps(data) if suffix == ".json" else "\n".join(f"{k} = {v}" for k, v in data.items())
    )
    Path(path).write_text(text)
    pursuit_env.parallel_env(scenario=path, n_pursuers=1)


def test_a_file_without_spawn_box_uses_the_documented_default(tmp_path):
    path = _scene_file(tmp_path, 'name = "no_box"\ndescription = "nothing but a name"')
    sc = pursuit_env.load_scenario(path)
    assert sc.spawn_box == (0.0, 0.0, 20.0, 20.0)
    doc = (Path(__file__).resolve().parents[2] / "docs" / "environment.md").read_text()
    assert "default `[0, 0, 20, 20]`" in doc


def test_empty_scenario_file_is_refused(tmp_path):
    path = _scene_file(tmp_path, "", ".toml")
    with pytest.raises(ValueError, match=rf"scenario file '{path}' is empty"):
        pursuit_env.load_scenario(path)


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ('[[obstacles]]\nvertices = "square"', r"obstacles\[0\]\.vertices"),
        (
            "[[obstacles]]\nvertices = [[0, 0], [1, 0], [1, true]]",
            r"obstacles\[0\]\.vertices\[2\]\[1\]",
        ),
        (
            '[[obstacles]]\nvertices = [[0, 0], [1, 0], ["1", 1]]',
            r"obstacles\[0\]\.vertices\[2\]\[0\]",
        ),
        ("[[obstacles]]\nparts = 3", r"obstacles\[0\]\.parts"),
        ("[[obstacles]]\nparts = [[[0, 0], [1, 0]]]", r"obstacles\[0\]\.parts\[0\]"),
        ("obstacles = 3", "obstacles must be a list"),
        ("obstacles = [3]", r"obstacles\[0\] must be a table"),
        ("name = 3\nspawn_box = [0, 0, 20, 20]", "name must be a string"),
        ('spawn_box = [0, 0, 20, "20"]', r"spawn_box\[3\] must be a number"),
        ("spawn_box = [0, 0, 20, nan]", r"spawn_box\[3\] must be finite"),
        ("space_limit = 5", "space_limit must be"),
        (
            '[[moving_obstacles]]\nvertices = [[0,0],[1,0],[1,1]]\npath = [1, 0]\nspeed = "fast"',
            r"moving_obstacles\[0\]\.speed must be a number",
        ),
        (
            "[[moving_obstacles]]\nvertices = [[0,0],[1,0],[1,1]]\npath = [1]\nspeed = 1",
            r"moving_obstacles\[0\]\.path must be",
        ),
        (
            "[[moving_obstacles]]\nvertices = [[0,0],[1,0],[1,1]]\npath = [1, 0]\nspeed = 1\n"
            "phase = 2",
            r"moving_obstacles\[0\]\.phase must be in",
        ),
        ("defaults = 3", "defaults must be a table"),
    ],
)
def test_scenario_file_errors_name_the_file_and_the_key(tmp_path, text, key):
    path = _scene_file(tmp_path, text)
    with pytest.raises(ValueError, match=rf"scenario file '{path}'.*{key}"):
        pursuit_env.parallel_env(scenario=path)


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("[defaults]\ndt = '0.1'", "defaults.dt must be a number"),
        ("[defaults]\npursuer_speed = -1", "defaults.pursuer_speed must be finite and > 0"),
        ("[defaults]\nn_pursuers = 2.5", "defaults.n_pursuers must be an integer"),
        ("[defaults]\ndynamics = 'quad'", "defaults.dynamics must be one of"),
        ("[defaults]\nwarp = 9", r"unknown key\(s\) \['warp'\] in defaults"),
    ],
)
def test_scenario_defaults_errors_name_the_file_and_the_key(tmp_path, text, key):
    path = _scene_file(tmp_path, "spawn_box = [0, 0, 20, 20]\n" + text)
    with pytest.raises(ValueError, match=rf"scenario file '{path}'.*{key}"):
        pursuit_env.parallel_env(scenario=path)


@pytest.mark.parametrize(
    ("positions", "match"),
    [
        (
            [[6.0, 6.0], [0, 10], [10, 10]],
            r"pursuer_0 at \[6.0, 6.0\] is inside obstacle '.*\(b\)'",
        ),
        ([[0, 0], [4.9, 6], [10, 10]], r"pursuer_1 at .* is inside obstacle .*\(0.2 m deep"),
        ([[0, 0], [0.25, 0.0], [10, 10]], "pursuer_0 at .* and pursuer_1 at .* on top of each"),
        ([[0, 0], [3, 0], [3.1, 0.1]], "pursuer_1 at .* and evader_0 at .* on top of each other"),
        ([[0, 0], [3, 0], [100, 100]], "evader_0 at .* outside the space_limit"),
        ([[0, 0], [3, 0], [1e300, 0]], "evader_0 at .* beyond"),
    ],
)
def test_reset_positions_refused_naming_the_robot(positions, match):
    sc = scenario_from_dict(
        {"obstacles": [{"name": "b", "vertices": box(5, 5, 7, 7)}], "spawn_box": [-20, -20, 20, 20]}
    )
    e = pursuit_env.parallel_env(scenario=sc, n_pursuers=2)
    e.reset(seed=0)
    before, rng = e.state().copy(), e.np_random.bit_generator.state
    with pytest.raises(ValueError, match=match):
        e.reset(seed=5, options={"positions": positions})
    assert np.array_equal(before, e.state())  # the episode in progress is untouched
    assert e.np_random.bit_generator.state == rng  # and so is the random generator


@pytest.mark.parametrize(
    ("name", "params", "match"),
    [
        ("becbvc", {"margin": 1e6}, r"margin must be in \[0, 1\] m"),
        ("becbvc", {"margin": math.nan}, "margin must be a finite number"),
        ("becbvc", {"grid": "0.4"}, "grid must be a number"),
        ("becbvc", {"record_trace": "yes"}, "record_trace must be True or False"),
        ("becbvc-mpc", {"w_jerk": -1}, r"w_jerk must be in \(0, 1e\+06\]"),
        ("becbvc-mpc", {"w_goal": -1}, "w_goal must be in"),
        ("becbvc-mpc", {"n_ctrl": 8.5}, "n_ctrl must be an integer"),
        ("becbvc-mpc", {"span_steps": 0}, "span_steps must be an integer in"),
        ("oavc", {"margin": -0.1}, "margin must be in"),
        ("oavc", {"sigma": True}, "sigma must be a number"),
        ("random", {"hold": math.inf}, "hold must be a finite number"),
        ("pfp", {"kappa": 400}, r"kappa must be in \[0, 10\]"),
        ("am", {"edge_tol": "tiny"}, "edge_tol must be a number"),
        ("sh", {"slow_evader": 3}, "slow_evader must be one of"),
    ],
)
def test_policy_parameters_are_checked(name, params, match):
    with pytest.raises(ValueError, match=match):
        pursuit_env.make_registered_policy(name, **params)


def test_shallow_overlap_at_reset_is_kept_and_counted_as_a_contact():
    sc = scene(obstacles=[box(5, 5, 7, 7)], spawn_box=[-20, -20, 20, 20])
    e = pursuit_env.parallel_env(scenario=sc, n_pursuers=2)
    e.reset(seed=0, options={"positions": [[4.75, 6.0], [0.0, 0.0], [10.0, 10.0]]})
    info = e.step({a: np.zeros(2) for a in e.agents})[4]["pursuer_0"]
    assert info["contacts_pursuer_obstacle"] == 1
    assert e.view("pursuer_0").position[0] < 4.75  # pushed out, to the side it came from


def test_refused_random_start_leaves_the_generator_alone():
    sc = scene(spawn_box=[0, 0, 20, 20], space_limit=[0, 0, 3, 3])
    with pytest.warns(UserWarning, match="does not contain the evader's spawn box"):
        e = pursuit_env.parallel_env(scenario=sc, n_pursuers=1)
    e.reset(seed=0, options={"positions": [[10.0, 10.0], [1.0, 1.0]]})
    rng = e.np_random.bit_generator.state
    refused = 0
    for _ in range(5):  # most random starts put the evader outside [0, 3]^2
        try:
            e.reset()
        except ValueError as exc:
            assert "outside scenario test: space_limit" in str(exc)
            assert e.np_random.bit_generator.state == rng
            refused += 1
        else:
            rng = e.np_random.bit_generator.state
    assert refused >= 1
