"""Improved Perlin noise in 3D and its analytic gradient, as Warp functions.

Only ``@wp.func`` lives here: no arrays are allocated and nothing is launched.

Definition
----------
Let ``p`` be a point in lattice units, ``i = floor(p)`` its cell and
``f = p - i`` in ``[0, 1)^3`` the position inside the cell. Each of the eight
corners ``c`` in ``{0, 1}^3`` carries a gradient ``g_c`` (one of Perlin's 16
vectors, chosen by hashing ``i + c``) and the linear ramp

    d_c(f) = g_c . (f - c).

With the quintic fade ``s(t) = 6t^5 - 15t^4 + 10t^3`` and ``u = s(f_x)``,
``v = s(f_y)``, ``w = s(f_z)``, the noise is the trilinear blend

    n(p) = sum_c W_c d_c,   W_c = S_x(c_x) S_y(c_y) S_z(c_z),
    S_x(0) = 1 - u,  S_x(1) = u   (likewise for y and z).

Evaluated as nested lerps: along x ``a_yz = lerp(d_0yz, d_1yz, u)``, then along
y ``b_z = lerp(a_0z, a_1z, v)``, then ``n = lerp(b_0, b_1, w)``.

Gradient (derived here, checked by the tests)
---------------------------------------------
Inside a cell ``grad f = I``, so ``grad d_c = g_c`` and the product rule gives

    grad n = sum_c W_c g_c  +  sum_c d_c grad W_c.

The first term is the trilinear blend of the corner gradients with the same
weights as the value. In the second, only the factor of ``W_c`` along axis
``a`` depends on ``p_a``, and ``d S_a(1)/dp_a = s'(f_a) = -d S_a(0)/dp_a``,
so the corner pairs along ``a`` enter as differences:

    dn/dx += s'(f_x) * bilerp_{v,w}( d_1yz - d_0yz )
    dn/dy += s'(f_y) * lerp_w( a_1z - a_0z )
    dn/dz += s'(f_z) * ( b_1 - b_0 )

with ``s'(t) = 30 t^2 (t - 1)^2``. Each difference is the *later* corner minus
the *earlier* one; the widely copied trilinear-expansion derivation flips the
sign of one such term, which the central-difference and ``wp.Tape`` tests
would catch here. Since ``s'`` vanishes at 0 and 1, the gradient is continuous
across cell faces (the value is C2 there).

Higher derivatives (Hessian, third derivatives)
-----------------------------------------------
Write ``L`` for the lerp along an axis (weight ``s(f_a)``), ``D`` for the
later-minus-earlier difference along it, and ``Op_XYZ`` (each letter L or D,
x first) for the nested operation over the 8 corners. Then
``sum_c d^alpha W_c phi_c = P_alpha Op_alpha(phi)`` with D along the
differentiated axes and ``P_alpha = prod_a s^(alpha_a)(f_a)`` (``s^(0) = 1``),
and because every ramp is linear,

    d^alpha n = P_alpha Op_alpha(d) + sum_b alpha_b P_{alpha - e_b} Op_{alpha - e_b}(g)_b.

For example ``n_xx = s''_x Op_DLL(d) + 2 s'_x Op_DLL(g)_x`` and
``n_xy = s'_x s'_y Op_DDL(d) + s'_y Op_LDL(g)_x + s'_x Op_DLL(g)_y``.
:func:`lerp_diff_tree` gives all eight ``Op`` of the corner values at once.
``s''(t) = 60 t (t - 1)(2t - 1)`` vanishes at 0 and 1 too, so the Hessian is
continuous everywhere; the third derivative ``60 (6t^2 - 6t + 1)`` of the
fade is 60 at both ends, so third derivatives jump across cell faces.

Lattice hashes
--------------
* Reference (``seeded == 0``): Perlin's permutation ``P`` (512 entries, the
  256 doubled) and ``h = P[P[P[x] + y] + z] & 15`` with ``x, y, z`` reduced to
  0..255. With unit frequency this reproduces his Java ``noise(x, y, z)``.
* Seeded (``seeded == 1``): ``h = mix32(x*K1 ^ y*K2 ^ z*K3 ^ seed) >> 28`` on
  32-bit unsigned integers, with a full-avalanche 32-bit mixer, so every seed
  gives an independent, uniform choice among the same 16 gradients.

Both hashes first reduce the corner index modulo the lattice period per axis
(0 = not periodic); the reduction is floor-modulo, so the noise tiles exactly
for negative coordinates too.

Contract
--------
* Range: [-1.0364, 1.0364], the exact extrema of 3D improved noise (reached
  where all eight corners' gradients point at the point, near (0.355, 0.5,
  0.519) of a cell: Perlin's own table has such cells, and a seeded lattice
  has about one in 5e8); 0 at every lattice point, where the gradient is the
  corner's vector and the Hessian is 0.
* Float32 throughout. For ``|p| < 2^10`` lattice units the value's absolute
  error against a float64 evaluation is of order 1e-6; it grows like
  ``ulp(|p|)`` (about ``|p| * 6e-8``) and the noise loses all detail beyond
  ``|p| ~ 2^23``. Derivatives: relative errors of order 1e-6 (gradient) and
  1e-5 (Hessian, third derivatives) in the same range. CPU and CUDA may
  differ in the last bits (fused multiply-add).
"""

