"""Vertex normals and the shape operator of a triangle mesh, in Warp kernels.

Geometric normals: each vertex sums the normals of the faces around its weld
group (the corners of :func:`perlin_warp.adjacency.corner_groups`, in a fixed
order, no atomics), weighted by face area (the raw cross product) or by the
corner angle, and normalises. Every member of a weld group sums the same
terms in the same order, so coincident vertices get bit-identical normals,
and a run gives the same bits every time on every device.

Shape operator: the derivative of the unit normal field along the surface,
``dn = S dp`` for tangent ``dp``. Per vertex, ``S`` is a symmetric 2x2 matrix
``[[a, b], [b, c]]`` in the tangent basis :func:`tangent_basis` of the normal,
fitted by least squares to the normal differences along the vertex's edges:
minimise ``sum_edges |S e - dn|^2`` over (a, b, c), with ``e`` and ``dn`` the
edge vector and the normal difference projected on the basis. For a sphere of
radius R with outward normals ``S = I / R``. A vertex whose edges do not span
the plane gets the minimum-norm answer of a slightly regularised system
(curvature 0 along the missing direction).

Fallback: a vertex with no non-degenerate face (isolated, or only degenerate
faces) has no normal; it gets ``(0, 0, 1)`` and is flagged invalid, and
callers do not displace it along its normal.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ._launch import Rows, configure_kernel_module, launch_rows, resolve_device
from .adjacency import Groups, corner_groups, member_groups

configure_kernel_module(__name__)

AREA = wp.constant(0)
ANGLE = wp.constant(1)
WEIGHTINGS = {"area": 0, "angle": 1}

# Below this squared length a cross product or a normal sum counts as zero.
_TINY = wp.constant(1.0e-30)


@wp.func
def tangent_basis(n: wp.vec3):
    """Orthonormal ``(e1, e2)`` with ``e1 x e2 = n`` for unit ``n``, branch-free.

    Duff et al., "Building an Orthonormal Basis, Revisited" (JCGT 2017);
    a continuous function of ``n`` except across ``n_z = 0``, and the same
    bits for the same ``n``.
    """
    sign = wp.where(n[2] >= 0.0, 1.0, -1.0)
    a = -1.0 / (sign + n[2])
    b = n[0] * n[1] * a
    e1 = wp.vec3(1.0 + sign * n[0] * n[0] * a, sign * b, -sign * n[0])
    e2 = wp.vec3(b, sign + n[1] * n[1] * a, -n[1])
    return e1, e2


@wp.func
def corner_angle(u: wp.vec3, v: wp.vec3):
    """Angle between edge vectors ``u`` and ``v`` (0 if either is zero)."""
    return wp.atan2(wp.length(wp.cross(u, v)), wp.dot(u, v))


@wp.func
def _corner_normal(points: wp.array(dtype=wp.vec3), triangles: wp.array(dtype=wp.vec3i), corner: int, weighting: int):
    """Contribution of corner ``3 f + c`` to its vertex normal: face ``f``'s area vector or angle-weighted unit normal."""
    f = corner // 3
    c = corner - 3 * f
    t = triangles[f]
    a = points[t[0]]
    cross = wp.cross(points[t[1]] - a, points[t[2]] - a)
    w = wp.vec3(0.0)
    if wp.dot(cross, cross) > _TINY:
        w = cross
        if weighting == ANGLE:
            p = points[t[c]]
            w = corner_angle(points[t[(c + 1) % 3]] - p, points[t[(c + 2) % 3]] - p) * wp.normalize(cross)
    return w


@wp.func
def _unit_or_fallback(s: wp.vec3):
    """``(normalize(s), 1)``, or ``((0, 0, 1), 0)`` when ``s`` is (nearly) zero."""
    if wp.dot(s, s) > _TINY:
        return wp.normalize(s), wp.int8(1)
    return wp.vec3(0.0, 0.0, 1.0), wp.int8(0)


