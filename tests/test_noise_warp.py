"""Domain warp: f(p + W/frequency q(p)) with exact derivatives; W = 0 is the unwarped noise, bit for bit."""

import dataclasses

import numpy as np
import pytest
import reference_noise as ref

from perlin_warp import Noise, sample

WARP_SEED_STEP = 0x85EBCA6B  # documented in perlin_warp.domain_warp
CHANNEL_SEED_STEP = 0x9E3779B9


def warp_field(noise: Noise, m: int) -> Noise:
    """Warp field q_m of ``noise`` as a Noise of its own: seeded fBm, seed mix32(field seed + (m + 1) step)."""
    base = 0 if noise.seed is None else noise.seed
    seed = int(ref.mix32((base + (m + 1) * WARP_SEED_STEP) % 2**32))
    return dataclasses.replace(noise, seed=seed, fractal="fbm", octaves=noise.warp_octave_count, warp=0.0, warp_octaves=None)


@pytest.mark.parametrize(
    "noise",
    [
        Noise(octaves=3, frequency=0.4, warp=0.8, seed=5),
        Noise(octaves=3, frequency=0.4, warp=1.5, warp_octaves=1, fractal="ridged", offset=(1.0, -2.0, 0.5)),
        Noise(octaves=2, frequency=0.6, warp=0.5, basis="simplex", seed=9, fractal="erosion"),
        # More warp octaves than octaves: each warp field has all of them (they were cut to `octaves`).
        Noise(octaves=1, frequency=0.4, warp=1.0, warp_octaves=4, seed=5),
    ],
    ids=repr,
)
def test_warp_is_the_noise_at_the_displaced_point(device, rng, noise):
    # The value at x is the unwarped noise at y = x + (W / frequency) q(x)
    # (W in wavelengths of the first octave), and the gradient is
    # (I + W/f J_q)^T grad F(y): all from plain sample() calls.
    x = rng.uniform(-10, 10, (3000, 3))
    wavelength = 1.0 / noise.frequency
    fields = [sample(x, warp_field(noise, m), device=device) for m in range(3)]
    q = np.stack([v for v, _ in fields], axis=1).astype(np.float64)
    jq = np.stack([g for _, g in fields], axis=1).astype(np.float64)  # row m: grad q_m
    y = x + noise.warp * wavelength * q
    unwarped = dataclasses.replace(noise, warp=0.0)
    expected, expected_grad_at_y = sample(y, unwarped, device=device)
    m = np.eye(3) + noise.warp * wavelength * jq
    expected_gradient = np.einsum("nji,nj->ni", m, expected_grad_at_y)

    values, gradients = sample(x, noise, device=device)
    top = noise.frequency * noise.lacunarity ** (noise.octaves - 1)
    # y is rounded to float32 on the way in: ulp(10) moves the value by |grad| times it.
    np.testing.assert_allclose(values, expected, rtol=0, atol=2e-6 + 1e-6 * np.abs(expected_grad_at_y).max())
    np.testing.assert_allclose(gradients, expected_gradient, rtol=0, atol=5e-5 * np.abs(expected_gradient).max() * (1 + top))
    # The warp really moves things: about a feature size per unit of W.
    shift = np.linalg.norm(y - x, axis=1) / wavelength
    assert 0.1 * noise.warp < np.median(shift) < noise.warp


@pytest.mark.parametrize("fractal", ["fbm", "ridged", "erosion"])
@pytest.mark.parametrize("basis", ["perlin", "simplex"])
def test_zero_warp_is_bit_identical_to_no_warp(device, rng, basis, fractal):
    x = rng.uniform(-20, 20, (2000, 3))
    plain = Noise(octaves=4, frequency=0.3, basis=basis, fractal=fractal, seed=3)
    zero = Noise(octaves=4, frequency=0.3, basis=basis, fractal=fractal, seed=3, warp=0.0, warp_octaves=2)
    for a, b in zip(sample(x, plain, hessian=True, device=device), sample(x, zero, hessian=True, device=device)):
        np.testing.assert_array_equal(a, b)


def test_warped_periodic_noise_still_tiles(device, rng):
    noise = Noise(octaves=2, frequency=0.5, period=(6.0, 4.0, None), warp=0.7, seed=2)
    x = np.round(rng.uniform(-10, 10, (2000, 3)) * 1024) / 1024
    v0, g0 = sample(x, noise, device=device)
    v1, g1 = sample(x + np.array([-6.0, 8.0, 0.0]), noise, device=device)
    np.testing.assert_allclose(v1, v0, rtol=0, atol=2e-5)
    np.testing.assert_allclose(g1, g0, rtol=0, atol=2e-4 * np.abs(g0).max())


def test_warp_octaves_default_to_the_octaves():
    assert Noise(octaves=5).warp_octave_count == 5
    assert Noise(octaves=5, warp_octaves=2).warp_octave_count == 2
