"""The safety shield (agents.shield): targets stay in B-ECBVC's safety cell, contact-free
Table I episodes for the shielded learned pursuers, make_policy and eval wiring."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pursuit_env
from agents import POLICIES, is_learned, make_policy
from agents.becbvc import BECBVC
from agents.geometry import nearest_point_in_convex, point_in_convex
from agents.shield import ShieldedPolicy, reached_velocity
from eval.grid import (
    CHECKPOINT_FILES,
    EVADERS,
    METHODS,
    SHIELD_SUFFIX,
    Grid,
    available,
    checkpoint_for,
    run_trial,
)
from pursuit_env.env_ids import env_ids

SCENARIOS = ["open", "two_obstacles", "dense", "corridor", "dynamic", "arena"]


class Scripted:
    """An inner Policy that returns the actions it is given (one per call)."""

    def __init__(self) -> None:
        self.next = np.zeros(2, np.float32)

    def reset(self, seed: int | None = None) -> None:
        """Nothing to forget."""

    def act(self, view: pursuit_env.AgentView) -> np.ndarray:
        """The action set in ``next``."""
        return self.next


def _unit(u: np.ndarray) -> np.ndarray:
    u = np.asarray(u, np.float64)
    n = math.hypot(u[0], u[1])
    return u / n if n > 1.0 else u


def _crowded_env(rng: np.random.Generator, dynamics: str) -> pursuit_env.PursuitEvasionEnv:
    """An env reset to a random configuration with the pursuers packed close together."""
    while True:
        scenario = SCENARIOS[int(rng.integers(len(SCENARIOS)))]
        n = int(rng.integers(2, 6))
        speed = float(rng.choice([0.3, 1.0, 2.0]))  # steps of 0.07, 0.24 and 0.48 m
        env = pursuit_env.parallel_env(
            scenario=scenario,
            n_pursuers=n,
            dynamics=dynamics,
            pursuer_speed=speed,
            evader_speed=0.1,
        )
        x0, y0, x1, y1 = env.params.pursuer_spawn
        for _ in range(50):
            c = rng.uniform((x0, y0), (x1, y1))
            pos = np.vstack(
                [
                    c + rng.uniform(-0.4, 0.4, (1, 2)) * n + rng.uniform(-0.5, 0.5, (n, 2)),
                    c + rng.uniform(-3, 3, (1, 2)),
                ]
            )
            reach = env.params.capture_radius + 0.6  # + r_i + r_e: a running episode's
            if np.hypot(*(pos[:-1] - pos[-1]).T).min() <= reach + 0.1:  # evader is farther
                continue
            try:
                env.reset(seed=int(rng.integers(2**31)), options={"positions": pos})
            except ValueError:
                continue
            return env


def test_single_integrator_targets_stay_in_the_safety_cell():
    """200+ random crowded views, random inner actions: the shielded one-step target is
    in the safety cell (1e-9 m), an inner target already inside is left unchanged, one
    outside becomes the cell's nearest point; and the env moves each pursuer exactly there."""
    rng = np.random.default_rng(20261216)
    views = changed = moved = 0
    while views < 200:
        env = _crowded_env(rng, "single")
        for _ in range(int(rng.integers(0, 3))):  # a few random steps: velocities, time
            if env.agents:
                env.step({a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents})
        if not env.agents:
            continue
        cells = {
            a: BECBVC(record_trace=False).safety_cell(env.view(a))
            for a in env.agents
            if a != "evader_0"
        }
        if not all(  # the theorem's premise: every pursuer starts in its cell
            c and point_in_convex(*env.view(a).position, c, 1e-9) for a, c in cells.items()
        ):
            continue
        acts, targets = {}, {}
        for a in env.agents:
            view = env.view(a)
            if view.role != "pursuer":
                acts[a] = np.zeros(2, np.float32)
                continue
            inner = Scripted()
            shielded = ShieldedPolicy(inner)
            shielded.reset(seed=0)
            scale = rng.choice([0.3, 1.0, 1.4])  # short, full and too long commands
            inner.next = (rng.uniform(-1, 1, 2) * scale).astype(np.float32)
            cell = cells[a]
            p = np.array(view.position, np.float64)
            step = view.speed_limit * view.dt
            t_in = p + _unit(inner.next) * step
            out = shielded.act(view)
            assert out.dtype == np.float32 and out.shape == (2,)
            t_out = p + _unit(out) * step
            assert point_in_convex(t_out[0], t_out[1], cell, 1e-9), (view.agent, t_out, cell)
            if point_in_convex(t_in[0], t_in[1], cell):
                assert np.array_equal(out, inner.next)
                assert shielded.interventions == 0
            else:
                assert float(np.hypot(*out.astype(np.float64))) <= 1.0 + 1e-6
                q = nearest_point_in_convex(t_in, cell)
                assert math.dist(q, t_out) < 1e-6
                assert shielded.interventions == 1
                changed += 1
            acts[a], targets[a] = out, t_out
            views += 1
        env.step(acts)
        after = env.view(env.possible_agents[0]).positions
        for a, t in targets.items():
            err = math.dist(after[env.possible_agents.index(a)], t)
            if env.params.scenario.moving_obstacles:  # a shuttle may push a robot
                moved += err < 1e-9
            else:  # nothing else can touch it: it lands on its target
                assert err < 1e-9, (a, err)
                moved += 1
    assert changed >= 40, f"only {changed} of {views} views needed the shield"
    assert moved >= 0.9 * views, f"the env took only {moved} of {views} pursuers to the target"


