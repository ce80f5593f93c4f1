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
same observations, rewards, flags and infos, bit for bit (one engine).

## Engine
The worlds are the engine's (``pursuit_env.engine.Worlds``), the same code as
``parallel_env`` (the engine at N = 1): a world where no contact is possible this step
is integrated in arrays, the others step through their own pymunk space; observations,
metrics, rewards, infos and the scripted evaders are computed for all worlds at once.
Every keyword is on this path: several evaders, moving obstacles, limited views, every
dynamics model, ``evader_policy`` objects and ``render_mode="rgb_array"``. See
docs/vector.md for the design and the speed.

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
likewise; a centralised value bootstraps a truncation from it). The new episode's reset
infos are ``venv.reset_infos``. The new episode's seed comes from the
world's own random stream, so a run is reproducible from the seed given to ``reset``.

With ``autoreset=False`` (what TorchRL expects: ``pursuit_env.wrappers.torchrl``) a
world that ends stays ended: its rows keep the final step, there is no
``"final_observation"``, and ``step`` refuses to run until ``reset(mask=...)`` has started
the ended worlds again (``venv.done`` says which). ``reset(mask=m)`` resets only the
worlds where ``m`` is True (seeded ``seed + k``, or from their own stream) and returns
every world's current rows, the others' unchanged.

With one evader, agents never die mid-episode (an episode ends for every agent at once),
so every agent's arrays have all N rows at every step. With several evaders
(``n_evaders`` > 1) an evader's agent ends when that evader is
captured or escapes: from the next step until its world's episode ends, its rows of
``obs`` are zeros, of rewards 0, of ``terminations`` True (of ``truncations`` False), and
its actions are ignored (any finite numbers will do); ``venv.active`` (agent -> ``(N,)``
bool) says which agents are still in their world's episode.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import gymnasium
import numpy as np

from pursuit_env.checks import check_action_array, check_fits_memory, check_seed
from pursuit_env.config import EnvConfig
from pursuit_env.engine import Worlds
from pursuit_env.env import PursuitEvasionEnv
from pursuit_env.view import AgentView


