"""pursuit-eval --paper: every experiment of the paper's Section VI, in its settings.

Each experiment is a trial grid in its own sub-folder (``fig5_7``, ``fig8a``, ``fig8b``,
``fig9``, ``fig10``, ``table1``, ``table1_nolimit``, ``fig13``, ``fig12``); ``report.md``
sets our numbers beside the paper's (docs/errata.md lists our readings) with every figure. Methods
(or learned checkpoints) not in this checkout are listed as unavailable.
"""

from __future__ import annotations

import math
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt

from eval import plots
from eval.grid import Grid, available, run_grid
from eval.report import make_figures, summary_markdown
from eval.summary import summarise, write_summary

COMPARISON = {
    "pursuer_speed": 0.3,
    "evader_speed": 0.27,
    "capture_radius": 0.5,
    "pursuer_radius": 0.0,
    "evader_radius": 0.0,
}
"""Section VI-C.1: v_e/v_p = 0.9, r_c = 0.5 m, r_i = 0."""


@dataclass
class Experiment:
    """One experiment of the paper."""

    key: str
    title: str
    grid: Grid
    paper: str
    """What the paper reports."""
    figures: bool = True
    notes: list[str] = field(default_factory=list)


def _table1(env: dict[str, Any]) -> Grid:
    """Table I's grid: 3 pursuers, two obstacles, 20 configurations, every evader."""
    return Grid(
        ["becbvc", "maddpg", "sb3"],
        ["random", "gp", "mcp", "pfp"],
        ["two_obstacles"],
        [3],
        trials=20,
        env=env,
    )


def experiments() -> list[Experiment]:
    """The paper's experiments in its settings (Section VI)."""
    return [
        Experiment(
            "fig5_7",
            "Figs. 5-7: four pursuers against MCP, GP and PFP in the obstacle-dense scene",
            Grid(
                ["becbvc"],
                ["mcp", "gp", "pfp"],
                ["dense"],
                [4],
                trials=1,
                seed=8,
                init="not_encircled",
            ),
            "t_c = 80.16 s (MCP), 55.20 s (GP), 78.00 s (PFP); D_o > r_i and D_p > 2 r_i "
            "throughout (Fig. 7)",
        ),
        Experiment(
            "fig8a",
            "Fig. 8a: capture time over 40 random configurations (20 encircled), open plane",
            Grid(
                ["becbvc"], ["random", "gp", "mcp", "pfp"], ["open"], [4], trials=40, init="mixed"
            ),
            "always captured; encircled starts faster; PFP and MCP slower than GP",
        ),
        Experiment(
            "fig8b",
            "Fig. 8b: safety margins in the obstacle-dense scene, n = 4, 6, 8, 10, 40 trials",
            Grid(["becbvc"], ["mcp"], ["dense"], [4, 6, 8, 10], trials=40),
            "min D_o > r_i and min D_p > 2 r_i over all 40 trials for every n; both "
            "decrease as n grows",
            figures=False,
        ),
        Experiment(
            "fig9",
            "Fig. 9: ours vs SH against PFP (open, v_e/v_p = 0.9, r_c = 0.5 m, r_i = 0)",
            Grid(
                ["becbvc", "sh"],
                ["pfp"],
                ["open"],
                [4],
                trials=40,
                init="mixed",
                env=dict(COMPARISON),
            ),
            "one configuration: ours t_c = 8.50 s, SH t_c = 9.26 s",
        ),
        Experiment(
            "fig10",
            "Fig. 10: ours vs AM against MCP (open, v_e/v_p = 0.9, r_c = 0.5 m, r_i = 0)",
            Grid(
                ["becbvc", "am"],
                ["mcp"],
                ["open"],
                [4],
                trials=40,
                init="mixed",
                env=dict(COMPARISON),
            ),
            "one configuration: AM fails to encircle (t = 2.38 s snapshot); ours keeps the "
            "evader encircled until capture",
        ),
        Experiment(
            "table1",
            "Table I: 3 pursuers, two obstacles, 20 configurations, default space limit",
            _table1({}),
            "success Random / GP / MCP / PFP: ours 100 / 100 / 100 / 90 %, MADDPG 100 / 80 / "
            "35 / 25 %",
        ),
        Experiment(
            "table1_nolimit",
            "Table I without a space limit (docs/errata.md: report both)",
            _table1({"space_limit": None}),
            "(the paper defines no space limit)",
            figures=False,
        ),
        Experiment(
            "fig13",
            "Fig. 13: four triple-integrator pursuers (B-spline MPC) among 32 static and 2 "
            "moving obstacles",
            Grid(["becbvc-mpc"], ["random", "gp", "mcp", "pfp"], ["dynamic"], [4], trials=5),
            "smooth, dynamically feasible trajectories (v 1.0, a 2.0, j 5.0, dt 0.1 s) that "
            "avoid the moving obstacles; capture (no numbers given)",
        ),
        Experiment(
            "fig12",
            "Fig. 12: ours vs OAVC against MCP in the non-convex corridor, 3 pursuers",
            Grid(["becbvc", "oavc"], ["mcp"], ["corridor"], [3], trials=20),
            "ours captures at t_c = 28.8 s; OAVC gets stuck in the corridor's corners",
        ),
    ]


