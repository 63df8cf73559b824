"""A ``wp.Tape``-differentiable copy of the fractal value, for checking the analytic gradient.

Warp's reverse mode replays a dynamic loop with the loop-carried variables'
final values, so it cannot differentiate :func:`perlin_warp.fractal.fractal`
(frequency, amplitude, period and the ridged weight change every octave).
Unrolling the octave loop at compile time gives every octave its own
variables, and then the tape is exact. The steps are the very functions the
fractal uses; only the loop differs. One kernel module per octave count.
"""

import functools

import warp as wp

from ._launch import kernel_module_options
from .fractal import NoiseParams, octave_contribution, octave_fade, octave_seed, octave_shift
from .noise import perlin


@functools.cache
def fractal_value_kernel(octaves: int):
    """A kernel ``(points_in, prm, values_out)`` computing ``fractal`` with ``octaves`` unrolled.

    ``prm.octaves`` is ignored: the count is fixed at compile time.
    """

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
        q = points_in[tid] + prm.offset
        freq = prm.frequency
        wavelength = 1.0 / prm.frequency
        amp = float(1.0)
        weight = float(1.0)
        period = prm.period
        total = float(0.0)
        for k in range(wp.static(octaves)):
            if k < prm.active_octaves:
                n = perlin(q * freq + octave_shift(k), period, octave_seed(prm.seed, k), prm.seeded, prm.perm, prm.gradients)
                fade = octave_fade(wavelength, prm)
                term, weight = octave_contribution(n, amp * fade, weight, prm.ridge_offset, prm.fractal)
                total += term
            freq *= prm.lacunarity
            wavelength *= prm.inverse_lacunarity
            amp *= prm.gain
            period = period * prm.period_growth
        values_out[tid] = total * prm.normalization

    return fractal_value_unrolled
