"""Limited sensing, k-hop relay and localisation noise (pursuit_env.sensing)."""

import dataclasses
import math

import numpy as np
import pytest
import shapely

import pursuit_env
from agents import make_policy
from pursuit_env import EnvConfig
from pursuit_env.sensing import safe_sensing_range

R = 0.3  # the paper's radii [m]


def _env(positions, **kw):
    env = pursuit_env.parallel_env(**{"scenario": "open", "n_pursuers": 4, **kw})
    env.reset(seed=0, options={"positions": np.array(positions, dtype=float)})
    return env


def _truth(env):
    """Every robot's true position [m] (an evader's view is always full)."""
    return env.view("evader_0").positions


# ------------------------------------------------------------------ defaults
def test_defaults_are_full_exact_views():
    cfg = EnvConfig()
    assert (cfg.limited_views, cfg.comm_range, cfg.comm_hops, cfg.position_noise) == (
        False,
        0.0,
        1,
        0.0,
    )
    env = pursuit_env.parallel_env(scenario="dense")
    env.reset(seed=1)
    v = env.view("pursuer_0")
    assert v.agent_names == ("pursuer_0", "pursuer_1", "pursuer_2", "pursuer_3", "evader_0")
    assert len(v.obstacles) == len(env.params.scenario.static_parts())


def test_a_range_covering_everything_changes_nothing():
    """limited_views with a range beyond the world: the same episode, bit for bit."""

    def episode(**kw):
        env = pursuit_env.parallel_env(scenario="dense", evader_policy="mcp", **kw)
        env.reset(seed=4)
        pols = {a: make_policy("becbvc") for a in env.possible_agents}
        states = []
        for _ in range(60):
            if not env.agents:
                break
            env.step({a: pols[a].act(env.view(a)) for a in env.agents})
            states.append(env.state())
        return np.array(states)

    a, b = episode(), episode(limited_views=True, sensing_range=1e5)
    assert len(a) > 20 and np.array_equal(a, b)


# ------------------------------------------------------------------ sensing
def test_view_holds_only_the_robots_in_range():
    # pursuer_1's body edge 1.95 m from pursuer_0's centre (in), pursuer_2's 2.05 m (out)
    pos = [[10, 10], [12.25, 10], [10, 7.65], [16, 16], [10, 12.2]]
    env = _env(pos, limited_views=True, sensing_range=2.0)
    v = env.view("pursuer_0")
    assert v.agent_names == ("pursuer_0", "pursuer_1", "evader_0")
    assert v.index == 0 and v.n_pursuers == 2 and v.evader_index == 2
    np.testing.assert_array_equal(v.positions, np.array(pos, float)[[0, 1, 4]])
    np.testing.assert_array_equal(v.radii, [R, R, R])
    # pursuer_3 knows nobody but itself, and the evader where the team was told it starts
    v3 = env.view("pursuer_3")
    assert v3.agent_names == ("pursuer_3", "evader_0") and v3.index == 0
    # the evader's own view stays full
    assert len(env.view("evader_0").agent_names) == 5


def test_view_holds_only_the_obstacle_parts_in_range():
    env = pursuit_env.parallel_env(scenario="dense", limited_views=True, sensing_range=2.5)
    seen_some = seen_none = False
    for seed in range(6):
        env.reset(seed=seed)
        parts = env.view("evader_0").obstacles
        shapes = [shapely.Polygon(p) for p in parts]
        for a in ("pursuer_0", "pursuer_1", "pursuer_2", "pursuer_3"):
            v = env.view(a)
            p = shapely.Point(*v.position)
            want = [k for k, s in enumerate(shapes) if s.distance(p) <= 2.5]
            got = [next(k for k, q in enumerate(parts) if q is part) for part in v.obstacles]
            assert got == want
            assert v.obstacle_ids == tuple(env.view("evader_0").obstacle_ids[k] for k in want)
            seen_some |= bool(want)
            seen_none |= len(want) < len(parts)
    assert seen_some and seen_none