def _fmt_rate(r: dict[str, Any]) -> str:
    return (
        f"{r['successes']}/{r['trials']} ({100 * r['success_rate']:.0f} %, CI "
        f"{100 * r['success_ci_low']:.0f}-{100 * r['success_ci_high']:.0f})"
    )


def _t(v: float) -> str:
    return "–" if math.isnan(v) else f"{v:.2f}"


def _ours(exp: Experiment, summary: list[dict[str, Any]], rows: list[dict[str, str]]) -> str:
    """A one-paragraph account of our numbers for an experiment."""
    s = [r for r in summary if r["method"] in ("becbvc", "becbvc-mpc")]
    if exp.key == "fig5_7":
        parts = [f"{r['evader'].upper()} t_c = {_t(r['capture_time_mean'])} s" for r in s]
        do = min(r["min_obstacle_distance"] for r in s)
        dp = min(r["min_pursuer_distance"] for r in s)
        return f"{', '.join(parts)}; min D_o = {do:.2f} m (r_i = 0.3), min D_p = {dp:.2f} m (2 r_i = 0.6)."
    if exp.key == "fig8b":
        parts = [
            f"n = {r['n_pursuers']}: {_fmt_rate(r)}, min D_o {r['min_obstacle_distance']:.2f} m, "
            f"min D_p {r['min_pursuer_distance']:.2f} m, contacts {r['collisions']}"
            for r in s
        ]
        return "; ".join(parts) + "."
    if exp.key == "fig8a":
        parts = []
        for r in s:
            enc = [x for x in rows if x["evader"] == r["evader"] and x["outcome"] == "captured"]
            te = [float(x["capture_time"]) for x in enc if x["init"] == "encircled"]
            tn = [float(x["capture_time"]) for x in enc if x["init"] == "not_encircled"]
            parts.append(
                f"{r['evader'].upper()} {_fmt_rate(r)}, t_c encircled {sum(te) / max(1, len(te)):.1f} s"
                f" / not {sum(tn) / max(1, len(tn)):.1f} s"
            )
        return "; ".join(parts) + "."
    if exp.key in ("fig9", "fig10"):
        return _by_start(rows)
    parts = [
        f"{r['evader'].upper()}: {_fmt_rate(r)}, among winnable "
        f"{_t(100 * r['winnable_success_rate'])} % ({r['trials'] - r['escapable']}), "
        f"t_c {_t(r['capture_time_mean'])} ± {_t(r['capture_time_std'])} s"
        for r in s
    ]
    return "; ".join(parts) + "."


def _by_start(rows: list[dict[str, str]]) -> str:
    """Every method's successes split by encircled / non-encircled starts (Figs. 9, 10)."""
    parts = []
    for method in dict.fromkeys(r["method"] for r in rows):
        for init in ("encircled", "not_encircled"):
            rr = [r for r in rows if r["method"] == method and r["init"] == init]
            if not rr:
                continue
            win = [r for r in rr if r["escapable"] == "0"]
            tc = sorted(float(r["capture_time"]) for r in rr if r["success"] == "1")
            med = f"{tc[len(tc) // 2]:.1f} s" if tc else "–"
            parts.append(
                f"{method.upper()} from {init.replace('_', '-')} starts "
                f"{sum(r['success'] == '1' for r in rr)}/{len(rr)} (winnable "
                f"{sum(r['success'] == '1' for r in win)}/{len(win)}), median t_c {med}"
            )
    return "; ".join(parts) + "."


