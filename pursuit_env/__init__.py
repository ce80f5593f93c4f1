"""Multi-robot pursuit-evasion among obstacles: a PettingZoo env on pymunk.

>>> import pursuit_env
>>> env = pursuit_env.parallel_env(scenario="dense", n_pursuers=4)
>>> obs, infos = env.reset(seed=0)
"""

from __future__ import annotations

from typing import Any

from pursuit_env.config import EnvConfig
from pursuit_env.env import EVADER_INFO_KEYS, INFO_KEYS, PursuitEvasionEnv
from pursuit_env.env_ids import env_ids, gym_env_ids, register_env_ids, register_gym_env_ids
from pursuit_env.outcome import Outcome, is_success, pursuer_contacts
from pursuit_env.registry import make_registered_policy, policy_names, register_policy
from pursuit_env.scenarios import Scenario, load_scenario
from pursuit_env.shards import ShardedVectorEnv, vector_env
from pursuit_env.single import SingleRoleEnv, gym_env
from pursuit_env.vector import PursuitVectorEnv
from pursuit_env.view import AgentView, encode

__all__ = [
    "EVADER_INFO_KEYS",
    "INFO_KEYS",
    "AgentView",
    "EnvConfig",
    "Outcome",
    "PursuitEvasionEnv",
    "PursuitVectorEnv",
    "Scenario",
    "ShardedVectorEnv",
    "SingleRoleEnv",
    "encode",
    "env",
    "env_ids",
    "gym_env",
    "gym_env_ids",
    "is_success",
    "load_scenario",
    "make_registered_policy",
    "parallel_env",
    "policy_names",
    "pursuer_contacts",
    "raw_env",
    "register_policy",
    "vector_env",
]

__version__ = "0.1.0"


def parallel_env(render_mode: str | None = None, **kwargs: Any) -> PursuitEvasionEnv:
    """The pursuit-evasion ParallelEnv; keywords are EnvConfig's fields."""
    return PursuitEvasionEnv(EnvConfig.from_kwargs(render_mode=render_mode, **kwargs))


def env(render_mode: str | None = None, **kwargs: Any) -> Any:
    """The AEC form of ``parallel_env``, same arguments.

    PettingZoo's conversion, with each action checked at its own agent's turn (see
    ``pursuit_env.aec``): a refused action raises and leaves nothing buffered.
    """
    from pursuit_env.aec import aec_env

    return aec_env(parallel_env(render_mode=render_mode, **kwargs))


raw_env = env

register_env_ids()
register_gym_env_ids()
