"""How an evader's part and a world's episode end: capture, escape, timeout, collided.

These rules are written once, in ``pursuit_env.rules.kernels.settle_worlds`` (a loop
over the worlds); ``settle`` applies them to every engine:

* an evader in play is **captured** when its d_c <= r_c;
* else it **escapes** when its centre leaves the space limit (``outside``);
* a world's episode ends when no evader is left in play: ``CAPTURED`` when every
  evader was captured, else ``ESCAPED``;
* else a scenario's own ``Termination`` rules, in their order, may end it with the
  outcome each names;
* else ``max_time`` (or ``max_cycles`` steps) gives ``TIMEOUT`` (truncated);
* with ``end_on_contact`` a pursuer's body beginning a contact gives ``COLLIDED``,
  over all of the above (a success needs no contact at all).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pursuit_env.outcome import Outcome
from pursuit_env.rules.kernels import outside_points
from pursuit_env.rules.step import Step


class Termination:
    """A scenario's own rule that ends a world's episode (VMAS' ``done``).

    Subclass it and give ``outcome`` (the ``Outcome`` the episode ends with, e.g.
    ``Outcome.ESCAPED`` for an evader that reaches a safe zone) and ``__call__``.
    """

    outcome: Outcome = Outcome.ESCAPED
    """The outcome of an episode this rule ends."""

    def __call__(self, s: Step) -> np.ndarray:
        """``(N,)`` bool: the worlds this rule ends after step ``s``.

        It reads the step's state (positions, d_c, d_e, time, ...); it runs before the
        step's captures and escapes are decided (they take precedence anyway).
        """
        raise NotImplementedError


def check_terminations(rules: Any, where: str) -> tuple[Termination, ...]:
    """``rules`` as a tuple of Termination objects; ValueError naming ``where`` otherwise."""
    if isinstance(rules, (str, bytes)) or not isinstance(rules, (tuple, list)):
        raise ValueError(f"{where} must be a list of Termination objects, got {rules!r}")
    for r in rules:
        if not isinstance(r, Termination):
            raise ValueError(
                f"{where}: {r!r} is not a Termination (subclass pursuit_env.rules.Termination)"
            )
        if r.outcome not in (Outcome.CAPTURED, Outcome.ESCAPED, Outcome.TIMEOUT):
            raise ValueError(
                f"{where}: {r!r} ends with outcome {r.outcome!r}; a rule ends an episode "
                "as captured, escaped or timeout"
            )
    return tuple(rules)


def outside(points: np.ndarray, box: tuple[float, float, float, float] | None) -> np.ndarray:
    """Bool array ``points.shape[:-1]``: the points [m] outside ``box`` (x0, y0, x1, y1).

    The escape test (``kernels.inside_box``: a point on the box's edge is inside, NaN is
    outside); no box (no space limit): nothing is outside.
    """
    pts = np.asarray(points, np.float64)
    if box is None:
        return np.zeros(pts.shape[:-1], bool)
    flat = np.ascontiguousarray(pts.reshape(-1, 2))
    out = np.empty(len(flat), bool)
    outside_points(flat, np.array(box, np.float64), out)
    return out.reshape(pts.shape[:-1])


def rule_codes(s: Step, terminations: tuple[Termination, ...]) -> np.ndarray:
    """``(N,)`` int64: the outcome the scenario's rules end each world with (0: none).

    The first rule in the list that fires wins.
    """
    codes = np.zeros(len(s.positions), np.int64)
    for rule in reversed(terminations):
        codes[np.asarray(rule(s), bool)] = int(rule.outcome)
    return codes
