"""How a step ends and what it pays: the env's episode-end rule and reward terms.

The env (``pursuit_env.env``) calls these once per step; the rules are documented in its
module docstring ("Episode end", "Rewards"). Scalars in, scalars out, in the same float
operations as ever (the env's hash tests guard the bits). The batched env
(``pursuit_env.batched``) calls the array forms beside them (``outcome_codes``,
``shared_rewards``; ``pursuer_terms`` serves both): the same rules over M worlds, the same
bits (``tests/test_vector_fast.py`` compares the two envs step by step).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from pursuit_env.outcome import Outcome


def outcome_of(
    params: Any,
    capture_distance: float,
    evader_position: np.ndarray,
    time: float,
    steps: int,
    pursuer_began_contact: bool,
) -> str:
    """The outcome after a step: captured, escaped, timeout, collided or running.

    Args:
        params: the env's resolved ``Params``.
        capture_distance: d_c after the step [m].
        evader_position: the evader's centre [m].
        time: episode time after the step [s].
        steps: steps taken so far.
        pursuer_began_contact: a pursuer's body began a contact during the step.
    """
    outcome = "running"
    if capture_distance <= params.capture_radius:
        outcome = "captured"
    elif params.space_limit is not None and not inside(evader_position, params.space_limit):
        outcome = "escaped"
    elif time >= params.max_time - 1e-9 or (
        params.config.max_cycles is not None and steps >= params.config.max_cycles
    ):
        outcome = "timeout"
    if params.config.end_on_contact and pursuer_began_contact:
        outcome = "collided"  # a success needs no contact: it outranks a capture
    return outcome


def outcome_codes(
    params: Any,
    capture_distance: np.ndarray,
    evader_position: np.ndarray,
    time: np.ndarray,
    steps: np.ndarray,
    pursuer_began_contact: np.ndarray,
) -> np.ndarray:
    """``outcome_of`` for M worlds: ``(M,)`` int64 ``Outcome`` codes.

    Arguments as ``outcome_of``'s, each an ``(M,)`` array (``evader_position``
    ``(M, 2)``). The same precedence: collided (with ``end_on_contact``) over captured
    over escaped over timeout.
    """
    out = np.full(len(capture_distance), int(Outcome.RUNNING), np.int64)
    if params.space_limit is not None:
        x0, y0, x1, y1 = params.space_limit
        e = evader_position
        out_box = ~((x0 <= e[:, 0]) & (e[:, 0] <= x1) & (y0 <= e[:, 1]) & (e[:, 1] <= y1))
    else:
        out_box = np.zeros(len(out), bool)
    timeout = time >= params.max_time - 1e-9
    if params.config.max_cycles is not None:
        timeout |= steps >= params.config.max_cycles
    out[timeout] = Outcome.TIMEOUT
    out[out_box] = Outcome.ESCAPED
    out[capture_distance <= params.capture_radius] = Outcome.CAPTURED
    if params.config.end_on_contact:
        out[pursuer_began_contact] = Outcome.COLLIDED
    return out


def shared_rewards(
    config: Any,
    last_capture_distance: np.ndarray,
    capture_distance: np.ndarray,
    last_outside: np.ndarray,
    encirclement_distance: np.ndarray,
    outcome: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """``shared_reward`` for M worlds: ``(M,)`` rewards and the new max(d_e, 0) [m].

    ``outcome`` holds ``Outcome`` codes (``outcome_codes``).
    """
    shared = config.reward_progress * (last_capture_distance - capture_distance)
    outside = last_outside
    if config.reward_encirclement:
        outside = np.maximum(encirclement_distance, 0.0)
        shared = shared + config.reward_encirclement * (last_outside - outside)
    shared = np.where(outcome == Outcome.CAPTURED, shared + config.reward_capture, shared)
    shared = np.where(outcome == Outcome.ESCAPED, shared - config.reward_escape, shared)
    return shared, outside


def shared_reward(
    config: Any,
    last_capture_distance: float,
    capture_distance: float,
    last_outside: float,
    encirclement_distance: float,
    outcome: str,
) -> tuple[float, float]:
    """The team's shared reward and the new max(d_e, 0) [m] (kept for the next step).

    ``reward_progress`` per metre d_c closed, ``reward_encirclement`` per metre
    max(d_e, 0) closed, ``+reward_capture`` on capture, ``-reward_escape`` on escape.
    """
    shared = config.reward_progress * (last_capture_distance - capture_distance)
    outside = last_outside
    if config.reward_encirclement:
        outside = max(encirclement_distance, 0.0)
        shared += config.reward_encirclement * (last_outside - outside)
    if outcome == "captured":
        shared += config.reward_capture
    elif outcome == "escaped":
        shared -= config.reward_escape
    return float(shared), outside


def pursuer_terms(config: Any, last_own: np.ndarray, own: np.ndarray, gaps: Any) -> np.ndarray:
    """``(..., n)`` per-pursuer shaping: own progress [per m] minus the clearance penalty.

    ``gaps`` is called (it returns the bodies' gaps [m]) only when the penalty is on.
    """
    per = config.reward_own_progress * (last_own - own)
    if config.reward_clearance:
        per -= config.reward_clearance * np.clip(1.0 - gaps() / config.clearance_margin, 0, 1)
    return per


def inside(p: np.ndarray, box: tuple[float, float, float, float]) -> bool:
    """Whether point ``p`` [m] lies in the axis-aligned ``box`` (x0, y0, x1, y1)."""
    return inside_xy(p.tolist(), box)  # Python floats: the comparisons without numpy scalars


def inside_xy(p: Sequence[float], box: tuple[float, float, float, float]) -> bool:
    """``inside`` of a point given as two Python floats ``(x, y)`` [m]."""
    x, y = p
    return box[0] <= x <= box[2] and box[1] <= y <= box[3]