class PursuitVectorEnv:
    """``num_envs`` worlds of ``PursuitEvasionEnv(**kwargs)`` (see the module docstring)."""

    def __init__(self, num_envs: int, autoreset: bool = True, **kwargs: Any) -> None:
        """Build ``num_envs`` worlds; keywords are ``parallel_env``'s (EnvConfig fields).

        ``autoreset``: reset an ended world inside the ``step`` that ended it (default),
        or leave it ended until ``reset(mask=...)``.
        """
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
            raise TypeError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if not isinstance(autoreset, bool):
            raise TypeError(f"autoreset must be True or False, got {autoreset!r}")
        if kwargs.get("render_mode") == "human":
            raise ValueError("render_mode='human' opens a window per world; use 'rgb_array'")
        config = EnvConfig.from_kwargs(**kwargs)
        first = PursuitEvasionEnv(config)
        self.num_envs = check_fits_memory(num_envs, "num_envs", world_bytes(first.params))
        self._engine = Worlds(config, self.num_envs)
        self._first = first
        self.config = config
        self.params = first.params
        self.possible_agents: list[str] = list(first.possible_agents)
        self.agents: list[str] = list(self.possible_agents)
        self.n_pursuers = first.n_pursuers
        self.state_space = first.state_space
        self.render_mode = config.render_mode
        self._obs_dim = int(first.observation_space(self.possible_agents[0]).shape[0])
        self._several = first.params.n_evaders > 1
        self.active = {a: np.ones(self.num_envs, bool) for a in self.possible_agents}
        """Agent -> ``(N,)`` bool: whether the agent is still in its world's episode (with
        one evader always all True; module docstring)."""
        self.autoreset = autoreset
        """Whether a world that ends is reset inside the same ``step`` (module docstring)."""
        self.done = np.zeros(self.num_envs, bool)
        """``(N,)`` bool: the worlds whose episode has ended and not been reset (only with
        ``autoreset=False``; always all False with autoreset)."""
        self._reset_done = False
        zeros = np.zeros((len(self.possible_agents), self.num_envs, self._obs_dim), np.float32)
        zeros.setflags(write=False)
        state = np.zeros((self.num_envs, self.state_space.shape[0]), np.float32)
        state.setflags(write=False)
        self._no_final = (dict(zip(self.possible_agents, zeros, strict=True)), state)
        """The final observations and states of a step where no world ended (read-only)."""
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
        self, seed: int | None = None, options: dict | None = None, mask: Any = None
    ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """Reset every world, or those where ``mask`` is True; world k gets seed ``seed + k``.

        ``seed`` None: each reset world continues its own stream. ``options`` is passed to
        every reset world (e.g. ``{"positions": ...}``). ``mask``: ``(N,)`` bool (the
        first reset must reset every world). Returns every world's current observations
        and infos: the reset worlds' new ones, the others' unchanged.
        """
        seed = check_seed(seed)
        ks = self._worlds_of(mask)
        seed = None if seed is None else int(seed)
        eng = self._engine
        eng.reset_worlds(ks, seed, options)
        for a in self.possible_agents:
            self.active[a][ks] = True
        infos = eng.infos()
        obs = eng.observations()
        if len(ks) == self.num_envs:
            self.reset_infos = dict(infos)
        else:
            for key, col in infos.items():
                self.reset_infos[key][ks] = col[ks]
        self._reset_done = True
        self.done[ks] = False
        return obs, infos

    def _worlds_of(self, mask: Any) -> np.ndarray:
        """The indices of the worlds ``mask`` selects (all for None); checks the mask."""
        m = check_mask(mask, self.num_envs, self._reset_done)
        return np.arange(self.num_envs) if m is None else np.flatnonzero(m)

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
        check_steppable(self._reset_done, self.done)
        return self._step(self.check_actions(actions))

    def _step(self, u: np.ndarray) -> tuple[dict, dict, dict, dict, dict]:
        eng = self._engine
        agents = self.possible_agents
        res = eng.advance(u.transpose(1, 0, 2))  # (N, agents, 2) in agent order
        over = res.terminated | res.truncated  # a fresh array
        obs, infos = eng.observations(), eng.infos()
        rows = eng.agent_rows  # the agents' robot rows
        rew = np.ascontiguousarray(res.rewards[:, rows].T, np.float32)  # (agents, N), one copy
        rewards = dict(zip(agents, rew, strict=True))
        # copies: the flags are views of the episode record, which an autoreset clears
        # (ascontiguousarray would return a view at N = 1, where the transpose is contiguous)
        terms = dict(zip(agents, res.robot_terminated[:, rows].T.copy(), strict=True))
        truncs = dict(zip(agents, res.robot_truncated[:, rows].T.copy(), strict=True))
        if self._several:  # agents may end before their world's episode
            still = eng.present[:, rows] & ~over[:, None]
            for i, ag in enumerate(agents):
                self.active[ag][:] = still[:, i] | (over & self.autoreset)
        if not self.autoreset:
            self.done |= over
            return obs, rewards, terms, truncs, infos
        out: dict[str, Any] = infos  # fresh arrays (``info_arrays``)
        if over.any():
            ended = np.flatnonzero(over)
            final_obs = {ag: np.zeros((self.num_envs, self._obs_dim), np.float32) for ag in agents}
            final_state = np.zeros((self.num_envs, self.state_space.shape[0]), np.float32)
            for ag in agents:
                final_obs[ag][ended] = obs[ag][ended]
            final_state[ended] = eng.state()[ended]
            eng.reset_worlds(ended, None, None)
            fresh = eng.observations(ended)
            for ag in agents:
                obs[ag][ended] = fresh[ag]
            new = eng.infos()
            for key, col in new.items():
                self.reset_infos[key][ended] = col[ended]
        else:  # no world ended: the same read-only zeros every step
            final_obs, final_state = self._no_final
        out["final_observation"] = final_obs
        out["final_state"] = final_state
        return obs, rewards, terms, truncs, out

    def check_actions(self, actions: dict[str, Any]) -> np.ndarray:
        """The actions as one ``(agents, N, 2)`` float64 array, checked (``check_actions``)."""
        return check_actions(actions, self.possible_agents, self.num_envs)

    # ------------------------------------------------------------------ extras
    def view(self, k: int, agent: str) -> AgentView:
        """World ``k``'s AgentView of robot ``agent`` now (the single env's ``view``).

        ``agent`` is a pursuer or an evader (also when the evaders are scripted). After an
        autoreset it is the new episode's first view, as ``obs`` is.
        """
        if not self._reset_done:
            raise RuntimeError("call reset() before view()")
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)):
            raise ValueError(f"k must be an integer in [0, {self.num_envs}), got {k!r}")
        if not 0 <= k < self.num_envs:
            raise ValueError(f"k must be in [0, {self.num_envs}), got {k}")
        m = self.params.n_evaders
        robots = (
            *(f"pursuer_{j}" for j in range(self.n_pursuers)),
            *(f"evader_{j}" for j in range(m)),
        )
        if agent not in robots:  # a scripted evader is no agent but has a view
            raise ValueError(f"unknown robot {agent!r}; robots are {list(robots)}")
        return self._engine.view(int(k), agent)

    def state(self) -> np.ndarray:
        """``(N, state_dim)`` float32: every world's ``state()``."""
        if not self._reset_done:
            raise RuntimeError("call reset() before state()")
        return self._engine.state()

    def map_worlds(self, fn: Callable[[Callable[[str], AgentView], Any], Any], data: list) -> list:
        """``[fn(view_k, data[k]) for every world k]``, ``view_k(agent)`` world k's view now.

        A function of each world's views (e.g. a shield on its pursuers' actions), run where
        the worlds are: in a split env (``workers=``) each shard runs it on its own worlds, so
        ``fn`` and the data must pickle. ``data``: one item per world.
        """
        if not self._reset_done:
            raise RuntimeError("call reset() before map_worlds()")
        if len(data) != self.num_envs:
            raise ValueError(
                f"data must hold one item per world ({self.num_envs}), got {len(data)}"
            )
        return [fn(functools.partial(self.view, k), x) for k, x in enumerate(data)]

    def render(self, index: int = 0) -> np.ndarray | None:
        """Draw world ``index`` (an HxWx3 uint8 array with ``render_mode='rgb_array'``)."""
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
            raise ValueError(f"index must be an integer in [0, {self.num_envs}), got {index!r}")
        if not 0 <= index < self.num_envs:
            raise ValueError(f"index must be in [0, {self.num_envs}), got {index}")
        if self.render_mode is None:  # the single env's warning and None
            return self._first.render()
        if not self._reset_done:
            raise RuntimeError("call reset() before render()")
        return self._engine.render(int(index))

    def close(self) -> None:
        """Release the renderers, if any; safe to call more than once."""
        self._engine.close()


