"""Write shipped actor files from training folders: ``python -m agents.shipped.export``.

A shipped actor file (``pursuit-actor-1``) is a small ``torch.save`` dict of tensors and
plain data: ``format``, ``method``, ``evader``, ``config`` (what the loader needs:
obs_dim, n_pursuers, hidden, obs_scale and, for MADDPG, features), ``actors`` (the
execution state dicts: one per pursuer for MADDPG, the one shared actor for SB3) and
``source`` (the training file's format, name, SHA-256, step, its COMMAND and its
config). No optimiser, critic, value head or buffer. Usage::

    python -m agents.shipped.export --from checkpoints/maddpg/table1-gp --out FILE.pt
    python -m agents.shipped.export --all   # every checkpoints/<method>/table1-<evader>
                                            # and checkpoints/evaders/learned-<method>

Files are written atomically and read back through the policy's loader before the
command reports them.
"""

from __future__ import annotations

import argparse
import hashlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from agents.checkpoints import ACTOR_FORMAT, CheckpointError, torch_bytes
from agents.learned import FORMAT, LearnedPursuer, read_maddpg
from agents.mappo_policy import MAPPO_FORMAT, MAPPOPursuer, read_mappo
from agents.sb3_policy import (
    SB3_FORMAT,
    SB3Pursuer,
    read_sb3_config,
    read_sb3_weights,
    sb3_actor_state,
    sb3_paths,
)
from agents.shipped import EVADER_FOLDER, EVADER_PREFIX, PREFIX, REPO_CHECKPOINTS, SHIPPED
from pursuit_env.files import write_atomic

LOADER_KEYS = ("obs_dim", "n_pursuers", "hidden", "obs_scale", "features")
"""The config entries a shipped file keeps for its loader (those the source has)."""


def _source(file: Path, fmt: str, config: dict[str, Any]) -> dict[str, Any]:
    """The provenance of a shipped file: the training file it was taken from."""
    command = file.parent / "COMMAND"
    return {
        "format": fmt,
        "file": "/".join(file.resolve().parts[-3:]),
        "sha256": hashlib.sha256(file.read_bytes()).hexdigest(),
        "step": config.get("step"),
        "command": command.read_text().strip() if command.is_file() else "",
        "config": config,
    }


def _evader(config: dict[str, Any], path: Path) -> str:
    """The evader a training config names."""
    evader = config.get("evader")
    if not isinstance(evader, str):
        raise CheckpointError(f"checkpoint {path}: config names no evader ({evader!r})")
    return evader


def _payload(
    method: str,
    config: dict[str, Any],
    config_path: Path,
    source: Path,
    fmt: str,
    actors: list[dict[str, Any]],
) -> dict[str, Any]:
    """A shipped actor file: ``actors``' tensors (copied), the loader's config, the source.

    A learned evader's (its config's ``role`` "evader") records its ``role`` and the
    pursuers it was trained against (``opponent``) instead of an ``evader``.
    """
    role = config.get("role", "pursuer")
    if role == "evader":
        opponent = config.get("opponent")
        if not isinstance(opponent, str):
            raise CheckpointError(
                f"checkpoint {config_path}: an evader's config names no opponent ({opponent!r})"
            )
        side = {"role": role, "opponent": opponent}
    else:
        side = {"evader": _evader(config, config_path)}
    return {
        "format": ACTOR_FORMAT,
        "method": method,
        **side,
        "config": {k: config[k] for k in LOADER_KEYS if config.get(k) is not None},
        "actors": [{k: t.clone() for k, t in a.items()} for a in actors],
        "source": _source(source, fmt, config),
    }


def maddpg_payload(folder: str | Path) -> dict[str, Any]:
    """The shipped actor file of a MADDPG training folder (or its ``maddpg.pt``)."""
    ck = read_maddpg(folder)
    path = Path(ck["path"])
    config = ck["config"]
    return _payload("maddpg", config, path, path, FORMAT, ck["actors"])


