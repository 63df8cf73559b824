"""Welding coincident vertices on the device.

Vertices *coincide* when their float32 positions are bit-identical (after
mapping -0.0 to +0.0). That is what UV seams, split normals and per-face
attributes produce when a file is loaded: the same ``v`` of an OBJ copied into
several vertices. Each vertex gets a representative ``rep[i]``, the first
vertex (by index) of its group; everything that must agree across a seam
(base direction, curvature, geometric normals) is accumulated into and read
from the representative, so coincident vertices get bit-identical results and
the mesh stays crack-free. Positions that are merely close are not merged.

How, on CUDA: sort 32-bit hashes of the positions (``wp.utils.radix_sort_pairs``),
mark where a run of equal keys starts, number the runs with a prefix sum;
within a run each vertex takes the first vertex at its very position, so
hash collisions cost a few comparisons, never a missed weld. The same
sort-and-number primitive (:func:`sorted_runs`) numbers the edges in
:mod:`perlin_warp.subdivision`.

How, on the CPU (where Warp's radix sort runs on one core, 3x the rest of the
weld): an open-addressing hash table of vertex indices, split into one
contiguous block of slots per core. Each core walks all vertices in ascending
order and inserts those whose slot falls in its block (linear probing inside
the block), so no two threads touch one slot and each position's first
inserted vertex is its smallest index: the same ``rep`` as the sort, on any
core count. A block that fills up (possible only for pathological hashes)
sends the weld back to the sort. Each slot has a tag byte beside it (8 bits
of the position's hash), so a probe of a slot that holds another position
mostly stops there, without loading that vertex: the insert of a 655k-vertex
icosphere took 14 ms instead of 20 (the whole weld, 2 cores; benchmarks/RESULTS.md).
"""

from __future__ import annotations

import warp as wp

from . import _pool
from ._launch import ROW_OFFSET, configure_kernel_module, cpu_threads, launch_rows
from .noise import mix32

configure_kernel_module(__name__)

# Below this many vertices per block, one block (one core) inserts them all.
_MIN_VERTICES_PER_BLOCK = 65536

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


@wp.func
def _position_hash(p: wp.vec3):
    """32 well-mixed bits of a position's exact float bits (equal positions, equal hashes)."""
    bx, by, bz = _position_bits(p)
    return mix32(bx * _HASH_KX ^ mix32(by * _HASH_KY ^ mix32(bz * _HASH_KZ)))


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
    # A short key sorts in few radix passes; positions whose keys collide are
    # told apart in _weld_representatives (the mask keeps equal keys contiguous).
    keys_out[tid] = _position_hash(points_in[tid]) & key_mask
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


@wp.kernel
def _position_hashes(
    # inputs
    points_in: wp.array(dtype=wp.vec3),
    row_offset: int,
    # outputs
    hashes_out: wp.array(dtype=wp.uint32),
):
    tid = wp.tid() + row_offset
    hashes_out[tid] = _position_hash(points_in[tid])


@wp.kernel
def _insert_block(
    # inputs
    points_in: wp.array(dtype=wp.vec3),
    hashes_in: wp.array(dtype=wp.uint32),
    slot_mask: wp.uint32,
    block_bits: int,
    row_offset: int,
    # outputs
    table_out: wp.array(dtype=int),
    tags_out: wp.array(dtype=wp.uint8),
    rep_out: wp.array(dtype=int),
    full_out: wp.array(dtype=int),
):
    # One thread per block of 2^block_bits slots; it sees every vertex, in index order.
    block = wp.tid() + row_offset
    size = 1 << block_bits
    lo = block * size
    for s in range(lo, lo + size):  # the block's slots start empty (cleared here: on all cores, in cache)
        tags_out[s] = wp.uint8(0)
    for i in range(points_in.shape[0]):
        h = hashes_in[i]
        slot = int(h & slot_mask)
        if (slot >> block_bits) == block:
            p = points_in[i]
            # A byte of the hash's top bits (never 0: 0 marks an empty slot) beside each slot: most probes
            # of other positions stop at it, without loading their index and point (cache misses, most of
            # the insert's time on a 655k-vertex mesh).
            tag = wp.uint8((h >> wp.uint32(24)) | wp.uint32(1))
            s = slot - lo
            placed = int(0)
            for _probe in range(size):
                t = tags_out[lo + s]
                if t == wp.uint8(0):
                    tags_out[lo + s] = tag
                    table_out[lo + s] = i
                    rep_out[i] = i
                    placed = 1
                    break
                if t == tag:
                    u = table_out[lo + s]
                    if _same_position(points_in[u], p):
                        rep_out[i] = u
                        placed = 1
                        break
                s = (s + 1) & (size - 1)
            if placed == 0:
                full_out[block] = 1


