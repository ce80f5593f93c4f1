"""Bounding circles of a fixed obstacle set, for culling parts far from a robot.

A leaf module: the cells (``agents.cells``) and the compiled kernel's wrappers
(``agents.kernel``) both keep per-obstacle-set data on one ``PartIndex``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pursuit_env.memo import PartsMemo


class PartIndex:
    """Bounding circles and vertex lists of a fixed set of convex parts, for culling.

    Built once per obstacle set (``index_for`` caches it on the tuple's identity):
    ``near(x, y, reach)`` returns the parts whose bounding circle comes within
    ``reach`` [m] of (x, y) in one numpy pass.
    """

    def __init__(self, parts: Sequence[np.ndarray]) -> None:
        """Precompute centres, radii [m] and Python vertex lists of ``parts``."""
        self.parts = tuple(parts)
        self.vertices = [np.asarray(p, dtype=float).tolist() for p in self.parts]
        if self.parts:
            self.centres = np.array([np.asarray(p, float).mean(axis=0) for p in self.parts])
            self.radii = np.array(
                [
                    float(np.sqrt(((np.asarray(p, float) - c) ** 2).sum(axis=1)).max())
                    for p, c in zip(self.parts, self.centres, strict=True)
                ]
            )
        else:
            self.centres = np.zeros((0, 2))
            self.radii = np.zeros(0)
        self.circles = [
            (float(c[0]), float(c[1]), float(r))
            for c, r in zip(self.centres, self.radii, strict=True)
        ]
        self.packed: object | None = None
        """The same parts packed for the compiled kernel (``agents.kernel.packed``)."""

    def near(self, x: float, y: float, reach: float) -> list[int]:
        """Indices of parts whose bounding circle is within ``reach`` [m] of (x, y)."""
        if not self.parts:
            return []
        d = np.hypot(self.centres[:, 0] - x, self.centres[:, 1] - y) - self.radii
        return np.flatnonzero(d <= reach).tolist()


_INDEX: PartsMemo[PartIndex] = PartsMemo(PartIndex)


def index_for(parts: Sequence[np.ndarray]) -> PartIndex:
    """The PartIndex of ``parts``, built once per sequence of the same array objects."""
    return _INDEX(parts)


__all__ = ["PartIndex", "index_for"]
