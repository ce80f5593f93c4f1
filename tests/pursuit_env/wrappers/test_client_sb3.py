"""SuperSuit + stable-baselines3 on the env: final infos kept, timeouts bootstrapped."""

from __future__ import annotations

import numpy as np
import pytest

import pursuit_env
from pursuit_env import Outcome

ss = pytest.importorskip("supersuit")
sb3 = pytest.importorskip("stable_baselines3")

from pursuit_env.wrappers.supersuit import pettingzoo_env_to_vec_env


def _env(max_cycles: int = 6) -> pursuit_env.PursuitEvasionEnv:
    return pursuit_env.parallel_env(
        scenario="two_obstacles", n_pursuers=3, evader_policy="gp", max_cycles=max_cycles
    )


def test_final_step_infos_survive_the_autoreset():
    venv = pettingzoo_env_to_vec_env(_env())
    venv.reset(seed=0)
    for _ in range(6):
        _, _, terms, truncs, infos = venv.step(np.zeros((3, 2), np.float32))
    assert truncs.all() and not terms.any()
    for info in infos:  # the timeout step, not the new episode's reset
        assert info["outcome"] == Outcome.TIMEOUT and info["time"] > 0
        assert info["TimeLimit.truncated"] is True
        assert info["terminal_observation"].shape == venv.observation_space.shape
    assert all(i["outcome"] == Outcome.RUNNING for i in venv.autoreset_infos)


def test_supersuit_alone_loses_them():
    """The behaviour the wrapper exists for (fails once SuperSuit fixes it upstream)."""
    venv = ss.pettingzoo_env_to_vec_env_v1(_env())
    venv.reset(seed=0)
    for _ in range(6):
        *_, infos = venv.step(np.zeros((3, 2), np.float32))
    assert all(i["outcome"] == Outcome.RUNNING for i in infos)
    assert not any("TimeLimit.truncated" in i for i in infos)


def test_ppo_learns_2048_steps_and_a_callback_sees_the_final_outcome():
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    class Outcomes(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.final: list[int] = []
            self.truncated = 0

        def _on_step(self) -> bool:
            for done, info in zip(self.locals["dones"], self.locals["infos"], strict=True):
                if done:
                    self.final.append(info["outcome"])
                    self.truncated += bool(info.get("TimeLimit.truncated"))
            return True

    venv = ss.concat_vec_envs_v1(
        pettingzoo_env_to_vec_env(_env(max_cycles=40)),
        2,
        num_cpus=0,
        base_class="stable_baselines3",
    )
    # no seed=: SuperSuit's ConcatVecEnv has no seed(), which SB3 would call
    model = PPO("MlpPolicy", venv, n_steps=256, batch_size=256, n_epochs=1, device="cpu")
    cb = Outcomes()
    model.learn(total_timesteps=2048, callback=cb)
    assert model.num_timesteps >= 2048
    assert cb.final and Outcome.RUNNING not in cb.final
    assert cb.truncated == cb.final.count(Outcome.TIMEOUT) > 0
