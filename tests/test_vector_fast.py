"""The batched engine (``vector_env``'s default backend) against the per-world loop.

Every comparison is bit for bit (``np.array_equal``): observations, rewards, flags,
infos, final observations, reset infos and ``state()``, through autoresets.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pymunk
import pytest

import pursuit_env
from pursuit_env import INFO_KEYS, batched, geometry, metrics
from pursuit_env.geometry import signed_distance_to_hull
from tests import test_vector as suite
from tests.conftest import DYNAMICS, SCENARIOS, scene


def _pair(n, **kw):
    fast = pursuit_env.vector_env(num_envs=n, backend="fast", **kw)
    loop = pursuit_env.vector_env(num_envs=n, backend="loop", **kw)
    return fast, loop


def _same(a, b, what):
    if isinstance(a, tuple):
        assert len(a) == len(b), what
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _same(x, y, f"{what}[{i}]")
        return
    if isinstance(a, dict):
        assert a.keys() == b.keys(), what
        for key in a:
            _same(a[key], b[key], f"{what}[{key!r}]")
        return
    assert np.asarray(a).dtype == np.asarray(b).dtype, what
    assert np.array_equal(a, b), f"{what} differs: {a} vs {b}"


def _compare(steps, n=3, seed=5, amp=1.2, **kw):
    """Run fast and loop side by side with the same random actions; return fast."""
    fast, loop = _pair(n, **kw)
    _same(fast.reset(seed=seed), loop.reset(seed=seed), "reset")
    _same(fast.state(), loop.state(), "state")
    rng = np.random.default_rng(seed)
    ended = 0
    for t in range(steps):
        acts = {a: rng.uniform(-amp, amp, (n, 2)).astype(np.float32) for a in fast.possible_agents}
        out_f, out_l = fast.step(acts), loop.step(acts)
        for name, a, b in zip(("obs", "rew", "term", "trunc", "infos"), out_f, out_l, strict=True):
            _same(a, b, f"step {t} {name}")
        _same(fast.reset_infos, loop.reset_infos, f"step {t} reset_infos")
        _same(fast.state(), loop.state(), f"step {t} state")
        ended += int((out_f[2]["pursuer_0"] | out_f[3]["pursuer_0"]).sum())
    assert fast.backend == ("loop" if kw.get("scenario") == "dynamic" else "fast")
    if fast.backend == "fast":
        assert fast._engine.replay_mismatches == 0
    return fast, ended


# ------------------------------------------------------------------ primitives
def test_free_substeps_are_pymunk_bit_for_bit():
    rng = np.random.default_rng(0)
    for trial in range(300):
        space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        body = pymunk.Body(1.0, float("inf"))
        space.add(body, pymunk.Circle(body, 0.3))
        p, v = rng.uniform(-50, 50, 2), rng.uniform(-0.5, 0.5, 2)
        if trial % 5 == 0:
            v[trial % 2] = -0.0  # the sign of zero, too
        body.position, body.velocity = tuple(p), tuple(v)
        h, k = 0.24 / 4, 1 + trial % 6
        for _ in range(k):
            space.step(h)
        q = batched.free_substeps(p[None], v[None], h, k)[0]
        assert np.array(tuple(body.position)).tobytes() == q.tobytes()
        assert np.array(tuple(body.velocity)).tobytes() == (v * 1.0 + 0.0).tobytes()


def test_py_hypot_is_math_hypot_bit_for_bit():
    rng = np.random.default_rng(1)
    for scale in (1e-6, 1e-2, 1.0, 30.0, 1e4):
        x, y = rng.uniform(-scale, scale, (2, 20000))
        y[:50] = 0.0
        x[:10] = 0.0
        got = geometry.py_hypot(x, y)
        want = np.array([math.hypot(a, b) for a, b in zip(x.tolist(), y.tolist(), strict=True)])
        assert got.tobytes() == want.tobytes()
    assert (geometry.py_hypot(x, y) != np.hypot(x, y)).any()  # np.hypot is not the same


def test_py_square_is_python_pow_bit_for_bit():
    rng = np.random.default_rng(2)
    x = rng.uniform(-40, 40, 100000)
    want = np.array([v**2 for v in x.tolist()])
    assert geometry.py_square(x).tobytes() == want.tobytes()
    assert (x * x != want).any()  # x * x is not the same
    f = x.reshape(400, 250).T  # any memory layout (here Fortran order)
    assert (
        geometry.py_square(f).tobytes() == np.ascontiguousarray(want.reshape(400, 250).T).tobytes()
    )


@pytest.mark.parametrize("n", [3, 4, 6])
def test_hull_signed_distance_is_geometry_bit_for_bit(n):
    rng = np.random.default_rng(n)
    pp = rng.uniform(0, 10, (4000, n, 2))
    pe = rng.uniform(-2, 12, (4000, 2))
    pp[:5, 1] = pp[:5, 0]  # duplicates and collinear triples: left to the reference
    pp[5:10, 2] = (pp[5:10, 0] + pp[5:10, 1]) / 2
    got, ok = geometry.signed_distance_to_hull_batch(pe, pp)
    assert not ok[:10].any() and ok[10:].mean() > 0.99
    want = np.array([signed_distance_to_hull(e, p) for e, p in zip(pe, pp, strict=True)])
    assert np.array_equal(got[ok], want[ok])
    assert (got[ok] < 0).any() and (got[ok] > 0).any()  # inside and outside both seen


# ------------------------------------------------------------------ fast == loop
@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("dynamics", DYNAMICS)
@pytest.mark.parametrize("evader", [None, "random"])
def test_fast_equals_loop_with_autoreset(scenario, dynamics, evader):
    kw = {"scenario": scenario, "dynamics": dynamics, "max_cycles": 12}
    if evader:
        kw["evader_policy"] = evader
    _, ended = _compare(30, **kw)
    assert ended >= 6  # every world autoreset at least twice


@pytest.mark.parametrize("evader", ["gp", "pfp", "mcp"])
def test_fast_equals_loop_for_each_scripted_evader(evader):
    fast, _ = _compare(40, scenario="dense", evader_policy=evader, max_cycles=25)
    kind = fast._engine.evaders.kind
    assert kind == ("generic" if evader == "mcp" else "batched")


def test_fast_equals_loop_with_every_reward_term_and_end_on_contact():
    kw = {
        "scenario": "dense",
        "reward_own_progress": 0.5,
        "reward_clearance": 0.3,
        "reward_encirclement": 0.7,
        "end_on_contact": True,
        "max_cycles": 40,
    }
    _, ended = _compare(60, n=4, amp=3.0, **kw)
    assert ended > 0


def test_contact_heavy_worlds_replay_and_stay_exact():
    """arena with triple integrators: robots press on walls and on each other."""
    fast, _ = _compare(120, n=4, scenario="arena", dynamics="triple", max_cycles=120)
    eng = fast._engine
    assert eng.free_count > 0 and eng.slow_count > 0 and eng.replayed > 0
    assert eng.replay_mismatches == 0


def test_most_world_steps_are_free_in_two_obstacles_and_backends():
    venv = pursuit_env.vector_env(num_envs=16, scenario="two_obstacles", evader_policy="random")
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(20):
        venv.step({a: rng.uniform(-1, 1, (16, 2)) for a in venv.possible_agents})
    eng = venv._engine
    assert venv.backend == "fast" and eng.free_count > 4 * eng.slow_count
    assert pursuit_env.vector_env(num_envs=2, scenario="dynamic").backend == "loop"
    assert pursuit_env.vector_env(num_envs=2, render_mode="rgb_array").backend == "loop"
    assert pursuit_env.vector_env(num_envs=2, backend="loop").backend == "loop"
    assert pursuit_env.vector_env(num_envs=2).backend == "loop"  # auto: few worlds
    assert pursuit_env.vector_env(num_envs=2, backend="fast").backend == "fast"
    assert pursuit_env.vector_env(num_envs=pursuit_env.vector.AUTO_FAST_MIN).backend == "fast"
    with pytest.raises(ValueError, match="backend"):
        pursuit_env.vector_env(num_envs=2, backend="gpu")


def test_fast_keys_and_dtypes_are_the_loops():
    fast, loop = _pair(2, scenario="open", evader_policy="gp")
    of, inf_f = fast.reset(seed=0)
    _, inf_l = loop.reset(seed=0)
    assert list(inf_f) == list(INFO_KEYS) == list(inf_l)
    assert all(of[a].dtype == np.float32 for a in fast.possible_agents)


@pytest.mark.full
@pytest.mark.parametrize("scenario", [s for s in SCENARIOS if s != "dynamic"])
@pytest.mark.parametrize("dynamics", DYNAMICS)
def test_fast_equals_loop_many_seeds(scenario, dynamics):
    for seed in range(6):
        evader = [None, "random", "gp"][seed % 3]
        kw = {"scenario": scenario, "dynamics": dynamics, "max_cycles": 150}
        if evader:
            kw["evader_policy"] = evader
        _compare(300, n=6, seed=seed, **kw)


# ------------------------------------------------------------------ test_vector.py, fast
@pytest.fixture
def fast_backend(monkeypatch):
    """``pursuit_env.vector_env`` with ``backend="fast"`` (test_vector.py uses 3 worlds)."""
    make = pursuit_env.vector_env

    def fast(num_envs, **kw):
        venv = make(num_envs, backend="fast", **kw)
        supported = kw.get("scenario") != "dynamic" and "render_mode" not in kw
        assert venv.backend == ("fast" if supported else "loop")
        return venv

    monkeypatch.setattr(pursuit_env, "vector_env", fast)


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("dynamics", DYNAMICS)
@pytest.mark.parametrize("evader", [None, "gp"])
def test_vector_suite_world_k_on_fast_backend(fast_backend, scenario, dynamics, evader):
    suite.test_world_k_is_parallel_env_seeded_s_plus_k(scenario, dynamics, evader)


def test_vector_suite_rest_on_fast_backend(fast_backend):
    suite.test_autoreset_same_step_and_reproducible()
    for params in suite.test_bad_actions_raise_and_no_world_moves.pytestmark[0].args[1]:
        suite.test_bad_actions_raise_and_no_world_moves(*params)
    suite.test_bad_construction_and_order_of_calls()
    suite.test_spaces_are_the_single_world_ones_and_render_one_world()


def test_without_replays_contacts_drift(monkeypatch):
    """The replays are needed: skip them (move bodies only) and arena drifts from the loop."""
    monkeypatch.setattr(batched, "CATCH_UP", 0)
    monkeypatch.setattr(batched.BatchedWorlds, "_risky", lambda self, ks, reach: ks < 0)
    with pytest.raises(AssertionError, match="differs"):
        _compare(60, n=8, seed=0, scenario="arena", dynamics="triple", evader_policy="random")


def test_reset_with_given_positions_and_bad_positions():
    pos = [[2.0, 2.0], [4.0, 2.0], [2.0, 4.0], [16.0, 16.0]]
    fast, loop = _pair(2, scenario="two_obstacles", evader_policy="gp")
    _same(
        fast.reset(seed=1, options={"positions": pos}),
        loop.reset(seed=1, options={"positions": pos}),
        "reset with positions",
    )
    acts = {a: np.full((2, 2), 0.5) for a in fast.possible_agents}
    _same(fast.step(acts), loop.step(acts), "step")
    before = fast.state().copy()
    for venv in (fast, loop):
        with pytest.raises(ValueError, match=r"options\['positions'\]"):
            venv.reset(options={"positions": [[0.0, 0.0]]})
    assert np.array_equal(fast.state(), before)  # a bad reset leaves the worlds as they were


# ------------------------------------------------------------------ several evaders
def _views_same(fast, loop, k, names, what):
    """World k's AgentView of every robot, field by field (partial views included)."""
    for a in names:
        vf, vl = fast.view(k, a), loop.view(k, a)
        for f in dataclasses.fields(vf):
            x, y = getattr(vf, f.name), getattr(vl, f.name)
            if isinstance(x, tuple) and x and isinstance(x[0], np.ndarray):
                assert len(x) == len(y), f"{what} view {a} {f.name}"
                for p, q in zip(x, y, strict=True):
                    assert np.array_equal(p, q), f"{what} view {a} {f.name}"
            elif isinstance(x, np.ndarray):
                assert x.dtype == y.dtype and np.array_equal(x, y), f"{what} view {a} {f.name}"
            else:
                assert x == y, f"{what} view {a} {f.name}: {x} vs {y}"


