"""3D simplex noise and its analytic derivatives, as Warp functions.

Only ``@wp.func`` lives here: no arrays are allocated and nothing is launched.

Definition (Perlin 2001, in the form of Stefan Gustavson's public-domain
``SimplexNoise.java``, 2012)
------------------------------------------------------------------
Skew ``p`` by ``F3 = 1/3``: ``p' = p + F3 (p_x + p_y + p_z) (1, 1, 1)``. The
integer cell ``i = floor(p')`` and the position in it ``a = p' - i`` pick one
of the cube's six tetrahedra (simplices) by the order of ``a``'s components:
its corners are ``i``, ``i + e1``, ``i + e2`` and ``i + (1, 1, 1)``, where
``e1`` is the unit step along the largest component of ``a`` and ``e2`` adds
the second largest (ties broken as Gustavson's code does). Unskewed by
``G3 = 1/6``, the offsets from the corners to ``p`` are

    d_0 = a - G3 (a_x + a_y + a_z) (1, 1, 1),
    d_1 = d_0 - e1 + G3,   d_2 = d_0 - e2 + 2 G3,   d_3 = d_0 - 1 + 3 G3

(the same numbers as Gustavson's ``x0 = xin - (i - t)``, computed from the
small ``a`` so that no large coordinate is subtracted twice). Each corner
has one of the 12 cube-edge gradients ``g_c`` and contributes

    n_c = t_c^4 (g_c . d_c),   t_c = max(r^2 - |d_c|^2, 0),

and the noise is ``K (n_0 + n_1 + n_2 + n_3)``.

Derivatives (``s = g . d``, ``grad t = -2 d``; per corner, then summed and
scaled by ``K``):

    grad n  = t^4 g - 8 t^3 s d
    hess n  = 48 t^2 s d d^T - 8 t^3 (d g^T + g d^T) - 8 t^3 s I
    d_m hess n = (48 t^2 g_m - 192 t s d_m) d d^T + 48 t^2 d_m (d g^T + g d^T)
               + 48 t^2 s (d e_m^T + e_m d^T) - 8 t^3 (g e_m^T + e_m g^T)
               + (48 t^2 s d_m - 8 t^3 g_m) I

All of them vanish where ``t_c`` reaches 0, up to the third derivative.

The two hashes and the radius
-----------------------------
* Reference (``seeded == 0``), Gustavson's code exactly: Perlin's permutation
  ``P``, ``g = grad3[P[i + P[j + P[k]]] mod 12]`` with ``i, j, k`` reduced to
  0..255, ``r^2 = 0.6`` and ``K = 32``. One octave at frequency 1 equals his
  ``SimplexNoise.noise(x, y, z)`` to float32 rounding.
* Seeded (``seeded == 1``): the corner's lattice coordinates hashed as in
  :mod:`perlin_warp.noise` (spread multipliers, ``mix32``), the 12 gradients
  chosen uniformly (``(h >> 8) * 12 >> 24``), ``r^2 = 0.5`` and
  ``K = 76.88075`` (``CONTINUOUS_SCALE``).

Why two radii. A corner's sphere of influence ``|d| < r`` must end inside the
simplices that have that corner, or the contribution is cut off where ``p``
crosses into a simplex without it. ``r^2 = 0.5`` is the largest radius for
which it does (Gustavson and McEwan's psrdnoise, JCGT 2022): the noise is then
C3 everywhere, as smooth as Perlin's quintic fade makes Perlin noise. With
Gustavson's ``r^2 = 0.6`` the value and the gradient jump across simplex
faces. Measured on 200,000 random face points, one octave
(``benchmarks/bench_noise_simplex_faces.py``, 2026-12-16): the value jumps by
up to 6.4e-3 (0.3% of its range; 99th percentile 2.9e-3), the gradient by up
to 0.35 lattice units (6% of the largest gradient, 6.1; 99th percentile
0.17), so a height field displaced by the default 0.2 feature sizes creases
by up to 3.9 degrees (99th percentile 1.5) along simplex faces, and
differences, Hessians, erosion (which sums gradients) and curl inherit the
jumps. With ``r^2 = 0.5`` what is left is float32 rounding (2e-6 in the
value, 1e-5 in the gradient). The look is nearly the same: both have a mean
gradient magnitude of 2.82 lattice units, standard deviations 0.43 (0.6) and
0.39 (0.5). Decision: the seeded hash, new code with no reference output to
reproduce, uses the continuous radius; ``seed=None`` keeps Gustavson's
numbers, for compatibility with his code.

``K`` for ``r^2 = 0.5`` is ``1 / max``, the largest value any choice of the
12 gradients can produce (a corner's best choice makes ``g . d`` the sum of
the two largest ``|d_a|``; the maximum over positions in a simplex, found
numerically, is 0.0130071572 at ``a = (0, 0.8331, 0.1669)``): the seeded
noise stays in [-1, 1] and reaches it. The same rule gives 32.7 for
``r^2 = 0.6``, close to Gustavson's 32 (his noise stays within +-0.979).

Contract
--------
* Range: [-1, 1] for the seeded hash, about [-0.98, 0.98] for the reference.
* Float32. The skew is split into an exact integer part and a part below 3
  (``simplex_corners``), so the position in the simplex, and the value, have
  errors of order 1e-7 (times the gradient) for any ``|p| < 2^24``: the
  input's own rounding is the only error that grows with ``|p|``. CPU and
  CUDA may differ in the last bits.
* Not periodic (the skewed lattice does not tile along the axes; ``Noise``
  refuses ``period`` with ``basis="simplex"``).
"""

