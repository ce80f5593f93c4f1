import math

import numpy as np
import pytest

import pursuit_env
from agents.geometry import point_polygon_distance, polygon_centroid
from pursuit_env import Outcome, geometry
from pursuit_env.metrics import capture_distance, min_pursuer_distance
from tests.conftest import box, scene

SQUARE = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]])
WIDE = np.array([[0.0, 0.0], [6.0, 0.0], [6.0, 2.0], [0.0, 2.0]])  # non-square: axis bugs


@pytest.mark.parametrize(
    ("pursuers", "evader", "expected"),
    [
        (SQUARE, (2, 2), -2.0),
        (SQUARE, (1, 2), -1.0),
        (SQUARE, (3.5, 1), -0.5),
        (SQUARE, (4, 2), 0.0),
        (SQUARE, (6, 2), 2.0),
        (SQUARE, (5, 5), math.sqrt(2)),
        (WIDE, (3, 1), -1.0),
        (WIDE, (3, 0.5), -0.5),
        (WIDE, (5.8, 1.0), -0.2),
        (WIDE, (7, 1), 1.0),
        (WIDE, (3, -3), 3.0),
        (np.array([[0.0, 0], [4, 0], [0, 4]]), (1, 1), -1.0),
        (np.array([[0.0, 0], [2, 0], [4, 0]]), (2, 1), 1.0),  # collinear: no interior
        (np.array([[0.0, 0], [2, 0], [4, 0]]), (6, 0), 2.0),
        (np.array([[1.0, 1]]), (4, 5), 5.0),
    ],
)
def test_encirclement_distance_by_hand(pursuers, evader, expected):
    assert geometry.signed_distance_to_hull(evader, pursuers) == pytest.approx(expected)


def test_encirclement_distance_ignores_interior_pursuers():
    pts = np.vstack([SQUARE, [[2.0, 2.5], [1.0, 1.0]]])
    assert geometry.signed_distance_to_hull((2, 2), pts) == pytest.approx(-2.0)


def test_capture_distance_is_between_bodies():
    pos = np.array([[3.0, 0.0], [0.0, 5.0], [0.0, 0.0]])
    assert capture_distance(pos, np.array([0.3, 0.3, 0.3])) == pytest.approx(2.4)
    assert capture_distance(pos, np.array([0.3, 0.5, 0.2])) == pytest.approx(2.5)
    touching = np.array([[0.5, 0.0], [0.0, 0.0]])
    assert capture_distance(touching, np.array([0.3, 0.3])) == 0.0


def test_min_pursuer_distance_small_and_large():
    pts = np.array([[0.0, 0], [3, 4], [10, 0]])
    assert min_pursuer_distance(pts) == pytest.approx(5.0)
    assert min_pursuer_distance(pts[:1]) == math.inf
    rng = np.random.default_rng(0)
    many = rng.uniform(0, 50, (40, 2))
    brute = min(math.dist(many[i], many[j]) for i in range(40) for j in range(i + 1, 40))
    assert min_pursuer_distance(many) == pytest.approx(brute)


def test_env_reports_hand_computed_metrics():
    sc = scene(obstacles=[box(10, -1, 12, 1)])
    env = pursuit_env.parallel_env(scenario=sc, n_pursuers=4, capture_radius=0.5)
    pos = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0], [1.0, 2.0]])
    _, infos = env.reset(seed=0, options={"positions": pos})
    info = infos["pursuer_0"]
    assert info["encirclement_distance"] == pytest.approx(-1.0)
    assert info["encircled"] == 1
    # nearest pursuer (0,0) or (0,4) at sqrt(5) from the evader, minus r_i + r_e
    assert info["capture_distance"] == pytest.approx(math.sqrt(5) - 0.6)
    assert info["min_pursuer_distance"] == pytest.approx(4.0)
    assert info["min_obstacle_distance"] == pytest.approx(6.0)  # (4,0) to x = 10
    assert info["outcome"] == Outcome.RUNNING and info["time"] == 0.0
    assert info["encirclement_time"] == 0.0


