"""Checks of meshes that live on the device: the same ValueErrors as for host meshes, without a host copy.

One small kernel reduces each check to a couple of integers (integer atomics
are exact, so the answer does not depend on the order), and only those are
read back. Without these checks an out-of-range face index reads (or writes)
outside the arrays in every later kernel: a crash, or silent garbage.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ._launch import configure_kernel_module, launch

configure_kernel_module(__name__)


@wp.kernel
def _face_index_range(
    # inputs
    triangles_in: wp.array(dtype=wp.vec3i),
    # outputs
    range_out: wp.array(dtype=int),
):
    f = wp.tid()
    t = triangles_in[f]
    wp.atomic_min(range_out, 0, wp.min(t[0], wp.min(t[1], t[2])))
    wp.atomic_max(range_out, 1, wp.max(t[0], wp.max(t[1], t[2])))


@wp.kernel
def _non_finite_rows(
    # inputs
    vectors_in: wp.array(dtype=wp.vec3),
    # outputs
    count_out: wp.array(dtype=int),
):
    i = wp.tid()
    v = vectors_in[i]
    if not wp.isfinite(v):  # every component
        wp.atomic_add(count_out, 0, 1)


@wp.kernel
def _non_finite_values(
    # inputs
    values_in: wp.array(dtype=float),
    # outputs
    count_out: wp.array(dtype=int),
):
    i = wp.tid()
    if not wp.isfinite(values_in[i]):
        wp.atomic_add(count_out, 0, 1)


def check_device_values(values: wp.array, name: str) -> None:
    """ValueError unless every entry of a float device array is finite (one integer read back)."""
    if values.shape[0] == 0:
        return
    count = wp.zeros(1, dtype=int, device=values.device)
    launch(_non_finite_values, values.shape[0], [values], [count], values.device)
    bad = int(count.numpy()[0])
    if bad:
        raise ValueError(f"{name} has {bad} NaN or infinite value(s)")


def check_device_mesh(points: wp.array, triangles: wp.array, normals: wp.array | None = None) -> None:
    """Raise ValueError (as :func:`perlin_warp.meshes.read_mesh` does for host arrays) unless the mesh is sound.

    Checks that every face index lies in ``[0, n)``, and that vertices and
    normals are finite. Reads back at most two integers per check.
    """
    device = points.device
    n = points.shape[0]
    m = triangles.shape[0]
    # CPU launches run serially, so the atomics below need no chunking care.
    if m:
        bounds = wp.array(np.array([np.iinfo(np.int32).max, np.iinfo(np.int32).min], dtype=np.int32), dtype=int,
                          device=device)
        launch(_face_index_range, m, [triangles], [bounds], device)
        lo, hi = (int(x) for x in bounds.numpy())
        if lo < 0 or hi >= n:
            raise ValueError(f"faces refer to vertex {lo if lo < 0 else hi}, but the mesh has {n} vertices")
    for name, vectors in (("vertices", points), ("normals", normals)):
        if vectors is None or vectors.shape[0] == 0:
            continue
        count = wp.zeros(1, dtype=int, device=device)
        launch(_non_finite_rows, vectors.shape[0], [vectors], [count], device)
        bad = int(count.numpy()[0])
        if bad:
            raise ValueError(f"{name} has {bad} row(s) with NaN or infinite coordinates")


# Host input on a CUDA device: the caller's arrays go up as they are, and the narrowing to float32 /
# int32 happens here, with the checks in the same pass. On the host the same work is four numpy passes
# over the arrays (finite sum, min, max, int32 copy) and a float32 copy, single-threaded.
# A thread touches the counters only for a bad row, so a sound mesh runs no atomics.


@wp.kernel
def _points_from_float64(
    # inputs
    vertices_in: wp.array(dtype=wp.vec3d),
    # outputs
    points_out: wp.array(dtype=wp.vec3),
    bad_out: wp.array(dtype=int),
):
    i = wp.tid()
    v = vertices_in[i]
    if not wp.isfinite(v):  # every component
        wp.atomic_add(bad_out, 0, 1)
    # Round to nearest, as numpy's astype(float32).
    points_out[i] = wp.vec3(wp.float32(v[0]), wp.float32(v[1]), wp.float32(v[2]))


@wp.kernel
def _triangles_from_int64(
    # inputs
    faces_in: wp.array2d(dtype=wp.int64),
    n_vertices: wp.int64,
    # outputs
    triangles_out: wp.array(dtype=wp.vec3i),
    bad_out: wp.array(dtype=int),
):
    f = wp.tid()
    a = faces_in[f, 0]
    b = faces_in[f, 1]
    c = faces_in[f, 2]
    if wp.min(a, wp.min(b, c)) < wp.int64(0) or wp.max(a, wp.max(b, c)) >= n_vertices:
        wp.atomic_add(bad_out, 1, 1)
    triangles_out[f] = wp.vec3i(wp.int32(a), wp.int32(b), wp.int32(c))


@wp.kernel
def _triangles_from_int32(
    # inputs
    triangles_in: wp.array(dtype=wp.vec3i),
    n_vertices: int,
    # outputs
    bad_out: wp.array(dtype=int),
):
    f = wp.tid()
    t = triangles_in[f]
    if wp.min(t[0], wp.min(t[1], t[2])) < 0 or wp.max(t[0], wp.max(t[1], t[2])) >= n_vertices:
        wp.atomic_add(bad_out, 1, 1)


NARROWED_ON_DEVICE = (np.dtype(np.float64), np.dtype(np.float32)), (np.dtype(np.int64), np.dtype(np.int32))


def narrowed_on_device(vertices: np.ndarray, faces: np.ndarray, device) -> tuple[wp.array, wp.array, int, int]:
    """Host ``vertices`` (n, 3) and ``faces`` (m, 3) -> ``(points, triangles, bad_rows, bad_faces)`` on ``device``.

    ``vertices`` float64 or float32 and ``faces`` int64 or int32, native byte
    order (:data:`NARROWED_ON_DEVICE`); uploaded as they are, then narrowed to
    wp.vec3 / wp.vec3i there. ``bad_rows`` counts vertices with a NaN or an
    infinity (in the given precision), ``bad_faces`` faces with an index
    outside ``[0, n)``; one read-back of both. When either is not 0 the
    arrays are not to be used (the host check then says what is wrong).
    """
    n, m = vertices.shape[0], faces.shape[0]
    bad = wp.zeros(2, dtype=int, device=device)
    vertices = np.ascontiguousarray(vertices)
    faces = np.ascontiguousarray(faces)
    if vertices.dtype == np.float64:
        given = wp.array(vertices, dtype=wp.vec3d, device=device)
        points = wp.empty(n, dtype=wp.vec3, device=device)
        launch(_points_from_float64, n, [given], [points, bad], device)
        del given  # its memory can go back before the faces go up
    else:
        points = wp.array(vertices, dtype=wp.vec3, device=device)
        launch(_non_finite_rows, n, [points], [bad], device)  # counts into bad[0]
    if faces.dtype == np.int64:
        given = wp.array(faces, dtype=wp.int64, device=device)
        triangles = wp.empty(m, dtype=wp.vec3i, device=device)
        launch(_triangles_from_int64, m, [given, wp.int64(n)], [triangles, bad], device)
    else:
        triangles = wp.array(faces, dtype=wp.vec3i, device=device)
        launch(_triangles_from_int32, m, [triangles, n], [bad], device)
    bad_rows, bad_faces = (int(x) for x in bad.numpy())
    return points, triangles, bad_rows, bad_faces
