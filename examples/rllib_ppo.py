"""RLlib: multi-agent PPO with one policy shared by every pursuer, scripted evader.

    python examples/rllib_ppo.py [--iterations 2] [--evader gp]

The env goes in unmodified through RLlib's ``ParallelPettingZooEnv`` (new API stack);
every ``pursuer_i`` maps to the module ``"pursuer"``.
"""

from __future__ import annotations

import argparse
from typing import Any

import ray
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
from ray.rllib.core.rl_module.rl_module import RLModuleSpec
from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
from ray.tune.registry import register_env

import pursuit_env


def _make(env_config: dict[str, Any]) -> ParallelPettingZooEnv:
    return ParallelPettingZooEnv(pursuit_env.parallel_env(**env_config))


def config(evader: str = "gp", batch: int = 500) -> PPOConfig:
    """PPO on the Table I setting, one shared pursuer module, sampling in the driver."""
    register_env("pursuit_env_table1", _make)
    env_config = {"scenario": "two_obstacles", "n_pursuers": 3, "evader_policy": evader}
    return (
        PPOConfig()
        .environment("pursuit_env_table1", env_config=env_config)
        .multi_agent(
            policies={"pursuer"},
            policy_mapping_fn=lambda agent_id, episode, **kw: "pursuer",
        )
        .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={"pursuer": RLModuleSpec()}))
        .env_runners(num_env_runners=0)
        .training(train_batch_size_per_learner=batch, minibatch_size=batch // 4, num_epochs=2)
    )


def main(argv: list[str] | None = None) -> list[dict]:
    """Train ``--iterations`` PPO iterations; print the env steps sampled per iteration."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=2)
    parser.add_argument("--evader", default="gp")
    args = parser.parse_args(argv)
    ray.init(num_cpus=2, include_dashboard=False, ignore_reinit_error=True)
    try:
        algo = config(args.evader).build_algo()
        results = [algo.train() for _ in range(args.iterations)]
        for i, r in enumerate(results):
            print(f"iteration {i + 1}: env steps {r['env_runners']['num_env_steps_sampled']}")
        algo.stop()
        return results
    finally:
        ray.shutdown()


if __name__ == "__main__":
    main()
