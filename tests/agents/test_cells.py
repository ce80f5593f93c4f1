import itertools
import math

import numpy as np
import pytest
import shapely

from agents.cells import clip_robots, obstacle_halfplanes
from agents.geometry import (
    box_polygon,
    clip_halfplanes,
    point_polygon_distance,
    separating_halfplane,
    separating_halfplane_qp,
)
from pursuit_env import geometry
from pursuit_env.geometry import as_ccw


def _random_positions(rng, k, lo=0.0, hi=20.0, min_gap=0.8):
    pts = []
    while len(pts) < k:
        q = rng.uniform(lo, hi, 2)
        if all(np.hypot(*(q - p)) >= min_gap for p in pts):
            pts.append(q)
    return np.array(pts)


def _cells(positions, box, radii=None, buffer=False):
    n = len(positions)
    radii = np.zeros(n) if radii is None else radii
    return [
        clip_robots(box_polygon(*box), i, positions, radii, [j for j in range(n) if j != i], buffer)
        for i in range(n)
    ]


@pytest.mark.parametrize("seed", range(30))
def test_voronoi_cells_tile_the_box_and_hold_their_generators(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 12))
    pos = _random_positions(rng, n + 1)
    pe = pos[-1]
    box = (pe[0] - 7.0, pe[1] - 3.0, pe[0] + 7.0, pe[1] + 3.0)  # non-square E
    cells = _cells(pos, box)
    polys = [shapely.Polygon(c) if len(c) >= 3 else shapely.Polygon() for c in cells]
    e_area = shapely.box(*box).area
    assert sum(p.area for p in polys) == pytest.approx(e_area, rel=1e-9)
    for a, b in itertools.combinations(polys, 2):
        assert a.intersection(b).area < 1e-9
    for p, c, q in zip(pos, cells, polys, strict=True):
        if box[0] <= p[0] <= box[2] and box[1] <= p[1] <= box[3]:
            assert len(c) >= 3 and q.buffer(1e-9).contains(shapely.Point(p))


@pytest.mark.parametrize("seed", range(30))
def test_buffered_cells_keep_bodies_apart(seed):
    rng = np.random.default_rng(100 + seed)
    n = int(rng.integers(2, 10))
    radii = rng.uniform(0.1, 0.4, n)
    pos = _random_positions(rng, n, min_gap=1.0)
    box = (-5.0, -5.0, 25.0, 25.0)
    cells = _cells(pos, box, radii, buffer=True)
    for i, j in itertools.combinations(range(n), 2):
        if len(cells[i]) < 3 or len(cells[j]) < 3:
            continue
        gap = shapely.Polygon(cells[i]).distance(shapely.Polygon(cells[j]))
        assert gap >= radii[i] + radii[j] - 1e-9
    for i in range(n):  # and each robot lies in its own buffered cell
        assert shapely.Polygon(cells[i]).buffer(1e-9).contains(shapely.Point(pos[i]))


def _random_convex(rng):
    c = rng.uniform(-5, 5, 2)
    pts = c + rng.uniform(0.3, 2.0) * np.column_stack(
        [np.cos(a := np.sort(rng.uniform(0, 2 * np.pi, int(rng.integers(3, 9))))), np.sin(a)]
    )
    return as_ccw(geometry.convex_hull(pts))


@pytest.mark.parametrize("seed", range(60))
def test_separating_halfplane_separates_and_matches_osqp(seed):
    rng = np.random.default_rng(seed)
    poly = _random_convex(rng)
    while True:
        p = rng.uniform(-8, 8, 2)
        if point_polygon_distance(p, poly)[0] > 0.05:
            break
    nx, ny, c = separating_halfplane(p, poly)
    assert nx * p[0] + ny * p[1] < c  # the robot on its side
    assert (poly @ np.array([nx, ny]) >= c - 1e-9).all()  # the obstacle on the other
    d, _ = point_polygon_distance(p, poly)
    assert c - (nx * p[0] + ny * p[1]) == pytest.approx(d)  # pushed onto the obstacle
    qnx, qny, qc = separating_halfplane_qp(p, poly)
    assert (qnx, qny, qc) == pytest.approx((nx, ny, c), abs=1e-6)
    # buffered by r: the half-plane keeps a disk of radius r off the obstacle
    _, _, bc = separating_halfplane(p, poly, buffer=0.3)
    assert bc == pytest.approx(c - 0.3)


def test_separator_for_a_robot_touching_or_inside_an_obstacle():
    sq = as_ccw(box_polygon(0, 0, 2, 2))
    nx, ny, c = separating_halfplane((2.0, 1.0), sq)  # on the right face
    assert (nx, ny, c) == pytest.approx((-1.0, 0.0, -2.0))
    nx, ny, c = separating_halfplane((1.9, 1.0), sq)  # just inside: nearest face
    assert (nx, ny) == pytest.approx((-1.0, 0.0)) and c == pytest.approx(-2.0)
    # the half-plane is still a valid (non-empty) constraint for a cell
    cell = clip_halfplanes(box_polygon(-5, -5, 8, 8), [(nx, ny, c)])
    assert len(cell) >= 3 and max(x for x, _ in cell) == pytest.approx(8.0)


def test_coincident_and_collinear_robots_give_valid_cells():
    pos = np.array([[1.0, 1.0], [1.0, 1.0], [5.0, 1.0]])
    cells = _cells(pos, (-10, -10, 10, 10))
    assert all(len(c) >= 3 for c in cells)
    areas = [shapely.Polygon(c).area for c in cells]
    assert sum(areas) == pytest.approx(400.0)
    line = np.array([[0.0, 0.0], [2.0, 0.0], [4.0, 0.0], [6.0, 0.0]])
    cells = _cells(line, (-10, -10, 10, 10))
    assert sum(shapely.Polygon(c).area for c in cells) == pytest.approx(400.0)
    assert all(
        shapely.Polygon(c).buffer(1e-9).contains(shapely.Point(p))
        for c, p in zip(cells, line, strict=True)
    )


def test_obstacle_culling_keeps_the_cell_exact(rng):
    parts = [_random_convex(rng) + rng.uniform(-20, 20, 2) for _ in range(40)]
    for _ in range(50):
        p = rng.uniform(-20, 20, 2)
        if min(point_polygon_distance(p, q)[0] for q in parts) < 0.5:
            continue
        box = box_polygon(p[0] - 6, p[1] - 6, p[0] + 6, p[1] + 6)
        reach = max(math.hypot(x - p[0], y - p[1]) for x, y in box)
        culled = clip_halfplanes(box, obstacle_halfplanes(p, 0.3, parts, reach))
        every = clip_halfplanes(box, [separating_halfplane(p, q, 0.3) for q in parts])
        assert shapely.Polygon(culled).symmetric_difference(shapely.Polygon(every)).area < 1e-9
