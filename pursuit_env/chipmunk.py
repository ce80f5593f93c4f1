"""The one place that reaches past pymunk's public API, and why.

Reading and writing a body's position and velocity through ``pymunk.Body`` properties,
and ``Space.step``, wrap each C call in Python bookkeeping; at our sizes that is about
10 % of an env step (median of nine interleaved A/B runs in ``two_obstacles``, 1.10×).
So the env's hot path calls pymunk's own cffi binding (``pymunk._chipmunk.lib``, the
same C functions the properties call) on the bodies' C handles (``Body._body``), and
steps a space as ``Space.step`` does: ``cpSpaceStep`` with ``Space._locked`` set, when
pymunk's deferred add/remove and post-step queues (``_bodies_to_check``,
``_post_step_callbacks``) are empty, the only other work of ``Space.step``.

Every private name is read here and nowhere else; ``tests/pursuit_env/test_chipmunk.py`` fails if
pymunk renames any of them or if a result here differs from the public API's by one bit.
Where the binding is missing (another pymunk build), ``AVAILABLE`` is False and the
callers use the public API.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pymunk

try:
    from pymunk._chipmunk import lib as _lib
except ImportError:  # pragma: no cover - another pymunk build
    _lib = None

PRIVATE_NAMES = {
    "pymunk._chipmunk.lib": (
        "cpBodyGetPosition",
        "cpBodySetPosition",
        "cpBodyGetVelocity",
        "cpBodySetVelocity",
    ),
    "pymunk.Body": ("_body",),
    "pymunk.Space": ("_space", "_locked", "_bodies_to_check", "_post_step_callbacks"),
}
"""The private names of pymunk this module uses (checked by the tests)."""

AVAILABLE = _lib is not None
"""Whether pymunk's cffi binding is there (else callers use the public API)."""


def handles(bodies: Sequence[pymunk.Body]) -> list[Any] | None:
    """The C handles of ``bodies`` for the functions below; None without the binding."""
    return [b._body for b in bodies] if AVAILABLE else None


def positions(h: list[Any]) -> np.ndarray:
    """Body positions ``(N, 2)`` [m] (as ``Body.position``)."""
    get = _lib.cpBodyGetPosition
    return np.array([(q.x, q.y) for q in map(get, h)])


def velocities(h: list[Any]) -> np.ndarray:
    """Body velocities ``(N, 2)`` [m/s] (as ``Body.velocity``)."""
    get = _lib.cpBodyGetVelocity
    return np.array([(q.x, q.y) for q in map(get, h)])


def set_velocities(h: list[Any], v: np.ndarray) -> None:
    """Set the body velocities [m/s] (as assigning ``Body.velocity``)."""
    put = _lib.cpBodySetVelocity
    for body, vxy in zip(h, v.tolist(), strict=True):
        put(body, vxy)


def set_positions(h: list[Any], p: np.ndarray) -> None:
    """Set the body positions [m] (as assigning ``Body.position``)."""
    put = _lib.cpBodySetPosition
    for body, xy in zip(h, p.tolist(), strict=True):
        put(body, xy)


def step_space(space: pymunk.Space, k: int, h: float) -> bool:
    """``k`` steps of ``h`` seconds as ``Space.step(h)`` k times; False if not applicable.

    Not applicable (nothing is stepped) without the binding, or while pymunk has bodies
    to check or post-step callbacks queued: the caller then uses ``Space.step``.
    """
    if not AVAILABLE or space._bodies_to_check or space._post_step_callbacks:
        return False
    step, ptr = _lib.cpSpaceStep, space._space
    space._locked = True
    try:
        for _ in range(k):
            step(ptr, h)
    finally:
        space._locked = False
    return True