from typing import Any

import warp as wp

# Odd multipliers that spread the three lattice coordinates over 32 bits
# before mixing (the spatial-hash primes of Teschner et al. 2003).
_HASH_KX = wp.constant(wp.uint32(73856093))
_HASH_KY = wp.constant(wp.uint32(19349663))
_HASH_KZ = wp.constant(wp.uint32(83492791))
# "lowbias32" multipliers (C. Wellons' hash-prospector): bias ~0.17 per bit.
_MIX_M1 = wp.constant(wp.uint32(0x7FEB352D))
_MIX_M2 = wp.constant(wp.uint32(0x846CA68B))


@wp.func
def mix32(h: wp.uint32):
    """Full-avalanche bijection of 32-bit unsigned integers."""
    h = h ^ (h >> wp.uint32(16))
    h = h * _MIX_M1
    h = h ^ (h >> wp.uint32(15))
    h = h * _MIX_M2
    h = h ^ (h >> wp.uint32(16))
    return h


@wp.func
def fade(t: float):
    """Perlin's quintic ``6t^5 - 15t^4 + 10t^3``: C2 blend weight on [0, 1]."""
    return t * t * t * (t * (t * 6.0 - 15.0) + 10.0)


@wp.func
def fade_derivative(t: float):
    """``d fade / dt = 30 t^2 (t - 1)^2``; zero at both ends of the cell."""
    s = t * (t - 1.0)
    return 30.0 * s * s


@wp.func
def fade_second_derivative(t: float):
    """``d^2 fade / dt^2 = 60 t (t - 1) (2t - 1)``; zero at both ends of the cell."""
    return 60.0 * t * (t - 1.0) * (2.0 * t - 1.0)


@wp.func
def fade_third_derivative(t: float):
    """``d^3 fade / dt^3 = 60 (6t^2 - 6t + 1)``: 60 at both ends, so third derivatives jump at cell faces."""
    return 60.0 * (t * (6.0 * t - 6.0) + 1.0)


@wp.func
def floor_mod(i: int, period: int):
    """``i`` reduced to ``[0, period)`` (for ``period > 0``), also for negative ``i``.

    ``period <= 0`` means "not periodic" and returns ``i`` unchanged.
    """
    r = i
    if period > 0:
        r = i % period
        if r < 0:
            r = r + period
    return r


@wp.func
def seeded_corner(hx: wp.uint32, hy: wp.uint32, hz: wp.uint32):
    """Gradient index 0..15 from the spread coordinates of a corner (top 4 bits of the mix)."""
    return mix32(hx ^ hy ^ hz) >> wp.uint32(28)


