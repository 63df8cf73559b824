"""Items grouped by a key on the device: each weld group's corners (or member vertices).

The normals and the shape operator are sums over a vertex's incident faces.
Summed by scattering (one atomic add per corner), the order of the float
additions depends on thread timing, so CUDA results change in the last bits
from run to run, and making atomics reproducible (Warp's deterministic mode)
sorts every atomic of every launch: 15x slower for a 10M-vertex mesh on an
H200 (benchmarks/RESULTS.md). Gathering instead needs the incidence once:

    group g holds items[offsets[g] : offsets[g + 1]], in increasing item order,

built by a stable radix sort of the items' keys on CUDA, and by a counting
sort in one serial pass on the CPU (a few times faster there than Warp's CPU
radix sort; both give the same groups). A kernel thread then sums
its own group in that fixed order, without atomics: the same bits on every
run, every device with the same arithmetic, and every CPU core count.
"""

from __future__ import annotations

from dataclasses import dataclass

import warp as wp

from ._launch import configure_kernel_module

configure_kernel_module(__name__)


@dataclass(frozen=True)
class Groups:
    """``items`` (int32, shape (count,)) sorted by key; group ``g`` is ``items[offsets[g]:offsets[g + 1]]``.

    ``offsets`` has shape (n_groups + 1,); groups with no item are empty.
    """

    offsets: wp.array
    items: wp.array


@wp.kernel
def _corner_keys(
    # inputs
    triangles_in: wp.array(dtype=wp.vec3i),
    rep_in: wp.array(dtype=int),
    # outputs
    keys_out: wp.array(dtype=int),
    corners_out: wp.array(dtype=int),
):
    f = wp.tid()
    t = triangles_in[f]
    for c in range(3):
        keys_out[3 * f + c] = rep_in[t[c]]
        corners_out[3 * f + c] = 3 * f + c


@wp.kernel
def _vertex_keys(
    # inputs
    rep_in: wp.array(dtype=int),
    # outputs
    keys_out: wp.array(dtype=int),
    vertices_out: wp.array(dtype=int),
):
    i = wp.tid()
    keys_out[i] = rep_in[i]
    vertices_out[i] = i


@wp.kernel
def _lower_bounds(
    # inputs
    sorted_keys_in: wp.array(dtype=int),
    count: int,
    # outputs
    offsets_out: wp.array(dtype=int),
):
    # offsets[g] = first position whose key is >= g (binary search).
    g = wp.tid()
    lo = int(0)
    hi = count
    while lo < hi:
        mid = (lo + hi) // 2
        if sorted_keys_in[mid] < g:
            lo = mid + 1
        else:
            hi = mid
    offsets_out[g] = lo


@wp.kernel
def _count_keys_serially(
    # inputs
    keys_in: wp.array(dtype=int),
    count: int,
    # outputs
    counts_out: wp.array(dtype=int),
):
    # One thread: a plain loop, no atomics needed.
    for k in range(count):
        counts_out[keys_in[k]] = counts_out[keys_in[k]] + 1


@wp.kernel
def _place_items_serially(
    # inputs
    keys_in: wp.array(dtype=int),
    items_in: wp.array(dtype=int),
    count: int,
    # outputs
    cursor_out: wp.array(dtype=int),
    items_out: wp.array(dtype=int),
):
    # Items in increasing input order land in increasing slots of their group: stable.
    for k in range(count):
        g = keys_in[k]
        items_out[cursor_out[g]] = items_in[k]
        cursor_out[g] = cursor_out[g] + 1


def _group(keys: wp.array, items: wp.array, count: int, n_groups: int, method: str | None = None) -> Groups:
    """Group the first ``count`` ``(keys, items)`` (arrays of 2 * count: the radix sort's scratch).

    ``method``: ``"sort"`` (radix sort, the CUDA default) or ``"count"``
    (serial counting sort, the CPU default).
    """
    device = keys.device
    method = method or ("count" if device.is_cpu else "sort")
    offsets = wp.empty(n_groups + 1, dtype=int, device=device)
    if method == "count":
        counts = wp.zeros(n_groups + 1, dtype=int, device=device)
        wp.launch(_count_keys_serially, 1, inputs=[keys, count], outputs=[counts], device=device)
        wp.utils.array_scan(counts, offsets, inclusive=False)
        grouped = wp.empty(count, dtype=int, device=device)
        cursor = wp.clone(offsets)
        wp.launch(_place_items_serially, 1, inputs=[keys, items, count], outputs=[cursor, grouped], device=device)
        return Groups(offsets=offsets, items=grouped)
    if count:
        # Stable: within a key, items keep their increasing order.
        wp.utils.radix_sort_pairs(keys, items, count)
    wp.launch(_lower_bounds, n_groups + 1, inputs=[keys, count], outputs=[offsets], device=device)
    # A compact copy: a view would keep the sort's scratch half alive with the mesh.
    grouped = wp.clone(items[:count]) if count else wp.empty(0, dtype=int, device=device)
    return Groups(offsets=offsets, items=grouped)


def corner_groups(triangles: wp.array, rep: wp.array, method: str | None = None) -> Groups:
    """The corners ``3 f + c`` of ``triangles`` grouped by the weld representative ``rep`` of their vertex.

    ``n_groups`` is the vertex count ``rep.shape[0]``; a vertex that is not a
    representative has an empty group.
    """
    device = rep.device
    count = 3 * triangles.shape[0]
    keys = wp.empty(2 * count, dtype=int, device=device)
    corners = wp.empty(2 * count, dtype=int, device=device)
    wp.launch(_corner_keys, triangles.shape[0], inputs=[triangles, rep], outputs=[keys, corners], device=device)
    return _group(keys, corners, count, rep.shape[0], method)


def member_groups(rep: wp.array, method: str | None = None) -> Groups:
    """The vertices grouped by their weld representative (a representative's group holds its whole weld group)."""
    device = rep.device
    count = rep.shape[0]
    keys = wp.empty(2 * count, dtype=int, device=device)
    vertices = wp.empty(2 * count, dtype=int, device=device)
    wp.launch(_vertex_keys, count, inputs=[rep], outputs=[keys, vertices], device=device)
    return _group(keys, vertices, count, count, method)
