"""``perlin-warp displace`` on OBJ files, read line by line: what a Blender / exporter user relies on.

Precision of geo-referenced output, ``--bump`` keeping the ``v`` lines byte for byte, trailing comments,
CRLF files staying CRLF, ``mtllib`` still resolving from another folder, and groups, materials and
smoothing groups surviving ``--subdivide``.
"""

import os

import numpy as np
import pytest

import perlin_warp as pw
from meshes_for_tests import icosphere
from perlin_warp.cli import main
from perlin_warp.obj import read_obj

# Quads with vt, groups, materials, smoothing groups, an n-gon, w numbers, trailing comments, l and p.
GROUPED = """\
# grouped cube
mtllib cube.mtl
o cube
v -1 -1 -1 1.0
v 1 -1 -1 1.0 # corner b
v 1 1 -1
v -1 1 -1
v -1 -1 1
v 1 -1 1
v 1 1 1
v -1 1 1
v 0 0 1.5
v 0.8 0.6 1.2
vt 0 0
vt 1 0
vt 1 1
vt 0 1
vt 0.5 0.5
vn 0 0 1
g bottom
usemtl stone
s 1
f 1/1 4/4 3/3 2/2 # a quad
g sides
f 1/1 2/2 6/3 5/4
f 2/1 3/2 7/3 6/4
usemtl moss
s off
f 3/1 4/2 8/3 7/4
f 4/1 1/2 5/3 8/4
g top
s 2
f 5/1 6/2 10/5 9/3 8/4
f 6/1 7/2 10/3
f 7/1 8/2 9/3 10/4
l 1 2
p 3
"""


def run(*argv):
    return main([str(a) for a in argv])


def body(path):
    """The output's lines after the header comment lines the CLI writes first."""
    lines = path.read_bytes().split(b"\n")
    k = 0
    while lines[k].startswith(b"# perlin-warp") or lines[k].startswith(b"#  "):
        k += 1
    return lines[k:]


def test_geo_referenced_coordinates_keep_millimetres(tmp_path):
    # A 200 m hill 5000 km from the origin with millimetre detail: %.9g would round it to centimetres.
    v, f = icosphere(3)
    v = np.round(v * [100.0, 100.0, 20.0] + [5_012_345.678, 4_123_456.789, 312.345], 3)
    src = tmp_path / "site.obj"
    src.write_text("".join(f"v {a:.3f} {b:.3f} {c:.3f}\n" for a, b, c in v)
                   + "".join(f"f {a} {b} {c}\n" for a, b, c in f + 1))
    out = tmp_path / "out.obj"
    options = ["--absolute", "--feature-size", "40", "--amplitude", "3", "--seed", "5", "--no-antialias"]
    assert run("displace", src, out, "--device", "cpu", "-q", *options) == 0
    obj = read_obj(src)
    # float32 rounds these coordinates by up to 0.3 m, 3% of the 10 m edges: said, not hidden (the
    # offsets are computed from those positions; the file keeps the float64 base to the millimetre)
    with pytest.warns(pw.PrecisionWarning, match="round by up to 0.3"):
        api = pw.displace((obj.vertices, obj.triangles()[0]), pw.Noise(frequency=1 / 40, octaves=4, seed=5),
                          amplitude=3.0, antialias=False, device="cpu")
    written = read_obj(out).vertices
    assert np.abs(written - api.vertices).max() <= 1e-4
    np.testing.assert_array_equal(written, api.vertices)  # in fact the same float64, bit for bit
    moved = np.abs(api.vertices - obj.vertices).max()
    assert moved > 0.1  # the test displaces for real
    # and the written text has the digits for it, no more: at most 17 significant digits
    v_lines = [line for line in out.read_text().splitlines() if line.startswith("v ")]
    digits = [len(t.lstrip("-").replace(".", "").lstrip("0")) for line in v_lines for t in line.split()[1:]]
    assert max(digits) <= 17


