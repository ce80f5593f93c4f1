"""Direct (pure) pursuit: every pursuer heads straight at the evader at full speed.

The naive reference point for the cooperative methods: no encirclement, no obstacle
avoidance (pymunk stops the body at an obstacle and counts the contact).
"""

from __future__ import annotations

import numpy as np

from agents.base import velocity_action
from pursuit_env import AgentView


class DirectPursuer:
    """Head straight at the evader at the speed limit."""

    def reset(self, seed: int | None = None) -> None:
        """Nothing to forget."""

    def act(self, view: AgentView) -> np.ndarray:
        """Velocity v_max toward p_e."""
        d = view.evader_position - view.position
        n = float(np.hypot(d[0], d[1]))
        v = d * (view.speed_limit / n) if n > 0 else np.zeros(2)
        return velocity_action(view, v)