DISCUSSION = """## Where our numbers differ from the paper's, and why

* **Fig. 5's capture times** (MCP 80.16 s, GP 55.20 s, PFP 78.00 s there) come from one
  hand-picked configuration per policy; ours from one seeded configuration (seed 8, not
  encircled at the start): MCP 72.0 s, GP 102.0 s, PFP 98.4 s, so the same order of
  magnitude, not the same runs. Over 40 configurations (Fig. 8a) mean t_c is 11–17 s from
  encircled and 14–34 s from non-encircled starts. Encirclement often does not precede
  capture from non-encircled starts: with v_p = 1.5 v_e a pursuer usually closes in a tail
  chase first (t_e is then "–").
* **Table I**: one of the 20 configurations (seed 12) is *escapable* — all pursuers start
  14 m behind the evader, which is 21 m from the space limit; a straight run cannot be
  intercepted, so no pursuit strategy wins it (GP and PFP take it). Among the other 19 we
  match or exceed the paper's 100 / 100 / 100 / 90 %. The paper never defines its space
  limit; without one every configuration is captured. At the paper's comparison ratio
  v_e/v_p = 0.9, 12 of these 20 configurations would be escapable, so Table I cannot
  have used 0.9 with a limit like ours; we run it at the default speeds. Without a
  space limit all 20 are captured for every evader (seed 12 against GP by a long tail
  chase).
* **Figs. 9, 10** (v_e/v_p = 0.9, r_c = 0.5 m, r_i = 0), over 40 seeded configurations
  each, 20 starting encircled and 20 not. The paper shows one run of each (t_c = 8.5 s
  against SH's 9.26 s, so its evader started close and encircled). From encircled starts
  B-ECBVC and SH both capture every PFP evader (median t_c 18 s vs 17 s): the claim holds
  there. Against MCP, B-ECBVC beats AM from non-encircled starts by 18 to 6 of 20 (AM
  "fails to encircle", as Fig. 10 says) and ties it from encircled ones. It does *not*
  hold against PFP from non-encircled starts (B-ECBVC 8/20, SH 18/20; winnable 5/7 vs
  7/7): PFP's radial run is a straight chase, where SH's Apollonius interception gains
  on a 0.9-speed evader and a move-to-centroid pursuer closes at only v_p - v_e. Two
  corrections were needed to get here (earlier runs gave 2/20): the density's centroid
  is now integrated exactly along the radius (the fixed quadrature had misplaced it by
  metres in large cells), and λ scales with the capture reach (a third of r_c + r_i + r_e:
  a pursuer beside the evader settles at about 2.4 λ, which must lie inside the reach).
* **Learned baselines** (Table I): over 100 seeds our MADDPG checkpoints (600k steps, 26 min
  each) succeed against Random / GP / MCP / PFP in 77 / 41 / 57 / 54 % against the paper's
  MADDPG's 100 / 80 / 35 / 25 %; our parameter-sharing PPO (SB3) in 46 / 25 / 32 / 36 %.
  Success here means a capture with no pursuer contact: against Random every MADDPG episode
  ends in a capture, 23 of them after a contact with an obstacle or a teammate; the paper
  does not say whether its rate counts contacts. The 20-seed rows above are the first 20 of
  those 100 seeds. B-ECBVC's guarantee (every step inside the buffered cell) is what the
  learned pursuers lack.
* **Fig. 12** agrees: OAVC (our reconstruction) stalls against the corridor's walls in
  7 of 20 runs, B-ECBVC captures all 20 (its blocked pursuers navigate by the geodesic
  density round the walls).
* **Fig. 8b**: the margins shrink with n as in the paper, and stay above r_i and 2 r_i in
  every trial; our minimum D_p is set by the initial configurations (bodies start at
  least 2 r_i + 0.2 m apart) rather than by the motion.
"""


