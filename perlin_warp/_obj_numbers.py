"""``@wp.func`` number conversions for the OBJ kernels: exact decimal parsing, shortest formatting.

Only integer arithmetic decides a result, so the bits are the same on any
compiler flags (``-ffp-contract=fast`` included) and any machine; the only
floating-point operations are one exact multiply or divide per parsed value.

Parsing (text -> float64)
-------------------------
A token is read as ``w * 10**q`` with ``w`` its first 19 significant digits
(an exact uint64) and then converted by the first of these that applies:

* Clinger's fast path: ``w <= 2**53`` and ``|q| <= 22``. Both ``w`` and
  ``10**|q|`` are exact doubles, so one IEEE multiply or divide is the
  correctly rounded result (W. D. Clinger, "How to read floating point
  numbers accurately", PLDI 1990).
* Eisel-Lemire: ``w`` normalised times a 128-bit truncation of ``10**q``
  (:func:`pow10_table`) gives the 54 leading bits of the product; when the
  bits below them prove the rounding unambiguous the result is exact
  (D. Lemire, "Number parsing at a gigabyte per second", 2021, as in Go's
  ``strconv`` ``eiselLemire64``). Tokens of more than 19 digits are accepted
  when ``w`` and ``w + 1`` round to the same double.
* Otherwise (an exact halfway case, a subnormal or overflowing result, more
  than 19 digits that do not settle, ``nan`` / ``inf``) the token is flagged
  and the host parses it.

Formatting (float32 / float64 -> shortest text)
-----------------------------------------------
Ryu (U. Adams, "Ryu: fast float-to-string conversion", PLDI 2018): the
rounding interval of the binary value is mapped to decimal with 128-bit
reciprocal / power-of-five multipliers (:func:`ryu_tables`), and digits are
removed while the interval allows, giving the shortest decimal that reads
back as the same value, the closest such one, ties to even digits: the digits
of Python's ``repr``. The same routine serves float32 (24-bit significands),
whose shortest text is usually much shorter than that of the float64 holding
the same value. 64x64 -> 128-bit products are built from 32-bit halves.

The text layout follows ``repr``: positional notation for decimal exponents
``-4 <= x < 16``, else ``d.ddde+XX``; integers are written without ``.0``
(``5``, not ``5.0``), negative zero as ``-0``. At most 24 characters.
"""

from __future__ import annotations

import warp as wp

_M32 = wp.constant(wp.uint64(0xFFFFFFFF))
_U0 = wp.constant(wp.uint64(0))
_U1 = wp.constant(wp.uint64(1))
_U5 = wp.constant(wp.uint64(5))
_U10 = wp.constant(wp.uint64(10))
_U100 = wp.constant(wp.uint64(100))

# Eisel-Lemire table range (decimal exponents).
POW10_MIN = -348
POW10_MAX = 347
# Ryu table sizes (as in the reference implementation).
RYU_INV_SIZE = 342
RYU_POS_SIZE = 326
_RYU_BITS = 125

# Largest characters one formatted number takes (sign, 17 digits, '.', 'e-308').
MAX_NUMBER_CHARS = 24


# --------------------------------------------------------------------------- tables (host, exact integers)


def pow10_table():
    """(696, 2) uint64 ``[lo, hi]``: ``10**e`` for ``e`` in [POW10_MIN, POW10_MAX], truncated to 128 bits.

    Each entry is the 128 leading bits of ``10**e`` (rounded down), so its top bit is set.
    """
    rows = []
    for e in range(POW10_MIN, POW10_MAX + 1):
        if e >= 0:
            v = 10**e
            shift = v.bit_length() - 128
            m = v >> shift if shift >= 0 else v << -shift
        else:
            d = 10**-e
            m = (1 << (127 + d.bit_length())) // d
        assert m.bit_length() == 128
        rows.append((m & (2**64 - 1), m >> 64))
    return rows


