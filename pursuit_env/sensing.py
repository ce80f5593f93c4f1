"""Limited sensing, k-hop communication and localisation noise in the pursuers' views.

With the env's defaults (``limited_views=False``, ``position_noise=0``) nothing here
runs: every robot's ``AgentView`` holds every robot and obstacle part, as in the paper.
Otherwise each pursuer's view is built from the full one by ``SensingWorlds``, which
keeps the knowledge of N worlds in arrays (the engine's: the single env uses it at
N = 1; see docs/sensing.md for the options, the safety bound, measured results and the
cost):

* **Sensing** (``limited_views=True``, range R = ``sensing_range``): pursuer i senses
  robot j when ``|p_j - p_i| - r_j <= R`` (any part of j's body within R of i's centre),
  and an obstacle part (static or moving) when the distance from p_i to the part is at
  most R. Its view holds the parts it senses, in the env's order; nothing about
  obstacles is relayed.
* **Communication** (``comm_range`` C > 0, ``comm_hops`` k): pursuers whose centres are
  within C are neighbours; a pursuer receives the readings of every pursuer within k
  hops of it (0 hops: itself), each pursuer's own position included. So a pursuer knows
  the robots sensed by itself or by a pursuer at most k hops away.
* **Noise** (``position_noise`` sigma): each position a pursuer measures of another
  robot carries Gaussian noise of std sigma per axis, drawn afresh every step for every
  (measuring pursuer, robot) pair. A robot knows its own position exactly, and a
  pursuer's position reached through communication is that pursuer's own, exact; a robot
  known only from a teammate's reading carries that teammate's measurement (the one
  fewest hops away, then the lowest index). Velocities are exact.
  The noise is drawn from a generator spawned from the env's seed at each reset
  (``SeedSequence.spawn``, which leaves the env's own random stream alone): an episode
  started with ``reset(seed=s)`` sees the same noise every time.
* **The evader as target**: a pursuer that neither senses nor hears of an evader in
  play keeps it at its **last known position** (memory kept per pursuer name and evader
  name; velocity and acceleration zero in that row, as nothing is known of them). At
  reset the team is told where each evader starts, so the row is never missing: B-ECBVC,
  AM, SH and OAVC read the evader's row unconditionally.
* **Evaders** keep full views (the adversary knows everything: the pursuers' worst
  case). The observation vectors are unchanged.

Rows of a limited view follow the contract of ``pursuit_env.view``: the robots the
pursuer knows of, pursuers by index, then evaders by index, named by ``agent_names``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from numba import njit

from pursuit_env.config import EnvConfig, Params
from pursuit_env.view import AgentView, read_only


def active(config: EnvConfig) -> bool:
    """Whether ``config`` asks for anything but full, exact views."""
    return bool(config.limited_views) or config.position_noise > 0.0


def safe_sensing_range(params: Params, margin: float = 1e-3) -> float:
    """The sensing range [m] at and above which B-ECBVC keeps its collision-free guarantee.

    A pursuer i (single integrator, speed limit v_i) steps at most v_i dt per replanning
    step; another robot j at most v_j dt, a moving obstacle at most v_o dt. A pursuer
    that knows j keeps its step on its side of the bisector moved in by r_i + margin
    (eq. 17), and j, knowing i, likewise: their bodies stay r_i + r_j + 2 margin apart.
    A pair that does not know each other keeps that clearance whatever either does when
    its centres are at least r_i + r_j + 2 margin + (v_i + v_j) dt apart; with the
    sensing rule ``|p_j - p_i| - r_j <= R``, both members of every closer pair sense each
    other when R >= r_i + 2 margin + (v_i + v_j) dt for every ordered pair (i a pursuer).
    An obstacle part (separator moved in by r_i + margin) reaches pursuer i's body in
    one step only from within r_i + margin + (v_i + v_o) dt (v_o = 0 for static parts).
    The bound is the largest of these; with the paper's values (r = 0.3 m, v_p = 0.3 m/s,
    v_e = 0.2 m/s, dt = 0.24 s, margin 1e-3 m) it is 0.446 m.

    Args:
        params: the resolved env parameters (``env.params``).
        margin: the extra clearance the controller adds to every buffer [m]
            (``BECBVC(margin=...)``, 1e-3 by default).

    Returns:
        The least safe sensing range R* [m]. It assumes exact positions
        (``position_noise=0``); relayed readings only add knowledge.

    Raises:
        ValueError: ``margin`` is negative or not finite.
    """
    if (
        isinstance(margin, bool)
        or not isinstance(margin, (int, float))
        or not (math.isfinite(margin) and margin >= 0)
    ):
        raise ValueError(f"margin must be a finite number >= 0 [m], got {margin!r}")
    n = params.n_pursuers
    r = np.asarray(params.radius, dtype=float)
    v = np.asarray(params.speed, dtype=float)
    dt = params.dt
    mover = max((mo.speed for mo in params.scenario.moving_obstacles), default=0.0)
    best = 0.0
    for i in range(n):
        others = np.delete(v, i)
        fastest = float(others.max()) if len(others) else 0.0
        best = max(best, float(r[i]) + 2.0 * margin + (float(v[i]) + fastest) * dt)
        best = max(best, float(r[i]) + margin + (float(v[i]) + mover) * dt)
    return best


UNKNOWN = -2
"""``SensingWorlds.source`` of a robot the pursuer does not know this step."""
EXACT = -1
"""``SensingWorlds.source`` of a robot known exactly (the pursuer itself, or a pursuer
heard through the relay: its own broadcast position)."""


@njit(cache=True)
def _know_worlds(
    worlds: np.ndarray,
    dist: np.ndarray,
    present: np.ndarray,
    positions: np.ndarray,
    radius: np.ndarray,
    sensing_range: float,
    comm_range: float,
    max_hops: int,
    offsets: np.ndarray,
    sensed: np.ndarray,
    hops: np.ndarray,
    source: np.ndarray,
    memory: np.ndarray,
    has_memory: np.ndarray,
) -> None:
    """One step's knowledge of the worlds ``worlds`` (in place; lengths in m).

    Inputs are over the W worlds observed (row w is world ``worlds[w]``): ``dist``
    ``(W, n, A)`` distances [m] from each pursuer's centre to each robot's, ``present``
    ``(W, A)``, ``positions`` ``(W, A, 2)`` true positions [m]; ``radius`` ``(A,)`` [m];
    ``max_hops`` k (0 when nothing is relayed). Written at row ``worlds[w]`` of the
    arrays over all N worlds: ``sensed`` ``(N, n, A)``, ``hops`` ``(N, n, n)`` (k + 1
    beyond k), ``source`` ``(N, n, A)`` (``UNKNOWN``, ``EXACT`` or the pursuer whose
    reading is used: fewest hops, then lowest index) and the evader memory ``memory``
    ``(N, n, m, 2)`` [m] with ``has_memory`` ``(N, n, m)``; ``offsets`` ``(N, n, A, 2)``
    [m] are the step's measurement noise, already drawn.
    """
    n = dist.shape[1]
    a = dist.shape[2]
    frontier = np.empty(n, np.int64)
    for w in range(worlds.shape[0]):
        g = worlds[w]
        for i in range(n):
            for j in range(a):
                sensed[g, i, j] = dist[w, i, j] - radius[j] <= sensing_range and present[w, j]
            sensed[g, i, i] = True
        for i in range(n):  # breadth first through pursuers within comm_range, k levels
            hop = hops[g, i]
            for s in range(n):
                hop[s] = max_hops + 1
            hop[i] = 0
            frontier[0] = i
            size = 1
            for h in range(1, max_hops + 1):
                grown = size
                for f in range(size):
                    s = frontier[f]
                    if hop[s] != h - 1:
                        continue
                    for t in range(n):
                        if (
                            hop[t] > h
                            and t != s
                            and dist[w, s, t] <= comm_range
                            and present[w, s]
                            and present[w, t]
                        ):
                            hop[t] = h
                            frontier[grown] = t
                            grown += 1
                if grown == size:
                    break
                size = grown
        for i in range(n):
            src = source[g, i]
            if not present[w, i]:  # knows nothing; its memory is kept as it is
                for j in range(a):
                    src[j] = UNKNOWN
                continue
            hop = hops[g, i]
            for j in range(a):  # the reading of the nearest hop, then the lowest index
                best = UNKNOWN
                best_hop = max_hops + 1
                for s in range(n):
                    if hop[s] < best_hop and sensed[g, s, j]:
                        best = s
                        best_hop = hop[s]
                src[j] = best
            for s in range(n):  # a pursuer's own broadcast position is exact
                if hop[s] <= max_hops:
                    src[s] = EXACT
            for e in range(a - n):
                j = n + e
                if not present[w, j]:
                    has_memory[g, i, e] = False
                elif src[j] != UNKNOWN:  # an evader's source is a pursuer's reading
                    s = src[j]
                    memory[g, i, e, 0] = positions[w, j, 0] + offsets[g, s, j, 0]
                    memory[g, i, e, 1] = positions[w, j, 1] + offsets[g, s, j, 1]
                    has_memory[g, i, e] = True
                elif not has_memory[g, i, e]:  # the briefing: where it starts
                    memory[g, i, e, 0] = positions[w, j, 0]
                    memory[g, i, e, 1] = positions[w, j, 1]
                    has_memory[g, i, e] = True


def _noise_generator(rng: np.random.Generator) -> np.random.Generator:
    """A generator seeded with the next child of ``rng``'s seed sequence.

    ``SeedSequence.spawn`` leaves ``rng``'s own stream alone; a generator without a seed
    sequence gives one seeded from fresh entropy.
    """
    seq = getattr(rng.bit_generator, "seed_seq", None)
    child = seq.spawn(1)[0] if isinstance(seq, np.random.SeedSequence) else None
    return np.random.default_rng(child if child is not None else np.random.SeedSequence())


class SensingWorlds:
    """The sensing of N worlds: each step's knowledge, the noise and the evader memory.

    The engine calls ``start`` for the worlds beginning an episode, ``observe`` once per
    step (the reset's included) with the true state of the worlds that step, and passes
    every full view a robot of world k asks for through ``limit(k, view)``. Rows follow
    the env's robot rows (pursuers ``0 .. n - 1``, then evaders); the step's knowledge
    is kept in arrays over the worlds (read them, do not write them):

    * ``sensed`` ``(N, n, A)`` bool: pursuer i senses robot j (itself always);
    * ``hops`` ``(N, n, n)`` int: hops from pursuer i to pursuer s through pursuers
      within ``comm_range`` of each other, k + 1 beyond ``comm_hops`` k;
    * ``source`` ``(N, n, A)`` int: the pursuer whose reading of robot j pursuer i uses
      (fewest hops, then lowest index), ``EXACT`` (-1) for itself and the pursuers it
      hears, ``UNKNOWN`` (-2) for a robot it does not know this step;
    * ``offsets`` ``(N, n, A, 2)`` [m]: the noise of pursuer s's reading of robot j;
    * ``memory`` ``(N, n, m, 2)`` [m], ``has_memory`` ``(N, n, m)`` bool: each evader's
      last known (measured) position per pursuer;
    * ``seen_parts`` ``(N, n, P)`` bool: the obstacle parts (static, then moving) each
      pursuer senses;
    * ``observed`` ``(N,)`` bool: the world was observed since its ``start``.

    Args:
        params: the resolved env parameters (every world's).
        n_worlds: N, the number of worlds (>= 1).
    """

    def __init__(self, params: Params, n_worlds: int) -> None:
        """See the class docstring."""
        if isinstance(n_worlds, bool) or not isinstance(n_worlds, (int, np.integer)):
            raise ValueError(f"n_worlds must be an integer >= 1, got {n_worlds!r}")
        if n_worlds < 1:
            raise ValueError(f"n_worlds must be an integer >= 1, got {n_worlds!r}")
        cfg = params.config
        big = int(n_worlds)
        n = params.n_pursuers
        a = params.n_agents
        self.n_worlds = big
        self.n = n
        self.n_agents = a
        self.names = [f"pursuer_{i}" for i in range(n)] + [f"evader_{k}" for k in range(a - n)]
        self.row = {name: i for i, name in enumerate(self.names)}
        self.radius = np.asarray(params.radius, dtype=float)
        self.limited = bool(cfg.limited_views)
        self.sensing_range = float(cfg.sensing_range) if self.limited else math.inf
        self.comm_range = float(cfg.comm_range) if self.limited else 0.0
        self.comm_hops = int(cfg.comm_hops)
        self.noise = float(cfg.position_noise)
        self.max_hops = self.comm_hops if self.comm_range > 0.0 else 0
        self.rngs: list[np.random.Generator | None] = [None] * big
        """Each world's noise generator (None until its first ``start``)."""
        self.started = np.zeros(big, dtype=bool)
        self.observed = np.zeros(big, dtype=bool)
        self.sensed = np.zeros((big, n, a), dtype=bool)
        self.hops = np.full((big, n, n), self.max_hops + 1, dtype=np.int64)
        self.source = np.full((big, n, a), UNKNOWN, dtype=np.int64)
        self.offsets = np.zeros((big, n, a, 2))
        self.memory = np.zeros((big, n, a - n, 2))
        self.has_memory = np.zeros((big, n, a - n), dtype=bool)
        self.seen_parts = np.ones((big, n, 0), dtype=bool)
        self._all = np.arange(big, dtype=np.int64)
        self._parts_cache: list[dict[tuple[str, int, bytes], tuple]] = [{} for _ in range(big)]

    # ------------------------------------------------------------------ episodes
    def start(self, ks: Sequence[int], rngs: Sequence[np.random.Generator]) -> None:
        """New episodes in the worlds ``ks``, world ``ks[i]``'s noise seeded from ``rngs[i]``.

        The seed is a child of ``rngs[i]``'s seed sequence (``SeedSequence.spawn``): that
        generator's own stream is untouched, and each start after a seeded one gets the
        next child. The worlds' memory and knowledge are cleared; until their next
        ``observe``, ``limit`` returns their views as they are.

        Raises:
            ValueError: ``ks`` and ``rngs`` differ in length, or a world is out of range.
        """
        ks = [int(k) for k in ks]
        if len(ks) != len(rngs):
            raise ValueError(f"ks and rngs differ in length ({len(ks)} != {len(rngs)})")
        for k, rng in zip(ks, rngs, strict=True):
            if not 0 <= k < self.n_worlds:
                raise ValueError(f"world {k} out of range 0 .. {self.n_worlds - 1}")
            self.rngs[k] = _noise_generator(rng)
            self._parts_cache[k] = {}
        self.started[ks] = True
        self.observed[ks] = False
        self.sensed[ks] = False
        self.hops[ks] = self.max_hops + 1
        self.source[ks] = UNKNOWN
        self.offsets[ks] = 0.0
        self.memory[ks] = 0.0
        self.has_memory[ks] = False

    # ------------------------------------------------------------------ each step
    def observe(
        self,
        positions: np.ndarray,
        obstacle_distances: np.ndarray,
        present: np.ndarray,
        ks: Sequence[int] | np.ndarray | None = None,
    ) -> None:
        """Work out this step's knowledge in every world (or the worlds ``ks``).

        Draws each observed world's noise with its own generator (one
        ``normal(0, sigma, (n, A, 2))`` draw a step, only when ``position_noise`` > 0)
        and updates the evader memory.

        Args:
            positions: ``(N, A, 2)`` true positions [m] of every robot (env rows).
            obstacle_distances: ``(N, R, P)`` distances [m] of each robot's centre to
                each obstacle part (static, then moving), R >= n rows (the pursuers'
                first), as the env keeps them.
            present: ``(N, A)`` bool, the robots in play.
            ks: the worlds to observe (default: all); the other worlds keep their
                knowledge. The arrays above are over all N worlds either way.

        Raises:
            ValueError: an array's shape does not fit.
            RuntimeError: a world observed was never started.
        """
        big, n, a = self.n_worlds, self.n, self.n_agents
        pos = np.asarray(positions, dtype=float)
        odist = np.asarray(obstacle_distances, dtype=float)
        play = np.asarray(present, dtype=bool)
        if pos.shape != (big, a, 2) or play.shape != (big, a):
            raise ValueError(
                f"positions must be ({big}, {a}, 2) and present ({big}, {a}), "
                f"got {pos.shape} and {play.shape}"
            )
        if odist.ndim != 3 or odist.shape[0] != big or odist.shape[1] < n:
            raise ValueError(f"obstacle_distances must be ({big}, >= {n}, P), got {odist.shape}")
        if ks is None:
            worlds = self._all
        else:
            worlds = np.asarray(ks, dtype=np.int64).reshape(-1)
            pos, odist, play = pos[worlds], odist[worlds], play[worlds]
        if not self.started[worlds].all():
            raise RuntimeError("observe() of a world never started: call start() first")
        if self.noise > 0.0:  # one draw of fixed size per world and step: reproducible
            shape = (n, a, 2)
            for k in worlds.tolist():
                self.offsets[k] = self.rngs[k].normal(0.0, self.noise, size=shape)  # type: ignore[union-attr]
        x, y = pos[..., 0], pos[..., 1]  # (W, n, A) distances [m], np.hypot's bits
        dist = np.hypot(x[:, :n, None] - x[:, None, :], y[:, :n, None] - y[:, None, :])
        _know_worlds(
            worlds, dist, play, pos, self.radius, self.sensing_range, self.comm_range,
            self.max_hops, self.offsets, self.sensed, self.hops, self.source, self.memory,
            self.has_memory,
        )  # fmt: skip
        n_parts = odist.shape[2]
        if self.seen_parts.shape[2] != n_parts:
            self.seen_parts = np.ones((big, n, n_parts), dtype=bool)
        if self.limited:
            if ks is None:
                np.less_equal(odist[:, :n], self.sensing_range, out=self.seen_parts)
            else:
                self.seen_parts[worlds] = odist[:, :n] <= self.sensing_range
        self.observed[worlds] = True

    # ------------------------------------------------------------------ views
    def limit(self, k: int, view: AgentView) -> AgentView:
        """World ``k``'s ``view`` (a full view) cut to what its robot knows.

        The rows follow the view contract (module docstring); a remembered evader sits
        at its last known position [m] with zero velocity [m/s] and acceleration
        [m/s^2]; a robot known from a teammate's reading carries that reading's noise.
        An evader's view, a view of a world not observed since its start, and a view
        that would hold everything exactly are returned as they are.
        """
        if view.role != "pursuer" or not self.observed[k]:
            return view
        n = self.n
        row = self.row
        i = row[view.agent]
        src = self.source[k, i].tolist()  # small per-row loops: cheaper than numpy here
        has = self.has_memory[k, i].tolist()
        rows: list[int] = []  # view rows kept, pursuers then evaders, in the view's order
        env_rows: list[int] = []  # and their env rows
        remembered: list[int] = []  # the kept rows (indices into rows) at a memory
        for r, a in enumerate(view.agent_names):
            j = row[a]
            if src[j] != UNKNOWN:
                rows.append(r)
                env_rows.append(j)
            elif j >= n and has[j - n]:
                remembered.append(len(rows))
                rows.append(r)
                env_rows.append(j)
        seen = self.seen_parts[k, i]
        everything = len(rows) == len(view.agent_names) and not remembered and bool(seen.all())
        if everything and self.noise == 0.0:
            return view
        names = tuple(view.agent_names[r] for r in rows)
        idx = np.array(rows, dtype=np.intp)
        positions = np.array(view.positions[idx], dtype=float)
        velocities = np.array(view.velocities[idx], dtype=float)
        accelerations = np.array(view.accelerations[idx], dtype=float)
        if remembered:  # row by row: a few rows, where fancy indexing costs more
            memory = self.memory[k, i]
            for r in remembered:
                positions[r] = memory[env_rows[r] - n]
                velocities[r] = 0.0
                accelerations[r] = 0.0
        if self.noise > 0.0:  # a remembered row's source is UNKNOWN: never noisy
            offsets = self.offsets[k]
            for r, j in enumerate(env_rows):
                s = src[j]
                if s >= 0:
                    positions[r] = positions[r] + offsets[s, j]
        parts, ids, movers = self._parts(k, view, seen, len(view.obstacles))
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
        self, k: int, view: AgentView, seen: np.ndarray, n_static: int
    ) -> tuple[tuple[np.ndarray, ...], tuple[int, ...], tuple[int, ...]]:
        """The static parts seen (and their obstacle ids), and the moving obstacles' indices.

        The same subset gives the same tuple object step after step in a world's
        episode, so the caches keyed on a parts tuple (the controllers' part indices)
        stay warm.
        """
        cache = self._parts_cache[k]
        key = (view.agent, len(seen), np.packbits(seen).tobytes())
        hit = cache.get(key)
        if hit is None or hit[0] is not view.obstacles:
            static = np.flatnonzero(seen[:n_static]).tolist()
            if len(cache) > 512:
                cache.clear()
            hit = (
                view.obstacles,
                tuple(view.obstacles[j] for j in static),
                tuple(view.obstacle_ids[j] for j in static),
                tuple(np.flatnonzero(seen[n_static:]).tolist()),
            )
            cache[key] = hit
        return hit[1], hit[2], hit[3]


__all__ = [
    "EXACT",
    "UNKNOWN",
    "SensingWorlds",
    "active",
    "safe_sensing_range",
]
