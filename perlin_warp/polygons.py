"""Polygons as triangles: fan triangulation of faces stored in CSR form.

A fan from a polygon's first corner inverts a triangle when the polygon is
concave there (a dart-shaped quad listed from a corner beside its reflex
one): that triangle's normal points the other way, and so does the normal
of a vertex it alone holds. :func:`fan_starts` finds, per polygon, the first
corner whose fan keeps every triangle facing the polygon's own normal (its
Newell normal), in a Warp CPU kernel (numpy took 120-200 ms for 1M quads, as
long as the triangulation itself); a polygon that no fan triangulates so (not
star-shaped from any corner: rare outside CAD n-gons) keeps its first corner.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ._launch import ROW_OFFSET, configure_kernel_module, init_quietly, launch_rows

configure_kernel_module(__name__)


@wp.kernel
def _fan_starts(
    # inputs
    points_in: wp.array(dtype=wp.vec3),
    offsets_in: wp.array(dtype=wp.int64),
    corners_in: wp.array(dtype=wp.int32),
    row_offset: int,
    # outputs
    starts_out: wp.array(dtype=wp.int32),
):
    f = wp.tid() + row_offset
    lo = int(offsets_in[f])
    k = int(offsets_in[f + 1]) - lo
    start = int(0)
    if k > 3:
        # The Newell normal (the polygon's vector area), from its first corner: positions far from the
        # origin would cancel in float32.
        p0 = points_in[corners_in[lo]]
        normal = wp.vec3(0.0)
        for i in range(1, k - 1):
            normal += wp.cross(points_in[corners_in[lo + i]] - p0, points_in[corners_in[lo + i + 1]] - p0)
        found = int(0)
        for s in range(k):
            if found == 0:
                apex = points_in[corners_in[lo + s]]
                facing = int(1)
                # Corners s + 1 .. s + k - 1, wrapping past the last without an integer division.
                c = wp.where(s + 1 >= k, s + 1 - k, s + 1)
                b = points_in[corners_in[lo + c]] - apex
                for _j in range(1, k - 1):
                    c = c + 1
                    c = wp.where(c >= k, c - k, c)
                    a = b
                    b = points_in[corners_in[lo + c]] - apex
                    if wp.dot(wp.cross(a, b), normal) < 0.0:
                        facing = 0
                if facing == 1:
                    start = s
                    found = 1
    starts_out[f] = wp.int32(start)


def fan_starts(offsets: np.ndarray, connectivity: np.ndarray, points: np.ndarray) -> np.ndarray | None:
    """Per polygon, the corner to fan from (0 .. k-1; see the module docstring); None when all are 0.

    ``points``: (n, 3) positions that ``connectivity`` (valid indices)
    refers to, judged in float32. Triangles need none (None at once).
    """
    offsets = np.asarray(offsets, dtype=np.int64)
    sizes = np.diff(offsets)
    if not len(sizes) or sizes.max() <= 3:
        return None
    init_quietly()
    device = wp.get_device("cpu")
    points_f32 = wp.array(np.ascontiguousarray(points, dtype=np.float32), dtype=wp.vec3, device=device)
    corners = wp.array(np.ascontiguousarray(connectivity, dtype=np.int32), dtype=wp.int32, device=device)
    starts = wp.empty(len(sizes), dtype=wp.int32, device=device)
    launch_rows(_fan_starts, len(sizes), [points_f32, wp.array(offsets, dtype=wp.int64, device=device), corners,
                                          ROW_OFFSET], [starts], device)
    result = starts.numpy()
    return result if result.any() else None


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