def test_point_polygon_distance_and_edge_set_agree(rng):
    polys = [geometry.as_ccw(box(0, 0, 2, 1)), geometry.as_ccw([[5, 5], [7, 5], [6, 7]])]
    assert point_polygon_distance((3, 0.5), polys[0])[0] == pytest.approx(1.0)
    assert point_polygon_distance((1, 0.5), polys[0])[0] == 0.0
    d, q = point_polygon_distance((-1, -1), polys[0])
    assert d == pytest.approx(math.sqrt(2)) and q == pytest.approx((0, 0))
    es = geometry.EdgeSet(polys)
    pts = rng.uniform(-2, 9, (300, 2))
    dist, near = es.distances(pts)
    for a, p in enumerate(pts):
        for k, poly in enumerate(polys):
            dd, qq = point_polygon_distance(p, poly)
            assert dist[a, k] == pytest.approx(dd, abs=1e-12)
            assert near[a, k] == pytest.approx(qq, abs=1e-12)


def test_convex_hull_degenerate_inputs():
    assert geometry.convex_hull([[1, 1], [1, 1]]).shape == (1, 2)
    assert geometry.convex_hull([[0, 0], [1, 1], [2, 2], [3, 3]]).tolist() == [[0, 0], [3, 3]]
    hull = geometry.convex_hull(np.vstack([SQUARE, [[2, 2], [2, 0]]]))
    assert len(hull) == 4 and geometry.signed_area(hull) == pytest.approx(16.0)


@pytest.mark.parametrize(
    ("poly", "convex"),
    [
        (box(0, 0, 1, 1), True),
        ([[0, 0], [1, 0], [0.5, 1]], True),
        ([[0, 0], [2, 0], [2, 2], [1, 0.5], [0, 2]], False),  # a notch
        ([[0, 0], [1, 0], [2, 0]], False),  # collinear, no area
        ([[0, 0], [2, 2], [2, 0], [0, 2]], False),  # bow tie
    ],
)
def test_is_convex(poly, convex):
    assert geometry.is_convex(poly) is convex


def test_polygon_centroid():
    area, cx, cy = polygon_centroid(WIDE)
    assert (area, cx, cy) == pytest.approx((12.0, 3.0, 1.0))


def _sampled_escape(pos, speed, radius, rc, box, directions, samples):
    """The straight-escape test by sampling each run at ``samples`` times (a brute force)."""
    pe, ve = pos[-1], speed[-1]
    ang = np.linspace(0.0, 2 * np.pi, directions, endpoint=False)
    free = []
    for u in np.column_stack([np.cos(ang), np.sin(ang)]):
        with np.errstate(divide="ignore"):
            tx = [(box[2] - pe[0]) / u[0] if u[0] > 0 else (box[0] - pe[0]) / u[0] if u[0] < 0
                  else np.inf]  # fmt: skip
            ty = [(box[3] - pe[1]) / u[1] if u[1] > 0 else (box[1] - pe[1]) / u[1] if u[1] < 0
                  else np.inf]  # fmt: skip
        t = min(tx[0], ty[0]) / ve * np.linspace(0.0, 1.0, samples)
        path = pe + ve * t[:, None] * u
        hit = any(
            (
                np.linalg.norm(path - pos[i], axis=1) - (radius[i] + radius[-1] + rc)
                <= speed[i] * t
            ).any()
            for i in range(len(pos) - 1)
        )
        free.append(not hit)
    return any(free), np.array(free)


def test_the_straight_escape_test_is_exact_over_the_whole_run():
    """Against a brute force sampling each run 20,000 times: the exact test finds every
    intercept the samples find (never more escapes), slower and faster evaders alike."""
    from pursuit_env.metrics import straight_escape_exists

    rng = np.random.default_rng(7)
    box = (-10.0, -10.0, 10.0, 10.0)
    tried = agree = escapes = 0
    for k in range(60):
        n = int(rng.integers(1, 4))
        pos = rng.uniform(-6, 6, (n + 1, 2))
        speed = np.r_[rng.uniform(0.1, 0.4, n), rng.uniform(0.1, 0.4)]
        radius = np.full(n + 1, 0.3)
        if any(np.linalg.norm(pos[i] - pos[-1]) <= 1.7 for i in range(n)):
            continue  # a start inside capture reach
        exact = straight_escape_exists(pos, speed, radius, 1.0, box, directions=36)
        brute, _ = _sampled_escape(pos, speed, radius, 1.0, box, 36, 20_000)
        assert not (exact and not brute), (k, pos, speed)  # exact free => sampled free
        tried += 1
        agree += exact == brute
        escapes += exact
    assert tried >= 30 and agree == tried
    assert 0 < escapes < tried  # both answers were tested
