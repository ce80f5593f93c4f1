"""What an engine hands a scripted evader policy's batched form, one evader of N worlds.

A policy class may offer ``batched(policies)`` (a classmethod; ``agents.evaders``'
Random, GP and PFP do): given world k's policy object of one evader in ``policies[k]``
it returns an ``EvaderBatch`` (or None: the engine then asks each world's
``policy.act(view)``). Each step the engine builds one ``EvaderBatchInput`` per evader
and calls ``commands``: the (N, 2) commands are those ``act`` would return, bit for bit.

Any policy class (scripted or learned, pursuer or evader) may also offer
``act_many(policies, views)`` (a classmethod): given policy objects of that class and one
view each, the ``(len, 2)`` commands ``[p.act(v) for p, v in zip(policies, views)]`` would
give, bit for bit, with the same effect on the policies' state. The engine hands every
world's policies of such a class to one call (``act_all``); a learned policy runs their
rows through its network at once (``agents.mappo_policy.MAPPOPursuer.act_many``).

This module holds only the contract: ``pursuit_env`` never imports ``agents`` and never
reads a policy's attributes; the batch reads its own policies' state.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from pursuit_env.view import AgentView


@dataclass(frozen=True)
class EvaderBatchInput:
    """One evader's step in N worlds of one scenario (the engine's arrays, not copied).

    The arrays are the engine's own: a batch reads them and writes none. Every world
    has the same robots (``n_pursuers`` pursuers, then the evaders) and obstacles.
    """

    robot: int
    """The evader's row in the robot arrays: ``n_pursuers + j`` for agent ``evader_j``."""
    positions: np.ndarray
    """``(N, n + m, 2)`` float64 [m]: every robot of every world, pursuers first."""
    present: np.ndarray
    """``(N, n + m)`` bool: the robots in play. An absent robot is ignored as if not
    there, as the single env's view leaves it out."""
    live: np.ndarray
    """``(N,)`` bool: the worlds where this evader is in play and acts. The others'
    command rows are zeros and their policies are not touched (Random draws nothing)."""
    time: np.ndarray
    """``(N,)`` float64 [s]: each world's episode time (its views' ``time``)."""
    obstacle_distances: np.ndarray
    """``(N, P)`` float64 [m]: this evader's centre distance to each of the P static
    obstacle parts of its view (``view.obstacles``; P may be 0). Static scenarios only:
    a view with moving obstacles is not described by this input."""
    n_pursuers: int
    """n: the pursuers are robot rows ``0 .. n - 1``."""
    speed_limit: float
    """This evader's speed limit v_e,max [m/s] (its view's ``speed_limits[index]``)."""
    radius: float
    """This evader's body radius [m]."""
    dt: float
    """The replanning step [s]."""
    spawn_centre: np.ndarray
    """``(2,)`` [m]: the spawn box's centre, ``((x0 + x1) / 2, (y0 + y1) / 2)``."""
    view: Callable[[int], AgentView]
    """``view(k)``: world k's AgentView of this evader (the single env's ``view``), asked
    only for the worlds that need it (the exact safe step near an obstacle or evader)."""


@runtime_checkable
class EvaderBatch(Protocol):
    """One evader's policies of N worlds, stepped together (from ``cls.batched``)."""

    def commands(self, inp: EvaderBatchInput) -> np.ndarray:
        """``(N, 2)`` float64 unit-disk commands: world k's ``policies[k].act(view(k))``.

        The same numbers, bit for bit (float32 values as float64), and the same effect
        on the policies' state; zeros where ``inp.live`` is False.
        """
        ...


def act_all(policies: Sequence[Any], views: Sequence[AgentView]) -> list[Any]:
    """Every ``policies[i].act(views[i])``, the classes with ``act_many`` in one call each.

    Returns the commands as the policies return them (checked by the caller), in order.
    The policies are independent objects, so which acts first changes nothing.
    """
    out: list[Any] = [None] * len(policies)
    groups: dict[type, list[int]] = {}
    for i, pol in enumerate(policies):
        if callable(getattr(type(pol), "act_many", None)):
            groups.setdefault(type(pol), []).append(i)
        else:
            out[i] = pol.act(views[i])
    for cls, idx in groups.items():
        acts = cls.act_many([policies[i] for i in idx], [views[i] for i in idx])
        for i, a in zip(idx, acts, strict=True):
            out[i] = a
    return out
