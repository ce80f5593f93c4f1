"""pursuit-eval: run a trial grid (or the paper's experiments) and report it.

``pursuit-eval --scenario dense --pursuers 4 --methods becbvc --evaders random,gp,mcp,pfp
--trials 20 --out results/dense`` writes ``trials.csv``, ``summary.csv``, ``report.md`` and
PNG figures into the folder and prints the success-rate table. ``--paper`` runs every
experiment of the paper's Section VI instead. ``--backend ray [--address ADDR]`` runs the
trials as Ray tasks, on a local Ray or a cluster (docs/scaling.md). Every flag is
checked, and every cell's env configuration resolved, before anything is written: a bad
flag, like a problem with ``--out`` or its files, is one line on stderr and exit code 2,
and ``--out`` is left as it was. Ctrl-C keeps the finished trials (exit code 130) and
``--resume`` continues.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from eval.backends import BackendError
from eval.deadline import write_deadline
from eval.grid import (
    BACKENDS,
    EVADERS,
    INITS,
    METHODS,
    Grid,
    GridMismatchError,
    OutputError,
    TrialsFileError,
    checkpoint_lines,
    checkpoints_used,
    run_grid,
    unavailable_cells,
)
from eval.html import write_html
from eval.report import make_figures, write_report
from eval.summary import success_table, summarise, write_summary
from pursuit_env.checks import CliParser, check_int, check_seed, flag


def _csv(text: str) -> list[str]:
    return [t.strip() for t in text.split(",") if t.strip()]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (also documents the CLI)."""
    ap = CliParser(prog="pursuit-eval", description=__doc__.splitlines()[0])
    ap.add_argument(
        "--scenario", default="open", help="scenario name(s) or file(s), comma-separated"
    )
    ap.add_argument(
        "--pursuers",
        default=None,
        help="team size(s), comma-separated, each at most once (default: the scenario's)",
    )
    ap.add_argument(
        "--methods",
        default=None,
        help=f"comma-separated, of {sorted(METHODS)}; each at most once (a repeat is refused; "
        "default: becbvc; with --adversary: every one of eval.adversary.METHODS that runs here)",
    )
    ap.add_argument(
        "--evaders",
        default=None,
        help=f"comma-separated, of {list(EVADERS)} or learned evaders learned-<pursuer "
        "method> (agents.shipped, e.g. learned-becbvc); each at most once (default: the "
        "four; with --adversary: the four and every learned evader found)",
    )
    ap.add_argument(
        "--evaders-count",
        type=flag(check_int, "evaders-count", lo=1),
        default=1,
        metavar="M",
        help="evaders per episode (every configuration runs with M evaders of the "
        "--evaders policy; success: all captured, no contact; docs/multi_evader.md)",
    )
    ap.add_argument(
        "--trials", type=flag(check_int, "trials", lo=1), default=10, help="seeds per cell"
    )
    ap.add_argument(
        "--seed", type=flag(check_seed, "seed"), default=0, help="first seed (an int >= 0)"
    )
    ap.add_argument("--init", default="any", choices=INITS, help="initial configurations")
    ap.add_argument("--max-time", type=float, default=None, help="episode limit [s]")
    ap.add_argument("--no-space-limit", action="store_true", help="the evader cannot escape")
    ap.add_argument(
        "--workers",
        type=flag(check_int, "workers", lo=1),
        default=None,
        help="worker processes, or the CPUs of a local Ray (default: all cores)",
    )
    ap.add_argument(
        "--backend",
        default="process",
        choices=BACKENDS,
        help="process: a local pool (default); ray: Ray tasks (docs/scaling.md)",
    )
    ap.add_argument(
        "--address",
        default=None,
        help="--backend ray: the cluster to join (default: start a local Ray)",
    )
    ap.add_argument(
        "--batch",
        type=flag(check_int, "batch", lo=1),
        default=None,
        help="--backend ray: trials per task (default: from the grid size)",
    )
    ap.add_argument("--out", default="results/eval", help="output folder")
    ap.add_argument("--resume", action="store_true", help="skip trials already in DIR/trials.csv")
    ap.add_argument("--overwrite", action="store_true", help="replace results in DIR")
    ap.add_argument("--no-figures", action="store_true", help="tables only")
    ap.add_argument(
        "--no-record",
        action="store_true",
        help="keep no recording of each trial (DIR/recordings/, replayed in report.html)",
    )
    ap.add_argument(
        "--open", action="store_true", help="open report.html in the default browser at the end"
    )
    ap.add_argument(
        "--capture-deadline",
        type=float,
        default=None,
        metavar="T",
        help="also report success by deadline T [s] (captured, no contact, t_c <= T): "
        "DIR/deadline.csv",
    )
    ap.add_argument("--paper", action="store_true", help="run every experiment of the paper")
    ap.add_argument(
        "--adversary",
        action="store_true",
        help="run every pursuer method against the learned and scripted evaders in Table I's "
        "configuration (100 seeds) and Fig. 8a's starts; DIR/adversary.md (docs/adversary.md)",
    )
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    ap.add_argument(
        "--skip-unavailable",
        action="store_true",
        help="run the cells that can run when some cannot (a learned method without a "
        "checkpoint against an evader); without it such a grid is refused (exit 2)",
    )
    return ap