def ryu_tables():
    """Ryu's multipliers as ``[lo, hi]`` uint64 pairs: ``(inverse (342, 2), positive (326, 2))``.

    ``inverse[q] = floor(2**(bitlen(5**q) - 1 + 125) / 5**q) + 1`` and
    ``positive[i] = 5**i`` scaled to 125 significant bits (rounded down).
    """
    inverse, positive = [], []
    for q in range(RYU_INV_SIZE):
        p = 5**q
        v = (1 << (p.bit_length() - 1 + _RYU_BITS)) // p + 1
        inverse.append((v & (2**64 - 1), v >> 64))
    for i in range(RYU_POS_SIZE):
        p = 5**i
        shift = p.bit_length() - _RYU_BITS
        v = p >> shift if shift >= 0 else p << -shift
        positive.append((v & (2**64 - 1), v >> 64))
    return inverse, positive


def pow2_table():
    """2046 float64: entry ``E - 1`` is ``2**(E - 1075)``, the unit in the last place of biased exponent ``E``."""
    return [2.0 ** (e - 1075) for e in range(1, 2047)]


def exact_pow10_table():
    """``10**k`` for ``k`` in 0..22 as float64, all exact."""
    return [float(10**k) for k in range(23)]


# --------------------------------------------------------------------------- 64-bit helpers


@wp.func
def umul128(a: wp.uint64, b: wp.uint64):
    """The 128-bit product ``a * b`` as ``(hi, lo)``, from four 32 x 32 -> 64-bit products."""
    a_lo = a & _M32
    a_hi = a >> wp.uint64(32)
    b_lo = b & _M32
    b_hi = b >> wp.uint64(32)
    p0 = a_lo * b_lo
    p1 = a_lo * b_hi
    p2 = a_hi * b_lo
    p3 = a_hi * b_hi
    mid = (p0 >> wp.uint64(32)) + (p1 & _M32) + (p2 & _M32)
    lo = (mid << wp.uint64(32)) | (p0 & _M32)
    hi = p3 + (p1 >> wp.uint64(32)) + (p2 >> wp.uint64(32)) + (mid >> wp.uint64(32))
    return hi, lo


@wp.func
def leading_zeros(x: wp.uint64) -> wp.int32:
    """Leading zero bits of ``x != 0``."""
    n = wp.int32(0)
    if (x >> wp.uint64(32)) == _U0:
        n += 32
        x = x << wp.uint64(32)
    if (x >> wp.uint64(48)) == _U0:
        n += 16
        x = x << wp.uint64(16)
    if (x >> wp.uint64(56)) == _U0:
        n += 8
        x = x << wp.uint64(8)
    if (x >> wp.uint64(60)) == _U0:
        n += 4
        x = x << wp.uint64(4)
    if (x >> wp.uint64(62)) == _U0:
        n += 2
        x = x << wp.uint64(2)
    if (x >> wp.uint64(63)) == _U0:
        n += 1
    return n


@wp.func
def decimal_length(v: wp.uint64) -> wp.int32:
    """Number of decimal digits of ``v`` (1 for 0), by comparisons only."""
    if v < wp.uint64(100000000):
        if v < wp.uint64(10000):
            if v < wp.uint64(100):
                if v < _U10:
                    return 1
                return 2
            if v < wp.uint64(1000):
                return 3
            return 4
        if v < wp.uint64(1000000):
            if v < wp.uint64(100000):
                return 5
            return 6
        if v < wp.uint64(10000000):
            return 7
        return 8
    n = wp.int32(8)
    p = wp.uint64(100000000)
    while n < 20 and v >= p:
        # 10**20 > 2**64: the loop stops at 20 digits without overflowing p
        n += 1
        if n < 20:
            p = p * _U10
    return n


# --------------------------------------------------------------------------- parsing


