"""Polygons as triangles: faces stored in CSR form, triangulated in Warp CPU kernels.

A fan from a polygon's first corner inverts a triangle when the polygon is
concave there (a dart-shaped quad listed from a corner beside its reflex
one): that triangle's normal points the other way, and so does the normal
of a vertex it alone holds. So each polygon is fanned from the first corner
whose fan keeps every triangle facing the polygon's own normal (its Newell
normal); a convex polygon keeps its first corner, so its triangles are the
plain fan's. A polygon that no fan triangulates so (not star-shaped from any
corner: a U or an M, common in CAD n-gons) is ear-clipped instead, up to
:data:`EAR_CLIP_CORNERS` corners (16384: about 1.3 s for the largest on
one core); a larger one keeps the fan from its first corner, whose
triangles then overlap and face both ways (a :class:`PolygonWarning` says
how many; its fan's start is looked for among its first 1024 corners). A
polygon with no ear left (self-intersecting, or degenerate in float32) has
its remaining corners clipped in order, and so does one whose clipping
takes over ``4 k^2`` corner tests (a simple polygon takes about ``k^2 / 2``;
a self-intersecting one could take ``k^3``). A corner repeated next to
itself is clipped away as a triangle of no area. Every test reads the
corners relative to the polygon's first one (divided by its size where it
is under about 1e-7 or over 1e7 across), so that the triangulation does not
depend on the polygon's size or place.

Both kernels write the triangles themselves: a numpy fan took 50-100 ms for
1M quads, its starts' kernel 35-40 more (benchmarks/RESULTS.md).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ._launch import ROW_OFFSET, configure_kernel_module, init_quietly, launch_rows
from ._warn import warn

configure_kernel_module(__name__)

# The largest polygon that is ear-clipped when no fan fits it.
EAR_CLIP_CORNERS = 16384
# A fan's start is looked for among a polygon's first this many corners (k tests each).
FAN_START_CORNERS = 1024
# How a polygon was triangulated: the fan from its first corner, from another corner, or ear-clipped.
_FIRST_FAN = wp.constant(wp.int8(0))
_OTHER_FAN = wp.constant(wp.int8(1))
_EAR_CLIPPED = wp.constant(wp.int8(2))
_UNFITTED_FAN = wp.constant(wp.int8(3))  # (over EAR_CLIP_CORNERS, no fan fits: the first corner's all the same)
# Corner tests an ear clipping may take, per squared corner count (a simple polygon takes about 0.5).
_EAR_TESTS_PER_CORNER2 = wp.constant(4)


class PolygonWarning(UserWarning):
    """Polygons too large to ear-clip that no fan fits: their triangles overlap, some face the other way."""


@wp.func
def _frame(points_in: wp.array(dtype=wp.vec3), corners_in: wp.array(dtype=wp.int32), lo: int, k: int):
    """``(origin, inverse size)`` of a polygon: its first corner, and 1 / the largest coordinate offset from it.

    In these local units the signs of the tests' products neither underflow
    nor overflow float32 whatever the polygon's size (1 when it has none, or
    an offset is not finite).
    """
    origin = points_in[corners_in[lo]]
    size = float(0.0)
    for i in range(1, k):
        d = points_in[corners_in[lo + i]] - origin
        size = wp.max(size, wp.max(wp.abs(d[0]), wp.max(wp.abs(d[1]), wp.abs(d[2]))))
    inverse = float(1.0)
    if size > 0.0 and size <= 3.4e38:
        inverse = 1.0 / size
    return origin, inverse


@wp.func
def _corner_point(points_in: wp.array(dtype=wp.vec3), corners_in: wp.array(dtype=wp.int32), lo: int, i: int,
                  origin: wp.vec3, inverse: float):
    """Corner ``i`` in the polygon's local units (:func:`_frame`)."""
    return (points_in[corners_in[lo + i]] - origin) * inverse


