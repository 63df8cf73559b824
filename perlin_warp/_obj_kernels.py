"""Warp CPU kernels of the OBJ reader (a kernel module of their own, compiled on the first OBJ read).

Reading works on *pieces*: byte ranges of about 64 KiB that start at a line
start and end after a line end (found on the host). One thread reads one
piece, line by line, in two passes:

1. :func:`count_pieces` counts what the piece holds (``v`` / ``vt`` / ``vn``
   lines, faces, face corners, runs of lines of one kind, trailing comments,
   '/' in faces) and the most numbers on a ``v`` / ``vt`` line, so that the
   host can size every output exactly and give each piece its first output
   row (prefix sums). Per piece rather than per line: no array of line
   offsets is ever made (it would be a quarter of the file's size).
2. :func:`parse_pieces` parses the numbers and indices into those rows,
   resolves relative indices, checks every index against the final counts,
   and records runs and comments. The first problem of a piece stops it and
   is reported as ``(code, line start, a, b, what, n)`` (see ``ERR_*``).

A "line" is a logical line: ``\\`` before a line end continues it. Blanks are
space, tab, CR, VT, FF and continuations; a UTF-8 BOM is skipped before a
keyword. ``#`` ends the data of a statement (a trailing comment).

The writer's kernels are :mod:`perlin_warp._obj_write_kernels`.

The kernels check every array index against the array's extent (the release
build does no bounds checks), so a malformed file cannot make them read or
write out of bounds. Warp indexes arrays with 32-bit integers, so each launch
gets a window of at most 2 GiB of the file and positions relative to it.
"""

from __future__ import annotations

import warp as wp

from . import _obj_numbers as num
from ._launch import configure_kernel_module

configure_kernel_module(__name__)

# Line kinds (also the run kinds of a read file).
RAW = wp.constant(0)
V = wp.constant(1)
VT = wp.constant(2)
VN = wp.constant(3)
F = wp.constant(4)
MTLLIB = wp.constant(5)
ELEMENT = wp.constant(6)  # l / p: refer to vertices by index

# Columns of the per-piece counts.
C_V = wp.constant(0)
C_VT = wp.constant(1)
C_VN = wp.constant(2)
C_F = wp.constant(3)
C_CORNERS = wp.constant(4)
C_RUNS = wp.constant(5)
C_VCOM = wp.constant(6)
C_FCOM = wp.constant(7)
C_VMAX = wp.constant(8)
C_VTMAX = wp.constant(9)
C_SLASHES = wp.constant(10)  # '/' in f lines: none means no corner has a vt or vn
N_COUNTS = 11
N_BASES = 8  # the columns that are prefix-summed into first rows

# Per-piece result of the parse pass: error record, then fallback count.
ERR_NONE = wp.constant(0)
ERR_NONNUMERIC = wp.constant(1)  # what = line kind
ERR_COUNT = wp.constant(2)  # what = line kind, n = numbers on the line
ERR_FEW_CORNERS = wp.constant(3)  # n = corners
ERR_MALFORMED = wp.constant(4)  # [a, b) = the corner's text
ERR_NONINTEGER = wp.constant(5)  # [a, b) = the corner's text
ERR_MIXED = wp.constant(6)
ERR_INDEX_ZERO = wp.constant(7)  # what = 0 v / 1 vt / 2 vn, n = elements defined
ERR_RANGE = wp.constant(8)  # [a, b) = the index's text, what, n = defined (before the line for relative indices)
ERR_RELATIVE_RANGE = wp.constant(9)  # as ERR_RANGE, n = defined before the line
ERR_INTERNAL = wp.constant(10)  # pass 2 disagrees with pass 1 (cannot happen; guards the writes)
OUT_FALLBACK = wp.constant(6)  # column of piece_out with the count of tokens left to the host
N_OUT = 7

# Fallback records: (target, row, column, token start, token end).
T_VERTEX = wp.constant(0)
T_EXTRA = wp.constant(1)
T_TEXCOORD = wp.constant(2)
T_NORMAL = wp.constant(3)