@wp.func
def corner_hashes(
    cell: wp.vec3i,
    period: wp.vec3i,
    seed: wp.uint32,
    seeded: int,
    perm: wp.array(dtype=wp.uint8),
):
    """Gradient indices (0..15) of the 8 corners of ``cell``, order ``h_xyz``.

    ``period`` per axis in lattice cells (0 = not periodic); ``perm`` is
    Perlin's 512-entry table (bytes), used only when ``seeded == 0``.
    """
    x0 = floor_mod(cell[0], period[0])
    y0 = floor_mod(cell[1], period[1])
    z0 = floor_mod(cell[2], period[2])
    x1 = floor_mod(cell[0] + 1, period[0])
    y1 = floor_mod(cell[1] + 1, period[1])
    z1 = floor_mod(cell[2] + 1, period[2])

    h000 = wp.uint32(0)
    h100 = wp.uint32(0)
    h010 = wp.uint32(0)
    h110 = wp.uint32(0)
    h001 = wp.uint32(0)
    h101 = wp.uint32(0)
    h011 = wp.uint32(0)
    h111 = wp.uint32(0)
    if seeded == 0:
        # Perlin's nested lookups; & 255 also wraps negative cells (two's complement).
        # The table holds bytes: a quarter of the cache lines of int32 entries
        # (measured faster on the CPU and on an H100: benchmarks/RESULTS.md).
        px0 = int(perm[x0 & 255])
        px1 = int(perm[x1 & 255])
        a00 = int(perm[px0 + (y0 & 255)])
        a10 = int(perm[px1 + (y0 & 255)])
        a01 = int(perm[px0 + (y1 & 255)])
        a11 = int(perm[px1 + (y1 & 255)])
        h000 = wp.uint32(perm[a00 + (z0 & 255)]) & wp.uint32(15)
        h100 = wp.uint32(perm[a10 + (z0 & 255)]) & wp.uint32(15)
        h010 = wp.uint32(perm[a01 + (z0 & 255)]) & wp.uint32(15)
        h110 = wp.uint32(perm[a11 + (z0 & 255)]) & wp.uint32(15)
        h001 = wp.uint32(perm[a00 + (z1 & 255)]) & wp.uint32(15)
        h101 = wp.uint32(perm[a10 + (z1 & 255)]) & wp.uint32(15)
        h011 = wp.uint32(perm[a01 + (z1 & 255)]) & wp.uint32(15)
        h111 = wp.uint32(perm[a11 + (z1 & 255)]) & wp.uint32(15)
    else:
        hx0 = wp.uint32(x0) * _HASH_KX
        hx1 = wp.uint32(x1) * _HASH_KX
        hy0 = wp.uint32(y0) * _HASH_KY
        hy1 = wp.uint32(y1) * _HASH_KY
        hz0 = wp.uint32(z0) * _HASH_KZ ^ seed
        hz1 = wp.uint32(z1) * _HASH_KZ ^ seed
        h000 = seeded_corner(hx0, hy0, hz0)
        h100 = seeded_corner(hx1, hy0, hz0)
        h010 = seeded_corner(hx0, hy1, hz0)
        h110 = seeded_corner(hx1, hy1, hz0)
        h001 = seeded_corner(hx0, hy0, hz1)
        h101 = seeded_corner(hx1, hy0, hz1)
        h011 = seeded_corner(hx0, hy1, hz1)
        h111 = seeded_corner(hx1, hy1, hz1)
    return h000, h100, h010, h110, h001, h101, h011, h111


@wp.func
def locate(
    p: wp.vec3,
    period: wp.vec3i,
    seed: wp.uint32,
    seeded: int,
    perm: wp.array(dtype=wp.uint8),
):
    """Position of ``p`` inside its lattice cell (x0, y0, z0 in [0, 1)) and the cell's 8 corner hashes."""
    fx = wp.floor(p[0])
    fy = wp.floor(p[1])
    fz = wp.floor(p[2])
    h000, h100, h010, h110, h001, h101, h011, h111 = corner_hashes(
        wp.vec3i(int(fx), int(fy), int(fz)), period, seed, seeded, perm
    )
    return p[0] - fx, p[1] - fy, p[2] - fz, h000, h100, h010, h110, h001, h101, h011, h111


