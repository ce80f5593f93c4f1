"""Several evaders (``n_evaders``): each captured or escaping on its own; m = 1 unchanged."""

from __future__ import annotations

import hashlib
import math
import warnings

import numpy as np
import pytest

import pursuit_env
from pursuit_env import EVADER_INFO_KEYS, INFO_KEYS, Outcome, encode, is_success
from pursuit_env.view import obs_size, other_order, presence_entry, robot_entry
from tests import golden

# ---------------------------------------------------------------- m = 1: today's env
# One-evader trajectories pinned by golden digests (tests/golden.py): every robot's
# position in every view, each agent's observation, reward, flags, the info values of
# the base keys, and state(), at reset and at every step.
_BASE_KEYS = (
    "capture_distance",
    "encirclement_distance",
    "min_obstacle_distance",
    "min_pursuer_distance",
    "encircled",
    "contacts_pursuer_obstacle",
    "contacts_pursuer_pursuer",
    "contacts_evader_obstacle",
    "contacts_pursuer_evader",
    "contacts",
    "time",
    "outcome",
    "encirclement_time",
)
_CASES = {
    "open_single": {"scenario": "open"},
    "dense_triple": {"scenario": "dense", "dynamics": "triple"},
    "corridor_double": {"scenario": "corridor", "dynamics": "double", "n_pursuers": 3},
    "dynamic": {"scenario": "dynamic"},
    "arena_shaped": {
        "scenario": "arena",
        "reward_own_progress": 0.5,
        "reward_clearance": 0.3,
        "reward_encirclement": 0.7,
    },
    "two_obstacles_random": {
        "scenario": "two_obstacles",
        "evader_policy": "random",
        "n_pursuers": 3,
    },
    "open_contact": {"scenario": "open", "end_on_contact": True, "n_pursuers": 6},
    "open_small_limit": {
        "scenario": "open",
        "space_limit": (0, 0, 20, 20),
        "evader_speed": 0.4,
        "n_pursuers": 2,
    },
    "encircled": {"scenario": "open", "init": "encircled", "capture_radius": 2.0},
}


