"""pursuit-eval --paper: every experiment of the paper's Section VI, in its settings.

Each experiment is a trial grid in its own sub-folder (``fig5_7``, ``fig8a``, ``fig8b``,
``fig9``, ``fig10``, ``table1``, ``table1_nolimit``, ``fig13``, ``fig12``); ``report.md``
sets our numbers beside the paper's (docs/errata.md lists our readings) with every figure, and
ends with a discussion (``discussion``) computed from the same run's rows: the paper's own numbers
are the ``PAPER_*`` constants. Methods (or learned checkpoints) not in this checkout are listed as
unavailable.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import shutil
import statistics
import textwrap
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt

from eval import plots
from eval.grid import EVADERS, Grid, available, run_grid
from eval.html import EXPERIMENTS_FILE, write_html
from eval.report import make_figures, summary_markdown
from eval.summary import summarise, write_summary
from pursuit_env.files import write_atomic

COMPARISON = {
    "pursuer_speed": 0.3,
    "evader_speed": 0.27,
    "capture_radius": 0.5,
    "pursuer_radius": 0.0,
    "evader_radius": 0.0,
}
"""Section VI-C.1: v_e/v_p = 0.9, r_c = 0.5 m, r_i = 0."""

# The paper's own numbers (its claims, Section VI), set beside ours in the report.
PAPER_FIG5_TC = {"mcp": 80.16, "gp": 55.20, "pfp": 78.00}
"""The paper's Fig. 5 capture times t_c [s] by evader, one configuration each."""
PAPER_FIG9_TC = {"becbvc": 8.50, "sh": 9.26}
"""The paper's Fig. 9 capture times t_c [s], ours and SH's, one configuration."""
PAPER_FIG12_TC = 28.8
"""The paper's Fig. 12 capture time t_c [s] of ours against MCP in the corridor."""
PAPER_TABLE1 = {
    "becbvc": {"random": 100, "gp": 100, "mcp": 100, "pfp": 90},
    "maddpg": {"random": 100, "gp": 80, "mcp": 35, "pfp": 25},
}
"""The paper's Table I success rates [%] by method and evader."""


def _rates(rates: dict[str, float]) -> str:
    """Rates [%] as "a / b / c / d" in the order Random / GP / MCP / PFP ("–" if absent)."""
    return " / ".join(f"{rates[e]:.0f}" if e in rates else "–" for e in EVADERS)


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


LEARNED = {"maddpg": "MADDPG", "sb3": "parameter-sharing PPO (SB3)", "mappo": "MAPPO"}
"""The learned baselines of Table I, as the discussion names them (each also runs inside
the safety shield, as ``<method>-shield``)."""


def _learned_name(method: str) -> str:
    base = method.removesuffix("-shield")
    return LEARNED[base] + (" with the shield" if method != base else "")