@wp.func
def eisel_lemire(w: wp.uint64, q: wp.int32, table: wp.array2d(dtype=wp.uint64)):
    """``w * 10**q`` (``w != 0``, ``q`` in the table's range) as ``(ok, significand, biased exponent)``.

    ``ok`` is 0 when the 128-bit approximation cannot decide the rounding,
    or the result is subnormal, infinite or zero: the caller must then use a
    slower exact method. Otherwise the double is ``significand * 2**(E - 1075)``
    with a 53-bit ``significand`` (hidden bit included) and ``E`` in 1..2046.
    """
    clz = leading_zeros(w)
    man = w << wp.uint64(clz)
    exp2 = ((217706 * q) >> 16) + 64 + 1023 - clz
    row = q - POW10_MIN
    x_hi, x_lo = umul128(man, table[row, 1])
    ok = wp.int32(1)
    if (x_hi & wp.uint64(0x1FF)) == wp.uint64(0x1FF) and x_lo + man < man:
        y_hi, y_lo = umul128(man, table[row, 0])
        merged_hi = x_hi
        merged_lo = x_lo + y_hi
        if merged_lo < x_lo:
            merged_hi += _U1
        if (merged_hi & wp.uint64(0x1FF)) == wp.uint64(0x1FF) and merged_lo + _U1 == _U0 and y_lo + man < man:
            ok = wp.int32(0)
        x_hi = merged_hi
        x_lo = merged_lo
    msb = x_hi >> wp.uint64(63)
    significand = x_hi >> (msb + wp.uint64(9))
    exp2 -= 1 - wp.int32(msb)
    # An exact halfway case between two doubles: the truncated product cannot say which way it rounds.
    if x_lo == _U0 and (x_hi & wp.uint64(0x1FF)) == _U0 and (significand & wp.uint64(3)) == _U1:
        ok = wp.int32(0)
    significand += significand & _U1
    significand = significand >> _U1
    if (significand >> wp.uint64(53)) > _U0:
        significand = significand >> _U1
        exp2 += 1
    if exp2 <= 0 or exp2 >= 0x7FF:
        ok = wp.int32(0)
    return ok, significand, exp2


@wp.func
def decimal_to_double(
    w: wp.uint64,
    q: wp.int32,
    negative: wp.int32,
    truncated: wp.int32,
    exact_pow10: wp.array(dtype=wp.float64),
    pow10: wp.array2d(dtype=wp.uint64),
    pow2: wp.array(dtype=wp.float64),
):
    """``(ok, value)`` for ``+-w * 10**q``; ``truncated``: digits were dropped after the 19th (then ``w`` is their floor).

    ``ok == 0``: the caller must parse the text on the host (see the module docstring).
    """
    sign = wp.float64(1.0)
    if negative != 0:
        sign = wp.float64(-1.0)
    if w == _U0:
        return wp.int32(1), sign * wp.float64(0.0)
    if truncated == 0 and w <= (_U1 << wp.uint64(53)) and q >= -22 and q <= 22:
        if q >= 0:
            return wp.int32(1), sign * (wp.float64(w) * exact_pow10[q])
        return wp.int32(1), sign * (wp.float64(w) / exact_pow10[-q])
    if q < POW10_MIN or q > POW10_MAX:
        return wp.int32(0), wp.float64(0.0)
    ok, significand, exp2 = eisel_lemire(w, q, pow10)
    if ok != 0 and truncated != 0:
        # The true digits lie in [w, w + 1) * 10**q: both ends must round alike.
        ok1, significand1, exp21 = eisel_lemire(w + _U1, q, pow10)
        if ok1 == 0 or significand1 != significand or exp21 != exp2:
            ok = wp.int32(0)
    if ok == 0:
        return wp.int32(0), wp.float64(0.0)
    return wp.int32(1), sign * (wp.float64(significand) * pow2[exp2 - 1])


# --------------------------------------------------------------------------- formatting (Ryu)


@wp.func
def _pow5bits(e: wp.int32) -> wp.int32:
    # ceil(log2(5**e)) for e >= 1, and 1 for e == 0
    return wp.int32((wp.int64(e) * wp.int64(1217359)) >> wp.int64(19)) + 1


@wp.func
def _log10_pow2(e: wp.int32) -> wp.int32:
    # floor(log10(2**e)) for 0 <= e <= 1650
    return wp.int32((wp.int64(e) * wp.int64(78913)) >> wp.int64(18))


@wp.func
def _log10_pow5(e: wp.int32) -> wp.int32:
    # floor(log10(5**e)) for 0 <= e <= 2620
    return wp.int32((wp.int64(e) * wp.int64(732923)) >> wp.int64(20))


@wp.func
def _pow5_factor(v: wp.uint64) -> wp.int32:
    count = wp.int32(0)
    while v != _U0 and v % _U5 == _U0:
        v = v // _U5
        count += 1
    return count