@wp.func
def _vector_area(points_in: wp.array(dtype=wp.vec3), corners_in: wp.array(dtype=wp.int32), lo: int, k: int,
                 origin: wp.vec3, inverse: float):
    """Twice the polygon's vector area (its Newell normal), in local units."""
    normal = wp.vec3(0.0)
    for i in range(1, k - 1):
        normal += wp.cross(_corner_point(points_in, corners_in, lo, i, origin, inverse),
                           _corner_point(points_in, corners_in, lo, i + 1, origin, inverse))
    return normal


@wp.func
def _local_frame(points_in: wp.array(dtype=wp.vec3), corners_in: wp.array(dtype=wp.int32), lo: int, k: int):
    """``(origin, inverse size, unit normal)`` the tests read the polygon in (the normal zero if it has none).

    World units divided by nothing (``inverse`` 1) where its vector area's
    square is a normal float32 of modest size (polygons from about 1e-7 to
    1e7 across: the signs of the tests' products are exact there); else
    the size of :func:`_frame`, the pass over its corners that costs.
    """
    origin = points_in[corners_in[lo]]
    inverse = float(1.0)
    normal = _vector_area(points_in, corners_in, lo, k, origin, inverse)
    area2 = wp.dot(normal, normal)
    if not (area2 > 1.0e-30 and area2 < 1.0e30):
        origin, inverse = _frame(points_in, corners_in, lo, k)
        normal = _vector_area(points_in, corners_in, lo, k, origin, inverse)
    length = wp.length(normal)
    if length > 0.0:
        normal = normal / length
    return origin, inverse, normal


@wp.func
def _fan_start(points_in: wp.array(dtype=wp.vec3), corners_in: wp.array(dtype=wp.int32), lo: int, k: int,
               origin: wp.vec3, inverse: float, normal: wp.vec3):
    """The first corner whose fan's triangles all face ``normal``; -1 if none.

    Only the first :data:`EAR_CLIP_CORNERS` corners are tried: a convex
    polygon succeeds at once (``k`` tests), and a huge concave one would
    take ``k^2``.
    """
    for s in range(wp.min(k, FAN_START_CORNERS)):
        apex = _corner_point(points_in, corners_in, lo, s, origin, inverse)
        facing = int(1)
        # Corners s + 1 .. s + k - 1, wrapping past the last without an integer division.
        c = wp.where(s + 1 >= k, s + 1 - k, s + 1)
        b = _corner_point(points_in, corners_in, lo, c, origin, inverse) - apex
        for _j in range(1, k - 1):
            c = c + 1
            c = wp.where(c >= k, c - k, c)
            a = b
            b = _corner_point(points_in, corners_in, lo, c, origin, inverse) - apex
            if wp.dot(wp.cross(a, b), normal) < 0.0:
                facing = 0
                break
        if facing == 1:
            return s
    return -1


@wp.func
def _first_triangle(offsets_in: wp.array(dtype=wp.int64), first_in: wp.array(dtype=wp.int64), f: int):
    # Every polygon has at least 3 corners (k - 2 triangles each) unless first_in holds the running count.
    if first_in.shape[0] == 0:
        return int(offsets_in[f]) - 2 * f
    return int(first_in[f])


@wp.kernel
def _triangulate_fans(
    # inputs
    points_in: wp.array(dtype=wp.vec3),
    offsets_in: wp.array(dtype=wp.int64),
    corners_in: wp.array(dtype=wp.int32),
    labels_in: wp.array(dtype=wp.int32),
    first_in: wp.array(dtype=wp.int64),
    row_offset: int,
    # outputs
    triangles_out: wp.array(dtype=wp.vec3i),
    faces_out: wp.array(dtype=wp.int64),
    how_out: wp.array(dtype=wp.int8),
):
    f = wp.tid() + row_offset
    lo = int(offsets_in[f])
    k = int(offsets_in[f + 1]) - lo
    t = _first_triangle(offsets_in, first_in, f)
    start = int(0)
    how = _FIRST_FAN
    if k > 3:
        origin, inverse, normal = _local_frame(points_in, corners_in, lo, k)
        start = _fan_start(points_in, corners_in, lo, k, origin, inverse, normal)
        if start < 0:
            start = 0
            how = wp.where(k <= EAR_CLIP_CORNERS, _EAR_CLIPPED, _UNFITTED_FAN)  # (_ear_clip writes the clipped again)
        elif start > 0:
            how = _OTHER_FAN
    how_out[f] = how
    apex = labels_in[lo + start]
    c = wp.where(start + 1 >= k, start + 1 - k, start + 1)
    for j in range(k - 2):
        b = labels_in[lo + c]
        c = c + 1
        c = wp.where(c >= k, c - k, c)
        triangles_out[t + j] = wp.vec3i(apex, b, labels_in[lo + c])
        faces_out[t + j] = wp.int64(f)


