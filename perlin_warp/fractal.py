"""Fractal noise fields with exact derivatives, as ``@wp.func`` for kernels of your own (and the library's).

A field is the octave sum of a basis (:mod:`perlin_warp.octaves`: fbm,
ridged, turbulence, erosion of Perlin or simplex noise), looked up at
``x + offset``, optionally domain-warped (:mod:`perlin_warp.domain_warp`).
Pass ``prm = perlin_warp.warp_params(noise, device)`` (a :class:`NoiseParams`)
and call, at a world point ``x``:

* ``fractal(x, prm)`` -> value;
* ``fractal_gradient(x, prm)`` -> ``(value, gradient)``;
* ``fractal_hessian(x, prm)`` -> ``(value, gradient, hessian)`` (``wp.mat33``,
  symmetric);
* ``fractal_of`` / ``fractal_gradient_of`` / ``fractal_hessian_of`` ``(x, prm,
  kind, seeded)``: the same with the fractal type (FBM, RIDGED, TURBULENCE,
  EROSION) and the hash kind (0 reference, 1 seeded) given; pass constants
  and the compiler drops the branches of the other types;
* ``curl_noise(x, prm)`` -> the curl vector, ``curl_noise_jacobian(x, prm)`` ->
  ``(curl, jacobian)`` (:func:`perlin_warp.curl`'s field).

Everything else (basis, warp, octaves, ...) is read from ``prm`` at run time,
so one kernel serves every :class:`perlin_warp.Noise`; the price is that it
compiles every variant (a few seconds on the CPU). Derivatives are in world
units: Hessians and the curl's Jacobian are an octave's frequency squared
(resp. once) times lattice-unit terms, so float32 holds them for octave
frequencies within 1e-18 .. 1e18 per unit
(:data:`perlin_warp.params.HESSIAN_FREQUENCIES`, which the library's own
entry points check; your kernels get inf or 0 beyond).

Differentiating with ``wp.Tape``
--------------------------------
Warp's reverse mode cannot follow the octave loops (their state is
overwritten every octave), so each function above carries an exact adjoint
(``wp.func_grad``) built from the analytic derivatives:

* ``fractal``, ``fractal_of``: ``adj_x += adj_value * grad``.
* ``fractal_gradient(_of)``: ``adj_x += adj_value * grad + hess adj_gradient``,
  so losses on normals or slopes differentiate exactly too.
* ``fractal_hessian(_of)``: as ``fractal_gradient``; the Hessian output is not
  differentiated (that needs third derivatives of the field): its adjoint is
  dropped.
* ``curl_noise``: ``adj_x += J^T adj_curl``; ``curl_noise_jacobian``: the same,
  the Jacobian output's adjoint is dropped.

No adjoint flows into ``prm`` (the noise parameters are not differentiable).
Where a derivative does not exist (the kinks of ``|n|`` in turbulence and
ridged noise, the ridged weight's clamp, cell faces for the Hessian of
eroded Perlin noise, simplex faces of ``seed=None`` simplex noise) the
one-sided conventions of :mod:`perlin_warp.octaves` apply.

Library kernels use :mod:`perlin_warp._specialize`, which picks the basis,
erosion and warp when the kernel is generated (one Warp module per
combination, built on first use) instead of reading them at run time.
"""

from __future__ import annotations

from typing import NamedTuple

import warp as wp

from . import _once
from .domain_warp import rows, warp_functions
from .octaves import (
    BASIS_NAMES,
    EROSION,
    FBM,
    PERLIN,
    RIDGED,
    SIMPLEX,
    TURBULENCE,
    NoiseParams,
    octave_contribution,
    octave_fade,
    octave_seed,
    octave_shift,
    octave_sums,
)

__all__ = [
    "EROSION",
    "FBM",
    "PERLIN",
    "RIDGED",
    "SIMPLEX",
    "TURBULENCE",
    "NoiseParams",
    "curl_noise",
    "curl_noise_jacobian",
    "fractal",
    "fractal_gradient",
    "fractal_gradient_of",
    "fractal_hessian",
    "fractal_hessian_of",
    "fractal_of",
    "octave_contribution",
    "octave_fade",
    "octave_seed",
    "octave_shift",
]

