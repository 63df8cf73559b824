"""Curl noise: a divergence-free vector field and its Jacobian at points (kernels and :func:`curl`).

The field is the curl of a vector potential made of three decorrelated
channels of the noise (channels 1, 2, 3, always the seeded hash; every basis,
fractal type and warp), scaled by the first-octave wavelength so that the
curl is dimensionless:

    psi = (h_1, h_2, h_3) / frequency,   v = curl psi
      = (d_y h_3 - d_z h_2, d_z h_1 - d_x h_3, d_x h_2 - d_y h_1) / frequency.

Its Jacobian ``J[i, j] = d v_i / d x_j`` comes from the channels' Hessians
(:func:`perlin_warp.fractal.curl_jacobian_of_hessians`). ``div v = trace J``
is zero by construction: its six terms cancel in pairs because the Hessians
are symmetric to the last bit, so the computed trace is zero up to the
rounding of three subtractions.
"""

from __future__ import annotations

import warp as wp

from . import _once
from ._hessian_blocks import block_hessian_field_function, curl_supported
from ._launch import Rows, launch_rows
from ._noise_blocks import LANES, block_field_function, lookup_points
from ._noise_struct import noise_params
from ._specialize import channel_functions, specialization, specialized_module
from .fractal import channel_seed, curl_jacobian_of_hessians, curl_of_gradients
from .octaves import NoiseParams
from .params import Noise, check_flag, check_hessian_frequencies, check_noise
from ._float32_range import check_gradient_range
from .sample import check_second_derivatives, evaluate_at_points


@_once.cache
def curl_kernels(kind, with_jacobian: bool):
    """The kernel ``(points_in, prm) -> vectors_out[, jacobians_out]`` for field kind ``kind``.

    ``kind`` is the :class:`~perlin_warp._specialize.FieldKind` of the noise
    (the hash is always the seeded one). The Jacobian kernel lives in a module
    of its own (it needs the channels' Hessians).
    """
    channel_gradient, channel_hessian = channel_functions(kind)
    module = specialized_module(__name__, kind, 1, "_jacobian" if with_jacobian else "")

    if with_jacobian:

        @wp.kernel(module=module)
        def curl_vectors_jacobians(
            # inputs
            points_in: wp.array(dtype=wp.vec3),
            prm: NoiseParams,
            # outputs
            vectors_out: wp.array(dtype=wp.vec3),
            jacobians_out: wp.array(dtype=wp.mat33),
        ):
            tid = wp.tid()
            p = points_in[tid]
            v1, g1, h1 = channel_hessian(p, prm, 1)
            v2, g2, h2 = channel_hessian(p, prm, 2)
            v3, g3, h3 = channel_hessian(p, prm, 3)
            wavelength = 1.0 / prm.frequency
            vectors_out[tid] = curl_of_gradients(g1, g2, g3, wavelength)
            jacobians_out[tid] = curl_jacobian_of_hessians(h1, h2, h3, wavelength)

        return curl_vectors_jacobians

    @wp.kernel(module=module)
    def curl_vectors(
        # inputs
        points_in: wp.array(dtype=wp.vec3),
        prm: NoiseParams,
        # outputs
        vectors_out: wp.array(dtype=wp.vec3),
    ):
        tid = wp.tid()
        p = points_in[tid]
        v1, g1 = channel_gradient(p, prm, 1)
        v2, g2 = channel_gradient(p, prm, 2)
        v3, g3 = channel_gradient(p, prm, 3)
        vectors_out[tid] = curl_of_gradients(g1, g2, g3, 1.0 / prm.frequency)

    return curl_vectors


@_once.cache
def curl_block_kernel(kind, with_jacobian: bool):
    """:func:`curl_kernels`' kernel over blocks of points, the CPU's (:mod:`perlin_warp._hessian_blocks`).

    The same arguments, the same values to float32 rounding; launched over
    ``ceil(points / LANES)`` threads. ``kind`` must be
    :func:`_curl_on_blocks`'.
    """
    module = specialized_module(__name__, kind, 1, "_jacobian_blocks" if with_jacobian else "_blocks")

    if with_jacobian:
        channel = block_hessian_field_function(kind, 1)

        @wp.kernel(module=module)
        def curl_vectors_jacobians_blocks(
            # inputs
            points_in: wp.array(dtype=wp.vec3),
            prm: NoiseParams,
            # outputs
            vectors_out: wp.array(dtype=wp.vec3),
            jacobians_out: wp.array(dtype=wp.mat33),
        ):
            first = wp.tid() * LANES
            z = lookup_points(points_in, first, prm)
            f1 = channel(z, prm, channel_seed(prm.seed, 1))
            f2 = channel(z, prm, channel_seed(prm.seed, 2))
            f3 = channel(z, prm, channel_seed(prm.seed, 3))
            wavelength = 1.0 / prm.frequency
            for k in range(LANES):
                if first + k < points_in.shape[0]:
                    h1 = wp.mat33(f1[4, k], f1[5, k], f1[6, k], f1[7, k], f1[8, k], f1[9, k], f1[10, k], f1[11, k],
                                  f1[12, k])
                    h2 = wp.mat33(f2[4, k], f2[5, k], f2[6, k], f2[7, k], f2[8, k], f2[9, k], f2[10, k], f2[11, k],
                                  f2[12, k])
                    h3 = wp.mat33(f3[4, k], f3[5, k], f3[6, k], f3[7, k], f3[8, k], f3[9, k], f3[10, k], f3[11, k],
                                  f3[12, k])
                    vectors_out[first + k] = curl_of_gradients(
                        wp.vec3(f1[1, k], f1[2, k], f1[3, k]), wp.vec3(f2[1, k], f2[2, k], f2[3, k]),
                        wp.vec3(f3[1, k], f3[2, k], f3[3, k]), wavelength)
                    jacobians_out[first + k] = curl_jacobian_of_hessians(h1, h2, h3, wavelength)

        return curl_vectors_jacobians_blocks

    channel_gradients = block_field_function(kind, 1, True)

    @wp.kernel(module=module)
    def curl_vectors_blocks(
        # inputs
        points_in: wp.array(dtype=wp.vec3),
        prm: NoiseParams,
        # outputs
        vectors_out: wp.array(dtype=wp.vec3),
    ):
        first = wp.tid() * LANES
        z = lookup_points(points_in, first, prm)
        f1 = channel_gradients(z, prm, channel_seed(prm.seed, 1))
        f2 = channel_gradients(z, prm, channel_seed(prm.seed, 2))
        f3 = channel_gradients(z, prm, channel_seed(prm.seed, 3))
        for k in range(LANES):
            if first + k < points_in.shape[0]:
                vectors_out[first + k] = curl_of_gradients(
                    wp.vec3(f1[1, k], f1[2, k], f1[3, k]), wp.vec3(f2[1, k], f2[2, k], f2[3, k]),
                    wp.vec3(f3[1, k], f3[2, k], f3[3, k]), 1.0 / prm.frequency)

    return curl_vectors_blocks


