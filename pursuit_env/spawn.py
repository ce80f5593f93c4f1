"""Initial configurations: the spatial grid of the clearance test and the team-size checks.

The env draws starts by rejection (``PursuitEvasionEnv.sample_configuration``): each
candidate must keep ``r_i + clearance`` from every obstacle and ``r_i + r_j +
clearance`` from every robot placed before it. ``SpawnGrid`` answers the robot part in
O(1) per candidate (a uniform grid of cells at least one interaction distance wide: only
the 3 x 3 cells round a candidate can hold a robot too close to it), so placing n robots
costs O(n) tests instead of O(n^2), with the same accept/reject decision for every
candidate (the same distances, computed the same way) and hence the same random draws.

``check_team_size`` rejects, before anything of size n is allocated, a team that is
absurdly large (``MAX_PURSUERS``) and ``check_team_fits`` a team that cannot fit its spawn
box at all, by Groemer's packing bound: at most ``2 A / (sqrt(3) d^2) + P / (2 d) + 1``
points with pairwise distances >= d fit in a convex region of area A and perimeter P
(H. Groemer, 1960). The pursuers' centres lie in the spawn box shrunk by r_i and keep
``d = 2 r_min + clearance`` from each other.

Moving obstacles: ``mover_track`` is the region a shuttle covers over its whole path;
no robot starts within ``r_i + clearance`` of it (see ``docs/dynamic_obstacles.md``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from pursuit_env.geometry import swept_polygon

MAX_PURSUERS = 4096
"""Largest team the env builds. Every agent observes every other one (observations of
``6 + 4 n + 3 K`` floats), so one step's observations take ~16 n^2 bytes: 270 MB at
this size; a larger team is refused before any such allocation."""


class SpawnGrid:
    """Robots placed so far, bucketed in square cells of side ``cell`` [m].

    ``near(x, y)`` yields the indices of robots in the 3 x 3 cells round (x, y): every
    robot within ``cell`` of (x, y) is among them.
    """

    def __init__(self, cell: float) -> None:
        """An empty grid of cells ``cell`` [m] wide (> 0)."""
        if not (cell > 0 and math.isfinite(cell)):
            raise ValueError(f"cell must be a positive length in m, got {cell!r}")
        self.cell = float(cell)
        self._cells: dict[tuple[int, int], list[int]] = {}

    def _key(self, x: float, y: float) -> tuple[int, int]:
        return math.floor(x / self.cell), math.floor(y / self.cell)

    def add(self, index: int, x: float, y: float) -> None:
        """Record robot ``index`` at (x, y) [m]."""
        self._cells.setdefault(self._key(x, y), []).append(index)

    def near(self, x: float, y: float) -> list[int]:
        """Indices of the robots in the 3 x 3 cells round (x, y) [m]."""
        kx, ky = self._key(x, y)
        out: list[int] = []
        cells = self._cells
        for ix in (kx - 1, kx, kx + 1):
            for iy in (ky - 1, ky, ky + 1):
                hit = cells.get((ix, iy))
                if hit:
                    out.extend(hit)
        return out


def check_team_size(n: int, box: Sequence[float], scenario: str) -> None:
    """Raise ValueError when ``n`` pursuers exceed ``MAX_PURSUERS``.

    ``box`` (the pursuers' spawn box [m]) and ``scenario`` only go into the message.
    """
    if n > MAX_PURSUERS:
        tenths = 160 * n * n // 2**30  # GiB x 10 in integers: an absurd n overflows a float
        raise ValueError(
            f"n_pursuers={n} (pursuer_spawn={tuple(box)} of scenario {scenario!r}) is more "
            f"than MAX_PURSUERS={MAX_PURSUERS}: every agent observes every other one, so "
            f"one step's observations alone would take ~{f'{tenths / 10:.1f}' if tenths < 10**7 else '>1e6'} GiB"
        )


def packing_bound(box: Sequence[float], radius: float, clearance: float) -> float:
    """Most robots of radius ``radius`` [m], ``clearance`` [m] apart, that fit in ``box``.

    Groemer's bound (module docstring) on the centres, which lie in ``box`` shrunk by
    ``radius`` (a box narrower than a robot: a segment) and keep ``2 radius +
    clearance`` from each other; ``inf`` for points (both 0).
    """
    w = max(box[2] - box[0] - 2 * radius, 0.0)
    h = max(box[3] - box[1] - 2 * radius, 0.0)
    d = 2 * radius + clearance
    if d <= 0:
        return math.inf
    return float(math.floor(2 * w * h / (math.sqrt(3) * d * d) + (w + h) / d + 1))


def check_team_fits(
    n: int, radii: np.ndarray, clearance: float, box: Sequence[float], scenario: str
) -> None:
    """Raise ValueError when ``n`` pursuers (``radii`` [m]) cannot fit their spawn box.

    ``box`` is the pursuers' spawn box ``(x0, y0, x1, y1)`` [m]; ``clearance`` the
    spawn clearance [m]. Uses the smallest radius, so the test never rejects a team
    that fits.
    """
    r = float(np.min(radii))
    bound = packing_bound(box, r, clearance)
    if n > bound:
        raise ValueError(
            f"n_pursuers={n} cannot fit pursuer_spawn={tuple(box)} of scenario "
            f"{scenario!r}, no collision-free configuration exists: at most {int(bound)} pursuers of radius {r} m with "
            f"spawn_clearance={clearance} m fit there (packing bound); use a larger "
            "spawn box or fewer pursuers"
        )


def mover_track(vertices: np.ndarray, path: Sequence[float]) -> np.ndarray:
    """The region [m] a shuttle with ``vertices`` at offset 0 covers along ``path`` [m]."""
    return swept_polygon(vertices, float(path[0]), float(path[1]))
