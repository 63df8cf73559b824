"""The noise of fractal fields over blocks of points, so that clang runs it on SIMD lanes (the CPU's kernels).

A CPU launch runs its threads one after another, each as scalar code: the
noise of a point is about a hundred scalar operations an octave. The CPU's
displacement and sampling kernels instead take :data:`LANES` consecutive
points a thread: their lookup points (``x + offset``) into a local block
(:func:`lookup_points`), then the octave sum (:func:`block_sums_function`):
per octave, a loop over the block that computes the octave's noise and adds
it to each point's sums (in another local block). clang vectorises that loop
(8 lanes with AVX2), as it does any loop whose iterations only touch local
arrays and call nothing it cannot inline.

The sums take the same operations in the same order as
:mod:`perlin_warp.octaves`' (its :func:`~perlin_warp.octaves.gradient_octave`
and :func:`~perlin_warp.octaves.octave_contribution`), the corners' gradients
by arithmetic instead of a table lookup (:func:`perlin_warp.noise.gradient_vector`:
clang does not vectorise the load of a 3-float struct): the same values
(``tests/test_displace_blocks.py`` compares them with the one-point-a-thread
kernels). fbm, turbulence and ridged fields of Perlin or simplex noise,
unwarped, have block sums (:func:`supported`); eroded and domain-warped
ones run a point a thread.
"""

from __future__ import annotations

import warp as wp

from . import _once
from ._specialize import FieldKind
from .noise import perlin_arithmetic, perlin_gradient_arithmetic
from .simplex import simplex_arithmetic, simplex_gradient_arithmetic
from .octaves import EROSION, PERLIN, SIMPLEX, NoiseParams, gradient_octave, octave_contribution, octave_fade, octave_seed, octave_shift

# Points a thread. Above Warp's loop unrolling limit (16) on purpose: clang does not vectorise a loop
# Warp has unrolled.
LANES = wp.constant(32)
Block3 = wp.types.matrix(shape=(3, LANES), dtype=wp.float32)
# Per point: the sum, its gradient, and the ridged weight and its gradient.
Block8 = wp.types.matrix(shape=(8, LANES), dtype=wp.float32)


# The bases by arithmetic (no gradient table), in Perlin's signature (p, period, seed, seeded, perm).
_BASES = {int(PERLIN): (perlin_arithmetic, perlin_gradient_arithmetic),
          int(SIMPLEX): (simplex_arithmetic, simplex_gradient_arithmetic)}


def supported(kind: FieldKind | None) -> bool:
    """Whether fields of ``kind`` have block sums: fbm, turbulence or ridged noise of either basis, not warped."""
    return kind is not None and kind.basis in _BASES and not kind.warped and kind.fractal != int(EROSION)


@_once.cache
def block_sums_function(kind: FieldKind, seeded: int, analytic: bool):
    """``@wp.func (z, prm) -> sums``: the field of ``prm`` at a block of lookup points.

    ``z`` (:data:`Block3`): a column of ``x + offset`` per point. Returns a
    :data:`Block8` whose row 0 is the octave sum and rows 1-3 its gradient
    (``analytic``), before the normalisation (times ``prm.normalization``
    they are :mod:`perlin_warp.fractal`'s value and gradient). A block is
    passed by value once per thread (2 KB): what clang vectorises is the
    loop over its columns inside each octave.
    """
    if not supported(kind):
        raise ValueError(f"no block sums for kind={kind!r}")
    fractal = kind.fractal
    basis_value, basis_gradient = _BASES[kind.basis]
    name = f"block_sums_{kind.name}_{'seeded' if seeded else 'reference'}{'_gradient' if analytic else ''}"

    @wp.func(name=name)
    def block_sums(z: Block3, prm: NoiseParams):
        sums = Block8()
        for k in range(LANES):
            sums[4, k] = 1.0  # (the ridged weight of the first octave)
        # The octave loop of perlin_warp.octaves' sums, the vertices inside it.
        freq = prm.frequency
        wavelength = 1.0 / prm.frequency
        amp = float(1.0)
        period = prm.period
        for octave in range(prm.active_octaves):
            amp_k = amp * octave_fade(wavelength, prm)
            seed = octave_seed(prm.seed, octave)
            shift = octave_shift(octave)
            for k in range(LANES):
                q = wp.vec3(z[0, k], z[1, k], z[2, k]) * freq + shift
                if wp.static(analytic):
                    v, g = basis_gradient(q, period, seed, seeded, prm.perm)
                    total, total_grad, weight, weight_grad = gradient_octave(
                        v, g * freq, amp_k, sums[0, k], wp.vec3(sums[1, k], sums[2, k], sums[3, k]), sums[4, k],
                        wp.vec3(sums[5, k], sums[6, k], sums[7, k]), prm.ridge_offset, fractal)
                    sums[0, k] = total
                    sums[1, k] = total_grad[0]
                    sums[2, k] = total_grad[1]
                    sums[3, k] = total_grad[2]
                    sums[4, k] = weight
                    sums[5, k] = weight_grad[0]
                    sums[6, k] = weight_grad[1]
                    sums[7, k] = weight_grad[2]
                else:
                    term, weight = octave_contribution(basis_value(q, period, seed, seeded, prm.perm), amp_k,
                                                       sums[4, k], prm.ridge_offset, fractal)
                    sums[0, k] = sums[0, k] + term
                    sums[4, k] = weight
            freq *= prm.lacunarity
            wavelength *= prm.inverse_lacunarity
            amp *= prm.gain
            period = period * prm.period_growth
        return sums

    return block_sums


@wp.func
def lookup_points(points_in: wp.array(dtype=wp.vec3), first: int, prm: NoiseParams):
    """The block of ``x + offset`` of rows ``first ..`` (past the last row: the last row again, for a tail)."""
    n = points_in.shape[0]
    z = Block3()
    for k in range(LANES):
        p = points_in[wp.min(first + k, n - 1)] + prm.offset
        z[0, k] = p[0]
        z[1, k] = p[1]
        z[2, k] = p[2]
    return z
