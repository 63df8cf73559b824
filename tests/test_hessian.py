"""Hessians (and the third derivatives erosion needs) are the derivatives of the gradients."""

import numpy as np
import pytest
import reference_fields as rf
import reference_simplex as rs
import warp as wp

from perlin_warp import Noise, sample
from perlin_warp._noise_struct import lattice_tables
from perlin_warp.noise import perlin_hessian, perlin_third
from perlin_warp.simplex import simplex_hessian, simplex_third

HESSIAN_NOISES = [
    Noise(octaves=3, frequency=0.4),
    Noise(octaves=3, frequency=0.4, seed=2, fractal="ridged"),
    Noise(octaves=3, frequency=0.4, seed=3, fractal="turbulence"),
    Noise(octaves=3, frequency=0.4, seed=4, fractal="erosion"),
    Noise(octaves=3, frequency=0.4, period=(5.0, 5.0, None), fractal="erosion"),
    Noise(basis="simplex"),
    Noise(octaves=3, frequency=0.4, basis="simplex", seed=5),
    Noise(octaves=3, frequency=0.4, basis="simplex", seed=6, fractal="erosion"),
    Noise(octaves=2, frequency=0.4, seed=7, warp=0.4),
    Noise(octaves=2, frequency=0.4, basis="simplex", seed=8, fractal="ridged", warp=0.2, warp_octaves=1),
]


def richardson(func, x, h):
    """``d func / dx`` (func's values: (n, ...)) by Richardson-extrapolated central differences, axis 1."""

    def central(step):
        columns = []
        for a, e in enumerate(np.eye(3)):
            # The float32 points the kernels see, and the step between them as it is.
            hi, lo = (x + step * e).astype(np.float32), (x - step * e).astype(np.float32)
            gap = (hi[:, a].astype(np.float64) - lo[:, a]).reshape((-1,) + (1,) * (func(x[:1]).ndim - 1))
            columns.append((func(hi).astype(np.float64) - func(lo)) / gap)
        return np.stack(columns, axis=-1)

    return (4 * central(h / 2) - central(h)) / 3


@pytest.mark.parametrize("noise", HESSIAN_NOISES, ids=repr)
def test_hessian_is_symmetric_and_comes_with_the_same_value_and_gradient(device, rng, noise):
    x = rng.uniform(-20, 20, (3000, 3))
    values, gradients, hessians = sample(x, noise, hessian=True, device=device)
    assert hessians.shape == (3000, 3, 3) and hessians.dtype == np.float32
    np.testing.assert_array_equal(hessians, np.swapaxes(hessians, 1, 2))
    plain_values, plain_gradients = sample(x, noise, device=device)
    # The warp's lookup point is rounded differently by the two kernels.
    np.testing.assert_allclose(values, plain_values, rtol=0, atol=2e-6 * (1 + 10 * noise.warp))
    np.testing.assert_allclose(gradients, plain_gradients, rtol=0, atol=2e-5 * np.abs(plain_gradients).max())
    assert np.abs(hessians).max() > 0.1  # a real field


@pytest.mark.parametrize("noise", HESSIAN_NOISES, ids=repr)
def test_hessian_equals_differences_of_the_tools_own_gradients(device, rng, noise):
    extent = 20.0
    x = rng.uniform(-extent, extent, (3000, 3))
    h = 1e-3 / noise.frequency
    keep = rf.smooth_points(x, noise, rf.stencil_margin(noise, h), order=2)
    assert keep.mean() > 0.3
    x = x[keep]
    _, _, hessians = sample(x, noise, hessian=True, device=device)
    # Row i of the Hessian is the gradient's derivative along x_i (and, symmetric, the column).
    differences = richardson(lambda p: sample(p, noise, device=device)[1], x, h)
    # Truncation is gone (Richardson, smooth stencils); what is left is the
    # float32 rounding of the finest lattice coordinate q ~ extent * f (its
    # ulp moves the gradient by |H| ulp / f), divided by the step.
    top = noise.frequency * noise.lacunarity ** (noise.octaves - 1)
    rounding = 4e-7 * (extent * top + 3) / (top * h)
    scale = np.abs(hessians).max()
    np.testing.assert_allclose(hessians, differences, rtol=0, atol=(2e-3 + rounding) * scale)


@pytest.mark.parametrize("noise", HESSIAN_NOISES[:4] + HESSIAN_NOISES[6:], ids=repr)
def test_hessian_equals_float64_second_differences_of_the_definition(device, rng, noise):
    x = rng.uniform(-20, 20, (1500, 3)).astype(np.float32).astype(np.float64)
    h = 1e-4 / noise.frequency
    keep = rf.smooth_points(x, noise, rf.stencil_margin(noise, 4 * h), order=2)
    assert keep.mean() > 0.5
    x = x[keep]
    _, _, hessians = sample(x, noise, hessian=True, device=device)
    coarse = rf.central_hessian(lambda p: rf.fractal(p, noise), x, 2 * h)
    fine = rf.central_hessian(lambda p: rf.fractal(p, noise), x, h)
    expected = (4 * fine - coarse) / 3  # Richardson: the h^2 term cancels
    np.testing.assert_allclose(hessians, expected, rtol=0, atol=3e-4 * np.abs(expected).max())