def test_bump_keeps_every_v_line_byte_for_byte(tmp_path):
    src = tmp_path / "cube.obj"
    src.write_text(GROUPED)
    out = tmp_path / "bump.obj"
    assert run("displace", src, out, "--bump", "--device", "cpu", "-q") == 0
    before = src.read_bytes().split(b"\n")
    after = body(out)
    # v lines: the same bytes (w numbers, comments and all), in the same order
    assert [line for line in after if line.startswith(b"v ")] == [line for line in before if line.startswith(b"v ")]
    # everything but vn and f lines is unchanged and in place
    keep = [line for line in before if not line.startswith((b"vn ", b"f "))]
    assert [line for line in after if not line.startswith((b"vn ", b"f "))] == keep
    # one vn per vertex, written after the v lines; faces: same v and vt, normal index = vertex index
    assert sum(line.startswith(b"vn ") for line in after) == 10
    faces_in = [line for line in before if line.startswith(b"f ")]
    faces_out = [line for line in after if line.startswith(b"f ")]
    assert len(faces_in) == len(faces_out)
    for a, b in zip(faces_in, faces_out):
        data_a, _, comment_a = a.partition(b"#")
        data_b, _, comment_b = b.partition(b"#")
        assert comment_a == comment_b
        for ca, cb in zip(data_a.split()[1:], data_b.split()[1:]):
            v, vt = ca.split(b"/")
            assert cb == v + b"/" + vt + b"/" + v


def test_trailing_comments_are_comments_and_are_kept(tmp_path):
    src = tmp_path / "cube.obj"
    src.write_text(GROUPED)
    obj = read_obj(src)
    np.testing.assert_array_equal(obj.vertices[1], [1, -1, -1])  # "# corner b" is not a number
    assert obj.face_offsets[1] == 4  # "# a quad" is not a corner
    out = tmp_path / "out.obj"
    assert run("displace", src, out, "--device", "cpu", "-q", "--no-antialias") == 0
    lines = [line.decode() for line in body(out)]
    v2 = [line for line in lines if line.startswith("v ")][1]
    assert v2.endswith(" # corner b") and len(v2.split()) == 5 + 3  # v x y z w # corner b
    assert [line for line in lines if line.startswith("f ")][0].endswith(" # a quad")


def test_crlf_files_stay_crlf(tmp_path):
    src = tmp_path / "cube.obj"
    src.write_bytes(GROUPED.replace("\n", "\r\n").encode())
    for extra in ([], ["--bump"]):
        out = tmp_path / "out.obj"
        assert run("displace", src, out, "--device", "cpu", "-q", "--force", *extra) == 0
        data = out.read_bytes()
        assert data.count(b"\n") == data.count(b"\r\n") > 20


def test_mtllib_resolves_from_another_folder(tmp_path):
    models, renders = tmp_path / "models", tmp_path / "renders" / "today"
    models.mkdir()
    renders.mkdir(parents=True)
    (models / "stone.png").write_bytes(b"\x89PNG")
    (models / "cube.mtl").write_text("newmtl stone\nKd 1 1 1\nmap_Kd stone.png\nnewmtl moss\nKd 0 1 0\n")
    src = models / "cube.obj"
    src.write_text(GROUPED)
    out = renders / "bumpy.obj"
    assert run("displace", src, out, "--device", "cpu", "-q") == 0
    mtllib = [line for line in out.read_text().splitlines() if line.startswith("mtllib")]
    assert mtllib == ["mtllib ../../models/cube.mtl"]
    # Found from OUT's folder, the library is the input's; the textures it names are relative to it, as
    # the MTL convention (Blender's importer, for one) reads them.
    library = renders / mtllib[0].split(None, 1)[1]
    assert os.path.samefile(library, models / "cube.mtl")
    textures = [line.split(None, 1)[1] for line in library.read_text().splitlines() if line.startswith("map_")]
    assert textures and all(os.path.exists(os.path.join(os.path.dirname(library), t)) for t in textures)
    # Everything else is as with OUT beside IN, where the line is left as it was.
    beside = models / "bumpy.obj"
    assert run("displace", src, beside, "--device", "cpu", "-q") == 0
    assert [line for line in beside.read_text().splitlines() if line.startswith("mtllib")] == ["mtllib cube.mtl"]
    assert [line for line in body(beside) if not line.startswith(b"mtllib")] == [
        line for line in body(out) if not line.startswith(b"mtllib")]


