"""Versioned env ids in PettingZoo's registry (PettingZoo >= 1.28).

Importing ``pursuit_env`` registers, in both the parallel and the AEC registry:

| id | keywords |
|---|---|
| ``pursuit_env/<scenario>-v0`` for each built-in scenario | ``scenario=<scenario>`` |
| ``pursuit_env/table1-v0`` | the paper's Table I setting: ``two_obstacles``, 3 pursuers |

>>> import pettingzoo, pursuit_env
>>> env = pettingzoo.make("parallel", "pursuit_env/dense-v0", n_pursuers=4)

Keywords given to ``make`` override the id's. PettingZoo 1.25-1.27 have no registry;
there ``pursuit_env.parallel_env`` / ``pursuit_env.env`` are the way in, as always.

And in Gymnasium's registry, the single-role envs (``pursuit_env.single``):

| id | keywords |
|---|---|
| ``pursuit_env/Evader-v0`` | ``role="evader"``: ``evader_0`` learns, B-ECBVC pursuers |
| ``pursuit_env/Pursuer-v0`` | ``role="pursuer"``: ``pursuer_0`` learns, a ``gp`` evader |

>>> import gymnasium, pursuit_env
>>> env = gymnasium.make("pursuit_env/Evader-v0", scenario="dense", n_pursuers=4)
"""

from __future__ import annotations

from typing import Any

from pursuit_env.scenarios import BUILTIN

NAMESPACE = "pursuit_env"
VERSION = 0


def env_ids() -> dict[str, dict[str, Any]]:
    """Every registered id and the keywords it stands for."""
    ids = {f"{NAMESPACE}/{name}-v{VERSION}": {"scenario": name} for name in sorted(BUILTIN)}
    ids[f"{NAMESPACE}/table1-v{VERSION}"] = {"scenario": "two_obstacles", "n_pursuers": 3}
    return ids


def register_env_ids() -> bool:
    """Register ``env_ids()`` with PettingZoo; False where PettingZoo has no registry."""
    try:
        from pettingzoo import aec_registry, parallel_registry, register
    except ImportError:  # PettingZoo < 1.28
        return False
    for env_id, kwargs in env_ids().items():
        if env_id not in parallel_registry:  # a second import registers nothing twice
            register("parallel", env_id, "pursuit_env:parallel_env", kwargs=dict(kwargs))
        if env_id not in aec_registry:
            register("aec", env_id, "pursuit_env:env", kwargs=dict(kwargs))
    return True


def gym_env_ids() -> dict[str, dict[str, Any]]:
    """Every id registered with Gymnasium and the keywords it stands for."""
    return {
        f"{NAMESPACE}/Evader-v{VERSION}": {"role": "evader"},
        f"{NAMESPACE}/Pursuer-v{VERSION}": {"role": "pursuer"},
    }


def register_gym_env_ids() -> None:
    """Register ``gym_env_ids()`` with Gymnasium (``pursuit_env.single.SingleRoleEnv``)."""
    import gymnasium

    for env_id, kwargs in gym_env_ids().items():
        if env_id not in gymnasium.registry:  # a second import registers nothing twice
            gymnasium.register(
                id=env_id, entry_point="pursuit_env.single:SingleRoleEnv", kwargs=dict(kwargs)
            )