def _curl_on_blocks(kind, with_jacobian: bool, device) -> bool:
    """Whether the curl runs on blocks of points: on the CPU, for the kinds that have block sums (and Hessians)."""
    return device.is_cpu and curl_supported(kind, with_jacobian)


def curl(points, noise: Noise | None = None, *, jacobian: bool = True, device=None):
    """Curl noise (divergence-free) at points, and its Jacobian.

    Parameters
    ----------
    points : (..., 3) array-like, or wp.array of wp.vec3 with shape (n,)
        World-space positions. Host input must be finite.
    noise : Noise, optional
        The noise whose channels 1, 2, 3 form the vector potential (module
        docstring); ``Noise()`` if omitted. Every option applies; the seed
        only selects the channels (they always use the seeded hash).
    jacobian : bool
        Also return the Jacobian ``d v_i / d x_j``. ValueError when an
        octave's frequency lies outside 1e-18 .. 1e18 per unit length
        (:data:`perlin_warp.params.HESSIAN_FREQUENCIES`: its world units
        leave float32's range), or when the octaves' second derivatives
        could sum past float32's range (:attr:`Noise.hessian_bound`).
    device : str, optional
        As in :func:`perlin_warp.sample`.

    Returns
    -------
    vectors : (..., 3) float32
        Dimensionless: the potential is the noise divided by its frequency,
        so ``|v|`` is of the order of the noise's lattice-unit gradient:
        its largest measured over 2M points was about 5 for Perlin fBm, 31
        for simplex ridged, 43 for erosion and 64 for ridged with
        ``ridge_offset`` 2 (each component is a difference of two gradient
        components, each bounded by :data:`perlin_warp.params.GRADIENT_BOUND`).
    jacobians : (..., 3, 3) float32
        Only when ``jacobian`` is true; world units (1 / length), trace zero
        up to float32 rounding. numpy input gives numpy output shaped like
        the input; ``wp.array`` input gives ``wp.array`` (``wp.vec3``,
        ``wp.mat33``) of shape ``(n,)`` on the same device, without any host
        copy (its points unchecked, as in :func:`perlin_warp.sample`).

    Notes
    -----
    Where a channel's Hessian does not exist (kinks of turbulence and ridged
    noise, cell faces of eroded Perlin noise) the Jacobian follows the
    conventions of :mod:`perlin_warp.octaves`; the vectors are continuous
    wherever the channels' gradients are.
    """
    noise = check_noise(noise)
    if check_flag("jacobian", jacobian):
        check_hessian_frequencies(noise, "the curl's Jacobian")
    check_gradient_range(noise, "the curl (a gradient)")
    columns = [((3,), wp.vec3)] + ([((3, 3), wp.mat33)] if jacobian else [])
    results = evaluate_at_points(points, device, columns, lambda pts, outs, dev: _launch_curl(pts, noise, outs, dev),
                                 noise)
    if jacobian:
        check_second_derivatives(results[1], "the curl's Jacobian")
    return results if jacobian else results[0]


def _launch_curl(points: wp.array, noise: Noise, outputs: list, device) -> None:
    prm = noise_params(noise, device)
    kind, _ = specialization(prm)
    with_jacobian = len(outputs) == 2
    if _curl_on_blocks(kind, with_jacobian, device):  # (the noise on SIMD lanes)
        kernel, per_thread = curl_block_kernel(kind, with_jacobian), LANES
    else:
        kernel, per_thread = curl_kernels(kind, with_jacobian), 1
    launch_rows(kernel, points.shape[0], [Rows(points), prm], [Rows(o) for o in outputs], device,
                items_per_thread=per_thread)
