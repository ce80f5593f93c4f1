"""Infos are numeric, with the same keys at reset and every step; ids and render(mode)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pursuit_env
from pursuit_env import EVADER_INFO_KEYS, INFO_KEYS, Outcome
from pursuit_env.scenarios import BUILTIN


def _numeric(value: object, key: str = "", m: int = 1) -> bool:
    """A number; the per-evader keys: a float64 array with one entry per evader."""
    arr = np.asarray(value)
    if key in EVADER_INFO_KEYS:
        return arr.dtype == np.float64 and arr.shape == (m,)
    return arr.dtype.kind in "iuf" and arr.shape == ()


@pytest.mark.parametrize("scenario", sorted(BUILTIN))
@pytest.mark.parametrize("scripted", [False, True])
def test_reset_and_step_infos_have_the_same_numeric_keys(scenario, scripted):
    kw = {"evader_policy": "gp"} if scripted else {}
    env = pursuit_env.parallel_env(scenario=scenario, max_cycles=40, **kw)
    seen_outcomes = set()
    for seed in range(2):
        _, infos = env.reset(seed=seed)
        assert set(infos) == set(env.agents)
        steps = [infos]
        rng = np.random.default_rng(seed)
        while env.agents:
            acts = {a: rng.uniform(-1, 1, 2) for a in env.agents}
            *_, infos = env.step(acts)
            steps.append(infos)
        for infos in steps:
            for info in infos.values():
                assert tuple(info) == INFO_KEYS
                bad = {k: v for k, v in info.items() if not _numeric(v, k)}
                assert not bad, f"non-numeric infos {bad}"
                seen_outcomes.add(info["outcome"])
    assert Outcome.RUNNING in seen_outcomes and len(seen_outcomes) >= 2  # an end was seen


def test_contact_total_is_the_sum_and_outcome_codes_decode():
    env = pursuit_env.parallel_env(scenario="open", n_pursuers=2, max_cycles=30)
    env.reset(seed=0, options={"positions": [[0.0, 0.0], [1.0, 0.0], [8.0, 8.0]]})
    info = {}
    for _ in range(10):  # the two pursuers drive into each other
        *_, infos = env.step({"pursuer_0": [1, 0], "pursuer_1": [-1, 0], "evader_0": [0, 0]})
        info = infos["pursuer_0"]
    kinds = [k for k in INFO_KEYS if k.startswith("contacts_")]
    assert info["contacts_pursuer_pursuer"] >= 1
    assert info["contacts"] == sum(info[k] for k in kinds)
    assert pursuit_env.pursuer_contacts(info) >= 1 and not pursuit_env.is_success(info)
    assert Outcome(info["outcome"]).label == env.outcome == "running"
    assert math.isinf(info["encirclement_time"])  # two pursuers never encircle


def test_outcome_labels_round_trip():
    for o in Outcome:
        assert Outcome.from_label(o.label) is o
    with pytest.raises(ValueError, match="caught"):
        Outcome.from_label("caught")


def test_registered_ids_make_the_same_env():
    pettingzoo = pytest.importorskip("pettingzoo")
    if not hasattr(pettingzoo, "make"):
        pytest.skip("PettingZoo < 1.28 has no registry")
    ids = pursuit_env.env_ids()
    assert {f"pursuit_env/{s}-v0" for s in BUILTIN} <= set(ids)
    par = pettingzoo.make("parallel", "pursuit_env/table1-v0")
    ref = pursuit_env.parallel_env(scenario="two_obstacles", n_pursuers=3)
    o1, _ = par.reset(seed=3)
    o2, _ = ref.reset(seed=3)
    assert par.n_pursuers == 3 and all(np.array_equal(o1[a], o2[a]) for a in o2)
    aec = pettingzoo.make("aec", "pursuit_env/dense-v0", n_pursuers=5)
    aec.reset(seed=0)
    assert len(aec.agents) == 6


def test_render_accepts_and_ignores_a_mode():
    env = pursuit_env.parallel_env(scenario="open", render_mode="rgb_array")
    env.reset(seed=0)
    a, b = env.render(), env.render("human")
    assert a.shape == b.shape and a.ndim == 3
    env.close()
