"""Vertex normals and the shape operator of a triangle mesh, in Warp kernels.

Geometric normals: one pass accumulates face normals into each corner's
weld representative (atomic adds), weighted by face area (the raw cross
product) or by the corner angle; one pass normalises. Coincident vertices
therefore get bit-identical normals.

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

from ._launch import Accumulator, Rows, configure_kernel_module, launch_rows, launch_scatter, resolve_device

configure_kernel_module(__name__)
# Float atomics on CUDA add in any order, so normals would differ in the last
# bits from run to run; Warp's deterministic lowering makes the scatters
# reproducible (the same command twice writes the same file).
wp.set_module_options({"deterministic": wp.DeterministicMode.RUN_TO_RUN})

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


@wp.kernel
def _accumulate_face_normals(
    # inputs
    points_in: wp.array(dtype=wp.vec3),
    triangles_in: wp.array(dtype=wp.vec3i),
    rep_in: wp.array(dtype=int),
    weighting: int,
    # outputs
    sums_out: wp.array(dtype=wp.vec3),
):
    f = wp.tid()
    t = triangles_in[f]
    a = points_in[t[0]]
    b = points_in[t[1]]
    c = points_in[t[2]]
    cross = wp.cross(b - a, c - a)
    if wp.dot(cross, cross) <= _TINY:
        return
    wa = cross
    wb = cross
    wc = cross
    if weighting == ANGLE:
        unit = wp.normalize(cross)
        wa = corner_angle(b - a, c - a) * unit
        wb = corner_angle(c - b, a - b) * unit
        wc = corner_angle(a - c, b - c) * unit
    wp.atomic_add(sums_out, rep_in[t[0]], wa)
    wp.atomic_add(sums_out, rep_in[t[1]], wb)
    wp.atomic_add(sums_out, rep_in[t[2]], wc)


@wp.kernel
def _accumulate_vertex_vectors(
    # inputs
    vectors_in: wp.array(dtype=wp.vec3),
    rep_in: wp.array(dtype=int),
    # outputs
    sums_out: wp.array(dtype=wp.vec3),
):
    i = wp.tid()
    v = vectors_in[i]
    # Unit length first, so every vertex of a weld group counts the same.
    if wp.dot(v, v) > _TINY:
        wp.atomic_add(sums_out, rep_in[i], wp.normalize(v))


@wp.kernel
def _normalize_sums(
    # inputs
    sums_in: wp.array(dtype=wp.vec3),
    rep_in: wp.array(dtype=int),
    # outputs
    normals_out: wp.array(dtype=wp.vec3),
    valid_out: wp.array(dtype=wp.int8),
):
    i = wp.tid()
    s = sums_in[rep_in[i]]
    if wp.dot(s, s) > _TINY:
        normals_out[i] = wp.normalize(s)
        valid_out[i] = wp.int8(1)
    else:
        normals_out[i] = wp.vec3(0.0, 0.0, 1.0)
        valid_out[i] = wp.int8(0)


@wp.func
def _fit_edge(e1: wp.vec3, e2: wp.vec3, e: wp.vec3, dn: wp.vec3):
    """Normal-equation terms of one edge ``e`` with normal change ``dn``, in the basis (e1, e2)."""
    x = wp.dot(e, e1)
    y = wp.dot(e, e2)
    dx = wp.dot(dn, e1)
    dy = wp.dot(dn, e2)
    return wp.vec3(x * x, x * y, y * y), wp.vec3(x * dx, y * dx + x * dy, y * dy)


@wp.kernel
def _accumulate_shape_fit(
    # inputs
    points_in: wp.array(dtype=wp.vec3),
    normals_in: wp.array(dtype=wp.vec3),
    triangles_in: wp.array(dtype=wp.vec3i),
    rep_in: wp.array(dtype=int),
    # outputs
    lhs_out: wp.array(dtype=wp.vec3),
    rhs_out: wp.array(dtype=wp.vec3),
):
    f = wp.tid()
    t = triangles_in[f]
    for corner in range(3):
        v = t[corner]
        a = t[(corner + 1) % 3]
        b = t[(corner + 2) % 3]
        p = points_in[v]
        n = normals_in[v]
        e1, e2 = tangent_basis(n)
        lhs_a, rhs_a = _fit_edge(e1, e2, points_in[a] - p, normals_in[a] - n)
        lhs_b, rhs_b = _fit_edge(e1, e2, points_in[b] - p, normals_in[b] - n)
        r = rep_in[v]
        wp.atomic_add(lhs_out, r, lhs_a + lhs_b)
        wp.atomic_add(rhs_out, r, rhs_a + rhs_b)


@wp.kernel
def _solve_shape_fit(
    # inputs
    lhs_in: wp.array(dtype=wp.vec3),
    rhs_in: wp.array(dtype=wp.vec3),
    rep_in: wp.array(dtype=int),
    # outputs
    shape_out: wp.array(dtype=wp.vec3),
):
    i = wp.tid()
    r = rep_in[i]
    s = lhs_in[r]
    xx = s[0]
    xy = s[1]
    yy = s[2]
    # Unknowns (a, b, c) of S = [[a, b], [b, c]]; a tiny ridge keeps the
    # system solvable when the edges do not span the tangent plane.
    ridge = 1.0e-6 * (xx + yy) + 1.0e-30
    system = wp.mat33(xx + ridge, xy, 0.0, xy, xx + yy + ridge, xy, 0.0, xy, yy + ridge)
    shape = wp.vec3(0.0)
    if xx + yy > 0.0:
        shape = wp.inverse(system) * rhs_in[r]
    shape_out[i] = shape


def weighting_code(weighting: str) -> int:
    if weighting not in WEIGHTINGS:
        raise ValueError(f"weighting = {weighting!r} is invalid: must be one of {', '.join(WEIGHTINGS)}")
    return WEIGHTINGS[weighting]


def geometric_normals(points: wp.array, triangles: wp.array, rep: wp.array, weighting: str = "area"):
    """Unit vertex normals of the triangle mesh, shared across weld groups.

    Returns ``(normals, valid)``: wp.vec3 and int8 arrays of shape (n,) on
    the points' device; ``valid == 0`` marks the fallback ``(0, 0, 1)``.
    """
    device = points.device
    n = points.shape[0]
    sums = wp.zeros(n, dtype=wp.vec3, device=device)
    launch_scatter(
        _accumulate_face_normals,
        triangles.shape[0],
        [points, Rows(triangles), rep, weighting_code(weighting)],
        [Accumulator(sums)],
        device,
    )
    return _normalized(sums, rep)


def averaged_normals(vectors: wp.array, rep: wp.array):
    """Given per-vertex normals averaged (unit-weighted) over each weld group, renormalised.

    Returns ``(normals, valid)`` like :func:`geometric_normals`.
    """
    sums = wp.zeros(vectors.shape[0], dtype=wp.vec3, device=vectors.device)
    launch_scatter(_accumulate_vertex_vectors, vectors.shape[0], [Rows(vectors), Rows(rep)], [Accumulator(sums)], vectors.device)
    return _normalized(sums, rep)


def _normalized(sums: wp.array, rep: wp.array):
    device = sums.device
    n = sums.shape[0]
    normals = wp.empty(n, dtype=wp.vec3, device=device)
    valid = wp.empty(n, dtype=wp.int8, device=device)
    launch_rows(_normalize_sums, n, [sums, Rows(rep)], [Rows(normals), Rows(valid)], device)
    return normals, valid


def shape_operator(points: wp.array, normals: wp.array, triangles: wp.array, rep: wp.array) -> wp.array:
    """Per-vertex shape operator ``(a, b, c)`` of the normal field ``normals``.

    ``S = [[a, b], [b, c]]`` in :func:`tangent_basis` of each vertex's normal
    (see the module docstring); shape (n,) wp.vec3, shared across weld groups.
    """
    device = points.device
    n = points.shape[0]
    lhs = wp.zeros(n, dtype=wp.vec3, device=device)
    rhs = wp.zeros(n, dtype=wp.vec3, device=device)
    launch_scatter(
        _accumulate_shape_fit,
        triangles.shape[0],
        [points, normals, Rows(triangles), rep],
        [Accumulator(lhs), Accumulator(rhs)],
        device,
    )
    shape = wp.empty(n, dtype=wp.vec3, device=device)
    launch_rows(_solve_shape_fit, n, [lhs, rhs, Rows(rep)], [Rows(shape)], device)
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
