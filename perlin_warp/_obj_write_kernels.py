"""Warp CPU kernels of the OBJ writer (a kernel module of their own, compiled on the first OBJ write).

Writing works on *units* (one generated line, or a piece of the input copied
verbatim) in batches: :func:`locate_units` gives each unit of a batch its
type and range from the output's segments (runs of one line type),
:func:`measure_units` finds the shortest decimals of
the float lines (kept per unit) and returns every unit's length; after a
prefix sum on the host :func:`emit_units` writes each unit's text at its
offset. The kernels follow offsets the host computed and indices
:func:`perlin_warp.obj.write_obj` checked.

A module apart from the reader's (:mod:`perlin_warp._obj_kernels`): Warp
builds a module whole, so with one module for both a command that only
writes built the reader too, and a first run that does both built them one
after the other on one core (now side by side where there are cores to spare).
"""

from __future__ import annotations

import warp as wp

from . import _obj_numbers as num
from ._launch import configure_kernel_module

configure_kernel_module(__name__)

# Unit types.
U_COPY = wp.constant(0)  # input bytes [a, b)
U_AUX = wp.constant(1)  # auxiliary bytes [a, b) (rewritten lines)
U_V = wp.constant(2)  # v line of vertex a
U_VN = wp.constant(3)  # vn line of vertex a (new normals)
U_VT = wp.constant(4)  # vt line of texture coordinate a (generated)
U_F = wp.constant(5)  # f line of face a


@wp.func
def _comment_of(comments: wp.array2d(dtype=wp.int64), element: wp.int64) -> wp.int64:
    """Row of ``comments`` (sorted by column 0) for ``element``, or -1."""
    lo = wp.int64(0)
    hi = wp.int64(comments.shape[0])
    while lo < hi:
        mid = (lo + hi) // wp.int64(2)
        if comments[mid, 0] < element:
            lo = mid + wp.int64(1)
        else:
            hi = mid
    if lo < wp.int64(comments.shape[0]) and comments[lo, 0] == element:
        return lo
    return wp.int64(-1)


@wp.func
def _comment_length(comments: wp.array2d(dtype=wp.int64), element: wp.int64) -> wp.int64:
    if comments.shape[0] == 0:
        return wp.int64(0)
    r = _comment_of(comments, element)
    if r < wp.int64(0):
        return wp.int64(0)
    return wp.int64(1) + comments[r, 2] - comments[r, 1]  # a blank, then the comment


@wp.func
def _dangling_continuation(text: wp.array(dtype=wp.uint8), b: wp.int64) -> wp.int64:
    """1 when ``text[:b]`` ends with ``\\`` (or ``\\`` CR): a line end added after it would continue the line."""
    if b >= wp.int64(1) and text[b - wp.int64(1)] == wp.uint8(92):
        return wp.int64(1)
    if b >= wp.int64(2) and text[b - wp.int64(1)] == wp.uint8(13) and text[b - wp.int64(2)] == wp.uint8(92):
        return wp.int64(1)
    return wp.int64(0)


@wp.func
def _put(out: wp.array(dtype=wp.uint8), at: wp.int64, c: int) -> wp.int64:
    out[at] = wp.uint8(c)
    return at + wp.int64(1)


@wp.func
def _digits(v: wp.int64) -> wp.int64:
    return wp.int64(num.decimal_length(wp.uint64(v)))


@wp.func
def _copy(out: wp.array(dtype=wp.uint8), at: wp.int64, src: wp.array(dtype=wp.uint8), a: wp.int64, b: wp.int64) -> wp.int64:
    k = a
    while k < b:
        out[at] = src[k]
        at += wp.int64(1)
        k += wp.int64(1)
    return at


@wp.func
def _corner(corner_v: wp.array(dtype=wp.int32), corner_vt: wp.array(dtype=wp.int32),
            corner_vn: wp.array(dtype=wp.int32), c: wp.int64, vn_from_v: wp.int32):
    """``(v, vt, vn)`` of corner ``c``, -1 where absent (an empty column: absent everywhere)."""
    v = wp.int64(corner_v[c])
    vt = wp.int64(-1)
    vn = wp.int64(-1)
    if corner_vt.shape[0] > 0:
        vt = wp.int64(corner_vt[c])
    if vn_from_v != 0:
        vn = v
    elif corner_vn.shape[0] > 0:
        vn = wp.int64(corner_vn[c])
    return v, vt, vn


