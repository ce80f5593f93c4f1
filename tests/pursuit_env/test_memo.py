"""``PartsMemo``: the one memo on obstacle parts (view edges, part index, navigation keys)."""

from __future__ import annotations

import gc

import numpy as np
import pytest

from agents.partindex import index_for
from pursuit_env.memo import PartsMemo


def test_built_once_per_identity_of_the_elements():
    calls = []
    memo = PartsMemo(lambda parts: calls.append(len(parts)) or len(calls), maxsize=3)
    a, b = np.zeros((3, 2)), np.ones((4, 2))
    parts = (a, b)
    assert memo(parts) == 1 and memo(parts) == 1
    assert memo((a, b)) == 1  # a new tuple of the same arrays: the same value
    assert memo([a, b]) == 1
    assert memo((b, a)) == 2  # order matters
    assert memo((a, b.copy())) == 3  # equal values, another array: built again
    assert calls == [2, 2, 2]


def test_an_entry_keeps_its_arrays_alive_so_ids_cannot_be_reused():
    memo = PartsMemo(lambda parts: float(parts[0][0, 0]), maxsize=8)
    seen = []
    for k in range(50):  # without the held reference, CPython reuses freed arrays' ids
        value = memo((np.full((3, 2), float(k)),))
        gc.collect()
        seen.append(value)
    assert seen == [float(k) for k in range(50)]
    assert len(memo) == 8


def test_least_recently_used_goes_first():
    memo = PartsMemo(lambda parts: object(), maxsize=2)
    x, y, z = (np.zeros(2),), (np.zeros(2),), (np.zeros(2),)
    vx, vy = memo(x), memo(y)
    assert memo(x) is vx  # x used last: y is the oldest
    memo(z)
    assert memo(x) is vx
    assert memo(y) is not vy
    with pytest.raises(ValueError, match="maxsize"):
        PartsMemo(len, maxsize=0)


def test_index_for_shares_one_index_per_obstacle_set():
    parts = (np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]),)
    assert index_for(parts) is index_for(tuple(parts))
    assert index_for(parts) is not index_for((parts[0].copy(),))
