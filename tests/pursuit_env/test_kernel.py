"""The compiled geometry (agents/_kernel.c for the controllers, pursuit_env/_kernel.c for the
env) against its plain-Python reference."""

import math
import os

import numpy as np
import pytest

import pursuit_env
from agents import kernel, make_policy
from agents.cells import clip_robots, obstacle_halfplanes, segment_blocked_py
from agents.geometry import box_polygon, clip_halfplanes, point_polygon_distance
from agents.navigation import euclidean_centroid
from pursuit_env.geometry import convex_hull, swept_polygon


def test_the_extension_is_built_and_used():
    # pip install builds it (setup.py cffi_modules; a failed build only warns there, so
    # that a machine without a compiler still installs): a missing build must fail here
    assert kernel.lib is not None, "agents._ckernel was not built: python agents/_kernel_build.py"
    if os.environ.get("PURSUIT_PURE_PYTHON", "") != "1":
        assert kernel.AVAILABLE
        assert pursuit_env.geometry.KERNEL is not None, (
            "pursuit_env._ckernel was not built: python pursuit_env/_kernel_build.py"
        )


def test_each_layer_owns_its_kernel():
    """The env's kernel has only the env's functions; the controllers' only theirs."""
    if kernel.lib is None or pursuit_env.geometry.KERNEL is None:
        pytest.skip("extensions not built")
    env_lib = pursuit_env.geometry.KERNEL[1]
    env_fns = {n for n in dir(env_lib) if n.startswith("pe_")}
    agent_fns = {n for n in dir(kernel.lib) if n.startswith("pe_")}
    assert env_fns == {"pe_edge_distances", "pe_encode", "pe_hull_distances"}
    assert not env_fns & agent_fns
    assert {"pe_cell", "pe_point_polygon", "pe_grid_dijkstra"} <= agent_fns


built = pytest.mark.skipif(kernel.lib is None, reason="extension not built")


def _parts(rng, k):
    out = []
    for _ in range(k):
        c = rng.uniform(-8, 8, 2)
        pts = c + rng.normal(0, rng.uniform(0.2, 1.5), (rng.integers(3, 9), 2))
        out.append(convex_hull(pts))
    return tuple(out)


def _same_poly(a, b, tol=1e-9):
    assert len(a) == len(b)
    for (x0, y0), (x1, y1) in zip(a, b, strict=True):
        assert abs(x0 - x1) <= tol and abs(y0 - y1) <= tol


@built
@pytest.mark.parametrize("seed", range(40))
def test_cell_matches_the_python_reference(seed):
    rng = np.random.default_rng(seed)
    m = int(rng.integers(2, 14))
    pos = rng.uniform(-6, 6, (m, 2))
    if seed % 5 == 0:
        pos[1] = pos[0]  # coincident robots take the tie-break normal
    radii = np.full(m, rng.uniform(0.0, 0.4))
    parts = _parts(rng, int(rng.integers(0, 12)))
    moving = [swept_polygon(p, *rng.uniform(-1, 1, 2)) for p in _parts(rng, seed % 3)]
    ws = kernel.Workspace()
    for i in range(m):
        buffered = bool(seed % 2)
        unbuf = m - 1 if seed % 4 < 2 else -1
        margin, buf = 1e-3, float(radii[i]) + 1e-3
        x, y = pos[i]
        box = box_polygon(x - 7, y - 5, x + 6, y + 8)
        got = kernel.robot_cell(
            ws, box, i, pos, radii, m, buffered, unbuf, margin, parts, buf, moving
        )
        ref = clip_robots(
            box, i, pos, radii, [j for j in range(m) if j != i], buffer=buffered,
            margin=margin, unbuffered=(unbuf,) if unbuf >= 0 else (),
        )  # fmt: skip
        if ref:
            reach = max(math.hypot(vx - x, vy - y) for vx, vy in ref)
            planes = obstacle_halfplanes((x, y), float(radii[i]), parts, reach, margin=margin)
            planes += obstacle_halfplanes((x, y), float(radii[i]), (), reach, moving, margin=margin)
            ref = clip_halfplanes(ref, planes)
        _same_poly(got, ref)
        assert ws.k == len(ref)


@built
def test_cell_keeps_a_robot_clear_of_a_part_it_touches():
    part = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
    pos = np.array([[-0.3, 1.0], [-3.0, 1.0]])  # robot 0's body (r 0.3) touches the square
    ws = kernel.Workspace()
    cell = kernel.robot_cell(
        ws, box_polygon(-5, -4, 4, 6), 0, pos, np.full(2, 0.3), 2, True, -1, 0.0, (part,), 0.3
    )
    assert cell and max(x for x, _ in cell) <= -0.3 + 1e-12