@wp.func
def _blocks(a: wp.vec3, b: wp.vec3, c: wp.vec3, p: wp.vec3, normal: wp.vec3):
    """Whether corner ``p`` keeps ``abc`` (counter-clockwise about ``normal``) from being an ear.

    It does when it lies inside the triangle or on its edges (a corner on the
    new edge ``ca`` would leave a triangle of no area behind), unless it sits
    at one of its corners (a polygon through one point twice, as a hole's
    bridge makes).
    """
    if p == a or p == b or p == c:
        return False
    return (wp.dot(wp.cross(b - a, p - a), normal) >= 0.0 and wp.dot(wp.cross(c - b, p - b), normal) >= 0.0
            and wp.dot(wp.cross(a - c, p - c), normal) >= 0.0)


@wp.func
def _ear_blocked(
    points_in: wp.array(dtype=wp.vec3),
    corners_in: wp.array(dtype=wp.int32),
    next_in: wp.array(dtype=wp.int32),
    lo: int,
    ring: int,
    a: int,
    c: int,
    pa: wp.vec3,
    pb: wp.vec3,
    pc: wp.vec3,
    normal: wp.vec3,
    origin: wp.vec3,
    inverse: float,
):
    """Whether a corner of the ring other than ``a, b, c`` (those after ``c`` up to ``a``) blocks ear ``abc``.

    Also returns how many corners it tested.
    """
    tests = int(0)
    v = int(next_in[ring + c])
    while v != a:
        tests += 1
        if _blocks(pa, pb, pc, _corner_point(points_in, corners_in, lo, v, origin, inverse), normal):
            return True, tests
        v = int(next_in[ring + v])
    return False, tests


@wp.kernel
def _ear_clip(
    # inputs
    points_in: wp.array(dtype=wp.vec3),
    offsets_in: wp.array(dtype=wp.int64),
    corners_in: wp.array(dtype=wp.int32),
    labels_in: wp.array(dtype=wp.int32),
    first_in: wp.array(dtype=wp.int64),
    polygons_in: wp.array(dtype=wp.int64),
    scratch_in: wp.array(dtype=wp.int64),
    row_offset: int,
    # outputs
    next_out: wp.array(dtype=wp.int32),
    previous_out: wp.array(dtype=wp.int32),
    triangles_out: wp.array(dtype=wp.vec3i),
):
    # One thread per polygon that no fan fits; its corners' ring (next / previous) in its own scratch rows.
    q = wp.tid() + row_offset
    f = int(polygons_in[q])
    lo = int(offsets_in[f])
    k = int(offsets_in[f + 1]) - lo
    t = _first_triangle(offsets_in, first_in, f)
    ring = int(scratch_in[q])
    origin, inverse, normal = _local_frame(points_in, corners_in, lo, k)
    for i in range(k):
        next_out[ring + i] = wp.int32(wp.where(i + 1 == k, 0, i + 1))
        previous_out[ring + i] = wp.int32(wp.where(i == 0, k - 1, i - 1))
    remaining = k
    b = int(0)
    misses = int(0)  # corners tried since the last ear
    # A simple polygon takes about k^2 / 2 corner tests (combs, spirals, keyholes, random ones: 0.4-0.6
    # k^2, going back to the corner before each ear clipped); one with no ear left (self-intersecting)
    # would take up to k^3: past the budget, the rest is clipped in order (a file of them must not stall).
    budget = _EAR_TESTS_PER_CORNER2 * k * k
    while remaining > 3:
        a = int(previous_out[ring + b])
        c = int(next_out[ring + b])
        pa = _corner_point(points_in, corners_in, lo, a, origin, inverse)
        pb = _corner_point(points_in, corners_in, lo, b, origin, inverse)
        pc = _corner_point(points_in, corners_in, lo, c, origin, inverse)
        # An ear: convex at b, with no other corner inside; or a corner repeated (b at a or at c: a
        # triangle of no area takes the repeat away). With none left anywhere (self-intersecting, or
        # degenerate in float32) the corners are clipped in order.
        ear = misses >= remaining or budget <= 0 or pb == pa or pb == pc
        budget -= 1
        if not ear and wp.dot(wp.cross(pb - pa, pc - pb), normal) > 0.0:
            blocked, tests = _ear_blocked(points_in, corners_in, next_out, lo, ring, a, c, pa, pb, pc, normal,
                                          origin, inverse)
            ear = not blocked
            budget -= tests
        if ear:
            triangles_out[t] = wp.vec3i(labels_in[lo + a], labels_in[lo + b], labels_in[lo + c])
            t += 1
            next_out[ring + a] = wp.int32(c)
            previous_out[ring + c] = wp.int32(a)
            remaining -= 1
            misses = 0
            b = a  # (whether a is an ear has changed; the corners after c have not)
        else:
            misses += 1
            b = c
    a = int(previous_out[ring + b])
    c = int(next_out[ring + b])
    triangles_out[t] = wp.vec3i(labels_in[lo + a], labels_in[lo + b], labels_in[lo + c])