@wp.func
def _face_length(face_offsets: wp.array(dtype=wp.int64), corner_v: wp.array(dtype=wp.int32),
                 corner_vt: wp.array(dtype=wp.int32), corner_vn: wp.array(dtype=wp.int32), f: wp.int64,
                 vn_from_v: wp.int32) -> wp.int64:
    n = wp.int64(1)  # 'f'
    c = face_offsets[f]
    c_end = face_offsets[f + wp.int64(1)]
    while c < c_end:
        v, vt, vn = _corner(corner_v, corner_vt, corner_vn, c, vn_from_v)
        dv = _digits(v + wp.int64(1))
        n += wp.int64(1) + dv
        if vt >= wp.int64(0):
            if vt == v:
                n += wp.int64(1) + dv
            else:
                n += wp.int64(1) + _digits(vt + wp.int64(1))
        if vn >= wp.int64(0):
            if vn == v:
                n += wp.int64(1) + dv
            else:
                n += wp.int64(1) + _digits(vn + wp.int64(1))
            if vt < wp.int64(0):
                n += wp.int64(1)
        c += wp.int64(1)
    return n


@wp.func
def _write_face(out: wp.array(dtype=wp.uint8), at: wp.int64, face_offsets: wp.array(dtype=wp.int64),
                corner_v: wp.array(dtype=wp.int32), corner_vt: wp.array(dtype=wp.int32),
                corner_vn: wp.array(dtype=wp.int32), f: wp.int64, vn_from_v: wp.int32) -> wp.int64:
    at = _put(out, at, 102)
    c = face_offsets[f]
    c_end = face_offsets[f + wp.int64(1)]
    while c < c_end:
        v, vt, vn = _corner(corner_v, corner_vt, corner_vn, c, vn_from_v)
        at = _put(out, at, 32)
        v_at = at
        at = num.write_int(out, at, v + wp.int64(1))
        v_end = at
        # indices equal to the vertex's (v/v/v, as many exporters write) are copied, not formatted again
        if vt >= wp.int64(0):
            at = _put(out, at, 47)
            if vt == v:
                at = _copy(out, at, out, v_at, v_end)
            else:
                at = num.write_int(out, at, vt + wp.int64(1))
        if vn >= wp.int64(0):
            at = _put(out, at, 47)
            if vt < wp.int64(0):
                at = _put(out, at, 47)
            if vn == v:
                at = _copy(out, at, out, v_at, v_end)
            else:
                at = num.write_int(out, at, vn + wp.int64(1))
        c += wp.int64(1)
    return at


@wp.func
def _store_row(
    digits_out: wp.array(dtype=wp.uint64),
    meta_out: wp.array(dtype=wp.int32),
    count: wp.int32,
    bits64: wp.array2d(dtype=wp.uint64),
    bits32: wp.array2d(dtype=wp.uint32),
    row: wp.int64,
    inverse: wp.array2d(dtype=wp.uint64),
    positive: wp.array2d(dtype=wp.uint64),
):
    """The shortest decimals of one row, from whichever of the float64 / float32 bit arrays holds it."""
    if bits32.shape[0] > 0:
        for k in range(bits32.shape[1]):
            meta, digits = num.shortest32(bits32[row, k], inverse, positive)
            digits_out[count] = digits
            meta_out[count] = meta
            count += 1
    else:
        for k in range(bits64.shape[1]):
            meta, digits = num.shortest64(bits64[row, k], inverse, positive)
            digits_out[count] = digits
            meta_out[count] = meta
            count += 1
    return count


