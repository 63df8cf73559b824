"""The @wp.func noise in a kernel of the user's own, with perlin_warp.warp_params, equals sample()."""

import numpy as np
import pytest
import warp as wp

import perlin_warp as pw
from perlin_warp.fractal import RIDGED, NoiseParams, fractal_gradient, fractal_gradient_of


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


@pytest.mark.parametrize(
    "noise, kernel",
    [
        (pw.Noise(octaves=4, frequency=0.6), user_noise_kernel),
        (pw.Noise(octaves=4, frequency=0.6, fractal="turbulence", seed=5), user_noise_kernel),
        (pw.Noise(octaves=4, frequency=0.6, fractal="ridged", seed=5), user_ridged_seeded_kernel),
    ],
    ids=["fbm reference", "turbulence seeded", "ridged seeded, specialised"],
)
def test_user_kernel_equals_sample(device, rng, noise, kernel):
    host = rng.uniform(-20, 20, (3000, 3)).astype(np.float32)
    points = wp.array(host, dtype=wp.vec3, device=device)
    values = wp.empty(len(host), dtype=float, device=device)
    grads = wp.empty(len(host), dtype=wp.vec3, device=device)
    wp.launch(kernel, len(host), inputs=[points, pw.warp_params(noise, device)], outputs=[values, grads], device=device)
    expected_values, expected_grads = pw.sample(host, noise, device=device)
    # The user's module has other compiler options (no fused multiply-adds on the CPU):
    # last-bit differences, grown by the lattice coordinates of the finest octave.
    np.testing.assert_allclose(values.numpy(), expected_values, rtol=0, atol=1e-5)
    np.testing.assert_allclose(grads.numpy(), expected_grads, rtol=0, atol=1e-4 * np.abs(expected_grads).max())
    assert np.abs(expected_grads).max() > 0.1  # a real field


def test_warp_params_refuses_what_is_not_a_noise():
    with pytest.raises(TypeError, match="perlin_warp.Noise"):
        pw.warp_params({"octaves": 3}, "cpu")
    with pytest.raises(ValueError, match="not available"):
        pw.warp_params(pw.Noise(), "cuda:7")