def _chase(state, n, m, rng, amp):
    """Pursuer commands ``(n, N, 2)``: at the nearest evader in play, plus noise."""
    big = len(state)
    pos = state[:, : 2 * (n + m)].reshape(big, n + m, 2).astype(np.float64)
    flags = state[:, -m:] > 0.5
    d = pos[:, n:, None] - pos[:, None, :n]  # (N, m, n, 2)
    dist = np.where(flags[:, :, None], np.hypot(d[..., 0], d[..., 1]), np.inf)
    g = dist.argmin(axis=1)  # (N, n): each pursuer's nearest evader
    to = np.take_along_axis(d, g[:, None, :, None], axis=1)[:, 0]
    unit = to / np.maximum(np.hypot(to[..., 0], to[..., 1]), 1e-9)[..., None]
    return (unit + rng.uniform(-amp, amp, unit.shape)).transpose(1, 0, 2)


def _compare_several(steps, n=4, seed=3, amp=0.6, autoreset=True, **kw):
    """fast and loop side by side with several evaders, pursuers chasing.

    Every step: observations, rewards, flags, infos (final observations and states with
    autoreset), reset infos, ``state()``, ``active``, ``done`` and every robot's view,
    bit for bit; ended worlds are reset by mask without autoreset. Returns the
    evaders that were captured and that escaped while their world went on.
    """
    fast, loop = _pair(n, autoreset=autoreset, **kw)
    assert fast.backend == "fast" and loop.backend == "loop"
    eng = fast._engine
    m, np_ = fast.params.n_evaders, fast.n_pursuers
    names = [f"pursuer_{i}" for i in range(np_)] + [f"evader_{j}" for j in range(m)]
    _same(fast.reset(seed=seed), loop.reset(seed=seed), "reset")
    rng = np.random.default_rng(seed)
    left_captured = left_escaped = 0
    for t in range(steps):
        if not autoreset and fast.done.any():
            mask = fast.done.copy()
            _same(fast.reset(mask=mask), loop.reset(mask=mask), f"step {t} reset(mask)")
        chase = _chase(fast.state(), np_, m, rng, amp)
        acts = {a: chase[i].astype(np.float32) for i, a in enumerate(names[:np_])}
        for a in fast.possible_agents[np_:]:  # evader agents: random, ended ones too
            acts[a] = rng.uniform(-1.2, 1.2, (n, 2)).astype(np.float32)
        before = eng.present[:, np_:].copy()
        out_f, out_l = fast.step(acts), loop.step(acts)
        for name, a, b in zip(("obs", "rew", "term", "trunc", "infos"), out_f, out_l, strict=True):
            _same(a, b, f"step {t} {name}")
        _same(fast.reset_infos, loop.reset_infos, f"step {t} reset_infos")
        _same(fast.state(), loop.state(), f"step {t} state")
        _same(fast.active, loop.active, f"step {t} active")
        _same(fast.done, loop.done, f"step {t} done")
        for k in range(n):
            _views_same(fast, loop, k, names, f"step {t} world {k}")
        left = before & ~eng.present[:, np_:]
        left_captured += int((left & eng.rec.captured).sum())
        left_escaped += int((left & eng.rec.escaped).sum())
    assert eng.replay_mismatches == 0
    return fast, left_captured, left_escaped


