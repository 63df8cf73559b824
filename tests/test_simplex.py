"""Simplex noise equals independent float64 transcriptions of the published algorithm; range, scale, seeds."""

import itertools

import numpy as np
import pytest
import reference_noise as ref
import reference_simplex as rs

from perlin_warp import Noise, sample
from perlin_warp.simplex import CONTINUOUS_SCALE


def as_float32_points(x):
    """The points as the kernels see them, so references get the same inputs."""
    return np.asarray(x, dtype=np.float32).astype(np.float64)


def test_reference_transcriptions_agree(rng):
    # The vectorised reference must equal the line-by-line Java transcription.
    x = rng.uniform(-300, 300, (500, 3))
    java = [rs.simplex_java(*p) for p in x]
    np.testing.assert_allclose(rs.simplex(x), java, rtol=0, atol=1e-14)


@pytest.mark.parametrize("scale", [3.0, 100.0, 1e4])
def test_reference_mode_equals_gustavsons_simplex_noise(device, rng, scale):
    # seed=None, one octave at frequency 1: SimplexNoise.noise(x, y, z) to float32 rounding,
    # at any distance from the origin (the skew is computed exactly).
    x = as_float32_points(rng.uniform(-scale, scale, (3000, 3)))
    values = sample(x, Noise(basis="simplex"), gradient=False, device=device)
    java = np.array([rs.simplex_java(*p) for p in x])
    np.testing.assert_allclose(values, java, rtol=0, atol=2e-6)
    assert np.abs(java).max() > 0.5  # a real field


@pytest.mark.parametrize("seed", [None, 0])
def test_simplex_is_right_where_the_coordinates_sum_past_2_to_the_24(device, rng, seed):
    # Each coordinate under 2^24 (exact in float32), their sum up to 3 * 2^24: the skew's sum of the
    # cell's integer corner was taken in float32, where it rounds, and picked the wrong simplex there.
    sign = rng.choice([-1.0, 1.0], (3000, 1))
    x = as_float32_points(sign * rng.uniform(5.6e6, 8e6, (3000, 3)) + rng.uniform(0, 1, (3000, 3)))
    assert (np.abs(x.sum(axis=1)) >= 2**24).mean() > 0.9
    values = sample(x, Noise(basis="simplex", seed=seed), gradient=False, device=device)
    if seed is None:
        expected = np.array([rs.simplex_java(*p) for p in x])
    else:
        expected = rs.simplex(x, seed=int(ref.mix32(seed)))
    # (float32 positions 0.5-1 apart: the offsets into the cell are exact, so is the value to 1e-6)
    np.testing.assert_allclose(values, expected, rtol=0, atol=2e-6)