def _stop_point(view: pursuit_env.AgentView, v: np.ndarray) -> np.ndarray:
    """Where a robot at the view's position moving at ``v`` comes to rest (test's own copy
    of the braking model: delay dt (+ a/j for triple), then a_max)."""
    i = view.index
    a = float(view.accel_limits[i])
    tau = view.dt + (a / float(view.jerk_limits[i]) if view.dynamics == "triple" else 0.0)
    return np.asarray(view.position, float) + v * (tau + math.hypot(*v) / (2 * a))


def _model_velocity(view: pursuit_env.AgentView, u: np.ndarray) -> tuple[np.ndarray, bool]:
    """The velocity ``u`` drives toward in one step (velocity_action's model), and whether
    a limit (a_max for triple, v_max) cut it."""
    i = view.index
    u = _unit(u)
    a_max, v_max = float(view.accel_limits[i]), float(view.speed_limits[i])
    if view.dynamics == "double":
        acc, cut = u * a_max, False
    else:
        acc = np.asarray(view.acceleration, float) + u * float(view.jerk_limits[i]) * view.dt
        cut = math.hypot(*acc) > a_max
        acc = acc * min(1.0, a_max / max(math.hypot(*acc), 1e-300))
    v = np.asarray(view.velocity, float) + acc * view.dt
    cut = cut or math.hypot(*v) > v_max
    return v * min(1.0, v_max / max(math.hypot(*v), 1e-300)), cut


@pytest.mark.parametrize("dynamics", ["double", "triple"])
def test_higher_order_stopping_points(dynamics):
    """Double and triple integrators: an inner command whose stopping point lies in the
    safety cell is unchanged; a replaced one's stopping point is in the cell whenever the
    command is not saturated (the velocity it asks for is reachable within the step)."""
    rng = np.random.default_rng(7 if dynamics == "double" else 8)
    views = changed = reachable = 0
    while views < 120:
        env = _crowded_env(rng, dynamics)
        for _ in range(int(rng.integers(1, 4))):  # some velocity and acceleration
            if env.agents:
                env.step({a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents})
        for a in [a for a in env.agents if a != "evader_0"]:
            view = env.view(a)
            cell = BECBVC(record_trace=False).safety_cell(view)
            if not cell or not point_in_convex(*view.position, cell, 1e-9):
                continue
            inner = Scripted()
            inner.next = (rng.uniform(-1, 1, 2) * rng.choice([0.3, 1.0])).astype(np.float32)
            out = ShieldedPolicy(inner).act(view)
            views += 1
            v_in, _ = _model_velocity(view, inner.next)
            s_in = _stop_point(view, v_in)
            if point_in_convex(s_in[0], s_in[1], cell):
                assert np.array_equal(out, inner.next)
                continue
            changed += 1
            assert not np.array_equal(out, inner.next)
            v_out, cut = _model_velocity(view, out)
            if float(np.hypot(*out.astype(float))) < 1.0 - 1e-6 and not cut:
                reachable += 1
                s_out = _stop_point(view, v_out)
                assert point_in_convex(s_out[0], s_out[1], cell, 1e-7), (a, s_out, cell)
    assert changed >= 20 and reachable >= 5, (views, changed, reachable)


def test_reached_velocity_is_the_double_integrators_next_velocity():
    """The shield's model of a command is the env's own step for a double integrator
    (while the speed limit does not cut in: the env clips at every sub-step)."""
    env = pursuit_env.parallel_env(
        scenario="open", n_pursuers=3, dynamics="double", pursuer_speed=3.0
    )
    env.reset(seed=3)
    rng = np.random.default_rng(3)
    for _ in range(3):
        views = {a: env.view(a) for a in env.agents if a != "evader_0"}
        acts = {a: (rng.uniform(-1, 1, 2) * 0.5).astype(np.float32) for a in env.agents}
        expect = {a: reached_velocity(v, acts[a]) for a, v in views.items()}
        env.step(acts)
        for a, v in expect.items():
            assert np.allclose(env.view(a).velocity, v, atol=1e-9)