@wp.kernel
def locate_units(
    # inputs
    segment_type: wp.array(dtype=wp.int32),
    segment_start: wp.array(dtype=wp.int64),
    segment_stop: wp.array(dtype=wp.int64),
    segment_first_unit: wp.array(dtype=wp.int64),
    first_segment: int,
    last_segment: int,
    first_unit: wp.int64,
    copy_piece: wp.int64,
    window_start: wp.int64,
    row_offset: int,
    # outputs
    unit_type: wp.array(dtype=wp.int32),
    unit_a: wp.array(dtype=wp.int64),
    unit_b: wp.array(dtype=wp.int64),
):
    # Unit first_unit + j of the output: its segment (the last in [first_segment, last_segment] whose
    # first unit is at most it: segments are never empty), and from it the unit's type and range.
    # Copied pieces are cut every copy_piece bytes, and their ranges made relative to window_start.
    j = wp.tid() + row_offset
    u = first_unit + wp.int64(j)
    lo = first_segment
    hi = last_segment
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if segment_first_unit[mid] <= u:
            lo = mid
        else:
            hi = mid - 1
    kind = segment_type[lo]
    k = u - segment_first_unit[lo]
    a = segment_start[lo] + k
    b = wp.int64(0)
    if kind == U_COPY or kind == U_AUX:
        a = segment_start[lo] + k * copy_piece
        b = wp.min(a + copy_piece, segment_stop[lo])
        if kind == U_COPY:
            a -= window_start
            b -= window_start
    unit_type[j] = kind
    unit_a[j] = a
    unit_b[j] = b


@wp.kernel
def measure_units(
    # inputs
    unit_type: wp.array(dtype=wp.int32),
    unit_a: wp.array(dtype=wp.int64),
    unit_b: wp.array(dtype=wp.int64),
    text: wp.array(dtype=wp.uint8),
    text_end: wp.int64,
    missing_eol: wp.int32,
    eol_length: wp.int64,
    v64: wp.array2d(dtype=wp.uint64),
    v32: wp.array2d(dtype=wp.uint32),
    extra64: wp.array2d(dtype=wp.uint64),
    n64: wp.array2d(dtype=wp.uint64),
    n32: wp.array2d(dtype=wp.uint32),
    t64: wp.array2d(dtype=wp.uint64),
    t32: wp.array2d(dtype=wp.uint32),
    face_offsets: wp.array(dtype=wp.int64),
    corner_v: wp.array(dtype=wp.int32),
    corner_vt: wp.array(dtype=wp.int32),
    corner_vn: wp.array(dtype=wp.int32),
    vn_from_v: wp.int32,
    v_comments: wp.array2d(dtype=wp.int64),
    f_comments: wp.array2d(dtype=wp.int64),
    inverse: wp.array2d(dtype=wp.uint64),
    positive: wp.array2d(dtype=wp.uint64),
    row_offset: int,
    # outputs
    unit_digits: wp.array2d(dtype=wp.uint64),
    unit_meta: wp.array2d(dtype=wp.int32),
    unit_numbers: wp.array(dtype=wp.int32),
    unit_length: wp.array(dtype=wp.int64),
):
    # Float lines: the decimals are found here (Ryu) and kept per unit, so that emit_units only writes text.
    # Whole arrays, indexed from the chunk's first unit (ROW_OFFSET): no per-chunk array views to build.
    u = wp.tid() + row_offset
    kind = unit_type[u]
    a = unit_a[u]
    b = unit_b[u]
    n = wp.int64(0)
    count = wp.int32(0)
    if kind == U_COPY:
        n = b - a
        if b == text_end and missing_eol != 0:
            # the file's last line had no line end: add one (after a blank if it would continue the line)
            n += eol_length + _dangling_continuation(text, b)
    elif kind == U_AUX:
        n = b - a
    elif kind == U_F:
        n = (_face_length(face_offsets, corner_v, corner_vt, corner_vn, a, vn_from_v) + _comment_length(f_comments, a)
             + eol_length)
    else:
        digits_out = unit_digits[u]
        meta_out = unit_meta[u]
        if kind == U_V:
            n = wp.int64(1) + _comment_length(v_comments, a)  # 'v'
            count = _store_row(digits_out, meta_out, count, v64, v32, a, inverse, positive)
            for k in range(extra64.shape[1]):
                bits = extra64[a, k]
                if (bits << wp.uint64(1)) <= (wp.uint64(0x7FF) << wp.uint64(53)):  # NaN: the line has no such number
                    meta, digits = num.shortest64(bits, inverse, positive)
                    digits_out[count] = digits
                    meta_out[count] = meta
                    count += 1
        elif kind == U_VN:
            n = wp.int64(2)  # 'vn'
            count = _store_row(digits_out, meta_out, count, n64, n32, a, inverse, positive)
        else:
            n = wp.int64(2)  # 'vt'
            count = _store_row(digits_out, meta_out, count, t64, t32, a, inverse, positive)
        for k in range(count):
            n += wp.int64(1) + num.number_length(meta_out[k], digits_out[k])
        n += eol_length
    unit_numbers[u] = count
    unit_length[u] = n


