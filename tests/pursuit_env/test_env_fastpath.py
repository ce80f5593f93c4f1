"""The env's fast paths give bit-identical results to the straightforward formulas.

Each test compares a rewritten hot function with the reference formula it replaced
(kept here verbatim) on random inputs, byte for byte.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import pursuit_env
from pursuit_env import geometry, metrics, view
from pursuit_env.geometry import EdgeSet


def _ref_distances(es: EdgeSet, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """EdgeSet.distances as first written (one temporary per operation)."""
    pts = np.asarray(points, float).reshape(-1, 2)
    a, p, k = len(pts), es.n_polygons, es.kmax
    if p == 0:
        return np.zeros((a, 0)), np.zeros((a, 0, 2))
    px, py = pts[:, 0:1], pts[:, 1:2]
    rx = px - es.ax
    ry = py - es.ay
    t = (rx * es.ex + ry * es.ey) * es.inv_ll
    np.clip(t, 0.0, 1.0, out=t)
    dx = rx - t * es.ex
    dy = ry - t * es.ey
    d2 = (dx * dx + dy * dy).reshape(a, p, k)
    inside = (es.ex * ry - es.ey * rx).reshape(a, p, k).min(axis=2) >= 0.0
    j = d2.argmin(axis=2).ravel() + np.arange(a * p) * k
    dist = np.sqrt(d2.reshape(-1)[j]).reshape(a, p)
    near = np.empty((a, p, 2))
    near[..., 0] = px - dx.reshape(-1)[j].reshape(a, p)
    near[..., 1] = py - dy.reshape(-1)[j].reshape(a, p)
    if inside.any():
        dist[inside] = 0.0
        near[inside] = np.broadcast_to(pts[:, None, :], (a, p, 2))[inside]
    return dist, near


def _ref_encode_rows(rows, positions, velocities, accelerations, order, centre, od, on, rng_, k):
    """view.encode_rows as it was before the single-gather obstacle block."""
    a = len(rows)
    n = order.shape[1]
    big_n = len(positions)
    rows_i = np.ascontiguousarray(rows, dtype=np.intp)
    order_i = np.ascontiguousarray(order, dtype=np.intp)
    g, h = view._gather_index(rows_i.tobytes(), order_i.tobytes(), big_n, n, k)
    flat = np.concatenate(
        [positions.ravel(), velocities.ravel(), accelerations.ravel(), centre, view._ZERO]
    )
    out = (flat[g] - flat[h]).astype(np.float32)
    p = positions[rows]
    n_parts = od.shape[1]
    if k > 0 and n_parts > 0:
        take = min(k, n_parts)
        idx = np.argsort(od, axis=1, kind="stable")[:, :take]
        flat = (idx + (np.arange(a) * n_parts)[:, None]).ravel()
        seen = (od.reshape(-1)[flat] <= rng_).reshape(a, take, 1)
        ob = np.empty((a, take, 3))
        ob[:, :, 0:2] = on.reshape(-1, 2)[flat].reshape(a, take, 2) - p[:, None, :]
        ob[:, :, 0:2] *= seen
        ob[:, :, 2:3] = seen
        out[:, 6 + 4 * n : 6 + 4 * n + 3 * take] = ob.reshape(a, 3 * take)
    return out


def _random_polygon(rng: np.random.Generator, k: int) -> np.ndarray:
    ang = np.sort(rng.uniform(0.0, 2 * math.pi, k))
    r = rng.uniform(0.3, 2.0)
    c = rng.uniform(-5, 5, 2)
    pts = c + r * np.column_stack([np.cos(ang), np.sin(ang)])
    hull = geometry.convex_hull(pts)
    return hull if len(hull) >= 1 else pts[:1]


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("kmax", [1, 2, 3, 4, 5, 8, 9, 16])
def test_edgeset_distances_match_reference(kmax):
    rng = np.random.default_rng(kmax)
    for _ in range(30):
        polys = [_random_polygon(rng, int(rng.integers(1, kmax + 1))) for _ in range(5)]
        polys.append(_random_polygon(rng, kmax))
        es = EdgeSet(polys)
        pts = [rng.uniform(-8, 8, (int(rng.integers(1, 7)), 2))]
        verts = np.vstack(polys)
        pts.append(verts[rng.integers(0, len(verts), 3)])  # on vertices
        pts.append(np.array([p.mean(axis=0) for p in polys]))  # inside
        a, b = verts[0], verts[min(1, len(verts) - 1)]
        pts.append(np.array([(a + b) / 2, a + 0.25 * (b - a)]))  # on an edge
        for q in pts:
            got, want = es.distances(q), _ref_distances(es, q)
            assert _same(got[0], want[0]) and _same(got[1], want[1])
        off = rng.uniform(-3, 3, (len(polys), 2))
        q = rng.uniform(-8, 8, (4, 2))
        sh = es.shifted(off)
        got, want = sh.distances(q), _ref_distances(sh, q)
        assert _same(got[0], want[0]) and _same(got[1], want[1])


def test_edgeset_empty_and_many_points():
    rng = np.random.default_rng(1)
    d, q = EdgeSet([]).distances(rng.uniform(size=(3, 2)))
    assert d.shape == (3, 0) and q.shape == (3, 0, 2)
    es = EdgeSet([_random_polygon(rng, 7)])
    grid = rng.uniform(-8, 8, (500, 2))
    got, want = es.distances(grid), _ref_distances(es, grid)
    assert _same(got[0], want[0]) and _same(got[1], want[1])


@pytest.mark.parametrize("k", [1, 2, 3, 4, 5, 7, 8, 12, 16, 24])
def test_all_rows_matches_numpy_all(k):
    rng = np.random.default_rng(k)
    for density in (0.0, 0.5, 0.9, 1.0):
        flags = rng.uniform(size=(13, k)) < density
        flags[0] = True
        got = geometry._all_rows(np.ascontiguousarray(flags).ravel(), 13, k)
        assert np.array_equal(got, flags.all(axis=1))


def test_step_metrics_match_the_separate_functions():
    rng = np.random.default_rng(2)
    for n in (1, 2, 3, 4, 7, 12, 13, 20):
        for trial in range(40):
            pos = rng.uniform(0, 10, (n + 1, 2))
            if trial % 5 == 0:
                pos[1 % (n + 1)] = pos[0]  # coincident robots
            if trial % 7 == 0:
                pos[:, 1] = 3.0  # collinear
            radius = rng.uniform(0.1, 0.5, n + 1)
            od = rng.uniform(0, 5, (n, int(rng.integers(0, 4))))
            got = metrics.step_metrics(pos, radius, od)
            d_e = geometry.signed_distance_to_hull(pos[-1], pos[:-1])
            want = {
                "capture_distance": metrics.capture_distance(pos, radius),
                "encirclement_distance": d_e,
                "encircled": bool(d_e <= 0.0),
                "min_obstacle_distance": float(od.min()) if od.size else math.inf,
                "min_pursuer_distance": metrics.min_pursuer_distance(pos[:-1]),
            }
            assert list(got) == list(want)
            for key, value in want.items():
                assert type(got[key]) is type(value), key
                assert got[key] == value or (math.isnan(value) and math.isnan(got[key])), key


@pytest.mark.parametrize("n", [1, 4, 10])
def test_encode_rows_matches_reference(n):
    rng = np.random.default_rng(n)
    big_n = n + 1
    order = view.other_order(n)
    for k in (0, 2, 4, 30):
        for n_parts in (0, 1, 3, 25):
            for rows in (np.arange(big_n), np.arange(n), np.array([big_n - 1])):
                pos = rng.uniform(0, 20, (big_n, 2))
                vel = rng.normal(size=(big_n, 2))
                acc = rng.normal(size=(big_n, 2))
                centre = np.array([10.0, 10.0])
                od = rng.uniform(0, 8, (len(rows), n_parts))
                if n_parts > 1:
                    od[:, 1] = od[:, 0]  # ties keep the stable order
                on = rng.uniform(0, 20, (len(rows), n_parts, 2))
                args = (rows, pos, vel, acc, order, centre, od, on, 5.0, k)
                assert _same(view.encode_rows(*args), _ref_encode_rows(*args))


def test_views_equal_dataclass_construction_and_keep_their_step():
    env = pursuit_env.parallel_env(scenario="dynamic")
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(3):
        views = {a: env.view(a) for a in env.agents}
        kept = {a: v.positions.copy() for a, v in views.items()}
        for a, v in views.items():
            names = [f.name for f in dataclasses.fields(view.AgentView)]
            assert list(vars(v)) == names
            built = view.AgentView(**{f: getattr(v, f) for f in names})
            assert vars(built).keys() == vars(v).keys()
            assert all(vars(built)[f] is vars(v)[f] for f in names)
            for f in ("positions", "velocities", "accelerations", "moving_velocities"):
                assert not getattr(v, f).flags.writeable
                with pytest.raises(ValueError):
                    getattr(v, f)[0] = 1.0
            assert env.view(a) is v
        env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
        for a, v in views.items():
            assert np.array_equal(v.positions, kept[a])
            assert not np.array_equal(env.view(a).positions, kept[a])


def _ref_gather_index(rows_b, order_b, big_n, n, k):
    """view._gather_index as first written (a loop per row and robot)."""
    pos, vel, acc = 0, 2 * big_n, 4 * big_n
    centre, zero = 6 * big_n, 6 * big_n + 2
    width = 6 + 4 * n + 3 * k
    rows = np.frombuffer(rows_b, dtype=np.intp).tolist()
    order_rows = np.frombuffer(order_b, dtype=np.intp).reshape(big_n, n)
    g = np.full((len(rows), width), zero, dtype=np.intp)
    h = np.full((len(rows), width), zero, dtype=np.intp)
    for a, r in enumerate(rows):
        for c in range(2):
            g[a, 0 + c] = vel + 2 * r + c
            g[a, 2 + c] = acc + 2 * r + c
            g[a, 4 + c], h[a, 4 + c] = pos + 2 * r + c, centre + c
            for j, o in enumerate(order_rows[r].tolist()):
                g[a, 6 + 4 * j + c], h[a, 6 + 4 * j + c] = pos + 2 * o + c, pos + 2 * r + c
                g[a, 8 + 4 * j + c], h[a, 8 + 4 * j + c] = vel + 2 * o + c, vel + 2 * r + c
    return g, h


@pytest.mark.parametrize(("n", "k", "scripted"), [(1, 0, False), (3, 4, False), (7, 2, True)])
def test_gather_index_equals_its_loop(n, k, scripted):
    order = view.other_order(n)
    rows = np.arange(n if scripted else n + 1, dtype=np.intp)
    args = (rows.tobytes(), np.ascontiguousarray(order).tobytes(), n + 1, n, k)
    got = view._gather_index(*args)
    want = _ref_gather_index(*args)
    assert all(np.array_equal(a, b) for a, b in zip(got, want, strict=True))
