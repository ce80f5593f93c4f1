"""``pursuit-train --algo maddpg|sb3|mappo ...``: train a learned baseline (see each module)."""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    """Dispatch on ``--algo`` (default maddpg) to ``training.maddpg``, ``.sb3`` or ``.mappo``."""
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
    if algo == "mappo":
        from training import mappo

        return mappo.main(args)
    if algo in ("-h", "--help") or algo == "maddpg":
        from training import maddpg

        return maddpg.main(args)
    print(f"pursuit-train: --algo must be maddpg, sb3 or mappo, got {algo!r}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    raise SystemExit(main())
