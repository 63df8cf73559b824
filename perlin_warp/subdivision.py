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
from .params import is_finite_real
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
def _vectors_into_table(
    # inputs
    vectors_in: wp.array(dtype=wp.vec3),
    column: int,
    # outputs
    table_out: wp.array2d(dtype=wp.float64),
):
    i = wp.tid()
    v = vectors_in[i]
    for j in range(3):
        table_out[i, column + j] = wp.float64(v[j])


@wp.kernel
def _values_into_table(
    # inputs
    values_in: wp.array(dtype=float),
    column: int,
    # outputs
    table_out: wp.array2d(dtype=wp.float64),
):
    i = wp.tid()
    table_out[i, column] = wp.float64(values_in[i])


@wp.kernel
def _vectors_from_table(
    # inputs
    table_in: wp.array2d(dtype=wp.float64),
    column: int,
    # outputs
    vectors_out: wp.array(dtype=wp.vec3),
):
    i = wp.tid()
    vectors_out[i] = wp.vec3(float(table_in[i, column]), float(table_in[i, column + 1]), float(table_in[i, column + 2]))


@wp.kernel
def _values_from_table(
    # inputs
    table_in: wp.array2d(dtype=wp.float64),
    column: int,
    # outputs
    values_out: wp.array(dtype=float),
):
    i = wp.tid()
    values_out[i] = float(table_in[i, column])


def columns_to_table(columns: list) -> wp.array:
    """Device arrays of one row per vertex (wp.vec3 or float) side by side in a float64 (n, k) table."""
    n = columns[0].shape[0]
    device = columns[0].device
    width = sum(3 if c.dtype == wp.vec3 else 1 for c in columns)
    table = wp.empty((n, width), dtype=wp.float64, device=device)
    start = 0
    for c in columns:
        kernel = _vectors_into_table if c.dtype == wp.vec3 else _values_into_table
        launch(kernel, n, [c, start], [table], device)
        start += 3 if c.dtype == wp.vec3 else 1
    return table


def table_to_columns(table: wp.array, dtypes: list) -> list:
    """The inverse of :func:`columns_to_table`: one device array per entry of ``dtypes`` (wp.vec3 or float)."""
    n = table.shape[0]
    out, start = [], 0
    for dtype in dtypes:
        array = wp.empty(n, dtype=dtype, device=table.device)
        kernel = _vectors_from_table if dtype == wp.vec3 else _values_from_table
        launch(kernel, n, [table, start], [array], table.device)
        out.append(array)
        start += 3 if dtype == wp.vec3 else 1
    return out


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
    if not (is_finite_real(target_edge) and target_edge > 0):
        raise ValueError(f"target_edge_length = {target_edge!r} is invalid: must be a finite number > 0")
    levels = max(0, int(np.ceil(np.log2(mean_edge / target_edge)))) if mean_edge > 0 else 0
    while levels > 0 and n_triangles * 4**levels > max_triangles:
        levels -= 1
    return levels
