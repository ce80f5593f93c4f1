"""``pursuer_policy=``: scripted pursuers inside the env, only the evaders are agents.

Each form (``parallel_env``, the AEC form, ``vector_env``) is checked bit for bit against
driving the same pursuer policies by hand through a ``parallel_env`` whose pursuers are
agents: each policy reset with the seed the engine draws (the world's generator, after
the start, in pursuer order) and acting on ``env.view(agent)``.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import pursuit_env
from pursuit_env.registry import make_registered_policy

KW = {"scenario": "two_obstacles", "n_pursuers": 3, "max_time": 9.6}  # 40 steps at most


def _evader_moves(seed: int, steps: int = 80, m: int = 1) -> np.ndarray:
    """``(steps, m, 2)`` evader commands, the same for both envs."""
    return np.random.default_rng(seed).uniform(-1.0, 1.0, (steps, m, 2))


def _by_hand(kw: dict, make, seed: int, moves: np.ndarray) -> list[dict]:
    """One episode of ``parallel_env(**kw)`` with the pursuers driven by ``make()``'s policies."""
    env = pursuit_env.parallel_env(**kw)
    n, m = env.n_pursuers, env.n_evaders
    pols = make()
    obs, infos = env.reset(seed=seed)
    rng = env.np_random  # the engine draws the pursuers' seeds here, after the start
    for pol in pols:
        pol.reset(seed=int(rng.integers(2**31)))
    evaders = [f"evader_{j}" for j in range(m)]
    trace = [_frame(env, {a: obs[a] for a in evaders}, None, infos["evader_0"], None)]
    t = 0
    while env.agents:
        acts = {f"pursuer_{i}": pols[i].act(env.view(f"pursuer_{i}")) for i in range(n)}
        acts.update({a: moves[t, j] for j, a in enumerate(evaders) if a in env.agents})
        obs, rew, term, trunc, infos = env.step(acts)
        live = [a for a in evaders if a in rew]
        flags = {a: (term[a], trunc[a]) for a in live}
        trace.append(
            _frame(env, {a: obs[a] for a in live}, {a: rew[a] for a in live}, infos[live[0]], flags)
        )
        t += 1
    return trace


def _frame(env, obs, rew, info, flags) -> dict:
    pos, vel, acc = env.robot_state()
    return {"obs": obs, "rew": rew, "info": info, "flags": flags, "pos": pos, "vel": vel,
            "acc": acc, "state": env.state(),
            "agents": [a for a in env.agents if a.startswith("evader")]}  # fmt: skip


