"""The batched engine behind ``vector_env``'s default (``backend="fast"``) path.

N worlds of one static scenario are held as arrays (positions, velocities, metrics,
contact counts, ...). Each world keeps its own pymunk ``World``, the authority on
contacts, but pays for it only where a contact is possible:

* **free worlds.** At the start of a step a world is *free* when no body can touch an
  obstacle part or another body during the step: a double or triple integrator travels
  at most its speed limit times dt (both clip the speed to it), a single integrator the
  straight segment it is commanded (see ``_test``), and a world is free when every
  body's gap to every part, and every pair's gap, stays above ``MARGIN`` over the
  step. A free world's sub-steps are integrated in numpy
  with the float operations chipmunk performs on a body that touches nothing (per
  sub-step ``p = p + (v + v_bias) h`` with ``v_bias = 0``, then ``v = v * 1 + 0 * h``:
  damping 1, no force, no gravity; ``tests/test_vector_fast.py`` checks the bits against
  ``pymunk.Space.step``). Its pymunk bodies are written back (``Body.position``) only
  when it next takes the slow path.
* **slow worlds** step through their ``World`` exactly as the single env does. A world
  that took the slow path with a possible contact stays slow for one more step even
  if the test passes (a *cool-down*): chipmunk keeps a separated pair's arbiter, with
  its accumulated impulses, for ``collision_persistence`` (3) space steps, and only a
  space that is stepped lets it expire; after one slow contact-free step of
  ``physics_substeps`` >= 3 sub-steps the cache is empty, as in the single env.

Observations (``view.encode_rows`` over all worlds' rows at once) and metrics are then
computed for all worlds in numpy, captures, escapes, outcomes, rewards and infos by
``pursuit_env.rules`` (the single env's own code), and the scripted evaders Random, GP
and PFP step through their policies' ``batched`` form (``pursuit_env.batch``; each
world's Random evader keeps drawing from its own generator). The results are the single
env's bit for bit
(the same float operations: ``py_hypot`` is CPython's ``math.hypot``, the hull
distance takes the same edges in the same direction); a world whose hull or evader
cell is not the generic case takes the single env's own code for that item.

With several evaders (``n_evaders`` > 1, docs/multi_evader.md) a ``(N, n + m)`` mask
``present`` says who is in play: an evader captured or escaped leaves its world when the
episode goes on (its pymunk body is removed at once when the world's space is current,
else at the same point of the replay that brings the space up to date; ``left_at`` keeps
the step), robots out of play are left out of the no-contact and risk tests, and the
per-evader metrics, outcomes, rewards, infos, masked observations, state and partial
views are the single env's, bit for bit.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
import pymunk
from gymnasium.utils import seeding

from pursuit_env import dynamics as dyn
from pursuit_env.batch import EvaderBatchInput
from pursuit_env.config import EnvConfig, Params, resolve
from pursuit_env.env import PursuitEvasionEnv
from pursuit_env.geometry import EdgeSet
from pursuit_env.metrics import step_metrics_batch
from pursuit_env.physics import CONTACT_KINDS, World
from pursuit_env.rules import (
    Record,
    Rewards,
    Step,
    info_arrays,
    metric_rows,
    reward_terms,
    settle,
    state_vector,
)
from pursuit_env.sensing import active as sensing_active
from pursuit_env.view import (
    AgentView,
    encode_rows,
    mask_absent,
    obs_size,
    other_order,
    read_only,
)

MARGIN = 0.01
"""Extra gap [m] a free world keeps beyond every body's reach (contacts start at 0)."""

CATCH_UP = 8
"""A lagging space still equal to the single env's replays up to this many skipped
steps at its next pymunk step (longer lags are replayed only when a contact with two
shapes is possible)."""


# --------------------------------------------------------------------------- primitives
def free_substeps(pos: np.ndarray, vel: np.ndarray, h: float, k: int) -> np.ndarray:
    """Positions [m] after ``k`` contact-free chipmunk sub-steps of ``h`` s at ``vel`` [m/s].

    Per sub-step chipmunk moves a body by ``(v + v_bias) h`` with ``v_bias = 0``; its
    velocity is then ``v * 1 + 0 * h`` (damping 1, no force): both as here, bit for bit.
    """
    v = vel + 0.0
    p = pos
    for _ in range(k):
        p = p + v * h
    return p


@functools.cache
def _pairs(m: int) -> tuple[np.ndarray, np.ndarray]:
    """``np.triu_indices(m, 1)``, kept."""
    return np.triu_indices(m, 1)


