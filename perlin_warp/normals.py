"""Vertex normals and the shape operator of a triangle mesh, in Warp kernels.

Geometric normals: each face contributes to its corners' normals, weighted by
its area (the raw cross product) or by the corner angle; the sum over a
vertex's weld group (:mod:`perlin_warp.weld`), normalised, is the normal
of every vertex of the group, so coincident vertices get bit-identical
normals.

Shape operator: the derivative of the unit normal field along the surface,
``dn = S dp`` for tangent ``dp``. Per vertex, ``S`` is a symmetric 2x2 matrix
``[[a, b], [b, c]]`` in the tangent basis :func:`tangent_basis` of the normal,
fitted by least squares to the normal differences along the vertex's edges:
minimise ``sum_edges |S e - dn|^2`` over (a, b, c), with ``e`` and ``dn`` the
edge vector and the normal difference projected on the basis. For a sphere of
radius R with outward normals ``S = I / R``. A vertex whose edges do not span
the plane gets the minimum-norm answer of a slightly regularised system
(curvature 0 along the missing direction).

Summation order, and so the bits
--------------------------------
* CPU: the faces scatter into each group's sum (a CPU launch runs its threads
  one after another), in chunks whose number depends on the face count only
  (:func:`perlin_warp._launch.launch_scatter`): the same bits on any core count.
* CUDA: float atomics would add in a different order on every run, so each
  vertex gathers its group's face corners in a fixed order instead (ascending
  corner index, from :func:`corner_adjacency`, built once per mesh). No
  atomics, no Warp deterministic mode: the same bits on every run. CPU and
  CUDA differ in the last bits (another order of the same sum).

Scale
-----
Every threshold is relative to the mesh: positions enter the kernels divided
by ``scale`` (the bounding-box diagonal), so a mesh scaled by ``s`` gets the
same normals and ``S / s`` without float32 underflow or overflow in squared
areas or lengths (edge lengths too): for a power of two ``s``, the same bits
from 2^-80 to 2^90 units, and to float32 rounding from 1e-30 to 1e30
(tests/test_scale.py; :func:`perlin_warp.prepare` refuses meshes under
1e-30 units across). A face counts as degenerate when
the sine of its angle at its first corner is under 1e-7 (float32 rounding
decides its normal there).

Fallback: a vertex with no non-degenerate face (isolated, or only degenerate
faces), or whose face normals cancel, has no normal; it gets ``(0, 0, 1)``
and is flagged invalid, and callers do not displace it along its normal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from . import _host_parallel, _pool
from .params import check_flag
from ._launch import (Accumulator, Rows, configure_kernel_module, launch, launch_rows, launch_scatter, resolve_device,
                      scatter_total, unused_argument)

configure_kernel_module(__name__)
# The fixed-order gathers (what CUDA runs) live in a module of their own, so that
# the CPU, which scatters, does not compile them, and CUDA does not compile the scatters.
_GATHER_MODULE = f"{__name__}.gather"
configure_kernel_module(_GATHER_MODULE)

ANGLE = wp.constant(1)
WEIGHTINGS = {"area": 0, "angle": 1}

# A face is degenerate when sin^2 of its first corner's angle is at most this (float32 rounding).
_DEGENERATE_SIN2 = wp.constant(1.0e-14)
# A sum of face weights is no direction when its length is under this fraction of the
# weights' total length (the weights cancel up to rounding).
_CANCELLED2 = wp.constant(1.0e-10)
# A face whose edges are all under this (in units of the scale) counts as degenerate.
_TINY_EDGE = wp.constant(1.0e-18)
# Faces with |ab|^2 |ac|^2 at least this (edges over about 1e-6 of the scale), and normal sums with a
# squared length at least this, are measured directly: their squares stay in float32's normal numbers.
_DIRECT_EDGES4 = wp.constant(1.0e-23)
# ... and faces with |ab|^2 |ac|^2 at most this (edges under about 1e9 of the scale): larger ones (faces
# displaced by up to the 1e18 mean edges the range checks allow) square to float32's infinity, which
# made every one of them degenerate.
_DIRECT_EDGES4_MAX = wp.constant(1.0e36)
_DIRECT_SUM2 = wp.constant(1.0e-30)
# ... and at most this: a larger sum (faces displaced a 1e18 mean edges, which the range checks allow)
# squares to float32's infinity, and v / sqrt(inf) gave a zero normal marked valid.
_DIRECT_SUM2_MAX = wp.constant(1.0e36)
# Below this sum of squared edge lengths (in units of the scale) a vertex's shape fit has no edges:
# its inverse would overflow float32.
_TINY_FIT = wp.constant(1.0e-37)
# The fits' ridge, relative to their sums: it keeps them solvable when the edges do not span the plane.
_RIDGE = wp.constant(1.0e-6)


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
def cofactor_times(j: wp.mat33, n: wp.vec3):
    """``cof(J) n``: how a surface normal ``n`` maps under a deformation with Jacobian ``J`` (unnormalised).

    Its columns are ``c1 x c2``, ``c2 x c0``, ``c0 x c1`` for J's columns
    ``c0, c1, c2``: no inverse, defined (zero) where J is singular.
    """
    c0 = wp.vec3(j[0, 0], j[1, 0], j[2, 0])
    c1 = wp.vec3(j[0, 1], j[1, 1], j[2, 1])
    c2 = wp.vec3(j[0, 2], j[1, 2], j[2, 2])
    return n[0] * wp.cross(c1, c2) + n[1] * wp.cross(c2, c0) + n[2] * wp.cross(c0, c1)


@wp.func
def corner_angle(u: wp.vec3, v: wp.vec3):
    """Angle between edge vectors ``u`` and ``v`` (0 if either is zero)."""
    return wp.atan2(wp.length(wp.cross(u, v)), wp.dot(u, v))


@wp.func
def largest_component(u: wp.vec3, v: wp.vec3):
    """The largest ``|component|`` of the two vectors (what edges are divided by before their squares are taken)."""
    return wp.max(wp.max(wp.max(wp.abs(u[0]), wp.abs(u[1])), wp.max(wp.abs(u[2]), wp.abs(v[0]))),
                  wp.max(wp.abs(v[1]), wp.abs(v[2])))


@wp.func
def _terms_of_edges(u: wp.vec3, v: wp.vec3, weighting: int, area_scale: float):
    """:func:`face_corner_terms` from the face's edges ``u``, ``v``; area weights times ``area_scale``."""
    cross = wp.cross(u, v)
    c2 = wp.dot(cross, cross)
    ta = wp.vec4(0.0)
    tb = wp.vec4(0.0)
    tc = wp.vec4(0.0)
    if c2 > _DEGENERATE_SIN2 * wp.dot(u, u) * wp.dot(v, v):
        length = wp.sqrt(c2)
        if weighting == ANGLE:
            unit = cross / length
            w = v - u
            angle_a = corner_angle(u, v)
            angle_b = corner_angle(w, -u)
            angle_c = corner_angle(-v, -w)
            ta = wp.vec4(unit[0] * angle_a, unit[1] * angle_a, unit[2] * angle_a, angle_a)
            tb = wp.vec4(unit[0] * angle_b, unit[1] * angle_b, unit[2] * angle_b, angle_b)
            tc = wp.vec4(unit[0] * angle_c, unit[1] * angle_c, unit[2] * angle_c, angle_c)
        else:
            ta = wp.vec4(cross[0] * area_scale, cross[1] * area_scale, cross[2] * area_scale, length * area_scale)
            tb = ta
            tc = ta
    return ta, tb, tc