# Channel c of a noise has the seed base + c * step (as perlin_warp._noise_struct.noise_params).
CHANNEL_SEED_STEP = 0x9E3779B9
_CHANNEL_SEED_STEP = wp.constant(wp.uint32(CHANNEL_SEED_STEP))
# The curl's vector potential uses channels 1, 2, 3 (always the seeded hash).
CURL_CHANNELS = (1, 2, 3)


class FieldFunctions(NamedTuple):
    """One field variant; each a ``@wp.func`` of ``(x, prm, kind, seeded, seed)`` at world point ``x``.

    ``value`` -> value, ``gradient`` -> ``(value, gradient)``, ``hessian`` ->
    ``(value, gradient, hessian)``; ``seed`` is the field's seed (``prm.seed``
    for the noise itself, :func:`channel_seed` for its channels).
    """

    value: object
    gradient: object
    hessian: object


@wp.func
def symmetrized(h: wp.mat33):
    """``(h + h^T) / 2``: symmetric to the last bit (products like ``M^T H M``, and fused multiply-adds,
    round differently above and below the diagonal), so that the curl's divergence cancels exactly."""
    return 0.5 * (h + wp.transpose(h))


@_once.cache
def field_functions(basis: int, erosion: bool, warped: bool) -> FieldFunctions:
    """The field of ``basis`` with (``erosion``) the erosion sum and (``warped``) the domain warp, built once."""
    sums = octave_sums(basis)
    if erosion:
        sum_value, sum_gradient, sum_hessian = sums.erosion_value, sums.erosion_gradient, sums.erosion_hessian
    else:
        sum_value, sum_gradient, sum_hessian = sums.value, sums.gradient, sums.hessian
    warp_point, warp_jacobian, warp_hessian = warp_functions(basis)
    name = f"{BASIS_NAMES[basis]}{'_erosion' if erosion else ''}{'_warped' if warped else ''}"

    @wp.func(name=f"{name}_field_value")
    def value(x: wp.vec3, prm: NoiseParams, kind: int, seeded: int, seed: wp.uint32):
        z = x + prm.offset
        if wp.static(warped):
            z = warp_point(z, prm, seed)
        return sum_value(z, prm, kind, seeded, seed, prm.active_octaves, prm.normalization)

    @wp.func(name=f"{name}_field_gradient")
    def gradient(x: wp.vec3, prm: NoiseParams, kind: int, seeded: int, seed: wp.uint32):
        z = x + prm.offset
        if wp.static(warped):
            y, m = warp_jacobian(z, prm, seed)
            v, g = sum_gradient(y, prm, kind, seeded, seed, prm.active_octaves, prm.normalization)
            return v, wp.transpose(m) * g
        return sum_gradient(z, prm, kind, seeded, seed, prm.active_octaves, prm.normalization)

    @wp.func(name=f"{name}_field_hessian")
    def hessian(x: wp.vec3, prm: NoiseParams, kind: int, seeded: int, seed: wp.uint32):
        z = x + prm.offset
        if wp.static(warped):
            y, m, h0, h1, h2 = warp_hessian(z, prm, seed)
            v, g, h = sum_hessian(y, prm, kind, seeded, seed, prm.active_octaves, prm.normalization)
            mt = wp.transpose(m)
            return v, mt * g, symmetrized(mt * h * m + g[0] * h0 + g[1] * h1 + g[2] * h2)
        v, g, h = sum_hessian(z, prm, kind, seeded, seed, prm.active_octaves, prm.normalization)
        return v, g, symmetrized(h)

    return FieldFunctions(value, gradient, hessian)