def _table1(env: dict[str, Any]) -> Grid:
    """Table I's grid: 3 pursuers, two obstacles, 20 configurations, every evader."""
    return Grid(
        ["becbvc", *(m + suffix for m in LEARNED for suffix in ("", "-shield"))],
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
            "t_c = "
            + ", ".join(f"{t:.2f} s ({e.upper()})" for e, t in PAPER_FIG5_TC.items())
            + "; D_o > r_i and D_p > 2 r_i throughout (Fig. 7)",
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
                ["becbvc", "sh", "becbvc-intercept"],
                ["pfp"],
                ["open"],
                [4],
                trials=40,
                init="mixed",
                env=dict(COMPARISON),
            ),
            f"one configuration: ours t_c = {PAPER_FIG9_TC['becbvc']:.2f} s, SH t_c = "
            f"{PAPER_FIG9_TC['sh']:.2f} s",
        ),
        Experiment(
            "fig10",
            "Fig. 10: ours vs AM against MCP (open, v_e/v_p = 0.9, r_c = 0.5 m, r_i = 0)",
            Grid(
                ["becbvc", "am", "becbvc-intercept"],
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
            f"success Random / GP / MCP / PFP: ours {_rates(PAPER_TABLE1['becbvc'])} %, "
            f"MADDPG {_rates(PAPER_TABLE1['maddpg'])} %",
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
            f"ours captures at t_c = {PAPER_FIG12_TC} s; OAVC gets stuck in the corridor's corners",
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
        ri = float(_setting(exp.key, "pursuer_radius"))
        return (
            f"{', '.join(parts)}; min D_o = {do:.2f} m (r_i = {ri:g}), min D_p = {dp:.2f} m "
            f"(2 r_i = {2 * ri:g})."
        )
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
            med = _sec(_median_tc(rr))
            parts.append(
                f"{method.upper()} from {init.replace('_', '-')} starts "
                f"{sum(r['success'] == '1' for r in rr)}/{len(rr)} (winnable "
                f"{sum(r['success'] == '1' for r in win)}/{len(win)}), median t_c {med}"
            )
    return "; ".join(parts) + "."


# The discussion: every number in it is computed from the rows of the run; the paper's own
# are the PAPER_* constants above.

Rows = list[dict[str, str]]


def _ev(evader: str) -> str:
    """An evader's name as the paper writes it (Random, GP, MCP, PFP)."""
    return "Random" if evader == "random" else evader.upper()


def _setting(key: str, name: str) -> Any:
    """Env parameter ``name`` of experiment ``key``: its grid's, the scenario's or the paper's."""
    from pursuit_env.config import PAPER_DEFAULTS
    from pursuit_env.scenarios import load_scenario

    grid = next(e.grid for e in experiments() if e.key == key)
    return {
        **PAPER_DEFAULTS,
        **load_scenario(grid.scenarios[0]).defaults,
        **{k: v for k, v in grid.env.items() if v is not None},
    }[name]


def _pick(rows: Rows, **match: Any) -> Rows:
    """The rows whose columns equal ``match`` (compared as strings)."""
    return [r for r in rows if all(r[k] == str(v) for k, v in match.items())]


def _wins(rows: Rows) -> int:
    return sum(r["success"] == "1" for r in rows)


def _captured(rows: Rows) -> Rows:
    return [r for r in rows if r["outcome"] == "captured"]


def _winnable(rows: Rows) -> Rows:
    return [r for r in rows if r["escapable"] != "1"]


def _mean_tc(rows: Rows) -> float:
    """Mean t_c [s] over the captured rows (NaN if none)."""
    tc = [float(r["capture_time"]) for r in _captured(rows)]
    return statistics.fmean(tc) if tc else math.nan


def _median_tc(rows: Rows) -> float:
    """Median t_c [s] over the successful rows (NaN if none)."""
    tc = [float(r["capture_time"]) for r in rows if r["success"] == "1"]
    return statistics.median(tc) if tc else math.nan


def _sec(v: float) -> str:
    return "–" if math.isnan(v) else f"{v:.1f} s"


def _pct(k: int, n: int) -> float:
    return 100 * k / n if n else math.nan


def _seeds(seeds: list[str]) -> str:
    ss = sorted({int(s) for s in seeds})
    return ("seed " if len(ss) == 1 else "seeds ") + ", ".join(map(str, ss))


def _names(names: list[str]) -> str:
    """Names joined as "A", "A and B", "A, B and C"."""
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def _verdict(a: float, b: float) -> str:
    """How ``a`` compares with ``b``: "beats", "ties" or "trails"."""
    return "beats" if a > b else "ties" if a == b else "trails"


def _versus(ours: dict[str, float], paper: dict[str, float], more: str, less: str) -> str:
    """Per evader, whether ``ours`` is above (``more``), below (``less``) or equal to ``paper``."""
    groups: dict[str, list[str]] = {more: [], less: [], "equal": []}
    for e, p in paper.items():
        if e in ours and not math.isnan(ours[e]):
            groups[more if ours[e] > p else less if ours[e] < p else "equal"].append(_ev(e))
    return ", ".join(f"{w} for {_names(es)}" for w, es in groups.items() if es)


def _fig5(rows: Rows) -> str | None:
    """Fig. 5: our capture time per evader beside the paper's; Fig. 7's margins."""
    rows = _pick(rows, method="becbvc")
    if not rows:
        return None
    ours: dict[str, float] = {}
    parts = []
    for e in PAPER_FIG5_TC:
        rr = _pick(rows, evader=e)
        if rr and len(_captured(rr)) == len(rr):
            ours[e] = _mean_tc(rr)
            parts.append(f"{_ev(e)} {_sec(ours[e])}")
        elif rr:
            parts.append(f"{_ev(e)} captured in {len(_captured(rr))} of {len(rr)}")
    starts = " or ".join(sorted({r["init"].replace("_", " ") for r in rows}))
    text = (
        "**Fig. 5's capture times** (the paper's: "
        + ", ".join(f"{_ev(e)} {t:.2f} s" for e, t in PAPER_FIG5_TC.items())
        + ") come from one hand-picked configuration per policy, ours from "
        f"{_seeds([r['seed'] for r in rows])} ({starts} at the start): {', '.join(parts)}"
    )
    if ours:
        text += f" (against the paper's: {_versus(ours, PAPER_FIG5_TC, 'longer', 'shorter')})"
    ri = float(_setting("fig5_7", "pursuer_radius"))
    do = min(float(r["min_obstacle_distance"]) for r in rows)
    dp = min(float(r["min_pursuer_distance"]) for r in rows)
    held = do > ri and dp > 2 * ri
    return text + (
        f"; not the same runs. D_o > r_i and D_p > 2 r_i {'hold' if held else 'do not hold'} "
        f"throughout (min D_o {do:.2f} m, min D_p {dp:.2f} m, r_i = {ri:g} m), "
        + ("as in Fig. 7." if held else "unlike Fig. 7.")
    )


def _fig8a(rows: Rows) -> str | None:
    """Fig. 8a: capture times by start and evader, and captures without encirclement."""
    rows = _pick(rows, method="becbvc")
    if not rows:
        return None
    evaders = [e for e in EVADERS if _pick(rows, evader=e)]
    enc = {e: _mean_tc(_pick(rows, evader=e, init="encircled")) for e in evaders}
    nenc = {e: _mean_tc(_pick(rows, evader=e, init="not_encircled")) for e in evaders}
    both = [e for e in evaders if not (math.isnan(enc[e]) or math.isnan(nenc[e]))]

    def span(ts: dict[str, float]) -> str:
        vs = [v for v in ts.values() if not math.isnan(v)]
        return f"{min(vs):.0f}–{max(vs):.0f} s" if vs else "–"

    caps = _captured(rows)
    text = (
        f"**Fig. 8a** (the paper: always captured, encircled starts faster, PFP and MCP slower "
        f"than GP): B-ECBVC captures {len(caps)} of {len(rows)} ({_wins(rows)} successes); "
        f"mean t_c per evader is {span(enc)} from encircled and {span(nenc)} from "
        "non-encircled starts"
    )
    if both:
        faster = sum(enc[e] < nenc[e] for e in both)
        text += f", shorter from encircled starts against {faster} of {len(both)} evaders" + (
            ", as in the paper" if faster == len(both) else ""
        )
    mean = {e: _mean_tc(_pick(rows, evader=e)) for e in evaders}
    if "gp" in mean and not math.isnan(mean["gp"]):
        others = [e for e in ("pfp", "mcp") if e in mean and not math.isnan(mean[e])]
        slower = [_ev(e) for e in others if mean[e] > mean["gp"]]
        text += ". Mean t_c: " + ", ".join(f"{_ev(e)} {_sec(mean[e])}" for e in evaders)
        if others and len(slower) == len(others):
            text += f"; {_names(slower)} slower than GP, as in the paper"
        elif others:
            text += f"; slower than GP: {_names(slower) if slower else 'none'}, unlike the paper"
    late = _captured(_pick(rows, init="not_encircled"))
    chase = [r for r in late if math.isnan(float(r["encirclement_time"]))]
    if late:
        ratio = float(_setting("fig8a", "pursuer_speed")) / float(_setting("fig8a", "evader_speed"))
        text += (
            f". Of the {len(late)} captures from non-encircled starts, {len(chase)} came "
            'with no encirclement first (t_e "–")'
            + (
                f": with v_p = {ratio:.2g} v_e a pursuer can close in a tail chase first"
                if chase
                else ""
            )
        )
    return text + "."


def _escapable_seeds(rows: Rows) -> list[str]:
    return sorted({r["seed"] for r in rows if r["escapable"] == "1"}, key=int)


def _table1_bullet(rows: Rows, nolimit: Rows) -> str | None:
    """Table I: the escapable configurations, our rates over the others, no space limit."""
    ours, free = _pick(rows, method="becbvc"), _pick(nolimit, method="becbvc")
    if not ours and not free:
        return None
    parts = []
    lost: list[tuple[str, str]] = []
    if ours:
        seeds = {r["seed"] for r in ours}
        esc = _escapable_seeds(ours)
        lost = [(r["seed"], r["evader"]) for r in ours if r["seed"] in esc and r["success"] != "1"]
        if esc:
            one = len(esc) == 1
            losers = [_ev(e) for e in EVADERS if any(e == x for _, x in lost)]
            parts.append(
                f"{len(esc)} of the {len(seeds)} configurations ({_seeds(esc)}) "
                f"{'is' if one else 'are'} *escapable*: a straight run to the space limit "
                f"that no pursuer can intercept, so no pursuit strategy wins "
                f"{'it' if one else 'them'}"
                + (
                    f" (B-ECBVC loses {'it' if one else 'them'} against {_names(losers)})"
                    if losers
                    else ""
                )
            )
        else:
            parts.append(f"none of the {len(seeds)} configurations is escapable")
        rates = {
            e: _pct(_wins(w), len(w)) for e in EVADERS if (w := _winnable(_pick(ours, evader=e)))
        }
        paper = PAPER_TABLE1["becbvc"]
        below = [_ev(e) for e in EVADERS if e in rates and rates[e] < paper[e]]
        parts.append(
            f"over the {'other ' if esc else ''}{len(seeds) - len(esc)}, B-ECBVC succeeds "
            f"against Random / GP / MCP / PFP in {_rates(rates)} % (the paper's: "
            f"{_rates(paper)} %): "
            + (
                f"below the paper's against {_names(below)}"
                if below
                else "it matches or exceeds them"
            )
        )
    if free:
        caps = {e: (len(_captured(rr)), len(rr)) for e in EVADERS if (rr := _pick(free, evader=e))}
        every = all(c == n for c, n in caps.values())
        text = (
            "the paper never defines its space limit (docs/errata.md); without one B-ECBVC "
            + ("captures every configuration against every evader (" if every else "captures (")
            + ", ".join(f"{_ev(e)} {c}/{n}" for e, (c, n) in caps.items())
            + ")"
        )
        ends = []
        for seed, e in lost:
            for r in _pick(free, seed=seed, evader=e):
                how = f"captured at t_c = {_sec(float(r['capture_time']))}"
                ends.append(
                    f"{_seeds([seed])} against {_ev(e)} "
                    + (how if r["outcome"] == "captured" else r["outcome"])
                )
        if ends:
            text += f"; the runs the limit lost end without it as: {'; '.join(ends)}"
        parts.append(text)
    speeds = float(_setting("table1", "evader_speed")) / float(_setting("table1", "pursuer_speed"))
    parts.append(
        f"Table I runs at the paper's default speeds (v_e/v_p = {speeds:.2g}), not at the "
        "comparisons' 0.9 (why: docs/controllers.md)"
    )
    return (
        "**Table I**: "
        + ". ".join(p[0].upper() + p[1:] if i else p for i, p in enumerate(parts))
        + "."
    )


def _head_to_head(rows: Rows, other: str, init: str) -> tuple[str, int, int]:
    """B-ECBVC against ``other`` from ``init`` starts: (sentence, our wins, its wins)."""
    a, b = _pick(rows, method="becbvc", init=init), _pick(rows, method=other, init=init)
    wa, wb = _winnable(a), _winnable(b)
    text = (
        f"from {init.replace('not_', 'non-')} starts B-ECBVC {_wins(a)}/{len(a)} vs {other.upper()} "
        f"{_wins(b)}/{len(b)} (winnable {_wins(wa)}/{len(wa)} vs {_wins(wb)}/{len(wb)}; median "
        f"t_c {_sec(_median_tc(a))} vs {_sec(_median_tc(b))}): B-ECBVC "
        f"{_verdict(_wins(a), _wins(b))} {other.upper()}"
    )
    return text, _wins(a), _wins(b)


def _intercept(rows: Rows) -> str:
    """The interception option's rates by start, against the default's ('' if not run)."""
    if not _pick(rows, method="becbvc-intercept"):
        return ""
    parts = []
    for init in ("encircled", "not_encircled"):
        a = _pick(rows, method="becbvc", init=init)
        b = _pick(rows, method="becbvc-intercept", init=init)
        if a and b:
            wa, wb = _winnable(a), _winnable(b)
            parts.append(
                f"{init.replace('not_', 'non-')} {_wins(b)}/{len(b)}, winnable "
                f"{_wins(wb)}/{len(wb)} (median t_c {_sec(_median_tc(b))}; the default "
                f"{_wins(a)}/{len(a)}, winnable {_wins(wa)}/{len(wa)})"
            )
    return " With interception (`becbvc-intercept`): " + "; ".join(parts) + "."


def _speed_ratio() -> float:
    """v_e/v_p of the comparisons (Figs. 9, 10)."""
    return float(COMPARISON["evader_speed"] / COMPARISON["pursuer_speed"])


def _comparison_setting() -> str:
    return (
        f"v_e/v_p = {_speed_ratio():.2g}, r_c = {COMPARISON['capture_radius']:g} m, "
        f"r_i = {COMPARISON['pursuer_radius']:g}"
    )


def _starts(rows: Rows) -> str:
    seeds = {(r["init"], r["seed"]) for r in rows}
    n_enc = sum(i == "encircled" for i, _ in seeds)
    return f"{len(seeds)} seeded configurations, {n_enc} starting encircled and {len(seeds) - n_enc} not"


def _fig9(rows: Rows) -> str | None:
    """Fig. 9: B-ECBVC against SH (PFP evader) by start."""
    if not _pick(rows, method="becbvc") or not _pick(rows, method="sh"):
        return None
    parts, hard = [], False
    for init in ("encircled", "not_encircled"):
        if _pick(rows, init=init):
            text, a, b = _head_to_head(rows, "sh", init)
            parts.append(text)
            hard |= init == "not_encircled" and b > a
    text = (
        f"**Fig. 9** ({_comparison_setting()}; {_starts(rows)}). The paper shows one run "
        f"(t_c = {PAPER_FIG9_TC['becbvc']:.2f} s against SH's {PAPER_FIG9_TC['sh']:.2f} s). "
        "Ours: " + "; ".join(parts) + "."
    )
    if hard:
        text += (
            " PFP's radial run is a straight chase, where SH's Apollonius interception gains "
            f"on a {_speed_ratio():.2g}-speed evader and a move-to-centroid pursuer closes at "
            "only v_p - v_e."
        )
    return text + _intercept(rows)


def _fig10(rows: Rows) -> str | None:
    """Fig. 10: B-ECBVC against AM (MCP evader) by start, and who encircles."""
    if not _pick(rows, method="becbvc") or not _pick(rows, method="am"):
        return None
    parts = [
        _head_to_head(rows, "am", init)[0]
        for init in ("encircled", "not_encircled")
        if _pick(rows, init=init)
    ]
    text = (
        f"**Fig. 10** ({_comparison_setting()}; {_starts(rows)}; the paper: AM fails to "
        "encircle, ours keeps the evader encircled until capture). Ours: " + "; ".join(parts)
    )
    late = {m: _pick(rows, method=m, init="not_encircled") for m in ("becbvc", "am")}
    if late["am"] and late["becbvc"]:
        enc = {
            m: sum(not math.isnan(float(r["encirclement_time"])) for r in rr)
            for m, rr in late.items()
        }
        text += (
            f". From non-encircled starts AM encircles the evader in {enc['am']} of "
            f"{len(late['am'])} runs, B-ECBVC in {enc['becbvc']} of {len(late['becbvc'])}"
        )
    return text + "." + _intercept(rows)


def _learned(rows: Rows) -> str | None:
    """Table I's learned baselines: rates over their seeds, captures with contacts."""
    names = [m + suffix for m in LEARNED for suffix in ("", "-shield")]
    methods = [m for m in names if _pick(rows, method=m)]
    if not methods:
        return None
    seeds = {r["seed"] for r in rows if r["method"] in methods}
    parts, caps = [], []
    for m in methods:
        rr = _pick(rows, method=m)
        rates = {e: _pct(_wins(x), len(x)) for e in EVADERS if (x := _pick(rr, evader=e))}
        text = f"our {_learned_name(m)} succeeds in {_rates(rates)} %"
        if m in PAPER_TABLE1:
            paper = PAPER_TABLE1[m]
            text += (
                f" (the paper's {m.upper()}: {_rates(paper)} %; ours is "
                f"{_versus(rates, paper, 'higher', 'lower')})"
            )
        parts.append(text)
        n_cap = {e: len(_captured(_pick(rr, evader=e))) for e in EVADERS if _pick(rr, evader=e)}
        touched = {
            e: sum(r["success"] != "1" for r in _captured(_pick(rr, evader=e))) for e in n_cap
        }
        caps.append(
            f"{m.upper()} captures {' / '.join(str(n_cap[e]) for e in n_cap)} of "
            f"{' / '.join(str(len(_pick(rr, evader=e))) for e in n_cap)} "
            f"({' / '.join(str(touched[e]) for e in n_cap)} of them after a pursuer contact)"
        )
    contacts = {
        m: sum(int(r["collisions"]) for r in _pick(rows, method=m)) for m in ["becbvc", *methods]
    }
    ours = _pick(rows, method="becbvc")
    text = (
        f"**Learned baselines** (Table I, {len(seeds)} seeds): against Random / GP / MCP / PFP, "
        + "; ".join(parts)
        + ". Success means a capture with no pursuer contact; counting every capture, "
        + "; ".join(caps)
        + ". The paper does not say whether its rate counts contacts."
    )
    if ours:
        text += " Pursuer contacts over these trials: " + ", ".join(
            f"{'B-ECBVC' if m == 'becbvc' else m.upper()} {c}" for m, c in contacts.items()
        )
        bare = [m for m in methods if not m.endswith("-shield")]
        shielded = [m for m in methods if m.endswith("-shield")]
        if contacts["becbvc"] == 0 and any(contacts[m] > 0 for m in bare):
            text += (
                ": B-ECBVC's guarantee (every step inside the buffered cell) is what the "
                "learned pursuers lack"
            )
            if shielded and all(contacts[m] == 0 for m in shielded):
                text += (
                    "; inside the shield (B-ECBVC's own safety cell round the actor's step) "
                    "they have none"
                )
        text += "."
    return text


def _fig12(rows: Rows) -> str | None:
    """Fig. 12: OAVC's failed runs against B-ECBVC's captures in the corridor."""
    ours, oavc = _pick(rows, method="becbvc"), _pick(rows, method="oavc")
    if not ours or not oavc:
        return None

    def fails(rr: Rows) -> str:
        bad = [r["outcome"] for r in rr if r["success"] != "1"]
        how = ", ".join(f"{o} {bad.count(o)}" for o in sorted(set(bad)))
        return f"{len(bad)} of {len(rr)} runs" + (f" ({how})" if bad else "")

    better = _wins(ours) > _wins(oavc)
    text = (
        f"**Fig. 12** (the paper: ours captures at t_c = {PAPER_FIG12_TC} s, OAVC gets stuck in "
        f"the corridor's corners): OAVC (our reconstruction) fails in {fails(oavc)}, B-ECBVC "
        f"in {fails(ours)} (mean t_c {_sec(_mean_tc(ours))}): B-ECBVC "
        f"{_verdict(_wins(ours), _wins(oavc))} OAVC"
    )
    if better:
        text += ", as in the paper (its blocked pursuers navigate by the geodesic density round the walls)"
    return text + "."


def _fig8b(rows: Rows) -> str | None:
    """Fig. 8b: minimum margins per team size against r_i and 2 r_i."""
    rows = _pick(rows, method="becbvc")
    if not rows:
        return None
    ri = float(_setting("fig8b", "pursuer_radius"))
    ns = sorted({int(r["n_pursuers"]) for r in rows})
    do = [min(float(r["min_obstacle_distance"]) for r in _pick(rows, n_pursuers=n)) for n in ns]
    dp = [min(float(r["min_pursuer_distance"]) for r in _pick(rows, n_pursuers=n)) for n in ns]
    below = [
        r
        for r in rows
        if float(r["min_obstacle_distance"]) <= ri or float(r["min_pursuer_distance"]) <= 2 * ri
    ]
    per = {len(_pick(rows, n_pursuers=n)) for n in ns}

    def grows(vs: list[float]) -> bool:
        return any(b > a for a, b in itertools.pairwise(vs))

    if len(ns) < 2:
        trend = ""
    elif not grows(do) and not grows(dp):
        trend = "; neither grows with n, as in the paper"
    else:
        trend = (
            "; "
            + " and ".join(
                f"min {name} grows with n" for name, vs in (("D_o", do), ("D_p", dp)) if grows(vs)
            )
            + ", unlike the paper"
        )
    return (
        f"**Fig. 8b** (the paper: min D_o > r_i and min D_p > 2 r_i for every n, both "
        f"decreasing as n grows): over {'/'.join(map(str, sorted(per)))} trials per n, "
        f"min D_o is {' / '.join(f'{v:.2f}' for v in do)} m and min D_p "
        f"{' / '.join(f'{v:.2f}' for v in dp)} m for n = {' / '.join(map(str, ns))} "
        f"(r_i = {ri:g} m, 2 r_i = {2 * ri:g} m): "
        + (
            "above r_i and 2 r_i in every trial"
            if not below
            else f"at or below them in {len(below)} of {len(rows)} trials"
        )
        + trend
        + "."
    )


def discussion(results: Mapping[str, Rows]) -> str:
    """The report's discussion of our numbers beside the paper's, from the run's rows.

    Args:
        results: Experiment key (``Experiment.key``) -> its ``trials.csv`` rows (strings,
            as ``run_grid`` returns them). An experiment missing here has no bullet.

    Returns:
        The Markdown section, or "" when none of its experiments was run.
    """
    known = {e.key for e in experiments()}
    bad = sorted(set(results) - known)
    if bad:
        raise ValueError(f"unknown experiment key(s) {bad}; valid: {sorted(known)}")
    rows = {k: list(results.get(k, [])) for k in known}
    bullets = [
        _fig5(rows["fig5_7"]),
        _fig8a(rows["fig8a"]),
        _table1_bullet(rows["table1"], rows["table1_nolimit"]),
        _fig9(rows["fig9"]),
        _fig10(rows["fig10"]),
        _learned(rows["table1"]),
        _fig12(rows["fig12"]),
        _fig8b(rows["fig8b"]),
    ]
    bullets = [b for b in bullets if b]
    if not bullets:
        return ""
    return (
        "\n".join(
            [
                "## Our numbers beside the paper's",
                "",
                *(
                    textwrap.fill(
                        b, 92, initial_indent="* ", subsequent_indent="  ", break_on_hyphens=False
                    )
                    for b in bullets
                ),
            ]
        )
        + "\n"
    )


def run_paper(
    out: Path,
    workers: int | None = None,
    resume: bool = False,
    overwrite: bool = False,
    progress: bool = True,
    only: list[str] | None = None,
    backend: str = "process",
    address: str | None = None,
    record: bool = True,
) -> Path:
    """Run the experiments into ``out`` and write ``out/report.md`` and ``out/report.html``.

    With ``record`` every trial's recording is kept (``eval.record``) and replayed in
    ``report.html``.

    ``backend="ray"`` runs every grid's trials as Ray tasks: on the cluster at ``address``,
    or on one local Ray started here for the whole run.
    """
    if backend == "ray" and address is None:
        from eval.backends import require_ray

        ray = require_ray()
        if not ray.is_initialized():
            ray.init(address="local", num_cpus=workers, include_dashboard=False)
            try:
                return run_paper(
                    out, workers, resume, overwrite, progress, only, "ray", None, record
                )
            finally:
                ray.shutdown()
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    sections = []
    results: dict[str, list[dict[str, str]]] = {}
    for exp in experiments():
        if only and exp.key not in only:
            continue
        sub = out / exp.key
        rows = run_grid(
            exp.grid, sub, workers, resume, overwrite, progress, backend=backend,
            address=address, record=record,
        )  # fmt: skip
        results[exp.key] = rows
        summary = summarise(rows)
        write_summary(summary, sub / "summary.csv")
        figs = make_figures(exp.grid, rows, sub, max_settings=1) if exp.figures else []
        if exp.key == "fig8b":
            r = float(_setting(exp.key, "pursuer_radius"))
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
    n_trials = sum(len(rows) for rows in results.values())
    episode_time = sum(float(r["wall_time"]) for rows in results.values() for r in rows)
    if backend == "ray":
        how = f"Ray, {workers} CPUs" if workers else "Ray"
    else:  # run_grid's process pool: all cores unless told
        k = workers or os.cpu_count() or 1
        how = f"{k} worker process{'' if k == 1 else 'es'}"
    when = (
        f"this call took {elapsed:.0f} s of wall time ({how}), reusing finished trials (`--resume`)"
        if resume
        else f"in {elapsed:.0f} s of wall time ({how})"
    )
    head = [
        "# The paper's experiments, reproduced",
        "",
        "Wang, Xi, Ding, Chen, *Distributed Encirclement and Capture of Multiple Pursuers "
        "With Collision Avoidance*, IEEE TIE 2024, Section VI. Made by `pursuit-eval "
        f"--paper` ({n_trials} trials, {episode_time:.0f} s of episode time summed over "
        f"them; {when}). Success = "
        "captured within the space limit and max_time with no pursuer contact; "
        "*escapable* configurations are those no pursuit strategy can win (a straight run "
        "of the evader to the limit that no pursuer can intercept).",
        "",
    ]
    report = out / "report.md"
    text = "\n".join(head + sections + ["", discussion(results)])
    write_atomic(report, text)
    # the experiments' order, for ``python -m eval.html`` rebuilding this page
    write_atomic(out / EXPERIMENTS_FILE, json.dumps(list(results)).encode())
    write_html(out, [(key, out / key) for key in results], text)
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
    write_atomic(path, text)
    return path