@wp.func
def face_corner_terms(a: wp.vec3, b: wp.vec3, c: wp.vec3, weighting: int, inv_scale: float):
    """The face ``(a, b, c)``'s terms of its three corners' normal sums: ``(weight, |weight|)`` each (zero if degenerate).

    Area weighting: the cross product of the edges (twice the area times the
    unit normal), in units of ``1 / inv_scale`` squared; angle weighting: the
    corner angle times the unit normal.

    A face whose edges are under about 1e-6 of the scale is measured on its
    edges divided by their largest component (and its area weight scaled
    back): the degeneracy test and the weight's length square the edges
    twice, which underflowed float32 for edges under 1e-10 of the scale, so
    such faces counted as degenerate and their vertices got no normal (a
    small part beside a large one, or a mesh with one stray vertex far
    away). They hold down to edges of 1e-18 of the scale; smaller faces
    count as degenerate (their area weight would leave float32's normal
    numbers). Faces of edges over about 1e9 of the scale (a displacement
    by a billion sizes) are measured so too: their squares would overflow.
    Other faces take the direct path (the same value as before, to float32
    rounding).
    """
    ab = (b - a) * inv_scale
    ac = (c - a) * inv_scale
    edges4 = wp.dot(ab, ab) * wp.dot(ac, ac)
    if edges4 >= _DIRECT_EDGES4 and edges4 <= _DIRECT_EDGES4_MAX:
        return _terms_of_edges(ab, ac, weighting, 1.0)
    m = largest_component(ab, ac)
    if m > _TINY_EDGE:
        return _terms_of_edges(ab / m, ac / m, weighting, m * m)
    return wp.vec4(0.0), wp.vec4(0.0), wp.vec4(0.0)


@wp.func
def _apart(a: wp.vec3, b: wp.vec3, c: wp.vec3):
    """Whether no two of the three points coincide."""
    return not (a[0] == b[0] and a[1] == b[1] and a[2] == b[2]) and not (b[0] == c[0] and b[1] == c[1] and b[2] == c[2]) \
        and not (c[0] == a[0] and c[1] == a[1] and c[2] == a[2])


@wp.func
def _of_surface(places_in: wp.array(dtype=int), t: wp.vec3i):
    """Whether triangle ``t``'s three corners are at three places (``places_in``: each vertex's, as weld groups).

    Welded, a weld group is one place: ``places_in`` is the weld's
    representatives. With ``weld=False`` two distinct vertices may be at one
    place, and make a face of no surface too: the callers then pass the
    places the weld would give (:func:`perlin_warp.weld.weld_map`).
    """
    return places_in[t[0]] != places_in[t[1]] and places_in[t[1]] != places_in[t[2]] \
        and places_in[t[2]] != places_in[t[0]]


@wp.func
def face_perimeter(a: wp.vec3, b: wp.vec3, c: wp.vec3, inv_scale: float):
    """The face's perimeter in units of the scale (float64), or 0 for a face of two coincident corners.

    Edges in units of the scale: a float32 ``|e|^2`` would overflow above
    1e19 units and underflow below 1e-19. Summed in float64: the default
    feature size follows the mean edge, and it must scale with the mesh to
    the last float32 bits. A face with two corners at one place (``(a, c,
    c)``: padded quads, marching cubes' slivers) adds no surface: its edges,
    a repeat of another face's, would shorten the mean edge (and so the
    anti-aliasing and the default feature size) of the same surface.
    """
    p = wp.float64(0.0)
    if _apart(a, b, c):
        p = (wp.float64(wp.length((b - a) * inv_scale)) + wp.float64(wp.length((c - b) * inv_scale))
             + wp.float64(wp.length((a - c) * inv_scale)))
    return p


@wp.func
def normal_of_sum(s: wp.vec4):
    """``(unit normal, valid)`` from a sum of weights ``(x, y, z)`` and of their lengths ``w``.

    A small sum (tiny faces' area weights) is divided by its largest
    component first: its square would underflow float32; so is a huge one
    (its square would overflow).
    """
    v = wp.vec3(s[0], s[1], s[2])
    d = wp.dot(v, v)
    if d < _DIRECT_SUM2 or d > _DIRECT_SUM2_MAX:
        m = wp.max(wp.max(wp.abs(v[0]), wp.abs(v[1])), wp.abs(v[2]))
        if s[3] > 0.0 and m > 0.0:
            u = v / m  # (not times 1 / m, which overflows for a subnormal m)
            du = wp.dot(u, u)  # in [1, 3]
            r = m / s[3]
            if r * r * du > _CANCELLED2:
                return u / wp.sqrt(du), wp.int8(1)
        return wp.vec3(0.0, 0.0, 1.0), wp.int8(0)
    if s[3] > 0.0 and d > _CANCELLED2 * s[3] * s[3]:
        return v / wp.sqrt(d), wp.int8(1)
    return wp.vec3(0.0, 0.0, 1.0), wp.int8(0)


