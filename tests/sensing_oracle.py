"""The one-world reference of limited sensing: the test oracle of ``SensingWorlds``.

A copy of ``pursuit_env.sensing.SensingState`` as it was before the sensing of N worlds
(``pursuit_env.sensing.SensingWorlds``) replaced it: one episode's Python object with
per-pursuer loops. tests/pursuit_env/test_sensing_worlds.py feeds it and ``SensingWorlds`` the same
recorded episodes and asserts the same limited views, bit for bit. It is not used by the
package.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from pursuit_env.config import Params
from pursuit_env.view import AgentView, read_only


def _hops(adjacent: np.ndarray, k: int) -> np.ndarray:
    """``(n, n)`` hop counts through ``adjacent`` (bool ``(n, n)``), ``k + 1`` beyond k."""
    n = len(adjacent)
    hop = np.full((n, n), k + 1, dtype=np.int64)
    np.fill_diagonal(hop, 0)
    reach = np.eye(n, dtype=bool)
    for h in range(1, k + 1):
        nxt = reach | (reach.astype(np.int64) @ adjacent.astype(np.int64) > 0)
        hop[nxt & ~reach] = h
        if (nxt == reach).all():
            break
        reach = nxt
    return hop


@dataclasses.dataclass
class Knowledge:
    """What one pursuer knows at one step (rows: the env's robot rows)."""

    known: list[int]
    """Robot rows it senses or hears of this step (itself included), ascending."""
    source: dict[int, int]
    """For each known row, the pursuer row whose measurement it uses (-1: exact)."""


class SensingState:
    """One episode's sensing: the step's knowledge, the noise and the evader memory.

    The env makes one at each reset (``start``), calls ``observe`` once per step
    (reset included) with the true state, and passes every full view through ``limit``.

    Args:
        params: the resolved env parameters.
        seed: the noise generator's seed sequence.
    """

    def __init__(self, params: Params, seed: np.random.SeedSequence) -> None:
        """See the class docstring."""
        cfg = params.config
        self.n = params.n_pursuers
        self.names = [f"pursuer_{i}" for i in range(self.n)] + [
            f"evader_{k}" for k in range(params.n_agents - self.n)
        ]
        self.row = {a: i for i, a in enumerate(self.names)}
        self.radius = np.asarray(params.radius, dtype=float)
        self.limited = bool(cfg.limited_views)
        self.sensing_range = float(cfg.sensing_range) if self.limited else math.inf
        self.comm_range = float(cfg.comm_range) if self.limited else 0.0
        self.comm_hops = int(cfg.comm_hops)
        self.noise = float(cfg.position_noise)
        self.rng = np.random.default_rng(seed)
        self.memory: dict[str, dict[str, np.ndarray]] = {a: {} for a in self.names[: self.n]}
        """Per pursuer name: each evader's last known (measured) position [m]."""
        self.knowledge: list[Knowledge] = []
        self._offsets = np.zeros((0, 0, 2))
        self._seen_parts = np.zeros((self.n, 0), dtype=bool)
        self._parts_cache: dict[tuple[str, int, bytes], tuple[tuple, tuple, tuple, tuple]] = {}

    @classmethod
    def start(cls, params: Params, rng: np.random.Generator) -> SensingState:
        """A new episode's state, its noise seeded from the env's generator ``rng``.

        The seed is a child of ``rng``'s seed sequence (``SeedSequence.spawn``): the
        env's own random stream is untouched, and each reset after a seeded one gets
        the next child.
        """
        seq = getattr(rng.bit_generator, "seed_seq", None)
        child = seq.spawn(1)[0] if isinstance(seq, np.random.SeedSequence) else None
        return cls(params, child if child is not None else np.random.SeedSequence())

    # ------------------------------------------------------------------ each step
    def observe(
        self,
        positions: np.ndarray,
        obstacle_distances: np.ndarray,
        in_play: Sequence[int] | None = None,
    ) -> None:
        """Work out this step's knowledge from the true state, and update the memory.

        Args:
            positions: ``(N, 2)`` true positions [m] of every robot (env rows).
            obstacle_distances: ``(N, P)`` distances [m] of each robot's centre to each
                obstacle part (static, then moving), as the env keeps them.
            in_play: env rows of the robots in play (default: all).
        """
        pos = np.asarray(positions, dtype=float)
        big_n = len(pos)
        play = np.zeros(big_n, dtype=bool)
        play[list(range(big_n)) if in_play is None else list(in_play)] = True
        n = self.n
        diff = pos[:, None, :] - pos[None, :, :]
        dist = np.hypot(diff[..., 0], diff[..., 1])
        sensed = (dist[:n] - self.radius[None, :] <= self.sensing_range) & play[None, :]
        sensed[np.arange(n), np.arange(n)] = True
        k = self.comm_hops if self.comm_range > 0.0 else 0
        adjacent = (dist[:n, :n] <= self.comm_range) & play[None, :n] & play[:n, None]
        np.fill_diagonal(adjacent, False)
        hop = _hops(adjacent, k)
        if self.noise > 0.0:  # one draw of fixed size per step: reproducible
            self._offsets = self.rng.normal(0.0, self.noise, size=(n, big_n, 2))
        else:
            self._offsets = np.zeros((n, big_n, 2))
        self.knowledge = []
        for i in range(n):
            if not play[i]:
                self.knowledge.append(Knowledge([], {}))
                continue
            heard = sorted(range(n), key=lambda s, i=i: (hop[i, s], s))
            heard = [s for s in heard if hop[i, s] <= k]
            source: dict[int, int] = {}
            for s in heard:  # nearest hop first: its reading wins
                for j in np.flatnonzero(sensed[s]).tolist():
                    source.setdefault(j, s)
            for s in heard:  # a pursuer's own broadcast position is exact
                source[s] = -1
            known = sorted(source)
            self.knowledge.append(Knowledge(known, source))
            mem = self.memory[self.names[i]]
            for e in range(n, big_n):
                if not play[e]:
                    mem.pop(self.names[e], None)
                elif e in source:
                    mem[self.names[e]] = read_only(self._measured(pos, i, e))
                elif self.names[e] not in mem:  # the briefing: where it starts
                    mem[self.names[e]] = read_only(pos[e])
        if self.limited:
            self._seen_parts = obstacle_distances[:n] <= self.sensing_range
        else:
            self._seen_parts = np.ones((n, obstacle_distances.shape[1]), dtype=bool)

    def _measured(self, pos: np.ndarray, i: int, j: int) -> np.ndarray:
        """Robot j's position [m] as pursuer i knows it this step (its source's reading)."""
        s = self.knowledge[i].source[j] if i < len(self.knowledge) else i
        return pos[j] if s < 0 else pos[j] + self._offsets[s, j]

    # ------------------------------------------------------------------ views
    def limit(self, view: AgentView) -> AgentView:
        """``view`` (a full view) cut to what its robot knows (module docstring).

        An evader's view, and a view that would hold everything exactly, is returned as
        it is.
        """
        if view.role != "pursuer" or not self.knowledge:
            return view
        i = self.row[view.agent]
        know = self.knowledge[i]
        full_rows = {self.row[a]: k for k, a in enumerate(view.agent_names)}
        rows: list[int] = []  # view rows, pursuers then evaders, in the full view's order
        remembered: dict[int, np.ndarray] = {}
        mem = self.memory[view.agent]
        for a in view.agent_names:
            r = self.row[a]
            if r in know.source:
                rows.append(full_rows[r])
            elif r >= self.n and a in mem:
                rows.append(full_rows[r])
                remembered[len(rows) - 1] = mem[a]
        seen = self._seen_parts[i]
        n_static = len(view.obstacles)
        everything = len(rows) == len(view.agent_names) and not remembered and bool(seen.all())
        if everything and self.noise == 0.0:
            return view
        names = tuple(view.agent_names[k] for k in rows)
        idx = np.array(rows, dtype=np.intp)
        positions = np.array(view.positions[idx], dtype=float)
        velocities = np.array(view.velocities[idx], dtype=float)
        accelerations = np.array(view.accelerations[idx], dtype=float)
        for out_row, a in enumerate(names):
            j = self.row[a]
            if out_row in remembered:
                positions[out_row] = remembered[out_row]
                velocities[out_row] = 0.0
                accelerations[out_row] = 0.0
            else:
                s = know.source[j]
                if s >= 0 and self.noise > 0.0:
                    positions[out_row] = positions[out_row] + self._offsets[s, j]
        parts, ids, movers = self._parts(view, seen, n_static)
        return dataclasses.replace(
            view,
            index=names.index(view.agent),
            agent_names=names,
            positions=read_only(positions),
            velocities=read_only(velocities),
            accelerations=read_only(accelerations),
            radii=read_only(view.radii[idx]),
            speed_limits=read_only(view.speed_limits[idx]),
            accel_limits=read_only(view.accel_limits[idx]),
            jerk_limits=read_only(view.jerk_limits[idx]),
            obstacles=parts,
            obstacle_ids=ids,
            moving_obstacles=tuple(view.moving_obstacles[m] for m in movers),
            moving_velocities=read_only(view.moving_velocities[list(movers)].reshape(-1, 2)),
        )

    def _parts(
        self, view: AgentView, seen: np.ndarray, n_static: int
    ) -> tuple[tuple[np.ndarray, ...], tuple[int, ...], tuple[int, ...]]:
        """The static parts seen (and their obstacle ids), and the moving obstacles' indices.

        The same subset gives the same tuple object step after step, so the caches
        keyed on a parts tuple (the controllers' part indices) stay warm.
        """
        key = (view.agent, len(seen), np.packbits(seen).tobytes())
        hit = self._parts_cache.get(key)
        if hit is None or hit[0] is not view.obstacles:
            static = np.flatnonzero(seen[:n_static]).tolist()
            if len(self._parts_cache) > 512:
                self._parts_cache.clear()
            hit = (
                view.obstacles,
                tuple(view.obstacles[k] for k in static),
                tuple(view.obstacle_ids[k] for k in static),
                tuple(np.flatnonzero(seen[n_static:]).tolist()),
            )
            self._parts_cache[key] = hit
        return hit[1], hit[2], hit[3]
