"""``PursuitEvasionEnv.step_arrays`` is ``step`` without the per-agent dicts, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

import pursuit_env
from pursuit_env import INFO_KEYS
from tests.conftest import DYNAMICS, SCENARIOS


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("dynamics", DYNAMICS)
@pytest.mark.parametrize("evader", [None, "gp"])
def test_step_arrays_is_step(scenario, dynamics, evader):
    kw = {"scenario": scenario, "dynamics": dynamics, "max_cycles": 30}
    if evader:
        kw["evader_policy"] = evader
    a, b = pursuit_env.parallel_env(**kw), pursuit_env.parallel_env(**kw)
    a.reset(seed=3)
    b.reset(seed=3)
    rng = np.random.default_rng(1)
    while a.agents:
        u = rng.uniform(-1.3, 1.3, (len(a.agents), 2))  # some beyond the unit disk
        live = list(a.agents)
        o, r, te, tr, inf = a.step(dict(zip(live, u, strict=True)))
        o2, r2, te2, tr2, inf2 = b.step_arrays(u)
        assert o2.dtype == np.float32 and o2.shape == (len(live), o[live[0]].shape[0])
        for i, name in enumerate(live):
            assert np.array_equal(o[name], o2[i])
            assert r[name] == r2[i]
            assert te[name] == te2 and tr[name] == tr2
            assert [inf[name][k] for k in INFO_KEYS] == [inf2[k] for k in INFO_KEYS]
        assert a.agents == b.agents
    assert not b.agents


def test_step_arrays_refuses_bad_input_and_keeps_state():
    env = pursuit_env.parallel_env(scenario="two_obstacles", evader_policy="gp")
    env.reset(seed=0)
    before = env.state().copy()
    for bad, match in (
        (np.zeros((2, 2)), "shape"),
        (np.zeros(6), "shape"),
        (np.array([["a", "b"]] * 3), "numbers"),
        (np.array([[0.0, np.nan], [0.0, 0.0], [0.0, 0.0]]), "finite"),
    ):
        with pytest.raises(ValueError, match=match):
            env.step_arrays(bad)
        assert np.array_equal(env.state(), before)
    with pytest.raises(RuntimeError, match="reset"):
        pursuit_env.parallel_env().step_arrays(np.zeros((4, 2)))
