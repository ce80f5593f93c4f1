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
from collections.abc import Callable, Sequence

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


CROWDING_LIMIT = 1.8
"""Most crowding (``crowding``) accepted for a team's random starts.

Starts are drawn one robot at a time by rejection, 200 candidates each, so a box fills
only up to a point well short of a packing: random sequential placement of discs jams
at crowding ~2.19 (a covered area fraction of 0.547), and with 200 candidates per robot
it fails before. Measured in the open scenario's 20 m x 20 m box (radius 0.3 m,
clearance 0.2 m, 3 seeds each): 350 pursuers (crowding 1.77) started within ~1 s every
time, 365 (1.85) were refused after 12.6-15.8 s every time; 150 evaders with 4 pursuers
started at once and 200 were refused after 36 s. A team above this limit is refused when
the env is made."""


def _clip_area(poly: np.ndarray, box: Sequence[float]) -> float:
    """Area [m^2] of the convex polygon ``poly`` inside the box (Sutherland-Hodgman)."""
    pts = [tuple(map(float, q)) for q in np.asarray(poly, dtype=float)]
    for axis, bound, keep_below in ((0, box[0], False), (0, box[2], True),
                                    (1, box[1], False), (1, box[3], True)):  # fmt: skip
        out: list[tuple[float, float]] = []
        for k, cur in enumerate(pts):
            prev = pts[k - 1]
            cin = (cur[axis] <= bound) if keep_below else (cur[axis] >= bound)
            pin = (prev[axis] <= bound) if keep_below else (prev[axis] >= bound)
            if cin != pin:
                t = (bound - prev[axis]) / (cur[axis] - prev[axis])
                out.append((prev[0] + t * (cur[0] - prev[0]), prev[1] + t * (cur[1] - prev[1])))
            if cin:
                out.append(cur)
        pts = out
        if len(pts) < 3:
            return 0.0
    xs, ys = np.array(pts).T
    return float(abs(np.dot(xs, np.roll(ys, -1)) - np.dot(ys, np.roll(xs, -1))) / 2.0)


def _centre_box(box: Sequence[float], radius: float) -> tuple[float, float, float, float]:
    """Where the centres of robots of ``radius`` [m] lie in ``box`` (a segment at worst)."""
    cx, cy = (box[0] + box[2]) / 2.0, (box[1] + box[3]) / 2.0
    hw, hh = max((box[2] - box[0]) / 2.0 - radius, 0.0), max((box[3] - box[1]) / 2.0 - radius, 0.0)
    return cx - hw, cy - hh, cx + hw, cy + hh


def crowding(
    count: int,
    box: Sequence[float],
    radius: float,
    gap: float,
    blocked: float = 0.0,
    free: float = 1.0,
) -> float:
    """How crowded ``count`` random starts keeping ``gap`` [m] apart make ``box``.

    ``count * pi * gap^2 / A``: the area every robot's centre keeps the others' out of,
    over the area ``A`` [m^2] the centres can use: the box shrunk by ``radius`` [m]
    (where centres lie), grown by ``gap / 2`` (a robot at the edge blocks only half its
    disc), less ``blocked`` [m^2] (``blocked_area``: obstacles in the box), times
    ``free`` (the share other robots leave).
    Compared with ``CROWDING_LIMIT``; ``inf`` when no area is left, 0 for points.
    """
    if count <= 0 or gap <= 0:
        return 0.0
    c = _centre_box(box, radius)
    half = gap / 2.0
    grown = (c[0] - half, c[1] - half, c[2] + half, c[3] + half)
    area = (grown[2] - grown[0]) * (grown[3] - grown[1])
    area -= blocked
    area *= free
    if area <= 0.0:
        return math.inf
    return count * math.pi * gap * gap / area


def blocked_area(parts: Sequence[np.ndarray], box: Sequence[float]) -> float:
    """Area [m^2] of the convex polygons ``parts`` [m] inside ``box`` (overlaps counted twice)."""
    return sum(_clip_area(poly, box) for poly in parts)


def _last_passing(lo: int, hi: int, ok: Callable[[int], bool]) -> int:
    """The largest k in [lo, hi] with ``ok(k)`` (``ok`` true up to a point), or lo - 1."""
    if hi < lo or not ok(lo):
        return lo - 1
    while lo < hi:
        mid = (lo + hi + 1) // 2
        lo, hi = (mid, hi) if ok(mid) else (lo, mid - 1)
    return lo


