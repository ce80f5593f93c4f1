"""The engine: N worlds of one configuration as arrays, the only implementation of a step.

``parallel_env`` is this engine at N = 1 (plus dict I/O, action checks and rendering),
``vector_env`` is autoreset over it at any N. It holds every world's state (positions,
velocities, accelerations, the moving obstacles' offsets, contact counts, the episode
record) and computes the dynamics command, the physics, the metrics, the rules
(``pursuit_env.rules``: capture, escape, outcome, rewards, infos), the observations,
``state()`` and the robots' views.

Physics. Each world keeps its own pymunk ``World``, the authority on contacts, and pays
for it only where a contact is possible:

* **free worlds.** At the start of a step a world is *free* when no body can touch an
  obstacle part or another body during the step: a double or triple integrator travels
  at most its speed limit times dt (both clip the speed to it), a single integrator the
  straight segment it is commanded, and a moving obstacle at most its speed times dt;
  a world is free when every body's gap to every part, and every pair's gap, stays
  above ``MARGIN`` over the step (``Worlds._test``). A free world's sub-steps are
  integrated in numpy with the float operations chipmunk performs on a body that
  touches nothing (per sub-step ``p = p + (v + v_bias) h`` with ``v_bias = 0``, then
  ``v = v * 1 + 0 * h``: damping 1, no force, no gravity; ``tests/pursuit_env/test_engine.py``
  checks the bits against ``pymunk.Space.step``).
* **slow worlds** step through their ``World``; a space that lagged behind (free steps)
  first takes the arrays' positions, time and moving obstacles (``World.sync``). A world
  that took the slow path with a possible contact stays slow for one more step even if
  the test passes (a *cool-down*): chipmunk keeps a separated pair's arbiter, with its
  accumulated impulses, for ``collision_persistence`` (3) space steps, and only a space
  that is stepped lets it expire; after one slow contact-free step of
  ``physics_substeps`` >= 3 sub-steps the cache is empty.

A world's results depend only on its own seed and commands, never on N or on the other
worlds. Scripted evaders step through their policies' ``batched`` form
(``pursuit_env.batch``) where they offer one and the scenario is static, else world by
world through ``act(view)``; scripted pursuers (``pursuer_policy``) world by world
through ``act(view)``, each on its view at the step's start, as a caller driving the env
by hand would. With several evaders (``n_evaders`` > 1,
docs/multi_evader.md) a ``(N, n + m)`` mask ``present`` says who is in play: an evader
captured or escaped leaves its world when the episode goes on.
"""

from __future__ import annotations

import copy
import functools
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pymunk
from gymnasium.utils import seeding

from pursuit_env import dynamics as dyn
from pursuit_env.batch import EvaderBatchInput, act_all
from pursuit_env.checks import check_options, check_seed
from pursuit_env.config import EnvConfig, Params, resolve
from pursuit_env.freepath import plan_step, unit_commands
from pursuit_env.geometry import EPS, EdgeSet
from pursuit_env.outcome import Outcome
from pursuit_env.physics import CONTACT_KINDS, World
from pursuit_env.rules import (
    METRIC_KEYS,
    Record,
    Rewards,
    Settled,
    Step,
    info_arrays,
    reward_terms,
    settle,
    state_vector,
)
from pursuit_env.rules.kernels import shuttle_offsets, team_metrics
from pursuit_env.sensing import SensingWorlds
from pursuit_env.sensing import active as sensing_active
from pursuit_env.start import Starts
from pursuit_env.view import (
    AgentView,
    RowEncoder,
    assemble_view,
    mask_absent,
    obs_size,
    other_order,
    read_only,
)

RESET_OPTIONS = ("positions",)
"""The keys ``reset(options=...)`` takes."""

MARGIN = 0.01
"""Extra gap [m] a free world keeps beyond every body's reach (contacts start at 0)."""

_STATIC_ROWS = ("radii", "speed_limits", "accel_limits", "jerk_limits")
"""The per-robot view fields that are constant through an episode."""


# --------------------------------------------------------------------------- evaders
def make_evader_policies(config: EnvConfig, m: int, n_worlds: int) -> list[list[Any]]:
    """Every world's scripted evader policies: ``table[k][j]`` (none: evaders are agents).

    ``config.evader_policy`` is a registered name (one new policy per world and evader)
    or a Policy object (world 0's first evader is that object, the others deep copies).
    """
    pol = config.evader_policy
    if pol is None:
        return []
    if isinstance(pol, str):
        from pursuit_env.registry import make_registered_policy

        kw = config.evader_policy_kwargs or {}
        return [[make_registered_policy(pol, **kw) for _ in range(m)] for _ in range(n_worlds)]
    if not (hasattr(pol, "act") and hasattr(pol, "reset")):
        raise ValueError(
            f"evader_policy must be None, a registered name or a Policy with "
            f"reset() and act(view), got {pol!r}"
        )
    flat = _copied(
        "evader_policy", pol, f"n_evaders={m} evaders in {n_worlds} worlds",
        lambda: [pol] + [copy.deepcopy(pol) for _ in range(m * n_worlds - 1)],
    )  # fmt: skip
    return [flat[k * m : (k + 1) * m] for k in range(n_worlds)]


