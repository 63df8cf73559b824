"""curl(): the curl of three noise channels, divergence-free, with its exact Jacobian."""

import dataclasses

import numpy as np
import pytest
import reference_fields as rf
import warp as wp

from perlin_warp import Noise, curl, sample

CHANNEL_SEED_STEP = 0x9E3779B9  # channel c of a noise: seed (seed or 0) + c * step, seeded hash

CURL_NOISES = [
    Noise(octaves=3, frequency=0.4),
    Noise(octaves=3, frequency=0.4, seed=12, basis="simplex"),
    Noise(octaves=2, frequency=0.4, seed=5, fractal="erosion", warp=0.3),
]


def channel(noise: Noise, c: int) -> Noise:
    return dataclasses.replace(noise, seed=((0 if noise.seed is None else noise.seed) + c * CHANNEL_SEED_STEP) % 2**32)


@pytest.mark.parametrize("noise", CURL_NOISES, ids=repr)
def test_curl_of_the_channels_gradients(device, rng, noise):
    # v = (d_y h3 - d_z h2, d_z h1 - d_x h3, d_x h2 - d_y h1) / frequency, with
    # the channels' gradients from sample(); and the same from the float64 definition.
    x = rng.uniform(-10, 10, (2000, 3))
    g1, g2, g3 = (sample(x, channel(noise, c), device=device)[1].astype(np.float64) for c in (1, 2, 3))
    expected = np.stack([g3[:, 1] - g2[:, 2], g1[:, 2] - g3[:, 0], g2[:, 0] - g1[:, 1]], axis=1) / noise.frequency
    vectors = curl(x, noise, jacobian=False, device=device)
    np.testing.assert_allclose(vectors, expected, rtol=0, atol=1e-5 * np.abs(expected).max())
    np.testing.assert_allclose(vectors, rf.curl(x, noise), rtol=0, atol=5e-5 * np.abs(expected).max())


@pytest.mark.parametrize("noise", CURL_NOISES, ids=repr)
def test_divergence_is_zero_and_the_jacobian_is_the_derivative(device, rng, noise):
    x = rng.uniform(-10, 10, (2000, 3))
    vectors, jacobians = curl(x, noise, device=device)
    # The Jacobian kernel takes its gradients from the Hessian code: the same up to rounding (CUDA
    # contracts multiply-adds differently in the two kernels: up to 1.3x the CPU's 2e-6 seen on an H200).
    alone = curl(x, noise, jacobian=False, device=device)
    rounding = 4e-6 if str(device).startswith("cuda") else 2e-6
    np.testing.assert_allclose(vectors, alone, rtol=0, atol=rounding * np.abs(alone).max())
    scale = np.abs(jacobians).max()
    assert scale > 0.1
    # The six Hessian terms of the trace cancel in pairs: only the rounding of three subtractions is left.
    assert np.abs(np.trace(jacobians, axis1=1, axis2=2)).max() <= 1e-6 * scale

    # Keep the difference stencils where every channel's Hessian is smooth (each has its own warp).
    h = 1e-3 / noise.frequency
    keep = np.all([rf.smooth_points(x, channel(noise, c), rf.stencil_margin(noise, h), order=2) for c in (1, 2, 3)], axis=0)
    assert keep.mean() > 0.5
    x, jacobians = x[keep], jacobians[keep]

    def central(step):
        columns = []
        for a, e in enumerate(np.eye(3)):
            hi, lo = (x + step * e).astype(np.float32), (x - step * e).astype(np.float32)
            columns.append((curl(hi, noise, jacobian=False, device=device).astype(np.float64) - curl(lo, noise, jacobian=False, device=device)) / (hi[:, a].astype(np.float64) - lo[:, a])[:, None])
        return np.stack(columns, axis=2)  # [n, i, j] = d v_i / d x_j

    differences = (4 * central(h / 2) - central(h)) / 3
    np.testing.assert_allclose(jacobians, differences, rtol=0, atol=1e-2 * scale)


def test_the_flux_through_a_closed_surface_vanishes(device):
    # Divergence-free, integrated: the flux of v out of a sphere of radius 2 is 0
    # (while each hemisphere's flux is not).
    u, w = np.meshgrid(np.linspace(0, 1, 400, endpoint=False) + 1 / 800, np.linspace(0, 1, 200, endpoint=False) + 1 / 400)
    theta, phi = 2 * np.pi * u.ravel(), np.arccos(1 - 2 * w.ravel())
    normals = np.stack([np.sin(phi) * np.cos(theta), np.sin(phi) * np.sin(theta), np.cos(phi)], axis=1)
    vectors = curl(2.0 * normals + np.array([0.3, -1.1, 0.7]), Noise(octaves=2, frequency=0.5, seed=4), jacobian=False, device=device)
    flux = (vectors * normals).sum(axis=1)  # equal-area samples
    assert abs(flux.mean()) < 2e-3 * np.abs(flux).mean()
    assert abs(flux[normals[:, 2] > 0].mean()) > 0.02 * np.abs(flux).mean()


def test_input_kinds_and_shapes(device, rng):
    grid = rng.uniform(-5, 5, (4, 5, 3))
    vectors, jacobians = curl(grid, Noise(seed=1), device=device)
    assert vectors.shape == (4, 5, 3) and jacobians.shape == (4, 5, 3, 3) and vectors.dtype == np.float32
    points = wp.array(grid.reshape(-1, 3), dtype=wp.vec3, device=device)
    wp_vectors, wp_jacobians = curl(points, Noise(seed=1))
    assert wp_vectors.dtype == wp.vec3 and wp_jacobians.dtype == wp.mat33 and wp_vectors.device == points.device
    np.testing.assert_array_equal(wp_vectors.numpy(), vectors.reshape(-1, 3))
    np.testing.assert_array_equal(wp_jacobians.numpy(), jacobians.reshape(-1, 3, 3))
    empty = curl(np.zeros((0, 3)), device=device, jacobian=False)
    assert empty.shape == (0, 3)


def test_the_seed_picks_the_channels(device, rng):
    x = rng.uniform(-5, 5, (1000, 3))
    a = curl(x, Noise(seed=1), jacobian=False, device=device)
    b = curl(x, Noise(seed=2), jacobian=False, device=device)
    assert np.abs(a - b).max() > 0.5
    np.testing.assert_array_equal(curl(x, Noise(), jacobian=False, device=device), curl(x, Noise(seed=0), jacobian=False, device=device))


@pytest.mark.parametrize(
    "points, message",
    [(np.zeros((3, 2)), r"shape \(\.\.\., 3\)"), (np.array([[np.nan, 0.0, 0.0]]), "NaN or infinite")],
)
def test_bad_points(points, message):
    with pytest.raises(ValueError, match=message):
        curl(points, device="cpu")


def test_noise_must_be_a_noise():
    with pytest.raises(TypeError, match="perlin_warp.Noise"):
        curl(np.zeros((2, 3)), {"seed": 1}, device="cpu")
