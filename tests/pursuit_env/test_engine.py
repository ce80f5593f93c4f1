"""The engine (``pursuit_env.engine``): its free path, every feature, refused starts.

``tests/pursuit_env/test_vector.py`` checks that world k of ``vector_env`` is ``parallel_env`` seeded
S + k (one engine at N worlds and at one); here the free path is checked against the
oracle that steps every world through pymunk, and every keyword runs.
"""

from __future__ import annotations

import numpy as np
import pymunk
import pytest

import pursuit_env
from pursuit_env import INFO_KEYS, engine, freepath
from pursuit_env.physics import CONTACT_KINDS
from tests.conftest import box, drive, scene


def test_free_steps_are_pymunk_bit_for_bit():
    """``freepath.plan_step`` moves a free body with chipmunk's own float operations."""
    rng = np.random.default_rng(0)
    ones = np.ones(1)
    for trial in range(300):
        space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        body = pymunk.Body(1.0, float("inf"))
        space.add(body, pymunk.Circle(body, 0.3))
        p, u = rng.uniform(-50, 50, 2), rng.uniform(-0.7, 0.7, 2)
        if trial % 5 == 0:
            u[trial % 2] = -0.0  # the sign of zero, too
        speed = rng.uniform(0.2, 2.0)
        body.position, body.velocity = tuple(p), tuple(u * speed)
        dt, k = 0.24, 1 + trial % 6
        for _ in range(k):
            space.step(dt / k)
        new = [np.zeros((1, 1, 2)) for _ in range(3)]
        passed = np.zeros(1, bool)
        free = freepath.plan_step(
            u[None, None].copy(), p[None, None].copy(), np.zeros((1, 1, 2)), np.zeros((1, 1, 2)),
            np.zeros((1, 1, 0)), np.zeros((1, 1, 0, 2)), np.ones((1, 1), bool), np.ones(1, bool),
            np.ones(1, np.int64), ones * speed, ones, ones, ones * 0.3, dt, k, 0, np.zeros(0),
            0.01, *new, passed,
        )  # fmt: skip
        assert free == 1 and passed[0]
        assert np.array(tuple(body.position)).tobytes() == new[0][0, 0].tobytes()


class _AllSlow(engine.Worlds):
    """The oracle: every world steps through pymunk at every step (no free path)."""

    def _plan(self, u, present, clean, *new):
        return super()._plan(u, present, np.zeros_like(clean), *new)


def _run(worlds, steps, seed, amp=1.2):
    worlds.reset_worlds(np.arange(worlds.N), seed, None)
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(steps):
        u = rng.uniform(-amp, amp, (worlds.N, len(worlds.agents), 2))
        out = worlds.step(u)
        rows.append((worlds.pos.copy(), worlds.contacts.copy(), out["rewards"].copy()))
        ended = np.flatnonzero(out["terminated"] | out["truncated"])
        if len(ended):
            worlds.reset_worlds(ended, None, None)
    return rows


@pytest.mark.parametrize(
    "kw",
    [
        {"scenario": "two_obstacles", "evader_policy": "random"},
        {"scenario": "dense", "n_pursuers": 4, "evader_policy": "gp"},
        {"scenario": "arena", "dynamics": "triple"},
        {"scenario": "dynamic", "evader_policy": "pfp"},
        {"scenario": "open", "n_evaders": 2, "n_pursuers": 3, "dynamics": "double"},
    ],
    ids=lambda kw: "-".join(str(v) for v in kw.values()),
)
def test_the_free_path_is_the_all_pymunk_oracle(kw):
    """The same positions and contact counts as stepping every world through pymunk.

    A free step performs chipmunk's own float operations; a lagging space catches up
    by taking the arrays' positions. The oracle's spaces never lag: positions agree to
    round-off (chipmunk's contact order can differ after a catch-up), contacts exactly.
    """
    cfg = pursuit_env.config.EnvConfig.from_kwargs(max_cycles=60, **kw)
    fast, slow = engine.Worlds(cfg, 6), _AllSlow(cfg, 6)
    got, want = _run(fast, 120, seed=3), _run(slow, 120, seed=3)
    assert fast.free_count > 0 and slow.free_count == 0
    for t, ((p, c, r), (q, d, s)) in enumerate(zip(got, want, strict=True)):
        assert np.array_equal(c, d), f"step {t}: contacts {c.tolist()} vs {d.tolist()}"
        np.testing.assert_allclose(p, q, rtol=0, atol=1e-9, err_msg=f"step {t}")
        np.testing.assert_allclose(r, s, rtol=0, atol=1e-6, err_msg=f"step {t}")


