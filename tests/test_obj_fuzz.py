"""Property-based tests of the OBJ reader on mutated files (hypothesis, derandomized: the same cases every run).

Every mutated file either parses or raises ObjError naming a line; never another exception, a hang
or a crash. A line-by-line Python reading of the same rules (``_reference`` below, written from the
reader's documented grammar, not from its code) must agree on the outcome: the same arrays, or an
error on the same line. Files that parse are written back and must read back the same.
"""

import math
import re

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import obj_fixtures as F  # noqa: E402
from perlin_warp.obj import ObjError, read_obj, write_obj  # noqa: E402

SETTINGS = settings(max_examples=300, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.function_scoped_fixture])

BASES = [F.CUBE.encode(), F.NGON.encode(), F.CUBE_CRLF_TABS.encode(), F.COLOURED.encode(),
         b"\xef\xbb\xbfv 0 0 0 # a\r\nv 1 0 0\r\nv 0 1 0\r\nvt 0 0\r\nf 1/1 2/1 3/1 # tri\r\nf -3/-1 -2/-1 -1/-1"]
GARBAGE = [b"nan", b"-inf", b"Infinity", b"1e999", b"-1e-999", b"99999999999999999999", b"0", b"-1", b"-9", b"4",
           b"1//", b"/", b"//", b"1/2/3/4", b"a/b", b"+", b"-", b".", b"1e", b"#", b" # c", b"\\", b"\\\n", b"\\\r\n",
           b"\r", b"\r\n", b"\n", b"\t", b"\x00", b"\x0b", b"\xef\xbb\xbf", b"f", b"v", b"vt", b"vn", b"l", b"mtllib",
           b"f 1 2 3", b"v 1 2 3", b"vt 0.5", b"vn 0 0 1", b"f 1/1/1 2/2/2 3/3/3", b"0.30000000000000004",
           b"4.9e-324", b"2.2250738585072011e-308", b"9007199254740993", b"1" * 30, b"\xff\xfe"]


# --------------------------------------------------------------------------- mutations


@st.composite
def mutated(draw):
    data = bytearray(draw(st.sampled_from(BASES)))
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["flip", "truncate", "insert", "delete", "long", "indices"]))
        at = draw(st.integers(0, len(data)))
        if op == "flip" and data:
            at = min(at, len(data) - 1)
            data[at] = draw(st.integers(0, 255))
        elif op == "truncate":
            del data[at:]
        elif op == "insert":
            token = draw(st.sampled_from(GARBAGE))
            data[at:at] = token if draw(st.booleans()) else b" " + token + b" "
        elif op == "delete":
            del data[at:at + draw(st.integers(1, 8))]
        elif op == "long":
            kind = draw(st.sampled_from([b"# ", b"v ", b"f ", b"g ", b""]))
            unit = draw(st.sampled_from([b"1 ", b"x", b"1/1/1 ", b"0.5", b" "]))
            data[at:at] = b"\n" + kind + unit * draw(st.integers(1000, 40000)) + b"\n"
        elif op == "indices":
            # a face of random, often out-of-range, indices
            corners = draw(st.lists(st.integers(-12, 12), min_size=0, max_size=6))
            data[at:at] = b"\nf " + b" ".join(str(c).encode() for c in corners) + b"\n"
    return bytes(data)


# --------------------------------------------------------------------------- an independent reading

_BLANK = b" \t\r\x0b\x0c"
_NUMBER = re.compile(rb"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")
_SPECIAL = re.compile(rb"[+-]?(nan|inf|infinity)", re.IGNORECASE)
_INDEX = re.compile(rb"[+-]?\d+")


class Problem(Exception):
    def __init__(self, line):
        self.line = line


def _logical_lines(data: bytes):
    """``(first physical line number, text)`` of each logical line: ``\\`` before a line end continues it."""
    out, start, number, current = [], 1, 1, b""
    pieces = data.split(b"\n")
    for k, piece in enumerate(pieces):
        last = k == len(pieces) - 1
        if last and piece == b"" and k > 0:
            break
        joined = not last and (piece.endswith(b"\\") or piece.endswith(b"\\\r"))
        if joined:
            piece = piece[: piece.rfind(b"\\")] + b"  "
        if not current:
            start = number
        current += piece
        number += 1
        if not joined:
            out.append((start, current))
            current = b""
    if current:
        out.append((start, current))
    return out