def sorted_runs(keys: wp.array, order: wp.array, device, end_bit: int | None = None):
    """Sort ``keys`` (with ``order``) in place; return (starts, run numbers 1..R).

    ``keys`` and ``order`` must have room for 2n entries (radix sort scratch).
    The sort is stable: equal keys keep the order they had.
    """
    n = keys.shape[0] // 2
    wp.utils.radix_sort_pairs(keys, order, n, 0, end_bit)
    starts = _pool.empty(n, dtype=int, device=device)
    runs = _pool.empty(n, dtype=int, device=device)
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
    if n == 0:
        return wp.empty(0, dtype=int, device=device)
    if device.is_cpu:
        rep = table_weld_map(points)
        if rep is not None:
            return rep
    return sorted_weld_map(points)


def table_weld_map(points: wp.array, slot_bits: int | None = None, blocks: int | None = None) -> wp.array | None:
    """:func:`weld_map` by a hash table split into ``blocks`` (CPU); None if a block fills up.

    ``slot_bits``: log2 of the table size (default: room for twice the
    vertices; above 30, None: a Warp array has fewer than 2^31 elements); ``blocks``: a power
    of two, default one per core. The result does not depend on either
    (tests shrink the table to force collisions and full blocks).
    """
    device = points.device
    n = points.shape[0]
    if slot_bits is None:
        slot_bits = max(4, (2 * n - 1).bit_length())
    if blocks is None:
        blocks = 1 << max(0, min(cpu_threads(), 16, n // _MIN_VERTICES_PER_BLOCK).bit_length() - 1)
    block_bits = slot_bits - (blocks.bit_length() - 1)
    if blocks < 1 or blocks & (blocks - 1) or block_bits < 0:
        raise ValueError(f"blocks = {blocks} must be a power of two of at most 2^slot_bits")
    if slot_bits > 30:  # a table of 2^31 slots is past Warp's array limit (and int32 slot numbers)
        return None
    hashes = _pool.empty(n, dtype=wp.uint32, device=device)
    launch_rows(_position_hashes, n, [points, ROW_OFFSET], [hashes], device)
    table = _pool.empty(1 << slot_bits, dtype=int, device=device)
    tags = _pool.empty(1 << slot_bits, dtype=wp.uint8, device=device)
    rep = _pool.empty(n, dtype=int, device=device)
    full = wp.zeros(blocks, dtype=int, device=device)
    launch_rows(_insert_block, blocks, [points, hashes, wp.uint32((1 << slot_bits) - 1), block_bits, ROW_OFFSET],
                [table, tags, rep, full], device, min_rows=1)
    return None if full.numpy().any() else rep


def sorted_weld_map(points: wp.array) -> wp.array:
    """:func:`weld_map` by sorting position keys (any device; what CUDA runs)."""
    device = points.device
    n = points.shape[0]
    rep = _pool.empty(n, dtype=int, device=device)
    if n == 0:
        return rep
    keys = _pool.empty(2 * n, dtype=wp.uint32, device=device)
    order = _pool.empty(2 * n, dtype=int, device=device)
    # About 16 key values per vertex: runs of one position but for a few collisions, in fewer radix
    # passes than 32 bits (20-28 bits from 64k to 16M vertices).
    bits = int(min(32, max(16, (n - 1).bit_length() + 4)))
    launch_rows(_position_keys, n, [points, wp.uint32((1 << bits) - 1), ROW_OFFSET], [keys, order], device)
    starts, runs = sorted_runs(keys, order, device, end_bit=bits)
    heads = _pool.empty(n, dtype=int, device=device)
    launch_rows(_run_heads, n, [starts, runs, ROW_OFFSET], [heads], device)
    launch_rows(_weld_representatives, n, [points, runs, order, heads, ROW_OFFSET], [rep], device)
    return rep


