"""``pursuit-eval --adversary``: every pursuer method against the learned and scripted evaders.

Two grids (docs/adversary.md):

* ``table1``: Table I's configuration (``two_obstacles``, 3 pursuers, the default space
  limit), ``TABLE1_TRIALS`` seeds;
* ``fig8a``: Fig. 8a's starts (``open``, 4 pursuers, 40 configurations, half encircled).

Methods ``METHODS`` (those that can run here), evaders the four scripted ones and every
learned evader found (``agents.shipped.learned_evaders``) in each grid of the team size it
was trained against (a learned evader's observation has one slot per pursuer). Each trial's row keeps its
outcome, contacts and whether its start was ``escapable`` (``pursuit_env.metrics``);
``adversary.md`` and ``adversary.csv`` give per grid, method and evader: trials, success,
trials with a pursuer contact, escapes, escapable starts, escapes from starts that were not
escapable and the capture rate on those starts; ``adversary.md`` lists each escape from a
start that was not escapable with the ``pursuit-demo`` command that replays it as a GIF.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from agents.shipped import learned_evaders
from eval.grid import EVADERS, Grid, available, learned_evader_team, run_grid
from pursuit_env.files import write_atomic

METHODS = ("becbvc", "sh", "am", "oavc", "maddpg", "mappo", "mappo-shield")
"""The pursuer methods compared (each where it can run: ``eval.grid.available``)."""

TABLE1_TRIALS = 100
"""Seeds of the Table I grid (Table I itself has 20; the learned-evader bar uses 100)."""

FIG8A_TRIALS = 40
"""Fig. 8a's configurations (the first half encircled)."""

COLUMNS = (
    "grid",
    "method",
    "evader",
    "trials",
    "success",
    "contact_trials",
    "escaped",
    "escapable",
    "escaped_not_escapable",
    "captured_not_escapable",
)
"""``adversary.csv``'s columns (counts of trials)."""


def grids(
    methods: Sequence[str] | None = None,
    evaders: Sequence[str] | None = None,
    table1_trials: int | None = None,
    fig8a_trials: int | None = None,
    env: dict[str, Any] | None = None,
) -> dict[str, Grid]:
    """The experiment's grids by key; ``methods`` / ``evaders`` default to all that run here.

    Methods that cannot run here (no checkpoint, no torch) are left out; evaders default
    to the scripted four and every learned evader found. Trials default to
    ``TABLE1_TRIALS`` and ``FIG8A_TRIALS``; ``env``: extra env keywords of both grids.
    """
    ms = list(methods) if methods is not None else [m for m in METHODS if available(m)]
    es = list(evaders) if evaders is not None else [*EVADERS, *learned_evaders()]
    t1 = TABLE1_TRIALS if table1_trials is None else table1_trials
    f8 = FIG8A_TRIALS if fig8a_trials is None else fig8a_trials
    kw = dict(env or {})
    return {
        "table1": Grid(ms, _for_team(es, 3), ["two_obstacles"], [3], trials=t1, env=kw),
        "fig8a": Grid(ms, _for_team(es, 4), ["open"], [4], trials=f8, init="mixed", env=kw),
    }


def _for_team(evaders: list[str], n: int) -> list[str]:
    """``evaders`` without the learned ones trained against another team size than ``n``."""
    return [e for e in evaders if learned_evader_team(e) in (None, n)]


def tally(rows: Sequence[dict[str, Any]], grid: str) -> list[dict[str, Any]]:
    """``adversary.csv``'s rows of one grid's ``trials.csv`` rows, by method then evader."""
    cells: dict[tuple[str, str], dict[str, Any]] = {}
    for r in rows:
        c = cells.setdefault(
            (r["method"], r["evader"]),
            {"grid": grid, "method": r["method"], "evader": r["evader"]}
            | dict.fromkeys(COLUMNS[3:], 0),
        )
        escaped = r["outcome"] == "escaped"
        open_start = int(r["escapable"]) == 0
        c["trials"] += 1
        c["success"] += int(r["success"])
        c["contact_trials"] += int(float(r["collisions"]) > 0)
        c["escaped"] += int(escaped)
        c["escapable"] += int(not open_start)
        c["escaped_not_escapable"] += int(escaped and open_start)
        c["captured_not_escapable"] += int(r["outcome"] == "captured" and open_start)
    return [cells[k] for k in sorted(cells)]