def test_reference_mode_differs_only_exactly_on_simplex_faces(device):
    # Half-integer grids lie mostly on simplex faces, where radius 0.6 makes
    # the value jump and a tie picks the side: there (only there) the float32
    # tie-break may differ from Gustavson's double rounding.
    grid = np.stack(np.meshgrid(*[np.arange(-4, 4.5, 0.5)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    values = sample(grid, Noise(basis="simplex"), gradient=False, device=device)
    java = np.array([rs.simplex_java(*p) for p in grid])
    differs = np.abs(values - java) > 2e-6
    assert np.all(rs.face_distance(grid[differs]) == 0.0)
    # Shifted off the faces, the same grid matches everywhere.
    shifted = grid + np.array([0.1234, 0.377, 0.0517])
    java = np.array([rs.simplex_java(*p) for p in shifted])
    np.testing.assert_allclose(sample(shifted, Noise(basis="simplex"), gradient=False, device=device), java, rtol=0, atol=2e-6)


@pytest.mark.parametrize("seed", [0, 77, 2**32 - 1])
def test_seeded_simplex_equals_its_specification(device, rng, seed):
    # Hashed corners, radius^2 0.5, scale CONTINUOUS_SCALE; octave 0's seed is mix32(seed).
    x = as_float32_points(rng.uniform(-50, 50, (3000, 3)))
    values, gradients = sample(x, Noise(basis="simplex", seed=seed), device=device)
    expected, expected_gradients = rs.simplex(x, seed=int(ref.mix32(seed)), gradient=True)
    np.testing.assert_allclose(values, expected, rtol=0, atol=2e-6)
    np.testing.assert_allclose(gradients, expected_gradients, rtol=0, atol=2e-5 * np.abs(expected_gradients).max())


def test_reference_gradient_equals_the_analytic_one(device, rng):
    x = as_float32_points(rng.uniform(-50, 50, (3000, 3)))
    _, gradients = sample(x, Noise(basis="simplex"), device=device)
    _, expected = rs.simplex(x, gradient=True)
    np.testing.assert_allclose(gradients, expected, rtol=0, atol=2e-5 * np.abs(expected).max())


def test_continuous_scale_is_one_over_the_largest_value(rng):
    # No choice of the 12 gradients reaches past 1: K * max = 1 (the search
    # gives a lower bound of the max, so K * bound <= 1, and it gets close).
    largest = rs.largest_value(0.5, rng)
    assert 0.9995 <= CONTINUOUS_SCALE * largest <= 1 + 1e-9
    # The same rule for Gustavson's radius: his scale 32 keeps |n| under 0.98.
    assert 0.975 < 32 * rs.largest_value(0.6, rng) < 0.98


def test_half_is_the_largest_radius_that_stays_inside_the_corners_simplices(rng):
    # Geometry behind the continuous radius: from any point of a simplex, every
    # lattice vertex that is not one of its 4 corners is at least sqrt(0.5) away.
    a = rng.random((100_000, 3))
    points = a - a.sum(axis=1, keepdims=True) * rs.G3
    cell, steps, _ = rs.simplex_corners(points)
    corners = cell[None] + steps
    nearest = np.full(len(points), np.inf)
    for step in itertools.product(range(-1, 3), repeat=3):
        vertex = cell + np.array(step)
        is_corner = np.any([(corners[c] == vertex).all(axis=1) for c in range(4)], axis=0)
        position = vertex - vertex.sum(axis=1, keepdims=True) * rs.G3
        d2 = ((points - position) ** 2).sum(axis=1)
        nearest = np.minimum(nearest, np.where(is_corner, np.inf, d2))
    assert nearest.min() >= 0.5
    assert nearest.min() < 0.502  # and 0.5 is reached (the bound is tight)


@pytest.mark.parametrize("seed, lo, hi", [(None, -0.979, 0.979), (5, -1.0, 1.0)])
def test_simplex_keeps_its_range(device, rng, seed, lo, hi):
    x = rng.uniform(-300, 300, (200_000, 3))
    values = sample(x, Noise(basis="simplex", seed=seed), gradient=False, device=device)
    assert lo <= values.min() and values.max() <= hi
    assert values.max() - values.min() > 1.6  # and uses most of it
    for octaves in (3, 8):
        fbm = sample(x, Noise(basis="simplex", seed=seed, octaves=octaves), gradient=False, device=device)
        assert lo <= fbm.min() and fbm.max() <= hi


def test_simplex_seeds_are_decorrelated_and_alike(device, rng):
    x = rng.uniform(-200, 200, (40000, 3))
    fields = [sample(x, Noise(basis="simplex", seed=s), gradient=False, device=device) for s in (0, 1, 2**31)]
    fields.append(sample(x, Noise(basis="simplex"), gradient=False, device=device))
    fields.append(sample(x, Noise(seed=0), gradient=False, device=device))  # Perlin with the same seed
    corr = np.corrcoef(np.stack(fields))
    assert np.abs(corr[~np.eye(len(fields), dtype=bool)]).max() < 0.05
    # Same gradient set and radius for every seed: the same spread.
    assert abs(fields[1].std() / fields[0].std() - 1) < 0.03


def test_simplex_has_no_lattice_zeros(device):
    # Unlike Perlin noise, simplex noise is not zero at integer points:
    # several corners reach each lattice point.
    grid = np.stack(np.meshgrid(*[np.arange(-3.0, 4.0)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    values = sample(grid, Noise(basis="simplex", seed=3), gradient=False, device=device)
    assert np.count_nonzero(np.abs(values) > 1e-3) > 0.5 * len(grid)


def test_period_is_refused_with_simplex():
    with pytest.raises(ValueError, match=r"Noise.period = 4.0 is invalid: must be None with basis='simplex'"):
        Noise(basis="simplex", period=4.0)


def points_on_simplex_faces(rng, n):
    """Random points on simplex faces (planes a_i = a_j and a_i = 0 of the skewed cell) and unit normals."""
    a = rng.random((n, 3))
    cells = rng.integers(-20, 20, (n, 3))
    kind = rng.integers(0, 6, n)
    normals = np.zeros((n, 3))
    for k, (i, j) in enumerate([(0, 1), (0, 2), (1, 2)]):
        on = kind == k
        a[on, j] = a[on, i]
        normals[on, i], normals[on, j] = 1.0, -1.0
    for i in range(3):
        on = kind == 3 + i
        a[on, i] = 0.0
        normals[on] = rs.F3
        normals[on, i] += 1.0
    skewed = cells + a
    return skewed - rs.G3 * skewed.sum(axis=1, keepdims=True), normals / np.linalg.norm(normals, axis=1, keepdims=True)


def two_sided(points, normals, eps=1e-4):
    lo = (points - eps * normals).astype(np.float32).astype(np.float64)
    hi = (points + eps * normals).astype(np.float32).astype(np.float64)
    return lo, hi, hi - lo


def test_seeded_simplex_is_continuous_across_faces(device, rng):
    # Radius^2 0.5: no jump in value or gradient. The smooth change over the
    # step s is removed with the field's own gradient and Hessian.
    lo, hi, s = two_sided(*points_on_simplex_faces(rng, 20000))
    noise = Noise(basis="simplex", seed=11)
    v_lo, g_lo, h_lo = (r.astype(np.float64) for r in sample(lo, noise, hessian=True, device=device))
    v_hi, g_hi, h_hi = (r.astype(np.float64) for r in sample(hi, noise, hessian=True, device=device))
    value_jump = v_hi - v_lo - 0.5 * np.einsum("ni,ni->n", s, g_hi + g_lo)
    gradient_jump = (g_hi - 0.5 * np.einsum("nij,nj->ni", h_hi, s)) - (g_lo + 0.5 * np.einsum("nij,nj->ni", h_lo, s))
    assert np.abs(value_jump).max() < 1e-5
    assert np.abs(gradient_jump).max() < 1e-4 * np.abs(g_lo).max()


def test_reference_simplex_jumps_as_gustavsons_algorithm_does(device, rng):
    # Radius^2 0.6 jumps across faces; the jumps are the algorithm's, point
    # by point (float64 transcription at the same two points).
    lo, hi, s = two_sided(*points_on_simplex_faces(rng, 20000))
    noise = Noise(basis="simplex")
    (v_lo, g_lo), (v_hi, g_hi) = sample(lo, noise, device=device), sample(hi, noise, device=device)
    jump = v_hi.astype(np.float64) - v_lo - 0.5 * np.einsum("ni,ni->n", s, g_hi.astype(np.float64) + g_lo)
    (r_lo, rg_lo), (r_hi, rg_hi) = rs.simplex(lo, gradient=True), rs.simplex(hi, gradient=True)
    expected = r_hi - r_lo - 0.5 * np.einsum("ni,ni->n", s, rg_hi + rg_lo)
    np.testing.assert_allclose(jump, expected, rtol=0, atol=2e-6)
    np.testing.assert_allclose(g_hi - g_lo, rg_hi - rg_lo, rtol=0, atol=5e-5)
    assert np.abs(expected).max() > 3e-3  # they are real (documented: up to 6.4e-3)
