"""Options that are finite in float64 but would overflow the float32 kernels get one clear ValueError.

Each case below came back as NaN or infinite positions, normals or values
before the range checks (:mod:`perlin_warp._float32_range`, ``Noise``'s own
checks); the cases just inside the range must still give finite results.
"""

import warnings

import numpy as np
import warp as wp
import pytest
from meshes_for_tests import icosphere

import perlin_warp as pw
from perlin_warp.params import FLOAT32_MAX

SPHERE = icosphere(3)
POINTS = np.random.default_rng(0).random((50, 3))


def _finite(result):
    arrays = (result.vertices, result.normals, result.height) if hasattr(result, "vertices") else result
    return all(np.isfinite(np.asarray(a)).all() for a in arrays)


@pytest.mark.parametrize("noise, match", [
    (dict(frequency=1e39), "frequency"),
    (dict(frequency=1e-40), "frequency"),
    (dict(frequency=1e30, lacunarity=16, octaves=9), "frequency"),  # the top octave: 4.3e39
    (dict(offset=(1e39, 0, 0)), "offset"),
])
def test_noise_beyond_float32_is_refused(noise, match):
    with pytest.raises(ValueError, match=match):
        pw.Noise(**noise)


@pytest.mark.parametrize("noise", [dict(gain=4, lacunarity=16, octaves=24), dict(warp=16, lacunarity=16, octaves=24),
                                   dict(frequency=3e37, basis="simplex", fractal="erosion")])
def test_a_gradient_beyond_float32_is_refused_where_gradients_are_evaluated(noise):
    noise = pw.Noise(**noise)  # values alone are fine
    values = pw.sample(POINTS, noise, gradient=False, device="cpu")
    assert np.isfinite(values).all()
    with pytest.raises(ValueError, match="sums to about"):
        pw.sample(POINTS, noise, device="cpu")
    with pytest.raises(ValueError, match="sums to about|second derivatives"):
        pw.curl(POINTS, noise, device="cpu")
    with pytest.raises(ValueError, match="sums to about"):
        pw.displace(SPHERE, noise, amplitude=1e-3, device="cpu")
    pw.displace(SPHERE, noise, amplitude=1e-3, normals="geometric", device="cpu")  # no gradient needed


@pytest.mark.parametrize("basis", ["perlin", "simplex"])
@pytest.mark.parametrize("fractal, ridge_offset", [("fbm", 1.0), ("turbulence", 1.0), ("ridged", 2.0),
                                                   ("erosion", 1.0)])
def test_the_gradient_bound_holds_for_the_sampled_gradients(basis, fractal, ridge_offset):
    # The bound the checks use must bound what the kernels compute: one octave, and a large gain and lacunarity.
    points = np.random.default_rng(1).uniform(-3, 3, (20000, 3))
    for octaves, lacunarity, gain in ((1, 2.0, 0.5), (6, 4.0, 2.0)):
        noise = pw.Noise(frequency=3.0, octaves=octaves, lacunarity=lacunarity, gain=gain, fractal=fractal,
                         basis=basis, ridge_offset=ridge_offset, seed=3)
        _, gradients = pw.sample(points, noise, device="cpu")
        largest = np.linalg.norm(gradients, axis=1).max() * noise.amplitude_sum  # before normalising
        assert largest <= noise.gradient_bound / 2  # with room left


@pytest.mark.parametrize("kwargs, match", [
    (dict(amplitude=1e39), "amplitude"),
    (dict(amplitude=0.1, midlevel=1e39), "midlevel"),
    (dict(amplitude=1e10, midlevel=1e30), "midlevel"),
    (dict(amplitude=1e10, mask=np.full(162, 1e30)), "mask up to 1e\\+30"),
    (dict(amplitude=1e20), "mean edges"),  # squares past float32 in the normals' tangent matrix
])
def test_displacements_beyond_float32_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        pw.displace(icosphere(2), pw.Noise(), device="cpu", **kwargs)


def test_a_mask_beyond_float32_is_refused_by_its_own_check():
    with pytest.raises(ValueError, match="mask reaches 1e\\+39"):
        pw.displace(icosphere(2), pw.Noise(), amplitude=0.1, mask=np.full(162, 1e39), device="cpu")


def test_a_prepared_mask_counts_too():
    prepared = pw.prepare(icosphere(2), mask=np.full(162, 1e30), device="cpu")
    assert prepared.mask_reach == 1e30
    with pytest.raises(ValueError, match="mask up to"):
        pw.displace(prepared, pw.Noise(), amplitude=1e10)


def test_the_default_amplitude_of_a_tiny_frequency_is_refused():
    with pytest.raises(ValueError, match="mean edges"):
        pw.displace(SPHERE, pw.Noise(frequency=1e-30), device="cpu")


