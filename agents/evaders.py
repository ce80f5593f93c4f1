"""Evader escape policies."""

from __future__ import annotations

import math

import numpy as np

from agents.base import velocity_action
from pursuit_env import AgentView


class RandomEvader:
    """Random escape: piecewise-constant headings at full speed.

    Every ``hold`` seconds the evader draws a new heading uniformly in [0, 2 pi) from
    its own seeded generator and runs at ``speed_fraction`` of its speed limit.

    Args:
        hold: how long a heading is kept [s].
        speed_fraction: fraction of v_e,max to run at, in (0, 1].
    """

    def __init__(self, hold: float = 2.0, speed_fraction: float = 1.0) -> None:
        """See the class docstring."""
        if not (hold > 0 and math.isfinite(hold)):
            raise ValueError(f"hold must be a positive time in s, got {hold!r}")
        if not (0 < speed_fraction <= 1):
            raise ValueError(f"speed_fraction must be in (0, 1], got {speed_fraction!r}")
        self.hold = float(hold)
        self.speed_fraction = float(speed_fraction)
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        """Reseed and forget the current heading."""
        self.rng = np.random.default_rng(seed)
        self._until = -math.inf
        self._heading = 0.0

    def act(self, view: AgentView) -> np.ndarray:
        """Keep the heading until ``hold`` elapses, then draw a new one."""
        if view.time >= self._until:
            self._heading = float(self.rng.uniform(0.0, 2.0 * math.pi))
            self._until = view.time + self.hold - 1e-9
        v = self.speed_fraction * view.speed_limit
        return velocity_action(
            view, np.array([v * math.cos(self._heading), v * math.sin(self._heading)])
        )
