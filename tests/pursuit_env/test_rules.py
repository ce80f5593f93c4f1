"""The rules in one place (pursuit_env.rules): reward terms, termination rules, the example."""

from __future__ import annotations

import dataclasses
import importlib.util
import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest

import pursuit_env
from pursuit_env import Outcome
from pursuit_env.rules import Progress, RewardTerm, Step, Termination

ROOT = Path(__file__).resolve().parents[2]


def _example():
    spec = importlib.util.spec_from_file_location(
        "custom_reward", ROOT / "examples/custom_reward.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _rollout(env, seed, steps=60):
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(steps):
        if not env.agents:
            break
        acts = {a: rng.uniform(-1, 1, 2) for a in env.agents}
        _, r, _, _, info = env.step(acts)
        out.append((r, info))
    return out


def _angular_gap(pos, n):
    """The example's gap, written out per evader in plain Python (the oracle)."""
    e = pos[n]
    angles = sorted(math.atan2(p[1] - e[1], p[0] - e[0]) for p in pos[:n])
    gaps = [b - a for a, b in itertools.pairwise(angles)]
    gaps.append(angles[0] + 2 * math.pi - angles[-1])
    return max(gaps)


@pytest.mark.parametrize("seed", range(4))
def test_the_example_term_adds_exactly_its_value_to_the_default_reward(seed):
    term = _example().AngularGap(0.5)
    kw = {"scenario": "two_obstacles", "n_pursuers": 3, "evader_policy": "gp"}
    base = pursuit_env.parallel_env(**kw)
    new = pursuit_env.parallel_env(**kw, reward_terms=("defaults", term))
    assert [t.name for t in new.reward_terms][-1] == "AngularGap"
    a, b = _rollout(base, seed), _rollout(new, seed)
    assert len(a) == len(b) > 10
    new.reset(seed=seed)
    rng = np.random.default_rng(seed)
    last = _angular_gap(new.robot_state()[0], 3)
    for (ra, _), (rb, _) in zip(a, b, strict=True):
        new.step({x: rng.uniform(-1, 1, 2) for x in new.agents})
        now = _angular_gap(new.robot_state()[0], 3)
        for agent in ra:
            assert rb[agent] == pytest.approx(ra[agent] + 0.5 * (last - now), abs=1e-5)
        last = now


def test_the_example_trains_mappo_and_records_the_term_by_name(tmp_path):
    out = _example().main(["--steps", "2048", "--out", str(tmp_path / "run")])
    assert (out / "mappo.pt").is_file()
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["extra"]["reward_terms"] == ["defaults", "AngularGap(0.5)"]
    from agents import make_policy

    pol = make_policy("mappo", checkpoint=str(out / "mappo.pt"))  # loads as data
    env = pursuit_env.parallel_env(scenario="two_obstacles", n_pursuers=3, evader_policy="gp")
    env.reset(seed=0)
    pol.reset(seed=0)
    assert np.isfinite(pol.act(env.view("pursuer_0"))).all()


def test_terms_are_selected_by_name_and_weighted_by_their_field():
    kw = {"scenario": "open", "n_pursuers": 3, "evader_policy": "random"}
    only = pursuit_env.parallel_env(**kw, reward_terms=("progress",), reward_progress=2.0)
    assert [repr(t) for t in only.reward_terms] == ["Progress(2)"]
    full = pursuit_env.parallel_env(**kw, reward_progress=2.0, reward_capture=0.0)
    assert [t.name for t in full.reward_terms] == ["Progress", "Escape", "Collision"]
    default = pursuit_env.parallel_env(**kw)
    same = pursuit_env.parallel_env(**kw, reward_terms=("defaults",))
    a, b = _rollout(default, 3), _rollout(same, 3)
    assert [r for r, _ in a] == [r for r, _ in b]
    # progress alone: the reward is 2 x the d_c closed
    only.reset(seed=5)
    last = None
    rng = np.random.default_rng(5)
    for _ in range(20):
        _, r, _, _, info = only.step({a: rng.uniform(-1, 1, 2) for a in only.agents})
        dc = info["pursuer_0"]["capture_distance"]
        if last is not None:
            assert r["pursuer_0"] == pytest.approx(2.0 * (last - dc), abs=1e-6)
        last = dc


@pytest.mark.parametrize(
    ("value", "words"),
    [
        ("progress", "must be a list"),
        (("progres",), "unknown term name 'progres'"),
        ((42,), "is not a RewardTerm"),
        ((Progress,), "is not a RewardTerm"),
    ],
)
def test_bad_reward_terms_are_refused_naming_the_field(value, words):
    with pytest.raises(ValueError, match="reward_terms") as err:
        pursuit_env.parallel_env(scenario="open", reward_terms=value)
    assert words in str(err.value)


class _Zone(Termination):
    """The evader escapes by reaching the disk of radius 2 m round (15, 15)."""

    outcome = Outcome.ESCAPED

    def __call__(self, s: Step) -> np.ndarray:
        e = s.positions[:, s.n]
        return np.hypot(e[:, 0] - 15.0, e[:, 1] - 15.0) <= 2.0


class _Time(RewardTerm):
    """Robot: ``-weight`` every step (a time penalty for everyone)."""

    kind = "robot"

    def value(self, s, before, now):
        return np.full(s.positions.shape[:2], -self.weight)


def _zone_scenario():
    return dataclasses.replace(
        pursuit_env.load_scenario("open"), name="zone", terminations=(_Zone(),),
        reward_terms=(_Time(0.25),),
    )  # fmt: skip


@pytest.mark.parametrize("num_envs", [1, 4])
def test_a_scenarios_termination_and_reward_term_run_in_every_engine(num_envs):
    sc = _zone_scenario()
    start = np.array([[0.0, 0.0], [0.0, 5.0], [5.0, 0.0], [15.0, 11.0]])
    kw = {"scenario": sc, "n_pursuers": 3, "reward_terms": ()}  # the scenario's term alone
    env = pursuit_env.parallel_env(**kw)
    env.reset(seed=0, options={"positions": start})
    up = {a: np.zeros(2) for a in env.agents}
    up["evader_0"] = np.array([0.0, 1.0])
    steps = 0
    while env.agents:
        _, r, te, _, info = env.step(up)
        steps += 1
    assert info["evader_0"]["outcome"] == Outcome.ESCAPED
    assert te["evader_0"]
    e = env.robot_state()[0][3]
    assert math.hypot(e[0] - 15, e[1] - 15) <= 2.0  # ended by the zone, not the limit
    assert r == dict.fromkeys(r, -0.25)
    venv = pursuit_env.vector_env(num_envs=num_envs, autoreset=False, **kw)
    venv.reset(seed=0, options={"positions": start})
    acts = {a: np.zeros((num_envs, 2)) for a in venv.possible_agents}
    acts["evader_0"][:, 1] = 1.0
    for _ in range(steps):
        _, vr, vte, _, vinfo = venv.step(acts)
    assert vte["evader_0"].all()
    assert (vinfo["outcome"] == Outcome.ESCAPED).all()
    np.testing.assert_allclose(vr["pursuer_0"], r["pursuer_0"], atol=1e-6)


def test_team_terms_are_zero_sum_over_several_evaders():
    env = pursuit_env.parallel_env(
        scenario="open", n_pursuers=4, n_evaders=2, reward_terms=("progress", "encirclement"),
        reward_encirclement=0.5,
    )  # fmt: skip
    for r, _ in _rollout(env, 11, steps=40):
        shared = r["pursuer_0"]
        assert all(r[f"pursuer_{i}"] == shared for i in range(4))
        assert shared == pytest.approx(-(r.get("evader_0", 0.0) + r.get("evader_1", 0.0)), abs=1e-6)


def test_the_exit_term_pays_the_evader_per_metre_it_heads_out_of_the_space_limit():
    box = (-10.0, -10.0, 10.0, 10.0)
    kw = {"scenario": "open", "n_pursuers": 2, "space_limit": box, "reward_terms": ("exit",)}
    env = pursuit_env.parallel_env(**kw, reward_exit=1.5)
    start = {"positions": [[-8.0, 0.0], [-8.0, 3.0], [8.0, 0.0]]}  # the evader 2 m from x = 10
    env.reset(seed=0, options=start)
    total_e = total_p = 0.0
    for _ in range(100):
        go = {
            a: np.array([1.0, 0.0]) if a.startswith("evader") else np.zeros(2) for a in env.agents
        }
        _, r, term, _, info = env.step(go)
        total_e += r["evader_0"]
        total_p += r["pursuer_0"]
        if term["evader_0"]:
            break
    assert int(info["evader_0"]["outcome"]) == Outcome.ESCAPED
    step = env.unwrapped.params.speed[-1] * env.unwrapped.params.dt  # at most [m]
    assert 1.5 * 2.0 <= total_e <= 1.5 * (2.0 + step) + 1e-9  # 2 m closed, then just past
    assert total_p == pytest.approx(-total_e)  # zero-sum
    # no space limit: the term pays nothing
    free = pursuit_env.parallel_env(**{**kw, "space_limit": None}, reward_exit=1.5)
    free.reset(seed=0, options=start)
    _, r, *_ = free.step({a: np.array([1.0, 0.0]) for a in free.agents})
    assert set(r.values()) == {0.0}
