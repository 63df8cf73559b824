"""Values equal independent float64 references: Perlin's Java code and the fractal definitions."""

import numpy as np
import pytest
import reference_noise as ref

from perlin_warp import Noise, sample


def as_float32_points(x):
    """The points as the kernels see them, so references get the same inputs."""
    return np.asarray(x, dtype=np.float32).astype(np.float64)


def test_reference_transcriptions_agree(rng):
    # The vectorised reference must equal the line-by-line Java transcription.
    x = rng.uniform(-300, 300, (300, 3))
    java = [ref.perlin_java(*p) for p in x]
    np.testing.assert_allclose(ref.perlin(x), java, rtol=0, atol=1e-14)


def test_perlins_published_value(device):
    value = sample([[3.14, 42.0, 7.0]], Noise(), gradient=False, device=device)
    # ImprovedNoise.noise(3.14, 42, 7) in float64 Java; the difference is float32 rounding.
    np.testing.assert_allclose(value[0], 0.13691995878400012, rtol=0, atol=5e-7)


def test_the_documented_extremum_of_improved_noise_is_reached_over_1(device):
    # Where all eight corners' gradients point at the point (near (0.355, 0.5, 0.519) of a cell) 3D improved
    # noise peaks at 1.0364: the documented range, which said "slightly under 1", was wrong.
    p = np.array([[199.3553, 246.5, 179.5185]])
    top = ref.perlin(as_float32_points(p))[0]
    assert 1.0363 < top < 1.0364
    for fractal in ("fbm", "turbulence", "erosion"):
        value = sample(p, Noise(octaves=1, fractal=fractal), gradient=False, device=device)[0]
        np.testing.assert_allclose(value, top, rtol=0, atol=1e-6)
    assert sample(p, Noise(octaves=1, fractal="ridged"), gradient=False, device=device)[0] >= 0.0


@pytest.mark.parametrize("scale", [3.0, 100.0])
def test_reference_mode_equals_improved_noise(device, rng, scale):
    x = as_float32_points(rng.uniform(-scale, scale, (4000, 3)))
    values, _ = sample(x, Noise(), device=device)
    # Inside a cell the arithmetic is exact-ish: frac(x) is exact in float32.
    np.testing.assert_allclose(values, ref.perlin(x), rtol=0, atol=2e-6)


def test_integer_and_half_integer_coordinates(device):
    grid = np.stack(np.meshgrid(*[np.arange(-4, 4.5, 0.5)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    values = sample(grid, Noise(), gradient=False, device=device)
    np.testing.assert_allclose(values, ref.perlin(grid), rtol=0, atol=1e-6)


NOISES = [
    Noise(seed=0),
    Noise(seed=12345, frequency=0.7),
    Noise(seed=-1),
    Noise(octaves=6, frequency=0.3),
    Noise(octaves=6, frequency=0.3, seed=99),
    Noise(octaves=5, fractal="ridged", frequency=0.2, seed=2**32 - 1),
    Noise(octaves=5, fractal="ridged", frequency=0.2, ridge_offset=0.8, gain=0.6),
    Noise(octaves=4, fractal="turbulence", offset=(10.5, -3.25, 7.0), lacunarity=2.5),
    Noise(octaves=3, period=(8.0, None, 4.0), seed=4),
    Noise(octaves=3, period=5.0, frequency=0.6, lacunarity=3.0),
    Noise(octaves=5, frequency=0.3, basis="simplex"),
    Noise(octaves=5, frequency=0.3, basis="simplex", seed=21, fractal="ridged", offset=(2.5, 0.0, -1.0)),
    Noise(octaves=4, frequency=0.3, basis="simplex", seed=22, fractal="turbulence", lacunarity=2.7),
    Noise(octaves=5, frequency=0.3, fractal="erosion"),
    Noise(octaves=5, frequency=0.3, fractal="erosion", basis="simplex", seed=23, gain=0.6),
    Noise(octaves=3, frequency=0.3, warp=0.8, seed=24),
    Noise(octaves=3, frequency=0.3, warp=2.0, warp_octaves=1, fractal="ridged", period=(10.0, None, None)),
    Noise(octaves=3, frequency=0.3, warp=0.5, basis="simplex", fractal="erosion"),
]


@pytest.mark.parametrize("noise", NOISES, ids=repr)
def test_fractal_values_equal_float64_definition(device, rng, noise):
    x = as_float32_points(rng.uniform(-60, 60, (3000, 3)))
    values = sample(x, noise, gradient=False, device=device)
    top_frequency = noise.frequency * noise.lacunarity ** (noise.octaves - 1)
    # float32 rounding of the lattice coordinates of the finest octave
    # dominates, times the slope (simplex noise is steeper) and the warp's stretch.
    slope = 1.0 if noise.basis == "perlin" else 4.0
    atol = 2e-6 + 60 * top_frequency * 2e-7 * slope * (1 + 4 * noise.warp)
    np.testing.assert_allclose(values, ref.fractal(x, noise), rtol=0, atol=atol)


def test_value_only_and_gradient_kernels_agree(device, rng):
    x = rng.uniform(-20, 20, (2000, 3))
    noise = Noise(octaves=6, fractal="ridged", seed=3, frequency=0.4)
    with_gradient, _ = sample(x, noise, device=device)
    np.testing.assert_allclose(sample(x, noise, gradient=False, device=device), with_gradient, rtol=0, atol=1e-6)