def _copied(field: str, pol: Any, what: str, make: Callable[[], Any]) -> Any:
    """``make()``: the copies of policy ``pol`` it builds.

    Any failure to deep-copy is a ValueError naming ``field`` and ``what`` the copies
    were for, saying what to do instead.
    """
    try:
        return make()
    except Exception as exc:  # noqa: BLE001 - any failure to copy: say what to do
        raise ValueError(
            f"{field} {pol!r} cannot be deep-copied for {what} "
            f"({type(exc).__name__}: {exc}); pass a registered policy name instead"
        ) from None


class _Evaders:
    """Every world's scripted evaders: one policy object per world and evader.

    Each evader index j whose policy class offers ``batched`` (``pursuit_env.batch``:
    agents.evaders' Random, GP and PFP) is stepped through that batch for all worlds at
    once in a static scenario; the others ask each world's policy ``act(view)``.
    """

    def __init__(self, config: EnvConfig, n_worlds: int, params: Params) -> None:
        m, n = params.n_evaders, params.n_pursuers
        self.table = make_evader_policies(config, m, n_worlds)
        """World k's policy of evader j: ``table[k][j]``."""
        self.batches: list[Any] = []
        """Evader j's ``EvaderBatch`` over the worlds, or None (per-world ``act``)."""
        static = not params.scenario.moving_obstacles
        for j in range(m):
            pols = [row[j] for row in self.table]
            make = getattr(type(pols[0]), "batched", None)
            same = all(type(p) is type(pols[0]) for p in pols)
            ok = make is not None and static and same
            self.batches.append(make(pols, dynamics=params.dynamics[n + j]) if ok else None)
        self.kind = "batched" if all(b is not None for b in self.batches) else "generic"
        """``"batched"`` when every evader steps through its batch, else ``"generic"``."""

    def reset(self, k: int, seeds: list[int]) -> None:
        """World ``k``'s evaders start an episode (``policy.reset(seed=...)`` in evader order)."""
        for pol, seed in zip(self.table[k], seeds, strict=True):
            pol.reset(seed=seed)


# --------------------------------------------------------------------------- pursuers
def make_pursuer_policies(config: EnvConfig, n: int, n_worlds: int) -> list[list[Any]]:
    """Every world's scripted pursuer policies: ``table[k][i]`` (none: pursuers are agents).

    ``config.pursuer_policy`` (checked by ``config.check_pursuer_policy``) is a registered
    name (one new policy per world and pursuer, made with ``pursuer_policy_kwargs``), a
    Policy object (world 0's ``pursuer_0`` is that object, the others deep copies) or a
    list of ``n`` Policy objects (world 0 uses them, the other worlds deep copies). A name
    the registry cannot build (unknown, or a learned pursuer without a checkpoint) raises
    a ValueError naming ``pursuer_policy`` and the registry's reason.
    """
    pol = config.pursuer_policy
    if pol is None:
        return []
    if isinstance(pol, str):
        from pursuit_env.registry import make_registered_policy

        kw = dict(config.pursuer_policy_kwargs or {})
        try:
            return [[make_registered_policy(pol, **kw) for _ in range(n)] for _ in range(n_worlds)]
        except (ValueError, TypeError, ImportError, OSError) as exc:
            raise ValueError(
                f"pursuer_policy={pol!r} (pursuer_policy_kwargs={kw!r}) cannot be built: "
                f"{type(exc).__name__}: {exc}"
            ) from exc
    row = list(pol) if isinstance(pol, (list, tuple)) else [pol] * n
    if len(row) != n:  # pragma: no cover - resolve checks it
        raise ValueError(f"pursuer_policy needs {n} policies, got {len(row)}")

    def make() -> list[list[Any]]:
        first = (
            row
            if isinstance(pol, (list, tuple))
            else [pol, *(copy.deepcopy(pol) for _ in range(n - 1))]
        )
        return [first] + [[copy.deepcopy(p) for p in row] for _ in range(n_worlds - 1)]

    return _copied("pursuer_policy", pol, f"n_pursuers={n} pursuers in {n_worlds} worlds", make)


