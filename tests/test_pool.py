"""perlin_warp._pool: reused CPU memory is returned only when unreachable, and never changes a result."""

import gc

import numpy as np
import pytest
import trimesh
import warp as wp

import perlin_warp as pw
from perlin_warp import _pool, prepare_cache
from meshes_for_tests import icosphere


@pytest.fixture
def empty_pool(monkeypatch):
    """A pool that starts empty, with room to keep buffers, and is emptied again after the test."""
    monkeypatch.setattr(_pool, "limit_bytes", 1 << 30)
    _pool.release()
    yield
    _pool.release()


def test_a_buffer_comes_back_only_when_the_array_and_its_views_are_gone(empty_pool):
    array = _pool.empty(1 << 18, dtype=wp.vec3, device="cpu")  # 3 MiB
    view = array[10:20]
    host = view.numpy()
    del array, view
    gc.collect()
    assert _pool.idle_bytes() == 0, "a numpy view still reads the buffer"
    del host
    assert _pool.idle_bytes() >= 3 << 20


def test_arrays_alive_at_once_never_share_memory(empty_pool):
    first = _pool.empty(1 << 20, dtype=float, device="cpu")
    second = _pool.empty(1 << 20, dtype=float, device="cpu")
    assert abs(first.ptr - second.ptr) >= 4 << 20
    ptr = second.ptr
    del second
    third = _pool.empty(1 << 20, dtype=float, device="cpu")  # reuses the freed one
    assert third.ptr == ptr and third.ptr % 64 == 0
    assert third.shape == (1 << 20,) and third.dtype == wp.float32


def test_idle_buffers_stay_under_the_limit_and_release_frees_them(empty_pool, monkeypatch):
    monkeypatch.setattr(_pool, "limit_bytes", 5 << 20)
    arrays = [_pool.empty(1 << 20, dtype=float, device="cpu") for _ in range(3)]  # 4 MiB each
    del arrays
    assert 0 < _pool.idle_bytes() <= 5 << 20
    assert _pool.release() > 0 and _pool.idle_bytes() == 0


def test_small_arrays_are_plain_warp_arrays(empty_pool):
    small = _pool.empty(100, dtype=float, device="cpu")
    del small
    assert _pool.idle_bytes() == 0


def test_size_classes_round_up_by_at_most_an_eighth():
    for nbytes in [1 << 20, (1 << 20) + 1, 3_000_001, 123_456_789]:
        size = _pool._size_class(nbytes)
        assert nbytes <= size <= nbytes * 1.125


def _bumpy(mesh):
    noise = pw.Noise(frequency=3.0, octaves=3, seed=7)
    result = pw.displace(mesh, noise, amplitude=0.05, device="cpu")
    return np.asarray(result.vertices).copy(), np.asarray(result.normals).copy()


def test_results_do_not_depend_on_what_reused_memory_held(empty_pool, monkeypatch):
    """prepare + displace on reused buffers filled with 0xFF, then with 0x00, then on a pool that keeps nothing.

    655k vertices, 1.3M faces: every array of 4 bytes or more per vertex or
    face goes through the pool (the weld table, sums, chunk parts, normals,
    results; only the int8 validity flags stay under 1 MiB), and the
    scatters run in several chunks. A kernel reading memory it has not
    written gives different bits for the two fill bytes.
    """
    vertices, faces = icosphere(8)
    mesh = (vertices * 3.0, faces)
    _bumpy(mesh)
    assert _pool.idle_bytes() > 0, "the first call left buffers to reuse"
    results = []
    for byte in (0xFF, 0x00):
        monkeypatch.setattr(_pool, "POISON", byte)
        prepare_cache.clear()  # each call prepares the mesh again, in the poisoned memory
        results.append(_bumpy(mesh))
    monkeypatch.setattr(_pool, "limit_bytes", 0)
    prepare_cache.clear()
    _pool.release()
    results.append(_bumpy(mesh))
    for other in results[1:]:
        for a, b in zip(results[0], other):
            np.testing.assert_array_equal(a, b)
    assert all(np.isfinite(a).all() for a in results[0])


def test_the_buffers_idle_longest_are_dropped_first(empty_pool, monkeypatch):
    monkeypatch.setattr(_pool, "limit_bytes", 9 << 20)
    old = _pool.empty(1 << 20, dtype=float, device="cpu")  # 4 MiB
    del old
    newer = [_pool.empty(1 << 19, dtype=float, device="cpu") for _ in range(2)]  # 2 MiB each
    newer_ptrs = {a.ptr for a in newer}
    del newer
    assert _pool.idle_bytes() == 8 << 20
    bigger = _pool.empty(5 << 18, dtype=float, device="cpu")  # 5 MiB: only dropping the 4 MiB one makes room
    del bigger
    assert _pool.idle_bytes() == 9 << 20
    again = [_pool.empty(1 << 19, dtype=float, device="cpu") for _ in range(2)]
    assert {a.ptr for a in again} == newer_ptrs
    assert _pool.idle_bytes() == 5 << 20


