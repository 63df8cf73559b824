"""The @wp.func noise in kernels of the user's own (perlin_warp.warp_params) equals the library, and wp.Tape
differentiates through it exactly (the functions carry adjoints built from the analytic derivatives)."""

import numpy as np
import pytest
import reference_fields as rf
import warp as wp

import perlin_warp as pw
from perlin_warp.fractal import (
    RIDGED,
    NoiseParams,
    curl_noise,
    curl_noise_jacobian,
    fractal,
    fractal_gradient,
    fractal_gradient_of,
    fractal_hessian,
    fractal_of,
)


@wp.kernel
def user_noise_kernel(points: wp.array(dtype=wp.vec3), prm: NoiseParams, values: wp.array(dtype=float), grads: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    h, g = fractal_gradient(points[i], prm)
    values[i] = h
    grads[i] = g


@wp.kernel
def user_ridged_seeded_kernel(points: wp.array(dtype=wp.vec3), prm: NoiseParams, values: wp.array(dtype=float), grads: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    h, g = fractal_gradient_of(points[i], prm, RIDGED, 1)
    values[i] = h
    grads[i] = g


@wp.kernel
def user_hessian_kernel(points: wp.array(dtype=wp.vec3), prm: NoiseParams, hessians: wp.array(dtype=wp.mat33)):
    i = wp.tid()
    h, g, hess = fractal_hessian(points[i], prm)
    hessians[i] = hess


@wp.kernel
def user_curl_kernel(points: wp.array(dtype=wp.vec3), prm: NoiseParams, vectors: wp.array(dtype=wp.vec3), jacobians: wp.array(dtype=wp.mat33)):
    i = wp.tid()
    v, j = curl_noise_jacobian(points[i], prm)
    vectors[i] = v
    jacobians[i] = j


FIELDS = [
    pw.Noise(octaves=4, frequency=0.6),
    pw.Noise(octaves=4, frequency=0.6, fractal="turbulence", seed=5),
    pw.Noise(octaves=3, frequency=0.5, basis="simplex", seed=2, fractal="erosion"),
    pw.Noise(octaves=3, frequency=0.5, warp=0.5, warp_octaves=2, basis="simplex"),
]


@pytest.mark.parametrize(
    "noise, kernel",
    [(noise, user_noise_kernel) for noise in FIELDS] + [(pw.Noise(octaves=4, frequency=0.6, fractal="ridged", seed=5), user_ridged_seeded_kernel)],
    ids=[repr(n) for n in FIELDS] + ["ridged seeded, specialised"],
)
def test_user_kernel_equals_sample(device, rng, noise, kernel):
    host = rng.uniform(-20, 20, (3000, 3)).astype(np.float32)
    points = wp.array(host, dtype=wp.vec3, device=device)
    values = wp.full(len(host), np.nan, dtype=float, device=device)
    grads = wp.full(len(host), wp.vec3(np.nan), dtype=wp.vec3, device=device)
    wp.launch(kernel, len(host), inputs=[points, pw.warp_params(noise, device)], outputs=[values, grads], device=device)
    expected_values, expected_grads = pw.sample(host, noise, device=device)
    # The user's module has other compiler options (no fused multiply-adds on the CPU):
    # last-bit differences, grown by the lattice coordinates of the finest octave.
    np.testing.assert_allclose(values.numpy(), expected_values, rtol=0, atol=1e-5)
    np.testing.assert_allclose(grads.numpy(), expected_grads, rtol=0, atol=1e-4 * np.abs(expected_grads).max())
    assert np.abs(expected_grads).max() > 0.1  # a real field


@pytest.mark.parametrize("noise", FIELDS[2:], ids=repr)
def test_user_hessian_and_curl_equal_the_library(device, rng, noise):
    host = rng.uniform(-10, 10, (2000, 3)).astype(np.float32)
    points = wp.array(host, dtype=wp.vec3, device=device)
    prm = pw.warp_params(noise, device)
    hessians = wp.full(len(host), wp.mat33(np.nan), dtype=wp.mat33, device=device)
    wp.launch(user_hessian_kernel, len(host), inputs=[points, prm], outputs=[hessians], device=device)
    _, _, expected = pw.sample(host, noise, hessian=True, device=device)
    np.testing.assert_allclose(hessians.numpy(), expected, rtol=0, atol=1e-4 * np.abs(expected).max())
    vectors = wp.full(len(host), wp.vec3(np.nan), dtype=wp.vec3, device=device)
    jacobians = wp.full(len(host), wp.mat33(np.nan), dtype=wp.mat33, device=device)
    wp.launch(user_curl_kernel, len(host), inputs=[points, prm], outputs=[vectors, jacobians], device=device)
    expected_vectors, expected_jacobians = pw.curl(host, noise, device=device)
    np.testing.assert_allclose(vectors.numpy(), expected_vectors, rtol=0, atol=1e-4 * np.abs(expected_vectors).max())
    np.testing.assert_allclose(jacobians.numpy(), expected_jacobians, rtol=0, atol=1e-4 * np.abs(expected_jacobians).max())


# Losses for wp.Tape: each depends on one public function's outputs.
@wp.kernel
def value_loss(points: wp.array(dtype=wp.vec3), prm: NoiseParams, w: wp.vec3, losses: wp.array(dtype=float)):
    i = wp.tid()
    losses[i] = fractal(points[i], prm)


@wp.kernel
def ridged_value_loss(points: wp.array(dtype=wp.vec3), prm: NoiseParams, w: wp.vec3, losses: wp.array(dtype=float)):
    i = wp.tid()
    losses[i] = fractal_of(points[i], prm, RIDGED, 1)


@wp.kernel
def slope_loss(points: wp.array(dtype=wp.vec3), prm: NoiseParams, w: wp.vec3, losses: wp.array(dtype=float)):
    # A loss on the gradient (e.g. on normals): its derivative needs the Hessian.
    i = wp.tid()
    v, g = fractal_gradient(points[i], prm)
    losses[i] = 0.5 * v + wp.dot(w, g)


@wp.kernel
def hessian_output_loss(points: wp.array(dtype=wp.vec3), prm: NoiseParams, w: wp.vec3, losses: wp.array(dtype=float)):
    i = wp.tid()
    v, g, h = fractal_hessian(points[i], prm)
    losses[i] = 0.5 * v + wp.dot(w, g) + wp.trace(h)


@wp.kernel
def curl_loss(points: wp.array(dtype=wp.vec3), prm: NoiseParams, w: wp.vec3, losses: wp.array(dtype=float)):
    i = wp.tid()
    losses[i] = wp.dot(w, curl_noise(points[i], prm))


def tape_gradient(kernel, x, noise, w, device):
    points = wp.array(x, dtype=wp.vec3, device=device, requires_grad=True)
    losses = wp.zeros(len(x), dtype=float, device=device, requires_grad=True)
    tape = wp.Tape()
    with tape:
        wp.launch(kernel, len(x), inputs=[points, pw.warp_params(noise, device), wp.vec3(*w)], outputs=[losses], device=device)
    tape.backward(grads={losses: wp.ones(len(x), dtype=float, device=device)})
    return points.grad.numpy()


TAPE_NOISES = [
    # Issue 15.5's cases: before the adjoints, the tape's gradient was off by as much as the gradient itself.
    pw.Noise(frequency=0.6),
    pw.Noise(octaves=4, frequency=0.6),
    pw.Noise(octaves=4, frequency=0.6, fractal="ridged", seed=5),
    pw.Noise(octaves=3, frequency=0.5, basis="simplex", seed=2, fractal="erosion", warp=0.4),
]
W = np.array([0.3, -0.7, 0.2])


@pytest.mark.parametrize("noise", TAPE_NOISES, ids=repr)
def test_tape_through_the_public_functions_is_the_analytic_derivative(device, rng, noise):
    x = rng.uniform(-10, 10, (2000, 3))
    x = x[rf.smooth_points(x, noise, rf.stencil_margin(noise, 1e-4), order=2)]  # away from kinks, where the two sides differ
    _, g, h = (r.astype(np.float64) for r in pw.sample(x, noise, hessian=True, device=device))
    scale = np.abs(g).max()

    np.testing.assert_allclose(tape_gradient(value_loss, x, noise, W, device), g, rtol=0, atol=1e-4 * scale)
    expected = 0.5 * g + h @ W
    np.testing.assert_allclose(tape_gradient(slope_loss, x, noise, W, device), expected, rtol=0, atol=1e-4 * np.abs(expected).max())
    # As documented: fractal_hessian's adjoint carries the value and the gradient, not the Hessian output.
    np.testing.assert_allclose(tape_gradient(hessian_output_loss, x, noise, W, device), expected, rtol=0, atol=1e-4 * np.abs(expected).max())


def test_tape_through_fractal_of_with_constants(device, rng):
    noise = pw.Noise(octaves=4, frequency=0.6, fractal="ridged", seed=5)
    x = rng.uniform(-10, 10, (2000, 3))
    x = x[rf.smooth_points(x, noise, rf.stencil_margin(noise, 1e-4))]
    _, g = pw.sample(x, noise, device=device)
    np.testing.assert_allclose(tape_gradient(ridged_value_loss, x, noise, W, device), g, rtol=0, atol=1e-4 * np.abs(g).max())


def test_tape_through_curl_noise_is_the_jacobian_transposed(device, rng):
    noise = pw.Noise(octaves=2, frequency=0.5, seed=3)
    x = rng.uniform(-10, 10, (2000, 3))
    _, jacobians = pw.curl(x, noise, device=device)
    expected = np.einsum("nij,i->nj", jacobians.astype(np.float64), W)
    np.testing.assert_allclose(tape_gradient(curl_loss, x, noise, W, device), expected, rtol=0, atol=1e-4 * np.abs(expected).max())


def test_warp_params_refuses_what_is_not_a_noise():
    with pytest.raises(TypeError, match="perlin_warp.Noise"):
        pw.warp_params({"octaves": 3}, "cpu")
    with pytest.raises(ValueError, match="not available"):
        pw.warp_params(pw.Noise(), "cuda:7")
