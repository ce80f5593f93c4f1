"""``vector_env(autoreset=False)`` and ``reset(mask=...)``: what TorchRL's batched envs need.

The manual mode must be the autoreset mode with the reset moved out of ``step``: the
same episodes, bit for bit.
"""

from __future__ import annotations

import numpy as np
import pytest

import pursuit_env
from pursuit_env import INFO_KEYS

N = 6
KW = {"scenario": "two_obstacles", "evader_policy": "gp", "max_cycles": 7}


def _acts(rng, agents, n=N):
    return {a: rng.uniform(-1.0, 1.0, (n, 2)).astype(np.float32) for a in agents}


def test_manual_reset_is_autoreset_with_the_reset_moved_out():
    auto = pursuit_env.vector_env(num_envs=N, **KW)
    manual = pursuit_env.vector_env(num_envs=N, autoreset=False, **KW)
    oa, _ = auto.reset(seed=11)
    om, _ = manual.reset(seed=11)
    rng = np.random.default_rng(0)
    for _ in range(3):  # then restart half the worlds: their episodes end 3 steps later
        acts = _acts(rng, auto.possible_agents)
        auto.step(acts)
        manual.step(acts)
    half = np.arange(N) % 2 == 1
    oa, _ = auto.reset(mask=half)
    om, _ = manual.reset(mask=half)
    for a in auto.possible_agents:
        assert np.array_equal(oa[a], om[a])
    resets = 0
    for _ in range(30):  # four episodes and more per world
        acts = _acts(rng, auto.possible_agents)
        oa, ra, ta, tra, ia = auto.step(acts)
        om, rm, tm, trm, im = manual.step(acts)
        assert "final_observation" not in im
        for a in auto.possible_agents:
            assert np.array_equal(ra[a], rm[a])
            assert np.array_equal(ta[a], tm[a]) and np.array_equal(tra[a], trm[a])
        for key in INFO_KEYS:
            assert np.array_equal(ia[key], im[key])
        ended = ta["pursuer_0"] | tra["pursuer_0"]
        assert np.array_equal(manual.done, ended)
        assert not auto.done.any()
        for a in auto.possible_agents:  # the manual rows hold the final step
            assert np.array_equal(om[a][ended], ia["final_observation"][a][ended])
            assert np.array_equal(om[a][~ended], oa[a][~ended])
        if ended.any():
            resets += 1
            with pytest.raises(RuntimeError, match="reset them"):
                manual.step(acts)
            before = {a: om[a].copy() for a in manual.possible_agents}
            om, im_reset = manual.reset(mask=manual.done)
            assert not manual.done.any()
            for a in auto.possible_agents:  # the ended worlds' next episode, as autoreset's
                assert np.array_equal(om[a], oa[a])
                assert np.array_equal(om[a][~ended], before[a][~ended])
            for key in INFO_KEYS:
                assert np.array_equal(im_reset[key][ended], auto.reset_infos[key][ended])
                assert np.array_equal(manual.reset_infos[key], auto.reset_infos[key])
            assert np.array_equal(manual.state(), auto.state())
    assert resets >= 6  # staggered: each half ends on its own steps


def test_partial_reset_leaves_the_other_worlds_alone():
    venv = pursuit_env.vector_env(num_envs=N, autoreset=False, **KW)
    twin = pursuit_env.vector_env(num_envs=N, autoreset=False, **KW)
    venv.reset(seed=5)
    twin.reset(seed=5)
    rng = np.random.default_rng(1)
    for _ in range(3):
        acts = _acts(rng, venv.possible_agents)
        obs, *_, infos = venv.step(acts)
        twin.step(acts)
    mask = np.zeros(N, bool)
    mask[[1, 4]] = True
    obs2, infos2 = venv.reset(seed=100, mask=mask)
    single = pursuit_env.parallel_env(**KW)
    for k in range(N):
        for a in venv.possible_agents:
            if mask[k]:  # reset world k is parallel_env seeded 100 + k
                assert np.array_equal(obs2[a][k], single.reset(seed=100 + k)[0][a])
            else:
                assert np.array_equal(obs2[a][k], obs[a][k])
    for key in INFO_KEYS:
        assert np.array_equal(infos2[key][~mask], infos[key][~mask])
    acts = _acts(rng, venv.possible_agents)  # the untouched worlds go on as the twin's
    o_v, r_v, *_ = venv.step(acts)
    o_t, r_t, *_ = twin.step(acts)
    for a in venv.possible_agents:
        assert np.array_equal(o_v[a][~mask], o_t[a][~mask])
        assert np.array_equal(r_v[a][~mask], r_t[a][~mask])


def test_bad_masks_are_refused_and_change_nothing():
    venv = pursuit_env.vector_env(num_envs=N, autoreset=False, **KW)
    with pytest.raises(ValueError, match="first reset"):
        venv.reset(seed=0, mask=np.eye(N, dtype=bool)[0])
    venv.reset(seed=0)
    for bad in (np.ones(N + 1, bool), np.ones(N), [1] * N, np.ones((N, 1), bool)):
        with pytest.raises(ValueError, match="mask"):
            venv.reset(mask=bad)
    fresh = pursuit_env.vector_env(num_envs=N, autoreset=False, **KW)
    fresh.reset(seed=0)
    assert np.array_equal(venv.state(), fresh.state())
    with pytest.raises(TypeError, match="autoreset"):
        pursuit_env.vector_env(num_envs=2, autoreset="yes")