class _Pursuers:
    """Every world's scripted pursuers: one policy object per world and pursuer.

    Each acts on its own view (``Worlds.view``), exactly as a caller driving
    ``parallel_env`` by hand with ``policy.act(env.view(agent))`` would: world by world, or
    for a class with ``act_many`` (``pursuit_env.batch``: the learned policies) every
    world's robots in one call that gives the same commands bit for bit.
    """

    def __init__(self, config: EnvConfig, n_worlds: int, params: Params) -> None:
        self.n = params.n_pursuers
        self.table = make_pursuer_policies(config, self.n, n_worlds)
        """World k's policy of pursuer i: ``table[k][i]``."""
        self.names = [f"pursuer_{i}" for i in range(self.n)]

    def reset(self, k: int, seeds: list[int]) -> None:
        """World ``k``'s pursuers start an episode (``policy.reset(seed=...)`` in order)."""
        for pol, seed in zip(self.table[k], seeds, strict=True):
            pol.reset(seed=seed)

    def actions(self, worlds: Worlds, out: np.ndarray) -> None:
        """Write every world's pursuer commands into ``out`` ``(N, n, 2)``.

        Every policy acts, then the commands are read and checked as one array. Raises a
        ValueError naming the policy, the pursuer and the world on a command that is not
        2 finite numbers.
        """
        view, names = worlds.view, self.names
        acts = act_all(
            [pol for row in self.table for pol in row],
            [view(k, name) for k in range(len(self.table)) for name in names],
        )
        try:
            arr = np.array(acts, dtype=np.float64)
        except (TypeError, ValueError, OverflowError):
            arr = None
        if arr is None or arr.shape != (len(acts), 2) or not np.isfinite(arr).all():
            self._refuse(acts, worlds.N)
        out[:] = arr.reshape(out.shape)

    def _refuse(self, acts: list[Any], n_worlds: int) -> None:
        """Raise the ValueError of the first command in ``acts`` that is not 2 finite numbers."""
        for c, act in enumerate(acts):
            k, i = divmod(c, self.n)
            try:
                a = np.asarray(act, dtype=np.float64)
            except (TypeError, ValueError, OverflowError):
                a = None
            if a is None or a.shape != (2,) or not np.isfinite(a).all():
                where = f" in world {k}" if n_worlds > 1 else ""
                raise ValueError(
                    f"pursuer_policy {self.table[k][i]!r} of {self.names[i]}{where} returned "
                    f"{act!r}; expected 2 finite numbers"
                )
        raise ValueError(f"pursuer_policy commands could not be read: {acts!r}")  # pragma: no cover