import warp as wp

from .noise import gradient_vector, mix32

_F3 = wp.constant(1.0 / 3.0)
_G3 = wp.constant(1.0 / 6.0)
REFERENCE_RADIUS2 = 0.6
REFERENCE_SCALE = 32.0
CONTINUOUS_RADIUS2 = 0.5
# 1 / 0.01300715718285935: the largest |value| any gradient choice reaches with r^2 = 0.5 (docstring).
CONTINUOUS_SCALE = 76.88075003182
_REFERENCE_RADIUS2 = wp.constant(REFERENCE_RADIUS2)
_REFERENCE_SCALE = wp.constant(REFERENCE_SCALE)
_CONTINUOUS_RADIUS2 = wp.constant(CONTINUOUS_RADIUS2)
_CONTINUOUS_SCALE = wp.constant(CONTINUOUS_SCALE)

# The same spread multipliers as the seeded Perlin hash (perlin_warp.noise).
_HASH_KX = wp.constant(wp.uint32(73856093))
_HASH_KY = wp.constant(wp.uint32(19349663))
_HASH_KZ = wp.constant(wp.uint32(83492791))


@wp.func
def reference_gradient_index(i: int, j: int, k: int, perm: wp.array(dtype=wp.uint8)):
    """Gustavson's ``permMod12[ii + perm[jj + perm[kk]]]`` for the corner ``(i, j, k)``."""
    return int(perm[(i & 255) + int(perm[(j & 255) + int(perm[k & 255])])]) % 12


@wp.func
def seeded_gradient_index(hx: wp.uint32, hy: wp.uint32, hz: wp.uint32, seed: wp.uint32):
    """One of the 12 gradients, uniformly (to 2^-24), from the spread coordinates ``i K1, j K2, k K3`` of a corner."""
    h = mix32(hx ^ hy ^ hz ^ seed)
    return int(((h >> wp.uint32(8)) * wp.uint32(12)) >> wp.uint32(24))


