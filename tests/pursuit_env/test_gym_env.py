"""``pursuit_env.gym_env``: one learning robot, the other side scripted, a gymnasium.Env."""

from __future__ import annotations

import importlib.util
import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import pursuit_env

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
ROLES = {
    "evader": {"scenario": "two_obstacles", "n_pursuers": 3, "max_time": 12.0},
    "pursuer": {"scenario": "open", "max_time": 12.0},
}


@pytest.mark.parametrize("role", list(ROLES))
def test_check_env_passes(role):
    env = pursuit_env.gym_env(role=role, render_mode="rgb_array", **ROLES[role])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)  # render checked too: rgb_array
    bad = [str(w.message) for w in caught if "infinity" not in str(w.message)]
    assert all("not having a spec" in m for m in bad), bad  # only: other modes not tried
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3


@pytest.mark.parametrize("role", list(ROLES))
def test_spaces_rewards_flags_and_infos_are_the_agents(role):
    env = pursuit_env.gym_env(role=role, **ROLES[role])
    agent = f"{role}_0"
    par = env.parallel
    assert par.possible_agents == [agent] and env.agent == agent
    assert env.observation_space == par.observation_space(agent)
    assert env.action_space == gymnasium.spaces.Box(-1.0, 1.0, (2,), np.float32)
    if role == "evader":
        ref = pursuit_env.parallel_env(**ROLES[role], n_evaders=1, pursuer_policy="becbvc")
    else:
        ref = pursuit_env.parallel_env(**ROLES[role], n_pursuers=1, evader_policy="gp")
    obs, info = env.reset(seed=3)
    robs, rinfos = ref.reset(seed=3)
    assert obs.dtype == np.float32 and np.array_equal(obs, robs[agent])
    keys = set(info)
    assert keys == set(rinfos[agent]) and set(pursuit_env.INFO_KEYS) <= keys
    rng = np.random.default_rng(0)
    done = False
    while not done:
        a = rng.uniform(-1, 1, 2).astype(np.float32)
        obs, r, term, trunc, info = env.step(a)
        ro, rr, rt, rtr, _ = ref.step({agent: a})
        assert np.array_equal(obs, ro[agent]) and r == rr[agent]
        assert (term, trunc) == (rt[agent], rtr[agent])
        assert type(r) is float and type(term) is bool and type(trunc) is bool
        assert set(info) == keys
        assert all(np.issubdtype(np.asarray(v).dtype, np.number) for v in info.values())
        done = term or trunc


def test_reset_seed_reproduces_an_episode():
    env = pursuit_env.gym_env(role="evader", **ROLES["evader"])

    def run(seed):
        out = [env.reset(seed=seed)[0]]
        for t in range(10):
            out.append(env.step(np.array([np.sin(t), 0.5], np.float32))[0])
        return np.array(out)

    a, b, c = run(1), run(1), run(2)
    assert np.array_equal(a, b) and not np.array_equal(a, c)


@pytest.mark.parametrize(
    ("role", "kw", "match"),
    [
        ("pursuer", {"n_pursuers": 3}, r"role='pursuer'\) has one learning pursuer: n_pursuers must be 1"),
        ("evader", {"n_evaders": 2}, r"n_evaders must be 1 \(or unset\), got 2"),
        ("evader", {"evader_policy": "gp"}, r"learns the evader: evader_policy must be None"),
        ("pursuer", {"pursuer_policy": "sh"}, r"learns the pursuer: pursuer_policy must be None"),
        ("both", {}, r"role must be one of \('evader', 'pursuer'\), got 'both'"),
    ],
)  # fmt: skip
def test_settings_outside_one_learning_robot_are_refused(role, kw, match):
    with pytest.raises(ValueError, match=match):
        pursuit_env.gym_env(role=role, **kw)


def test_the_default_opponents_and_a_given_one():
    ev = pursuit_env.gym_env(role="evader")
    assert ev.parallel.config.pursuer_policy == "becbvc" and ev.parallel.n_evaders == 1
    pu = pursuit_env.gym_env(role="pursuer", evader_policy="pfp")
    assert pu.parallel.config.evader_policy == "pfp" and pu.parallel.n_pursuers == 1
    sh = pursuit_env.gym_env(role="evader", pursuer_policy="sh", n_pursuers=5)
    assert sh.parallel.config.pursuer_policy == "sh" and sh.parallel.n_pursuers == 5


@pytest.mark.parametrize(("env_id", "role"), [("pursuit_env/Evader-v0", "evader"),
                                              ("pursuit_env/Pursuer-v0", "pursuer")])  # fmt: skip
def test_gymnasium_make_of_the_registered_ids(env_id, role):
    assert env_id in gymnasium.registry and env_id in pursuit_env.gym_env_ids()
    env = gymnasium.make(env_id, scenario="dense", max_time=2.4)
    inner = env.unwrapped
    assert isinstance(inner, pursuit_env.SingleRoleEnv) and inner.role == role
    assert inner.parallel.params.scenario.name == "dense"  # keywords pass through
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    steps = 0
    while True:
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        steps += 1
        if term or trunc:
            break
    assert steps <= 10
    env.close()


def test_the_sb3_example_trains_an_evader_on_gym_env():
    pytest.importorskip("stable_baselines3")
    spec = importlib.util.spec_from_file_location("example_sb3_evader", EXAMPLES / "sb3_evader.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = mod.main(["--steps", "64", "--n-steps", "32", "--max-time", "4.8"])
    assert out["steps"] >= 64
    assert out["outcome"] in ("captured", "escaped", "timeout") and 1 <= out["episode_steps"] <= 20
