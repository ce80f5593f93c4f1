"""``pursuit-train --algo maddpg|sb3 ...``: train a learned baseline (see each module)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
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
    ap.add_argument(
        "--seeds",
        default=None,
        help="several training seeds, e.g. 0,1,2: one run per seed in OUT/seed-<s>/, "
        "and the aggregate curve (mean, min-max) in OUT/curve.csv and curve.png",
    )
    ap.add_argument("--backend", choices=["process", "ray"], default="process")
    ap.add_argument("--address", default=None, help="Ray cluster address (--backend ray)")
    ap.add_argument("--workers", type=int, default=None, help="seeds at a time (process)")
    a = ap.parse_args(argv)
    args = cls(**{f: getattr(a, f) for f in fields})
    if a.seeds is None:
        if a.backend != "process" or a.address:
            ap.error("--backend ray and --address go with --seeds")
        out = train(args, resume=a.resume, progress=not a.quiet)
        print(f"wrote {out / filename}")
        return 0
    from training.seeds import parse_seeds, run_seeds

    try:
        seeds = parse_seeds(a.seeds)
        folders = run_seeds(train, args, seeds, a.resume, a.backend, a.address, a.workers)
    except (ValueError, ImportError, FileNotFoundError) as exc:
        print(f"pursuit-train: {exc}", file=sys.stderr)
        return 2
    for f in folders:
        print(f"wrote {f / filename}")
    print(f"wrote {Path(args.out) / 'curve.csv'} (across seeds {a.seeds})")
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