@wp.func
def corner_gradient_indices(
    i: int, j: int, k: int, e1: wp.vec3i, e2: wp.vec3i, seed: wp.uint32, seeded: int, perm: wp.array(dtype=wp.uint8)
):
    """Gradient indices (0..11) of the corners ``(i, j, k) + (0, e1, e2, 1)``."""
    h0 = int(0)
    h1 = int(0)
    h2 = int(0)
    h3 = int(0)
    if seeded == 0:
        h0 = reference_gradient_index(i, j, k, perm)
        h1 = reference_gradient_index(i + e1[0], j + e1[1], k + e1[2], perm)
        h2 = reference_gradient_index(i + e2[0], j + e2[1], k + e2[2], perm)
        h3 = reference_gradient_index(i + 1, j + 1, k + 1, perm)
    else:
        # (i + 1) K = i K + K (mod 2^32): one multiply per axis for all four corners.
        hx = wp.uint32(i) * _HASH_KX
        hy = wp.uint32(j) * _HASH_KY
        hz = wp.uint32(k) * _HASH_KZ
        h0 = seeded_gradient_index(hx, hy, hz, seed)
        h1 = seeded_gradient_index(
            hx + wp.where(e1[0] != 0, _HASH_KX, wp.uint32(0)),
            hy + wp.where(e1[1] != 0, _HASH_KY, wp.uint32(0)),
            hz + wp.where(e1[2] != 0, _HASH_KZ, wp.uint32(0)),
            seed,
        )
        h2 = seeded_gradient_index(
            hx + wp.where(e2[0] != 0, _HASH_KX, wp.uint32(0)),
            hy + wp.where(e2[1] != 0, _HASH_KY, wp.uint32(0)),
            hz + wp.where(e2[2] != 0, _HASH_KZ, wp.uint32(0)),
            seed,
        )
        h3 = seeded_gradient_index(hx + _HASH_KX, hy + _HASH_KY, hz + _HASH_KZ, seed)
    return h0, h1, h2, h3


@wp.func
def simplex_cell(p: wp.vec3, seed: wp.uint32, seeded: int, perm: wp.array(dtype=wp.uint8)):
    """Offsets ``d_0 .. d_3`` from the corners of ``p``'s simplex to ``p``, and their gradient indices (0..11)."""
    # The skew p + F3 (p_x + p_y + p_z), split exactly into an integer and a
    # small part: p = P + f with P = floor(p) (f in [0, 1)^3 is exact), and
    # F3 sum(P) = q + r/3 with r = sum(P) - 3q in {0, 1, 2}. Only numbers below
    # 3 are rounded, so the position in the cell has the same error for any
    # |p|. sum(P), q and r are integers (in int32: each |P_i| < 2^24, but
    # their sum reaches 3 * 2^24, past float32's exact integers, and in float
    # arithmetic it rounded: the wrong simplex wherever |sum(P)| >= 2^24).
    px = wp.floor(p[0])
    py = wp.floor(p[1])
    pz = wp.floor(p[2])
    whole = int(px) + int(py) + int(pz)
    q = whole / 3  # (Warp's integer division rounds toward zero: one down for a negative remainder)
    r = whole - 3 * q
    q = q - wp.where(r < 0, 1, 0)
    r = r + wp.where(r < 0, 3, 0)
    c = (float(r) + (p[0] - px) + (p[1] - py) + (p[2] - pz)) * _F3
    sx = (p[0] - px) + c
    sy = (p[1] - py) + c
    sz = (p[2] - pz) + c
    fx = wp.floor(sx)
    fy = wp.floor(sy)
    fz = wp.floor(sz)
    ax = sx - fx
    ay = sy - fy
    az = sz - fz
    # Gustavson's decision tree (a_x - a_y = x0 - y0), without branches: with
    # xy = (a_x >= a_y), xz = (a_x >= a_z), yz = (a_y >= a_z), its six leaves
    # (ties included) are e1 = (xy & xz, !xy & yz, !xz & !yz) and
    # e2 = (xy | xz, !xy | yz, !xz | !yz).
    xy = wp.where(ax >= ay, 1, 0)
    xz = wp.where(ax >= az, 1, 0)
    yz = wp.where(ay >= az, 1, 0)
    e1 = wp.vec3i(xy & xz, (1 - xy) & yz, (1 - xz) & (1 - yz))
    e2 = wp.vec3i(xy | xz, (1 - xy) | yz, (1 - xz) | (1 - yz))
    t = (ax + ay + az) * _G3
    d0 = wp.vec3(ax - t, ay - t, az - t)
    d1 = d0 - wp.vec3(float(e1[0]), float(e1[1]), float(e1[2])) + wp.vec3(_G3)
    d2 = d0 - wp.vec3(float(e2[0]), float(e2[1]), float(e2[2])) + wp.vec3(2.0 * _G3)
    d3 = d0 - wp.vec3(1.0 - 3.0 * _G3)
    i = int(px) + q + int(fx)
    j = int(py) + q + int(fy)
    k = int(pz) + q + int(fz)
    h0, h1, h2, h3 = corner_gradient_indices(i, j, k, e1, e2, seed, seeded, perm)
    return d0, d1, d2, d3, h0, h1, h2, h3


