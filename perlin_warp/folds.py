"""Faces a displacement turns over: how much of it the surface takes before it folds.

A displacement folds a surface where it moves it inward by more than the
surface is curved or thick there (the thin legs of a spider pushed through
themselves), or sideways by more than its slopes allow. Such faces come out
inside out: their normals turn by more than 90 degrees.

Per triangle with base corners ``a, b, c`` and offsets ``da, db, dc`` scaled
by ``s``, the face normal is ``N(s) = (e1 + s f1) x (e2 + s f2) = C0 + s C1 +
s^2 C2`` (``e1 = b - a``, ``e2 = c - a``, ``f1 = db - da``, ``f2 = dc - da``;
``C0 = e1 x e2``, ``C1 = e1 x f2 + f1 x e2``, ``C2 = f1 x f2``). Its
component along the base normal ``n = C0 / |C0|`` is the quadratic
``g(s) = |C0| + s C1.n + s^2 C2.n``, positive at ``s = 0``: the face has
turned over where ``g < 0``. Every displacement of :func:`perlin_warp.displace`
is proportional to its amplitude (along the normals, a direction, a vector
field or a curl; with a mask and a midlevel too), so the smallest positive
root over the faces is the factor by which the amplitude could grow (or must
shrink, below 1) before a first face turns over. Exact in float64 for the
positions given. Slivers never count: faces whose height is under
:data:`SLIVER` (1/1000) of their longest edge, degenerate ones included.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from ._launch import Rows, configure_kernel_module, launch_rows

configure_kernel_module(__name__)

# Faces whose height is under this fraction of their longest edge never count: such slivers (a
# T-junction's, a CAD export's) turn over at the slightest sideways wobble, and cannot be seen.
SLIVER = wp.constant(1.0e-3)


@wp.func
def _first_root(alpha: wp.float64, beta: wp.float64, gamma: wp.float64) -> wp.float64:
    """Smallest s > 0 with alpha + beta s + gamma s^2 = 0 (alpha > 0); +inf when there is none."""
    inf = wp.float64(wp.inf)
    zero = wp.float64(0.0)
    if gamma == zero:
        if beta < zero:
            return -alpha / beta
        return inf
    disc = beta * beta - wp.float64(4.0) * gamma * alpha
    if disc < zero:  # (then gamma > 0: g stays positive)
        return inf
    # The two roots without cancellation: q / gamma and alpha / q.
    q = wp.float64(-0.5) * (beta + wp.where(beta < zero, -wp.sqrt(disc), wp.sqrt(disc)))
    first = inf
    r = q / gamma
    if r > zero:
        first = r
    if q != zero:
        r = alpha / q
        if r > zero and r < first:
            first = r
    return first


@wp.kernel
def _fold_scales(
    # inputs
    base_in: wp.array(dtype=wp.vec3d),
    moved_in: wp.array(dtype=wp.vec3d),
    triangles_in: wp.array(dtype=wp.vec3i),
    # outputs
    scales_out: wp.array(dtype=wp.float64),
    folded_out: wp.array(dtype=wp.int8),
):
    f = wp.tid()
    t = triangles_in[f]
    a = base_in[t[0]]
    e1 = base_in[t[1]] - a
    e2 = base_in[t[2]] - a
    da = moved_in[t[0]] - a
    f1 = moved_in[t[1]] - base_in[t[1]] - da
    f2 = moved_in[t[2]] - base_in[t[2]] - da
    c0 = wp.cross(e1, e2)
    area2 = wp.length(c0)
    e3 = e2 - e1
    longest2 = wp.max(wp.dot(e1, e1), wp.max(wp.dot(e2, e2), wp.dot(e3, e3)))
    scale = wp.float64(wp.inf)
    folded = wp.int8(0)
    if area2 > wp.float64(SLIVER) * longest2:  # (twice the area over the longest edge squared: the face's height ratio)
        n = c0 / area2
        beta = wp.dot(wp.cross(e1, f2) + wp.cross(f1, e2), n)
        gamma = wp.dot(wp.cross(f1, f2), n)
        scale = _first_root(area2, beta, gamma)
        if area2 + beta + gamma < wp.float64(0.0):  # g(1): turned over as displaced
            folded = wp.int8(1)
    scales_out[f] = scale
    folded_out[f] = folded


def fold_kernel_module():
    """The Warp module of this check's kernel (for :func:`perlin_warp._launch.prefetch`)."""
    return _fold_scales.module


