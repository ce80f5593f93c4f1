"""Evader escape policies of the paper's Section VI-A: Random, GP, MCP, PFP.

Every evader keeps clear of obstacles with its own separating hyperplanes: its step
is confined to the convex region the buffered (r_e) separators of nearby obstacles
leave around it (moving obstacles by the region they sweep over the step), so a
desired velocity into an obstacle slides along it. The space limit is not an
obstacle: leaving it is how the evader escapes.

With several evaders, a view holds the pursuers, then the evaders in play (this one at
``view.index``). The pursuers are the threat (GP runs from the nearest, PFP sums over
them); the other evaders are robots to keep clear of: they cut MCP's Voronoi cell like
any robot, and every evader's step also stays on its side of the bisector to each,
moved toward it by its radius (buffered Voronoi cells are disjoint, so evaders that
all keep to theirs never meet). One policy object may drive several evaders: what it
remembers (Random's heading) is kept by agent name. With one evader the actions are
those of the one-evader code, bit for bit.

Every policy runs on the compiled kernel (``agents.kernel``: the cell, its centroid,
GP's and PFP's velocity and the safe step, each in one call) and falls back to the
numpy reference here when it is not built; the two give the same bits
(``tests/agents/test_evaders_kernel.py``).

Random, GP and PFP also step one evader of N worlds at once: ``cls.batched(policies)``
(``policies[k]`` world k's policy of that evader) returns an ``EvaderBatch`` whose
``commands(inp)`` (``pursuit_env.batch.EvaderBatchInput``) are every world's ``act``,
bit for bit: one compiled call over the worlds (``_kernel.c``'s ``pe_evader_batch``,
the same per-world functions as ``act``), numpy without the kernel, and the exact safe
step through each world's view where an obstacle part or another evader is within
reach. MCP has no ``batched`` (engines look it up with
``getattr(type(policy), "batched", None)``): each world acts on its own view.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Self

import numpy as np

from agents import kernel
from agents.base import velocity_action
from agents.cells import clip_robots, obstacle_halfplanes, swept_regions
from agents.geometry import box_polygon, clip_halfplanes, nearest_point_in_convex, polygon_centroid
from agents.params import MAX_WEIGHT, choice, number
from pursuit_env import AgentView
from pursuit_env.batch import EvaderBatch, EvaderBatchInput
from pursuit_env.geometry import py_hypot
from pursuit_env.view import roles

_WS: list[kernel.Workspace] = []


def _workspace() -> kernel.Workspace:
    """The evaders' shared kernel scratch (single-threaded, nothing kept between calls)."""
    if not _WS:
        _WS.append(kernel.Workspace())
    return _WS[0]


def _peers(view: AgentView) -> tuple[int, int, int]:
    """``(first, m, i)``: the view's evader rows and this robot's place among them.

    The evaders are rows ``first .. first + m - 1`` (they follow the pursuers) and this
    robot is the ``i``-th of them; ``(index, 1, 0)`` when it is the only one (or not
    an evader).
    """
    rows = roles(view.agent_names)[1]
    m = len(rows)
    if m > 1 and view.index in rows and rows[-1] - rows[0] == m - 1:
        return rows[0], m, view.index - rows[0]
    return view.index, 1, 0


def safe_velocity(view: AgentView, v: np.ndarray, margin: float = 1e-3) -> np.ndarray:
    """``v`` [m/s] shortened so the evader's step stays clear of every obstacle.

    And of the other evaders in the view: the step also stays on this evader's side of
    the bisector to each, moved toward it by its radius + ``margin`` [m] (their
    buffered Voronoi cells are disjoint, so evaders that all keep to theirs never meet).
    """
    if kernel.AVAILABLE:
        out = _safe(view, float(v[0]), float(v[1]), margin)
        return v if out is None else np.array(out)
    return _safe_py(view, v, margin)


