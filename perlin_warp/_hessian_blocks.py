"""Fields with their Hessians over blocks of points, on SIMD lanes (the CPU's Hessian and curl kernels).

As :mod:`perlin_warp._noise_blocks` does for values and gradients: a thread
takes :data:`~perlin_warp._noise_blocks.LANES` points, and per octave a loop
over the block (which clang vectorises) adds each point's octave to its sums
(:func:`perlin_warp.octaves.hessian_octave`, the step of the one-point
sums, the corners' gradients by arithmetic). A domain-warped field sums its
three warp fields' Hessians over the block first and composes them as
:mod:`perlin_warp.domain_warp` says. The same values as the one-point
kernels to float32 rounding (``tests/test_hessian_blocks.py``).

Eroded fields are left out (:func:`supported`): their Hessian needs the
basis' third derivatives, which have no arithmetic form here; they run a
point a thread.
"""

from __future__ import annotations

import warp as wp

from . import _once
from ._noise_blocks import LANES, Block3, arithmetic_bases, moved_points_function, supported as field_supported
from ._specialize import FieldKind
from .domain_warp import rows, warp_seed
from .fractal import symmetrized
from .octaves import EROSION, FBM, NoiseParams, hessian_octave, octave_fade, octave_seed, octave_shift

# Per point: the sum (row 0), its gradient (1-3) and Hessian (4-12, row by row), the ridged weight (13) and
# its gradient (14-16) and Hessian (17-25).
Block26 = wp.types.matrix(shape=(26, LANES), dtype=wp.float32)
# Per point: a field's value (row 0), gradient (1-3) and Hessian (4-12, row by row), normalised.
Block13 = wp.types.matrix(shape=(13, LANES), dtype=wp.float32)


def supported(kind: FieldKind | None, seeded: int | None) -> bool:
    """Whether fields of ``kind`` and hash ``seeded`` have block Hessians: fbm, turbulence or ridged, of either
    basis, warped or not, of the seeded hash.

    (With the reference hash, the Hessian's table lookups keep clang from
    vectorising the block loop, which then ran 3x slower than a point a
    thread, 2026-12-18.)
    """
    return field_supported(kind) and kind.fractal != int(EROSION) and seeded == 1


def curl_supported(kind: FieldKind | None, with_jacobian: bool) -> bool:
    """Whether the curl of ``kind`` (its channels: the seeded hash) has block kernels; its Jacobian needs Hessians."""
    return supported(kind, 1) if with_jacobian else field_supported(kind)


@_once.cache
def block_hessian_sums_function(kind: FieldKind, seeded: int):
    """``@wp.func (z, prm, field_seed, octaves) -> sums``: an unwarped field's octave sums and their derivatives.

    ``z`` (:data:`~perlin_warp._noise_blocks.Block3`): a column of lookup
    points per point; the seeds as
    :func:`~perlin_warp._noise_blocks.block_sums_function`'s. Returns a
    :data:`Block26` (rows 0-12: the sum, its gradient and Hessian, before
    the normalisation).
    """
    if kind.warped or not supported(kind, seeded):
        raise ValueError(f"no block Hessian sums for kind={kind!r}, seeded={seeded!r}")
    fractal = kind.fractal
    basis_hessian = arithmetic_bases(kind.basis)[2]

    @wp.func(name=f"block_hessian_sums_{kind.name}_{'seeded' if seeded else 'reference'}")
    def block_hessian_sums(z: Block3, prm: NoiseParams, field_seed: wp.uint32, octaves: int):
        sums = Block26()
        for k in range(LANES):
            sums[13, k] = 1.0  # (the ridged weight of the first octave)
        # The octave loop of perlin_warp.octaves' sum_hessian, the points inside it (each value read and
        # written by its own index: a function taking the block would copy it at every call).
        freq = prm.frequency
        wavelength = 1.0 / prm.frequency
        amp = float(1.0)
        period = prm.period
        for octave in range(octaves):
            amp_k = amp * octave_fade(wavelength, prm)
            seed = octave_seed(field_seed, octave)
            shift = octave_shift(octave)
            for k in range(LANES):
                q = wp.vec3(z[0, k], z[1, k], z[2, k]) * freq + shift
                v, g, h = basis_hessian(q, period, seed, seeded, prm.perm)
                total_hess = wp.mat33(sums[4, k], sums[5, k], sums[6, k], sums[7, k], sums[8, k], sums[9, k],
                                      sums[10, k], sums[11, k], sums[12, k])
                weight_hess = wp.mat33(sums[17, k], sums[18, k], sums[19, k], sums[20, k], sums[21, k], sums[22, k],
                                       sums[23, k], sums[24, k], sums[25, k])
                total, total_grad, total_hess, weight, weight_grad, weight_hess = hessian_octave(
                    v, g * freq, h * (freq * freq), amp_k, sums[0, k], wp.vec3(sums[1, k], sums[2, k], sums[3, k]),
                    total_hess, sums[13, k], wp.vec3(sums[14, k], sums[15, k], sums[16, k]), weight_hess,
                    prm.ridge_offset, fractal)
                sums[0, k] = total
                sums[13, k] = weight
                for c in range(3):
                    sums[1 + c, k] = total_grad[c]
                    sums[14 + c, k] = weight_grad[c]
                    for r in range(3):
                        sums[4 + 3 * r + c, k] = total_hess[r, c]
                        sums[17 + 3 * r + c, k] = weight_hess[r, c]
            freq *= prm.lacunarity
            wavelength *= prm.inverse_lacunarity
            amp *= prm.gain
            period = period * prm.period_growth
        return sums

    return block_hessian_sums


