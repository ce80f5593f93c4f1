"""``pursuit-train --algo maddpg|sb3|mappo ...``: train a learned baseline (see each module).

``pursuit-train --help`` lists the algorithms; ``pursuit-train --algo A --help`` gives
A's flags. ``pursuit-train --config OUT/config.json`` reruns a recorded run (its
algorithm from the file, ``training.rerun``).
"""

from __future__ import annotations

import importlib
import sys
from typing import Any

from pursuit_env.checks import CliParser
from training.rerun import config_algo, config_flag, flag_value, read_config

ALGOS: dict[str, tuple[str, str]] = {
    "maddpg": ("training.maddpg", "MADDPG (MATD3 with --twin-critics ...): per-pursuer actors, "
               "centralised critics"),
    "sb3": ("training.sb3", "PS-PPO: parameter-sharing PPO on stable-baselines3"),
    "mappo": ("training.mappo", "MAPPO on the batched env: a shared actor, a centralised "
              "critic (--self-play ROUNDS: against a learned evader, round by round)"),
}  # fmt: skip
"""``--algo`` name -> (the trainer's module, one line on it)."""

DEFAULT_ALGO = "maddpg"
"""The algorithm ``pursuit-train`` trains without ``--algo``."""


def usage() -> str:
    """The top-level ``pursuit-train --help`` text: the algorithms and how to see their flags."""
    width = max(len(a) for a in ALGOS)
    rows = "\n".join(f"  {a:<{width}}  {line}" for a, (_, line) in ALGOS.items())
    return (
        "usage: pursuit-train [--algo {" + ",".join(ALGOS) + "}] [flags of that algorithm]\n"
        "       pursuit-train --config OUT/config.json [flags overriding it]\n\n"
        "Train learned pursuers against a scripted evader (mappo also trains the evader\n"
        "against scripted pursuers: --role evader --opponent METHOD).\n\n"
        f"algorithms (--algo, default {DEFAULT_ALGO}):\n{rows}\n\n"
        "Each algorithm's flags, with their units and defaults:\n"
        + "\n".join(f"  pursuit-train --algo {a} --help" for a in ALGOS)
        + "\n\n"
        "--config FILE reruns the run a config.json records (same algorithm, settings and\n"
        "seed); flags given beside it override its values. Every run folder also holds\n"
        "COMMAND, the command line that reruns it. See docs/learned.md.\n"
    )


def trainer(algo: str) -> Any:
    """The trainer module of ``--algo algo`` (``ALGOS``); it has ``main`` and ``parser``."""
    return importlib.import_module(ALGOS[algo][0])


def main(argv: list[str] | None = None) -> int:
    """Dispatch on ``--algo`` (default maddpg) or ``--config``'s algorithm to its trainer.

    ``--help`` without ``--algo`` or ``--config`` prints ``usage()`` (with ``--config``:
    the file's algorithm's flags, the file's values as their defaults). An unknown ``--algo``, or a
    ``--config`` file that cannot be read or names another algorithm, is one line on
    stderr and exit code 2.
    """
    args = list(sys.argv[1:] if argv is None else argv)
    algo = flag_value(args, "--algo")
    top = CliParser(prog="pursuit-train", add_help=False)
    path = config_flag(args)
    if algo is None and path is None and any(a in ("-h", "--help") for a in args):
        print(usage(), end="")
        return 0
    if path is not None and (algo is None or algo in ALGOS):
        try:
            algo = config_algo(read_config(path), path, algo)
        except ValueError as exc:
            top.error(str(exc))
    algo = algo or DEFAULT_ALGO
    if algo not in ALGOS:
        print(
            f"pursuit-train: --algo must be {', '.join(list(ALGOS)[:-1])} or "
            f"{list(ALGOS)[-1]}, got {algo!r} (see pursuit-train --help)",
            file=sys.stderr,
        )
        return 2
    if algo == "mappo" and _rounds(flag_value(args, "--self-play")) > 0:
        return importlib.import_module("training.selfplay").main(args)
    return trainer(algo).main(args)


def _rounds(value: str | None) -> int:
    """``--self-play``'s rounds, 0 when absent or not a count (the trainer's parser says why)."""
    try:
        return int(value) if value is not None else 0
    except ValueError:
        return 0


if __name__ == "__main__":
    raise SystemExit(main())
