"""pursuit_env.chipmunk, the one wrapper of pymunk's private names: each still exists,
and each fast function gives the public API's result to the bit."""

from __future__ import annotations

import importlib

import numpy as np
import pymunk
import pytest

from pursuit_env import chipmunk


def test_the_private_names_still_exist():
    assert chipmunk.AVAILABLE, "pymunk's cffi binding is gone: the env runs the slow path"
    for owner, names in chipmunk.PRIVATE_NAMES.items():
        if owner == "pymunk._chipmunk.lib":
            obj = importlib.import_module("pymunk._chipmunk").lib
        else:
            obj = pymunk.Space() if owner == "pymunk.Space" else pymunk.Body(1.0, 1.0)
        for name in names:
            assert hasattr(obj, name), f"{owner}.{name} no longer exists (pymunk changed)"


def _space():
    space = pymunk.Space(threaded=False)
    bodies = []
    for x in (0.0, 0.5, 3.0):
        b = pymunk.Body(1.0, float("inf"))
        space.add(b, pymunk.Circle(b, 0.3))
        b.position = (x, 0.1 * x)
        bodies.append(b)
    wall = pymunk.Poly(space.static_body, [(1.2, -1), (1.4, -1), (1.4, 1), (1.2, 1)])
    space.add(wall)
    return space, bodies


@pytest.mark.parametrize("k", [1, 4, 9])
def test_fast_calls_equal_the_public_api_bit_for_bit(k):
    rng = np.random.default_rng(k)
    v = rng.uniform(-2, 2, (3, 2))
    (s1, b1), (s2, b2) = _space(), _space()
    for _ in range(3):  # the first step lets pymunk check the bodies
        for b, vxy in zip(b1, v.tolist(), strict=True):
            b.velocity = tuple(vxy)
        for _ in range(k):
            s1.step(0.06)
        h = chipmunk.handles(b2)
        chipmunk.set_velocities(h, v)
        if not chipmunk.step_space(s2, k, 0.06):
            for _ in range(k):
                s2.step(0.06)
        assert np.array_equal(chipmunk.positions(h), np.array([tuple(b.position) for b in b1]))
        assert np.array_equal(chipmunk.velocities(h), np.array([tuple(b.velocity) for b in b1]))
    assert not s2._locked  # released after the step


def test_step_space_declines_while_pymunk_has_work_queued():
    space, _ = _space()  # bodies just added: pymunk checks them at its first step
    assert not chipmunk.step_space(space, 1, 0.1)
    space.step(0.1)
    assert chipmunk.step_space(space, 1, 0.1)
