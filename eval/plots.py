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
) -> Figure:
    """Paths of every robot among the obstacles, with cells at one step (Fig. 5 style).

    At ``step`` (default the last) it draws each pursuer's cell (blue) from the
    controllers' traces, E's box (dotted), the targets and the robots' bodies.
    """
    traj = episode.trajectory
    pos = traj["positions"]
    k = len(pos) - 1 if step is None else step
    n = pos.shape[1] - 1
    fig, ax = plt.subplots(figsize=(6, 6))
    for part in scenario.static_parts():
        ax.add_patch(MplPolygon(part, closed=True, color="0.55"))
    for i in range(n + 1):
        color = "tab:red" if i == n else PURSUER_COLORS[i % len(PURSUER_COLORS)]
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
    ax.set_title(title or f"{episode.outcome} at t = {t:.2f} s")
    fig.tight_layout()
    return fig