@wp.func
def _shift_right_128(lo: wp.uint64, hi: wp.uint64, dist: wp.int32) -> wp.uint64:
    # 0 < dist < 64
    return (hi << wp.uint64(64 - dist)) | (lo >> wp.uint64(dist))


@wp.func
def _mul_shift_all(m2: wp.uint64, mul_lo: wp.uint64, mul_hi: wp.uint64, j: wp.int32, mm_shift: wp.uint64):
    """``(vr, vp, vm) = ((4 m2, 4 m2 + 2, 4 m2 - 1 - mm_shift) * mul) >> j`` from the one product ``2 m2 * mul``.

    The three products differ by multiples of ``mul``, so two 64 x 128-bit
    products do instead of six (Ryu's ``mulShiftAll64`` for targets without
    128-bit multiplication).
    """
    m = m2 << _U1
    tmp, lo = umul128(m, mul_lo)
    hi, low1 = umul128(m, mul_hi)
    mid = tmp + low1
    if mid < tmp:
        hi += _U1
    # (2 m + 1) * mul
    lo2 = lo + mul_lo
    mid2 = mid + mul_hi
    if lo2 < lo:
        mid2 += _U1
    hi2 = hi
    if mid2 < mid:
        hi2 += _U1
    vp = _shift_right_128(mid2, hi2, j - 64 - 1)
    vm = _U0
    if mm_shift == _U1:
        # (2 m - 1) * mul
        lo3 = lo - mul_lo
        mid3 = mid - mul_hi
        if lo3 > lo:
            mid3 -= _U1
        hi3 = hi
        if mid3 > mid:
            hi3 -= _U1
        vm = _shift_right_128(mid3, hi3, j - 64 - 1)
    else:
        # (4 m - 1) * mul
        lo3 = lo + lo
        mid3 = mid + mid
        if lo3 < lo:
            mid3 += _U1
        hi3 = hi + hi
        if mid3 < mid:
            hi3 += _U1
        lo4 = lo3 - mul_lo
        mid4 = mid3 - mul_hi
        if lo4 > lo3:
            mid4 -= _U1
        hi4 = hi3
        if mid4 > mid3:
            hi4 -= _U1
        vm = _shift_right_128(mid4, hi4, j - 64)
    vr = _shift_right_128(mid, hi, j - 64 - 1)
    return vr, vp, vm


