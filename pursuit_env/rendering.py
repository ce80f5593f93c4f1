"""pygame drawing of a pursuit-evasion scene; imported only when rendering.

Obstacles (grey), moving obstacles (green), robots' trails, pursuers (blue), the
evader (red) with its capture circle (radius r_e + r_c: a pursuer's body edge inside
it means capture), the pursuers' convex hull (dashed black when the evader is outside,
solid when encircled) and the space limit.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from pursuit_env.config import Params
from pursuit_env.geometry import convex_hull

WIDTH = 720
"""Frame width [px]; the height follows the spawn box's aspect ratio."""


class Renderer:
    """Draws frames of one env (``mode`` is "rgb_array" or "human")."""

    def __init__(self, params: Params, mode: str) -> None:
        """Set up a surface (and a window for "human")."""
        if mode == "rgb_array":
            os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
        import pygame

        self.pg = pygame
        self.params = params
        self.mode = mode
        box = params.scenario.spawn_box
        w, h = box[2] - box[0], box[3] - box[1]
        self.size = (WIDTH, int(np.clip(WIDTH * h / w, 360, 900)))
        self.window = None
        if mode == "human":
            pygame.display.init()
            self.window = pygame.display.set_mode(self.size)
            pygame.display.set_caption("pursuit-evasion")
            self.clock = pygame.time.Clock()
        self.surface = pygame.Surface(self.size)
        self.font = None
        try:
            pygame.font.init()
            self.font = pygame.font.Font(None, 20)
        except (ImportError, RuntimeError, OSError):  # pragma: no cover - fonts optional
            self.font = None

    def _frame(self, pos: np.ndarray) -> tuple[float, float, float]:
        """Scale [px/m] and world origin of the view: spawn box + robots, padded."""
        b = self.params.scenario.spawn_box
        lo = np.minimum([b[0], b[1]], pos.min(axis=0))
        hi = np.maximum([b[2], b[3]], pos.max(axis=0))
        pad = 0.08 * (hi - lo).max()
        lo, hi = lo - pad, hi + pad
        scale = min(self.size[0] / (hi[0] - lo[0]), self.size[1] / (hi[1] - lo[1]))
        cx, cy = (lo + hi) / 2
        return scale, cx, cy

    def draw(
        self,
        pos: np.ndarray,
        trail: np.ndarray,
        moving: Sequence[np.ndarray],
        time: float,
        metrics: dict[str, Any],
        outcome: str,
        present: np.ndarray | None = None,
    ) -> np.ndarray | None:
        """Draw one frame; return it as an HxWx3 uint8 array in rgb_array mode.

        ``present`` ``(N,)`` bool: the robots in play (default all); the others (evaders
        captured or escaped earlier) are left out.
        """
        pg = self.pg
        s = self.surface
        s.fill((255, 255, 255))
        scale, cx, cy = self._frame(pos)
        w, h = self.size

        def px(p: Sequence[float]) -> tuple[int, int]:
            return (
                int(round(w / 2 + (p[0] - cx) * scale)),
                int(round(h / 2 - (p[1] - cy) * scale)),
            )

        p = self.params
        if p.space_limit is not None:
            x0, y0, x1, y1 = p.space_limit
            pts = [px((x0, y0)), px((x1, y0)), px((x1, y1)), px((x0, y1))]
            pg.draw.lines(s, (200, 120, 0), True, pts, 1)
        for part in p.scenario.static_parts():
            pg.draw.polygon(s, (150, 150, 150), [px(v) for v in part])
        for poly in moving:
            pg.draw.polygon(s, (60, 170, 60), [px(v) for v in poly])
        n = p.n_pursuers
        robots = range(len(pos)) if present is None else np.flatnonzero(present).tolist()
        if len(trail) > 1:
            for i in robots:
                color = (255, 150, 150) if i >= n else (150, 170, 255)
                pg.draw.lines(s, color, False, [px(q) for q in trail[:, i]], 1)
        hull = convex_hull(pos[:n])
        if len(hull) >= 2:
            solid = bool(metrics.get("encircled"))
            pts = [px(v) for v in hull]
            if solid:
                pg.draw.lines(s, (0, 0, 0), len(hull) > 2, pts, 2)
            else:
                closed = [*pts, pts[0]] if len(hull) > 2 else pts
                for a, b in itertools.pairwise(closed):
                    self._dashed(a, b)
        rc = p.radius[n] + p.capture_radius
        for i in robots:
            if i >= n:
                pg.draw.circle(s, (230, 80, 80), px(pos[i]), max(1, int(rc * scale)), 1)
        for i in robots:
            color = (220, 30, 30) if i >= n else (30, 70, 220)
            pg.draw.circle(s, color, px(pos[i]), max(2, int(p.radius[i] * scale)))
        if self.font is not None:
            text = (
                f"t = {time:6.2f} s   d_c = {metrics['capture_distance']:.2f} m   "
                f"d_e = {metrics['encirclement_distance']:.2f} m   {outcome}"
            )
            s.blit(self.font.render(text, True, (0, 0, 0)), (8, 8))
        if self.mode == "human":
            assert self.window is not None
            self.window.blit(s, (0, 0))
            pg.event.pump()
            pg.display.flip()
            self.clock.tick(self.params.config.render_mode and 15)
            return None
        return np.ascontiguousarray(np.transpose(pg.surfarray.array3d(s), (1, 0, 2)))

    def _dashed(self, a: tuple[int, int], b: tuple[int, int], dash: int = 6) -> None:
        d = np.subtract(b, a)
        length = float(np.hypot(*d))
        if length == 0:
            return
        k = max(1, int(length // dash))
        for j in range(0, k, 2):
            p0 = np.add(a, d * j / k).astype(int)
            p1 = np.add(a, d * min(j + 1, k) / k).astype(int)
            self.pg.draw.line(self.surface, (0, 0, 0), tuple(p0), tuple(p1), 1)

    def close(self) -> None:
        """Close the window (if any)."""
        if self.window is not None:
            self.pg.display.quit()
            self.window = None