def _safe(
    view: AgentView, vx: float, vy: float, margin: float = 1e-3
) -> tuple[float, float] | None:
    """``safe_velocity`` on the compiled path (None: ``v`` unchanged, nothing to avoid)."""
    first, m, i = _peers(view)
    if m == 1 and not view.obstacles and not view.moving_obstacles:
        return None
    pos = view.positions
    own = pos[view.index]
    px, py = float(own[0]), float(own[1])
    dt = view.dt
    step = float(view.speed_limits[view.index]) * dt + 1e-6
    ws = _workspace()
    swept = swept_regions(view.moving_obstacles, view.moving_velocities, dt)
    buf = float(view.radii[view.index]) + margin
    q = kernel.safe_point(
        ws, step, (px + vx * dt, py + vy * dt), pos, view.radii, first, m, i, margin,
        view.obstacles, buf, swept,
    )  # fmt: skip
    if q is None:
        return 0.0, 0.0
    return (q[0] - px) / dt, (q[1] - py) / dt


def _safe_py(view: AgentView, v: np.ndarray, margin: float = 1e-3) -> np.ndarray:
    """``safe_velocity`` in plain Python (the reference of the compiled path)."""
    first, m, i = _peers(view)
    if m == 1 and not view.obstacles and not view.moving_obstacles:
        return v
    px, py = float(view.position[0]), float(view.position[1])
    step = view.speed_limit * view.dt + 1e-6
    box = box_polygon(px - step, py - step, px + step, py + step)
    tx, ty = px + float(v[0]) * view.dt, py + float(v[1]) * view.dt
    if m > 1:  # the other evaders' buffered bisectors
        others = [first + j for j in range(m) if j != i]
        box = clip_robots(box, view.index, view.positions, view.radii, others, True, margin)
        if not box:
            return np.zeros(2)
    planes = obstacle_halfplanes(
        (px, py),
        view.radius,
        view.obstacles,
        math.sqrt(2) * step,
        view.moving_obstacles,
        view.moving_velocities,
        view.dt,
        margin,
    )
    safe = clip_halfplanes(box, planes)
    if not safe:
        return np.zeros(2)
    qx, qy = nearest_point_in_convex((tx, ty), safe)
    return np.array([(qx - px) / view.dt, (qy - py) / view.dt])


def _step_action(view: AgentView, vx: float, vy: float) -> np.ndarray:
    """The action of desired velocity (vx, vy) [m/s] made safe (compiled path)."""
    out = _safe(view, vx, vy)
    return velocity_action(view, (vx, vy) if out is None else out)


def _unit(d: np.ndarray) -> np.ndarray:
    n = float(np.hypot(d[0], d[1]))
    return d / n if n > 1e-12 else np.zeros(2)


