"""The scripted evaders' batched form (``cls.batched(policies).commands(inp)``) against
each world's ``policy.act(view)``: the same commands bit for bit, the same generator
draws (Random), on the compiled and the numpy path, with robots out of play."""

import dataclasses
import functools
import math
import os
import subprocess
import sys

import numpy as np
import pytest

import pursuit_env
from agents import kernel, make_policy
from agents.evaders import (
    CentroidEvader,
    GreedyEvader,
    PotentialFieldEvader,
    RandomEvader,
)
from pursuit_env.batch import EvaderBatch, EvaderBatchInput
from pursuit_env.geometry import EdgeSet
from pursuit_env.view import read_only
from tests.multiview import drop

N_PURSUERS = 4
SCENARIOS = ("open", "two_obstacles", "dense")
POLICIES = [
    ("random", {}),
    ("random", {"hold": 0.5, "speed_fraction": 0.7}),
    ("gp", {}),
    ("pfp", {}),
    ("pfp", {"kappa": 2.0, "origin": "spawn"}),
    ("pfp", {"kappa": 0.5, "k_e": 3.0, "c": 0.2}),
    ("pfp", {"kappa": 1.7, "c": 0.0, "origin": "spawn"}),
]
IDS = [f"{name}{kw}" for name, kw in POLICIES]

built = pytest.mark.skipif(kernel.lib is None, reason="extension not built")
PATHS = [pytest.param(True, marks=built, id="kernel"), pytest.param(False, id="numpy")]


@functools.cache
def _setting(scenario, m):
    """(env, each evader's template view, the obstacle parts' EdgeSet) of a scenario."""
    env = pursuit_env.parallel_env(scenario=scenario, n_pursuers=N_PURSUERS, n_evaders=m)
    env.reset(seed=0)
    views = [env.view(f"evader_{j}") for j in range(m)]
    return env, views, EdgeSet(views[0].obstacles)


def _near_obstacle(rng, parts):
    """A point 0.25 .. 0.8 m outside a random obstacle part's boundary [m]."""
    part = np.asarray(parts[int(rng.integers(len(parts)))])
    a = part[int(rng.integers(len(part)))]
    b = part[(int(rng.integers(len(part))) + 1) % len(part)]
    q = a + rng.uniform() * (b - a)
    out = q - part.mean(axis=0)
    return q + out / max(np.hypot(*out), 1e-9) * rng.uniform(0.25, 0.8)


def _configuration(rng, scenario, m):
    """Random checked positions ``(n + m, 2)`` [m]: pursuers near the evaders, evaders
    often near an obstacle and near each other (the exact safe step), or in the open."""
    env, views, _ = _setting(scenario, m)
    parts = views[0].obstacles
    while True:
        ev = []
        for j in range(m):
            if parts and rng.uniform() < 0.5:
                ev.append(_near_obstacle(rng, parts))
            elif j and rng.uniform() < 0.5:
                ev.append(ev[0] + rng.uniform(0.4, 1.2) * np.array([1.0, 0.0]) @ _rot(rng))
            else:
                ev.append(rng.uniform(0.0, 20.0, 2))
        ev = np.array(ev)
        pp = ev[int(rng.integers(m))] + rng.normal(0.0, 3.0, (N_PURSUERS, 2))
        if rng.uniform() < 0.1:  # a pursuer straight above or below: GP runs along an axis
            pp[0] = ev[0] + np.array([0.0, rng.choice([-1.0, 1.0]) * rng.uniform(0.7, 2.0)])
        pos = np.vstack([pp, ev])
        try:
            return env.check_positions(pos)
        except ValueError:
            continue


def _rot(rng):
    t = rng.uniform(0.0, 2.0 * math.pi)
    return np.array([[math.cos(t), math.sin(t)], [-math.sin(t), math.cos(t)]])


def _view(scenario, m, j, pos, present, time):
    """Evader j's view of a world at ``pos`` with robots ``present`` (the env's fields)."""
    _, views, _ = _setting(scenario, m)
    v = dataclasses.replace(views[j], positions=read_only(pos.copy()), time=float(time))
    absent = [a for r, a in enumerate(v.agent_names) if not present[r] and r != v.index]
    return drop(v, absent) if absent else v