@_once.cache
def block_hessian_field_function(kind: FieldKind, seeded: int):
    """``@wp.func (z, prm, field_seed) -> field``: value, gradient and Hessian of the field at a block of points.

    As :func:`~perlin_warp._noise_blocks.block_field_function`, with the
    Hessian: a :data:`Block13` whose rows 4-12 are
    :func:`perlin_warp.fractal.fractal_hessian`'s (symmetric to the last bit).
    """
    if not supported(kind, seeded):
        raise ValueError(f"no block Hessians for kind={kind!r}, seeded={seeded!r}")
    warped = kind.warped
    field_sums = block_hessian_sums_function(kind._replace(warped=False), seeded)
    warp_sums = block_hessian_sums_function(FieldKind(int(FBM), kind.basis), 1)  # (as domain_warp's)
    moved = moved_points_function(Block26)

    @wp.func(name=f"block_hessian_field_{kind.name}_{'seeded' if seeded else 'reference'}")
    def block_hessian_field(z: Block3, prm: NoiseParams, field_seed: wp.uint32):
        field = Block13()
        if wp.static(warped):
            q0 = warp_sums(z, prm, warp_seed(field_seed, 0), prm.warp_octaves)
            q1 = warp_sums(z, prm, warp_seed(field_seed, 1), prm.warp_octaves)
            q2 = warp_sums(z, prm, warp_seed(field_seed, 2), prm.warp_octaves)
            sums = field_sums(moved(z, q0, q1, q2, prm), prm, field_seed, prm.active_octaves)
            for k in range(LANES):
                g0 = wp.vec3(q0[1, k], q0[2, k], q0[3, k]) * prm.warp_normalization
                g1 = wp.vec3(q1[1, k], q1[2, k], q1[3, k]) * prm.warp_normalization
                g2 = wp.vec3(q2[1, k], q2[2, k], q2[3, k]) * prm.warp_normalization
                h0 = prm.warp * (wp.mat33(q0[4, k], q0[5, k], q0[6, k], q0[7, k], q0[8, k], q0[9, k], q0[10, k],
                                          q0[11, k], q0[12, k]) * prm.warp_normalization)
                h1 = prm.warp * (wp.mat33(q1[4, k], q1[5, k], q1[6, k], q1[7, k], q1[8, k], q1[9, k], q1[10, k],
                                          q1[11, k], q1[12, k]) * prm.warp_normalization)
                h2 = prm.warp * (wp.mat33(q2[4, k], q2[5, k], q2[6, k], q2[7, k], q2[8, k], q2[9, k], q2[10, k],
                                          q2[11, k], q2[12, k]) * prm.warp_normalization)
                m = wp.identity(3, float) + prm.warp * rows(g0, g1, g2)
                g = wp.vec3(sums[1, k], sums[2, k], sums[3, k]) * prm.normalization
                h = wp.mat33(sums[4, k], sums[5, k], sums[6, k], sums[7, k], sums[8, k], sums[9, k], sums[10, k],
                             sums[11, k], sums[12, k]) * prm.normalization
                mt = wp.transpose(m)
                field_grad = mt * g
                field_hess = symmetrized(mt * h * m + g[0] * h0 + g[1] * h1 + g[2] * h2)
                field[0, k] = sums[0, k] * prm.normalization
                for c in range(3):
                    field[1 + c, k] = field_grad[c]
                    for r in range(3):
                        field[4 + 3 * r + c, k] = field_hess[r, c]
        else:
            sums = field_sums(z, prm, field_seed, prm.active_octaves)
            for k in range(LANES):
                h = wp.mat33(sums[4, k], sums[5, k], sums[6, k], sums[7, k], sums[8, k], sums[9, k], sums[10, k],
                             sums[11, k], sums[12, k]) * prm.normalization
                field_hess = symmetrized(h)
                field[0, k] = sums[0, k] * prm.normalization
                for c in range(3):
                    field[1 + c, k] = sums[1 + c, k] * prm.normalization
                    for r in range(3):
                        field[4 + 3 * r + c, k] = field_hess[r, c]
        return field

    return block_hessian_field