def test_moving_obstacles_in_range_only():
    env = pursuit_env.parallel_env(scenario="dynamic", limited_views=True, sensing_range=3.0)
    checked = 0
    for seed in range(4):
        env.reset(seed=seed)
        full = env.view("evader_0")
        for a in env.agents[:-1]:
            v = env.view(a)
            p = shapely.Point(*v.position)
            want = [
                k
                for k, m in enumerate(full.moving_obstacles)
                if shapely.Polygon(m).distance(p) <= 3
            ]
            assert len(v.moving_obstacles) == len(want) == len(v.moving_velocities)
            for m, k in zip(v.moving_obstacles, want, strict=True):
                np.testing.assert_array_equal(m, full.moving_obstacles[k])
            checked += len(want)
    assert checked > 0


def test_evader_kept_at_its_last_known_position():
    pos = [[2, 10], [5, 2], [8, 2], [11, 2], [5, 10]]  # evader 3 m from pursuer_0
    env = _env(pos, limited_views=True, sensing_range=4.0)
    still = dict.fromkeys(env.agents[:-1], np.zeros(2))
    env.step({**still, "evader_0": np.array([1.0, 0.0])})  # sensed: true position, velocity
    v = env.view("pursuer_0")
    np.testing.assert_array_equal(v.evader_position, _truth(env)[4])
    assert v.velocities[v.evader_index][0] > 0
    last = _truth(env)[4].copy()
    for _ in range(40):  # runs out of range (0.2 m/s, 0.24 s steps)
        env.step({**still, "evader_0": np.array([1.0, 0.0])})
    v = env.view("pursuer_0")
    assert math.dist(_truth(env)[4], v.position) - R > 4.0
    assert math.dist(v.evader_position, v.position) - R <= 4.0  # where it was last seen
    assert v.agent_names[-1] == "evader_0"
    np.testing.assert_array_equal(v.velocities[v.evader_index], [0.0, 0.0])
    assert not np.array_equal(v.evader_position, last)  # it was seen after the first step
    # pursuer_1 never saw it: the start position the team was told at reset
    np.testing.assert_array_equal(env.view("pursuer_1").evader_position, pos[4])


# ------------------------------------------------------------------ relay
@pytest.mark.parametrize("hops", [0, 1, 2, 3])
def test_relay_reaches_k_hops_and_not_k_plus_one(hops):
    # a chain 3 m apart; each pursuer senses nothing else (range 1 m), hears 3.5 m;
    # only pursuer_3 senses the evader
    pos = [[2, 10], [5, 10], [8, 10], [11, 10], [12.2, 10]]
    env = _env(pos, limited_views=True, sensing_range=1.0, comm_range=3.5, comm_hops=hops,
               capture_radius=0.2)  # fmt: skip
    still = dict.fromkeys(env.agents[:-1], np.zeros(2))
    env.step({**still, "evader_0": np.array([0.0, 1.0])})
    v = env.view("pursuer_0")
    assert v.agent_names[: v.n_pursuers] == tuple(f"pursuer_{j}" for j in range(min(hops, 3) + 1))
    np.testing.assert_array_equal(v.pursuer_positions, _truth(env)[: v.n_pursuers])
    if hops >= 3:  # pursuer_3's reading reached it
        np.testing.assert_array_equal(v.evader_position, _truth(env)[4])
    else:  # only the start position the team was told
        np.testing.assert_array_equal(v.evader_position, pos[4])
        np.testing.assert_array_equal(v.velocities[v.evader_index], [0.0, 0.0])


def test_relay_is_symmetric_along_the_chain():
    pos = [[2, 10], [5, 10], [8, 10], [11, 10], [12.2, 10]]
    env = _env(pos, limited_views=True, sensing_range=1.0, comm_range=3.5, capture_radius=0.2)
    assert env.view("pursuer_1").agent_names == ("pursuer_0", "pursuer_1", "pursuer_2", "evader_0")
    assert env.view("pursuer_1").index == 1
    assert env.view("pursuer_3").agent_names == ("pursuer_2", "pursuer_3", "evader_0")