def test_most_world_steps_are_free_in_two_obstacles():
    venv = pursuit_env.vector_env(num_envs=16, scenario="two_obstacles", evader_policy="random")
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(20):
        venv.step({a: rng.uniform(-1, 1, (16, 2)) for a in venv.possible_agents})
    eng = venv._engine
    assert eng.free_count > 4 * eng.slow_count


class _Walker:
    """A Policy object (not a registered name): walks in a fixed direction."""

    def __init__(self, d=(0.6, -0.2)):
        self.d = np.array(d)

    def reset(self, seed=None):
        self.seed = seed

    def act(self, view):
        return self.d.copy()


FEATURES = {
    "moving obstacles": {"scenario": "dynamic", "evader_policy": "gp"},
    "limited views": {
        "scenario": "dense",
        "limited_views": True,
        "sensing_range": 3.0,
        "comm_range": 4.0,
        "comm_hops": 1,
        "position_noise": 0.05,
        "evader_policy": "mcp",
    },
    "policy object": {"scenario": "two_obstacles", "evader_policy": _Walker()},
    "render": {"scenario": "open", "render_mode": "rgb_array"},
    "several evaders, moving": {"scenario": "dynamic", "n_evaders": 2, "n_pursuers": 3},
    "triple": {"scenario": "arena", "dynamics": "triple", "evader_policy": "pfp"},
}


@pytest.mark.parametrize("name", sorted(FEATURES))
def test_every_keyword_runs_on_the_engine_world_k_is_parallel_env(name):
    """Each feature in ``vector_env``: world k's steps are ``parallel_env``'s (seed S + k)."""
    kw = dict(FEATURES[name], max_cycles=30)
    n = 3
    venv = pursuit_env.vector_env(num_envs=n, **kw)
    singles = [pursuit_env.parallel_env(**kw) for _ in range(n)]
    obs, _ = venv.reset(seed=11)
    for k, e in enumerate(singles):
        o, _ = e.reset(seed=11 + k)
        for a in venv.possible_agents:
            assert np.array_equal(obs[a][k], o[a])
    rng = np.random.default_rng(1)
    for t in range(30):
        acts = {a: rng.uniform(-1, 1, (n, 2)) for a in venv.possible_agents}
        obs, rew, term, trunc, infos = venv.step(acts)
        for k, e in enumerate(singles):
            if not e.agents:
                continue
            o, r, te, tr, i = e.step({a: acts[a][k] for a in e.agents})
            done = not e.agents
            for a in o:
                row = infos["final_observation"][a][k] if done else obs[a][k]
                assert np.array_equal(row, o[a]), f"{name} step {t} world {k} {a}"
                assert rew[a][k] == np.float32(r[a])
                assert term[a][k] == te[a] and trunc[a][k] == tr[a]
            first = next(iter(i))
            for key in INFO_KEYS:
                assert np.array_equal(infos[key][k], i[first][key]), (name, t, key)
            if not done:
                for a in venv.possible_agents:
                    assert _same_view(venv.view(k, a), e.view(a)), (name, t, k, a)
    if kw.get("render_mode"):
        frame = venv.render(1)
        assert frame.shape[2] == 3 and frame.dtype == np.uint8
        assert np.array_equal(frame, singles[1].render()) or not singles[1].agents


def _same_view(a, b):
    for f in a.__dataclass_fields__:
        x, y = getattr(a, f), getattr(b, f)
        if isinstance(x, tuple):
            if len(x) != len(y) or not all(np.array_equal(u, v) for u, v in zip(x, y, strict=True)):
                return False
        elif not np.array_equal(x, y):
            return False
    return True


def test_reset_with_given_positions_and_bad_positions():
    pos = [[2.0, 2.0], [4.0, 2.0], [2.0, 4.0], [16.0, 16.0]]
    venv = pursuit_env.vector_env(num_envs=2, scenario="two_obstacles", evader_policy="gp")
    venv.reset(seed=1, options={"positions": pos})
    assert np.array_equal(venv._engine.pos, np.array([pos, pos], float))
    venv.step({a: np.full((2, 2), 0.5) for a in venv.possible_agents})
    before = venv.state().copy()
    with pytest.raises(ValueError, match=r"options\['positions'\]"):
        venv.reset(options={"positions": [[0.0, 0.0]]})
    assert np.array_equal(venv.state(), before)  # a bad reset leaves the worlds as they were


