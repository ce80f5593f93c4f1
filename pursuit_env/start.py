"""The start rules: where an episode may begin (random starts and given positions).

One implementation for every world of the engine (``pursuit_env.engine``): a random
start by rejection in the spawn boxes (``Starts.sample``), a given start checked
(``Starts.check_positions``) and the rule that an evader never starts outside the space
limit (``Starts.check_random_start``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from pursuit_env.config import Params
from pursuit_env.geometry import EdgeSet
from pursuit_env.metrics import escapable, evader_step_metrics
from pursuit_env.physics import SAFE_FRACTION
from pursuit_env.rules import outside
from pursuit_env.scenarios.base import MAX_LENGTH
from pursuit_env.spawn import SpawnGrid, mover_track

MAX_DRAWS = 100_000
"""Candidate positions a random start draws at most before it gives up (about 1 s)."""

ESCAPABLE_ATTEMPTS = 5_000
"""Whole configurations ``init="escapable"`` tries (1 in 20 is escapable in
``two_obstacles``; each test ~1-3 ms) before the start is refused."""


class Starts:
    """The start rules of one resolved configuration ``params`` (see the module)."""

    def __init__(self, params: Params) -> None:
        """Build the obstacle geometry the rules test against."""
        self.params = params
        sc = params.scenario
        self.evader_names = [f"evader_{j}" for j in range(params.n_evaders)]
        self.static_ids = tuple(k for k, o in enumerate(sc.obstacles) for _ in range(len(o.parts)))
        self.static_edges = EdgeSet(sc.static_parts())
        self.moving_edges = EdgeSet([mo.vertices for mo in sc.moving_obstacles])
        self.track_edges = EdgeSet(
            [mover_track(mo.vertices, mo.path) for mo in sc.moving_obstacles]
        )

    def check_positions(self, positions: Any) -> np.ndarray:
        """``options['positions']`` as a checked ``(n + m, 2)`` array [m].

        Refused (ValueError naming the robot): not numbers, the wrong shape, beyond
        ``MAX_LENGTH``, a body inside an obstacle (static, or moving at t = 0: its centre
        inside, or more than ``SAFE_FRACTION`` of its radius deep) or on top of another
        body (overlapping by more than ``SAFE_FRACTION`` of the radii's sum), or the
        evaders outside the space limit. Shallower overlaps are kept: pymunk pushes the
        bodies apart at the first step and counts a contact.
        """
        p = self.params
        if isinstance(positions, (str, bytes)):
            raise ValueError(f"options['positions'] must be numbers, got {positions!r}")
        try:
            pos = np.array(positions, dtype=float)
        except (TypeError, ValueError, OverflowError):
            raise ValueError(f"options['positions'] must be numbers, got {positions!r}") from None
        if pos.shape != (p.n_agents, 2) or not np.all(np.isfinite(pos)):
            raise ValueError(
                f"options['positions'] must be a finite ({p.n_agents}, 2) array "
                f"(n_pursuers={p.n_pursuers} pursuers, then n_evaders={p.n_evaders} "
                f"evaders) [m], got shape {pos.shape}"
            )
        names = [f"pursuer_{i}" for i in range(p.n_pursuers)] + self.evader_names
        far = np.abs(pos).max(axis=1) > MAX_LENGTH
        if far.any():
            i = int(np.argmax(far))
            raise ValueError(
                f"options['positions']: {names[i]} at {pos[i].tolist()} is beyond "
                f"+-{MAX_LENGTH:g} m"
            )
        r = p.radius
        deep = SAFE_FRACTION  # deeper overlaps could be resolved to the wrong side
        movers = p.scenario.moving_obstacles
        obstacles = p.scenario.obstacles
        for es, labels, offsets in (
            (
                self.static_edges,
                [f"obstacle {obstacles[k].name!r}" for k in self.static_ids],
                None,
            ),
            (self.moving_edges, [f"moving obstacle {mo.name!r}" for mo in movers], movers),
        ):
            if not es.n_polygons:
                continue
            if offsets is not None:
                es = es.shifted(np.array([mo.offset(0.0) for mo in movers]).reshape(-1, 2))
            dist = es.distances(pos)[0]
            bad = (dist <= 0.0) | (r[:, None] - dist > deep * r[:, None])
            if bad.any():
                i, k = np.unravel_index(int(np.argmax(bad)), bad.shape)
                where = (
                    "its centre inside" if dist[i, k] <= 0 else f"{r[i] - dist[i, k]:.3g} m deep"
                )
                raise ValueError(
                    f"options['positions']: {names[i]} at {pos[i].tolist()} is inside "
                    f"{labels[k]} ({where}; radius {r[i]} m)"
                )
        diff = pos[:, None] - pos[None]
        centres = np.hypot(diff[..., 0], diff[..., 1])
        sums = r[:, None] + r[None]
        bad = centres < (1.0 - deep) * sums
        np.fill_diagonal(bad, False)
        if bad.any():
            i, j = np.unravel_index(int(np.argmax(bad)), bad.shape)
            raise ValueError(
                f"options['positions']: {names[i]} at {pos[i].tolist()} and {names[j]} at "
                f"{pos[j].tolist()} are on top of each other (centres {centres[i, j]:.3g} m "
                f"apart, radii {r[i]} + {r[j]} m)"
            )
        for j, name in enumerate(self.evader_names):
            e = pos[p.n_pursuers + j]
            if outside(e, p.space_limit):
                raise ValueError(
                    f"options['positions']: {name} at {e.tolist()} starts outside the "
                    f"space_limit {p.space_limit}"
                )
        return pos

    def check_random_start(self, pos: np.ndarray) -> None:
        """Raise a ValueError if random start ``pos`` [m] puts an evader outside the space limit.

        That episode would end at its first step (outcome escaped); it only happens
        when the space limit does not contain the evader's spawn box (warned when the
        env is made).
        """
        p = self.params
        lim = p.space_limit
        if lim is None:
            return
        for j, who in enumerate(self.evader_names):
            e = pos[p.n_pursuers + j]
            if outside(e, lim):
                own = isinstance(p.config.space_limit, str)  # the scenario's limit
                name = f"{p.scenario.label}: space_limit" if own else "space_limit"
                raise ValueError(
                    f"reset: the random start puts {who} at {e.tolist()}, outside "
                    f"{name}={lim}; make the space limit contain the evader's spawn box "
                    f"{p.evader_spawn}, or pass options['positions']"
                )

    def clear_of_obstacles(self, q: np.ndarray, i: int) -> bool:
        """Whether robot ``i`` centred at ``q`` [m] may start there as far as obstacles go.

        The random start's rule: the body ``r_i + spawn_clearance`` clear of every static
        part and of every moving obstacle's whole track (``spawn.mover_track``).
        """
        r = float(self.params.radius[i]) + self.params.config.spawn_clearance
        for es in (self.static_edges, self.track_edges):
            if es.n_polygons and es.distances(np.asarray(q, float)[None])[0].min() < r:
                return False
        return True

    def spawn_gap(self, i: int, j: int) -> float:
        """The least centre distance [m] robots ``i`` and ``j`` may start at.

        ``r_i + r_j + spawn_clearance``, plus the capture radius r_c when one is a
        pursuer and the other an evader (a start is never already a capture).
        """
        p = self.params
        gap = float(p.radius[i] + p.radius[j]) + p.config.spawn_clearance
        n = p.n_pursuers
        return gap + p.capture_radius if (i >= n) != (j >= n) else gap + 0.0

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """Collision-free random positions in the spawn boxes, by rejection [m].

        Draws from ``rng`` (each world's own generator).

        The evaders first (by index), then pursuers 0..n-1: each candidate is drawn
        uniformly in its box (x, then y) and kept when it is ``r_i + spawn_clearance``
        clear of every static part and of every moving obstacle's whole track
        (``spawn.mover_track``), and ``r_i + r_j + spawn_clearance`` (plus r_c between
        a pursuer and an evader) clear of the robots placed before it: the evaders one by
        one, the pursuers through a ``spawn.SpawnGrid`` (O(1) per candidate). Up to 200
        candidates per robot, 200 attempts at the whole configuration, ``MAX_DRAWS``
        candidates in all (a start that cannot fit is refused within about a second). With ``init``
        "encircled" ("not_encircled") every evader must start inside (outside) the
        pursuers' hull; with "escapable" some evader must be able to run straight out
        (``metrics.escapable``), tried for up to ``ESCAPABLE_ATTEMPTS`` configurations.
        """
        p = self.params
        n, ne = p.n_pursuers, p.n_evaders
        evs = list(range(n, n + ne))
        r = p.radius
        clear = p.config.spawn_clearance
        boxes = [p.pursuer_spawn] * n + [p.evader_spawn] * ne
        # a grid cell a hair wider than the largest pursuer-pursuer distance tested, so
        # round-off in the cell index never hides a robot that is too close
        cell = (2.0 * float(r[:n].max()) + clear) * (1.0 + 1e-9) + 1e-9
        free = self.clear_of_obstacles
        drawn, most = 0, 0  # candidates drawn, most robots placed in one attempt
        init = p.config.init
        for _ in range(ESCAPABLE_ATTEMPTS if init == "escapable" else 200):
            pos = np.zeros((n + ne, 2))
            grid = SpawnGrid(cell)
            ok = True
            for placed, i in enumerate([*evs, *range(n)]):
                b = boxes[i]
                most = max(most, placed)
                if drawn >= MAX_DRAWS:
                    ok = False
                    break
                for _ in range(200):
                    drawn += 1
                    q = np.array(
                        [
                            rng.uniform(b[0] + r[i], b[2] - r[i]),
                            rng.uniform(b[1] + r[i], b[3] - r[i]),
                        ]
                    )
                    if not free(q, i):
                        continue
                    if i >= n:  # an evader: only the evaders before it are placed
                        if all(math.dist(q, pos[k]) >= self.spawn_gap(i, k) for k in range(n, i)):
                            pos[i] = q
                            break
                        continue
                    # the same test as against every placed robot: only the evaders and
                    # the pursuers in the grid's neighbourhood can be closer than
                    # r_i + r_j + clear <= cell
                    if any(math.dist(q, pos[k]) < self.spawn_gap(i, k) for k in evs):
                        continue
                    x, y = q.tolist()
                    if all(math.dist(q, pos[j]) >= self.spawn_gap(i, j) for j in grid.near(x, y)):
                        pos[i] = q
                        grid.add(i, x, y)
                        break
                else:
                    ok = False
                    break
            if not ok:
                if drawn >= MAX_DRAWS:
                    break
                continue
            if init == "escapable":
                if not escapable(p, pos):
                    continue
            elif init != "any":
                want = init == "encircled"
                _, _, de = evader_step_metrics(pos, p.radius, n, evs, np.zeros((n, 0)))
                if any((d <= 0.0) != want for d in de.tolist()):
                    continue
            return pos
        who = "an evader" if ne == 1 else f"n_evaders={ne} evaders"
        raise ValueError(
            f"spawn box pursuer_spawn={p.pursuer_spawn}, evader_spawn={p.evader_spawn} of "
            f"scenario {p.scenario.name!r}: found no collision-free configuration of "
            f"{n} pursuers (r_i={r[:n].max()} m) and {who} (r_e={r[n]} m) with "
            f"init={p.config.init!r} ({drawn} candidate positions drawn, at most {most} of "
            f"the {n + ne} robots placed in one attempt); use a larger box or fewer robots"
        )
