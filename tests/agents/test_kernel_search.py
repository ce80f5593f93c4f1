"""The resumable grid Dijkstra (``kernel.GridSearch``) and the lazy ``navigation.Field``.

A search stopped once the nodes asked for are settled, and resumed in any order, must
give at those nodes the bits of the full ``kernel.grid_dijkstra`` field, and its
``g`` / ``lookup`` / centroids the full field's.
"""

import numpy as np
import pytest
from scipy.sparse.csgraph import connected_components

from agents import kernel, navigation
from agents.geometry import box_polygon
from pursuit_env.geometry import convex_hull

built = pytest.mark.skipif(not kernel.AVAILABLE, reason="compiled path not in use")


def _parts(rng, k):
    """Random convex parts and a closed square ring (a pocket no path enters)."""
    out = []
    for _ in range(k):
        c = rng.uniform(-10, 10, 2)
        pts = c + rng.normal(0, rng.uniform(0.2, 1.5), (rng.integers(3, 9), 2))
        out.append(convex_hull(pts))
    cx, cy = rng.uniform(-6, 6, 2)
    r, t = float(rng.uniform(1.5, 3.0)), 0.3
    for x0, y0, x1, y1 in (
        (cx - r, cy - r, cx + r, cy - r + t),
        (cx - r, cy + r - t, cx + r, cy + r),
        (cx - r, cy - r, cx - r + t, cy + r),
        (cx + r - t, cy - r, cx + r, cy + r),
    ):
        out.append(np.array(box_polygon(x0, y0, x1, y1), dtype=float))
    return tuple(out)


def _grid(seed):
    rng = np.random.default_rng(900 + seed)
    parts = _parts(rng, int(rng.integers(2, 16)))
    radius, h = float(rng.uniform(0.05, 0.5)), float(rng.choice([0.25, 0.4, 0.5]))
    window = (-12.0, -12.0, 12.0, 16.0)
    blocked = kernel.grid_mask(parts, radius, window, h)
    return rng, parts, radius, h, window, blocked


def _same(a, b):
    return np.asarray(a, dtype=float).tobytes() == np.asarray(b, dtype=float).tobytes()


@built
@pytest.mark.parametrize("seed", range(8))
def test_components_are_the_graphs(seed):
    _, parts, radius, h, window, blocked = _grid(seed)
    ref_blocked, adjacency = navigation._grid_graph(parts, radius, h, window)
    assert (ref_blocked == blocked).all()
    graph = kernel.GridGraph(blocked)
    assert graph.comp is None  # labelled only when a search needs it
    comp = graph.label()
    free = ~blocked.ravel()
    assert (comp.ravel()[~free] == -1).all()
    _, labels = connected_components(adjacency, directed=False)
    a, b = comp.ravel()[free], labels[free]
    # the same partition: each label of one maps to exactly one label of the other
    pairs = np.unique(np.column_stack([a, b]), axis=0)
    assert len(pairs) == len(np.unique(a)) == len(np.unique(b))
    assert graph.n_components == len(np.unique(a)) > 1  # the ring's inside: its own


@built
@pytest.mark.parametrize("seed", range(24))
def test_resumed_search_is_the_full_fields_bits(seed):
    rng, _, _, h, _, blocked = _grid(seed)
    ny, nx = blocked.shape
    graph = kernel.GridGraph(blocked)
    if seed % 2:  # labelled from the start; else once a search misses a node
        graph.label()
    free = np.flatnonzero(~blocked.ravel())
    stopped_early = tentative_differs = False
    for src in rng.choice(free, 3):
        full = kernel.grid_dijkstra(blocked, h, int(src))
        reach = np.isfinite(full)
        s = kernel.GridSearch(graph, h, int(src))
        asked = np.zeros((ny, nx), dtype=bool)
        for _ in range(int(rng.integers(2, 9))):  # boxes of every size, in random order
            i0, i1 = np.sort(rng.integers(-3, nx + 3, 2))
            j0, j1 = np.sort(rng.integers(-3, ny + 3, 2))
            if rng.random() < 0.5:  # small boxes: the search stops early
                i1, j1 = min(i1, i0 + 4), min(j1, j0 + 4)
            box = np.zeros((ny, nx), dtype=bool)
            box[max(j0, 0) : j1 + 1, max(i0, 0) : i1 + 1] = True
            s.settle_nodes(np.flatnonzero(box).astype(np.intc))
            asked |= box
            assert _same(s.g[asked], full[asked])
            done = s.done.reshape(ny, nx).astype(bool)
            assert s.complete or done[asked & reach].all()  # settled, not just reached
            assert _same(s.g[done], full[done])  # every settled node is final
            if not s.complete:
                stopped_early = True
                # not yet final: tentative or not reached (inf), not the full field's
                tentative_differs |= bool((s.g[~done] != full[~done]).any())
        idx = rng.integers(0, nx * ny, int(rng.integers(1, 30))).astype(np.intc)
        s.settle_nodes(idx)
        assert _same(s.g.ravel()[idx], full.ravel()[idx])
        assert _same(s.finish(), full)
        assert s.complete
    assert stopped_early and tentative_differs  # reading an unsettled node would fail


