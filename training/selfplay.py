"""Self-play: ``pursuit-train --algo mappo --self-play ROUNDS``, MAPPO pursuers and a learned evader.

Round r trains the pursuers (MAPPO, bare or with ``--shield-in-loop``) for ``steps`` env
steps against the latest evader (round 1: the scripted ``--evader``), then a MAPPO evader
for ``steps`` against those pursuers (run as ``mappo``, or ``mappo-shield`` when they were
trained with the shield in the loop). Each side continues from its own latest networks
(``init_from``: round r's pursuers start from round r - 1's, round 1's from
``--init-from`` if given, else fresh; round r's evader from round r - 1's, round 1's
fresh). Each phase is an ordinary MAPPO run (its own folder,
``COMMAND``, ``curve.csv``, checkpoint), seeded ``seed + 2 r`` and ``seed + 2 r + 1``. After
each round both sides are judged on ``eval_episodes`` held-out starts (seeds 10000, ...):
the pursuers' success (capture, no contact) and the evader's escape rate, against each
other. ``OUT/``:

* ``round-<r>/pursuers/``, ``round-<r>/evader/``: the phases' training folders;
* ``final/pursuers/``, ``final/evader/``: copies of the last round's pair;
* ``best-response/``: an evader trained from scratch (fresh networks) for ``steps``
  against the final pursuers;
* ``selfplay.csv`` (round, pursuers' success, evader's escape rate, wall time [s]),
  ``selfplay.png``, ``selfplay.json``: the rounds, the **exploitability** (the
  best-response evader's escape rate against the final pursuers, and their success
  against it, beside the scripted evaders' escape rates and the pursuers' success against
  them) and the time each phase took;
* ``COMMAND``: the command line that reruns it.

``steps`` is per phase: a run takes ``(2 * ROUNDS + 1) * steps`` env steps. ``train_init``
applies to the evader phases (the pursuers' start random); every other setting to both.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import time
from pathlib import Path
from typing import Any

from agents.mappo_policy import MAPPO_FILE
from pursuit_env.files import write_atomic
from pursuit_env.outcome import Outcome, is_success
from training import mappo
from training.common import episode_ends, run_trainer
from training.rerun import write_command

SCRIPTED = ("random", "gp", "mcp", "pfp")
"""The scripted evaders the final pursuers are also judged against (exploitability)."""

EVAL_SEED = 10_000
"""First seed of the held-out evaluation starts (as the trainers' curves)."""


def _actor(folder: Path) -> Any:
    """``obs (k, D) -> actions (k, 2)``: the deterministic MAPPO actor of a training folder."""
    return mappo.MAPPOPursuer(folder).actions


def outcomes(args: mappo.MAPPOArgs, act: Any, episodes: int) -> dict[str, float]:
    """The learning side's episodes of ``args``' evaluation env with ``act``: rates of each end.

    ``success`` (a capture with no pursuer contact), ``escaped``, ``captured`` over
    ``episodes`` held-out starts (``EVAL_SEED`` ...), the learners acting with ``act``.
    """
    counts = {"success": 0, "escaped": 0, "captured": 0}
    for info in episode_ends(act, args, episodes, EVAL_SEED):
        end = int(info["outcome"])
        counts["escaped"] += end == Outcome.ESCAPED
        counts["captured"] += end == Outcome.CAPTURED
        counts["success"] += bool(is_success(info))
    return {k: v / episodes for k, v in counts.items()}


def _phase(args: mappo.MAPPOArgs, out: Path, progress: bool, **change: Any) -> tuple[Path, float]:
    """One MAPPO run of ``args`` with ``change`` into ``out``; (its folder, wall time [s])."""
    t0 = time.perf_counter()
    run = dataclasses.replace(args, out=str(out), self_play=0, **change)
    mappo.check_args(run)
    folder = mappo.train(run, progress=progress)
    return folder, time.perf_counter() - t0


def run(args: mappo.MAPPOArgs, resume: bool = False, progress: bool = True) -> Path:
    """Self-play for ``args.self_play`` rounds into ``args.out`` (module docstring).

    Returns ``OUT/final/pursuers``. ``resume`` is refused (each phase is short; rerun it).
    """
    if resume:
        raise ValueError("self-play runs are not resumed: rerun the command into a new --out")
    if args.role != "pursuer" or args.evader_checkpoint or args.opponent_checkpoint:
        raise ValueError(
            "self-play alternates both sides itself: give no --role evader, "
            "--evader-checkpoint or --opponent-checkpoint"
        )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_command(out, "mappo", args, mappo.CLI_FIELDS)
    opponent = "mappo-shield" if args.shield_in_loop else "mappo"
    learner = {"role": "evader", "opponent": opponent, "shield_in_loop": False,
               "shield_penalty": 0.0, "body_margin": 0.0}  # fmt: skip
    t0 = time.perf_counter()
    rounds: list[dict[str, Any]] = []
    curve = ["round,pursuers_success,evader_escape,wall_time"]
    evader, pursuers = "", args.init_from
    for r in range(1, args.self_play + 1):
        pur, t_p = _phase(args, out / f"round-{r}" / "pursuers", progress,
                          seed=args.seed + 2 * r, evader_checkpoint=evader,
                          train_init="any", init_from=pursuers)  # fmt: skip
        ev, t_e = _phase(args, out / f"round-{r}" / "evader", progress,
                         seed=args.seed + 2 * r + 1, opponent_checkpoint=str(pur),
                         init_from=evader, **learner)  # fmt: skip
        evader, pursuers = str(ev), str(pur)
        judge = dataclasses.replace(args, evader_checkpoint=evader, self_play=0)
        res = outcomes(judge, _actor(pur), args.eval_episodes)
        rounds.append({"round": r, "pursuers": str(pur), "evader": evader,
                       "pursuers_success": res["success"], "evader_escape": res["escaped"],
                       "pursuers_seconds": t_p, "evader_seconds": t_e})  # fmt: skip
        curve.append(f"{r},{res['success']},{res['escaped']},{time.perf_counter() - t0:.1f}")
        write_atomic(out / "selfplay.csv", "\n".join(curve) + "\n")
    final = out / "final"
    for side, src in (("pursuers", rounds[-1]["pursuers"]), ("evader", rounds[-1]["evader"])):
        dest = final / side
        if dest.exists():
            shutil.rmtree(dest)
        shutil.copytree(src, dest)
    br, t_br = _phase(args, out / "best-response", progress, seed=args.seed + 1,
                      opponent_checkpoint=str(final / "pursuers"), init_from="", **learner)  # fmt: skip
    act = _actor(final / "pursuers")
    best = outcomes(
        dataclasses.replace(args, evader_checkpoint=str(br), self_play=0), act, args.eval_episodes
    )
    scripted = {
        e: outcomes(dataclasses.replace(args, evader=e, self_play=0), act, args.eval_episodes)
        for e in SCRIPTED
    }
    summary = {
        "rounds": rounds,
        "opponent": opponent,
        "steps_per_phase": args.steps,
        "eval_episodes": args.eval_episodes,
        "exploitability": {
            "best_response_escape": best["escaped"],
            "best_response_success": best["success"],
            "best_response_seconds": t_br,
            "scripted_escape": {e: v["escaped"] for e, v in scripted.items()},
            "scripted_success": {e: v["success"] for e, v in scripted.items()},
        },
        "wall_time": time.perf_counter() - t0,
    }
    write_atomic(out / "selfplay.json", json.dumps(summary, indent=2))
    plot(out / "selfplay.csv", out / "selfplay.png")
    print(
        f"self-play: {args.self_play} rounds; best-response escape rate "
        f"{best['escaped']:.2f} against the final pursuers, their success "
        f"{best['success']:.2f} (scripted: "
        + ", ".join(f"{e} {v['escaped']:.2f}" for e, v in scripted.items())
        + f"); wrote {out / 'selfplay.csv'}"
    )
    return final / "pursuers"


def plot(csv_path: Path, png: Path) -> None:
    """Both sides' success per round (``selfplay.csv``) as a PNG."""
    import csv

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = list(csv.DictReader(csv_path.open()))
    r = [int(x["round"]) for x in rows]
    fig, ax = plt.subplots(figsize=(5, 3.2))
    ax.plot(r, [float(x["pursuers_success"]) for x in rows], "o-", label="pursuers' success")
    ax.plot(r, [float(x["evader_escape"]) for x in rows], "s-", label="evader's escape rate")
    ax.set_xlabel("round")
    ax.set_ylabel("rate (held-out starts)")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xticks(r)
    ax.legend()
    fig.tight_layout()
    fig.savefig(png, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """``pursuit-train --algo mappo --self-play ROUNDS ...`` (``training.cli`` routes it here)."""
    doc = mappo.__doc__.splitlines()[0]
    return run_trainer(
        "mappo", doc, mappo.MAPPOArgs, mappo.CLI_FIELDS, run, MAPPO_FILE, argv, mappo.check_args
    )


__all__ = ["SCRIPTED", "main", "outcomes", "plot", "run"]
