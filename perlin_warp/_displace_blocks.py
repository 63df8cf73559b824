"""The CPU's displacement kernels over blocks of vertices, the noise on SIMD lanes (:mod:`perlin_warp._noise_blocks`).

A thread takes :data:`~perlin_warp._noise_blocks.LANES` consecutive
vertices: their noise by :func:`~perlin_warp._noise_blocks.block_field_function`,
then per vertex what the one-vertex-a-thread kernel does with it
(:func:`perlin_warp._displace_kernels.finishing_functions`: the same
function), so the results are those of
:func:`perlin_warp._displace_kernels.displace_kernels` to float32 rounding
(:mod:`perlin_warp._noise_blocks`; compared in ``tests/test_displace_blocks.py``).
Along the normals, a direction or by a vector, for the fields :func:`~perlin_warp._noise_blocks.supported`;
by curl noise (:func:`displace_curl_block_kernel`) with geometric normals for those too, with analytic normals
(the channels' Hessians) for those :func:`perlin_warp._hessian_blocks.supported`.
"""

from __future__ import annotations

import warp as wp

from . import _once
from ._displace_kernels import __name__ as _KERNELS_MODULE
from ._displace_kernels import curl_finishing_function, finishing_functions
from ._hessian_blocks import block_hessian_field_function, curl_supported
from ._noise_blocks import LANES, block_field_function, lookup_points, supported
from ._specialize import FieldKind, specialized_module
from .fractal import channel_seed
from .octaves import NoiseParams

MODES = ("normal", "constant", "vector")


@_once.cache
def displace_block_kernel(mode: str, kind: FieldKind, seeded: int, analytic: bool, masked: bool = False,
                          jacobian: bool = False):
    """The block kernel displacing along the normals (``mode="normal"``), a direction (``"constant"``) or by a vector.

    Launched over ``ceil(vertices / LANES)`` threads (its arrays sliced to
    a chunk of vertices, as :func:`perlin_warp._launch.launch_rows` with
    ``items_per_thread=LANES`` does); its arguments are the union of the
    three one-vertex kernels' (:func:`perlin_warp._displace_kernels.displace_kernels`):
    ``valid_in`` and ``shape_in`` are read for ``"normal"`` only,
    ``direction`` for ``"constant"``, ``prm_y`` and ``prm_z`` (the second
    and third channels, of the seeded hash) for ``"vector"``. ``kind`` must
    be :func:`supported`.
    """
    if mode not in MODES or not supported(kind):
        raise ValueError(f"no block kernel for mode={mode!r}, kind={kind!r}")
    jacobian = bool(jacobian and analytic)
    variant = (("_analytic" if analytic else "_value") + ("_masked" if masked else "")
               + ("_jacobian" if jacobian else ""))
    module = specialized_module(_KERNELS_MODULE, kind, seeded, f"{variant}_blocks_{mode}")
    along_normals_rest, along_direction_rest, vector_rest = finishing_functions(analytic, masked, jacobian)
    block_field = block_field_function(kind, seeded, analytic)
    channel_field = block_field_function(kind, 1, analytic)  # (a vector's other channels: the seeded hash)

    @wp.kernel(module=module)
    def displace_blocks(
        # inputs
        points_in: wp.array(dtype=wp.vec3),
        normals_in: wp.array(dtype=wp.vec3),
        valid_in: wp.array(dtype=wp.int8),
        shape_in: wp.array(dtype=wp.vec3),
        prm: NoiseParams,
        prm_y: NoiseParams,
        prm_z: NoiseParams,
        direction: wp.vec3,
        amplitude: float,
        midlevel: float,
        add_points: int,
        mask_in: wp.array(dtype=float),
        mask_gradient_in: wp.array(dtype=wp.vec3),
        # outputs
        moved_out: wp.array(dtype=wp.vec3),
        normals_out: wp.array(dtype=wp.vec3),
        heights_out: wp.array(dtype=float),
        jacobians_out: wp.array(dtype=wp.mat33),
    ):
        first = wp.tid() * LANES
        n = points_in.shape[0]
        field = block_field(lookup_points(points_in, first, prm), prm, prm.seed)
        field_y = field
        field_z = field
        if wp.static(mode == "vector"):
            field_y = channel_field(lookup_points(points_in, first, prm_y), prm_y, prm_y.seed)
            field_z = channel_field(lookup_points(points_in, first, prm_z), prm_z, prm_z.seed)
        for k in range(LANES):
            i = first + k
            if i < n:
                h = field[0, k]
                g = wp.vec3(field[1, k], field[2, k], field[3, k])
                if wp.static(mode == "normal"):
                    along_normals_rest(i, points_in[i], h, g, normals_in, valid_in, shape_in, amplitude, midlevel,
                                       add_points, mask_in, mask_gradient_in, moved_out, normals_out, heights_out,
                                       jacobians_out)
                elif wp.static(mode == "constant"):
                    along_direction_rest(i, points_in[i], h, g, normals_in, direction, amplitude, midlevel,
                                         add_points, mask_in, mask_gradient_in, moved_out, normals_out, heights_out,
                                         jacobians_out)
                else:
                    g_y = wp.vec3(field_y[1, k], field_y[2, k], field_y[3, k])
                    g_z = wp.vec3(field_z[1, k], field_z[2, k], field_z[3, k])
                    vector_rest(i, points_in[i], h, g, field_y[0, k], g_y, field_z[0, k], g_z, normals_in,
                                amplitude, midlevel, add_points, mask_in, mask_gradient_in, moved_out, normals_out,
                                heights_out, jacobians_out)

    return displace_blocks


