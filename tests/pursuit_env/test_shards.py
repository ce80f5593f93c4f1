"""vector_env(workers=W): the worlds split over processes, the same results bit for bit."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

import pursuit_env
from pursuit_env.shards import ShardedVectorEnv, shard_sizes


def _same(x: object, y: object, where: str) -> None:
    if isinstance(x, dict):
        assert isinstance(y, dict) and x.keys() == y.keys(), where
        for k in x:
            _same(x[k], y[k], f"{where}[{k}]")
    elif isinstance(x, tuple):
        assert isinstance(y, tuple) and len(x) == len(y), where
        for i, (u, v) in enumerate(zip(x, y, strict=True)):
            _same(u, v, f"{where}[{i}]")
    else:
        assert np.array_equal(np.asarray(x), np.asarray(y)), where
        assert np.asarray(x).dtype == np.asarray(y).dtype, where


def _run_both(kwargs: dict, n: int, workers: int, steps: int, seed: int) -> int:
    """Step the plain and the split env with the same random actions; returns episode ends."""
    plain = pursuit_env.vector_env(num_envs=n, **kwargs)
    split = pursuit_env.vector_env(num_envs=n, workers=workers, **kwargs)
    try:
        assert isinstance(split, ShardedVectorEnv)
        _same(plain.reset(seed=seed), split.reset(seed=seed), "reset")
        rng = np.random.default_rng(seed)
        ends = 0
        for t in range(steps):
            act = {a: rng.uniform(-1, 1, (n, 2)).astype(np.float32) for a in plain.agents}
            a, b = plain.step(act), split.step(act)
            _same(a, b, f"step {t}")
            _same(plain.state(), split.state(), f"state {t}")
            _same(plain.active, split.active, f"active {t}")
            ends += int(a[2][plain.agents[0]].sum() + a[3][plain.agents[0]].sum())
        _same(plain.reset_infos, split.reset_infos, "reset_infos")
        for k in (0, n - 1):
            agent = plain.agents[0]
            u, v = plain.view(k, agent), split.view(k, agent)
            for f in dataclasses.fields(u):
                x, y = getattr(u, f.name), getattr(v, f.name)
                _same(tuple(x) if isinstance(x, tuple) else x,
                      tuple(y) if isinstance(y, tuple) else y, f"view {k} {f.name}")  # fmt: skip
        return ends
    finally:
        plain.close()
        split.close()


def test_shard_sizes_cover_the_worlds() -> None:
    assert shard_sizes(7, 2) == [4, 3]
    assert shard_sizes(6, 3) == [2, 2, 2]
    assert sum(shard_sizes(129, 4)) == 129


def test_split_env_is_the_plain_env_with_scripted_pursuers() -> None:
    kwargs = {"scenario": "two_obstacles", "pursuer_policy": "becbvc", "init": "escapable",
                  "max_time": 8.0}  # fmt: skip
    ends = _run_both(kwargs, n=5, workers=2, steps=120, seed=11)
    assert ends > 0  # episodes ended and were reset inside the split env too


def test_split_env_is_the_plain_env_with_several_evaders_and_three_workers() -> None:
    kwargs = {"scenario": "two_obstacles", "n_evaders": 2, "evader_policy": "gp", "max_time": 6.0}
    ends = _run_both(kwargs, n=7, workers=3, steps=80, seed=3)
    assert ends > 0


def test_manual_reset_of_a_split_env() -> None:
    kw = {"scenario": "open", "evader_policy": "random", "max_time": 1.0}
    plain = pursuit_env.vector_env(num_envs=4, autoreset=False, **kw)
    split = pursuit_env.vector_env(num_envs=4, autoreset=False, workers=2, **kw)
    try:
        _same(plain.reset(seed=5), split.reset(seed=5), "reset")
        zero = {a: np.zeros((4, 2), np.float32) for a in plain.agents}
        while not plain.done.all():
            _same(plain.step(zero), split.step(zero), "step")
            _same(plain.done, split.done, "done")
        with pytest.raises(RuntimeError, match="have ended"):
            split.step(zero)
        mask = np.array([False, True, True, False])
        _same(plain.reset(mask=mask), split.reset(mask=mask), "masked reset")
        _same(plain.done, split.done, "done after reset")
    finally:
        plain.close()
        split.close()


def test_bad_actions_are_refused_before_any_shard_moves() -> None:
    env = pursuit_env.vector_env(num_envs=4, workers=2, scenario="open", evader_policy="gp")
    try:
        env.reset(seed=0)
        before = env.state().copy()
        pos = env.view(3, "pursuer_1").position.copy()
        bad = {a: np.zeros((4, 2), np.float32) for a in env.agents}
        bad["pursuer_1"][3, 0] = np.nan  # a world of the worker's shard
        with pytest.raises(ValueError, match=r"pursuer_1.*world 3"):
            env.step(bad)
        with pytest.raises(ValueError, match="missing"):
            env.step({"pursuer_0": np.zeros((4, 2))})
        assert np.array_equal(env.state(), before)
        assert np.array_equal(env.view(3, "pursuer_1").position, pos)
        env.step({a: np.zeros((4, 2), np.float32) for a in env.agents})  # still usable
    finally:
        env.close()


def test_a_worker_error_is_raised_with_its_type() -> None:
    env = pursuit_env.vector_env(num_envs=3, workers=3, scenario="open", evader_policy="gp")
    try:
        env.reset(seed=0)
        with pytest.raises(ValueError, match="positions"):
            env.reset(options={"positions": np.zeros((2, 2))})
        with pytest.raises(ValueError, match="index"):
            env.render(5)
        env.reset(seed=1)  # the pipes are still in step
    finally:
        env.close()


def test_bad_settings_are_refused() -> None:
    with pytest.raises(ValueError, match="workers"):
        pursuit_env.vector_env(num_envs=4, workers=0, scenario="open", evader_policy="gp")
    with pytest.raises(ValueError, match=r"workers must be in \[2, num_envs=2\]"):
        ShardedVectorEnv(2, 3, scenario="open", evader_policy="gp")

    class Unpicklable:
        def __init__(self) -> None:
            self.f = lambda: None

        def reset(self, seed: int | None = None) -> None: ...

        def act(self, view: object) -> np.ndarray:
            return np.zeros(2)

    with pytest.raises(ValueError, match=r"evader_policy .* cannot be sent to a worker"):
        pursuit_env.vector_env(num_envs=2, workers=2, scenario="open", evader_policy=Unpicklable())


def test_a_bad_env_setting_in_a_worker_is_raised_here() -> None:
    with pytest.raises(ValueError, match="scenario"):
        pursuit_env.vector_env(num_envs=2, workers=2, scenario="no-such-scenario")


def test_close_ends_the_workers_and_is_idempotent() -> None:
    env = ShardedVectorEnv(4, 2, scenario="open", evader_policy="gp")
    procs = list(env._procs)
    env.reset(seed=0)
    env.close()
    env.close()
    assert all(p.poll() is not None for p in procs)


def test_a_script_without_a_main_guard_can_split() -> None:
    code = (
        "import numpy as np, pursuit_env\n"
        "env = pursuit_env.vector_env(num_envs=2, workers=2, scenario='open', "
        "evader_policy='gp')\n"
        "obs, _ = env.reset(seed=0)\n"
        "env.step({a: np.zeros((2, 2)) for a in env.agents})\n"
        "print(obs['pursuer_0'].shape)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    assert out.stdout.strip() == "(2, 34)"  # open: 3 pursuers, 1 evader


def _speed_of(view_of, scale: float) -> float:
    """A per-world function: the evader's speed times ``scale`` (module level: it pickles)."""
    v = view_of("evader_0")
    return float(np.hypot(*v.velocities[v.index])) * scale


def test_map_worlds_runs_where_the_worlds_are():
    kw = {"scenario": "open", "evader_policy": None, "max_time": 5.0}
    plain = pursuit_env.vector_env(num_envs=5, **kw)
    split = pursuit_env.vector_env(num_envs=5, workers=2, **kw)
    try:
        for env in (plain, split):
            env.reset(seed=4)
            env.step({a: np.full((5, 2), 0.5, np.float32) for a in env.agents})
        data = [1.0, 2.0, 3.0, 4.0, 5.0]
        got = split.map_worlds(_speed_of, data)
        assert got == plain.map_worlds(_speed_of, data) and len(got) == 5 and got[4] > 0
        for env in (plain, split):
            with pytest.raises(ValueError, match=r"one item per world \(5\), got 2"):
                env.map_worlds(_speed_of, [1.0, 2.0])
    finally:
        plain.close()
        split.close()