# ------------------------------------------------------------------ noise
def _noisy_positions(seed, steps=5, **kw):
    env = pursuit_env.parallel_env(scenario="open", position_noise=0.05, **kw)
    env.reset(seed=seed)
    out = []
    for _ in range(steps):
        out.append([env.view(a).positions.copy() for a in env.agents[:-1]])
        env.step({a: np.array([0.3, 0.1]) for a in env.agents})
    return np.array(out), env


def test_noise_is_reproducible_for_a_seed_and_differs_for_another():
    a, _ = _noisy_positions(3)
    b, _ = _noisy_positions(3)
    c, _ = _noisy_positions(4)
    assert np.array_equal(a, b)
    assert not np.allclose(a[0], c[0])


def test_noise_statistics_and_exact_own_position():
    env = pursuit_env.parallel_env(scenario="open", position_noise=0.05)
    env.reset(seed=9)
    errs = []
    for _ in range(300):
        truth = _truth(env)
        for i, a in enumerate(env.agents[:-1]):
            v = env.view(a)
            np.testing.assert_array_equal(v.position, truth[i])  # its own: exact
            errs.append(np.delete(v.positions - truth, i, axis=0))
        env.step({a: np.zeros(2) for a in env.agents})
    e = np.concatenate(errs).reshape(-1)
    assert abs(e.mean()) < 0.003 and 0.047 < e.std() < 0.053


def test_noise_leaves_the_world_alone():
    """The noise generator is spawned, not drawn: starts and dynamics are unchanged."""
    fixed = {f"pursuer_{i}": np.array([0.5, -0.5]) for i in range(4)}
    fixed["evader_0"] = np.array([1.0, 0.0])
    states = []
    for kw in ({}, {"position_noise": 0.2}):
        env = pursuit_env.parallel_env(scenario="dense", **kw)
        env.reset(seed=5)
        env.reset()  # the next episode of the same generator
        for _ in range(10):
            if env.agents:
                env.step(fixed)
        states.append(env.state())
    assert np.array_equal(*states)


def test_each_episode_gets_its_own_noise():
    env = pursuit_env.parallel_env(scenario="open", position_noise=0.05)
    env.reset(seed=2, options={"positions": [[2, 2], [5, 5], [8, 8], [11, 11], [15, 2]]})
    first = env.view("pursuer_0").positions - _truth(env)
    env.reset(options={"positions": [[2, 2], [5, 5], [8, 8], [11, 11], [15, 2]]})
    assert not np.allclose(first, env.view("pursuer_0").positions - _truth(env))


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("limited_views", "yes"),
        ("limited_views", 1),
        ("comm_range", -1.0),
        ("comm_range", math.nan),
        ("comm_range", "3"),
        ("comm_hops", 1.5),
        ("comm_hops", -1),
        ("comm_hops", True),
        ("position_noise", -0.1),
        ("position_noise", math.inf),
        ("position_noise", None),
    ],
)
def test_bad_sensing_input_names_the_field(key, value):
    kw = {"limited_views": True} if key != "limited_views" else {}
    with pytest.raises(ValueError, match=key):
        pursuit_env.parallel_env(**kw, **{key: value})


def test_comm_without_limited_views_is_refused():
    with pytest.raises(ValueError, match=r"comm_range.*limited_views"):
        pursuit_env.parallel_env(comm_range=3.0)


def test_bound_margin_is_checked():
    params = pursuit_env.parallel_env().params
    for bad in (-1.0, math.nan, "0.1", True):
        with pytest.raises(ValueError, match="margin"):
            safe_sensing_range(params, margin=bad)


