"""Sampling kernels and :func:`sample`: noise values (and gradients, Hessians) at points."""

from __future__ import annotations

import numpy as np
import warp as wp

from . import _once
from ._launch import Rows, launch_rows, resolve_device
from ._hessian_blocks import block_hessian_field_function, supported as hessian_supported
from ._noise_blocks import LANES, block_field_function, lookup_points, supported
from ._noise_struct import noise_params
from ._specialize import field_functions, field_hessian_function, specialization, specialized_module
from .octaves import NoiseParams
from ._float32_range import check_gradient_range, check_lattice_range
from .params import FLOAT32_MAX, Noise, check_flag, check_hessian_frequencies, check_noise

# Forward only. To differentiate through the noise with a wp.Tape, call the
# @wp.func versions (perlin_warp.fractal) from kernels of your own.


@_once.cache
def sample_kernels(kind, seeded: int | None) -> tuple:
    """``(values_kernel, values_gradients_kernel)`` specialised for field ``kind`` and hash ``seeded``.

    Both take ``(points_in, prm)`` and write ``values_out`` (and
    ``gradients_out``); ``prm`` must match the specialisation
    (:func:`perlin_warp._specialize.specialization`). ``None, None``: the
    generic pair, which reads both from ``prm``.
    """
    module = specialized_module(__name__, kind, seeded)
    field, field_gradient = field_functions(kind, seeded)

    @wp.kernel(module=module)
    def sample_values(
        # inputs
        points_in: wp.array(dtype=wp.vec3),
        prm: NoiseParams,
        # outputs
        values_out: wp.array(dtype=float),
    ):
        tid = wp.tid()
        values_out[tid] = field(points_in[tid], prm)

    @wp.kernel(module=module)
    def sample_values_gradients(
        # inputs
        points_in: wp.array(dtype=wp.vec3),
        prm: NoiseParams,
        # outputs
        values_out: wp.array(dtype=float),
        gradients_out: wp.array(dtype=wp.vec3),
    ):
        tid = wp.tid()
        value, grad = field_gradient(points_in[tid], prm)
        values_out[tid] = value
        gradients_out[tid] = grad

    return sample_values, sample_values_gradients


@_once.cache
def sample_block_kernels(kind, seeded: int) -> tuple:
    """:func:`sample_kernels`' pair over blocks of points, the CPU's (:mod:`perlin_warp._noise_blocks`).

    The same arguments, the same values to float32 rounding; launched over
    ``ceil(points / LANES)`` threads (``items_per_thread=LANES``). ``kind``
    must be :func:`~perlin_warp._noise_blocks.supported`.
    """
    module = specialized_module(__name__, kind, seeded, "_blocks")
    value_field = block_field_function(kind, seeded, False)
    gradient_field = block_field_function(kind, seeded, True)

    @wp.kernel(module=module)
    def sample_value_blocks(
        # inputs
        points_in: wp.array(dtype=wp.vec3),
        prm: NoiseParams,
        # outputs
        values_out: wp.array(dtype=float),
    ):
        first = wp.tid() * LANES
        field = value_field(lookup_points(points_in, first, prm), prm, prm.seed)
        for k in range(LANES):
            if first + k < points_in.shape[0]:
                values_out[first + k] = field[0, k]

    @wp.kernel(module=module)
    def sample_gradient_blocks(
        # inputs
        points_in: wp.array(dtype=wp.vec3),
        prm: NoiseParams,
        # outputs
        values_out: wp.array(dtype=float),
        gradients_out: wp.array(dtype=wp.vec3),
    ):
        first = wp.tid() * LANES
        field = gradient_field(lookup_points(points_in, first, prm), prm, prm.seed)
        for k in range(LANES):
            if first + k < points_in.shape[0]:
                values_out[first + k] = field[0, k]
                gradients_out[first + k] = wp.vec3(field[1, k], field[2, k], field[3, k])

    return sample_value_blocks, sample_gradient_blocks


@_once.cache
def sample_hessian_kernel(kind, seeded: int | None):
    """The kernel ``(points_in, prm) -> (values_out, gradients_out, hessians_out)`` for ``(kind, seeded)``.

    In a module of its own: the Hessian code is compiled only when asked for.
    """
    field_hessian = field_hessian_function(kind, seeded)

    @wp.kernel(module=specialized_module(__name__, kind, seeded, "_hessian"))
    def sample_values_gradients_hessians(
        # inputs
        points_in: wp.array(dtype=wp.vec3),
        prm: NoiseParams,
        # outputs
        values_out: wp.array(dtype=float),
        gradients_out: wp.array(dtype=wp.vec3),
        hessians_out: wp.array(dtype=wp.mat33),
    ):
        tid = wp.tid()
        value, grad, hess = field_hessian(points_in[tid], prm)
        values_out[tid] = value
        gradients_out[tid] = grad
        hessians_out[tid] = hess

    return sample_values_gradients_hessians


