"""perlin_warp.obj: parsed arrays against hand-worked expectations, faithful round trips, errors,
atomic writes, and the written files loading in trimesh, VTK and meshio."""

import os
import warnings

import numpy as np
import pytest

import obj_fixtures as F
from perlin_warp import obj as objmod
from perlin_warp import obj_file
from perlin_warp.obj import ObjError, read_obj, write_obj


def _file(tmp_path, text, name="mesh.obj"):
    path = tmp_path / name
    path.write_bytes(text.encode() if isinstance(text, str) else text)
    return path


def _statements(text):
    """Independent, line-by-line reading of an OBJ text: [(keyword, payload)], faces as absolute
    one-based (v, vt, vn) tuples (0 = absent), numbers as floats, other statements as their text."""
    text = text.replace("\r\n", "\n").replace("\\\n", " ")
    out, count = [], {"v": 0, "vt": 0, "vn": 0}
    for line in text.split("\n"):
        tokens = line.split()
        if not tokens:
            continue
        key = tokens[0]
        if key in count:
            count[key] += 1
            out.append((key, tuple(float(t) for t in tokens[1:])))
        elif key == "f":
            corners = []
            for token in tokens[1:]:
                parts = (token.split("/") + ["", ""])[:3]
                idx = []
                for part, what in zip(parts, ("v", "vt", "vn")):
                    i = int(part) if part else 0
                    idx.append(count[what] + 1 + i if i < 0 else i)
                corners.append(tuple(idx))
            out.append(("f", tuple(corners)))
        else:
            out.append(("raw", line.strip()))
    return out


def _without(statements, *keys):
    return [s for s in statements if s[0] not in keys]


# ------------------------------------------------------------------ parsing


def test_cube_arrays_match_hand_worked_values(tmp_path):
    obj = read_obj(_file(tmp_path, F.CUBE))
    np.testing.assert_array_equal(obj.vertices, F.CUBE_VERTICES)
    np.testing.assert_array_equal(obj.texcoords, F.CUBE_TEXCOORDS)
    np.testing.assert_array_equal(obj.normals, F.CUBE_NORMALS)
    np.testing.assert_array_equal(obj.face_offsets, F.CUBE_OFFSETS)
    np.testing.assert_array_equal(obj.corners, F.CUBE_CORNERS)
    assert obj.n_vertices == 8
    assert obj.vertices.dtype == np.float64 and obj.corners.dtype == np.int64
    assert obj.face_offsets.dtype == np.int64


def test_lines_ending_in_a_carriage_return_alone_are_one_error_saying_so(tmp_path):
    # Read as one line, they were "line 1: non-numeric value in a 'v' statement".
    path = tmp_path / "mac.obj"
    path.write_bytes(F.CUBE.replace("\n", "\r").encode())
    with pytest.raises(ObjError, match="line 1: its lines end in a carriage return alone"):
        read_obj(path)


def test_crlf_and_tabs_parse_like_plain_text(tmp_path):
    plain = read_obj(_file(tmp_path, F.CUBE, "a.obj"))
    crlf = read_obj(_file(tmp_path, F.CUBE_CRLF_TABS, "b.obj"))
    for name in ("vertices", "texcoords", "normals", "face_offsets", "corners"):
        np.testing.assert_array_equal(getattr(crlf, name), getattr(plain, name))


def test_ngon_relative_indices_continuation_and_mixed_forms(tmp_path):
    obj = read_obj(_file(tmp_path, F.NGON))
    np.testing.assert_array_equal(obj.vertices, F.NGON_VERTICES)
    np.testing.assert_array_equal(obj.texcoords, F.NGON_TEXCOORDS)
    np.testing.assert_array_equal(obj.normals, [[0, 0, 1]])
    np.testing.assert_array_equal(obj.face_offsets, F.NGON_OFFSETS)
    np.testing.assert_array_equal(obj.corners, F.NGON_CORNERS)


def test_leading_blanks_and_bom_are_still_statements(tmp_path):
    text = "\ufeffv 0 0 0\n   v 1 0 0\n\tv 0 1 0\n  f 1 2 3\n"
    obj = read_obj(_file(tmp_path, text))
    np.testing.assert_array_equal(obj.vertices, [[0, 0, 0], [1, 0, 0], [0, 1, 0]])
    np.testing.assert_array_equal(obj.corners[:, 0], [0, 1, 2])


