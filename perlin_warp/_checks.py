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
    if not (wp.isfinite(v[0]) and wp.isfinite(v[1]) and wp.isfinite(v[2])):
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