@built
@pytest.mark.parametrize("seed", range(20))
def test_segment_blocked_matches(seed):
    rng = np.random.default_rng(100 + seed)
    parts = _parts(rng, 10)
    for _ in range(30):
        a, b = rng.uniform(-9, 9, 2), rng.uniform(-9, 9, 2)
        clear = float(rng.uniform(0, 0.6))
        assert kernel.segment_blocked(a, b, parts, clear) == segment_blocked_py(a, b, parts, clear)


@built
@pytest.mark.parametrize("seed", range(20))
def test_centroid_and_distance_match(seed):
    rng = np.random.default_rng(200 + seed)
    ws = kernel.Workspace()
    cell = [tuple(v) for v in convex_hull(rng.uniform(-10, 10, (9, 2))).tolist()]
    for _ in range(5):
        t = tuple(rng.uniform(-15, 15, 2))
        lam = float(rng.uniform(0.2, 3.0))
        got = kernel.euclidean_centroid(ws, cell, t, lam)
        ref = euclidean_centroid(cell, t, lam)
        assert got is not None and ref is not None
        assert got == pytest.approx(ref, rel=1e-12, abs=1e-12)
        for k in (1, 2, len(cell)):
            pts = np.asarray(cell[:k], float)
            qx, qy = kernel.ffi.new("double *"), kernel.ffi.new("double *")
            flat = kernel.ffi.from_buffer("double[]", np.ascontiguousarray(pts))
            d = kernel.lib.pe_point_polygon(t[0], t[1], flat, k, qx, qy)
            dr, (rx, ry) = point_polygon_distance(t, pts)
            assert d == pytest.approx(dr, abs=1e-12)
            assert (qx[0], qy[0]) == pytest.approx((rx, ry), abs=1e-12)
    assert kernel.euclidean_centroid(ws, cell[:2], (0.0, 0.0), 1.0) is None


@pytest.mark.parametrize(
    ("scenario", "evader"),
    [("dense", "mcp"), ("dynamic", "mcp"), ("dense", "gp"), ("dynamic", "pfp")],
)
@built
def test_becbvc_decisions_match_the_python_path(scenario, evader, monkeypatch):
    def run(fast):
        monkeypatch.setattr(kernel, "AVAILABLE", fast)
        env = pursuit_env.parallel_env(scenario=scenario, n_pursuers=4, evader_policy=evader)
        pols = {a: make_policy("becbvc", record_trace=False) for a in env.possible_agents}
        env.reset(seed=3)
        out = []
        for _ in range(60):
            if not env.agents:
                break
            acts = {a: pols[a].act(env.view(a)) for a in env.agents}
            out.append(np.stack(list(acts.values())))
            env.step(acts)
        return np.array(out)

    fast, slow = run(True), run(False)
    assert fast.shape == slow.shape and len(fast) > 20
    np.testing.assert_allclose(fast, slow, atol=1e-7)  # the evader's path too: same trajectory


@built
@pytest.mark.parametrize("seed", range(10))
def test_evader_safe_step_matches_the_python_path(seed, monkeypatch):
    from agents.evaders import safe_velocity

    env = pursuit_env.parallel_env(scenario="dense" if seed % 2 else "dynamic", n_pursuers=3)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(20):
        v = env.view("evader_0")
        want = rng.normal(0, 1.5, 2)
        monkeypatch.setattr(kernel, "AVAILABLE", True)
        fast = safe_velocity(v, want)
        monkeypatch.setattr(kernel, "AVAILABLE", False)
        slow = safe_velocity(v, want)
        np.testing.assert_allclose(fast, slow, atol=1e-9)
        env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
        if not env.agents:
            break


@built
@pytest.mark.parametrize("seed", range(12))
def test_grid_mask_and_dijkstra_match_scipy(seed):
    from scipy.sparse.csgraph import dijkstra

    from agents.navigation import _grid_graph

    rng = np.random.default_rng(300 + seed)
    parts = _parts(rng, int(rng.integers(1, 14)))
    radius, h = float(rng.uniform(0.0, 0.5)), float(rng.choice([0.25, 0.4, 0.5]))
    window = (-12.0, -8.0, 12.0, 16.0)
    blocked, adjacency = _grid_graph(parts, radius, h, window)
    fast = kernel.grid_mask(parts, radius, window, h)
    assert fast.shape == blocked.shape
    assert (fast == blocked).all()
    free = np.flatnonzero(~blocked.ravel())
    for src in rng.choice(free, 3):
        ref = dijkstra(adjacency, directed=False, indices=int(src)).reshape(blocked.shape)
        got = kernel.grid_dijkstra(blocked, h, int(src))
        assert (np.isinf(got) == np.isinf(ref)).all()
        ok = np.isfinite(ref)
        np.testing.assert_allclose(got[ok], ref[ok], rtol=1e-12, atol=1e-12)


