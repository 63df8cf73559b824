"""Mesh topology on the device: welding coincident vertices and midpoint subdivision.

Both are built on one primitive: sort 64-bit keys (``wp.utils.radix_sort_pairs``),
mark where a run of equal keys starts, and number the runs with a prefix sum.

Welding
-------
Vertices *coincide* when their float32 positions are bit-identical (after
mapping -0.0 to +0.0). That is what UV seams, split normals and per-face
attributes produce when a file is loaded: the same ``v`` of an OBJ copied into
several vertices. Each vertex gets a representative ``rep[i]``, the first
vertex (in sorted order) of its group; everything that must agree across a
seam (base direction, curvature, geometric normals) is accumulated into and
read from the representative, so coincident vertices get bit-identical
results and the mesh stays crack-free. Positions that are merely close are
not merged. Vertices are sorted by a 32-bit hash of the position; within a
run of equal hashes each vertex takes the first vertex at its very position,
so hash collisions cost a few comparisons, never a missed weld.

Subdivision
-----------
Midpoint ("simple") subdivision splits every triangle into four through its
edge midpoints and interpolates per-vertex attributes linearly. It keeps the
base shape exactly. Edges are shared by their vertex-index pair, so the two
sides of a UV seam get separate midpoints, at the same position.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ._launch import ROW_OFFSET, configure_kernel_module, launch, launch_rows
from .noise import mix32

configure_kernel_module(__name__)

# Odd multipliers that spread the three coordinates' bits before mixing.
_HASH_KX = wp.constant(wp.uint32(0x9E3779B1))
_HASH_KY = wp.constant(wp.uint32(0x85EBCA77))
_HASH_KZ = wp.constant(wp.uint32(0xC2B2AE3D))

@wp.func
def _position_bits(p: wp.vec3):
    # +0.0 turns -0.0 into +0.0, so equal positions have equal bits.
    q = p + wp.vec3(0.0)
    return wp.cast(q[0], wp.uint32), wp.cast(q[1], wp.uint32), wp.cast(q[2], wp.uint32)


@wp.func
def _same_position(a: wp.vec3, b: wp.vec3):
    ax, ay, az = _position_bits(a)
    bx, by, bz = _position_bits(b)
    return ax == bx and ay == by and az == bz


@wp.kernel
def _position_keys(
    # inputs
    points_in: wp.array(dtype=wp.vec3),
    row_offset: int,
    # outputs
    keys_out: wp.array(dtype=wp.uint32),
    order_out: wp.array(dtype=int),
):
    tid = wp.tid() + row_offset
    bx, by, bz = _position_bits(points_in[tid])
    # A 32-bit key sorts in half the passes of a 64-bit one; positions whose
    # keys collide are told apart in _weld_representatives.
    keys_out[tid] = mix32(bx * _HASH_KX ^ mix32(by * _HASH_KY ^ mix32(bz * _HASH_KZ)))
    order_out[tid] = tid


# 1 where a run of equal keys starts. One explicit kernel per key type (a
# generic kernel would resolve its overload at launch, from several threads).
@wp.kernel
def _run_starts_u32(
    # inputs
    keys_in: wp.array(dtype=wp.uint32),
    row_offset: int,
    # outputs
    starts_out: wp.array(dtype=int),
):
    tid = wp.tid() + row_offset
    start = int(1)
    if tid > 0:
        if keys_in[tid] == keys_in[tid - 1]:
            start = 0
    starts_out[tid] = start


@wp.kernel
def _run_starts_u64(
    # inputs
    keys_in: wp.array(dtype=wp.uint64),
    row_offset: int,
    # outputs
    starts_out: wp.array(dtype=int),
):
    tid = wp.tid() + row_offset
    start = int(1)
    if tid > 0:
        if keys_in[tid] == keys_in[tid - 1]:
            start = 0
    starts_out[tid] = start


# uint32 position keys (welding), uint64 edge keys (subdivision).
_RUN_STARTS = {wp.uint32: _run_starts_u32, wp.uint64: _run_starts_u64}


@wp.kernel
def _run_heads(
    # inputs
    starts_in: wp.array(dtype=int),
    run_in: wp.array(dtype=int),
    row_offset: int,
    # outputs
    heads_out: wp.array(dtype=int),
):
    tid = wp.tid() + row_offset
    if starts_in[tid] == 1:
        heads_out[run_in[tid] - 1] = tid


@wp.kernel
def _weld_representatives(
    # inputs
    points_in: wp.array(dtype=wp.vec3),
    run_in: wp.array(dtype=int),
    order_in: wp.array(dtype=int),
    heads_in: wp.array(dtype=int),
    row_offset: int,
    # outputs
    rep_out: wp.array(dtype=int),
):
    tid = wp.tid() + row_offset
    v = order_in[tid]
    p = points_in[v]
    # The first vertex of the key's run (in sorted order, i.e. by index) at
    # the same position: a run holds one position unless keys collide, so
    # this loop stops at its first step but for the rare colliding runs.
    rep = v
    for s in range(heads_in[run_in[tid] - 1], tid):
        u = order_in[s]
        if _same_position(points_in[u], p):
            rep = u
            break
    rep_out[v] = rep


def _sorted_runs(keys: wp.array, order: wp.array, device, end_bit: int | None = None):
    """Sort ``keys`` (with ``order``) in place; return (starts, run numbers 1..R).

    ``keys`` and ``order`` must have room for 2n entries (radix sort scratch).
    The sort is stable: equal keys keep the order they had.
    """
    n = keys.shape[0] // 2
    wp.utils.radix_sort_pairs(keys, order, n, 0, end_bit)
    starts = wp.empty(n, dtype=int, device=device)
    runs = wp.empty(n, dtype=int, device=device)
    launch_rows(_RUN_STARTS[keys.dtype], n, [keys, ROW_OFFSET], [starts], device)
    wp.utils.array_scan(starts, runs, inclusive=True)
    return starts, runs


def weld_map(points: wp.array) -> wp.array:
    """Representative vertex of each vertex: ``rep[i] == rep[j]`` iff positions i and j coincide.

    Parameters
    ----------
    points : wp.array of wp.vec3, shape (n,)

    Returns
    -------
    wp.array of int32, shape (n,), on the same device; ``rep[i]`` is the
    smallest index of a vertex at the same position, so ``rep[rep[i]] == rep[i]``
    and the result does not depend on the device or the core count.
    Runs entirely on the points' device.
    """
    device = points.device
    n = points.shape[0]
    rep = wp.empty(n, dtype=int, device=device)
    if n == 0:
        return rep
    keys = wp.empty(2 * n, dtype=wp.uint32, device=device)
    order = wp.empty(2 * n, dtype=int, device=device)
    launch_rows(_position_keys, n, [points, ROW_OFFSET], [keys, order], device)
    starts, runs = _sorted_runs(keys, order, device)
    heads = wp.empty(n, dtype=int, device=device)
    launch_rows(_run_heads, n, [starts, runs, ROW_OFFSET], [heads], device)
    launch_rows(_weld_representatives, n, [points, runs, order, heads, ROW_OFFSET], [rep], device)
    return rep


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
    starts, runs = _sorted_runs(keys, slots, device)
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
