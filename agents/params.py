"""Checks for policy constructor parameters: a clear ValueError naming the parameter.

Policies are built from user input (``make_policy("becbvc", margin=...)``, the
``pursuit-eval`` command line, ``evader_policy_kwargs``), so every number is checked
for its type (a real number, not a bool or a string), finiteness and range.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

MAX_LENGTH = 1e6
"""Largest length parameter accepted [m] (the env's own bound on lengths)."""
MAX_MARGIN = 1.0
"""Largest safety margin accepted [m]: more than a robot's size leaves no free cell."""
MAX_WEIGHT = 1e6
"""Largest cost weight or gain accepted."""


def _is_real(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_)
    )


def number(
    name: str,
    value: Any,
    lo: float = -math.inf,
    hi: float = math.inf,
    *,
    lo_open: bool = False,
    unit: str = "",
    allow_inf: bool = False,
) -> float:
    """``value`` as a float in ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``).

    Args:
        name: the parameter's name, for the message.
        value: what the caller gave.
        lo: smallest value accepted.
        hi: largest value accepted.
        lo_open: exclude ``lo`` itself.
        unit: unit for the message (m, s, ...).
        allow_inf: accept ``+inf`` (meaning "no limit").

    Raises:
        ValueError: not a real number, NaN, infinite (unless allowed) or out of range.
    """
    if not _is_real(value):
        raise ValueError(f"{name} must be a number, got {value!r} ({type(value).__name__})")
    u = f" {unit}" if unit else ""
    try:
        v = float(value)
    except OverflowError:  # an int beyond the float range
        raise ValueError(f"{name} must be at most {hi:g}{u}, got {value!r}") from None
    if math.isnan(v) or (math.isinf(v) and not (allow_inf and v > 0)):
        raise ValueError(f"{name} must be a finite number{u}, got {value!r}")
    if math.isinf(v):  # +inf, allowed: no limit
        return v
    if v < lo or (lo_open and v == lo) or v > hi:
        left = "(" if lo_open else "["
        raise ValueError(f"{name} must be in {left}{lo:g}, {hi:g}]{u}, got {value!r}")
    return v


def integer(name: str, value: Any, lo: int, hi: int) -> int:
    """``value`` as an int in ``[lo, hi]``; raise ValueError naming ``name``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer, got {value!r} ({type(value).__name__})")
    if not lo <= value <= hi:
        raise ValueError(f"{name} must be an integer in [{lo}, {hi}], got {value!r}")
    return int(value)


def choice(name: str, value: Any, options: tuple[str, ...]) -> str:
    """``value`` if it is one of the strings ``options``; raise ValueError otherwise."""
    if not (isinstance(value, str) and value in options):
        raise ValueError(f"{name} must be one of {options}, got {value!r}")
    return value


def flag(name: str, value: Any) -> bool:
    """``value`` if it is True or False; raise ValueError otherwise."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {value!r}")
    return bool(value)
