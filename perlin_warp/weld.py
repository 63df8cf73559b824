"""Welding coincident vertices on the device.

Vertices *coincide* when their float32 positions are bit-identical (after
mapping -0.0 to +0.0). That is what UV seams, split normals and per-face
attributes produce when a file is loaded: the same ``v`` of an OBJ copied into
several vertices. Each vertex gets a representative ``rep[i]``, the first
vertex (by index) of its group; everything that must agree across a seam
(base direction, curvature, geometric normals) is accumulated into and read
from the representative, so coincident vertices get bit-identical results and
the mesh stays crack-free. Positions that are merely close are not merged.

How: sort 32-bit hashes of the positions (``wp.utils.radix_sort_pairs``),
mark where a run of equal keys starts, number the runs with a prefix sum;
within a run each vertex takes the first vertex at its very position, so
hash collisions cost a few comparisons, never a missed weld. The same
sort-and-number primitive (:func:`sorted_runs`) numbers the edges in
:mod:`perlin_warp.subdivision`.
"""

from __future__ import annotations

import warp as wp

from ._launch import ROW_OFFSET, configure_kernel_module, launch_rows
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
    key_mask: wp.uint32,
    row_offset: int,
    # outputs
    keys_out: wp.array(dtype=wp.uint32),
    order_out: wp.array(dtype=int),
):
    tid = wp.tid() + row_offset
    bx, by, bz = _position_bits(points_in[tid])
    # A short key sorts in few radix passes; positions whose keys collide are
    # told apart in _weld_representatives (the mask keeps equal keys contiguous).
    keys_out[tid] = mix32(bx * _HASH_KX ^ mix32(by * _HASH_KY ^ mix32(bz * _HASH_KZ))) & key_mask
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


def sorted_runs(keys: wp.array, order: wp.array, device, end_bit: int | None = None):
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
    # About 16 key values per vertex: runs of one position but for a few collisions, in fewer radix
    # passes than 32 bits (20-28 bits from 64k to 16M vertices).
    bits = int(min(32, max(16, (n - 1).bit_length() + 4)))
    launch_rows(_position_keys, n, [points, wp.uint32((1 << bits) - 1), ROW_OFFSET], [keys, order], device)
    starts, runs = sorted_runs(keys, order, device, end_bit=bits)
    heads = wp.empty(n, dtype=int, device=device)
    launch_rows(_run_heads, n, [starts, runs, ROW_OFFSET], [heads], device)
    launch_rows(_weld_representatives, n, [points, runs, order, heads, ROW_OFFSET], [rep], device)
    return rep