def test_a_robot_outside_its_cell_heads_back_in():
    """A pursuer placed inside a teammate's buffer (outside its own safety cell) ignores an
    inner command that pushes it deeper and moves to the point of its cell nearest to it."""
    env = pursuit_env.parallel_env(scenario="open", n_pursuers=2)
    env.reset(seed=0, options={"positions": [[5.0, 5.0], [5.55, 5.0], [12.0, 12.0]]})
    view = env.view("pursuer_0")
    cell = BECBVC(record_trace=False).safety_cell(view)
    assert cell and not point_in_convex(5.0, 5.0, cell, 1e-6)
    inner = Scripted()
    inner.next = np.array([1.0, 0.0], np.float32)  # straight at the teammate
    out = ShieldedPolicy(inner).act(view)
    q = nearest_point_in_convex((5.0, 5.0), cell)
    step = view.speed_limit * view.dt
    want = np.subtract(q, (5.0, 5.0)) / step
    want /= max(1.0, float(np.hypot(*want)))
    assert out[0] < 0 and np.allclose(out, want, atol=1e-6)


TABLE1 = env_ids()["pursuit_env/table1-v0"]


def _table1_rows(method: str, evader: str, seeds: list[int]) -> list[dict]:
    """``run_trial`` rows (eval's own rollout) of Table I episodes."""
    grid = Grid([method], [evader], [TABLE1["scenario"]], [TABLE1["n_pursuers"]], trials=1)
    rows = []
    for seed in seeds:
        spec = {**grid.specs()[0], "seed": seed}
        rows.append(run_trial(spec))
    return rows


def _need(method: str, evader: str) -> None:
    if not available(method, evader):
        pytest.skip(f"{method} has no usable checkpoint against {evader} here")


@pytest.mark.parametrize("evader", ["random", "gp"])
def test_maddpg_shield_table1_sample_has_no_contacts(evader):
    """A seeded sample of Table I episodes: the shielded MADDPG never touches anything."""
    _need("maddpg-shield", evader)
    seeds = sorted(np.random.default_rng(11).choice(100, 4, replace=False).tolist())
    for row in _table1_rows("maddpg-shield", evader, seeds):
        assert row["collisions"] == 0, row
        assert row["min_obstacle_distance"] >= 0.3 and row["min_pursuer_distance"] >= 0.6, row


@pytest.mark.full
@pytest.mark.parametrize("method", ["maddpg-shield", "sb3-shield"])
@pytest.mark.parametrize("evader", EVADERS)
def test_shielded_table1_has_no_contacts(method, evader):
    """All 100 Table I seeds, every evader: zero pursuer contacts in every episode."""
    _need(method, evader)
    rows = _table1_rows(method, evader, list(range(100)))
    assert [r["seed"] for r in rows if r["collisions"]] == []


@pytest.mark.parametrize("name", ["becbvc", "direct", "random"])
def test_shield_refuses_policies_that_are_not_learned(name):
    with pytest.raises(ValueError, match=repr(name)):
        make_policy(name, shield=True)


def test_shield_flag_and_learned_rule():
    with pytest.raises(TypeError, match="shield"):
        make_policy("maddpg", shield="yes")
    assert is_learned("maddpg") and is_learned("sb3")
    assert not any(is_learned(n) for n in ("becbvc", "becbvc-mpc", "am", "gp"))
    with pytest.raises(ValueError, match="nope"):
        is_learned("nope")
    with pytest.raises(TypeError, match="Policy"):
        ShieldedPolicy(object())
    with pytest.raises(ValueError, match="margin"):
        ShieldedPolicy(Scripted(), margin=-1.0)


def test_shielded_policy_refuses_a_bad_inner_action():
    inner = Scripted()
    inner.next = np.array([np.nan, 0.0], np.float32)
    env = pursuit_env.parallel_env(scenario="open", n_pursuers=2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="Scripted"):
        ShieldedPolicy(inner).act(env.view("pursuer_0"))


def test_make_policy_shield_wraps_the_checkpointed_actor():
    ckpt = checkpoint_for("maddpg", "random")
    if ckpt is None:
        pytest.skip("no shipped maddpg checkpoint")
    pytest.importorskip("torch")
    pol = make_policy("maddpg", shield=True, checkpoint=str(ckpt))
    assert isinstance(pol, ShieldedPolicy) and type(pol.inner).__name__ == "LearnedPursuer"


def test_every_learned_method_has_a_shield_variant_on_its_checkpoints():
    assert set(CHECKPOINT_FILES) >= {"maddpg", "sb3"}
    for m in CHECKPOINT_FILES:
        assert METHODS[m + SHIELD_SUFFIX] == (m, {"shield": True})
        assert is_learned(m) or m not in POLICIES
        for e in EVADERS:
            assert checkpoint_for(m + SHIELD_SUFFIX, e) == checkpoint_for(m, e)
            assert available(m + SHIELD_SUFFIX, e) == available(m, e)
    assert checkpoint_for("becbvc-paper", "gp") is None
