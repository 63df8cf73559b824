"""Reused host memory for the CPU device's large arrays.

Every call of ``prepare()`` / ``displace()`` on a host mesh allocates a few
hundred MB of per-vertex and per-face arrays (sums, their per-chunk parts,
the weld table, results). A fresh allocation of that size is fresh pages,
and touching a fresh page is a page fault: on the 2-core VM of
benchmarks/RESULTS.md a 48 MB first touch took 20 ms against 2 ms for the
same bytes reused (and numpy's huge-page allocations up to 600 ms).

:func:`empty` hands out CPU arrays of at least 1 MiB backed by buffers kept
here once the array is gone (freed by Python's reference counting, or by
the garbage collector for arrays held in reference cycles, so a buffer
returns exactly when nothing can read it any more: views and ``.numpy()``
keep their array alive). At most :data:`limit_bytes` of idle buffers are
kept, the longest idle dropped first (default 1 GiB, ``PERLIN_WARP_POOL_MB``
to change it, 0 to turn reuse off; a batch's local workers share the limit,
the displace command keeps none); :func:`release` frees them. CUDA arrays
and small ones are plain ``wp.empty`` (Warp's CUDA allocator already pools).

Contents are whatever the last user left: like ``wp.empty``, nothing may be
read before it is written. ``POISON = byte`` (tests) fills every reused
buffer with that byte first: with 0xFF a read of stale memory shows up as
NaN or -1 instead of as plausible numbers, and results that differ between
two bytes read memory they never wrote.
"""

from __future__ import annotations

import collections
import os
import threading
import weakref

import numpy as np
import warp as wp

_MIN_BYTES = 1 << 20

LIMIT_VARIABLE = "PERLIN_WARP_POOL_MB"
_DEFAULT_LIMIT_MB = 1024


def _limit_from_environment() -> int:
    """``$PERLIN_WARP_POOL_MB`` in bytes; the default when it is unset or not a finite number >= 0."""
    try:
        mb = float(os.environ.get(LIMIT_VARIABLE, _DEFAULT_LIMIT_MB))
    except ValueError:
        mb = _DEFAULT_LIMIT_MB
    return int(mb * (1 << 20)) if 0 <= mb < 1 << 40 else _DEFAULT_LIMIT_MB << 20


limit_bytes = _limit_from_environment()
POISON: int | None = None
# CUDA results copied into page-locked host buffers (kept in the pool like the others) instead of
# pageable ones: the driver then copies straight into them, without its own staging. Off until
# timed on a GPU host (benchmarks/bench_displace.py device prints both).
PINNED_DOWNLOADS = False

_lock = threading.Lock()
# (size class, pinned) -> buffers, the most recently returned last
_idle: dict[tuple[int, bool], list[wp.array]] = {}
_idle_order: collections.OrderedDict = collections.OrderedDict()  # id(buffer) -> (size, pinned), oldest first
_idle_bytes = 0
# Buffers whose array is gone, not yet filed under _idle. A finalizer runs wherever the garbage
# collector does, maybe inside this module's own locked code: it only appends here (no lock).
_returned: collections.deque = collections.deque()


