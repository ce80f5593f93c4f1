"""Multi-robot pursuit-evasion: a PettingZoo ParallelEnv on pymunk.

| | |
|---|---|
| Agents | ``pursuer_0 ... pursuer_{n-1}``, ``evader_0 ... evader_{m-1}`` (pursuers
  only when ``evader_policy`` is set, evaders only when ``pursuer_policy`` is set) |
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

import functools
from typing import Any, ClassVar

import gymnasium
import numpy as np
from pettingzoo import ParallelEnv

from pursuit_env.config import EnvConfig, Params
from pursuit_env.engine import Worlds
from pursuit_env.outcome import Outcome
from pursuit_env.rules import EVADER_INFO_KEYS, INFO_KEYS, world_info
from pursuit_env.view import AgentView

FPS = 15

__all__ = ["EVADER_INFO_KEYS", "INFO_KEYS", "PursuitEvasionEnv"]


class PursuitEvasionEnv(ParallelEnv):
    """The pursuit-evasion ParallelEnv (see the module docstring).

    One world of the engine (``pursuit_env.engine.Worlds`` at N = 1), with the
    PettingZoo dict interface, the action checks and rendering.
    """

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
        self._engine = Worlds(config, 1)
        eng = self._engine
        self.params: Params = eng.params
        p = self.params
        self.config = p.config  # validated, its numbers plain Python values
        self.render_mode = self.config.render_mode
        n, ne = p.n_pursuers, p.n_evaders
        self.n_pursuers = n
        self.n_evaders = ne
        self._multi = ne > 1
        self.possible_agents = list(eng.agents)
        self._index = {a: i for i, a in enumerate(eng.robot_names)}
        self.agents: list[str] = []
        self._obs_dim = eng.obs_dim
        self._obs_space = gymnasium.spaces.Box(-np.inf, np.inf, (self._obs_dim,), np.float32)
        self._act_space = gymnasium.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.observation_spaces = dict.fromkeys(self.possible_agents, self._obs_space)
        self.action_spaces = dict.fromkeys(self.possible_agents, self._act_space)
        flags = ne if self._multi else 0  # m > 1: one presence flag per evader
        movers = len(p.scenario.moving_obstacles)
        self.state_space = gymnasium.spaces.Box(
            -np.inf, np.inf, (6 * (n + ne) + 2 * movers + 1 + flags,), np.float32
        )
        self.last_terminations: list[bool] = []
        self.last_truncations: list[bool] = []
        self._u = np.zeros((1, len(self.possible_agents), 2))
        self._started = False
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

    # ------------------------------------------------------------------ reset
    def reset(
        self, seed: int | None = None, options: dict | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        """Start an episode from a random collision-free configuration.

        ``options`` may hold ``positions`` (an ``(n + m, 2)`` array [m]: the pursuers,
        then the evaders) to start from a given configuration instead. A refused start
        leaves the episode and the random generator as they were.
        """
        self._engine.reset_worlds(np.zeros(1, np.int64), seed, options)
        self._started = True
        self._done = False
        self.agents = list(self.possible_agents)
        self._roster()
        obs = self._observations()
        info = self._info()
        infos = {a: dict(info) for a in self.agents}
        if self.render_mode == "human":
            self.render()
        return obs, infos

    def check_positions(self, positions: Any) -> np.ndarray:
        """``options['positions']`` as a checked ``(n + m, 2)`` array [m] (``start.Starts``)."""
        return self._engine.starts.check_positions(positions)

    def check_random_start(self, pos: np.ndarray) -> None:
        """Raise a ValueError if random start ``pos`` [m] puts an evader outside the limit."""
        self._engine.starts.check_random_start(pos)

    def clear_of_obstacles(self, q: np.ndarray, i: int) -> bool:
        """Whether robot ``i`` centred at ``q`` [m] may start there (``start.Starts``)."""
        return self._engine.starts.clear_of_obstacles(q, i)

    def spawn_gap(self, i: int, j: int) -> float:
        """The least centre distance [m] robots ``i`` and ``j`` may start at."""
        return self._engine.starts.spawn_gap(i, j)

    def sample_configuration(self, rng: np.random.Generator | None = None) -> np.ndarray:
        """A random collision-free start [m] (``start.Starts.sample``) from ``rng``.

        ``rng`` defaults to the env's own generator.
        """
        return self._engine.starts.sample(self.np_random if rng is None else rng)

    # ------------------------------------------------------------------ step
    def _check_running(self) -> None:
        if not self._started:
            raise RuntimeError("step() called before reset(); call reset() first")
        if self._done:
            raise RuntimeError(
                "step() called on a finished episode (outcome "
                f"{self.outcome!r}); call reset() first"
            )

    def _gather_actions(self, actions: dict[str, Any]) -> np.ndarray:
        """The live agents' actions as a checked ``(len(agents), 2)`` array.

        Raises (a ValueError naming the agent) before touching any state: not a dict,
        missing or extra agents, not 2 finite numbers.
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
            u = np.array([actions[a] for a in live], dtype=np.float64)
        except (TypeError, ValueError, OverflowError):
            u = None
        if u is None or u.shape != (len(live), 2) or not np.isfinite(u).all():
            self._diagnose(actions)
        return u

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
        out = (
            dict(zip(live, obs, strict=True)),
            dict(zip(live, rewards, strict=True)),
            dict(zip(live, self.last_terminations, strict=True)),
            dict(zip(live, self.last_truncations, strict=True)),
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
        u = u.astype(np.float64)
        if not np.isfinite(u).all():
            self._diagnose(dict(zip(live, u, strict=True)))
        obs, rewards, terminated, truncated = self._advance(u)
        info = self._info()
        self._end_step(terminated or truncated)
        return obs, rewards, terminated, truncated, info

    def _advance(self, u: np.ndarray) -> tuple[np.ndarray, list[float], bool, bool]:
        """One engine step with the live agents' commands ``u``: rows, rewards, flags."""
        eng = self._engine
        rows = self._live_sel
        self._u[0, rows] = u
        out = eng.advance(self._u)
        robots = self._robot_sel
        self.last_terminations = out.robot_terminated[0, robots].tolist()
        self.last_truncations = out.robot_truncated[0, robots].tolist()
        rewards = out.rewards[0, robots].tolist()
        eng.observations()
        return eng.obs_block[0, rows], rewards, bool(out.terminated[0]), bool(out.truncated[0])

    def _end_step(self, ended: bool) -> None:
        if ended:
            self._done = True
            self.agents = []
        elif self._multi:  # evaders whose agent ended this step leave
            present = self._engine.present[0]
            still = [a for a in self.agents if present[self._index[a]]]
            if len(still) != len(self.agents):
                self.agents = still
                self._roster()
        if self.render_mode == "human":
            self.render()

    def _roster(self) -> None:
        """The live agents' set and rows, until the next evader leaves."""
        self._live_set = set(self.agents)
        idx = {a: i for i, a in enumerate(self.possible_agents)}
        rows = [idx[a] for a in self.agents]
        self._live_rows = np.array(rows, np.intp)
        first = rows[0] if rows else 0
        consecutive = rows == list(range(first, first + len(rows)))
        self._live_sel = slice(first, first + len(rows)) if consecutive else self._live_rows
        """The live rows as a slice when they are consecutive (a view, not a copy)."""
        off = self._engine.agent_rows.start  # agent row r is robot row off + r
        self._robot_sel = (
            slice(first + off, first + off + len(rows)) if consecutive else self._live_rows + off
        )
        """The live agents' robot rows (pursuers then evaders) in the engine's arrays."""
        self._u[:] = 0.0

    def _observations(self) -> dict[str, np.ndarray]:
        if not self.agents:
            return {}
        self._engine.observations()
        return dict(zip(self.agents, self._engine.obs_block[0, self._live_sel], strict=True))

    def _info(self) -> dict[str, Any]:
        """This step's info dict (``rules.world_info`` of this one world)."""
        return world_info(self._engine.rec)

    # ------------------------------------------------------------------ views
    def robot_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The true ``(n + m, 2)`` positions [m], velocities [m/s], accelerations [m/s^2].

        Every robot of the env, pursuers then evaders, whatever any robot knows (views
        may be limited, ``limited_views``); an evader out of play keeps the position it
        left at, at rest. Fresh arrays.
        """
        if not self._started:
            raise RuntimeError("call reset() before robot_state()")
        eng = self._engine
        pos, vel, acc = eng.pos[0].copy(), eng.vel[0].copy(), eng.acc[0].copy()
        gone = ~eng.present[0]
        if gone.any():
            vel[gone] = 0.0
            acc[gone] = 0.0
        return pos, vel, acc

    def view(self, agent: str) -> AgentView:
        """The frozen AgentView of ``agent`` at the current step."""
        if agent not in self._index:
            raise ValueError(f"unknown agent {agent!r}; agents are {list(self._index)}")
        if not self._started:
            raise RuntimeError("call reset() before view()")
        return self._engine.view(0, agent)

    def state(self) -> np.ndarray:
        """Global state for centralised critics (float32 vector).

        Every robot's position relative to the spawn box centre [m], velocity [m/s] and
        acceleration [m/s^2], the moving obstacles' offsets [m] and time / max_time.
        With several evaders, the rows of robots out of play are zeros and one presence
        flag per evader (1.0 in play) follows.
        """
        if not self._started:
            raise RuntimeError("call reset() before state()")
        return self._engine.state()[0]

    def contact_log(self) -> np.ndarray:
        """Every contact begun this episode: ``(C, 4)`` int rows (step, kind, a, b).

        ``step`` is the count of steps at whose end the contact had begun, ``kind`` an
        index into ``physics.CONTACT_KINDS``, ``a`` and ``b`` robot indices (pursuers
        then evaders; ``b`` = -1 for an obstacle), as pymunk reported them.
        """
        return np.array(self._engine.contact_log[0], np.int64).reshape(-1, 4)

    @property
    def reward_terms(self) -> tuple[Any, ...]:
        """The reward terms in force (``pursuit_env.rules``), in the order they are summed."""
        return self._engine.rewards.terms

    @property
    def outcome(self) -> str:
        """The episode's outcome so far: running, captured, escaped, timeout (or collided)."""
        return Outcome(int(self._engine.rec.outcome[0])).label

    @property
    def np_random(self) -> np.random.Generator:
        """The env's random generator (seeded by ``reset(seed=...)``)."""
        return self._engine.rngs[0]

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
        if not self._started:
            raise RuntimeError("call reset() before render()")
        return self._engine.render(0)

    def close(self) -> None:
        """Release the window, if any; safe to call more than once."""
        self._engine.close()