@wp.func
def corner_ramps(
    x0: float,
    y0: float,
    z0: float,
    g000: wp.vec3,
    g100: wp.vec3,
    g010: wp.vec3,
    g110: wp.vec3,
    g001: wp.vec3,
    g101: wp.vec3,
    g011: wp.vec3,
    g111: wp.vec3,
):
    """The corners' linear ramps ``d_c = g_c . (f - c)`` at ``f = (x0, y0, z0)``, order ``d_xyz``."""
    x1 = x0 - 1.0
    y1 = y0 - 1.0
    z1 = z0 - 1.0
    d000 = wp.dot(g000, wp.vec3(x0, y0, z0))
    d100 = wp.dot(g100, wp.vec3(x1, y0, z0))
    d010 = wp.dot(g010, wp.vec3(x0, y1, z0))
    d110 = wp.dot(g110, wp.vec3(x1, y1, z0))
    d001 = wp.dot(g001, wp.vec3(x0, y0, z1))
    d101 = wp.dot(g101, wp.vec3(x1, y0, z1))
    d011 = wp.dot(g011, wp.vec3(x0, y1, z1))
    d111 = wp.dot(g111, wp.vec3(x1, y1, z1))
    return d000, d100, d010, d110, d001, d101, d011, d111


@wp.func
def blend_value(
    x0: float,
    y0: float,
    z0: float,
    g000: wp.vec3,
    g100: wp.vec3,
    g010: wp.vec3,
    g110: wp.vec3,
    g001: wp.vec3,
    g101: wp.vec3,
    g011: wp.vec3,
    g111: wp.vec3,
):
    """The noise inside one cell: ``x0, y0, z0`` in [0, 1) and the corners' gradient vectors."""
    d000, d100, d010, d110, d001, d101, d011, d111 = corner_ramps(x0, y0, z0, g000, g100, g010, g110, g001, g101, g011, g111)

    u = fade(x0)
    v = fade(y0)
    w = fade(z0)
    # lerp written as a + t (b - a): one fused multiply-add each.
    a00 = d000 + u * (d100 - d000)
    a10 = d010 + u * (d110 - d010)
    a01 = d001 + u * (d101 - d001)
    a11 = d011 + u * (d111 - d011)
    b0 = a00 + v * (a10 - a00)
    b1 = a01 + v * (a11 - a01)
    return b0 + w * (b1 - b0)


@wp.func
def blend_value_gradient(
    x0: float,
    y0: float,
    z0: float,
    g000: wp.vec3,
    g100: wp.vec3,
    g010: wp.vec3,
    g110: wp.vec3,
    g001: wp.vec3,
    g101: wp.vec3,
    g011: wp.vec3,
    g111: wp.vec3,
):
    """:func:`blend_value` and its gradient in lattice units (derivation in the module docstring)."""
    d000, d100, d010, d110, d001, d101, d011, d111 = corner_ramps(x0, y0, z0, g000, g100, g010, g110, g001, g101, g011, g111)

    u = fade(x0)
    v = fade(y0)
    w = fade(z0)
    # Differences along x, kept: the value's lerps and dn/dx both use them.
    kx00 = d100 - d000
    kx10 = d110 - d010
    kx01 = d101 - d001
    kx11 = d111 - d011
    a00 = d000 + u * kx00
    a10 = d010 + u * kx10
    a01 = d001 + u * kx01
    a11 = d011 + u * kx11
    ky0 = a10 - a00
    ky1 = a11 - a01
    b0 = a00 + v * ky0
    b1 = a01 + v * ky1
    kz = b1 - b0
    value = b0 + w * kz

    # sum_c W_c g_c: the corner gradients blended like the values.
    e00 = g000 + u * (g100 - g000)
    e10 = g010 + u * (g110 - g010)
    e01 = g001 + u * (g101 - g001)
    e11 = g011 + u * (g111 - g011)
    f0 = e00 + v * (e10 - e00)
    f1 = e01 + v * (e11 - e01)
    blended = f0 + w * (f1 - f0)
    # sum_c d_c grad W_c: later-minus-earlier corner differences along each axis.
    along_x0 = kx00 + v * (kx10 - kx00)
    along_x1 = kx01 + v * (kx11 - kx01)
    along_x = along_x0 + w * (along_x1 - along_x0)
    along_y = ky0 + w * (ky1 - ky0)
    gradient = blended + wp.vec3(
        fade_derivative(x0) * along_x,
        fade_derivative(y0) * along_y,
        fade_derivative(z0) * kz,
    )
    return value, gradient