# --------------------------------------------------------------------------- resets
# --------------------------------------------------------------------------- evaders
class _Evaders:
    """Every world's scripted evaders: one policy object per world and evader.

    Each evader index j whose policy class offers ``batched`` (``pursuit_env.batch``:
    agents.evaders' Random, GP and PFP) is stepped through that batch for all worlds at
    once; the others ask each world's policy ``act(view)``.
    """

    def __init__(self, name: str, kwargs: dict, n_worlds: int, params: Params) -> None:
        from pursuit_env.registry import make_registered_policy

        m, n = params.n_evaders, params.n_pursuers
        self.table = [
            [make_registered_policy(name, **kwargs) for _ in range(m)] for _ in range(n_worlds)
        ]
        """World k's policy of evader j: ``table[k][j]`` (one instance per evader)."""
        self.batches: list[Any] = []
        """Evader j's ``EvaderBatch`` over the worlds, or None (per-world ``act``)."""
        for j in range(m):
            pols = [row[j] for row in self.table]
            make = getattr(type(pols[0]), "batched", None)
            self.batches.append(make(pols, dynamics=params.dynamics[n + j]) if make else None)
        self.kind = "batched" if all(b is not None for b in self.batches) else "generic"
        """``"batched"`` when every evader steps through its batch, else ``"generic"``."""

    def reset(self, k: int, seeds: list[int]) -> None:
        """World ``k``'s evaders start an episode (``policy.reset(seed=...)`` in evader order)."""
        for pol, seed in zip(self.table[k], seeds, strict=True):
            pol.reset(seed=seed)