@wp.kernel
def _corner_slots(
    # inputs
    first_in: wp.array(dtype=wp.int64),
    fans_in: wp.array(dtype=wp.int64),
    triangles_in: wp.array(dtype=wp.vec3i),
    row_offset: int,
    # outputs
    slots_out: wp.array(dtype=wp.int64),
):
    # One thread per polygon, over its own triangles in order (triangles_in holds corner numbers): its
    # corners are its own, so no two threads write one slot.
    f = wp.tid() + row_offset
    t0 = int(first_in[f])
    for t in range(t0, t0 + int(fans_in[f])):
        tri = triangles_in[t]
        for slot in range(3):
            slots_out[tri[slot]] = wp.int64(3 * t + slot)


def triangulate(offsets: np.ndarray, connectivity: np.ndarray, points: np.ndarray, labels: np.ndarray | None = None):
    """Triangles of each polygon given by CSR ``offsets`` / ``connectivity`` (module docstring).

    ``(triangles, face)`` of :func:`triangulation`.
    """
    triangles, face, _ = triangulation(offsets, connectivity, points, labels)
    return triangles, face


def triangulation(offsets: np.ndarray, connectivity: np.ndarray, points: np.ndarray,
                  labels: np.ndarray | None = None):
    """Triangles of each polygon given by CSR ``offsets`` / ``connectivity`` (module docstring).

    Parameters
    ----------
    offsets : (p + 1,) int
        Polygon ``i`` is ``connectivity[offsets[i]:offsets[i + 1]]``.
    connectivity : (c,) int
        Per corner, a valid index into ``points`` (under 2^31).
    points : (n, 3) float
        Positions, judged in float32 (what the kernels see).
    labels : (c,) int, optional
        Per corner, what the triangles hold (default: ``connectivity``; for
        example split-vertex numbers of the same corners).

    Returns
    -------
    triangles : (t, 3) int32
        ``k - 2`` triangles per polygon of ``k >= 3`` corners, in polygon
        order, each wound as its polygon; a polygon's triangles tile it.
    face : (t,) int64
        Index of the polygon each triangle comes from. Polygons with fewer
        than 3 corners contribute nothing.
    first_fan : (p,) bool
        Whether the polygon's triangles are the plain fan from its first
        corner, ``(c0, cj, cj+1)`` (a triangle's, a convex polygon's).
    """
    offsets = np.asarray(offsets, dtype=np.int64)
    sizes = np.diff(offsets)
    labels = connectivity if labels is None else labels
    if len(sizes) and sizes.min() == 3 and sizes.max() == 3:  # already triangles: no work
        return (np.asarray(labels).reshape(-1, 3).astype(np.int32, copy=False), np.arange(len(sizes), dtype=np.int64),
                np.ones(len(sizes), dtype=bool))
    fans = np.maximum(sizes - 2, 0)
    # The kernels find each polygon's first triangle as offsets[f] - 2 f when no polygon has under 3 corners.
    first = np.zeros(0, dtype=np.int64) if not len(sizes) or sizes.min() >= 3 else np.cumsum(fans) - fans
    n_triangles = int(fans.sum())
    init_quietly()
    device = wp.get_device("cpu")
    corners_np = np.ascontiguousarray(connectivity, dtype=np.int32)
    corners = wp.array(corners_np, dtype=wp.int32, device=device)
    labels_wp = corners if labels is connectivity else wp.array(np.ascontiguousarray(labels, dtype=np.int32),
                                                                 dtype=wp.int32, device=device)
    inputs = [wp.array(np.ascontiguousarray(points, dtype=np.float32), dtype=wp.vec3, device=device),
              wp.array(offsets, dtype=wp.int64, device=device), corners, labels_wp,
              wp.array(first, dtype=wp.int64, device=device)]
    triangles = wp.empty(n_triangles, dtype=wp.vec3i, device=device)
    face = wp.empty(n_triangles, dtype=wp.int64, device=device)
    how = wp.empty(len(sizes), dtype=wp.int8, device=device)
    launch_rows(_triangulate_fans, len(sizes), inputs + [ROW_OFFSET], [triangles, face, how], device)
    how = how.numpy()
    unfitted = np.count_nonzero(how == int(_UNFITTED_FAN))
    if unfitted:
        warn(f"{unfitted} polygon{'s' if unfitted > 1 else ''} of over {EAR_CLIP_CORNERS} corners that no fan "
             "triangulates (concave from every corner) keep the fan from the first corner: its triangles overlap and "
             "some face the other way, turning the normals of the vertices they hold; split such polygons first",
             PolygonWarning)
    clipped = np.flatnonzero(how == int(_EAR_CLIPPED))
    if len(clipped):
        ring = np.cumsum(sizes[clipped]) - sizes[clipped]
        scratch = [wp.empty(int(sizes[clipped].sum()), dtype=wp.int32, device=device) for _ in range(2)]
        launch_rows(_ear_clip, len(clipped), inputs + [wp.array(clipped.astype(np.int64), dtype=wp.int64, device=device),
                                                       wp.array(ring, dtype=wp.int64, device=device), ROW_OFFSET],
                    scratch + [triangles], device, min_rows=1)
    return triangles.numpy().reshape(-1, 3), face.numpy(), how == int(_FIRST_FAN)


def corner_slots(offsets: np.ndarray, connectivity: np.ndarray, points: np.ndarray) -> np.ndarray:
    """For each polygon corner, a triangle corner ``3 t + slot`` of :func:`triangulate` that holds it.

    (The last one, in its polygon's triangles' order.) Shape (c,) int64;
    a corner of a polygon under 3 corners gets -1.
    """
    offsets = np.asarray(offsets, dtype=np.int64)
    sizes = np.diff(offsets)
    ids = np.arange(offsets[-1] if len(offsets) else 0, dtype=np.int32)
    triangles, _ = triangulate(offsets, connectivity, points, labels=ids)
    fans = np.maximum(sizes - 2, 0)
    init_quietly()
    device = wp.get_device("cpu")
    slots = wp.full(len(ids), -1, dtype=wp.int64, device=device)
    inputs = [wp.array(np.cumsum(fans) - fans, dtype=wp.int64, device=device),
              wp.array(fans.astype(np.int64), dtype=wp.int64, device=device),
              wp.array(np.ascontiguousarray(triangles), dtype=wp.vec3i, device=device), ROW_OFFSET]
    launch_rows(_corner_slots, len(sizes), inputs, [slots], device)
    return slots.numpy()