def test_subdivide_keeps_groups_materials_and_smoothing(tmp_path):
    src = tmp_path / "cube.obj"
    src.write_text(GROUPED)
    out = tmp_path / "fine.obj"
    assert run("displace", src, out, "--device", "cpu", "-q", "--subdivide", "1", "--amplitude", "0") == 0
    lines = [line.decode() for line in body(out)]
    # Statements other than v / vt / vn / f are the input's, in order; l / p name vertices that no longer exist.
    others_in = [line for line in GROUPED.splitlines() if line.split()[0] not in ("v", "vt", "vn", "f", "l", "p")]
    assert [line for line in lines if line and line.split()[0] not in ("v", "vt", "vn", "f")] == others_in
    # Each input face becomes 4 triangles per fan triangle, right where the face was.
    sizes_in = [len(line.split("#")[0].split()) - 1 for line in GROUPED.splitlines() if line.startswith("f ")]

    def faces_between_statements(text_lines):
        runs, count = [], 0
        for line in text_lines:
            key = line.split()[0] if line.split() else ""
            if key == "f":
                count += 1
            elif key in ("g", "usemtl", "s"):
                runs.append(count)
                count = 0
        return runs + [count]

    expected_runs, sizes = [], iter(sizes_in)
    for count in faces_between_statements(GROUPED.splitlines()):
        expected_runs.append(sum(4 * (next(sizes) - 2) for _ in range(count)))
    assert faces_between_statements(lines) == expected_runs
    # one vt (and one vn) per vertex, every corner v/vt/vn with the same index
    n_v = sum(line.startswith("v ") for line in lines)
    assert sum(line.startswith("vt ") for line in lines) == n_v == sum(line.startswith("vn ") for line in lines)
    for line in lines:
        if line.startswith("f "):
            for corner in line.split()[1:]:
                a, b, c = corner.split("/")
                assert a == b == c and 1 <= int(a) <= n_v
    # With no displacement, each triangle lies on its input face (here: the bottom quad at z = -1).
    back = read_obj(out)
    tris = back.corners[:, 0].reshape(-1, 3)
    np.testing.assert_array_equal(back.vertices[tris[:8], 2], -1.0)


@pytest.mark.parametrize("ext", [".obj", ".ply"])
def test_texture_coordinates_with_nan_are_said_and_written_as_read(tmp_path, capsys, ext):
    v, f = icosphere(1)
    src = tmp_path / "in.obj"
    text = "".join(f"v {x:.17g} {y:.17g} {z:.17g}\n" for x, y, z in v) + "vt nan 0.5\nvt 0.25 inf\n"
    text += "".join(f"f {a + 1}/1 {b + 1}/2 {c + 1}/1\n" for a, b, c in f)
    src.write_text(text)
    out = tmp_path / f"out{ext}"
    assert run("displace", src, out, "--device", "cpu", "-q") == 0
    err = capsys.readouterr().err
    assert "has 2 texture coordinates with NaN or infinite numbers: the output carries them, as they are" in err
    if ext == ".obj":
        assert [line for line in out.read_text().splitlines() if line.startswith("vt")] == ["vt nan 0.5", "vt 0.25 inf"]
    assert run("displace", src, tmp_path / "out.stl", "--device", "cpu", "-q") == 0  # (no UVs there: none carried)
    err = capsys.readouterr().err
    assert "NaN" not in err and "the STL output leaves out the texture coordinates of " in err
    assert run("displace", src, tmp_path / "fine.obj", "--subdivide", "1", "--device", "cpu", "-q") == 0
    err = capsys.readouterr().err
    assert err.count("texture coordinate") == 1 and "interpolated where the subdivision adds vertices" in err
    src.write_text(text.replace("nan", "0").replace("inf", "1"))
    assert run("displace", src, out, "--device", "cpu", "-q") == 0
    assert "texture coordinate" not in capsys.readouterr().err
