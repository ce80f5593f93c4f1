"""A native stable-baselines3 ``VecEnv`` on the batched env: parameter sharing.

Each agent of each world is one slot (slot ``k * n + i`` is agent i of world k), so one SB3
policy is shared by every agent, each agent's transitions being samples of the same
single-agent problem. The agents are one side: the pursuers with a scripted evader
(``evader_policy=``), or the evaders with scripted pursuers (``pursuer_policy=``).

>>> import pursuit_env
>>> from pursuit_env.wrappers.sb3 import SB3VecEnv
>>> venv = SB3VecEnv(pursuit_env.vector_env(4, scenario="two_obstacles", evader_policy="gp"))
>>> venv.num_envs                       # 4 worlds x 3 pursuers
12

At an episode end (every slot of that world ``done``) each slot's info holds the final
step's infos, ``terminal_observation``, and ``TimeLimit.truncated = True`` where the
episode was truncated (``max_time``), not terminated, so SB3 bootstraps the value there.
``seed(s)`` then ``reset()`` seeds world k with ``s + k`` (SB3's calling order).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from pursuit_env.env import EVADER_INFO_KEYS, INFO_KEYS
from pursuit_env.vector import PursuitVectorEnv


class SB3VecEnv(VecEnv):
    """SB3 ``VecEnv`` of a ``PursuitVectorEnv`` whose agents are one side (module docstring).

    Args:
        venv: the batched env; its agents all pursuers, or all evaders.
        obs_scale: optional per-feature factors; slots see ``(obs * obs_scale)`` as float32.
    """

    def __init__(self, venv: PursuitVectorEnv, obs_scale: np.ndarray | None = None) -> None:
        """Wrap ``venv`` (see the class docstring)."""
        agents = list(venv.possible_agents)
        sides = {a.rsplit("_", 1)[0] for a in agents}
        if len(sides) != 1:
            raise ValueError(
                "SB3VecEnv needs one side scripted (evader_policy=... or pursuer_policy=...): "
                f"its slots share one policy, but the env's agents are {agents}"
            )
        self.venv = venv
        self.agents = agents
        self.n_agents = len(agents)
        space = venv.observation_space(agents[0])
        if obs_scale is not None:
            obs_scale = np.asarray(obs_scale, dtype=np.float64)
            if obs_scale.shape != space.shape or not np.isfinite(obs_scale).all():
                raise ValueError(
                    f"obs_scale must be {space.shape[0]} finite numbers, got shape "
                    f"{obs_scale.shape}"
                )
        self.obs_scale = obs_scale
        super().__init__(venv.num_envs * self.n_agents, space, venv.action_space(agents[0]))
        self._actions: np.ndarray | None = None

    # ------------------------------------------------------------------ VecEnv API
    def reset(self) -> np.ndarray:
        """Reset every world (world k seeded ``s + k`` after ``seed(s)``)."""
        seed = self._seeds[0]
        obs, infos = self.venv.reset(seed=seed)
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = self._slot_infos(infos)
        return self._slots(obs)

    def step_async(self, actions: np.ndarray) -> None:
        """Keep the ``(num_envs, 2)`` slot actions for ``step_wait``."""
        self._actions = np.asarray(actions)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
        """Step every world; returns slot observations, rewards, dones and infos."""
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        u = self._actions.reshape(self.venv.num_envs, self.n_agents, -1)
        self._actions = None
        acts = {a: u[:, i] for i, a in enumerate(self.agents)}
        obs, rew, term, trunc, infos = self.venv.step(acts)
        rewards = np.stack([rew[a] for a in self.agents], axis=1).reshape(-1)
        te = np.stack([term[a] for a in self.agents], axis=1).reshape(-1)
        tr = np.stack([trunc[a] for a in self.agents], axis=1).reshape(-1)
        done = te | tr
        slot_infos = self._slot_infos(infos)
        if done.any():
            final = self._slots(infos["final_observation"])
            for s in np.flatnonzero(done).tolist():
                slot_infos[s]["terminal_observation"] = final[s]
                if tr[s] and not te[s]:
                    slot_infos[s]["TimeLimit.truncated"] = True
        return self._slots(obs), rewards, done, slot_infos

    def _slots(self, per_agent: dict[str, np.ndarray]) -> np.ndarray:
        x = np.stack([per_agent[a] for a in self.agents], axis=1)
        x = x.reshape(self.num_envs, -1)
        if self.obs_scale is not None:
            x = (x * self.obs_scale).astype(np.float32)
        return x

    def _slot_infos(self, infos: dict[str, Any]) -> list[dict]:
        cols = [list(infos[k]) if k in EVADER_INFO_KEYS else infos[k].tolist() for k in INFO_KEYS]
        rows = [dict(zip(INFO_KEYS, vals, strict=True)) for vals in zip(*cols, strict=True)]
        return [dict(rows[k]) for k in range(self.venv.num_envs) for _ in range(self.n_agents)]

    def close(self) -> None:
        """Close the worlds."""
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        """One frame per world (not per slot), with ``render_mode='rgb_array'``."""
        return [self.venv.render(index=k) for k in range(self.venv.num_envs)]

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """The attribute of the batched env, once per requested slot."""
        value = getattr(self.venv, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        """Not supported: the worlds share one configuration."""
        raise AttributeError(f"SB3VecEnv cannot set {attr_name!r} per slot")

    def env_method(self, method_name: str, *args: Any, indices: Any = None, **kwargs: Any) -> list:
        """Call a method of the batched env, once per requested slot."""
        out = getattr(self.venv, method_name)(*args, **kwargs)
        return [out for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        """No gymnasium wrappers inside."""
        return [False for _ in self._get_indices(indices)]
