"""Erosion fBm: octaves damped by the accumulated slope, with exact derivatives."""

import numpy as np
import pytest

from perlin_warp import Noise, sample


@pytest.mark.parametrize("basis, seed", [("perlin", None), ("perlin", 3), ("simplex", 4)])
def test_one_octave_is_the_noise_over_one_plus_its_squared_slope(device, rng, basis, seed):
    # E = n / (1 + |gamma|^2) with gamma the lattice-unit gradient; with
    # H the world Hessian, grad E = rho g - 2 n rho^2 H g / f^2. Built from the
    # plain noise's own value, gradient and Hessian.
    f = 0.7
    x = rng.uniform(-10, 10, (3000, 3))
    n, g, h = (r.astype(np.float64) for r in sample(x, Noise(frequency=f, basis=basis, seed=seed), hessian=True, device=device))
    values, gradients = sample(x, Noise(frequency=f, basis=basis, seed=seed, fractal="erosion"), device=device)
    rho = 1.0 / (1.0 + (g * g).sum(axis=1) / f**2)
    np.testing.assert_allclose(values, n * rho, rtol=0, atol=2e-6)
    expected = rho[:, None] * g - (2 * n * rho**2)[:, None] * np.einsum("nij,nj->ni", h, g) / f**2
    np.testing.assert_allclose(gradients, expected, rtol=0, atol=2e-5 * np.abs(expected).max())


def test_steep_ground_loses_more_detail_than_flat_ground(device, rng):
    # Octave k's term is a_k n_k rho_k, rho_k = 1 / (1 + |D_k|^2) with D_k
    # summing the slopes so far (its own included): the detail (octaves 1..5,
    # i.e. A E_6 - E_1) is damped everywhere, and most where the first
    # octave is steep.
    x = rng.uniform(-100, 100, (100_000, 3))
    f = 0.3

    def detail(fractal):
        six, one = Noise(octaves=6, frequency=f, seed=2, fractal=fractal), Noise(frequency=f, seed=2, fractal=fractal)
        return six.amplitude_sum * sample(x, six, gradient=False, device=device) - sample(x, one, gradient=False, device=device)

    eroded, plain = detail("erosion"), detail("fbm")
    _, first = sample(x, Noise(frequency=f, seed=2), device=device)
    slope = np.linalg.norm(first, axis=1) / f  # lattice units
    steep, flat = slope > np.percentile(slope, 80), slope < np.percentile(slope, 20)
    kept_steep = eroded[steep].std() / plain[steep].std()
    kept_flat = eroded[flat].std() / plain[flat].std()
    assert kept_steep < 0.7 * kept_flat < 0.7
    values = sample(x, Noise(octaves=6, frequency=f, seed=2, fractal="erosion"), gradient=False, device=device)
    assert np.abs(values).max() <= 1.0


def test_erosion_tiles_with_a_period(device, rng):
    noise = Noise(octaves=3, frequency=0.5, period=(8.0, None, 4.0), fractal="erosion", seed=1)
    x = np.round(rng.uniform(-10, 10, (2000, 3)) * 1024) / 1024
    v0, g0 = sample(x, noise, device=device)
    v1, g1 = sample(x + np.array([8.0, 0.0, -4.0]), noise, device=device)
    np.testing.assert_allclose(v1, v0, rtol=0, atol=1e-5)
    np.testing.assert_allclose(g1, g0, rtol=0, atol=1e-4 * np.abs(g0).max())