def test_fan_triangulation(tmp_path):
    tris, face = read_obj(_file(tmp_path, F.NGON)).triangles()
    # Pentagon (0..4) -> 3 fan triangles from corner 0; then three triangles as written.
    np.testing.assert_array_equal(tris, [[0, 1, 2], [0, 2, 3], [0, 3, 4], [5, 6, 7], [5, 6, 7], [0, 1, 2]])
    np.testing.assert_array_equal(face, [0, 0, 0, 1, 2, 3])
    assert tris.dtype == np.int32 and face.dtype == np.int64
    tris, face = read_obj(_file(tmp_path, F.CUBE)).triangles()
    np.testing.assert_array_equal(tris[:2], [[0, 3, 2], [0, 2, 1]])
    np.testing.assert_array_equal(face, np.repeat(np.arange(6), 2))


def test_vertex_normals_of_the_cube_point_out_of_its_corners(tmp_path):
    # Each cube corner meets three sides, so the mean of their normals is the corner's sign vector / sqrt 3.
    normals = read_obj(_file(tmp_path, F.CUBE)).vertex_normals()
    np.testing.assert_allclose(normals, (2 * F.CUBE_VERTICES - 1) / np.sqrt(3), atol=1e-15)


def test_vertex_normals_none_without_vn_and_zero_when_unused(tmp_path):
    assert read_obj(_file(tmp_path, F.COLOURED, "c.obj")).vertex_normals() is None
    text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 5 5 5\nvn 0 0 2\nf 1//1 2//1 3//1\n"
    normals = read_obj(_file(tmp_path, text)).vertex_normals()
    np.testing.assert_array_equal(normals, [[0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 0, 0]])


# ------------------------------------------------------------------ writing


@pytest.mark.parametrize("text", [F.CUBE, F.CUBE_CRLF_TABS, F.NGON, F.COLOURED], ids=["cube", "crlf", "ngon", "rgb"])
def test_round_trip_keeps_every_statement(tmp_path, text):
    src = _file(tmp_path, text)
    obj = read_obj(src)
    write_obj(tmp_path / "out.obj", obj, obj.vertices)
    assert _statements((tmp_path / "out.obj").read_text()) == _statements(text)


def test_new_vertices_and_normals_keep_the_structure(tmp_path, rng):
    obj = read_obj(_file(tmp_path, F.CUBE))
    vertices = rng.normal(size=(8, 3))
    normals = rng.normal(size=(8, 3))
    write_obj(tmp_path / "out.obj", obj, vertices, normals)
    before, after = _statements(F.CUBE), _statements((tmp_path / "out.obj").read_text())
    # Everything but v / vn is unchanged and in place; faces keep v and vt, and vn becomes v.
    strip = [(k, tuple((c[0], c[1]) for c in p)) if k == "f" else (k, p) for k, p in _without(before, "v", "vn")]
    assert [(k, tuple((c[0], c[1]) for c in p)) if k == "f" else (k, p) for k, p in _without(after, "v", "vn")] == strip
    assert all(c[2] == c[0] for k, p in after if k == "f" for c in p)
    back = read_obj(tmp_path / "out.obj")
    np.testing.assert_allclose(back.vertices, vertices, rtol=1e-8, atol=1e-300)
    np.testing.assert_allclose(back.normals, normals, rtol=1e-8, atol=1e-300)
    np.testing.assert_array_equal(back.corners[:, :2], F.CUBE_CORNERS[:, :2])
    np.testing.assert_array_equal(back.face_offsets, F.CUBE_OFFSETS)


