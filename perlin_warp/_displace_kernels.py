"""Displacement kernels: positions, heights and analytic normals in one pass.

The displaced surface is ``p' = p + A (h(p) - midlevel) d(p)``, with ``h`` the
fractal noise at the *original* position, ``A`` the amplitude and ``d`` the
direction. Its normals come from the noise gradient (``normals="analytic"``)
or from the displaced triangles (``normals="geometric"``).

Analytic normals (exact for the smooth surface the mesh samples)
----------------------------------------------------------------
* Along a normal field ``n`` with shape operator ``S`` (``dn = S dp``): a
  tangent ``t`` maps to ``(I + A h S) t + A (grad h . t) n``, so the normal is
  ``n' ~ n - A (I + A h S)^-1 grad_s h`` with the surface gradient
  ``grad_s h = grad h - (grad h . n) n``. Written with the 2x2 tangent matrix
  ``M = I + A h S`` as ``det(M) n - A adj(M) grad_s h``, it stays defined
  (and flips, like the surface) where the displacement folds the surface
  (``det M <= 0``). Mikkelsen's bump formula ``n - A grad_s h`` is the
  ``S = 0`` case and is off by degrees on curved bases. ``S`` is estimated
  per vertex from the mesh (:mod:`perlin_warp.normals`).
* Along a constant direction ``d`` (unit): the whole space moves by
  ``F(x) = x + A h(x) d``, whose Jacobian is ``J = I + A d grad h^T``; normals
  map by its cofactor, ``n' ~ cof(J) n = (1 + A grad h . d) n - A (d . n) grad h``.
  For a plane ``z = 0`` and ``d = z`` this is ``(-A h_x, -A h_y, 1)``.
* Vector displacement (three decorrelated channels ``h_i``): ``J = I + A Dh``
  with rows ``grad h_i``; ``n' ~ cof(J) n``, computed from cross products of
  ``J``'s columns, so it needs no inverse.
* Curl displacement (:func:`displace_curl_kernel`): the offset is the curl
  noise ``v`` (divergence-free, :mod:`perlin_warp.curl`), ``J = I + A dv/dx``
  from the potential's Hessians, ``n' ~ cof(J) n`` as above.

A strength mask ``m`` (per vertex, interpolated linearly over the faces)
scales the displacement: ``h`` becomes ``midlevel + m (h - midlevel)``, whose
gradient ``m grad h + (h - midlevel) grad_s m`` needs the mask's surface
gradient (least squares over each vertex's edges, :mod:`perlin_warp.normals`);
the formulas above then hold as they are.

Bump mapping (:func:`perlin_warp.bump`) keeps the positions and outputs these
normals. ``heights_out`` is the scalar displacement in world units,
``A (h - midlevel)`` (for vector displacement: its component along the base
normal).

Kernels are built per fractal type and hash kind, and per normals mode
(:func:`displace_kernels`; see :mod:`perlin_warp._specialize`). On the CPU,
displacement along the normals, a direction or by a vector, of fbm,
turbulence and ridged fields (Perlin or simplex, unwarped), takes the block
kernels of :mod:`perlin_warp._displace_blocks` instead (the noise on SIMD
lanes, the same values to float32 rounding).
"""

from __future__ import annotations

import warp as wp

from . import _once
from ._launch import configure_kernel_module
from ._specialize import channel_functions, field_functions, specialized_module
from .fractal import NoiseParams, curl_jacobian_of_hessians, curl_of_gradients
from .normals import cofactor_times, tangent_basis

configure_kernel_module(__name__)

_TINY = wp.constant(1.0e-30)
_HUGE = wp.constant(3.4028234e38)


@wp.func
def _unit_or(v: wp.vec3, fallback: wp.vec3):
    """``v`` normalised, or ``fallback`` when it has no direction (zero, or not finite).

    When its squared length overflows float32 (a bent normal of 1e20, from a
    large displacement on a curved mesh) ``v`` is divided by its largest
    component first: normalising it directly would give 0, not its direction.
    """
    d = wp.dot(v, v)
    if d > _TINY:
        if d <= _HUGE:
            return wp.normalize(v)
        m = wp.max(wp.abs(v[0]), wp.max(wp.abs(v[1]), wp.abs(v[2])))
        if m <= _HUGE:  # (not for an infinite or NaN component)
            return wp.normalize(v * (1.0 / m))
    return fallback