SEVERAL = [  # scenario, dynamics (pursuers/evaders), evader policy, m, autoreset, evader
    # speed, leaving seen; the scripted evaders with single-integrator dynamics vectorised
    ("open", "single", "random", 2, True, 0.25, "c"),
    ("two_obstacles", "single", None, 3, True, 0.4, "ce"),
    ("dense", "double/single", "gp", 2, True, 0.25, "ce"),
    ("corridor", "triple/single", "pfp", 3, True, 0.25, "c"),
    ("open", "single", "mcp", 2, True, 0.25, "c"),
    ("dense", "triple", "mcp", 3, False, 0.25, "c"),
    ("two_obstacles", "double/single", "random", 3, False, 0.4, "ce"),
    ("two_obstacles", "double", "gp", 2, True, 0.4, "e"),  # double evaders: per world
    ("open", "triple", None, 2, False, 0.4, "ce"),
    ("arena", "double/single", "gp", 3, True, 0.25, ""),  # contacts: pymunk steps, replays
]


def _several_kw(scenario, dynamics, evader, m, speed, max_cycles):
    """Env kwargs of a several-evader comparison; ``dynamics`` "pursuers/evaders" or one."""
    kw = {
        "scenario": scenario,
        "dynamics": dynamics.split("/")[0],
        "evader_dynamics": dynamics.split("/")[-1],
        "n_evaders": m,
        "capture_radius": 2.5,
        "space_limit": (0.0, 0.0, 20.0, 20.0),
        "evader_speed": speed,
        "max_cycles": max_cycles,
    }
    if evader:
        kw["evader_policy"] = evader
    return kw


