"""Controllers that plug into pursuit_env: pursuers, baselines and evaders.

>>> from agents import make_policy
>>> pol = make_policy("random")
>>> pol.reset(seed=0)
"""

from __future__ import annotations

import importlib
from typing import Any

from agents.base import Policy, velocity_action
from pursuit_env.registry import entry_point_targets

__all__ = ["POLICIES", "Policy", "make_policy", "velocity_action"]

POLICIES: dict[str, str] = entry_point_targets()
"""Policy names and the class each builds (``module:attr``): the ``pursuit_env.policies``
entry points of the installed packages (this project's are in its ``pyproject.toml``)."""


def make_policy(name: str, **params: Any) -> Policy:
    """Build the policy registered as ``name`` with its parameters.

    ``make_policy("becbvc", dynamics="triple")`` (or ``"double"``) gives the B-ECBVC
    with the B-spline MPC (``"becbvc-mpc"``).
    """
    if not POLICIES:
        raise ImportError("no policies are registered: install the package (pip install -e .)")
    if name not in POLICIES:
        raise ValueError(f"unknown policy {name!r}; available: {sorted(POLICIES)}")
    if name == "becbvc" and params.get("dynamics", "single") in ("double", "triple"):
        name = "becbvc-mpc"  # higher-order dynamics: the B-spline MPC (Section V)
    elif name == "becbvc":
        params.pop("dynamics", None)
    module, attr = POLICIES[name].split(":")
    return getattr(importlib.import_module(module), attr)(**params)
