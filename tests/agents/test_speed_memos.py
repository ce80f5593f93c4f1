"""The shortcuts of the several-evader closed loop: memos that change no bit.

``agents.assignment.CostMemo`` (the assignment's cost matrix, shared by the pursuers),
``team_view``'s shared rows, ``becbvc.team_geometry``'s few entries, and a digest of
seeded closed-loop episodes with several evaders taken before the shortcuts.
"""

from __future__ import annotations

import dataclasses
import gc
import hashlib

import numpy as np
import pytest

import pursuit_env
from agents import kernel, make_policy
from agents.assignment import (
    COSTS,
    CostMemo,
    assign,
    balanced_assignment,
    path_lengths,
    team_view,
)
from agents.becbvc import TEAM_MEMO_SIZE, team_geometry
from pursuit_env.view import COMPUTED_ONCE, read_only
from tests import golden

WALL = (np.array([[4.0, -3.0], [5.0, -3.0], [5.0, 3.0], [4.0, 3.0]]),)


def _robots(seed, n=6, m=2):
    rng = np.random.default_rng(seed)
    return rng.uniform(-8.0, 8.0, (n, 2)), rng.uniform(-8.0, 8.0, (m, 2))


def test_cost_memo_computes_once_per_input_and_returns_the_same_bits():
    memo = CostMemo(maxsize=4)
    pp, ee = _robots(0)
    first = memo(pp, ee, WALL, 0.3)
    assert memo.misses == 1
    again = memo(pp.copy(), ee.copy(), WALL, 0.3)  # equal content, other arrays: a hit
    assert memo.misses == 1
    direct = path_lengths(pp, ee, WALL, 0.3)
    assert first.tobytes() == direct.tobytes() and again.tobytes() == direct.tobytes()
    again[0, 0] = -1.0  # a copy: the cached matrix is not written through
    assert memo(pp, ee, WALL, 0.3).tobytes() == direct.tobytes()


def test_cost_memo_recomputes_when_any_input_changes():
    memo = CostMemo(maxsize=16)
    pp, ee = _robots(1)
    base = memo(pp, ee, WALL, 0.3)
    moved = pp.copy()
    moved[2, 1] = np.nextafter(moved[2, 1], np.inf)  # one ulp
    other_ev = ee.copy()
    other_ev[1, 0] += 0.5
    wall2 = (WALL[0].copy(),)  # equal values, another array: keyed on identity
    for args in ((moved, ee, WALL, 0.3), (pp, other_ev, WALL, 0.3), (pp, ee, WALL, 0.31),
                 (pp, ee, wall2, 0.3), (pp[:5], ee, WALL, 0.3)):  # fmt: skip
        before = memo.misses
        got = memo(*args)
        assert memo.misses == before + 1
        assert got.tobytes() == path_lengths(*args).tobytes()
    assert memo(pp, ee, WALL, 0.3).tobytes() == base.tobytes()
    assert memo.misses == 6


def test_cost_memo_is_bounded_least_recently_used_first():
    memo = CostMemo(maxsize=3)
    inputs = [_robots(s) for s in range(5)]
    for pp, ee in inputs:
        memo(pp, ee, WALL, 0.2)
    assert len(memo) == 3 and memo.misses == 5
    memo(*inputs[4], WALL, 0.2)  # kept
    assert memo.misses == 5
    memo(*inputs[0], WALL, 0.2)  # dropped: computed again
    assert memo.misses == 6 and len(memo) == 3
    memo.clear()
    assert len(memo) == 0
    with pytest.raises(ValueError, match="maxsize"):
        CostMemo(maxsize=0)


def test_cost_memo_holds_its_parts_so_ids_cannot_be_reused():
    memo = CostMemo(maxsize=64)
    pp, ee = _robots(2, n=4, m=2)
    for k in range(30):  # without the held parts, CPython reuses the freed arrays' ids
        x = 2.0 + 0.2 * k
        parts = (np.array([[x, -5.0], [x + 0.5, -5.0], [x + 0.5, 5.0], [x, 5.0]]),)
        got = memo(pp, ee, parts, 0.25)
        gc.collect()
        assert got.tobytes() == path_lengths(pp, ee, parts, 0.25).tobytes()
    assert memo.misses == 30


def test_every_pursuer_of_an_episode_start_shares_one_cost_matrix():
    env = pursuit_env.parallel_env(scenario="dense", n_pursuers=8, n_evaders=2)
    env.reset(seed=5)
    COSTS.clear()
    before = COSTS.misses
    maps = [assign(env.view(a)) for a in env.agents if a.startswith("pursuer_")]
    assert len(maps) == 8 and COSTS.misses == before + 1 and len(COSTS) == 1  # computed once
    v = env.view("pursuer_0")
    cost = path_lengths(v.pursuer_positions, v.evader_positions, v.obstacles, float(v.radii.min()))
    cols = balanced_assignment(cost)
    expect = {v.agent_names[i]: v.agent_names[8 + int(c)] for i, c in enumerate(cols)}
    assert all(m == expect for m in maps)


