"""Pursuers to evaders: balanced, obstacle-aware, and the same from every pursuer's view.

With several evaders each pursuer chases one of them with the pursuers assigned to the
same evader (its sub-team). The assignment is a pure function of what a view holds in
common for every robot (positions, radii, static obstacles, in the contract's row order:
pursuers by index, then evaders by index), so every pursuer computes the same one
without exchanging a message:

1. The cost of pursuer i for evader k is the length [m] of the shortest path from p_i to
   p_k around the static obstacles (``path_lengths``): the straight line when it clears
   every obstacle by the inflation radius ρ (the smallest robot radius in the view),
   else the shortest path in the visibility graph of the obstacles' vertices inflated
   by ρ. Moving obstacles are ignored (they move on).
2. ``balanced_assignment``: every evader gets q = floor(n / m) pursuers, the remaining
   n - m q (< m) go one to an evader, at the least total cost (the Hungarian method,
   ``scipy.optimize.linear_sum_assignment``, on each evader's column repeated q times
   plus one penalised copy). So every evader has at least three pursuers while
   n >= 3 m, and sub-teams differ in size by at most one. With m = 1 every pursuer
   goes to the one evader. Ties are broken by the solver's fixed order on the fixed
   row order (a pure function of the matrix).
3. ``TeamAssignment`` is a robot's memory of the assignment, by agent NAME; it is
   recomputed when the names in the view change (a captured evader leaves every view
   at the same step, so every pursuer re-assigns at the same step from the same view).
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.sparse.csgraph import dijkstra

from agents.cells import segment_blocked
from pursuit_env import AgentView
from pursuit_env.geometry import EdgeSet
from pursuit_env.memo import PartsMemo
from pursuit_env.view import adopt_view, read_only

CLEARANCE_TOL = 1e-6
"""Relative slack of the clearance tests: a path along an inflated edge lies exactly ρ
from the obstacle, and must count as clear."""
UNREACHABLE = 1e6
"""Cost [m] added to the straight-line distance when no path exists (a robot walled in)."""
PER_ROBOT = (
    "positions",
    "velocities",
    "accelerations",
    "radii",
    "speed_limits",
    "accel_limits",
    "jerk_limits",
)
"""AgentView fields with one row per robot."""


def inflated_vertices(parts: Sequence[np.ndarray], rho: float) -> np.ndarray:
    """``(V, 2)`` vertices [m] of the convex parts grown by ``rho`` [m], in free space.

    Each vertex moves out to where its two edges, shifted out by ρ, meet; vertices
    closer than ρ to any part (a vertex shared with a neighbouring part of one obstacle)
    are dropped.
    """
    out = []
    for part in parts:
        p = np.asarray(part, dtype=float)
        k = len(p)
        for j in range(k):
            a, v, b = p[j - 1], p[j], p[(j + 1) % k]
            e1, e2 = v - a, b - v
            l1, l2 = math.hypot(*e1), math.hypot(*e2)
            if l1 <= 0.0 or l2 <= 0.0:
                continue
            n1 = np.array([e1[1], -e1[0]]) / l1  # outward normals of a CCW polygon
            n2 = np.array([e2[1], -e2[0]]) / l2
            den = 1.0 + float(n1 @ n2)
            if den <= 1e-9:
                continue
            out.append(v + rho * (n1 + n2) / den)
    if not out:
        return np.zeros((0, 2))
    pts = np.array(out)
    d, _ = EdgeSet(list(parts)).distances(pts)
    return pts[d.min(axis=1) >= rho * (1.0 - CLEARANCE_TOL)]


def _static_graph(parts: Sequence[np.ndarray], rho: float) -> tuple[np.ndarray, np.ndarray]:
    """(inflated vertices ``(V, 2)``, ``(V, V)`` visible edge lengths, 0 = none) [m]."""
    verts = inflated_vertices(parts, rho)
    v = len(verts)
    adj = np.zeros((v, v))
    clear = rho * (1.0 - CLEARANCE_TOL)
    for a in range(v):
        for b in range(a + 1, v):
            if not segment_blocked(verts[a], verts[b], parts, clear):
                adj[a, b] = adj[b, a] = max(math.dist(verts[a], verts[b]), 1e-12)
    return verts, adj


_GRAPHS: PartsMemo[dict[float, tuple[np.ndarray, np.ndarray]]] = PartsMemo(lambda _: {}, 8)
"""The static visibility graph of each obstacle set, per inflation radius."""


class CostMemo:
    """``memo(pursuers, evaders, parts, rho)``: ``path_lengths``, computed once per input.

    Every pursuer computes the assignment from the same positions at the same step (the
    start, a capture), so all but the first find it here: a computational shortcut, each
    would compute the same matrix. Keyed on the content (the bytes) of the positions and
    of ρ, and on the identity of the obstacle parts (like ``pursuit_env.memo.PartsMemo``:
    the env hands every view of one world the same arrays; an entry holds them alive, so
    an id cannot be reused under it). Bounded: ``maxsize`` matrices, the least recently
    used dropped first. Returns a fresh copy of the matrix on every call.
    """

    def __init__(self, maxsize: int = 32) -> None:
        """See the class docstring."""
        if maxsize < 1:
            raise ValueError(f"maxsize must be >= 1, got {maxsize!r}")
        self.maxsize = maxsize
        self._entries: OrderedDict[tuple, tuple[tuple, np.ndarray]] = OrderedDict()
        self.misses = 0
        """Matrices computed (calls that found no entry)."""

    def __call__(
        self, pursuers: np.ndarray, evaders: np.ndarray, parts: Sequence[np.ndarray], rho: float
    ) -> np.ndarray:
        """``path_lengths(pursuers, evaders, parts, rho)`` [m] (a copy)."""
        pp = np.ascontiguousarray(pursuers, dtype=float).reshape(-1, 2)
        ee = np.ascontiguousarray(evaders, dtype=float).reshape(-1, 2)
        key = (len(pp), pp.tobytes(), ee.tobytes(), float(rho).hex(), *map(id, parts))
        hit = self._entries.get(key)
        if hit is None:
            self.misses += 1
            hit = (tuple(parts), path_lengths(pp, ee, parts, rho))
            self._entries[key] = hit
            if len(self._entries) > self.maxsize:
                self._entries.popitem(last=False)
        else:
            self._entries.move_to_end(key)
        return hit[1].copy()

    def __len__(self) -> int:
        """The number of cached matrices."""
        return len(self._entries)

    def clear(self) -> None:
        """Drop every cached matrix."""
        self._entries.clear()


def path_lengths(
    pursuers: np.ndarray, evaders: np.ndarray, parts: Sequence[np.ndarray], rho: float
) -> np.ndarray:
    """``(n, m)`` shortest-path lengths [m] from each pursuer to each evader.

    Args:
        pursuers: ``(n, 2)`` positions [m].
        evaders: ``(m, 2)`` positions [m].
        parts: static convex obstacle parts (CCW, m).
        rho: inflation radius [m]: paths keep this far from every part (a robot
            nearer than ρ to a part has its own distance as its clearance).

    The straight line when it is clear, else the visibility-graph path; ``UNREACHABLE``
    plus the straight-line distance where no path exists.
    """
    pp = np.asarray(pursuers, dtype=float).reshape(-1, 2)
    ee = np.asarray(evaders, dtype=float).reshape(-1, 2)
    n, m = len(pp), len(ee)
    straight = np.hypot(pp[:, None, 0] - ee[None, :, 0], pp[:, None, 1] - ee[None, :, 1])
    if not parts or n == 0 or m == 0:
        return straight
    robots = np.vstack([pp, ee])
    dist, _ = EdgeSet(list(parts)).distances(robots)
    own = np.minimum(rho, dist.min(axis=1)) * (1.0 - CLEARANCE_TOL)  # each robot's clearance
    free = np.array(
        [
            [not segment_blocked(pp[i], ee[k], parts, min(own[i], own[n + k])) for k in range(m)]
            for i in range(n)
        ]
    )
    if free.all():
        return straight
    graphs = _GRAPHS(parts)
    key = round(float(rho), 12)
    if key not in graphs:
        graphs[key] = _static_graph(parts, float(rho))
    verts, adj = graphs[key]
    v, r = len(verts), n + m
    full = np.zeros((v + r, v + r))
    full[:v, :v] = adj
    for a in range(r):
        ra = robots[a]
        for b in range(v):
            if not segment_blocked(ra, verts[b], parts, min(own[a], rho * (1.0 - CLEARANCE_TOL))):
                full[v + a, b] = full[b, v + a] = max(math.dist(ra, verts[b]), 1e-12)
    for i in range(n):
        for k in range(m):
            if free[i, k]:
                full[v + i, v + n + k] = full[v + n + k, v + i] = max(straight[i, k], 1e-12)
    g = dijkstra(full, directed=False, indices=np.arange(v + n, v + r))  # (m, v + r)
    out = g[:, v : v + n].T.copy()
    out[free] = straight[free]  # the straight line is the shortest path: exact
    lost = ~np.isfinite(out)
    out[lost] = UNREACHABLE + straight[lost]
    return out


def balanced_assignment(cost: np.ndarray) -> np.ndarray:
    """Each pursuer's evader (column) for the ``(n, m)`` cost matrix [m].

    Every evader gets floor(n / m) pursuers and n mod m evaders one more, at the least
    total cost. Returns an int array ``(n,)``.
    """
    c = np.asarray(cost, dtype=float)
    if c.ndim != 2 or c.shape[1] < 1:
        raise ValueError(f"cost must be (n_pursuers, n_evaders >= 1), got shape {c.shape}")
    if not np.isfinite(c).all():
        raise ValueError("cost must be finite")
    n, m = c.shape
    if n == 0:
        return np.zeros(0, dtype=int)
    if m == 1:
        return np.zeros(n, dtype=int)
    q, extra = divmod(n, m)
    cols = [np.repeat(np.arange(m), q)]
    blocks = [np.repeat(c, q, axis=1)]
    if extra:  # one more seat per evader, priced so that the q seats fill first
        big = 1.0 + float(np.abs(c).sum())
        cols.append(np.arange(m))
        blocks.append(c + big)
    col_of = np.concatenate(cols)
    rows, chosen = linear_sum_assignment(np.hstack(blocks))
    out = np.empty(n, dtype=int)
    out[rows] = col_of[chosen]
    return out


COSTS = CostMemo()
"""The cost matrices of the assignments computed lately (``CostMemo``)."""


def assignment_costs(view: AgentView) -> np.ndarray:
    """``path_lengths`` of a view's pursuers to its evaders [m], ρ = the smallest radius."""
    rho = float(np.min(view.radii)) if len(view.radii) else 0.0
    return COSTS(view.pursuer_positions, view.evader_positions, view.obstacles, rho)


