"""The RL client libraries run the env unmodified: TorchRL (fast suite), BenchMARL and
RLlib (``make test-full``, which installs their extras). Each runs the example file
that the docs show, so a broken example cannot land."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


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
