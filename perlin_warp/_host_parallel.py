"""Whole-array host passes (copies, casts, adds, extremes) split by rows over the cores.

A host mesh in, a host mesh out, means a few passes over every vertex and
face on the host: narrowing the faces to int32, their range check, the
bounds, the displaced positions (base + offsets), the result's own copy of
the faces, its normals in float64. numpy runs each on one core; it releases
the GIL inside these loops, so here slices of the rows go through the
threads of the launch pool (:func:`perlin_warp._launch._executor`) side by
side. On the lent 16-core H200 host a 1M-vertex trimesh through ``cuda:0``
spent about half of its 80 ms in such passes on one core (19 ms for each of
the result's copies of faces and normals); on a 2-core machine, where one
core nearly fills the memory bandwidth, copies gain little and casts and
extremes about 1.5x (benchmarks/RESULTS.md, 2026-12-17).

Same results as the one-core call, bit for bit, on any number of cores:
every element of a copy, cast or add is computed on its own, and a minimum
or maximum does not depend on the order it is taken in. Only arrays of at
least :data:`MIN_PARALLEL_BYTES` are split. Callers: the main thread (never
a task of the pool itself, which would wait for its own workers).
"""

from __future__ import annotations

import numpy as np

from ._launch import _executor, cpu_threads, in_pool_thread

# Below this a pass takes under a millisecond: splitting it costs more than it saves.
MIN_PARALLEL_BYTES = 4 << 20


def _spans(rows: int, nbytes: int) -> list[tuple[int, int]]:
    parts = max(1, min(cpu_threads(), rows, nbytes // MIN_PARALLEL_BYTES))
    bounds = [rows * k // parts for k in range(parts + 1)]
    return list(zip(bounds[:-1], bounds[1:]))


def _each_span(fn, rows: int, nbytes: int) -> list:
    """``[fn(a, b) for each row span]``, the spans run side by side; every span done before anything is raised."""
    spans = _spans(rows, nbytes)
    if len(spans) == 1:
        return [fn(*spans[0])]
    caller_errstate = np.geterr()  # numpy's floating-point error handling is per thread: the caller's applies

    def run(a, b):
        with np.errstate(**caller_errstate):
            return fn(a, b)

    return side_by_side([lambda a=a, b=b: run(a, b) for a, b in spans])


def side_by_side(calls) -> list:
    """``[call() for call in calls]``, the calls run side by side (for work that leaves the GIL, like hashing).

    Every call is done before anything is raised; the first error is raised.
    """
    calls = list(calls)
    if len(calls) < 2 or cpu_threads() == 1 or in_pool_thread():
        results, errors = [], []
        for call in calls:
            try:
                results.append(call())
            except Exception as error:  # (raised once every call has run, as from the pool)
                errors.append(error)
        if errors:
            raise errors[0]
        return results
    futures = [_executor().submit(call) for call in calls]
    errors = [f.exception() for f in futures]
    for error in errors:
        if error is not None:
            raise error
    return [f.result() for f in futures]


def copyto(out: np.ndarray, src: np.ndarray) -> np.ndarray:
    """``np.copyto(out, src, casting="unsafe")`` for arrays of the same shape; returns ``out``."""
    if out.shape != src.shape:
        raise ValueError(f"copyto needs equal shapes, got {out.shape} and {src.shape}")
    if out.ndim == 0:
        np.copyto(out, src, casting="unsafe")
        return out

    def part(a, b):
        np.copyto(out[a:b], src[a:b], casting="unsafe")

    _each_span(part, len(out), max(out.nbytes, src.nbytes))
    return out


def add(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> np.ndarray:
    """``np.add(a, b, out=out)`` for arrays of ``out``'s shape; returns ``out``."""
    if a.shape != out.shape or b.shape != out.shape:
        raise ValueError(f"add needs equal shapes, got {a.shape}, {b.shape} into {out.shape}")

    def part(lo, hi):
        np.add(a[lo:hi], b[lo:hi], out=out[lo:hi])

    _each_span(part, len(out), out.nbytes)
    return out


def maximum(array: np.ndarray):
    """``array.max()`` of a non-empty array (a numpy scalar of its type)."""
    parts = _each_span(lambda a, b: array[a:b].max(), len(array), array.nbytes)
    return max(parts)


def column_extremes(array: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(array.min(axis=0), array.max(axis=0))`` of a non-empty 2-D array, in its type.

    Each span reduces rows of ``3 * 1024`` numbers at a time (numpy reduces
    an (n, 3) array along axis 0 three numbers at a time; viewed as wide
    rows the same reduction ran ~10x faster here).
    """
    width = array.shape[1]

    def part(a, b):
        v = np.ascontiguousarray(array[a:b])
        k = (len(v) // 1024) * 1024
        pieces = [v[k:]] if k < len(v) else []
        if k:
            block = v[:k].reshape(-1, width * 1024)
            pieces += [block.min(axis=0).reshape(-1, width), block.max(axis=0).reshape(-1, width)]
        stacked = np.concatenate(pieces)
        return stacked.min(axis=0), stacked.max(axis=0)

    parts = _each_span(part, len(array), array.nbytes)
    return np.min([lo for lo, _ in parts], axis=0), np.max([hi for _, hi in parts], axis=0)


def sums_are_finite(array: np.ndarray) -> bool:
    """True when the float64 sum of every span of rows is finite (then no element is NaN or infinite).

    A NaN or an infinity makes its span's sum non-finite; a False may also
    come from finite values whose sum overflows (callers scan the rows then).
    """
    parts = _each_span(lambda a, b: bool(np.isfinite(array[a:b].sum(dtype=np.float64))), len(array), array.nbytes)
    return all(parts)


def digest(array: np.ndarray) -> int:
    """A 128-bit xxh3 digest of ``array``'s bytes (C order), blocks of them hashed side by side.

    The bytes are cut into blocks of :data:`MIN_PARALLEL_BYTES` (fixed, so the
    value does not depend on the cores); more than one block gives the digest
    of the blocks' digests. Equal bytes give equal digests; xxh3 is not
    cryptographic (a key for reuse within a process, not a signature).
    """
    import xxhash  # (here: only the preparation reuse needs it)

    data = np.ascontiguousarray(array).reshape(-1).view(np.uint8)
    if data.size <= MIN_PARALLEL_BYTES:
        return xxhash.xxh3_128_intdigest(data)
    blocks = [data[s:s + MIN_PARALLEL_BYTES] for s in range(0, data.size, MIN_PARALLEL_BYTES)]
    if cpu_threads() == 1 or in_pool_thread():
        return xxhash.xxh3_128_intdigest(b"".join(xxhash.xxh3_128_digest(b) for b in blocks))
    futures = [_executor().submit(xxhash.xxh3_128_digest, b) for b in blocks]
    return xxhash.xxh3_128_intdigest(b"".join(f.result() for f in futures))
