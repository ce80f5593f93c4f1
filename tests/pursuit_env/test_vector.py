"""The batched env: world k is parallel_env seeded S + k, autoreset, bad input."""

from __future__ import annotations

import numpy as np
import pytest

import pursuit_env
from pursuit_env import INFO_KEYS, Outcome
from tests.conftest import DYNAMICS, SCENARIOS

N = 3


def _actions(rng, agents, n=N):
    return {a: rng.uniform(-1.2, 1.2, (n, 2)).astype(np.float32) for a in agents}


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("dynamics", DYNAMICS)
@pytest.mark.parametrize("evader", [None, "gp"])
def test_world_k_is_parallel_env_seeded_s_plus_k(scenario, dynamics, evader):
    kw = {"scenario": scenario, "dynamics": dynamics, "max_cycles": 25}
    if evader:
        kw["evader_policy"] = evader
    venv = pursuit_env.vector_env(num_envs=N, **kw)
    singles = [pursuit_env.parallel_env(**kw) for _ in range(N)]
    obs, infos = venv.reset(seed=7)
    ref = [e.reset(seed=7 + k) for k, e in enumerate(singles)]
    for k, (o, i) in enumerate(ref):
        for a in venv.possible_agents:
            assert np.array_equal(obs[a][k], o[a])
        for key in INFO_KEYS:
            assert infos[key][k] == i[venv.possible_agents[0]][key]
    assert np.array_equal(venv.state(), np.stack([e.state() for e in singles]))
    rng = np.random.default_rng(0)
    for _ in range(25):  # max_cycles: the first episode, to its end
        acts = _actions(rng, venv.possible_agents)
        obs, rew, term, trunc, infos = venv.step(acts)
        for k, e in enumerate(singles):
            if not e.agents:
                continue
            o, r, te, tr, i = e.step({a: acts[a][k] for a in e.agents})
            for a in venv.possible_agents:
                row = infos["final_observation"][a][k] if not e.agents else obs[a][k]
                assert np.array_equal(row, o[a])
                assert rew[a][k] == np.float32(r[a])
                assert term[a][k] == te[a] and trunc[a][k] == tr[a]
            for key in INFO_KEYS:
                assert np.array_equal(infos[key][k], i[venv.possible_agents[0]][key])
    assert all(not e.agents for e in singles)  # every first episode was compared to its end


def test_autoreset_same_step_and_reproducible():
    kw = {"scenario": "two_obstacles", "evader_policy": "random", "max_cycles": 4}
    venv = pursuit_env.vector_env(num_envs=2, **kw)
    obs, _ = venv.reset(seed=3)
    zeros = {a: np.zeros((2, 2)) for a in venv.possible_agents}
    for _ in range(3):
        obs, *_ = venv.step(zeros)
    obs, _, term, trunc, infos = venv.step(zeros)
    assert trunc["pursuer_0"].all() and not term["pursuer_0"].any()
    assert (infos["outcome"] == Outcome.TIMEOUT).all()  # the final step's infos
    assert (venv.reset_infos["outcome"] == Outcome.RUNNING).all()
    assert (venv.reset_infos["time"] == 0).all()
    single = pursuit_env.parallel_env(**kw)
    single.reset(seed=3 + 1)  # world 1
    for _ in range(4):
        last, *_ = single.step(dict.fromkeys(single.agents, np.zeros(2)))
    first, _ = single.reset()  # the world's own stream seeds the next episode
    for a in venv.possible_agents:
        assert np.array_equal(infos["final_observation"][a][1], last[a])
        assert np.array_equal(obs[a][1], first[a])
        assert not np.array_equal(obs[a][1], last[a])
    # the next episode's seed comes from each world's own stream: a twin run agrees
    twin = pursuit_env.vector_env(num_envs=2, **kw)
    twin.reset(seed=3)
    for _ in range(4):
        o2, *_ = twin.step(zeros)
    assert all(np.array_equal(o2[a], obs[a]) for a in venv.possible_agents)


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (lambda acts: acts.pop("pursuer_1"), "missing"),
        (lambda acts: acts.update(ghost=np.zeros((N, 2))), "extra"),
        (lambda acts: acts.update(pursuer_0=np.zeros((N + 1, 2))), "shape"),
        (lambda acts: acts.update(pursuer_0=np.zeros((N, 3))), "shape"),
        (lambda acts: acts["pursuer_2"].__setitem__((1, 0), np.nan), r"world 1"),
        (lambda acts: acts["pursuer_0"].__setitem__((2, 1), np.inf), r"world 2"),
        (lambda acts: acts.update(pursuer_0="left"), "real numbers"),
    ],
)
def test_bad_actions_raise_and_no_world_moves(change, match):
    venv = pursuit_env.vector_env(num_envs=N, scenario="dense", evader_policy="gp")
    venv.reset(seed=0)
    before = venv.state().copy()
    acts = {a: np.zeros((N, 2)) for a in venv.possible_agents}
    change(acts)
    with pytest.raises(ValueError, match=match):
        venv.step(acts)
    assert np.array_equal(venv.state(), before)
    venv.step({a: np.zeros((N, 2)) for a in venv.possible_agents})  # still usable