def _size_class(nbytes: int) -> int:
    """``nbytes`` rounded up to one of 8 steps per power of two (at most 12.5% more), so near sizes share buffers.

    For ``nbytes >= _MIN_BYTES`` the step, and so the size, is a multiple of 8.
    """
    step = 1 << max(0, nbytes.bit_length() - 4)
    return -(-nbytes // step) * step


def _file_returned() -> None:
    """Move the returned buffers into ``_idle``, dropping the longest idle beyond the limit (``_lock`` held)."""
    global _idle_bytes
    limit = limit_bytes  # once: another thread may change it meanwhile
    while _returned:
        key, buffer = _returned.popleft()
        size = key[0]
        if size > limit:
            continue  # dropped: Warp frees it
        while _idle_order and _idle_bytes + size > limit:
            oldest, oldest_key = _idle_order.popitem(last=False)
            kept = _idle[oldest_key]
            kept.pop(next(i for i, b in enumerate(kept) if id(b) == oldest))
            _idle_bytes -= oldest_key[0]
        _idle.setdefault(key, []).append(buffer)
        _idle_order[id(buffer)] = key
        _idle_bytes += size


def _take(key: tuple[int, bool]) -> wp.array | None:
    global _idle_bytes
    with _lock:
        _file_returned()
        buffers = _idle.get(key)
        if not buffers:
            return None
        buffer = buffers.pop()
        del _idle_order[id(buffer)]
        _idle_bytes -= key[0]
        return buffer


def _give_back(key: tuple[int, bool], buffer: wp.array) -> None:
    _returned.append((key, buffer))
    # Filed now unless the lock is taken (by another thread, or by this one when the collector runs
    # inside the pool's own code): then the next use files it. Never waits, so it cannot deadlock.
    if _lock.acquire(blocking=False):
        try:
            _file_returned()
        finally:
            _lock.release()


def empty(shape, dtype, device, pinned: bool = False) -> wp.array:
    """``wp.empty(shape, dtype=dtype, device=device, pinned=pinned)``, from reused memory on the CPU (see the module docstring).

    ``pinned`` (page-locked host memory, for copies from and to a CUDA
    device; only where CUDA is available) buffers are kept apart from the others.
    """
    from ._launch import init_quietly  # (here: _launch imports this module)

    init_quietly()  # (before wp.get_device, which starts Warp without a lock)
    device = wp.get_device(device)
    shape = (shape,) if isinstance(shape, (int, np.integer)) else tuple(shape)
    nbytes = int(np.prod(shape, dtype=np.int64)) * wp.types.type_size_in_bytes(dtype)
    if not device.is_cpu or nbytes < _MIN_BYTES or limit_bytes <= 0:
        return wp.empty(shape, dtype=dtype, device=device, pinned=pinned and device.is_cpu)
    key = (_size_class(nbytes), bool(pinned))
    size = key[0]
    buffer = _take(key)
    if buffer is None:
        # Warp's own allocation (64-byte aligned): numpy's asks the kernel for huge pages, whose
        # first touch took 4-600 ms for 48 MB on this VM, against a steady 20 ms.
        # In 8-byte words: a Warp array has fewer than 2^31 elements, so bytes would cap buffers at 2 GiB.
        buffer = wp.empty(size // 8, dtype=wp.int64, device=device, pinned=key[1])
    elif POISON is not None:
        buffer.fill_(int.from_bytes(bytes([POISON]) * 8, "little", signed=True))
    array = wp.array(ptr=buffer.ptr, dtype=dtype, shape=shape, device=device, pinned=key[1])
    # The buffer comes back when the array (and so every view of it) is gone.
    weakref.finalize(array, _give_back, key, buffer).atexit = False
    return array


def host_empty(shape, dtype) -> np.ndarray:
    """``np.empty(shape, dtype)``, from the same reused memory when Warp has the type (Warp initialised).

    A numpy view of a pooled CPU ``wp.array``: it, and every view of it,
    keeps that array and so its buffer alive. Types Warp lacks (byte-swapped,
    ``longdouble``, ...) get a plain ``np.empty``.
    """
    dtype = np.dtype(dtype)
    try:
        scalar = wp.dtype_from_numpy(dtype) if dtype.isnative else None
    except TypeError:
        scalar = None
    if scalar is None:
        return np.empty(shape, dtype)
    return empty(shape, scalar, "cpu").numpy()


def host_copy(array: np.ndarray, dtype=None) -> np.ndarray:
    """A C-contiguous copy of ``array`` (converted to ``dtype`` if given) in reused memory."""
    from . import _host_parallel  # (here: it imports _launch, which imports this module)

    out = host_empty(array.shape, array.dtype if dtype is None else dtype)
    return _host_parallel.copyto(out, np.asarray(array))


def host_array(array: wp.array) -> np.ndarray:
    """``array`` as a numpy array: a CPU array's own memory (no copy), a device array copied into reused host memory.

    What ``array.numpy()`` gives, except that a CUDA result lands in pages
    already touched (on the 2-core dev VM the first touch of a fresh 48 MB
    numpy array took 4-600 ms, reused memory 2 ms); in page-locked ones
    when :data:`PINNED_DOWNLOADS` is set. Complete when this returns.
    """
    if array.device.is_cpu or not array.is_contiguous:
        return array.numpy()
    host = empty(array.shape, array.dtype, wp.get_device("cpu"), pinned=PINNED_DOWNLOADS)
    wp.copy(host, array)
    wp.synchronize_stream(wp.get_stream(array.device))
    return host.numpy()


def zeros(shape, dtype, device) -> wp.array:
    """:func:`empty` filled with zeros."""
    array = empty(shape, dtype, device)
    array.zero_()
    return array


def idle_bytes() -> int:
    """Bytes of buffers kept for reuse, not in any array now."""
    with _lock:
        _file_returned()
        return _idle_bytes


def release() -> int:
    """Free every idle buffer; returns the bytes freed. Arrays in use are not affected."""
    global _idle_bytes
    with _lock:
        _file_returned()
        freed = _idle_bytes
        _idle.clear()
        _idle_order.clear()
        _idle_bytes = 0
    return freed
