"""Domain warping with exact derivatives (``@wp.func`` only).

A warped field looks the noise up at a displaced point:

    G(z) = F(y(z)),   y = z + lambda q(z),

with ``z`` the world point (offset added), ``F`` the fractal sum and
``q = (q_0, q_1, q_2)`` three decorrelated fBm fields of the same basis,
frequency, lacunarity and gain, with ``Noise.warp_octaves`` octaves each
(seeded hash, seeds derived from the field's own seed, so every field gets
its own warp). ``lambda = Noise.warp / frequency``: ``warp`` counts
wavelengths of the first octave, and since ``|q| <~ 1`` a warp of 1 moves the
lookup by up to about one feature size.

With ``M = dy/dz = I + lambda J_q`` (row ``m`` of ``J_q`` is ``grad q_m``):

    grad G = M^T grad F(y)
    hess G = M^T hess F(y) M + lambda sum_m (grad F(y))_m hess q_m

so the gradient needs the warp fields' gradients and the Hessian needs their
Hessians. Periodic noise stays periodic (the warp fields have the same
period). ``warp = 0`` is not a special case here: the library then uses the
unwarped kernels (bit-identical to a noise that never had a warp).
"""

from __future__ import annotations

from typing import NamedTuple

import warp as wp

from . import _once
from .noise import mix32
from .octaves import BASIS_NAMES, FBM, NoiseParams, octave_sums

# Steps between the seeds of the three warp fields (before mixing); not the
# octave step, so that no warp field's octave seeds repeat the field's own.
_WARP_SEED_STEP = wp.constant(wp.uint32(0x85EBCA6B))


@wp.func
def warp_seed(seed: wp.uint32, m: int):
    """Seed of warp field ``m`` (0, 1, 2) of the field with ``seed``."""
    return mix32(seed + wp.uint32(m + 1) * _WARP_SEED_STEP)


@wp.func
def rows(a: wp.vec3, b: wp.vec3, c: wp.vec3):
    """The 3x3 matrix with rows ``a, b, c``."""
    return wp.mat33(a[0], a[1], a[2], b[0], b[1], b[2], c[0], c[1], c[2])


class WarpFunctions(NamedTuple):
    """The warp of one basis; each a ``@wp.func`` of ``(z, prm, seed)`` (module docstring).

    ``point`` returns ``y``; ``jacobian`` returns ``(y, M)``; ``hessian``
    returns ``(y, M, lambda hess q_0, lambda hess q_1, lambda hess q_2)``.
    """

    point: object
    jacobian: object
    hessian: object


@_once.cache
def warp_functions(basis: int) -> WarpFunctions:
    """The domain warp of ``basis`` (PERLIN or SIMPLEX), built once."""
    sums = octave_sums(basis)
    sum_value, sum_gradient, sum_hessian = sums.value, sums.gradient, sums.hessian
    name = BASIS_NAMES[basis]

    @wp.func(name=f"{name}_warp_point")
    def point(z: wp.vec3, prm: NoiseParams, seed: wp.uint32):
        q0 = sum_value(z, prm, FBM, 1, warp_seed(seed, 0), prm.warp_octaves, prm.warp_normalization)
        q1 = sum_value(z, prm, FBM, 1, warp_seed(seed, 1), prm.warp_octaves, prm.warp_normalization)
        q2 = sum_value(z, prm, FBM, 1, warp_seed(seed, 2), prm.warp_octaves, prm.warp_normalization)
        return z + prm.warp * wp.vec3(q0, q1, q2)

    @wp.func(name=f"{name}_warp_jacobian")
    def jacobian(z: wp.vec3, prm: NoiseParams, seed: wp.uint32):
        q0, g0 = sum_gradient(z, prm, FBM, 1, warp_seed(seed, 0), prm.warp_octaves, prm.warp_normalization)
        q1, g1 = sum_gradient(z, prm, FBM, 1, warp_seed(seed, 1), prm.warp_octaves, prm.warp_normalization)
        q2, g2 = sum_gradient(z, prm, FBM, 1, warp_seed(seed, 2), prm.warp_octaves, prm.warp_normalization)
        return z + prm.warp * wp.vec3(q0, q1, q2), wp.identity(3, float) + prm.warp * rows(g0, g1, g2)

    @wp.func(name=f"{name}_warp_hessian")
    def hessian(z: wp.vec3, prm: NoiseParams, seed: wp.uint32):
        q0, g0, h0 = sum_hessian(z, prm, FBM, 1, warp_seed(seed, 0), prm.warp_octaves, prm.warp_normalization)
        q1, g1, h1 = sum_hessian(z, prm, FBM, 1, warp_seed(seed, 1), prm.warp_octaves, prm.warp_normalization)
        q2, g2, h2 = sum_hessian(z, prm, FBM, 1, warp_seed(seed, 2), prm.warp_octaves, prm.warp_normalization)
        y = z + prm.warp * wp.vec3(q0, q1, q2)
        m = wp.identity(3, float) + prm.warp * rows(g0, g1, g2)
        return y, m, prm.warp * h0, prm.warp * h1, prm.warp * h2

    return WarpFunctions(point, jacobian, hessian)