class _Worlds:
    """N worlds of a scenario: positions, robots in play, times; their views and inputs."""

    def __init__(self, rng, scenario, m, N, absent=0.3):
        self.scenario, self.m, self.N = scenario, m, N
        self.pos = np.stack([_configuration(rng, scenario, m) for _ in range(N)])
        R = N_PURSUERS + m
        self.present = np.ones((N, R), bool)
        if m > 1:  # an evader out of play now and then (captured or escaped)
            gone = rng.uniform(size=N) < absent
            self.present[gone, N_PURSUERS + rng.integers(m, size=int(gone.sum()))] = False
        self.present[rng.uniform(size=N) < 0.05, int(rng.integers(N_PURSUERS))] = False
        self.time = np.round(rng.uniform(0.0, 30.0, N) / 0.24) * 0.24
        self.asked = []

    def jitter(self, rng, dt):
        """One step on: every robot moves a little, the clocks tick."""
        self.pos = self.pos + rng.normal(0.0, 0.03, self.pos.shape)
        self.time = self.time + dt

    def view(self, k, j):
        return _view(self.scenario, self.m, j, self.pos[k], self.present[k], self.time[k])

    def input(self, j):
        _, views, edges = _setting(self.scenario, self.m)
        t = views[j]
        e = N_PURSUERS + j
        box = t.spawn_box

        def view(k):
            self.asked.append(k)
            return self.view(k, j)

        return EvaderBatchInput(
            robot=e,
            positions=self.pos,
            present=self.present,
            live=self.present[:, e].copy(),
            time=self.time,
            obstacle_distances=edges.distances(self.pos[:, e])[0],
            n_pursuers=N_PURSUERS,
            speed_limit=float(t.speed_limits[e]),
            radius=float(t.radii[e]),
            dt=t.dt,
            spawn_centre=np.array([(box[0] + box[2]) / 2, (box[1] + box[3]) / 2]),
            view=view,
        )


def _policies(name, kw, worlds, seed):
    """table[k][j]: world k's policy of evader j, reset with its own seed."""
    table = [[make_policy(name, **kw) for _ in range(worlds.m)] for _ in range(worlds.N)]
    for k, row in enumerate(table):
        for j, p in enumerate(row):
            p.reset(seed=seed * 1000 + 10 * k + j)
    return table


def _act(table, worlds):
    """``(N, m, 2)``: every live evader's ``act`` (zeros out of play), in evader order."""
    out = np.zeros((worlds.N, worlds.m, 2))
    for k, row in enumerate(table):
        for j, pol in enumerate(row):
            if worlds.present[k, N_PURSUERS + j]:
                a = pol.act(worlds.view(k, j))
                assert a.dtype == np.float32
                out[k, j] = np.asarray(a, dtype=np.float64)
    return out


def _batched(table, worlds):
    """``(N, m, 2)``: each evader's batch over the worlds."""
    out = np.zeros((worlds.N, worlds.m, 2))
    for j in range(worlds.m):
        pols = [row[j] for row in table]
        batch = type(pols[0]).batched(pols)
        assert isinstance(batch, EvaderBatch)
        c = batch.commands(worlds.input(j))
        assert c.dtype == np.float64 and c.shape == (worlds.N, 2)
        out[:, j] = c
    return out


def _rng_states(table):
    return [[getattr(p, "rng", None) and p.rng.bit_generator.state for p in r] for r in table]


@pytest.mark.parametrize("compiled", PATHS)
@pytest.mark.parametrize("m", [1, 2])
@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize(("name", "kw"), POLICIES, ids=IDS)
def test_commands_are_act_bit_for_bit(name, kw, scenario, m, compiled, monkeypatch):
    monkeypatch.setattr(kernel, "AVAILABLE", compiled)
    rng = np.random.default_rng([m, len(scenario), len(IDS[POLICIES.index((name, kw))])])
    worlds = _Worlds(rng, scenario, m, N=48)
    a_tab, b_tab = _policies(name, kw, worlds, 3), _policies(name, kw, worlds, 3)
    clipped = 0
    for _ in range(6 if name == "random" else 2):  # Random: holds run out, it draws again
        want = _act(a_tab, worlds)
        got = _batched(b_tab, worlds)
        assert np.array_equal(got, want), np.argwhere((got != want).any(axis=2))
        assert np.array_equal(got, got.astype(np.float32))
        clipped += int((np.hypot(got[..., 0], got[..., 1]) < 0.999).sum())
        worlds.jitter(rng, 0.24)
    assert _rng_states(a_tab) == _rng_states(b_tab)
    live = worlds.present[:, N_PURSUERS:]
    assert np.abs(want[live]).sum() > 0 and not want[~live].any()
    asked = set(worlds.asked)
    if scenario == "open" and m == 1:
        assert not asked  # nothing to avoid: no world needs its view
    elif scenario != "open":  # some worlds took the exact safe step, most did not
        assert 0 < len(asked) < worlds.N
        assert clipped > 0  # ... and some of those steps were shortened


@built
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_random_draws_only_where_live_and_mixes_with_act(scenario):
    rng = np.random.default_rng(11)
    worlds = _Worlds(rng, scenario, 2, N=24, absent=0.5)
    kw = {"hold": 0.5}
    ref, mixed = _policies("random", kw, worlds, 5), _policies("random", kw, worlds, 5)
    for step in range(10):
        before = _rng_states(mixed)
        want = _act(ref, worlds)
        got = _act(mixed, worlds) if step % 3 == 2 else _batched(mixed, worlds)
        assert np.array_equal(got, want)
        after = _rng_states(mixed)
        for k in range(worlds.N):
            for j in range(2):
                if not worlds.present[k, N_PURSUERS + j]:
                    assert after[k][j] == before[k][j]  # out of play: no draw
        worlds.jitter(rng, 0.24)
        if step == 4:  # evaders leave, one comes back in another world
            worlds.present[rng.uniform(size=worlds.N) < 0.3, N_PURSUERS + 1] = False
            worlds.present[0, N_PURSUERS:] = True
    assert _rng_states(ref) == _rng_states(mixed)
    for row in mixed:  # reset forgets the batch's headings too: it keeps none of its own
        row[0].reset(seed=1)
        assert row[0]._headings == {}


