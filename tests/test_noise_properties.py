"""Analytic properties: lattice zeros, continuity, periodicity, seeds, range."""

import numpy as np
import pytest
import reference_noise as ref

from perlin_warp import Noise, sample


def lattice_points(lo=-6, hi=6):
    axis = np.arange(lo, hi + 1, dtype=np.float64)
    return np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)


@pytest.mark.parametrize("seed", [None, 0, 2024])
def test_zero_at_lattice_points_with_the_corner_gradient(device, seed):
    # At a lattice point only that corner has weight, its ramp is 0 and the
    # fade derivatives vanish: value 0 and gradient = the corner's vector.
    points = lattice_points()
    values, gradients = sample(points, Noise(seed=seed), device=device)
    np.testing.assert_array_equal(values, 0.0)
    cells = points.astype(np.int64)
    if seed is None:
        h = ref.P[ref.P[ref.P[cells[:, 0] & 255] + (cells[:, 1] & 255)] + (cells[:, 2] & 255)]
    else:
        h = ref.seeded_hash(cells[:, 0], cells[:, 1], cells[:, 2], int(ref.mix32(seed)))
    expected = np.stack([ref.grad(h, 1.0, 0.0, 0.0), ref.grad(h, 0.0, 1.0, 0.0), ref.grad(h, 0.0, 0.0, 1.0)], axis=1)
    np.testing.assert_array_equal(gradients, expected)


@pytest.mark.parametrize("noise", [Noise(), Noise(seed=3), Noise(octaves=4, fractal="fbm", frequency=0.5, seed=9)], ids=repr)
def test_value_and_gradient_continuous_across_cell_faces(device, rng, noise):
    # Points on faces x = i / frequency (octave 0), approached from both sides.
    n = 2000
    points = rng.uniform(-8, 8, (n, 3))
    axis = rng.integers(0, 3, n)
    points[np.arange(n), axis] = np.round(points[np.arange(n), axis])
    step = np.zeros((n, 3))
    step[np.arange(n), axis] = 1e-3
    v_lo, g_lo = sample(points - step, noise, device=device)
    v_hi, g_hi = sample(points + step, noise, device=device)
    # Value: C1, so the jump is the slope times 2e-3. Gradient: C1 (the fade's
    # second derivative vanishes too), so it moves by curvature times 2e-3.
    assert np.abs(v_hi - v_lo).max() < 2e-3 * 4 * noise.frequency * 2 ** (noise.octaves - 1)
    assert np.abs(g_hi - g_lo).max() < 2e-3 * 60 * (noise.frequency * 2 ** (noise.octaves - 1)) ** 2


@pytest.mark.parametrize(
    "noise",
    [
        Noise(period=(4.0, 6.0, 10.0)),
        Noise(period=(4.0, 6.0, 10.0), seed=17),
        Noise(period=3.0, frequency=2.0, octaves=4, fractal="ridged"),
        Noise(period=(5.0, None, 2.5), frequency=0.8, octaves=3, lacunarity=3.0, seed=5, fractal="turbulence"),
    ],
    ids=repr,
)
def test_periodic_noise_tiles_exactly_also_below_zero(device, rng, noise):
    period = np.array([p if p is not None else 0.0 for p in noise.period])
    # Coordinates on a 2^-10 grid: x + k * period is then exact in float32.
    x = np.round(rng.uniform(-20, 20, (3000, 3)) * 1024) / 1024
    if noise.fractal != "fbm":
        # Gradients jump at the kinks of |n| and of the ridged weights: stay clear.
        _, min_abs, min_clamp = ref.fractal(x, noise, details=True)
        x = x[(min_abs > 1e-3) & (min_clamp > 1e-3)]
    v0, g0 = sample(x, noise, device=device)
    top = noise.frequency * noise.lacunarity ** (noise.octaves - 1)
    for k in (-3, -1, 1, 2):
        v, g = sample(x + k * period, noise, device=device)
        if noise.octaves == 1 and noise.frequency == 1.0:
            # Same cell fraction, same wrapped corners: bit-identical.
            np.testing.assert_array_equal(v, v0)
            np.testing.assert_array_equal(g, g0)
        else:
            # Octave shifts are added after scaling, so rounding of |q| <= 60 f remains.
            np.testing.assert_allclose(v, v0, rtol=0, atol=60 * top * 2e-7)
            np.testing.assert_allclose(g, g0, rtol=0, atol=60 * top**2 * 1e-6)
    # Non-periodic axes do not repeat.
    free = period == 0
    if free.any():
        shift = np.where(free, 4.0, 0.0)
        assert np.abs(sample(x + shift, noise, gradient=False, device=device) - v0).max() > 0.1


