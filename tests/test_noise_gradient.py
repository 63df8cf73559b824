"""The analytic gradient is the derivative: float64 central differences and wp.Tape agree."""

import numpy as np
import pytest
import reference_noise as ref
import warp as wp

from perlin_warp import Noise, sample
from perlin_warp._noise_struct import noise_params
from perlin_warp._tape import fractal_value_kernel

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
]


def gradient_atol(noise, extent, gradients):
    """Float32 tolerance for gradients at points within ``extent`` of the origin.

    Relative rounding of the result (2e-5 of the largest gradient) plus the
    rounding of the finest octave's lattice coordinates, ``ulp(extent * f)``,
    which moves its gradient by about ``f^2`` times that (f its frequency).
    """
    top_frequency = noise.frequency * noise.lacunarity ** (noise.octaves - 1)
    scale = np.linalg.norm(gradients, axis=1).max()
    return 2e-5 * scale + extent * top_frequency**2 * 1e-6


def away_from_kinks(x, noise, margin):
    """Points whose |n_k| and ridged weights are not within ``margin`` of a kink."""
    _, min_abs, min_clamp = ref.fractal(x, noise, details=True)
    if noise.fractal == "fbm":
        return np.ones(len(x), dtype=bool)
    return (min_abs > margin) & (min_clamp > margin)


@pytest.mark.parametrize("noise", GRADIENT_NOISES, ids=repr)
def test_gradient_equals_float64_central_differences(device, rng, noise):
    x = rng.uniform(-30, 30, (3000, 3)).astype(np.float32).astype(np.float64)
    keep = away_from_kinks(x, noise, margin=1e-3)
    assert keep.mean() > 0.8
    x = x[keep]
    _, gradients = sample(x, noise, device=device)
    expected = ref.central_gradient(lambda p: ref.fractal(p, noise), x, h=1e-6)
    np.testing.assert_allclose(gradients, expected, rtol=0, atol=gradient_atol(noise, 30, expected))


@pytest.mark.parametrize("noise", GRADIENT_NOISES, ids=repr)
def test_gradient_equals_tape_autodiff_of_value(device, rng, noise):
    x = rng.uniform(-30, 30, (2000, 3))
    keep = away_from_kinks(x.astype(np.float32).astype(np.float64), noise, margin=1e-4)
    x = x[keep]
    points = wp.array(x, dtype=wp.vec3, device=device, requires_grad=True)
    values = wp.zeros(len(x), dtype=float, device=device, requires_grad=True)
    tape = wp.Tape()
    with tape:
        wp.launch(fractal_value_kernel(noise.octaves), len(x), inputs=[points, noise_params(noise, device)], outputs=[values], device=device)
    tape.backward(grads={values: wp.ones(len(x), dtype=float, device=device)})
    autodiff = points.grad.numpy()

    analytic_values, analytic = sample(x, noise, device=device)
    # Same function (the tape kernel's own build may round differently).
    np.testing.assert_allclose(values.numpy(), analytic_values, rtol=0, atol=1e-5)
    np.testing.assert_allclose(analytic, autodiff, rtol=0, atol=gradient_atol(noise, 30, analytic))