@pytest.mark.parametrize("points, noise, match", [
    (np.full((5, 3), 1e39), pw.Noise(), "beyond float32's range"),
    (np.full((5, 3), 1e38), pw.Noise(frequency=10), "lattice"),
])
def test_sample_and_curl_refuse_points_beyond_float32(points, noise, match):
    with pytest.raises(ValueError, match=match):
        pw.sample(points, noise, device="cpu")
    with pytest.raises(ValueError, match=match):
        pw.curl(points, noise, device="cpu")


@pytest.mark.parametrize("scale", [1e-29, 1e30, 3e37])
def test_meshes_at_the_ends_of_the_range_still_displace(scale):
    v, f = SPHERE
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = pw.displace((v * scale, f), device="cpu")
    assert _finite(out)
    base = pw.displace((v, f), device="cpu")
    np.testing.assert_allclose(np.asarray(out.vertices) / scale, base.vertices, rtol=1e-5, atol=1e-5)


def test_displacement_near_the_limit_is_finite():
    # Just inside: a mesh of coordinates ~1e37 moved by ~1e37.
    v, f = SPHERE
    out = pw.displace((v * 1e37, f), pw.Noise(frequency=1e-37), amplitude=1e37, device="cpu")
    assert _finite(out)
    assert np.abs(out.vertices).max() < FLOAT32_MAX


def test_a_direction_with_overflowing_norm_keeps_its_direction():
    v, f = SPHERE
    huge = pw.displace((v, f), NOISE, amplitude=0.1, direction=(1e200, 1e200, 0), device="cpu")
    plain = pw.displace((v, f), NOISE, amplitude=0.1, direction=(1, 1, 0), device="cpu")
    np.testing.assert_array_equal(huge.vertices, plain.vertices)
    tiny = pw.displace((v, f), NOISE, amplitude=0.1, direction=(1e-300, 1e-300, 0), device="cpu")
    np.testing.assert_array_equal(tiny.vertices, plain.vertices)


NOISE = pw.Noise(frequency=1.5, octaves=3, seed=2)


@pytest.mark.parametrize("length", [1e-30, 1e30, 1e300])
def test_given_normals_of_any_finite_length_are_used(length):
    v, f = SPHERE
    tilted = v + 0.3 * np.array([1.0, 0.0, 0.0])  # not the geometric normals: using them shows
    reference = pw.displace((v, f, tilted), NOISE, amplitude=0.05, device="cpu")
    scaled = pw.displace((v, f, tilted * length), NOISE, amplitude=0.05, device="cpu")
    np.testing.assert_allclose(scaled.normals, reference.normals, atol=2e-6)
    np.testing.assert_allclose(scaled.vertices, reference.vertices, atol=2e-6)


@pytest.mark.parametrize("length", [1e-25, 1.0, 1e20, 1e38])
def test_given_normals_as_a_warp_array_of_any_length_are_used_as_numpy_ones_are(length):
    # Squared in float32, lengths past ~1e19 overflow and under ~1e-19 underflow: the Warp path scales
    # each row by its largest component first, as the host path does, and so gives the same bits.
    v, f = SPHERE
    tilted = ((v + 0.3 * np.array([1.0, 0.0, 0.0])) * length).astype(np.float32)
    host = pw.displace((v.astype(np.float32), f, tilted), NOISE, amplitude=0.05, device="cpu")
    warp_input = (wp.array(v.astype(np.float32), dtype=wp.vec3, device="cpu"),
                  wp.array(f.astype(np.int32), dtype=wp.vec3i, device="cpu"),
                  wp.array(tilted, dtype=wp.vec3, device="cpu"))
    on_device = pw.displace(warp_input, NOISE, amplitude=0.05)
    np.testing.assert_array_equal(on_device.vertices.numpy(), host.vertices)
    np.testing.assert_array_equal(on_device.normals.numpy(), host.normals)
    unit = pw.displace((v, f, v + 0.3 * np.array([1.0, 0.0, 0.0])), NOISE, amplitude=0.05, device="cpu")
    np.testing.assert_allclose(on_device.normals.numpy(), unit.normals, atol=2e-6)


def test_a_mesh_that_float32_merges_to_one_point_warns():
    v, f = SPHERE
    with pytest.warns(pw.PrecisionWarning, match="comes out flat"):
        pw.displace((v + 3e7, f), device="cpu")


@pytest.mark.parametrize("direction", ["normal", "z", "vector", "curl"])
def test_normals_stay_unit_up_to_the_refused_amplitudes(direction):
    # The normalisation scales by the largest component first: bent normals of 1e20 and more keep their
    # direction (they came back as zero vectors from amplitude 1e10 on a unit sphere).
    noise = pw.Noise(frequency=1.0, octaves=2, seed=3)
    for exponent in range(0, 20, 3):
        try:
            out = pw.displace(SPHERE, noise, amplitude=10.0**exponent, direction=direction, antialias=False,
                              device="cpu")
        except ValueError as exc:
            assert "float32" in str(exc)
            assert exponent >= 12, f"refused already at 1e{exponent}"
            return
        lengths = np.linalg.norm(out.normals, axis=1)
        np.testing.assert_allclose(lengths, 1.0, atol=1e-5, err_msg=f"amplitude 1e{exponent}")
    pytest.fail("no amplitude up to 1e18 was refused")