class RandomEvader:
    """Random escape: piecewise-constant headings at full speed.

    Every ``hold`` seconds the evader draws a new heading uniformly in [0, 2 pi) from
    its own seeded generator and runs at ``speed_fraction`` of its speed limit.

    Args:
        hold: how long a heading is kept [s].
        speed_fraction: fraction of v_e,max to run at, in (0, 1].
    """

    def __init__(self, hold: float = 2.0, speed_fraction: float = 1.0) -> None:
        """See the class docstring."""
        number("hold", hold, 0.0, 1e6, lo_open=True, unit="s")
        number("speed_fraction", speed_fraction, 0.0, 1.0, lo_open=True)
        self.hold = float(hold)
        self.speed_fraction = float(speed_fraction)
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        """Reseed and forget every evader's heading."""
        self.rng = np.random.default_rng(seed)
        self._headings: dict[str, tuple[float, float]] = {}
        """Per evader (by agent name): (time until which it holds [s], heading [rad])."""

    def act(self, view: AgentView) -> np.ndarray:
        """Keep the heading until ``hold`` elapses, then draw a new one.

        One generator serves every evader this policy drives, drawing in the order they
        ask; each keeps its own heading and clock.
        """
        d = self._desired(view.agent, view.time, float(view.speed_limits[view.index]))
        if kernel.AVAILABLE:
            return _step_action(view, d[0], d[1])
        return velocity_action(view, _safe_py(view, np.array(d)))

    def _desired(self, agent: str, time: float, vmax: float) -> tuple[float, float]:
        """Evader ``agent``'s velocity [m/s] at ``time`` [s], speed limit ``vmax`` [m/s].

        Draws a new heading when its clock has run out (the one state ``act`` and the
        batched form share).
        """
        until, heading = self._headings.get(agent, (-math.inf, 0.0))
        if time >= until:
            heading = float(self.rng.uniform(0.0, 2.0 * math.pi))
            until = time + self.hold - 1e-9
            self._headings[agent] = (until, heading)
        v = self.speed_fraction * vmax
        return v * math.cos(heading), v * math.sin(heading)

    @classmethod
    def batched(cls, policies: Sequence[Self], dynamics: str = "single") -> EvaderBatch | None:
        """One evader's Random policies of N worlds (``policies[k]``: world k's) as a batch.

        None unless the evader is a single integrator and every policy is of this class
        (a class whose ``act`` is Random's). Each world's heading and clock stay in its
        policy (``reset`` resets them; ``act`` and the batch may be mixed); ``hold`` and
        ``speed_fraction`` may differ between worlds. One object per world: None when
        an object serves several (its one generator would draw in another order).
        """
        if not _batchable(cls, RandomEvader, policies, dynamics, ("act", "_desired")):
            return None
        if len({id(p) for p in policies}) != len(policies):
            return None
        return _Batch(_RANDOM, policies, None)


class GreedyEvader:
    """GP (eq. 21 with the sign of the text): away from the nearest pursuer.

    ``v = v_e,max (p_e - p_g) / ||p_e - p_g||``, p_g the nearest pursuer. Eq. (21) as
    printed has ``p_g - p_e``, which runs *into* the pursuer; the text says away.
    """

    def reset(self, seed: int | None = None) -> None:
        """Nothing to forget."""

    def act(self, view: AgentView) -> np.ndarray:
        """Full speed away from the nearest pursuer (standing still when it knows none)."""
        n = roles(view.agent_names)[0]
        if kernel.AVAILABLE:
            if n == 0:
                return _step_action(view, 0.0, 0.0)
            own = view.positions[view.index]
            vmax = float(view.speed_limits[view.index])
            vx, vy = kernel.gp_velocity(
                _workspace(), view.positions, n, (float(own[0]), float(own[1])), vmax
            )
            return _step_action(view, vx, vy)
        pe = view.position
        pp = view.pursuer_positions
        if n == 0:
            return velocity_action(view, _safe_py(view, np.zeros(2)))
        g = int(np.argmin(((pp - pe) ** 2).sum(axis=1)))
        d = _unit(pe - pp[g]) * view.speed_limit
        return velocity_action(view, _safe_py(view, d))

    @classmethod
    def batched(cls, policies: Sequence[Self], dynamics: str = "single") -> EvaderBatch | None:
        """One evader's GP policies of N worlds (``policies[k]``: world k's) as a batch.

        None unless the evader is a single integrator and every policy is of this class
        (a class whose ``act`` is GP's).
        """
        if not _batchable(cls, GreedyEvader, policies, dynamics, ("act",)):
            return None
        return _Batch(_GP, policies, None)


