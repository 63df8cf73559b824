"""Polygons as triangles: fan triangulation of faces stored in CSR form (numpy only).

A fan from a polygon's first corner inverts a triangle when the polygon is
concave there (a dart-shaped quad listed from a corner beside its reflex
one): that triangle's normal points the other way, and so does the normal
of a vertex it alone holds. :func:`fan_starts` finds, per polygon, the first
corner whose fan keeps every triangle facing the polygon's own normal (its
Newell normal); a polygon that no fan triangulates so (not star-shaped from
any corner: rare outside CAD n-gons) keeps its first corner.
"""

from __future__ import annotations

import numpy as np


def _at(columns: list, corners: np.ndarray) -> list[np.ndarray]:
    """The x, y, z of the points at ``corners`` (from the points' contiguous columns)."""
    return [column[corners] for column in columns]


def _cross(a: list, b: list) -> list:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _minus(a: list, b: list) -> list:
    return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]


def _dot(a: list, b: list) -> np.ndarray:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _fans_face_the_normal(p: list, normal: list, start: int) -> np.ndarray:
    """Whether the fan from corner ``start`` of each polygon (``p[i]``: corner i's columns) has no triangle against ``normal``."""
    k = len(p)
    order = [(start + i) % k for i in range(k)]
    apex = p[order[0]]
    ok = None
    for j in range(1, k - 1):
        facing = _dot(_cross(_minus(p[order[j]], apex), _minus(p[order[j + 1]], apex)), normal) >= 0.0
        ok = facing if ok is None else ok & facing
    return ok


def fan_starts(offsets: np.ndarray, connectivity: np.ndarray, points: np.ndarray) -> np.ndarray | None:
    """Per polygon, the corner to fan from (0 .. k-1; see the module docstring); None when all are 0.

    ``points``: (n, 3) positions that ``connectivity`` indexes (judged in
    float32). Triangles need none (None at once); a mesh of quads costs a
    few passes of numpy over its corners (about 60 ms for 1M quads on the
    dev VM).
    """
    offsets = np.asarray(offsets, dtype=np.int64)
    sizes = np.diff(offsets)
    if not len(sizes) or sizes.max() <= 3:
        return None
    starts = np.zeros(len(sizes), dtype=np.int64)
    columns = [np.ascontiguousarray(np.asarray(points)[:, axis], dtype=np.float32) for axis in range(3)]
    connectivity = np.asarray(connectivity)
    for k in np.unique(sizes[sizes > 3]):
        k = int(k)
        polygons = np.flatnonzero(sizes == k)
        first = offsets[polygons]
        p = [_at(columns, connectivity[first + i]) for i in range(k)]
        # The Newell normal: the polygon's vector area, whatever its shape (for a quad, half the cross
        # product of its diagonals).
        if k == 4:
            normal = _cross(_minus(p[2], p[0]), _minus(p[3], p[1]))
        else:
            normal = [sum(_cross(p[i], p[(i + 1) % k])[axis] for i in range(k)) for axis in range(3)]
        bad = np.flatnonzero(~_fans_face_the_normal(p, normal, 0))
        for start in range(1, k):
            if not len(bad):
                break
            ok = _fans_face_the_normal([[c[bad] for c in q] for q in p], [c[bad] for c in normal], start)
            starts[polygons[bad[ok]]] = start
            bad = bad[~ok]
    return starts if starts.any() else None


def fan_triangulate(offsets: np.ndarray, connectivity: np.ndarray, starts: np.ndarray | None = None):
    """Triangles ``(c0, cj, cj+1)`` of each polygon given by CSR ``offsets`` / ``connectivity``.

    Parameters
    ----------
    offsets : (p + 1,) int
        Polygon ``i`` is ``connectivity[offsets[i]:offsets[i + 1]]``.
    connectivity : (c,) int
        Per-corner values (vertex indices, or any per-corner label).
    starts : (p,) int, optional
        Per polygon, the corner its fan starts from (:func:`fan_starts`):
        its corners are read from there on, ``c_s, c_s+1, ...`` (mod k).
        Default: each polygon's first corner.

    Returns
    -------
    triangles : (t, 3) int32
        ``(c0, cj, cj+1)`` for ``j = 1 .. k-2`` of each polygon ``c0 .. c(k-1)``
        (read from its start), so each triangle's winding follows its polygon's.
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
    if starts is None:
        corners = (first, first + j, first + j + 1)
    else:
        k, s = np.repeat(sizes, fans), np.repeat(np.asarray(starts, dtype=np.int64), fans)
        corners = (first + s % k, first + (s + j) % k, first + (s + j + 1) % k)
    triangles = np.stack([connectivity[c] for c in corners], axis=1)
    return triangles.astype(np.int32), face
