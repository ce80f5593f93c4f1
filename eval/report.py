"""Figures and ``report.md`` of a trial grid."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt

from eval import plots
from eval.grid import Grid, available, checkpoint_lines, checkpoints_used, run_episode
from eval.summary import success_table
from pursuit_env.files import write_atomic


def representative_episodes(
    grid: Grid, method: str, scenario: str, n: int | None
) -> dict[str, Any]:
    """The first seed of each evader for one (method, scenario, n), with traces."""
    out = {}
    for spec in grid.specs():
        if (spec["method"], spec["scenario"], spec["n_pursuers"]) != (method, scenario, n):
            continue
        if spec["evader"] in out:
            continue
        ep, env = run_episode(spec, trace=True)
        out[spec["evader"]] = (ep, env)
    return out


def _save(fig: Any, path: Path) -> Path:
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def make_figures(
    grid: Grid, rows: list[dict[str, str]], out: Path, max_settings: int = 3
) -> list[Path]:
    """Write the grid's PNG figures into ``out``; return their paths.

    Fig. 8a-style capture-time bars and Fig. 8b-style safety margins per team size from
    all trials; Fig. 5, 6 and 7-style trajectory, distance and margin plots from the
    first seed of each evader, for up to ``max_settings`` (method, scenario, n).
    """
    figs: list[Path] = []
    if any(r["outcome"] == "captured" for r in rows):
        figs.append(_save(plots.plot_capture_bars(rows), out / "capture_times.png"))
        figs.append(_save(plots.plot_deadline_curve(rows), out / "deadline.png"))
    radius = float(grid.env.get("pursuer_radius", 0.3))
    if rows:
        figs.append(_save(plots.plot_safety_by_team(rows, radius), out / "safety_by_team.png"))
    settings = [
        (m, s, n)
        for s in grid.scenarios
        for n in grid.pursuers
        for m in grid.methods
        if available(m)
    ][:max_settings]
    for m, s, n in settings:
        eps = representative_episodes(grid, m, s, n)
        if not eps:
            continue
        env = next(iter(eps.values()))[1]
        tag = f"{m}_{Path(s).stem}_n{env.params.n_pursuers}"
        episodes = {e.upper(): ep for e, (ep, _) in eps.items()}
        r = float(env.params.radius[0])
        figs.append(
            _save(
                plots.plot_trajectory_panels(episodes, env.params.scenario, r),
                out / f"trajectories_{tag}.png",
            )
        )
        figs.append(_save(plots.plot_distances(episodes), out / f"distances_{tag}.png"))
        figs.append(_save(plots.plot_safety_over_time(episodes, r), out / f"margins_{tag}.png"))
    return figs


def _cell(v: Any, digits: int = 2) -> str:
    if isinstance(v, float):
        return "–" if math.isnan(v) else (f"{v:.{digits}f}" if math.isfinite(v) else "∞")
    return str(v)


def summary_markdown(summary: list[dict[str, Any]]) -> str:
    """The summary as a markdown table."""
    head = (
        "| method | evader | scenario | n | trials | success | 95 % CI | escapable | success "
        "(winnable) | t_c mean ± std [s] | t_e mean [s] (count) | min D_o [m] | min D_p [m] | "
        "contacts |\n|" + "---|" * 14
    )
    lines = [head]
    for r in summary:
        lines.append(
            f"| {r['method']} | {r['evader']} | {r['scenario']} | {r['n_pursuers']} | {r['trials']} "
            f"| {100 * r['success_rate']:.0f} % | [{100 * r['success_ci_low']:.0f}, "
            f"{100 * r['success_ci_high']:.0f}] | {r['escapable']} | "
            f"{_cell(100 * r['winnable_success_rate'], 0)} % | {_cell(r['capture_time_mean'], 1)} ± "
            f"{_cell(r['capture_time_std'], 1)} | {_cell(r['encirclement_time_mean'], 1)} "
            f"({r['encirclements']}) | {_cell(r['min_obstacle_distance'])} | "
            f"{_cell(r['min_pursuer_distance'])} | {r['collisions']} |"
        )
    return "\n".join(lines)


def write_report(
    out: Path,
    grid: Grid,
    summary: list[dict[str, Any]],
    figures: list[Path],
    title: str = "Pursuit-evasion trial grid",
    extra: str = "",
) -> Path:
    """Write ``out/report.md``: the grid, the results table, the figures."""
    unavailable = [m for m in grid.methods if not available(m)]
    partial = [
        f"{m} (no {e} checkpoint)"
        for m in grid.methods
        if available(m)
        for e in grid.evaders
        if not available(m, e)
    ]
    lines = [
        f"# {title}",
        "",
        f"Methods {', '.join(grid.methods)}; evaders {', '.join(grid.evaders)}; scenarios "
        f"{', '.join(grid.scenarios)}; pursuers {', '.join(str(n) for n in grid.pursuers)}; "
        f"{grid.trials} trials each from seed {grid.seed} (init {grid.init}); env {grid.env}.",
        "",
        "Success = captured within the space limit and max_time with no pursuer contact. "
        "*Escapable*: configurations from which the evader can leave the space limit by a "
        "straight run that no pursuer can intercept (no strategy wins those).",
        "",
    ]
    m = grid.env.get("n_evaders", 1)
    if m > 1:
        lines += [
            f"{m} evaders per episode: success = every evader captured with no pursuer contact, "
            "t_c = the last capture, escapable = some evader has such a run; "
            "*(mean captured)*: the mean fraction of evaders captured per trial "
            "(docs/multi_evader.md).",
            "",
        ]
    if unavailable or partial:
        lines += [
            f"**Unavailable** in this checkout: {', '.join(unavailable + partial)}.",
            "",
        ]
    ckpts = checkpoints_used(grid)
    if ckpts:
        lines += ["Checkpoints (path, sha256 of the file):", ""]
        lines += [f"- {line}" for line in checkpoint_lines(ckpts)]
        lines += [""]
    lines += ["```", success_table(summary), "```", "", summary_markdown(summary), ""]
    if extra:
        lines += [extra, ""]
    for f in figures:
        lines += [f"![{f.stem}]({f.name})", ""]
    path = out / "report.md"
    write_atomic(path, "\n".join(lines))
    return path