FOLDER_ERRORS = (GridMismatchError, OutputError, TrialsFileError, BackendError)
"""Errors about ``--out`` and its files, or an unreachable Ray cluster: one line on
stderr, exit code 2."""


def _fail(message: str) -> int:
    print(f"pursuit-eval: error: {message}", file=sys.stderr)
    return 2


def _interrupted(out: Path) -> int:
    print(f"\ninterrupted: finished trials are in {out / 'trials.csv'}; --resume continues",
          file=sys.stderr)  # fmt: skip
    return 130


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``pursuit-eval``; returns the exit code."""
    ap = build_parser()
    args = ap.parse_args(argv)
    out = Path(args.out)
    cd = args.capture_deadline
    if cd is not None and not (math.isfinite(cd) and cd >= 0):
        ap.error(f"--capture-deadline must be a finite number of seconds >= 0, got {cd!r}")
    if args.backend != "ray" and (args.address is not None or args.batch is not None):
        ap.error("--address and --batch need --backend ray")
    if args.backend == "ray":
        from eval.backends import require_ray

        try:
            require_ray()
        except ImportError as exc:
            return _fail(str(exc))
    if args.paper and args.evaders_count != 1:
        ap.error("--evaders-count does not apply to --paper (the paper's runs have one evader)")
    if args.paper and args.adversary:
        ap.error("--paper and --adversary are two runs: give one")
    if args.adversary:
        from eval.adversary import grids, run_adversary

        methods = None if args.methods is None else _csv(args.methods)
        evaders = None if args.evaders is None else _csv(args.evaders)
        try:
            selected = grids(methods, evaders)
            for g in selected.values():
                g.validate()
            run_adversary(out, workers=args.workers, resume=args.resume,
                          overwrite=args.overwrite, progress=not args.quiet, selected=selected,
                          backend=args.backend, address=args.address,
                          record=not args.no_record)  # fmt: skip
        except FOLDER_ERRORS as exc:
            return _fail(str(exc))
        except ValueError as exc:
            ap.error(str(exc))
        except KeyboardInterrupt:
            return _interrupted(out)
        print((out / "adversary.md").read_text())
        return 0
    if args.paper:
        from eval.paper import run_paper

        try:
            run_paper(out, workers=args.workers, resume=args.resume, overwrite=args.overwrite,
                      progress=not args.quiet, backend=args.backend,
                      address=args.address, record=not args.no_record)  # fmt: skip
        except FOLDER_ERRORS as exc:
            return _fail(str(exc))
        except KeyboardInterrupt:
            return _interrupted(out)
        if args.open:
            _open(out / "report.html")
        return 0
    env: dict = {}
    if args.max_time is not None:
        env["max_time"] = args.max_time
    if args.no_space_limit:
        env["space_limit"] = None
    if args.evaders_count != 1:  # one evader: the grid (and its grid.json) as before
        env["n_evaders"] = args.evaders_count
    try:
        pursuers = [None] if args.pursuers is None else [int(p) for p in _csv(args.pursuers)]
    except ValueError:
        ap.error(f"--pursuers must be integers, got {args.pursuers!r}")
    grid = Grid(
        methods=_csv("becbvc" if args.methods is None else args.methods),
        evaders=_csv(",".join(EVADERS) if args.evaders is None else args.evaders),
        scenarios=_csv(args.scenario),
        pursuers=pursuers,
        trials=args.trials,
        seed=args.seed,
        init=args.init,
        env=env,
    )
    try:
        grid.validate()
    except ValueError as exc:
        ap.error(str(exc))
    missing = unavailable_cells(grid)
    if missing:
        cells = ", ".join(f"{m} against {e}" for m, e in missing)
        if not args.skip_unavailable:  # before anything is written
            return _fail(
                f"cannot run {cells} (a learned method without a checkpoint against that "
                "evader, or a missing dependency; see docs/learned.md); --skip-unavailable "
                "runs the rest"
            )
        print(f"pursuit-eval: skipping (unavailable): {cells}", file=sys.stderr)
    for line in checkpoint_lines(checkpoints_used(grid), digits=16):
        print(f"checkpoint: {line}")
    try:
        rows = run_grid(grid, out, args.workers, args.resume, args.overwrite, not args.quiet,
                        backend=args.backend, address=args.address, batch=args.batch,
                        record=not args.no_record)  # fmt: skip
    except FOLDER_ERRORS as exc:
        return _fail(str(exc))
    except KeyboardInterrupt:
        return _interrupted(out)
    summary = summarise(rows)
    write_summary(summary, out / "summary.csv")
    if args.capture_deadline is not None:
        write_deadline(rows, args.capture_deadline, out / "deadline.csv")
    figures = [] if args.no_figures else make_figures(grid, rows, out)
    report = write_report(out, grid, summary, figures)
    page = write_html(out, [("", out)], report.read_text())
    print(success_table(summary))
    print(
        f"wrote {out / 'trials.csv'}, {out / 'summary.csv'}, {report}, {page} and "
        f"{len(figures)} figures"
    )
    if args.open:
        _open(page)
    return 0


def _open(page: Path) -> None:
    """Open ``page`` in the default browser (``--open``); a line on stderr if none."""
    import webbrowser

    if not webbrowser.open(page.resolve().as_uri()):
        print(f"pursuit-eval: no browser to open {page}", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