@wp.func
def cell_corners(
    p: wp.vec3,
    period: wp.vec3i,
    seed: wp.uint32,
    seeded: int,
    perm: wp.array(dtype=wp.uint8),
    gradients: wp.array(dtype=wp.vec3),
):
    """``p``'s position in its cell (x0, y0, z0 in [0, 1)) and the 8 corners' gradient vectors, order ``g_xyz``."""
    x0, y0, z0, h000, h100, h010, h110, h001, h101, h011, h111 = locate(p, period, seed, seeded, perm)
    return (
        x0,
        y0,
        z0,
        gradients[int(h000)],
        gradients[int(h100)],
        gradients[int(h010)],
        gradients[int(h110)],
        gradients[int(h001)],
        gradients[int(h101)],
        gradients[int(h011)],
        gradients[int(h111)],
    )


@wp.func
def perlin(
    p: wp.vec3,
    period: wp.vec3i,
    seed: wp.uint32,
    seeded: int,
    perm: wp.array(dtype=wp.uint8),
    gradients: wp.array(dtype=wp.vec3),
):
    """Improved Perlin noise at ``p`` (lattice units), value only.

    ``gradients`` holds Perlin's 16 gradient vectors; see the module docstring
    for the hashes, ``period`` and precision.
    """
    x0, y0, z0, g000, g100, g010, g110, g001, g101, g011, g111 = cell_corners(p, period, seed, seeded, perm, gradients)
    return blend_value(x0, y0, z0, g000, g100, g010, g110, g001, g101, g011, g111)


@wp.func
def perlin_gradient(
    p: wp.vec3,
    period: wp.vec3i,
    seed: wp.uint32,
    seeded: int,
    perm: wp.array(dtype=wp.uint8),
    gradients: wp.array(dtype=wp.vec3),
):
    """Improved Perlin noise at ``p`` and its gradient, from one pass over the corners.

    Returns ``(value, gradient)``, the gradient with respect to ``p`` in lattice
    units (multiply by the frequency for world units). Same contract as
    :func:`perlin`; the gradient is exact up to float32 rounding (derivation in
    the module docstring) and continuous everywhere.
    """
    x0, y0, z0, g000, g100, g010, g110, g001, g101, g011, g111 = cell_corners(p, period, seed, seeded, perm, gradients)
    return blend_value_gradient(x0, y0, z0, g000, g100, g010, g110, g001, g101, g011, g111)