def _dispatch(order: int):
    """A ``@wp.func`` of ``(x, prm, kind, seeded, seed)`` that picks the field variant of ``prm`` at run time."""
    pp, pw_, pe, pew, sp, sw, se, sew = (
        field_functions(basis, erosion, warped)[order]
        for basis in (int(PERLIN), int(SIMPLEX))
        for erosion in (False, True)
        for warped in (False, True)
    )

    @wp.func(name=f"field_dispatch_{FieldFunctions._fields[order]}")
    def dispatch(x: wp.vec3, prm: NoiseParams, kind: int, seeded: int, seed: wp.uint32):
        warped = prm.warp_octaves > 0
        if prm.basis == SIMPLEX:
            if kind == EROSION:
                if warped:
                    return sew(x, prm, kind, seeded, seed)
                return se(x, prm, kind, seeded, seed)
            if warped:
                return sw(x, prm, kind, seeded, seed)
            return sp(x, prm, kind, seeded, seed)
        if kind == EROSION:
            if warped:
                return pew(x, prm, kind, seeded, seed)
            return pe(x, prm, kind, seeded, seed)
        if warped:
            return pw_(x, prm, kind, seeded, seed)
        return pp(x, prm, kind, seeded, seed)

    return dispatch




@wp.func
def channel_seed(seed: wp.uint32, channel: int):
    """Seed of channel ``channel`` of the noise whose ``prm.seed`` is ``seed`` (host: ``noise_params(channel=)``)."""
    return seed + wp.uint32(channel) * _CHANNEL_SEED_STEP


@wp.func
def curl_of_gradients(g1: wp.vec3, g2: wp.vec3, g3: wp.vec3, wavelength: float):
    """``curl psi`` for the potential ``psi = wavelength (h1, h2, h3)`` with these gradients."""
    return wavelength * wp.vec3(g3[1] - g2[2], g1[2] - g3[0], g2[0] - g1[1])


@wp.func
def curl_jacobian_of_hessians(h1: wp.mat33, h2: wp.mat33, h3: wp.mat33, wavelength: float):
    """``d curl psi / dx`` (row i: the gradient of component i) from the potential's Hessians."""
    return wavelength * rows(h3[1] - h2[2], h1[2] - h3[0], h2[0] - h1[1])


# The run-time functions for users' kernels dispatch over every field variant: building those
# @wp.func (parsing 24 variants) took about 0.9 s, so they are made on first use, not at import.
_RUN_TIME_NAMES = (
    "fractal_of", "fractal_gradient_of", "fractal_hessian_of", "fractal", "fractal_gradient", "fractal_hessian",
    "curl_noise", "curl_noise_jacobian",
)


