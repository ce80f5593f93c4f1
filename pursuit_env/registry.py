"""Policy registry: names resolve through entry points, not imports.

Packages declare policies under the entry-point group ``pursuit_env.policies`` in their
pyproject (``random = "agents.evaders:RandomEvader"``), the way Gymnasium finds plugin
environments; ``register_policy`` adds one at run time. ``pursuit_env`` imports none of
them until a name is asked for.
"""

from __future__ import annotations

from collections.abc import Callable
from importlib.metadata import entry_points
from typing import Any

GROUP = "pursuit_env.policies"
_RUNTIME: dict[str, Callable[..., Any]] = {}
_LOADED: dict[str, Callable[..., Any]] = {}
"""Factories already loaded from entry points, by name: scanning every installed
distribution's metadata costs ~5 ms, once per env before (each trial builds one)."""


def register_policy(name: str, factory: Callable[..., Any]) -> None:
    """Register ``factory(**kwargs) -> Policy`` under ``name`` for this process."""
    _RUNTIME[name] = factory


def entry_point_targets() -> dict[str, str]:
    """Every policy declared through entry points: name -> ``"module:attr"``."""
    return {ep.name: ep.value for ep in entry_points(group=GROUP)}


def policy_names() -> list[str]:
    """Every registered policy name (entry points and run-time registrations)."""
    return sorted({ep.name for ep in entry_points(group=GROUP)} | set(_RUNTIME))


def make_registered_policy(name: str, **kwargs: Any) -> Any:
    """Build the policy registered as ``name``; unknown names list the valid ones."""
    if name in _RUNTIME:
        return _RUNTIME[name](**kwargs)
    factory = _LOADED.get(name)
    if factory is None:
        for ep in entry_points(group=GROUP):
            if ep.name == name:
                factory = _LOADED[name] = ep.load()
                break
    if factory is not None:
        return factory(**kwargs)
    raise ValueError(f"unknown policy {name!r}; registered policies: {policy_names()}")