@wp.func
def gradient_vector(h: wp.uint32):
    """Perlin's gradient vector ``h`` (0..15) by arithmetic: the row ``h`` of the ``gradients`` table, exactly.

    Perlin's ``grad()``: the first axis is x for ``h < 8``, else y; the
    second is y for ``h < 4``, x for ``h`` 12 and 14, else z; bits 0 and 1 are
    their signs. For loops clang vectorises (:mod:`perlin_warp._displace_blocks`):
    a table row is a load of a 3-float struct, which its loop vectoriser
    refuses. The scalar functions keep the table: on the CPU's scalar code
    this arithmetic made the noise 1.4x slower.
    """
    hi = int(h)
    first_sign = wp.where((hi & 1) == 0, 1.0, -1.0)
    second_sign = wp.where((hi & 2) == 0, 1.0, -1.0)
    second_y = hi < 4
    second_x = hi == 12 or hi == 14
    x = wp.where(hi < 8, first_sign, 0.0) + wp.where(second_x, second_sign, 0.0)
    y = wp.where(hi < 8, 0.0, first_sign) + wp.where(second_y, second_sign, 0.0)
    z = wp.where(second_y or second_x, 0.0, second_sign)
    return wp.vec3(x, y, z)


@wp.func
def perlin_arithmetic(p: wp.vec3, period: wp.vec3i, seed: wp.uint32, seeded: int, perm: wp.array(dtype=wp.uint8)):
    """:func:`perlin` with the corners' gradients from :func:`gradient_vector` (the same values, no table)."""
    x0, y0, z0, h000, h100, h010, h110, h001, h101, h011, h111 = locate(p, period, seed, seeded, perm)
    return blend_value(x0, y0, z0, gradient_vector(h000), gradient_vector(h100), gradient_vector(h010),
                       gradient_vector(h110), gradient_vector(h001), gradient_vector(h101), gradient_vector(h011),
                       gradient_vector(h111))


@wp.func
def perlin_gradient_arithmetic(p: wp.vec3, period: wp.vec3i, seed: wp.uint32, seeded: int,
                               perm: wp.array(dtype=wp.uint8)):
    """:func:`perlin_gradient` with the corners' gradients from :func:`gradient_vector` (the same values, no table)."""
    x0, y0, z0, h000, h100, h010, h110, h001, h101, h011, h111 = locate(p, period, seed, seeded, perm)
    return blend_value_gradient(x0, y0, z0, gradient_vector(h000), gradient_vector(h100), gradient_vector(h010),
                                gradient_vector(h110), gradient_vector(h001), gradient_vector(h101),
                                gradient_vector(h011), gradient_vector(h111))


@wp.func
def lerp_diff_tree(
    c000: Any,
    c100: Any,
    c010: Any,
    c110: Any,
    c001: Any,
    c101: Any,
    c011: Any,
    c111: Any,
    u: float,
    v: float,
    w: float,
):
    """Every nested lerp/difference ``Op_XYZ`` of 8 corner values (floats or vectors), order ``c_xyz``.

    Returns ``LLL, DLL, LDL, DDL, LLD, DLD, LDD, DDD``: letter ``a`` of a name
    is the operation along axis ``a``, L the lerp (weights ``u, v, w``), D the
    later-minus-earlier difference (module docstring). The L-only result is
    computed exactly as :func:`blend_value` does.
    """
    # along x, per (y, z) pair
    dx00 = c100 - c000
    dx10 = c110 - c010
    dx01 = c101 - c001
    dx11 = c111 - c011
    lx00 = c000 + u * dx00
    lx10 = c010 + u * dx10
    lx01 = c001 + u * dx01
    lx11 = c011 + u * dx11
    # along y, per z
    ll0 = lx00 + v * (lx10 - lx00)
    ll1 = lx01 + v * (lx11 - lx01)
    ld0 = lx10 - lx00
    ld1 = lx11 - lx01
    dl0 = dx00 + v * (dx10 - dx00)
    dl1 = dx01 + v * (dx11 - dx01)
    dd0 = dx10 - dx00
    dd1 = dx11 - dx01
    # along z
    return (
        ll0 + w * (ll1 - ll0),
        dl0 + w * (dl1 - dl0),
        ld0 + w * (ld1 - ld0),
        dd0 + w * (dd1 - dd0),
        ll1 - ll0,
        dl1 - dl0,
        ld1 - ld0,
        dd1 - dd0,
    )


