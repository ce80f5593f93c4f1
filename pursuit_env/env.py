"""Multi-robot pursuit-evasion: a PettingZoo ParallelEnv on pymunk.

| | |
|---|---|
| Agents | ``pursuer_0 ... pursuer_{n-1}``, ``evader_0 ... evader_{m-1}`` (or pursuers
  only when ``evader_policy`` is set) |
| Action shape | ``(2,)``, ``Box(-1, 1, float32)``: command / limit (see dynamics) |
| Observation shape | ``(6 + 4 n + 3 K,)`` float32 with one evader (m = 1), see
  ``pursuit_env.view`` for m > 1 |
| World | unbounded plane, convex (and composed non-convex) obstacles, static and
  moving; pymunk resolves every body |

n pursuers and m evaders (``n_evaders``, default 1), circles of radius r_i, r_e, move
in the plane among the scenario's obstacles. The env steps the replanning period ``dt``
with fixed pymunk sub-steps. The rules below are those of one evader; with several,
each evader is captured or escapes on its own and leaves the world, and the episode ends
when none is left (docs/multi_evader.md).

## Infos
At reset and at every step, every ``infos[agent]`` holds the same numeric keys
(``INFO_KEYS``), so that array-based clients can build a fixed spec from them:
``capture_distance`` d_c, ``encirclement_distance`` d_e, ``min_obstacle_distance`` D_o,
``min_pursuer_distance`` D_p [m] (see ``pursuit_env.metrics``), ``encircled`` (0 / 1),
the contacts begun so far by pair kind, ``contacts_pursuer_obstacle``,
``contacts_pursuer_pursuer``, ``contacts_evader_obstacle``, ``contacts_pursuer_evader``,
and their total ``contacts`` (ints), ``time`` [s], ``outcome`` (an int, see
``pursuit_env.Outcome``) and ``encirclement_time`` t_e [s] (``inf`` until the evader is
first encircled: not NaN, which compares unequal to itself and so fails PettingZoo's
seed test and any replay check); ``evaders_captured``, ``evaders_escaped`` (counts),
``captured_fraction``, and per evader (``EVADER_INFO_KEYS``: ``(m,)`` float64 arrays)
``evader_capture_distance``, ``evader_encirclement_distance``, ``evader_capture_time``
(``inf`` until captured) and ``evader_encirclement_time``. Two evaders touching count in
``contacts_evader_evader`` (not a pursuer contact).

## Episode end
* captured: d_c <= r_c -> every agent terminated, ``outcome=Outcome.CAPTURED``;
* the evader's centre leaves the space limit -> terminated, ``Outcome.ESCAPED``;
* ``max_time`` reached (or ``max_cycles`` steps) -> truncated, ``Outcome.TIMEOUT``;
* only with ``end_on_contact=True`` (a training option): a pursuer's body began a
  contact (obstacle, pursuer or evader) -> terminated, ``Outcome.COLLIDED`` (it takes
  precedence over a capture in the same step: a success needs no contact at all).

## Rewards (for learning; scripted controllers ignore them)
Pursuer i at a step: ``reward_progress * (d_c(t-1) - d_c(t))``
``+ reward_capture`` on capture ``- reward_escape`` on escape (these three shared)
``- reward_collision * (contacts robot i began this step)``, and two per-pursuer terms
for learning, 0 by default: ``+ reward_own_progress * (d_i(t-1) - d_i(t))`` (its own
distance to the evader) ``- reward_clearance * max(0, 1 - gap_i / clearance_margin)``
(gap_i: its body's distance to the nearest obstacle or other pursuer's body), and a
shared one, 0 by default: ``+ reward_encirclement * (max(d_e(t-1), 0) - max(d_e(t), 0))``
(closing the hull round the evader). The evader gets the negative of the shared part,
minus its own collision penalty.

## Arguments
See ``pursuit_env.config.EnvConfig``: one documented field per keyword.

### Version History
* v0: initial release.
"""

from __future__ import annotations

import copy
import functools
import math
from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

from pursuit_env import dynamics as dyn
from pursuit_env.config import EnvConfig, Params, resolve
from pursuit_env.geometry import EdgeSet, signed_distance_to_hull
from pursuit_env.metrics import evader_metric_lists
from pursuit_env.outcome import Outcome
from pursuit_env.physics import CONTACT_KINDS, SAFE_FRACTION, World
from pursuit_env.rules import (
    EVADER_INFO_KEYS,
    INFO_KEYS,
    Record,
    Rewards,
    Step,
    outside,
    reward_terms,
    settle,
    state_vector,
    world_info,
)
from pursuit_env.scenarios.base import MAX_LENGTH
from pursuit_env.sensing import SensingState
from pursuit_env.sensing import active as sensing_active
from pursuit_env.spawn import SpawnGrid, mover_track
from pursuit_env.view import (
    AgentView,
    RowEncoder,
    assemble_view,
    obs_size,
    other_order,
    read_only,
)

FPS = 15
_STATIC_ROWS = ("radii", "speed_limits", "accel_limits", "jerk_limits")
"""The per-robot view fields that are constant through an episode."""