def assign(view: AgentView) -> dict[str, str]:
    """Pursuer name -> evader name, from ``view`` (module docstring; ``{}``: no evader)."""
    names = view.agent_names
    n = view.n_pursuers
    ev = [names[k] for k in view.evader_indices]
    if not ev:
        return {}
    if len(ev) == 1:
        return {names[i]: ev[0] for i in range(n)}
    cols = balanced_assignment(assignment_costs(view))
    return {names[i]: ev[int(cols[i])] for i in range(n)}


_TEAM_ROWS: dict[tuple, tuple[tuple, dict]] = {}
"""The team views' shared rows (``team_view``), by the identity of the source arrays."""
TEAM_ROWS_MAXSIZE = 8
"""Entries of ``_TEAM_ROWS`` kept (one per sub-team of the latest step or two; the
oldest entry leaves first: a step's sub-teams are the newest entries while it lasts)."""


def team_view(view: AgentView, evader: str, team: Sequence[str]) -> AgentView:
    """``view`` cut to the pursuers ``team`` (by name, in view order) and ``evader``.

    The rows are the team's pursuers in their view order, then the evader (the last
    row): what a one-evader controller reads. ``view``'s own robot must be in ``team``.

    The views of one step share their arrays, so the cut rows of a sub-team are memoised
    on the identity of the source arrays (held alive while cached) and shared by the
    sub-team's views (a computational shortcut: read-only, each would cut the same).
    """
    names = view.agent_names
    team = tuple(team)
    if view.agent not in team or evader not in names:
        raise ValueError(
            f"team_view: {view.agent!r} must be in team {sorted(team)!r} and evader "
            f"{evader!r} in the view's agents {names!r}"
        )
    own = view.__dict__
    src = tuple([own[f] for f in PER_ROBOT])
    key = (*map(id, src), names, evader, team)
    hit = _TEAM_ROWS.get(key)
    if hit is None:
        members = set(team)
        rows = [j for j in range(view.n_pursuers) if names[j] in members]
        rows.append(names.index(evader))
        idx = np.asarray(rows, dtype=np.intp)
        cut: dict = {f: read_only(a[idx]) for f, a in zip(PER_ROBOT, src, strict=True)}
        cut["agent_names"] = tuple(names[j] for j in rows)
        hit = (src, cut)
        _TEAM_ROWS[key] = hit
        if len(_TEAM_ROWS) > TEAM_ROWS_MAXSIZE:
            del _TEAM_ROWS[next(iter(_TEAM_ROWS))]
    cut = hit[1]
    k = len(cut["agent_names"]) - 1  # the evader's row
    radius, speed_limit = view.radius, view.speed_limit  # the same robot's row: same value
    # every field, and any of the source's computed-once values: each of those (the
    # roles of the rows, the robot's radius and speed limit) is rewritten below, as
    # AgentView's computed_once properties would compute them for the cut rows
    fields = own.copy()
    fields.update(cut)
    fields.update(
        index=cut["agent_names"].index(view.agent),
        n_pursuers=k,
        evader_indices=(k,),
        n_evaders=1,
        evader_index=k,
        radius=radius,
        speed_limit=speed_limit,
    )
    out = adopt_view(fields)
    return out