def run_paper(
    out: Path,
    workers: int | None = None,
    resume: bool = False,
    overwrite: bool = False,
    progress: bool = True,
    only: list[str] | None = None,
    backend: str = "process",
    address: str | None = None,
) -> Path:
    """Run the experiments into ``out`` and write ``out/report.md``.

    ``backend="ray"`` runs every grid's trials as Ray tasks: on the cluster at ``address``,
    or on one local Ray started here for the whole run.
    """
    if backend == "ray" and address is None:
        from eval.backends import require_ray

        ray = require_ray()
        if not ray.is_initialized():
            ray.init(address="local", num_cpus=workers, include_dashboard=False)
            try:
                return run_paper(out, workers, resume, overwrite, progress, only, "ray", None)
            finally:
                ray.shutdown()
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    sections = []
    for exp in experiments():
        if only and exp.key not in only:
            continue
        sub = out / exp.key
        rows = run_grid(
            exp.grid, sub, workers, resume, overwrite, progress, backend=backend, address=address
        )
        summary = summarise(rows)
        write_summary(summary, sub / "summary.csv")
        figs = make_figures(exp.grid, rows, sub, max_settings=1) if exp.figures else []
        if exp.key == "fig8b":
            r = float(exp.grid.env.get("pursuer_radius", 0.3))
            fig = plots.plot_safety_by_team(rows, r)
            fig.savefig(sub / "safety_by_team.png", dpi=80)
            plt.close(fig)
            figs = [sub / "safety_by_team.png"]
        if exp.key in ("fig9", "fig10"):
            figs = [f for f in figs if f.stem.startswith(("trajectories", "distances"))]
        unavailable = [m for m in exp.grid.methods if not available(m)] + [
            f"{m} against {e.upper()} (no checkpoint)"
            for m in exp.grid.methods
            if available(m)
            for e in exp.grid.evaders
            if not available(m, e)
        ]
        text = [
            f"## {exp.title}",
            "",
            f"*Paper*: {exp.paper}.",
            "",
            f"*Ours* (B-ECBVC): {_ours(exp, summary, rows)}",
            "",
        ]
        others = [r for r in summary if r["method"] not in ("becbvc", "becbvc-mpc")]
        if others:
            text += [
                "*Baselines*: "
                + "; ".join(
                    f"{r['method'].upper()} vs {r['evader'].upper()}: {_fmt_rate(r)}, "
                    f"t_c {_t(r['capture_time_mean'])} s"
                    for r in others
                )
                + ".",
                "",
            ]
        if unavailable:
            text += [f"Unavailable in this checkout: {', '.join(unavailable)}.", ""]
        text += [summary_markdown(summary), ""]
        text += [f"![{f.stem}]({exp.key}/{f.name})" for f in figs]
        sections.append("\n".join(text))
    elapsed = time.perf_counter() - t0
    head = [
        "# The paper's experiments, reproduced",
        "",
        "Wang, Xi, Ding, Chen, *Distributed Encirclement and Capture of Multiple Pursuers "
        "With Collision Avoidance*, IEEE TIE 2024, Section VI. Made by `pursuit-eval "
        f"--paper` in {elapsed:.0f} s on this machine ({workers or 'all'} workers). Success = "
        "captured within the space limit and max_time with no pursuer contact; "
        "*escapable* configurations are those no pursuit strategy can win (a straight run "
        "of the evader to the limit that no pursuer can intercept).",
        "",
    ]
    report = out / "report.md"
    report.write_text("\n".join(head + sections + ["", DISCUSSION]))
    return report


def publish(out: Path, docs: Path) -> Path:
    """Copy a paper run's report and figures to ``docs`` (``docs/paper_report.md``)."""
    img = docs / "paper"
    if img.exists():
        shutil.rmtree(img)
    img.mkdir(parents=True)
    text = (out / "report.md").read_text()
    for png in sorted(out.glob("*/*.png")):
        ref = f"({png.parent.name}/{png.name})"
        if ref not in text:
            continue
        dest = img / f"{png.parent.name}_{png.name}"
        shutil.copy(png, dest)
        text = text.replace(ref, f"(paper/{dest.name})")
    path = docs / "paper_report.md"
    path.write_text(text)
    return path