@pytest.mark.filterwarnings("ignore:scenario test")  # its limit misses half the spawn box
@pytest.mark.parametrize("m", [1, 2])
def test_a_refused_random_start_leaves_every_world_alone(m):
    """A space limit that misses half the evaders' spawn box: starts outside it are refused.

    A refused reset changes no world, not even those before the one refused: the next
    episodes are those of a vector env that never tried.
    """
    sc = scene(spawn_box=[0, 0, 20, 20], space_limit=[-1, -1, 21, 10])
    kw = {"scenario": sc, "n_pursuers": 2, "n_evaders": m, "evader_policy": "random"}
    given = {"positions": [[10.0, 2.0], [15.0, 2.0]] + [[1.0, 1.0 + j] for j in range(m)]}

    def refused(seed):
        try:
            pursuit_env.parallel_env(**kw).reset(seed=seed)
        except ValueError:
            return True
        return False

    bad = next(s for s in range(500) if not refused(s) and refused(s + 1))

    def run(attempt):
        venv = pursuit_env.vector_env(num_envs=3, **kw)
        venv.reset(seed=1000, options=given)
        venv.step({a: np.full((3, 2), 0.3, np.float32) for a in venv.agents})
        if attempt:
            with pytest.raises(ValueError, match="outside scenario test: space_limit"):
                venv.reset(seed=bad)
        steps = [venv.reset(options=given)[0]]  # each world's stream goes on
        acts = {a: np.full((3, 2), 0.3, np.float32) for a in venv.possible_agents}
        for _ in range(5):
            steps.append(venv.step({a: acts[a] for a in venv.agents})[0])
        return steps

    untried, got = run(False), run(True)
    for a, b in zip(got, untried, strict=True):
        assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


def test_reset_checks_the_seed_and_warns_of_unknown_options():
    env = pursuit_env.parallel_env(scenario="open")
    venv = pursuit_env.vector_env(num_envs=2, scenario="open")
    for reset in (env.reset, venv.reset):
        for bad in (-5, "7", 1.5, True):
            with pytest.raises(ValueError, match="seed must be an int >= 0"):
                reset(seed=bad)
        with pytest.warns(UserWarning, match=r"unknown key\(s\) 'bogus_option'.*positions"):
            reset(seed=0, options={"bogus_option": 1})
    with pytest.raises(ValueError, match=r"num_envs=\d+ needs"):
        pursuit_env.vector_env(num_envs=10**12)
    venv.reset(seed=0)
    for bad in (np.ones((2, 2), complex), np.ones((2, 2), bool)):
        with pytest.raises(ValueError, match="real numbers"):
            venv.step(dict.fromkeys(venv.possible_agents, bad))


def test_the_contact_log_names_the_pairs_pymunk_reports():
    """Two pursuers driven into each other, a third into a wall: both pairs, once each."""
    sc = scene(obstacles=[box(5, -5, 6, 5)], spawn_box=[-20, -20, 20, 20])
    env = pursuit_env.parallel_env(scenario=sc, n_pursuers=3, capture_radius=0.0, max_time=1e6)
    env.reset(seed=0, options={"positions": [[-10, 8], [-8, 8], [3.5, 0], [-15, -15]]})
    drive(env, {"pursuer_0": [1, 0], "pursuer_1": [-1, 0], "pursuer_2": [1, 0],
                "evader_0": [0, 0]}, 20)  # fmt: skip
    log = env.contact_log()
    kinds = [CONTACT_KINDS[k] for k in log[:, 1]]
    assert sorted(zip(kinds, log[:, 2].tolist(), log[:, 3].tolist(), strict=True)) == [
        ("pursuer_obstacle", 2, -1), ("pursuer_pursuer", 0, 1),
    ]  # fmt: skip
    info = env.test_info
    assert info["contacts_pursuer_obstacle"] == 1 and info["contacts_pursuer_pursuer"] == 1
    assert (log[:, 0] >= 1).all() and (log[:, 0] <= 20).all()
    env.reset(seed=1)
    assert env.contact_log().shape == (0, 4)