@wp.func
def weighted_corner(points_in: wp.array(dtype=wp.vec3), triangles_in: wp.array(dtype=wp.vec3i), corner: int,
                    weighting: int, inv_scale: float):
    """Face corner ``corner`` (``3 f + k``)'s term of its vertex's normal sum: ``(weight, |weight|)``.

    What the gathers add per corner (the scatter adds a face's three at once).
    """
    t = triangles_in[corner // 3]
    ta, tb, tc = face_corner_terms(points_in[t[0]], points_in[t[1]], points_in[t[2]], weighting, inv_scale)
    k = corner % 3
    return wp.where(k == 0, ta, wp.where(k == 1, tb, tc))


@wp.kernel
def _scatter_face_normals(
    # inputs
    points_in: wp.array(dtype=wp.vec3),
    triangles_in: wp.array(dtype=wp.vec3i),
    rep_in: wp.array(dtype=int),
    weighting: int,
    inv_scale: float,
    write_edges: int,
    # outputs
    sums_out: wp.array(dtype=wp.vec4),
    edges_out: wp.array(dtype=wp.float64),
):
    f = wp.tid()
    t = triangles_in[f]
    a = points_in[t[0]]
    b = points_in[t[1]]
    c = points_in[t[2]]
    sa, sb, sc = face_corner_terms(a, b, c, weighting, inv_scale)
    wp.atomic_add(sums_out, rep_in[t[0]], sa)
    wp.atomic_add(sums_out, rep_in[t[1]], sb)
    wp.atomic_add(sums_out, rep_in[t[2]], sc)
    if write_edges == 1:
        # The face's edge lengths (for the mean edge length), while its corners are loaded.
        edges_out[f] = face_perimeter(a, b, c, inv_scale)


@wp.kernel
def _normals_of_sums(
    # inputs
    sums_in: wp.array(dtype=wp.vec4),
    parts_in: wp.array2d(dtype=wp.vec4),
    rep_in: wp.array(dtype=int),
    # outputs
    normals_out: wp.array(dtype=wp.vec3),
    valid_out: wp.array(dtype=wp.int8),
):
    i = wp.tid()
    normal, valid = normal_of_sum(scatter_total(sums_in, parts_in, rep_in[i]))
    normals_out[i] = normal
    valid_out[i] = valid


@wp.kernel(module=_GATHER_MODULE)
def _gather_face_normals(
    # inputs
    points_in: wp.array(dtype=wp.vec3),
    triangles_in: wp.array(dtype=wp.vec3i),
    rep_in: wp.array(dtype=int),
    corners_in: wp.array(dtype=int),
    first_in: wp.array(dtype=int),
    end_in: wp.array(dtype=int),
    weighting: int,
    inv_scale: float,
    # outputs
    normals_out: wp.array(dtype=wp.vec3),
    valid_out: wp.array(dtype=wp.int8),
):
    i = wp.tid()
    r = rep_in[i]
    s = wp.vec4(0.0)
    # The group's corners in ascending order: every vertex of the group adds the same terms in the same order.
    for j in range(first_in[r], end_in[r]):
        s += weighted_corner(points_in, triangles_in, corners_in[j], weighting, inv_scale)
    normal, valid = normal_of_sum(s)
    normals_out[i] = normal
    valid_out[i] = valid


@wp.func
def _scaled_direction(v: wp.vec3):
    """``v`` divided by its largest ``|component|`` (zero stays zero), so that its squared length is in [1, 3].

    A given normal of length 1e20 or 1e-25 would overflow or underflow
    float32 when squared, and count as none. Host normals come scaled so
    already (:func:`perlin_warp.surface.float32_directions`: their largest
    component is 1, divided by 1 here); for float32 rows it is the same
    division, so numpy and Warp input give the same bits.
    """
    m = wp.max(wp.max(wp.abs(v[0]), wp.abs(v[1])), wp.abs(v[2]))
    if m > 0.0:
        return v / m
    return v


@wp.kernel
def _scatter_unit_vectors(
    # inputs
    vectors_in: wp.array(dtype=wp.vec3),
    rep_in: wp.array(dtype=int),
    # outputs
    sums_out: wp.array(dtype=wp.vec4),
):
    i = wp.tid()
    v = _scaled_direction(vectors_in[i])
    # Unit length first, so every vertex of a weld group counts the same.
    if wp.dot(v, v) > 0.0:
        u = wp.normalize(v)
        wp.atomic_add(sums_out, rep_in[i], wp.vec4(u[0], u[1], u[2], 1.0))


@wp.kernel(module=_GATHER_MODULE)
def _gather_unit_vectors(
    # inputs
    vectors_in: wp.array(dtype=wp.vec3),
    rep_in: wp.array(dtype=int),
    members_in: wp.array(dtype=int),
    first_in: wp.array(dtype=int),
    end_in: wp.array(dtype=int),
    # outputs
    normals_out: wp.array(dtype=wp.vec3),
    valid_out: wp.array(dtype=wp.int8),
):
    i = wp.tid()
    r = rep_in[i]
    s = wp.vec4(0.0)
    for j in range(first_in[r], end_in[r]):
        v = _scaled_direction(vectors_in[members_in[j]])
        if wp.dot(v, v) > 0.0:
            u = wp.normalize(v)
            s += wp.vec4(u[0], u[1], u[2], 1.0)
    normal, valid = normal_of_sum(s)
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


@wp.func
def _corner_terms(p: wp.vec3, n: wp.vec3, pa: wp.vec3, na: wp.vec3, pb: wp.vec3, nb: wp.vec3, inv_scale: float):
    """Fit terms of a corner at ``p`` (normal ``n``) whose edges go to ``pa`` and ``pb`` (normals ``na``, ``nb``).

    ``(lhs, rhs)``: the two edges' :func:`_fit_edge` terms summed, with the
    edges in units of the scale.
    """
    e1, e2 = tangent_basis(n)
    lhs_a, rhs_a = _fit_edge(e1, e2, (pa - p) * inv_scale, na - n)
    lhs_b, rhs_b = _fit_edge(e1, e2, (pb - p) * inv_scale, nb - n)
    return lhs_a + lhs_b, rhs_a + rhs_b


@wp.func
def _corner_fit(
    points_in: wp.array(dtype=wp.vec3),
    normals_in: wp.array(dtype=wp.vec3),
    t: wp.vec3i,
    corner: int,
    inv_scale: float,
):
    """Fit terms of the two edges leaving corner ``corner`` of triangle ``t`` (:func:`_corner_terms`).

    The callers leave out faces of two corners at one place (one vertex
    twice, two welded ones, or with ``weld=False`` two distinct vertices
    there: :func:`_of_surface`): ``(a, c, c)`` would count the edge ``a c``
    twice more at both its ends.
    """
    v = t[corner]
    a = t[(corner + 1) % 3]
    b = t[(corner + 2) % 3]
    return _corner_terms(points_in[v], normals_in[v], points_in[a], normals_in[a], points_in[b], normals_in[b],
                         inv_scale)


@wp.func
def _scaled_sums(s: wp.vec3):
    """``(w, xx, xy, yy)``: a fit's sums ``s = (xx, xy, yy)`` times ``w = 1 / (xx + yy)``, the ridge on the diagonal.

    Of order 1 whatever the edge lengths (``xx + yy`` over ``_TINY_FIT``), so
    that a determinant of them neither underflows nor overflows float32.
    """
    w = 1.0 / (s[0] + s[2])
    return w, s[0] * w + _RIDGE, s[1] * w, s[2] * w + _RIDGE


@wp.func
def _solve_fit(s: wp.vec3, rhs: wp.vec3, inv_scale: float):
    """``(a, b, c)`` of ``S`` from the summed normal equations (in world units: times ``inv_scale``).

    The normal equations of the unknowns ``(a, b, c)`` are tridiagonal,
    ``[[xx, xy, 0], [xy, xx + yy, xy], [0, xy, yy]]`` plus a tiny ridge (it
    keeps them solvable when the edges do not span the tangent plane). They
    are divided by ``xx + yy`` first and solved in closed form: their
    determinant is then at least 7.5e-7 whatever the edge lengths (a
    determinant of the raw sums is of their cube, which underflowed float32
    and gave NaN for edges under about 1e-7 of the scale). Edges under about
    1e-19 of the scale count as none (no curvature).
    """
    shape = wp.vec3(0.0)
    if s[0] + s[2] > _TINY_FIT:
        w, xx, xy, yy = _scaled_sums(s)
        mid = 1.0 + _RIDGE  # (xx + yy) w + ridge
        r = rhs * w
        det = xx * (mid * yy - xy * xy) - xy * xy * yy
        b = (xx * yy * r[1] - xy * (yy * r[0] + xx * r[2])) / det
        shape = wp.vec3((r[0] - xy * b) / xx, b, (r[2] - xy * b) / yy) * inv_scale
    return shape


# The CPU scatter of the shape fit takes its faces in blocks of this many per thread. Above Warp's
# loop unrolling limit (16) on purpose: a loop Warp unrolls is one that clang no longer vectorises.
_FIT_BLOCK = wp.constant(24)
# A vertex's fit sums in one vector, ``(xx, xy, yy)`` then the right-hand side: one cache line a corner, not two.
FitSums = wp.types.vector(length=6, dtype=wp.float32)
# A block's 18 floats a face (its three corners' position and normal; or their fit terms), a column per face.
_FitBlock = wp.types.matrix(shape=(18, _FIT_BLOCK), dtype=wp.float32)


@wp.kernel
def _scatter_shape_fit(
    # inputs
    points_in: wp.array(dtype=wp.vec3),
    normals_in: wp.array(dtype=wp.vec3),
    triangles_in: wp.array(dtype=wp.vec3i),
    rep_in: wp.array(dtype=int),
    places_in: wp.array(dtype=int),
    inv_scale: float,
    # outputs
    sums_out: wp.array(dtype=FitSums),
):
    """Thread ``g`` adds the fit terms of faces ``[g B, g B + B)`` (``B = _FIT_BLOCK``) into their vertices' sums.

    Launched over ``ceil(faces / B)`` threads. Three loops, so that the
    arithmetic, most of the cost, runs on SIMD lanes: a CPU launch runs its
    threads one after another as scalar code, while clang vectorises a loop
    whose iterations only touch local arrays. The faces' corners are loaded
    into a block (columns of faces), the block's terms computed, then added
    to the sums face by face, in the faces' order: the order of the sums is
    the one-face-a-thread order, so the bits depend on the face count only,
    as every scatter's.
    """
    g = wp.tid()
    n = triangles_in.shape[0]
    corners = _FitBlock()
    for k in range(_FIT_BLOCK):
        t = triangles_in[wp.min(g * _FIT_BLOCK + k, n - 1)]  # (a block's tail: the last face again, not added)
        for c in range(3):
            p = points_in[t[c]]
            q = normals_in[t[c]]
            for j in range(3):
                corners[6 * c + j, k] = p[j]
                corners[6 * c + 3 + j, k] = q[j]
    terms = _FitBlock()
    for k in range(_FIT_BLOCK):
        # (Each value read and written by its own index: a helper taking the block would copy it.)
        p0 = wp.vec3(corners[0, k], corners[1, k], corners[2, k])
        n0 = wp.vec3(corners[3, k], corners[4, k], corners[5, k])
        p1 = wp.vec3(corners[6, k], corners[7, k], corners[8, k])
        n1 = wp.vec3(corners[9, k], corners[10, k], corners[11, k])
        p2 = wp.vec3(corners[12, k], corners[13, k], corners[14, k])
        n2 = wp.vec3(corners[15, k], corners[16, k], corners[17, k])
        lhs0, rhs0 = _corner_terms(p0, n0, p1, n1, p2, n2, inv_scale)
        lhs1, rhs1 = _corner_terms(p1, n1, p2, n2, p0, n0, inv_scale)
        lhs2, rhs2 = _corner_terms(p2, n2, p0, n0, p1, n1, inv_scale)
        for j in range(3):
            terms[j, k] = lhs0[j]
            terms[3 + j, k] = rhs0[j]
            terms[6 + j, k] = lhs1[j]
            terms[9 + j, k] = rhs1[j]
            terms[12 + j, k] = lhs2[j]
            terms[15 + j, k] = rhs2[j]
    for k in range(_FIT_BLOCK):
        f = g * _FIT_BLOCK + k
        if f < n:
            t = triangles_in[f]
            if _of_surface(places_in, t):
                for c in range(3):
                    r = 6 * c
                    wp.atomic_add(sums_out, rep_in[t[c]], FitSums(terms[r, k], terms[r + 1, k], terms[r + 2, k],
                                                                  terms[r + 3, k], terms[r + 4, k], terms[r + 5, k]))


@wp.kernel
def _solve_scattered_fit(
    # inputs
    sums_in: wp.array(dtype=FitSums),
    parts_in: wp.array2d(dtype=FitSums),
    rep_in: wp.array(dtype=int),
    inv_scale: float,
    # outputs
    shape_out: wp.array(dtype=wp.vec3),
):
    i = wp.tid()
    s = scatter_total(sums_in, parts_in, rep_in[i])
    shape_out[i] = _solve_fit(wp.vec3(s[0], s[1], s[2]), wp.vec3(s[3], s[4], s[5]), inv_scale)


@wp.kernel(module=_GATHER_MODULE)
def _gather_shape_fit(
    # inputs
    points_in: wp.array(dtype=wp.vec3),
    normals_in: wp.array(dtype=wp.vec3),
    triangles_in: wp.array(dtype=wp.vec3i),
    rep_in: wp.array(dtype=int),
    places_in: wp.array(dtype=int),
    corners_in: wp.array(dtype=int),
    first_in: wp.array(dtype=int),
    end_in: wp.array(dtype=int),
    inv_scale: float,
    # outputs
    shape_out: wp.array(dtype=wp.vec3),
):
    i = wp.tid()
    r = rep_in[i]
    lhs = wp.vec3(0.0)
    rhs = wp.vec3(0.0)
    for j in range(first_in[r], end_in[r]):
        corner = corners_in[j]
        t = triangles_in[corner // 3]
        if _of_surface(places_in, t):
            l, h = _corner_fit(points_in, normals_in, t, corner % 3, inv_scale)
            lhs += l
            rhs += h
    shape_out[i] = _solve_fit(lhs, rhs, inv_scale)


@wp.kernel
def _scatter_values(
    # inputs
    values_in: wp.array(dtype=float),
    rep_in: wp.array(dtype=int),
    # outputs
    sums_out: wp.array(dtype=wp.vec4),
):
    i = wp.tid()
    wp.atomic_add(sums_out, rep_in[i], wp.vec4(values_in[i], 0.0, 0.0, 1.0))


@wp.kernel
def _means_of_sums(
    # inputs
    sums_in: wp.array(dtype=wp.vec4),
    parts_in: wp.array2d(dtype=wp.vec4),
    rep_in: wp.array(dtype=int),
    # outputs
    means_out: wp.array(dtype=float),
):
    i = wp.tid()
    s = scatter_total(sums_in, parts_in, rep_in[i])
    means_out[i] = s[0] / s[3]


@wp.kernel(module=_GATHER_MODULE)
def _gather_values(
    # inputs
    values_in: wp.array(dtype=float),
    rep_in: wp.array(dtype=int),
    members_in: wp.array(dtype=int),
    first_in: wp.array(dtype=int),
    end_in: wp.array(dtype=int),
    # outputs
    means_out: wp.array(dtype=float),
):
    i = wp.tid()
    r = rep_in[i]
    total = float(0.0)
    for j in range(first_in[r], end_in[r]):
        total += values_in[members_in[j]]
    means_out[i] = total / float(end_in[r] - first_in[r])


@wp.func
def _corner_value_fit(
    points_in: wp.array(dtype=wp.vec3),
    normals_in: wp.array(dtype=wp.vec3),
    values_in: wp.array(dtype=float),
    t: wp.vec3i,
    corner: int,
    inv_scale: float,
):
    """Least-squares terms for the surface gradient of ``values`` from the two edges leaving a corner.

    The callers leave out faces of two corners at one place, as for :func:`_corner_fit`.
    """
    v = t[corner]
    a = t[(corner + 1) % 3]
    b = t[(corner + 2) % 3]
    p = points_in[v]
    e1, e2 = tangent_basis(normals_in[v])
    ea = (points_in[a] - p) * inv_scale
    eb = (points_in[b] - p) * inv_scale
    xa = wp.dot(ea, e1)
    ya = wp.dot(ea, e2)
    xb = wp.dot(eb, e1)
    yb = wp.dot(eb, e2)
    da = values_in[a] - values_in[v]
    db = values_in[b] - values_in[v]
    lhs = wp.vec3(xa * xa + xb * xb, xa * ya + xb * yb, ya * ya + yb * yb)
    return lhs, wp.vec3(xa * da + xb * db, ya * da + yb * db, 0.0)


@wp.func
def _solve_value_fit(s: wp.vec3, rhs: wp.vec3, n: wp.vec3, inv_scale: float):
    """The tangent vector ``gx e1 + gy e2`` (world units) solving the 2x2 normal equations (slightly regularised).

    Divided by ``xx + yy`` first, as :func:`_solve_fit` is: the determinant
    of the raw sums is of their square and underflowed float32 for edges
    under about 1e-10 of the scale.
    """
    gradient = wp.vec3(0.0)
    if s[0] + s[2] > _TINY_FIT:
        w, a, b, c = _scaled_sums(s)
        det = a * c - b * b
        if det > 0.0:
            e1, e2 = tangent_basis(n)
            gx = (c * rhs[0] - b * rhs[1]) * w / det
            gy = (a * rhs[1] - b * rhs[0]) * w / det
            gradient = (gx * e1 + gy * e2) * inv_scale
    return gradient


@wp.kernel
def _scatter_value_fit(
    # inputs
    points_in: wp.array(dtype=wp.vec3),
    normals_in: wp.array(dtype=wp.vec3),
    values_in: wp.array(dtype=float),
    triangles_in: wp.array(dtype=wp.vec3i),
    rep_in: wp.array(dtype=int),
    places_in: wp.array(dtype=int),
    inv_scale: float,
    # outputs
    lhs_out: wp.array(dtype=wp.vec3),
    rhs_out: wp.array(dtype=wp.vec3),
):
    f = wp.tid()
    t = triangles_in[f]
    r = wp.vec3i(rep_in[t[0]], rep_in[t[1]], rep_in[t[2]])
    if _of_surface(places_in, t):
        for corner in range(3):
            lhs, rhs = _corner_value_fit(points_in, normals_in, values_in, t, corner, inv_scale)
            wp.atomic_add(lhs_out, r[corner], lhs)
            wp.atomic_add(rhs_out, r[corner], rhs)


@wp.kernel
def _solve_scattered_value_fit(
    # inputs
    lhs_in: wp.array(dtype=wp.vec3),
    lhs_parts_in: wp.array2d(dtype=wp.vec3),
    rhs_in: wp.array(dtype=wp.vec3),
    rhs_parts_in: wp.array2d(dtype=wp.vec3),
    normals_in: wp.array(dtype=wp.vec3),
    rep_in: wp.array(dtype=int),
    inv_scale: float,
    # outputs
    gradient_out: wp.array(dtype=wp.vec3),
):
    i = wp.tid()
    r = rep_in[i]
    gradient_out[i] = _solve_value_fit(scatter_total(lhs_in, lhs_parts_in, r), scatter_total(rhs_in, rhs_parts_in, r),
                                       normals_in[i], inv_scale)


@wp.kernel(module=_GATHER_MODULE)
def _gather_value_fit(
    # inputs
    points_in: wp.array(dtype=wp.vec3),
    normals_in: wp.array(dtype=wp.vec3),
    values_in: wp.array(dtype=float),
    triangles_in: wp.array(dtype=wp.vec3i),
    rep_in: wp.array(dtype=int),
    places_in: wp.array(dtype=int),
    corners_in: wp.array(dtype=int),
    first_in: wp.array(dtype=int),
    end_in: wp.array(dtype=int),
    inv_scale: float,
    # outputs
    gradient_out: wp.array(dtype=wp.vec3),
):
    i = wp.tid()
    r = rep_in[i]
    lhs = wp.vec3(0.0)
    rhs = wp.vec3(0.0)
    for j in range(first_in[r], end_in[r]):
        corner = corners_in[j]
        t = triangles_in[corner // 3]
        if _of_surface(places_in, t):
            l, h = _corner_value_fit(points_in, normals_in, values_in, t, corner % 3, inv_scale)
            lhs += l
            rhs += h
    gradient_out[i] = _solve_value_fit(lhs, rhs, normals_in[i], inv_scale)


@wp.kernel(module=_GATHER_MODULE)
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
    for k in range(3):
        keys_out[3 * f + k] = rep_in[t[k]]
        corners_out[3 * f + k] = 3 * f + k


@wp.kernel(module=_GATHER_MODULE)
def _vertex_keys(
    # inputs
    rep_in: wp.array(dtype=int),
    # outputs
    keys_out: wp.array(dtype=int),
    members_out: wp.array(dtype=int),
):
    i = wp.tid()
    keys_out[i] = rep_in[i]
    members_out[i] = i


@wp.kernel(module=_GATHER_MODULE)
def _group_bounds(
    # inputs
    keys_in: wp.array(dtype=int),
    count: int,
    # outputs
    first_out: wp.array(dtype=int),
    end_out: wp.array(dtype=int),
):
    j = wp.tid()
    key = keys_in[j]
    starts = True
    if j > 0:
        starts = keys_in[j - 1] != key
    ends = True
    if j < count - 1:
        ends = keys_in[j + 1] != key
    if starts:
        first_out[key] = j
    if ends:
        end_out[key] = j + 1


@dataclass
class Groups:
    """Members of each weld group in a fixed order, for gathering on CUDA (CSR by representative).

    ``items[first[r]:end[r]]`` are the members of the group whose
    representative is ``r`` (face corners ``3 f + k``, or vertices), in
    ascending order; ``first == end == 0`` for indices that are no representative.
    """

    items: wp.array
    first: wp.array
    end: wp.array


def _groups(keys_kernel, count: int, inputs: list, n_vertices: int, device) -> Groups:
    keys = _pool.empty(2 * count, dtype=int, device=device)
    items = _pool.empty(2 * count, dtype=int, device=device)
    first = _pool.zeros(n_vertices, dtype=int, device=device)
    end = _pool.zeros(n_vertices, dtype=int, device=device)
    if count == 0:
        return Groups(wp.empty(0, dtype=int, device=device), first, end)
    dim = inputs[0].shape[0]
    launch(keys_kernel, dim, inputs, [keys, items], device)
    # Stable: equal keys keep the ascending item order they were written in.
    bits = max(1, int(n_vertices - 1).bit_length())
    wp.utils.radix_sort_pairs(keys, items, count, 0, bits)
    launch(_group_bounds, count, [keys, count], [first, end], device)
    return Groups(wp.clone(items[:count]), first, end)


def corner_adjacency(triangles: wp.array, rep: wp.array) -> Groups:
    """The face corners of each weld group, ascending (CUDA's fixed-order gathers)."""
    return _groups(_corner_keys, 3 * triangles.shape[0], [triangles, rep], rep.shape[0], rep.device)


def weld_members(rep: wp.array) -> Groups:
    """The vertices of each weld group, ascending."""
    return _groups(_vertex_keys, rep.shape[0], [rep], rep.shape[0], rep.device)


def weighting_code(weighting: str) -> int:
    if not isinstance(weighting, str) or weighting not in WEIGHTINGS:  # (a list is unhashable: no TypeError)
        raise ValueError(f"weighting = {weighting!r} is invalid: must be one of {', '.join(WEIGHTINGS)}")
    return WEIGHTINGS[weighting]


def box_diagonal(lo, hi) -> float:
    """Length of the diagonal of the box from ``lo`` to ``hi`` (3-vectors, in float64; NaN and inf propagate).

    ``np.linalg.norm`` squares the extents: under about 1e-154 they underflow
    to 0, and a mesh of 1e-200 units read as one of no size at all. Scaled by
    the largest extent first, any finite box gets its length.
    """
    extent = np.abs(np.asarray(hi, dtype=np.float64) - np.asarray(lo, dtype=np.float64))
    largest = float(np.max(extent)) if extent.size else 0.0
    if not (0.0 < largest < np.inf):
        return largest
    return largest * float(np.linalg.norm(extent / largest))


def inverse_scale(diagonal: float) -> float:
    """``1 / diagonal``, the factor positions are divided by in the kernels (1 for a mesh of no size)."""
    return 1.0 / diagonal if np.isfinite(diagonal) and diagonal > 0 else 1.0


def geometric_normals(points: wp.array, triangles: wp.array, rep: wp.array, weighting: str = "area", *,
                      inv_scale: float = 1.0, adjacency: Groups | None = None, edge_sums: wp.array | None = None):
    """Unit vertex normals of the triangle mesh, shared across weld groups.

    ``inv_scale``: :func:`inverse_scale` of the mesh's diagonal. ``adjacency``
    (:func:`corner_adjacency`) selects the fixed-order gather (CUDA); None
    scatters (the CPU). Returns ``(normals, valid)``: wp.vec3 and int8
    arrays of shape (n,) on the points' device; ``valid == 0`` marks the
    fallback ``(0, 0, 1)``. ``edge_sums`` (float64, one per triangle; the
    scatter only): also filled with each triangle's perimeter, in units of
    ``1 / inv_scale``.
    """
    device = points.device
    n = points.shape[0]
    normals = _pool.empty(n, dtype=wp.vec3, device=device)
    valid = _pool.empty(n, dtype=wp.int8, device=device)
    code = weighting_code(weighting)
    if adjacency is not None:
        inputs = [points, triangles, rep, adjacency.items, adjacency.first, adjacency.end, code, float(inv_scale)]
        launch(_gather_face_normals, n, inputs, [normals, valid], device)
        return normals, valid
    sums = _pool.empty(n, dtype=wp.vec4, device=device)
    edges = Rows(edge_sums) if edge_sums is not None else unused_argument(wp.float64, device)
    (parts,) = launch_scatter(_scatter_face_normals, triangles.shape[0],
                              [points, Rows(triangles), rep, code, float(inv_scale), int(edge_sums is not None)],
                              [Accumulator(sums), edges], device, add_parts=False)
    launch_rows(_normals_of_sums, n, [sums, parts, Rows(rep)], [Rows(normals), Rows(valid)], device)
    return normals, valid


def averaged_normals(vectors: wp.array, rep: wp.array, members: Groups | None = None):
    """Given per-vertex normals averaged (unit-weighted) over each weld group, renormalised.

    ``members`` (:func:`weld_members`) selects the fixed-order gather (CUDA).
    Returns ``(normals, valid)`` like :func:`geometric_normals`.
    """
    device = vectors.device
    n = vectors.shape[0]
    normals = _pool.empty(n, dtype=wp.vec3, device=device)
    valid = _pool.empty(n, dtype=wp.int8, device=device)
    if members is not None:
        inputs = [vectors, rep, members.items, members.first, members.end]
        launch(_gather_unit_vectors, n, inputs, [normals, valid], device)
        return normals, valid
    sums = _pool.empty(n, dtype=wp.vec4, device=device)
    (parts,) = launch_scatter(_scatter_unit_vectors, n, [Rows(vectors), Rows(rep)], [Accumulator(sums)], device,
                              add_parts=False)
    launch_rows(_normals_of_sums, n, [sums, parts, Rows(rep)], [Rows(normals), Rows(valid)], device)
    return normals, valid


def shape_operator(points: wp.array, normals: wp.array, triangles: wp.array, rep: wp.array, *,
                   inv_scale: float = 1.0, adjacency: Groups | None = None, places: wp.array | None = None
                   ) -> wp.array:
    """Per-vertex shape operator ``(a, b, c)`` of the normal field ``normals``.

    ``S = [[a, b], [b, c]]`` in :func:`tangent_basis` of each vertex's normal
    (see the module docstring), in world units (1 / length); shape (n,)
    wp.vec3, shared across weld groups. ``inv_scale`` and ``adjacency`` as
    in :func:`geometric_normals`. ``places``: each vertex's place, as a weld's
    representative (default ``rep``; for a mesh not welded, the weld's map:
    faces of two corners at one place are left out of the fit).
    """
    device = points.device
    n = points.shape[0]
    shape = _pool.empty(n, dtype=wp.vec3, device=device)
    if adjacency is not None:
        inputs = [points, normals, triangles, rep, rep if places is None else places, adjacency.items, adjacency.first,
                  adjacency.end, float(inv_scale)]
        launch(_gather_shape_fit, n, inputs, [shape], device)
        return shape
    sums = _pool.empty(n, dtype=FitSums, device=device)
    (parts,) = launch_scatter(_scatter_shape_fit, triangles.shape[0],
                              [points, normals, Rows(triangles), rep, rep if places is None else places,
                               float(inv_scale)],
                              [Accumulator(sums)], device, add_parts=False, items_per_thread=_FIT_BLOCK)
    launch_rows(_solve_scattered_fit, n, [sums, parts, Rows(rep), float(inv_scale)], [Rows(shape)], device)
    return shape


def group_means(values: wp.array, rep: wp.array, members: Groups | None = None) -> wp.array:
    """Per-vertex float ``values`` replaced by their mean over each weld group (``members``: CUDA's gather)."""
    device = values.device
    n = values.shape[0]
    means = _pool.empty(n, dtype=float, device=device)
    if members is not None:
        launch(_gather_values, n, [values, rep, members.items, members.first, members.end], [means], device)
        return means
    sums = _pool.empty(n, dtype=wp.vec4, device=device)
    (parts,) = launch_scatter(_scatter_values, n, [Rows(values), Rows(rep)], [Accumulator(sums)], device, add_parts=False)
    launch_rows(_means_of_sums, n, [sums, parts, Rows(rep)], [Rows(means)], device)
    return means


def surface_gradient(points: wp.array, normals: wp.array, triangles: wp.array, rep: wp.array, values: wp.array, *,
                     inv_scale: float = 1.0, adjacency: Groups | None = None, places: wp.array | None = None
                     ) -> wp.array:
    """The surface gradient of per-vertex ``values`` (linear over each face), per vertex.

    A tangent vector (wp.vec3, world units: value per length) fitted by least
    squares to the value differences along the edges of each weld group,
    in the tangent plane of ``normals``; exact for values linear in the
    position on a flat patch. ``values`` should agree across each weld group
    (:func:`group_means`). ``inv_scale`` and ``adjacency`` as in
    :func:`geometric_normals`, ``places`` as in :func:`shape_operator`.
    """
    device = points.device
    n = points.shape[0]
    gradient = _pool.empty(n, dtype=wp.vec3, device=device)
    if adjacency is not None:
        inputs = [points, normals, values, triangles, rep, rep if places is None else places, adjacency.items,
                  adjacency.first, adjacency.end, float(inv_scale)]
        launch(_gather_value_fit, n, inputs, [gradient], device)
        return gradient
    lhs = _pool.empty(n, dtype=wp.vec3, device=device)
    rhs = _pool.empty(n, dtype=wp.vec3, device=device)
    lhs_parts, rhs_parts = launch_scatter(_scatter_value_fit, triangles.shape[0],
                                          [points, normals, values, Rows(triangles), rep,
                                           rep if places is None else places, float(inv_scale)],
                                          [Accumulator(lhs), Accumulator(rhs)], device, add_parts=False)
    launch_rows(_solve_scattered_value_fit, n, [lhs, lhs_parts, rhs, rhs_parts, Rows(normals), Rows(rep), float(inv_scale)],
                [Rows(gradient)], device)
    return gradient


def unit_sized(vertices, with_bounds: bool = False):
    """Host vertices scaled by a power of two to about unit size in float64, and centred when the box
    does not hold the origin (normals do not change), before float32.

    So a mesh of 1e39 or 1e-45 units, or one far from the origin, gets its
    normals rather than float32's overflow, underflow or rounding. The scale
    is exact; a mesh around the origin is not moved (float32 is most precise
    there). Anything else (bad shapes, NaN) is returned as it came, for the
    vertex checks to name. ``with_bounds``: ``(vertices, (lo, hi))``, the
    per-axis bounds of what is returned (float64; None when returned as it
    came), from the one pass that measured them.
    """
    try:
        v = np.asarray(vertices, dtype=np.float64)
    except (TypeError, ValueError):
        return (vertices, None) if with_bounds else vertices
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
        return (vertices, None) if with_bounds else vertices
    lo, hi = _host_parallel.column_extremes(v)  # (a NaN or an infinity makes its axis's extremes non-finite)
    size = float(np.max(hi - lo))
    if not (np.isfinite(lo).all() and np.isfinite(hi).all() and 0.0 < size < np.inf):
        return (vertices, None) if with_bounds else vertices
    if not ((lo <= 0.0) & (hi >= 0.0)).all():
        centre = 0.5 * (lo + hi)
        v, lo, hi = v - centre, lo - centre, hi - centre  # (rounding is monotonic: still the extremes)
    exponent = -int(np.round(np.log2(size)))
    sized = np.ldexp(v, exponent)
    return (sized, (np.ldexp(lo, exponent), np.ldexp(hi, exponent))) if with_bounds else sized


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
    Vertices without a non-degenerate face get ``(0, 0, 1)``. Scale-free: a
    mesh scaled by any factor gets the same normals (host vertices are
    scaled by a power of two in float64 first, and centred when their box
    does not hold the origin, so meshes past float32's range or far from the
    origin work; within a mesh, float32's rounding at the largest coordinate
    still limits the smallest feature; wp.array vertices are used as they are).
    """
    from ._checks import check_device_mesh
    from .meshes import _face_array, _host_vertices, device_triangles, device_vertices
    from .surface import device_diagonal
    from .weld import weld_map

    weighting_code(weighting)
    check_flag("weld", weld)
    device_in = vertices.device if isinstance(vertices, wp.array) else None
    dev = resolve_device(device, like=vertices)
    if device_in is None:
        vertices = unit_sized(_host_vertices(vertices))  # (checked before the scaling converts bools and the like)
    points = device_vertices(vertices, dev, checked=device_in is None)
    if not isinstance(faces, wp.array):
        faces = _face_array(faces, "faces must be an integer array of shape (m, 3)")
    if (faces.shape[0] if isinstance(faces, wp.array) else faces.size) == 0:
        up = np.tile(np.float32([0.0, 0.0, 1.0]), (points.shape[0], 1))  # no face: every vertex, as documented
        return wp.array(up, dtype=wp.vec3, device=dev) if device_in is not None else up
    triangles = device_triangles(faces, points.shape[0], dev)
    if isinstance(faces, wp.array) or device_in is not None:
        check_device_mesh(points, triangles)  # (host faces are checked on the host; a bad index would crash)
    rep = weld_map(points) if weld else wp.array(np.arange(points.shape[0], dtype=np.int32), dtype=int, device=dev)
    adjacency = corner_adjacency(triangles, rep) if dev.is_cuda else None
    normals, _ = geometric_normals(points, triangles, rep, weighting, inv_scale=inverse_scale(device_diagonal(points)),
                                   adjacency=adjacency)
    return normals if device_in is not None else normals.numpy()