@dataclass(frozen=True)
class Folds:
    """What :func:`folds` found: ``count`` faces turned over, of ``faces``; ``safe_scale``: the smallest factor.

    ``safe_scale`` is the least of :func:`fold_scales`' scales: the offsets
    scaled by less turn no face over (inf: no scale does).
    """

    count: int
    faces: int
    safe_scale: float


def fold_scales(base_vertices, vertices, triangles) -> tuple[np.ndarray, np.ndarray]:
    """Per face: ``(scale, folded)``, the first turning-over factor (float64, inf: never) and 1 where turned over.

    ``base_vertices``, ``vertices``: (n, 3) host arrays of finite numbers
    (read in float64), of the same shape; ``triangles``: (m, 3) integer
    indices into them (a host array, or a ``wp.array`` of ``wp.vec3i``,
    read on the host). Anything else is one ValueError naming it. ``scale``:
    the factor the offsets ``vertices - base_vertices`` can be multiplied by
    before the face's normal turns by 90 degrees; ``folded`` (int8): the
    face's normal turned by more than 90 degrees as displaced.
    """
    from ._launch import init_quietly

    init_quietly()
    base_vertices, vertices, triangles = _checked(base_vertices, vertices, triangles)
    m = len(triangles)
    scales = np.empty(m, np.float64)
    folded = np.empty(m, np.int8)
    if m == 0:
        return scales, folded
    device = wp.get_device("cpu")
    base = wp.array(np.ascontiguousarray(base_vertices, dtype=np.float64), dtype=wp.vec3d, device=device, copy=False)
    moved = wp.array(np.ascontiguousarray(vertices, dtype=np.float64), dtype=wp.vec3d, device=device, copy=False)
    faces = wp.array(triangles, dtype=wp.vec3i, device=device, copy=False)
    out_scales = wp.array(scales, dtype=wp.float64, device=device, copy=False)
    out_folded = wp.array(folded, dtype=wp.int8, device=device, copy=False)
    launch_rows(_fold_scales, m, [base, moved, Rows(faces)], [Rows(out_scales), Rows(out_folded)], device)
    return scales, folded


def _checked(base_vertices, vertices, triangles) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The inputs of :func:`fold_scales` as float64 and int32 arrays, checked (a public function: the kernel
    reads its indices unchecked, and an index past the vertices read out of bounds or crashed)."""
    from .meshes import _check_indices, _host_vertices

    base = _host_vertices(base_vertices, "base_vertices")
    moved = _host_vertices(vertices, "vertices")
    if moved.shape != base.shape:
        raise ValueError(f"vertices has shape {moved.shape} but base_vertices {base.shape}: they must be the same "
                         "vertices before and after the displacement")
    if isinstance(triangles, wp.array):
        triangles = triangles.numpy()
    faces = np.asarray(triangles)
    if faces.dtype.kind not in "iu":
        raise ValueError(f"triangles must be an (m, 3) array of integer vertex indices, got dtype {faces.dtype}")
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise ValueError(f"triangles must have shape (m, 3), got {faces.shape}")
    _check_indices(faces, len(base))
    return base, moved, np.ascontiguousarray(faces, dtype=np.int32)


def folds(base_vertices, vertices, triangles) -> Folds:
    """:func:`fold_scales` summed up: faces turned over, and the smallest factor (below 1 when any fold)."""
    scales, folded = fold_scales(base_vertices, vertices, triangles)
    return Folds(int(np.count_nonzero(folded)), len(scales), float(scales.min()) if len(scales) else float("inf"))
