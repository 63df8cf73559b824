"""sample(): input kinds, shapes, devices, and one clear error per bad input."""

import numpy as np
import pytest
import warp as wp

import perlin_warp as pw
from perlin_warp import Noise, sample


def test_numpy_in_numpy_out_with_any_leading_shape(device, rng):
    grid = rng.uniform(-5, 5, (4, 7, 3))
    values, gradients = sample(grid, Noise(seed=1), device=device)
    assert isinstance(values, np.ndarray) and values.shape == (4, 7) and values.dtype == np.float32
    assert gradients.shape == (4, 7, 3) and gradients.dtype == np.float32
    flat_values, flat_gradients = sample(grid.reshape(-1, 3), Noise(seed=1), device=device)
    np.testing.assert_array_equal(values.reshape(-1), flat_values)
    np.testing.assert_array_equal(gradients.reshape(-1, 3), flat_gradients)


def test_lists_integers_and_single_points(device):
    v = sample([[1, 2, 3], [0.5, 0.5, 0.5]], gradient=False, device=device)
    assert v.shape == (2,)
    assert v[0] == 0.0  # integer input: a lattice point
    single = sample([0.5, 0.5, 0.5], gradient=False, device=device)
    assert single.shape == () and single == v[1]


def test_gradient_false_returns_values_only(device, rng):
    x = rng.uniform(-5, 5, (100, 3))
    values = sample(x, Noise(octaves=3), gradient=False, device=device)
    assert isinstance(values, np.ndarray) and values.shape == (100,)


def test_empty_input(device):
    values, gradients = sample(np.zeros((0, 3)), device=device)
    assert values.shape == (0,) and gradients.shape == (0, 3)


def test_warp_array_in_warp_array_out_on_the_same_device(device, rng):
    x = rng.uniform(-5, 5, (1000, 3))
    points = wp.array(x, dtype=wp.vec3, device=device)
    values, gradients = sample(points, Noise(octaves=2))
    assert isinstance(values, wp.array) and isinstance(gradients, wp.array)
    assert values.device == points.device and gradients.device == points.device
    assert values.dtype == wp.float32 and gradients.dtype == wp.vec3
    host_values, host_gradients = sample(x, Noise(octaves=2), device=device)
    np.testing.assert_array_equal(values.numpy(), host_values)
    np.testing.assert_array_equal(gradients.numpy(), host_gradients)
    only = sample(points, Noise(octaves=2), gradient=False)
    assert isinstance(only, wp.array) and only.shape == (1000,)


def test_large_input_split_across_threads_matches_one_launch(rng, monkeypatch):
    # Above the per-thread threshold the CPU launch is split into chunks: every row must equal what
    # one single-threaded launch writes (an unwritten or shifted row would not).
    from perlin_warp import _launch

    x = rng.uniform(-50, 50, (200_003, 3))
    monkeypatch.setattr(_launch, "cpu_threads", lambda: 7)
    values, gradients = sample(x, Noise(octaves=2, seed=3), device="cpu")
    monkeypatch.setattr(_launch, "cpu_threads", lambda: 1)
    one_values, one_gradients = sample(x, Noise(octaves=2, seed=3), device="cpu")
    np.testing.assert_array_equal(values, one_values)
    np.testing.assert_array_equal(gradients, one_gradients)


@pytest.mark.parametrize(
    "points, message",
    [
        (np.zeros((5, 2)), r"shape \(\.\.\., 3\)"),
        (np.array([[0.0, np.nan, 1.0]]), "NaN or infinite"),
        (np.array([[0.0, np.inf, 1.0]]), "NaN or infinite"),
        (np.array([["a", "b", "c"]]), "real-valued"),
        ([[1, 2, 3], [4, 5]], "array of shape"),
        (np.zeros((4, 3), dtype=complex), "real-valued"),
        (np.ones((2, 3), dtype="m8[s]"), r"real-valued .* got dtype timedelta64"),  # (numpy's "integer" kind)
    ],
)
def test_bad_host_points(points, message):
    with pytest.raises(ValueError, match=message):
        sample(points, device="cpu")


def test_bad_warp_points():
    with pytest.raises(ValueError, match="dtype wp.vec3"):
        sample(wp.zeros(10, dtype=float, device="cpu"))
    with pytest.raises(ValueError, match="dtype wp.vec3"):
        sample(wp.zeros(10, dtype=wp.vec3d, device="cpu"))


@pytest.mark.parametrize("options, message", [
    (dict(gradient=2), "gradient = 2 is invalid: must be True or False"),  # (it returned Hessians)
    (dict(gradient=None), "gradient = None is invalid"),
    (dict(hessian="x"), "hessian = 'x' is invalid"),
])
def test_flags_are_bools(options, message):
    with pytest.raises(ValueError, match=message):
        sample(np.zeros((2, 3)), device="cpu", **options)
    assert len(sample(np.zeros((2, 3)), gradient=np.bool_(True), hessian=np.True_, device="cpu")) == 3
    with pytest.raises(ValueError, match="jacobian = 'no' is invalid"):
        pw.curl(np.zeros((2, 3)), jacobian="no", device="cpu")
    with pytest.raises(ValueError, match="antialias = 'no' is invalid"):
        pw.octave_weights(Noise(octaves=3), 0.01, antialias="no")


def test_device_conflicts_and_unknown_devices():
    points = wp.zeros(3, dtype=wp.vec3, device="cpu")
    if wp.is_cuda_available():
        with pytest.raises(ValueError, match="differs from the input array's device"):
            sample(points, device="cuda:0")
    with pytest.raises(ValueError, match="not available"):
        sample(np.zeros((3, 3)), device="cuda:7")
    with pytest.raises(ValueError, match="not available"):
        sample(np.zeros((3, 3)), device="tpu")


def test_noise_must_be_a_noise():
    with pytest.raises(TypeError, match="perlin_warp.Noise"):
        sample(np.zeros((3, 3)), {"octaves": 3}, device="cpu")