def test_new_normals_on_faces_without_vt_and_without_vn(tmp_path):
    obj = read_obj(_file(tmp_path, F.NGON))
    write_obj(tmp_path / "out.obj", obj, obj.vertices, np.tile([0.0, 0.0, 1.0], (8, 1)))
    faces = [p for k, p in _statements((tmp_path / "out.obj").read_text()) if k == "f"]
    expected = [tuple((v + 1, vt + 1, v + 1) for v, vt, _ in F.NGON_CORNERS[a:b])
                for a, b in zip(F.NGON_OFFSETS[:-1], F.NGON_OFFSETS[1:])]
    assert faces == expected
    # The v lines keep their w.
    v_lines = [p for k, p in _statements((tmp_path / "out.obj").read_text()) if k == "v"]
    assert [p[3] if len(p) == 4 else None for p in v_lines] == F.NGON_W


def test_float32_values_round_trip_exactly(tmp_path, rng):
    obj = read_obj(_file(tmp_path, F.CUBE))
    scale = 10.0 ** rng.integers(-12, 12, size=(8, 3))
    vertices = (rng.normal(size=(8, 3)) * scale).astype(np.float32)
    write_obj(tmp_path / "out.obj", obj, vertices, vertices)
    back = read_obj(tmp_path / "out.obj")
    np.testing.assert_array_equal(back.vertices.astype(np.float32), vertices)
    np.testing.assert_array_equal(back.normals.astype(np.float32), vertices)


def test_writes_are_deterministic_and_header_is_comments(tmp_path, rng):
    obj = read_obj(_file(tmp_path, F.CUBE))
    vertices, normals = rng.normal(size=(8, 3)), rng.normal(size=(8, 3))
    write_obj(tmp_path / "a.obj", obj, vertices, normals, header="made by\nperlin_warp")
    write_obj(tmp_path / "b.obj", obj, vertices, normals, header="made by\nperlin_warp")
    a = (tmp_path / "a.obj").read_bytes()
    assert a == (tmp_path / "b.obj").read_bytes()
    assert a.startswith(b"# made by\n# perlin_warp\n# cube with seams\n")