_SAT = wp.constant(wp.int64(1 << 62))  # indices saturate here (far past any count)
_SAT_10 = wp.constant(wp.int64((1 << 62) // 10))


# --------------------------------------------------------------------------- reading: bytes and lines


@wp.func
def _at(text: wp.array(dtype=wp.uint8), i: wp.int64) -> wp.int32:
    return wp.int32(text[i])


@wp.func
def _blank(text: wp.array(dtype=wp.uint8), i: wp.int64, hi: wp.int64) -> wp.int64:
    """Length of the blank at ``i < hi`` (space, tab, CR, VT, FF: 1; ``\\`` + LF: 2; ``\\`` + CR LF: 3), else 0."""
    c = _at(text, i)
    if c == 32 or c == 9 or c == 13 or c == 11 or c == 12:
        return wp.int64(1)
    if c == 92:
        if i + wp.int64(1) < hi:
            if _at(text, i + wp.int64(1)) == 10:
                return wp.int64(2)
            if i + wp.int64(2) < hi and _at(text, i + wp.int64(1)) == 13 and _at(text, i + wp.int64(2)) == 10:
                return wp.int64(3)
    return wp.int64(0)


@wp.func
def _skip_blanks(text: wp.array(dtype=wp.uint8), i: wp.int64, hi: wp.int64) -> wp.int64:
    while i < hi:
        b = _blank(text, i, hi)
        if b == wp.int64(0):
            break
        i += b
    return i


@wp.func
def _skip_leading(text: wp.array(dtype=wp.uint8), i: wp.int64, hi: wp.int64) -> wp.int64:
    """Past the blanks and UTF-8 byte-order marks before a keyword."""
    while i < hi:
        b = _blank(text, i, hi)
        if b > wp.int64(0):
            i += b
        elif (i + wp.int64(2) < hi and _at(text, i) == 0xEF and _at(text, i + wp.int64(1)) == 0xBB
              and _at(text, i + wp.int64(2)) == 0xBF):
            i += wp.int64(3)
        else:
            break
    return i


@wp.func
def _word_ends(text: wp.array(dtype=wp.uint8), i: wp.int64, hi: wp.int64) -> bool:
    if i >= hi:
        return True
    if _at(text, i) == 10:
        return True
    return _blank(text, i, hi) > wp.int64(0)


@wp.func
def _keyword(text: wp.array(dtype=wp.uint8), j: wp.int64, hi: wp.int64):
    """``(kind, end of the keyword)`` of the statement starting at ``j``."""
    if j >= hi:
        return RAW, j
    c = _at(text, j)
    j1 = j + wp.int64(1)
    if c == 118:  # v
        if _word_ends(text, j1, hi):
            return V, j1
        c1 = _at(text, j1)
        if c1 == 116 and _word_ends(text, j1 + wp.int64(1), hi):  # vt
            return VT, j1 + wp.int64(1)
        if c1 == 110 and _word_ends(text, j1 + wp.int64(1), hi):  # vn
            return VN, j1 + wp.int64(1)
        return RAW, j
    if c == 102 and _word_ends(text, j1, hi):  # f
        return F, j1
    if (c == 108 or c == 112) and _word_ends(text, j1, hi):  # l, p
        return ELEMENT, j1
    if c == 109 and j + wp.int64(6) <= hi:  # mtllib
        if (_at(text, j1) == 116 and _at(text, j + wp.int64(2)) == 108 and _at(text, j + wp.int64(3)) == 108
                and _at(text, j + wp.int64(4)) == 105 and _at(text, j + wp.int64(5)) == 98
                and _word_ends(text, j + wp.int64(6), hi)):
            return MTLLIB, j + wp.int64(6)
    return RAW, j


@wp.func
def _line_end(text: wp.array(dtype=wp.uint8), i: wp.int64, hi: wp.int64) -> wp.int64:
    """Index of the LF that ends the logical line containing ``i`` (``hi`` if none): continuations skipped."""
    while i < hi:
        c = _at(text, i)
        if c == 10:
            return i
        if c == 92:
            b = _blank(text, i, hi)
            if b > wp.int64(0):
                i += b
                continue
        i += wp.int64(1)
    return hi


@wp.func
def _scan_statement(text: wp.array(dtype=wp.uint8), j: wp.int64, hi: wp.int64):
    """``(line end, tokens before any '#', position of '#' or -1, '/' before any '#')`` for the data from ``j``."""
    tokens = wp.int64(0)
    slashes = wp.int64(0)
    in_token = bool(False)
    while j < hi:
        c = _at(text, j)
        if c > 35 and c != 92:  # most bytes: inside a token
            if not in_token:
                tokens += wp.int64(1)
                in_token = True
            if c == 47:
                slashes += wp.int64(1)
            j += wp.int64(1)
        elif c == 32 or c == 9 or c == 13 or c == 11 or c == 12:
            in_token = False
            j += wp.int64(1)
        elif c == 10:
            return j, tokens, wp.int64(-1), slashes
        elif c == 35:  # '#'
            return _line_end(text, j, hi), tokens, j, slashes
        else:
            b = _blank(text, j, hi)
            if b > wp.int64(0):
                in_token = False
                j += b
            else:
                if not in_token:
                    tokens += wp.int64(1)
                    in_token = True
                j += wp.int64(1)
    return hi, tokens, wp.int64(-1), slashes


@wp.func
def _ends_token(text: wp.array(dtype=wp.uint8), i: wp.int64, hi: wp.int64) -> bool:
    """Whether a token ends before ``i``: the end, a line end, '#' or a blank."""
    if i >= hi:
        return True
    c = _at(text, i)
    if c > 35 and c != 92:
        return False
    if c == 10 or c == 35:
        return True
    return _blank(text, i, hi) > wp.int64(0)


@wp.func
def _token_end(text: wp.array(dtype=wp.uint8), a: wp.int64, hi: wp.int64) -> wp.int64:
    b = a
    while not _ends_token(text, b, hi):
        b += wp.int64(1)
    return b


@wp.func
def _comment_end(text: wp.array(dtype=wp.uint8), hash_at: wp.int64, end: wp.int64) -> wp.int64:
    """End of a trailing comment: the line end, without the CR of a CR LF."""
    if end > hash_at + wp.int64(1) and _at(text, end - wp.int64(1)) == 13:
        return end - wp.int64(1)
    return end


# --------------------------------------------------------------------------- reading: tokens


@wp.func
def _lower(c: wp.int32) -> wp.int32:
    if c >= 65 and c <= 90:
        return c + 32
    return c


@wp.func
def _special_word(text: wp.array(dtype=wp.uint8), i: wp.int64, b: wp.int64) -> bool:
    """Whether ``text[i:b]`` is ``nan``, ``inf`` or ``infinity`` (any case)."""
    n = b - i
    if n == wp.int64(3):
        c0 = _lower(_at(text, i))
        c1 = _lower(_at(text, i + wp.int64(1)))
        c2 = _lower(_at(text, i + wp.int64(2)))
        if c0 == 110 and c1 == 97 and c2 == 110:
            return True
        return c0 == 105 and c1 == 110 and c2 == 102
    if n == wp.int64(8):
        word = wp.vector(105, 110, 102, 105, 110, 105, 116, 121, dtype=wp.int32)  # infinity
        same = bool(True)
        for k in range(8):
            if _lower(_at(text, i + wp.int64(k))) != word[k]:
                same = False
        return same
    return False


@wp.func
def _parse_number(
    text: wp.array(dtype=wp.uint8),
    a: wp.int64,
    hi: wp.int64,
    exact_pow10: wp.array(dtype=wp.float64),
    pow10: wp.array2d(dtype=wp.uint64),
    pow2: wp.array(dtype=wp.float64),
):
    """``(status, value, end)`` of the token starting at ``a``: status 0 parsed exactly, 1 valid but left to
    the host, 2 not a number; ``end`` is where the token ends.

    Accepted: ``[+-]? (digits [. digits?] | . digits) ([eE] [+-]? digits)?``,
    and ``nan`` / ``inf`` / ``infinity`` in any case (status 1).
    """
    i = a
    negative = wp.int32(0)
    c = _at(text, i)
    if c == 43 or c == 45:
        if c == 45:
            negative = wp.int32(1)
        i += wp.int64(1)
    if i < hi:
        c = _lower(_at(text, i))
        if c == 110 or c == 105:
            b = _token_end(text, i, hi)
            if _special_word(text, i, b):
                return wp.int32(1), wp.float64(0.0), b
            return wp.int32(2), wp.float64(0.0), b
    w = wp.uint64(0)
    nd = wp.int32(0)
    scale = wp.int64(0)
    truncated = wp.int32(0)
    digits = wp.int32(0)
    while i < hi:
        c = _at(text, i)
        if c < 48 or c > 57:
            break
        d = wp.uint64(c - 48)
        digits = 1
        if nd < 19:
            if w != wp.uint64(0) or d != wp.uint64(0):
                w = w * wp.uint64(10) + d
                nd += 1
        else:
            scale += wp.int64(1)
            if d != wp.uint64(0):
                truncated = 1
        i += wp.int64(1)
    if i < hi and _at(text, i) == 46:  # '.'
        i += wp.int64(1)
        while i < hi:
            c = _at(text, i)
            if c < 48 or c > 57:
                break
            d = wp.uint64(c - 48)
            digits = 1
            if w == wp.uint64(0) and d == wp.uint64(0):
                scale -= wp.int64(1)
            elif nd < 19:
                w = w * wp.uint64(10) + d
                nd += 1
                scale -= wp.int64(1)
            elif d != wp.uint64(0):
                truncated = 1
            i += wp.int64(1)
    if digits == 0:
        return wp.int32(2), wp.float64(0.0), _token_end(text, i, hi)
    if i < hi and (_at(text, i) == 101 or _at(text, i) == 69):  # e E
        i += wp.int64(1)
        exp_negative = bool(False)
        if i < hi and (_at(text, i) == 43 or _at(text, i) == 45):
            exp_negative = _at(text, i) == 45
            i += wp.int64(1)
        exponent = wp.int64(0)
        exp_digits = wp.int32(0)
        while i < hi:
            c = _at(text, i)
            if c < 48 or c > 57:
                break
            if exponent < wp.int64(100000000):
                exponent = exponent * wp.int64(10) + wp.int64(c - 48)
            exp_digits = 1
            i += wp.int64(1)
        if exp_digits == 0:
            return wp.int32(2), wp.float64(0.0), _token_end(text, i, hi)
        if exp_negative:
            scale -= exponent
        else:
            scale += exponent
    if not _ends_token(text, i, hi):
        return wp.int32(2), wp.float64(0.0), _token_end(text, i, hi)
    if scale < wp.int64(-100000000):
        scale = wp.int64(-100000000)
    if scale > wp.int64(100000000):
        scale = wp.int64(100000000)
    ok, value = num.decimal_to_double(w, wp.int32(scale), negative, truncated, exact_pow10, pow10, pow2)
    if ok == 0:
        return wp.int32(1), wp.float64(0.0), i
    return wp.int32(0), value, i


@wp.func
def _parse_corner(text: wp.array(dtype=wp.uint8), a: wp.int64, hi: wp.int64):
    """One face corner from ``a``: ``(status, (v, vt, vn) as written, field lengths, parts, end)``.

    ``parts`` = 1 + the number of '/'; status 0, ``ERR_MALFORMED`` (not ``v``,
    ``v/vt``, ``v//vn`` or ``v/vt/vn``) or ``ERR_NONINTEGER`` (a field that is
    not ``[+-]? digits``). Values saturate at +-2**62; absent ones are 0.
    """
    values = wp.vector(wp.int64(0), wp.int64(0), wp.int64(0))
    lengths = wp.vector(wp.int64(0), wp.int64(0), wp.int64(0))
    part = wp.int32(0)
    negative = bool(False)
    digits = wp.int32(0)
    length = wp.int64(0)
    bad = bool(False)
    value = wp.int64(0)
    i = a
    while True:
        # One load per byte; a field closes at '/' or where the token ends.
        close = bool(False)
        stop = bool(False)
        if i >= hi:
            stop = True
        else:
            c = _at(text, i)
            if c >= 48 and c <= 57:
                if value <= _SAT_10:
                    value = value * wp.int64(10) + wp.int64(c - 48)
                digits += 1
                length += wp.int64(1)
            elif c == 47:  # '/'
                close = True
            elif c > 35 and c != 92:
                if (c == 43 or c == 45) and length == wp.int64(0):
                    negative = c == 45
                else:
                    bad = True
                length += wp.int64(1)
            elif c == 10 or c == 35 or _blank(text, i, hi) > wp.int64(0):
                stop = True
            else:  # another byte in the token ('!', '"', a control character, a lone '\')
                bad = True
                length += wp.int64(1)
        if close or stop:
            if part < 3:
                if length > wp.int64(0) and digits == 0:
                    bad = True
                if value > _SAT:
                    value = _SAT
                if negative:
                    value = -value
                values[part] = value
                lengths[part] = length
            part += 1
            value = wp.int64(0)
            digits = 0
            length = wp.int64(0)
            negative = False
            if stop:
                break
        i += wp.int64(1)
    status = wp.int32(0)
    if part > 3 or lengths[0] == wp.int64(0) or (part == 2 and lengths[1] == wp.int64(0)) or (
            part == 3 and lengths[2] == wp.int64(0)):
        status = ERR_MALFORMED
    elif bad:
        status = ERR_NONINTEGER
    return status, values, lengths, part, i


# --------------------------------------------------------------------------- reading: the two passes


@wp.kernel
def count_pieces(
    # inputs
    text: wp.array(dtype=wp.uint8),
    piece_lo: wp.array(dtype=wp.int64),
    piece_hi: wp.array(dtype=wp.int64),
    # outputs
    counts: wp.array2d(dtype=wp.int64),
):
    t = wp.tid()
    i = piece_lo[t]
    hi = piece_hi[t]
    n_v = wp.int64(0)
    n_vt = wp.int64(0)
    n_vn = wp.int64(0)
    n_f = wp.int64(0)
    n_corners = wp.int64(0)
    n_runs = wp.int64(0)
    n_vcom = wp.int64(0)
    n_fcom = wp.int64(0)
    v_max = wp.int64(0)
    vt_max = wp.int64(0)
    n_slashes = wp.int64(0)
    previous = wp.int32(-1)
    while i < hi:
        j = _skip_leading(text, i, hi)
        kind, j = _keyword(text, j, hi)
        end = hi
        if kind == V or kind == VT or kind == VN or kind == F:
            end, tokens, hash_at, slashes = _scan_statement(text, j, hi)
            if kind == V:
                n_v += wp.int64(1)
                v_max = wp.max(v_max, tokens)
                if hash_at >= wp.int64(0):
                    n_vcom += wp.int64(1)
            elif kind == VT:
                n_vt += wp.int64(1)
                vt_max = wp.max(vt_max, tokens)
            elif kind == VN:
                n_vn += wp.int64(1)
            else:
                n_f += wp.int64(1)
                n_corners += tokens
                n_slashes += slashes
                if hash_at >= wp.int64(0):
                    n_fcom += wp.int64(1)
        else:
            end = _line_end(text, j, hi)
        if kind != previous:
            n_runs += wp.int64(1)
            previous = kind
        i = end + wp.int64(1)
    counts[t, C_V] = n_v
    counts[t, C_VT] = n_vt
    counts[t, C_VN] = n_vn
    counts[t, C_F] = n_f
    counts[t, C_CORNERS] = n_corners
    counts[t, C_RUNS] = n_runs
    counts[t, C_VCOM] = n_vcom
    counts[t, C_FCOM] = n_fcom
    counts[t, C_VMAX] = v_max
    counts[t, C_VTMAX] = vt_max
    counts[t, C_SLASHES] = n_slashes


@wp.func
def _fail(out: wp.array2d(dtype=wp.int64), t: wp.int32, code: int, line: wp.int64, a: wp.int64, b: wp.int64,
          what: wp.int64, n: wp.int64):
    out[t, 0] = wp.int64(code)
    out[t, 1] = line
    out[t, 2] = a
    out[t, 3] = b
    out[t, 4] = what
    out[t, 5] = n


@wp.kernel
def parse_pieces(
    # inputs
    text: wp.array(dtype=wp.uint8),
    offset: wp.int64,
    piece_lo: wp.array(dtype=wp.int64),
    piece_hi: wp.array(dtype=wp.int64),
    base: wp.array2d(dtype=wp.int64),
    fallback_base: wp.array(dtype=wp.int64),
    n_v_total: wp.int64,
    n_vt_total: wp.int64,
    n_vn_total: wp.int64,
    exact_pow10: wp.array(dtype=wp.float64),
    pow10: wp.array2d(dtype=wp.uint64),
    pow2: wp.array(dtype=wp.float64),
    # outputs
    vertices: wp.array2d(dtype=wp.float64),
    extras: wp.array2d(dtype=wp.float64),
    texcoords: wp.array2d(dtype=wp.float64),
    normals: wp.array2d(dtype=wp.float64),
    corner_v: wp.array(dtype=wp.int32),
    corner_vt: wp.array(dtype=wp.int32),
    corner_vn: wp.array(dtype=wp.int32),
    face_end: wp.array(dtype=wp.int64),
    run_kind: wp.array(dtype=wp.int8),
    run_lo: wp.array(dtype=wp.int64),
    run_first: wp.array(dtype=wp.int64),
    v_comments: wp.array2d(dtype=wp.int64),
    f_comments: wp.array2d(dtype=wp.int64),
    fallback: wp.array2d(dtype=wp.int64),
    piece_out: wp.array2d(dtype=wp.int64),
):
    # Positions in ``text`` are relative to ``offset`` (text is one launch group of the file); every
    # position recorded (runs, comments, fallback tokens, errors) is absolute.
    t = wp.tid()
    i = piece_lo[t]
    hi = piece_hi[t]
    pos_v = base[t, C_V]
    pos_vt = base[t, C_VT]
    pos_vn = base[t, C_VN]
    pos_f = base[t, C_F]
    pos_c = base[t, C_CORNERS]
    pos_run = base[t, C_RUNS]
    pos_vcom = base[t, C_VCOM]
    pos_fcom = base[t, C_FCOM]
    n_fallback = wp.int64(0)
    record = fallback.shape[0] > 0
    fb_at = fallback_base[t]
    n_extra = wp.int64(extras.shape[1])
    n_tex = wp.int64(texcoords.shape[1])
    failed = bool(False)
    previous = wp.int32(-1)
    _fail(piece_out, t, ERR_NONE, wp.int64(0), wp.int64(0), wp.int64(0), wp.int64(0), wp.int64(0))
    while i < hi and not failed:
        line = i
        j = _skip_leading(text, i, hi)
        kind, j = _keyword(text, j, hi)
        first = wp.int64(0)
        end = hi
        if kind == V or kind == VT or kind == VN:
            row = pos_v
            cap = vertices.shape[0]
            lo_count = wp.int64(3)
            hi_count = wp.int64(7)
            if kind == VT:
                row = pos_vt
                cap = texcoords.shape[0]
                lo_count = wp.int64(1)
                hi_count = wp.int64(3)
            elif kind == VN:
                row = pos_vn
                cap = normals.shape[0]
                hi_count = wp.int64(3)
            first = row
            if row >= wp.int64(cap):
                _fail(piece_out, t, ERR_INTERNAL, offset + line, wp.int64(0), wp.int64(0), wp.int64(0), wp.int64(0))
                failed = True
                break
            n = wp.int64(0)
            k = j
            hash_at = wp.int64(-1)
            while True:
                k = _skip_blanks(text, k, hi)
                if k >= hi:
                    break
                c = _at(text, k)
                if c == 10:
                    break
                if c == 35:
                    hash_at = k
                    break
                status, value, b = _parse_number(text, k, hi, exact_pow10, pow10, pow2)
                if status == 2:
                    _fail(piece_out, t, ERR_NONNUMERIC, offset + line, offset + k, offset + b, wp.int64(kind), wp.int64(0))
                    failed = True
                    break
                # where this number goes: (target, column), or nowhere past the last column
                target = T_VERTEX
                col = n
                width = wp.int64(3)
                if kind == V:
                    if n >= wp.int64(3):
                        target = T_EXTRA
                        col = n - wp.int64(3)
                        width = n_extra
                elif kind == VT:
                    target = T_TEXCOORD
                    width = n_tex
                else:
                    target = T_NORMAL
                if col < width:
                    if target == T_VERTEX:
                        vertices[row, col] = value
                    elif target == T_EXTRA:
                        extras[row, col] = value
                    elif target == T_TEXCOORD:
                        texcoords[row, col] = value
                    else:
                        normals[row, col] = value
                    if status == 1:
                        at = fb_at + n_fallback
                        if record and at < wp.int64(fallback.shape[0]):
                            fallback[at, 0] = wp.int64(target)
                            fallback[at, 1] = row
                            fallback[at, 2] = col
                            fallback[at, 3] = offset + k
                            fallback[at, 4] = offset + b
                        n_fallback += wp.int64(1)
                n += wp.int64(1)
                k = b
            if failed:
                break
            if n < lo_count or n > hi_count:
                _fail(piece_out, t, ERR_COUNT, offset + line, wp.int64(0), wp.int64(0), wp.int64(kind), n)
                failed = True
                break
            # pad: missing extras are NaN (the line had fewer numbers), missing texture coordinates 0
            if kind == V:
                e = n - wp.int64(3)
                while e < n_extra:
                    extras[row, e] = wp.float64(wp.nan)
                    e += wp.int64(1)
            elif kind == VT:
                e = n
                while e < n_tex:
                    texcoords[row, e] = wp.float64(0.0)
                    e += wp.int64(1)
            end = k
            if hash_at >= wp.int64(0):
                end = _line_end(text, hash_at, hi)
                if kind == V:
                    if pos_vcom < wp.int64(v_comments.shape[0]):
                        v_comments[pos_vcom, 0] = row
                        v_comments[pos_vcom, 1] = offset + hash_at
                        v_comments[pos_vcom, 2] = offset + _comment_end(text, hash_at, end)
                    pos_vcom += wp.int64(1)
            if kind == V:
                pos_v += wp.int64(1)
            elif kind == VT:
                pos_vt += wp.int64(1)
            else:
                pos_vn += wp.int64(1)
        elif kind == F:
            first = pos_f
            if pos_f >= wp.int64(face_end.shape[0]):
                _fail(piece_out, t, ERR_INTERNAL, offset + line, wp.int64(0), wp.int64(0), wp.int64(0), wp.int64(0))
                failed = True
                break
            n = wp.int64(0)
            k = j
            hash_at = wp.int64(-1)
            # the first problem of each class; reported: corner count, then syntax, then form, then range
            syntax = wp.int32(ERR_NONE)
            syntax_a = wp.int64(0)
            syntax_b = wp.int64(0)
            form = wp.int32(-1)
            mixed = bool(False)
            bad = wp.int32(ERR_NONE)
            bad_a = wp.int64(0)
            bad_b = wp.int64(0)
            bad_what = wp.int64(0)
            bad_n = wp.int64(0)
            while True:
                k = _skip_blanks(text, k, hi)
                if k >= hi:
                    break
                c = _at(text, k)
                if c == 10:
                    break
                if c == 35:
                    hash_at = k
                    break
                status, raw, lengths, parts, b = _parse_corner(text, k, hi)
                if syntax == ERR_NONE and status != 0:
                    syntax = status
                    syntax_a = k
                    syntax_b = b
                if syntax == ERR_NONE:
                    has_vt = parts >= 2 and lengths[1] > wp.int64(0)
                    has_vn = parts == 3
                    this_form = wp.int32(0)
                    if has_vt:
                        this_form += 1
                    if has_vn:
                        this_form += 2
                    if form < 0:
                        form = this_form
                    elif form != this_form:
                        mixed = True
                    # resolve: one-based, negative = relative to the elements defined so far
                    resolved = wp.vector(wp.int64(-1), wp.int64(-1), wp.int64(-1))
                    field_lo = k
                    for what in range(3):
                        field_hi = field_lo + lengths[what]
                        present = what == 0 or (what == 1 and has_vt) or (what == 2 and has_vn)
                        defined = pos_v
                        total = n_v_total
                        if what == 1:
                            defined = pos_vt
                            total = n_vt_total
                        elif what == 2:
                            defined = pos_vn
                            total = n_vn_total
                        if present:
                            r = raw[what]
                            index = wp.int64(-1)
                            if r > wp.int64(0):
                                index = r - wp.int64(1)
                                if index >= total and bad == ERR_NONE:
                                    bad = ERR_RANGE
                                    bad_a = field_lo
                                    bad_b = field_hi
                                    bad_what = wp.int64(what)
                                    bad_n = total
                            elif r == wp.int64(0):
                                if bad == ERR_NONE:
                                    bad = ERR_INDEX_ZERO
                                    bad_what = wp.int64(what)
                                    bad_n = total
                            else:
                                index = defined + r
                                if index < wp.int64(0) and bad == ERR_NONE:
                                    bad = ERR_RELATIVE_RANGE
                                    bad_a = field_lo
                                    bad_b = field_hi
                                    bad_what = wp.int64(what)
                                    bad_n = defined
                            resolved[what] = index
                        field_lo = field_hi + wp.int64(1)
                    # (the vt / vn columns are empty when pass 1 saw no '/' in any face)
                    at = pos_c + n
                    if at < wp.int64(corner_v.shape[0]):
                        corner_v[at] = wp.int32(resolved[0])
                        if at < wp.int64(corner_vt.shape[0]):
                            corner_vt[at] = wp.int32(resolved[1])
                            corner_vn[at] = wp.int32(resolved[2])
                        elif (has_vt or has_vn) and bad == ERR_NONE:
                            bad = ERR_INTERNAL
                    elif bad == ERR_NONE:
                        bad = ERR_INTERNAL
                n += wp.int64(1)
                k = b
            if n < wp.int64(3):
                _fail(piece_out, t, ERR_FEW_CORNERS, offset + line, wp.int64(0), wp.int64(0), wp.int64(0), n)
                failed = True
            elif syntax != ERR_NONE:
                _fail(piece_out, t, syntax, offset + line, offset + syntax_a, offset + syntax_b, wp.int64(0), wp.int64(0))
                failed = True
            elif mixed:
                _fail(piece_out, t, ERR_MIXED, offset + line, wp.int64(0), wp.int64(0), wp.int64(0), wp.int64(0))
                failed = True
            elif bad != ERR_NONE:
                _fail(piece_out, t, bad, offset + line, offset + bad_a, offset + bad_b, bad_what, bad_n)
                failed = True
            if failed:
                break
            pos_c += n
            face_end[pos_f] = pos_c
            end = k
            if hash_at >= wp.int64(0):
                end = _line_end(text, hash_at, hi)
                if pos_fcom < wp.int64(f_comments.shape[0]):
                    f_comments[pos_fcom, 0] = pos_f
                    f_comments[pos_fcom, 1] = offset + hash_at
                    f_comments[pos_fcom, 2] = offset + _comment_end(text, hash_at, end)
                pos_fcom += wp.int64(1)
            pos_f += wp.int64(1)
        else:
            end = _line_end(text, j, hi)
        if kind != previous:
            if pos_run < wp.int64(run_kind.shape[0]):
                run_kind[pos_run] = wp.int8(kind)
                run_lo[pos_run] = offset + line
                run_first[pos_run] = first
            pos_run += wp.int64(1)
            previous = kind
        i = end + wp.int64(1)
    piece_out[t, OUT_FALLBACK] = n_fallback