def _tokens(text: bytes):
    for blank in _BLANK[1:]:
        text = text.replace(bytes([blank]), b" ")
    return text.split(b" ")


def _statement(text: bytes):
    """``(keyword, data tokens)``: blanks and byte-order marks skipped before the keyword; '#' ends the data."""
    while True:
        stripped = text.lstrip(_BLANK)
        if stripped.startswith(b"\xef\xbb\xbf"):
            text = stripped[3:]
        else:
            text = stripped
            break
    words = [w for w in _tokens(text) if w]
    if not words or words[0] not in (b"v", b"vt", b"vn", b"f"):
        return None, []
    rest = text[len(words[0]):]
    rest = rest.split(b"#", 1)[0]
    return words[0].decode(), [w for w in _tokens(rest) if w]


def _number(token: bytes) -> float:
    if _NUMBER.fullmatch(token) or _SPECIAL.fullmatch(token):
        return float(token)
    raise ValueError


def _reference(data: bytes):
    """The arrays read_obj must return, or Problem(line number) where it must fail."""
    lines = _logical_lines(data)
    statements = [(n, *_statement(t)) for n, t in lines]
    totals = {k: sum(1 for _, key, _ in statements if key == k) for k in ("v", "vt", "vn")}
    if not data or data == b"\xef\xbb\xbf":
        raise Problem(1)
    if totals["v"] == 0:
        raise Problem(max(1, data.count(b"\n") + (0 if data.endswith(b"\n") else 1)))
    v, extra, vt, vn, corners, offsets = [], [], [], [], [], [0]
    seen = {"v": 0, "vt": 0, "vn": 0}
    # A nan or inf after a v line's x y z is refused once the whole file has parsed (the reader checks
    # the values its kernels left to Python after the parse): any other problem comes first.
    non_finite_extra = None
    ranges = {"v": (3, 7), "vt": (1, 3), "vn": (3, 3)}
    for number, key, words in statements:
        if key in ranges:
            try:
                values = [_number(w) for w in words]
            except ValueError:
                raise Problem(number) from None
            lo, hi = ranges[key]
            if not lo <= len(values) <= hi:
                raise Problem(number)
            if key == "v":
                v.append(values[:3])
                extra.append(values[3:])
                if non_finite_extra is None and not all(math.isfinite(x) for x in values[3:]):
                    non_finite_extra = number
            elif key == "vt":
                vt.append(values)
            else:
                vn.append(values)
            seen[key] += 1
        elif key == "f":
            if len(words) < 3:
                raise Problem(number)
            forms, face = set(), []
            for w in words:
                parts = w.split(b"/")
                if len(parts) > 3 or parts[0] == b"" or (len(parts) >= 2 and parts[-1] == b""):
                    raise Problem(number)
                if not all(_INDEX.fullmatch(p) for p in parts if p):
                    raise Problem(number)
                forms.add((len(parts) >= 2 and parts[1] != b"", len(parts) == 3))
                face.append(parts)
            if len(forms) > 1:
                raise Problem(number)
            for parts in face:
                corner = []
                for what, part in zip(("v", "vt", "vn"), parts + [b""] * (3 - len(parts))):
                    if not part:
                        corner.append(-1)
                        continue
                    i = int(part)
                    resolved = i - 1 if i > 0 else seen[what] + i
                    if i == 0 or resolved < 0 or (i > 0 and resolved >= totals[what]):
                        raise Problem(number)
                    corner.append(resolved)
                corners.append(corner)
            offsets.append(len(corners))
    if non_finite_extra is not None:
        raise Problem(non_finite_extra)
    width = max((len(e) for e in extra), default=0)
    extras = None if width == 0 else np.array([e + [math.nan] * (width - len(e)) for e in extra])
    k = max((len(t) for t in vt), default=2)
    texcoords = np.array([t + [0.0] * (k - len(t)) for t in vt]).reshape(-1, k)
    return dict(vertices=np.array(v).reshape(-1, 3), texcoords=texcoords, normals=np.array(vn).reshape(-1, 3),
                corners=np.array(corners, np.int64).reshape(-1, 3), face_offsets=np.array(offsets, np.int64)), extras