@wp.func
def _store(p: wp.vec3, offset: wp.vec3, add_points: int):
    # Warp callers get final float32 positions; host callers get the offset
    # and add it to their (possibly float64) positions themselves.
    if add_points == 1:
        return p + offset
    return offset


@wp.func
def _height(k: float):
    # A zero height is +0.0: -0.0 (a zero amplitude or mask times a negative
    # noise value) would print as "-0" in the user's CSV or PLY. IEEE round to
    # nearest gives -0 + 0 = +0 and leaves every other value as it is.
    return k + 0.0


@wp.func
def _masked(h: float, g: wp.vec3, midlevel: float, m: float, gm: wp.vec3):
    """The field ``midlevel + m (h - midlevel)`` and its gradient ``m g + (h - midlevel) gm``.

    A strength mask ``m`` scales the displacement; with ``gm`` the mask's
    (surface) gradient, the masked field is one more scalar field with an
    exact gradient, so every normal formula below applies unchanged.
    """
    return midlevel + m * (h - midlevel), m * g + (h - midlevel) * gm


@wp.func
def bent_along_normal(n: wp.vec3, shape: wp.vec3, g: wp.vec3, k: float, amplitude: float):
    """Unit normal after moving by ``k = A (h - midlevel)`` along the unit normal field ``n``.

    ``shape`` is the shape operator ``(a, b, c)`` in :func:`tangent_basis` of
    ``n``, ``g`` the noise gradient: ``det(M) n - A adj(M) grad_s h`` with
    ``M = I + k S`` (module docstring); ``n`` where that vanishes.
    """
    e1, e2 = tangent_basis(n)
    m11 = 1.0 + k * shape[0]
    m12 = k * shape[1]
    m22 = 1.0 + k * shape[2]
    gx = wp.dot(g, e1)
    gy = wp.dot(g, e2)
    wx = amplitude * (m22 * gx - m12 * gy)
    wy = amplitude * (m11 * gy - m12 * gx)
    return _unit_or((m11 * m22 - m12 * m12) * n - wx * e1 - wy * e2, n)


