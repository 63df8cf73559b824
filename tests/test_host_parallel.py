"""Host passes split over the cores: the same values as numpy's one-core call, on any number of spans."""

import numpy as np
import pytest

from perlin_warp import _host_parallel, _launch
from perlin_warp.meshes import nonfinite_rows


@pytest.fixture(params=[1, 2, 7], ids=lambda n: f"{n}-threads")
def spans(request, monkeypatch):
    """Split every array (however small) into up to n spans."""
    monkeypatch.setattr(_host_parallel, "MIN_PARALLEL_BYTES", 1)
    monkeypatch.setattr(_host_parallel, "cpu_threads", lambda: request.param)
    return request.param


@pytest.mark.parametrize("rows", [1, 5, 1000, 4099])
def test_copies_casts_and_adds_match_numpy(spans, rng, rows):
    f64 = rng.normal(size=(rows, 3)) * 10.0 ** rng.integers(-40, 40, size=(rows, 3))
    i64 = rng.integers(-(2**40), 2**40, size=(rows, 3))
    with np.errstate(over="ignore"):  # (beyond float32's range on purpose: those become infinities)
        f32 = f64.astype(np.float32)
    for src, dtype in ((f64, np.float32), (f32, np.float64), (i64, np.int32), (i64, np.int64)):
        expected = np.empty(src.shape, dtype)
        with np.errstate(over="ignore", invalid="ignore"):
            np.copyto(expected, src, casting="unsafe")
            got = _host_parallel.copyto(np.empty(src.shape, dtype), src)
        np.testing.assert_array_equal(got.view(np.uint8), expected.view(np.uint8))  # bit for bit
    offsets = rng.normal(size=(rows, 3)).astype(np.float32)
    np.testing.assert_array_equal(_host_parallel.add(f64, offsets, np.empty((rows, 3))), f64 + offsets)


@pytest.mark.parametrize("rows", [1, 3, 1024, 5000])
def test_extremes_match_numpy(spans, rng, rows):
    values = rng.normal(size=(rows, 3)).astype(np.float32)
    values[rng.integers(0, rows)] = [-7.0, 9.0, -0.0]
    lo, hi = _host_parallel.column_extremes(values)
    np.testing.assert_array_equal(lo, values.min(axis=0))
    np.testing.assert_array_equal(hi, values.max(axis=0))
    assert lo.dtype == np.float32
    indices = rng.integers(0, 10**6, size=(rows, 3)).view(np.uint64)
    assert _host_parallel.maximum(indices) == indices.max()


def test_a_nan_or_infinity_in_any_span_is_found(spans, rng):
    rows = rng.normal(size=(3000, 3))
    assert _host_parallel.sums_are_finite(rows)
    assert len(nonfinite_rows(rows)) == 0
    for bad in (np.nan, np.inf, -np.inf):
        for at in (0, 1499, 2999):
            broken = rows.copy()
            broken[at, 2] = bad
            assert not _host_parallel.sums_are_finite(broken)
            np.testing.assert_array_equal(nonfinite_rows(broken), [at])
    huge = np.full((3000, 3), 1e308)  # finite values whose sums overflow: no bad row
    with np.errstate(over="ignore"):
        assert len(nonfinite_rows(huge)) == 0


def test_the_callers_floating_point_error_handling_applies_in_every_span(spans):
    huge = np.full((3000, 3), 1e308)
    with np.errstate(over="raise"), pytest.raises(FloatingPointError):
        _host_parallel.sums_are_finite(huge)
    with np.errstate(over="ignore"):
        assert not _host_parallel.sums_are_finite(huge)


def test_mismatched_shapes_are_refused(spans):
    with pytest.raises(ValueError, match="equal shapes"):
        _host_parallel.copyto(np.empty((4, 3)), np.empty((5, 3)))
    with pytest.raises(ValueError, match="equal shapes"):
        _host_parallel.add(np.empty((4, 3)), np.empty((4, 2)), np.empty((4, 3)))


def test_an_error_in_one_span_is_raised_after_every_span_is_done(monkeypatch):
    monkeypatch.setattr(_host_parallel, "MIN_PARALLEL_BYTES", 1)
    monkeypatch.setattr(_host_parallel, "cpu_threads", lambda: 4)
    finished = []

    def part(a, b):
        if a == 0:
            raise RuntimeError("span failed")
        finished.append(a)
        return a

    with pytest.raises(RuntimeError, match="span failed"):
        _host_parallel._each_span(part, 8, 1 << 20)
    assert sorted(finished) == [2, 4, 6]  # the others ran to their end first
    assert _launch._executor() is not None  # the pool itself is fine afterwards


@pytest.mark.parametrize("threads", [1, 4])
def test_side_by_side_returns_in_order_and_raises_the_first_error_once_every_call_ran(monkeypatch, threads):
    monkeypatch.setattr(_host_parallel, "cpu_threads", lambda: threads)
    assert _host_parallel.side_by_side([lambda k=k: k * k for k in range(5)]) == [0, 1, 4, 9, 16]
    finished = []

    def call(k):
        if k in (1, 3):
            raise RuntimeError(f"call {k} failed")
        finished.append(k)

    with pytest.raises(RuntimeError, match="call 1 failed"):
        _host_parallel.side_by_side([lambda k=k: call(k) for k in range(5)])
    assert sorted(finished) == [0, 2, 4]


@pytest.mark.parametrize("nbytes", [0, 24, 4 << 20, (4 << 20) + 8, (13 << 20) + 16])
def test_digest_is_xxh3_of_the_bytes_or_of_the_blocks_digests(nbytes):
    import xxhash

    data = np.random.default_rng(nbytes).integers(0, 256, nbytes, dtype=np.uint8)
    block = _host_parallel.MIN_PARALLEL_BYTES
    if nbytes <= block:
        want = xxhash.xxh3_128_intdigest(data.tobytes())
    else:
        raw = data.tobytes()
        want = xxhash.xxh3_128_intdigest(b"".join(xxhash.xxh3_128_digest(raw[s:s + block])
                                                  for s in range(0, nbytes, block)))
    assert _host_parallel.digest(data) == want
    assert _host_parallel.digest(data.view(np.float64) if nbytes % 8 == 0 else data) == want  # bytes, not values


def test_digest_sees_one_changed_byte_in_any_block_and_reads_non_contiguous_arrays_in_c_order():
    a = np.random.default_rng(1).random((700_000, 3))  # 16.8 MB: five blocks
    base = _host_parallel.digest(a)
    for row in (0, 200_000, 699_999):
        b = a.copy()
        b.view(np.uint8).reshape(-1)[row * 24 + 3] ^= 1
        assert _host_parallel.digest(b) != base
    fortran = np.asfortranarray(a)
    assert _host_parallel.digest(fortran) == base
    assert _host_parallel.digest(a[::2]) == _host_parallel.digest(np.ascontiguousarray(a[::2]))