class TeamAssignment:
    """A robot's memory of the assignment (by agent name) and its sub-team view.

    ``update(view)`` recomputes the assignment when the names in the view differ from
    the last computation's (a capture), else keeps it. ``changes`` counts
    recomputations this episode.
    """

    def __init__(self) -> None:
        """Empty memory."""
        self.reset()

    def reset(self) -> None:
        """Forget the assignment."""
        self.mapping: dict[str, str] = {}
        self.changes = 0
        self._names: tuple[str, ...] | None = None
        self._src: AgentView | None = None
        self._team: AgentView | None = None
        self._teams: dict[str, tuple[str, ...]] = {}  # evader -> its sub-team

    def update(self, view: AgentView) -> dict[str, str]:
        """The assignment for ``view`` (pursuer name -> evader name)."""
        if view.agent_names != self._names:
            self.mapping = assign(view)
            self._names = view.agent_names
            self.changes += 1
            self._teams = {}
        return self.mapping

    def evader_of(self, view: AgentView) -> str:
        """The evader name ``view``'s robot is assigned to."""
        mapping = self.update(view)
        if view.agent not in mapping:
            raise ValueError(
                f"no evader assigned to {view.agent!r}: assignments cover the pursuers "
                f"{sorted(mapping)!r} (a view with no evader, or not a pursuer's view)"
            )
        return mapping[view.agent]

    def team_of(self, view: AgentView) -> AgentView:
        """``team_view`` of ``view``'s robot: its sub-team and its evader (memoised)."""
        if view is self._src and self._team is not None:
            return self._team
        mapping = self.update(view)
        ev = self.evader_of(view)
        team = self._teams.get(ev)
        if team is None:  # the sub-team, once per assignment
            names = view.agent_names[: view.n_pursuers]
            team = self._teams[ev] = tuple(a for a in names if mapping.get(a) == ev)
        self._team = team_view(view, ev, team)
        self._src = view
        return self._team


__all__ = [
    "TeamAssignment",
    "assign",
    "assignment_costs",
    "balanced_assignment",
    "inflated_vertices",
    "path_lengths",
    "team_view",
]