@wp.func
def simplex_corners(
    p: wp.vec3,
    seed: wp.uint32,
    seeded: int,
    perm: wp.array(dtype=wp.uint8),
    gradients: wp.array(dtype=wp.vec3),
):
    """Offsets ``d_0 .. d_3`` from the corners of ``p``'s simplex to ``p``, and the corners' gradients ``g_0 .. g_3``.

    ``gradients`` is Perlin's 16-vector table, whose first 12 entries are
    Gustavson's ``grad3`` in his order.
    """
    d0, d1, d2, d3, h0, h1, h2, h3 = simplex_cell(p, seed, seeded, perm)
    return d0, d1, d2, d3, gradients[h0], gradients[h1], gradients[h2], gradients[h3]


@wp.func
def simplex_corners_arithmetic(p: wp.vec3, seed: wp.uint32, seeded: int, perm: wp.array(dtype=wp.uint8)):
    """:func:`simplex_corners` with the gradients by :func:`perlin_warp.noise.gradient_vector` (the same, no table)."""
    d0, d1, d2, d3, h0, h1, h2, h3 = simplex_cell(p, seed, seeded, perm)
    return (d0, d1, d2, d3, gradient_vector(wp.uint32(h0)), gradient_vector(wp.uint32(h1)),
            gradient_vector(wp.uint32(h2)), gradient_vector(wp.uint32(h3)))


@wp.func
def radius2(seeded: int):
    """``r^2``: Gustavson's 0.6 for the reference hash, the continuous 0.5 for the seeded one."""
    return wp.where(seeded == 0, _REFERENCE_RADIUS2, _CONTINUOUS_RADIUS2)


@wp.func
def scale(seeded: int):
    """``K``: Gustavson's 32 for the reference hash, ``CONTINUOUS_SCALE`` for the seeded one."""
    return wp.where(seeded == 0, _REFERENCE_SCALE, _CONTINUOUS_SCALE)


@wp.func
def corner_value(d: wp.vec3, g: wp.vec3, r2: float):
    t = wp.max(r2 - wp.dot(d, d), 0.0)
    t2 = t * t
    return t2 * t2 * wp.dot(g, d)


@wp.func
def corner_gradient(d: wp.vec3, g: wp.vec3, r2: float):
    t = wp.max(r2 - wp.dot(d, d), 0.0)
    t2 = t * t
    s = wp.dot(g, d)
    return t2 * t2 * s, t2 * t2 * g - (8.0 * t2 * t * s) * d


@wp.func
def corner_hessian(d: wp.vec3, g: wp.vec3, r2: float):
    t = wp.max(r2 - wp.dot(d, d), 0.0)
    t2 = t * t
    t3 = t2 * t
    s = wp.dot(g, d)
    value = t2 * t2 * s
    gradient = t2 * t2 * g - (8.0 * t3 * s) * d
    dg = wp.outer(d, g)
    hessian = (48.0 * t2 * s) * wp.outer(d, d) - (8.0 * t3) * (dg + wp.transpose(dg)) - wp.diag(wp.vec3(8.0 * t3 * s))
    return value, gradient, hessian


