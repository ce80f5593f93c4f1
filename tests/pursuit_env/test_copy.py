"""Envs and policies survive ``copy.deepcopy`` and pickle mid-episode, bit for bit.

A planner that branches an episode (tree search, counterfactual rollouts) copies the env,
and process pools and Ray send envs and policies to other processes by pickle. The
compiled paths keep C pointers (the env's edge sets and observation encoder, the
pymunk bodies' handles, a policy's kernel workspace); those are rebuilt, not copied.
Each test runs the original and its copies on the same actions and fails on one
differing bit of an observation, reward, flag or info.
"""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

import pursuit_env
from agents import make_policy


def _flat(x, path: str = "") -> list:
    """A nested result as (path, bytes) pairs: arrays by dtype, shape and bits."""
    if isinstance(x, dict):
        return [p for k in sorted(x) for p in _flat(x[k], f"{path}/{k}")]
    if isinstance(x, (list, tuple)):
        return [p for i, v in enumerate(x) for p in _flat(v, f"{path}/{i}")]
    if isinstance(x, np.ndarray) and x.dtype == object:
        return [p for i, v in enumerate(x.ravel()) for p in _flat(v, f"{path}/{i}")]
    if isinstance(x, np.ndarray):
        return [(path, str(x.dtype), x.shape, x.tobytes())]
    return [(path, repr(x))]


def _record(env, actions) -> list[bytes]:
    out = []
    for act in actions:
        if not env.agents:
            break
        obs, rew, term, trunc, info = env.step({a: act[a] for a in env.agents})
        row = [sorted((a, o.tobytes()) for a, o in obs.items())]
        row += [sorted(rew.items()), sorted(term.items()), sorted(trunc.items())]
        row += [
            (a, sorted((k, np.asarray(v).tobytes()) for k, v in d.items()))
            for a, d in sorted(info.items())
        ]
        row += [(a, env.view(a).positions.tobytes()) for a in env.agents]  # views: sensing
        out.append(pickle.dumps(row))
    return out


CASES = [
    {"scenario": "dense", "n_pursuers": 4, "evader_policy": "gp"},
    {"scenario": "dynamic", "n_pursuers": 8, "n_evaders": 2, "evader_policy": "mcp"},
    {"scenario": "corridor", "n_pursuers": 4},
    {
        "scenario": "dense",
        "n_pursuers": 6,
        "n_evaders": 3,
        "evader_policy": "pfp",
        "limited_views": True,
        "sensing_range": 3.0,
        "comm_range": 4.0,
        "position_noise": 0.05,
    },
    {"scenario": "two_obstacles", "n_pursuers": 3, "dynamics": "triple"},
]


@pytest.mark.parametrize("kw", CASES, ids=lambda kw: f"{kw['scenario']}-{kw['n_pursuers']}")
def test_env_copies_replay_the_original_bit_for_bit(kw):
    env = pursuit_env.parallel_env(**kw)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = [{a: rng.uniform(-1, 1, 2) for a in env.possible_agents} for _ in range(50)]
    _record(env, actions[:5])  # mid-episode: every cache and C view built
    clones = [copy.deepcopy(env), pickle.loads(pickle.dumps(env))]
    want = _record(env, actions[5:])
    assert len(want) > 10
    for clone in clones:
        assert _record(clone, actions[5:]) == want


def test_a_copy_does_not_share_state_with_the_original():
    env = pursuit_env.parallel_env(scenario="dense", n_pursuers=4)
    env.reset(seed=2)
    clone = copy.deepcopy(env)
    before = clone.view("pursuer_0").positions.copy()
    for _ in range(5):
        env.step({a: np.ones(2) for a in env.agents})
    assert np.array_equal(clone.view("pursuer_0").positions, before)
    assert not np.array_equal(env.view("pursuer_0").positions, before)


def test_aec_and_vector_envs_copy():
    aec = pursuit_env.env(scenario="dense", n_pursuers=4, evader_policy="gp")
    aec.reset(seed=0)
    for _ in range(3):
        aec.step(np.zeros(2, dtype=np.float32))
    twin = copy.deepcopy(aec)
    for _ in range(8):
        a = np.full(2, 0.5, dtype=np.float32)
        aec.step(a)
        twin.step(a)
        assert aec.agent_selection == twin.agent_selection
    assert pickle.dumps(aec.observe(aec.agent_selection)) == pickle.dumps(
        twin.observe(twin.agent_selection)
    )
    venv = pursuit_env.vector_env(3, scenario="two_obstacles", n_pursuers=3, evader_policy="gp")
    venv.reset(seed=0)
    other = pickle.loads(pickle.dumps(venv))
    act = {a: np.full((3, 2), 0.5) for a in venv.possible_agents if a.startswith("pursuer")}
    for _ in range(4):
        got, want = other.step(act), venv.step(act)
        assert _flat(got) == _flat(want)


@pytest.mark.parametrize(
    ("name", "kw", "agent"),
    [
        ("becbvc", {}, "pursuer_0"),
        ("becbvc", {"intercept": float("inf")}, "pursuer_1"),
        ("am", {}, "pursuer_0"),
        ("sh", {}, "pursuer_0"),
        ("oavc", {}, "pursuer_0"),
        ("mcp", {}, "evader_0"),
        ("gp", {}, "evader_0"),
    ],
)
def test_policy_copies_act_as_the_original(name, kw, agent):
    env = pursuit_env.parallel_env(scenario="dense", n_pursuers=8, n_evaders=2)
    env.reset(seed=1)
    pol = make_policy(name, **kw)
    pol.reset(seed=3)
    for _ in range(5):
        pol.act(env.view(agent))
        env.step({a: np.zeros(2) for a in env.agents})
    clones = [copy.deepcopy(pol), pickle.loads(pickle.dumps(pol))]
    steps = 0
    while steps < 20 and agent in env.agents:
        view = env.view(agent)
        want = pol.act(view).tobytes()
        assert all(c.act(view).tobytes() == want for c in clones)
        env.step({a: np.zeros(2) for a in env.agents})
        steps += 1
    assert steps == 20