@pytest.mark.filterwarnings("ignore:evader_speed=0.4")  # faster than the pursuers: on purpose
@pytest.mark.parametrize(
    ("scenario", "dynamics", "evader", "m", "autoreset", "speed", "seen"), SEVERAL
)
def test_fast_equals_loop_with_several_evaders(
    scenario, dynamics, evader, m, autoreset, speed, seen
):
    """Evaders are captured ("c") and escape ("e") mid-episode, leaving; the bits stay the loop's."""
    kw = _several_kw(scenario, dynamics, evader, m, speed, 45)
    fast, captured, escaped = _compare_several(90, autoreset=autoreset, **kw)
    assert captured >= ("c" in seen) and escaped >= ("e" in seen)
    eng = fast._engine
    if not seen:
        assert eng.slow_count > 0 and eng.replayed > 0
    kind = eng.evaders.kind if evader else None
    per_world = evader == "mcp" or kw["evader_dynamics"] != "single"
    assert kind == (None if not evader else "generic" if per_world else "batched")


@pytest.mark.filterwarnings("ignore:evader_speed=0.6")  # faster than the pursuers: on purpose
def test_fast_equals_loop_with_several_evaders_every_reward_term():
    kw = {
        "scenario": "dense",
        "n_evaders": 2,
        "capture_radius": 2.0,
        "space_limit": (0.0, 0.0, 20.0, 20.0),
        "evader_speed": 0.6,
        "reward_own_progress": 0.5,
        "reward_clearance": 0.3,
        "reward_encirclement": 0.7,
        "end_on_contact": True,
        "max_cycles": 40,
    }
    _, captured, escaped = _compare_several(80, amp=1.5, **kw)
    assert captured + escaped >= 1


