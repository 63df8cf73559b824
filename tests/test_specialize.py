"""Kernels specialised per fractal type and hash compute the same field as the generic ones."""

import numpy as np
import pytest
import reference_noise as ref
import warp as wp
from meshes_for_tests import grid_plane

from perlin_warp import Noise, displace
from perlin_warp._noise_struct import noise_params
from perlin_warp._specialize import FieldKind, specialization, specialized_module
from perlin_warp.sample import sample_kernels

FIELDS = [
    Noise(octaves=5, frequency=0.4),
    Noise(octaves=5, frequency=0.4, seed=8),
    Noise(octaves=5, fractal="ridged", frequency=0.3),
    Noise(octaves=5, fractal="ridged", frequency=0.3, seed=8, ridge_offset=0.9),
    Noise(octaves=5, fractal="turbulence", frequency=0.5),
    Noise(octaves=5, fractal="turbulence", frequency=0.5, seed=8, period=4.0),
    Noise(octaves=4, frequency=0.4, basis="simplex"),
    Noise(octaves=4, frequency=0.4, basis="simplex", seed=8, fractal="erosion"),
    Noise(octaves=4, frequency=0.4, fractal="erosion", warp=0.5, warp_octaves=3),
]


@pytest.mark.parametrize("noise", FIELDS, ids=repr)
@pytest.mark.parametrize("fade", [None, (0.2, 0.9)], ids=["no fade", "fade"])
def test_specialised_kernels_equal_the_generic_ones(device, rng, noise, fade):
    # Two compilations of one definition: one reads the type and hash at run
    # time, the other has them as constants. With the fade, the 3rd octave is
    # partly faded and the 4th and 5th are skipped.
    points = wp.array(rng.uniform(-30, 30, (4000, 3)).astype(np.float32), dtype=wp.vec3, device=device)
    prm = noise_params(noise, device, fade=fade)
    results = []
    for kernels in (sample_kernels(*specialization(prm)), sample_kernels(None, None)):
        values = wp.empty(points.shape[0], dtype=float, device=device)
        both = wp.empty(points.shape[0], dtype=float, device=device)
        gradients = wp.empty(points.shape[0], dtype=wp.vec3, device=device)
        wp.launch(kernels[0], points.shape[0], inputs=[points, prm], outputs=[values], device=device)
        wp.launch(kernels[1], points.shape[0], inputs=[points, prm], outputs=[both, gradients], device=device)
        results.append((values.numpy(), both.numpy(), gradients.numpy()))
    (values, both, gradients), (generic_values, generic_both, generic_gradients) = results
    assert np.abs(values).max() > 0.05  # a real field
    scale = np.abs(generic_gradients).max()
    if not str(device).startswith("cuda"):
        np.testing.assert_allclose(values, generic_values, rtol=0, atol=2e-6)
        np.testing.assert_allclose(both, generic_both, rtol=0, atol=2e-6)
        np.testing.assert_allclose(gradients, generic_gradients, rtol=0, atol=2e-5 * scale)
        return
    # CUDA contracts multiply-adds differently in the two compilations. Almost every point still
    # agrees to float32 rounding (values 5.5e-6 on an H200), but a few do not, and they are expected:
    # a point within rounding of a simplex face falls into the neighbouring simplex in one kernel
    # (Gustavson's r^2 = 0.6 jumps there), and erosion and warp feed one octave's gradient into the
    # next, amplifying a last-bit difference. On an H200, up to 0.2% of the points differed by up to
    # 4.5e-4 of the largest gradient (1.3e-5 in a value). Not yet rerun on CUDA with this check.
    assert_close_but_rare(values, generic_values, atol=8e-6, cap=1e-4)
    assert_close_but_rare(both, generic_both, atol=8e-6, cap=1e-4)
    assert_close_but_rare(gradients, generic_gradients, atol=2e-5 * scale, cap=2e-3 * scale)


def assert_close_but_rare(actual, expected, atol, cap, fraction=0.01):
    """All of ``actual`` within ``cap`` of ``expected``, and all but ``fraction`` of the points within ``atol``."""
    error = np.abs(np.asarray(actual, np.float64) - expected).reshape(len(expected), -1).max(axis=1)
    assert error.max() <= cap, f"largest difference {error.max():.3g} > {cap:.3g}"
    assert np.mean(error > atol) <= fraction, f"{np.mean(error > atol):.2%} of the points differ by more than {atol:.3g}"


@pytest.mark.parametrize("fractal", ["fbm", "ridged"])
def test_vector_channels_mix_reference_and_seeded_hashes(device, fractal):
    # Without a seed, channel 0 uses Perlin's permutation and channels 1, 2 the
    # seeded hash: one kernel holds both specialisations.
    vertices, faces = grid_plane(16)
    noise = Noise(frequency=0.9, octaves=3, fractal=fractal)
    A, mid = 0.3, 0.1
    out = displace((vertices, faces), noise, amplitude=A, midlevel=mid, direction="vector", antialias=False, device=device)
    for c in range(3):
        expected = A * (ref.fractal(vertices, noise, channel=c) - mid)
        np.testing.assert_allclose(out.vertices[:, c] - vertices[:, c], expected, rtol=0, atol=2e-6)


def test_unknown_specialisation_is_refused():
    with pytest.raises(ValueError, match="no kernel specialisation"):
        specialized_module("perlin_warp.sample", 7, 0)
    with pytest.raises(ValueError, match="no kernel specialisation"):
        specialized_module("perlin_warp.sample", FieldKind(7), 0)
    with pytest.raises(ValueError, match="no kernel specialisation"):
        sample_kernels(FieldKind(0), None)


def test_the_key_names_what_the_kernels_compute():
    key = specialization(noise_params(Noise(basis="simplex", warp=0.5, fractal="erosion", seed=1), "cpu"))
    assert key == (FieldKind(3, 1, True), 1)
    assert specialized_module("perlin_warp.sample", *key) == "perlin_warp.sample.erosion_simplex_warped_seeded"
    # Plain Perlin keeps the short names; a zero warp is no warp.
    key = specialization(noise_params(Noise(warp=0.0, warp_octaves=2), "cpu"))
    assert specialized_module("perlin_warp.sample", *key) == "perlin_warp.sample.fbm_reference"
