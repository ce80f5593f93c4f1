import numpy as np
import pytest

import pursuit_env
from pursuit_env import encode
from tests.conftest import SCENARIOS


def _run(scenario, dynamics, seed, steps=150):
    env = pursuit_env.parallel_env(scenario=scenario, dynamics=dynamics)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(7)
    traj, obs_seq = [], []
    for _ in range(steps):
        if not env.agents:
            break
        acts = {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents}
        obs, _, _, _, _ = env.step(acts)
        traj.append(env.view("pursuer_0").positions.copy())
        obs_seq.append(np.concatenate([obs[a] for a in sorted(obs)]) if obs else np.zeros(0))
    return np.array(traj), obs_seq, env


@pytest.mark.parametrize("dynamics", ["single", "triple"])
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_same_seed_same_trajectory(scenario, dynamics):
    a, oa, _ = _run(scenario, dynamics, seed=3)
    b, ob, _ = _run(scenario, dynamics, seed=3)
    assert a.shape == b.shape and len(a) > 10
    assert np.array_equal(a, b)
    assert all(np.array_equal(x, y) for x, y in zip(oa, ob, strict=True))
    c, _, _ = _run(scenario, dynamics, seed=4)
    assert not np.array_equal(a[0], c[0])


def test_reset_reproduces_rng_state():
    env = pursuit_env.parallel_env(scenario="dense")
    env.reset(seed=11)
    first = env.view("evader_0").positions.copy()
    env.reset(seed=12)
    env.reset(seed=11)
    assert np.array_equal(first, env.view("evader_0").positions)
    # and the generator is in the same state afterwards
    s1 = env.np_random.bit_generator.state
    env.reset(seed=11)
    assert env.np_random.bit_generator.state == s1


@pytest.mark.parametrize("scenario", ["dense", "dynamic", "corridor"])
def test_observation_is_encode_of_view(scenario):
    env = pursuit_env.parallel_env(scenario=scenario, n_obstacle_obs=6)
    obs, _ = env.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(40):
        for a in env.agents:
            np.testing.assert_allclose(obs[a], encode(env.view(a)), atol=1e-5)
            assert env.observation_space(a).contains(obs[a])
        obs, *_ = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})


def test_observation_layout_by_hand():
    env = pursuit_env.parallel_env(scenario="open", n_pursuers=2, n_obstacle_obs=1)
    pos = np.array([[1.0, 2.0], [5.0, 2.0], [3.0, 7.0]])
    obs, _ = env.reset(seed=0, options={"positions": pos})
    o = obs["pursuer_0"]
    assert o.shape == (6 + 4 * 2 + 3,)
    np.testing.assert_allclose(o[4:6], pos[0] - [10, 10])  # relative to spawn centre
    np.testing.assert_allclose(o[6:8], pos[2] - pos[0])  # the evader first
    np.testing.assert_allclose(o[10:12], pos[1] - pos[0])  # then pursuer_1
    np.testing.assert_allclose(o[-3:], 0)  # no obstacle
    e = obs["evader_0"]
    np.testing.assert_allclose(e[6:8], pos[0] - pos[2])
    np.testing.assert_allclose(e[10:12], pos[1] - pos[2])
    # velocities and accelerations: own in [0:4], the others' relative after [6:]
    env = pursuit_env.parallel_env(
        scenario="open", n_pursuers=2, n_obstacle_obs=1, dynamics="double"
    )
    env.reset(seed=0, options={"positions": pos})
    u = {"pursuer_0": [1.0, 0.0], "pursuer_1": [0.0, -0.5], "evader_0": [0.0, 1.0]}
    obs, *_ = env.step({a: np.array(v, np.float32) for a, v in u.items()})
    v = env.view("pursuer_0")
    o = obs["pursuer_0"]
    np.testing.assert_allclose(o[0:2], v.velocities[0], atol=1e-6)
    np.testing.assert_allclose(o[2:4], v.accelerations[0], atol=1e-6)
    assert np.linalg.norm(o[2:4]) > 0
    np.testing.assert_allclose(o[8:10], v.velocities[2] - v.velocities[0], atol=1e-6)
    np.testing.assert_allclose(o[12:14], v.velocities[1] - v.velocities[0], atol=1e-6)
    np.testing.assert_allclose(o[4:6], v.positions[0] - [10, 10], atol=1e-5)


def test_state_matches_space():
    env = pursuit_env.parallel_env(scenario="dynamic")
    env.reset(seed=0)
    s = env.state()
    assert env.state_space.contains(s)