@wp.func
def corner_third_slice(d: wp.vec3, g: wp.vec3, t: float, s: float, m: int):
    """``d hess n_c / d p_m`` of one corner (module docstring)."""
    t2 = t * t
    t3 = t2 * t
    e = wp.vec3(0.0)
    e[m] = 1.0
    dg = wp.outer(d, g)
    de = wp.outer(d, e)
    ge = wp.outer(g, e)
    return (
        (48.0 * t2 * g[m] - 192.0 * t * s * d[m]) * wp.outer(d, d)
        + (48.0 * t2 * d[m]) * (dg + wp.transpose(dg))
        + (48.0 * t2 * s) * (de + wp.transpose(de))
        - (8.0 * t3) * (ge + wp.transpose(ge))
        + wp.diag(wp.vec3(48.0 * t2 * s * d[m] - 8.0 * t3 * g[m]))
    )


@wp.func
def corner_third(d: wp.vec3, g: wp.vec3, r2: float):
    value, gradient, hessian = corner_hessian(d, g, r2)
    t = wp.max(r2 - wp.dot(d, d), 0.0)
    s = wp.dot(g, d)
    return value, gradient, hessian, corner_third_slice(d, g, t, s, 0), corner_third_slice(d, g, t, s, 1), corner_third_slice(d, g, t, s, 2)


@wp.func
def simplex(
    p: wp.vec3,
    seed: wp.uint32,
    seeded: int,
    perm: wp.array(dtype=wp.uint8),
    gradients: wp.array(dtype=wp.vec3),
):
    """Simplex noise at ``p`` (lattice units), value only; see the module docstring for the hashes and radii."""
    d0, d1, d2, d3, g0, g1, g2, g3 = simplex_corners(p, seed, seeded, perm, gradients)
    return value_of_corners(d0, d1, d2, d3, g0, g1, g2, g3, seeded)


@wp.func
def value_of_corners(d0: wp.vec3, d1: wp.vec3, d2: wp.vec3, d3: wp.vec3, g0: wp.vec3, g1: wp.vec3, g2: wp.vec3,
                     g3: wp.vec3, seeded: int):
    """The noise of the simplex corners' offsets ``d_c`` and gradients ``g_c`` (:func:`simplex_corners`)."""
    r2 = radius2(seeded)
    total = corner_value(d0, g0, r2) + corner_value(d1, g1, r2) + corner_value(d2, g2, r2) + corner_value(d3, g3, r2)
    return scale(seeded) * total


@wp.func
def gradient_of_corners(d0: wp.vec3, d1: wp.vec3, d2: wp.vec3, d3: wp.vec3, g0: wp.vec3, g1: wp.vec3, g2: wp.vec3,
                        g3: wp.vec3, seeded: int):
    """:func:`value_of_corners` and its gradient (lattice units)."""
    r2 = radius2(seeded)
    v0, n0 = corner_gradient(d0, g0, r2)
    v1, n1 = corner_gradient(d1, g1, r2)
    v2, n2 = corner_gradient(d2, g2, r2)
    v3, n3 = corner_gradient(d3, g3, r2)
    k = scale(seeded)
    return k * (v0 + v1 + v2 + v3), k * (n0 + n1 + n2 + n3)


@wp.func
def simplex_gradient(
    p: wp.vec3,
    seed: wp.uint32,
    seeded: int,
    perm: wp.array(dtype=wp.uint8),
    gradients: wp.array(dtype=wp.vec3),
):
    """Simplex noise at ``p`` and its gradient (lattice units), from one pass over the 4 corners."""
    d0, d1, d2, d3, g0, g1, g2, g3 = simplex_corners(p, seed, seeded, perm, gradients)
    return gradient_of_corners(d0, d1, d2, d3, g0, g1, g2, g3, seeded)


@wp.func
def simplex_hessian(
    p: wp.vec3,
    seed: wp.uint32,
    seeded: int,
    perm: wp.array(dtype=wp.uint8),
    gradients: wp.array(dtype=wp.vec3),
):
    """Simplex noise at ``p``, its gradient and its (symmetric) Hessian, lattice units."""
    d0, d1, d2, d3, g0, g1, g2, g3 = simplex_corners(p, seed, seeded, perm, gradients)
    return hessian_of_corners(d0, d1, d2, d3, g0, g1, g2, g3, seeded)


