"""``pursuit-train --algo maddpg|sb3 ...``: train a learned baseline (see each module)."""

from __future__ import annotations

import argparse
import sys
from typing import Any


def add_fields(ap: argparse.ArgumentParser, cls: Any, fields: tuple[str, ...]) -> None:
    """One ``--flag`` per dataclass field, typed by its default (bools as --x/--no-x)."""
    for f in fields:
        default = getattr(cls, f)
        flag = f"--{f.replace('_', '-')}"
        if isinstance(default, bool):
            ap.add_argument(flag, action=argparse.BooleanOptionalAction, default=default)
        else:
            ap.add_argument(flag, type=type(default), default=default)


def run_trainer(
    algo: str,
    doc: str,
    cls: Any,
    fields: tuple[str, ...],
    train: Any,
    filename: str,
    argv: list[str] | None,
) -> int:
    """Parse ``pursuit-train --algo ALGO`` flags into ``cls``, train, name the checkpoint."""
    ap = argparse.ArgumentParser(prog=f"pursuit-train --algo {algo}", description=doc)
    ap.add_argument("--algo", default=algo, choices=[algo])
    add_fields(ap, cls, fields)
    ap.add_argument("--resume", action="store_true")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    out = train(cls(**{f: getattr(a, f) for f in fields}), resume=a.resume, progress=not a.quiet)
    print(f"wrote {out / filename}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Dispatch on ``--algo`` (default maddpg) to ``training.maddpg`` or ``training.sb3``."""
    args = list(sys.argv[1:] if argv is None else argv)
    algo = "maddpg"
    for i, a in enumerate(args):
        if a == "--algo" and i + 1 < len(args):
            algo = args[i + 1]
        elif a.startswith("--algo="):
            algo = a.split("=", 1)[1]
    if algo == "sb3":
        from training import sb3

        return sb3.main(args)
    if algo in ("-h", "--help") or algo == "maddpg":
        from training import maddpg

        return maddpg.main(args)
    print(f"pursuit-train: --algo must be maddpg or sb3, got {algo!r}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    raise SystemExit(main())