class CentroidEvader:
    """MCP (eq. 20): toward the centroid of the evader's own Voronoi cell.

    The cell is among all robots, clipped by the evader's obstacle separators and
    bounded by the space limit (an un-encircled evader's Voronoi cell is unbounded,
    docs/errata.md); with no space limit, by the spawn box grown by its own size.
    The evader runs at v_e,max and lands on the centroid when it is nearer than a step.

    It has no batched form (no ``batched`` classmethod): each world acts on its view.
    """

    def reset(self, seed: int | None = None) -> None:
        """Nothing to forget."""

    def act(self, view: AgentView) -> np.ndarray:
        """Toward the centroid of the bounded Voronoi cell."""
        lim = view.space_limit
        if lim is None:
            b = view.spawn_box
            w, h = b[2] - b[0], b[3] - b[1]
            lim = (b[0] - w, b[1] - h, b[2] + w, b[3] + h)
        own = view.positions[view.index]
        px, py = float(own[0]), float(own[1])
        box = box_polygon(
            min(lim[0], px - 1.0),
            min(lim[1], py - 1.0),
            max(lim[2], px + 1.0),
            max(lim[3], py + 1.0),
        )
        i = view.index
        m = len(view.agent_names)  # every robot it knows of: pursuers and other evaders
        if not kernel.AVAILABLE:
            return self._act_py(view, box, i, m)
        swept = swept_regions(view.moving_obstacles, view.moving_velocities, view.dt)
        buf = float(view.radii[i]) + 1e-3
        vmax = float(view.speed_limits[i])
        v = kernel.mcp_velocity(
            _workspace(), box, i, view.positions, view.radii, m, view.obstacles, buf, swept,
            vmax, view.dt,
        )  # fmt: skip
        if v is None:
            return velocity_action(view, (0.0, 0.0))
        return _step_action(view, v[0], v[1])

    def _act_py(
        self, view: AgentView, box: list[tuple[float, float]], i: int, m: int
    ) -> np.ndarray:
        """``act`` in plain Python (the reference of the compiled path)."""
        pe = view.position
        others = [j for j in range(m) if j != i]
        cell = clip_robots(box, i, view.positions, view.radii, others, buffer=False)
        if cell:
            reach = max(math.hypot(x - pe[0], y - pe[1]) for x, y in cell)
            planes = obstacle_halfplanes(
                pe, view.radius, view.obstacles, reach, view.moving_obstacles,
                view.moving_velocities, view.dt, 1e-3,
            )  # fmt: skip
            cell = clip_halfplanes(cell, planes) or cell
        if not cell:
            return velocity_action(view, np.zeros(2))
        _, cx, cy = polygon_centroid(cell)
        d = np.array([cx - pe[0], cy - pe[1]])
        dist = float(np.hypot(d[0], d[1]))
        step = min(view.speed_limit * view.dt, dist)
        v = d * (step / (dist * view.dt)) if dist > 1e-12 else np.zeros(2)
        return velocity_action(view, _safe_py(view, v))


