"""Fractal sums of Perlin noise with exact chain-rule gradients (``@wp.func`` only).

With octave ``k = 0 .. K-1`` at frequency ``f_k = frequency * lacunarity^k``
and amplitude ``a_k = gain^k``, the octave noise is

    n_k(x) = perlin(f_k (x + offset) + shift_k),   grad n_k = f_k (grad perlin)(...)

where ``shift_0 = 0`` and ``shift_k`` (k >= 1) is a fixed irrational shift, so
the octaves' lattices never line up (otherwise every octave would vanish at
the origin). In seeded mode each octave also gets its own seed. The sums are
divided by ``A = sum_k a_k`` so that every fractal keeps the range of a single
octave, whatever the number of octaves:

* ``fbm``:        ``F = sum_k a_k n_k / A``, in about [-1, 1];
  ``grad F = sum_k a_k grad n_k / A``.
* ``turbulence``: ``T = sum_k a_k |n_k| / A``, in [0, 1];
  ``grad T = sum_k a_k sgn(n_k) grad n_k / A``. ``|n|`` has a kink where
  ``n_k = 0``; there the octave's gradient is taken as 0, the mean of the two
  one-sided gradients (a set of measure zero: creases of the pattern).
* ``ridged`` (Musgrave's ridged multifractal, libnoise's weighting):
  ``r_k = (ridge_offset - |n_k|)^2 * w_k`` with ``w_0 = 1`` and
  ``w_{k+1} = clamp(2 r_k, 0, 1)``; ``R = sum_k a_k r_k / A``, in [0, 1] for
  ``ridge_offset = 1``. Its gradient follows the chain rule through the
  weights, ``grad r_k = -2 (ridge_offset - |n_k|) sgn(n_k) grad n_k w_k
  + (ridge_offset - |n_k|)^2 grad w_k`` with ``grad w_{k+1} = 2 grad r_k``
  inside the clamp and 0 outside it; the same kink convention applies.

Anti-aliasing (used by displacement, off for :func:`perlin_warp.sample`):
each octave's amplitude is further multiplied by a weight that falls
linearly from 1 at wavelength ``fade_full`` to 0 at ``fade_zero``; octaves
at or below ``fade_zero`` (and all finer ones) are skipped. The weights do not
depend on position, so the gradient stays exact. The normaliser ``A`` keeps
the unfaded sum, so fading removes detail without rescaling what remains.
The host works out how many octaves remain (``active_octaves``) and the
weight as an affine function of the wavelength, so the octave loop has no
division and no early exit.

Specialisation: :func:`fractal_of` and :func:`fractal_gradient_of` take the
fractal type and the hash kind as arguments. The library's kernels pass
them as compile-time constants (one kernel module per combination), so the
compiler drops the unused branches and their registers; :func:`fractal` and
:func:`fractal_gradient` read both from the parameters at run time, for
kernels of your own.

Periodic noise scales the lattice period with the octave: with an integer
lacunarity ``L``, octave k repeats every ``P_0 L^k`` cells, i.e. every world
period of octave 0.
"""

import warp as wp

from .noise import mix32, perlin, perlin_gradient

FBM = wp.constant(0)
RIDGED = wp.constant(1)
TURBULENCE = wp.constant(2)

# Irrational steps between octave lattices (in lattice units of each octave).
_OCTAVE_SHIFT = wp.constant(wp.vec3(3.14159265, 2.71828183, 1.41421356))
# 2^32 / golden ratio: consecutive octave seeds land far apart before mixing.
_OCTAVE_SEED_STEP = wp.constant(wp.uint32(0x9E3779B9))


@wp.struct
class NoiseParams:
    """Device-side copy of :class:`perlin_warp.Noise` (built by ``perlin_warp._noise_struct.noise_params``)."""

    frequency: float
    octaves: int
    # Octaves actually evaluated (anti-aliasing drops the finest ones).
    active_octaves: int
    lacunarity: float
    gain: float
    fractal: int
    ridge_offset: float
    offset: wp.vec3
    # 0: Perlin's reference permutation ``perm``; 1: seeded hash with ``seed``.
    seeded: int
    seed: wp.uint32
    # Lattice period of octave 0 per axis in cells, 0 = not periodic, and the
    # integer factor it grows by per octave.
    period: wp.vec3i
    period_growth: int
    # 1 / sum of the octave amplitudes.
    normalization: float
    # Anti-aliasing weight of an octave of wavelength l (= 1 / frequency):
    # clamp(l * fade_slope + fade_bias, 0, 1). Disabled: slope 0, bias 1.
    fade_slope: float
    fade_bias: float
    inverse_lacunarity: float
    # Perlin's permutation doubled to 512 entries (bytes), and his 16 gradient vectors.
    perm: wp.array(dtype=wp.uint8)
    gradients: wp.array(dtype=wp.vec3)


@wp.func
def octave_seed(seed: wp.uint32, k: int):
    return mix32(seed + wp.uint32(k) * _OCTAVE_SEED_STEP)