@built
@pytest.mark.parametrize("seed", range(10))
def test_edge_distances_are_the_numpy_bits(seed):
    from pursuit_env.geometry import EdgeSet

    rng = np.random.default_rng(400 + seed)
    polys = list(_parts(rng, int(rng.integers(1, 30))))
    polys.append(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]))  # vertices and edges hit
    es = EdgeSet(polys)
    pts = np.vstack([rng.uniform(-10, 10, (7, 2)), [[0.0, 0.0], [0.5, 0.0], [0.5, 0.25]]])
    for s in (es, es.shifted(rng.normal(0, 1, (len(polys), 2)))):
        d, q = s.distances(pts)
        d0, q0 = s.distances_numpy(pts)
        assert d.tobytes() == d0.tobytes() and q.tobytes() == q0.tobytes()


@built
def test_cell_sees_arrays_changed_in_place_and_copies_are_not_reused():
    ws = kernel.Workspace()
    box = box_polygon(-5, -5, 5, 5)
    pos = np.array([[0.0, 0.0], [2.0, 0.0]])
    radii = np.zeros(2)
    a = kernel.robot_cell(ws, box, 0, pos, radii, 2, False, -1, 0.0, (), 0.0)
    assert max(x for x, _ in a) == pytest.approx(1.0)
    pos[1, 0] = 4.0  # the same array, moved robot: the cell must follow
    b = kernel.robot_cell(ws, box, 0, pos, radii, 2, False, -1, 0.0, (), 0.0)
    assert max(x for x, _ in b) == pytest.approx(2.0)
    wide = np.zeros((2, 4))
    view = wide[:, ::2]  # not contiguous: converted, never cached
    view[1, 0] = 2.0
    kernel.robot_cell(ws, box, 0, view, radii, 2, False, -1, 0.0, (), 0.0)
    view[1, 0] = 4.0
    c = kernel.robot_cell(ws, box, 0, view, radii, 2, False, -1, 0.0, (), 0.0)
    assert max(x for x, _ in c) == pytest.approx(2.0)


@built
@pytest.mark.parametrize("seed", range(10))
def test_encoded_observations_are_the_numpy_bits(seed):
    from pursuit_env import view as pv

    rng = np.random.default_rng(500 + seed)
    n = int(rng.integers(1, 7))
    big_n = n + 1
    n_parts, k = int(rng.integers(0, 9)), int(rng.integers(0, 6))
    rows = np.sort(rng.choice(big_n, int(rng.integers(1, big_n + 1)), replace=False))
    pos, vel, acc = (rng.normal(0, 5, (big_n, 2)) for _ in range(3))
    dist = np.round(rng.uniform(0, 8, (len(rows), n_parts)), 1)  # ties on purpose
    near = rng.normal(0, 5, (len(rows), n_parts, 2))
    args = (rows, pos, vel, acc, pv.other_order(n), np.array([0.5, -1.0]), dist, near, 5.0, k)
    got = pv.encode_rows(*args)
    rows_i = rows.astype(np.intp)
    gh = pv._gather_stacked(rows_i.tobytes(), pv.other_order(n).tobytes(), big_n, n, k)
    flat = np.concatenate((pos, vel, acc, np.array([0.5, -1.0]), pv._ZERO), axis=None)
    ref = pv._encode_numpy(rows_i, rows_i.tobytes(), pos, flat, gh, n, dist, near, 5.0, k)
    assert got.dtype == ref.dtype and got.tobytes() == ref.tobytes()


@built
@pytest.mark.parametrize("scenario", ["dense", "dynamic"])
def test_oavc_cells_match_the_python_path(scenario, monkeypatch):
    env = pursuit_env.parallel_env(scenario=scenario, n_pursuers=4, evader_policy="mcp")
    pol = make_policy("oavc")
    env.reset(seed=5)
    rng = np.random.default_rng(5)
    for _ in range(25):
        for a in env.agents:
            v = env.view(a)
            monkeypatch.setattr(kernel, "AVAILABLE", True)
            fast = pol.cell(v)
            monkeypatch.setattr(kernel, "AVAILABLE", False)
            slow = pol.cell(v)
            _same_poly(fast, slow)
        env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
        if not env.agents:
            break
