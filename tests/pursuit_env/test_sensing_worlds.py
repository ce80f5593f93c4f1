"""Sensing over N worlds (pursuit_env.sensing.SensingWorlds) against the one-world oracle.

Real episodes are recorded from an env with full views (true positions, obstacle
distances, the robots in play and every full view, step by step); the same data go to
the one-world reference (tests/sensing_oracle.py), one per episode, and to one
``SensingWorlds`` stepping several episodes at once (one a world, a world restarted
mid-way, a world left idle), and the limited views must be equal field by field, bit
for bit.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import pursuit_env
from pursuit_env.geometry import EdgeSet
from pursuit_env.sensing import EXACT, UNKNOWN, SensingWorlds
from pursuit_env.view import AgentView
from tests.sensing_oracle import SensingState as Oracle
from tests.sensing_oracle import _hops

FIELDS = [f.name for f in dataclasses.fields(AgentView)]

CONFIGS = {
    "dynamic-relay-noise": {
        "scenario": "dynamic",
        "limited_views": True,
        "sensing_range": 3.0,
        "comm_range": 5.0,
        "comm_hops": 2,
        "position_noise": 0.05,
    },
    "dense-relay": {
        "scenario": "dense",
        "limited_views": True,
        "sensing_range": 2.5,
        "comm_range": 6.0,
        "comm_hops": 1,
    },
    "dynamic-no-relay": {
        "scenario": "dynamic",
        "limited_views": True,
        "sensing_range": 2.0,
        "comm_range": 4.0,
        "comm_hops": 0,
        "position_noise": 0.1,
    },
    "noise-only": {"scenario": "dynamic", "position_noise": 0.2},
}


@dataclasses.dataclass
class Episode:
    seed: int
    frames: list[tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, AgentView]]]
    """Per step (reset included): positions, obstacle distances, present, full views."""


def _part_distances(view: AgentView, pos: np.ndarray) -> np.ndarray:
    """``(A, P)`` [m]: each robot's distance to every part of a full view (static, moving)."""
    parts = [*view.obstacles, *view.moving_obstacles]
    return EdgeSet(parts).distances(pos)[0] if parts else np.zeros((len(pos), 0))


def _record(seed: int, steps: int, scenario: str) -> Episode:
    """An episode of 2 evaders under random-ish commands, with full views."""
    env = pursuit_env.parallel_env(scenario=scenario, n_evaders=2)
    env.reset(seed=seed)
    rng = np.random.default_rng(1000 + seed)
    names = env.possible_agents
    frames = []
    for _ in range(steps):
        if not env.agents:
            break
        pos = env.robot_state()[0]
        present = np.array([a in env.agents for a in names])
        views = {a: env.view(a) for a in names}
        frames.append((pos, _part_distances(views[names[0]], pos), present, views))
        acts = {}
        for a in env.agents:  # pursuers chase the nearest evader, noisily: some get caught
            i = names.index(a)
            if a.startswith("pursuer"):
                ev = [names.index(e) for e in env.agents if e.startswith("evader")]
                d = pos[ev] - pos[i]
                aim = d[np.argmin(np.hypot(d[:, 0], d[:, 1]))]
                acts[a] = aim / (np.linalg.norm(aim) + 1e-9) + rng.normal(0.0, 0.7, 2)
            else:
                acts[a] = rng.uniform(-1.0, 1.0, 2)
        env.step(acts)
    return Episode(seed, frames)


def _params(config: dict):
    env = pursuit_env.parallel_env(n_evaders=2, **config)
    env.reset(seed=0)
    return env.params


def assert_same_view(got: AgentView, want: AgentView) -> None:
    """Field by field, arrays bit for bit (dtype, shape, bytes, read-only flag)."""
    for name in FIELDS:
        a, b = getattr(got, name), getattr(want, name)
        if isinstance(b, np.ndarray):
            assert isinstance(a, np.ndarray), name
            assert (a.dtype, a.shape, a.flags.writeable) == (b.dtype, b.shape, b.flags.writeable)
            assert a.tobytes() == b.tobytes(), name
        elif isinstance(b, tuple) and b and isinstance(b[0], np.ndarray):
            assert isinstance(a, tuple) and len(a) == len(b), name
            for x, y in zip(a, b, strict=True):
                assert x.shape == y.shape and x.tobytes() == y.tobytes(), name
        else:
            assert a == b, name


