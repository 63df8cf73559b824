"""The CPU's Hessian and curl block kernels (on SIMD lanes) against the one-point-a-thread kernels: the same values."""

import importlib

import numpy as np
import pytest
from meshes_for_tests import icosphere

import perlin_warp as pw
from perlin_warp import _hessian_blocks
from perlin_warp._noise_struct import noise_params
from perlin_warp._specialize import specialization

sample_module = importlib.import_module("perlin_warp.sample")
curl_module = importlib.import_module("perlin_warp.curl")
displace_module = importlib.import_module("perlin_warp.displace")  # (the package's name is the function)

NOISES = [
    dict(octaves=1, seed=3),
    dict(octaves=4, seed=3),
    dict(octaves=3, seed=3, fractal="ridged"),
    dict(octaves=3, seed=3, fractal="turbulence", basis="simplex"),
    dict(octaves=2, seed=3, fractal="ridged", basis="simplex", ridge_offset=1.4),
    dict(octaves=3, seed=3, period=(2, 3, 4)),
    dict(octaves=3, seed=3, warp=0.7, warp_octaves=2),
    dict(octaves=2, seed=3, warp=0.5, fractal="ridged", basis="simplex"),
]
IDS = [",".join(f"{a}={b}" for a, b in k.items()) for k in NOISES]


@pytest.fixture
def chunks_inside_blocks(monkeypatch):
    from perlin_warp import _launch

    # 3 cores and chunks of about 240 points: each chunk ends inside a block of 32.
    monkeypatch.setattr(_launch, "cpu_threads", lambda: 3)
    monkeypatch.setattr(_launch, "_MIN_ROWS_PER_THREAD", 50)
    monkeypatch.setattr(_launch, "_pool", None)


def _close(blocked, plain, kinks_allowed=0):
    """Blocks and one-point results: the same to float32 rounding, but at ``kinks_allowed`` points at most.

    A ridged or turbulent octave's Hessian (and through a warp or the curl, its gradient) jumps where the octave's
    noise crosses 0, and the one-point Hessian kernel rounds the noise there in its own way (clang contracts its
    multiply-adds otherwise; its values differ from its own gradient kernel's, the blocks' do not): a point within
    rounding of a crossing may land on the other side.
    """
    scale = max(np.abs(plain).max(), 1e-30)
    bad = np.abs(blocked - plain).reshape(len(plain), -1).max(axis=1) > 2e-5 * scale
    assert bad.sum() <= kinks_allowed, (bad.sum(), np.abs(blocked - plain).max() / scale)


def _kinks(noise: dict) -> int:
    return 3 if noise.get("fractal") in ("ridged", "turbulence") else 0


@pytest.mark.parametrize("noise", NOISES, ids=IDS)
def test_sampled_hessians_on_blocks_are_a_point_a_threads(chunks_inside_blocks, monkeypatch, noise):
    points = np.random.default_rng(5).uniform(-2, 2, (7, 101, 3))  # (707 points: 22 blocks and 3 over)
    field = pw.Noise(frequency=1.0, **noise)
    assert _hessian_blocks.supported(*specialization(noise_params(field, "cpu")))
    values, gradients, hessians = pw.sample(points, field, hessian=True, device="cpu")
    with monkeypatch.context() as m:
        m.setattr(sample_module, "hessian_supported", lambda *args: False)
        plain = pw.sample(points, field, hessian=True, device="cpu")
    kinks = _kinks(noise)
    for blocked, one_point in zip((values, gradients, hessians), plain):
        _close(blocked.reshape(707, -1), one_point.reshape(707, -1), kinks)
    # The blocks' values and gradients are the gradient kernel's (the one-point Hessian kernel rounds its own way).
    only_values, only_gradients = pw.sample(points, field, device="cpu")
    np.testing.assert_allclose(values, only_values, rtol=0, atol=2e-6 * np.abs(only_values).max())
    np.testing.assert_allclose(gradients, only_gradients, rtol=0, atol=2e-6 * np.abs(only_gradients).max())
    assert np.abs(hessians - np.swapaxes(hessians, -1, -2)).max() == 0.0  # (symmetric to the last bit)
    assert np.ptp(hessians) > 1.0