# ------------------------------------------------------------------ the safety bound
def test_bound_formula():
    p = pursuit_env.parallel_env().params  # r = 0.3, v_p = 0.3, v_e = 0.2, dt = 0.24
    assert safe_sensing_range(p) == pytest.approx(0.3 + 0.002 + (0.3 + 0.3) * 0.24)
    assert safe_sensing_range(p, margin=0.0) == pytest.approx(0.3 + 0.6 * 0.24)
    q = pursuit_env.parallel_env(
        n_pursuers=2, pursuer_radius=[0.3, 0.4], pursuer_speed=[0.3, 0.5]
    ).params
    assert safe_sensing_range(q) == pytest.approx(0.4 + 0.002 + 0.8 * 0.24)
    d = pursuit_env.parallel_env(scenario="dynamic").params
    vo = max(m.speed for m in d.scenario.moving_obstacles)
    r, v, dt = float(d.radius[0]), float(d.speed[0]), d.dt
    robots = r + 0.002 + (v + float(d.speed[1:].max())) * dt
    assert vo > 0 and safe_sensing_range(d) == pytest.approx(max(robots, r + 0.001 + (v + vo) * dt))


def _contacts(scenario, n, seed, sensing_range, max_time):
    """Pursuer contacts, least centre distances (pursuers, obstacles) of one episode."""
    env = pursuit_env.parallel_env(
        scenario=scenario, n_pursuers=n, evader_policy="mcp", max_time=max_time,
        limited_views=True, sensing_range=sensing_range,
    )  # fmt: skip
    _, infos = env.reset(seed=seed)
    pols = {a: make_policy("becbvc", record_trace=False) for a in env.possible_agents}
    info = infos["pursuer_0"]
    d_p, d_o = info["min_pursuer_distance"], info["min_obstacle_distance"]
    while env.agents:
        _, _, _, _, infos = env.step({a: pols[a].act(env.view(a)) for a in env.agents})
        info = infos["pursuer_0"]
        d_p, d_o = min(d_p, info["min_pursuer_distance"]), min(d_o, info["min_obstacle_distance"])
    return pursuit_env.pursuer_contacts(info), d_p, d_o


def _bound_trials(cases, max_time):
    at, below = [], []
    for scenario, n, seed in cases:
        bound = safe_sensing_range(pursuit_env.parallel_env(scenario=scenario, n_pursuers=n).params)
        c, d_p, d_o = _contacts(scenario, n, seed, bound, max_time)
        at.append((scenario, n, seed, c))
        assert c == 0, (scenario, n, seed, c)
        assert d_p >= 2 * R and d_o >= R, (scenario, n, seed, d_p, d_o)
        below.append(_contacts(scenario, n, seed, 0.05, max_time)[0])
    return at, below


def test_collision_free_at_the_bound_sample():
    """At R*: no contact; at 0.05 m (blind to the others) the same starts collide."""
    _, below = _bound_trials([("dense", 6, s) for s in range(3)], max_time=30.0)
    assert sum(below) > 0, below  # the harness sees contacts when there are some


@pytest.mark.full
def test_collision_free_at_the_bound_full():
    cases = [(sc, n, s) for sc in ("open", "dense") for n in (4, 6, 8) for s in range(15)]
    _, below = _bound_trials(cases, max_time=120.0)
    print(f"below the bound (0.05 m): {sum(below)} contacts in {sum(b > 0 for b in below)} "
          f"of {len(below)} episodes")  # fmt: skip
    assert sum(below) > 0


def test_limited_view_is_a_view():
    """A limited view is an AgentView whose arrays are read-only and consistent."""
    env = _env([[10, 10], [12.25, 10], [10, 7.65], [16, 16], [10, 12.2]], limited_views=True,
               sensing_range=2.0, position_noise=0.01)  # fmt: skip
    v = env.view("pursuer_0")
    assert isinstance(v, pursuit_env.AgentView)
    names = [f.name for f in dataclasses.fields(v)]
    for f in names:
        a = getattr(v, f)
        if isinstance(a, np.ndarray):
            assert not a.flags.writeable, f
            if a.ndim and f in ("positions", "velocities", "radii", "speed_limits"):
                assert len(a) == len(v.agent_names), f


