"""Sampling kernels and :func:`sample`: noise values (and gradients) at points."""

from __future__ import annotations

import functools

import numpy as np
import warp as wp

from ._launch import Rows, launch_rows, resolve_device
from ._noise_struct import noise_params
from ._specialize import field_functions, specialization, specialized_module
from .fractal import NoiseParams
from .params import Noise, check_noise

# Forward only. To differentiate through the noise with a wp.Tape, call the
# @wp.func versions (perlin_warp.fractal) from kernels of your own.


@functools.cache
def sample_kernels(kind: int | None, seeded: int | None) -> tuple:
    """``(values_kernel, values_gradients_kernel)`` specialised for fractal ``kind`` and hash ``seeded``.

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


def host_points(points, name: str = "points") -> np.ndarray:
    """``points`` as a float array of shape ``(..., 3)``, all finite; ValueError otherwise."""
    try:
        arr = np.asarray(points)
    except Exception as exc:  # ragged lists and the like
        raise ValueError(f"{name} must be an array of shape (..., 3): {exc}") from None
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise ValueError(f"{name} must be a real-valued array of shape (..., 3), got dtype {arr.dtype}")
    if arr.ndim < 1 or arr.shape[-1] != 3:
        raise ValueError(f"{name} must have shape (..., 3), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.count_nonzero(~np.isfinite(arr).all(axis=-1)))
        raise ValueError(f"{name} has {bad} point(s) with NaN or infinite coordinates")
    return arr


def check_vec3_array(arr: wp.array, name: str) -> None:
    if arr.dtype != wp.vec3 or arr.ndim != 1:
        raise ValueError(
            f"{name} as a wp.array must be 1-D with dtype wp.vec3 (float32), got dtype "
            f"{getattr(arr.dtype, '__name__', arr.dtype)} with {arr.ndim} dimension(s)"
        )


def sample(points, noise: Noise | None = None, *, gradient: bool = True, device=None):
    """Fractal Perlin noise (and its analytic gradient) at points.

    Parameters
    ----------
    points : (..., 3) array-like, or wp.array of wp.vec3 with shape (n,)
        World-space positions. Host input must be finite.
    noise : Noise, optional
        The field; ``Noise()`` (one octave of Perlin's reference noise) if omitted.
    gradient : bool
        Also return the gradient with respect to the points.
    device : str, optional
        Warp device. ``None`` follows a ``wp.array`` input, else picks ``cuda:0``
        when available, else ``cpu``.

    Returns
    -------
    values : (...) float32
    gradients : (..., 3) float32
        Only when ``gradient`` is true. numpy input gives numpy output (shaped
        like the input); ``wp.array`` input gives ``wp.array`` output of shape
        ``(n,)`` on the same device, without any host copy.

    Notes
    -----
    Evaluated in float32: against a float64 evaluation the value's absolute
    error is about 1e-6 while ``|frequency * lacunarity^k * x|`` stays under
    ~1e3 lattice cells, growing in proportion beyond; the gradient's error
    relative to its magnitude is about 1e-5 there. CPU and CUDA results may
    differ in the last bits. Non-finite coordinates in a ``wp.array`` are not
    checked (no host round trip) and give NaN at those points.
    """
    noise = check_noise(noise)
    if isinstance(points, wp.array):
        check_vec3_array(points, "points")
        dev = resolve_device(device, like=points)
        values = wp.empty(points.shape[0], dtype=float, device=dev)
        gradients = wp.empty(points.shape[0], dtype=wp.vec3, device=dev) if gradient else None
        _launch_sample(points, noise, values, gradients, dev)
        return (values, gradients) if gradient else values

    arr = host_points(points)
    dev = resolve_device(device)
    flat = np.ascontiguousarray(arr.reshape(-1, 3), dtype=np.float32)
    n = flat.shape[0]
    values = np.empty(n, dtype=np.float32)
    gradients = np.empty((n, 3), dtype=np.float32) if gradient else None
    if dev.is_cpu:
        # Zero-copy views of the numpy buffers.
        wp_values = wp.array(values, dtype=float, device=dev, copy=False)
        wp_gradients = wp.array(gradients, dtype=wp.vec3, device=dev, copy=False) if gradient else None
        _launch_sample(wp.array(flat, dtype=wp.vec3, device=dev, copy=False), noise, wp_values, wp_gradients, dev)
    else:
        wp_values = wp.empty(n, dtype=float, device=dev)
        wp_gradients = wp.empty(n, dtype=wp.vec3, device=dev) if gradient else None
        _launch_sample(wp.array(flat, dtype=wp.vec3, device=dev), noise, wp_values, wp_gradients, dev)
        values = wp_values.numpy()
        gradients = wp_gradients.numpy() if gradient else None
    values = values.reshape(arr.shape[:-1])
    if not gradient:
        return values
    return values, gradients.reshape(arr.shape)


def _launch_sample(points: wp.array, noise: Noise, values: wp.array, gradients: wp.array | None, device) -> None:
    prm = noise_params(noise, device)
    n = points.shape[0]
    values_kernel, gradients_kernel = sample_kernels(*specialization(prm))
    if gradients is None:
        launch_rows(values_kernel, n, [Rows(points), prm], [Rows(values)], device)
    else:
        launch_rows(gradients_kernel, n, [Rows(points), prm], [Rows(values), Rows(gradients)], device)