def _replaced(view, evader, team):
    """team_view as it was built before its rows were shared (dataclasses.replace)."""
    names = view.agent_names
    rows = [j for j in range(view.n_pursuers) if names[j] in set(team)]
    rows.append(names.index(evader))
    idx = np.asarray(rows, dtype=np.intp)
    per_robot = ("positions", "velocities", "accelerations", "radii", "speed_limits",
                 "accel_limits", "jerk_limits")  # fmt: skip
    return dataclasses.replace(
        view,
        agent_names=tuple(names[j] for j in rows),
        index=rows.index(view.index),
        **{f: read_only(getattr(view, f)[idx]) for f in per_robot},
    )


def _same_view(a, b):
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes()
        else:
            assert x == y or (x is y), f.name
    assert len(COMPUTED_ONCE) >= 6
    for prop in COMPUTED_ONCE:  # every computed-once property, as b computes it afresh
        assert getattr(a, prop) == getattr(b, prop), prop


def test_team_views_share_their_rows_and_equal_the_replaced_view():
    env = pursuit_env.parallel_env(scenario="open", n_pursuers=6, n_evaders=2)
    env.reset(seed=3)
    pursuers = [a for a in env.agents if a.startswith("pursuer_")]
    mapping = assign(env.view(pursuers[0]))
    for ev in ("evader_0", "evader_1"):
        team = [a for a in pursuers if mapping[a] == ev]
        views = []
        for a in team:  # a source whose computed-once values were all read: none leaks
            src = env.view(a)
            for prop in COMPUTED_ONCE:
                getattr(src, prop)
            views.append(team_view(src, ev, team))
        for a, tv in zip(team, views, strict=True):
            _same_view(tv, _replaced(env.view(a), ev, team))
            assert tv.agent == a and tv.agent_names[tv.index] == a
        assert all(v.positions is views[0].positions for v in views)  # shared rows
        assert not views[0].positions.flags.writeable
    env.step({a: np.zeros(2) for a in env.agents})  # new arrays: new rows
    a = pursuers[0]
    team = [p for p in pursuers if mapping[p] == mapping[a]]
    tv = team_view(env.view(a), mapping[a], team)
    _same_view(tv, _replaced(env.view(a), mapping[a], team))
    with pytest.raises(ValueError, match="must be in team"):
        team_view(env.view(a), mapping[a], [p for p in team if p != a])


def test_team_geometry_keeps_a_few_arrays_and_recomputes_new_ones():
    rng = np.random.default_rng(7)
    arrays = [read_only(rng.uniform(-5.0, 5.0, (5, 2))) for _ in range(TEAM_MEMO_SIZE + 2)]
    fresh = [team_geometry(read_only(a.copy()), 4) for a in arrays]  # other arrays: computed
    for _ in range(2):  # alternating arrays (two sub-teams of a step) get their own entries
        for a, f in zip(arrays, fresh, strict=True):
            assert team_geometry(a, 4) == f
    b = arrays[0].copy()
    b[4] = b[4] + 20.0  # the evader far off: another geometry, computed from the content
    moved = team_geometry(read_only(b), 4)
    assert moved != fresh[0] and moved == team_geometry(read_only(b.copy()), 4)


def _digest(scenario, n, m, evader, steps, seed):
    h = hashlib.sha256()
    env = pursuit_env.parallel_env(
        scenario=scenario, n_pursuers=n, n_evaders=m, evader_policy=evader, max_time=1e9
    )
    pol = {a: make_policy("becbvc", record_trace=False) for a in env.possible_agents}
    env.reset(seed=seed)
    for k, p in enumerate(pol.values()):
        p.reset(seed=seed * 100 + k)
    count = 0
    for _ in range(steps):
        if not env.agents:
            break
        acts = {a: pol[a].act(env.view(a)) for a in env.agents}
        for a in sorted(acts):
            h.update(a.encode() + np.asarray(acts[a], dtype=np.float64).tobytes())
        env.step(acts)
        for arr in env.robot_state():
            h.update(np.asarray(arr, dtype=np.float64).tobytes())
        count += 1
    return h.hexdigest()[:32], count


SEVERAL_EVADER_LOOPS = [("dense", 8, 2, "gp", 3), ("open", 12, 3, "mcp", 1)]
"""Closed loops (40 steps) of several-evader B-ECBVC, pinned by golden digests; the
plain-Python reference (``PURSUIT_PURE_PYTHON=1``) has its own, as in ``dense`` its
blocked mask and Dijkstra agree with the compiled ones only to round-off."""


@pytest.mark.parametrize("case", SEVERAL_EVADER_LOOPS)
def test_several_evader_episodes_are_the_golden_ones(case):
    scenario, n, m, evader, seed = case
    digest, count = _digest(scenario, n, m, evader, 40, seed)
    path = "compiled" if kernel.AVAILABLE else "python"
    golden.check(f"several_evader_loops/{path}/{'-'.join(map(str, case))}", f"{digest}:{count}")