@wp.func
def hessian_of_corners(d0: wp.vec3, d1: wp.vec3, d2: wp.vec3, d3: wp.vec3, g0: wp.vec3, g1: wp.vec3, g2: wp.vec3,
                       g3: wp.vec3, seeded: int):
    """:func:`gradient_of_corners` and the Hessian (lattice units)."""
    r2 = radius2(seeded)
    v0, n0, h0 = corner_hessian(d0, g0, r2)
    v1, n1, h1 = corner_hessian(d1, g1, r2)
    v2, n2, h2 = corner_hessian(d2, g2, r2)
    v3, n3, h3 = corner_hessian(d3, g3, r2)
    k = scale(seeded)
    return k * (v0 + v1 + v2 + v3), k * (n0 + n1 + n2 + n3), k * (h0 + h1 + h2 + h3)


@wp.func
def simplex_third(
    p: wp.vec3,
    seed: wp.uint32,
    seeded: int,
    perm: wp.array(dtype=wp.uint8),
    gradients: wp.array(dtype=wp.vec3),
):
    """:func:`simplex_hessian` and ``dh_a = d hessian / d p_a`` (lattice units), as :func:`perlin_warp.noise.perlin_third`."""
    d0, d1, d2, d3, g0, g1, g2, g3 = simplex_corners(p, seed, seeded, perm, gradients)
    r2 = radius2(seeded)
    v0, n0, h0, a0, b0, c0 = corner_third(d0, g0, r2)
    v1, n1, h1, a1, b1, c1 = corner_third(d1, g1, r2)
    v2, n2, h2, a2, b2, c2 = corner_third(d2, g2, r2)
    v3, n3, h3, a3, b3, c3 = corner_third(d3, g3, r2)
    k = scale(seeded)
    return (
        k * (v0 + v1 + v2 + v3),
        k * (n0 + n1 + n2 + n3),
        k * (h0 + h1 + h2 + h3),
        k * (a0 + a1 + a2 + a3),
        k * (b0 + b1 + b2 + b3),
        k * (c0 + c1 + c2 + c3),
    )


@wp.func
def simplex_arithmetic(p: wp.vec3, period: wp.vec3i, seed: wp.uint32, seeded: int, perm: wp.array(dtype=wp.uint8)):
    """:func:`simplex` with the gradients by arithmetic, for loops clang vectorises (:mod:`perlin_warp._noise_blocks`).

    In Perlin's signature: the period is unused (simplex noise does not tile).
    """
    d0, d1, d2, d3, g0, g1, g2, g3 = simplex_corners_arithmetic(p, seed, seeded, perm)
    return value_of_corners(d0, d1, d2, d3, g0, g1, g2, g3, seeded)


@wp.func
def simplex_gradient_arithmetic(p: wp.vec3, period: wp.vec3i, seed: wp.uint32, seeded: int,
                                perm: wp.array(dtype=wp.uint8)):
    """:func:`simplex_gradient` as :func:`simplex_arithmetic` is :func:`simplex`."""
    d0, d1, d2, d3, g0, g1, g2, g3 = simplex_corners_arithmetic(p, seed, seeded, perm)
    return gradient_of_corners(d0, d1, d2, d3, g0, g1, g2, g3, seeded)


@wp.func
def simplex_hessian_arithmetic(p: wp.vec3, period: wp.vec3i, seed: wp.uint32, seeded: int,
                               perm: wp.array(dtype=wp.uint8)):
    """:func:`simplex_hessian` as :func:`simplex_arithmetic` is :func:`simplex`."""
    d0, d1, d2, d3, g0, g1, g2, g3 = simplex_corners_arithmetic(p, seed, seeded, perm)
    return hessian_of_corners(d0, d1, d2, d3, g0, g1, g2, g3, seeded)