@wp.func
def ryu_shortest(
    ieee_mantissa: wp.uint64,
    ieee_exponent: wp.int32,
    mantissa_bits: wp.int32,
    bias: wp.int32,
    inverse: wp.array2d(dtype=wp.uint64),
    positive: wp.array2d(dtype=wp.uint64),
):
    """Shortest decimal ``(digits, e10)`` with ``digits * 10**e10`` reading back as the finite nonzero value.

    The value is given by its IEEE fields (float64: 52 / 1023; float32: 23 / 127).
    """
    e2 = wp.int32(0)
    m2 = _U0
    if ieee_exponent == 0:
        e2 = 1 - bias - mantissa_bits - 2
        m2 = ieee_mantissa
    else:
        e2 = ieee_exponent - bias - mantissa_bits - 2
        m2 = (_U1 << wp.uint64(mantissa_bits)) | ieee_mantissa
    accept_bounds = (m2 & _U1) == _U0
    mv = wp.uint64(4) * m2
    mm_shift = _U0
    if ieee_mantissa != _U0 or ieee_exponent <= 1:
        mm_shift = _U1

    vr = _U0
    vp = _U0
    vm = _U0
    e10 = wp.int32(0)
    vm_trailing_zeros = bool(False)
    vr_trailing_zeros = bool(False)
    if e2 >= 0:
        q = _log10_pow2(e2)
        if e2 > 3:
            q -= 1
        e10 = q
        k = _RYU_BITS + _pow5bits(q) - 1
        i = -e2 + q + k
        vr, vp, vm = _mul_shift_all(m2, inverse[q, 0], inverse[q, 1], i, mm_shift)
        if q <= 21:
            if mv % _U5 == _U0:
                vr_trailing_zeros = _pow5_factor(mv) >= q
            elif accept_bounds:
                vm_trailing_zeros = _pow5_factor(mv - _U1 - mm_shift) >= q
            else:
                if _pow5_factor(mv + wp.uint64(2)) >= q:
                    vp -= _U1
    else:
        q = _log10_pow5(-e2)
        if -e2 > 1:
            q -= 1
        e10 = q + e2
        i = -e2 - q
        k = _pow5bits(i) - _RYU_BITS
        j = q - k
        vr, vp, vm = _mul_shift_all(m2, positive[i, 0], positive[i, 1], j, mm_shift)
        if q <= 1:
            # mv has at least q trailing zero bits: vr is exact.
            vr_trailing_zeros = True
            if accept_bounds:
                vm_trailing_zeros = mm_shift == _U1
            else:
                vp -= _U1
        elif q < 63:
            vr_trailing_zeros = (mv & ((_U1 << wp.uint64(q)) - _U1)) == _U0

    removed = wp.int32(0)
    last_removed = _U0
    output = _U0
    if vm_trailing_zeros or vr_trailing_zeros:
        # The general case (rare): exact decimal values need the round-half-even rules.
        while vp // _U10 > vm // _U10:
            vm_trailing_zeros = vm_trailing_zeros and (vm % _U10 == _U0)
            vr_trailing_zeros = vr_trailing_zeros and (last_removed == _U0)
            last_removed = vr % _U10
            vr = vr // _U10
            vp = vp // _U10
            vm = vm // _U10
            removed += 1
        if vm_trailing_zeros:
            while vm % _U10 == _U0:
                vr_trailing_zeros = vr_trailing_zeros and (last_removed == _U0)
                last_removed = vr % _U10
                vr = vr // _U10
                vp = vp // _U10
                vm = vm // _U10
                removed += 1
        if vr_trailing_zeros and last_removed == _U5 and vr % wp.uint64(2) == _U0:
            last_removed = wp.uint64(4)
        output = vr
        if (vr == vm and ((not accept_bounds) or (not vm_trailing_zeros))) or last_removed >= _U5:
            output = vr + _U1
    else:
        round_up = bool(False)
        if vp // _U100 > vm // _U100:
            round_up = vr % _U100 >= wp.uint64(50)
            vr = vr // _U100
            vp = vp // _U100
            vm = vm // _U100
            removed += 2
        while vp // _U10 > vm // _U10:
            round_up = vr % _U10 >= _U5
            vr = vr // _U10
            vp = vp // _U10
            vm = vm // _U10
            removed += 1
        output = vr
        if vr == vm or round_up:
            output = vr + _U1
    return output, e10 + removed


@wp.func
def _put2(out: wp.array(dtype=wp.uint8), at: wp.int64, x: wp.uint32):
    """The two digits of ``x < 100`` (a leading zero kept) at ``out[at], out[at + 1]``."""
    tens = (x * wp.uint32(103)) >> wp.uint32(10)  # x // 10 for x < 179, without a division
    out[at] = wp.uint8(wp.uint32(48) + tens)
    out[at + wp.int64(1)] = wp.uint8(wp.uint32(48) + x - tens * wp.uint32(10))


@wp.func
def _put4(out: wp.array(dtype=wp.uint8), at: wp.int64, x: wp.uint32):
    """The four digits of ``x < 10**4`` (leading zeros kept) at ``out[at : at + 4]``."""
    hi = (x * wp.uint32(5243)) >> wp.uint32(19)  # x // 100 for x < 43699
    _put2(out, at, hi)
    _put2(out, at + wp.int64(2), x - hi * wp.uint32(100))