def _assert_state(
    worlds: SensingWorlds, k: int, oracle: Oracle, pos: np.ndarray, present: np.ndarray
) -> None:
    """World k's arrays against the oracle's knowledge, noise, memory, parts and hops."""
    n, a = worlds.n, worlds.n_agents
    d = pos[:n, None, :] - pos[None, :n, :]
    adjacent = (np.hypot(d[..., 0], d[..., 1]) <= oracle.comm_range) & present[:n]
    adjacent &= present[:n, None]
    np.fill_diagonal(adjacent, False)
    k_hops = oracle.comm_hops if oracle.comm_range > 0 else 0
    assert np.array_equal(worlds.hops[k], _hops(adjacent, k_hops))
    assert worlds.offsets[k].tobytes() == np.asarray(oracle._offsets, float).tobytes()
    assert np.array_equal(worlds.seen_parts[k], oracle._seen_parts)
    for i in range(n):
        know = oracle.knowledge[i]
        row = np.full(a, UNKNOWN)
        for j, s in know.source.items():
            row[j] = s
        assert np.array_equal(worlds.source[k, i], row), (k, i)
        assert know.known == np.flatnonzero(worlds.source[k, i] != UNKNOWN).tolist()
        mem = oracle.memory[f"pursuer_{i}"]
        for e in range(a - n):
            name = f"evader_{e}"
            assert bool(worlds.has_memory[k, i, e]) == (name in mem), (k, i, e)
            if name in mem:
                assert worlds.memory[k, i, e].tobytes() == mem[name].tobytes()


class Tally:
    """How much of the semantics the episodes reached (so the test is not vacuous)."""

    def __init__(self) -> None:
        self.views = self.as_is = self.dropped = self.remembered = self.noisy = 0
        self.partial = self.heard = self.relayed = self.same_parts = 0

    def add(self, full: AgentView, cut: AgentView, worlds: SensingWorlds, k: int) -> None:
        self.views += 1
        self.as_is += cut is full
        self.partial += len(full.agent_names) < worlds.n_agents
        if full.role != "pursuer":
            return
        self.dropped += len(cut.agent_names) < len(full.agent_names)
        i = worlds.row[full.agent]
        src = worlds.source[k, i]
        hop = worlds.hops[k, i]
        self.heard += int(((hop >= 1) & (hop <= worlds.max_hops)).any())
        self.relayed += int(((src >= 0) & (src != i)).any())  # a teammate's reading
        for r, a in enumerate(cut.agent_names):
            j = worlds.row[a]
            if src[j] == UNKNOWN:
                self.remembered += 1
            elif src[j] != EXACT and worlds.noise > 0:
                self.noisy += not np.array_equal(
                    cut.positions[r], full.positions[full.agent_names.index(a)]
                )


def _run(config: dict, schedule: list[list[Episode]], use_ks_none: bool = True) -> Tally:
    """Step every world's episodes together through one SensingWorlds and the oracles.

    ``schedule[k]``: world k's episodes, one after the other (the next one starts, via
    ``start([k])``, the step after the previous one's last frame); a world whose
    episodes are over stays idle (not observed).
    """
    params = _params(config)
    big = len(schedule)
    worlds = SensingWorlds(params, big)
    tally = Tally()
    # each world's timeline: (episode, frame index) per global step
    timeline = [[(ep, t) for ep in eps for t in range(len(ep.frames))] for eps in schedule]
    length = max(len(tl) for tl in timeline)
    oracles: list[Oracle | None] = [None] * big
    prev: dict[tuple[int, str], tuple[AgentView, AgentView]] = {}
    a_all = params.n_agents
    for step in range(length):
        live = [k for k in range(big) if step < len(timeline[k])]
        fresh = [k for k in live if timeline[k][step][1] == 0]
        if fresh:
            eps = [timeline[k][step][0] for k in fresh]
            worlds.start(fresh, [np.random.default_rng(ep.seed) for ep in eps])
            for k, ep in zip(fresh, eps, strict=True):
                oracles[k] = Oracle.start(params, np.random.default_rng(ep.seed))
                for key in [key for key in prev if key[0] == k]:
                    del prev[key]
        n_parts = timeline[live[0]][step][0].frames[0][1].shape
        pos = np.zeros((big, a_all, 2))
        odist = np.zeros((big, *n_parts))
        present = np.zeros((big, a_all), dtype=bool)
        for k in live:
            ep, t = timeline[k][step]
            pos[k], odist[k], present[k], _ = ep.frames[t]
        if use_ks_none and len(live) == big:
            worlds.observe(pos, odist, present)
        else:
            worlds.observe(pos, odist, present, ks=live)
        for k in live:
            ep, t = timeline[k][step]
            p, d, pr, views = ep.frames[t]
            oracle = oracles[k]
            assert oracle is not None
            oracle.observe(p, d, np.flatnonzero(pr))
            _assert_state(worlds, k, oracle, p, pr)
            for agent, full in views.items():
                want = oracle.limit(full)
                got = worlds.limit(k, full)
                assert (got is full) == (want is full), (k, step, agent)
                assert_same_view(got, want)
                before = prev.get((k, agent))
                if before is not None:  # the parts tuples' identity, step after step
                    assert (got.obstacles is before[0].obstacles) == (
                        want.obstacles is before[1].obstacles
                    )
                    tally.same_parts += got.obstacles is before[0].obstacles
                prev[(k, agent)] = (got, want)
                tally.add(full, got, worlds, k)
    return tally


@pytest.fixture(scope="module")
def episodes() -> dict[tuple[str, int], Episode]:
    out = {}
    for scenario, steps in (("dynamic", 70), ("dense", 100)):
        for seed in range(5):
            out[(scenario, seed)] = _record(seed, steps, scenario)
    return out