@wp.func
def octave_shift(k: int):
    return float(k) * _OCTAVE_SHIFT


@wp.func
def kink_sign(n: float):
    """Sign of ``n`` with ``kink_sign(0) = 0`` (the mean one-sided slope of ``|n|``)."""
    return wp.where(n > 0.0, 1.0, wp.where(n < 0.0, -1.0, 0.0))


@wp.func
def octave_fade(wavelength: float, prm: NoiseParams):
    """Anti-aliasing weight in [0, 1] of the octave of this wavelength (world units)."""
    return wp.clamp(wavelength * prm.fade_slope + prm.fade_bias, 0.0, 1.0)


@wp.func
def octave_contribution(n: float, amp: float, weight: float, ridge_offset: float, kind: int):
    """One octave's term of the sum and the ridged weight for the next octave.

    Returns ``(amp * term(n), next_weight)``; ``weight`` is only used (and
    only changes) for the ridged fractal (``kind == RIDGED``).
    """
    term = n
    next_weight = weight
    if kind == TURBULENCE:
        term = wp.abs(n)
    elif kind == RIDGED:
        s = ridge_offset - wp.abs(n)
        term = s * s * weight
        next_weight = wp.clamp(2.0 * term, 0.0, 1.0)
    return amp * term, next_weight


@wp.func
def fractal_of(x: wp.vec3, prm: NoiseParams, kind: int, seeded: int):
    """Fractal noise at world point ``x``, value only, for fractal ``kind`` and hash ``seeded``.

    ``kind`` (FBM, RIDGED, TURBULENCE) and ``seeded`` (0 or 1) override
    ``prm.fractal`` and ``prm.seeded``; pass constants to get a specialised
    kernel. Warp's reverse mode cannot follow this loop (its state is
    overwritten each octave); ``perlin_warp._tape`` unrolls the same steps
    for ``wp.Tape``.
    """
    q = x + prm.offset
    freq = prm.frequency
    wavelength = 1.0 / prm.frequency
    amp = float(1.0)
    weight = float(1.0)
    period = prm.period
    total = float(0.0)
    for k in range(prm.active_octaves):
        n = perlin(q * freq + octave_shift(k), period, octave_seed(prm.seed, k), seeded, prm.perm, prm.gradients)
        term, weight = octave_contribution(n, amp * octave_fade(wavelength, prm), weight, prm.ridge_offset, kind)
        total += term
        freq *= prm.lacunarity
        wavelength *= prm.inverse_lacunarity
        amp *= prm.gain
        period = period * prm.period_growth
    return total * prm.normalization


@wp.func
def fractal_gradient_of(x: wp.vec3, prm: NoiseParams, kind: int, seeded: int):
    """Fractal noise at world point ``x`` and its gradient in world units.

    Returns ``(value, gradient)`` from one corner pass per octave; the
    gradient is the exact derivative of :func:`fractal_of` (module
    docstring). ``kind`` and ``seeded`` as in :func:`fractal_of`.
    """
    q = x + prm.offset
    freq = prm.frequency
    wavelength = 1.0 / prm.frequency
    amp = float(1.0)
    weight = float(1.0)
    weight_grad = wp.vec3(0.0)
    period = prm.period
    total = float(0.0)
    total_grad = wp.vec3(0.0)
    for k in range(prm.active_octaves):
        amp_k = amp * octave_fade(wavelength, prm)
        n, g = perlin_gradient(q * freq + octave_shift(k), period, octave_seed(prm.seed, k), seeded, prm.perm, prm.gradients)
        g = g * freq
        if kind == FBM:
            total += amp_k * n
            total_grad += amp_k * g
        elif kind == TURBULENCE:
            total += amp_k * wp.abs(n)
            total_grad += (amp_k * kink_sign(n)) * g
        else:
            s = prm.ridge_offset - wp.abs(n)
            r = s * s * weight
            r_grad = (-2.0 * s * kink_sign(n) * weight) * g + (s * s) * weight_grad
            total += amp_k * r
            total_grad += amp_k * r_grad
            # w = clamp(2r, 0, 1): slope 2 inside, 0 where clamped.
            weight = 2.0 * r
            weight_grad = 2.0 * r_grad
            if weight >= 1.0 or weight <= 0.0:
                weight = wp.clamp(weight, 0.0, 1.0)
                weight_grad = wp.vec3(0.0)
        freq *= prm.lacunarity
        wavelength *= prm.inverse_lacunarity
        amp *= prm.gain
        period = period * prm.period_growth
    return total * prm.normalization, total_grad * prm.normalization


@wp.func
def fractal(x: wp.vec3, prm: NoiseParams):
    """Fractal noise of ``prm`` at world point ``x``, value only (type and hash read at run time)."""
    return fractal_of(x, prm, prm.fractal, prm.seeded)


@wp.func
def fractal_gradient(x: wp.vec3, prm: NoiseParams):
    """Fractal noise of ``prm`` at world point ``x`` and its gradient (type and hash read at run time)."""
    return fractal_gradient_of(x, prm, prm.fractal, prm.seeded)
