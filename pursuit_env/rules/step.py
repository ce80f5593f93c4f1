"""What the rules read of N worlds after one step's physics: ``Step``.

Every engine (the single env is one world, ``vector_env`` N of them) fills one ``Step``
per step and hands it to ``pursuit_env.rules.settle``; reward terms and termination rules
(``pursuit_env.rules.rewards``, ``pursuit_env.rules.outcome``) read it. Arrays carry the
world axis first and always the evader axis (m >= 1; one evader is m = 1). Robots are
rows ``0 .. n-1`` (pursuers) then ``n .. n+m-1`` (evaders).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np


class Step:
    """The state of N worlds the rules read, after the physics of one step.

    Attributes:
        params: the worlds' resolved ``Params`` (``params.config`` the EnvConfig).
        n, m: pursuers and evaders per world.
        positions: ``(N, n + m, 2)`` robot centres [m].
        present: ``(N, n + m)`` bool, the robots in play during this step (an evader
            that was captured or escaped earlier is out of play).
        dc, de: ``(N, m)`` each evader's capture distance d_c and encirclement
            distance d_e [m] (an evader out of play keeps the values it left with).
        odist: ``(N, R, P)`` centre distance [m] of robot row r < R to each obstacle
            part (R >= n: the pursuers' rows at least; P may be 0).
        new_contacts: ``(N, n + m)`` int, contacts each robot's body began this step.
        time: ``(N,)`` episode time [s] after the step; steps: ``(N,)`` steps taken.
        captured, escaped: ``(N, m)`` bool, the evaders captured / escaped in this very
            step (set by ``settle`` before the reward terms run; False at a reset).
        ended: how many evaders were captured or escaped in this step (0 at a reset).
        outcome: ``(N,)`` int64 ``Outcome`` codes after this step (set by ``settle``).
    """

    __slots__ = (
        "_gaps",
        "_pairs",
        "captured",
        "dc",
        "de",
        "ended",
        "escaped",
        "m",
        "n",
        "new_contacts",
        "odist",
        "outcome",
        "params",
        "positions",
        "present",
        "steps",
        "time",
    )

    def __init__(
        self,
        params: Any,
        positions: np.ndarray,
        present: np.ndarray,
        dc: np.ndarray,
        de: np.ndarray,
        odist: np.ndarray,
        new_contacts: np.ndarray,
        time: np.ndarray,
        steps: np.ndarray,
        rec: Any = None,
    ) -> None:
        """Hold the arrays (not copied: the rules never write into them).

        ``rec``: the worlds' ``rules.Record``, whose buffers hold this step's captures,
        escapes and outcome (None: fresh zeros).
        """
        self.params = params
        self.n = params.n_pursuers
        self.m = params.n_evaders
        self.positions = positions
        self.present = present
        self.dc = dc
        self.de = de
        self.odist = odist
        self.new_contacts = new_contacts
        self.time = time
        self.steps = steps
        if rec is not None:
            self.captured, self.escaped, self.outcome = rec.cap_now, rec.esc_now, rec.outcome
        else:
            big = len(positions)
            self.captured = np.zeros((big, self.m), bool)
            self.escaped = np.zeros((big, self.m), bool)
            self.outcome = np.zeros(big, np.int64)
        self.ended = 0
        self._gaps: np.ndarray | None = None
        self._pairs: np.ndarray | None = None

    @property
    def config(self) -> Any:
        """The worlds' EnvConfig."""
        return self.params.config

    @property
    def counted(self) -> np.ndarray:
        """``(N, m)`` bool: the evaders in play during this step."""
        return self.present[:, self.n :]

    def pair_distances(self) -> np.ndarray:
        """``(N, n, m)`` centre distance [m] from each pursuer to each evader (kept)."""
        if self._pairs is None:
            n = self.n
            p = self.positions
            d = p[:, :n, None, :] - p[:, None, n:, :]
            self._pairs = np.hypot(d[..., 0], d[..., 1])
        return self._pairs

    def gaps(self) -> np.ndarray:
        """``(N, n)`` gap [m] from each pursuer's body to the nearest other body (kept).

        Obstacle parts and the other pursuers count; ``inf`` when there is neither.
        """
        if self._gaps is None:
            n = self.n
            r = self.params.radius[:n]
            q = self.positions[:, :n]
            gap = np.full((len(q), n), math.inf)
            if self.odist.shape[-1]:
                gap = self.odist[:, :n].min(axis=2) - r
            if n > 1:
                d = q[:, :, None] - q[:, None]
                pair = np.hypot(d[..., 0], d[..., 1]) - r - r[:, None]
                pair[:, np.arange(n), np.arange(n)] = math.inf
                gap = np.minimum(gap, pair.min(axis=2))
            self._gaps = gap
        return self._gaps
