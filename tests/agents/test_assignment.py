"""Pursuers to evaders (agents.assignment): balance, optimality, determinism, obstacles."""

import itertools

import numpy as np
import pytest

from agents.assignment import (
    TeamAssignment,
    assign,
    balanced_assignment,
    path_lengths,
)
from tests.conftest import box, scene
from tests.multiview import drop, multi_views


@pytest.mark.parametrize("n", range(1, 16))
@pytest.mark.parametrize("m", [1, 2, 3, 4])
def test_team_sizes_are_balanced_and_at_least_three_while_n_allows(n, m):
    rng = np.random.default_rng(100 * n + m)
    for _ in range(5):
        cols = balanced_assignment(rng.uniform(0.0, 30.0, (n, m)))
        sizes = np.bincount(cols, minlength=m)
        assert sizes.sum() == n and sizes.max() - sizes.min() <= 1
        assert sorted(sizes) == sorted([n // m + (k < n % m) for k in range(m)])
        if n >= 3 * m:
            assert sizes.min() >= 3


def _brute_force(cost):
    """The least total cost over every assignment with team sizes floor / ceil(n / m)."""
    n, m = cost.shape
    q, r = divmod(n, m)
    best = np.inf
    for cols in itertools.product(range(m), repeat=n):
        sizes = np.bincount(cols, minlength=m)
        if sizes.min() >= q and sizes.max() <= q + (r > 0) and (sizes > q).sum() == r:
            best = min(best, cost[np.arange(n), cols].sum())
    return best


@pytest.mark.parametrize(("n", "m"), [(5, 2), (7, 3), (6, 3), (4, 3), (2, 3)])
def test_the_assignment_is_the_cheapest_balanced_one(n, m):
    rng = np.random.default_rng(n * 10 + m)
    for _ in range(10):
        cost = rng.uniform(0.0, 20.0, (n, m))
        cols = balanced_assignment(cost)
        assert cost[np.arange(n), cols].sum() == pytest.approx(_brute_force(cost), abs=1e-9)


def test_bad_cost_matrix_is_refused():
    with pytest.raises(ValueError, match="cost must be"):
        balanced_assignment(np.zeros((3, 0)))
    with pytest.raises(ValueError, match="finite"):
        balanced_assignment(np.array([[1.0, np.inf]]))


def test_one_evader_takes_every_pursuer():
    views = multi_views(5, 1, "dense", seed=2)
    assert assign(views[0]) == {f"pursuer_{i}": "evader_0" for i in range(5)}


@pytest.mark.parametrize("scenario", ["open", "dense"])
def test_every_pursuer_computes_the_same_assignment_from_its_own_view(scenario):
    for seed in range(4):
        views = multi_views(12, 3, scenario, seed=seed)
        memories = [TeamAssignment() for _ in views]  # one robot each, no messages
        got = [mem.update(v) for mem, v in zip(memories, views, strict=True)]
        assert all(g == got[0] for g in got)
        assert set(got[0]) == {f"pursuer_{i}" for i in range(12)}
        assert sorted(
            list(got[0].values()).count(e) for e in ("evader_0", "evader_1", "evader_2")
        ) == [4, 4, 4]
        # and each robot's sub-team view holds exactly its team and its evader, last
        for mem, v in zip(memories, views, strict=True):
            team = mem.team_of(v)
            ev = got[0][v.agent]
            assert team.agent_names[-1] == ev and team.n_evaders == 1
            assert set(team.agent_names[:-1]) == {a for a, e in got[0].items() if e == ev}
            assert team.agent_names[team.index] == v.agent
            np.testing.assert_array_equal(team.position, v.position)


def test_relabelling_the_pursuers_relabels_the_assignment():
    rng = np.random.default_rng(7)
    for seed in range(5):
        first = multi_views(9, 3, "open", seed=seed)[0]
        pos = np.array(first.positions)
        base = assign(first)
        perm = rng.permutation(9)  # pursuer_k now stands where pursuer_perm[k] stood
        moved = assign(multi_views(9, 3, "open", positions=np.r_[pos[perm], pos[9:]])[0])
        assert all(moved[f"pursuer_{k}"] == base[f"pursuer_{perm[k]}"] for k in range(9)), seed


WALL = scene(obstacles=[box(4, -6, 5, 6)], spawn_box=[-10, -10, 12, 10])


def test_a_wall_makes_the_straight_line_nearest_evader_the_wrong_one():
    # the pursuer at (2, 0): evader_0 behind the wall 5 m away in a straight line,
    # evader_1 in the open 8 m away
    pos = [[2.0, 0.0], [7.0, 0.0], [-6.0, 0.0]]
    v = multi_views(1, 2, WALL, positions=pos)[0]
    cost = path_lengths(v.pursuer_positions, v.evader_positions, v.obstacles, 0.3)
    # round the inflated corners (3.7, 6.3) and (5.3, 6.3): two legs of hypot(1.7, 6.3) and 1.6
    assert cost[0, 0] == pytest.approx(2 * np.hypot(1.7, 6.3) + 1.6, abs=1e-9)
    assert cost[0, 1] == pytest.approx(8.0, abs=1e-12)  # in the open: the straight line
    assert assign(v) == {"pursuer_0": "evader_1"}
    open_view = multi_views(1, 2, "open", positions=pos)[0]  # no wall: the nearer one
    assert assign(open_view) == {"pursuer_0": "evader_0"}


def test_path_lengths_without_obstacles_are_straight_lines():
    rng = np.random.default_rng(3)
    p, e = rng.uniform(0, 10, (5, 2)), rng.uniform(0, 10, (2, 2))
    got = path_lengths(p, e, (), 0.3)
    np.testing.assert_array_equal(
        got, np.hypot(*(p[:, None, :] - e[None, :, :]).transpose(2, 0, 1))
    )


def test_reassignment_after_a_capture():
    views = multi_views(9, 3, "dense", seed=5)
    mems = [TeamAssignment() for _ in views]
    first = [mem.update(v) for mem, v in zip(mems, views, strict=True)]
    assert {*first[0].values()} == {"evader_0", "evader_1", "evader_2"}
    # the same robots in view (they moved): the assignment is kept, not recomputed
    again = [mem.update(v) for mem, v in zip(mems, views, strict=True)]
    assert again == first and all(mem.changes == 1 for mem in mems)
    # evader_1 is captured: it leaves every view, and every pursuer re-assigns alike
    after = [drop(v, ["evader_1"]) for v in views]
    got = [mem.update(v) for mem, v in zip(mems, after, strict=True)]
    assert all(g == got[0] for g in got) and all(mem.changes == 2 for mem in mems)
    assert (
        sorted(got[0].values()) == ["evader_0"] * 5 + ["evader_2"] * 4
        or sorted(got[0].values()) == ["evader_0"] * 4 + ["evader_2"] * 5
    )
    assert got[0] == assign(after[0])  # what a fresh robot computes from the same view


def test_evader_of_names_a_robot_with_no_assignment():
    v = drop(multi_views(3, 1, "open", seed=0)[0], ["evader_0"])
    with pytest.raises(ValueError, match="no evader assigned to 'pursuer_0'"):
        TeamAssignment().evader_of(v)