@wp.func
def _put_low_digits(out: wp.array(dtype=wp.uint8), end: wp.int64, v: wp.uint64, count: wp.int32) -> wp.uint64:
    """Write the ``count`` lowest decimal digits of ``v`` (leading zeros kept) to end at ``out[end - 1]``.

    Returns ``v // 10**count``. Eight digits per 64-bit division, then
    32-bit arithmetic: the two halves of a block of eight do not wait on each
    other, unlike a chain of one division per digit pair.
    """
    k = end
    c = count
    while c >= 8:
        q = v // wp.uint64(100000000)
        r = wp.uint32(v - q * wp.uint64(100000000))
        hi = r // wp.uint32(10000)
        _put4(out, k - wp.int64(8), hi)
        _put4(out, k - wp.int64(4), r - hi * wp.uint32(10000))
        v = q
        k -= wp.int64(8)
        c -= 8
    if c >= 4:
        q = v // wp.uint64(10000)
        _put4(out, k - wp.int64(4), wp.uint32(v - q * wp.uint64(10000)))
        v = q
        k -= wp.int64(4)
        c -= 4
    if c >= 2:
        q = v // _U100
        _put2(out, k - wp.int64(2), wp.uint32(v - q * _U100))
        v = q
        k -= wp.int64(2)
        c -= 2
    if c == 1:
        q = v // _U10
        out[k - wp.int64(1)] = wp.uint8(wp.uint64(48) + v - q * _U10)
        v = q
    return v


@wp.func
def _put_digits(out: wp.array(dtype=wp.uint8), at: wp.int64, v: wp.uint64, n: wp.int32):
    """Write the ``n`` decimal digits of ``v`` to ``out[at : at + n]``."""
    _put_low_digits(out, at + wp.int64(n), v, n)


@wp.func
def _put_point_digits(out: wp.array(dtype=wp.uint8), end: wp.int64, v: wp.uint64, n: wp.int32, frac: wp.int32):
    """Write the ``n`` digits of ``v`` ending at ``out[end - 1]``, a '.' before the last ``frac`` (0: none)."""
    k = end
    if frac > 0:
        v = _put_low_digits(out, k, v, frac)
        k -= wp.int64(frac + 1)
        out[k] = wp.uint8(46)  # '.'
    _put_low_digits(out, k, v, n - frac)


@wp.func
def write_decimal(out: wp.array(dtype=wp.uint8), at: wp.int64, negative: wp.int32, digits: wp.uint64, e10: wp.int32) -> wp.int64:
    """Write ``-+digits * 10**e10`` in the layout of the module docstring at ``out[at:]``; returns the end."""
    pos = at
    if negative != 0:
        out[pos] = wp.uint8(45)  # '-'
        pos += wp.int64(1)
    n = decimal_length(digits)
    x = e10 + n - 1  # exponent of the leading digit
    if x < -4 or x >= 16:
        # d[.ddd]e+XX
        frac = n - 1
        end = pos + wp.int64(n)
        if frac > 0:
            end += wp.int64(1)
        _put_point_digits(out, end, digits, n, frac)
        pos = end
        out[pos] = wp.uint8(101)  # 'e'
        pos += wp.int64(1)
        ax = x
        if x < 0:
            out[pos] = wp.uint8(45)
            ax = -x
        else:
            out[pos] = wp.uint8(43)  # '+'
        pos += wp.int64(1)
        nx = decimal_length(wp.uint64(ax))
        if nx < 2:
            nx = 2
        _put_digits(out, pos, wp.uint64(ax), nx)
        return pos + wp.int64(nx)
    if e10 >= 0:
        # an integer: the digits and e10 zeros
        _put_digits(out, pos, digits, n)
        pos += wp.int64(n)
        for _z in range(e10):
            out[pos] = wp.uint8(48)
            pos += wp.int64(1)
        return pos
    if x >= 0:
        # the point inside the digits
        end = pos + wp.int64(n + 1)
        _put_point_digits(out, end, digits, n, -e10)
        return end
    # 0.000ddd
    out[pos] = wp.uint8(48)
    out[pos + wp.int64(1)] = wp.uint8(46)
    pos += wp.int64(2)
    for _z in range(-x - 1):
        out[pos] = wp.uint8(48)
        pos += wp.int64(1)
    _put_digits(out, pos, digits, n)
    return pos + wp.int64(n)


# A number to write is (meta, digits): digits * 10**e10 with meta = e10 * 8 + special * 2 + negative,
# special 0 (finite), 1 (nan) or 2 (inf).


@wp.func
def _meta(e10: wp.int32, special: wp.int32, negative: wp.int32) -> wp.int32:
    return e10 * 8 + special * 2 + negative