def test_relayed_readings_carry_the_sensor_noise():
    """Relayed pursuers are exact (their own broadcast); the evader is pursuer_3's reading."""
    pos = [[2, 10], [5, 10], [8, 10], [11, 10], [12.2, 10]]
    env = _env(pos, limited_views=True, sensing_range=1.0, comm_range=3.5, comm_hops=3,
               capture_radius=0.2, position_noise=0.05)  # fmt: skip
    env.step({a: np.zeros(2) for a in env.agents})
    v0, v3 = env.view("pursuer_0"), env.view("pursuer_3")
    np.testing.assert_array_equal(v0.pursuer_positions, _truth(env)[:4])
    np.testing.assert_array_equal(v0.evader_position, v3.evader_position)
    assert not np.array_equal(v0.evader_position, _truth(env)[4])


def test_sweep_cli_writes_its_csv_figure_and_tables(tmp_path, capsys):
    from eval import sensing_sweep

    args = ["--scenarios", "dense", "--methods", "becbvc", "--seeds", "1", "--ranges", "6,inf",
            "--noises", "0.05", "--bound-ranges", "0.05,bound", "--bound-noises", "0.05", "--comm", "",
            "--quiet",
            "--out", str(tmp_path), "--figure", str(tmp_path / "fig.png")]  # fmt: skip
    assert sensing_sweep.main(args) == 0
    rows = (tmp_path / "sensing_trials.csv").read_text().splitlines()
    assert rows[0].split(",") == list(sensing_sweep.FIELDS) and len(rows) == 1 + 6
    assert (tmp_path / "fig.png").read_bytes()[:4] == b"\x89PNG"
    out = capsys.readouterr().out
    assert "safety bound R* [m]: dense 0.446" in out
    assert "| R [m] | dense becbvc | contacts (episodes with any) |" in out
    assert "\n| full | 100 / " in out and "\n| 0.446 | " in out and "\n| 0.05 | " in out
    again = tmp_path / "again.png"  # --replot: the same tables and figure from the CSV
    args2 = ["--replot", str(tmp_path / "sensing_trials.csv"), "--figure", str(again)]
    assert sensing_sweep.main(args2) == 0
    assert capsys.readouterr().out == out
    assert again.read_bytes() == (tmp_path / "fig.png").read_bytes()


def test_rollout_records_the_true_state_under_limited_views():
    """A pursuer's limited view is its knowledge; the episode's trajectory is the truth."""
    from agents import make_policy
    from eval.rollout import rollout

    env = pursuit_env.parallel_env(scenario="open", limited_views=True, sensing_range=1.0)
    pols = {
        a: make_policy("becbvc" if a.startswith("pursuer") else "gp") for a in env.possible_agents
    }
    ep = rollout(env, pols, seed=3)
    full = pursuit_env.parallel_env(scenario="open")
    full.reset(seed=3)
    start = full.robot_state()[0]
    assert ep.trajectory["positions"].shape[1:] == (env.params.n_agents, 2)
    assert np.array_equal(ep.trajectory["positions"][0], start)  # same seed: same start
    env.reset(seed=3)
    cut = env.view("pursuer_0")
    assert len(cut.agent_names) < env.params.n_agents  # the view does not hold everyone


def test_robot_state_keeps_an_evader_out_of_play_where_it_left_at_rest():
    with pytest.raises(RuntimeError, match="reset"):
        pursuit_env.parallel_env(scenario="open").robot_state()
    env = pursuit_env.parallel_env(scenario="open", n_evaders=2, evader_policy="random")
    env.reset(seed=0)
    n = env.n_pursuers
    for _ in range(4000):  # every pursuer runs at evader_0 until it leaves play
        env.step({a: env.view(a).evader_positions[0] - env.view(a).position for a in env.agents})
        names = env.view("pursuer_0").agent_names
        if not env.agents or "evader_0" not in names or "evader_1" not in names:
            break
    gone = [j for j in range(2) if f"evader_{j}" not in env.view("pursuer_0").agent_names]
    assert gone and env.agents, "one evader should have left play, the episode going on"
    row = n + gone[0]
    pos, vel, acc = env.robot_state()
    assert np.all(vel[row] == 0.0) and np.all(acc[row] == 0.0)
    env.step({a: np.zeros(2, np.float32) for a in env.agents})
    if env.agents:
        assert np.array_equal(env.robot_state()[0][row], pos[row])  # it stays where it left