@pytest.mark.parametrize("noise", [NOISES[1], NOISES[4], NOISES[6]], ids=[IDS[1], IDS[4], IDS[6]])
@pytest.mark.parametrize("jacobian", [True, False])
def test_curl_on_blocks_is_a_point_a_threads(chunks_inside_blocks, monkeypatch, noise, jacobian):
    points = np.random.default_rng(6).uniform(-2, 2, (707, 3))
    field = pw.Noise(frequency=1.0, **noise)
    blocked = pw.curl(points, field, jacobian=jacobian, device="cpu")
    with monkeypatch.context() as m:
        m.setattr(curl_module, "_curl_on_blocks", lambda *args: False)
        plain = pw.curl(points, field, jacobian=jacobian, device="cpu")
    if jacobian:
        _close(blocked[0], plain[0], _kinks(noise))
        _close(blocked[1].reshape(707, 9), plain[1].reshape(707, 9), _kinks(noise))
        assert np.abs(np.trace(blocked[1], axis1=1, axis2=2)).max() < 1e-5 * np.abs(blocked[1]).max()
    else:
        _close(blocked, plain)


@pytest.mark.parametrize("noise", [NOISES[1], NOISES[6], dict(octaves=2, seed=3, fractal="erosion")],
                         ids=[IDS[1], IDS[6], "erosion"])
@pytest.mark.parametrize("normals", ["analytic", "geometric"])
@pytest.mark.parametrize("masked", [False, True])
def test_curl_displacement_on_blocks_is_a_vertex_a_threads(chunks_inside_blocks, monkeypatch, noise, normals,
                                                           masked):
    v, f = icosphere(3)  # 642 vertices: 20 blocks and 2 over
    kwargs = dict(amplitude=0.05, direction="curl", normals=normals, device="cpu")
    if masked:
        kwargs["mask"] = np.clip(v[:, 2] + 0.5, 0, 1)
    field = pw.Noise(frequency=0.9, **noise)
    blocked = pw.displace((v, f), field, **kwargs)
    with monkeypatch.context() as m:
        m.setattr(displace_module, "_curl_blocked", lambda *args: False)
        plain = pw.displace((v, f), field, **kwargs)
    np.testing.assert_allclose(blocked.vertices, plain.vertices, rtol=0, atol=2e-6)
    np.testing.assert_allclose(blocked.normals, plain.normals, rtol=0, atol=2e-5)
    np.testing.assert_allclose(blocked.height, plain.height, rtol=0, atol=2e-6 * np.abs(plain.height).max())
    assert np.ptp(blocked.height) > 1e-3


def test_which_kinds_have_block_hessians():
    def key(**noise):
        return specialization(noise_params(pw.Noise(**noise), "cpu"))

    assert _hessian_blocks.supported(*key(seed=1, warp=0.5, basis="simplex"))
    assert not _hessian_blocks.supported(*key(seed=None))  # (the reference hash: a point a thread is faster)
    assert not _hessian_blocks.supported(*key(seed=1, fractal="erosion"))  # (needs third derivatives)
    assert not _hessian_blocks.supported(None, None)
    modules = [m.name for m in displace_module.kernel_modules(pw.Noise(seed=1), direction="curl", device="cpu")]
    assert any(name.endswith("_curl_analytic_blocks") for name in modules), modules
    eroded = [m.name for m in displace_module.kernel_modules(pw.Noise(seed=1, fractal="erosion"), direction="curl",
                                                             device="cpu")]
    assert not any("_blocks" in name for name in eroded), eroded
    with pytest.raises(ValueError, match="no block Hessians"):
        _hessian_blocks.block_hessian_field_function(*key(seed=1, fractal="erosion"))