@_once.cache
def _run_time_functions() -> dict:
    """The public run-time ``@wp.func`` (with their adjoints), built once."""
    _value = _dispatch(0)
    _gradient = _dispatch(1)
    _hessian = _dispatch(2)

    @wp.func
    def fractal_of(x: wp.vec3, prm: NoiseParams, kind: int, seeded: int):
        """Fractal noise at world point ``x``, value only, for fractal ``kind`` and hash ``seeded``.

        ``kind`` (FBM, RIDGED, TURBULENCE, EROSION) and ``seeded`` (0 or 1)
        override ``prm.fractal`` and ``prm.seeded``; pass constants for a
        specialised kernel. Exact adjoint (module docstring).
        """
        return _value(x, prm, kind, seeded, prm.seed)


    @wp.func_grad(fractal_of)
    def _adj_fractal_of(x: wp.vec3, prm: NoiseParams, kind: int, seeded: int, adj_value: float):
        v, g = _gradient(x, prm, kind, seeded, prm.seed)
        wp.adjoint[x] += adj_value * g


    @wp.func
    def fractal_gradient_of(x: wp.vec3, prm: NoiseParams, kind: int, seeded: int):
        """Fractal noise at world point ``x`` and its gradient in world units, ``(value, gradient)``.

        The gradient is the exact derivative of :func:`fractal_of`, from one
        corner pass per octave. ``kind`` and ``seeded`` as in :func:`fractal_of`.
        Exact adjoint for both outputs (through the Hessian).
        """
        return _gradient(x, prm, kind, seeded, prm.seed)


    @wp.func_grad(fractal_gradient_of)
    def _adj_fractal_gradient_of(x: wp.vec3, prm: NoiseParams, kind: int, seeded: int, adj_value: float, adj_gradient: wp.vec3):
        v, g, h = _hessian(x, prm, kind, seeded, prm.seed)
        wp.adjoint[x] += adj_value * g + h * adj_gradient


    @wp.func
    def fractal_hessian_of(x: wp.vec3, prm: NoiseParams, kind: int, seeded: int):
        """``(value, gradient, hessian)`` of the fractal noise at world point ``x`` (world units; hessian symmetric).

        ``kind`` and ``seeded`` as in :func:`fractal_of`. The adjoint carries the
        value's and the gradient's adjoints exactly and drops the Hessian's.
        """
        return _hessian(x, prm, kind, seeded, prm.seed)


    @wp.func_grad(fractal_hessian_of)
    def _adj_fractal_hessian_of(
        x: wp.vec3, prm: NoiseParams, kind: int, seeded: int, adj_value: float, adj_gradient: wp.vec3, adj_hessian: wp.mat33
    ):
        v, g, h = _hessian(x, prm, kind, seeded, prm.seed)
        wp.adjoint[x] += adj_value * g + h * adj_gradient


    @wp.func
    def fractal(x: wp.vec3, prm: NoiseParams):
        """Fractal noise of ``prm`` at world point ``x``, value only (everything read at run time)."""
        return fractal_of(x, prm, prm.fractal, prm.seeded)


    @wp.func
    def fractal_gradient(x: wp.vec3, prm: NoiseParams):
        """Fractal noise of ``prm`` at world point ``x`` and its gradient (everything read at run time)."""
        return fractal_gradient_of(x, prm, prm.fractal, prm.seeded)


    @wp.func
    def fractal_hessian(x: wp.vec3, prm: NoiseParams):
        """``(value, gradient, hessian)`` of the noise of ``prm`` at world point ``x`` (everything read at run time)."""
        return fractal_hessian_of(x, prm, prm.fractal, prm.seeded)


    @wp.func
    def curl_noise(x: wp.vec3, prm: NoiseParams):
        """Divergence-free noise: the curl of the potential ``(h_1, h_2, h_3) / frequency`` at world point ``x``.

        ``h_c`` is channel ``c`` of the noise (seeded hash, every fractal type,
        basis and warp of ``prm``); dividing by the frequency makes the curl
        dimensionless, of the order of the noise's gradient in lattice units.
        Exact adjoint ``J^T adj`` (module docstring).
        """
        v1, g1 = _gradient(x, prm, prm.fractal, 1, channel_seed(prm.seed, 1))
        v2, g2 = _gradient(x, prm, prm.fractal, 1, channel_seed(prm.seed, 2))
        v3, g3 = _gradient(x, prm, prm.fractal, 1, channel_seed(prm.seed, 3))
        return curl_of_gradients(g1, g2, g3, 1.0 / prm.frequency)


    @wp.func
    def curl_noise_jacobian(x: wp.vec3, prm: NoiseParams):
        """``(curl, jacobian)`` of :func:`curl_noise` at ``x``; ``jacobian[i, j] = d curl_i / d x_j`` (trace 0).

        The adjoint carries the curl's adjoint exactly and drops the Jacobian's.
        """
        v1, g1, h1 = _hessian(x, prm, prm.fractal, 1, channel_seed(prm.seed, 1))
        v2, g2, h2 = _hessian(x, prm, prm.fractal, 1, channel_seed(prm.seed, 2))
        v3, g3, h3 = _hessian(x, prm, prm.fractal, 1, channel_seed(prm.seed, 3))
        wavelength = 1.0 / prm.frequency
        return curl_of_gradients(g1, g2, g3, wavelength), curl_jacobian_of_hessians(h1, h2, h3, wavelength)


    @wp.func_grad(curl_noise)
    def _adj_curl_noise(x: wp.vec3, prm: NoiseParams, adj_curl: wp.vec3):
        v, j = curl_noise_jacobian(x, prm)
        wp.adjoint[x] += wp.transpose(j) * adj_curl


    @wp.func_grad(curl_noise_jacobian)
    def _adj_curl_noise_jacobian(x: wp.vec3, prm: NoiseParams, adj_curl: wp.vec3, adj_jacobian: wp.mat33):
        v, j = curl_noise_jacobian(x, prm)
        wp.adjoint[x] += wp.transpose(j) * adj_curl

    return {name: value for name, value in locals().items() if name in _RUN_TIME_NAMES}


def __getattr__(name: str):
    if name in _RUN_TIME_NAMES:
        return _run_time_functions()[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