@_once.cache
def finishing_functions(analytic: bool, masked: bool, jacobian: bool) -> tuple:
    """``(along_normals, along_direction, vector)``: what a displacement kernel does with vertex ``i``'s noise.

    The moved point, its normal (``analytic``), height and Jacobian
    (``jacobian``), the mask applied (``masked``), written to row ``i`` of
    the outputs: shared by the one-vertex-a-thread kernels here and the
    CPU's block kernels (:mod:`perlin_warp._displace_blocks`), which compute
    the noise apart. The noise is ``(h, g)`` (the vector one: each channel's);
    ``g`` is unused unless ``analytic``.
    """
    jacobian = bool(jacobian and analytic)
    suffix = ("_analytic" if analytic else "_value") + ("_masked" if masked else "") + ("_jacobian" if jacobian else "")

    @wp.func(name=f"along_normals_rest{suffix}")
    def along_normals_rest(
        i: int,
        p: wp.vec3,
        h: float,
        g: wp.vec3,
        normals_in: wp.array(dtype=wp.vec3),
        valid_in: wp.array(dtype=wp.int8),
        shape_in: wp.array(dtype=wp.vec3),
        amplitude: float,
        midlevel: float,
        add_points: int,
        mask_in: wp.array(dtype=float),
        mask_gradient_in: wp.array(dtype=wp.vec3),
        moved_out: wp.array(dtype=wp.vec3),
        normals_out: wp.array(dtype=wp.vec3),
        heights_out: wp.array(dtype=float),
        jacobians_out: wp.array(dtype=wp.mat33),
    ):
        n = normals_in[i]
        # No normal, no direction: such vertices stay put.
        scale = wp.where(valid_in[i] == wp.int8(1), amplitude, 0.0)
        if wp.static(analytic):
            if wp.static(masked):
                h, g = _masked(h, g, midlevel, mask_in[i], mask_gradient_in[i])
            k = scale * (h - midlevel)
            normals_out[i] = bent_along_normal(n, shape_in[i], g, k, scale)
            if wp.static(jacobian):
                jacobians_out[i] = wp.identity(n=3, dtype=float) + wp.outer(n, scale * g)
        else:
            if wp.static(masked):
                h = midlevel + mask_in[i] * (h - midlevel)
            k = scale * (h - midlevel)
        moved_out[i] = _store(p, k * n, add_points)
        heights_out[i] = _height(k)

    @wp.func(name=f"along_direction_rest{suffix}")
    def along_direction_rest(
        i: int,
        p: wp.vec3,
        h: float,
        g: wp.vec3,
        normals_in: wp.array(dtype=wp.vec3),
        direction: wp.vec3,
        amplitude: float,
        midlevel: float,
        add_points: int,
        mask_in: wp.array(dtype=float),
        mask_gradient_in: wp.array(dtype=wp.vec3),
        moved_out: wp.array(dtype=wp.vec3),
        normals_out: wp.array(dtype=wp.vec3),
        heights_out: wp.array(dtype=float),
        jacobians_out: wp.array(dtype=wp.mat33),
    ):
        if wp.static(analytic):
            if wp.static(masked):
                h, g = _masked(h, g, midlevel, mask_in[i], mask_gradient_in[i])
            n = normals_in[i]
            # cof(I + A d g^T) n
            bent = (1.0 + amplitude * wp.dot(g, direction)) * n - (amplitude * wp.dot(direction, n)) * g
            normals_out[i] = _unit_or(bent, n)
            if wp.static(jacobian):
                jacobians_out[i] = wp.identity(n=3, dtype=float) + wp.outer(direction, amplitude * g)
        else:
            if wp.static(masked):
                h = midlevel + mask_in[i] * (h - midlevel)
        k = amplitude * (h - midlevel)
        moved_out[i] = _store(p, k * direction, add_points)
        heights_out[i] = _height(k)

    @wp.func(name=f"vector_rest{suffix}")
    def vector_rest(
        i: int,
        p: wp.vec3,
        hx: float,
        gx: wp.vec3,
        hy: float,
        gy: wp.vec3,
        hz: float,
        gz: wp.vec3,
        normals_in: wp.array(dtype=wp.vec3),
        amplitude: float,
        midlevel: float,
        add_points: int,
        mask_in: wp.array(dtype=float),
        mask_gradient_in: wp.array(dtype=wp.vec3),
        moved_out: wp.array(dtype=wp.vec3),
        normals_out: wp.array(dtype=wp.vec3),
        heights_out: wp.array(dtype=float),
        jacobians_out: wp.array(dtype=wp.mat33),
    ):
        n = normals_in[i]
        if wp.static(analytic):
            if wp.static(masked):
                m = mask_in[i]
                gm = mask_gradient_in[i]
                hx, gx = _masked(hx, gx, midlevel, m, gm)
                hy, gy = _masked(hy, gy, midlevel, m, gm)
                hz, gz = _masked(hz, gz, midlevel, m, gm)
            # J = I + A Dh (row c of Dh is grad h_c).
            jac = wp.identity(n=3, dtype=float) + amplitude * wp.mat33(gx[0], gx[1], gx[2], gy[0], gy[1], gy[2],
                                                                         gz[0], gz[1], gz[2])
            normals_out[i] = _unit_or(cofactor_times(jac, n), n)
            if wp.static(jacobian):
                jacobians_out[i] = jac
        else:
            if wp.static(masked):
                m = mask_in[i]
                hx = midlevel + m * (hx - midlevel)
                hy = midlevel + m * (hy - midlevel)
                hz = midlevel + m * (hz - midlevel)
        offset = amplitude * (wp.vec3(hx, hy, hz) - wp.vec3(midlevel))
        moved_out[i] = _store(p, offset, add_points)
        heights_out[i] = _height(wp.dot(offset, n))

    return along_normals_rest, along_direction_rest, vector_rest


