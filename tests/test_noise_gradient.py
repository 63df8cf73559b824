"""The analytic gradient is the derivative: float64 central differences and wp.Tape agree."""

import numpy as np
import pytest
import reference_fields as rf
import reference_noise as ref
import warp as wp

from perlin_warp import Noise, sample
from perlin_warp._noise_struct import noise_params
from perlin_warp._tape import tape_kernel

GRADIENT_NOISES = [
    Noise(),
    Noise(seed=77),
    Noise(octaves=6, frequency=0.3),
    Noise(octaves=6, frequency=0.3, seed=5, lacunarity=2.3, gain=0.6),
    Noise(octaves=5, fractal="turbulence", frequency=0.25),
    Noise(octaves=5, fractal="turbulence", frequency=0.25, seed=11),
    Noise(octaves=5, fractal="ridged", frequency=0.25),
    Noise(octaves=5, fractal="ridged", frequency=0.25, seed=8, ridge_offset=0.9, gain=0.7),
    Noise(octaves=3, period=(6.0, 4.0, None), seed=1),
    Noise(basis="simplex"),
    Noise(octaves=4, frequency=0.3, basis="simplex", seed=3),
    Noise(octaves=4, frequency=0.25, basis="simplex", seed=9, fractal="ridged"),
    Noise(octaves=4, frequency=0.3, fractal="erosion"),
    Noise(octaves=4, frequency=0.3, fractal="erosion", basis="simplex", seed=4),
    Noise(octaves=3, frequency=0.3, warp=0.6, warp_octaves=2, seed=2),
    Noise(octaves=3, frequency=0.25, warp=0.4, basis="simplex", seed=6, fractal="turbulence"),
]


def gradient_atol(noise, extent, gradients):
    """Float32 tolerance for gradients at points within ``extent`` of the origin.

    Relative rounding of the result (3e-5 of the largest gradient) plus the
    rounding of the finest octave's lattice coordinates, ``ulp(extent * f)``,
    which moves its gradient by about ``f^2`` times that (f its frequency; a
    warp stretches both by up to ``1 + warp``).
    """
    top_frequency = noise.frequency * noise.lacunarity ** (noise.octaves - 1)
    scale = np.linalg.norm(gradients, axis=1).max()
    return 3e-5 * scale + extent * top_frequency**2 * 1e-6 * (1 + noise.warp) ** 2


def away_from_kinks(x, noise, step):
    """Points whose gradient exists within ``step`` (world units; the tests difference across it)."""
    return rf.smooth_points(x, noise, rf.stencil_margin(noise, step), order=1)


@pytest.mark.parametrize("noise", GRADIENT_NOISES, ids=repr)
def test_gradient_equals_float64_central_differences(device, rng, noise):
    x = rng.uniform(-30, 30, (3000, 3)).astype(np.float32).astype(np.float64)
    keep = away_from_kinks(x, noise, 1e-5)
    assert keep.mean() > 0.8
    x = x[keep]
    _, gradients = sample(x, noise, device=device)
    expected = ref.central_gradient(lambda p: ref.fractal(p, noise), x, h=1e-6)
    # CUDA's fused multiply-adds round otherwise: eroded simplex noise (its octaves damped by the
    # accumulated gradient) reached 1.9x the CPU's bound at 3 of 9000 points on an H200.
    cuda = 2.0 if str(device).startswith("cuda") else 1.0
    np.testing.assert_allclose(gradients, expected, rtol=0, atol=cuda * gradient_atol(noise, 30, expected))


@pytest.mark.parametrize("noise", GRADIENT_NOISES, ids=repr)
def test_gradient_equals_tape_autodiff_of_value(device, rng, noise):
    # Warp's own reverse mode through the value code (loops unrolled): an
    # independent derivative that never sees the analytic formulas.
    x = rng.uniform(-30, 30, (2000, 3))
    keep = away_from_kinks(x.astype(np.float32).astype(np.float64), noise, 1e-5)
    x = x[keep]
    points = wp.array(x, dtype=wp.vec3, device=device, requires_grad=True)
    values = wp.zeros(len(x), dtype=float, device=device, requires_grad=True)
    tape = wp.Tape()
    with tape:
        wp.launch(tape_kernel(noise), len(x), inputs=[points, noise_params(noise, device)], outputs=[values], device=device)
    tape.backward(grads={values: wp.ones(len(x), dtype=float, device=device)})
    autodiff = points.grad.numpy()

    analytic_values, analytic = sample(x, noise, device=device)
    # Same function (the tape kernel's own build may round differently).
    np.testing.assert_allclose(values.numpy(), analytic_values, rtol=0, atol=1e-5)
    np.testing.assert_allclose(analytic, autodiff, rtol=0, atol=gradient_atol(noise, 30, analytic))


OWN_VALUE_NOISES = [
    Noise(octaves=2, frequency=0.5, seed=1),
    Noise(basis="simplex", seed=2),
    Noise(octaves=2, frequency=0.5, fractal="erosion", basis="simplex", seed=3, warp=0.5),
]


def own_differences(func, x, h):
    """Richardson-extrapolated central differences of ``func`` (float32 values, differenced in float64).

    ``(4 D(h/2) - D(h)) / 3`` cancels the ``h^2`` truncation term; what is
    left is the values' rounding (6e-8) / h and ``O(h^4)``.
    """

    def central(step):
        columns = []
        for a, e in enumerate(np.eye(3)):
            # The float32 points the kernels see, and the step between them as it is.
            hi, lo = (x + step * e).astype(np.float32), (x - step * e).astype(np.float32)
            columns.append((func(hi).astype(np.float64) - func(lo)) / (hi[:, a].astype(np.float64) - lo[:, a]))
        return np.stack(columns, axis=1)

    return (4 * central(h / 2) - central(h)) / 3


@pytest.mark.parametrize("noise", OWN_VALUE_NOISES, ids=repr)
def test_gradient_equals_central_differences_of_the_tools_own_values(device, rng, noise):
    # The derivative of what sample() itself returns, not of a reference.
    x = rng.uniform(-8, 8, (2000, 3))
    _, gradients = sample(x, noise, device=device)
    differences = own_differences(lambda p: sample(p, noise, gradient=False, device=device), x, 1e-3 / noise.frequency)
    np.testing.assert_allclose(gradients, differences, rtol=0, atol=1e-3 * np.abs(gradients).max())