@wp.func
def symmetric(xx: float, yy: float, zz: float, xy: float, xz: float, yz: float):
    """The symmetric 3x3 matrix with these entries."""
    return wp.mat33(xx, xy, xz, xy, yy, yz, xz, yz, zz)


@wp.func
def perlin_hessian(
    p: wp.vec3,
    period: wp.vec3i,
    seed: wp.uint32,
    seeded: int,
    perm: wp.array(dtype=wp.uint8),
    gradients: wp.array(dtype=wp.vec3),
):
    """Improved Perlin noise at ``p``, its gradient and its Hessian (lattice units), from one corner pass.

    Returns ``(value, gradient, hessian)``: value and gradient as
    :func:`perlin_gradient` computes them, the Hessian a symmetric
    ``wp.mat33``, continuous everywhere (module docstring). Multiply it by
    the frequency squared for world units.
    """
    x0, y0, z0, g000, g100, g010, g110, g001, g101, g011, g111 = cell_corners(p, period, seed, seeded, perm, gradients)
    return hessian_of_cell(x0, y0, z0, g000, g100, g010, g110, g001, g101, g011, g111)


@wp.func
def perlin_hessian_arithmetic(p: wp.vec3, period: wp.vec3i, seed: wp.uint32, seeded: int,
                              perm: wp.array(dtype=wp.uint8)):
    """:func:`perlin_hessian` with the corners' gradients from :func:`gradient_vector` (the same values, no table)."""
    x0, y0, z0, h000, h100, h010, h110, h001, h101, h011, h111 = locate(p, period, seed, seeded, perm)
    return hessian_of_cell(x0, y0, z0, gradient_vector(h000), gradient_vector(h100), gradient_vector(h010),
                           gradient_vector(h110), gradient_vector(h001), gradient_vector(h101), gradient_vector(h011),
                           gradient_vector(h111))


@wp.func
def hessian_of_cell(
    x0: float,
    y0: float,
    z0: float,
    g000: wp.vec3,
    g100: wp.vec3,
    g010: wp.vec3,
    g110: wp.vec3,
    g001: wp.vec3,
    g101: wp.vec3,
    g011: wp.vec3,
    g111: wp.vec3,
):
    """:func:`perlin_hessian` inside one cell: ``x0, y0, z0`` in [0, 1) and the corners' gradient vectors."""
    d000, d100, d010, d110, d001, d101, d011, d111 = corner_ramps(x0, y0, z0, g000, g100, g010, g110, g001, g101, g011, g111)
    u = fade(x0)
    v = fade(y0)
    w = fade(z0)
    d_lll, d_dll, d_ldl, d_ddl, d_lld, d_dld, d_ldd, d_ddd = lerp_diff_tree(d000, d100, d010, d110, d001, d101, d011, d111, u, v, w)
    g_lll, g_dll, g_ldl, g_ddl, g_lld, g_dld, g_ldd, g_ddd = lerp_diff_tree(g000, g100, g010, g110, g001, g101, g011, g111, u, v, w)
    s1x = fade_derivative(x0)
    s1y = fade_derivative(y0)
    s1z = fade_derivative(z0)
    gradient = g_lll + wp.vec3(s1x * d_dll, s1y * d_ldl, s1z * d_lld)
    hessian = symmetric(
        fade_second_derivative(x0) * d_dll + 2.0 * s1x * g_dll[0],
        fade_second_derivative(y0) * d_ldl + 2.0 * s1y * g_ldl[1],
        fade_second_derivative(z0) * d_lld + 2.0 * s1z * g_lld[2],
        s1x * s1y * d_ddl + s1y * g_ldl[0] + s1x * g_dll[1],
        s1x * s1z * d_dld + s1z * g_lld[0] + s1x * g_dll[2],
        s1y * s1z * d_ldd + s1z * g_lld[1] + s1y * g_ldl[2],
    )
    return d_lll, gradient, hessian


