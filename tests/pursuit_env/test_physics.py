import numpy as np
import pytest

import pursuit_env
from tests.conftest import box, drive, scene


def _env(sc="open", **kw):
    kw.setdefault("max_time", 1e6)
    kw.setdefault("space_limit", None)
    return pursuit_env.parallel_env(scenario=sc, **kw)


def test_pursuers_driven_into_each_other_touch_and_do_not_pass():
    env = _env(n_pursuers=2, capture_radius=0.0)
    pos = np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 30.0]])
    env.reset(seed=0, options={"positions": pos})
    traj = drive(env, {"pursuer_0": [1, 0], "pursuer_1": [-1, 0], "evader_0": [0, 0]}, 60)
    gap = traj[:, 1, 0] - traj[:, 0, 0]
    assert env.view("pursuer_0").time > 0
    info = env.test_info
    assert info["contacts_pursuer_pursuer"] >= 1
    assert info["contacts_pursuer_obstacle"] == 0
    assert gap.min() > 0.6 - 0.05  # they stop at 2 r, never through each other
    assert (traj[:, 0, 0] < traj[:, 1, 0]).all()


def test_pursuer_driven_into_wall_is_stopped_and_counted():
    sc = scene(obstacles=[box(5, -5, 6, 5)])
    env = _env(sc, n_pursuers=1)
    env.reset(seed=0, options={"positions": [[0.0, 0.0], [0.0, 20.0]]})
    traj = drive(env, {"pursuer_0": [1, 0], "evader_0": [0, 0]}, 120)
    assert traj[:, 0, 0].max() < 5.0 - 0.3 + 0.03
    _, _, _, _, infos = env.step({"pursuer_0": np.array([1, 0]), "evader_0": np.zeros(2)})
    assert infos["pursuer_0"]["contacts_pursuer_obstacle"] >= 1
    assert infos["pursuer_0"]["min_obstacle_distance"] == pytest.approx(0.3, abs=0.03)


def test_evader_into_obstacle_and_pursuer_into_evader():
    sc = scene(obstacles=[box(5, 10, 6, 20)])
    env = _env(sc, n_pursuers=1, capture_radius=0.0)
    env.reset(seed=0, options={"positions": [[0.0, 0.0], [3.0, 15.0]]})
    drive(env, {"pursuer_0": [0, 0], "evader_0": [1, 0]}, 80)
    c = env.test_info
    assert c["contacts_evader_obstacle"] >= 1 and c["contacts_pursuer_evader"] == 0
    env.reset(seed=0, options={"positions": [[0.0, 0.0], [2.0, 0.0]]})
    drive(env, {"pursuer_0": [1, 0], "evader_0": [0, 0]}, 80)
    assert env.outcome == "captured"  # r_c = 0: capture at touching
    env2 = _env(n_pursuers=1, capture_radius=0.0)
    env2.reset(seed=0, options={"positions": [[0.0, 0.0], [0.65, 0.0]]})
    _, _, _, _, infos = env2.step({"pursuer_0": np.array([1.0, 0]), "evader_0": np.zeros(2)})
    assert infos["pursuer_0"]["contacts_pursuer_evader"] == 1


def test_no_contact_when_apart():
    sc = scene(obstacles=[box(5, -5, 6, 5)])
    env = _env(sc, n_pursuers=3)
    env.reset(seed=0, options={"positions": [[0, 0], [0, 2], [0, 4], [20, 20]]})
    drive(env, {a: [0, 1] for a in env.possible_agents}, 200)
    assert env.test_info["contacts"] == 0


def test_moving_obstacle_pushes_and_counts():
    mover = {"vertices": box(0, -0.5, 1, 0.5), "path": [10, 0], "speed": 0.5}
    sc = scene(moving=[mover])
    env = _env(sc, n_pursuers=1)
    env.reset(seed=0, options={"positions": [[4.0, 0.0], [0.0, 20.0]]})
    drive(env, {"pursuer_0": [0, 0], "evader_0": [0, 0]}, 40)
    info = env.test_info
    assert info["contacts_pursuer_obstacle"] >= 1
    # the mover's nearest face is at x = 1 + 0.5 t; the body is pushed ahead of it
    assert env.view("pursuer_0").position[0] > 4.0


def test_moving_obstacle_follows_its_shuttle():
    mover = {"vertices": box(0, 0, 1, 1), "path": [4, 0], "speed": 1.0, "phase": 0.0}
    sc = scene(moving=[mover])
    env = _env(sc, n_pursuers=1, dt=0.5)
    env.reset(seed=0, options={"positions": [[0.0, 10.0], [10.0, 10.0]]})
    xs = []
    for _ in range(16):
        env.step({"pursuer_0": np.zeros(2), "evader_0": np.zeros(2)})
        xs.append(env.view("pursuer_0").moving_obstacles[0][0, 0])
    ts = [0.5 * k % 8 for k in range(1, 17)]
    expected = [t if t <= 4 else 8 - t for t in ts]
    np.testing.assert_allclose(xs, expected, atol=1e-9)


def test_direct_substeps_match_pymunk_steps():
    from pursuit_env.physics import World

    wall = [np.array([[1.0, -2.0], [2.0, -2.0], [2.0, 2.0], [1.0, 2.0]])]
    radius = np.array([0.3, 0.3, 0.3])
    start = np.array([[0.0, 0.0], [0.0, 0.7], [-3.0, 0.0]])
    worlds = [World(radius, wall, (), 4) for _ in range(2)]
    for w in worlds:
        w.place(start)
    v = np.array([[1.0, 0.0], [1.0, -0.5], [0.0, 0.3]])
    for _ in range(30):  # drive into the wall and into each other
        for k, w in enumerate(worlds):
            w.set_velocities(v)
            if k == 0:
                w.substeps_of(4, 0.06)
            else:
                for _ in range(4):
                    w.substep(0.06)
    a, b = worlds
    assert np.array_equal(a.positions(), b.positions())
    assert np.array_equal(a.velocities(), b.velocities())
    assert a.contacts == b.contacts and a.contacts["pursuer_obstacle"] >= 1
    assert a.time == pytest.approx(b.time)
