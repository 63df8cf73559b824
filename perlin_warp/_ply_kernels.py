"""Warp CPU kernels for binary PLY elements whose lists vary in length from row to row.

A binary PLY row is its properties back to back; a list property is its
count, then that many items. When the counts vary, where a row starts is
known only once every row before it has been read: :func:`scan_rows` walks
the rows of one element in order (one thread; a tight loop over the counts,
a few nanoseconds a row) and records where each property of each row
starts. With those positions every row is independent: :func:`copy_runs`
moves one byte run per row, in parallel, between the file's row layout and
one contiguous array per property, in either direction (reading, and
writing such an element back).

The kernels check every position against the arrays' extents, so a
malformed file cannot make them read or write out of bounds. Warp indexes
arrays with 32-bit integers: callers pass buffers under 2 GiB.
"""

from __future__ import annotations

import warp as wp

from ._launch import configure_kernel_module

configure_kernel_module(__name__)

# Scan outcomes (``status_out[0]``); ``status_out[1]`` is the row.
SCAN_OK = wp.constant(0)
SCAN_PAST_END = wp.constant(1)  # a row runs past the end of the buffer
SCAN_NEGATIVE_COUNT = wp.constant(2)  # a signed list count below zero


@wp.func
def _count(data: wp.array(dtype=wp.uint8), at: wp.int64, size: wp.int32, signed: wp.int32,
           big_endian: wp.int32) -> wp.int64:
    """The list count of ``size`` (1, 2 or 4) bytes at ``data[at]`` (the caller checked they are there)."""
    u = wp.int64(0)
    for k in range(size):
        j = k
        if big_endian == 0:
            j = size - 1 - k  # most significant byte first
        u = u * wp.int64(256) + wp.int64(data[at + wp.int64(j)])
    if signed != 0:
        top = wp.int64(1) << wp.int64(8 * size - 1)
        if u >= top:
            u -= top * wp.int64(2)
    return u


@wp.kernel
def scan_rows(
    # inputs
    data_in: wp.array(dtype=wp.uint8),
    begin: wp.int64,
    rows: wp.int64,
    item_size_in: wp.array(dtype=wp.int32),
    count_size_in: wp.array(dtype=wp.int32),
    count_signed_in: wp.array(dtype=wp.int32),
    big_endian: wp.int32,
    # outputs
    position_out: wp.array2d(dtype=wp.int64),
    count_out: wp.array2d(dtype=wp.int64),
    end_out: wp.array(dtype=wp.int64),
    status_out: wp.array(dtype=wp.int64),
):
    """Where each property of each of ``rows`` rows starts, from ``data_in[begin]`` on (launch with dim 1).

    Property ``p`` is a scalar of ``item_size_in[p]`` bytes when
    ``count_size_in[p]`` is 0, else a list: a count of that many bytes
    (``count_signed_in[p]``: a signed type), then that many items of
    ``item_size_in[p]`` bytes. ``position_out[r, p]`` is where property
    ``p`` of row ``r`` starts (its count, for a list), ``count_out[r, p]``
    its length (1 for a scalar), ``end_out[0]`` where the element ends.
    The first row that runs past the data or holds a negative count stops
    the scan: ``status_out`` is ``(SCAN_*, row)``.
    """
    n_props = item_size_in.shape[0]
    size = wp.int64(data_in.shape[0])
    at = begin
    status_out[0] = wp.int64(SCAN_OK)
    status_out[1] = wp.int64(0)
    r = wp.int64(0)
    while r < rows:
        for p in range(n_props):
            position_out[r, p] = at
            count_size = count_size_in[p]
            n = wp.int64(1)
            if count_size > 0:
                if at + wp.int64(count_size) > size:
                    status_out[0] = wp.int64(SCAN_PAST_END)
                    status_out[1] = r
                    end_out[0] = at
                    return
                n = _count(data_in, at, count_size, count_signed_in[p], big_endian)
                if n < wp.int64(0):
                    status_out[0] = wp.int64(SCAN_NEGATIVE_COUNT)
                    status_out[1] = r
                    end_out[0] = at
                    return
                at += wp.int64(count_size)
            count_out[r, p] = n
            at += n * wp.int64(item_size_in[p])
            if at > size:
                status_out[0] = wp.int64(SCAN_PAST_END)
                status_out[1] = r
                end_out[0] = at
                return
        r += wp.int64(1)
    end_out[0] = at


@wp.kernel
def copy_runs(
    # inputs
    source_in: wp.array(dtype=wp.uint8),
    source_start_in: wp.array(dtype=wp.int64),
    target_start_in: wp.array(dtype=wp.int64),
    length_in: wp.array(dtype=wp.int64),
    # outputs
    target_out: wp.array(dtype=wp.uint8),
):
    """``target_out[target_start[i] : + length[i]] = source_in[source_start[i] : + length[i]]`` for each row ``i``.

    Runs must not overlap in ``target_out`` (each row its own bytes). A run
    outside either buffer is left uncopied (the host sized both, so it
    cannot happen for a scanned element).
    """
    i = wp.tid()
    a = source_start_in[i]
    b = target_start_in[i]
    n = length_in[i]
    if a < wp.int64(0) or b < wp.int64(0) or a + n > wp.int64(source_in.shape[0]) or b + n > wp.int64(target_out.shape[0]):
        return
    k = wp.int64(0)
    while k < n:
        target_out[b + k] = source_in[a + k]
        k += wp.int64(1)
