"""The noise of fractal fields over blocks of points, so that clang runs it on SIMD lanes (the CPU's kernels).

A CPU launch runs its threads one after another, each as scalar code: the
noise of a point is about a hundred scalar operations an octave. The CPU's
displacement and sampling kernels instead take :data:`LANES` consecutive
points a thread: their lookup points (``x + offset``) into a local block
(:func:`lookup_points`), then the field (:func:`block_field_function`) by its
octave sums (:func:`block_sums_function`):
per octave, a loop over the block that computes the octave's noise and adds
it to each point's sums (in another local block). clang vectorises that loop
(8 lanes with AVX2), as it does any loop whose iterations only touch local
arrays and call nothing it cannot inline.

The sums take the same operations in the same order as
:mod:`perlin_warp.octaves`' (its :func:`~perlin_warp.octaves.gradient_octave`,
:func:`~perlin_warp.octaves.octave_contribution` and erosion's steps), the
corners' gradients by arithmetic instead of a table lookup
(:func:`perlin_warp.noise.gradient_vector`: clang does not vectorise the load
of a 3-float struct): the same values to float32 rounding. Most are the same
bits; where clang contracts a multiply-add its own way in each kernel
(erosion's slope, a height's ``A (h - midlevel)``, a masked normal) a few
last bits differ. Each kernel gives the same bits run after run on any core
count (a point's lanes do not depend on where its block starts).
``tests/test_displace_blocks.py`` compares them with the one-point-a-thread
kernels. Every field of either basis has block kernels (:func:`supported`):
a domain-warped one sums its three warp fields over the block first.
"""

from __future__ import annotations

import warp as wp

from . import _once
from ._specialize import FieldKind
from .domain_warp import rows, warp_seed
from .noise import perlin_arithmetic, perlin_gradient_arithmetic, perlin_hessian_arithmetic
from .simplex import simplex_arithmetic, simplex_gradient_arithmetic, simplex_hessian_arithmetic
from .octaves import (EROSION, FBM, PERLIN, SIMPLEX, NoiseParams, erosion_gradient_octave, erosion_value_octave,
                      gradient_octave, octave_contribution, octave_fade, octave_seed, octave_shift)

# Points a thread. Above Warp's loop unrolling limit (16) on purpose: clang does not vectorise a loop
# Warp has unrolled.
LANES = wp.constant(32)
Block3 = wp.types.matrix(shape=(3, LANES), dtype=wp.float32)
# Per point: the sum (row 0), its gradient (1-3), then the fractal's own state: the ridged weight and its
# gradient (4, 5-7), or erosion's slope D (4-6) and its Jacobian J (7-15, row by row).
Block16 = wp.types.matrix(shape=(16, LANES), dtype=wp.float32)
# Per point: a field's value (row 0) and gradient (1-3), normalised.
Block4 = wp.types.matrix(shape=(4, LANES), dtype=wp.float32)


# The bases by arithmetic (no gradient table), in Perlin's signature (p, period, seed, seeded, perm).
_BASES = {int(PERLIN): (perlin_arithmetic, perlin_gradient_arithmetic, perlin_hessian_arithmetic),
          int(SIMPLEX): (simplex_arithmetic, simplex_gradient_arithmetic, simplex_hessian_arithmetic)}


def arithmetic_bases(basis: int) -> tuple:
    """``(value, gradient, hessian)`` ``@wp.func`` of ``basis`` by arithmetic (Perlin's signature, no table)."""
    return _BASES[basis]


def supported(kind: FieldKind | None) -> bool:
    """Whether fields of ``kind`` have block kernels: any fractal type of either basis, warped or not."""
    return kind is not None and kind.basis in _BASES


@_once.cache
def block_field_function(kind: FieldKind, seeded: int, analytic: bool):
    """``@wp.func (z, prm, field_seed) -> field``: the field of ``prm`` at a block of lookup points.

    ``z`` (:data:`Block3`): a column of ``x + offset`` per point;
    ``field_seed`` is ``prm.seed``, or a channel's seed
    (:func:`perlin_warp.fractal.channel_seed`). Returns a
    :data:`Block4`: row 0 is :mod:`perlin_warp.fractal`'s value, rows 1-3 its
    gradient (``analytic``; zeros otherwise). A warped ``kind`` (the warp of
    :mod:`perlin_warp.domain_warp`) sums its three warp fields over the
    block, moves the block's points by them, sums the field there and takes
    the gradient through the warp's Jacobian, as the one-point field does.
    """
    if not supported(kind):
        raise ValueError(f"no block sums for kind={kind!r}")
    warped = kind.warped
    field_sums = block_sums_function(kind._replace(warped=False), seeded, analytic)
    # (the warp fields: fbm of the same basis, the seeded hash, as domain_warp's)
    warp_sums = block_sums_function(FieldKind(int(FBM), kind.basis), 1, analytic)
    name = f"block_field_{kind.name}_{'seeded' if seeded else 'reference'}{'_gradient' if analytic else ''}"
    moved = moved_points_function(Block16)

    @wp.func(name=name)
    def block_field(z: Block3, prm: NoiseParams, field_seed: wp.uint32):
        field = Block4()
        if wp.static(warped):
            q0 = warp_sums(z, prm, warp_seed(field_seed, 0), prm.warp_octaves)
            q1 = warp_sums(z, prm, warp_seed(field_seed, 1), prm.warp_octaves)
            q2 = warp_sums(z, prm, warp_seed(field_seed, 2), prm.warp_octaves)
            sums = field_sums(moved(z, q0, q1, q2, prm), prm, field_seed, prm.active_octaves)
            for k in range(LANES):
                field[0, k] = sums[0, k] * prm.normalization
                if wp.static(analytic):
                    g0 = wp.vec3(q0[1, k], q0[2, k], q0[3, k]) * prm.warp_normalization
                    g1 = wp.vec3(q1[1, k], q1[2, k], q1[3, k]) * prm.warp_normalization
                    g2 = wp.vec3(q2[1, k], q2[2, k], q2[3, k]) * prm.warp_normalization
                    m = wp.identity(3, float) + prm.warp * rows(g0, g1, g2)
                    g = wp.transpose(m) * (wp.vec3(sums[1, k], sums[2, k], sums[3, k]) * prm.normalization)
                    for c in range(3):
                        field[1 + c, k] = g[c]
        else:
            sums = field_sums(z, prm, field_seed, prm.active_octaves)
            for k in range(LANES):
                field[0, k] = sums[0, k] * prm.normalization
                if wp.static(analytic):
                    for c in range(3):
                        field[1 + c, k] = sums[1 + c, k] * prm.normalization
        return field

    return block_field


