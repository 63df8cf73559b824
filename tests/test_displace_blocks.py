"""The CPU's block kernels (the noise on SIMD lanes) against the one-vertex-a-thread kernels: the same values."""

import importlib

import numpy as np
import pytest
import warp as wp
from meshes_for_tests import icosphere

import perlin_warp as pw
from perlin_warp import _displace_blocks, _launch, _noise_blocks, noise as N
from perlin_warp._noise_struct import lattice_tables
from perlin_warp._tables import GRADIENT_X, GRADIENT_Y, GRADIENT_Z

displace_module = importlib.import_module("perlin_warp.displace")  # (the package's name is the function)


@wp.kernel
def _table_and_arithmetic(
    points_in: wp.array(dtype=wp.vec3),
    period: wp.vec3i,
    seeded: int,
    perm: wp.array(dtype=wp.uint8),
    gradients: wp.array(dtype=wp.vec3),
    table_out: wp.array(dtype=wp.vec4),
    arithmetic_out: wp.array(dtype=wp.vec4),
    vectors_out: wp.array(dtype=wp.vec3),
):
    i = wp.tid()
    p = points_in[i]
    seed = wp.uint32(12345)
    v, g = N.perlin_gradient(p, period, seed, seeded, perm, gradients)
    value = N.perlin(p, period, seed, seeded, perm, gradients)
    table_out[i] = wp.vec4(v, g[0], g[1], g[2]) + wp.vec4(value, 0.0, 0.0, 0.0)
    v, g = N.perlin_gradient_arithmetic(p, period, seed, seeded, perm)
    arithmetic_out[i] = wp.vec4(v, g[0], g[1], g[2]) + wp.vec4(N.perlin_arithmetic(p, period, seed, seeded, perm), 0.0,
                                                               0.0, 0.0)
    if i < 16:
        vectors_out[i] = N.gradient_vector(wp.uint32(i))


@pytest.mark.parametrize("seeded", [0, 1])
@pytest.mark.parametrize("period", [(0, 0, 0), (3, 5, 2)])
def test_arithmetic_gradients_are_the_table_rows_and_give_the_same_noise(seeded, period):
    device = wp.get_device("cpu")
    points = np.random.default_rng(seeded).uniform(-20, 20, (4000, 3)).astype(np.float32)
    points[:100] = np.round(points[:100])  # (lattice points and cell faces too)
    perm, gradients = lattice_tables(device)
    n = len(points)
    table = wp.empty(n, dtype=wp.vec4, device=device)
    arithmetic = wp.empty(n, dtype=wp.vec4, device=device)
    vectors = wp.empty(16, dtype=wp.vec3, device=device)
    wp.launch(_table_and_arithmetic, n, [wp.array(points, dtype=wp.vec3, device=device), wp.vec3i(*period), seeded,
                                         perm, gradients], [table, arithmetic, vectors], device=device)
    np.testing.assert_array_equal(vectors.numpy(), np.column_stack([GRADIENT_X, GRADIENT_Y, GRADIENT_Z]))
    np.testing.assert_array_equal(arithmetic.numpy(), table.numpy())


@pytest.fixture
def chunks_inside_blocks(monkeypatch):
    # 3 cores and chunks of about 214 vertices: each chunk ends inside a block of 32.
    monkeypatch.setattr(_launch, "cpu_threads", lambda: 3)
    monkeypatch.setattr(_launch, "_MIN_ROWS_PER_THREAD", 50)
    monkeypatch.setattr(_launch, "_pool", None)


def _both(mesh, noise, monkeypatch, **kwargs):
    """The call with the block kernels, then with the one-vertex kernels (``_blocked`` off): two DisplacedMesh."""
    blocked = pw.displace(mesh, noise, device="cpu", **kwargs)
    with monkeypatch.context() as m:
        m.setattr(displace_module, "_blocked", lambda *args: False)
        plain = pw.displace(mesh, noise, device="cpu", **kwargs)
    return blocked, plain


def _assert_equal_to_rounding(a, b):
    """Block and one-vertex results: the same to float32 rounding.

    Most are the same bits; clang contracts a multiply-add here and there its own way in each kernel (the
    height's ``A (h - midlevel)``, a masked normal, erosion's slope), a few last bits. A wrong lane, octave or
    row is off by far more.
    """
    np.testing.assert_allclose(a.vertices, b.vertices, rtol=0, atol=2e-6 * max(np.abs(b.vertices).max(), 1.0))
    np.testing.assert_allclose(a.normals, b.normals, rtol=0, atol=2e-6)
    np.testing.assert_allclose(a.height, b.height, rtol=0, atol=2e-6 * max(np.abs(b.height).max(), 1e-30))


NOISES = [
    dict(octaves=1, seed=3),
    dict(octaves=5, seed=3),
    dict(octaves=4, seed=None),  # (Perlin's permutation table: byte lookups on the lanes)
    dict(octaves=3, seed=3, fractal="ridged"),
    dict(octaves=3, seed=3, fractal="turbulence"),
    dict(octaves=3, seed=3, period=(2, 3, 4), frequency=1.0),
    dict(octaves=3, seed=3, basis="simplex"),
    dict(octaves=2, seed=None, basis="simplex", fractal="ridged"),
    dict(octaves=4, seed=3, fractal="erosion"),
    dict(octaves=3, seed=None, basis="simplex", fractal="erosion"),
    dict(octaves=3, seed=3, warp=0.7),  # (domain-warped: three warp fields summed over the block first)
    dict(octaves=2, seed=None, basis="simplex", fractal="ridged", warp=0.5, warp_octaves=3),
    dict(octaves=3, seed=3, fractal="erosion", warp=0.6, warp_octaves=1),
    dict(octaves=2, seed=3, period=(2, 3, 4), frequency=1.0, warp=0.8, fractal="turbulence"),
]


