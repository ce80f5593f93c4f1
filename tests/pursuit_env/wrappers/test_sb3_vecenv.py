"""The native SB3 VecEnv: slots, truncations, and the same rollouts as SuperSuit's."""

from __future__ import annotations

import numpy as np
import pytest

import pursuit_env
from pursuit_env import Outcome

pytest.importorskip("stable_baselines3")
pytest.importorskip("supersuit")

from pursuit_env.wrappers.sb3 import SB3VecEnv
from training.sb3 import SB3Args, make_vec_env


def test_slots_are_pursuers_of_worlds_and_timeouts_are_marked():
    kw = {"scenario": "two_obstacles", "evader_policy": "gp", "max_cycles": 5}
    venv = SB3VecEnv(pursuit_env.vector_env(num_envs=2, **kw))
    assert venv.num_envs == 6
    venv.seed(4)
    obs = venv.reset()
    single = pursuit_env.parallel_env(**kw)
    o, _ = single.reset(seed=5)  # world 1 is seeded 4 + 1; slot 3 is its pursuer_0
    assert np.array_equal(obs[3], o["pursuer_0"])
    for _ in range(5):
        obs, rew, done, infos = venv.step(np.zeros((6, 2), np.float32))
    assert done.all() and rew.dtype == np.float32
    for info in infos:
        assert info["TimeLimit.truncated"] is True and info["outcome"] == Outcome.TIMEOUT
        assert info["terminal_observation"].shape == (30,)


def test_needs_a_scripted_evader():
    with pytest.raises(ValueError, match="evader_policy"):
        SB3VecEnv(pursuit_env.vector_env(num_envs=2))


def test_native_and_supersuit_give_the_same_steps():
    args = SB3Args(scenario="two_obstacles", pursuers=3, evader="random", n_envs=2, max_time=3.0)
    native, s1, _ = make_vec_env(args)
    args.vec_env = "supersuit"
    other, s2, _ = make_vec_env(args)
    assert np.array_equal(s1, s2)
    for v in (native, other):
        v.seed(11)
    a, b = native.reset(), other.reset()
    assert np.array_equal(a, b)
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(30):  # 3 s = 12.5 steps: two episodes per world
        act = rng.uniform(-1, 1, (native.num_envs, 2)).astype(np.float32)
        oa, ra, da, ia = native.step(act)
        ob, rb, db, ib = other.step(act)
        assert np.array_equal(oa, ob) and np.array_equal(ra, rb) and np.array_equal(da, db)
        for x, y in zip(ia, ib, strict=True):
            assert x.keys() - {"final_observation"} == y.keys()
            for k in ("outcome", "time", "capture_distance", "TimeLimit.truncated"):
                assert x.get(k) == y.get(k)
            if "terminal_observation" in y:
                assert np.array_equal(x["terminal_observation"], y["terminal_observation"])
        ends += int(da.sum())
    assert ends > 0


def test_two_scripted_evaders_step_and_end():
    kw = {"scenario": "open", "evader_policy": "gp", "n_evaders": 2, "max_cycles": 20}
    venv = SB3VecEnv(pursuit_env.vector_env(num_envs=2, **kw))
    assert venv.num_envs == 8  # the pursuers of both worlds
    venv.reset()
    for _ in range(20):
        obs, rew, done, infos = venv.step(np.zeros((8, 2), np.float32))
        assert np.isfinite(obs).all() and np.isfinite(rew).all()
    assert done.all()  # the 20-step limit
    for info in infos:
        assert info["TimeLimit.truncated"] is True
        assert info["evader_capture_distance"].shape == (2,)  # both evaders' d_c