@_once.cache
def displace_curl_block_kernel(kind: FieldKind, analytic: bool, masked: bool = False, jacobian: bool = False):
    """:func:`perlin_warp._displace_kernels.displace_curl_kernel` over blocks of vertices, the same arguments.

    Launched as :func:`displace_block_kernel`; ``kind`` must be
    :func:`perlin_warp._hessian_blocks.curl_supported` (analytic normals
    need the channels' Hessians). The three channels (the seeded hash) are
    summed over the block, then each vertex finished by the one-vertex
    kernel's own function (:func:`perlin_warp._displace_kernels.curl_finishing_function`).
    """
    if not curl_supported(kind, analytic):
        raise ValueError(f"no curl block kernel for kind={kind!r}, analytic={analytic!r}")
    jacobian = bool(jacobian and analytic)
    variant = ("_curl_analytic" if analytic else "_curl_value") + ("_masked" if masked else "") + (
        "_jacobian" if jacobian else "")
    module = specialized_module(_KERNELS_MODULE, kind, 1, f"{variant}_blocks")
    curl_rest = curl_finishing_function(analytic, masked, jacobian)
    channel_hessians = block_hessian_field_function(kind, 1) if analytic else None
    channel_gradients = block_field_function(kind, 1, True)

    @wp.kernel(module=module)
    def displace_curl_blocks(
        # inputs
        points_in: wp.array(dtype=wp.vec3),
        normals_in: wp.array(dtype=wp.vec3),
        prm: NoiseParams,
        amplitude: float,
        midlevel: float,
        add_points: int,
        mask_in: wp.array(dtype=float),
        mask_gradient_in: wp.array(dtype=wp.vec3),
        # outputs
        moved_out: wp.array(dtype=wp.vec3),
        normals_out: wp.array(dtype=wp.vec3),
        heights_out: wp.array(dtype=float),
        jacobians_out: wp.array(dtype=wp.mat33),
    ):
        first = wp.tid() * LANES
        n = points_in.shape[0]
        z = lookup_points(points_in, first, prm)
        wavelength = 1.0 / prm.frequency
        if wp.static(analytic):
            f1 = channel_hessians(z, prm, channel_seed(prm.seed, 1))
            f2 = channel_hessians(z, prm, channel_seed(prm.seed, 2))
            f3 = channel_hessians(z, prm, channel_seed(prm.seed, 3))
            for k in range(LANES):
                i = first + k
                if i < n:
                    h1 = wp.mat33(f1[4, k], f1[5, k], f1[6, k], f1[7, k], f1[8, k], f1[9, k], f1[10, k], f1[11, k],
                                  f1[12, k])
                    h2 = wp.mat33(f2[4, k], f2[5, k], f2[6, k], f2[7, k], f2[8, k], f2[9, k], f2[10, k], f2[11, k],
                                  f2[12, k])
                    h3 = wp.mat33(f3[4, k], f3[5, k], f3[6, k], f3[7, k], f3[8, k], f3[9, k], f3[10, k], f3[11, k],
                                  f3[12, k])
                    curl_rest(i, points_in[i], wp.vec3(f1[1, k], f1[2, k], f1[3, k]),
                              wp.vec3(f2[1, k], f2[2, k], f2[3, k]), wp.vec3(f3[1, k], f3[2, k], f3[3, k]), h1, h2, h3,
                              wavelength, normals_in, amplitude, midlevel, add_points, mask_in, mask_gradient_in,
                              moved_out, normals_out, heights_out, jacobians_out)
        else:
            f1 = channel_gradients(z, prm, channel_seed(prm.seed, 1))
            f2 = channel_gradients(z, prm, channel_seed(prm.seed, 2))
            f3 = channel_gradients(z, prm, channel_seed(prm.seed, 3))
            zero = wp.mat33(0.0)
            for k in range(LANES):
                i = first + k
                if i < n:
                    curl_rest(i, points_in[i], wp.vec3(f1[1, k], f1[2, k], f1[3, k]),
                              wp.vec3(f2[1, k], f2[2, k], f2[3, k]), wp.vec3(f3[1, k], f3[2, k], f3[3, k]), zero, zero,
                              zero, wavelength, normals_in, amplitude, midlevel, add_points, mask_in, mask_gradient_in,
                              moved_out, normals_out, heights_out, jacobians_out)

    return displace_curl_blocks