def test_perlin_hessian_vanishes_at_lattice_points(device):
    # At a lattice point only that corner has weight and s' = s'' = 0 there:
    # every term of every second derivative (module docstring) has a factor s' or s''.
    grid = np.stack(np.meshgrid(*[np.arange(-3.0, 4.0)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    _, _, hessians = sample(grid, Noise(seed=4), hessian=True, device=device)
    np.testing.assert_array_equal(hessians, 0.0)


@wp.kernel
def _third_derivatives(
    points: wp.array(dtype=wp.vec3),
    perm: wp.array(dtype=wp.uint8),
    gradients: wp.array(dtype=wp.vec3),
    seeded: int,
    simplex_basis: int,
    hessians: wp.array(dtype=wp.mat33),
    dhx: wp.array(dtype=wp.mat33),
    dhy: wp.array(dtype=wp.mat33),
    dhz: wp.array(dtype=wp.mat33),
    mismatch: wp.array(dtype=float),
):
    i = wp.tid()
    p = points[i]
    seed = wp.uint32(12345)
    if simplex_basis == 1:
        v, g, h, tx, ty, tz = simplex_third(p, seed, seeded, perm, gradients)
        v2, g2, h2 = simplex_hessian(p, seed, seeded, perm, gradients)
    else:
        v, g, h, tx, ty, tz = perlin_third(p, wp.vec3i(0, 0, 0), seed, seeded, perm, gradients)
        v2, g2, h2 = perlin_hessian(p, wp.vec3i(0, 0, 0), seed, seeded, perm, gradients)
    hessians[i] = h
    dhx[i] = tx
    dhy[i] = ty
    dhz[i] = tz
    # The two functions must agree on what they share.
    mismatch[i] = wp.abs(v - v2) + wp.length(g - g2) + wp.ddot(h - h2, h - h2)


@pytest.mark.parametrize("basis, seeded", [(0, 0), (0, 1), (1, 0), (1, 1)], ids=["perlin", "perlin seeded", "simplex", "simplex seeded"])
def test_third_derivatives_equal_differences_of_the_hessian(device, rng, basis, seeded):
    x = rng.uniform(-10, 10, (2000, 3))
    if basis == 0:
        frac = x - np.floor(x)
        x = x[np.minimum(frac, 1 - frac).min(axis=1) > 5e-3]  # third derivatives jump at cell faces
    elif not seeded:
        x = x[rs.face_distance(x) > 5e-3]  # radius 0.6 jumps at simplex faces
    perm, table = lattice_tables(device)

    def run(points):
        arrays = [wp.empty(len(points), dtype=wp.mat33, device=device) for _ in range(4)]
        mismatch = wp.empty(len(points), dtype=float, device=device)
        wp.launch(
            _third_derivatives,
            len(points),
            inputs=[wp.array(points, dtype=wp.vec3, device=device), perm, table, seeded, basis],
            outputs=arrays + [mismatch],
            device=device,
        )
        assert mismatch.numpy().max() < 1e-10
        return [a.numpy() for a in arrays]

    _, dhx, dhy, dhz = run(x)
    third = np.stack([dhx, dhy, dhz], axis=-1)  # third[n, a, b, c] = d^3 / da db dc
    differences = richardson(lambda p: run(p)[0], x, 1e-3)
    np.testing.assert_allclose(third, differences, rtol=0, atol=2e-3 * np.abs(third).max())
    # Fully symmetric in its three indices.
    np.testing.assert_allclose(third, np.transpose(third, (0, 3, 2, 1)), rtol=0, atol=1e-5 * np.abs(third).max())


def test_warp_array_in_mat33_array_out(device, rng):
    x = rng.uniform(-5, 5, (500, 3))
    points = wp.array(x, dtype=wp.vec3, device=device)
    values, gradients, hessians = sample(points, Noise(octaves=2, seed=1), hessian=True)
    assert isinstance(hessians, wp.array) and hessians.dtype == wp.mat33 and hessians.device == points.device
    _, _, host = sample(x, Noise(octaves=2, seed=1), hessian=True, device=device)
    np.testing.assert_array_equal(hessians.numpy(), host)


def test_hessian_needs_the_gradient():
    with pytest.raises(ValueError, match="hessian=True returns the gradients too"):
        sample(np.zeros((2, 3)), hessian=True, gradient=False, device="cpu")