def test_second_derivatives_past_float32_are_refused_not_returned_as_inf():
    # Every octave inside 1e-18 .. 1e18 per unit, but gain 4 over 24 octaves sums the Hessians past 3.4e38
    # (they came back inf / NaN); a warp of 16 near 1e17 likewise.
    points = np.random.default_rng(0).random((100, 3)) * 1e-6
    steep = pw.Noise(frequency=1e6, gain=4.0, octaves=24, seed=1)
    with pytest.raises(ValueError, match="second derivatives sum to about .* beyond float32's range"):
        pw.sample(points, steep, hessian=True, device="cpu")
    with pytest.raises(ValueError, match="the curl's Jacobian: this noise's second derivatives"):
        pw.curl(points, steep, device="cpu")
    with pytest.raises(ValueError, match="lower the frequency or the warp"):
        pw.sample(points * 1e-11, pw.Noise(frequency=5e17, warp=16.0), hessian=True, device="cpu")
    # Near the bound, what is allowed is finite (simplex erosion has the largest lattice Hessians).
    near = pw.Noise(frequency=1e17, basis="simplex", fractal="erosion", seed=1)
    values, gradients, hessians = pw.sample(np.random.default_rng(1).random((2000, 3)) * 1e-16, near, hessian=True,
                                            device="cpu")
    assert np.isfinite(hessians).all() and np.abs(hessians).max() > 1e34


@pytest.mark.parametrize("basis", ["perlin", "simplex"])
@pytest.mark.parametrize("fractal", ["fbm", "ridged", "turbulence", "erosion"])
def test_the_hessian_bound_bounds_the_sampled_hessians(basis, fractal):
    # The table behind the check, against the kernels' raw sums (sample() divides by the amplitude sum):
    # every sampled Hessian's norm stays under it, at one octave and, but for the ridged and erosion
    # fractals (whose octaves compound: checked on the results, below), summed over several, warped too.
    points = np.random.default_rng(5).uniform(-20.0, 20.0, (20000, 3))
    settings = [dict(ridge_offset=2.0) if fractal == "ridged" else dict()]
    if fractal in ("fbm", "turbulence"):
        settings += [dict(octaves=5, gain=0.7, lacunarity=1.7), dict(octaves=3, gain=1.5, lacunarity=1.3),
                     dict(octaves=8, gain=3.0, lacunarity=1.05), dict(octaves=2, warp=0.8)]
    for kwargs in settings:
        noise = pw.Noise(frequency=1.3, basis=basis, fractal=fractal, seed=7, **kwargs)
        _, _, hessians = pw.sample(points, noise, hessian=True, device="cpu")
        raw = float(np.linalg.norm(hessians.reshape(-1, 9), axis=1).max()) * noise.amplitude_sum
        assert 0.0 < raw < noise.hessian_bound, (kwargs, raw, noise.hessian_bound)


def test_a_ridged_noise_whose_compounded_hessians_overflow_is_refused_on_its_results():
    # Under the bound (each octave's weight carries the last one's Hessian, which the table does not
    # count), yet past float32 at some points: refused, not returned as inf or NaN.
    noise = pw.Noise(frequency=3.2e10, basis="simplex", fractal="ridged", seed=7, octaves=24, lacunarity=1.01,
                     gain=4.0, ridge_offset=1.2)
    assert noise.hessian_bound < 3.4e38 / 4.0
    points = np.random.default_rng(5).uniform(-20.0, 20.0, (200000, 3)) / 3.2e10
    with pytest.raises(ValueError, match=r"second derivatives overflowed float32 at \d+ point"):
        pw.sample(points, noise, hessian=True, device="cpu")
    with pytest.raises(ValueError, match=r"^the curl's Jacobian: the second derivatives overflowed"):
        pw.curl(points, noise, device="cpu")


def test_a_warped_noise_is_not_refused_for_second_derivatives_float32_holds():
    # The warp fields' gradients are fBm's (a few lattice units), not the worst fractal's: at 1e15 a
    # warp of 16 was refused, though every Hessian is finite (at most ~2e34).
    points = np.random.default_rng(2).random((2000, 3)) * 1e-15
    _, _, hessians = pw.sample(points, pw.Noise(frequency=1e15, warp=16.0, octaves=2, seed=3), hessian=True,
                               device="cpu")
    assert np.isfinite(hessians).all()


def test_a_lattice_overflow_from_the_offset_names_the_offset():
    with pytest.raises(ValueError, match=r"^points reach 4e\+37 shifted by the noise's offset 5e\+37: .*lower the "
                                         r"frequency or the offset$"):
        pw.sample(np.full((2, 3), 4e37), pw.Noise(offset=5e37), device="cpu")
