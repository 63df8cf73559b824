"""A ``wp.Tape``-differentiable copy of the field value, for checking the analytic gradient independently.

Warp's reverse mode replays a dynamic loop with the loop-carried variables'
final values, so it cannot differentiate the octave loops of
:mod:`perlin_warp.octaves` by itself (the public ``@wp.func`` of
:mod:`perlin_warp.fractal` carry hand-written adjoints instead). Unrolling
the octave loops at compile time gives every octave its own variables, and
then Warp's own autodiff is exact: it differentiates the value code, so it
checks the analytic derivatives without using them. The steps are the
functions the sums use (the basis noise, ``octave_contribution``, the
erosion damping, the warp); only the loops differ. One kernel module per
``(octaves, basis, erosion, warp octaves)``.
"""


import warp as wp

from . import _once
from ._launch import kernel_module_options
from .domain_warp import warp_seed
from .octaves import FBM, PERLIN, SIMPLEX, NoiseParams, basis_functions, octave_contribution, octave_fade, octave_seed, octave_shift
from .params import Noise


@_once.cache
def _unrolled_sum(octaves: int, basis: int, erosion: bool):
    """The octave sum of ``perlin_warp.octaves`` with ``octaves`` unrolled: ``(z, prm, kind, seeded, seed, active, normalization)``."""
    basis_value, basis_gradient = basis_functions(basis)[:2]

    @wp.func(name=f"unrolled_sum_{octaves}_{basis}_{int(erosion)}")
    def unrolled(z: wp.vec3, prm: NoiseParams, kind: int, seeded: int, seed: wp.uint32, active: int, normalization: float):
        freq = prm.frequency
        wavelength = 1.0 / prm.frequency
        amp = float(1.0)
        weight = float(1.0)
        slope = wp.vec3(0.0)
        period = prm.period
        total = float(0.0)
        for k in range(wp.static(octaves)):
            if k < active:
                p = z * freq + octave_shift(k)
                fade = octave_fade(wavelength, prm)
                if wp.static(erosion):
                    n, g = basis_gradient(p, period, octave_seed(seed, k), seeded, prm.perm, prm.gradients)
                    slope = slope + g
                    total += amp * fade * n / (1.0 + wp.dot(slope, slope))
                else:
                    n = basis_value(p, period, octave_seed(seed, k), seeded, prm.perm, prm.gradients)
                    term, weight = octave_contribution(n, amp * fade, weight, prm.ridge_offset, kind)
                    total += term
            freq *= prm.lacunarity
            wavelength *= prm.inverse_lacunarity
            amp *= prm.gain
            period = period * prm.period_growth
        return total * normalization

    return unrolled


@_once.cache
def fractal_value_kernel(octaves: int, basis: int = int(PERLIN), erosion: bool = False, warp_octaves: int = 0):
    """A kernel ``(points_in, prm, values_out)`` computing the field with its loops unrolled.

    ``octaves`` (and ``warp_octaves``, 0 = unwarped) fix the loop lengths at
    compile time; ``prm.active_octaves`` / ``prm.warp_octaves`` must not
    exceed them. Use :func:`tape_kernel` to get the one for a Noise.
    """
    main = _unrolled_sum(octaves, basis, erosion)
    warp_sum = _unrolled_sum(max(warp_octaves, 1), basis, False)

    # Same CPU code generation as the library's kernels, but with a backward pass.
    @wp.kernel(module="unique", module_options=kernel_module_options(enable_backward=True))
    def fractal_value_unrolled(
        # inputs
        points_in: wp.array(dtype=wp.vec3),
        prm: NoiseParams,
        # outputs
        values_out: wp.array(dtype=float),
    ):
        tid = wp.tid()
        z = points_in[tid] + prm.offset
        if wp.static(warp_octaves > 0):
            q = wp.vec3(
                warp_sum(z, prm, FBM, 1, warp_seed(prm.seed, 0), prm.warp_octaves, prm.warp_normalization),
                warp_sum(z, prm, FBM, 1, warp_seed(prm.seed, 1), prm.warp_octaves, prm.warp_normalization),
                warp_sum(z, prm, FBM, 1, warp_seed(prm.seed, 2), prm.warp_octaves, prm.warp_normalization),
            )
            z = z + prm.warp * q
        values_out[tid] = main(z, prm, prm.fractal, prm.seeded, prm.seed, prm.active_octaves, prm.normalization)

    return fractal_value_unrolled


def tape_kernel(noise: Noise):
    """The unrolled value kernel for ``noise`` (see :func:`fractal_value_kernel`)."""
    basis = int(SIMPLEX) if noise.basis == "simplex" else int(PERLIN)
    warp_octaves = noise.warp_octave_count if noise.warp > 0 else 0
    return fractal_value_kernel(noise.octaves, basis, noise.fractal == "erosion", warp_octaves)


