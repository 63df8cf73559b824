"""Midpoint subdivision on the device.

Midpoint ("simple") subdivision splits every triangle into four through its
edge midpoints and interpolates per-vertex attributes linearly. It keeps the
base shape exactly. Edges are shared by their vertex-index pair (numbered by
sorting 64-bit pair keys, :func:`perlin_warp.weld.sorted_runs`), so the two
sides of a UV seam get separate midpoints, at the same position.

Its own kernel module: only a subdividing run compiles it.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ._launch import configure_kernel_module, launch
from .weld import sorted_runs

configure_kernel_module(__name__)


@wp.kernel
def _edge_keys(
    # inputs
    triangles_in: wp.array(dtype=wp.vec3i),
    # outputs
    keys_out: wp.array(dtype=wp.uint64),
    slots_out: wp.array(dtype=int),
):
    f = wp.tid()
    t = triangles_in[f]
    for e in range(3):
        a = t[e]
        b = t[(e + 1) % 3]
        lo = wp.min(a, b)
        hi = wp.max(a, b)
        keys_out[3 * f + e] = (wp.uint64(lo) << wp.uint64(32)) | wp.uint64(hi)
        slots_out[3 * f + e] = 3 * f + e


@wp.kernel
def _edge_midpoints(
    # inputs
    points_in: wp.array(dtype=wp.vec3),
    attributes_in: wp.array2d(dtype=wp.float64),
    triangles_in: wp.array(dtype=wp.vec3i),
    starts_in: wp.array(dtype=int),
    runs_in: wp.array(dtype=int),
    slots_in: wp.array(dtype=int),
    n_vertices: int,
    # outputs
    slot_vertex_out: wp.array(dtype=int),
    points_out: wp.array(dtype=wp.vec3),
    attributes_out: wp.array2d(dtype=wp.float64),
):
    tid = wp.tid()
    slot = slots_in[tid]
    new_vertex = n_vertices + runs_in[tid] - 1
    slot_vertex_out[slot] = new_vertex
    if starts_in[tid] == 1:
        t = triangles_in[slot // 3]
        e = slot % 3
        a = t[e]
        b = t[(e + 1) % 3]
        # Endpoints in index order: both slots of an edge give the same bits.
        lo = wp.min(a, b)
        hi = wp.max(a, b)
        points_out[new_vertex] = 0.5 * (points_in[lo] + points_in[hi])
        for j in range(attributes_in.shape[1]):
            attributes_out[new_vertex, j] = wp.float64(0.5) * (attributes_in[lo, j] + attributes_in[hi, j])


@wp.kernel
def _copy_vertices(
    # inputs
    points_in: wp.array(dtype=wp.vec3),
    attributes_in: wp.array2d(dtype=wp.float64),
    # outputs
    points_out: wp.array(dtype=wp.vec3),
    attributes_out: wp.array2d(dtype=wp.float64),
):
    i = wp.tid()
    points_out[i] = points_in[i]
    for j in range(attributes_in.shape[1]):
        attributes_out[i, j] = attributes_in[i, j]


@wp.kernel
def _split_triangles(
    # inputs
    triangles_in: wp.array(dtype=wp.vec3i),
    slot_vertex_in: wp.array(dtype=int),
    # outputs
    triangles_out: wp.array(dtype=wp.vec3i),
):
    f = wp.tid()
    t = triangles_in[f]
    ab = slot_vertex_in[3 * f]
    bc = slot_vertex_in[3 * f + 1]
    ca = slot_vertex_in[3 * f + 2]
    triangles_out[4 * f] = wp.vec3i(t[0], ab, ca)
    triangles_out[4 * f + 1] = wp.vec3i(ab, t[1], bc)
    triangles_out[4 * f + 2] = wp.vec3i(ca, bc, t[2])
    triangles_out[4 * f + 3] = wp.vec3i(ab, bc, ca)


@wp.kernel
def _vectors_to_table(
    # inputs
    vectors_in: wp.array(dtype=wp.vec3),
    # outputs
    table_out: wp.array2d(dtype=wp.float64),
):
    i = wp.tid()
    v = vectors_in[i]
    for j in range(3):
        table_out[i, j] = wp.float64(v[j])


@wp.kernel
def _table_to_vectors(
    # inputs
    table_in: wp.array2d(dtype=wp.float64),
    # outputs
    vectors_out: wp.array(dtype=wp.vec3),
):
    i = wp.tid()
    vectors_out[i] = wp.vec3(float(table_in[i, 0]), float(table_in[i, 1]), float(table_in[i, 2]))


def vectors_to_table(vectors: wp.array) -> wp.array:
    """wp.vec3 (n,) -> float64 (n, 3), on the same device."""
    table = wp.empty((vectors.shape[0], 3), dtype=wp.float64, device=vectors.device)
    launch(_vectors_to_table, vectors.shape[0], [vectors], [table], vectors.device)
    return table


def table_to_vectors(table: wp.array) -> wp.array:
    """float64 (n, >=3) -> wp.vec3 (n,) of its first three columns, on the same device."""
    vectors = wp.empty(table.shape[0], dtype=wp.vec3, device=table.device)
    launch(_table_to_vectors, table.shape[0], [table], [vectors], table.device)
    return vectors


def subdivide_midpoint(points: wp.array, triangles: wp.array, attributes: wp.array | None = None):
    """One level of midpoint subdivision.

    Parameters
    ----------
    points : wp.array of wp.vec3, shape (n,)
    triangles : wp.array of wp.vec3i, shape (m,)
    attributes : wp.array2d of float64, shape (n, k), optional
        Per-vertex values interpolated linearly (UVs, colours, ...).

    Returns
    -------
    points : (n + E,) wp.vec3, the old vertices first, in their order
    triangles : (4m,) wp.vec3i; child ``4f .. 4f+3`` of triangle ``f``, corners first
    attributes : (n + E, k) float64

    Child ``c`` of the output comes from triangle ``c // 4`` of the input.

    ``E`` is the number of distinct edges (by vertex-index pair). The edge
    count is read back to the host once, to size the outputs.
    """
    device = points.device
    n = points.shape[0]
    m = triangles.shape[0]
    if attributes is None:
        attributes = wp.empty((n, 0), dtype=wp.float64, device=device)
    k = attributes.shape[1]
    keys = wp.empty(6 * m, dtype=wp.uint64, device=device)
    slots = wp.empty(6 * m, dtype=int, device=device)
    launch(_edge_keys, m, [triangles], [keys[: 3 * m], slots[: 3 * m]], device)
    starts, runs = sorted_runs(keys, slots, device)
    edges = int(runs[3 * m - 1 : 3 * m].numpy()[0]) if m else 0

    new_points = wp.empty(n + edges, dtype=wp.vec3, device=device)
    new_attributes = wp.empty((n + edges, k), dtype=wp.float64, device=device)
    slot_vertex = wp.empty(3 * m, dtype=int, device=device)
    launch(_copy_vertices, n, [points, attributes], [new_points, new_attributes], device)
    launch(_edge_midpoints, 3 * m, [points, attributes, triangles, starts, runs, slots[: 3 * m], n],
           [slot_vertex, new_points, new_attributes], device)
    new_triangles = wp.empty(4 * m, dtype=wp.vec3i, device=device)
    launch(_split_triangles, m, [triangles, slot_vertex], [new_triangles], device)
    return new_points, new_triangles, new_attributes


def subdivision_levels(mean_edge: float, target_edge: float, n_triangles: int, max_triangles: int) -> int:
    """Levels of midpoint subdivision that bring ``mean_edge`` to ``target_edge`` or below.

    Each level halves edges and quadruples triangles; the count stops before
    the mesh would exceed ``max_triangles``.
    """
    if target_edge <= 0 or not np.isfinite(target_edge):
        raise ValueError(f"target_edge_length = {target_edge!r} is invalid: must be a finite number > 0")
    levels = max(0, int(np.ceil(np.log2(mean_edge / target_edge)))) if mean_edge > 0 else 0
    while levels > 0 and n_triangles * 4**levels > max_triangles:
        levels -= 1
    return levels
