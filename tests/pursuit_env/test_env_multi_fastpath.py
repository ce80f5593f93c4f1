"""The observation encoder with absent robots, the command normalisation, the compiled
hull distances, and the several-evader episodes pinned by golden digests.

Each shortcut is compared with a plain reference kept here and fails on one differing
bit; the episodes with ``tests/golden.py``.
"""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest

import pursuit_env
from pursuit_env import freepath, geometry, metrics, view
from pursuit_env.geometry import hull_list, signed_distance_to_hull_of
from tests import golden


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("compiled", [True, False])
@pytest.mark.parametrize(("n", "m"), [(1, 2), (4, 2), (6, 3), (8, 2)])
def test_row_encoder_with_presence_is_mask_absent_of_encode_rows(monkeypatch, compiled, n, m):
    if not compiled:
        monkeypatch.setattr(geometry, "KERNEL", None)
    elif geometry.KERNEL is None:
        pytest.skip("the compiled kernel is not built")
    rng = np.random.default_rng(10 * n + m)
    big = n + m
    order = view.other_order(n, m)
    for k in (0, 2, 4):
        for n_parts in (0, 1, 5):
            for trial in range(6):
                present = np.ones(big, bool)
                present[n:] = rng.uniform(size=m) < 0.6
                if trial == 0:
                    present[n:] = True
                rows = np.flatnonzero(present) if trial % 2 else np.arange(n)
                pos = rng.uniform(0, 20, (big, 2))
                vel, acc = rng.normal(size=(big, 2)), rng.normal(size=(big, 2))
                centre = np.array([10.0, 10.0])
                od = rng.uniform(0, 8, (len(rows), n_parts))
                on = rng.uniform(0, 20, (len(rows), n_parts, 2))
                enc = view.RowEncoder(rows, order, big, k, present)
                got = enc(pos, vel, acc, centre, od, on, 5.0)
                plain = view.encode_rows(rows, pos, vel, acc, order, centre, od, on, 5.0, k)
                assert _same(got, view.mask_absent(plain, rows, order, present))
                assert _same(enc(pos, vel, acc, centre, od, on, 5.0), got)  # reusable
                no_mask = view.RowEncoder(rows, order, big, k)
                assert _same(no_mask(pos, vel, acc, centre, od, on, 5.0), plain)


def test_row_encoder_keeps_its_rows_when_the_callers_change():
    order = view.other_order(3, 2)
    rows = np.arange(5)
    enc = view.RowEncoder(rows, order, 5, 2)
    rng = np.random.default_rng(0)
    args = (rng.uniform(size=(5, 2)), rng.normal(size=(5, 2)), np.zeros((5, 2)), np.zeros(2))
    od, on = rng.uniform(0, 8, (5, 3)), rng.uniform(0, 20, (5, 3, 2))
    want = enc(*args, od, on, 5.0)
    rows[:] = rows[::-1]
    assert _same(enc(*args, od, on, 5.0), want)


def _ref_evader_step_metrics(positions, radius, n, evader_rows, pursuer_obstacle_dist):
    """The metrics in plain Python (``geometry.hull_list``, ``math.hypot``): the reference."""
    pts = positions.tolist()
    rad = radius.tolist()
    others = pts[:n]
    hull = hull_list(others)
    dc, de = [], []
    for e in evader_rows:
        ex, ey = pts[e]
        best = min(math.hypot(x - ex, y - ey) - r for (x, y), r in zip(others, rad, strict=False))
        dc.append(max(0.0, best - rad[e]))
        de.append(signed_distance_to_hull_of(ex, ey, hull))
    pod = pursuer_obstacle_dist
    pairs = [math.dist(others[i], others[j]) for i in range(n) for j in range(i + 1, n)]
    return (
        {
            "capture_distance": max(dc),
            "encirclement_distance": max(de),
            "encircled": max(de) <= 0.0,
            "min_obstacle_distance": float(pod.min()) if pod.size else math.inf,
            "min_pursuer_distance": min(pairs, default=math.inf),
        },
        np.array(dc),
        np.array(de),
    )


@pytest.mark.parametrize("n", [1, 2, 3, 4, 8, 13, 16])
def test_the_metrics_kernel_is_the_plain_python_reference(n):
    """``rules.kernels.team_metrics`` (through ``metrics.evader_step_metrics``) on random
    scenes, collinear and coincident pursuers included, to round-off."""
    rng = np.random.default_rng(n)
    for trial in range(60):
        m = 1 + trial % 3
        pos = rng.uniform(0, 10, (n + m, 2))
        if trial % 7 == 0 and n >= 3:  # collinear pursuers
            pos[:n, 1] = pos[0, 1]
        if trial % 11 == 0 and n >= 2:  # two on top of each other
            pos[1] = pos[0]
        rad = rng.uniform(0.1, 0.5, n + m)
        pod = rng.uniform(0, 5, (n, 3))
        rows = list(range(n, n + m))
        got, dc, de = metrics.evader_step_metrics(pos, rad, n, rows, pod)
        want, wdc, wde = _ref_evader_step_metrics(pos, rad, n, rows, pod)
        for key, value in want.items():
            assert got[key] == pytest.approx(value, abs=1e-12), (n, trial, key)
        np.testing.assert_allclose(dc, wdc, rtol=0, atol=1e-12)
        np.testing.assert_allclose(de, wde, rtol=0, atol=1e-12)


def _bits(x: float) -> str:
    return float(x).hex()


def _ref_unit_disk(u: np.ndarray) -> np.ndarray:
    """The env's command normalisation as it was (every long command through the guard)."""
    long = any(not x * x + y * y <= 1.0 for x, y in u.tolist())
    if long:
        with np.errstate(over="ignore"):
            norm = np.hypot(u[:, 0], u[:, 1])
        huge = ~np.isfinite(norm)
        if huge.any():
            u = u.copy()
            u[huge] /= np.abs(u[huge]).max(axis=1)[:, None]
            norm[huge] = np.hypot(u[huge, 0], u[huge, 1])
        u = u / np.maximum(norm, 1.0)[:, None]
    return u


def test_unit_commands_are_the_reference_normalisation():
    """``freepath.unit_commands``: long commands onto the unit disk, huge finite ones too."""
    rng = np.random.default_rng(3)
    scales = [0.5, 1.0, 1.0 + 1e-12, 3.0, 1e150, 1e154, 1e155, 1e200, 1e300, 1.7e308]
    for scale in scales:
        for _ in range(5):
            raw = rng.uniform(-1, 1, (5, 2)) * scale
            if scale < 1e300:  # one row much shorter or longer than the others
                raw[rng.integers(len(raw))] *= rng.choice([1e-3, 1.0, 1e3])
            u = raw[None].copy()
            freepath.unit_commands(u)
            assert _same(u[0], _ref_unit_disk(raw)), scale
            assert np.isfinite(u).all()
            assert (np.hypot(u[0, :, 0], u[0, :, 1]) <= 1.0 + 1e-15).all()


def test_non_finite_commands_are_refused_by_the_env():
    env = pursuit_env.parallel_env(scenario="open", n_pursuers=4, n_evaders=2, max_time=1e9)
    env.reset(seed=0)
    for bad in (math.nan, math.inf):
        raw = np.zeros((len(env.agents), 2))
        raw[-1, 0] = bad
        with pytest.raises(ValueError, match="finite"):
            env.step(dict(zip(env.agents, raw, strict=True)))


def _chase(view_: view.AgentView, rng: np.random.Generator) -> np.ndarray:
    """A pursuer's command: toward the nearest evader it sees, a little too long, noisy."""
    d = view_.evader_positions - view_.position
    if not len(d):
        return rng.uniform(-1, 1, 2)
    g = d[int(np.argmin(np.hypot(d[:, 0], d[:, 1])))]
    return 1.3 * g / max(float(np.hypot(g[0], g[1])), 1e-9) + rng.uniform(-0.3, 0.3, 2)


def _feed(h, x) -> None:
    if isinstance(x, np.ndarray):
        h.update(repr((x.dtype.str, x.shape)).encode() + np.ascontiguousarray(x).tobytes())
    elif isinstance(x, dict):
        for k, v in x.items():
            h.update(repr(k).encode())
            _feed(h, v)
    elif isinstance(x, (list, tuple)):
        h.update(b"[%d" % len(x))
        for v in x:
            _feed(h, v)
    elif isinstance(x, float):
        h.update(x.hex().encode())
    else:
        h.update(repr((type(x).__name__, x)).encode())


def _episode_digest(kw: dict, seed: int, arrays: bool, steps: int = 90) -> tuple[str, int]:
    """SHA-256 of everything a several-evader episode hands out, and its step count.

    Pursuers chase (``_chase``), evader agents drift outward; every step
    hashes each live agent's view, the state, robot_state, the step's returns (through
    ``step`` or ``step_arrays``) and each agent's flags.
    """
    env = pursuit_env.parallel_env(max_time=1e9, **kw)
    rng = np.random.default_rng(seed + 7)
    h = hashlib.sha256()
    _feed(h, env.reset(seed=seed))
    out = env.robot_state()[0] - 10.0  # away from the spawn box's centre
    drift = dict(zip(env.possible_agents, out / np.hypot(out[:, :1], out[:, 1:]), strict=False))
    count = 0
    while env.agents and count < steps:
        views = {a: env.view(a) for a in env.agents}
        for v in views.values():
            _feed(h, [v.agent, v.index, v.agent_names, v.positions, v.velocities, v.radii])
            _feed(h, [v.speed_limits, v.time, v.moving_velocities, *v.moving_obstacles])
        _feed(h, [env.state(), *env.robot_state(), list(env.agents)])
        acts = {
            a: _chase(v, rng) if a.startswith("pursuer") else drift[a] + rng.uniform(-0.4, 0.4, 2)
            for a, v in views.items()
        }
        if arrays:
            out = env.step_arrays(np.array([acts[a] for a in env.agents]))
        else:
            out = env.step(acts)
        _feed(h, [out, env.last_terminations, env.last_truncations, env.outcome])
        count += 1
    return h.hexdigest()[:24], count


_EPISODES = {
    "agents-dense": {"scenario": "dense", "n_pursuers": 6, "n_evaders": 2, "capture_radius": 2.0},
    "agents-escape": {
        "scenario": "open",
        "n_pursuers": 4,
        "n_evaders": 3,
        "space_limit": (-0.5, -0.5, 20.5, 20.5),
    },
    "gp-shaping": {
        "scenario": "dense",
        "n_pursuers": 6,
        "n_evaders": 2,
        "evader_policy": "gp",
        "evader_speed": 0.1,
        "capture_radius": 2.5,
        "reward_own_progress": 0.5,
        "reward_clearance": 0.3,
        "reward_encirclement": 0.7,
    },
    "random-limited": {
        "scenario": "dense",
        "n_pursuers": 6,
        "n_evaders": 3,
        "evader_policy": "random",
        "capture_radius": 2.0,
        "limited_views": True,
        "comm_range": 4.0,
    },
    "mcp-dynamic-contact": {
        "scenario": "dynamic",
        "n_pursuers": 4,
        "n_evaders": 2,
        "evader_policy": "mcp",
        "capture_radius": 2.0,
        "end_on_contact": True,
    },
    "one-evader": {"scenario": "dense", "n_pursuers": 4, "evader_policy": "pfp"},
}
"""Several-evader episodes (and one with m = 1) that capture, escape, leave agents,
shape rewards, limit views and meet moving obstacles."""


@pytest.mark.parametrize("arrays", [False, True], ids=["step", "step_arrays"])
@pytest.mark.parametrize("name", sorted(_EPISODES))
def test_several_evader_episodes_are_the_golden_ones(name, arrays):
    digest, count = _episode_digest(_EPISODES[name], 1, arrays)
    golden.check(f"env_episodes/{name}/{'arrays' if arrays else 'dicts'}", f"{digest}:{count}")


def test_hull_distances_are_signed_distance_to_hull_of_bit_for_bit():
    """The compiled signed distances to a hull (``geometry.hull_distances``, which
    ``becbvc.team_geometry`` reads) against ``signed_distance_to_hull_of`` of
    ``hull_list``, and None (the Python path) where the hull has no interior or a
    coordinate is not finite."""
    if geometry.KERNEL is None:
        pytest.skip("the compiled kernel is not built")
    rng = np.random.default_rng(11)
    taken = 0
    for t in range(3000):
        n, m = int(rng.integers(1, 13)), int(rng.integers(1, 4))
        pos = rng.uniform(-5, 5, (n + m, 2)) * 10 ** rng.uniform(-3, 3)
        if t % 3 == 0:
            pos = np.round(pos)
        if t % 7 == 0:
            pos[:n, 1] = pos[0, 1]
        if t % 11 == 0:
            pos[1:n] = pos[0]
        rows = list(range(n, n + m))
        got = geometry.hull_distances(pos, n, rows)
        hull = hull_list(pos[:n].tolist())
        if len(hull) < 3:
            assert got is None, t
            continue
        taken += 1
        want = [signed_distance_to_hull_of(*pos[e].tolist(), hull) for e in rows]
        assert [_bits(x) for x in got] == [_bits(x) for x in want], t
    assert taken > 1000
    square = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0], [1.0, 1.0]])
    for bad in (math.inf, math.nan):
        for row in (0, 4):
            pos = square.copy()
            pos[row, 1] = bad
            assert geometry.hull_distances(pos, 4, [4]) is None