def free_share(count: int, box: Sequence[float], radius: float, gap: float,
               within: Sequence[float]) -> float:  # fmt: skip
    """Estimated share of ``within``'s centre area not within ``gap`` [m] of ``count`` robots.

    The robots (radius ``radius`` [m]) start uniformly in ``box``; a centre of another
    team in ``within`` must keep ``gap`` from each of them. Independent discs (Poisson):
    ``exp(-count * pi * gap^2 * overlap / A)``, where ``overlap`` is the share of the
    robots' centre box inside ``within`` and ``A`` the area of ``within``.
    """
    src = _centre_box(box, radius)
    dst = (within[0], within[1], within[2], within[3])
    area = max((dst[2] - dst[0]) * (dst[3] - dst[1]), 1e-300)
    src_area = (src[2] - src[0]) * (src[3] - src[1])
    ix = max(0.0, min(src[2], dst[2]) - max(src[0], dst[0]))
    iy = max(0.0, min(src[3], dst[3]) - max(src[1], dst[1]))
    share = 1.0 if src_area <= 0.0 else ix * iy / src_area
    return math.exp(-count * math.pi * gap * gap * share / area)


def check_crowding(
    n: int,
    m: int,
    pursuer_radius: float,
    evader_radius: float,
    clearance: float,
    capture_radius: float,
    pursuer_box: Sequence[float],
    evader_box: Sequence[float],
    blocked: Sequence[np.ndarray],
    scenario: str,
) -> None:
    """Raise ValueError when random starts of ``n`` pursuers and ``m`` evaders would crowd.

    The evaders start first, ``2 r_e + clearance`` apart; then the pursuers, ``2 r_p +
    clearance`` apart and ``r_p + r_e + clearance + r_c`` from every evader. Either
    team's ``crowding`` (the pursuers' in the share of their box the evaders leave,
    ``free_share``) must be at most ``CROWDING_LIMIT``. Radii [m]: the smallest
    pursuer's, so the test leans towards accepting. The message names ``n_pursuers``
    and ``n_evaders`` and the largest value of each that passes with the other
    unchanged. ``blocked``: obstacle parts and moving obstacles' tracks [m].
    """
    d_e = 2.0 * evader_radius + clearance
    d_p = 2.0 * pursuer_radius + clearance
    g = pursuer_radius + evader_radius + clearance + capture_radius
    pc = _centre_box(pursuer_box, pursuer_radius)
    in_e, in_p = blocked_area(blocked, evader_box), blocked_area(blocked, pursuer_box)

    def crowd(nn: int, mm: int) -> tuple[float, float]:
        ev = crowding(mm - 1, evader_box, evader_radius, d_e, in_e)
        share = free_share(mm, evader_box, evader_radius, g, pc)
        return ev, crowding(nn, pursuer_box, pursuer_radius, d_p, in_p, share)

    ev, pu = crowd(n, m)
    if ev <= CROWDING_LIMIT and pu <= CROWDING_LIMIT:
        return
    best_m = _last_passing(1, m - 1, lambda k: max(crowd(n, k)) <= CROWDING_LIMIT)
    best_n = _last_passing(1, n - 1, lambda k: max(crowd(k, m)) <= CROWDING_LIMIT)

    def largest(key: str, best: int, other: str) -> str:
        if best < 1:
            return f"with {other}, no {key} fits"
        return f"with {other}, the largest {key} that fits is {best}"

    fits = [largest("n_pursuers", best_n, f"n_evaders={m}")]
    if m > 1:
        fits.insert(0, largest("n_evaders", best_m, f"n_pursuers={n}"))
    raise ValueError(
        f"n_pursuers={n} and n_evaders={m} are too many for random starts in pursuer_spawn="
        f"{tuple(pursuer_box)}, evader_spawn={tuple(evader_box)} of scenario {scenario!r} "
        f"(radii {pursuer_radius} / {evader_radius} m, spawn_clearance={clearance} m, "
        f"capture radius {capture_radius} m round each evader): starts are drawn by "
        f"rejection, which cannot fill a box this full (crowding {max(ev, pu):.2f} > "
        f"{CROWDING_LIMIT}); {'; '.join(fits)}. Use fewer robots, a larger spawn box, or "
        "pass options['positions'] to reset()"
    )


def mover_track(vertices: np.ndarray, path: Sequence[float]) -> np.ndarray:
    """The region [m] a shuttle with ``vertices`` at offset 0 covers along ``path`` [m]."""
    return swept_polygon(vertices, float(path[0]), float(path[1]))