@pytest.mark.parametrize("noise", NOISES, ids=lambda k: ",".join(f"{a}={b}" for a, b in k.items()))
@pytest.mark.parametrize("direction", ["normal", (0.2, -0.3, 1.0), "vector"])
@pytest.mark.parametrize("normals", ["analytic", "geometric"])
def test_blocks_give_the_values_of_a_vertex_a_thread(chunks_inside_blocks, monkeypatch, noise, direction, normals):
    v, f = icosphere(3)  # 642 vertices: 20 blocks and 2 over, and chunks that end inside blocks
    assert len(v) % _noise_blocks.LANES
    kwargs = dict(frequency=0.9)  # (octaves finer than about 4 edges fade out: the fine ones of 5 here)
    kwargs.update(noise)
    blocked, plain = _both((v * 1.7, f), pw.Noise(**kwargs), monkeypatch, amplitude=0.08, direction=direction,
                           normals=normals)
    _assert_equal_to_rounding(blocked, plain)
    assert np.ptp(blocked.height) > 0.01  # (the noise is there)


@pytest.mark.parametrize("midlevel", [0.0, 0.5])
@pytest.mark.parametrize("direction", ["normal", "x", "vector"])
@pytest.mark.parametrize("extra", ["mask", "creases", "mask and creases", "large amplitude"])
def test_masked_creased_and_offset_blocks_give_the_same_values(monkeypatch, extra, direction, midlevel):
    v, f = icosphere(3)
    kwargs = dict(amplitude=0.1, direction=direction, midlevel=midlevel)
    if "mask" in extra:
        kwargs["mask"] = np.clip(v[:, 2] + 0.5, 0, 1)
    if "creases" in extra:
        kwargs["crease_angle"] = 30.0
    if extra == "large amplitude":
        kwargs["amplitude"] = -16.0
    noise = pw.Noise(frequency=0.9, octaves=3, seed=1, fractal="turbulence", gain=1.2)
    blocked, plain = _both((v, f), noise, monkeypatch, **kwargs)
    _assert_equal_to_rounding(blocked, plain)
    assert np.ptp(blocked.height) > 0.001


def test_a_mesh_smaller_than_a_block_and_one_vertex(monkeypatch):
    v, f = icosphere(0)  # 12 vertices
    blocked, plain = _both((v, f), pw.Noise(frequency=0.3, octaves=2, seed=1), monkeypatch, amplitude=0.1)
    _assert_equal_to_rounding(blocked, plain)
    assert np.ptp(blocked.height) > 0.001


def test_the_cpu_loads_the_block_module_and_lists_it(monkeypatch):
    noise = pw.Noise(frequency=3.0, octaves=2, seed=9)
    modules = [m.name for m in displace_module.kernel_modules(noise, device="cpu")]
    assert any(name.endswith("_blocks_normal") for name in modules), modules
    warped = [m.name for m in displace_module.kernel_modules(pw.Noise(warp=0.5), device="cpu")]
    assert any(name.endswith("_blocks_normal") for name in warped), warped
    assert not _noise_blocks.supported(None)
    with pytest.raises(ValueError, match="no block kernel"):
        _displace_blocks.displace_block_kernel("curl", *displace_module.specialization(
            pw.warp_params(noise, "cpu")), True)


@pytest.mark.parametrize("noise", NOISES, ids=lambda k: ",".join(f"{a}={b}" for a, b in k.items()))
def test_sampling_on_blocks_gives_the_values_of_a_point_a_thread(chunks_inside_blocks, monkeypatch, noise):
    sample_module = importlib.import_module("perlin_warp.sample")
    points = np.random.default_rng(5).uniform(-3, 3, (7, 101, 3))  # (707 points: 22 blocks and 3 over)
    kwargs = dict(frequency=1.0)
    kwargs.update(noise)
    field = pw.Noise(**kwargs)
    values, gradients = pw.sample(points, field, device="cpu")
    only_values = pw.sample(points, field, gradient=False, device="cpu")
    with monkeypatch.context() as m:
        m.setattr(sample_module, "supported", lambda kind: False)
        plain_values, plain_gradients = pw.sample(points, field, device="cpu")
        plain_only = pw.sample(points, field, gradient=False, device="cpu")
    # (to float32 rounding, as _assert_equal_to_rounding; in fact the same bits but for erosion's)
    np.testing.assert_allclose(values, plain_values, rtol=0, atol=2e-6 * np.abs(plain_values).max())
    np.testing.assert_allclose(gradients, plain_gradients, rtol=0, atol=2e-6 * np.abs(plain_gradients).max())
    np.testing.assert_allclose(only_values, plain_only, rtol=0, atol=2e-6 * np.abs(plain_only).max())
    assert np.ptp(values) > 0.1