def check_mask(mask: Any, num_envs: int, reset_done: bool) -> np.ndarray | None:
    """``mask`` of ``reset(mask=)`` as a ``(num_envs,)`` bool array (None stays None).

    Raises a ValueError for another dtype or shape, and for a partial mask before the
    first reset (``reset_done`` False).
    """
    if mask is None:
        return None
    m = np.asarray(mask)
    if m.dtype != bool or m.shape != (num_envs,):
        raise ValueError(
            f"mask must be a ({num_envs},) bool array (num_envs,), got {m.dtype} of shape {m.shape}"
        )
    if not reset_done and not m.all():
        raise ValueError("the first reset must reset every world (mask all True or None)")
    return m


def check_steppable(reset_done: bool, done: np.ndarray) -> None:
    """RuntimeError unless a ``step`` may run: reset first, no ended world waiting (``done``)."""
    if not reset_done:
        raise RuntimeError("call reset() before step()")
    if done.any():
        ended = np.flatnonzero(done).tolist()
        raise RuntimeError(
            f"worlds {ended[:10]}{'...' if len(ended) > 10 else ''} have ended "
            "(autoreset=False); reset them with reset(mask=venv.done) before step()"
        )


def check_actions(actions: Any, agents: list[str], num_envs: int) -> np.ndarray:
    """``actions`` (agent -> ``(num_envs, 2)`` commands) as one ``(agents, N, 2)`` float64 array.

    Raises a ValueError naming the agent (and the world) of the first bad entry: a
    missing or unknown agent, a wrong shape or dtype (no bool or complex), a non-finite
    value. The input is not modified.
    """
    if not isinstance(actions, dict):
        raise ValueError(f"actions must be a dict agent -> (N, 2) array, got {type(actions)}")
    shape = (num_envs, 2)
    if len(actions) == len(agents) and all(a in actions for a in agents):  # the common case
        raw = [actions[a] for a in agents]
        if all(type(x) is np.ndarray and x.shape == shape and x.dtype.kind in "fiu" for x in raw):
            stacked = np.array(raw, dtype=np.float64)  # in one array
            if np.isfinite(stacked).all():
                return stacked
    missing = [a for a in agents if a not in actions]
    extra = [a for a in actions if a not in agents]
    if missing or extra:
        raise ValueError(
            f"actions must have exactly the agents {agents}; "
            f"missing {missing}, unknown or extra {extra}"
        )
    out = []  # else find and name the first bad one (no bool or complex, as the env)
    for a in agents:
        x = actions[a]
        try:
            arr = np.asarray(x, dtype=np.float64) if np.asarray(x).dtype.kind in "iuf" else None
        except (TypeError, ValueError, OverflowError):
            arr = None
        if arr is None or arr.shape != shape:  # names the dtype or shape
            check_action_array(x, shape, name=f"actions[{a!r}]")
        bad = ~np.isfinite(arr).all(axis=1)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise ValueError(f"actions[{a!r}][{k}] (world {k}) is not finite: {arr[k]}")
        out.append(arr)
    return np.array(out)


WORLD_BYTES = 60_000
"""Resident memory [bytes] of one world beyond its arrays (its pymunk space, policies and
records), an upper estimate from ``benchmarks/vector_step.py``'s N = 1,024 figure."""


def world_bytes(params: Any) -> float:
    """Estimated memory [bytes] of one world of ``params`` in the engine.

    ``WORLD_BYTES`` plus its arrays: state, obstacle distances and nearest points, the
    observation block and the returned copies (float64 and float32 rows of every agent).
    """
    a = params.n_agents
    parts = len(params.scenario.static_parts()) + len(params.scenario.moving_obstacles)
    obs = 6 + 4 * a + 3 * params.config.n_obstacle_obs + a
    return WORLD_BYTES + 8 * (12 * a + 3 * a * parts) + 4 * 4 * a * obs