__all__ = ["EVADER_INFO_KEYS", "INFO_KEYS", "PursuitEvasionEnv"]


class PursuitEvasionEnv(ParallelEnv):
    """The pursuit-evasion ParallelEnv (see the module docstring)."""

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["human", "rgb_array"],
        "name": "pursuit_evasion_v0",
        "is_parallelizable": True,
        "render_fps": FPS,
    }

    def __init__(self, config: EnvConfig | None = None, **kwargs: Any) -> None:
        """Build from an EnvConfig or keyword arguments (not both)."""
        if config is None:
            config = EnvConfig.from_kwargs(**kwargs)
        elif kwargs:
            raise TypeError("pass either an EnvConfig or keyword arguments, not both")
        self.params: Params = resolve(config)
        p = self.params
        config = p.config  # validated, its numbers plain Python values
        self.config = config
        self.render_mode = config.render_mode
        n = p.n_pursuers
        ne = p.n_evaders
        self.n_pursuers = n
        self.n_evaders = ne
        self._multi = ne > 1
        self._evader_names = [f"evader_{j}" for j in range(ne)]
        self.possible_agents = [f"pursuer_{i}" for i in range(n)] + self._evader_names
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self._evader_policies = self._make_evader_policies(config, ne)
        self._evader_policy = self._evader_policies[0] if self._evader_policies else None
        if self._evader_policy is not None:
            self.possible_agents = self.possible_agents[:n]
        self.agents: list[str] = []
        self._order = other_order(n, ne)
        self._agent_rows = np.array([self._index[a] for a in self.possible_agents])
        self._obs_dim = obs_size(n, config.n_obstacle_obs, ne)
        self._obs_space = gymnasium.spaces.Box(-np.inf, np.inf, (self._obs_dim,), np.float32)
        self._act_space = gymnasium.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.observation_spaces = dict.fromkeys(self.possible_agents, self._obs_space)
        self.action_spaces = dict.fromkeys(self.possible_agents, self._act_space)
        m = len(p.scenario.moving_obstacles)
        flags = ne if self._multi else 0  # m > 1: one presence flag per evader
        self.state_space = gymnasium.spaces.Box(
            -np.inf, np.inf, (6 * (n + ne) + 2 * m + 1 + flags,), np.float32
        )
        sc = p.scenario
        self._static_parts = sc.static_parts()
        self._static_ids = tuple(k for k, o in enumerate(sc.obstacles) for _ in range(len(o.parts)))
        self._static_edges = EdgeSet(self._static_parts)
        self._moving_edges = EdgeSet([mo.vertices for mo in sc.moving_obstacles])
        self._track_edges = EdgeSet(
            [mover_track(mo.vertices, mo.path) for mo in sc.moving_obstacles]
        )
        n_parts = self._static_edges.n_polygons + self._moving_edges.n_polygons
        # the rows of the obstacle distances anything reads: the pursuers' (metrics,
        # rewards, their observations), the evaders' too when they observe or sense
        self._odist_rows = (
            n if self._evader_policy is not None and not sensing_active(config) else None
        )
        self._no_parts = (np.zeros((n + ne, 0)), np.zeros((n + ne, 0, 2))) if n_parts == 0 else None
        box = sc.spawn_box
        self._centre = np.array([(box[0] + box[2]) / 2, (box[1] + box[3]) / 2])
        self._orders = np.array([dyn.ORDER[d] for d in p.dynamics])
        # a view's fields: per agent (the first four) and per step (the rest), in the
        # AgentView field order (see view.assemble_view); None marks the per-step ones
        self._view_own = {
            a: {
                "agent": a,
                "index": i,
                "role": "evader" if i >= n else "pursuer",
                "dynamics": p.dynamics[i],
            }
            for a, i in self._index.items()
        }
        self._view_template: dict[str, Any] = {
            "agent_names": (*(f"pursuer_{j}" for j in range(n)), *self._evader_names),
            "positions": None,
            "velocities": None,
            "accelerations": None,
            "radii": read_only(p.radius),
            "speed_limits": read_only(p.speed),
            "accel_limits": read_only(p.accel),
            "jerk_limits": read_only(p.jerk),
            "obstacles": tuple(self._static_parts),
            "obstacle_ids": self._static_ids,
            "moving_obstacles": (),
            "moving_velocities": read_only(np.zeros((0, 2))),
            "capture_radius": p.capture_radius,
            "time": None,
            "dt": p.dt,
            "space_limit": p.space_limit,
            "spawn_box": sc.spawn_box,
            "sensing_range": p.config.sensing_range,
            "n_obstacle_obs": p.config.n_obstacle_obs,
        }
        self._terms = reward_terms(p)
        """The reward terms in force (``rules.reward_terms``)."""
        self._terminations = p.scenario.terminations
        self._no_contacts = np.zeros(p.n_agents, np.int64)
        self._np_random, self._seed_value = seeding.np_random(None)
        self._world: World | None = None
        self._sensing: SensingState | None = None  # limited sensing (pursuit_env.sensing)
        self._renderer: Any = None
        self._done = True

    # ------------------------------------------------------------------ spaces
    @functools.cache  # noqa: B019 - the same space object on every call (api test)
    def observation_space(self, agent: str) -> gymnasium.spaces.Box:
        """Observation space of ``agent`` (identical for every agent)."""
        return self._obs_space

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> gymnasium.spaces.Box:
        """Action space of ``agent``: the unit-normalised command (2,)."""
        return self._act_space

    # ------------------------------------------------------------------ policy
    @staticmethod
    def _make_evader_policies(config: EnvConfig, m: int) -> list[Any]:
        """One policy per evader (none when the evaders are agents)."""
        pol = config.evader_policy
        if pol is None:
            return []
        if isinstance(pol, str):
            from pursuit_env.registry import make_registered_policy

            kw = config.evader_policy_kwargs or {}
            return [make_registered_policy(pol, **kw) for _ in range(m)]
        if not (hasattr(pol, "act") and hasattr(pol, "reset")):
            raise ValueError(
                f"evader_policy must be None, a registered name or a Policy with "
                f"reset() and act(view), got {pol!r}"
            )
        try:
            return [pol] + [copy.deepcopy(pol) for _ in range(m - 1)]
        except Exception as exc:  # noqa: BLE001 - any failure to copy: say what to do
            raise ValueError(
                f"evader_policy {pol!r} cannot be deep-copied for n_evaders={m} evaders "
                f"({type(exc).__name__}: {exc}); pass a registered policy name instead"
            ) from None

    # ------------------------------------------------------------------ reset
    def reset(
        self, seed: int | None = None, options: dict | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        """Start an episode from a random collision-free configuration.

        ``options`` may hold ``positions`` (an ``(n + m, 2)`` array [m]: the pursuers,
        then the evaders) to start from a given configuration instead.
        """
        saved = (self._np_random, self._seed_value, self._np_random.bit_generator.state)
        try:  # a refused start leaves the episode and the random generator as they were
            if seed is not None:
                self._np_random, self._seed_value = seeding.np_random(seed)
            if options and "positions" in options:
                pos = self.check_positions(options["positions"])
            else:
                pos = self.sample_configuration()
                self.check_random_start(pos)
        except ValueError:
            self._np_random, self._seed_value = saved[:2]
            self._np_random.bit_generator.state = saved[2]
            raise
        p = self.params
        n, ne = p.n_pursuers, p.n_evaders
        self._world = World(
            p.radius, self._static_parts, p.scenario.moving_obstacles, p.substeps, n
        )
        self._world.place(pos, 0.0)
        n_all = p.n_agents
        self._pos = _frozen(pos)
        self._vel = _frozen(np.zeros((n_all, 2)))
        self._acc = _frozen(np.zeros((n_all, 2)))
        self._time = 0.0
        self._steps = 0
        self._done = False
        self.agents = list(self.possible_agents)
        self._view_cache: dict[Any, Any] = {}
        self._trail: list[np.ndarray] = [pos.copy()] if self.render_mode else []
        # evaders in play (rows n .. n+m-1 of _present) and each one's end so far
        self._present = np.ones(n_all, bool)
        self._all_in_play = True  # _present.all(), kept in step with it
        self._partial_rows: dict[int, tuple] = {}  # _partial_view's rows while _present holds
        self._in_play = [True] * ne  # _present[n:] as a list (the per-step bookkeeping)
        self._ev_rows = list(range(n, n_all))  # the rows of the evaders in play
        self._roster()
        self.last_terminations: list[bool] = []
        self.last_truncations: list[bool] = []
        # this one world's arrays the rules read (pursuit_env.rules), updated in place
        self._dc1 = np.full((1, ne), math.inf)  # each evader's d_c [m]
        self._de1 = np.full((1, ne), math.inf)  # and d_e [m]
        self._mrows = np.zeros((5, 1))  # rules.METRIC_KEYS' values
        self._counts = np.zeros((1, len(CONTACT_KINDS) + 1))  # contacts by kind, total
        self._t1 = np.zeros(1)  # time [s]
        self._k1 = np.zeros(1, np.int64)  # steps
        # limited sensing (pursuit_env.sensing): None with the default full views
        self._sensing = SensingState.start(p, self._np_random) if sensing_active(p.config) else None
        self._update_geometry()
        self._prev_agent_contacts = np.zeros(n_all, dtype=np.int64)
        self._prev_n_contacts = 0
        # the rules (pursuit_env.rules) over this one world
        self._rec = Record(p, 1)
        self._rec.reset(slice(None), self._de1, self._mrows[4] != 0.0)
        s = self._step_data(self._prev_agent_contacts)
        self._rec.write_info([0], self._mrows, self._counts, self._t1, self._dc1, self._de1)
        self._rewards = Rewards(self._terms)
        self._rewards.reset(s)
        for policy in self._evader_policies:  # one seed each, in evader order
            policy.reset(seed=int(self._np_random.integers(2**31)))
        obs = self._observations()
        infos = self._infos()
        if self.render_mode == "human":
            self.render()
        return obs, infos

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
        names = [f"pursuer_{i}" for i in range(p.n_pursuers)] + self._evader_names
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
                self._static_edges,
                [f"obstacle {obstacles[k].name!r}" for k in self._static_ids],
                None,
            ),
            (self._moving_edges, [f"moving obstacle {mo.name!r}" for mo in movers], movers),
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
        for j, name in enumerate(self._evader_names):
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
        for j, who in enumerate(self._evader_names):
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
        for es in (self._static_edges, self._track_edges):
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

    def sample_configuration(self, rng: np.random.Generator | None = None) -> np.ndarray:
        """Collision-free random positions in the spawn boxes, by rejection [m].

        Draws from ``rng`` (default: the env's own generator; the batched env passes
        each world's).

        The evaders first (by index), then pursuers 0..n-1: each candidate is drawn
        uniformly in its box (x, then y) and kept when it is ``r_i + spawn_clearance``
        clear of every static part and of every moving obstacle's whole track
        (``spawn.mover_track``), and ``r_i + r_j + spawn_clearance`` (plus r_c between
        a pursuer and an evader) clear of the robots placed before it: the evaders one by
        one, the pursuers through a ``spawn.SpawnGrid`` (O(1) per candidate). Up to 200
        candidates per robot, 200 attempts at the whole configuration. With ``init``
        "encircled" ("not_encircled") every evader must start inside (outside) the
        pursuers' hull.
        """
        p = self.params
        rng = self._np_random if rng is None else rng
        n, ne = p.n_pursuers, p.n_evaders
        evs = list(range(n, n + ne))
        r = p.radius
        clear = p.config.spawn_clearance
        boxes = [p.pursuer_spawn] * n + [p.evader_spawn] * ne
        # a grid cell a hair wider than the largest pursuer-pursuer distance tested, so
        # round-off in the cell index never hides a robot that is too close
        cell = (2.0 * float(r[:n].max()) + clear) * (1.0 + 1e-9) + 1e-9
        free = self.clear_of_obstacles

        for _ in range(200):
            pos = np.zeros((n + ne, 2))
            grid = SpawnGrid(cell)
            ok = True
            for i in [*evs, *range(n)]:
                b = boxes[i]
                for _ in range(200):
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
                continue
            if p.config.init != "any":
                want = p.config.init == "encircled"
                if any((signed_distance_to_hull(pos[e], pos[:n]) <= 0.0) != want for e in evs):
                    continue
            return pos
        who = "an evader" if ne == 1 else f"n_evaders={ne} evaders"
        raise ValueError(
            f"spawn box pursuer_spawn={p.pursuer_spawn}, evader_spawn={p.evader_spawn} of "
            f"scenario {p.scenario.name!r}: found no collision-free configuration of "
            f"{n} pursuers (r_i={r[:n].max()} m) and {who} (r_e={r[n]} m) with "
            f"init={p.config.init!r} in 200 attempts; use a larger box or fewer robots"
        )

    # ------------------------------------------------------------------ step
    def _check_running(self) -> None:
        if self._world is None:
            raise RuntimeError("step() called before reset(); call reset() first")
        if self._done:
            raise RuntimeError(
                "step() called on a finished episode (outcome "
                f"{self.outcome!r}); call reset() first"
            )

    def _gather_actions(self, actions: dict[str, Any]) -> np.ndarray:
        """Validated ``(N, 2)`` unit-disk commands; raises before touching state.

        Commands longer than 1 are scaled onto the unit disk, finite ones of any size
        included (they are divided by their largest component first, so the norm does
        not overflow); NaN and inf are refused.
        """
        self._check_running()
        if not isinstance(actions, dict):
            raise ValueError(f"actions must be a dict agent -> action, got {type(actions)}")
        live = self.agents
        if actions.keys() != self._live_set:
            missing = [a for a in live if a not in actions]
            extra = [a for a in actions if a not in live]
            raise ValueError(
                f"actions must have exactly the live agents {live}; "
                f"missing {missing}, unknown or extra {extra}"
            )
        for a in live:  # arrays of numbers pass at once; anything else is checked
            x = actions[a]
            if type(x) is not np.ndarray or x.dtype.kind not in "fiu":
                self.check_action(a, x)
        try:
            u = np.array([actions[a] for a in live])
        except (TypeError, ValueError, OverflowError):
            u = None
        if u is None or u.shape != (len(live), 2) or u.dtype.kind not in "fiu":
            self._diagnose(actions)  # not numbers (strings and bools included), or misshapen
        return self._commands(u, actions)

    def _commands(self, u: np.ndarray, actions: dict[str, Any] | None) -> np.ndarray:
        """``u`` (live agents, 2) numbers as ``(n + m, 2)`` unit-disk commands.

        The env-driven evaders' commands are appended; with several evaders, the rows of
        robots no longer in play are zero. ``actions`` (the caller's dict, for naming a
        bad one) is None from ``step_arrays``: the rows of ``u`` are then the agents'
        actions.
        """
        u = u.astype(np.float64, copy=False)
        # one plain-Python pass: inside the unit disk? And is every x^2 + y^2 finite (then
        # every number is finite, and no |u| can overflow np.hypot)?
        long = wide = False
        for x, y in u.tolist():
            s = x * x + y * y
            if not s <= 1.0:  # also true for NaN and inf
                long = True
                if not s < math.inf:
                    wide = True
        if wide and not np.isfinite(u).all():
            self._diagnose(dict(zip(self.agents, u, strict=True)) if actions is None else actions)
        if self._multi:
            u, long = self._multi_commands(u, long)
        elif self._evader_policy is not None:
            a = np.asarray(self._evader_policy.act(self.view("evader_0")), dtype=np.float64)
            xy = a.tolist() if a.shape == (2,) else None
            if xy is None or not (math.isfinite(xy[0]) and math.isfinite(xy[1])):
                raise ValueError(
                    f"evader_policy {self._evader_policy!r} returned {a!r}; "
                    "expected 2 finite numbers"
                )
            u = np.vstack([u, a])
            long = long or not xy[0] ** 2 + xy[1] ** 2 <= 1.0
        if long:  # commands longer than 1 go onto the unit disk
            if not wide:  # |u| < 1.4e154: np.hypot does not overflow
                norm = np.hypot(u[:, 0], u[:, 1])
            else:
                with np.errstate(over="ignore"):
                    norm = np.hypot(u[:, 0], u[:, 1])
                huge = ~np.isfinite(norm)  # finite but huge: hypot overflowed
                if huge.any():  # those rows divided by their largest component first
                    u = u.copy()
                    u[huge] /= np.abs(u[huge]).max(axis=1)[:, None]
                    norm[huge] = np.hypot(u[huge, 0], u[huge, 1])
            u = u / np.maximum(norm, 1.0)[:, None]
        return u

    def _multi_commands(self, u: np.ndarray, long: bool) -> tuple[np.ndarray, bool]:
        """Several evaders: the live agents' rows ``u`` spread to all ``n + m`` rows."""
        n = self.n_pursuers
        if self._evader_policies:
            full = np.zeros((self.params.n_agents, 2))
            full[:n] = u
            for j, policy in enumerate(self._evader_policies):
                if not self._in_play[j]:
                    continue
                a = np.asarray(policy.act(self.view(self._evader_names[j])), dtype=np.float64)
                xy = a.tolist() if a.shape == (2,) else None
                if xy is None or not (math.isfinite(xy[0]) and math.isfinite(xy[1])):
                    raise ValueError(
                        f"evader_policy {policy!r} of evader_{j} returned {a!r}; "
                        "expected 2 finite numbers"
                    )
                full[n + j] = a
                long = long or not xy[0] ** 2 + xy[1] ** 2 <= 1.0
            return full, long
        if len(u) == self.params.n_agents:
            return u, long
        full = np.zeros((self.params.n_agents, 2))
        full[self._live_rows] = u
        return full, long

    def check_action(self, agent: str, action: Any) -> None:
        """Raise a ValueError naming ``agent`` unless ``action`` is 2 finite numbers.

        Commands longer than 1 are fine (``step`` scales them onto the unit disk).
        The AEC form calls this at each agent's turn, before buffering the action.
        """
        try:
            v = np.asarray(action)
        except (TypeError, ValueError, OverflowError):
            v = None
        if v is None or v.dtype.kind not in "fiu" or isinstance(action, (str, bytes)):
            raise ValueError(f"action of {agent} must be 2 numbers (int or float), got {action!r}")
        if v.shape != (2,):
            raise ValueError(
                f"action of {agent} must have shape (2,), got shape {v.shape}: {action!r}"
            )
        if not np.isfinite(v).all():
            raise ValueError(f"action of {agent} must be finite, got {v.tolist()}")

    def _diagnose(self, actions: dict[str, Any]) -> None:
        """Raise a ValueError naming the first agent whose action is malformed."""
        for a in self.agents:
            self.check_action(a, actions[a])
        raise ValueError(f"actions could not be read as numbers: {actions!r}")  # pragma: no cover

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """Advance one replanning step dt; see the module docstring for the returns."""
        u = self._gather_actions(actions)
        live = self.agents
        obs, rewards, terminated, truncated = self._advance(u)
        info = self._info()
        if self._multi:
            terms = dict(zip(live, self.last_terminations, strict=True))
            truncs = dict(zip(live, self.last_truncations, strict=True))
        else:
            terms, truncs = dict.fromkeys(live, terminated), dict.fromkeys(live, truncated)
        out = (
            dict(zip(live, obs, strict=True)),
            dict(zip(live, rewards, strict=True)),
            terms,
            truncs,
            {a: dict(info) for a in live},
        )
        self._end_step(terminated or truncated)
        return out

    def step_arrays(self, actions: np.ndarray) -> tuple[np.ndarray, list[float], bool, bool, dict]:
        """``step`` on arrays, for batching: the same step, without the per-agent dicts.

        ``actions``: ``(len(agents), 2)`` numbers, one row per live agent in ``agents``
        order (bad input raises as in ``step``). Returns the observations
        ``(len(agents), obs_dim)`` float32 (rows in the same order), the rewards (a list,
        same order), terminated, truncated (the episode's), and the infos (one dict: every
        agent's infos are this dict). With several evaders an evader's agent can end
        before the episode does: ``last_terminations`` and ``last_truncations`` then hold
        each agent's flags (same order).
        """
        self._check_running()
        live = self.agents
        u = np.asarray(actions)
        if u.shape != (len(live), 2) or u.dtype.kind not in "fiu":
            raise ValueError(
                f"actions must be a ({len(live)}, 2) array of numbers (one row per agent "
                f"in {live}), got {u.dtype} of shape {u.shape}"
            )
        u = self._commands(u, None)
        obs, rewards, terminated, truncated = self._advance(u)
        info = self._info()
        self._end_step(terminated or truncated)
        return obs, rewards, terminated, truncated, info

    def _advance(self, u: np.ndarray) -> tuple[np.ndarray, list[float], bool, bool]:
        """Step the world with commands ``u``: observation rows, rewards, flags.

        The physics and the metrics of this world, then the rules (``rules.settle``):
        each evader in play at the step's start is captured or escapes on its own; the
        episode ends when none is left in play, else at the time limit; evaders that
        ended leave the world when the episode goes on (docs/multi_evader.md).
        """
        p = self.params
        w = self._world
        assert w is not None
        n, dt = p.n_pursuers, p.dt
        pos, vel, acc = w.advance(
            u, self._pos, self._vel, self._acc, self._orders, p.speed, p.accel, p.jerk, dt
        )
        if not self._all_in_play:  # out of the world: their bodies stay where they left
            vel, acc = vel.copy(), acc.copy()
            for j, here in enumerate(self._in_play):
                if not here:
                    pos[n + j], vel[n + j], acc[n + j] = self._pos[n + j], 0.0, 0.0
        self._pos, self._vel, self._acc = _frozen(pos), _frozen(vel), _frozen(acc)
        self._steps += 1
        self._time = self._steps * dt
        self._t1[0] = self._time
        self._k1[0] = self._steps
        self._view_cache = {}
        if self.render_mode:
            self._trail.append(pos.copy())
        self._update_geometry()
        new_contacts = self._no_contacts
        if w.n_contacts != self._prev_n_contacts:  # someone touched something
            self._prev_n_contacts = w.n_contacts
            new_contacts = w.agent_contacts - self._prev_agent_contacts
            self._prev_agent_contacts = w.agent_contacts.copy()
            self._counts[0] = [*w.contacts.values(), w.n_contacts]  # CONTACT_KINDS order
        s = self._step_data(new_contacts)
        out = settle(
            s, self._rec, self._rewards, self._mrows, self._counts, self._terminations,
        )  # fmt: skip
        rows = self._live_sel  # a slice when it can be: a view, not a copy
        rewards = out.rewards[0, rows].tolist()
        terminated = bool(out.terminated[0])
        truncated = bool(out.truncated[0])
        self.last_terminations = out.robot_terminated[0, rows].tolist()
        self.last_truncations = out.robot_truncated[0, rows].tolist()
        if s.ended and out.leave.any():
            for j in np.flatnonzero(out.leave[0]).tolist():
                self._present[n + j] = False
                self._in_play[j] = False
                self._all_in_play = False
                self._partial_rows = {}
                w.remove(n + j)
            self._ev_rows = [n + j for j in range(p.n_evaders) if self._in_play[j]]
            self._encoder = None  # the observations' absent robots change with _present
            self._left = True  # _end_step updates the agents
            self._view_cache = {}
        return self._observation_rows(), rewards, terminated, truncated

    def _step_data(self, new_contacts: np.ndarray) -> Step:
        """This world's ``rules.Step`` now (``new_contacts``: ``(n + m,)`` begun this step)."""
        return Step(
            self.params, self._pos[None], self._present[None], self._dc1, self._de1,
            self._odist[None], new_contacts[None], self._t1, self._k1, self._rec,
        )  # fmt: skip

    def _end_step(self, ended: bool) -> None:
        if ended:
            self._done = True
            self.agents = []
        elif self._left:  # evaders whose agent ended this step
            self.agents = [a for a in self.agents if self._present[self._index[a]]]
            self._roster()
        if self.render_mode == "human":
            self.render()

    def _roster(self) -> None:
        """The constants of the live agents' rows, until the next evader leaves.

        ``_live_set``, ``_live_rows`` (their rows of the state arrays), ``_live_sel``
        (the same rows as a slice when they are consecutive: indexing with it gives a
        view, not a copy), ``_agent_slots`` (each agent's evader index, -1 for a
        pursuer) and their observations' ``_encoder`` (built when first needed).
        """
        n = self.n_pursuers
        idx = [self._index[a] for a in self.agents]
        self._live_set = set(self.agents)
        self._live_rows = np.array(idx)
        first = idx[0] if idx else 0
        consecutive = idx == list(range(first, first + len(idx)))
        self._live_sel = slice(first, first + len(idx)) if consecutive else self._live_rows
        self._agent_slots = [i - n if i >= n else -1 for i in idx]
        self._encoder: RowEncoder | None = None
        self._left = False

    def _obstacle_distances(self) -> tuple[np.ndarray, np.ndarray]:
        """Distances ``(N, P)`` [m] and nearest points ``(N, P, 2)`` to every part.

        Only the pursuers' ``n`` rows when nothing reads the evaders' (``_odist_rows``:
        the evaders are driven by the env and views are not limited); each row is that
        robot's alone (the same numbers either way).
        """
        if self._no_parts is not None:
            return self._no_parts
        pts = self._pos[: self._odist_rows]
        d, q = self._static_edges.distances(pts)
        if self._moving_edges.n_polygons:
            assert self._world is not None
            offsets = self._world.mover_offsets()
            md, mq = self._moving_edges.shifted(offsets).distances(pts)
            d = np.concatenate([d, md], axis=1)
            q = np.concatenate([q, mq], axis=1)
        return d, q

    def _update_geometry(self) -> None:
        self._odist, self._onear = self._obstacle_distances()
        if self._sensing is not None:  # limited sensing: what each pursuer knows now
            self._sensing.observe(self._pos, self._odist, np.flatnonzero(self._present))
        # each evader in play measured against the pursuers (the compiled kernel: the same
        # numbers as metrics.step_metrics); evaders out of play keep the values they left with
        n = self.n_pursuers
        rows = self._ev_rows
        self._metrics, dc, de = evader_metric_lists(
            self._pos, self.params.radius, n, rows, self._odist[:n]
        )
        if self._all_in_play:
            self._dc1[0] = dc
            self._de1[0] = de
        else:
            for k, e in enumerate(rows):
                self._dc1[0, e - n] = dc[k]
                self._de1[0, e - n] = de[k]
        m = self._metrics
        self._mrows[:, 0] = (
            m["capture_distance"], m["encirclement_distance"], m["min_obstacle_distance"],
            m["min_pursuer_distance"], m["encircled"],
        )  # fmt: skip

    def _observations(self) -> dict[str, np.ndarray]:
        return dict(zip(self.agents, self._observation_rows(), strict=True)) if self.agents else {}

    def _observation_rows(self) -> np.ndarray:
        cfg = self.params.config
        encoder = self._encoder
        if encoder is None:  # the live rows' (and m > 1: absent robots'), until one leaves
            encoder = self._encoder = RowEncoder(
                self._live_rows, self._order, self.params.n_agents, cfg.n_obstacle_obs,
                self._present if self._multi else None,
            )  # fmt: skip
        sel = self._live_sel  # the live rows, as a slice when it can be
        # encode_rows of the live rows (m > 1: and mask_absent of them)
        return encoder(
            self._pos, self._vel, self._acc, self._centre, self._odist[sel], self._onear[sel],
            cfg.sensing_range,
        )  # fmt: skip

    def _infos(self) -> dict[str, dict]:
        info = self._info()
        return {a: dict(info) for a in self.agents}

    def _info(self) -> dict[str, Any]:
        """This step's info dict (``rules.world_info`` of this one world)."""
        return world_info(self._rec)

    # ------------------------------------------------------------------ views
    def robot_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The true ``(n + m, 2)`` positions [m], velocities [m/s], accelerations [m/s^2].

        Every robot of the env, pursuers then evaders, whatever any robot knows (views
        may be limited, ``limited_views``); an evader out of play keeps the position it
        left at, at rest. Fresh arrays.
        """
        if self._world is None:
            raise RuntimeError("call reset() before robot_state()")
        pos, vel, acc = self._pos.copy(), self._vel.copy(), self._acc.copy()
        gone = ~self._present
        if gone.any():
            vel[gone] = 0.0
            acc[gone] = 0.0
        return pos, vel, acc

    def view(self, agent: str) -> AgentView:
        """The frozen AgentView of ``agent`` at the current step."""
        if agent not in self._index:
            raise ValueError(f"unknown agent {agent!r}; agents are {list(self._index)}")
        if self._world is None:
            raise RuntimeError("call reset() before view()")
        cached = self._view_cache.get(agent)
        if cached is not None:
            return cached
        if self._multi and not self._all_in_play:
            return self._partial_view(agent)
        shared = self._shared_fields()  # the step's arrays, built once, shared by every view
        v = assemble_view(self._view_own[agent], shared)
        if self._sensing is not None:  # limited sensing: cut to what the robot knows
            v = self._sensing.limit(v)
        self._view_cache[agent] = v
        return v

    def _partial_view(self, agent: str) -> AgentView:
        """The view of ``agent`` while some evaders are out of play (they are absent).

        A robot out of play itself (an evader whose agent ended) sees the robots in play
        and itself. The robots in play share one set of arrays per step.
        """
        i = self._index[agent]
        cut = self._partial_rows.get(i)
        if cut is None:  # the rows of this robot's views, until the next robot leaves
            keep = self._present
            if not keep[i]:
                keep = keep.copy()
                keep[i] = True
            rows = np.flatnonzero(keep)
            key = ("rows", *rows.tolist())
            full = self._view_template  # the per-robot limits do not change in an episode
            static = {f: read_only(full[f][rows]) for f in _STATIC_ROWS}
            names = tuple(full["agent_names"][r] for r in rows.tolist())
            own = dict(self._view_own[agent])  # assemble_view copies it into each view
            own["index"] = int(np.searchsorted(rows, i))
            cut = (rows, key, static, names, own)
            self._partial_rows[i] = cut
        rows, key, static, names, own = cut
        shared = self._view_cache.get(key)
        if shared is None:
            full = self._shared_fields()
            shared = full.copy()
            for field in ("positions", "velocities", "accelerations"):
                shared[field] = _rows_read_only(full[field], rows)
            shared.update(static)
            shared["agent_names"] = names
            self._view_cache[key] = shared
        v = assemble_view(own, shared)
        if self._sensing is not None:  # limited sensing: cut to what the robot knows
            v = self._sensing.limit(v)
        self._view_cache[agent] = v
        return v

    def _shared_fields(self) -> dict[str, Any]:
        """The step's view fields shared by every robot, over all ``n + m`` rows."""
        shared = self._view_cache.get("")
        if shared is None:
            assert self._world is not None
            shared = self._view_template.copy()
            # the env's own state arrays: read-only, and replaced (never written) by step()
            shared["positions"] = _shareable(self._pos)
            shared["velocities"] = _shareable(self._vel)
            shared["accelerations"] = _shareable(self._acc)
            movers = self.params.scenario.moving_obstacles
            if movers:
                offs = self._world.mover_offsets()
                shared["moving_obstacles"] = tuple(
                    read_only(mo.vertices + off) for mo, off in zip(movers, offs, strict=True)
                )
                shared["moving_velocities"] = read_only(
                    np.array([mo.velocity(self._world.time) for mo in movers]).reshape(-1, 2)
                )
            shared["time"] = self._time
            self._view_cache[""] = shared
        return shared

    def state(self) -> np.ndarray:
        """Global state for centralised critics (float32 vector).

        Every robot's position relative to the spawn box centre [m], velocity [m/s] and
        acceleration [m/s^2], the moving obstacles' offsets [m] and time / max_time.
        With several evaders, the rows of robots out of play are zeros and one presence
        flag per evader (1.0 in play) follows.
        """
        if self._world is None:
            raise RuntimeError("call reset() before state()")
        return state_vector(
            self._pos[None], self._vel[None], self._acc[None], self._present[None],
            self._centre, self._world.mover_offsets()[None],
            np.array([self._time / self.params.max_time]), self.n_pursuers,
        )[0]  # fmt: skip

    @property
    def reward_terms(self) -> tuple[Any, ...]:
        """The reward terms in force (``pursuit_env.rules``), in the order they are summed."""
        return self._terms

    @property
    def outcome(self) -> str:
        """The episode's outcome so far: running, captured, escaped, timeout (or collided)."""
        return Outcome(int(self._rec.outcome[0])).label

    @property
    def np_random(self) -> np.random.Generator:
        """The env's random generator (seeded by ``reset(seed=...)``)."""
        return self._np_random

    # ------------------------------------------------------------------ render
    def render(self, mode: str | None = None) -> np.ndarray | None:
        """Draw the scene: an HxWx3 uint8 array (rgb_array) or a window (human).

        The mode is the env's ``render_mode``; a ``mode`` argument (as RLlib passes)
        is accepted and ignored.
        """
        del mode
        if self.render_mode is None:
            gymnasium.logger.warn(
                "You are calling render method without specifying any render mode."
            )
            return None
        if self._world is None:
            raise RuntimeError("call reset() before render()")
        if self._renderer is None:
            from pursuit_env.rendering import Renderer

            self._renderer = Renderer(self.params, self.render_mode)
        frame = self._renderer.draw(
            self._pos,
            np.array(self._trail),
            [
                mo.vertices + off
                for mo, off in zip(
                    self.params.scenario.moving_obstacles, self._world.mover_offsets(), strict=True
                )
            ],
            self._time,
            self._metrics,
            self.outcome,
            self._present,
        )
        return frame if self.render_mode == "rgb_array" else None

    def close(self) -> None:
        """Release the window, if any; safe to call more than once."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def _frozen(a: np.ndarray) -> np.ndarray:
    """``a`` itself, made read-only: views share the env's state arrays without copies.

    The env replaces ``_pos``, ``_vel`` and ``_acc`` every step and never writes into
    them, so a view keeps the values of its step.
    """
    a.setflags(write=False)
    return a


def _rows_read_only(a: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """``read_only(a[rows])`` of a float array, without its second copy."""
    out = a[rows]  # a new array: integer indexing copies
    if out.dtype != np.float64:
        return read_only(out)
    out.setflags(write=False)
    return out


def _shareable(a: np.ndarray) -> np.ndarray:
    """``a`` when it is read-only (the env's state), else a read-only copy.

    A copied or unpickled env holds writable copies of its state arrays; those are not
    handed out.
    """
    return read_only(a) if a.flags.writeable else a