def _trajectory_hash(kw: dict, seed: int, steps: int = 400) -> tuple[str, str]:
    """The hash of one seeded episode (drifting random actions) and its outcome."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = pursuit_env.parallel_env(**kw)
    h = hashlib.sha256()

    def feed(obs, rew, term, trunc, infos):
        for a in sorted(obs):
            h.update(a.encode())
            h.update(np.asarray(obs[a]).tobytes())
        for a in sorted(rew):
            h.update(np.float64(rew[a]).tobytes())
            h.update(bytes([term[a], trunc[a]]))
        for a in sorted(infos):
            h.update(np.array([infos[a][k] for k in _BASE_KEYS], dtype=np.float64).tobytes())
        h.update(env.state().tobytes())
        for a in env.possible_agents:
            h.update(env.view(a).positions.tobytes())

    obs, infos = env.reset(seed=seed)
    feed(obs, {}, {}, {}, infos)
    rng = np.random.default_rng(seed + 100)
    drift = {a: rng.uniform(-1, 1, 2) for a in env.possible_agents}
    n = 0
    while env.agents and n < steps:
        feed(*env.step({a: drift[a] + rng.uniform(-0.6, 0.6, 2) for a in env.agents}))
        n += 1
    h.update(env.outcome.encode())
    return h.hexdigest()[:16], env.outcome


@pytest.mark.parametrize("case", sorted(_CASES))
def test_one_evader_episodes_are_the_golden_ones(case):
    outcomes = set()
    for seed in range(4):
        got, outcome = _trajectory_hash(_CASES[case], seed)
        outcomes.add(outcome)
        golden.check(f"multi_evader/{case}/{seed}", got)
    if case == "open_small_limit":
        assert {"escaped", "captured"} <= outcomes
    if case == "open_contact":
        assert "collided" in outcomes


def test_explicit_one_evader_is_the_default_env():
    a = pursuit_env.parallel_env(scenario="dense")
    b = pursuit_env.parallel_env(scenario="dense", n_evaders=1)
    assert a.possible_agents == b.possible_agents and b.config.n_evaders == 1
    oa, _ = a.reset(seed=4)
    ob, _ = b.reset(seed=4)
    assert all(np.array_equal(oa[k], ob[k]) for k in oa)
    assert a.observation_space("pursuer_0").shape == (6 + 4 * 4 + 3 * 4,)


def test_one_evader_new_infos_follow_the_scalars():
    env = pursuit_env.parallel_env(scenario="open", n_pursuers=3, capture_radius=3.0)
    env.reset(seed=1, options={"positions": [[2, 2], [4, 2], [3, 4], [3, 8]]})
    while env.agents:
        *_, infos = env.step({a: [0.0, 1.0] if a != "evader_0" else [0, 0] for a in env.agents})
    info = infos["pursuer_0"]
    assert env.outcome == "captured" and is_success(info)
    assert info["evaders_captured"] == 1 and info["captured_fraction"] == 1.0
    assert info["evader_capture_time"].tolist() == [info["time"]]
    assert info["evader_capture_distance"].tolist() == [info["capture_distance"]]


# ---------------------------------------------------------------- several evaders
def _chaser(env):
    """Each pursuer runs at the nearest evader in its view; evaders stand still."""
    acts = {}
    for a in env.agents:
        v = env.view(a)
        if v.role == "evader":
            acts[a] = np.zeros(2)
            continue
        d = v.evader_positions - v.position
        k = int(np.argmin(np.hypot(d[:, 0], d[:, 1])))
        acts[a] = d[k] / max(float(np.hypot(*d[k])), 1e-9)
    return acts


def _env(**kw):
    base = {"scenario": "open", "n_pursuers": 3, "n_evaders": 2}
    return pursuit_env.parallel_env(**{**base, **kw})


def test_pettingzoo_api_tests_pass_for_two_evaders():
    from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

    parallel_api_test(_env(max_cycles=200, capture_radius=3.0), num_cycles=300)
    parallel_seed_test(lambda: _env(max_cycles=60))
    api_test(pursuit_env.env(scenario="open", n_pursuers=3, n_evaders=2, max_cycles=200))


def test_agents_and_spaces():
    env = _env(n_evaders=3)
    assert env.possible_agents == [
        "pursuer_0", "pursuer_1", "pursuer_2", "evader_0", "evader_1", "evader_2",
    ]  # fmt: skip
    r = 3 + 3 - 1
    assert env.observation_space("evader_2").shape == (6 + 4 * r + 3 * 4 + r,)
    assert obs_size(3, 4, 3) == 6 + 4 * r + 3 * 4 + r
    scripted = _env(n_evaders=3, evader_policy="random")
    assert scripted.possible_agents == ["pursuer_0", "pursuer_1", "pursuer_2"]


# positions: evader_0 next to pursuer_0 (captured at the first step), evader_1 far away
_CLOSE = [[2.0, 2.0], [10.0, 2.0], [18.0, 2.0], [3.2, 2.0], [10.0, 16.0]]


def test_capture_of_one_evader_removes_it_and_ends_only_its_agent():
    env = _env(max_time=60)
    obs, _ = env.reset(seed=0, options={"positions": _CLOSE})
    stay = dict.fromkeys(env.agents, np.zeros(2))
    obs, rew, term, trunc, infos = env.step(stay)
    assert set(obs) == set(term) == set(env.possible_agents)  # every agent of the step
    assert term == {**dict.fromkeys(env.possible_agents, False), "evader_0": True}
    assert not any(trunc.values()) and env.outcome == "running"
    assert env.agents == ["pursuer_0", "pursuer_1", "pursuer_2", "evader_1"]
    info = infos["pursuer_0"]
    assert info["evaders_captured"] == 1 and info["captured_fraction"] == 0.5
    assert info["outcome"] == Outcome.RUNNING
    assert info["evader_capture_time"][0] == pytest.approx(env.params.dt)
    assert math.isinf(info["evader_capture_time"][1])
    # rewards: the capture bonus for that evader, shared by the pursuers; minus it for it
    assert rew["pursuer_0"] > env.config.reward_capture - 1
    assert rew["pursuer_0"] == pytest.approx(-(rew["evader_0"] + rew["evader_1"]))
    assert rew["evader_0"] < -(env.config.reward_capture - 1)
    # gone from every later view, observation and the world
    for a in env.agents:
        v = env.view(a)
        assert "evader_0" not in v.agent_names and v.n_evaders == 1
        assert v.agent_names[v.index] == a
    o = obs_after = env.step(dict.fromkeys(env.agents, np.zeros(2)))[0]["pursuer_0"]
    n, k, m = 3, 4, 2
    assert o[presence_entry(n, k, m, 0)] == 0.0 and o[presence_entry(n, k, m, 1)] == 1.0
    e0 = robot_entry(0)  # a pursuer's first slot is evader_0
    assert not obs_after[e0 : e0 + 4].any()
    # pursuer_0 drives through where evader_0 was: no contact with it
    for _ in range(35):  # 0.072 m a step: past the old spot's far side (3.8 m)
        *_, infos = env.step({**dict.fromkeys(env.agents, np.zeros(2)), "pursuer_0": [1.0, 0]})
    assert infos["pursuer_0"]["contacts_pursuer_evader"] == 0
    assert env.view("pursuer_0").position[0] > 4.0


def test_escape_of_one_evader_and_the_episode_end():
    env = _env(space_limit=(0.0, 0.0, 20.0, 20.0), evader_speed=0.25, max_time=200)
    pos = [[2.0, 2.0], [10.0, 2.0], [18.0, 2.0], [3.2, 2.0], [10.0, 19.5]]
    env.reset(seed=0, options={"positions": pos})
    _, _, term, _, infos = env.step(dict.fromkeys(env.agents, np.zeros(2)))
    assert term["evader_0"] and env.agents[-1] == "evader_1"
    ended = None
    for _ in range(20):  # evader_1 runs north out of the limit
        _, rew, term, trunc, infos = env.step({**_chaser(env), "evader_1": [0.0, 1.0]})
        if not env.agents:
            ended = (term, trunc, rew)
            break
    assert ended is not None
    term, trunc, rew = ended
    info = infos["pursuer_0"]
    assert env.outcome == "escaped" and info["outcome"] == Outcome.ESCAPED
    assert (
        all(term.values())
        and not any(trunc.values())
        and set(term) == {*env.possible_agents[:3], "evader_1"}
    )
    assert info["evaders_captured"] == 1 and info["evaders_escaped"] == 1
    assert not is_success(info)
    assert rew["evader_1"] > 0  # the escape bonus


def test_every_evader_captured_is_a_success_and_capture_times_are_each_own():
    ok = 0
    for seed in range(4):
        env = _env(n_evaders=3, n_pursuers=4, max_time=200)
        env.reset(seed=seed)
        while env.agents:
            *_, infos = env.step(_chaser(env))
        info = infos["pursuer_0"]
        if env.outcome == "captured":
            ok += 1
            tc = info["evader_capture_time"]
            assert info["evaders_captured"] == 3 and np.isfinite(tc).all()
            assert tc.max() == info["time"]  # the episode ends at the last capture
            assert is_success(info) == (pursuit_env.pursuer_contacts(info) == 0)
            assert (info["evader_capture_distance"] <= env.params.capture_radius).all()
    assert ok >= 3


def test_timeout_truncates_the_agents_in_play():
    env = _env(max_time=2.4)
    env.reset(seed=0, options={"positions": _CLOSE})
    env.step(dict.fromkeys(env.agents, np.zeros(2)))
    for _ in range(20):
        if not env.agents:
            break
        _, _, term, trunc, infos = env.step(dict.fromkeys(env.agents, np.zeros(2)))
    assert env.outcome == "timeout" and all(trunc.values()) and not any(term.values())
    assert "evader_0" not in trunc and infos["pursuer_0"]["captured_fraction"] == 0.5


def test_infos_have_the_same_keys_at_reset_and_every_step():
    env = _env(n_evaders=3, max_time=40)
    for seed in range(2):
        _, infos = env.reset(seed=seed)
        seen = [infos]
        rng = np.random.default_rng(seed)
        while env.agents:
            acts = {a: rng.uniform(-1, 1, 2) for a in env.agents}
            *_, infos = env.step(acts)
            seen.append(infos)
        for infos in seen:
            for info in infos.values():
                assert tuple(info) == INFO_KEYS
                for k, v in info.items():
                    if k in EVADER_INFO_KEYS:
                        assert v.dtype == np.float64 and v.shape == (3,), k
                    else:
                        assert np.asarray(v).shape == () and np.asarray(v).dtype.kind in "if", k


def test_observations_are_encode_of_views_with_absent_robots_masked():
    env = _env(n_evaders=3, max_time=100)
    obs, _ = env.reset(seed=2)
    absent_seen = False
    while env.agents:
        for a in env.agents:
            enc = encode(env.view(a), n_pursuers=3, n_evaders=3)
            np.testing.assert_allclose(obs[a], enc, atol=1e-5)
            assert env.observation_space(a).contains(obs[a])
        obs, *_ = env.step(_chaser(env))
        if not env.agents:
            break
        present = [f"evader_{j}" in env.agents for j in range(3)]
        o = obs["pursuer_1"]
        flags = [o[presence_entry(3, 4, 3, j)] for j in range(3)]
        assert flags == [float(p) for p in present]  # a pursuer's slots 0..2: the evaders
        for j, p in enumerate(present):
            assert p or not o[robot_entry(j) : robot_entry(j) + 4].any()
            absent_seen |= not p
    assert absent_seen
    order = other_order(3, 3)
    assert order[0].tolist() == [3, 4, 5, 1, 2] and order[4].tolist() == [0, 1, 2, 3, 5]


@pytest.mark.parametrize("n", [1, 2, 3, 5, 12, 13, 20])
def test_per_evader_metrics_are_each_evaders_own_bit_for_bit(n):
    from pursuit_env.metrics import evader_step_metrics, step_metrics

    rng = np.random.default_rng(n)
    for t in range(60):
        m = int(rng.integers(1, 5))
        pos, rad = rng.uniform(0, 10, (n + m, 2)), rng.uniform(0.1, 0.5, n + m)
        pod = rng.uniform(0, 5, (n, 3)) if t % 2 else np.zeros((n, 0))
        k = int(rng.integers(1, m + 1))
        rows = sorted(rng.choice(np.arange(n, n + m), size=k, replace=False).tolist())
        out, dc, de = evader_step_metrics(pos, rad, n, rows, pod)
        refs = [
            step_metrics(np.vstack([pos[:n], pos[e : e + 1]]), np.append(rad[:n], rad[e]), pod)
            for e in rows
        ]
        assert dc.tolist() == [r["capture_distance"] for r in refs]
        assert de.tolist() == [r["encirclement_distance"] for r in refs]
        assert out["capture_distance"] == max(dc) and out["encircled"] == (max(de) <= 0)
        for key in ("min_obstacle_distance", "min_pursuer_distance"):
            assert out[key] == refs[0][key]


def test_state_masks_absent_evaders():
    env = _env()
    env.reset(seed=0, options={"positions": _CLOSE})
    s0 = env.state()
    assert s0.shape == env.state_space.shape == (6 * 5 + 1 + 2,)
    assert s0[-2:].tolist() == [1.0, 1.0]
    env.step(dict.fromkeys(env.agents, np.zeros(2)))
    s = env.state()
    assert s[-2:].tolist() == [0.0, 1.0] and not s[2 * 3 : 2 * 4].any()


def test_evader_evader_contact_has_its_own_key():
    env = _env(max_time=60)
    pos = [[2.0, 2.0], [10.0, 2.0], [18.0, 2.0], [8.0, 14.0], [12.0, 14.0]]
    env.reset(seed=0, options={"positions": pos})
    for _ in range(40):
        *_, infos = env.step(
            {**dict.fromkeys(env.agents, np.zeros(2)), "evader_0": [1, 0], "evader_1": [-1, 0]}
        )
    info = infos["pursuer_0"]
    assert info["contacts_evader_evader"] >= 1
    assert pursuit_env.pursuer_contacts(info) == 0
    assert info["contacts"] == sum(info[k] for k in INFO_KEYS if k.startswith("contacts_"))


def test_random_starts_keep_evaders_apart_and_encircled_means_all():
    env = _env(n_evaders=4, n_pursuers=5)
    p = env.params
    gap_ee = 2 * p.radius[-1] + p.config.spawn_clearance
    for seed in range(25):
        env.reset(seed=seed)
        e = np.array([env.view("evader_0").positions[5 + j] for j in range(4)])
        d = np.hypot(*(e[:, None] - e[None]).transpose(2, 0, 1))
        np.fill_diagonal(d, np.inf)
        assert d.min() >= gap_ee
        q = env.view("evader_0").positions[:5]
        pe = np.hypot(*(q[:, None] - e[None]).transpose(2, 0, 1))
        assert pe.min() >= p.radius[0] + p.radius[-1] + p.config.spawn_clearance + p.capture_radius
    enc = _env(n_evaders=2, n_pursuers=5, init="encircled")
    for seed in range(5):
        _, infos = enc.reset(seed=seed)
        assert (infos["pursuer_0"]["evader_encirclement_distance"] <= 0).all()
        assert infos["pursuer_0"]["encircled"] == 1


def test_scripted_evaders_one_policy_each_seeded_from_the_env():
    def run(seed):
        env = _env(n_evaders=3, evader_policy="random", max_cycles=30)
        env.reset(seed=seed)
        out = []
        while env.agents:
            env.step(dict.fromkeys(env.agents, np.zeros(2)))
            out.append(env.view("pursuer_0").positions.copy())
        return np.array(out)

    a, b, c = run(5), run(5), run(6)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    moves = a[-1, 3:] - a[0, 3:]
    assert len({tuple(np.round(x, 6)) for x in moves}) == 3  # each its own stream


@pytest.mark.parametrize("bad", [0, -1, 1.5, "2", True])
def test_bad_n_evaders_names_the_field(bad):
    with pytest.raises(ValueError, match="n_evaders"):
        _env(n_evaders=bad)


def test_an_evader_policy_object_is_copied_per_evader_or_refused():
    import threading

    class Still:
        def __init__(self):
            self.seeds = []

        def reset(self, seed=None):
            self.seeds.append(seed)

        def act(self, view):
            return np.zeros(2)

    pol = Still()
    env = _env(n_evaders=3, evader_policy=pol)
    env.reset(seed=0)
    assert len(pol.seeds) == 1  # evader_0's; the copies got their own seeds

    class Locked(Still):
        def __init__(self):
            super().__init__()
            self.lock = threading.Lock()

    with pytest.raises(ValueError, match=r"cannot be deep-copied for n_evaders=2"):
        _env(evader_policy=Locked())
    assert pursuit_env.parallel_env(scenario="open", evader_policy=Locked()).n_evaders == 1


def test_too_many_evaders_for_their_spawn_box_is_refused():
    with pytest.raises(ValueError, match=r"n_evaders=1000 cannot fit"):
        _env(n_evaders=1000)


def test_aec_form_ends_one_evader_and_goes_on():
    aec = pursuit_env.env(scenario="open", n_pursuers=3, n_evaders=2, max_time=60)
    aec.reset(seed=0, options={"positions": _CLOSE})
    for _ in range(len(aec.agents)):
        aec.step(np.zeros(2))
    assert aec.terminations["evader_0"] and not aec.terminations["evader_1"]
    aec.step(None)  # the ended agent's last turn
    assert "evader_0" not in aec.agents and "evader_1" in aec.agents


def test_bad_positions_name_the_shape_and_leave_the_episode_alone():
    env = _env()
    env.reset(seed=0, options={"positions": _CLOSE})
    before = env.view("pursuer_0").positions.copy()
    with pytest.raises(ValueError, match=r"\(5, 2\).*n_evaders=2"):
        env.reset(options={"positions": _CLOSE[:4]})
    with pytest.raises(ValueError, match="evader_1"):
        env.reset(options={"positions": [*_CLOSE[:4], [2.0, 2.1]]})
    assert np.array_equal(env.view("pursuer_0").positions, before)
    env.step(dict.fromkeys(env.agents, np.zeros(2)))  # the episode goes on


def test_scenario_file_sets_n_evaders(tmp_path):
    f = tmp_path / "two.toml"
    f.write_text("spawn_box = [0, 0, 20, 20]\n[defaults]\nn_pursuers = 3\nn_evaders = 2\n")
    env = pursuit_env.parallel_env(scenario=str(f))
    assert env.possible_agents[-2:] == ["evader_0", "evader_1"]
    assert pursuit_env.parallel_env(scenario=str(f), n_evaders=3).n_evaders == 3
    f.write_text("spawn_box = [0, 0, 20, 20]\n[defaults]\nn_evaders = 0\n")
    with pytest.raises(ValueError, match=r"defaults\.n_evaders"):
        pursuit_env.parallel_env(scenario=str(f))


def test_vector_env_with_two_evaders():
    kw = {"scenario": "open", "n_pursuers": 3, "n_evaders": 2, "capture_radius": 4.0}
    venv = pursuit_env.vector_env(4, max_time=30, **kw)
    obs, infos = venv.reset(seed=0)
    assert infos["evader_capture_time"].shape == (4, 2)
    refs = [_env(**kw, max_time=30) for _ in range(4)]
    for k, ref in enumerate(refs):
        ref.reset(seed=k)
    rng = np.random.default_rng(0)
    ended_alone = ends = 0
    for _ in range(130):
        acts = {a: rng.uniform(-1, 1, (4, 2)) for a in venv.possible_agents}
        for k, ref in enumerate(refs):  # pursuers chase while the reference runs
            for a, u in (_chaser(ref) if ref.agents else {}).items():
                if a.startswith("pursuer_"):
                    acts[a][k] = u
        obs, rew, term, _, infos = venv.step(acts)
        for k, ref in enumerate(refs):  # world k is the single env fed the same actions
            if not ref.agents:
                continue
            o, r, te, _, inf = ref.step({a: acts[a][k] for a in ref.agents})
            for a in o:
                assert rew[a][k] == np.float32(r[a]) and term[a][k] == te[a]
            if ref.agents:
                assert all(np.array_equal(obs[a][k], o[a]) for a in ref.agents)
                assert all(not obs[a][k].any() for a in venv.possible_agents if a not in o)
                ended_alone += any(a not in ref.agents for a in o)
            else:
                ends += 1
                assert all(np.array_equal(infos["final_observation"][a][k], o[a]) for a in o)
                assert np.array_equal(infos["final_state"][k], ref.state())
                assert infos["outcome"][k] == inf["pursuer_0"]["outcome"]
                assert np.array_equal(
                    infos["evader_capture_time"][k], inf["pursuer_0"]["evader_capture_time"]
                )
            for a in venv.possible_agents:
                assert venv.active[a][k] == (a in ref.agents or not ref.agents)
    assert ended_alone >= 1 and ends >= 1


# ---------------------------------------------------------------- eval
class NearestChaser:
    """A pursuer policy for these tests: full speed at the nearest evader in its view."""

    trace = None

    def reset(self, seed=None):
        del seed

    def act(self, view):
        d = view.evader_positions - view.position
        k = int(np.argmin(np.hypot(d[:, 0], d[:, 1])))
        return d[k] / max(float(np.hypot(*d[k])), 1e-9)


@pytest.fixture
def chaser_method(monkeypatch):
    """``test_chaser``: NearestChaser as a pursuit method of pursuit-eval (this process)."""
    import agents
    from eval import grid

    monkeypatch.setitem(
        agents.POLICIES, "test_chaser", "tests.pursuit_env.test_multi_evader:NearestChaser"
    )
    monkeypatch.setitem(grid.METHODS, "test_chaser", ("test_chaser", {}))
    return "test_chaser"


def _csv_rows(path):
    import csv

    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def test_rollout_capture_time_is_the_last_capture(chaser_method):
    from eval.grid import make_env, make_policies
    from eval.rollout import rollout

    spec = {"method": chaser_method, "evader": "random", "scenario": "open", "n_pursuers": 4,
            "init": "any", "seed": 3, "env": {"n_evaders": 3, "max_time": 200},
            "method_kwargs": {}, "evader_kwargs": {}}  # fmt: skip
    env = make_env(spec)
    ep = rollout(env, make_policies(spec, env), seed=3)
    assert ep.trajectory["positions"].shape == (ep.steps + 1, 7, 2)
    assert ep.n_evaders == 3 and ep.captured_fraction == ep.evaders_captured / 3
    ref = make_env(spec)  # the same episode, stepped by hand
    pols = make_policies(spec, ref)
    ref.reset(seed=3)
    for k, a in enumerate(ref.possible_agents):
        pols[a].reset(seed=3 * 1009 + k)
    while ref.agents:
        *_, infos = ref.step({a: pols[a].act(ref.view(a)) for a in ref.agents})
    info = infos["pursuer_0"]
    assert ep.outcome == "captured" and info["evaders_captured"] == 3
    assert ep.capture_time == info["evader_capture_time"].max() == info["time"]
    assert sorted(set(info["evader_capture_time"].tolist())) != [ep.capture_time]  # distinct


def test_eval_cli_evaders_count(tmp_path, capsys, chaser_method):
    from eval.cli import main
    from eval.grid import COLUMNS
    from eval.summary import SUMMARY_COLUMNS

    out = tmp_path / "run"
    args = ["--scenario", "open", "--pursuers", "3", "--methods", chaser_method, "--evaders",
            "random", "--evaders-count", "2", "--trials", "4", "--max-time", "60",
            "--capture-deadline", "30", "--no-figures", "--quiet", "--workers", "1"]  # fmt: skip
    assert main([*args, "--out", str(out)]) == 0
    assert "2 evaders (success: all captured)" in capsys.readouterr().out
    rows = _csv_rows(out / "trials.csv")
    assert list(rows[0]) == COLUMNS and len(rows) == 4
    for r in rows:
        assert r["n_evaders"] == "2"
        assert float(r["captured_fraction"]) == int(r["evaders_captured"]) / 2
        assert r["success"] == str(int(r["outcome"] == "captured" and r["collisions"] == "0"))
        assert (r["outcome"] == "captured") == (r["evaders_captured"] == "2")
    fracs = {r["captured_fraction"] for r in rows}
    assert len(fracs) >= 2  # some trials catch one of the two within 60 s
    (s,) = _csv_rows(out / "summary.csv")
    assert list(s) == SUMMARY_COLUMNS and s["n_evaders"] == "2"
    mean = np.mean([float(r["captured_fraction"]) for r in rows])
    assert float(s["captured_fraction_mean"]) == pytest.approx(mean, rel=1e-5)
    assert int(s["successes"]) == sum(r["success"] == "1" for r in rows)
    (d,) = _csv_rows(out / "deadline.csv")
    met = sum(r["success"] == "1" and float(r["capture_time"]) <= 30 for r in rows)
    assert int(d["met"]) == met
    with pytest.raises(SystemExit):
        main([*args, "--evaders-count", "0", "--out", str(tmp_path / "bad")])


def test_a_legacy_trials_file_is_read_as_one_evader_and_upgraded_on_resume(tmp_path):
    from eval.grid import COLUMNS, LEGACY_COLUMNS, Grid, read_trials, run_grid

    grid = Grid(methods=["direct"], evaders=["random"], trials=2, env={"max_time": 20})
    out = tmp_path / "run"
    rows = run_grid(grid, out, workers=1, progress=False)
    path = out / "trials.csv"
    lines = path.read_text().splitlines()
    k = len(LEGACY_COLUMNS)  # the file as the previous version wrote it, one trial done
    path.write_text("\n".join(",".join(x.split(",")[:k]) for x in lines[:2]) + "\n")
    (old,) = read_trials(path)
    assert old["n_evaders"] == "1"
    assert old["evaders_captured"] == str(int(old["outcome"] == "captured"))
    again = run_grid(grid, out, workers=1, progress=False, resume=True)
    assert path.read_text().splitlines()[0] == ",".join(COLUMNS)
    drop = ("wall_time",)
    assert [{c: r[c] for c in COLUMNS if c not in drop} for r in again] == [
        {c: r[c] for c in COLUMNS if c not in drop} for r in rows
    ]


# ---------------------------------------------------------------- invariants, many episodes
def _check_episode(kw, seed):
    """Play one episode (nearest-evader chasers, drifting evaders); check the rules each step.

    Returns the outcome.
    """
    env = pursuit_env.parallel_env(**kw)
    n, m = env.n_pursuers, env.n_evaders
    rc = env.params.capture_radius
    obs, infos = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    drift = {a: rng.uniform(-1, 1, 2) for a in env.agents}  # evaders: a heading, noise
    ended: set[str] = set()
    counts = (0, 0)  # evaders captured, escaped so far
    while env.agents:
        live = list(env.agents)
        acts = _chaser(env)
        for a in acts:
            if a.startswith("evader_"):
                acts[a] = drift[a] + rng.uniform(-0.5, 0.5, 2)
        obs, rew, term, trunc, infos = env.step(acts)
        info = infos[live[0]]
        assert set(obs) == set(rew) == set(term) == set(trunc) == set(live)
        assert tuple(info) == INFO_KEYS
        tc, dc = info["evader_capture_time"], info["evader_capture_distance"]
        caught = np.isfinite(tc)
        assert info["evaders_captured"] == caught.sum()
        assert info["captured_fraction"] == caught.sum() / m
        assert (dc[caught] <= rc).all()  # a capture is d_c <= r_c at its step
        now = [a for a in live if a.startswith("evader_") and term[a]]
        by_capture = [a for a in now if tc[int(a.split("_")[1])] == info["time"]]
        assert info["evaders_captured"] - counts[0] == len(by_capture)
        assert info["evaders_escaped"] - counts[1] == len(now) - len(by_capture)
        counts = (info["evaders_captured"], info["evaders_escaped"])
        assert not set(now) & ended
        ended |= set(now)
        if env.agents:  # the episode goes on: exactly the ended evaders left
            assert set(live) - set(env.agents) == set(now)
            assert not any(trunc.values()) and info["outcome"] == Outcome.RUNNING
            for a in env.agents:
                v = env.view(a)
                assert not set(v.agent_names) & ended
                np.testing.assert_allclose(obs[a], encode(v, n, m), atol=1e-5)
                flags = obs[a][presence_entry(n, env.config.n_obstacle_obs, m, 0) :]
                assert flags.sum() == len(env.agents) - 1  # every other robot in play
            s = env.state()
            assert s[-m:].tolist() == [float(f"evader_{j}" in env.agents) for j in range(m)]
        elif env.outcome == "timeout":
            assert all(trunc[a] != term[a] for a in live) and not is_success(info)
            assert {a for a in live if term[a]} == set(now)
        else:
            assert all(term.values()) and not any(trunc.values())
            assert info["evaders_captured"] + info["evaders_escaped"] == m
            if env.outcome == "captured":
                assert caught.all() and info["time"] == tc.max()
                assert is_success(info) == (pursuit_env.pursuer_contacts(info) == 0)
            else:
                assert env.outcome == "escaped" and info["evaders_escaped"] >= 1
                assert not is_success(info)
    return env.outcome


_INVARIANT_KW = {"scenario": "open", "n_pursuers": 4, "space_limit": (-2.0, -2.0, 22.0, 22.0),
                 "evader_speed": 0.25, "max_time": 90}  # fmt: skip


def test_rules_hold_over_seeded_episodes():
    outcomes = [_check_episode({**_INVARIANT_KW, "n_evaders": 3}, seed) for seed in range(4)]
    assert {"captured", "escaped"} <= set(outcomes), outcomes


@pytest.mark.full
@pytest.mark.parametrize("m", [2, 3, 5])
@pytest.mark.parametrize("scenario", ["open", "dense", "two_obstacles"])
def test_rules_hold_over_many_episodes_full(m, scenario):
    kw = {**_INVARIANT_KW, "scenario": scenario, "n_evaders": m, "space_limit": "scenario"}
    outcomes = [_check_episode(kw, seed) for seed in range(30)]
    assert "captured" in outcomes, outcomes