def _assert_info_equal(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k, v in a.items():
        assert np.array_equal(np.asarray(v), np.asarray(b[k])), k


def _assert_frames_equal(x: dict, y: dict, t: int) -> None:
    assert x["agents"] == y["agents"], t
    assert x["obs"].keys() == y["obs"].keys(), t
    for a in x["obs"]:
        assert np.array_equal(x["obs"][a], y["obs"][a]), (t, a)
    assert x["rew"] == y["rew"], t
    assert x["flags"] == y["flags"], t
    _assert_info_equal(x["info"], y["info"])
    for key in ("pos", "vel", "acc", "state"):
        assert np.array_equal(x[key], y[key]), (t, key)


def _makers(form: str):
    if form == "name":
        return "becbvc", lambda: [make_registered_policy("becbvc") for _ in range(3)]
    if form == "list":  # one policy per pursuer, three controllers

        def make():
            return [make_registered_policy(name) for name in ("sh", "am", "oavc")]

        return make(), make
    if form == "seeded":  # random commands from the seed each is reset with
        return [_Noisy() for _ in range(3)], lambda: [_Noisy() for _ in range(3)]
    if form == "object":  # one object: pursuer_0 is it, the others deep copies
        return make_registered_policy("sh"), lambda: [
            make_registered_policy("sh") for _ in range(3)
        ]
    raise AssertionError(form)


class _Noisy:
    """Random commands from the generator its ``reset`` seeds."""

    def __init__(self) -> None:
        self.rng = np.random.default_rng()

    def reset(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)

    def act(self, view) -> np.ndarray:
        return self.rng.uniform(-1.0, 1.0, 2)


@pytest.mark.parametrize("form", ["name", "list", "object", "seeded"])
def test_parallel_env_is_the_same_pursuers_driven_by_hand(form):
    spec, make = _makers(form)
    moves = _evader_moves(1)
    env = pursuit_env.parallel_env(**KW, pursuer_policy=spec)
    assert env.possible_agents == ["evader_0"]
    assert list(env.observation_spaces) == list(env.action_spaces) == ["evader_0"]
    hand = _by_hand(KW, make, 7, moves)
    obs, infos = env.reset(seed=7)
    got = [_frame(env, obs, None, infos["evader_0"], None)]
    t = 0
    while env.agents:
        obs, rew, term, trunc, infos = env.step({"evader_0": moves[t, 0]})
        got.append(_frame(env, obs, rew, infos["evader_0"], {"evader_0": (term["evader_0"],
                                                                          trunc["evader_0"])}))  # fmt: skip
        t += 1
    assert len(got) == len(hand) > 5
    for t, (x, y) in enumerate(zip(got, hand, strict=True)):
        _assert_frames_equal(x, y, t)


def test_several_evaders_are_the_agents_and_leave_when_caught():
    kw = {"scenario": "open", "n_pursuers": 4, "n_evaders": 2, "max_time": 24.0}
    moves = _evader_moves(3, 120, 2) * 0.2  # slow evaders: some are caught
    hand = _by_hand(kw, lambda: [make_registered_policy("sh") for _ in range(4)], 2, moves)
    env = pursuit_env.parallel_env(**kw, pursuer_policy="sh")
    assert env.possible_agents == ["evader_0", "evader_1"]
    obs, infos = env.reset(seed=2)
    got = [_frame(env, obs, None, infos["evader_0"], None)]
    t = 0
    while env.agents:
        live = list(env.agents)
        obs, rew, term, trunc, infos = env.step({a: moves[t, int(a[-1])] for a in live})
        flags = {a: (term[a], trunc[a]) for a in live}
        got.append(_frame(env, obs, rew, infos[live[0]], flags))
        t += 1
    assert len(got) == len(hand)
    for t, (x, y) in enumerate(zip(got, hand, strict=True)):
        _assert_frames_equal(x, y, t)


def test_aec_form_is_the_same_pursuers_driven_by_hand():
    moves = _evader_moves(4)
    hand = _by_hand(KW, lambda: [make_registered_policy("becbvc") for _ in range(3)], 11, moves)
    env = pursuit_env.env(**KW, pursuer_policy="becbvc")
    env.reset(seed=11)
    assert env.possible_agents == ["evader_0"]
    t = 0
    for agent in env.agent_iter():
        obs, rew, term, trunc, info = env.last()
        assert agent == "evader_0"
        assert np.array_equal(obs, hand[t]["obs"]["evader_0"]), t
        if t:
            assert rew == hand[t]["rew"]["evader_0"], t
            assert (term, trunc) == hand[t]["flags"]["evader_0"], t
        _assert_info_equal(info, hand[t]["info"])
        if term or trunc:
            env.step(None)
            break
        env.step(moves[t, 0])
        t += 1
    assert t == len(hand) - 1


def test_vector_env_world_k_is_parallel_env_seeded_s_plus_k():
    n_w, seed = 3, 20
    moves = [_evader_moves(100 + k) for k in range(n_w)]
    hands = [
        _by_hand(KW, lambda: [make_registered_policy("becbvc") for _ in range(3)], seed + k,
                 moves[k])
        for k in range(n_w)
    ]  # fmt: skip
    venv = pursuit_env.vector_env(n_w, **KW, pursuer_policy="becbvc")
    assert venv.possible_agents == ["evader_0"]
    obs, infos = venv.reset(seed=seed)
    for k in range(n_w):
        assert np.array_equal(obs["evader_0"][k], hands[k][0]["obs"]["evader_0"])
        assert np.array_equal(venv.state()[k], hands[k][0]["state"])
    ends = [len(h) - 1 for h in hands]
    for t in range(max(ends)):
        acts = {"evader_0": np.array([moves[k][t, 0] for k in range(n_w)])}
        obs, rew, term, trunc, infos = venv.step(acts)
        state = venv.state()
        for k in range(n_w):
            if t + 1 > ends[k]:
                continue  # world k is in its next episode
            h = hands[k][t + 1]
            assert rew["evader_0"][k] == np.float32(h["rew"]["evader_0"]), (t, k)
            assert (term["evader_0"][k], trunc["evader_0"][k]) == h["flags"]["evader_0"]
            for key, col in h["info"].items():
                assert np.array_equal(np.asarray(infos[key][k]), np.asarray(col)), (t, k, key)
            if t + 1 == ends[k]:  # the final step: autoreset, the final rows kept aside
                o = infos["final_observation"]["evader_0"][k]
                assert np.array_equal(infos["final_state"][k], h["state"]), (t, k)
            else:
                o = obs["evader_0"][k]
                assert np.array_equal(state[k], h["state"]), (t, k)
                pos = venv.view(k, "pursuer_0").positions
                assert np.array_equal(pos, h["pos"]), (t, k)
            assert np.array_equal(o, h["obs"]["evader_0"]), (t, k)


class _Recorder:
    """Stands still; keeps the seeds it was reset with."""

    def __init__(self) -> None:
        self.seeds: list[int | None] = []

    def reset(self, seed: int | None = None) -> None:
        self.seeds.append(seed)

    def act(self, view) -> np.ndarray:
        return np.zeros(2)


def test_policies_are_reset_each_episode_with_seeds_from_the_env():
    pols = [_Recorder() for _ in range(3)]
    env = pursuit_env.parallel_env(**KW, pursuer_policy=pols)
    env.reset(seed=5)
    env.reset(seed=5)
    env.reset(seed=6)
    env.reset()
    for p in pols:
        assert len(p.seeds) == 4 and all(isinstance(s, int) for s in p.seeds)
        assert p.seeds[0] == p.seeds[1] != p.seeds[2]
    assert len({p.seeds[0] for p in pols}) == 3  # one seed per pursuer
    plain = pursuit_env.parallel_env(**KW)  # the same start, then the world's generator
    plain.reset(seed=5)
    rng = plain.np_random
    assert [p.seeds[0] for p in pols] == [int(rng.integers(2**31)) for _ in range(3)]
    venv = pursuit_env.vector_env(2, **KW, pursuer_policy=pols)
    venv.reset(seed=5)
    table = venv._engine.pursuers.table
    assert table[0][0] is pols[0] and table[1][0] is not pols[0]  # world 1: deep copies
    assert [p.seeds[-1] for p in pols] == [p.seeds[0] for p in pols]  # world 0 = seed 5
    assert [p.seeds[-1] for p in table[1]] != [p.seeds[0] for p in pols]  # world 1: seed 6
    assert [p.seeds[-1] for p in table[1]] == [p.seeds[2] for p in pols]


# --------------------------------------------------------------------------- refusals
def test_both_roles_scripted_is_refused():
    with pytest.raises(ValueError, match="pursuer_policy='becbvc' and evader_policy='gp' are both"):
        pursuit_env.parallel_env(pursuer_policy="becbvc", evader_policy="gp")
    with pytest.raises(ValueError, match="both set"):
        pursuit_env.vector_env(2, pursuer_policy=_Recorder(), evader_policy="random")


@pytest.mark.parametrize("method", ["mappo", "mappo-shield", "maddpg", "sb3-shield"])
def test_a_learned_pursuer_without_checkpoint_says_what_is_missing(method, monkeypatch, tmp_path):
    monkeypatch.setenv("PURSUIT_CHECKPOINTS", str(tmp_path))
    base = method.removesuffix("-shield")
    with pytest.raises(ValueError) as err:
        pursuit_env.parallel_env(pursuer_policy=method)
    msg = str(err.value)
    assert f"pursuer_policy={method!r}" in msg
    assert f"{base}: no checkpoint trained against evader 'gp'" in msg
    assert f"PURSUIT_CHECKPOINTS={tmp_path}" in msg and "checkpoint=PATH" in msg


def test_a_learned_pursuer_with_its_checkpoint_runs():
    pytest.importorskip("torch")
    env = pursuit_env.parallel_env(**KW, pursuer_policy="mappo-shield")
    env.reset(seed=0)
    _, rew, *_ = env.step({"evader_0": np.zeros(2)})
    assert list(rew) == ["evader_0"]


def test_a_policy_list_of_the_wrong_length_is_refused():
    with pytest.raises(ValueError, match=r"list of 2 policies; n_pursuers=3 needs exactly 3"):
        pursuit_env.parallel_env(**KW, pursuer_policy=[_Recorder(), _Recorder()])


def test_an_object_without_act_is_refused():
    with pytest.raises(TypeError, match=r"pursuer_policy must be None, a registered policy"):
        pursuit_env.parallel_env(**KW, pursuer_policy=object())
    with pytest.raises(TypeError, match=r"pursuer_policy\[1\] must be a Policy"):
        pursuit_env.parallel_env(**KW, pursuer_policy=[_Recorder(), 3, _Recorder()])


def test_an_unknown_name_and_stray_kwargs_are_refused():
    with pytest.raises(ValueError, match=r"pursuer_policy='nope'.*unknown policy 'nope'"):
        pursuit_env.parallel_env(pursuer_policy="nope")
    with pytest.raises(ValueError, match="pursuer_policy_kwargs"):
        pursuit_env.parallel_env(pursuer_policy_kwargs={"shrink": "paper"})
    with pytest.raises(ValueError, match="pursuer_policy_kwargs must be None or a dict"):
        pursuit_env.parallel_env(pursuer_policy="sh", pursuer_policy_kwargs=[1])


@pytest.mark.parametrize("bad", [[np.nan, 0.0], 3.0, [1.0, 2.0, 3.0], "ab", None])
def test_a_bad_command_is_refused_before_the_world_moves(bad):
    class Bad(_Recorder):
        def act(self, view):
            return bad

    env = pursuit_env.parallel_env(**KW, pursuer_policy=[_Recorder(), Bad(), _Recorder()])
    env.reset(seed=0)
    before = env.robot_state()[0]
    with pytest.raises(ValueError, match=r"pursuer_policy .* of pursuer_1 returned .*expected 2"):
        env.step({"evader_0": np.ones(2)})
    assert np.array_equal(env.robot_state()[0], before)
    assert env.view("evader_0").time == 0.0
    venv = pursuit_env.vector_env(2, **KW, pursuer_policy=[_Recorder(), Bad(), _Recorder()])
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=r"of pursuer_1 in world 0 returned"):
        venv.step({"evader_0": np.ones((2, 2))})


def test_pettingzoo_api_tests_pass_with_scripted_pursuers():
    from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

    kw = {"scenario": "two_obstacles", "n_pursuers": 3, "pursuer_policy": "sh"}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        parallel_api_test(pursuit_env.parallel_env(**kw), num_cycles=100)
        parallel_seed_test(lambda: pursuit_env.parallel_env(**kw))
        api_test(pursuit_env.env(**kw), num_cycles=50)
