import numpy as np
import pytest

import pursuit_env


def _random_run(dynamics, steps=300, seed=0):
    env = pursuit_env.parallel_env(
        scenario="open", dynamics=dynamics, n_pursuers=3, space_limit=None, capture_radius=0.0
    )
    env.reset(seed=seed, options={"positions": [[0, 0], [30, 0], [0, 30], [30, 30]]})
    rng = np.random.default_rng(seed)
    vs, accs = [], []
    for _ in range(steps):
        infos = env.step({a: rng.uniform(-1.5, 1.5, 2) for a in env.agents})[4]
        v = env.view("pursuer_0")
        vs.append(v.velocities.copy())
        accs.append(v.accelerations.copy())
    info = infos["pursuer_0"]
    assert info["contacts"] == 0  # free motion
    return env, np.array(vs), np.array(accs)


def test_single_integrator_moves_exactly_v_dt():
    env = pursuit_env.parallel_env(scenario="open", n_pursuers=1, space_limit=None)
    env.reset(seed=0, options={"positions": [[0.0, 0.0], [10.0, 10.0]]})
    env.step({"pursuer_0": np.array([0.6, -0.8]), "evader_0": np.array([0.0, 1.0])})
    v = env.view("pursuer_0")
    np.testing.assert_allclose(v.positions[0], [0.6 * 0.3 * 0.24, -0.8 * 0.3 * 0.24], atol=1e-12)
    np.testing.assert_allclose(v.positions[1], [10.0, 10.0 + 0.2 * 0.24], atol=1e-12)
    np.testing.assert_allclose(v.velocities[0], [0.18, -0.24], atol=1e-12)


@pytest.mark.parametrize("dynamics", ["double", "triple"])
def test_state_limits_hold(dynamics):
    env, vs, accs = _random_run(dynamics)
    p = env.params
    speed = np.linalg.norm(vs, axis=2)
    acc = np.linalg.norm(accs, axis=2)
    assert (speed <= p.speed[None, :] + 1e-9).all()
    assert (acc <= p.accel[None, :] + 1e-9).all()
    assert speed.max() > 0.9 * p.speed.min()  # the limits are reached, not trivially met
    dv = np.linalg.norm(np.diff(vs, axis=0), axis=2)
    assert (dv <= p.accel[None, :] * p.dt + 1e-9).all()
    if dynamics == "triple":
        da = np.linalg.norm(np.diff(accs, axis=0), axis=2)
        assert (da <= p.jerk[None, :] * p.dt + 1e-9).all()
        assert da.max() > 0.5 * p.jerk.min() * p.dt


def test_triple_pursuers_with_single_evader():
    env = pursuit_env.parallel_env(scenario="dynamic")
    env.reset(seed=0)
    ev = env.view("evader_0")
    assert ev.dynamics == "single" and env.view("pursuer_0").dynamics == "triple"
    env.step({a: np.array([1.0, 0.0]) for a in env.agents})
    v = env.view("evader_0")
    assert np.hypot(*v.velocities[-1]) == pytest.approx(0.6, rel=1e-6)  # at once
    assert np.hypot(*v.velocities[0]) < 0.1  # jerk-limited start


def test_per_agent_limits():
    env = pursuit_env.parallel_env(
        scenario="open", n_pursuers=2, pursuer_speed=[0.3, 0.5], pursuer_radius=[0.2, 0.4]
    )
    env.reset(seed=0, options={"positions": [[0, 0], [5, 0], [20, 20]]})
    env.step({a: np.array([1.0, 0.0]) for a in env.agents})
    v = env.view("pursuer_1")
    assert v.speed_limit == 0.5 and v.radius == 0.4
    np.testing.assert_allclose(v.velocities[:2, 0], [0.3, 0.5])
