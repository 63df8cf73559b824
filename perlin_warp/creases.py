"""Hard edges: normals split where faces meet at more than a crease angle, positions still welded.

As Blender's auto smooth: around each weld group (a vertex and its coincident
copies), the faces are grouped into *smooth classes*, the connected sets of
faces joined across an edge of the vertex at a dihedral angle of at most the
crease angle. Each face corner takes the normal of its class (the weighted
face normals of the class, as for ordinary vertex normals), so a cube's
corner shows three flat sides and a cylinder's rim stays sharp, while a
smooth surface is one class and nothing changes there.

Positions stay welded: every copy of a vertex moves by the same offset,
along the smooth (whole-group) normal, so no crack opens. The displaced
normal of a corner is ``cof(J) n_c`` with ``n_c`` its class normal and ``J``
the Jacobian of the displacement at the vertex, without the curvature of the
direction field: exact where the sides meeting at a crease are flat (the
hard-surface case); corners of a vertex with one class keep the exact smooth
normal of :mod:`perlin_warp._displace_kernels`.

One normal per output vertex: a vertex whose corners fall in several classes
is split into one vertex per class (the first class keeps the vertex's index,
the others are appended in a fixed order), as VTK's ``compute_normals``
with ``split_vertices`` does; meshes already split at their hard edges (STL,
glTF, most game assets) keep their vertex count. The OBJ writer keeps the
``v`` lines and writes the split normals as ``vn`` of the face corners.

Classes are found per corner by a search over the group's corners (at most
:data:`MAX_CLASS_CORNERS`; a vertex with more faces around it is taken as
one class), in a fixed order: the same bits on every device and run.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ._launch import ROW_OFFSET, configure_kernel_module, launch, launch_rows
from .crease_split import CreaseSplit
from .normals import Groups, cofactor_times, largest_component, normal_of_sum, weighted_corner

configure_kernel_module(__name__)

# Corners around one weld group that the class search handles (bits of a mask).
MAX_CLASS_CORNERS = 64


@wp.func
def _face_unit(points_in: wp.array(dtype=wp.vec3), t: wp.vec3i, inv_scale: float):
    # Edges in units of the scale, then divided by their largest component: |n|^2 grows as the fourth
    # power of the size, and it left float32's range for faces beyond 1e-10 .. 1e10 of the scale (a small
    # part of a large mesh had every edge a crease).
    p = points_in[t[0]]
    u = (points_in[t[1]] - p) * inv_scale
    v = (points_in[t[2]] - p) * inv_scale
    m = largest_component(u, v)
    if m > 0.0:
        k = 1.0 / m
        n = wp.cross(u * k, v * k)
        d = wp.dot(n, n)
        if d > 0.0:
            return n / wp.sqrt(d)
    return wp.vec3(0.0)


@wp.func
def _share_an_edge(t1: wp.vec3i, k1: int, t2: wp.vec3i, k2: int, rep_in: wp.array(dtype=int)):
    """Whether corner k1 of t1 and corner k2 of t2 (one weld group) lie on a common edge of the two faces."""
    a1 = rep_in[t1[(k1 + 1) % 3]]
    b1 = rep_in[t1[(k1 + 2) % 3]]
    a2 = rep_in[t2[(k2 + 1) % 3]]
    b2 = rep_in[t2[(k2 + 2) % 3]]
    return a1 == a2 or a1 == b2 or b1 == a2 or b1 == b2


@wp.kernel
def _corner_classes(
    # inputs
    points_in: wp.array(dtype=wp.vec3),
    triangles_in: wp.array(dtype=wp.vec3i),
    rep_in: wp.array(dtype=int),
    corners_in: wp.array(dtype=int),
    first_in: wp.array(dtype=int),
    end_in: wp.array(dtype=int),
    cos_crease: float,
    inv_scale: float,
    row_offset: int,
    # outputs
    class_out: wp.array(dtype=int),
):
    c = wp.tid() + row_offset
    t = triangles_in[c // 3]
    r = rep_in[t[c % 3]]
    lo = first_in[r]
    hi = end_in[r]
    smallest = corners_in[lo]
    if hi - lo <= MAX_CLASS_CORNERS:
        # Grow c's class: add every corner joined to a member across an edge at a small enough angle.
        member = wp.uint64(0)
        for j in range(lo, hi):
            if corners_in[j] == c:
                member = wp.uint64(1) << wp.uint64(j - lo)
        grew = int(1)
        while grew == 1:
            grew = int(0)
            for j in range(lo, hi):
                bit = wp.uint64(1) << wp.uint64(j - lo)
                if (member & bit) == wp.uint64(0):
                    cj = corners_in[j]
                    tj = triangles_in[cj // 3]
                    nj = _face_unit(points_in, tj, inv_scale)
                    for i in range(lo, hi):
                        if (member & (wp.uint64(1) << wp.uint64(i - lo))) != wp.uint64(0):
                            ci = corners_in[i]
                            ti = triangles_in[ci // 3]
                            if _share_an_edge(ti, ci % 3, tj, cj % 3, rep_in):
                                if wp.dot(_face_unit(points_in, ti, inv_scale), nj) >= cos_crease:
                                    member = member | bit
                                    grew = int(1)
                                    break
        smallest = c
        for j in range(lo, hi):
            if (member & (wp.uint64(1) << wp.uint64(j - lo))) != wp.uint64(0):
                smallest = wp.min(smallest, corners_in[j])
    class_out[c] = smallest


@wp.kernel
def _class_normals(
    # inputs
    points_in: wp.array(dtype=wp.vec3),
    triangles_in: wp.array(dtype=wp.vec3i),
    rep_in: wp.array(dtype=int),
    corners_in: wp.array(dtype=int),
    first_in: wp.array(dtype=int),
    end_in: wp.array(dtype=int),
    class_in: wp.array(dtype=int),
    weighting: int,
    inv_scale: float,
    row_offset: int,
    # outputs
    normals_out: wp.array(dtype=wp.vec3),
    split_out: wp.array(dtype=wp.int8),
):
    # The weighted normal of c's class, and whether the class is only part of the group (a crease).
    c = wp.tid() + row_offset
    t = triangles_in[c // 3]
    r = rep_in[t[c % 3]]
    mine = class_in[c]
    s = wp.vec4(0.0)
    others = int(0)
    for j in range(first_in[r], end_in[r]):
        cj = corners_in[j]
        if class_in[cj] == mine:
            s += weighted_corner(points_in, triangles_in, cj, weighting, inv_scale)
        else:
            others += 1
    normal, valid = normal_of_sum(s)
    normals_out[c] = normal
    split_out[c] = wp.where(others > 0 and valid == wp.int8(1), wp.int8(1), wp.int8(0))


@wp.kernel
def _pair_keys(
    # inputs
    triangles_in: wp.array(dtype=wp.vec3i),
    class_in: wp.array(dtype=int),
    row_offset: int,
    # outputs
    keys_out: wp.array(dtype=wp.uint64),
    corners_out: wp.array(dtype=int),
):
    c = wp.tid() + row_offset
    v = triangles_in[c // 3][c % 3]
    keys_out[c] = (wp.uint64(v) << wp.uint64(32)) | wp.uint64(class_in[c])
    corners_out[c] = c


@wp.kernel
def _pair_runs(
    # inputs
    keys_in: wp.array(dtype=wp.uint64),
    count: int,
    row_offset: int,
    # outputs
    starts_out: wp.array(dtype=int),
    extras_out: wp.array(dtype=int),
):
    # starts: a new (vertex, class) pair begins; extras: ... and it is not its vertex's first class.
    j = wp.tid() + row_offset
    key = keys_in[j]
    start = int(1)
    extra = int(0)
    if j > 0:
        previous = keys_in[j - 1]
        if previous == key:
            start = 0
        elif (previous >> wp.uint64(32)) == (key >> wp.uint64(32)):
            extra = 1
    starts_out[j] = start
    extras_out[j] = extra


@wp.kernel
def _pair_vertices(
    # inputs
    keys_in: wp.array(dtype=wp.uint64),
    corners_in: wp.array(dtype=int),
    starts_in: wp.array(dtype=int),
    extras_in: wp.array(dtype=int),
    extra_rank_in: wp.array(dtype=int),
    n_vertices: int,
    row_offset: int,
    # outputs
    corner_vertex_out: wp.array(dtype=int),
    source_out: wp.array(dtype=int),
    first_corner_out: wp.array(dtype=int),
):
    j = wp.tid() + row_offset
    # Walk back to the start of this pair's run (runs are a few corners long).
    s = j
    while starts_in[s] == 0:
        s -= 1
    v = int(keys_in[j] >> wp.uint64(32))
    new_vertex = v
    if extras_in[s] == 1:
        new_vertex = n_vertices + extra_rank_in[s] - 1
    corner_vertex_out[corners_in[j]] = new_vertex
    if j == s:
        source_out[new_vertex] = v
        first_corner_out[new_vertex] = corners_in[j]


@wp.kernel
def _unsplit_vertices(
    # inputs
    row_offset: int,
    # outputs
    source_out: wp.array(dtype=int),
    first_corner_out: wp.array(dtype=int),
):
    # Every original vertex is its own source; -1: no corner (isolated vertex).
    i = wp.tid() + row_offset
    source_out[i] = i
    first_corner_out[i] = -1


@wp.kernel
def _analytic_outputs(
    # inputs
    moved_in: wp.array(dtype=wp.vec3),
    smooth_normals_in: wp.array(dtype=wp.vec3),
    heights_in: wp.array(dtype=float),
    jacobians_in: wp.array(dtype=wp.mat33),
    class_normals_in: wp.array(dtype=wp.vec3),
    split_in: wp.array(dtype=wp.int8),
    source_in: wp.array(dtype=int),
    first_corner_in: wp.array(dtype=int),
    row_offset: int,
    # outputs
    moved_out: wp.array(dtype=wp.vec3),
    normals_out: wp.array(dtype=wp.vec3),
    heights_out: wp.array(dtype=float),
):
    i = wp.tid() + row_offset
    v = source_in[i]
    c = first_corner_in[i]
    normal = smooth_normals_in[v]
    if c >= 0:
        if split_in[c] == wp.int8(1):
            bent = cofactor_times(jacobians_in[v], class_normals_in[c])
            if wp.dot(bent, bent) > 0.0:
                normal = wp.normalize(bent)
    moved_out[i] = moved_in[v]
    normals_out[i] = normal
    heights_out[i] = heights_in[v]


@wp.kernel
def _geometric_outputs(
    # inputs
    moved_in: wp.array(dtype=wp.vec3),
    positions_in: wp.array(dtype=wp.vec3),
    smooth_normals_in: wp.array(dtype=wp.vec3),
    heights_in: wp.array(dtype=float),
    triangles_in: wp.array(dtype=wp.vec3i),
    rep_in: wp.array(dtype=int),
    corners_in: wp.array(dtype=int),
    first_in: wp.array(dtype=int),
    end_in: wp.array(dtype=int),
    class_in: wp.array(dtype=int),
    source_in: wp.array(dtype=int),
    first_corner_in: wp.array(dtype=int),
    weighting: int,
    inv_scale: float,
    row_offset: int,
    # outputs
    moved_out: wp.array(dtype=wp.vec3),
    normals_out: wp.array(dtype=wp.vec3),
    heights_out: wp.array(dtype=float),
):
    # The class normal of the displaced triangles (same classes as the base mesh).
    i = wp.tid() + row_offset
    v = source_in[i]
    c = first_corner_in[i]
    normal = smooth_normals_in[v]
    if c >= 0:
        t = triangles_in[c // 3]
        r = rep_in[t[c % 3]]
        mine = class_in[c]
        s = wp.vec4(0.0)
        for j in range(first_in[r], end_in[r]):
            cj = corners_in[j]
            if class_in[cj] == mine:
                s += weighted_corner(positions_in, triangles_in, cj, weighting, inv_scale)
        n, valid = normal_of_sum(s)
        if valid == wp.int8(1):
            normal = n
    moved_out[i] = moved_in[v]
    normals_out[i] = normal
    heights_out[i] = heights_in[v]


@wp.kernel
def _pack_triangles(
    # inputs
    corner_vertex_in: wp.array(dtype=int),
    row_offset: int,
    # outputs
    triangles_out: wp.array(dtype=wp.vec3i),
):
    f = wp.tid() + row_offset
    triangles_out[f] = wp.vec3i(corner_vertex_in[3 * f], corner_vertex_in[3 * f + 1], corner_vertex_in[3 * f + 2])


@wp.kernel
def _copy_source_rows(
    # inputs
    rows_in: wp.array(dtype=wp.vec3),
    source_in: wp.array(dtype=int),
    row_offset: int,
    # outputs
    rows_out: wp.array(dtype=wp.vec3),
):
    i = wp.tid() + row_offset
    rows_out[i] = rows_in[source_in[i]]


def _outputs(n: int, device):
    return (wp.empty(n, dtype=wp.vec3, device=device), wp.empty(n, dtype=wp.vec3, device=device),
            wp.empty(n, dtype=float, device=device))


def check_crease_angle(crease_angle) -> float | None:
    """The crease angle in degrees, checked (None: no creases)."""
    if crease_angle is None:
        return None
    # (NaN fails the comparison; an int past float's range compares exactly, without overflowing)
    if isinstance(crease_angle, bool) or not isinstance(crease_angle, (int, float, np.floating, np.integer)) or not (
            0.0 < crease_angle < 180.0):
        raise ValueError(f"crease_angle = {crease_angle!r} is invalid: must be a number of degrees in (0, 180), or None")
    return float(crease_angle)


def crease_split(points: wp.array, triangles: wp.array, rep: wp.array, adjacency: Groups, weighting: int,
                 inv_scale: float, crease_angle: float) -> CreaseSplit:
    """Classes, class normals and the vertex split of a mesh for ``crease_angle`` degrees (all on the device).

    Reads back one integer (the number of output vertices).
    """
    device = points.device
    n = points.shape[0]
    corners = 3 * triangles.shape[0]
    cos_crease = float(np.cos(np.radians(crease_angle)))
    group = [adjacency.items, adjacency.first, adjacency.end]
    classes = wp.empty(corners, dtype=int, device=device)
    launch_rows(_corner_classes, corners, [points, triangles, rep] + group + [cos_crease, float(inv_scale), ROW_OFFSET],
                [classes], device)
    class_normals = wp.empty(corners, dtype=wp.vec3, device=device)
    split = wp.empty(corners, dtype=wp.int8, device=device)
    launch_rows(_class_normals, corners, [points, triangles, rep] + group + [classes, int(weighting), float(inv_scale),
                                                                             ROW_OFFSET], [class_normals, split], device)
    # Number the distinct (vertex, class) pairs: sort by the pair, mark runs, count the extra classes.
    keys = wp.empty(2 * corners, dtype=wp.uint64, device=device)
    order = wp.empty(2 * corners, dtype=int, device=device)
    launch_rows(_pair_keys, corners, [triangles, classes, ROW_OFFSET], [keys, order], device)
    wp.utils.radix_sort_pairs(keys, order, corners)
    starts = wp.empty(corners, dtype=int, device=device)
    extras = wp.empty(corners, dtype=int, device=device)
    launch_rows(_pair_runs, corners, [keys, corners, ROW_OFFSET], [starts, extras], device)
    extra_rank = wp.empty(corners, dtype=int, device=device)
    wp.utils.array_scan(extras, extra_rank, inclusive=True)
    n_extra = int(extra_rank[corners - 1 : corners].numpy()[0]) if corners else 0
    n_out = n + n_extra
    source = wp.empty(n_out, dtype=int, device=device)
    first_corner = wp.empty(n_out, dtype=int, device=device)
    launch_rows(_unsplit_vertices, n, [ROW_OFFSET], [source, first_corner], device)
    corner_vertex = wp.empty(corners, dtype=int, device=device)
    launch(_pair_vertices, corners, [keys, order, starts, extras, extra_rank, n, 0], [corner_vertex, source, first_corner],
           device)
    return CreaseSplit(class_normals, split, corner_vertex, source, first_corner, n_out, classes)