# --------------------------------------------------------------------------- engine
class Worlds:
    """The state and step of N worlds of one configuration (see the module docstring).

    Args:
        config: the worlds' EnvConfig (validated by ``config.resolve``).
        num_envs: N >= 1.
    """

    def __init__(self, config: EnvConfig, num_envs: int) -> None:
        """Build the per-world generators, policies and pymunk slots, and the arrays."""
        p: Params = resolve(config)
        self.params = p
        self.config = p.config
        cfg = p.config
        self.starts = Starts(p)
        """The start rules (random starts, given positions)."""
        self.rngs = [seeding.np_random(None)[0] for _ in range(num_envs)]
        """Each world's generator (a PursuitEvasionEnv's ``np_random``)."""
        self.N = N = int(num_envs)
        self.n = n = p.n_pursuers
        self.m = m = p.n_evaders
        self.multi = m > 1
        """Several evaders (docs/multi_evader.md): each ends on its own and leaves."""
        self.A = A = p.n_agents
        sc = p.scenario
        self.static_parts = tuple(sc.static_parts())
        self.static_ids = self.starts.static_ids
        self.movers = tuple(sc.moving_obstacles)
        self.edges = EdgeSet(self.static_parts)
        self.PS = self.edges.n_polygons
        """Static obstacle parts; the moving obstacles follow them in the part axis."""
        self.mover_edges = [EdgeSet([mo.vertices]) for mo in self.movers]
        self.P = self.PS + len(self.movers)
        self.mover_travel = np.array([mo.speed * p.dt for mo in self.movers])
        """How far [m] each moving obstacle travels in one step, at most."""
        self.shuttles = np.array(
            [[mo.phase, mo.length, mo.speed, *mo.path] for mo in self.movers], float
        ).reshape(-1, 5)
        box = sc.spawn_box
        self.centre = np.array([(box[0] + box[2]) / 2, (box[1] + box[3]) / 2])
        self.orders = np.array([dyn.ORDER[d] for d in p.dynamics])
        self.all_single = bool((self.orders == 1).all())
        self.radius = p.radius
        self.evaders = _Evaders(cfg, N, p) if cfg.evader_policy is not None else None
        self.pursuers = _Pursuers(cfg, N, p) if cfg.pursuer_policy is not None else None
        """Every world's scripted pursuers (``pursuer_policy``), or None (agents)."""
        self.has_policy = self.evaders is not None
        self.evader_names = [f"evader_{j}" for j in range(m)]
        self.robot_names = (*(f"pursuer_{i}" for i in range(n)), *self.evader_names)
        self.agents = [] if self.pursuers is not None else [f"pursuer_{i}" for i in range(n)]
        if not self.has_policy:
            self.agents += self.evader_names
        first = n if self.pursuers is not None else 0
        self.agent_rows = slice(first, first + len(self.agents))
        """The agents' robot rows (consecutive): pursuers then evaders, or one role."""
        self.obs_rows = np.arange(first, first + len(self.agents))
        self.order = other_order(n, m)
        self.flat_order = (self.order[None] + (np.arange(N) * A)[:, None, None]).reshape(
            -1, self.order.shape[1]
        )
        self.flat_rows = (self.obs_rows[None] + (np.arange(N) * A)[:, None]).reshape(-1)
        self.obs_dim = obs_size(n, cfg.n_obstacle_obs, m)
        self.worlds: list[World | None] = [None] * N
        """Each world's pymunk World, built at its first slow step (None before)."""
        self.synced = np.zeros(N, bool)
        """Whether world k's pymunk space holds the arrays' state (no free step since)."""
        self.persistence = int(pymunk.Space().collision_persistence)
        z = np.zeros
        self.pos, self.vel, self.acc = z((N, A, 2)), z((N, A, 2)), z((N, A, 2))
        self.offsets = z((N, len(self.movers), 2))
        """``(N, M, 2)``: each moving obstacle's translation [m] at each world's time."""
        self.steps = z(N, np.int64)
        self.time = z(N)
        self.clean = np.ones(N, bool)
        self.contacts = z((N, len(CONTACT_KINDS)), np.int64)
        self.contact_log: list[list[tuple[int, int, int, int]]] = [[] for _ in range(N)]
        """Each world's contacts this episode: (step, kind index into ``CONTACT_KINDS``,
        robot a, robot b or -1 for an obstacle), ``step`` the count of steps at whose end
        the contact had begun."""
        self.n_contacts = z(N, np.int64)
        self.agent_contacts = z((N, A), np.int64)
        self.prev_agent_contacts = z((N, A), np.int64)
        self.prev_n_contacts = z(N, np.int64)
        self.odist, self.onear = z((N, A, self.P)), z((N, A, self.P, 2))
        self.present = np.ones((N, A), bool)
        """``(N, n + m)``: the robots in play (an evader that ended leaves)."""
        self.ev_dc, self.ev_de = np.full((N, m), math.inf), np.full((N, m), math.inf)
        """``(N, m)`` each evader's d_c and d_e [m]."""
        self.mrows = z((5, N))
        """``(5, N)``: each world's metrics now, in ``rules.METRIC_KEYS``' order."""
        self.all_worlds = np.arange(N, dtype=np.int64)
        self._all_present = np.ones((N, A), bool)
        self._no_contacts = np.zeros((N, A), np.int64)
        self._table: np.ndarray | None = None
        self._no_contacts.setflags(write=False)
        self.rec = Record(p, N)
        """Each world's episode record (``rules.Record``)."""
        self.rewards = Rewards(reward_terms(p))
        """The reward terms and the values they keep (``rules.Rewards``)."""
        self.terminations = sc.terminations
        self.sensing = SensingWorlds(p, N) if sensing_active(cfg) else None
        """Limited sensing (``pursuit_env.sensing``) of every world, or None (full views)."""
        self.obs_live = np.ones((N, len(self.agents)), bool)
        """``(N, agents)``: the agents whose observation rows the last step returned (the
        agents in play during it); the others' rows are zeros."""
        self.trails: list[list[np.ndarray]] | None = (
            [[] for _ in range(N)] if (cfg.render_mode) else None
        )
        """Each world's positions so far (kept only with a ``render_mode``)."""
        self._renderers: dict[int, Any] = {}
        self._encoder: RowEncoder | None = None
        self._view_template = self._template()
        self._shared: dict[Any, dict[str, Any]] = {}
        self._views: dict[tuple[int, str], AgentView] = {}
        self.free_count = 0
        """World-steps taken on the free path so far (for benchmarks and tests)."""
        self.slow_count = 0
        """World-steps taken through pymunk so far."""
        self.cool_count = 0
        """World-steps taken through pymunk only as an arbiter cool-down (see the module)."""

    # ------------------------------------------------------------------ reset
    def reset_worlds(self, ks: np.ndarray, seed: int | None, options: dict | None) -> None:
        """Start a new episode in worlds ``ks`` (world k seeded ``seed + k`` unless None).

        ``seed`` is None or an int >= 0; ``options`` keys other than ``RESET_OPTIONS`` are
        ignored with a warning (PettingZoo's API tests pass ``{"options": 1}``). A
        refused start (``ValueError``) leaves every world and generator as it was.
        """
        ks = np.asarray(ks, np.int64)
        seed = check_seed(seed)
        options = check_options(options, RESET_OPTIONS, unknown_keys="warn")
        given = None
        if "positions" in options:
            given = self.starts.check_positions(options["positions"])
        saved = [(k, self.rngs[k], self.rngs[k].bit_generator.state) for k in ks.tolist()]
        starts = []
        try:
            for k in ks.tolist():
                if seed is not None:
                    self.rngs[k] = seeding.np_random(seed + k)[0]
                rng = self.rngs[k]
                if given is not None:
                    pos = given.copy()
                else:
                    pos = self.starts.sample(rng)
                    self.starts.check_random_start(pos)
                starts.append((k, pos))
        except ValueError:
            for k, rng, state in saved:
                self.rngs[k] = rng
                rng.bit_generator.state = state
            raise
        for k, pos in starts:
            self.worlds[k] = None
            self.pos[k] = pos
        self.synced[ks] = False
        self.vel[ks] = 0.0
        self.acc[ks] = 0.0
        self.steps[ks] = 0
        self.time[ks] = 0.0
        self.clean[ks] = True
        for arr in (self.contacts, self.n_contacts, self.agent_contacts):
            arr[ks] = 0
        self._table = None
        for k in ks.tolist():
            self.contact_log[k] = []
        self.prev_agent_contacts[ks] = 0
        self.prev_n_contacts[ks] = 0
        self.present[ks] = True
        self.obs_live[ks] = True
        if self.trails is not None:
            for k, pos in starts:
                self.trails[k] = [pos.copy()]
        if self.sensing is not None:
            self.sensing.start(ks.tolist(), [self.rngs[k] for k in ks.tolist()])
        self._geometry(ks)
        self.rec.reset(ks, self.ev_de[ks], self.mrows[4, ks] != 0.0)
        self.rec.write_info(
            ks, self.mrows, self._contact_table(), self.time, self.ev_dc, self.ev_de
        )
        self.rewards.reset(self._step_data(np.zeros((self.N, self.A), np.int64)), ks)
        if self.evaders is not None:  # one seed per evader, in evader order
            for k in ks.tolist():
                rng = self.rngs[k]
                self.evaders.reset(k, [int(rng.integers(2**31)) for _ in range(self.m)])
        if self.pursuers is not None:  # one seed per pursuer, in pursuer order
            for k in ks.tolist():
                rng = self.rngs[k]
                self.pursuers.reset(k, [int(rng.integers(2**31)) for _ in range(self.n)])
        self._shared = {}
        self._views = {}

    # ------------------------------------------------------------------ geometry
    def _geometry(self, ks: np.ndarray | None = None) -> None:
        """Obstacle distances, metrics and sensing of worlds ``ks`` (None: all) now.

        The metrics are ``rules.kernels.team_metrics``: each evader in play against the
        pursuers into ``ev_dc`` / ``ev_de``, the scalars into ``mrows``.
        """
        sel = slice(None) if ks is None else ks
        worlds = self.all_worlds if ks is None else np.asarray(ks, np.int64)
        if self.movers:
            shuttle_offsets(worlds, self.time, self.shuttles, self.offsets)
        if self.P:
            pos = self.pos[sel]
            big = len(pos)
            flat = pos.reshape(-1, 2)
            if self.PS:
                d, q = self.edges.distances(flat)
                self.odist[sel, :, : self.PS] = d.reshape(big, self.A, self.PS)
                self.onear[sel, :, : self.PS] = q.reshape(big, self.A, self.PS, 2)
            for j, es in enumerate(self.mover_edges):  # a moving part at offset o: p - o
                off = self.offsets[sel, j][:, None]  # (big, 1, 2)
                d, q = es.distances((pos - off).reshape(-1, 2))
                c = self.PS + j
                self.odist[sel, :, c] = d.reshape(big, self.A)
                self.onear[sel, :, c] = q.reshape(big, self.A, 2) + off
        team_metrics(
            worlds, self.pos, self.radius, self.n, self.present, self.odist, self.ev_dc,
            self.ev_de, self.mrows, EPS,
        )  # fmt: skip
        if self.sensing is not None:
            self.sensing.observe(self.pos, self.odist, self.present, worlds)

    # ------------------------------------------------------------------ views
    def _template(self) -> dict[str, Any]:
        """The view fields that do not change in an episode (``AgentView`` field order)."""
        p = self.params
        return {
            "agent_names": self.robot_names,
            "positions": None,
            "velocities": None,
            "accelerations": None,
            "radii": read_only(p.radius),
            "speed_limits": read_only(p.speed),
            "accel_limits": read_only(p.accel),
            "jerk_limits": read_only(p.jerk),
            "obstacles": self.static_parts,
            "obstacle_ids": self.static_ids,
            "moving_obstacles": (),
            "moving_velocities": read_only(np.zeros((0, 2))),
            "capture_radius": p.capture_radius,
            "time": None,
            "dt": p.dt,
            "space_limit": p.space_limit,
            "spawn_box": p.scenario.spawn_box,
            "sensing_range": p.config.sensing_range,
            "n_obstacle_obs": p.config.n_obstacle_obs,
        }

    def _shared_fields(self, k: int) -> dict[str, Any]:
        """World ``k``'s view fields shared by every robot this step (all ``n + m`` rows)."""
        shared = self._shared.get(k)
        if shared is None:
            shared = self._view_template.copy()
            shared["positions"] = read_only(self.pos[k])
            shared["velocities"] = read_only(self.vel[k])
            shared["accelerations"] = read_only(self.acc[k])
            if self.movers:
                t = float(self.time[k])
                shared["moving_obstacles"] = tuple(
                    read_only(mo.vertices + off)
                    for mo, off in zip(self.movers, self.offsets[k], strict=True)
                )
                shared["moving_velocities"] = read_only(
                    np.array([mo.velocity(t) for mo in self.movers]).reshape(-1, 2)
                )
            shared["time"] = float(self.time[k])
            self._shared[k] = shared
        return shared

    def view(self, k: int, agent: str = "evader_0") -> AgentView:
        """World ``k``'s AgentView of robot ``agent`` now (limited by sensing, if on).

        While some evaders are out of play (several evaders) they are absent from the
        views; a robot out of play itself sees the robots in play and itself.
        """
        key = (k, agent)
        v = self._views.get(key)
        if v is not None:
            return v
        p = self.params
        role, num = agent.rsplit("_", 1)
        i = int(num) + (self.n if role == "evader" else 0)
        own = {"agent": agent, "index": i, "role": role, "dynamics": p.dynamics[i]}
        shared = self._shared_fields(k)
        if self.multi and not self.present[k].all():
            keep = self.present[k].copy()
            keep[i] = True
            rows = np.flatnonzero(keep)
            own["index"] = int(np.searchsorted(rows, i))
            cut = self._shared.get((k, *rows.tolist()))
            if cut is None:
                cut = shared.copy()
                for f in ("positions", "velocities", "accelerations", *_STATIC_ROWS):
                    cut[f] = read_only(shared[f][rows])
                cut["agent_names"] = tuple(self.robot_names[r] for r in rows.tolist())
                self._shared[(k, *rows.tolist())] = cut
            shared = cut
        v = assemble_view(own, shared)
        if self.sensing is not None:
            v = self.sensing.limit(k, v)
        self._views[key] = v
        return v

    # ------------------------------------------------------------------ evaders
    def evader_actions(self) -> np.ndarray:
        """``(N, m, 2)`` float64: each world's evader commands (zeros for those out of play).

        Every evader in play asks its own policy with its own view: through the policy's
        batch (``pursuit_env.batch``) where it has one, else world by world. Raises on a
        command that is not 2 finite numbers.
        """
        ev = self.evaders
        assert ev is not None
        p, n, m = self.params, self.n, self.m
        live = self.present[:, n:]
        out = np.zeros((self.N, m, 2))
        for j in range(m):
            e = n + j
            name = self.evader_names[j]
            batch = ev.batches[j]
            if batch is not None:
                out[:, j] = batch.commands(
                    EvaderBatchInput(
                        robot=e, positions=self.pos, present=self.present, live=live[:, j],
                        time=self.time, obstacle_distances=self.odist[:, e], n_pursuers=n,
                        speed_limit=float(p.speed[e]), radius=float(p.radius[e]), dt=p.dt,
                        spawn_centre=self.centre, view=functools.partial(self.view, agent=name),
                    )
                )  # fmt: skip
                continue
            ks = np.flatnonzero(live[:, j]).tolist()
            acts = act_all([ev.table[k][j] for k in ks], [self.view(k, name) for k in ks])
            for k, act in zip(ks, acts, strict=True):
                pol = ev.table[k][j]
                a = np.asarray(act, dtype=np.float64)
                if a.shape != (2,) or not np.isfinite(a).all():
                    where = f" in world {k}" if self.N > 1 else ""
                    raise ValueError(
                        f"evader_policy {pol!r} of {name}{where} returned {a!r}; "
                        "expected 2 finite numbers"
                    )
                out[k, j] = a
        return out

    # ------------------------------------------------------------------ step
    def step(self, u_agents: np.ndarray) -> dict[str, Any]:
        """``advance``, its arrays copied.

        Rewards ``(N, agents)`` float64, the episodes' and each agent's flags;
        ``observations`` and ``infos`` give the rest.
        """
        out = self.advance(u_agents)
        a = self.agent_rows
        return {
            "rewards": out.rewards[:, a].copy(),
            "terminated": out.terminated.copy(),
            "truncated": out.truncated.copy(),
            "agent_terminated": out.robot_terminated[:, a].copy(),
            "agent_truncated": out.robot_truncated[:, a].copy(),
        }

    def advance(self, u_agents: np.ndarray) -> Settled:
        """Advance every world by dt with the agents' commands ``u_agents`` (N, agents, 2).

        The commands are finite numbers (the callers check them); those longer than 1 go
        onto the unit disk. The scripted robots' commands (evaders or pursuers) fill the
        other rows. Returns the
        rules' ``Settled`` (views of buffers the next step overwrites). Worlds that end
        are not reset here.
        """
        p = self.params
        n = self.n
        gone = None
        if self.multi and not self.present.all():
            gone = ~self.present
        if self.has_policy:  # a fresh array the kernels may scale in place
            u = np.concatenate([u_agents, self.evader_actions()], axis=1)
        elif self.pursuers is not None:  # the pursuers decide on this step's views
            u = np.empty((self.N, self.A, 2))
            self.pursuers.actions(self, u[:, :n])
            u[:, n:] = u_agents
        else:
            u = np.array(u_agents, np.float64)
        if gone is not None:  # the rows of robots out of play are zero
            u[gone] = 0.0
        unit_commands(u)
        new_pos = self.pos.copy()
        new_vel = self.vel.copy()
        new_acc = self.acc.copy()
        present = self.present if gone is not None else self._all_present
        passed, free = self._plan(u, present, self.clean, new_pos, new_vel, new_acc)
        dt = p.dt
        k_sub = p.substeps
        old = self.pos
        if free.all():
            self.free_count += self.N
            self.synced[:] = False
        else:
            self.cool_count += int((passed & ~self.clean).sum())
            slow = np.flatnonzero(~free)
            self.synced[free] = False
            self._slow_steps(slow, u, new_pos, new_vel, new_acc, dt, k_sub, dt / k_sub)
            self.free_count += self.N - len(slow)
            self.slow_count += len(slow)
            # a slow step that passed the test (a cool-down) had no contact: the cache
            # expires
            self.clean[slow] = passed[slow] & (k_sub >= self.persistence)
        if gone is not None:  # out of the world: their bodies stay where they left
            new_pos[gone] = old[gone]
            new_vel[gone] = 0.0
            new_acc[gone] = 0.0
        self.pos, self.vel, self.acc = new_pos, new_vel, new_acc
        self.steps += 1
        self.time = self.steps * dt
        self._shared = {}
        self._views = {}
        if self.trails is not None:
            for k in range(self.N):
                self.trails[k].append(new_pos[k].copy())
        self._geometry()
        changed = self.n_contacts != self.prev_n_contacts
        if changed.any():  # someone touched something
            new_contacts = np.where(
                changed[:, None], self.agent_contacts - self.prev_agent_contacts, 0
            )
            self.prev_n_contacts = self.n_contacts.copy()
            self.prev_agent_contacts = np.where(
                changed[:, None], self.agent_contacts, self.prev_agent_contacts
            )
            self._table = None
        else:
            new_contacts = self._no_contacts
        live = self.present[:, self.agent_rows].copy()  # the agents in play during it
        out = settle(
            self._step_data(new_contacts), self.rec, self.rewards, self.mrows,
            self._contact_table(), self.terminations,
        )  # fmt: skip
        if self.multi and out.leave.any():  # they leave their world
            for k, j in zip(*np.nonzero(out.leave), strict=True):
                k, i = int(k), n + int(j)
                self.present[k, i] = False
                w = self.worlds[k]
                if w is not None:
                    w.remove(i)
        self.obs_live = live
        return out

    def _plan(
        self,
        u: np.ndarray,
        present: np.ndarray,
        clean: np.ndarray,
        new_pos: np.ndarray,
        new_vel: np.ndarray,
        new_acc: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """``freepath.plan_step`` of every world: which passed the test, which are free.

        The free worlds' new state is written into ``new_pos``, ``new_vel``, ``new_acc``.
        """
        p = self.params
        passed = np.empty(self.N, bool)
        plan_step(
            u, self.pos, self.vel, self.acc, self.odist, self.onear, present, clean,
            self.orders, p.speed, p.accel, p.jerk, self.radius, p.dt, p.substeps, self.PS,
            self.mover_travel, MARGIN, new_pos, new_vel, new_acc, passed,
        )  # fmt: skip
        return passed, passed & clean

    def _contact_table(self) -> np.ndarray:
        """``(N, K + 1)`` float64: each world's contacts so far by kind, then the total."""
        if self._table is None:
            self._table = np.concatenate([self.contacts, self.n_contacts[:, None]], axis=1)
            self._table = self._table.astype(float)
        return self._table

    def _step_data(self, new_contacts: np.ndarray) -> Step:
        """The worlds' ``rules.Step`` now (``new_contacts``: ``(N, n + m)`` begun this step)."""
        return Step(
            self.params, self.pos, self.present.copy(), self.ev_dc.copy(), self.ev_de.copy(),
            self.odist, new_contacts, self.time, self.steps, self.rec,
        )  # fmt: skip

    def _slow_steps(
        self,
        slow: np.ndarray,
        u: np.ndarray,
        new_pos: np.ndarray,
        new_vel: np.ndarray,
        new_acc: np.ndarray,
        dt: float,
        k_sub: int,
        h: float,
    ) -> None:
        """Worlds ``slow`` through their pymunk spaces (brought up to date first)."""
        p = self.params
        ws = [self._prepare(k) for k in slow.tolist()]
        if self.all_single and not self.movers:  # one loop over the worlds, arrays around it
            out = []
            for w, v in zip(ws, u[slow] * p.speed[None, :, None], strict=True):
                w.set_velocities(v)
                w.substeps_of(k_sub, h)
                out.append(w.positions())
            pos_s = np.array(out)
            new_pos[slow] = pos_s
            new_vel[slow] = (pos_s - self.pos[slow]) / dt
        else:
            for k, w in zip(slow.tolist(), ws, strict=True):
                pos, vel, acc = w.advance(
                    u[k], self.pos[k], self.vel[k], self.acc[k], self.orders, p.speed,
                    p.accel, p.jerk, dt,
                )  # fmt: skip
                new_pos[k], new_vel[k], new_acc[k] = pos, vel, acc
        self.synced[slow] = True
        seen = np.array([w.n_contacts for w in ws]) != self.n_contacts[slow]
        for i in np.flatnonzero(seen).tolist():
            k, w = int(slow[i]), ws[i]
            row = int(self.steps[k]) + 1  # the step at whose end they had begun
            self.contact_log[k].extend((row, *c) for c in w.begun)
            w.begun.clear()
            self.n_contacts[k] = w.n_contacts
            self.agent_contacts[k] = w.agent_contacts
            self.contacts[k] = [w.contacts[kind] for kind in CONTACT_KINDS]

    def _prepare(self, k: int) -> World:
        """World ``k``'s pymunk World holding the arrays' state (built at first use)."""
        w = self.worlds[k]
        if w is None:
            p = self.params
            w = World(p.radius, self.static_parts, self.movers, p.substeps, self.n)
            w.place(self.pos[k], float(self.time[k]))
            self.worlds[k] = w
            if not self.present[k].all():
                for i in np.flatnonzero(~self.present[k]).tolist():
                    w.remove(i)
        elif not self.synced[k]:
            w.sync(self.pos[k], float(self.time[k]))
            if not self.present[k].all():
                for i in np.flatnonzero(~self.present[k]).tolist():
                    w.remove(i)
        else:
            w.time = float(self.time[k])
        return w

    # ------------------------------------------------------------------ outputs
    def observations(self, ks: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Observations: agent -> ``(N, obs_dim)`` float32 (worlds ``ks`` only, if given)."""
        cfg = self.params.config
        a = len(self.agents)
        if ks is None:
            rows, order = self.flat_rows, self.flat_order
            pos, vel, acc = self.pos, self.vel, self.acc
            odist, onear = self.odist, self.onear
            m = self.N
        else:
            m = len(ks)
            rows = (self.obs_rows[None] + (np.arange(m) * self.A)[:, None]).reshape(-1)
            order = self.flat_order[: m * self.A]
            pos, vel, acc = self.pos[ks], self.vel[ks], self.acc[ks]
            odist, onear = self.odist[ks], self.onear[ks]
        if len(rows) == m * self.A:  # every robot is an agent: all rows, in order
            flat_d = odist.reshape(m * self.A, self.P)
            flat_q = onear.reshape(m * self.A, self.P, 2)
        elif m == 1:  # the agents' rows, consecutive
            flat_d, flat_q = odist[0, self.agent_rows], onear[0, self.agent_rows]
        else:
            flat_d = odist.reshape(m * self.A, self.P)[rows]
            flat_q = onear.reshape(m * self.A, self.P, 2)[rows]
        if ks is None:  # every world: one encoder, built once
            if self._encoder is None:
                self._encoder = RowEncoder(rows, order, m * self.A, cfg.n_obstacle_obs)
            encoder = self._encoder
        else:
            encoder = RowEncoder(rows, order, m * self.A, cfg.n_obstacle_obs)
        obs = encoder(
            pos.reshape(-1, 2), vel.reshape(-1, 2), acc.reshape(-1, 2), self.centre, flat_d,
            flat_q, cfg.sensing_range,
        )  # fmt: skip
        if self.multi:  # absent robots' slots zeroed, presence flags, ended agents' rows 0
            present = self.present if ks is None else self.present[ks]
            live = self.obs_live if ks is None else self.obs_live[ks]
            obs = mask_absent(obs, rows, order, present.reshape(-1))  # flat rows and order
            obs[~live.reshape(-1)] = 0.0
        obs = obs.reshape(m, a, self.obs_dim)
        self.obs_block = obs
        """The last ``observations`` call's ``(M, agents, obs_dim)`` float32 block."""
        return {name: obs[:, i] for i, name in enumerate(self.agents)}

    def infos(self) -> dict[str, np.ndarray]:
        """Infos: key -> ``(N,)`` array, every world's (``rules.infos``)."""
        return info_arrays(self.rec)

    def state(self) -> np.ndarray:
        """``(N, state_dim)`` float32: every world's ``state()`` (``rules.state_vector``)."""
        return state_vector(
            self.pos, self.vel, self.acc, self.present, self.centre, self.offsets,
            self.time / self.params.max_time, self.n,
        )  # fmt: skip

    def render(self, k: int) -> np.ndarray | None:
        """Draw world ``k`` with the config's ``render_mode``.

        An HxWx3 uint8 array (``"rgb_array"``), or a window (``"human"``: None). pygame
        is imported only here.
        """
        from pursuit_env.rendering import Renderer

        mode = self.config.render_mode
        assert mode is not None and self.trails is not None
        r = self._renderers.get(k)
        if r is None:
            r = self._renderers[k] = Renderer(self.params, mode)
        metrics: dict[str, Any] = dict(zip(METRIC_KEYS, self.mrows[:, k].tolist(), strict=True))
        metrics["encircled"] = bool(metrics["encircled"])
        frame = r.draw(
            self.pos[k],
            np.array(self.trails[k]),
            [mo.vertices + off for mo, off in zip(self.movers, self.offsets[k], strict=True)],
            float(self.time[k]),
            metrics,
            Outcome(int(self.rec.outcome[k])).label,
            self.present[k],
        )
        return frame if mode == "rgb_array" else None

    def close(self) -> None:
        """Release the renderers' windows, if any; safe to call more than once."""
        for r in self._renderers.values():
            r.close()
        self._renderers = {}
