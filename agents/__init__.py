"""Controllers that plug into pursuit_env: pursuers, baselines and evaders.

>>> from agents import make_policy
>>> pol = make_policy("random")
>>> pol.reset(seed=0)
"""

from __future__ import annotations

import importlib
from typing import Any

from agents.base import Policy, velocity_action

__all__ = ["POLICIES", "Policy", "make_policy", "velocity_action"]

POLICIES: dict[str, str] = {
    "am": "agents.baselines:AreaMinimisation",
    "becbvc": "agents.becbvc:BECBVC",
    "becbvc-mpc": "agents.mpc:BECBVCMPC",
    "direct": "agents.direct:DirectPursuer",
    "gp": "agents.evaders:GreedyEvader",
    "human": "agents.human:HumanEvader",
    "maddpg": "agents.learned:LearnedPursuer",
    "mcp": "agents.evaders:CentroidEvader",
    "oavc": "agents.baselines:ObstacleAwareVoronoi",
    "pfp": "agents.evaders:PotentialFieldEvader",
    "random": "agents.evaders:RandomEvader",
    "sb3": "agents.learned:SB3Pursuer",
    "sh": "agents.baselines:SurroundHunt",
}
"""Policy names and the class each builds (``module:attr``)."""


def make_policy(name: str, **params: Any) -> Policy:
    """Build the policy registered as ``name`` with its parameters.

    ``make_policy("becbvc", dynamics="triple")`` (or ``"double"``) gives the B-ECBVC
    with the B-spline MPC (``"becbvc-mpc"``).
    """
    if name not in POLICIES:
        raise ValueError(f"unknown policy {name!r}; available: {sorted(POLICIES)}")
    if name == "becbvc" and params.get("dynamics", "single") in ("double", "triple"):
        name = "becbvc-mpc"  # higher-order dynamics: the B-spline MPC (Section V)
    elif name == "becbvc":
        params.pop("dynamics", None)
    module, attr = POLICIES[name].split(":")
    return getattr(importlib.import_module(module), attr)(**params)