@wp.func
def perlin_third(
    p: wp.vec3,
    period: wp.vec3i,
    seed: wp.uint32,
    seeded: int,
    perm: wp.array(dtype=wp.uint8),
    gradients: wp.array(dtype=wp.vec3),
):
    """:func:`perlin_hessian` and the third derivatives, as the partial derivatives of the Hessian.

    Returns ``(value, gradient, hessian, dhx, dhy, dhz)`` with
    ``dh_a = d hessian / d p_a`` (symmetric, lattice units). Exact inside a
    cell; they jump across cell faces (module docstring).
    """
    x0, y0, z0, g000, g100, g010, g110, g001, g101, g011, g111 = cell_corners(p, period, seed, seeded, perm, gradients)
    d000, d100, d010, d110, d001, d101, d011, d111 = corner_ramps(x0, y0, z0, g000, g100, g010, g110, g001, g101, g011, g111)
    u = fade(x0)
    v = fade(y0)
    w = fade(z0)
    d_lll, d_dll, d_ldl, d_ddl, d_lld, d_dld, d_ldd, d_ddd = lerp_diff_tree(d000, d100, d010, d110, d001, d101, d011, d111, u, v, w)
    g_lll, g_dll, g_ldl, g_ddl, g_lld, g_dld, g_ldd, g_ddd = lerp_diff_tree(g000, g100, g010, g110, g001, g101, g011, g111, u, v, w)
    s1x = fade_derivative(x0)
    s1y = fade_derivative(y0)
    s1z = fade_derivative(z0)
    s2x = fade_second_derivative(x0)
    s2y = fade_second_derivative(y0)
    s2z = fade_second_derivative(z0)
    gradient = g_lll + wp.vec3(s1x * d_dll, s1y * d_ldl, s1z * d_lld)
    hessian = symmetric(
        s2x * d_dll + 2.0 * s1x * g_dll[0],
        s2y * d_ldl + 2.0 * s1y * g_ldl[1],
        s2z * d_lld + 2.0 * s1z * g_lld[2],
        s1x * s1y * d_ddl + s1y * g_ldl[0] + s1x * g_dll[1],
        s1x * s1z * d_dld + s1z * g_lld[0] + s1x * g_dll[2],
        s1y * s1z * d_ldd + s1z * g_lld[1] + s1y * g_ldl[2],
    )
    # d^alpha n for |alpha| = 3 (the formula of the module docstring).
    xxx = fade_third_derivative(x0) * d_dll + 3.0 * s2x * g_dll[0]
    yyy = fade_third_derivative(y0) * d_ldl + 3.0 * s2y * g_ldl[1]
    zzz = fade_third_derivative(z0) * d_lld + 3.0 * s2z * g_lld[2]
    xxy = s2x * s1y * d_ddl + 2.0 * s1x * s1y * g_ddl[0] + s2x * g_dll[1]
    xxz = s2x * s1z * d_dld + 2.0 * s1x * s1z * g_dld[0] + s2x * g_dll[2]
    xyy = s1x * s2y * d_ddl + s2y * g_ldl[0] + 2.0 * s1x * s1y * g_ddl[1]
    yyz = s2y * s1z * d_ldd + 2.0 * s1y * s1z * g_ldd[1] + s2y * g_ldl[2]
    xzz = s1x * s2z * d_dld + s2z * g_lld[0] + 2.0 * s1x * s1z * g_dld[2]
    yzz = s1y * s2z * d_ldd + s2z * g_lld[1] + 2.0 * s1y * s1z * g_ldd[2]
    xyz = s1x * s1y * s1z * d_ddd + s1y * s1z * g_ldd[0] + s1x * s1z * g_dld[1] + s1x * s1y * g_ddl[2]
    dhx = symmetric(xxx, xyy, xzz, xxy, xxz, xyz)
    dhy = symmetric(xxy, yyy, yzz, xyy, xyz, yyz)
    dhz = symmetric(xxz, yyz, zzz, xyz, xzz, yzz)
    return d_lll, gradient, hessian, dhx, dhy, dhz