def _line_of(error: ObjError) -> int:
    found = re.search(r", line (\d+): ", str(error))
    assert found, str(error)
    return int(found.group(1))


def _same(a, b):
    return a.shape == b.shape and np.array_equal(a.view(np.uint64) if a.dtype == np.float64 else a,
                                                 b.view(np.uint64) if b.dtype == np.float64 else b) or (
        a.shape == b.shape and np.array_equal(a, b, equal_nan=True))


# --------------------------------------------------------------------------- properties


@SETTINGS
@given(data=mutated())
def test_mutated_files_parse_or_fail_on_the_reference_line(tmp_path, data):
    path = tmp_path / "fuzz.obj"
    path.write_bytes(data)
    try:
        expected, extras = _reference(data)
    except Problem as problem:
        with pytest.raises(ObjError) as info:
            read_obj(path)
        assert "\n" not in str(info.value) and str(path) in str(info.value)
        assert _line_of(info.value) == problem.line, str(info.value)
        return
    obj = read_obj(path)
    for name, array in expected.items():
        assert _same(getattr(obj, name), array), name
    assert (obj._v_extra is None) == (extras is None)
    if extras is not None:
        assert _same(obj._v_extra, extras)
    # Written back with the same positions, the file reads back the same.
    out = tmp_path / "back.obj"
    if not np.isfinite(obj.vertices).all():
        with pytest.raises(ValueError):
            write_obj(out, obj, obj.vertices)
        return
    write_obj(out, obj, obj.vertices)
    back = read_obj(out)
    for name in expected:
        assert _same(getattr(back, name), getattr(obj, name)), name
    # Kept as read, the v lines are the input's bytes.
    write_obj(out, obj, None)
    assert _same(read_obj(out).vertices, obj.vertices)


@SETTINGS
@given(data=st.binary(min_size=0, max_size=3000))
def test_random_bytes_parse_or_fail_with_a_line_number(tmp_path, data):
    path = tmp_path / "noise.obj"
    path.write_bytes(data)
    try:
        obj = read_obj(path)
    except ObjError as error:
        assert 1 <= _line_of(error) <= data.count(b"\n") + 1
        return
    assert obj.n_vertices > 0


@SETTINGS
@given(values=st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=3, max_size=300),
       single=st.booleans())
def test_any_finite_float_is_written_shortest_and_read_back_exactly(tmp_path, values, single):
    from perlin_warp.obj import triangle_obj

    rows = np.array(values[: len(values) // 3 * 3]).reshape(-1, 3)
    if single:
        with np.errstate(over="ignore"):  # doubles beyond float32's range become inf: dropped
            rows = rows.astype(np.float32)
        rows = rows[np.isfinite(rows).all(axis=1)]
        if not len(rows):
            return
    path = tmp_path / "floats.obj"
    write_obj(path, triangle_obj(rows.astype(np.float64), np.zeros((1, 3), np.int64)), rows)
    back = read_obj(path).vertices
    tokens = [t for line in path.read_text().splitlines() if line.startswith("v ") for t in line.split()[1:]]
    if single:
        np.testing.assert_array_equal(back.astype(np.float32).view(np.uint32), rows.view(np.uint32))
    else:
        np.testing.assert_array_equal(back.view(np.uint64), rows.view(np.uint64))
        assert [float(t) for t in tokens] == rows.ravel().tolist()
        # no shorter text reads back the same: as long as repr's
        assert [len(t.lstrip("-").split("e")[0].replace(".", "").strip("0") or "0") for t in tokens] == [
            len(repr(x).lstrip("-").split("e")[0].replace(".", "").strip("0") or "0") for x in rows.ravel().tolist()]
