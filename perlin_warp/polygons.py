"""Polygons as triangles: fan triangulation of faces stored in CSR form (numpy only)."""

from __future__ import annotations

import numpy as np


def fan_triangulate(offsets: np.ndarray, connectivity: np.ndarray):
    """Triangles ``(c0, cj, cj+1)`` of each polygon given by CSR ``offsets`` / ``connectivity``.

    Parameters
    ----------
    offsets : (p + 1,) int
        Polygon ``i`` is ``connectivity[offsets[i]:offsets[i + 1]]``.
    connectivity : (c,) int
        Per-corner values (vertex indices, or any per-corner label).

    Returns
    -------
    triangles : (t, 3) int32
        ``(c0, cj, cj+1)`` for ``j = 1 .. k-2`` of each polygon ``c0 .. c(k-1)``,
        so each triangle's winding follows its polygon's.
    face : (t,) int64
        Index of the polygon each triangle comes from. Polygons with fewer
        than 3 corners contribute nothing.
    """
    offsets = np.asarray(offsets, dtype=np.int64)
    connectivity = np.asarray(connectivity)
    sizes = np.diff(offsets)
    if len(sizes) and (sizes == 3).all():  # already triangles: no work
        return connectivity.reshape(-1, 3).astype(np.int32, copy=False), np.arange(len(sizes), dtype=np.int64)
    fans = np.maximum(sizes - 2, 0)
    face = np.repeat(np.arange(len(sizes), dtype=np.int64), fans)
    first = np.repeat(offsets[:-1], fans)
    # j = 1 .. size-2 within each polygon
    j = np.arange(int(fans.sum()), dtype=np.int64) - np.repeat(np.cumsum(fans) - fans, fans) + 1
    triangles = np.stack([connectivity[first], connectivity[first + j], connectivity[first + j + 1]], axis=1)
    return triangles.astype(np.int32), face