def test_several_evaders_take_the_fast_backend():
    kw = {"scenario": "open", "n_evaders": 2}
    assert pursuit_env.vector_env(num_envs=4, **kw).backend == "fast"  # auto
    assert pursuit_env.vector_env(num_envs=2, backend="fast", **kw).backend == "fast"
    assert pursuit_env.vector_env(num_envs=4, backend="loop", **kw).backend == "loop"
    assert pursuit_env.vector_env(num_envs=4, scenario="dynamic", n_evaders=2).backend == "loop"


def test_several_evaders_reset_with_given_positions():
    pos = [[2.0, 2.0], [6.0, 2.0], [2.0, 6.0], [5.0, 5.0], [16.0, 16.0]]
    kw = {"scenario": "two_obstacles", "n_pursuers": 3, "n_evaders": 2, "capture_radius": 6.0}
    fast, loop = _pair(2, evader_policy="gp", **kw)
    opts = {"positions": pos}
    _same(fast.reset(seed=1, options=opts), loop.reset(seed=1, options=opts), "reset")
    acts = {a: np.full((2, 2), 0.5) for a in fast.possible_agents}
    for t in range(3):  # evader_0 is captured at once, evader_1 stays
        _same(fast.step(acts), loop.step(acts), f"step {t}")
        _same(fast.state(), loop.state(), f"state {t}")
    assert not fast._engine.present[:, 3].any() and fast._engine.present[:, 4].all()