def sb3_payload(folder: str | Path) -> dict[str, Any]:
    """The shipped actor file of an SB3 training folder (or its ``sb3.zip``)."""
    zip_path, cfg_path = sb3_paths(folder)
    config = read_sb3_config(cfg_path)
    SB3Pursuer(zip_path)  # the full check of policy.pth against the network
    state = sb3_actor_state(read_sb3_weights(zip_path)["policy"])
    return _payload("sb3", config, cfg_path, zip_path, SB3_FORMAT, [state])


def mappo_payload(folder: str | Path) -> dict[str, Any]:
    """The shipped actor file of a MAPPO training folder (or its ``mappo.pt``)."""
    ck = read_mappo(folder)
    path = Path(ck["path"])
    config = ck["config"]
    return _payload("mappo", config, path, path, MAPPO_FORMAT, [ck["actor"]])


EXPORTERS: dict[str, tuple[str, Callable[[str | Path], dict[str, Any]], Callable[..., Any]]] = {
    "maddpg": ("maddpg.pt", maddpg_payload, LearnedPursuer),
    "sb3": ("sb3.zip", sb3_payload, SB3Pursuer),
    "mappo": ("mappo.pt", mappo_payload, MAPPOPursuer),
}
"""Per learned method: its training file, its payload builder, its policy class."""


def method_of(folder: str | Path) -> str:
    """The learned method of a training folder, from the file it holds.

    Raises CheckpointError naming the folder when it holds none of ``EXPORTERS``' files.
    """
    p = Path(folder)
    for method, (name, _, _) in EXPORTERS.items():
        if (p / name).is_file():
            return method
    files = [name for name, _, _ in EXPORTERS.values()]
    raise CheckpointError(f"checkpoint {p} is not a training folder (it holds none of {files})")


def export(folder: str | Path, out: str | Path) -> Path:
    """Write the shipped actor file of training folder ``folder`` to ``out``.

    The file is written atomically (``write_atomic``), then loaded with the method's
    policy class, so a file that does not load is reported here. Returns ``out``.
    """
    method = method_of(folder)
    _, payload, policy = EXPORTERS[method]
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(out, torch_bytes(payload(folder)))
    policy(out)
    return out


def export_all(root: str | Path = REPO_CHECKPOINTS, dest: str | Path = SHIPPED) -> list[Path]:
    """Export every training folder of ``root`` to ``dest``.

    ``<root>/<method>/table1-<evader>`` (``EXPORTERS``' methods) to
    ``<dest>/<method>/table1-<evader>.pt`` and every learned evader
    ``<root>/evaders/learned-<m>`` to ``<dest>/evaders/learned-<m>.pt``; returns the
    files written.
    """
    written = []
    for method in EXPORTERS:
        for folder in sorted(Path(root, method).glob(f"{PREFIX}*/")):
            written.append(export(folder, Path(dest, method, f"{folder.name}.pt")))
    for folder in sorted(Path(root, EVADER_FOLDER).glob(f"{EVADER_PREFIX}*/")):
        written.append(export(folder, Path(dest, EVADER_FOLDER, f"{folder.name}.pt")))
    return written


def main(argv: list[str] | None = None) -> int:
    """The command line: ``--from FOLDER --out FILE``, or ``--all``."""
    ap = argparse.ArgumentParser(prog="python -m agents.shipped.export", description=__doc__)
    ap.add_argument("--from", dest="source", help="a training folder (checkpoints/<m>/<name>)")
    ap.add_argument("--out", help="the shipped file to write (agents/shipped/<m>/<name>.pt)")
    ap.add_argument(
        "--all", action="store_true", help="export every checkpoints/<m>/table1-<evader>"
    )
    args = ap.parse_args(argv)
    if args.all == bool(args.source or args.out):
        ap.error("give --from FOLDER --out FILE, or --all")
    if not args.all and not (args.source and args.out):
        ap.error("--from and --out go together")
    files = export_all() if args.all else [export(args.source, args.out)]
    for f in files:
        print(f"{f}: {f.stat().st_size / 1024:.1f} KiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