@_once.cache
def sample_hessian_block_kernel(kind, seeded: int):
    """:func:`sample_hessian_kernel` over blocks of points, the CPU's (:mod:`perlin_warp._hessian_blocks`).

    The same arguments, the same values to float32 rounding; launched as
    :func:`sample_block_kernels`' pair. ``(kind, seeded)`` must be
    :func:`perlin_warp._hessian_blocks.supported`.
    """
    hessian_field = block_hessian_field_function(kind, seeded)

    @wp.kernel(module=specialized_module(__name__, kind, seeded, "_hessian_blocks"))
    def sample_values_gradients_hessians_blocks(
        # inputs
        points_in: wp.array(dtype=wp.vec3),
        prm: NoiseParams,
        # outputs
        values_out: wp.array(dtype=float),
        gradients_out: wp.array(dtype=wp.vec3),
        hessians_out: wp.array(dtype=wp.mat33),
    ):
        first = wp.tid() * LANES
        field = hessian_field(lookup_points(points_in, first, prm), prm, prm.seed)
        for k in range(LANES):
            if first + k < points_in.shape[0]:
                values_out[first + k] = field[0, k]
                gradients_out[first + k] = wp.vec3(field[1, k], field[2, k], field[3, k])
                hessians_out[first + k] = wp.mat33(field[4, k], field[5, k], field[6, k], field[7, k], field[8, k],
                                                   field[9, k], field[10, k], field[11, k], field[12, k])

    return sample_values_gradients_hessians_blocks


