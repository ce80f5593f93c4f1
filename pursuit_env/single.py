"""A Gymnasium env of one role: one learning robot, the other side scripted.

>>> import pursuit_env
>>> env = pursuit_env.gym_env(role="evader", scenario="two_obstacles", n_pursuers=3)
>>> obs, info = env.reset(seed=0)       # obs: (obs_dim,) float32, evader_0's
>>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

| role | the agent | the other side | constraints |
|---|---|---|---|
| ``"evader"`` | ``evader_0`` | ``pursuer_policy`` (default ``"becbvc"``) | one evader: ``n_evaders`` 1 (or unset); ``evader_policy`` unset |
| ``"pursuer"`` | ``pursuer_0`` | ``evader_policy`` (default ``"gp"``) | one pursuer: ``n_pursuers`` 1 (or unset); ``pursuer_policy`` unset |

Every other keyword is ``parallel_env``'s (``EnvConfig``). A setting outside the table
(``n_pursuers=3`` with ``role="pursuer"``, a scripted policy for the learning role,
``n_evaders=2`` with ``role="evader"``) raises a ValueError naming the keyword: this env
has exactly one learning robot and never chooses the others' actions for it.

The spaces are the agent's: ``Box(-inf, inf, (obs_dim,), float32)`` observations and
``Box(-1, 1, (2,), float32)`` actions (command / limit). The reward is the agent's
reward of the parallel env, ``terminated`` / ``truncated`` its flags, ``info`` its
infos (numeric, the same keys at reset and at every step: ``pursuit_env.INFO_KEYS`` and
``EVADER_INFO_KEYS``). ``reset(seed=s)`` is ``parallel_env.reset(seed=s)``; the scripted
robots' policies are reset from the env's generator (docs/environment.md).

Registered with Gymnasium as ``pursuit_env/Evader-v0`` and ``pursuit_env/Pursuer-v0``
(``gymnasium.make("pursuit_env/Evader-v0", scenario="dense")``: keywords pass through).
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium
import numpy as np

from pursuit_env.config import EnvConfig
from pursuit_env.env import FPS, PursuitEvasionEnv

ROLES = ("evader", "pursuer")
"""The roles a single-role env learns."""

DEFAULT_OPPONENT = {"evader": "becbvc", "pursuer": "gp"}
"""The scripted side's policy when none is given: B-ECBVC pursuers against a learning
evader, the greedy evader (``gp``, the one the shipped checkpoints default to) against a
learning pursuer."""


def role_kwargs(role: str, kwargs: dict[str, Any]) -> dict[str, Any]:
    """``parallel_env`` keywords of ``role``'s env: ``kwargs`` with the scripted side set.

    Raises ValueError naming the keyword when ``kwargs`` does not fit one learning
    robot of ``role`` (see the module docstring).
    """
    if not isinstance(role, str) or role not in ROLES:
        raise ValueError(f"role must be one of {ROLES}, got {role!r}")
    kw = dict(kwargs)
    other = "pursuer" if role == "evader" else "evader"
    own_key, other_key = f"{role}_policy", f"{other}_policy"
    count_key = "n_evaders" if role == "evader" else "n_pursuers"
    if kw.get(own_key) is not None:
        raise ValueError(
            f"gym_env(role={role!r}) learns the {role}: {own_key} must be None, "
            f"got {kw[own_key]!r} (script the {other}s with {other_key}=)"
        )
    if kw.get(f"{own_key}_kwargs"):
        raise ValueError(
            f"gym_env(role={role!r}) learns the {role}: {own_key}_kwargs must be None, "
            f"got {kw[f'{own_key}_kwargs']!r}"
        )
    kw.pop(own_key, None)
    kw.pop(f"{own_key}_kwargs", None)
    count = kw.get(count_key)
    if count is None:
        kw[count_key] = 1
    elif isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count != 1:
        raise ValueError(
            f"gym_env(role={role!r}) has one learning {role}: {count_key} must be 1 (or "
            f"unset), got {count!r}; with several use parallel_env or vector_env"
        )
    if kw.get(other_key) is None:
        kw[other_key] = DEFAULT_OPPONENT[role]
    return kw


class SingleRoleEnv(gymnasium.Env):
    """One learning robot of ``role`` in a ``PursuitEvasionEnv`` (see the module).

    Args:
        role: ``"evader"`` (learn ``evader_0`` against scripted pursuers) or
            ``"pursuer"`` (learn ``pursuer_0`` against scripted evaders).
        render_mode: None, ``"rgb_array"`` or ``"human"``.
        **kwargs: ``parallel_env`` keywords (``EnvConfig`` fields).
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["human", "rgb_array"],
        "render_fps": FPS,
    }

    def __init__(self, role: str = "evader", render_mode: str | None = None, **kwargs: Any):
        """Build the parallel env of ``role`` (``role_kwargs``) and take its agent's spaces."""
        kw = role_kwargs(role, kwargs)
        self.role = role
        """``"evader"`` or ``"pursuer"``."""
        self.parallel = PursuitEvasionEnv(EnvConfig.from_kwargs(render_mode=render_mode, **kw))
        """The ParallelEnv underneath (one agent)."""
        self.agent = self.parallel.possible_agents[0]
        """The learning robot's agent name: ``evader_0`` or ``pursuer_0``."""
        assert self.parallel.possible_agents == [self.agent]
        self.render_mode = render_mode
        self.observation_space = self.parallel.observation_space(self.agent)
        self.action_space = self.parallel.action_space(self.agent)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode (``parallel_env.reset(seed=, options=)``): obs, infos."""
        super().reset(seed=seed)
        obs, infos = self.parallel.reset(seed=seed, options=options)
        self._np_random = self.parallel.np_random  # one generator: the env's
        return obs[self.agent].copy(), infos[self.agent]

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One step dt [s] with the agent's ``action`` (2,); the scripted side acts inside."""
        a = self.agent
        obs, rewards, terms, truncs, infos = self.parallel.step({a: action})
        return obs[a].copy(), float(rewards[a]), bool(terms[a]), bool(truncs[a]), infos[a]

    def render(self) -> np.ndarray | None:
        """The parallel env's ``render()``: an HxWx3 uint8 array with ``"rgb_array"``."""
        return self.parallel.render()

    def close(self) -> None:
        """Release the window, if any; safe to call more than once."""
        self.parallel.close()


def gym_env(role: str = "evader", render_mode: str | None = None, **kwargs: Any) -> SingleRoleEnv:
    """The Gymnasium env of one learning robot of ``role`` (``SingleRoleEnv``).

    ``role="evader"``: ``evader_0`` learns against ``pursuer_policy`` (default
    ``"becbvc"``); ``role="pursuer"``: ``pursuer_0`` (``n_pursuers`` 1) learns against
    ``evader_policy`` (default ``"gp"``). Other keywords are ``parallel_env``'s.
    """
    return SingleRoleEnv(role=role, render_mode=render_mode, **kwargs)
