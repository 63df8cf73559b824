"""Device choice and CPU chunked launches: every row written once, sums independent of the chunking."""

import numpy as np
import pytest
import warp as wp

from perlin_warp import _launch


@wp.kernel
def _row_values(
    # inputs
    row_offset: int,
    # outputs
    rows_out: wp.array(dtype=float),
    global_out: wp.array(dtype=float),
):
    i = wp.tid()
    rows_out[i] = float(i + row_offset) * 2.0 + 1.0
    global_out[i + row_offset] = float(i + row_offset)


@wp.kernel
def _scatter_rows(
    # inputs
    targets_in: wp.array(dtype=int),
    values_in: wp.array(dtype=float),
    # outputs
    sums_out: wp.array(dtype=wp.vec3),
):
    i = wp.tid()
    wp.atomic_add(sums_out, targets_in[i], wp.vec3(1.0, values_in[i], 0.5))


@pytest.fixture
def many_chunks(monkeypatch):
    # 7 cores and tiny chunks: a row skipped or written twice at a chunk boundary shows.
    monkeypatch.setattr(_launch, "cpu_threads", lambda: 7)
    monkeypatch.setattr(_launch, "_MIN_ROWS_PER_THREAD", 3)
    monkeypatch.setattr(_launch, "_pool", None)


def test_launch_rows_writes_every_row_exactly(many_chunks):
    n = 1001
    device = wp.get_device("cpu")
    rows = wp.array(np.full(n, np.nan, dtype=np.float32), dtype=float, device=device)  # poisoned
    whole = wp.array(np.full(n, np.nan, dtype=np.float32), dtype=float, device=device)
    _launch.launch_rows(_row_values, n, [_launch.ROW_OFFSET], [_launch.Rows(rows), whole], device)
    np.testing.assert_array_equal(rows.numpy(), np.arange(n) * 2.0 + 1.0)
    np.testing.assert_array_equal(whole.numpy(), np.arange(n, dtype=np.float32))


def test_launch_scatter_sums_equal_the_serial_sum(many_chunks):
    n, m = 5000, 37
    device = wp.get_device("cpu")
    targets = np.random.default_rng(3).integers(0, m, n).astype(np.int32)
    values = (np.arange(n) % 7).astype(np.float32)
    sums = wp.array(np.full((m, 3), np.nan, dtype=np.float32), dtype=wp.vec3, device=device)  # zeroed by the launch
    inputs = [_launch.Rows(wp.array(targets, dtype=int, device=device)), _launch.Rows(wp.array(values, dtype=float, device=device))]
    _launch.launch_scatter(_scatter_rows, n, inputs, [_launch.Accumulator(sums)], device)
    expected = np.zeros((m, 3))
    np.add.at(expected, targets, np.stack([np.ones(n), np.arange(n) % 7, np.full(n, 0.5)], axis=1))
    np.testing.assert_array_equal(sums.numpy(), expected)  # small integers and halves: exact in float32


def test_auto_picks_cuda_when_present_and_the_cpu_otherwise(monkeypatch):
    expected = "cuda:0" if wp.is_cuda_available() else "cpu"
    assert str(_launch.resolve_device("auto")) == expected
    assert str(_launch.resolve_device(None)) == expected
    # and the choice itself, as if a GPU were present (the names asked of Warp are recorded)
    asked = []
    monkeypatch.setattr(wp, "is_cuda_available", lambda: True)
    monkeypatch.setattr(wp, "get_device", lambda name=None: asked.append(name) or name)
    assert _launch.resolve_device("auto") == "cuda:0"
    assert _launch.resolve_device(None) == "cuda:0"
    assert _launch.resolve_device("cpu") == "cpu"
    assert asked[:2] == ["cuda:0", "cuda:0"] and set(asked[2:]) == {"cpu"}


def test_device_names_as_users_type_them():
    assert _launch.device_name("auto") is None
    assert _launch.device_name(" CPU ") == "cpu"
    with pytest.raises(ValueError, match="not available"):
        _launch.device_name("tpu")
    if not wp.is_cuda_available():
        with pytest.raises(ValueError, match="no CUDA device"):
            _launch.device_name("cuda")


def test_thread_cap_from_the_environment(monkeypatch):
    monkeypatch.setenv("PERLIN_WARP_THREADS", "1")
    assert _launch.cpu_threads() == 1
    monkeypatch.setenv("PERLIN_WARP_THREADS", "999")
    assert _launch.cpu_threads() >= 1
    monkeypatch.setenv("PERLIN_WARP_THREADS", "zero")
    assert _launch.cpu_threads() >= 1


def test_unadded_scatter_parts_sum_to_the_serial_sum(many_chunks):
    n, m = 5000, 37
    device = wp.get_device("cpu")
    targets = np.random.default_rng(4).integers(0, m, n).astype(np.int32)
    values = (np.arange(n) % 5).astype(np.float32)
    sums = wp.array(np.full((m, 3), np.nan, dtype=np.float32), dtype=wp.vec3, device=device)
    inputs = [_launch.Rows(wp.array(targets, dtype=int, device=device)), _launch.Rows(wp.array(values, dtype=float, device=device))]
    (parts,) = _launch.launch_scatter(_scatter_rows, n, inputs, [_launch.Accumulator(sums)], device, add_parts=False)
    assert parts.shape[0] >= 1  # several chunks: the parts are left for the reader to add
    expected = np.zeros((m, 3))
    np.add.at(expected, targets, np.stack([np.ones(n), np.arange(n) % 5, np.full(n, 0.5)], axis=1))
    np.testing.assert_array_equal(sums.numpy() + parts.numpy().sum(axis=0), expected)
