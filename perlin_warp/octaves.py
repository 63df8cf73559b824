"""Octave sums of one noise basis with exact chain-rule derivatives (``@wp.func`` only), and their parameters.

With octave ``k = 0 .. K-1`` at frequency ``f_k = frequency * lacunarity^k``
and amplitude ``a_k = gain^k``, the octave noise at the world point ``z``
(offset already added) is

    n_k = N(f_k z + shift_k),   grad n_k = f_k gamma_k,   hess n_k = f_k^2 Gamma_k,

with ``N`` the basis (Perlin or simplex noise), ``gamma_k`` and ``Gamma_k`` its
gradient and Hessian in the octave's lattice units, ``shift_0 = 0`` and
``shift_k`` (k >= 1) a fixed irrational shift, so the octaves' lattices never
line up (otherwise every octave would vanish at the origin). In seeded mode
each octave also gets its own seed. The sums are divided by ``A = sum_k a_k``
so that every fractal keeps the range of a single octave, whatever the
number of octaves:

* ``fbm``:        ``F = sum_k a_k n_k / A``, within one octave's range (Perlin: +-1.0364);
  ``grad F = sum_k a_k grad n_k / A``, ``hess F = sum_k a_k hess n_k / A``.
* ``turbulence``: ``T = sum_k a_k |n_k| / A``, in [0, 1.0364] (Perlin);
  ``grad T = sum_k a_k sgn(n_k) grad n_k / A`` (likewise the Hessian).
  ``|n|`` has a kink where ``n_k = 0``; there the octave's derivatives are
  taken as ``sgn(0) = 0`` times the smooth ones, the mean of the two one-sided
  gradients (a set of measure zero: creases of the pattern, where the
  Hessian does not exist).
* ``ridged`` (Musgrave's ridged multifractal, libnoise's weighting):
  ``r_k = s_k^2 w_k`` with ``s_k = ridge_offset - |n_k|``, ``w_0 = 1`` and
  ``w_{k+1} = clamp(2 r_k, 0, 1)``; ``R = sum_k a_k r_k / A``, in [0, 1] for
  ``ridge_offset = 1`` (``s`` lies in [-0.0364, 1]); in general in
  ``[0, max(o^2, (1.0364 - o)^2)]`` for ``o = ridge_offset``: under ``o = 0.52``
  the largest values are where ``|n|`` is near 1, not on the ridges. With ``grad s = -sgn(n) grad n``:
  ``grad r = 2 s w grad s + s^2 grad w`` and
  ``hess r = 2 w grad s grad s^T + 2 s w hess s + 2 s (grad s grad w^T + grad w grad s^T) + s^2 hess w``,
  ``grad w_{k+1} = 2 grad r_k`` (and ``hess``) inside the clamp, 0 outside it.
  Besides the kinks of ``|n|``, the Hessian does not exist where ``2 r_k``
  crosses 0 or 1 (the gradient has a kink there).
* ``erosion`` (the "eroded" fBm of terrain generators, after I. Quilez): each
  octave is damped by the slope accumulated so far,
  ``E = sum_k a_k n_k rho_k / A`` with ``rho_k = 1 / (1 + |D_k|^2)`` and
  ``D_k = sum_{j<=k} gamma_j`` (lattice-unit gradients, so the look does not
  depend on the frequency; each octave's own slope counts too). Detail is
  damped everywhere, most where the coarser octaves are steep: slopes get
  smooth, valleys and plateaus keep more detail. ``|E| <= max |n|`` (1.0364 for Perlin). With ``J_k = dD_k/dz = sum_{j<=k} f_j Gamma_j`` (symmetric):
  ``grad rho = -2 rho^2 J D`` and
  ``grad E_k = a_k (f_k gamma_k rho_k + n_k grad rho_k)``, so the gradient
  needs each octave's Hessian; the Hessian
  ``a_k (f_k^2 Gamma_k rho + f_k (gamma_k grad rho^T + grad rho gamma_k^T) + n_k hess rho)``
  with ``hess rho = 8 rho^3 (J D)(J D)^T - 2 rho^2 (J J + sum_m D_m U_m)``,
  ``U_m = sum_{j<=k} f_j^2 dGamma_j/dq_m``, needs third derivatives. Perlin
  noise's third derivatives jump across cell faces (its fade is C2), so
  the Hessian of eroded Perlin noise does too; eroded seeded simplex noise
  (C3) has a continuous Hessian.

Anti-aliasing (used by displacement, off for :func:`perlin_warp.sample`):
each octave's amplitude is further multiplied by a weight that falls
linearly from 1 at wavelength ``fade_full`` to 0 at ``fade_zero``; octaves
at or below ``fade_zero`` (and all finer ones) are skipped. The weights do not
depend on position, so the derivatives stay exact. The normaliser ``A`` keeps
the unfaded sum, so fading removes detail without rescaling what remains.
Erosion's ``D`` takes every evaluated octave's full gradient. The host
works out how many octaves remain (``active_octaves``) and the weight as an
affine function of the wavelength, so the octave loop has no division and
no early exit.

Periodic noise (Perlin basis only) scales the lattice period with the
octave: with an integer lacunarity ``L``, octave k repeats every ``P_0 L^k``
cells, i.e. every world period of octave 0.

Generated code: :func:`octave_sums` builds the sums of one basis, so a kernel
that uses Perlin noise never compiles simplex code (and the reverse). Each
sum takes the fractal type and the hash kind as arguments: the library passes
constants and the compiler drops the other branches. The erosion sums are
separate functions because they need one more derivative per octave.
"""