def host_points(points, name: str = "points") -> np.ndarray:
    """``points`` as a float array of shape ``(..., 3)``, all finite; ValueError otherwise."""
    try:
        arr = np.asarray(points)
    except Exception as exc:  # ragged lists and the like
        raise ValueError(f"{name} must be an array of shape (..., 3): {exc}") from None
    if arr.dtype.kind not in "fiu":  # (not object, bool, complex, text, dates; numpy counts timedelta64 as integer)
        raise ValueError(f"{name} must be a real-valued array of shape (..., 3), got dtype {arr.dtype}")
    if arr.ndim < 1 or arr.shape[-1] != 3:
        raise ValueError(f"{name} must have shape (..., 3), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.count_nonzero(~np.isfinite(arr).all(axis=-1)))
        raise ValueError(f"{name} has {bad} point(s) with NaN or infinite coordinates")
    reach = _reach(arr)
    if reach > FLOAT32_MAX:
        raise ValueError(f"{name} reach {reach:.3g}, beyond float32's range (3.4e38): the kernels compute in float32")
    return arr



def _reach(arr: np.ndarray) -> float:
    """The largest ``|coordinate|`` (two reductions, no temporary array of the points' size)."""
    return max(-float(arr.min()), float(arr.max())) if arr.size else 0.0  # (float first: unsigned arrays)


def check_vec3_array(arr: wp.array, name: str) -> None:
    if arr.dtype != wp.vec3 or arr.ndim != 1:
        raise ValueError(
            f"{name} as a wp.array must be 1-D with dtype wp.vec3 (float32), got dtype "
            f"{getattr(arr.dtype, '__name__', arr.dtype)} with {arr.ndim} dimension(s)"
        )


def sample(points, noise: Noise | None = None, *, gradient: bool = True, hessian: bool = False, device=None):
    """Fractal noise (and its analytic gradient and Hessian) at points.

    Parameters
    ----------
    points : (..., 3) array-like, or wp.array of wp.vec3 with shape (n,)
        World-space positions. Host input must be finite.
    noise : Noise, optional
        The field; ``Noise()`` (one octave of Perlin's reference noise) if omitted.
    gradient : bool
        Also return the gradient with respect to the points.
    hessian : bool
        Also return the Hessian (needs ``gradient=True``): every basis, fractal
        type and warp. Where it does not exist (the kinks of ``|n|`` in
        turbulence and ridged noise, the clamp of the ridged weight) the
        one-sided conventions of :mod:`perlin_warp.octaves` apply; eroded
        Perlin noise's Hessian jumps across lattice cell faces. ValueError
        when an octave's frequency lies outside 1e-18 .. 1e18 per unit length
        (:data:`perlin_warp.params.HESSIAN_FREQUENCIES`: world-unit second
        derivatives would leave float32's range), or when the octaves' second
        derivatives could sum past it (:attr:`perlin_warp.Noise.hessian_bound`;
        host results are checked too: ridged and eroded octaves compound).
    device : str, optional
        Warp device. ``None`` follows a ``wp.array`` input, else picks ``cuda:0``
        when available, else ``cpu``.

    Returns
    -------
    values : (...) float32
    gradients : (..., 3) float32
        Only when ``gradient`` is true.
    hessians : (..., 3, 3) float32
        Only when ``hessian`` is true: symmetric, in world units
        (``hessians[..., i, j] = d^2 value / dx_i dx_j``). numpy input gives
        numpy output (shaped like the input); ``wp.array`` input gives
        ``wp.array`` output of shape ``(n,)`` (``wp.mat33`` for the Hessians)
        on the same device, without any host copy.

    Notes
    -----
    Evaluated in float32: against a float64 evaluation the value's absolute
    error is about 1e-6 while ``|frequency * lacunarity^k * x|`` stays under
    ~1e3 lattice cells, growing in proportion beyond; the gradient's error
    relative to its magnitude is about 1e-5 there, the Hessian's about 1e-4.
    CPU and CUDA results may differ in the last bits. The coordinates in a
    ``wp.array`` are not checked (no host round trip, so no wait for the
    device): non-finite ones, and ones whose lattice coordinates leave
    float32's range (``|x + offset|`` times the highest octave frequency past
    about 1e37, which numpy input gets a ValueError for), give NaN at those
    points.
    """
    noise = check_noise(noise)
    gradient, hessian = check_flag("gradient", gradient), check_flag("hessian", hessian)
    if hessian and not gradient:
        raise ValueError("hessian=True returns the gradients too: leave gradient=True")
    if hessian:
        check_hessian_frequencies(noise, "hessian=True")
    if gradient:
        check_gradient_range(noise, "the gradient")
    columns = [((), float), ((3,), wp.vec3), ((3, 3), wp.mat33)][: 1 + int(gradient) + int(hessian)]
    results = evaluate_at_points(points, device, columns, lambda pts, outs, dev: _launch_sample(pts, noise, outs, dev),
                                 noise)
    if hessian:
        check_second_derivatives(results[2], "hessian=True")
    return results if gradient else results[0]


def check_second_derivatives(values, what: str) -> None:
    """ValueError when host 3x3 second derivatives came out non-finite (float32 overflow; a wp.array is not read).

    The points were finite and inside the lattice's range, and the checks
    before the launch bound every sum but the ridged and eroded fractals'
    (each octave's weight or damping carries the earlier ones' Hessians:
    perlin_warp.params.HESSIAN_BOUNDS): a NaN or inf here can only be an
    overflow, which is refused, not returned.
    """
    if isinstance(values, wp.array):
        return
    bad = int(np.count_nonzero(~np.isfinite(values.reshape(-1, 9)).all(axis=1)))  # (trailing (3, 3) per point)
    if not bad:
        return
    raise ValueError(f"{what}: the second derivatives overflowed float32 at {bad} point(s) (ridged and eroded "
                     "octaves compound them): lower the frequency, the octaves, the gain or the lacunarity")


def evaluate_at_points(points, device, columns: list, launch, noise: Noise | None = None) -> tuple:
    """Allocate per-point outputs, call ``launch(points_wp, outputs, device)``, and return them like the input.

    ``columns``: ``(trailing shape, Warp dtype)`` per output. A ``wp.array``
    of ``wp.vec3`` gives ``wp.array`` outputs of shape ``(n,)`` on its device
    (no host copy); anything else is checked by :func:`host_points` and gives
    numpy float32 arrays of shape ``points.shape[:-1] + trailing``.
    """
    if isinstance(points, wp.array):
        check_vec3_array(points, "points")
        dev = resolve_device(device, like=points)
        outputs = [wp.empty(points.shape[0], dtype=dtype, device=dev) for _, dtype in columns]
        launch(points, outputs, dev)
        return tuple(outputs)

    arr = host_points(points)
    if noise is not None and arr.size:
        check_lattice_range(_reach(arr), noise)
    dev = resolve_device(device)
    flat = np.ascontiguousarray(arr.reshape(-1, 3), dtype=np.float32)
    n = flat.shape[0]
    if dev.is_cpu:
        # Zero-copy views of the numpy buffers.
        results = [np.empty((n,) + trailing, dtype=np.float32) for trailing, _ in columns]
        outputs = [wp.array(r, dtype=dtype, device=dev, copy=False) for r, (_, dtype) in zip(results, columns)]
        launch(wp.array(flat, dtype=wp.vec3, device=dev, copy=False), outputs, dev)
    else:
        outputs = [wp.empty(n, dtype=dtype, device=dev) for _, dtype in columns]
        launch(wp.array(flat, dtype=wp.vec3, device=dev), outputs, dev)
        results = [o.numpy() for o in outputs]
    return tuple(r.reshape(arr.shape[:-1] + trailing) for r, (trailing, _) in zip(results, columns))


def _launch_sample(points: wp.array, noise: Noise, outputs: list, device) -> None:
    """Launch the kernel that fills ``outputs``: values, then gradients, then Hessians (the first 1, 2 or 3)."""
    prm = noise_params(noise, device)
    key = specialization(prm)
    per_thread = 1
    if len(outputs) == 3 and device.is_cpu and hessian_supported(*key):  # (on SIMD lanes)
        kernel, per_thread = sample_hessian_block_kernel(*key), LANES
    elif len(outputs) == 3:
        kernel = sample_hessian_kernel(*key)
    elif device.is_cpu and supported(key[0]):  # (the noise on SIMD lanes)
        kernel, per_thread = sample_block_kernels(*key)[len(outputs) - 1], LANES
    else:
        kernel = sample_kernels(*key)[len(outputs) - 1]
    launch_rows(kernel, points.shape[0], [Rows(points), prm], [Rows(o) for o in outputs], device,
                items_per_thread=per_thread)
