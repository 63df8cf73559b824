"""Property-based tests of the reader of binary PLYs of varying lists on mutated files (hypothesis, derandomized).

Every mutated file is either read (a mesh whose triangles each name their
face row, with indices inside its vertices), left to trimesh (None), or
refused with the command's one error type; never another exception, a hang
or a crash (the kernels follow positions the file's counts give: a count
pointing outside the file must not make them read out of bounds). A file
read is compared with a Python reading of its rows written here.
"""

import struct

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from perlin_warp.cli.errors import CliError  # noqa: E402
from perlin_warp.cli.ply_lists import load_polygons  # noqa: E402

SETTINGS = settings(max_examples=200, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])

POINTS = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (2, 0, 0), (2, 1, 0), (3, 0.5, 0)]
FACES = [[0, 1, 2, 3], [1, 4, 5, 2], [4, 6, 5]]


def base(order="<", count="B", index="i"):
    kinds = {"B": "uchar", "b": "char", "H": "ushort", "I": "uint", "i": "int"}
    header = ["ply", f"format binary_{'little' if order == '<' else 'big'}_endian 1.0", "element vertex 7",
              "property float x", "property float y", "property float z", "element face 3",
              f"property list {kinds[count]} {kinds[index]} vertex_indices", "property float quality", "end_header\n"]
    body = b"".join(struct.pack(order + "3f", *p) for p in POINTS)
    body += b"".join(struct.pack(order + count, len(f)) + struct.pack(order + index * len(f), *f)
                     + struct.pack(order + "f", i * 0.5) for i, f in enumerate(FACES))
    return "\n".join(header).encode(), body


@st.composite
def mutated(draw):
    order, count, index = draw(st.sampled_from([("<", "B", "i"), (">", "H", "I"), ("<", "b", "i"), (">", "I", "i")]))
    header, body = base(order, count, index)
    body = bytearray(body)
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["flip", "truncate", "insert", "count"]))
        at = draw(st.integers(0, max(0, len(body) - 1)))
        if op == "flip" and body:
            body[at] = draw(st.integers(0, 255))
        elif op == "truncate":
            del body[at:]
        elif op == "insert":
            body[at:at] = bytes(draw(st.lists(st.integers(0, 255), min_size=1, max_size=9)))
        elif op == "count":  # the first face's count, set to anything its type holds
            first = 7 * 12
            if len(body) > first:
                body[first] = draw(st.integers(0, 255))
    return header + bytes(body), (order, count, index)


def python_rows(data: bytes, layout):
    """The face rows of a file of this test's layout, read with struct (None where it is not whole)."""
    order, count, index = layout
    at = data.index(b"end_header\n") + 11 + 7 * 12
    rows = []
    for _ in range(3):
        (k,) = struct.unpack_from(order + count, data, at)
        at += struct.calcsize(count)
        if k < 0 or at + k * 4 + 4 > len(data):
            return None
        rows.append(list(struct.unpack_from(order + index * k, data, at)))
        at += k * 4 + 4
    return rows if at == len(data) else None


@SETTINGS
@given(case=mutated())
def test_a_mutated_file_is_read_left_or_refused(tmp_path, case):
    data, layout = case
    path = tmp_path / "m.ply"
    path.write_bytes(data)
    try:
        got = load_polygons(str(path), None)
    except CliError as exc:
        assert str(exc).count("\n") == 0
        return
    if got is None:
        return
    mesh, face_row = got
    faces = np.asarray(mesh.faces)
    assert len(faces) == len(face_row) and (faces >= 0).all() and (faces < len(mesh.vertices)).all()
    rows = python_rows(data, layout)
    if rows is not None and all(3 <= len(r) and max(r) < 7 and min(r) >= 0 for r in rows):
        # each triangle's corners are its face row's
        assert all(set(t) <= set(rows[r]) for t, r in zip(faces.tolist(), face_row.tolist()))