@wp.kernel
def _gather_face_normals(
    # inputs
    points_in: wp.array(dtype=wp.vec3),
    triangles_in: wp.array(dtype=wp.vec3i),
    offsets_in: wp.array(dtype=int),
    corners_in: wp.array(dtype=int),
    rep_in: wp.array(dtype=int),
    weighting: int,
    # outputs
    normals_out: wp.array(dtype=wp.vec3),
    valid_out: wp.array(dtype=wp.int8),
):
    i = wp.tid()
    r = rep_in[i]
    s = wp.vec3(0.0)
    for k in range(offsets_in[r], offsets_in[r + 1]):
        s += _corner_normal(points_in, triangles_in, corners_in[k], weighting)
    normal, valid = _unit_or_fallback(s)
    normals_out[i] = normal
    valid_out[i] = valid


@wp.kernel
def _gather_vertex_vectors(
    # inputs
    vectors_in: wp.array(dtype=wp.vec3),
    offsets_in: wp.array(dtype=int),
    members_in: wp.array(dtype=int),
    rep_in: wp.array(dtype=int),
    # outputs
    normals_out: wp.array(dtype=wp.vec3),
    valid_out: wp.array(dtype=wp.int8),
):
    i = wp.tid()
    r = rep_in[i]
    s = wp.vec3(0.0)
    for k in range(offsets_in[r], offsets_in[r + 1]):
        v = vectors_in[members_in[k]]
        # Unit length first, so every vertex of a weld group counts the same.
        if wp.dot(v, v) > _TINY:
            s += wp.normalize(v)
    normal, valid = _unit_or_fallback(s)
    normals_out[i] = normal
    valid_out[i] = valid


@wp.func
def _fit_edge(e1: wp.vec3, e2: wp.vec3, e: wp.vec3, dn: wp.vec3):
    """Normal-equation terms of one edge ``e`` with normal change ``dn``, in the basis (e1, e2)."""
    x = wp.dot(e, e1)
    y = wp.dot(e, e2)
    dx = wp.dot(dn, e1)
    dy = wp.dot(dn, e2)
    return wp.vec3(x * x, x * y, y * y), wp.vec3(x * dx, y * dx + x * dy, y * dy)


@wp.kernel
def _gather_shape_fit(
    # inputs
    points_in: wp.array(dtype=wp.vec3),
    normals_in: wp.array(dtype=wp.vec3),
    triangles_in: wp.array(dtype=wp.vec3i),
    offsets_in: wp.array(dtype=int),
    corners_in: wp.array(dtype=int),
    rep_in: wp.array(dtype=int),
    # outputs
    shape_out: wp.array(dtype=wp.vec3),
):
    i = wp.tid()
    r = rep_in[i]
    # Normal equations of the least-squares fit over the edges at the weld
    # group's corners. Every member of the group has this vertex's position
    # and normal (welded, shared), so the basis is computed once.
    p = points_in[i]
    n = normals_in[i]
    e1, e2 = tangent_basis(n)
    lhs = wp.vec3(0.0)
    rhs = wp.vec3(0.0)
    for k in range(offsets_in[r], offsets_in[r + 1]):
        corner = corners_in[k]
        f = corner // 3
        c = corner - 3 * f
        t = triangles_in[f]
        a = t[(c + 1) % 3]
        b = t[(c + 2) % 3]
        lhs_a, rhs_a = _fit_edge(e1, e2, points_in[a] - p, normals_in[a] - n)
        lhs_b, rhs_b = _fit_edge(e1, e2, points_in[b] - p, normals_in[b] - n)
        lhs += lhs_a + lhs_b
        rhs += rhs_a + rhs_b
    xx = lhs[0]
    xy = lhs[1]
    yy = lhs[2]
    # Unknowns (a, b, c) of S = [[a, b], [b, c]]; a tiny ridge keeps the
    # system solvable when the edges do not span the tangent plane.
    ridge = 1.0e-6 * (xx + yy) + 1.0e-30
    system = wp.mat33(xx + ridge, xy, 0.0, xy, xx + yy + ridge, xy, 0.0, xy, yy + ridge)
    shape = wp.vec3(0.0)
    if xx + yy > 0.0:
        shape = wp.inverse(system) * rhs
    shape_out[i] = shape


