"""The RL client libraries run the env unmodified: TorchRL (fast suite), BenchMARL and
RLlib (``make test-full``, which installs their extras). Each runs the example file
that the docs show, so a broken example cannot land."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import pytest

EXAMPLES = Path(__file__).resolve().parents[3] / "examples"


def _example(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # picklable classes (BenchMARL pickles its task)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("evader", [None, "gp"], ids=["evader-agent", "scripted-evader"])
def test_torchrl_specs_and_a_100_step_rollout(evader):
    pytest.importorskip("torchrl")
    from torchrl.envs.utils import check_env_specs

    env = _example("torchrl_rollout").make(evader)
    check_env_specs(env)
    td = env.rollout(100, break_when_any_done=False)
    assert td.batch_size == (100,)
    groups = ["pursuer"] if evader else ["pursuer", "evader"]
    assert list(env.group_map) == groups
    assert td["state"].shape[-1] == env.observation_spec["state"].shape[-1]
    info = td["next", "pursuer", "info"]
    assert info["time"].max() > 0 and info["capture_distance"].isfinite().all()


@pytest.mark.parametrize("evader", [None, "gp"], ids=["evader-agent", "scripted-evader"])
def test_torchrl_batched_env_specs_and_rollout(evader):
    pytest.importorskip("torchrl")
    import torch
    from torchrl.envs.utils import check_env_specs

    env = _example("torchrl_rollout").make_batched(8, evader, seed=4)
    check_env_specs(env)
    td = env.rollout(60, break_when_any_done=False)
    assert td.batch_size == (8, 60)
    groups = ["pursuer"] if evader else ["pursuer", "evader"]
    assert list(env.group_map) == groups
    assert td["next", "pursuer", "reward"].shape == (8, 60, 3, 1)
    assert td["next", "info", "outcome"].dtype == torch.int64
    assert td["next", "info", "time"].max() > 0


def test_torchrl_batched_env_is_the_vector_env_with_torchrl_resets():
    """The TorchRL rollout's frames are ``vector_env``'s (autoreset) steps, bit for bit:
    ``("next", ...)`` holds the final step at an episode end, the next frame's root the
    new episode's first observation (TorchRL's ``step_and_maybe_reset``)."""
    pytest.importorskip("torchrl")
    import numpy as np
    import torch

    import pursuit_env
    from pursuit_env.wrappers.torchrl import PursuitTorchRLEnv

    kw = {"scenario": "two_obstacles", "evader_policy": "gp", "max_cycles": 9}
    n_w, steps = 5, 40
    env = PursuitTorchRLEnv(n_w, **kw)
    env.set_seed(21)
    gen = torch.Generator().manual_seed(0)
    acts = torch.rand((steps, n_w, 3, 2), generator=gen) * 2 - 1
    frame = {"t": 0}

    def policy(td):
        td.set(("pursuer", "action"), acts[frame["t"]])
        frame["t"] += 1
        return td

    td = env.rollout(steps, policy=policy, break_when_any_done=False)
    venv = pursuit_env.vector_env(num_envs=n_w, **kw)
    obs, _ = venv.reset(seed=21)
    ends = 0
    for t in range(steps):
        assert np.array_equal(td[:, t]["pursuer", "observation"].numpy()[:, 0], obs["pursuer_0"])
        a = acts[t].numpy()
        obs, rew, term, trunc, infos = venv.step({f"pursuer_{i}": a[:, i] for i in range(3)})
        done = term["pursuer_0"] | trunc["pursuer_0"]
        nxt = td[:, t]["next"]
        assert np.array_equal(nxt["done"].numpy()[:, 0], done)
        assert np.array_equal(nxt["truncated"].numpy()[:, 0], trunc["pursuer_0"])
        final = np.where(done[:, None], infos["final_observation"]["pursuer_1"], obs["pursuer_1"])
        assert np.array_equal(nxt["pursuer", "observation"].numpy()[:, 1], final)
        assert np.array_equal(nxt["pursuer", "reward"].numpy()[:, 2, 0], rew["pursuer_2"])
        assert np.array_equal(nxt["info", "outcome"].numpy(), infos["outcome"])
        ends += int(done.sum())
    assert ends >= n_w * 4  # every world went through several episodes


@pytest.mark.full
def test_benchmarl_mappo_example_runs(tmp_path):
    pytest.importorskip("benchmarl")
    exp = _example("benchmarl_mappo").experiment(2000, "gp", str(tmp_path))
    exp.run()
    assert exp.total_frames >= 2000


@pytest.mark.full
def test_rllib_ppo_trains_two_iterations():
    pytest.importorskip("ray.rllib")
    results = _example("rllib_ppo").main(["--iterations", "2"])
    assert len(results) == 2
    assert all(r["env_runners"]["num_env_steps_sampled"] > 0 for r in results)
    assert "pursuer" in results[-1]["learners"]


def test_torchrl_batched_env_with_two_evaders():
    """Several evaders: the specs hold and a rollout crosses autoresets."""
    pytest.importorskip("torchrl")
    from torchrl.envs.utils import check_env_specs

    from pursuit_env.wrappers.torchrl import PursuitTorchRLEnv

    env = PursuitTorchRLEnv(3, scenario="open", n_evaders=2, max_time=30.0)
    check_env_specs(env)
    td = env.rollout(200, break_when_any_done=False)
    assert td.batch_size == (3, 200)
    assert td["next", "evader", "reward"].shape[2] == 2  # evader_0 and evader_1
    assert td["next", "done"].any()  # 30 s = 125 steps: every world ended and went on