SCENES = {"table1": ("two_obstacles", 3), "fig8a": ("open", 4)}
"""Each grid's scenario and team size (for the commands that replay a trial)."""


def open_escapes(
    rows: Sequence[dict[str, Any]], grid: str, folder: Path | str = "."
) -> list[dict[str, Any]]:
    """The trials an evader won from a start that was not escapable.

    Each with the ``pursuit-demo --grid`` command that replays it (from ``folder``, the
    grid's output folder, as ``grid.json`` there describes it) into a GIF.
    """
    scenario, n = SCENES[grid]
    out = []
    for r in rows:
        if r["outcome"] != "escaped" or int(r["escapable"]) != 0:
            continue
        init = r.get("init", "any")
        cmd = (
            f"pursuit-demo --grid {Path(folder) / 'grid.json'} --scenario {scenario} "
            f"--pursuers {n} --method {r['method']} "
            f"--evader {r['evader']} --seed {r['seed']}"
            + (f" --init {init}" if init != "any" else "")
            + f" --save {grid}-{r['method']}-{r['evader']}-{r['seed']}.gif"
        )
        out.append({"grid": grid, "method": r["method"], "evader": r["evader"],
                    "seed": int(r["seed"]), "command": cmd})  # fmt: skip
    return sorted(out, key=lambda w: (w["method"], w["evader"], w["seed"]))


def markdown(table: Sequence[dict[str, Any]]) -> str:
    """The tally as a markdown table (one row per grid, method and evader)."""
    head = (
        "| grid | method | evader | trials | success | contact trials | escaped | escapable "
        "starts | escaped, not escapable | captured of not escapable |\n"
        "|---|---|---|---|---|---|---|---|---|---|\n"
    )
    body = []
    for c in table:
        free = c["trials"] - c["escapable"]
        cap = f"{c['captured_not_escapable']} / {free}" if free else "–"
        body.append(
            f"| {c['grid']} | {c['method']} | {c['evader']} | {c['trials']} | {c['success']} | "
            f"{c['contact_trials']} | {c['escaped']} | {c['escapable']} | "
            f"{c['escaped_not_escapable']} | {cap} |"
        )
    return head + "\n".join(body) + "\n"


def run_adversary(
    out: Path,
    workers: int | None = None,
    resume: bool = False,
    overwrite: bool = False,
    progress: bool = True,
    selected: dict[str, Grid] | None = None,
    **run: Any,
) -> list[dict[str, Any]]:
    """Run the grids (``selected``, default ``grids()``) into ``out/<key>/``; write the tally.

    ``out/adversary.csv`` and ``out/adversary.md`` are written atomically; ``run`` goes to
    ``eval.grid.run_grid`` (``backend``, ``address``, ``record``). Returns the tally.
    """
    out.mkdir(parents=True, exist_ok=True)
    table: list[dict[str, Any]] = []
    wins: list[dict[str, Any]] = []
    for key, grid in (selected or grids()).items():
        rows = run_grid(grid, out / key, workers, resume, overwrite, progress, **run)
        table += tally(rows, key)
        wins += open_escapes(rows, key, out / key)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    w.writeheader()
    w.writerows(table)
    write_atomic(out / "adversary.csv", buf.getvalue())
    text = "# Learned and scripted evaders against every pursuer method\n\n" + markdown(table)
    text += "\n## Escapes from starts that were not escapable\n\n"
    text += (
        "".join(
            f"- {w['grid']}, {w['method']} against {w['evader']}, seed {w['seed']}: "
            f"`{w['command']}`\n"
            for w in wins
        )
        or "None.\n"
    )
    write_atomic(out / "adversary.md", text)
    return table


__all__ = ["COLUMNS", "METHODS", "grids", "markdown", "open_escapes", "run_adversary", "tally"]
