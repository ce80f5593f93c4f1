"""Policy registry: names resolve through entry points, not imports.

Packages declare policies under the entry-point group ``pursuit_env.policies`` in their
pyproject (``random = "agents.evaders:RandomEvader"``), the way Gymnasium finds plugin
environments; ``register_policy`` adds one at run time. ``pursuit_env`` imports none of
them until a name is asked for.

A package may also register a *resolver* (``register_resolver``): a function from a name
to a factory, or None. The first time a name is asked for, the registry imports the
top-level package of every declared entry point (``agents`` for this project), which
may register its resolvers; resolvers are asked before the plain entry points. This is
how ``"mappo"`` loads its default checkpoint and ``"mappo-shield"`` (a name no entry
point declares) wraps it in the shield (``agents.resolve_policy``), with
``pursuit_env`` importing neither.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterable
from importlib.metadata import entry_points
from typing import Any

GROUP = "pursuit_env.policies"
_RUNTIME: dict[str, Callable[..., Any]] = {}
_LOADED: dict[str, Callable[..., Any]] = {}
"""Factories already loaded from entry points, by name: scanning every installed
distribution's metadata costs ~5 ms, once per env before (each trial builds one)."""
_RESOLVERS: list[Callable[[str], Callable[..., Any] | None]] = []
_RESOLVED_NAMES: dict[Callable[..., Any], Callable[[], Iterable[str]]] = {}
"""Resolver -> the function listing the names it resolves (for ``policy_names``)."""
_PROVIDERS_LOADED = False


def register_policy(name: str, factory: Callable[..., Any]) -> None:
    """Register ``factory(**kwargs) -> Policy`` under ``name`` for this process."""
    _RUNTIME[name] = factory


def register_resolver(
    resolver: Callable[[str], Callable[..., Any] | None],
    names: Callable[[], Iterable[str]] | None = None,
) -> None:
    """Register ``resolver(name) -> factory or None``, asked before the entry points.

    ``names()``, if given, lists the names it resolves that no entry point declares
    (``policy_names`` shows them). Registering the same function again does nothing.
    """
    if resolver not in _RESOLVERS:
        _RESOLVERS.append(resolver)
        if names is not None:
            _RESOLVED_NAMES[resolver] = names


def _load_providers() -> None:
    """Import, once, the top-level package of every entry point (they may add resolvers)."""
    global _PROVIDERS_LOADED
    if _PROVIDERS_LOADED:
        return
    _PROVIDERS_LOADED = True
    tops = sorted({ep.value.split(":")[0].split(".")[0] for ep in entry_points(group=GROUP)})
    for top in tops:
        try:
            importlib.import_module(top)
        except ImportError:  # a broken plugin: its entry points fail when asked for
            continue


def entry_point_targets() -> dict[str, str]:
    """Every policy declared through entry points: name -> ``"module:attr"``."""
    return {ep.name: ep.value for ep in entry_points(group=GROUP)}


def policy_names() -> list[str]:
    """Every registered policy name (entry points, run-time ones, resolvers' lists).

    The resolvers' names are those no entry point declares, e.g. ``mappo-shield`` and
    ``learned-becbvc`` (``register_resolver``'s ``names``).
    """
    _load_providers()
    extra = {n for names in _RESOLVED_NAMES.values() for n in names()}
    return sorted({ep.name for ep in entry_points(group=GROUP)} | set(_RUNTIME) | extra)


def make_registered_policy(name: str, **kwargs: Any) -> Any:
    """Build the policy registered as ``name``; unknown names list the valid ones."""
    if name in _RUNTIME:
        return _RUNTIME[name](**kwargs)
    _load_providers()
    for resolver in _RESOLVERS:
        made = resolver(name)
        if made is not None:
            return made(**kwargs)
    factory = _LOADED.get(name)
    if factory is None:
        for ep in entry_points(group=GROUP):
            if ep.name == name:
                factory = _LOADED[name] = ep.load()
                break
    if factory is not None:
        return factory(**kwargs)
    raise ValueError(f"unknown policy {name!r}; registered policies: {policy_names()}")
