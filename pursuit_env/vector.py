"""N worlds of the ParallelEnv behind one batched ``step`` call, with autoreset.

>>> import numpy as np, pursuit_env
>>> venv = pursuit_env.vector_env(num_envs=8, scenario="two_obstacles", evader_policy="gp")
>>> obs, infos = venv.reset(seed=0)            # world k is seeded 0 + k
>>> obs["pursuer_0"].shape                     # (num_envs, obs_dim) float32
(8, 30)
>>> acts = {a: np.zeros((8, 2), np.float32) for a in venv.possible_agents}
>>> obs, rewards, terms, truncs, infos = venv.step(acts)

Every keyword of ``pursuit_env.parallel_env`` is accepted. World k's first episode is
exactly ``parallel_env(**kwargs)`` reset with seed S + k and fed the same actions: the
same observations, rewards, flags and infos, bit for bit.

## Backends
``backend="fast"`` holds the worlds as arrays (``pursuit_env.batched``): a world where
no contact is possible this step is integrated in numpy, the others step through their
own pymunk space; observations, metrics, rewards, infos and the scripted evaders are
computed for all worlds at once. ``backend="loop"`` steps N ``PursuitEvasionEnv``
objects in turn (the reference; also what ``"fast"`` uses for moving obstacles,
``render_mode`` or an ``evader_policy`` object). ``"auto"`` (default) is fast from
``AUTO_FAST_MIN`` worlds on. See docs/vector.md for the design and the speed.

## Returns
* ``obs``: agent -> ``(N, obs_dim)`` float32; ``state()``: ``(N, state_dim)`` float32;
* ``rewards``: agent -> ``(N,)`` float32; ``terminations`` / ``truncations``: agent ->
  ``(N,)`` bool;
* ``infos``: info key (``pursuit_env.INFO_KEYS``) -> ``(N,)`` array (float64 or int64),
  plus ``"final_observation"`` and ``"final_state"`` (below).

## Autoreset (stable-baselines3's same-step convention)
A world whose episode ends in a ``step`` is reset inside that same call. Its row of
``obs`` is then the new episode's first observation; its rows of rewards, flags and infos
are the final step's (so ``infos["outcome"][k]`` says how the episode ended), and the
final observation is ``infos["final_observation"][agent][k]`` (rows of worlds that did
not end are zeros; ``terminations | truncations`` says which rows are meaningful), and
its final ``state()`` is ``infos["final_state"][k]`` (``(N, state_dim)`` float32, zeros
likewise; a centralised value bootstraps a truncation from it). The new episode's reset infos are ``venv.reset_infos``. The new episode's seed comes from the
world's own random stream, so a run is reproducible from the seed given to ``reset``.

Agents never die mid-episode (an episode ends for every agent at once), so every
agent's arrays have all N rows at every step.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np

from pursuit_env.batched import BatchedWorlds
from pursuit_env.config import EnvConfig
from pursuit_env.env import INFO_KEYS, PursuitEvasionEnv
from pursuit_env.physics import CONTACT_KINDS

_INT_KEYS = ("encircled", *(f"contacts_{kind}" for kind in CONTACT_KINDS), "contacts", "outcome")
_INT_COLUMNS = [INFO_KEYS.index(key) for key in _INT_KEYS]

BACKENDS = ("auto", "fast", "loop")
"""``vector_env`` backends: by size, the batched engine, or the per-world reference loop."""

AUTO_FAST_MIN = 4
"""Fewest worlds for which ``backend="auto"`` takes the batched engine (at 1-3 worlds
the per-world loop is faster: ``benchmarks/vector_step.py``)."""


class PursuitVectorEnv:
    """``num_envs`` worlds of ``PursuitEvasionEnv(**kwargs)`` (see the module docstring)."""

    def __init__(self, num_envs: int, backend: str = "auto", **kwargs: Any) -> None:
        """Build ``num_envs`` worlds; keywords are ``parallel_env``'s (EnvConfig fields).

        ``backend``: ``"fast"`` steps the worlds as arrays (``pursuit_env.batched``)
        where it can: static scenarios, no ``render_mode``, ``evader_policy`` None or a
        registered name; otherwise, and with ``"loop"``, it steps each world's
        ``PursuitEvasionEnv`` in turn (the reference). ``"auto"`` (default) is ``"fast"``
        from ``AUTO_FAST_MIN`` worlds on and ``"loop"`` below (where the arrays' fixed
        cost per step exceeds the loop's). Both give the same results, bit for bit;
        ``self.backend`` says which runs.
        """
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
            raise TypeError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        if kwargs.get("render_mode") == "human":
            raise ValueError("render_mode='human' opens a window per world; use 'rgb_array'")
        config = EnvConfig.from_kwargs(**kwargs)
        self.num_envs = int(num_envs)
        first = PursuitEvasionEnv(config)
        fast = (
            (backend == "fast" or (backend == "auto" and self.num_envs >= AUTO_FAST_MIN))
            and not first.params.scenario.moving_obstacles
            and config.render_mode is None
            and (config.evader_policy is None or isinstance(config.evader_policy, str))
        )
        self.backend = "fast" if fast else "loop"
        """The backend that steps the worlds: ``"fast"`` or ``"loop"``."""
        self._engine: BatchedWorlds | None = None
        self.envs: list[PursuitEvasionEnv] = []
        """The loop backend's worlds (empty with the fast backend)."""
        if fast:
            self._engine = BatchedWorlds(config, self.num_envs)
        else:
            self.envs = [first] + [PursuitEvasionEnv(config) for _ in range(self.num_envs - 1)]
        self._first = first
        self.config = config
        self.params = first.params
        self.possible_agents: list[str] = list(first.possible_agents)
        self.agents: list[str] = list(self.possible_agents)
        self.n_pursuers = first.n_pursuers
        self.state_space = first.state_space
        self.render_mode = config.render_mode
        self._obs_dim = int(first.observation_space(self.possible_agents[0]).shape[0])
        self._reset_done = False
        self.reset_infos: dict[str, np.ndarray] = {}
        """The reset infos of each world's current episode (key -> (N,) array)."""

    # ------------------------------------------------------------------ spaces
    def observation_space(self, agent: str) -> gymnasium.spaces.Box:
        """The single-world observation space of ``agent``."""
        return self._first.observation_space(self._known(agent))

    def action_space(self, agent: str) -> gymnasium.spaces.Box:
        """The single-world action space of ``agent``: Box(-1, 1, (2,))."""
        return self._first.action_space(self._known(agent))

    def _known(self, agent: str) -> str:
        if agent not in self.possible_agents:
            raise ValueError(f"unknown agent {agent!r}; agents are {self.possible_agents}")
        return agent

    # ------------------------------------------------------------------ episodes
    def reset(
        self, seed: int | None = None, options: dict | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """Reset every world; world k gets seed ``seed + k`` (None: continue its stream).

        ``options`` is passed to every world's reset (e.g. ``{"positions": ...}``).
        """
        if seed is not None and (
            isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0
        ):
            raise ValueError(f"seed must be None or an integer >= 0, got {seed!r}")
        if self._engine is not None:
            eng = self._engine
            eng.reset_worlds(np.arange(self.num_envs), None if seed is None else int(seed), options)
            self._reset_done = True
            infos = eng.infos()
            self.reset_infos = dict(infos)
            return eng.observations(), infos
        results = [
            env.reset(seed=None if seed is None else int(seed) + k, options=options)
            for k, env in enumerate(self.envs)
        ]
        self._reset_done = True
        obs = self._stack_obs([r[0] for r in results])
        infos = self._stack_infos([r[1] for r in results])
        self.reset_infos = infos
        return obs, dict(infos)

    def step(
        self, actions: dict[str, Any]
    ) -> tuple[
        dict[str, np.ndarray],
        dict[str, np.ndarray],
        dict[str, np.ndarray],
        dict[str, np.ndarray],
        dict[str, Any],
    ]:
        """Step every world with ``actions`` (agent -> ``(N, 2)``); see the module docstring.

        Bad input (a missing or unknown agent, a wrong shape, a non-finite value) raises
        a ValueError naming the agent and the world, before any world moves.
        """
        if not self._reset_done:
            raise RuntimeError("call reset() before step()")
        u = self._check_actions(actions)
        if self._engine is not None:
            return self._fast_step(u)
        n, agents = self.num_envs, self.possible_agents
        table = np.empty((n, 3, len(agents)))  # rewards, terminations, truncations
        obs_rows: list[dict[str, np.ndarray]] = []
        info_rows: list[dict[str, dict]] = []
        final_block = np.zeros((len(agents), n, self._obs_dim), np.float32)
        final_obs = dict(zip(agents, final_block, strict=True))
        final_state = np.zeros((n, self.state_space.shape[0]), np.float32)
        reset_rows: list[dict[str, dict] | None] = [None] * n
        for k, env in enumerate(self.envs):
            o, r, te, tr, inf = env.step({a: u[a][k] for a in agents})
            table[k] = [[r[a] for a in agents], [te[a] for a in agents], [tr[a] for a in agents]]
            if not env.agents:  # the episode ended: keep its last obs and state, start the next
                for a in agents:
                    final_obs[a][k] = o[a]
                final_state[k] = env.state()
                o, reset_rows[k] = env.reset()
            obs_rows.append(o)
            info_rows.append(inf)
        cols = table.transpose(1, 2, 0)  # (3, agents, N)
        rewards = dict(zip(agents, np.ascontiguousarray(cols[0], np.float32), strict=True))
        terms = dict(zip(agents, np.ascontiguousarray(cols[1] != 0.0), strict=True))
        truncs = dict(zip(agents, np.ascontiguousarray(cols[2] != 0.0), strict=True))
        infos: dict[str, Any] = self._stack_infos(info_rows)
        if any(r is not None for r in reset_rows):
            fresh = self._stack_infos(
                [r if r is not None else i for r, i in zip(reset_rows, info_rows, strict=True)]
            )
            ended = np.array([r is not None for r in reset_rows])
            for key, col in fresh.items():
                self.reset_infos[key] = np.where(ended, col, self.reset_infos[key])
        infos["final_observation"] = final_obs
        infos["final_state"] = final_state
        return self._stack_obs(obs_rows), rewards, terms, truncs, infos

    def _fast_step(self, u: dict[str, np.ndarray]) -> tuple[dict, dict, dict, dict, dict]:
        eng = self._engine
        assert eng is not None
        agents = self.possible_agents
        n = self.n_pursuers
        u_p = np.stack([u[f"pursuer_{i}"] for i in range(n)], axis=1)
        if "evader_0" in u:
            u_p = np.concatenate([u_p, u["evader_0"][:, None]], axis=1)
        res = eng.step(u_p)
        rew, term, trunc = res["rewards"], res["terminated"], res["truncated"]
        obs, infos = res["obs"], res["infos"]
        rewards = {a: rew[:, i].copy() for i, a in enumerate(agents)}
        terms = {a: term.copy() for a in agents}
        truncs = {a: trunc.copy() for a in agents}
        ended = np.flatnonzero(term | trunc)
        final_obs = {a: np.zeros((self.num_envs, self._obs_dim), np.float32) for a in agents}
        out: dict[str, Any] = dict(infos)
        final_state = np.zeros((self.num_envs, self.state_space.shape[0]), np.float32)
        if len(ended):
            for a in agents:
                final_obs[a][ended] = obs[a][ended]
            final_state[ended] = eng.state()[ended]
            eng.reset_worlds(ended, None, None)
            fresh = eng.observations(ended)
            for a in agents:
                obs[a][ended] = fresh[a]
            new = eng.infos()
            for key, col in new.items():
                self.reset_infos[key][ended] = col[ended]
        out["final_observation"] = final_obs
        out["final_state"] = final_state
        return obs, rewards, terms, truncs, out

    def _check_actions(self, actions: dict[str, Any]) -> dict[str, np.ndarray]:
        if not isinstance(actions, dict):
            raise ValueError(f"actions must be a dict agent -> (N, 2) array, got {type(actions)}")
        missing = [a for a in self.possible_agents if a not in actions]
        extra = [a for a in actions if a not in self.possible_agents]
        if missing or extra:
            raise ValueError(
                f"actions must have exactly the agents {self.possible_agents}; "
                f"missing {missing}, unknown or extra {extra}"
            )
        agents = self.possible_agents
        try:  # the common case in one array: every agent's (N, 2) commands, all finite
            stacked = np.array([actions[a] for a in agents], dtype=np.float64)
        except (TypeError, ValueError):
            stacked = None
        if (
            stacked is not None
            and stacked.shape == (len(agents), self.num_envs, 2)
            and np.isfinite(stacked).all()
        ):
            return dict(zip(agents, stacked, strict=True))
        out = {}  # else find and name the first bad one
        for a in self.possible_agents:
            try:
                arr = np.asarray(actions[a], dtype=np.float64)
            except (TypeError, ValueError):
                raise ValueError(
                    f"actions[{a!r}] must be a numeric ({self.num_envs}, 2) array, "
                    f"got {type(actions[a]).__name__}"
                ) from None
            if arr.shape != (self.num_envs, 2):
                raise ValueError(
                    f"actions[{a!r}] must have shape ({self.num_envs}, 2) "
                    f"(num_envs, 2), got {arr.shape}"
                )
            bad = ~np.isfinite(arr).all(axis=1)
            if bad.any():
                k = int(np.flatnonzero(bad)[0])
                raise ValueError(f"actions[{a!r}][{k}] (world {k}) is not finite: {arr[k]}")
            out[a] = arr
        return out

    def _stack_obs(self, rows: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
        if len(rows) == 1:  # a view: the env builds fresh observation arrays every step
            return {a: rows[0][a][None] for a in self.possible_agents}
        return {a: np.stack([r[a] for r in rows]) for a in self.possible_agents}

    def _stack_infos(self, rows: list[dict[str, dict]]) -> dict[str, np.ndarray]:
        first = self.possible_agents[0]
        table = np.array([[r[first][key] for key in INFO_KEYS] for r in rows], dtype=np.float64)
        ints = table[:, _INT_COLUMNS].astype(np.int64)  # counts and codes: exact below 2**53
        out = {key: table[:, c] for c, key in enumerate(INFO_KEYS)}
        for c, col in zip(_INT_COLUMNS, ints.T, strict=True):
            out[INFO_KEYS[c]] = col
        return out

    # ------------------------------------------------------------------ extras
    def state(self) -> np.ndarray:
        """``(N, state_dim)`` float32: every world's ``state()``."""
        if not self._reset_done:
            raise RuntimeError("call reset() before state()")
        if self._engine is not None:
            return self._engine.state()
        return np.stack([env.state() for env in self.envs])

    def render(self, index: int = 0) -> np.ndarray | None:
        """Draw world ``index`` (an HxWx3 uint8 array with ``render_mode='rgb_array'``)."""
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
            raise ValueError(f"index must be an integer in [0, {self.num_envs}), got {index!r}")
        if not 0 <= index < self.num_envs:
            raise ValueError(f"index must be in [0, {self.num_envs}), got {index}")
        if self._engine is not None:  # no render_mode: the single env's warning and None
            return self._first.render()
        return self.envs[int(index)].render()

    def close(self) -> None:
        """Close every world; safe to call more than once."""
        for env in self.envs:
            env.close()


def vector_env(num_envs: int, backend: str = "auto", **kwargs: Any) -> PursuitVectorEnv:
    """``num_envs`` worlds of ``parallel_env(**kwargs)`` stepped as one (see the module).

    ``backend``: ``"auto"``, ``"fast"`` or ``"loop"`` (see ``PursuitVectorEnv``).
    """
    return PursuitVectorEnv(num_envs, backend=backend, **kwargs)