@wp.func
def _put_eol(out: wp.array(dtype=wp.uint8), at: wp.int64, eol_length: wp.int64) -> wp.int64:
    if eol_length == wp.int64(2):
        at = _put(out, at, 13)
    return _put(out, at, 10)


@wp.func
def _put_comment(out: wp.array(dtype=wp.uint8), at: wp.int64, comment_text: wp.array(dtype=wp.uint8),
                 comments: wp.array2d(dtype=wp.int64), element: wp.int64) -> wp.int64:
    if comments.shape[0] == 0:
        return at
    r = _comment_of(comments, element)
    if r < wp.int64(0):
        return at
    at = _put(out, at, 32)
    return _copy(out, at, comment_text, comments[r, 1], comments[r, 2])


@wp.kernel
def emit_units(
    # inputs
    unit_type: wp.array(dtype=wp.int32),
    unit_a: wp.array(dtype=wp.int64),
    unit_b: wp.array(dtype=wp.int64),
    unit_offset: wp.array(dtype=wp.int64),
    text: wp.array(dtype=wp.uint8),
    text_end: wp.int64,
    aux: wp.array(dtype=wp.uint8),
    comment_text: wp.array(dtype=wp.uint8),
    missing_eol: wp.int32,
    eol_length: wp.int64,
    unit_digits: wp.array2d(dtype=wp.uint64),
    unit_meta: wp.array2d(dtype=wp.int32),
    unit_numbers: wp.array(dtype=wp.int32),
    face_offsets: wp.array(dtype=wp.int64),
    corner_v: wp.array(dtype=wp.int32),
    corner_vt: wp.array(dtype=wp.int32),
    corner_vn: wp.array(dtype=wp.int32),
    vn_from_v: wp.int32,
    v_comments: wp.array2d(dtype=wp.int64),
    f_comments: wp.array2d(dtype=wp.int64),
    row_offset: int,
    # outputs
    out: wp.array(dtype=wp.uint8),
):
    u = wp.tid() + row_offset
    kind = unit_type[u]
    a = unit_a[u]
    b = unit_b[u]
    at = unit_offset[u]
    if kind == U_COPY:
        at = _copy(out, at, text, a, b)
        if b == text_end and missing_eol != 0:
            if _dangling_continuation(text, b) != wp.int64(0):
                at = _put(out, at, 32)
            at = _put_eol(out, at, eol_length)
    elif kind == U_AUX:
        at = _copy(out, at, aux, a, b)
    elif kind == U_F:
        at = _write_face(out, at, face_offsets, corner_v, corner_vt, corner_vn, a, vn_from_v)
        at = _put_comment(out, at, comment_text, f_comments, a)
        at = _put_eol(out, at, eol_length)
    else:
        at = _put(out, at, 118)
        if kind == U_VN:
            at = _put(out, at, 110)
        elif kind == U_VT:
            at = _put(out, at, 116)
        for k in range(unit_numbers[u]):
            at = _put(out, at, 32)
            at = num.write_number(out, at, unit_meta[u, k], unit_digits[u, k])
        if kind == U_V:
            at = _put_comment(out, at, comment_text, v_comments, a)
        at = _put_eol(out, at, eol_length)


# --------------------------------------------------------------------------- rows of numbers (the OFF writer)
#
# :mod:`perlin_warp.cli.off_write`: vertex rows ``x y z [c ...]`` (floats as their shortest decimals, then
# integer or float colours) and face rows ``k i0 ... [c ...]`` (integers), each a line; measured, then
# written at offsets the host sums, as the OBJ lines are.


