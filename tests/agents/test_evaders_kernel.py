"""The evaders' compiled path (agents/_kernel.c through agents/kernel.py) against their
numpy reference: the same actions, bit for bit, so seeded episodes are unchanged."""

import hashlib

import numpy as np
import pytest

import pursuit_env
from agents import kernel, make_policy
from agents.geometry import polygon_centroid
from pursuit_env.geometry import convex_hull
from tests import golden

built = pytest.mark.skipif(kernel.lib is None, reason="extension not built")

POLICIES = [
    ("random", {}),
    ("gp", {}),
    ("mcp", {}),
    ("pfp", {}),
    ("pfp", {"kappa": 2.0, "origin": "spawn"}),
    ("pfp", {"kappa": 0.5, "k_e": 3.0, "c": 0.2}),
    ("pfp", {"kappa": 1.7, "c": 0.0}),
    ("pfp", {"kappa": 0.0, "k_e": -1.0}),
    ("pfp", {"kappa": 3.0}),
]


def _views(scenario, n, seed, steps=25):
    env = pursuit_env.parallel_env(scenario=scenario, n_pursuers=n)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(steps):
        if not env.agents:
            break
        out.append(env.view("evader_0"))
        env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
    return out


@built
@pytest.mark.parametrize(("name", "kw"), POLICIES, ids=[f"{n}{kw}" for n, kw in POLICIES])
@pytest.mark.parametrize(
    ("scenario", "n"), [("dense", 4), ("dynamic", 3), ("open", 2), ("dense", 20)]
)
def test_same_bits_as_the_reference(name, kw, scenario, n, monkeypatch):
    views = _views(scenario, n, seed=n)
    acts = {}
    for on in (True, False):
        monkeypatch.setattr(kernel, "AVAILABLE", on)
        pol = make_policy(name, **kw)
        pol.reset(seed=7)
        acts[on] = np.array([pol.act(v) for v in views])
    assert acts[True].dtype == acts[False].dtype == np.float32
    assert np.array_equal(acts[True], acts[False])
    assert len(views) > 5 and np.abs(acts[True]).sum() > 0


@built
@pytest.mark.parametrize("seed", range(10))
def test_area_centroid_same_bits(seed):
    rng = np.random.default_rng(seed)
    ws = kernel.Workspace()
    for _ in range(20):
        pts = convex_hull(rng.normal(rng.uniform(-50, 50, 2), rng.uniform(0.1, 20), (9, 2)))
        cell = [tuple(p) for p in np.asarray(pts).tolist()]
        kernel.euclidean_centroid(ws, cell, (0.0, 0.0), 1.0)  # loads the cell into ws
        _, cx, cy = polygon_centroid(cell)
        assert kernel.area_centroid(ws) == (cx, cy)
    # a degenerate cell: None (the caller takes the reference's vertex mean)
    kernel.euclidean_centroid(ws, [(0.0, 0.0), (1.0, 1.0), (2.0, 2.0)], (0.0, 0.0), 1.0)
    assert kernel.area_centroid(ws) is None


@built
def test_mcp_velocity_of_a_cell_without_area():
    # a box 1e-13 m high: no area, so the reference's vertex mean is the centroid
    ws = kernel.Workspace()
    box = [(0.0, 0.0), (1.0, 0.0), (1.0, 1e-13), (0.0, 1e-13)]
    pos = np.array([[0.2, 0.0]])
    rad = np.array([0.3])
    v = kernel.mcp_velocity(ws, box, 0, pos, rad, 1, (), 0.0, (), 0.2, 0.24)
    _, cx, cy = polygon_centroid(box)
    assert (cx, cy) == pytest.approx((0.5, 0.5e-13))
    assert v == kernel.toward(ws, (0.2, 0.0), (cx, cy), 0.2, 0.24)
    assert v[0] == pytest.approx(0.2) and abs(v[1]) < 1e-9


# Closed loops (B-ECBVC pursuers, the env driving the evader): every action of 60 steps,
# as float32 bytes, pinned by golden digests (on the compiled path and on the
# plain-Python one alike).
LOOPS = [
    (e, sc, seed)
    for e in ("random", "gp", "mcp", "pfp")
    for sc, seed in (("dense", 0), ("dynamic", 1))
]


def _loop_hash(evader: str, scenario: str, seed: int, steps: int = 60) -> str:
    h = hashlib.sha256()
    pol = make_policy(evader)

    class Recorded:  # the env's evader, its actions hashed as the env takes them
        def reset(self, seed=None):
            pol.reset(seed=seed)

        def act(self, view):
            a = pol.act(view)
            h.update(np.asarray(a, np.float32).tobytes())
            return a

    env = pursuit_env.parallel_env(scenario=scenario, n_pursuers=4, evader_policy=Recorded())
    names = [a for a in env.possible_agents if a.startswith("pursuer_")]
    pursuers = {a: make_policy("becbvc", record_trace=False) for a in names}
    env.reset(seed=seed)
    for k, p in enumerate(pursuers.values()):
        p.reset(seed=k)
    for _ in range(steps):
        if not env.agents:
            break
        acts = {a: pursuers[a].act(env.view(a)) for a in env.agents}
        for a in sorted(acts):
            h.update(np.asarray(acts[a], np.float32).tobytes())
        env.step(acts)
    return h.hexdigest()[:16]


@pytest.mark.parametrize(("evader", "scenario", "seed"), LOOPS)
def test_closed_loop_actions_are_the_golden_ones(evader, scenario, seed):
    golden.check(f"evader_loops/{evader}/{scenario}/{seed}", _loop_hash(evader, scenario, seed))
