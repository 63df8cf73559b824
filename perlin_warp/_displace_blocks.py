"""The CPU's displacement kernels over blocks of vertices, so that the noise runs on SIMD lanes.

A CPU launch runs its threads one after another, each as scalar code: the
noise of a vertex is about a hundred scalar operations an octave. Here a
thread takes :data:`LANES` consecutive vertices, in three loops:

1. their lookup points (``x + offset``) into a local block;
2. the octave sum: per octave, a loop over the block that computes the
   octave's noise and adds it to each vertex's sums (kept in another local
   block); clang vectorises that loop (8 lanes with AVX2), as it does any
   loop whose iterations only touch local arrays and call no function it
   cannot inline;
3. per vertex, what the one-vertex-a-thread kernel does with the noise
   (:func:`perlin_warp._displace_kernels.finishing_functions`: the same
   function).

The sums take the same operations in the same order as
:mod:`perlin_warp.octaves`' (its :func:`~perlin_warp.octaves.gradient_octave`
and :func:`~perlin_warp.octaves.octave_contribution`), the corners' gradients
by arithmetic instead of a table lookup (:func:`perlin_warp.noise.gradient_vector`:
clang does not vectorise the load of a 3-float struct): the same values,
which ``tests/test_displace_blocks.py`` compares with the scalar kernels.
Fields of Perlin fbm, turbulence and ridged noise, unwarped, have block
kernels (:func:`supported`); others (simplex, erosion, domain warp) and the
vector and curl displacements run one vertex a thread.
"""

from __future__ import annotations

import warp as wp

from . import _once
from ._displace_kernels import __name__ as _KERNELS_MODULE
from ._displace_kernels import finishing_functions
from ._specialize import FieldKind, specialized_module
from .noise import perlin_arithmetic, perlin_gradient_arithmetic
from .octaves import EROSION, PERLIN, NoiseParams, gradient_octave, octave_contribution, octave_fade, octave_seed, octave_shift

# Vertices a thread. Above Warp's loop unrolling limit (16) on purpose: clang does not vectorise a loop
# Warp has unrolled.
LANES = wp.constant(32)
_Block3 = wp.types.matrix(shape=(3, LANES), dtype=wp.float32)
# Per vertex: the sum, its gradient, and the ridged weight and its gradient.
_Block8 = wp.types.matrix(shape=(8, LANES), dtype=wp.float32)
MODES = ("normal", "constant")


def supported(kind: FieldKind | None) -> bool:
    """Whether fields of ``kind`` have block kernels: Perlin fbm, turbulence or ridged noise, not warped."""
    return kind is not None and kind.basis == int(PERLIN) and not kind.warped and kind.fractal != int(EROSION)


@_once.cache
def displace_block_kernel(mode: str, kind: FieldKind, seeded: int, analytic: bool, masked: bool = False,
                          jacobian: bool = False):
    """The block kernel displacing along the normals (``mode="normal"``) or a direction (``"constant"``).

    Launched over ``ceil(vertices / LANES)`` threads (its arrays sliced to
    a chunk of vertices, as :func:`perlin_warp._launch.launch_rows` with
    ``items_per_thread=LANES`` does); its arguments are the union of the
    two one-vertex kernels' (:func:`perlin_warp._displace_kernels.displace_kernels`):
    ``valid_in`` and ``shape_in`` unused for ``"constant"``, ``direction``
    for ``"normal"``. ``kind`` must be :func:`supported`.
    """
    if mode not in MODES or not supported(kind):
        raise ValueError(f"no block kernel for mode={mode!r}, kind={kind!r}")
    jacobian = bool(jacobian and analytic)
    variant = ("_analytic" if analytic else "_value") + ("_masked" if masked else "") + ("_jacobian" if jacobian else "")
    module = specialized_module(_KERNELS_MODULE, kind, seeded, f"{variant}_blocks_{mode}")
    along_normals_rest, along_direction_rest = finishing_functions(analytic, masked, jacobian)
    fractal = kind.fractal

    @wp.kernel(module=module)
    def displace_blocks(
        # inputs
        points_in: wp.array(dtype=wp.vec3),
        normals_in: wp.array(dtype=wp.vec3),
        valid_in: wp.array(dtype=wp.int8),
        shape_in: wp.array(dtype=wp.vec3),
        prm: NoiseParams,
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
        block = wp.tid()
        n = points_in.shape[0]
        first = block * LANES
        z = _Block3()
        for k in range(LANES):
            p = points_in[wp.min(first + k, n - 1)] + prm.offset  # (a block's tail: the last vertex again, not written)
            z[0, k] = p[0]
            z[1, k] = p[1]
            z[2, k] = p[2]
        sums = _Block8()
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
                    v, g = perlin_gradient_arithmetic(q, period, seed, seeded, prm.perm)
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
                    term, weight = octave_contribution(perlin_arithmetic(q, period, seed, seeded, prm.perm), amp_k,
                                                       sums[4, k], prm.ridge_offset, fractal)
                    sums[0, k] = sums[0, k] + term
                    sums[4, k] = weight
            freq *= prm.lacunarity
            wavelength *= prm.inverse_lacunarity
            amp *= prm.gain
            period = period * prm.period_growth
        for k in range(LANES):
            i = first + k
            if i < n:
                h = sums[0, k] * prm.normalization
                g = wp.vec3(sums[1, k], sums[2, k], sums[3, k]) * prm.normalization
                if wp.static(mode == "normal"):
                    along_normals_rest(i, points_in[i], h, g, normals_in, valid_in, shape_in, amplitude, midlevel,
                                       add_points, mask_in, mask_gradient_in, moved_out, normals_out, heights_out,
                                       jacobians_out)
                else:
                    along_direction_rest(i, points_in[i], h, g, normals_in, direction, amplitude, midlevel,
                                         add_points, mask_in, mask_gradient_in, moved_out, normals_out, heights_out,
                                         jacobians_out)

    return displace_blocks