@pytest.mark.parametrize("n", [3, 12, 13, 16])
def test_step_metrics_batch_is_step_metrics_bit_for_bit(n):
    """Either path of step_metrics (plain Python up to 12 pursuers, numpy above)."""
    rng = np.random.default_rng(n)
    pos = rng.uniform(0, 20, (200, n + 1, 2))
    radius = np.full(n + 1, 0.3)
    pod = rng.uniform(0.5, 9.0, (200, n, 3))
    got = metrics.step_metrics_batch(pos, radius, pod)
    for k in range(200):
        want = metrics.step_metrics(pos[k], radius, pod[k])
        for key, v in want.items():
            assert np.array(v).tobytes() == np.array(got[key][k]).tobytes(), (k, key)


@pytest.mark.filterwarnings("ignore:evader_speed")
@pytest.mark.parametrize("m", [1, 2])
def test_fast_equals_loop_with_many_pursuers(m):
    """13 pursuers: step_metrics takes its numpy path, and the batch with it."""
    kw = {"scenario": "open", "n_pursuers": 13, "evader_policy": "random", "max_cycles": 30}
    if m == 1:
        _compare(35, **kw)
        return
    kw.update(n_evaders=m, capture_radius=2.5, space_limit=(0.0, 0.0, 20.0, 20.0))
    _, captured, escaped = _compare_several(35, evader_speed=0.25, **kw)
    assert captured + escaped >= 1


@pytest.mark.full
@pytest.mark.filterwarnings("ignore:evader_speed")
@pytest.mark.parametrize("scenario", [s for s in SCENARIOS if s != "dynamic"])
def test_fast_equals_loop_several_evaders_many_cases(scenario):
    """Every dynamics (evaders alike or single), evader policy and m = 2, 3, seeded apart."""
    cases = itertools.product(
        ["single", "double", "triple", "double/single"],
        [None, "random", "gp", "pfp", "mcp"],
        [2, 3],
    )
    for seed, (dynamics, evader, m) in enumerate(cases):
        kw = _several_kw(scenario, dynamics, evader, m, (0.25, 0.4)[seed % 2], 40)
        _compare_several(50, seed=seed, autoreset=bool(seed % 2), **kw)


@pytest.mark.filterwarnings("ignore:scenario test")  # its limit misses half the spawn box
@pytest.mark.parametrize("m", [1, 2])
def test_a_refused_random_start_is_refused_by_both_backends_leaving_the_worlds_alone(m):
    """A space limit that misses half the evaders' spawn box: starts outside it are refused.

    On either backend a refused reset changes no world, not even those before the one
    refused: the next episodes are those of a vector env that never tried.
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

    # a seed whose world 0 starts inside and world 1 outside: the loop reaches world 1
    bad = next(s for s in range(500) if not refused(s) and refused(s + 1))

    def run(backend, attempt):
        venv = pursuit_env.vector_env(num_envs=3, backend=backend, **kw)
        venv.reset(seed=1000, options=given)
        venv.step({a: np.full((3, 2), 0.3, np.float32) for a in venv.agents})
        if attempt:
            with pytest.raises(ValueError, match="outside scenario test: space_limit"):
                venv.reset(seed=bad)
        steps = [venv.reset(options=given)[0]]  # each world's stream goes on
        acts = {a: np.full((3, 2), 0.3, np.float32) for a in venv.possible_agents}
        for _ in range(5):
            if venv.done.any():
                break
            steps.append(venv.step({a: acts[a] for a in venv.agents})[0])
        return steps

    untried = run("loop", False)
    assert len(untried) > 1
    for backend in ("loop", "fast"):
        got = run(backend, True)
        assert len(got) == len(untried)
        for a, b in zip(got, untried, strict=True):
            assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a), backend