def test_reference_table_repeats_every_256_cells(device, rng):
    # Perlin's permutation has period 256 on every axis; the seeded hash does not.
    x = rng.uniform(-10, 10, (1000, 3))
    np.testing.assert_allclose(sample(x + 256, Noise(), gradient=False, device=device), sample(x, Noise(), gradient=False, device=device), atol=2e-4)
    seeded = Noise(seed=1)
    assert np.abs(sample(x + 256, seeded, gradient=False, device=device) - sample(x, seeded, gradient=False, device=device)).max() > 0.1


def test_seeds_are_deterministic_and_taken_modulo_2_32(device, rng):
    x = rng.uniform(-50, 50, (5000, 3))
    a = sample(x, Noise(seed=42, octaves=3), device=device)
    b = sample(x, Noise(seed=42, octaves=3), device=device)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    np.testing.assert_array_equal(sample(x, Noise(seed=-1), gradient=False, device=device), sample(x, Noise(seed=2**32 - 1), gradient=False, device=device))


def test_different_seeds_are_decorrelated(device, rng):
    x = rng.uniform(-200, 200, (40000, 3))
    fields = [sample(x, Noise(seed=s), gradient=False, device=device) for s in (0, 1, 2, 1000, 2**31)]
    fields.append(sample(x, Noise(), gradient=False, device=device))
    corr = np.corrcoef(np.stack(fields))
    off_diagonal = corr[~np.eye(len(fields), dtype=bool)]
    # 40000 samples of a field with ~1 cell correlation length: |r| ~ 0.01 by chance.
    assert np.abs(off_diagonal).max() < 0.05


def test_seeded_noise_has_the_reference_distribution(device, rng):
    # Same 16 gradients, chosen uniformly: same standard deviation and range.
    x = rng.uniform(-300, 300, (100000, 3))
    reference = sample(x, Noise(), gradient=False, device=device)
    for seed in (5, 77777):
        seeded = sample(x, Noise(seed=seed), gradient=False, device=device)
        assert abs(seeded.std() / reference.std() - 1) < 0.03
        assert abs(seeded.mean()) < 0.01


def test_octaves_do_not_align_at_the_origin(device):
    origin = np.zeros((1, 3))
    for seed in (None, 3):
        assert sample(origin, Noise(seed=seed), gradient=False, device=device)[0] == 0.0
        assert abs(sample(origin, Noise(seed=seed, octaves=4), gradient=False, device=device)[0]) > 1e-3


@pytest.mark.parametrize("basis", ["perlin", "simplex"])
@pytest.mark.parametrize("fractal, lo, hi", [("fbm", -1.0, 1.0), ("turbulence", 0.0, 1.0), ("ridged", 0.0, 1.0), ("erosion", -1.0, 1.0)])
def test_fractals_keep_their_documented_range(device, rng, basis, fractal, lo, hi):
    x = rng.uniform(-100, 100, (100000, 3))
    for octaves in (1, 3, 8):
        values = sample(x, Noise(octaves=octaves, fractal=fractal, seed=8, basis=basis), gradient=False, device=device)
        assert lo <= values.min() and values.max() <= hi
        # and they use a good part of it
        assert values.max() - values.min() > 0.4 * (hi - lo)