@wp.func
def _ints_length(whole: wp.array2d(dtype=wp.int64), r: int) -> wp.int64:
    """Characters of row ``r`` of ``whole`` (integers >= 0), each with a blank before it."""
    n = wp.int64(0)
    for c in range(whole.shape[1]):
        n += wp.int64(1) + _digits(whole[r, c])
    return n


@wp.func
def _put_ints(out: wp.array(dtype=wp.uint8), at: wp.int64, whole: wp.array2d(dtype=wp.int64), r: int) -> wp.int64:
    """Row ``r`` of ``whole``, each number with a blank before it; returns the end."""
    for c in range(whole.shape[1]):
        at = _put(out, at, 32)
        at = num.write_int(out, at, whole[r, c])
    return at


@wp.kernel
def measure_number_rows(
    # inputs
    bits: wp.array2d(dtype=wp.uint64),
    whole: wp.array2d(dtype=wp.int64),
    inverse: wp.array2d(dtype=wp.uint64),
    positive: wp.array2d(dtype=wp.uint64),
    row_offset: int,
    # outputs
    digits_out: wp.array2d(dtype=wp.uint64),
    meta_out: wp.array2d(dtype=wp.int32),
    length_out: wp.array(dtype=wp.int64),
):
    """Row ``r``: the float64 ``bits[r]`` as shortest decimals, then the integers ``whole[r]``, blank-separated.

    At least one float per row (``bits.shape[1] >= 1``: an OFF's vertex rows).
    """
    r = wp.tid() + row_offset
    n = wp.int64(0)
    for k in range(bits.shape[1]):
        meta, digits = num.shortest64(bits[r, k], inverse, positive)
        digits_out[r, k] = digits
        meta_out[r, k] = meta
        n += wp.int64(1) + num.number_length(meta, digits)
    length_out[r] = n + _ints_length(whole, r)  # (the first number's blank stands for the line end)


@wp.kernel
def emit_number_rows(
    # inputs
    offsets: wp.array(dtype=wp.int64),
    digits_in: wp.array2d(dtype=wp.uint64),
    meta_in: wp.array2d(dtype=wp.int32),
    whole: wp.array2d(dtype=wp.int64),
    row_offset: int,
    # outputs
    out: wp.array(dtype=wp.uint8),
):
    r = wp.tid() + row_offset
    at = offsets[r]
    for k in range(digits_in.shape[1]):
        if k > 0:
            at = _put(out, at, 32)
        at = num.write_number(out, at, meta_in[r, k], digits_in[r, k])
    at = _put_ints(out, at, whole, r)
    _put(out, at, 10)


@wp.kernel
def measure_index_rows(
    # inputs
    row_start: wp.array(dtype=wp.int64),
    items: wp.array(dtype=wp.int64),
    whole: wp.array2d(dtype=wp.int64),
    row_offset: int,
    # outputs
    length_out: wp.array(dtype=wp.int64),
):
    """Row ``r``: its item count, its items ``items[row_start[r]:row_start[r + 1]]``, then ``whole[r]`` (integers >= 0)."""
    r = wp.tid() + row_offset
    a = row_start[r]
    b = row_start[r + 1]
    n = _digits(b - a) + wp.int64(1)  # (the count, and the line end)
    k = a
    while k < b:
        n += wp.int64(1) + _digits(items[k])
        k += wp.int64(1)
    length_out[r] = n + _ints_length(whole, r)


@wp.kernel
def emit_index_rows(
    # inputs
    offsets: wp.array(dtype=wp.int64),
    row_start: wp.array(dtype=wp.int64),
    items: wp.array(dtype=wp.int64),
    whole: wp.array2d(dtype=wp.int64),
    row_offset: int,
    # outputs
    out: wp.array(dtype=wp.uint8),
):
    r = wp.tid() + row_offset
    a = row_start[r]
    b = row_start[r + 1]
    at = num.write_int(out, offsets[r], b - a)
    k = a
    while k < b:
        at = _put(out, at, 32)
        at = num.write_int(out, at, items[k])
        k += wp.int64(1)
    at = _put_ints(out, at, whole, r)
    _put(out, at, 10)