def weighting_code(weighting: str) -> int:
    if weighting not in WEIGHTINGS:
        raise ValueError(f"weighting = {weighting!r} is invalid: must be one of {', '.join(WEIGHTINGS)}")
    return WEIGHTINGS[weighting]


def geometric_normals(points: wp.array, triangles: wp.array, rep: wp.array, weighting: str = "area", corners: Groups | None = None):
    """Unit vertex normals of the triangle mesh, shared across weld groups.

    ``corners``: :func:`~perlin_warp.adjacency.corner_groups` of
    ``(triangles, rep)`` when the caller keeps it (built here otherwise).
    Returns ``(normals, valid)``: wp.vec3 and int8 arrays of shape (n,) on
    the points' device; ``valid == 0`` marks the fallback ``(0, 0, 1)``.
    """
    device = points.device
    n = points.shape[0]
    corners = corner_groups(triangles, rep) if corners is None else corners
    normals = wp.empty(n, dtype=wp.vec3, device=device)
    valid = wp.empty(n, dtype=wp.int8, device=device)
    inputs = [points, triangles, corners.offsets, corners.items, Rows(rep), weighting_code(weighting)]
    launch_rows(_gather_face_normals, n, inputs, [Rows(normals), Rows(valid)], device)
    return normals, valid


def averaged_normals(vectors: wp.array, rep: wp.array):
    """Given per-vertex normals averaged (unit-weighted) over each weld group, renormalised.

    Returns ``(normals, valid)`` like :func:`geometric_normals`.
    """
    device = vectors.device
    n = vectors.shape[0]
    members = member_groups(rep)
    normals = wp.empty(n, dtype=wp.vec3, device=device)
    valid = wp.empty(n, dtype=wp.int8, device=device)
    inputs = [vectors, members.offsets, members.items, Rows(rep)]
    launch_rows(_gather_vertex_vectors, n, inputs, [Rows(normals), Rows(valid)], device)
    return normals, valid


def shape_operator(points: wp.array, normals: wp.array, triangles: wp.array, rep: wp.array, corners: Groups | None = None) -> wp.array:
    """Per-vertex shape operator ``(a, b, c)`` of the normal field ``normals``.

    ``S = [[a, b], [b, c]]`` in :func:`tangent_basis` of each vertex's normal
    (see the module docstring); shape (n,) wp.vec3, shared across weld groups.
    ``corners`` as in :func:`geometric_normals`.
    """
    device = points.device
    n = points.shape[0]
    corners = corner_groups(triangles, rep) if corners is None else corners
    shape = wp.empty(n, dtype=wp.vec3, device=device)
    inputs = [points, normals, triangles, corners.offsets, corners.items, Rows(rep)]
    launch_rows(_gather_shape_fit, n, inputs, [Rows(shape)], device)
    return shape


def vertex_normals(vertices, faces, *, weighting: str = "area", weld: bool = True, device=None):
    """Geometric vertex normals of a triangle mesh, computed in Warp kernels.

    Parameters
    ----------
    vertices : (n, 3) float array-like, or wp.array of wp.vec3
    faces : (m, 3) int array-like, or wp.array of wp.vec3i (or int32 of shape (m, 3))
    weighting : {"area", "angle"}
        Face normals weighted by face area or by the corner angle.
    weld : bool
        Vertices at the same position share one normal (seam-aware).
    device : str, optional
        Follows wp.array input; else ``cuda:0`` when present, else ``cpu``.

    Returns
    -------
    (n, 3) float32 numpy array, or wp.array of wp.vec3 for wp.array input.
    Vertices without a non-degenerate face get ``(0, 0, 1)``.
    """
    from .meshes import device_triangles, device_vertices
    from .topology import weld_map

    weighting_code(weighting)
    device_in = vertices.device if isinstance(vertices, wp.array) else None
    dev = resolve_device(device, like=vertices)
    points = device_vertices(vertices, dev)
    triangles = device_triangles(faces, points.shape[0], dev)
    rep = weld_map(points) if weld else wp.array(np.arange(points.shape[0], dtype=np.int32), dtype=int, device=dev)
    normals, _ = geometric_normals(points, triangles, rep, weighting)
    return normals if device_in is not None else normals.numpy()
