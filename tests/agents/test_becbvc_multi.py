"""B-ECBVC and the baselines with several evaders; one evader unchanged bit for bit."""

import math

import numpy as np
import pytest
import shapely

from agents import make_policy
from agents.assignment import assign
from agents.baselines import AreaMinimisation, ObstacleAwareVoronoi, SurroundHunt
from agents.becbvc import BECBVC
from agents.cells import clip_robots, obstacle_halfplanes
from agents.direct import DirectPursuer
from agents.geometry import box_polygon, clip_halfplanes
from agents.mpc import BECBVCMPC
from agents.shield import ShieldedPolicy
from pursuit_env.geometry import EdgeSet
from tests import golden
from tests.multiview import drop, multi_views, one_evader_digest


def test_one_evader_actions_are_the_golden_ones():
    """Every controller's actions on one-evader views (``multiview.one_evader_digest``)."""
    factories = {
        "becbvc": lambda p: BECBVC(**p),
        "becbvc-mpc": lambda p: BECBVCMPC(**p),
        "am": lambda p: AreaMinimisation(),
        "sh": lambda p: SurroundHunt(),
        "oavc": lambda p: ObstacleAwareVoronoi(),
        "shield": lambda p: ShieldedPolicy(DirectPursuer()),
    }
    digest, count = one_evader_digest(factories)
    assert count == 2520
    golden.check("controllers/one_evader_actions", digest)


def _random_views(count, seed):
    rng = np.random.default_rng(seed)
    out = []
    for k in range(count):
        n, m = int(rng.integers(3, 10)), int(rng.integers(2, 4))
        scenario = ("open", "dense", "corridor")[k % 3]
        views = multi_views(n, m, scenario, seed=int(rng.integers(1 << 30)))
        vel = rng.uniform(-1.0, 1.0, (n + m, 2))  # E's recursion reads the velocities
        out.append([v.__class__(**{**v.__dict__, "velocities": vel}) for v in views])
    return out


def _check_points(view, pts, tol=1e-7):
    """Points ``(k, 2)`` [m] keep to every bisector (buffered to pursuers, not to evaders)
    of ``view``'s robot and clear every static obstacle by its radius."""
    i, p, r = view.index, view.position, view.radius
    for j, pj in enumerate(view.positions):
        if j == i:
            continue
        u = (pj - p) / np.linalg.norm(pj - p)
        buffer = 0.0 if j in view.evader_indices else r
        assert ((pts - 0.5 * (p + pj)) @ u <= -buffer + tol).all(), (view.agent, j)
    if view.obstacles:
        d, _ = EdgeSet(list(view.obstacles)).distances(pts)
        assert d.min() >= r - tol, view.agent


def _keeps_to_its_cell(count, seed, params):
    """Run BECBVC(**params) two steps on ``count`` random view sets; check every step."""
    checked = 0
    for views in _random_views(count, seed=seed):
        pols = [BECBVC(**params) for _ in views]
        for _ in range(2):  # the second step runs E's recursion on the velocities
            for pol, v in zip(pols, views, strict=True):
                a = np.asarray(pol.act(v), dtype=float)
                t = pol.trace[-1]
                if not t["in_cell"] or t["recover"]:
                    continue  # a robot outside its cell first heads back (module docstring)
                q = v.position + a * v.speed_limit * v.dt
                cell = t["cell"]
                _check_points(v, np.vstack([cell, q]))  # the convex cell: its vertices
                assert shapely.Polygon(cell).buffer(1e-7).covers(shapely.Point(q))
                for part in v.obstacles:  # and no obstacle reaches into the cell
                    assert shapely.Polygon(cell).distance(shapely.Polygon(part)) >= v.radius - 1e-7
                checked += 1
    return checked


def test_the_step_keeps_to_the_cell_cut_by_every_robot_and_obstacle():
    assert _keeps_to_its_cell(24, 11, {}) > 150


@pytest.mark.full
@pytest.mark.parametrize(
    "params",
    [{}, {"intercept": 3.0}, {"density": "grid"}, {"blocked": "paper", "shrink": "paper"}],
)
def test_the_step_keeps_to_its_cell_over_many_views(params):
    assert _keeps_to_its_cell(300, 1234, params) > 2000


def _reference_cell(view, box):
    """The cell by the reference functions: every robot's bisector, then the separators."""
    pos = view.positions.tolist()
    others = [j for j in range(len(pos)) if j != view.index]
    poly = clip_robots(
        box, view.index, pos, view.radii, others, margin=1e-3, unbuffered=view.evader_indices
    )
    if not poly:
        return []
    reach = max(math.dist(q, view.position) for q in poly)
    planes = obstacle_halfplanes(view.position, view.radius, view.obstacles, reach, margin=1e-3)
    return clip_halfplanes(poly, planes)


