"""Figures: trajectories with cells (Fig. 5 style) and distances over time (Figs. 6, 7).

Every function returns a matplotlib Figure and never calls ``plt.show()``.
"""

from __future__ import annotations

from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Polygon as MplPolygon

from pursuit_env.scenarios import Scenario

PURSUER_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:cyan")
"""Pursuer colours (the evader is red)."""


def plot_trajectory(
    episode: Any,
    scenario: Scenario,
    radius: float = 0.3,
    step: int | None = None,
    title: str = "",
    ax: Any = None,
) -> Figure:
    """Paths of every robot among the obstacles, with cells at one step (Fig. 5 style).

    At ``step`` (default the last) it draws each pursuer's cell (blue) from the
    controllers' traces, E's box (dotted), the targets and the robots' bodies.
    """
    traj = episode.trajectory
    pos = traj["positions"]
    k = len(pos) - 1 if step is None else step
    n = pos.shape[1] - episode.n_evaders  # the pursuers; the evaders follow
    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 6))
    else:
        fig = ax.figure
    for part in scenario.static_parts():
        ax.add_patch(MplPolygon(part, closed=True, color="0.55"))
    times = traj["time"][: k + 1]
    for mo in scenario.moving_obstacles:  # path of its centre (green) and where it is now
        c = mo.vertices.mean(axis=0)
        path = np.array([np.add(c, mo.offset(t)) for t in times])
        ax.plot(path[:, 0], path[:, 1], "-", color="tab:green", lw=0.8, alpha=0.7)
        now = mo.vertices + np.array(mo.offset(float(times[-1])))
        ax.add_patch(MplPolygon(now, closed=True, color="tab:green", alpha=0.8))
    for i in range(pos.shape[1]):
        color = "tab:red" if i >= n else PURSUER_COLORS[i % len(PURSUER_COLORS)]
        ax.plot(pos[: k + 1, i, 0], pos[: k + 1, i, 1], "-", lw=1.0, color=color, alpha=0.8)
        ax.plot(*pos[0, i], "o", ms=4, mfc="none", color=color)
        ax.add_patch(plt.Circle(pos[k, i], radius, color=color, alpha=0.9))
    for tr in episode.traces.values():
        if k - 1 < len(tr) and k >= 1:
            rec = tr[k - 1]
            if len(rec["cell"]) >= 3:
                ax.add_patch(MplPolygon(rec["cell"], closed=True, color="tab:blue", alpha=0.15))
            x0, y0, x1, y1 = rec["box"]
            ax.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], ":", color="0.3", lw=0.8)
            ax.plot(*rec["target"], "x", color="tab:blue", ms=4)
    hull_pts = pos[k, :n]
    if n >= 3:
        from pursuit_env.geometry import convex_hull

        h = convex_hull(hull_pts)
        hh = np.vstack([h, h[:1]])
        ax.plot(hh[:, 0], hh[:, 1], "k--", lw=0.8)
    allp = pos[: k + 1].reshape(-1, 2)
    lo, hi = allp.min(axis=0) - 2, allp.max(axis=0) + 2
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    t = traj["time"][k]
    ax.set_title(title or f"{episode.outcome} at t = {t:.2f} s", fontsize=9)
    fig.tight_layout()
    return fig


def plot_trajectory_panels(
    episodes: dict[str, Any], scenario: Scenario, radius: float = 0.3
) -> Figure:
    """Fig. 5: one trajectory panel (cells at the last step) per labelled episode."""
    k = len(episodes)
    fig, axes = plt.subplots(1, k, figsize=(4.2 * k, 4.4), squeeze=False)
    for ax, (label, ep) in zip(axes[0], episodes.items(), strict=True):
        t = ep.capture_time if ep.outcome == "captured" else ep.trajectory["time"][-1]
        plot_trajectory(ep, scenario, radius, title=f"{label}: {ep.outcome}, t = {t:.2f} s", ax=ax)
    fig.tight_layout()
    return fig


def _mark(ax: Any, ep: Any, key: str) -> None:
    t = ep.trajectory["time"]
    y = ep.trajectory[key]
    if not np.isnan(ep.encirclement_time):
        k = int(np.searchsorted(t, ep.encirclement_time - 1e-9))
        ax.plot(t[k], y[k], "o", mfc="none", color="k")
    if ep.outcome == "captured":
        ax.plot(t[-1], y[-1], "D", mfc="none", color="k")