class PotentialFieldEvader:
    """PFP (eq. 22): repulsion from every pursuer plus the ``+ p_e`` term.

    ``d = sum_i k_e (p_e - p_i) / ||p_e - p_i||^kappa + c (p_e - origin)``,
    ``v = v_e,max d / ||d||``. The printed law is kappa = 1 (r_i read as the distance
    ||p_e - p_i||: the sum is then the gradient of the total distance to the pursuers),
    c = 1 and the origin of the world frame, so ``+ p_e`` pushes the evader radially
    away from (0, 0), the corner of the default spawn box [0, 20]^2. After the
    normalisation a common gain would cancel: k_e only matters against that term.

    Args:
        k_e: repulsion gain (no value is printed; 1 by default).
        kappa: distance exponent of the repulsion (1 as printed; 2, 3 classic APF).
        c: weight of the ``+ p_e`` term (1 as printed; 0 removes it).
        origin: the frame origin of the ``+ p_e`` term [m]; ``"world"`` is (0, 0),
            ``"spawn"`` the spawn box's centre.
    """

    def __init__(
        self, k_e: float = 1.0, kappa: float = 1.0, c: float = 1.0, origin: str = "world"
    ) -> None:
        """See the class docstring."""
        choice("origin", origin, ("world", "spawn"))
        number("k_e", k_e, -MAX_WEIGHT, MAX_WEIGHT)
        number("kappa", kappa, 0.0, 10.0)  # dist ** kappa: larger overflows
        number("c", c, -MAX_WEIGHT, MAX_WEIGHT)
        self.k_e, self.kappa, self.c, self.origin = float(k_e), float(kappa), float(c), origin

    def reset(self, seed: int | None = None) -> None:
        """Nothing to forget."""

    def act(self, view: AgentView) -> np.ndarray:
        """Full speed along the potential's direction."""
        if self.origin == "world":
            ox, oy = 0.0, 0.0
        else:
            b = view.spawn_box
            ox, oy = (b[0] + b[2]) / 2, (b[1] + b[3]) / 2
        n = roles(view.agent_names)[0]
        if kernel.AVAILABLE:
            own = view.positions[view.index]
            vx, vy = kernel.pfp_velocity(
                _workspace(), view.positions, n, (float(own[0]), float(own[1])),
                self.k_e, self.kappa, self.c, (ox, oy), float(view.speed_limits[view.index]),
            )  # fmt: skip
            return _step_action(view, vx, vy)
        pe = view.position
        rel = pe - view.pursuer_positions
        dist = np.maximum(np.hypot(rel[:, 0], rel[:, 1]), 1e-9)
        d = (self.k_e * rel / dist[:, None] ** self.kappa).sum(axis=0)
        d = d + self.c * (pe - np.array([ox, oy]))
        v = _unit(d) * view.speed_limit
        return velocity_action(view, _safe_py(view, v))

    @classmethod
    def batched(cls, policies: Sequence[Self], dynamics: str = "single") -> EvaderBatch | None:
        """One evader's PFP policies of N worlds (``policies[k]``: world k's) as a batch.

        None unless the evader is a single integrator, every policy is of this class (a
        class whose ``act`` is PFP's) and all have the same ``k_e``, ``kappa``, ``c`` and
        ``origin`` (read here, once).
        """
        if not _batchable(cls, PotentialFieldEvader, policies, dynamics, ("act",)):
            return None
        first = policies[0]
        params = (first.k_e, first.kappa, first.c, first.origin)
        if any((p.k_e, p.kappa, p.c, p.origin) != params for p in policies):
            return None
        return _Batch(_PFP, policies, params)


# ----------------------------------------------------------------- the batched form
_RANDOM, _GP, _PFP = "random", "gp", "pfp"

_REACH_SLACK = 1e-6
"""[m] more than the safe region's reach a part or bisector must lie to be left out."""


def _batchable(
    cls: type, base: type, policies: Sequence[Any], dynamics: str, methods: tuple[str, ...]
) -> bool:
    """Whether ``base``'s batched form steps ``policies``: all of exactly ``cls``.

    ``cls`` must be ``base`` or a subclass that keeps ``methods`` (what ``act`` runs), and
    the evader a single integrator (the commands are velocities).
    """
    if dynamics != "single" or len(policies) == 0:
        return False
    if any(getattr(cls, m) is not getattr(base, m) for m in methods):
        return False
    return all(type(p) is cls for p in policies)


def _unit_rows(d: np.ndarray) -> np.ndarray:
    """Rows of ``d`` ``(N, 2)`` over their length (zeros below 1e-12), as ``_unit``."""
    nrm = np.hypot(d[:, 0], d[:, 1])
    out = np.zeros_like(d)
    np.divide(d, nrm[:, None], out=out, where=(nrm > 1e-12)[:, None])
    return out


def _disk_rows(v: np.ndarray, vmax: float) -> np.ndarray:
    """``velocity_action`` of rows ``v`` ``(N, 2)`` [m/s] (single integrator), as float64."""
    ux, uy = v[:, 0] / vmax, v[:, 1] / vmax
    nrm = py_hypot(ux, uy)  # math.hypot's bits
    long = nrm > 1.0
    ux = np.divide(ux, nrm, out=ux.copy(), where=long)
    uy = np.divide(uy, nrm, out=uy.copy(), where=long)
    return np.stack([ux, uy], axis=1).astype(np.float32).astype(np.float64)


class _Batch:
    """The ``EvaderBatch`` of one evader's Random, GP or PFP policies in N worlds.

    Args:
        kind: ``_RANDOM``, ``_GP`` or ``_PFP``.
        policies: world k's policy of the evader at ``k``.
        params: PFP's ``(k_e, kappa, c, origin)``; None otherwise.
    """

    def __init__(
        self, kind: str, policies: Sequence[Any], params: tuple[float, float, float, str] | None
    ) -> None:
        """See the class docstring."""
        self.kind = kind
        self.policies = tuple(policies)
        self.params = params
        self._ws: kernel.EvaderScratch | None = None

    def __repr__(self) -> str:
        return f"<{self.kind} evader batch of {len(self.policies)} worlds>"

    def commands(self, inp: EvaderBatchInput) -> np.ndarray:
        """``(N, 2)`` float64: world k's ``policies[k].act(inp.view(k))``, bit for bit.

        Zeros where ``inp.live`` is False (those worlds' policies are not touched). The
        exact safe step asks ``inp.view(k)`` for the worlds with an obstacle part or
        another evader in play within reach of the step.
        """
        N = len(self.policies)
        pos = inp.positions
        if pos.ndim != 3 or pos.shape[0] != N or pos.shape[2] != 2:
            raise ValueError(f"positions of shape {pos.shape}; expected ({N}, n + m, 2)")
        n, e = int(inp.n_pursuers), int(inp.robot)
        vmax, dt = float(inp.speed_limit), float(inp.dt)
        buf = float(inp.radius) + 1e-3
        step = vmax * dt + 1e-6  # safe_velocity's box half-width [m]
        reach = math.sqrt(2.0) * step * (1.0 + 1e-9) + 1e-9 + _REACH_SLACK
        live = np.asarray(inp.live, dtype=bool)
        compiled = kernel.AVAILABLE
        desired = None
        if self.kind == _RANDOM:  # each world's own generator, in the policy
            if compiled:
                desired = self._scratch(N, n).vel  # the kernel reads them from there
            else:
                desired = np.zeros((N, 2))
            name = f"evader_{e - n}"
            times = np.asarray(inp.time, dtype=np.float64).tolist()
            pols = self.policies
            for k in np.flatnonzero(live).tolist():
                desired[k] = pols[k]._desired(name, times[k], vmax)
        if compiled:
            pfp = (0.0, 0.0, 0.0, 0.0, 0.0)
            kind = kernel.GP if self.kind == _GP else kernel.GIVEN
            if self.kind == _PFP:
                assert self.params is not None
                k_e, kappa, c, origin = self.params
                o = (0.0, 0.0) if origin == "world" else tuple(map(float, inp.spawn_centre))
                pfp, kind = (k_e, kappa, c, o[0], o[1]), kernel.PFP
            ws = self._scratch(N, n)
            n_exact = kernel.evader_batch(
                kind, ws, pos, inp.present, live, inp.obstacle_distances, n, e, vmax, dt,
                buf, reach, pfp,
            )  # fmt: skip
            cmd, vel = ws.cmd.copy(), ws.vel
            exact = np.flatnonzero(ws.flag[:N] == 2).tolist() if n_exact else []
        else:
            cmd, vel, exact = self._numpy(inp, desired, live, vmax, dt, buf, reach)
        for k in exact:
            view = inp.view(k)
            cmd[k] = velocity_action(view, safe_velocity(view, vel[k].copy()))
        return cmd

    def _scratch(self, N: int, n: int) -> kernel.EvaderScratch:
        """The kernel's buffers for N worlds and n pursuers (kept while they fit)."""
        ws = self._ws
        if ws is None or ws.N != N or ws.n < n:
            ws = self._ws = kernel.EvaderScratch(N, n)
        return ws

    def _desired_numpy(self, inp: EvaderBatchInput, live: np.ndarray, vmax: float) -> np.ndarray:
        """GP's or PFP's ``(N, 2)`` desired velocities [m/s], as ``act``'s numpy reference."""
        n, e = int(inp.n_pursuers), int(inp.robot)
        pos = np.asarray(inp.positions, dtype=np.float64)
        N = len(pos)
        pe, pp = pos[:, e], pos[:, :n]
        whole = np.asarray(inp.present, dtype=bool)[:, :n].all(axis=1)
        out = np.zeros((N, 2))
        if self.kind == _GP:
            if n:
                diff = pp - pe[:, None]
                g = np.argmin((diff**2).sum(axis=2), axis=1)
                out = _unit_rows(pe - pp[np.arange(N), g]) * vmax
        else:
            assert self.params is not None
            k_e, kappa, c, origin = self.params
            o = np.zeros(2) if origin == "world" else np.asarray(inp.spawn_centre, np.float64)
            rel = pe[:, None] - pp
            dist = np.maximum(np.hypot(rel[..., 0], rel[..., 1]), 1e-9)
            dd = (k_e * rel / dist[..., None] ** kappa).sum(axis=1)
            out = _unit_rows(dd + c * (pe - o)) * vmax
        for k in np.flatnonzero(live & ~whole).tolist():  # a pursuer out of play
            keep = np.flatnonzero(np.asarray(inp.present[k, :n], dtype=bool))
            out[k] = self._desired_one(pe[k], pp[k][keep], vmax, inp.spawn_centre)
        return out

    def _desired_one(
        self, pe: np.ndarray, pp: np.ndarray, vmax: float, centre: np.ndarray
    ) -> np.ndarray:
        """One world's GP or PFP velocity [m/s] from the pursuers ``pp`` in play."""
        if self.kind == _GP:
            if len(pp) == 0:
                return np.zeros(2)
            g = int(np.argmin(((pp - pe) ** 2).sum(axis=1)))
            return _unit(pe - pp[g]) * vmax
        assert self.params is not None
        k_e, kappa, c, origin = self.params
        o = np.zeros(2) if origin == "world" else np.asarray(centre, np.float64)
        rel = pe - pp
        dist = np.maximum(np.hypot(rel[:, 0], rel[:, 1]), 1e-9)
        d = (k_e * rel / dist[:, None] ** kappa).sum(axis=0)
        return _unit(d + c * (pe - o)) * vmax

    def _numpy(
        self,
        inp: EvaderBatchInput,
        desired: np.ndarray | None,
        live: np.ndarray,
        vmax: float,
        dt: float,
        buf: float,
        reach: float,
    ) -> tuple[np.ndarray, np.ndarray, list[int]]:
        """``commands`` without the kernel: (commands, desired velocities, exact worlds)."""
        n, e = int(inp.n_pursuers), int(inp.robot)
        pos = np.asarray(inp.positions, dtype=np.float64)
        present = np.asarray(inp.present, dtype=bool)
        d = desired if desired is not None else self._desired_numpy(inp, live, vmax)
        pe = pos[:, e]
        odist = np.asarray(inp.obstacle_distances, dtype=np.float64)
        P = odist.shape[1] if odist.ndim == 2 else 0
        far = np.ones(len(pos), bool)
        if P:
            far &= (odist - buf > reach).all(axis=1)
        rel = pos[:, n:] - pe[:, None]
        gap = np.hypot(rel[..., 0], rel[..., 1]) / 2.0 - buf
        others = present[:, n:].copy()
        others[:, e - n] = False
        far &= np.where(others, gap > reach, True).all(axis=1)
        tx = pe[:, 0] + d[:, 0] * dt
        ty = pe[:, 1] + d[:, 1] * dt
        v = np.stack([(tx - pe[:, 0]) / dt, (ty - pe[:, 1]) / dt], axis=1)
        if not P:  # no obstacle and no other evader in play: the velocity as it is
            alone = ~others.any(axis=1)
            v[alone] = d[alone]
        done = live & far
        cmd = np.zeros((len(pos), 2))
        if done.any():
            cmd[done] = _disk_rows(v[done], vmax)
        return cmd, d, np.flatnonzero(live & ~far).tolist()