def test_the_compiled_cell_is_the_reference_cell_with_several_evaders():
    compared = 0
    for views in _random_views(8, seed=21):
        for v in views:
            for half in (1.5, 30.0):
                x, y = float(v.position[0]), float(v.position[1])
                got = BECBVC().cell(v, (half, half), centre=(x, y))
                qp = BECBVC(separator="qp").cell(v, (half, half), centre=(x, y))  # plain Python
                h = half + v.radius  # the box cell() cuts: E grown by r_i
                ref = _reference_cell(v, box_polygon(x - h, y - h, x + h, y + h))
                assert bool(got) == bool(ref) == bool(qp)
                if got:
                    a, b, c = shapely.Polygon(got), shapely.Polygon(ref), shapely.Polygon(qp)
                    assert a.hausdorff_distance(b) < 1e-9
                    assert a.hausdorff_distance(c) < 1e-6
                    compared += 1
    assert compared > 100


def test_e_and_the_phase_come_from_the_sub_team_and_its_evader():
    seen_phases = set()
    for views in _random_views(12, seed=5):
        mapping = assign(views[0])
        for v in views:
            pol = BECBVC()
            pol.act(v)
            t = pol.trace[-1]
            ev = mapping[v.agent]
            pe = v.positions[v.agent_names.index(ev)]
            team = np.array(
                [v.positions[j] for j in range(v.n_pursuers) if mapping[v.agent_names[j]] == ev]
            )
            x0, y0, x1, y1 = t["box"]
            assert ((x0 + x1) / 2, (y0 + y1) / 2) == pytest.approx(tuple(pe), abs=1e-9)
            floor = 0.5 * (v.capture_radius + v.radius + float(v.radii[-1]))
            dx, dy = np.abs(team - pe).max(axis=0)  # eq. (10) over the sub-team only
            assert (x1 - x0) / 2 == pytest.approx(max(dx, floor), abs=1e-9)
            assert (y1 - y0) / 2 == pytest.approx(max(dy, floor), abs=1e-9)
            inside = len(team) >= 3 and shapely.MultiPoint(team).convex_hull.covers(
                shapely.Point(pe)
            )
            assert t["phase"] == ("capturing" if inside else "encircling")
            seen_phases.add(t["phase"])
    assert seen_phases == {"capturing", "encircling"}


def _ring(centre, radius, k=3):
    a = np.pi / 2 + 2 * np.pi * np.arange(k) / k
    return np.column_stack([centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a)])


def test_a_capture_reassigns_and_restarts_e_on_the_new_evader():
    # evader_0 encircled tightly by three pursuers; evader_1 and evader_2 by three more
    # each, 25 m away
    ev = np.array([[0.0, 0.0], [25.0, 0.0], [0.0, 25.0]])
    pos = np.vstack([_ring(ev[0], 2.5), _ring(ev[1], 5.0), _ring(ev[2], 5.0), ev])
    views = multi_views(9, 3, "open", positions=pos)
    pols = [BECBVC() for _ in views]
    for _ in range(3):
        for pol, v in zip(pols, views, strict=True):
            pol.act(v)
    lost = assign(views[0])
    assert [lost[f"pursuer_{i}"] for i in range(9)] == [f"evader_{k // 3}" for k in range(9)]
    assert all(pol.trace[-1]["phase"] == "capturing" for pol in pols)
    after = [drop(v, ["evader_0"]) for v in views]  # evader_0 captured
    mapping = assign(after[0])
    for pol, v in zip(pols, after, strict=True):
        pol.act(v)
        assert pol.assignment.changes == 2 and pol.assignment.mapping == mapping
        e = int(mapping[v.agent][-1])
        x0, y0, x1, y1 = pol.trace[-1]["box"]
        assert ((x0 + x1) / 2, (y0 + y1) / 2) == pytest.approx(tuple(ev[e]), abs=1e-9)
        if lost[v.agent] == "evader_0":
            # E restarts from eq. (10) over the new team (the new team encircles its
            # evader too) instead of going on shrinking the old 2.5 m box
            team = [i for i in range(9) if mapping[f"pursuer_{i}"] == f"evader_{e}"]
            dx, dy = np.abs(pos[team] - ev[e]).max(axis=0)
            assert pol.trace[-1]["phase"] == "capturing"
            assert (x1 - x0) / 2 == pytest.approx(dx, abs=1e-9)
            assert (y1 - y0) / 2 == pytest.approx(dy, abs=1e-9)