def test_bad_construction_and_order_of_calls():
    with pytest.raises(ValueError, match="num_envs"):
        pursuit_env.vector_env(num_envs=0)
    with pytest.raises(TypeError, match="num_envs"):
        pursuit_env.vector_env(num_envs=2.5)
    with pytest.raises(TypeError):
        pursuit_env.vector_env(num_envs=2, no_such_keyword=1)
    venv = pursuit_env.vector_env(num_envs=2)
    with pytest.raises(RuntimeError, match="reset"):
        venv.step({a: np.zeros((2, 2)) for a in venv.possible_agents})
    with pytest.raises(ValueError, match="seed"):
        venv.reset(seed=-1)
    with pytest.raises(ValueError, match="unknown agent"):
        venv.observation_space("pursuer_9")


def test_spaces_are_the_single_world_ones_and_render_one_world():
    venv = pursuit_env.vector_env(num_envs=2, scenario="arena", render_mode="rgb_array")
    single = pursuit_env.parallel_env(scenario="arena")
    a = venv.possible_agents[0]
    assert venv.observation_space(a) == single.observation_space(a)
    assert venv.action_space(a) == single.action_space(a)
    venv.reset(seed=0)
    frame = venv.render(index=1)
    assert frame.ndim == 3 and frame.dtype == np.uint8
    with pytest.raises(ValueError, match="index"):
        venv.render(index=2)
    venv.close()


@pytest.mark.parametrize("kw", [
    {"pursuer_policy": "direct", "end_on_contact": True},  # the evader learns; a contact ends it
    {"evader_policy": "gp", "max_time": 3.0},  # the pursuers learn; the time limit cuts it
])  # fmt: skip
def test_one_world_reports_the_end_of_its_episode_before_the_autoreset(kw):
    """At N = 1 the final step's terminations and truncations are the single env's, not the
    cleared flags of the episode the autoreset started (a view of the record once did)."""
    kw = {"scenario": "two_obstacles", "n_pursuers": 3, "max_time": 12.0, **kw}
    venv = pursuit_env.vector_env(num_envs=1, **kw)
    env = pursuit_env.parallel_env(**kw)
    venv.reset(seed=1)
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    ended = False
    while not ended:
        act = {a: rng.uniform(-1, 1, (1, 2)).astype(np.float32) for a in venv.agents}
        _, rew, term, trunc, _ = venv.step(act)
        _, r, te, tr, _ = env.step({a: act[a][0] for a in env.possible_agents if a in act})
        for a in venv.agents:
            assert (term[a][0], trunc[a][0], rew[a][0]) == (te[a], tr[a], np.float32(r[a]))
        ended = not env.agents
    assert any(te.values()) or any(tr.values())