@_once.cache
def displace_kernels(kind: int | None, seeded: int | None, analytic: bool, masked: bool = False,
                     jacobian: bool = False) -> tuple:
    """``(along_normals, along_direction, vector)`` kernels for fractal ``kind`` and hash ``seeded``.

    ``seeded`` is the hash of the first (or only) field; the vector kernel's
    other two channels always use the seeded hash (:func:`noise_params`).
    ``None, None``: generic kernels that read both from the parameters.
    ``analytic``: the kernels also write the analytic normals (else only the
    noise value is evaluated and ``normals_out`` is not touched).
    ``masked``: the amplitude is multiplied per vertex by ``mask_in`` (``m``),
    and the normals follow the gradient of ``m (h - midlevel)``, i.e.
    ``m grad h + (h - midlevel) grad m`` (``mask_gradient_in``: the mask's
    surface gradient); unmasked kernels ignore both arrays (pass any).
    ``jacobian`` (with ``analytic``): also write each vertex's Jacobian of
    the displacement, without the curvature of the direction field, to
    ``jacobians_out`` (for the class normals of creases,
    :mod:`perlin_warp.creases`); else that array is not touched.
    """
    jacobian = bool(jacobian and analytic)
    variant = ("_analytic" if analytic else "_value") + ("_masked" if masked else "") + ("_jacobian" if jacobian else "")
    module = specialized_module(__name__, kind, seeded, variant)

    _field, _field_gradient = field_functions(kind, seeded)
    _channel, _channel_gradient = field_functions(kind, None if kind is None else 1)

    along_normals_rest, along_direction_rest, vector_rest = finishing_functions(analytic, masked, jacobian)

    @wp.kernel(module=module)
    def displace_along_normals(
        # inputs
        points_in: wp.array(dtype=wp.vec3),
        normals_in: wp.array(dtype=wp.vec3),
        valid_in: wp.array(dtype=wp.int8),
        shape_in: wp.array(dtype=wp.vec3),
        prm: NoiseParams,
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
        i = wp.tid()
        p = points_in[i]
        h = float(0.0)
        g = wp.vec3(0.0)
        if wp.static(analytic):
            h, g = _field_gradient(p, prm)
        else:
            h = _field(p, prm)
        along_normals_rest(i, p, h, g, normals_in, valid_in, shape_in, amplitude, midlevel, add_points, mask_in,
                           mask_gradient_in, moved_out, normals_out, heights_out, jacobians_out)

    @wp.kernel(module=module)
    def displace_along_direction(
        # inputs
        points_in: wp.array(dtype=wp.vec3),
        normals_in: wp.array(dtype=wp.vec3),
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
        i = wp.tid()
        p = points_in[i]
        h = float(0.0)
        g = wp.vec3(0.0)
        if wp.static(analytic):
            h, g = _field_gradient(p, prm)
        else:
            h = _field(p, prm)
        along_direction_rest(i, p, h, g, normals_in, direction, amplitude, midlevel, add_points, mask_in,
                             mask_gradient_in, moved_out, normals_out, heights_out, jacobians_out)

    @wp.kernel(module=module)
    def displace_vector(
        # inputs
        points_in: wp.array(dtype=wp.vec3),
        normals_in: wp.array(dtype=wp.vec3),
        prm_x: NoiseParams,
        prm_y: NoiseParams,
        prm_z: NoiseParams,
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
        i = wp.tid()
        p = points_in[i]
        hx = float(0.0)
        hy = float(0.0)
        hz = float(0.0)
        gx = wp.vec3(0.0)
        gy = wp.vec3(0.0)
        gz = wp.vec3(0.0)
        if wp.static(analytic):
            hx, gx = _field_gradient(p, prm_x)
            hy, gy = _channel_gradient(p, prm_y)
            hz, gz = _channel_gradient(p, prm_z)
        else:
            hx = _field(p, prm_x)
            hy = _channel(p, prm_y)
            hz = _channel(p, prm_z)
        vector_rest(i, p, hx, gx, hy, gy, hz, gz, normals_in, amplitude, midlevel, add_points, mask_in,
                    mask_gradient_in, moved_out, normals_out, heights_out, jacobians_out)

    return displace_along_normals, displace_along_direction, displace_vector


@wp.kernel
def add_offsets(
    # inputs
    points_in: wp.array(dtype=wp.vec3),
    offsets_in: wp.array(dtype=wp.vec3),
    # outputs
    points_out: wp.array(dtype=wp.vec3),
):
    i = wp.tid()
    points_out[i] = points_in[i] + offsets_in[i]


@_once.cache
def curl_finishing_function(analytic: bool, masked: bool = False, jacobian: bool = False):
    """``curl_rest``: what a curl displacement kernel does with vertex ``i``'s three channels.

    ``(g1, g2, g3)`` are the potential channels' gradients, ``(h1, h2, h3)``
    their Hessians (read only when ``analytic``); shared by
    :func:`displace_curl_kernel` and the CPU's block kernel
    (:func:`perlin_warp._displace_blocks.displace_curl_block_kernel`).
    """
    jacobian = bool(jacobian and analytic)
    suffix = ("_analytic" if analytic else "_value") + ("_masked" if masked else "") + ("_jacobian" if jacobian else "")

    @wp.func(name=f"curl_rest{suffix}")
    def curl_rest(
        i: int,
        p: wp.vec3,
        g1: wp.vec3,
        g2: wp.vec3,
        g3: wp.vec3,
        h1: wp.mat33,
        h2: wp.mat33,
        h3: wp.mat33,
        wavelength: float,
        normals_in: wp.array(dtype=wp.vec3),
        amplitude: float,
        midlevel: float,
        add_points: int,
        mask_in: wp.array(dtype=float),
        mask_gradient_in: wp.array(dtype=wp.vec3),
        moved_out: wp.array(dtype=wp.vec3),
        normals_out: wp.array(dtype=wp.vec3),
        heights_out: wp.array(dtype=float),
        jacobians_out: wp.array(dtype=wp.mat33),
    ):
        n = normals_in[i]
        m = float(1.0)
        if wp.static(masked):
            m = mask_in[i]
        v = curl_of_gradients(g1, g2, g3, wavelength)
        if wp.static(analytic):
            dv = m * curl_jacobian_of_hessians(h1, h2, h3, wavelength)
            if wp.static(masked):
                dv = dv + wp.outer(v - wp.vec3(midlevel), mask_gradient_in[i])
            jac = wp.identity(3, float) + amplitude * dv
            normals_out[i] = _unit_or(cofactor_times(jac, n), n)
            if wp.static(jacobian):
                jacobians_out[i] = jac
        offset = amplitude * m * (v - wp.vec3(midlevel))
        moved_out[i] = _store(p, offset, add_points)
        heights_out[i] = _height(wp.dot(offset, n))

    return curl_rest


@_once.cache
def displace_curl_kernel(kind, analytic: bool, masked: bool = False, jacobian: bool = False):
    """The kernel displacing by curl noise, ``p' = p + A (curl(p) - midlevel)``, for field kind ``kind``.

    Its own module (compiled only when ``direction="curl"`` is used): the
    analytic normals need the Jacobian of the curl, i.e. the Hessians of the
    three potential channels (:mod:`perlin_warp.curl`). The whole space moves
    by ``F(x) = x + A v(x)``, so ``J = I + A dv/dx`` and ``n' ~ cof(J) n``, as
    for vector displacement. ``heights_out``: the offset's component along
    the base normal. ``masked`` and ``jacobian`` as in :func:`displace_kernels`
    (a mask ``m`` scales the offset: ``J = I + A m dv/dx + A (v - midlevel) grad m^T``).
    """
    jacobian = bool(jacobian and analytic)
    channel_gradient, channel_hessian = channel_functions(kind)
    curl_rest = curl_finishing_function(analytic, masked, jacobian)
    variant = ("_curl_analytic" if analytic else "_curl_value") + ("_masked" if masked else "") + (
        "_jacobian" if jacobian else "")
    module = specialized_module(__name__, kind, 1, variant)

    @wp.kernel(module=module)
    def displace_curl(
        # inputs
        points_in: wp.array(dtype=wp.vec3),
        normals_in: wp.array(dtype=wp.vec3),
        prm: NoiseParams,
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
        i = wp.tid()
        p = points_in[i]
        if wp.static(analytic):
            v1, g1, h1 = channel_hessian(p, prm, 1)
            v2, g2, h2 = channel_hessian(p, prm, 2)
            v3, g3, h3 = channel_hessian(p, prm, 3)
            curl_rest(i, p, g1, g2, g3, h1, h2, h3, 1.0 / prm.frequency, normals_in, amplitude, midlevel, add_points,
                      mask_in, mask_gradient_in, moved_out, normals_out, heights_out, jacobians_out)
        else:
            v1, g1 = channel_gradient(p, prm, 1)
            v2, g2 = channel_gradient(p, prm, 2)
            v3, g3 = channel_gradient(p, prm, 3)
            zero = wp.mat33(0.0)
            curl_rest(i, p, g1, g2, g3, zero, zero, zero, 1.0 / prm.frequency, normals_in, amplitude, midlevel,
                      add_points, mask_in, mask_gradient_in, moved_out, normals_out, heights_out, jacobians_out)

    return displace_curl
