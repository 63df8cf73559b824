"""Numbers through the OBJ kernels: written floats are Python's ``repr`` digits (shortest round trip) for
float64 and the shortest float32 round trip for float32; read floats are Python's ``float`` of the text.

Random values cover every exponent (random bit patterns, subnormals included) and the decimal ranges
meshes use; PERLIN_WARP_LONG_TESTS=1 runs ten times as many.
"""

import os

import numpy as np
import pytest

from perlin_warp.obj import read_obj, triangle_obj, write_obj

SCALE = 10 if os.environ.get("PERLIN_WARP_LONG_TESTS") else 1


def _repr_style(x: float) -> str:
    """Python's repr of a float in the writer's layout (integers without '.0')."""
    mantissa, _, exponent = repr(float(x)).partition("e")
    if mantissa.endswith(".0"):
        mantissa = mantissa[:-2]
    return mantissa + ("e" + exponent if exponent else "")


def _written(tmp_path, values):
    """The number tokens write_obj writes for ``values`` (v lines of 3)."""
    values = np.asarray(values)
    pad = (-len(values)) % 3
    rows = np.concatenate([values, np.zeros(pad, values.dtype)]).reshape(-1, 3)
    path = tmp_path / "numbers.obj"
    write_obj(path, triangle_obj(rows.astype(np.float64), np.zeros((1, 3), np.int64)), rows)
    tokens = [t for line in path.read_text().splitlines() if line.startswith("v ") for t in line.split()[1:]]
    return tokens[: len(values)]


def _edge_doubles():
    values = [0.0, -0.0, 1.0, -1.0, 0.1, 0.2, 0.3, 1 / 3, 2 / 3, 5e-324, -5e-324, 2.2250738585072014e-308,
              2.225073858507201e-308, 1.7976931348623157e308, -1.7976931348623157e308, 9007199254740992.0,
              9007199254740993.0, 123456789012345680.0, 0.0001, 0.00001, 1e15, 1e16, 1e-5, 999999999999999.9]
    values += [10.0**k for k in range(-307, 309)] + [-(10.0**k) for k in range(-20, 21)]
    values += [2.0**k for k in range(-1074, 1024)]
    values += [float(k) for k in range(-1000, 1001)]
    values += [5e6 + k * 0.001 for k in range(-500, 500)] + [5e6 + 0.123456789 * k for k in range(200)]
    values += [1.0 + k * 2.0**-52 for k in range(64)] + [1.0 - k * 2.0**-53 for k in range(64)]
    return np.array(values)


