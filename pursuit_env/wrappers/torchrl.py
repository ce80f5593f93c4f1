"""A TorchRL batched env (``batch_size=(N,)``) on the natively batched ``vector_env``.

>>> from pursuit_env.wrappers.torchrl import PursuitTorchRLEnv
>>> env = PursuitTorchRLEnv(num_envs=64, scenario="two_obstacles", evader_policy="gp")
>>> td = env.rollout(100, break_when_any_done=False)      # (64, 100) frames
>>> td["next", "pursuer", "reward"].shape
torch.Size([64, 100, 3, 1])

The N worlds are one TorchRL env, stepped in one call (``vector_env(autoreset=False)``:
TorchRL resets ended worlds itself, through ``_reset`` with a ``"_reset"`` mask, and
only those worlds are reset). Keys, with ``n`` pursuers:

* ``("pursuer", "observation")``: ``(N, n, obs_dim)`` float32, ``("pursuer", "action")``:
  ``(N, n, 2)`` in [-1, 1], ``("pursuer", "reward")``: ``(N, n, 1)`` float32. The same
  for the group ``"evader"`` (one agent) when the evader is learned (no
  ``evader_policy``). The groups are TorchRL's ``PettingZooWrapper``'s (agents by name
  prefix), so code written for that wrapper reads these keys.
* ``"done"``, ``"terminated"``, ``"truncated"``: ``(N, 1)`` bool, at the root only: an
  episode ends for every agent at once (as ``VmasEnv``'s).
* ``"state"``: ``(N, state_dim)`` float32, the global state (MAPPO's critic input).
* ``("info", key)`` for each ``pursuit_env.INFO_KEYS``: ``(N,)`` float64 or int64, the
  env's numeric infos once per world (``"outcome"`` is the ``Outcome`` code).

``set_seed(s)`` makes the next full reset seed world k with ``s + k``; later resets
continue each world's own stream, so a run is reproducible from ``s``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from pursuit_env.env import EVADER_INFO_KEYS, INFO_KEYS
from pursuit_env.rules import INT_INFO_KEYS
from pursuit_env.vector import PursuitVectorEnv


class PursuitTorchRLEnv(EnvBase):
    """``num_envs`` worlds of ``parallel_env(**kwargs)`` as one TorchRL env (module doc).

    Args:
        num_envs: the number of worlds N (the env's ``batch_size`` is ``(N,)``).
        **kwargs: every keyword of ``pursuit_env.parallel_env``.
    """

    def __init__(self, num_envs: int, **kwargs: Any) -> None:
        """Build the batched env and its specs (see the class docstring)."""
        venv = PursuitVectorEnv(num_envs, autoreset=False, **kwargs)
        super().__init__(batch_size=torch.Size([venv.num_envs]), device="cpu")
        self.venv = venv
        """The ``PursuitVectorEnv`` (``autoreset=False``) behind this env."""
        self.group_map: dict[str, list[str]] = {}
        """Group -> its agents, in order (``"pursuer"``, and ``"evader"`` if learned)."""
        for a in venv.possible_agents:
            self.group_map.setdefault(a.rsplit("_", 1)[0], []).append(a)
        self._seed: int | None = None
        self._started = False
        self._info_dtypes: dict[str, torch.dtype] = {}
        self._make_specs()

    def _make_specs(self) -> None:
        n_w = self.venv.num_envs
        obs_groups, act_groups, rew_groups = {}, {}, {}
        for group, agents in self.group_map.items():
            m = len(agents)
            dim = self.venv.observation_space(agents[0]).shape[0]
            shape = (n_w, m)
            obs_groups[group] = Composite(
                observation=Unbounded((*shape, dim), dtype=torch.float32), shape=shape
            )
            act_groups[group] = Composite(
                action=Bounded(-1.0, 1.0, (*shape, 2), dtype=torch.float32), shape=shape
            )
            rew_groups[group] = Composite(
                reward=Unbounded((*shape, 1), dtype=torch.float32), shape=shape
            )
        self._info_dtypes = {
            key: torch.int64 if key in INT_INFO_KEYS else torch.float64 for key in INFO_KEYS
        }
        per = (n_w, self.venv.params.n_evaders)  # the per-evader keys: one column each
        info = Composite(
            {
                key: Unbounded(per if key in EVADER_INFO_KEYS else (n_w,), dtype=dt)
                for key, dt in self._info_dtypes.items()
            },
            shape=(n_w,),
        )
        state_dim = int(self.venv.state_space.shape[0])
        self.observation_spec = Composite(
            **obs_groups,
            state=Unbounded((n_w, state_dim), dtype=torch.float32),
            info=info,
            shape=(n_w,),
        )
        self.action_spec = Composite(**act_groups, shape=(n_w,))
        self.reward_spec = Composite(**rew_groups, shape=(n_w,))
        flag = Categorical(2, (n_w, 1), dtype=torch.bool)
        self.done_spec = Composite(
            done=flag.clone(), terminated=flag.clone(), truncated=flag.clone(), shape=(n_w,)
        )

    # ------------------------------------------------------------------ TorchRL hooks
    def _set_seed(self, seed: int | None) -> None:
        """The next full reset seeds world k with ``seed + k``."""
        self._seed = None if seed is None else int(seed)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDictBase:
        """Reset every world, or the worlds ``tensordict["_reset"]`` marks."""
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():  # noqa: SIM118 (a TensorDict)
            mask = tensordict.get("_reset").reshape(-1).numpy().astype(bool)
            if not self._started:  # the first reset starts every world
                mask = None
        seed, self._seed = self._seed, None
        obs, infos = self.venv.reset(seed=seed, mask=mask)
        self._started = True
        done = torch.from_numpy(self.venv.done.copy()).unsqueeze(-1)
        out = self._observation_td(obs, infos)
        out.set("done", done)
        out.set("terminated", done.clone())
        out.set("truncated", done.clone())
        return out

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Step every world with ``tensordict[(group, "action")]``."""
        actions: dict[str, np.ndarray] = {}
        for group, agents in self.group_map.items():
            act = tensordict.get((group, "action")).detach().numpy()
            for i, a in enumerate(agents):
                actions[a] = act[:, i]
        obs, rewards, terms, truncs, infos = self.venv.step(actions)
        out = self._observation_td(obs, infos)
        for group, agents in self.group_map.items():
            rew = np.stack([rewards[a] for a in agents], axis=1)[..., None]
            out.set((group, "reward"), torch.from_numpy(rew))
        first = self.venv.possible_agents[0]
        term = torch.from_numpy(terms[first].copy()).unsqueeze(-1)
        trunc = torch.from_numpy(truncs[first].copy()).unsqueeze(-1)
        out.set("terminated", term)
        out.set("truncated", trunc)
        out.set("done", term | trunc)
        return out

    def _observation_td(
        self, obs: dict[str, np.ndarray], infos: dict[str, np.ndarray]
    ) -> TensorDict:
        n_w = self.venv.num_envs
        out = TensorDict({}, batch_size=[n_w])
        for group, agents in self.group_map.items():  # (N, agents) batches, as the specs
            block = np.stack([obs[a] for a in agents], axis=1)
            sub = TensorDict({"observation": torch.from_numpy(block)}, batch_size=block.shape[:2])
            out.set(group, sub)
        out.set("state", torch.from_numpy(self.venv.state()))
        info = TensorDict(
            {
                key: torch.as_tensor(np.asarray(infos[key]), dtype=dt)
                for key, dt in self._info_dtypes.items()
            },
            batch_size=[n_w],
        )
        out.set("info", info)
        return out

    def render(self, index: int = 0) -> np.ndarray | None:
        """Draw world ``index`` (with ``render_mode="rgb_array"``; see ``vector_env``)."""
        return self.venv.render(index)

    def close(self, *, raise_if_closed: bool = True) -> None:
        """Close the worlds."""
        self.venv.close()
        super().close(raise_if_closed=raise_if_closed)
