"""The compiled OBJ reader returns exactly what the numpy reader it replaced returned, on every valid file
in tests/ and data/ and on generated meshes in the common exporter layouts (tests/obj_old_reader.py is
that reader, kept as the reference)."""

import os

import numpy as np
import pytest

import obj_fixtures as F
import obj_old_reader
from perlin_warp.obj import read_obj

DATA = os.path.join(os.path.dirname(__file__), "..", "data")


def _cli_cube():
    from test_cli import CUBE_OBJ

    return CUBE_OBJ


def _icosphere_text(rng, crlf=False, tabs=False):
    """An exporter-like file: %.6f v, vt, vn lines, then v/vt/vn triangles in groups with materials."""
    from meshes_for_tests import icosphere

    v, f = icosphere(3)
    n = v / np.linalg.norm(v, axis=1, keepdims=True)
    uv = rng.random((len(v), 2))
    lines = ["# exported", "mtllib m.mtl", "o ball"]
    lines += [f"v {a:.6f} {b:.6f} {c:.6f}" for a, b, c in v]
    lines += [f"vt {a:.6f} {b:.6f}" for a, b in uv]
    lines += [f"vn {a:.6f} {b:.6f} {c:.6f}" for a, b, c in n]
    for k, (a, b, c) in enumerate(f + 1):
        if k % 97 == 0:
            lines += [f"g part{k}", f"usemtl mat{k % 3}", "s 1" if k % 2 else "s off"]
        lines.append(f"f {a}/{a}/{a} {b}/{b}/{b} {c}/{c}/{c}")
    text = "\n".join(lines) + "\n"
    if tabs:
        text = text.replace(" ", "\t")
    if crlf:
        text = text.replace("\n", "\r\n")
    return text


def _cases():
    yield "cube", F.CUBE
    yield "cube_crlf_tabs", F.CUBE_CRLF_TABS
    yield "ngon", F.NGON
    yield "coloured", F.COLOURED
    yield "cube_no_vt", F.CUBE_NO_VT
    yield "cube_plain", F.CUBE_PLAIN
    yield "bom_and_blanks", "\ufeffv 0 0 0\n   v 1 0 0\n\tv 0 1 0\n  f 1 2 3\n"
    yield "no_final_newline", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3"
    yield "cli_cube", None
    for name in ("WusonOBJ.obj", "spider.obj"):
        yield name, os.path.join(DATA, name)
    yield "icosphere", ("gen", False, False)
    yield "icosphere_crlf_tabs", ("gen", True, True)


@pytest.mark.parametrize("name, source", list(_cases()), ids=[c[0] for c in _cases()])
def test_same_arrays_as_the_numpy_reader(tmp_path, name, source, rng):
    if source is None:
        source = _cli_cube()
    if isinstance(source, tuple):
        source = _icosphere_text(rng, crlf=source[1], tabs=source[2])
    if isinstance(source, str) and os.path.exists(source):
        path = source
    else:
        path = tmp_path / "m.obj"
        path.write_bytes(source.encode())
    new, old = read_obj(path), obj_old_reader.read_obj(path)
    for field in ("vertices", "texcoords", "normals", "face_offsets", "corners"):
        a, b = getattr(new, field), getattr(old, field)
        assert a.dtype == b.dtype and a.shape == b.shape, field
        np.testing.assert_array_equal(a, b, err_msg=field)
    if old._v_extra is None:
        assert new._v_extra is None
    else:
        np.testing.assert_array_equal(new._v_extra, old._v_extra)  # NaN where a line has no such number
    np.testing.assert_array_equal(new.triangles()[0], old.triangles()[0])
    a, b = new.vertex_normals(), old.vertex_normals()
    assert (a is None) == (b is None)
    if a is not None:
        np.testing.assert_array_equal(a, b)


def test_same_errors_as_the_numpy_reader(tmp_path):
    # Each of these has one problem; both readers name the same line.
    texts = [
        "v 0 0 0\nv 1 0 0\nv 0 x 0\nf 1 2 3\n",
        "v 0 0 0\nv 1 0\nv 0 1 0\n",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\n# c\nf 1 2\n",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 0 1 2\n",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n",
        "v 0 0 0\nv 1 0 0\nf -1 -2 -3\nv 0 1 0\n",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1/1 2//1 3/1/1\n",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3.5\n",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/ 2/ 3/\n",
        "# nothing\ng empty\n",
    ]
    for k, text in enumerate(texts):
        path = tmp_path / f"bad{k}.obj"
        path.write_text(text)
        messages = []
        for reader in (read_obj, obj_old_reader.read_obj):
            with pytest.raises(ValueError) as info:
                reader(path)
            messages.append(str(info.value))
        line = [m.split(", line ")[1].split(":")[0] for m in messages]
        assert line[0] == line[1], messages
