"""SuperSuit's vector env of a ParallelEnv, with the final step's infos kept.

SuperSuit 3.11's ``pettingzoo_env_to_vec_env_v1`` resets a finished episode inside
``step`` and merges the new episode's reset infos over the final step's: a callback
then reads ``outcome == RUNNING`` where the episode was captured, and no
``TimeLimit.truncated`` reaches stable-baselines3, so PPO does not bootstrap the value
at a ``max_time`` timeout (it treats the timeout as a true end).

``pettingzoo_env_to_vec_env`` is a drop-in for SuperSuit's function:

>>> import supersuit as ss, pursuit_env
>>> from pursuit_env.wrappers.supersuit import pettingzoo_env_to_vec_env
>>> env = pursuit_env.parallel_env(scenario="two_obstacles", evader_policy="gp")
>>> venv = ss.concat_vec_envs_v1(pettingzoo_env_to_vec_env(env), 2, base_class="stable_baselines3")

At an episode end each slot's info is the final step's (with SuperSuit's
``terminal_observation``), plus ``TimeLimit.truncated = True`` where the episode was
truncated and not terminated (SB3's convention); the new episode's reset infos are kept
in ``autoreset_infos``.
"""

from __future__ import annotations

from typing import Any

from supersuit.vector.markov_vector_wrapper import MarkovVectorEnv


class FinalInfoMarkovVectorEnv(MarkovVectorEnv):
    """SuperSuit's ``MarkovVectorEnv`` whose autoreset does not overwrite final infos."""

    def __init__(self, par_env: Any, black_death: bool = False) -> None:
        super().__init__(par_env, black_death=black_death)
        self._in_step = False
        self.autoreset_infos: list[dict] = []
        """The reset infos of the episode begun by the last autoreset."""

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple:
        """Reset; inside ``step`` (an autoreset) the reset infos go to ``autoreset_infos``."""
        obs, infos = super().reset(seed=seed, options=options)
        if self._in_step:
            self.autoreset_infos = infos
            return obs, [{} for _ in infos]
        return obs, infos

    def step(self, actions: Any) -> tuple:
        """SuperSuit's step, then ``TimeLimit.truncated`` on truncated-only slots."""
        self._in_step = True
        try:
            obs, rews, terms, truncs, infos = super().step(actions)
        finally:
            self._in_step = False
        for info, term, trunc in zip(infos, terms, truncs, strict=True):
            if trunc and not term:
                info["TimeLimit.truncated"] = True
        return obs, rews, terms, truncs, infos


def pettingzoo_env_to_vec_env(par_env: Any, black_death: bool = False) -> MarkovVectorEnv:
    """``supersuit.pettingzoo_env_to_vec_env_v1`` with the final step's infos kept."""
    return FinalInfoMarkovVectorEnv(par_env, black_death=black_death)


__all__ = ["FinalInfoMarkovVectorEnv", "pettingzoo_env_to_vec_env"]
