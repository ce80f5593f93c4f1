"""Controllers that plug into pursuit_env: pursuers, baselines and evaders.

>>> from agents import make_policy
>>> pol = make_policy("random")
>>> pol.reset(seed=0)
"""

from __future__ import annotations

import functools
import importlib
import inspect
from collections.abc import Callable
from pathlib import Path
from typing import Any

from agents.base import Policy, velocity_action
from pursuit_env.registry import entry_point_targets, register_resolver

__all__ = [
    "POLICIES",
    "SHIELD_SUFFIX",
    "Policy",
    "is_learned",
    "make_learned_evader",
    "make_policy",
    "resolve_policy",
    "resolved_names",
    "velocity_action",
]

POLICIES: dict[str, str] = entry_point_targets()
"""Policy names and the class each builds (``module:attr``): the ``pursuit_env.policies``
entry points of the installed packages (this project's are in its ``pyproject.toml``)."""


SHIELD_SUFFIX = "-shield"
"""``<learned method>-shield``: that learned pursuer inside the safety shield."""


def _policy_class(name: str) -> Any:
    """The class (or factory) registered as ``name``."""
    module, attr = POLICIES[name].split(":")
    return getattr(importlib.import_module(module), attr)


@functools.cache
def is_learned(name: str) -> bool:
    """Whether the policy registered as ``name`` is learned: built from a ``checkpoint=``.

    Every learned pursuer (``maddpg``, ``sb3`` and any other registered one) takes its
    trained weights as a ``checkpoint`` parameter; no hand-written controller does.
    """
    if name not in POLICIES:
        raise ValueError(f"unknown policy {name!r}; available: {sorted(POLICIES)}")
    try:
        params = inspect.signature(_policy_class(name)).parameters
    except (TypeError, ValueError):  # no signature to read: not a learned policy
        return False
    return "checkpoint" in params


def make_policy(name: str, shield: bool = False, **params: Any) -> Policy:
    """Build the policy registered as ``name`` with its parameters.

    ``make_policy("becbvc", dynamics="triple")`` (or ``"double"``) gives the B-ECBVC
    with the B-spline MPC (``"becbvc-mpc"``). ``shield=True`` wraps a learned pursuer
    (``is_learned``) in ``agents.shield.ShieldedPolicy``, which keeps each of its steps
    inside B-ECBVC's safety cell; for any other policy it raises ValueError.

    A learned pursuer made without ``checkpoint=`` loads the one trained against
    ``evader`` (a keyword of ``make_policy`` only; default ``"gp"``,
    ``agents.shipped.DEFAULT_EVADER``), found by ``agents.shipped.default_checkpoint``:
    in ``$PURSUIT_CHECKPOINTS``, else the repository's ``checkpoints/``, else the shipped
    actors. ``make_policy("maddpg", evader="mcp")``; ``evader=`` with ``checkpoint=``
    raises ValueError.
    """
    if not POLICIES:
        raise ImportError("no policies are registered: install the package (pip install -e .)")
    if name not in POLICIES:
        raise ValueError(f"unknown policy {name!r}; available: {sorted(POLICIES)}")
    if not isinstance(shield, bool):
        raise TypeError(f"shield must be True or False, got {shield!r}")
    if shield:
        if not is_learned(name):
            learned = [n for n in sorted(POLICIES) if is_learned(n)]
            raise ValueError(
                f"shield=True: {name!r} is not a learned policy (the shield wraps the "
                f"learned pursuers: {learned})"
            )
        from agents.shield import ShieldedPolicy

        return ShieldedPolicy(make_policy(name, **params))
    if "evader" in params or params.get("checkpoint") is None:
        params = _with_default_checkpoint(name, params)
    if name == "becbvc" and params.get("dynamics", "single") in ("double", "triple"):
        name = "becbvc-mpc"  # higher-order dynamics: the B-spline MPC (Section V)
    elif name == "becbvc":
        params.pop("dynamics", None)
    return _policy_class(name)(**params)


def _with_default_checkpoint(name: str, params: dict[str, Any]) -> dict[str, Any]:
    """``params`` with a learned policy's ``checkpoint`` filled in from ``evader``."""
    if not is_learned(name):
        return params
    from agents.shipped import DEFAULT_EVADER, default_checkpoint

    params = dict(params)
    evader = params.pop("evader", DEFAULT_EVADER)
    if params.get("checkpoint") is not None:
        raise ValueError(
            f"{name}: give checkpoint= or evader= (the checkpoint trained against it), "
            f"not both (checkpoint={params['checkpoint']!r}, evader={evader!r})"
        )
    params["checkpoint"] = str(default_checkpoint(name, evader))
    return params


def make_learned_evader(name: str, checkpoint: str | Path | None = None) -> Policy:
    """The learned evader ``name`` (``learned-<method>``, ``agents.shipped``) as a Policy.

    Its checkpoint (``checkpoint=``, else ``agents.shipped.learned_evader_checkpoint``)
    must be an evader's (``agents.identify``: role ``"evader"``); it is run by the
    method that trained it (``make_policy(method, checkpoint=...)``). Raises ValueError
    when there is no such evader, CheckpointError naming the file when it is not an
    evader's or does not load.
    """
    from agents.checkpoints import CheckpointError
    from agents.identify import identify
    from agents.shipped import is_learned_evader_name, learned_evader_checkpoint

    if not is_learned_evader_name(name):
        raise ValueError(f"{name!r} is not a learned evader's name (learned-<method>)")
    path = learned_evader_checkpoint(name) if checkpoint is None else Path(checkpoint)
    info = identify(path)
    if info.role != "evader":
        raise CheckpointError(
            f"checkpoint {info.path} ({name}) is a {info.role}'s, not an evader's"
        )
    return make_policy(info.method, checkpoint=str(info.path))


def resolve_policy(name: str) -> Callable[..., Policy] | None:
    """The factory ``pursuit_env``'s registry uses for ``name``, or None (its entry point).

    A learned pursuer (``is_learned``: ``maddpg``, ``sb3``, ``mappo``) is built by
    ``make_policy``, so that without ``checkpoint=`` it loads its default checkpoint (a
    ValueError says where it looked when there is none); ``<learned>-shield`` is that
    policy inside the shield (``make_policy(name, shield=True)``); ``learned-<method>``
    is a learned evader (``make_learned_evader``). Other names: None.
    Registered with ``pursuit_env.registry.register_resolver`` when ``agents`` is imported.
    """
    if name in POLICIES and is_learned(name):
        return functools.partial(make_policy, name)
    base = name.removesuffix(SHIELD_SUFFIX)
    if base != name and base in POLICIES and is_learned(base):
        return functools.partial(make_policy, base, shield=True)
    from agents.shipped import is_learned_evader_name

    if is_learned_evader_name(name):
        return functools.partial(make_learned_evader, name)
    return None


def resolved_names() -> list[str]:
    """The names ``resolve_policy`` adds to the entry points (``policy_names`` lists them).

    ``<learned>-shield`` for each learned pursuer method, ``learned-<method>`` for each
    learned evader found (``agents.shipped.learned_evaders``).
    """
    from agents.shipped import learned_evaders

    shield = [f"{m}{SHIELD_SUFFIX}" for m in POLICIES if is_learned(m)]
    return sorted(shield) + learned_evaders()


register_resolver(resolve_policy, resolved_names)