def test_face_indices_of_any_size_are_written_in_decimal(tmp_path):
    # Indices are formatted in the kernels digit by digit: every length up to the largest index (2**31 - 2).
    obj = read_obj(_file(tmp_path, F.CUBE_PLAIN))
    big = np.array([10**k - 1 for k in range(1, 10)] + [10**k for k in range(0, 10)] + [2**31 - 2, 2**30, 77, 5])
    corners = np.stack([big, np.full(len(big), -1), big[::-1]], axis=1)[: 3 * (len(big) // 3)]
    made = objmod.ObjFile(obj.vertices, obj.texcoords, obj.normals, np.arange(0, len(corners) + 1, 3), corners,
                          _layout=obj_file.Layout.built([(obj_file.F, 0, len(corners) // 3)]))
    write_obj(tmp_path / "big.obj", made, obj.vertices)
    faces = [line.split()[1:] for line in (tmp_path / "big.obj").read_text().splitlines() if line.startswith("f ")]
    assert [c for face in faces for c in face] == [f"{v + 1}//{n + 1}" for v, _, n in corners.tolist()]
    with pytest.raises(ValueError, match="corners"):
        objmod.ObjFile(obj.vertices, obj.texcoords, obj.normals, np.arange(0, 4, 3), np.full((3, 3), 2**31))


def test_real_mesh_round_trip(tmp_path):
    src = os.path.join(os.path.dirname(__file__), "..", "data", "spider.obj")
    obj = read_obj(src)
    write_obj(tmp_path / "out.obj", obj, obj.vertices)
    with open(src) as f:
        written, read = _statements((tmp_path / "out.obj").read_text()), _statements(f.read())
    # Everything as it was, but the material library is named relative to the new folder.
    mtllib = [i for i, s in enumerate(read) if s[1:] and str(s[1]).startswith("mtllib")]
    assert mtllib and [s for i, s in enumerate(written) if i not in mtllib] == [s for i, s in enumerate(read) if i not in mtllib]
    for i in mtllib:
        name = written[i][1].split(None, 1)[1]
        assert os.path.samefile(tmp_path / name, os.path.join(os.path.dirname(src), read[i][1].split(None, 1)[1]))


def test_mtllib_is_kept_byte_for_byte_beside_the_input(tmp_path):
    (tmp_path / "cube.mtl").write_text("newmtl red\n")
    obj = read_obj(_file(tmp_path, F.CUBE))
    write_obj(tmp_path / "out.obj", obj, obj.vertices)
    assert (tmp_path / "out.obj").read_bytes() == F.CUBE.encode()


def test_bad_shapes_are_value_errors(tmp_path):
    obj = read_obj(_file(tmp_path, F.CUBE))
    with pytest.raises(ValueError, match="shape"):
        write_obj(tmp_path / "o.obj", obj, np.zeros((7, 3)))
    with pytest.raises(ValueError, match="normals"):
        write_obj(tmp_path / "o.obj", obj, np.zeros((8, 3)), np.zeros((8, 2)))
    with pytest.raises(ValueError, match="NaN"):
        write_obj(tmp_path / "o.obj", obj, np.full((8, 3), np.nan))


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs named pipes")
def test_a_path_that_is_not_a_regular_file_is_refused_and_left_alone(tmp_path):
    import stat

    obj = read_obj(_file(tmp_path, F.CUBE))
    pipe = tmp_path / "pipe.obj"
    os.mkfifo(pipe)
    with pytest.raises(ValueError, match="not a regular file"):
        write_obj(pipe, obj, obj.vertices)
    assert stat.S_ISFIFO(os.stat(pipe).st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mesh.obj", "pipe.obj"]  # no temporary left


@pytest.mark.parametrize("breaking", ["second batch", "replace"])
def test_failed_write_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch, breaking):
    from perlin_warp import _launch, obj_write

    obj = read_obj(_file(tmp_path, F.CUBE))
    out = tmp_path / "out.obj"
    out.write_bytes(b"previous content\n")

    def boom(*args, **kwargs):
        raise RuntimeError("simulated failure")

    if breaking == "replace":
        monkeypatch.setattr(obj_write.os, "replace", boom)  # everything written, then the rename fails
    else:
        # Batches of 8 units: the first batches are written to the temporary file, then a launch fails.
        monkeypatch.setattr(obj_write, "_BATCH", 8)
        launches = []
        launch_rows = _launch.launch_rows

        def fail_later(*args, **kwargs):
            launches.append(args[0])
            if len(launches) > 4:
                boom()
            launch_rows(*args, **kwargs)

        monkeypatch.setattr(_launch, "launch_rows", fail_later)
    with pytest.raises(RuntimeError, match="simulated"):
        write_obj(out, obj, obj.vertices)
    assert out.read_bytes() == b"previous content\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mesh.obj", "out.obj"]


# ------------------------------------------------------------------ errors


@pytest.mark.parametrize("text, line, words", [
    ("v 0 0 0\nv 1 0 0\nv 0 x 0\nf 1 2 3\n", 3, "non-numeric"),
    ("v 0 0 0\nv 1 0\nv 0 1 0\n", 2, "numbers"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\n# c\nf 1 2\n", 5, "at least 3"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 0 1 2\n", 5, "index 0"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", 4, "out of range"),
    ("v 0 0 0\nv 1 0 0\nf -1 -2 -3\nv 0 1 0\n", 3, "out of range"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/2 3/1\n", 5, "out of range"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0\n", 4, "numbers"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1/1 2//1 3/1/1\n", 6, "mix"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3.5\n", 4, "non-integer"),
    ("# nothing\ng empty\n", 2, "'v'"),
    ("", 1, "'v'"),
    ("v 1_0 0 0\n", 1, "non-numeric"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999\n", 4, "out of range"),
    ("v 0 0 0\r\nv 1 \\\r\n 0 0\r\nv 0 1 0 \\\r\n z\r\n", 4, "non-numeric"),
])
def test_errors_name_the_file_and_line(tmp_path, text, line, words):
    path = _file(tmp_path, text, "broken.obj")
    with pytest.raises(ObjError) as info:
        read_obj(path)
    message = str(info.value)
    assert "broken.obj" in message and f"line {line}" in message and words in message
    assert "\n" not in message


def test_missing_file_is_an_os_error(tmp_path):
    with pytest.raises(FileNotFoundError):
        read_obj(tmp_path / "nope.obj")


# ------------------------------------------------------------------ other readers


def _write_displaced(tmp_path, text):
    obj = read_obj(_file(tmp_path, text))
    vertices = obj.vertices * 2.0 + 0.5
    normals = np.tile([0.0, 0.0, 1.0], (obj.n_vertices, 1))
    out = tmp_path / "out.obj"
    write_obj(out, obj, vertices, normals)
    return out, vertices


def test_trimesh_loads_the_written_file(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    # Without vt, groups or materials trimesh has no reason to split vertices: counts match exactly.
    out, vertices = _write_displaced(tmp_path, F.CUBE_PLAIN)
    mesh = trimesh.load(out, process=False, force="mesh")
    assert len(mesh.vertices) == 8 and len(mesh.faces) == 12  # 6 quads, triangulated by trimesh
    np.testing.assert_allclose(mesh.vertices, vertices)
    # trimesh splits the full cube by material and at UV seams (one vertex per (v, vt) pair), so
    # only the distinct positions and the triangle count are comparable.
    out, vertices = _write_displaced(tmp_path, F.CUBE)
    mesh = trimesh.load(out, process=False, force="mesh")
    assert len(mesh.faces) == 12
    np.testing.assert_allclose(np.unique(mesh.vertices, axis=0), np.unique(vertices, axis=0))


def test_vtk_loads_the_written_file(tmp_path):
    pyvista = pytest.importorskip("pyvista")
    out, vertices = _write_displaced(tmp_path, F.CUBE_PLAIN)
    mesh = pyvista.read(out)
    assert mesh.n_points == 8 and mesh.n_cells == 6  # quads stay quads
    np.testing.assert_allclose(mesh.points, vertices, rtol=1e-6)  # VTK keeps float32 points
    # vtkOBJReader duplicates points at UV seams; the faces stay 6 quads and the positions the same.
    # Its GroupIds / MaterialIds cover the polygons only, not the l / p cells, which pyvista flags.
    out, vertices = _write_displaced(tmp_path, F.CUBE)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mesh = pyvista.read(out)
    assert mesh.faces.size // 5 == 6
    np.testing.assert_allclose(np.unique(mesh.points, axis=0), np.unique(vertices, axis=0), rtol=1e-6)


def test_meshio_loads_the_written_file(tmp_path):
    meshio = pytest.importorskip("meshio")
    # meshio requires as many vt as v (it stores vt as point data), so the fixture has no vt; it
    # keeps the v list as it is, so counts match exactly.
    out, vertices = _write_displaced(tmp_path, F.CUBE_NO_VT)
    mesh = meshio.read(out)
    assert len(mesh.points) == 8
    np.testing.assert_allclose(mesh.points, vertices)
    assert sum(len(c.data) for c in mesh.cells if c.type == "quad") == 6


def test_split_by_texcoords_and_triangle_obj_round_trip(tmp_path):
    # A quad whose right half uses other UVs at the shared edge: 2 v shared, 2 vt each.
    text = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 2 1 0\n" \
           "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvt 0.5 0\nvt 0.5 1\n" \
           "f 1/1 2/2 3/3 4/4\nf 2/5 5/2 6/3 3/6\n"
    path = tmp_path / "seam.obj"
    path.write_text(text)
    vertices, triangles, texcoords, normals = objmod.split_by_texcoords(objmod.read_obj(path))
    assert len(vertices) == 8 and normals is None  # v2 and v3 are split: two UVs each
    assert len(triangles) == 4
    # every triangle corner keeps the position and the UV it had in the file
    np.testing.assert_array_equal(vertices[triangles[0]], [[0, 0, 0], [1, 0, 0], [1, 1, 0]])
    np.testing.assert_array_equal(texcoords[triangles[2]], [[0.5, 0], [1, 0], [1, 1]])
    out = tmp_path / "tri.obj"
    objmod.write_obj(out, objmod.triangle_obj(vertices, triangles, texcoords), vertices, np.tile([0, 0, 1.0], (8, 1)))
    back = objmod.read_obj(out)
    np.testing.assert_array_equal(back.vertices, vertices)
    np.testing.assert_array_equal(back.texcoords, texcoords)
    np.testing.assert_array_equal(back.corners[:, 0], triangles.reshape(-1))
    np.testing.assert_array_equal(back.corners[:, 1], triangles.reshape(-1))
    np.testing.assert_array_equal(back.corners[:, 2], triangles.reshape(-1))


def test_the_split_names_each_triangles_face_and_each_vertexs_v(tmp_path):
    # What the CLI's topology-changing path reads from one triangulation, against the file's own: a concave
    # pentagon (not fanned from its first corner), a seam, and a line.
    from perlin_warp.obj_file import split_with_sources

    text = ("v 0 0 0\nv 2 0 0\nv 2 2 0\nv 1 0.5 0\nv 0 2 0\nv 3 0 0\nv 3 2 0\nv 5 5 5\n"
            "vt 0 0\nvt 1 0\nvt 0 1\n"
            "f 4/1 5/2 1/3 2/1 3/2\nf 2/2 6/1 7/3 3/3\nl 8 1\n")
    path = tmp_path / "mixed.obj"
    path.write_text(text)
    obj = objmod.read_obj(path)
    vertices, triangles, texcoords, normals, triangle_face, source_v = split_with_sources(obj)
    obj_triangles, obj_face = obj.triangles()
    np.testing.assert_array_equal(triangle_face, obj_face)
    np.testing.assert_array_equal(source_v[triangles], obj_triangles)  # each corner is a copy of the file's v there
    np.testing.assert_array_equal(vertices[triangles], obj.vertices[obj_triangles])
    np.testing.assert_array_equal(objmod.split_by_texcoords(obj)[1], triangles)


def test_unmappable_files_are_read_the_same(tmp_path, monkeypatch):
    # Pipes and some file systems cannot be memory-mapped: the reader reads the bytes instead.
    import mmap

    from perlin_warp import obj_read

    path = _file(tmp_path, F.NGON)
    mapped = read_obj(path)

    def refuse(*args, **kwargs):
        raise OSError("not mappable")

    monkeypatch.setattr(obj_read.mmap, "mmap", refuse)
    read = read_obj(path)
    for name in ("vertices", "texcoords", "normals", "face_offsets", "corners"):
        np.testing.assert_array_equal(getattr(read, name), getattr(mapped, name))
    write_obj(tmp_path / "out.obj", read, None)
    assert _statements((tmp_path / "out.obj").read_text()) == _statements(F.NGON)
    assert mmap.mmap is refuse  # (the patch was in effect)


def test_an_obj_made_from_arrays_writes_its_v_vt_and_f(tmp_path):
    vertices = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    made = objmod.ObjFile(vertices, np.array([[0.0, 0], [1, 0], [0, 1]]), np.zeros((0, 3)), np.array([0, 3]),
                          np.array([[0, 0, -1], [1, 1, -1], [2, 2, -1]]))
    write_obj(tmp_path / "m.obj", made, vertices)
    assert (tmp_path / "m.obj").read_text() == "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n"


def test_reading_and_writing_run_on_the_cpu_whatever_the_default_device(tmp_path, device):
    # The kernels work on the file's bytes in host memory; a CUDA default device must not move them.
    import warp as wp

    with wp.ScopedDevice(device):
        obj = read_obj(_file(tmp_path, F.CUBE))
        write_obj(tmp_path / "out.obj", obj, obj.vertices)
    np.testing.assert_array_equal(obj.vertices, F.CUBE_VERTICES)
    assert (tmp_path / "out.obj").read_bytes() == F.CUBE.encode()


def test_batches_and_copy_pieces_do_not_change_the_bytes(tmp_path, monkeypatch, rng):
    # Runs alternate (a material per face), comments are long: cut into many batches and tiny copy
    # pieces, the output is the same bytes.
    from perlin_warp import obj_write

    lines = [f"v {x:.4f} {y:.4f} {z:.4f}" for x, y, z in rng.normal(size=(40, 3))]
    for k in range(30):
        lines += [f"usemtl m{k % 4}", "# " + "x" * (k * 37), f"f {k + 1} {k + 2} {k + 3} # face {k}"]
    obj = read_obj(_file(tmp_path, "\n".join(lines) + "\n"))
    normals = rng.normal(size=(40, 3)).astype(np.float32)
    write_obj(tmp_path / "a.obj", obj, obj.vertices * 2, normals)
    monkeypatch.setattr(obj_write, "_BATCH", 5)
    monkeypatch.setattr(obj_write, "_COPY_PIECE", 7)
    write_obj(tmp_path / "b.obj", obj, obj.vertices * 2, normals)
    assert (tmp_path / "a.obj").read_bytes() == (tmp_path / "b.obj").read_bytes()
    back = read_obj(tmp_path / "b.obj")
    np.testing.assert_array_equal(back.vertices, obj.vertices * 2)
    np.testing.assert_array_equal(back.normals.astype(np.float32), normals)
    kept = [line for line in (tmp_path / "b.obj").read_text().splitlines() if line.split()[0] not in ("v", "vn")]
    expected = [line for line in lines if line.split()[0] != "v"]
    for k in range(30):  # faces get the new normals, their comments stay
        expected[3 * k + 2] = f"f {k + 1}//{k + 1} {k + 2}//{k + 2} {k + 3}//{k + 3} # face {k}"
    assert kept == expected


def test_an_inconsistent_obj_is_refused_before_any_kernel_runs(tmp_path):
    obj = read_obj(_file(tmp_path, F.CUBE))
    broken = objmod.ObjFile(obj.vertices, obj.texcoords, obj.normals, obj.face_offsets + 1, obj.corners,
                            _layout=obj._layout, _path=obj._path)
    with pytest.raises(ValueError, match="face_offsets"):
        write_obj(tmp_path / "o.obj", broken, obj.vertices)
    short = objmod.ObjFile(obj.vertices[:4], obj.texcoords, obj.normals, obj.face_offsets, obj.corners,
                           _layout=obj._layout, _path=obj._path)
    with pytest.raises(ValueError, match="beyond"):
        write_obj(tmp_path / "o.obj", short, obj.vertices[:4])
    assert not (tmp_path / "o.obj").exists()


def test_same_bytes_on_any_number_of_cores(tmp_path, monkeypatch, rng):
    # Chunks depend on the core count; what is read and written must not.
    from perlin_warp import _launch, obj_read

    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in rng.normal(size=(3000, 3)).tolist()]
    lines += [f"f {a} {b} {c}" for a, b, c in rng.integers(1, 3001, size=(6000, 3))]
    src = _file(tmp_path, "\n".join(lines) + "\n")
    monkeypatch.setattr(obj_read, "_PIECE", 4096)  # many pieces even for a small file
    normals = rng.normal(size=(3000, 3)).astype(np.float32)
    results = []
    for threads in (1, 2, 3, 16):
        monkeypatch.setattr(_launch, "cpu_threads", lambda threads=threads: threads)
        obj = read_obj(src)
        out = tmp_path / f"out{threads}.obj"
        write_obj(out, obj, obj.vertices * 3.0, normals)
        results.append((obj.vertices.tobytes(), obj.corners.tobytes(), out.read_bytes()))
    assert all(r == results[0] for r in results[1:])
    np.testing.assert_array_equal(np.frombuffer(results[0][0]).reshape(-1, 3),
                                  [[float(t) for t in line.split()[1:]] for line in lines[:3000]])


@pytest.mark.parametrize("token", ["nan", "inf", "-Infinity"])
def test_a_non_finite_colour_is_refused_with_its_line(tmp_path, token):
    # NaN marks a value a 'v' line does not have (a shorter line in a coloured file): a written one could
    # not be kept by the rewrite (it lost its token and left a 5-number line).
    path = tmp_path / "c.obj"
    path.write_text(f"v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 0 1 0 {token} 1 1\nf 1 2 3\n")
    with pytest.raises(ObjError, match=f"line 3: a 'v' value after x y z .* is '{token}'"):
        read_obj(str(path))


def test_colours_on_some_v_lines_only_still_read(tmp_path):
    path = tmp_path / "m.obj"
    path.write_text("v 0 0 0 1 0 0\nv 1 0 0\nv 0 1 0 0.5 0.5 0.5\nf 1 2 3\n")
    obj = read_obj(str(path))
    np.testing.assert_array_equal(obj._v_extra[[0, 2]], [[1, 0, 0], [0.5, 0.5, 0.5]])
    assert np.isnan(obj._v_extra[1]).all()  # the line without colours