def test_am_moves_toward_its_evaders_voronoi_edge_among_every_robot():
    edges = 0
    for views in _random_views(10, seed=3):
        mapping = assign(views[0])
        for v in views:
            pol = AreaMinimisation()
            pe = v.positions[v.agent_names.index(mapping[v.agent])]
            edge = pol.shared_edge(v)
            vel = np.asarray(pol.act(v), float) * v.speed_limit
            if edge is None:
                d = pe - v.position
                np.testing.assert_allclose(vel, d / np.linalg.norm(d) * v.speed_limit, atol=1e-6)
                continue
            edges += 1
            mid = (np.asarray(edge[0]) + np.asarray(edge[1])) / 2
            # a genuine edge of the evader's cell: equidistant from it and this pursuer,
            # and no other robot nearer
            dist = np.linalg.norm(v.positions - mid, axis=1)
            assert dist[v.index] == pytest.approx(np.linalg.norm(pe - mid), abs=1e-7)
            assert dist.min() >= dist[v.index] - 1e-7
            d = mid - v.position
            np.testing.assert_allclose(vel, d / np.linalg.norm(d) * v.speed_limit, atol=1e-6)
    assert edges > 10


def test_am_nearest_rule_chases_the_nearest_neighbouring_evader():
    chose_farther = 0
    for views in _random_views(10, seed=8):
        for v in views:
            pol = AreaMinimisation(assignment="nearest")
            e, edge = pol.chase(v)
            dist = {k: float(np.linalg.norm(v.positions[k] - v.position)) for k in v.evader_indices}
            nearer = [k for k in v.evader_indices if dist[k] < dist[e]]
            if edge is None:  # no evader's cell touches this pursuer's: the nearest
                assert not nearer and all(pol.edge_with(v, k) is None for k in v.evader_indices)
                continue
            assert all(pol.edge_with(v, k) is None for k in nearer)
            chose_farther += bool(nearer)
            mid = (np.asarray(edge[0]) + np.asarray(edge[1])) / 2
            d = np.linalg.norm(v.positions - mid, axis=1)
            assert d[v.index] == pytest.approx(d[e], abs=1e-7) and d.min() >= d[e] - 1e-7
    assert chose_farther > 0  # some nearer evader was hidden behind other robots' cells


def test_sh_runs_its_law_on_the_sub_team_alone():
    for views in _random_views(6, seed=9):
        mapping = assign(views[0])
        for v in views:
            ev = mapping[v.agent]
            others = [a for a in v.agent_names if a != ev and mapping.get(a) != ev]
            alone = drop(v, others)  # the one-evader view of the sub-team, built apart
            got = SurroundHunt().act(v)
            np.testing.assert_array_equal(got, SurroundHunt().act(alone))


def test_oavc_centres_its_density_on_its_assigned_evader():
    for views in _random_views(6, seed=2):
        mapping = assign(views[0])
        for v in views:
            ev = mapping[v.agent]
            first = next(a for a in v.agent_names if a.startswith("evader_"))
            alone = drop(v, [a for a in v.agent_names if a.startswith("evader_") and a != ev])
            # the cell is among the pursuers only: the view with just its evader is the same
            np.testing.assert_array_equal(
                ObstacleAwareVoronoi().act(v), ObstacleAwareVoronoi().act(alone)
            )
            if ev != first:
                assert ObstacleAwareVoronoi().cell(v) == ObstacleAwareVoronoi().cell(alone)


@pytest.mark.parametrize("dynamics", ["double", "triple"])
def test_mpc_and_shield_run_with_several_evaders(dynamics):
    views = multi_views(6, 2, "dense", seed=1, dynamics=dynamics)
    for v in views:
        a = np.asarray(make_policy("becbvc", dynamics=dynamics).act(v))
        assert a.shape == (2,) and np.isfinite(a).all() and np.hypot(*a) <= 1.0 + 1e-6
        s = ShieldedPolicy(DirectPursuer())
        b = np.asarray(s.act(v))
        assert b.shape == (2,) and np.isfinite(b).all()


def test_no_evader_in_view_holds_still():
    v = drop(multi_views(3, 1, "open", seed=0)[0], ["evader_0"])
    assert np.asarray(BECBVC().act(v)).tolist() == [0.0, 0.0]
    assert math.isfinite(v.dt)


@pytest.mark.parametrize("method", ["mappo", "maddpg", "sb3"])
def test_learned_pursuers_refuse_several_evaders_naming_the_checkpoint(method):
    import pursuit_env

    env = pursuit_env.parallel_env(scenario="two_obstacles", n_pursuers=3, n_evaders=2)
    env.reset(seed=0)
    pol = make_policy(method)
    with pytest.raises(ValueError, match=r"n_evaders=1.*2 evaders") as err:
        pol.act(env.view("pursuer_0"))
    assert ".pt" in str(err.value) or ".zip" in str(err.value) or "checkpoint" in str(err.value)
    one = pursuit_env.parallel_env(scenario="two_obstacles", n_pursuers=3)
    one.reset(seed=0)
    assert np.isfinite(pol.act(one.view("pursuer_0"))).all()  # one evader: it acts