def plot_distances(episodes: dict[str, Any]) -> Figure:
    """Fig. 6: d_c(t) and d_e(t) per labelled episode; circle t_e, diamond t_c."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for label, ep in episodes.items():
        t = ep.trajectory["time"]
        for ax, key in zip(axes, ("capture_distance", "encirclement_distance"), strict=True):
            ax.plot(t, ep.trajectory[key], lw=1.2, label=label)
            _mark(ax, ep, key)
    axes[0].set_ylabel("capture distance d_c [m]")
    axes[1].set_ylabel("encirclement distance d_e [m]")
    axes[1].axhline(0.0, color="0.5", lw=0.8)
    return _finish(fig, axes, "t [s]")


def plot_safety_over_time(episodes: dict[str, Any], radius: float) -> Figure:
    """Fig. 7: D_o(t) against r_i and D_p(t) against 2 r_i per labelled episode."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for label, ep in episodes.items():
        t = ep.trajectory["time"]
        axes[0].plot(t, ep.trajectory["min_obstacle_distance"], lw=1.2, label=label)
        axes[1].plot(t, ep.trajectory["min_pursuer_distance"], lw=1.2, label=label)
    axes[0].axhline(radius, color="r", ls="--", lw=1, label="r_i")
    axes[1].axhline(2 * radius, color="r", ls="--", lw=1, label="2 r_i")
    axes[0].set_ylabel("D_o [m]")
    axes[1].set_ylabel("D_p [m]")
    return _finish(fig, axes, "t [s]")


def _finish(fig: Figure, axes: Any, xlabel: str) -> Figure:
    for ax in axes:
        ax.set_xlabel(xlabel)
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def _num(v: str) -> float:
    return float(v) if v not in ("", "nan") else float("nan")


def plot_capture_bars(rows: list[dict[str, str]]) -> Figure:
    """Fig. 8a: mean and std of t_c per evader, per method and initial condition."""
    groups: dict[tuple[str, str], dict[str, list[float]]] = {}
    for r in rows:
        if r["outcome"] != "captured":
            continue
        label = r["method"] if r["init"] == "any" else f"{r['method']} ({r['init']})"
        groups.setdefault((label, r["evader"]), {}).setdefault("t", []).append(
            _num(r["capture_time"])
        )
    labels = sorted({g[0] for g in groups})
    evaders = sorted({g[1] for g in groups})
    fig, ax = plt.subplots(figsize=(max(5, 1.6 * len(evaders) * max(1, len(labels)) / 2), 3.8))
    w = 0.8 / max(1, len(labels))
    for j, lab in enumerate(labels):
        means = [np.mean(groups.get((lab, e), {"t": [np.nan]})["t"]) for e in evaders]
        stds = [np.std(groups.get((lab, e), {"t": [np.nan]})["t"]) for e in evaders]
        ax.bar(np.arange(len(evaders)) + j * w, means, w, yerr=stds, capsize=3, label=lab)
    ax.set_xticks(np.arange(len(evaders)) + w * (len(labels) - 1) / 2)
    ax.set_xticklabels([e.upper() for e in evaders])
    ax.set_ylabel("capture time t_c [s]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    return fig


def plot_deadline_curve(rows: list[dict[str, str]]) -> Figure:
    """Success (captured, no contact) by a capture deadline T [s], per method and evader."""
    from eval.deadline import deadline_grid, success_by_deadline

    ts = deadline_grid(rows)
    curves = success_by_deadline(rows, ts.tolist())
    evaders = sorted({e for _, e in curves})
    fig, axes = plt.subplots(1, len(evaders), figsize=(3.6 * len(evaders), 3.2), squeeze=False)
    for ax, e in zip(axes[0], evaders, strict=True):
        for (m, ev), c in curves.items():
            if ev == e:
                ax.plot(ts, 100 * c, label=m)
        ax.set_title(e.upper())
        ax.set_xlabel("capture deadline T [s]")
        ax.set_ylim(-2, 102)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("success by T [%]")
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_safety_by_team(rows: list[dict[str, str]], radius: float) -> Figure:
    """Fig. 8b: per team size, the mean and the minimum over trials of D_o and D_p."""
    ns = sorted({int(r["n_pursuers"]) for r in rows})
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for ax, key, bound, name in (
        (axes[0], "min_obstacle_distance", radius, "D_o"),
        (axes[1], "min_pursuer_distance", 2 * radius, "D_p"),
    ):
        vals = [[_num(r[key]) for r in rows if int(r["n_pursuers"]) == n] for n in ns]
        vals = [[v for v in vs if np.isfinite(v)] or [np.nan] for vs in vals]
        ax.plot(ns, [np.mean(v) for v in vals], "o-", label=f"mean of min {name}")
        ax.plot(ns, [np.min(v) for v in vals], "^-", label=f"min {name} over trials")
        ax.axhline(bound, color="r", ls="--", lw=1, label="r_i" if name == "D_o" else "2 r_i")
        ax.set_xlabel("number of pursuers")
        ax.set_ylabel(f"{name} [m]")
        ax.set_xticks(ns)
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig
