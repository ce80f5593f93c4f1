"""The learned pursuers' shipped evaluation actors, and where checkpoints are found.

``agents/shipped/<method>/table1-<evader>.pt`` are package data: for every learned method
with shipped checkpoints (``maddpg``, ``sb3``) and every evader of Table I, the actor
weights of ``checkpoints/<method>/table1-<evader>/`` without their training state
(``pursuit-actor-1`` files, written by ``python -m agents.shipped.export``). They give
the same actions as the training checkpoints, bit for bit, and install with the package.

A learned method's checkpoint against an evader is looked for in one place, the first
of these that is there (``checkpoint_source``):

1. ``$PURSUIT_CHECKPOINTS/<method>/table1-<evader>/``, if that variable is set;
2. the repository's ``checkpoints/<method>/table1-<evader>/``, if ``checkpoints/``
   exists (a clone: the full training folders);
3. the shipped actor ``agents/shipped/<method>/table1-<evader>.pt`` (an installed package).

Learned evaders are named ``learned-<pursuer method>`` (``learned-becbvc``: trained
against ``becbvc``'s pursuers, ``learned-mappo-shield`` against ``mappo-shield``'s) and
looked for the same way (``find_learned_evader``): ``$PURSUIT_CHECKPOINTS/evaders/<name>/``,
else the repository's ``checkpoints/evaders/<name>/``, else the shipped actor
``agents/shipped/evaders/<name>.pt``.

See docs/checkpoints.md.
"""

from __future__ import annotations

import os
from pathlib import Path

SHIPPED = Path(__file__).resolve().parent
"""The folder of the shipped actor files (``<method>/table1-<evader>.pt``)."""

REPO_CHECKPOINTS = Path(__file__).resolve().parents[2] / "checkpoints"
"""The repository's training folders (``<method>/table1-<evader>/``), present in a clone."""

ENV_VAR = "PURSUIT_CHECKPOINTS"
"""The environment variable naming another root of training folders."""

DEFAULT_EVADER = "gp"
"""The evader whose checkpoint ``make_policy("maddpg")`` loads when none is named."""

PREFIX = "table1-"
"""Checkpoint names: ``table1-<evader>`` (trained for Table I against that evader)."""


EVADER_PREFIX = "learned-"
"""A learned evader's name: ``learned-<the pursuer method it was trained against>``."""

EVADER_FOLDER = "evaders"
"""The folder of the learned evaders under each checkpoint root (and in the shipped ones)."""


def checkpoint_source() -> tuple[str, Path]:
    """Where checkpoints are looked for: ``(kind, root)``, kind "env", "repo" or "shipped".

    ``$PURSUIT_CHECKPOINTS`` if set, else the repository's ``checkpoints/`` if it exists,
    else the shipped actors.
    """
    env = os.environ.get(ENV_VAR)
    if env:
        return "env", Path(env)
    if REPO_CHECKPOINTS.is_dir():
        return "repo", REPO_CHECKPOINTS
    return "shipped", SHIPPED


def shipped_file(method: str, evader: str) -> Path:
    """The path of the shipped actor file of ``method`` against ``evader`` (may not exist)."""
    return SHIPPED / method / f"{PREFIX}{evader}.pt"


def find_checkpoint(method: str, evader: str) -> Path | None:
    """The checkpoint of ``method`` trained against ``evader``, or None if there is none.

    A training folder (``<root>/<method>/table1-<evader>``) when checkpoints come from
    ``$PURSUIT_CHECKPOINTS`` or the repository, else the shipped actor file. Nothing is
    read: the policy's loader checks the files.
    """
    kind, root = checkpoint_source()
    if kind == "shipped":
        p = shipped_file(method, evader)
        return p if p.is_file() else None
    p = root / method / f"{PREFIX}{evader}"
    return p if p.is_dir() else None


def trained_against(method: str) -> list[str]:
    """The evaders ``method`` has checkpoints against, where ``checkpoint_source`` looks."""
    kind, root = checkpoint_source()
    folder = root / method
    if not folder.is_dir():
        return []
    found = folder.glob(f"{PREFIX}*.pt") if kind == "shipped" else folder.glob(f"{PREFIX}*/")
    return sorted(p.name.removeprefix(PREFIX).removesuffix(".pt") for p in found)


def is_learned_evader_name(name: object) -> bool:
    """Whether ``name`` is a learned evader's name (``learned-<method>``; it may not exist)."""
    return isinstance(name, str) and name.startswith(EVADER_PREFIX) and name != EVADER_PREFIX


def find_learned_evader(name: str) -> Path | None:
    """The checkpoint of learned evader ``name`` (``learned-<method>``), or None.

    A training folder ``<root>/evaders/<name>`` when checkpoints come from
    ``$PURSUIT_CHECKPOINTS`` or the repository, else the shipped actor file
    ``agents/shipped/evaders/<name>.pt``. Nothing is read.
    """
    kind, root = checkpoint_source()
    if kind == "shipped":
        p = SHIPPED / EVADER_FOLDER / f"{name}.pt"
        return p if p.is_file() else None
    p = root / EVADER_FOLDER / name
    return p if p.is_dir() else None


def learned_evaders() -> list[str]:
    """The learned evaders' names where ``checkpoint_source`` looks."""
    kind, root = checkpoint_source()
    folder = root / EVADER_FOLDER
    if not folder.is_dir():
        return []
    found = (
        folder.glob(f"{EVADER_PREFIX}*.pt")
        if kind == "shipped"
        else folder.glob(f"{EVADER_PREFIX}*/")
    )
    return sorted(p.name.removesuffix(".pt") for p in found)


def learned_evader_checkpoint(name: str) -> Path:
    """``find_learned_evader(name)``; ValueError naming where it looked otherwise."""
    p = find_learned_evader(name)
    if p is None:
        kind, root = checkpoint_source()
        raise ValueError(
            f"no learned evader {name!r} in {root / EVADER_FOLDER} ({kind}); learned "
            f"evaders there: {learned_evaders()}"
        )
    return p


def default_checkpoint(method: str, evader: str = DEFAULT_EVADER) -> Path:
    """The checkpoint ``make_policy(method)`` loads: ``find_checkpoint(method, evader)``.

    Raises TypeError for an evader that is not a string, ValueError naming where it
    looked and the evaders it found when there is no such checkpoint.
    """
    if not isinstance(evader, str):
        raise TypeError(f"evader must be an evader's name (a str), got {evader!r}")
    p = find_checkpoint(method, evader)
    if p is None:
        kind, root = checkpoint_source()
        where = {
            "env": f"{ENV_VAR}={root}",
            "repo": f"the repository's {root}",
            "shipped": f"the shipped actors ({root})",
        }[kind]
        raise ValueError(
            f"{method}: no checkpoint trained against evader {evader!r} in {where}; "
            f"evaders with one: {trained_against(method)}; or pass checkpoint=PATH"
        )
    return p


__all__ = [
    "DEFAULT_EVADER",
    "ENV_VAR",
    "EVADER_FOLDER",
    "EVADER_PREFIX",
    "REPO_CHECKPOINTS",
    "SHIPPED",
    "checkpoint_source",
    "default_checkpoint",
    "find_checkpoint",
    "find_learned_evader",
    "is_learned_evader_name",
    "learned_evader_checkpoint",
    "learned_evaders",
    "shipped_file",
    "trained_against",
]