def test_a_buffer_freed_by_the_garbage_collector_inside_the_pool_does_not_deadlock(empty_pool):
    # A pooled array in a reference cycle comes back when the collector runs, which may be
    # in the middle of the pool's own bookkeeping (any allocation can trigger it).
    class Cycle:
        pass

    for _ in range(50):
        holder = Cycle()
        holder.me = holder
        holder.array = _pool.empty(1 << 18, dtype=float, device="cpu")
        del holder
    gc.collect()
    assert _pool.idle_bytes() >= 1 << 20


def test_the_limit_holds_as_soon_as_arrays_are_freed(empty_pool, monkeypatch):
    # Not only at the next allocation: buffers beyond the limit are freed when their arrays go.
    monkeypatch.setattr(_pool, "limit_bytes", 9 << 20)
    arrays = [_pool.empty(1 << 20, dtype=float, device="cpu") for _ in range(6)]  # 4 MiB each
    del arrays
    assert not _pool._returned
    assert _pool._idle_bytes <= 9 << 20


@pytest.mark.parametrize("value, expected_mb", [("256", 256), ("0", 0), ("1.5", 1.5), ("", 1024), ("1G", 1024),
                                                ("-3", 1024), ("inf", 1024), ("nan", 1024)])
def test_the_limit_variable_is_read_forgivingly(monkeypatch, value, expected_mb):
    monkeypatch.setenv(_pool.LIMIT_VARIABLE, value)
    assert _pool._limit_from_environment() == int(expected_mb * (1 << 20))


@pytest.mark.parametrize("dtype, result", [(">f8", np.float64), (np.longdouble, np.longdouble), (np.float16, np.float32),
                                           (np.float32, np.float32), (np.float64, np.float64)])
def test_host_vertices_of_any_float_type_keep_numpys_result_type(dtype, result):
    # Positions are base + float32 offset, in the type numpy gives that sum; types Warp lacks are not pooled.
    vertices, faces = icosphere(6)
    noise = pw.Noise(frequency=2.0, octaves=2, seed=3)
    reference = pw.displace((vertices, faces), noise, amplitude=0.05, device="cpu")
    out = pw.displace((vertices.astype(dtype), faces), noise, amplitude=0.05, device="cpu")
    assert out.vertices.dtype == np.dtype(result)
    tolerance = 2e-3 if dtype == np.float16 else 1e-5
    np.testing.assert_allclose(np.asarray(out.vertices, dtype=np.float64), reference.vertices, atol=tolerance)


def test_host_array_is_a_cpu_arrays_own_memory(device):
    values = wp.array(np.arange(300_000, dtype=np.float32).reshape(-1, 3), dtype=wp.vec3, device=device)
    host = _pool.host_array(values)
    np.testing.assert_array_equal(host, values.numpy())
    if wp.get_device(device).is_cpu:
        assert np.shares_memory(host, values.numpy())
    else:  # a copy in reused host memory, complete on return, that lives on after the device array
        del values
        gc.collect()
        np.testing.assert_array_equal(host, np.arange(300_000, dtype=np.float32).reshape(-1, 3))


def test_a_pooled_array_of_more_than_2_gib():
    # Warp arrays hold fewer than 2^31 elements: the pool's byte buffers must not be counted in bytes.
    n = (1 << 29) + 1  # int32: just over 2 GiB (memory is only touched where written)
    array = _pool.empty(n, dtype=wp.int32, device="cpu")
    assert array.shape == (n,)
    view = array.numpy()
    view[0], view[-1] = 7, 9
    assert (view[0], view[-1]) == (7, 9)


def test_the_weld_table_stays_within_warps_array_limit():
    from perlin_warp import weld

    points = wp.zeros(3, dtype=wp.vec3, device="cpu")
    assert weld.table_weld_map(points, slot_bits=31) is None  # 2^31 slots: the sort's turn


@pytest.mark.skipif(not wp.is_cuda_available(), reason="pinned host memory needs CUDA")
def test_pinned_buffers_are_kept_apart_and_downloads_into_them_read_the_same(empty_pool, monkeypatch):
    pinned = _pool.empty(1 << 20, dtype=float, device="cpu", pinned=True)
    assert pinned.pinned
    ptr = pinned.ptr
    del pinned
    pageable = _pool.empty(1 << 20, dtype=float, device="cpu")  # same size class: not the pinned buffer
    assert pageable.ptr != ptr and not pageable.pinned
    again = _pool.empty(1 << 20, dtype=float, device="cpu", pinned=True)
    assert again.ptr == ptr and again.pinned
    del again
    values = np.random.default_rng(0).random((1 << 18, 3)).astype(np.float32)
    on_device = wp.array(values, dtype=wp.vec3, device="cuda:0")
    monkeypatch.setattr(_pool, "PINNED_DOWNLOADS", True)
    first = _pool.host_array(on_device)
    np.testing.assert_array_equal(first, values)
    del first
    second = _pool.host_array(on_device)  # the same pinned buffer again, overwritten
    np.testing.assert_array_equal(second, values)
