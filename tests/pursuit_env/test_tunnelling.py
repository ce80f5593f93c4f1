"""Bodies do not pass through thin obstacles or each other, whatever the speed and dt.

pymunk has no continuous collision detection; the env chooses its sub-steps per step
(``physics.substeps_needed``) so that the worst penetration stays below half the depth
at which a body comes out on the far side, and refuses configurations that would need
more than ``MAX_SUBSTEPS``.
"""

import warnings

import numpy as np
import pytest

import pursuit_env
from pursuit_env.physics import MAX_SUBSTEPS, World, penetration_bound
from tests.conftest import DYNAMICS, SCENARIOS, box, scene

WALL_X, RADIUS = 5.0, 0.3


def _quiet_env(**kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # evader faster than pursuers: not the point here
        return pursuit_env.parallel_env(**kw)


def _wall_env(v, dt, dynamics, width=0.05):
    sc = scene(obstacles=[box(WALL_X, -50, WALL_X + width, 50)], spawn_box=[-20, -20, 20, 20])
    return _quiet_env(
        scenario=sc,
        n_pursuers=1,
        dynamics=dynamics,
        pursuer_speed=v,
        evader_speed=0.1,
        pursuer_accel=50.0,  # large: the body presses on into the wall at every sub-step
        pursuer_jerk=500.0,
        dt=dt,
        max_time=1e6,
        space_limit=None,
    )


def wall_trials(v, dt, dynamics, trials, seed=0, width=0.05):
    """Drive a pursuer at a thin wall from random distances; (crossings, contacts, depth)."""
    env = _wall_env(v, dt, dynamics, width)
    rng = np.random.default_rng(seed)
    crossed, contacts, depth = 0, 0, 0.0
    for t in range(trials):
        x0 = WALL_X - RADIUS - rng.uniform(0.2, 0.2 + 2 * v * dt)
        env.reset(seed=t, options={"positions": [[x0, 0.0], [-15.0, 15.0]]})
        steps = min(300, int(np.ceil(3 * (WALL_X - x0) / (v * dt))) + 10)
        for _ in range(steps):
            info = env.step({"pursuer_0": np.array([1.0, 0.0]), "evader_0": np.zeros(2)})[4]
            x = float(env.view("pursuer_0").position[0])
            depth = max(depth, x + RADIUS - WALL_X)
        crossed += x > WALL_X + width / 2
        contacts += info["pursuer_0"]["contacts_pursuer_obstacle"] > 0
    return crossed, contacts, depth, env.params.substeps


def head_on_trials(v, dt, dynamics, trials, seed=1):
    """Drive two pursuers at each other; (swaps, pairs that touched)."""
    env = _quiet_env(
        scenario="open",
        n_pursuers=2,
        dynamics=dynamics,
        pursuer_speed=v,
        evader_speed=0.1,
        pursuer_accel=50.0,
        pursuer_jerk=500.0,
        dt=dt,
        capture_radius=0.0,
        max_time=1e6,
        space_limit=None,
    )
    rng = np.random.default_rng(seed)
    swapped, touched = 0, 0
    for t in range(trials):
        gap = rng.uniform(0.2, 0.2 + 4 * v * dt)
        env.reset(seed=t, options={"positions": [[0.0, 0.0], [2 * RADIUS + gap, 0.0], [0, 40]]})
        acts = {"pursuer_0": np.array([1.0, 0]), "pursuer_1": np.array([-1.0, 0])}
        for _ in range(min(300, int(3 * gap / (v * dt)) + 10)):
            info = env.step({**acts, "evader_0": np.zeros(2)})[4]
        p = env.view("pursuer_0").positions
        swapped += p[0, 0] > p[1, 0]
        touched += info["pursuer_0"]["contacts_pursuer_pursuer"] > 0
    return swapped, touched


FAST_GRID = [(5.0, 2.0), (5.0, 0.24), (20.0, 0.24), (2.0, 0.5)]


@pytest.mark.parametrize("dynamics", ["single", "triple"])
@pytest.mark.parametrize(("v", "dt"), FAST_GRID)
def test_thin_wall_is_never_crossed(v, dt, dynamics):
    crossed, contacts, depth, k = wall_trials(v, dt, dynamics, trials=4)
    assert crossed == 0, f"{crossed} of 4 crossed the 0.05 m wall at {v} m/s, dt={dt} s, k={k}"
    assert contacts == 4  # every approach is a counted contact
    assert depth <= RADIUS + 0.025  # never past the wall's middle


@pytest.mark.parametrize("dynamics", ["single", "double"])
@pytest.mark.parametrize(("v", "dt"), FAST_GRID)
def test_head_on_pursuers_never_pass_through_each_other(v, dt, dynamics):
    swapped, touched = head_on_trials(v, dt, dynamics, trials=4)
    assert swapped == 0 and touched == 4


@pytest.mark.full
@pytest.mark.parametrize("dynamics", DYNAMICS)
@pytest.mark.parametrize("v", [0.3, 1.0, 2.0, 5.0, 10.0, 20.0])
@pytest.mark.parametrize("dt", [0.02, 0.1, 0.24, 0.5, 1.0, 2.0])
def test_grid_of_speeds_and_steps(v, dt, dynamics):
    crossed, contacts, depth, k = wall_trials(v, dt, dynamics, trials=12, seed=3)
    assert (crossed, contacts) == (0, 12), (v, dt, dynamics, k, depth)
    swapped, touched = head_on_trials(v, dt, dynamics, trials=12, seed=4)
    assert (swapped, touched) == (0, 12), (v, dt, dynamics)


def test_measured_depth_within_the_bound():
    """The deepest penetration seen stays within the bound the rule relies on."""
    for v, dt in [(5.0, 0.24), (2.0, 1.0)]:
        _, _, depth, k = wall_trials(v, dt, "single", trials=4)
        assert 0 < depth <= penetration_bound(v, 0.0, dt, k) + 1e-3  # + pymunk's slop


def test_the_default_count_would_cross():
    """The check can fail: with the old fixed 4 sub-steps the same wall is crossed."""
    wall = [np.array([[WALL_X, -50], [WALL_X + 0.05, -50], [WALL_X + 0.05, 50], [WALL_X, 50]])]
    chosen = _wall_env(5.0, 0.24, "single").params.substeps
    assert chosen > 4
    crossings = {}
    for k in (4, chosen):
        w = World(np.array([RADIUS, RADIUS]), wall, (), k)
        n = 0
        for x0 in np.linspace(3.9, 4.5, 6):
            w.place(np.array([[x0, 0.0], [-15.0, 15.0]]))
            for _ in range(30):
                w.set_velocities(np.array([[5.0, 0.0], [0.0, 0.0]]))
                w.substeps_of(k, 0.24 / k)
            n += w.positions()[0, 0] > WALL_X + 0.025
        crossings[k] = n
    assert crossings[4] > 0 and crossings[chosen] == 0, crossings


def test_fast_moving_obstacle_does_not_pass_through_a_robot():
    mover = {"vertices": box(0, -1, 0.05, 1), "path": [30, 0], "speed": 8.0}
    sc = scene(moving=[mover], spawn_box=[-20, -20, 40, 20])
    env = _quiet_env(scenario=sc, n_pursuers=1, max_time=1e6, space_limit=None, dt=0.24)
    assert env.params.substeps > 4
    env.reset(seed=0, options={"positions": [[10.0, 0.0], [0.0, 15.0]]})
    for _ in range(10):  # the shuttle sweeps past x = 10 at 8 m/s
        info = env.step({"pursuer_0": np.zeros(2), "evader_0": np.zeros(2)})[4]
        front = env.view("pursuer_0").moving_obstacles[0][:, 0].max()
        assert env.view("pursuer_0").position[0] >= front - 0.05  # pushed ahead, not passed
    assert info["pursuer_0"]["contacts_pursuer_obstacle"] >= 1


@pytest.mark.parametrize("dynamics", DYNAMICS)
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_default_configurations_keep_their_substeps(scenario, dynamics):
    env = pursuit_env.parallel_env(scenario=scenario, dynamics=dynamics)
    assert env.params.substeps == env.config.physics_substeps == 4


def test_more_substeps_can_still_be_asked_for():
    env = pursuit_env.parallel_env(scenario="dense", physics_substeps=9)
    assert env.params.substeps == 9


@pytest.mark.parametrize(
    ("kwargs", "what"),
    [
        ({"pursuer_speed": 1e3, "dt": 10.0}, "obstacle part"),
        ({"pursuer_speed": 5e3, "evader_speed": 0.1, "dt": 5.0}, "obstacle part"),
    ],
)
def test_absurd_configuration_is_refused(kwargs, what):
    sc = scene(obstacles=[box(5, -5, 5.05, 5)])
    with pytest.raises(ValueError, match=rf"dt=.*speed.*{MAX_SUBSTEPS}.*{what}.*lower dt"):
        _quiet_env(scenario=sc, **kwargs)


def test_absurd_head_on_is_refused_naming_dt():
    with pytest.raises(ValueError, match=r"dt=100.0 s.*another body"):
        _quiet_env(scenario="open", pursuer_speed=1e4, dt=100.0)


@pytest.mark.parametrize("dt", [0.1, 0.24, 1.0])
def test_single_integrator_evader_in_a_triple_team_is_kept_out(dt):
    """Its command is applied once per step, as in an all-single team, so sub-steps help."""
    sc = scene(obstacles=[box(WALL_X, -50, WALL_X + 0.05, 50)], spawn_box=[-20, -20, 20, 20])
    env = _quiet_env(
        scenario=sc,
        n_pursuers=1,
        dynamics="triple",
        evader_dynamics="single",
        evader_speed=5.0,
        dt=dt,
        max_time=1e6,
        space_limit=None,
    )
    for t, x0 in enumerate(np.linspace(3.5, 4.4, 4)):
        env.reset(seed=t, options={"positions": [[-15.0, 15.0], [x0, 0.0]]})
        for _ in range(int(4 / (5.0 * dt)) + 10):
            info = env.step({"pursuer_0": np.zeros(2), "evader_0": np.array([1.0, 0.0])})[4]
        assert env.view("evader_0").position[0] < WALL_X, (dt, x0, env.params.substeps)
        assert info["evader_0"]["contacts_evader_obstacle"] == 1  # the approach is counted
