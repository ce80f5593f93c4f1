"""A person steering the evader with the keyboard (the paper's human-evader run).

Arrow keys or WASD give the heading; the evader runs at full speed while a key is held
and stops otherwise. Needs a pygame window (``pursuit-demo --evader human``); the key
reader can be replaced for tests.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from agents.base import velocity_action
from agents.evaders import safe_velocity
from pursuit_env import AgentView

Keys = Callable[[], set[str]]
"""Returns the directions held down now: a subset of {"up", "down", "left", "right"}."""


def pygame_keys() -> set[str]:
    """The held directions from pygame (arrow keys and WASD)."""
    import pygame

    pygame.event.pump()
    k = pygame.key.get_pressed()
    held = set()
    if k[pygame.K_UP] or k[pygame.K_w]:
        held.add("up")
    if k[pygame.K_DOWN] or k[pygame.K_s]:
        held.add("down")
    if k[pygame.K_LEFT] or k[pygame.K_a]:
        held.add("left")
    if k[pygame.K_RIGHT] or k[pygame.K_d]:
        held.add("right")
    return held


class HumanEvader:
    """Keyboard-steered evader; ``keys`` defaults to pygame's keyboard state."""

    def __init__(self, keys: Keys | None = None) -> None:
        """See the class docstring."""
        if keys is not None and not callable(keys):
            raise ValueError(f"keys must be None or a callable returning key states, got {keys!r}")
        self.keys = keys or pygame_keys

    def reset(self, seed: int | None = None) -> None:
        """Nothing to forget."""

    def act(self, view: AgentView) -> np.ndarray:
        """Full speed along the held direction (diagonals allowed), clear of obstacles."""
        held = self.keys()
        dx = ("right" in held) - ("left" in held)
        dy = ("up" in held) - ("down" in held)
        n = math.hypot(dx, dy)
        if n == 0:
            return velocity_action(view, np.zeros(2))
        v = np.array([dx, dy], dtype=float) * (view.speed_limit / n)
        return velocity_action(view, safe_velocity(view, v))