from __future__ import annotations

from typing import NamedTuple

import warp as wp

from . import _once
from .noise import mix32, perlin, perlin_gradient, perlin_hessian, perlin_third
from .simplex import simplex, simplex_gradient, simplex_hessian, simplex_third

FBM = wp.constant(0)
RIDGED = wp.constant(1)
TURBULENCE = wp.constant(2)
EROSION = wp.constant(3)

PERLIN = wp.constant(0)
SIMPLEX = wp.constant(1)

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
    # PERLIN or SIMPLEX.
    basis: int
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
    # Domain warp: world-space displacement per unit of warp noise (Noise.warp
    # wavelengths of octave 0), the warp fields' evaluated octaves (0: no
    # warp) and 1 / their amplitude sum.
    warp: float
    warp_octaves: int
    warp_normalization: float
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
    """One octave's term of the fbm / ridged / turbulence sum and the ridged weight for the next octave.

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
def gradient_octave(n: float, g: wp.vec3, amp: float, total: float, total_grad: wp.vec3, weight: float,
                    weight_grad: wp.vec3, ridge_offset: float, kind: int):
    """One octave ``(n, g)`` (value, world gradient) added to the fbm / turbulence / ridged sum and its gradient.

    Returns the new ``(total, total_grad, weight, weight_grad)``; the ridged
    weight and its gradient only change for ``kind == RIDGED``.
    """
    if kind == FBM:
        total += amp * n
        total_grad += amp * g
    elif kind == TURBULENCE:
        total += amp * wp.abs(n)
        total_grad += (amp * kink_sign(n)) * g
    else:
        s = ridge_offset - wp.abs(n)
        r = s * s * weight
        r_grad = (-2.0 * s * kink_sign(n) * weight) * g + (s * s) * weight_grad
        total += amp * r
        total_grad += amp * r_grad
        # w = clamp(2r, 0, 1): slope 2 inside, 0 where clamped.
        weight = 2.0 * r
        weight_grad = 2.0 * r_grad
        if weight >= 1.0 or weight <= 0.0:
            weight = wp.clamp(weight, 0.0, 1.0)
            weight_grad = wp.vec3(0.0)
    return total, total_grad, weight, weight_grad


@wp.func(inline=True)  # (forced: clang left the ridged branch a call, which stops the block loop's vectoriser)
def hessian_octave(n: float, g: wp.vec3, h: wp.mat33, amp: float, total: float, total_grad: wp.vec3,
                   total_hess: wp.mat33, weight: float, weight_grad: wp.vec3, weight_hess: wp.mat33,
                   ridge_offset: float, kind: int):
    """One octave ``(n, g, h)`` (value, world gradient and Hessian) added to the fbm / turbulence / ridged sums.

    Returns the new ``(total, total_grad, total_hess, weight, weight_grad,
    weight_hess)``; the ridged weight and its derivatives only change for
    ``kind == RIDGED``.
    """
    if kind == FBM:
        total += amp * n
        total_grad += amp * g
        total_hess += amp * h
    elif kind == TURBULENCE:
        sign = amp * kink_sign(n)
        total += amp * wp.abs(n)
        total_grad += sign * g
        total_hess += sign * h
    else:
        sign = kink_sign(n)
        s = ridge_offset - wp.abs(n)
        s_grad = -sign * g
        r = s * s * weight
        r_grad = (2.0 * s * weight) * s_grad + (s * s) * weight_grad
        cross = wp.outer(s_grad, weight_grad)
        r_hess = (
            (2.0 * weight) * wp.outer(s_grad, s_grad)
            - (2.0 * s * weight * sign) * h
            + (2.0 * s) * (cross + wp.transpose(cross))
            + (s * s) * weight_hess
        )
        total += amp * r
        total_grad += amp * r_grad
        total_hess += amp * r_hess
        # w = clamp(2r, 0, 1): slope 2 inside, 0 where clamped. (Its derivatives scaled by that slope, not
        # chosen by a branch or a select of vectors: the block loops' vectoriser takes neither.)
        weight = 2.0 * r
        slope = wp.where(weight >= 1.0 or weight <= 0.0, 0.0, 2.0)
        weight = wp.clamp(weight, 0.0, 1.0)
        weight_grad = slope * r_grad
        weight_hess = slope * r_hess
    return total, total_grad, total_hess, weight, weight_grad, weight_hess


@wp.func
def erosion_value_octave(n: float, g: wp.vec3, amp: float, total: float, slope: wp.vec3):
    """One octave ``(n, g)`` (value, lattice-unit gradient) of the erosion sum: ``(total, slope D)`` after it."""
    slope += g
    total += amp * n / (1.0 + wp.dot(slope, slope))
    return total, slope


@wp.func
def erosion_gradient_octave(n: float, g: wp.vec3, h: wp.mat33, freq: float, amp: float, total: float,
                            total_grad: wp.vec3, slope: wp.vec3, slope_jacobian: wp.mat33):
    """One octave ``(n, g, h)`` (lattice units) of the erosion sum and its gradient (module docstring).

    Returns the new ``(total, total_grad, slope D, its Jacobian J)``.
    """
    slope += g
    slope_jacobian += freq * h
    rho = 1.0 / (1.0 + wp.dot(slope, slope))
    rho_grad = (-2.0 * rho * rho) * (slope_jacobian * slope)
    total += amp * n * rho
    total_grad += amp * ((freq * rho) * g + n * rho_grad)
    return total, total_grad, slope, slope_jacobian


# Simplex noise does not tile: these adapters give it Perlin's signature (the period is unused).
@wp.func
def _simplex_value(p: wp.vec3, period: wp.vec3i, seed: wp.uint32, seeded: int, perm: wp.array(dtype=wp.uint8), gradients: wp.array(dtype=wp.vec3)):
    return simplex(p, seed, seeded, perm, gradients)


@wp.func
def _simplex_gradient(p: wp.vec3, period: wp.vec3i, seed: wp.uint32, seeded: int, perm: wp.array(dtype=wp.uint8), gradients: wp.array(dtype=wp.vec3)):
    return simplex_gradient(p, seed, seeded, perm, gradients)


@wp.func
def _simplex_hessian(p: wp.vec3, period: wp.vec3i, seed: wp.uint32, seeded: int, perm: wp.array(dtype=wp.uint8), gradients: wp.array(dtype=wp.vec3)):
    return simplex_hessian(p, seed, seeded, perm, gradients)


@wp.func
def _simplex_third(p: wp.vec3, period: wp.vec3i, seed: wp.uint32, seeded: int, perm: wp.array(dtype=wp.uint8), gradients: wp.array(dtype=wp.vec3)):
    return simplex_third(p, seed, seeded, perm, gradients)


BASIS_NAMES = {int(PERLIN): "perlin", int(SIMPLEX): "simplex"}
# value, value+gradient, +Hessian, +third derivatives; all of (p, period, seed, seeded, perm, gradients).
_BASES = {
    int(PERLIN): (perlin, perlin_gradient, perlin_hessian, perlin_third),
    int(SIMPLEX): (_simplex_value, _simplex_gradient, _simplex_hessian, _simplex_third),
}


def basis_functions(basis: int) -> tuple:
    """``(value, value+gradient, +Hessian, +third)`` of ``basis``, each of ``(p, period, seed, seeded, perm, gradients)``."""
    return _BASES[basis]


class OctaveSums(NamedTuple):
    """The sums of one basis; each a ``@wp.func`` of ``(z, prm, kind, seeded, seed, octaves, normalization)``.

    ``z`` is the world point with the offset added, ``kind`` FBM, RIDGED or
    TURBULENCE (the erosion sums ignore it), ``seed`` the field's seed (its
    octaves' seeds derive from it), ``octaves`` how many to evaluate and
    ``normalization`` ``1 / A``. ``value`` returns the value, ``gradient``
    ``(value, gradient)``, ``hessian`` ``(value, gradient, hessian)``, in world
    units.
    """

    value: object
    gradient: object
    hessian: object
    erosion_value: object
    erosion_gradient: object
    erosion_hessian: object


@_once.cache
def octave_sums(basis: int) -> OctaveSums:
    """The octave sums of ``basis`` (PERLIN or SIMPLEX), built once (module docstring)."""
    basis_value, basis_gradient, basis_hessian, basis_third = basis_functions(basis)
    name = BASIS_NAMES[basis]

    @wp.func(name=f"{name}_sum_value")
    def sum_value(z: wp.vec3, prm: NoiseParams, kind: int, seeded: int, seed: wp.uint32, octaves: int, normalization: float):
        freq = prm.frequency
        wavelength = 1.0 / prm.frequency
        amp = float(1.0)
        weight = float(1.0)
        period = prm.period
        total = float(0.0)
        for k in range(octaves):
            n = basis_value(z * freq + octave_shift(k), period, octave_seed(seed, k), seeded, prm.perm, prm.gradients)
            term, weight = octave_contribution(n, amp * octave_fade(wavelength, prm), weight, prm.ridge_offset, kind)
            total += term
            freq *= prm.lacunarity
            wavelength *= prm.inverse_lacunarity
            amp *= prm.gain
            period = period * prm.period_growth
        return total * normalization

    @wp.func(name=f"{name}_sum_gradient")
    def sum_gradient(z: wp.vec3, prm: NoiseParams, kind: int, seeded: int, seed: wp.uint32, octaves: int, normalization: float):
        freq = prm.frequency
        wavelength = 1.0 / prm.frequency
        amp = float(1.0)
        weight = float(1.0)
        weight_grad = wp.vec3(0.0)
        period = prm.period
        total = float(0.0)
        total_grad = wp.vec3(0.0)
        for k in range(octaves):
            amp_k = amp * octave_fade(wavelength, prm)
            n, g = basis_gradient(z * freq + octave_shift(k), period, octave_seed(seed, k), seeded, prm.perm, prm.gradients)
            total, total_grad, weight, weight_grad = gradient_octave(n, g * freq, amp_k, total, total_grad, weight,
                                                                     weight_grad, prm.ridge_offset, kind)
            freq *= prm.lacunarity
            wavelength *= prm.inverse_lacunarity
            amp *= prm.gain
            period = period * prm.period_growth
        return total * normalization, total_grad * normalization

    @wp.func(name=f"{name}_sum_hessian")
    def sum_hessian(z: wp.vec3, prm: NoiseParams, kind: int, seeded: int, seed: wp.uint32, octaves: int, normalization: float):
        freq = prm.frequency
        wavelength = 1.0 / prm.frequency
        amp = float(1.0)
        weight = float(1.0)
        weight_grad = wp.vec3(0.0)
        weight_hess = wp.mat33(0.0)
        period = prm.period
        total = float(0.0)
        total_grad = wp.vec3(0.0)
        total_hess = wp.mat33(0.0)
        for k in range(octaves):
            amp_k = amp * octave_fade(wavelength, prm)
            n, g, h = basis_hessian(z * freq + octave_shift(k), period, octave_seed(seed, k), seeded, prm.perm, prm.gradients)
            total, total_grad, total_hess, weight, weight_grad, weight_hess = hessian_octave(
                n, g * freq, h * (freq * freq), amp_k, total, total_grad, total_hess, weight, weight_grad, weight_hess,
                prm.ridge_offset, kind)
            freq *= prm.lacunarity
            wavelength *= prm.inverse_lacunarity
            amp *= prm.gain
            period = period * prm.period_growth
        return total * normalization, total_grad * normalization, total_hess * normalization

    @wp.func(name=f"{name}_erosion_value")
    def erosion_value(z: wp.vec3, prm: NoiseParams, kind: int, seeded: int, seed: wp.uint32, octaves: int, normalization: float):
        freq = prm.frequency
        wavelength = 1.0 / prm.frequency
        amp = float(1.0)
        period = prm.period
        slope = wp.vec3(0.0)
        total = float(0.0)
        for k in range(octaves):
            n, g = basis_gradient(z * freq + octave_shift(k), period, octave_seed(seed, k), seeded, prm.perm, prm.gradients)
            total, slope = erosion_value_octave(n, g, amp * octave_fade(wavelength, prm), total, slope)
            freq *= prm.lacunarity
            wavelength *= prm.inverse_lacunarity
            amp *= prm.gain
            period = period * prm.period_growth
        return total * normalization

    @wp.func(name=f"{name}_erosion_gradient")
    def erosion_gradient(z: wp.vec3, prm: NoiseParams, kind: int, seeded: int, seed: wp.uint32, octaves: int, normalization: float):
        freq = prm.frequency
        wavelength = 1.0 / prm.frequency
        amp = float(1.0)
        period = prm.period
        slope = wp.vec3(0.0)  # D
        slope_jacobian = wp.mat33(0.0)  # J = dD/dz
        total = float(0.0)
        total_grad = wp.vec3(0.0)
        for k in range(octaves):
            amp_k = amp * octave_fade(wavelength, prm)
            n, g, h = basis_hessian(z * freq + octave_shift(k), period, octave_seed(seed, k), seeded, prm.perm, prm.gradients)
            total, total_grad, slope, slope_jacobian = erosion_gradient_octave(n, g, h, freq, amp_k, total, total_grad,
                                                                               slope, slope_jacobian)
            freq *= prm.lacunarity
            wavelength *= prm.inverse_lacunarity
            amp *= prm.gain
            period = period * prm.period_growth
        return total * normalization, total_grad * normalization

    @wp.func(name=f"{name}_erosion_hessian")
    def erosion_hessian(z: wp.vec3, prm: NoiseParams, kind: int, seeded: int, seed: wp.uint32, octaves: int, normalization: float):
        freq = prm.frequency
        wavelength = 1.0 / prm.frequency
        amp = float(1.0)
        period = prm.period
        slope = wp.vec3(0.0)
        slope_jacobian = wp.mat33(0.0)
        # U_m = d J / d z_m
        ux = wp.mat33(0.0)
        uy = wp.mat33(0.0)
        uz = wp.mat33(0.0)
        total = float(0.0)
        total_grad = wp.vec3(0.0)
        total_hess = wp.mat33(0.0)
        for k in range(octaves):
            amp_k = amp * octave_fade(wavelength, prm)
            n, g, h, tx, ty, tz = basis_third(z * freq + octave_shift(k), period, octave_seed(seed, k), seeded, prm.perm, prm.gradients)
            freq2 = freq * freq
            slope += g
            slope_jacobian += freq * h
            ux += freq2 * tx
            uy += freq2 * ty
            uz += freq2 * tz
            rho = 1.0 / (1.0 + wp.dot(slope, slope))
            jd = slope_jacobian * slope
            rho_grad = (-2.0 * rho * rho) * jd
            rho_hess = (8.0 * rho * rho * rho) * wp.outer(jd, jd) - (2.0 * rho * rho) * (
                slope_jacobian * slope_jacobian + slope[0] * ux + slope[1] * uy + slope[2] * uz
            )
            cross = wp.outer(g, rho_grad)
            total += amp_k * n * rho
            total_grad += amp_k * ((freq * rho) * g + n * rho_grad)
            total_hess += amp_k * ((freq2 * rho) * h + freq * (cross + wp.transpose(cross)) + n * rho_hess)
            freq *= prm.lacunarity
            wavelength *= prm.inverse_lacunarity
            amp *= prm.gain
            period = period * prm.period_growth
        return total * normalization, total_grad * normalization, total_hess * normalization

    return OctaveSums(sum_value, sum_gradient, sum_hessian, erosion_value, erosion_gradient, erosion_hessian)