@built
def test_search_from_a_blocked_or_lone_source():
    blocked = np.zeros((6, 7), dtype=bool)
    blocked[2, :] = True  # a wall: the rows below cannot be reached from above
    graph = kernel.GridGraph(blocked)
    s = kernel.GridSearch(graph, 0.4, 2 * 7 + 3)  # on the wall
    assert s.complete and np.isinf(s.g).all()
    src = 4 * 7 + 1
    full = kernel.grid_dijkstra(blocked, 0.4, src)
    s = kernel.GridSearch(graph, 0.4, src)
    above = np.arange(2 * 7, dtype=np.intc)  # rows 0 and 1
    s.settle_nodes(above)  # only the unreachable side: the search cannot tell, ends
    assert s.complete and _same(s.g, full)
    assert graph.comp is not None and graph.n_components == 2  # so the graph is labelled
    s = kernel.GridSearch(graph, 0.4, src)
    s.settle_nodes(above)  # now known to be out of reach: nothing to search
    assert not s.complete
    assert np.isinf(s.g[:3]).all() and s.done.sum() == 0
    s.settle_nodes(np.array([3 * 7 + 6], dtype=np.intc))  # the far corner of its side
    assert not s.complete and s.g[3, 6] == full[3, 6]
    assert _same(s.finish(), full)


def _cells(rng, k):
    for _ in range(k):
        c = rng.uniform(-10, 10, 2)
        yield [tuple(p) for p in convex_hull(c + rng.normal(0, rng.uniform(0.3, 4.0), (7, 2)))]


@built
@pytest.mark.parametrize("seed", range(12))
def test_lazy_field_reads_the_full_fields_bits(seed):
    rng, parts, radius, h, _, _ = _grid(seed)
    navigation.clear_cache()
    ws = kernel.Workspace()
    stopped_early = False
    for _ in range(3):
        pe = rng.uniform(-8, 8, 2)
        lo, hi = (-9.0, -9.0), (9.0, 12.0)
        field = navigation.geodesic_field(parts, radius, pe, lo, hi, h)
        assert field.search is not None and not field.search.complete
        s = field.search
        full_g = kernel.grid_dijkstra(s.graph.mask.view(bool), h, s.source)
        reach = np.isfinite(full_g).ravel()
        full = navigation.Field(field.x0, field.y0, field.h, full_g)
        assert full.search is None
        lam = float(rng.uniform(0.5, 5.0))
        for cell in _cells(rng, 6):  # the centroid path: the kernel and the reference
            kernel.euclidean_centroid(ws, cell, (0.0, 0.0), 1.0)  # leaves the cell in ws
            got = kernel.grid_centroid(ws, field, lam)
            _assert_final(s, field, np.asarray(navigation.cell_quadrature(cell)[0]), reach)
            assert got == kernel.grid_centroid(ws, full, lam)
            assert navigation.weighted_centroid(cell, field, lam) == (
                navigation.weighted_centroid(cell, full, lam)
            )
            # the same field object, asked again (another pursuer): found in the cache
            again = navigation.geodesic_field(parts, radius, pe, lo, hi, h)
            assert again is field
        blo = rng.uniform(-12, 14, 2)
        bhi = blo + rng.uniform(0.0, 3.0, 2)
        box = rng.uniform(blo, bhi, (40, 2))
        assert _same(field.lookup(box), full.lookup(box))
        _assert_final(s, field, box, reach)
        pts = rng.uniform(-14, 18, (40, 2))
        assert _same(field.lookup(pts), full.lookup(pts))
        stopped_early |= not s.complete
        assert _same(field.g, full_g)  # .g runs the search to its end
        assert field.search.complete
        assert _same(field.lookup(pts), full.lookup(pts))
    assert stopped_early


def _assert_final(s, field, pts, reach):
    """Each node nearest to a point of ``pts`` in the window is final in search ``s``.

    ``reach``: the nodes with a finite distance in the full field (row-major).
    """
    ny, nx = field.shape
    ix = np.rint((pts[:, 0] - field.x0) / field.h).astype(int)
    iy = np.rint((pts[:, 1] - field.y0) / field.h).astype(int)
    ok = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
    q = iy[ok] * nx + ix[ok]
    if not s.complete:  # settled, or blocked / out of the source's reach (inf)
        assert (s.done[q].astype(bool) | ~reach[q]).all()
