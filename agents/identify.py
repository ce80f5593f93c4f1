"""What a checkpoint is, from the file itself: its role, the method that runs it, its settings.

``identify(path)`` reads a training folder, a training checkpoint file or a shipped actor
file as data only and says which registered policy runs it (``maddpg``, ``sb3``, ``mappo``)
and for which side (``role``): a training checkpoint's config records the side that
learned (``pursuit-train --role evader``: an evader against scripted pursuers), a shipped
actor file its ``role``; older files that record none are pursuers'. A file that is none of these raises
``CheckpointError`` naming it. The policy class still checks the weights when it is made.
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from agents.checkpoints import ACTOR_FORMAT, CheckpointError, read_file_bytes, read_tensor_data
from agents.learned import FORMAT as MADDPG_FORMAT
from agents.mappo_policy import MAPPO_FILE, MAPPO_FORMAT
from agents.sb3_policy import SB3_FORMAT, read_sb3_config

ROLES = ("pursuer", "evader")
"""The sides a learned policy can play."""

FORMATS: dict[str, tuple[str, str]] = {
    MADDPG_FORMAT: ("pursuer", "maddpg"),
    SB3_FORMAT: ("pursuer", "sb3"),
    MAPPO_FORMAT: ("pursuer", "mappo"),
}
"""A training checkpoint's format tag -> (its role, the registered policy that runs it)."""

TRAINING_FILES = {"maddpg.pt": "maddpg", "sb3.zip": "sb3", MAPPO_FILE: "mappo"}
"""The checkpoint file a training folder holds, by method."""


@dataclass(frozen=True)
class CheckpointInfo:
    """What ``identify`` found."""

    path: Path
    """The checkpoint file (inside a training folder, the training file)."""
    role: str
    """The side it plays: one of ``ROLES``."""
    method: str
    """The registered policy that runs it (``make_policy(method, checkpoint=path)``)."""
    config: dict[str, Any] = field(default_factory=dict)
    """The settings it was trained with, as recorded (``scenario``, ``pursuers``,
    ``evader``, ...; a shipped actor file: its source's)."""


def training_file(folder: str | Path) -> Path:
    """The one training checkpoint file in ``folder``; CheckpointError naming it otherwise."""
    folder = Path(folder)
    found = [folder / name for name in TRAINING_FILES if (folder / name).is_file()]
    if not found:
        raise CheckpointError(
            f"checkpoint {folder} is not a training folder (it holds none of "
            f"{sorted(TRAINING_FILES)})"
        )
    if len(found) > 1:
        raise CheckpointError(
            f"checkpoint {folder} holds {len(found)} checkpoints "
            f"({', '.join(p.name for p in found)}); name the file"
        )
    return found[0]


def _is_sb3_zip(p: Path) -> bool:
    """Whether ``p`` is a zip archive with SB3's ``policy.pth`` member (not a torch file)."""
    try:
        with zipfile.ZipFile(p) as z:
            return "policy.pth" in z.namelist()
    except (zipfile.BadZipFile, OSError):
        return False


def _recorded_role(role: Any, p: Path) -> str:
    """``role`` if it is one of ``ROLES``; CheckpointError naming the file otherwise."""
    if role not in ROLES:
        raise CheckpointError(f"checkpoint {p}: role {role!r} is not one of {list(ROLES)}")
    return role


def identify(path: str | Path) -> CheckpointInfo:
    """The role, method and settings of the checkpoint at ``path``, read as data only.

    ``path`` is a training folder (``maddpg.pt``, ``sb3.zip`` or ``mappo.pt`` inside), a
    training checkpoint file (tagged by its ``format``; an SB3 zip by the ``config.json``
    beside it; the role its config records, else the format's) or a shipped
    ``pursuit-actor-1`` file (its ``method``, its ``role`` if it records one, else
    ``"pursuer"``).

    Raises:
        CheckpointError: naming the file when it is missing, unreadable, not a
            checkpoint, or of an unknown format, method or role.
    """
    p = Path(path)
    if p.is_dir():
        p = training_file(p)
    if not p.is_file():
        raise CheckpointError(f"checkpoint {p} does not exist")
    if _is_sb3_zip(p):
        config = read_sb3_config(p.parent / "config.json")
        role, method = FORMATS[SB3_FORMAT]
        return CheckpointInfo(p, _recorded_role(config.get("role", role), p), method, config)
    ck = read_tensor_data(read_file_bytes(p), p)
    fmt = ck.get("format") if isinstance(ck, dict) else None
    if fmt in FORMATS:
        role, method = FORMATS[fmt]
        config = ck.get("config")
        config = config if isinstance(config, dict) else {}
        role = _recorded_role(config.get("role", role), p)
        return CheckpointInfo(p, role, method, config)
    if fmt == ACTOR_FORMAT:
        method, role = ck.get("method"), ck.get("role", "pursuer")
        methods = sorted({m for _, m in FORMATS.values()})
        if method not in methods:
            raise CheckpointError(
                f"checkpoint {p} holds a {method!r} actor; known methods: {methods}"
            )
        role = _recorded_role(role, p)
        source = ck.get("source")
        config = source.get("config") if isinstance(source, dict) else None
        if not isinstance(config, dict):
            config = ck.get("config") if isinstance(ck.get("config"), dict) else {}
        return CheckpointInfo(p, role, method, config)
    known = sorted([*FORMATS, ACTOR_FORMAT])
    raise CheckpointError(
        f"checkpoint {p} is not a learned policy's checkpoint (format {fmt!r}; known: {known})"
    )


__all__ = ["FORMATS", "ROLES", "TRAINING_FILES", "CheckpointInfo", "identify", "training_file"]
