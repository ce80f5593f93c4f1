"""BenchMARL: MAPPO on the pursuers through a small custom Task, with BenchMARL unmodified.

    python examples/benchmarl_mappo.py [--frames 3000] [--evader gp] [--out DIR]

BenchMARL's own PettingZoo task loads only PettingZoo's bundled envs, so this file
defines ``PursuitTask`` (a ``benchmarl.environments.common.TaskClass``) that builds our
ParallelEnv, with a scripted evader, wrapped by TorchRL's ``PettingZooWrapper``. The
experiment is BenchMARL's MAPPO with its default YAML configs, shortened to ``--frames``.
"""

from __future__ import annotations

import argparse
import copy
import math
import tempfile
from collections.abc import Callable
from typing import Any

from benchmarl.algorithms import MappoConfig
from benchmarl.environments.common import TaskClass
from benchmarl.experiment import Experiment, ExperimentConfig
from benchmarl.models.mlp import MlpConfig
from torchrl.data import Composite
from torchrl.envs import EnvBase
from torchrl.envs.libs.pettingzoo import PettingZooWrapper

import pursuit_env


def _only(spec: Composite, groups: list[str], key: str) -> Composite:
    """The entries ``(group, key)`` of ``spec``, every other entry dropped."""
    spec = spec.clone()
    for group in groups:
        for k in list(spec[group].keys()):
            if k != key:
                del spec[group][k]
    if "state" in spec.keys():  # noqa: SIM118 (a torchrl Composite)
        del spec["state"]
    return spec


class PursuitTask(TaskClass):
    """The pursuers of ``pursuit_env`` as one BenchMARL group; config = env keywords."""

    def get_env_fun(
        self, num_envs: int, continuous_actions: bool, seed: int | None, device: Any
    ) -> Callable[[], EnvBase]:
        """A maker of the TorchRL-wrapped env (BenchMARL batches it with SerialEnv)."""
        config = copy.deepcopy(self.config)
        return lambda: PettingZooWrapper(
            env=pursuit_env.parallel_env(**config), return_state=True, seed=seed, device=device
        )

    def supports_continuous_actions(self) -> bool:
        """Actions are Box(-1, 1, (2,))."""
        return True

    def supports_discrete_actions(self) -> bool:
        """No discrete actions."""
        return False

    def has_render(self, env: EnvBase) -> bool:
        """No video in this example."""
        return False

    def max_steps(self, env: EnvBase) -> int:
        """Steps in an evaluation episode: max_time / dt."""
        params = pursuit_env.parallel_env(**self.config).params
        return math.ceil(params.max_time / params.dt - 1e-9)

    def group_map(self, env: EnvBase) -> dict[str, list[str]]:
        """TorchRL's grouping (agents by name prefix: ``pursuer``)."""
        return env.group_map

    def state_spec(self, env: EnvBase) -> Composite | None:
        """The env's global state (``env.state()``)."""
        return Composite({"state": env.observation_spec["state"].clone()})

    def action_mask_spec(self, env: EnvBase) -> Composite | None:
        """No action masks."""
        return None

    def observation_spec(self, env: EnvBase) -> Composite:
        """Each group's observation."""
        return _only(env.observation_spec, list(env.group_map), "observation")

    def info_spec(self, env: EnvBase) -> Composite | None:
        """Each group's infos (the env's numeric metrics)."""
        return _only(env.observation_spec, list(env.group_map), "info")

    def action_spec(self, env: EnvBase) -> Composite:
        """Each group's action."""
        return env.full_action_spec

    @staticmethod
    def env_name() -> str:
        """The name BenchMARL files results under."""
        return "pursuit_env"


def experiment(frames: int, evader: str, out: str, seed: int = 0) -> Experiment:
    """BenchMARL's MAPPO experiment on the Table I setting, ``frames`` frames long."""
    task = PursuitTask(
        "table1", {"scenario": "two_obstacles", "n_pursuers": 3, "evader_policy": evader}
    )
    config = ExperimentConfig.get_from_yaml()
    config.max_n_frames = frames
    config.on_policy_collected_frames_per_batch = min(1000, frames)
    config.on_policy_n_minibatch_iters = 1
    config.on_policy_minibatch_size = 200
    config.evaluation = False
    config.loggers = ["csv"]
    config.checkpoint_at_end = False
    config.save_folder = out
    config.sampling_device = config.train_device = "cpu"
    return Experiment(
        task=task,
        algorithm_config=MappoConfig.get_from_yaml(),
        model_config=MlpConfig.get_from_yaml(),
        critic_model_config=MlpConfig.get_from_yaml(),
        seed=seed,
        config=config,
    )


def main(argv: list[str] | None = None) -> None:
    """Run the short MAPPO experiment and print how many frames it collected."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=3000)
    parser.add_argument("--evader", default="gp")
    parser.add_argument("--out", default=None, help="results folder (default: a temp dir)")
    args = parser.parse_args(argv)
    out = args.out or tempfile.mkdtemp(prefix="benchmarl-")
    exp = experiment(args.frames, args.evader, out)
    exp.run()
    print(f"frames collected: {exp.total_frames}; results in {out}")


if __name__ == "__main__":
    main()