# --------------------------------------------------------------------------- engine
class BatchedWorlds:
    """The state and batched step of N worlds of one static scenario (see the module).

    Args:
        config: the worlds' EnvConfig (static scenario, no render mode, evader policy
            None or a registered name).
        num_envs: N.
    """

    def __init__(self, config: EnvConfig, num_envs: int) -> None:
        """Build the per-world generators and policies, and the arrays."""
        self.config = config
        p: Params = resolve(config)
        self.rules = PursuitEvasionEnv(config)
        """A world never stepped: the single env's own start rules (``check_positions``,
        ``sample_configuration``), so both draw the same starts from the same seeds."""
        self.rngs = [seeding.np_random(None)[0] for _ in range(num_envs)]
        """Each world's generator, as a PursuitEvasionEnv's ``np_random``."""
        self.params = p
        self.N = num_envs
        self.n = p.n_pursuers
        self.m = p.n_evaders
        self.multi = self.m > 1
        """Several evaders (docs/multi_evader.md): each ends on its own and leaves."""
        self.A = p.n_agents
        sc = p.scenario
        if sc.moving_obstacles:
            raise ValueError("the batched engine takes static scenarios only")
        if sensing_active(p.config):  # limited sensing (pursuit_env.sensing): the loop only
            raise ValueError(
                "the batched engine does not model limited_views or position_noise "
                "(pursuit_env.sensing); use vector_env(..., backend='loop')"
            )
        self.static_parts = tuple(sc.static_parts())
        self.static_ids = tuple(k for k, o in enumerate(sc.obstacles) for _ in range(len(o.parts)))
        self._ro_radius, self._ro_speed = read_only(p.radius), read_only(p.speed)
        self._ro_accel, self._ro_jerk = read_only(p.accel), read_only(p.jerk)
        self.edges = EdgeSet(self.static_parts)
        self.P = self.edges.n_polygons
        box = sc.spawn_box
        self.centre = np.array([(box[0] + box[2]) / 2, (box[1] + box[3]) / 2])
        self.orders = np.array([dyn.ORDER[d] for d in p.dynamics])
        self.all_single = bool((self.orders == 1).all())
        self.radius = p.radius
        cfg = config
        self.has_policy = cfg.evader_policy is not None
        self.evaders = (
            _Evaders(cfg.evader_policy, cfg.evader_policy_kwargs or {}, num_envs, p)
            if self.has_policy
            else None
        )
        self.evader_names = [f"evader_{j}" for j in range(self.m)]
        self.agents = [f"pursuer_{i}" for i in range(self.n)]
        if not self.has_policy:
            self.agents += self.evader_names
        self.obs_rows = np.arange(len(self.agents))
        order = other_order(self.n, self.m)
        self.order = order
        self.flat_order = (order[None] + (np.arange(num_envs) * self.A)[:, None, None]).reshape(
            -1, order.shape[1]
        )
        self.flat_rows = (self.obs_rows[None] + (np.arange(num_envs) * self.A)[:, None]).reshape(-1)
        self.obs_dim = obs_size(self.n, cfg.n_obstacle_obs, self.m)
        self.worlds: list[World | None] = [None] * num_envs
        """Each world's pymunk World, built at its first pymunk step (None before)."""
        self.persistence = int(pymunk.Space().collision_persistence)
        z = np.zeros
        n_all, N = self.A, num_envs
        self.pos, self.vel, self.acc = z((N, n_all, 2)), z((N, n_all, 2)), z((N, n_all, 2))
        self.steps = z(N, np.int64)
        self.time = z(N)
        self.clean = np.ones(N, bool)
        self.exact = np.ones(N, bool)
        self.pm_steps = z(N, np.int64)
        self.lag_vel, self.lag_acc = z((N, n_all, 2)), z((N, n_all, 2))
        self.start_pos = z((N, n_all, 2))
        self.history = z((N, 16, n_all, 2))
        self.contacts = z((N, len(CONTACT_KINDS)), np.int64)
        self.n_contacts = z(N, np.int64)
        self.agent_contacts = z((N, n_all), np.int64)
        self.prev_agent_contacts = z((N, n_all), np.int64)
        self.prev_n_contacts = z(N, np.int64)
        self.odist, self.onear = z((N, n_all, self.P)), z((N, n_all, self.P, 2))
        # several evaders (docs/multi_evader.md): who is in play and each evader's record
        m = self.m
        self.present = np.ones((N, n_all), bool)
        """``(N, n + m)``: the robots in play (an evader that ended leaves)."""
        self.left_at = np.full((N, n_all), -1, np.int64)
        """The step count at whose end a robot left its world's pymunk space (-1: never)."""
        self.ev_dc, self.ev_de = np.full((N, m), math.inf), np.full((N, m), math.inf)
        """``(N, m)`` each evader's d_c and d_e [m]."""
        self.rec = Record(p, N)
        """Each world's episode record (``rules.Record``)."""
        self.rewards = Rewards(reward_terms(p))
        """The reward terms and the values they keep (``rules.Rewards``)."""
        self.terminations = sc.terminations
        self.obs_live = np.ones((N, len(self.agents)), bool)
        """``(N, agents)``: the agents whose observation rows the last step returned (the
        agents in play during it); the others' rows are zeros."""
        self.metrics: dict[str, np.ndarray] = {}
        self.free_count = 0
        """World-steps taken on the free path so far (for benchmarks and tests)."""
        self.slow_count = 0
        """World-steps taken through pymunk so far."""
        self.cool_count = 0
        """World-steps taken through pymunk only as an arbiter cool-down (see the module)."""
        self.replayed = 0
        """Skipped world-steps later replayed through pymunk (catch-ups and rebuilds)."""
        self.replay_mismatches = 0
        """Replays whose positions differed from the arrays' (0 unless a bug: tested)."""

    # ------------------------------------------------------------------ reset
    def reset_worlds(self, ks: np.ndarray, seed: int | None, options: dict | None) -> None:
        """Start a new episode in worlds ``ks`` (world k seeded ``seed + k`` unless None)."""
        given = None
        if options and "positions" in options:
            given = self.rules.check_positions(options["positions"])
        saved = [(k, self.rngs[k], self.rngs[k].bit_generator.state) for k in ks.tolist()]
        starts = []
        try:  # a refused random start leaves every world and generator as it was
            for k in ks.tolist():
                if seed is not None:
                    self.rngs[k] = seeding.np_random(seed + k)[0]
                rng = self.rngs[k]
                if given is not None:
                    pos = given.copy()
                else:
                    pos = self.rules.sample_configuration(rng)
                    self.rules.check_random_start(pos)
                # one seed per evader, in evader order
                seeds = (
                    [int(rng.integers(2**31)) for _ in range(self.m)]
                    if self.evaders is not None
                    else []
                )
                starts.append((k, pos, seeds))
        except ValueError:
            for k, rng, state in saved:
                self.rngs[k] = rng
                rng.bit_generator.state = state
            raise
        for k, pos, seeds in starts:
            if self.evaders is not None:
                self.evaders.reset(k, seeds)
            self.worlds[k] = None
            self.pos[k] = pos
        self.vel[ks] = 0.0
        self.acc[ks] = 0.0
        self.steps[ks] = 0
        self.time[ks] = 0.0
        self.clean[ks] = True
        self.exact[ks] = True
        self.pm_steps[ks] = 0
        self.start_pos[ks] = self.pos[ks]
        for arr in (self.contacts, self.n_contacts, self.agent_contacts):
            arr[ks] = 0
        self.prev_agent_contacts[ks] = 0
        self.prev_n_contacts[ks] = 0
        self.present[ks] = True
        self.obs_live[ks] = True
        self.left_at[ks] = -1
        self._geometry(ks)
        self.rec.reset(ks, self.ev_de[ks], self.metrics["encircled"][ks])
        self.rec.write_info(
            ks, metric_rows(self.metrics), self._contact_table(), self.time, self.ev_dc,
            self.ev_de,
        )  # fmt: skip
        self.rewards.reset(self._step_data(np.zeros((self.N, self.A), np.int64)), ks)

    # ------------------------------------------------------------------ geometry
    def _geometry(self, ks: np.ndarray | None = None) -> None:
        """Obstacle distances and metrics of worlds ``ks`` (None: all) at their positions."""
        sel = slice(None) if ks is None else ks
        pos = self.pos[sel]
        m = len(pos)
        if self.P:
            d, q = self.edges.distances(pos.reshape(-1, 2))
            self.odist[sel] = d.reshape(m, self.A, self.P)
            self.onear[sel] = q.reshape(m, self.A, self.P, 2)
        met = self._metrics(pos, self.odist[sel], sel)
        if ks is None or not self.metrics:
            if ks is None:
                self.metrics = met
                return
            self.metrics = {
                key: np.zeros(self.N, dtype=v.dtype) for key, v in met.items()
            }  # first reset
        for key, v in met.items():
            self.metrics[key][sel] = v

    def _metrics(
        self, pos: np.ndarray, odist: np.ndarray, sel: Any = slice(None)
    ) -> dict[str, np.ndarray]:
        """``metrics.step_metrics`` of every world in ``pos`` ``(M, A, 2)``, same bits.

        With several evaders, ``metrics.evader_step_metrics`` over the evaders in play
        (``self.present[sel]``); each one's d_c and d_e go to ``ev_dc`` / ``ev_de``
        (rows ``sel``), those out of play keeping theirs.
        """
        if not self.multi:
            met = step_metrics_batch(pos, self.radius, odist[:, : self.n])
            self.ev_dc[sel] = met["capture_distance"][:, None]
            self.ev_de[sel] = met["encirclement_distance"][:, None]
            return met
        n, m = self.n, self.m
        big = len(pos)
        pp = pos[:, :n]
        # every (world, evader) pair as a one-evader world: the pursuers and that evader
        pairs = np.concatenate(
            [np.broadcast_to(pp[:, None], (big, m, n, 2)), pos[:, n:, None]], axis=2
        ).reshape(big * m, n + 1, 2)
        one = step_metrics_batch(pairs, self.radius[: n + 1], np.zeros((big * m, n, 0)))
        dc = one["capture_distance"].reshape(big, m)
        de = one["encirclement_distance"].reshape(big, m)
        live = self.present[sel][:, n:]
        self.ev_dc[sel] = np.where(live, dc, self.ev_dc[sel])
        self.ev_de[sel] = np.where(live, de, self.ev_de[sel])
        worst_dc = np.where(live, dc, -math.inf).max(axis=1)
        worst_de = np.where(live, de, -math.inf).max(axis=1)
        pod = odist[:, :n]
        if pod.size:
            d_o = pod.reshape(big, -1).min(axis=1)
        else:
            d_o = np.full(big, np.inf)
        return {
            "capture_distance": worst_dc,
            "encirclement_distance": worst_de,
            "encircled": worst_de <= 0.0,
            "min_obstacle_distance": d_o,
            "min_pursuer_distance": one["min_pursuer_distance"].reshape(big, m)[:, 0].copy(),
        }

    # ------------------------------------------------------------------ views
    def view(self, k: int, agent: str = "evader_0") -> AgentView:
        """World ``k``'s AgentView of ``agent`` now (the single env's ``view``)."""
        p = self.params
        role, num = agent.rsplit("_", 1)
        i = int(num) + (self.n if role == "evader" else 0)
        sc = p.scenario
        cfg = p.config
        names = (*(f"pursuer_{j}" for j in range(self.n)), *self.evader_names)
        rows: Any = slice(None)
        index = i
        radii, speed = self._ro_radius, self._ro_speed
        accel, jerk = self._ro_accel, self._ro_jerk
        if self.multi and not self.present[k].all():  # the env's _partial_view
            keep = self.present[k].copy()
            keep[i] = True
            rows = np.flatnonzero(keep)
            index = int(np.searchsorted(rows, i))
            names = tuple(names[r] for r in rows.tolist())
            radii, speed = read_only(p.radius[rows]), read_only(p.speed[rows])
            accel, jerk = read_only(p.accel[rows]), read_only(p.jerk[rows])
        return AgentView(
            agent=agent,
            index=index,
            role="evader" if i >= self.n else "pursuer",
            dynamics=p.dynamics[i],
            agent_names=names,
            positions=read_only(self.pos[k][rows]),
            velocities=read_only(self.vel[k][rows]),
            accelerations=read_only(self.acc[k][rows]),
            radii=radii,
            speed_limits=speed,
            accel_limits=accel,
            jerk_limits=jerk,
            obstacles=self.static_parts,
            obstacle_ids=self.static_ids,
            moving_obstacles=(),
            moving_velocities=read_only(np.zeros((0, 2))),
            capture_radius=p.capture_radius,
            time=float(self.time[k]),
            dt=p.dt,
            space_limit=p.space_limit,
            spawn_box=sc.spawn_box,
            sensing_range=cfg.sensing_range,
            n_obstacle_obs=cfg.n_obstacle_obs,
        )

    # ------------------------------------------------------------------ evader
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
            for k, row in enumerate(ev.table):
                if not live[k, j]:
                    continue
                pol = row[j]
                a = np.asarray(pol.act(self.view(k, name)), dtype=np.float64)
                if a.shape != (2,) or not np.isfinite(a).all():
                    raise ValueError(
                        f"evader_policy {pol!r} of {name} in world {k} returned {a!r}; "
                        "expected 2 finite numbers"
                    )
                out[k, j] = a
        return out

    # ------------------------------------------------------------------ step
    def step(self, u_p: np.ndarray) -> dict[str, Any]:
        """Advance every world by dt with pursuer commands ``u_p`` ``(N, n, 2)`` float64.

        Returns the step's arrays (rewards, flags, observations, infos); worlds that
        end are not reset here.
        """
        p = self.params
        N, n = self.N, self.n
        gone = None
        if self.multi and not self.present.all():
            gone = ~self.present
        if self.has_policy:
            u = np.concatenate([u_p, self.evader_actions()], axis=1)
        elif gone is not None:  # the rows of robots out of play are zero
            u = np.where(gone[..., None], 0.0, u_p)
        else:
            u = u_p
        sq = u[..., 0] * u[..., 0] + u[..., 1] * u[..., 1]
        long = ~(sq <= 1.0).all(axis=1)
        if long.any():
            hyp = np.hypot(u[..., 0], u[..., 1])
            u = np.where(long[:, None, None], u / np.maximum(hyp, 1.0)[..., None], u)
        reach = self._reach(u)
        disp = u * (p.speed * p.dt)[None, :, None]  # a single integrator's travel [m]
        passed = self._test(self.pos, self.odist, self.onear, reach, disp, gone)
        free = passed & self.clean
        self.cool_count += int((passed & ~self.clean).sum())
        t_max = int(self.steps.max())
        if t_max >= self.history.shape[1]:  # room for this step's commands
            grown = np.zeros((N, 2 * (t_max + 1), self.A, 2))
            grown[:, : self.history.shape[1]] = self.history
            self.history = grown
        self.history[np.arange(N), self.steps] = u
        dt = p.dt
        k_sub = p.substeps
        h = dt / k_sub
        old = self.pos
        new_pos = old.copy()
        new_vel = self.vel.copy()
        new_acc = self.acc.copy()
        fi = np.flatnonzero(free)
        going = fi[self.pm_steps[fi] == self.steps[fi]]  # the lag starts here
        self.lag_vel[going] = self.vel[going]
        self.lag_acc[going] = self.acc[going]
        if len(fi):
            self._free_step(fi, u[fi], new_pos, new_vel, new_acc, h, k_sub, dt)
        slow = np.flatnonzero(~free)
        if gone is None:
            risky = self._risky(slow, reach[slow])
        else:
            risky = self._risky(slow, reach[slow], gone[slow])
        if self.all_single and len(slow):  # one loop over the worlds, arrays around it
            ws = [self._prepare(k, rk) for k, rk in zip(slow.tolist(), risky.tolist(), strict=True)]
            out = []
            for w, v in zip(ws, u[slow] * p.speed[None, :, None], strict=True):
                w.set_velocities(v)
                w.substeps_of(k_sub, h)
                out.append(w.positions())
            pos_s = np.array(out)
            new_pos[slow] = pos_s
            new_vel[slow] = (pos_s - old[slow]) / dt
            self.pm_steps[slow] = self.steps[slow] + 1
            seen = np.array([w.n_contacts for w in ws]) != self.n_contacts[slow]
            for i in np.flatnonzero(seen).tolist():
                self._read_contacts(int(slow[i]), ws[i])
        else:
            for k, rk in zip(slow.tolist(), risky.tolist(), strict=True):
                self._slow_step(k, u[k], new_pos, new_vel, new_acc, dt, rk)
        self.free_count += len(fi)
        self.slow_count += len(slow)
        # a slow step that passed the test (a cool-down) had no contact: the cache expires
        self.clean[slow] = passed[slow] & (k_sub >= self.persistence)
        if gone is not None:  # out of the world: their bodies stay where they left
            new_pos[gone] = old[gone]
            new_vel[gone] = 0.0
            new_acc[gone] = 0.0
        self.pos, self.vel, self.acc = new_pos, new_vel, new_acc
        self.steps += 1
        self.time = self.steps * dt
        self._geometry()
        changed = self.n_contacts != self.prev_n_contacts
        new_contacts = np.where(changed[:, None], self.agent_contacts - self.prev_agent_contacts, 0)
        self.prev_n_contacts = self.n_contacts.copy()
        self.prev_agent_contacts = np.where(
            changed[:, None], self.agent_contacts, self.prev_agent_contacts
        )
        a = len(self.agents)
        live = self.present[:, :a].copy()  # the agents in play during the step
        out = settle(
            self._step_data(new_contacts), self.rec, self.rewards, metric_rows(self.metrics),
            self._contact_table(), self.terminations,
        )  # fmt: skip
        for k, j in zip(*np.nonzero(out.leave), strict=True):  # they leave their world
            k, i = int(k), n + int(j)
            self.present[k, i] = False
            self.left_at[k, i] = self.steps[k]
            w = self.worlds[k]
            if w is not None and self.pm_steps[k] == self.steps[k]:  # its space is now
                w.remove(i)
        self.obs_live = live
        return {
            "rewards": out.rewards[:, :a].astype(np.float32),
            "terminated": out.terminated.copy(),
            "truncated": out.truncated.copy(),
            "agent_terminated": out.robot_terminated[:, :a].copy(),
            "agent_truncated": out.robot_truncated[:, :a].copy(),
            "obs": self.observations(),
            "infos": self.infos(),
        }

    def _contact_table(self) -> np.ndarray:
        """``(N, K + 1)`` float64: each world's contacts so far by kind, then the total."""
        return np.concatenate([self.contacts, self.n_contacts[:, None]], axis=1).astype(float)

    def _step_data(self, new_contacts: np.ndarray) -> Step:
        """The worlds' ``rules.Step`` now (``new_contacts``: ``(N, n + m)`` begun this step)."""
        return Step(
            self.params, self.pos, self.present.copy(), self.ev_dc.copy(), self.ev_de.copy(),
            self.odist, new_contacts, self.time, self.steps, self.rec,
        )  # fmt: skip

    def _test(
        self,
        pos: np.ndarray,
        odist: np.ndarray,
        onear: np.ndarray,
        reach: np.ndarray,
        disp: np.ndarray,
        gone: np.ndarray | None = None,
    ) -> np.ndarray:
        """The conservative no-contact test of worlds at ``pos`` (M, A, 2) (see the module).

        ``gone`` ``(M, A)`` bool (None: nobody): robots out of play (out of the space),
        which touch nothing.

        ``reach`` ``(M, A)`` [m] bounds each body's travel this step. A single integrator
        travels the straight segment ``disp`` ``(M, A, 2)`` [m]; its distance to a convex
        part (or, for two of them, their centre distance) is convex along it, so it stays
        above ``f(0) + min(0, f'(0))`` with ``f'(0)`` the change along ``disp``: the
        bound used for them (moving away costs no margin); the others lose their reach.
        """
        r = self.radius
        m = len(pos)
        ok = np.ones(m, bool)
        straight = self.orders == 1
        if self.P:
            bound = odist - reach[..., None]
            if straight.any():
                rel = pos[:, :, None, :] - onear  # p - q, (M, A, P, 2)
                dot = rel[..., 0] * disp[:, :, None, 0] + rel[..., 1] * disp[:, :, None, 1]
                slope = np.minimum(dot, 0.0) / np.maximum(odist, 1e-300)
                bound[:, straight] = (odist + slope)[:, straight]
            clear = bound - r[:, None] > MARGIN
            if gone is not None:
                clear |= gone[..., None]
            ok &= clear.reshape(m, self.A * self.P).all(axis=1)
        i, j = _pairs(self.A)
        rx, ry = pos[:, i, 0] - pos[:, j, 0], pos[:, i, 1] - pos[:, j, 1]
        d = np.hypot(rx, ry)
        bound = d - (reach[:, i] + reach[:, j])
        both = straight[i] & straight[j]
        if both.any():
            dv = disp[:, i] - disp[:, j]
            dot = rx * dv[..., 0] + ry * dv[..., 1]
            lower = d + np.minimum(dot, 0.0) / np.maximum(d, 1e-300)
            bound[:, both] = lower[:, both]
        clear = bound - (r[i] + r[j]) > MARGIN
        if gone is not None:
            clear |= gone[:, i] | gone[:, j]
        ok &= clear.all(axis=1)
        return ok

    def _reach(self, u: np.ndarray) -> np.ndarray:
        """``(N, A)`` [m]: how far each body can travel this step under commands ``u``.

        A single integrator moves by exactly ``|u| v_max dt`` without a contact; the
        other dynamics clip their speed to ``v_max``: ``v_max dt``. Both grown by 1e-9
        relative (round-off).
        """
        p = self.params
        reach = np.broadcast_to(p.speed * p.dt, u.shape[:2]).copy()
        single = self.orders == 1
        if single.any():
            mag = np.hypot(u[..., 0], u[..., 1])
            reach[:, single] = (mag * (p.speed * p.dt))[:, single]
        return reach * (1.0 + 1e-9) + 1e-12

    def _free_step(
        self,
        fi: np.ndarray,
        u: np.ndarray,
        new_pos: np.ndarray,
        new_vel: np.ndarray,
        new_acc: np.ndarray,
        h: float,
        k_sub: int,
        dt: float,
    ) -> None:
        """The free worlds ``fi``: the single env's step with chipmunk's free sub-steps."""
        p = self.params
        old = self.pos[fi]
        m = len(fi)
        if self.all_single:
            v = u * p.speed[None, :, None]
            pos = free_substeps(old, v, h, k_sub)
            new_pos[fi] = pos
            new_vel[fi] = (pos - old) / dt
            return
        o = np.tile(self.orders, m)
        single = o == 1
        uu = u.reshape(-1, 2)
        vel = self.vel[fi].reshape(-1, 2).copy()
        acc = self.acc[fi].reshape(-1, 2).copy()
        pos = old.reshape(-1, 2)
        speed, accel, jerk = (np.tile(a, m) for a in (p.speed, p.accel, p.jerk))
        for j in range(k_sub):
            dyn.substep_command(uu, vel, acc, o, speed, accel, jerk, h, first=j == 0)
            v = vel + 0.0
            pos = pos + v * h
            vel = v * 1.0 + 0.0
        vel[single] = (pos[single] - old.reshape(-1, 2)[single]) / dt
        new_pos[fi] = pos.reshape(m, self.A, 2)
        new_vel[fi] = vel.reshape(m, self.A, 2)
        new_acc[fi] = acc.reshape(m, self.A, 2)

    def _slow_step(
        self,
        k: int,
        u: np.ndarray,
        new_pos: np.ndarray,
        new_vel: np.ndarray,
        new_acc: np.ndarray,
        dt: float,
        risky: bool,
    ) -> None:
        """World ``k`` through pymunk, as ``PursuitEvasionEnv.step`` does.

        A world whose pymunk space lags behind (free steps) first catches up: by
        replaying the skipped steps when its space is still the single env's (then it
        stays so) and the lag is short or the step ``risky``; by a rebuild from the
        episode's start when it is not and the step is risky; else its bodies are moved
        to the arrays' positions (the space's BB tree then differs from the single
        env's, which orders contacts: harmless while no robot can touch two shapes).
        """
        w = self._prepare(k, risky)
        self._pymunk_step(
            k, w, u, new_pos, new_vel, new_acc, dt, self.vel[k], self.acc[k], self.pos[k]
        )
        self.pm_steps[k] = self.steps[k] + 1
        if w.n_contacts != self.n_contacts[k]:
            self._read_contacts(k, w)

    def _read_contacts(self, k: int, w: World) -> None:
        self.n_contacts[k] = w.n_contacts
        self.agent_contacts[k] = w.agent_contacts
        self.contacts[k] = [w.contacts[kind] for kind in CONTACT_KINDS]

    def _prepare(self, k: int, risky: bool) -> World:
        """World ``k``'s pymunk World, brought to the arrays' state (see ``_slow_step``)."""
        w = self.worlds[k]
        if w is None:  # never stepped: the single env's world at the episode's start
            w = self._new_world(k)
        lag = int(self.steps[k] - self.pm_steps[k])
        if lag and self.exact[k] and (risky or lag <= CATCH_UP):
            self._replay(k, w, int(self.pm_steps[k]), self.lag_vel[k], self.lag_acc[k])
        elif risky and (lag or not self.exact[k]):
            w = self._new_world(k)
            z = np.zeros((self.A, 2))
            self._replay(k, w, 0, z, z)
        elif lag:
            for body, (x, y) in zip(w.bodies, self.pos[k].tolist(), strict=True):
                body.position = (x, y)
            if self.multi:  # robots that left meanwhile leave the space too
                for i in np.flatnonzero(self.left_at[k] >= 0).tolist():
                    w.remove(i)
            self.exact[k] = False
        return w

    def _new_world(self, k: int) -> World:
        """A fresh World for world ``k`` at its episode's start (as the env's reset)."""
        p = self.params
        w = World(p.radius, self.static_parts, (), p.substeps, self.n)
        w.place(self.start_pos[k], 0.0)
        self.worlds[k] = w
        return w

    def _replay(self, k: int, w: World, start: int, vel: np.ndarray, acc: np.ndarray) -> None:
        """Step ``w`` through world ``k``'s commands of steps ``start..now`` (recorded)."""
        p = self.params
        pos = np.zeros((1, self.A, 2))
        v, a = vel.copy(), acc.copy()
        cur = w.positions()
        for s in range(start, int(self.steps[k])):
            pv, pa = np.zeros((1, self.A, 2)), np.zeros((1, self.A, 2))
            self._pymunk_step(0, w, self.history[k, s], pos, pv, pa, p.dt, v, a, cur)
            v, a, cur = pv[0], pa[0], pos[0].copy()
            if self.multi:  # the robots that left at the end of this step
                for i in np.flatnonzero(self.left_at[k] == s + 1).tolist():
                    w.remove(i)
        self.replayed += int(self.steps[k]) - start
        now = w.positions()
        if not np.array_equal(now, self.pos[k]):  # pragma: no cover - a bug: tested
            self.replay_mismatches += 1
            self.pos[k] = now
        self.exact[k] = True

    def _risky(
        self, ks: np.ndarray, reach: np.ndarray, gone: np.ndarray | None = None
    ) -> np.ndarray:
        """Worlds ``ks`` where a robot may touch two shapes (parts or robots) this step.

        ``gone`` ``(len(ks), A)`` bool: robots out of play (they touch nothing).
        """
        if not len(ks):
            return np.zeros(0, bool)
        r = self.radius
        pos = self.pos[ks]
        count = np.zeros((len(ks), self.A), np.int64)
        if self.P:
            gap = self.odist[ks] - (r + reach)[..., None]
            hits = gap <= MARGIN
            if gone is not None:
                hits &= ~gone[..., None]
            count += hits.sum(axis=2)
        d = pos[:, :, None] - pos[:, None]
        pair = (
            np.hypot(d[..., 0], d[..., 1]) - (r[:, None] + r) - (reach[..., None] + reach[:, None])
        )
        near = pair <= MARGIN
        near[:, np.arange(self.A), np.arange(self.A)] = False
        if gone is not None:
            near &= ~(gone[:, :, None] | gone[:, None])
        count += near.sum(axis=2)
        return (count >= 2).any(axis=1)

    def _pymunk_step(
        self,
        k: int,
        w: World,
        u: np.ndarray,
        new_pos: np.ndarray,
        new_vel: np.ndarray,
        new_acc: np.ndarray,
        dt: float,
        vel0: np.ndarray,
        acc0: np.ndarray,
        old: np.ndarray,
    ) -> None:
        """One env step of ``w`` (bodies at ``old``) with commands ``u``, into row ``k``."""
        p = self.params
        pos, vel, acc = w.advance(u, old, vel0, acc0, self.orders, p.speed, p.accel, p.jerk, dt)
        new_pos[k], new_vel[k], new_acc[k] = pos, vel, acc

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
        flat_d = odist.reshape(m * self.A, self.P)[rows]
        flat_q = onear.reshape(m * self.A, self.P, 2)[rows]
        obs = encode_rows(
            rows,
            pos.reshape(-1, 2),
            vel.reshape(-1, 2),
            acc.reshape(-1, 2),
            order,
            self.centre,
            flat_d,
            flat_q,
            cfg.sensing_range,
            cfg.n_obstacle_obs,
        )
        if self.multi:  # absent robots' slots zeroed, presence flags, ended agents' rows 0
            present = self.present if ks is None else self.present[ks]
            live = self.obs_live if ks is None else self.obs_live[ks]
            obs = mask_absent(obs, rows, order, present.reshape(-1))  # flat rows and order
            obs[~live.reshape(-1)] = 0.0
        obs = obs.reshape(m, a, self.obs_dim)
        return {name: obs[:, i] for i, name in enumerate(self.agents)}

    def infos(self) -> dict[str, np.ndarray]:
        """Infos: key -> ``(N,)`` array, every world's (``rules.infos``)."""
        return info_arrays(self.rec)

    def state(self) -> np.ndarray:
        """``(N, state_dim)`` float32: every world's ``state()`` (``rules.state_vector``)."""
        return state_vector(
            self.pos, self.vel, self.acc, self.present, self.centre, np.zeros((self.N, 0)),
            self.time / self.params.max_time, self.n,
        )  # fmt: skip