def test_float64_is_written_as_python_repr(tmp_path, rng):
    n = 700_000 * SCALE
    bits = rng.integers(0, 2**64, size=n, dtype=np.uint64, endpoint=False)
    random_bits = bits.view(np.float64)
    random_bits = random_bits[np.isfinite(random_bits)]
    # Decimal-looking values at mesh scales: few to all 17 digits, 1e-6 .. 1e9.
    scale = 10.0 ** rng.integers(1, 12, size=n // 2)
    mesh_like = np.round(rng.random(n // 2) * 1e4 * scale) / scale * 10.0 ** rng.integers(-8, 6, size=n // 2)
    values = np.concatenate([random_bits, mesh_like, _edge_doubles()])
    tokens = _written(tmp_path, values)
    expected = [_repr_style(x) for x in values.tolist()]
    bad = [(t, e) for t, e in zip(tokens, expected) if t != e]
    assert len(tokens) == len(values) and not bad, bad[:10]


def _float32_reference(x):
    """numpy's shortest unique float32 digits (Dragon4) as an exact decimal."""
    from decimal import Decimal

    return Decimal(np.format_float_scientific(np.float32(x), unique=True, trim="-"))


def test_float32_is_written_at_float32_precision(tmp_path, rng):
    from decimal import Decimal

    n = 120_000 * SCALE
    bits = rng.integers(0, 2**32, size=n, dtype=np.uint64).astype(np.uint32)
    values = bits.view(np.float32)
    values = values[np.isfinite(values)]
    edges = np.array([0.1, 0.2, 1 / 3, 1.0, -0.0, 16777216.0, 16777217.0, 3.4028235e38, 1.1754944e-38, 1e-45,
                      5e6, 0.5, 2.0**-126, 2.0**-149] + [10.0**k for k in range(-37, 39)], np.float32)
    values = np.concatenate([values, edges])
    tokens = _written(tmp_path, values)
    # Reads back as the same float32 ...
    back = np.array([float(t) for t in tokens]).astype(np.float32)
    np.testing.assert_array_equal(back.view(np.uint32), values.view(np.uint32))
    # ... and is numpy's shortest unique decimal (same digits, same value).
    bad = [(t, x) for t, x in zip(tokens, values.tolist()) if Decimal(t) != _float32_reference(x)]
    assert not bad, bad[:10]
    assert _written(tmp_path, np.array([0.1], np.float32)) == ["0.1"]  # not 0.10000000149011612


def _random_decimal(rng, n):
    """Decimal strings of every shape the grammar allows, 1..25 significant digits, exponents -330..310."""
    out = []
    digits = rng.integers(0, 10, size=(n, 25))
    count = rng.integers(1, 26, size=n)
    point = rng.integers(-1, 26, size=n)
    exponent = rng.integers(-330, 311, size=n)
    style = rng.integers(0, 6, size=n)
    sign = rng.integers(0, 3, size=n)
    for k in range(n):
        d = "".join(map(str, digits[k, : count[k]]))
        p = point[k]
        body = d if p < 0 or p > len(d) else d[:p] + "." + d[p:]
        if body.startswith("."):
            body = "0" + body if style[k] == 0 else body
        s = style[k]
        if s in (1, 2):
            body += ("e" if s == 1 else "E") + str(exponent[k])
        elif s == 3:
            body += "e+" + str(abs(exponent[k]) % 40)
        elif s == 4:
            body = "0.000" + body.replace(".", "")
        out.append(("-" if sign[k] == 1 else "+" if sign[k] == 2 else "") + body)
    return out


def _edge_strings():
    return ["0", "-0", "0.0", "-0.0", "+0", "0e0", "-0e-5", "1e-400", "-1e-400", "1e400", "-1e400", "nan", "-nan",
            "NaN", "inf", "-inf", "Infinity", "-INFINITY", "9007199254740993", "9007199254740992.5",
            "9007199254740993.0000000000000001", "2.2250738585072011e-308", "2.2250738585072012e-308",
            "4.9e-324", "2.4703282292062327e-324", "2.4703282292062328e-324", "1.7976931348623157e308",
            "1.7976931348623158e308", "1.7976931348623159e308", "5000000.001", "5e6", ".5", "5.", "-.5e-3",
            "123456789012345678901234567890", "0.30000000000000004", "1" + "0" * 30 + "e-30",
            "0." + "0" * 340 + "1", "1" + "0" * 400] + [f"1e{k}" for k in range(-330, 320, 7)]


def test_parsing_is_python_float(tmp_path, rng):
    strings = _random_decimal(rng, 150_000 * SCALE) + _edge_strings()
    strings += strings[: (-len(strings)) % 3]
    strings = strings[: len(strings) // 3 * 3]
    lines = [f"v {a} {b} {c}" for a, b, c in zip(strings[0::3], strings[1::3], strings[2::3])]
    path = tmp_path / "parse.obj"
    path.write_text("\n".join(lines) + "\nf 1 1 1\n")
    got = read_obj(path).vertices.ravel()
    expected = np.array([float(s) for s in strings])
    nan = np.isnan(expected)
    assert np.isnan(got[nan]).all()
    bad = np.flatnonzero(got[~nan].view(np.uint64) != expected[~nan].view(np.uint64))
    assert not len(bad), [(np.array(strings)[~nan][i], got[~nan][i], expected[~nan][i]) for i in bad[:10]]


@pytest.mark.parametrize("token", ["1_0", "1e", "e5", "--1", "1.2.3", "0x10", "1e+", ".", "+", "nanx", "in", "1,5",
                                   "1\x00", "١"])
def test_tokens_python_would_take_or_reject_are_non_numeric(tmp_path, token):
    from perlin_warp.obj import ObjError

    path = tmp_path / "bad.obj"
    path.write_bytes(f"v 0 0 0\nv 0 {token} 0\n".encode())
    with pytest.raises(ObjError, match="line 2: non-numeric"):
        read_obj(path)


def test_written_numbers_read_back_bit_for_bit(tmp_path, rng):
    values = rng.normal(size=(5000, 3)) * 10.0 ** rng.integers(-300, 300, size=(5000, 3))
    path = tmp_path / "rt.obj"
    write_obj(path, triangle_obj(values, np.zeros((1, 3), np.int64)), values)
    np.testing.assert_array_equal(read_obj(path).vertices.view(np.uint64), values.view(np.uint64))