def _schedule(episodes, scenario):
    e = [episodes[(scenario, s)] for s in range(5)]
    short = Episode(e[2].seed, e[2].frames[:12])  # world 2 restarts mid-way...
    idle = Episode(e[4].seed, e[4].frames[:9])  # ...and world 3 stops early
    return [[e[0]], [e[1]], [short, e[3]], [idle]]


@pytest.mark.parametrize("name", list(CONFIGS))
def test_worlds_match_the_oracle_bit_for_bit(episodes, name):
    config = CONFIGS[name]
    tally = _run(config, _schedule(episodes, config["scenario"]))
    assert tally.views > 500 and tally.partial > 0  # an evader left in some world
    if config.get("limited_views"):
        assert tally.dropped > 0 and tally.remembered > 0 and tally.same_parts > 0
    else:
        assert tally.dropped == 0 and tally.remembered == 0
    if config.get("position_noise"):
        assert tally.noisy > 0 and tally.as_is < tally.views
    if config.get("comm_hops", 0) > 0:
        assert tally.heard > 0 and tally.relayed > 0
    if name == "dense-relay":
        assert tally.as_is > 0  # noiseless views that hold everything come back as they are


def test_one_world_at_a_time_matches_too(episodes):
    """N = 1 (the single env's size), and ks given for every step."""
    config = CONFIGS["dynamic-relay-noise"]
    e = episodes[("dynamic", 0)]
    _run(config, [[e, episodes[("dynamic", 1)]]], use_ks_none=False)


def test_the_comparison_can_fail(episodes):
    """Another noise seed in one world, or a dropped memory: the checks above catch it."""
    config = CONFIGS["dynamic-relay-noise"]
    e = episodes[("dynamic", 0)]
    wrong = Episode(e.seed + 1, e.frames)
    params = _params(config)
    worlds = SensingWorlds(params, 1)
    worlds.start([0], [np.random.default_rng(wrong.seed)])
    oracle = Oracle.start(params, np.random.default_rng(e.seed))
    p, d, pr, views = e.frames[0]
    worlds.observe(p[None], d[None], pr[None])
    oracle.observe(p, d, np.flatnonzero(pr))
    with pytest.raises(AssertionError):
        _assert_state(worlds, 0, oracle, p, pr)
    with pytest.raises(AssertionError):
        for full in views.values():
            assert_same_view(worlds.limit(0, full), oracle.limit(full))
    # the same seed, then a world that forgets where the evaders are
    worlds.start([0], [np.random.default_rng(e.seed)])
    worlds.observe(p[None], d[None], pr[None])
    _assert_state(worlds, 0, oracle, p, pr)
    worlds.has_memory[0] = False
    with pytest.raises(AssertionError):
        _assert_state(worlds, 0, oracle, p, pr)


def test_the_env_limits_its_views_as_the_oracle(episodes):
    """The env (its SensingState on SensingWorlds) against the oracle on its own rng."""
    config = CONFIGS["dynamic-relay-noise"]
    full_env = pursuit_env.parallel_env(  # the same world, full views
        scenario="dynamic", n_evaders=2, sensing_range=config["sensing_range"]
    )
    env = pursuit_env.parallel_env(n_evaders=2, **config)
    seed = 3
    full_env.reset(seed=seed)
    env.reset(seed=seed)
    oracle = Oracle.start(env.params, np.random.default_rng(seed))  # the env's first child
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(40):
        if not env.agents:
            break
        pos = env.robot_state()[0]
        assert np.array_equal(pos, full_env.robot_state()[0])
        present = [env.possible_agents.index(a) for a in env.agents]
        oracle.observe(pos, _part_distances(full_env.view(env.possible_agents[0]), pos), present)
        for a in env.possible_agents:
            assert_same_view(env.view(a), oracle.limit(full_env.view(a)))
            checked += 1
        acts = {a: rng.uniform(-1.0, 1.0, 2) for a in env.agents}
        env.step(acts)
        full_env.step(acts)
    assert checked > 100


def test_start_and_observe_check_their_input():
    params = _params(CONFIGS["dense-relay"])
    worlds = SensingWorlds(params, 3)
    a = params.n_agents
    pos = np.zeros((3, a, 2))
    odist = np.ones((3, a, 4))
    present = np.ones((3, a), dtype=bool)
    with pytest.raises(RuntimeError):
        worlds.observe(pos, odist, present)  # never started
    worlds.start([0, 1, 2], [np.random.default_rng(s) for s in range(3)])
    with pytest.raises(ValueError):
        worlds.observe(pos[:2], odist, present)
    with pytest.raises(ValueError):
        worlds.observe(pos, odist[:, :1], present)
    with pytest.raises(ValueError):
        worlds.start([0, 1], [np.random.default_rng(0)])
    with pytest.raises(ValueError):
        worlds.start([3], [np.random.default_rng(0)])
    for bad in (0, -1, 2.0, True):
        with pytest.raises(ValueError):
            SensingWorlds(params, bad)