@_once.cache
def moved_points_function(block):
    """``@wp.func (z, q0, q1, q2, prm) -> y``: a block of points moved by its three warp fields' sums.

    ``block``: the type of the warp fields' sums (:data:`Block16`, or the
    Hessian blocks' own), whose row 0 is each point's octave sum before the
    normalisation. ``y = z + prm.warp q``, as :mod:`perlin_warp.domain_warp`'s
    (``q`` normalised by ``prm.warp_normalization``). The blocks are passed
    by value once per thread.
    """

    def moved_points(z, q0, q1, q2, prm):
        y = Block3()
        for k in range(LANES):
            q = wp.vec3(q0[0, k] * prm.warp_normalization, q1[0, k] * prm.warp_normalization,
                        q2[0, k] * prm.warp_normalization)
            moved = wp.vec3(z[0, k], z[1, k], z[2, k]) + prm.warp * q
            for c in range(3):
                y[c, k] = moved[c]
        return y

    # (the annotations set here: this module's are strings, and ``block`` is no name Warp could look up)
    moved_points.__annotations__ = {"z": Block3, "q0": block, "q1": block, "q2": block, "prm": NoiseParams}
    return wp.func(moved_points, name=f"moved_points_{block._shape_[0]}")


@_once.cache
def block_sums_function(kind: FieldKind, seeded: int, analytic: bool):
    """``@wp.func (z, prm, field_seed, octaves) -> sums``: the octave sums of an unwarped field at a block of points.

    ``z`` (:data:`Block3`): a column of lookup points per point; the sum
    takes ``octaves`` octaves of seeds from ``field_seed`` (a field's own
    ``prm.seed`` and ``prm.active_octaves``, or a warp field's). Returns a
    :data:`Block16` whose row 0 is the octave sum and rows 1-3 its gradient
    (``analytic``), before the normalisation. A block is passed by value
    once per call (2 KB): what clang vectorises is the loop over its columns
    inside each octave.
    """
    if not supported(kind) or kind.warped:
        raise ValueError(f"no block sums for kind={kind!r}")
    fractal = kind.fractal
    erosion = fractal == int(EROSION)
    basis_value, basis_gradient, basis_hessian = _BASES[kind.basis]
    name = f"block_sums_{kind.name}_{'seeded' if seeded else 'reference'}{'_gradient' if analytic else ''}"

    @wp.func(name=name)
    def block_sums(z: Block3, prm: NoiseParams, field_seed: wp.uint32, octaves: int):
        sums = Block16()
        if wp.static(not erosion):
            for k in range(LANES):
                sums[4, k] = 1.0  # (the ridged weight of the first octave)
        # The octave loop of perlin_warp.octaves' sums, the points inside it. (Each value read and written by
        # its own index: a function taking the block would copy it at every call.)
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
                if wp.static(erosion and analytic):
                    v, g, h = basis_hessian(q, period, seed, seeded, prm.perm)
                    jacobian = wp.mat33(sums[7, k], sums[8, k], sums[9, k], sums[10, k], sums[11, k], sums[12, k],
                                        sums[13, k], sums[14, k], sums[15, k])
                    total, total_grad, slope, jacobian = erosion_gradient_octave(
                        v, g, h, freq, amp_k, sums[0, k], wp.vec3(sums[1, k], sums[2, k], sums[3, k]),
                        wp.vec3(sums[4, k], sums[5, k], sums[6, k]), jacobian)
                    sums[0, k] = total
                    for c in range(3):
                        sums[1 + c, k] = total_grad[c]
                        sums[4 + c, k] = slope[c]
                        for r in range(3):
                            sums[7 + 3 * r + c, k] = jacobian[r, c]
                elif wp.static(erosion):
                    v, g = basis_gradient(q, period, seed, seeded, prm.perm)
                    total, slope = erosion_value_octave(v, g, amp_k, sums[0, k],
                                                        wp.vec3(sums[4, k], sums[5, k], sums[6, k]))
                    sums[0, k] = total
                    for c in range(3):
                        sums[4 + c, k] = slope[c]
                elif wp.static(analytic):
                    v, g = basis_gradient(q, period, seed, seeded, prm.perm)
                    total, total_grad, weight, weight_grad = gradient_octave(
                        v, g * freq, amp_k, sums[0, k], wp.vec3(sums[1, k], sums[2, k], sums[3, k]), sums[4, k],
                        wp.vec3(sums[5, k], sums[6, k], sums[7, k]), prm.ridge_offset, fractal)
                    sums[0, k] = total
                    sums[4, k] = weight
                    for c in range(3):
                        sums[1 + c, k] = total_grad[c]
                        sums[5 + c, k] = weight_grad[c]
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