@built
def test_reset_policies_batch_as_fresh_ones():
    rng = np.random.default_rng(2)
    worlds = _Worlds(rng, "two_obstacles", 1, N=16)
    table = _policies("random", {}, worlds, 0)
    first = _batched(table, worlds)
    _batched(table, worlds)
    for k, row in enumerate(table):
        row[0].reset(seed=10 * k)
    assert np.array_equal(_batched(table, worlds), first)


class _Faster(GreedyEvader):
    def act(self, view):
        return 0.5 * super().act(view)


class _Named(PotentialFieldEvader):
    """A subclass that keeps PFP's act: batched like PFP."""


def test_batched_refuses_what_it_cannot_step():
    gp = [GreedyEvader() for _ in range(3)]
    assert GreedyEvader.batched(gp) is not None
    assert GreedyEvader.batched(gp, dynamics="double") is None
    assert GreedyEvader.batched([]) is None
    assert _Faster.batched([_Faster(), _Faster()]) is None  # act overridden
    assert GreedyEvader.batched([GreedyEvader(), _Faster()]) is None  # mixed classes
    assert GreedyEvader.batched([GreedyEvader(), PotentialFieldEvader()]) is None
    assert RandomEvader.batched([RandomEvader(), GreedyEvader()]) is None
    assert PotentialFieldEvader.batched([PotentialFieldEvader(), _Named()]) is None
    assert _Named.batched([_Named(), _Named()]) is not None
    pfp = [PotentialFieldEvader(), PotentialFieldEvader(kappa=2.0)]
    assert PotentialFieldEvader.batched(pfp) is None  # parameters differ
    assert RandomEvader.batched([RandomEvader(hold=1.0), RandomEvader(hold=3.0)]) is not None
    shared = RandomEvader()
    assert RandomEvader.batched([shared, shared]) is None  # one generator, two worlds
    assert GreedyEvader.batched([gp[0], gp[0]]) is not None  # GP keeps no state
    assert getattr(CentroidEvader, "batched", None) is None  # MCP acts on its views
    for cls in (RandomEvader, GreedyEvader, PotentialFieldEvader):
        assert "vector_kind" not in cls.__dict__ and "safe_velocity" not in cls.__dict__


@pytest.mark.parametrize("compiled", PATHS)
def test_a_kept_subclass_batches_as_its_base(compiled, monkeypatch):
    monkeypatch.setattr(kernel, "AVAILABLE", compiled)
    rng = np.random.default_rng(4)
    worlds = _Worlds(rng, "dense", 2, N=16)
    table = [[_Named(kappa=2.0) for _ in range(2)] for _ in range(worlds.N)]
    assert np.array_equal(_batched(table, worlds), _act(table, worlds))


@built
def test_kernel_hypot_is_pythons():
    rng = np.random.default_rng(0)
    t = rng.uniform(0.0, 2.0 * math.pi, 20000)
    r = 1.0 + rng.normal(0.0, 1e-15, t.size) * rng.choice([1.0, 1e6, 1e12], t.size)
    xs, ys = r * np.cos(t), r * np.sin(t)
    xs[:50], ys[:50] = rng.uniform(-1e300, 1e300, 50), rng.uniform(-1e-300, 1e-300, 50)
    xs[50:60], ys[50:60] = 0.0, rng.uniform(-3, 3, 10)
    for x, y in zip(xs.tolist(), ys.tolist(), strict=True):
        assert kernel.py_hypot(x, y) == math.hypot(x, y), (x, y)
    assert kernel.py_hypot(0.0, 0.0) == 0.0 and kernel.py_hypot(-math.inf, 1.0) == math.inf


def test_the_environment_variable_takes_the_numpy_path():
    code = (
        "import numpy as np\n"
        "from agents import kernel\n"
        "import tests.agents.test_evader_batch as t\n"
        "assert not kernel.AVAILABLE\n"
        "w = t._Worlds(np.random.default_rng(1), 'dense', 2, N=12)\n"
        "tab = t._policies('random', {}, w, 1)\n"
        "ref = t._policies('random', {}, w, 1)\n"
        "for _ in range(3):\n"
        "    assert np.array_equal(t._batched(tab, w), t._act(ref, w))\n"
        "    w.jitter(np.random.default_rng(2), 0.24)\n"
        "print('ok')\n"
    )
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    path = os.pathsep.join([os.path.dirname(here), os.environ.get("PYTHONPATH", "")])
    env = {**os.environ, "PURSUIT_PURE_PYTHON": "1", "PYTHONPATH": path}
    out = subprocess.run(
        [sys.executable, "-c", code],
        check=False,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr
