"""The several-evader step's shortcuts give the bits of the code they replaced.

The env keeps its per-evader bookkeeping on Python lists, its live rows, observation
encoder (``view.RowEncoder``, absent robots masked in the gather) and views' rows per
roster, and normalises commands without numpy's overflow guard when no command can
overflow. Each test compares a shortcut with the computation it replaced (kept here
verbatim, or main's results) and fails on one differing bit.
"""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest

import pursuit_env
from pursuit_env import geometry, metrics, view
from pursuit_env.geometry import hull_list, signed_distance_to_hull_of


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
    """metrics.evader_step_metrics as it was (numpy arrays, numpy's max)."""
    dc = np.empty(len(evader_rows))
    de = np.empty(len(evader_rows))
    if n > 12:
        pp, rp = positions[:n], radius[:n]
        one = {}
        for k, e in enumerate(evader_rows):
            one = metrics.step_metrics(
                np.vstack([pp, positions[e : e + 1]]),
                np.append(rp, radius[e]),
                pursuer_obstacle_dist,
            )
            dc[k] = one["capture_distance"]
            de[k] = one["encirclement_distance"]
        d_o, d_p = one["min_obstacle_distance"], one["min_pursuer_distance"]
    else:
        pts = positions.tolist()
        rad = radius.tolist()
        others = pts[:n]
        hull = hull_list(others)
        for k, e in enumerate(evader_rows):
            ex, ey = pts[e]
            best = math.inf
            for (x, y), r in zip(others, rad, strict=False):
                d = math.hypot(x - ex, y - ey) - r
                if d < best:
                    best = d
            dc[k] = max(0.0, best - rad[e])
            de[k] = signed_distance_to_hull_of(ex, ey, hull)
        pod = pursuer_obstacle_dist
        d_o = float(pod.min()) if pod.size else math.inf
        d_p = metrics.min_pursuer_distance(positions[:n])
    worst_de = float(de.max())
    out = {
        "capture_distance": float(dc.max()),
        "encirclement_distance": worst_de,
        "encircled": bool(worst_de <= 0.0),
        "min_obstacle_distance": d_o,
        "min_pursuer_distance": d_p,
    }
    return out, dc, de


def _bits(x: float) -> str:
    return float(x).hex()


@pytest.mark.parametrize("n", [1, 3, 4, 8, 12, 13, 16])
def test_evader_metric_lists_are_the_arrays_of_before(n):
    rng = np.random.default_rng(n)
    for trial in range(60):
        m = int(rng.integers(1, 4))
        pos = rng.uniform(0, 10, (n + m, 2))
        if trial % 6 == 1:
            pos[n] = pos[0]  # an evader on a pursuer: d_c = 0 (numpy's max decides)
        if trial % 6 == 2 and n >= 4:  # evaders on the hull's edges: d_e = -0.0
            pos[:4] = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]]
            pos[n:] = [[5.0, 0.0]] * m
        if trial % 6 == 3:
            pos[:, 1] = 3.0  # collinear: d_e = +0.0 on the segment
        if trial % 6 == 4:
            pos[n + m - 1] = np.nan  # a NaN evader: numpy's max decides
        radius = rng.uniform(0.1, 0.5, n + m)
        od = rng.uniform(0, 5, (n, int(rng.integers(0, 4))))
        rows = list(range(n, n + m)) if trial % 2 else list(range(n + m - 1, n - 1, -1))
        with np.errstate(invalid="ignore"):
            want, wdc, wde = _ref_evader_step_metrics(pos, radius, n, rows, od)
            got, dc, de = metrics.evader_metric_lists(pos, radius, n, rows, od)
            arrays = metrics.evader_step_metrics(pos, radius, n, rows, od)
        assert list(got) == list(want)
        for key, value in want.items():
            assert type(got[key]) is type(value), key
            if isinstance(value, float):
                assert _bits(got[key]) == _bits(value), key
            else:
                assert got[key] == value, key
        assert all(type(x) is float for x in dc + de)
        assert [_bits(x) for x in dc] == [_bits(x) for x in wdc.tolist()]
        assert [_bits(x) for x in de] == [_bits(x) for x in wde.tolist()]
        assert _same(arrays[1], wdc) and _same(arrays[2], wde)


def test_the_largest_value_is_numpys_even_for_signed_zeros_and_nan():
    nan, inf = math.nan, math.inf
    cases = [[0.0, -0.0], [-0.0, 0.0], [-0.0, -0.0, 0.0], [0.0, -0.0, -0.0], [-0.0], [0.0]]
    cases += [[nan, 1.0], [1.0, nan], [2.0, nan, 3.0], [inf, -inf], [-inf], [-1.0, -0.0]]
    rng = np.random.default_rng(3)
    cases += [rng.normal(size=int(rng.integers(1, 5))).tolist() for _ in range(200)]
    for values in cases:
        got = metrics._array_max(values)
        assert type(got) is float
        assert _bits(got) == _bits(float(np.array(values).max())), values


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


@pytest.mark.parametrize("m", [1, 2])
def test_commands_are_normalised_as_before(m):
    env = pursuit_env.parallel_env(scenario="open", n_pursuers=4, n_evaders=m, max_time=1e9)
    env.reset(seed=0)
    seen = []
    world = env._world
    advance = world.advance

    def spy(u, *args):
        seen.append(u.copy())
        return advance(u, *args)

    world.advance = spy
    rng = np.random.default_rng(m)
    scales = [0.5, 1.0, 1.0 + 1e-12, 3.0, 1e150, 1e154, 1e155, 1e200, 1e300, 1.7e308]
    checked = 0
    for scale in scales:
        for _ in range(3):
            if len(env.agents) < 4 + m:  # an evader left (or the episode ended): start again
                env.reset(seed=checked)
            raw = rng.uniform(-1, 1, (len(env.agents), 2)) * scale
            if scale < 1e300:  # one row much shorter or longer than the others
                raw[rng.integers(len(raw))] *= rng.choice([1e-3, 1.0, 1e3])
            env.step(dict(zip(env.agents, raw, strict=True)))
            assert _same(seen[-1], _ref_unit_disk(raw))
            assert np.isfinite(seen[-1]).all()
            checked += 1
    assert checked == 3 * len(scales)
    if len(env.agents) < 4 + m:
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

MAIN_DIGESTS = {
    ("agents-dense", False): ("d382ffec7ac6ad81ce4b5eb2", 90),
    ("agents-dense", True): ("a3416525c0d0c4fe389548fb", 90),
    ("agents-escape", False): ("0cce583c1818e4a613f1e34d", 90),
    ("agents-escape", True): ("cd19a317f31c605daecd7135", 90),
    ("gp-shaping", False): ("5d2e6b958bf01735089089eb", 90),
    ("gp-shaping", True): ("1ecb4814d65565823bebf0dc", 90),
    ("mcp-dynamic-contact", False): ("a6dfd6d0307dda427ac228bf", 83),
    ("mcp-dynamic-contact", True): ("7a8e76f31f45a74d4fcd5b4d", 83),
    # one evader: every other value as at 3628df7; ``last_terminations`` and
    # ``last_truncations`` (hashed too) are now each agent's flags for m = 1 as well
    ("one-evader", False): ("dc7732757fdce33d23305ff5", 90),
    ("one-evader", True): ("8948eb77cb63ad8a3ad78855", 90),
    ("random-limited", False): ("52ca6a0dbc37ae0f1ebd6599", 57),
    ("random-limited", True): ("1bac9630addde9314c5dfedc", 57),
}
"""``_episode_digest`` of each case (seed 1) on main before these shortcuts (commit
3628df7), via step (False) and step_arrays (True)."""


@pytest.mark.parametrize("case", sorted(MAIN_DIGESTS))
def test_several_evader_episodes_hand_out_the_bits_of_main(case):
    name, arrays = case
    assert _episode_digest(_EPISODES[name], 1, arrays) == MAIN_DIGESTS[case]


def test_team_metrics_is_the_plain_python_path_bit_for_bit(monkeypatch):
    """The compiled d_c, d_e and D_p of several evaders (``geometry.team_metrics``)
    against ``evader_metric_lists``' plain-Python path: random scenes at scales from
    mm to km, with repeated pursuers, collinear ones, signed zeros and evaders on a
    pursuer; the kernel must take most of them (no silent fallback)."""
    if geometry.KERNEL is None:
        pytest.skip("the compiled kernel is not built")
    rng = np.random.default_rng(7)
    taken = 0
    trials = 3000
    for t in range(trials):
        n, m = int(rng.integers(1, 13)), int(rng.integers(1, 4))
        pos = rng.uniform(-5, 5, (n + m, 2)) * 10 ** rng.uniform(-3, 3)
        if t % 3 == 0:
            pos = np.round(pos)  # repeated points, and exact collinear runs
        if t % 7 == 0:
            pos[:n, 1] = pos[0, 1]
        if t % 11 == 0:
            pos[1:n] = pos[0]
        if t % 13 == 0:
            pos[0], pos[min(1, n - 1)] = -0.0, 0.0
        if t % 17 == 0:
            pos[n] = pos[0]
        radius = rng.uniform(0.0, 0.5, n + m)
        od = rng.uniform(0, 3, (n, int(rng.integers(0, 4))))
        rows = list(range(n, n + m)) if t % 2 else list(range(n + m - 1, n - 1, -1))
        taken += geometry.team_metrics(pos, radius, n, rows) is not None
        got = metrics.evader_metric_lists(pos, radius, n, rows, od)
        with monkeypatch.context() as mp:
            mp.setattr(geometry, "KERNEL", None)
            assert geometry.team_metrics(pos, radius, n, rows) is None
            want = metrics.evader_metric_lists(pos, radius, n, rows, od)
        assert got[0].keys() == want[0].keys()
        for key, value in want[0].items():
            assert repr(got[0][key]) == repr(value), (t, key)
        assert [_bits(x) for x in got[1]] == [_bits(x) for x in want[1]], t
        assert [_bits(x) for x in got[2]] == [_bits(x) for x in want[2]], t
    assert taken > trials // 2


def test_team_metrics_leaves_inf_and_degenerate_hulls_to_python():
    if geometry.KERNEL is None:
        pytest.skip("the compiled kernel is not built")
    radius = np.full(5, 0.3)
    square = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0], [1.0, 1.0]])
    dc, de, d2 = geometry.team_metrics(square, radius, 4, [4])
    assert _bits(de[0]) == _bits(-1.0) and d2 == 16.0
    assert _bits(dc[0]) == _bits((math.hypot(1.0, 1.0) - 0.3) - 0.3)
    for bad in (math.inf, math.nan):
        pos = square.copy()
        pos[4, 0] = bad
        assert geometry.team_metrics(pos, radius, 4, [4]) is None
    line = square.copy()
    line[:4, 1] = 0.0  # collinear pursuers: d_e is a distance to a segment
    assert geometry.team_metrics(line, radius, 4, [4]) is None
    assert geometry.team_metrics(square[[0, 1, 4]], radius[:3], 2, [2]) is None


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
