"""Barycentric quadrature points of a triangle: a leaf of the cell-integration code.

The navigation density's centroid (``agents.navigation``) and its compiled twin
(``agents.kernel``) integrate a cell triangle by triangle with the same points.
"""

from __future__ import annotations

import numpy as np


def sub_triangle_centroids(m: int) -> np.ndarray:
    """Barycentric coordinates ``(m^2, 3)`` of a triangle's sub-triangle centroids.

    The m^2 sub-triangles of its uniform subdivision each carry 1/m^2 of its area.
    """
    out = []
    for i in range(m):
        for j in range(m - i):
            out.append(((i + 1 / 3) / m, (j + 1 / 3) / m))  # upright sub-triangle
            if i + j < m - 1:
                out.append(((i + 2 / 3) / m, (j + 2 / 3) / m))  # inverted one
    uv = np.array(out)
    return np.column_stack([1.0 - uv.sum(axis=1), uv])


SUB_TRIANGLE_BARYCENTRES = [tuple(b) for b in sub_triangle_centroids(3).tolist()]
"""The 9 sub-triangle centroids (m = 3) every cell-integration rule uses."""