@wp.func
def shortest64(bits: wp.uint64, inverse: wp.array2d(dtype=wp.uint64), positive: wp.array2d(dtype=wp.uint64)):
    """``(meta, digits)`` of the float64 with IEEE ``bits``: the shortest decimal that reads back the same."""
    negative = wp.int32(bits >> wp.uint64(63))
    exponent = wp.int32((bits >> wp.uint64(52)) & wp.uint64(0x7FF))
    mantissa = bits & ((_U1 << wp.uint64(52)) - _U1)
    if exponent == 0x7FF:
        if mantissa != _U0:
            return _meta(0, 1, 0), _U0
        return _meta(0, 2, negative), _U0
    if exponent == 0 and mantissa == _U0:
        return _meta(0, 0, negative), _U0
    digits, e10 = ryu_shortest(mantissa, exponent, 52, 1023, inverse, positive)
    return _meta(e10, 0, negative), digits


@wp.func
def shortest32(bits: wp.uint32, inverse: wp.array2d(dtype=wp.uint64), positive: wp.array2d(dtype=wp.uint64)):
    """``(meta, digits)`` of the float32 with IEEE ``bits``: the shortest decimal that reads back (as float32) the same."""
    b = wp.uint64(bits)
    negative = wp.int32(b >> wp.uint64(31))
    exponent = wp.int32((b >> wp.uint64(23)) & wp.uint64(0xFF))
    mantissa = b & ((_U1 << wp.uint64(23)) - _U1)
    if exponent == 0xFF:
        if mantissa != _U0:
            return _meta(0, 1, 0), _U0
        return _meta(0, 2, negative), _U0
    if exponent == 0 and mantissa == _U0:
        return _meta(0, 0, negative), _U0
    digits, e10 = ryu_shortest(mantissa, exponent, 23, 127, inverse, positive)
    return _meta(e10, 0, negative), digits


@wp.func
def number_length(meta: wp.int32, digits: wp.uint64) -> wp.int64:
    """Characters :func:`write_number` writes for ``(meta, digits)``."""
    negative = wp.int64(meta & 1)
    special = (meta >> 1) & 3
    if special == 1:
        return wp.int64(3)
    if special == 2:
        return wp.int64(3) + negative
    e10 = meta >> 3
    n = decimal_length(digits)
    x = e10 + n - 1
    if x < -4 or x >= 16:
        ax = x
        if x < 0:
            ax = -x
        nx = decimal_length(wp.uint64(ax))
        if nx < 2:
            nx = 2
        point = wp.int64(0)
        if n > 1:
            point = wp.int64(1)
        return negative + wp.int64(n) + point + wp.int64(2 + nx)
    if e10 >= 0:
        return negative + wp.int64(n + e10)
    if x >= 0:
        return negative + wp.int64(n + 1)
    return negative + wp.int64(2 - x - 1 + n)


@wp.func
def write_number(out: wp.array(dtype=wp.uint8), at: wp.int64, meta: wp.int32, digits: wp.uint64) -> wp.int64:
    """Write ``(meta, digits)`` at ``out[at:]`` (``nan``, ``inf``, ``-inf`` for the special ones); returns the end."""
    negative = meta & 1
    special = (meta >> 1) & 3
    if special == 0:
        return write_decimal(out, at, negative, digits, meta >> 3)
    if special == 1:
        out[at] = wp.uint8(110)
        out[at + wp.int64(1)] = wp.uint8(97)
        out[at + wp.int64(2)] = wp.uint8(110)
        return at + wp.int64(3)
    if negative != 0:
        out[at] = wp.uint8(45)
        at += wp.int64(1)
    out[at] = wp.uint8(105)
    out[at + wp.int64(1)] = wp.uint8(110)
    out[at + wp.int64(2)] = wp.uint8(102)
    return at + wp.int64(3)


@wp.func
def write_int(out: wp.array(dtype=wp.uint8), at: wp.int64, v: wp.int64) -> wp.int64:
    """Decimal text of ``v >= 0`` at ``out[at:]``; returns the end."""
    u = wp.uint64(v)
    n = decimal_length(u)
    _put_digits(out, at, u, n)
    return at + wp.int64(n)
