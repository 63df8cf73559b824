"""PLY files of polygons through the command: faces of varying corner counts, kept as polygons, their numbers kept.

Blender's PLY export writes a mesh of triangles and quads as a binary file
whose face lists vary in length; trimesh's reader refused such a file, or
(where the lengths added up) read it misaligned. Every input here is built
byte by byte (struct), and every output is read back by the small PLY reader
below (a Python loop over rows, nothing of the code under test) or with
trimesh where the file's lists do not vary.
"""

import struct

import numpy as np
import pytest
import trimesh

from perlin_warp.cli import main

FAST = ["--device", "cpu", "-q"]
_CODES = {"char": "b", "uchar": "B", "short": "h", "ushort": "H", "int": "i", "uint": "I", "float": "f",
          "double": "d", "int8": "b", "uint8": "B", "int16": "h", "uint16": "H", "int32": "i", "uint32": "I",
          "float32": "f", "float64": "d"}


def run(*argv):
    return main([str(a) for a in argv])


# --------------------------------------------------------------------------- PLY, written and read here


def ply_file(path, points, faces, face_numbers=(), *, big_endian=False, count="uchar", index="int", extra=b"",
             vertex_type="float", texcoords=None):
    """A binary PLY of ``points`` and polygon ``faces`` (lists of corners), with per-face ``face_numbers``.

    ``face_numbers``: [(name, type, values)], one value per face, after the
    index list; ``texcoords``: per face, a flat list of (u, v) per corner
    (a ``texcoord`` list of floats, as MeshLab writes it).
    """
    order = ">" if big_endian else "<"
    header = ["ply", f"format binary_{'big' if big_endian else 'little'}_endian 1.0",
              f"element vertex {len(points)}", *[f"property {vertex_type} {c}" for c in "xyz"],
              f"element face {len(faces)}", f"property list {count} {index} vertex_indices"]
    if texcoords is not None:
        header.append(f"property list {count} float texcoord")
    header += [f"property {kind} {name}" for name, kind, _ in face_numbers]
    header.append("end_header\n")
    body = b"".join(struct.pack(order + 3 * _CODES[vertex_type], *p) for p in points)
    for i, face in enumerate(faces):
        body += struct.pack(order + _CODES[count], len(face)) + struct.pack(order + _CODES[index] * len(face), *face)
        if texcoords is not None:
            body += struct.pack(order + _CODES[count], len(texcoords[i]))
            body += struct.pack(order + "f" * len(texcoords[i]), *texcoords[i])
        for _, kind, values in face_numbers:
            body += struct.pack(order + _CODES[kind], values[i])
    path.write_bytes("\n".join(header).encode() + body + extra)
    return path


def read_ply(path):
    """``{element: {"properties": [(name, spelled)], "rows": [[values per property]]}}`` of an ASCII or binary PLY."""
    data = path.read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    lines = data[:end].decode().splitlines()
    fmt = lines[1].split()[1]
    elements = {}
    for line in lines[2:]:
        words = line.split()
        if words[0] == "element":
            current = elements[words[1]] = {"size": int(words[2]), "properties": [], "rows": []}
        elif words[0] == "property":
            current["properties"].append((words[-1], words[1:-1]))
    if fmt == "ascii":
        numbers = data[end:].split()
        at = 0
        for element in elements.values():
            for _ in range(element["size"]):
                row = []
                for _, spelled in element["properties"]:
                    if spelled[0] == "list":
                        k = int(numbers[at])
                        row.append([float(x) for x in numbers[at + 1:at + 1 + k]])
                        at += 1 + k
                    else:
                        row.append(float(numbers[at]))
                        at += 1
                element["rows"].append(row)
        return elements
    order = "<" if fmt == "binary_little_endian" else ">"
    at = end
    for element in elements.values():
        for _ in range(element["size"]):
            row = []
            for _, spelled in element["properties"]:
                if spelled[0] == "list":
                    code = _CODES[spelled[1]]
                    (k,) = struct.unpack_from(order + code, data, at)
                    at += struct.calcsize(code)
                    item = _CODES[spelled[2]]
                    row.append(list(struct.unpack_from(order + item * k, data, at)))
                    at += struct.calcsize(item) * k
                else:
                    code = _CODES[spelled[0]]
                    row.append(struct.unpack_from(order + code, data, at)[0])
                    at += struct.calcsize(code)
            element["rows"].append(row)
    assert at == len(data), "bytes after the last element"
    return elements


def column(element, name):
    names = [p[0] for p in element["properties"]]
    return [row[names.index(name)] for row in element["rows"]]


# A flat strip: a quad, a triangle, a pentagon and a concave quad (a dart, listed from beside its reflex
# corner: the first corner's fan crosses its outside), on z = 0.
POINTS = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (2, 0, 0), (3, 0, 0), (3.5, 0.5, 0), (3, 1, 0), (2, 1, 0),
          (4.6, 0, 0), (5.1, 0.9, 0), (4.7, 0.5, 0), (4.1, 0.5, 0)]
FACES = [[0, 1, 2, 3], [1, 4, 2], [4, 5, 6, 7, 8], [9, 10, 12, 11]]  # (11: the dart's reflex corner)
QUALITY = [0.5, 1.25, -2.0, 7.0]
LABEL = [3, 1, 4, 1]


def strip(tmp_path, **kwargs):
    numbers = [("quality", "float", QUALITY), ("label", "uchar", LABEL)]
    return ply_file(tmp_path / "strip.ply", POINTS, FACES, numbers, **kwargs)


def test_trimesh_misreads_these_files(tmp_path):
    # The premise: the strip's corner counts (4, 3, 5, 4) add up to 4 a row, and its rows to four of the first
    # row's length, so trimesh reads rows of 4 corners out of step (faces that are none of the file's). Rows
    # that do not add up it refuses.
    def misread(path):
        faces = trimesh.load(path, process=False).faces.tolist()
        return not all(any(set(t) <= set(f) for f in FACES) for t in faces)

    assert misread(strip(tmp_path))
    assert misread(ply_file(tmp_path / "s.ply", POINTS, FACES))
    with pytest.raises(ValueError, match="unexpected length"):
        trimesh.load(ply_file(tmp_path / "t.ply", POINTS, FACES[:2]), process=False)


@pytest.mark.parametrize("big_endian", [False, True])
@pytest.mark.parametrize("count, index", [("uchar", "int"), ("ushort", "uint"), ("char", "int")])
def test_polygons_of_varying_corners_are_kept_as_read(tmp_path, big_endian, count, index):
    source = strip(tmp_path, big_endian=big_endian, count=count, index=index)
    out = tmp_path / "out.ply"
    assert run("displace", source, out, "--amplitude", "0", *FAST) == 0
    written = read_ply(out)
    face = written["face"]
    assert face["size"] == len(FACES)
    assert column(face, "vertex_indices") == FACES
    assert np.array_equal(np.float32(column(face, "quality")), np.float32(QUALITY))
    assert column(face, "label") == LABEL
    vertex = written["vertex"]
    positions = np.array([column(vertex, c) for c in "xyz"]).T
    assert np.array_equal(positions, np.float32(POINTS))
    # every vertex of the flat strip faces up, the dart's included (its first-corner fan turns one over)
    normals = np.array([column(vertex, c) for c in ("nx", "ny", "nz")]).T
    assert np.allclose(normals, [0, 0, 1], atol=1e-6), normals


def test_lengths_that_add_up_are_read_row_by_row(tmp_path):
    # Counts 4, 3, 5, 4 average 4: trimesh read rows of 4 bytes out of step (garbage indices).
    source = ply_file(tmp_path / "s.ply", POINTS, FACES)
    assert len(source.read_bytes()) - source.read_bytes().index(b"end_header\n") - 11 == 13 * 12 + 4 * (1 + 4 * 4)
    out = tmp_path / "out.obj"
    assert run("displace", source, out, "--amplitude", "0", *FAST) == 0
    faces = [[int(w.split("/")[0]) - 1 for w in line.split()[1:]] for line in out.read_text().splitlines()
             if line.startswith("f ")]
    assert len(faces) == sum(len(f) - 2 for f in FACES)
    # each triangle lies inside one of the file's polygons (its corners are that polygon's)
    assert all(any(set(t) <= set(f) for f in FACES) for t in faces)


def test_subdivision_carries_each_polygons_numbers_to_its_triangles(tmp_path):
    source = strip(tmp_path)
    out = tmp_path / "out.ply"
    assert run("displace", source, out, "--amplitude", "0", "--subdivide", "1", *FAST) == 0
    face = read_ply(out)["face"]
    quality, label = np.float32(column(face, "quality")), column(face, "label")
    assert face["size"] == 4 * sum(len(f) - 2 for f in FACES)
    for q, lab, polygon in zip(QUALITY, LABEL, FACES):
        mine = quality == np.float32(q)
        assert mine.sum() == 4 * (len(polygon) - 2)
        assert {label[i] for i in np.flatnonzero(mine)} == {lab}


def test_a_list_cut_short_is_one_error_and_no_output(tmp_path, capsys):
    whole = strip(tmp_path).read_bytes()
    source = tmp_path / "cut.ply"
    source.write_bytes(whole[:-12])  # inside the last face's list
    out = tmp_path / "out.ply"
    assert run("displace", source, out, *FAST) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "declares 4 faces but the file ends in row 3" in err, err
    assert not out.exists()


def test_more_rows_declared_than_the_file_could_hold_is_one_error(tmp_path, capsys):
    # (refused before anything the size of the declared rows is made)
    source = strip(tmp_path)
    data = source.read_bytes().replace(b"element face 4\n", b"element face 1000000000000\n")
    source.write_bytes(data)
    assert run("displace", source, tmp_path / "out.ply", *FAST) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "declares 1000000000000 faces but the file ends inside them" in err, err


def test_a_negative_row_count_is_one_error(tmp_path, capsys):
    source = strip(tmp_path)
    source.write_bytes(source.read_bytes().replace(b"element face 4\n", b"element face -1\n"))
    assert run("displace", source, tmp_path / "out.ply", *FAST) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not a valid PLY file: its header declares -1 faces" in err, err


def test_a_negative_count_is_one_error(tmp_path, capsys):
    source = ply_file(tmp_path / "neg.ply", POINTS, FACES, count="char")
    data = bytearray(source.read_bytes())
    data[data.index(b"end_header\n") + 11 + 13 * 12] = 0xFF  # the first face's count: -1
    source.write_bytes(bytes(data))
    assert run("displace", source, tmp_path / "out.ply", *FAST) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "row 0 of its 'face' element has a negative list length" in err, err


def test_bytes_after_the_last_element_are_an_error(tmp_path, capsys):
    source = strip(tmp_path, extra=b"\0\0\0")
    assert run("displace", source, tmp_path / "out.ply", *FAST) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "3 bytes follow its last element" in err, err


def test_an_index_beyond_the_vertices_is_an_error(tmp_path, capsys):
    source = ply_file(tmp_path / "bad.ply", POINTS, [[0, 1, 2, 3], [1, 4, 99]])
    assert run("displace", source, tmp_path / "out.ply", *FAST) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "faces refer to vertex 99, but the mesh has 13 vertices" in err, err


def test_per_corner_texture_coordinates_follow_the_triangles(tmp_path):
    # u, v = x, y at every corner: each OBJ corner's vt is its vertex's x, y, whichever triangle holds it.
    uv = [[c for i in f for c in POINTS[i][:2]] for f in FACES]
    source = ply_file(tmp_path / "uv.ply", POINTS, FACES, texcoords=uv)
    out = tmp_path / "out.obj"
    assert run("displace", source, out, "--amplitude", "0", *FAST) == 0
    lines = out.read_text().splitlines()
    v = [list(map(float, s.split()[1:4])) for s in lines if s.startswith("v ")]
    vt = [list(map(float, s.split()[1:3])) for s in lines if s.startswith("vt ")]
    corners = [c.split("/") for s in lines if s.startswith("f ") for c in s.split()[1:]]
    assert len(corners) == 3 * sum(len(f) - 2 for f in FACES)
    for c in corners:
        assert np.allclose(vt[int(c[1]) - 1], v[int(c[0]) - 1][:2], atol=1e-6)


def test_an_ascii_file_of_polygons_is_written_as_polygons(tmp_path):
    # A 300-gon's length does not fit the declared uchar count: the written count type is widened.
    ring = [(float(np.cos(t)), float(np.sin(t)), 0.0) for t in np.linspace(0, 2 * np.pi, 300, endpoint=False)]
    points = [*ring, (3, 0, 0), (4, 0, 0), (4, 1, 0)]
    faces = [list(range(300)), [300, 301, 302]]
    text = ["ply", "format ascii 1.0", f"element vertex {len(points)}", "property float x", "property float y",
            "property float z", "element face 2", "property list uchar int vertex_indices", "property int part",
            "end_header"]
    text += ["%r %r %r" % p for p in points] + [f"{len(f)} {' '.join(map(str, f))} {i + 5}" for i, f in enumerate(faces)]
    source = tmp_path / "ring.ply"
    source.write_text("\n".join(text) + "\n")
    out = tmp_path / "out.ply"
    assert run("displace", source, out, "--amplitude", "0", *FAST) == 0
    written = read_ply(out)
    assert dict(written["face"]["properties"])["vertex_indices"] == ["list", "uint", "int"]
    assert column(written["face"], "vertex_indices") == faces
    assert column(written["face"], "part") == [5, 6]


def test_binary_quads_stay_quads(tmp_path):
    # Lists of one length are trimesh's to read (a structured array); the quads are written back as quads,
    # with their numbers, where they were written as triangles without them.
    points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (2, 0, 0), (2, 1, 0)]
    quads = [[0, 1, 2, 3], [1, 4, 5, 2]]
    source = ply_file(tmp_path / "quads.ply", points, quads, [("quality", "float", [1.5, 2.5])])
    out = tmp_path / "out.ply"
    assert run("displace", source, out, "--amplitude", "0", *FAST) == 0
    face = read_ply(out)["face"]
    assert column(face, "vertex_indices") == quads
    assert column(face, "quality") == [1.5, 2.5]
    # and trimesh reads the output as it read the input
    assert np.array_equal(trimesh.load(out, process=False).faces, trimesh.load(source, process=False).faces)


def test_a_concave_binary_quad_is_not_turned_over(tmp_path):
    # The dart alone, listed from beside its reflex corner, as a binary file of one list length (trimesh's
    # read): its first-corner fan inverts a triangle, and the vertex it alone holds pointed down.
    dart = [(0.1, 0.5, 0), (0, 0, 0), (0.5, 0.9, 0), (-0.5, 0.5, 0)]  # (0: the reflex corner)
    source = ply_file(tmp_path / "dart.ply", dart, [[1, 2, 3, 0]])
    out = tmp_path / "out.ply"
    assert run("displace", source, out, "--amplitude", "0", *FAST) == 0
    vertex = read_ply(out)["vertex"]
    normals = np.array([column(vertex, c) for c in ("nx", "ny", "nz")]).T
    assert np.allclose(np.abs(normals[:, 2]), 1, atol=1e-6)
    assert (np.sign(normals[:, 2]) == np.sign(normals[0, 2])).all(), normals


def test_polygon_face_colours_follow_their_triangles(tmp_path):
    # trimesh keeps one face colour per file row as it splits polygons: two colours for four triangles,
    # which the GLB writer and the subdivision read as the triangles' (a crash).
    text = ("ply\nformat ascii 1.0\nelement vertex 6\nproperty float x\nproperty float y\nproperty float z\n"
            "element face 2\nproperty list uchar int vertex_indices\nproperty uchar red\nproperty uchar green\n"
            "property uchar blue\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n2 0 0\n2 1 0\n"
            "4 0 1 2 3 255 0 0\n4 1 4 5 2 0 0 255\n")
    source = tmp_path / "quads.ply"
    source.write_text(text)
    kept, glb, finer = tmp_path / "kept.ply", tmp_path / "out.glb", tmp_path / "finer.ply"
    assert run("displace", source, kept, "--amplitude", "0", *FAST) == 0
    face = read_ply(kept)["face"]
    assert column(face, "vertex_indices") == [[0, 1, 2, 3], [1, 4, 5, 2]]
    assert [column(face, c) for c in ("red", "green", "blue")] == [[255, 0], [0, 0], [0, 255]]
    assert run("displace", source, glb, "--amplitude", "0", *FAST) == 0
    assert len(trimesh.load(glb, force="mesh").faces) == 4
    assert run("displace", source, finer, "--amplitude", "0", "--subdivide", "1", *FAST) == 0
    face = read_ply(finer)["face"]
    assert [name for name, _ in face["properties"]] == ["vertex_indices", "red", "green", "blue"]
    x = np.array([np.mean([read_ply(finer)["vertex"]["rows"][i][0] for i in f]) for f in column(face, "vertex_indices")])
    red, blue = np.array(column(face, "red")), np.array(column(face, "blue"))
    assert len(x) == 16
    assert (red[x < 1] == 255).all() and (blue[x < 1] == 0).all()  # the first quad's triangles
    assert (red[x > 1] == 0).all() and (blue[x > 1] == 255).all()


SQUARE = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
USHORT_COLOURS = [(1000, 2000, 3000), (65535, 0, 12345), (300, 301, 302), (40000, 50000, 60000)]


def ushort_colours_ply(tmp_path):
    """A binary PLY of a square of two triangles with 16-bit colours (``USHORT_COLOURS``)."""
    header = ["ply", "format binary_little_endian 1.0", "element vertex 4", "property float x", "property float y",
              "property float z", "property ushort red", "property ushort green", "property ushort blue",
              "element face 2", "property list uchar int vertex_indices", "end_header\n"]
    body = b"".join(struct.pack("<3f3H", *p, *c) for p, c in zip(SQUARE, USHORT_COLOURS))
    body += b"".join(struct.pack("<B3i", 3, *f) for f in ([0, 1, 2], [0, 2, 3]))
    source = tmp_path / "c.ply"
    source.write_bytes("\n".join(header).encode() + body)
    return source


def test_16_bit_colours_survive_subdivision(tmp_path):
    # trimesh's visual holds colours as RGBA bytes: subdivided, ushort colours came out uchar, an alpha added.
    source = ushort_colours_ply(tmp_path)
    out = tmp_path / "out.ply"
    assert run("displace", source, out, "--amplitude", "0", "--subdivide", "1", *FAST) == 0
    vertex = read_ply(out)["vertex"]
    declared = dict(vertex["properties"])
    assert [declared.get(c) for c in ("red", "green", "blue", "alpha")] == [["ushort"]] * 3 + [None]
    xyz = np.array([column(vertex, c) for c in "xyz"]).T
    rgb = np.array([column(vertex, c) for c in ("red", "green", "blue")]).T
    for p, c in zip(SQUARE, USHORT_COLOURS):  # the file's vertices keep theirs exactly
        assert rgb[np.flatnonzero((xyz == p).all(axis=1))[0]].tolist() == list(c)
    # the midpoint of the edge 0-2 holds the mean of its ends, rounded
    mid = np.flatnonzero(np.isclose(xyz, [0.5, 0.5, 0]).all(axis=1))[0]
    assert np.abs(rgb[mid] - (np.array(USHORT_COLOURS[0]) + USHORT_COLOURS[2]) / 2).max() <= 0.5


def test_16_bit_colours_reach_an_obj_as_fractions(tmp_path):
    # An OBJ output wrote trimesh's bytes: 16-bit colours rounded to 1/255.
    source = ushort_colours_ply(tmp_path)
    out = tmp_path / "out.obj"
    assert run("displace", source, out, "--amplitude", "0", *FAST) == 0
    numbers = np.array([line.split()[1:] for line in out.read_text().splitlines() if line.startswith("v ")], float)
    np.testing.assert_allclose(numbers[:, 3:], np.array(USHORT_COLOURS) / 65535, rtol=0, atol=1e-15)


def test_an_off_of_polygons_stays_polygons(tmp_path, capsys):
    text = "OFF\n6 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n2 0 0\n2 1 0\n4 0 1 2 3\n4 1 4 5 2\n"
    source = tmp_path / "q.off"
    source.write_text(text)
    out = tmp_path / "out.off"
    assert run("displace", source, out, "--amplitude", "0", "--device", "cpu") == 0
    assert out.read_text().splitlines()[1] == "6 2 0"
    assert [line.split() for line in out.read_text().splitlines()[-2:]] == [["4", "0", "1", "2", "3"],
                                                                           ["4", "1", "4", "5", "2"]]
    assert "6 vertices, 2 faces" in capsys.readouterr().out
    finer = tmp_path / "finer.off"  # a new topology: triangles
    assert run("displace", source, finer, "--amplitude", "0", "--subdivide", "1", *FAST) == 0
    rows = finer.read_text().splitlines()
    assert rows[1].split()[1] == "16" and all(r.startswith("3 ") for r in rows[-16:])


def test_varying_faces_beside_an_edge_element(tmp_path):
    # trimesh's translation of the elements took the edges for a path's: its arguments refused the mesh.
    points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (2, 0, 0.2), (2, 1, 0.1)]
    faces = [[0, 1, 2, 3], [1, 4, 5], [1, 5, 2]]
    header = ["ply", "format binary_little_endian 1.0", "element vertex 6", "property float x", "property float y",
              "property float z", "element face 3", "property list uchar int vertex_indices", "element edge 1",
              "property int vertex1", "property int vertex2", "end_header\n"]
    body = b"".join(struct.pack("<3f", *p) for p in points)
    body += b"".join(struct.pack("<B", len(f)) + struct.pack(f"<{len(f)}i", *f) for f in faces) + struct.pack("<2i", 0, 1)
    source = tmp_path / "e.ply"
    source.write_bytes("\n".join(header).encode() + body)
    out = tmp_path / "out.ply"
    assert run("displace", source, out, "--amplitude", "0", *FAST) == 0
    written = read_ply(out)
    assert column(written["face"], "vertex_indices") == faces
    assert written["edge"]["rows"] == [[0, 1]]


def test_polygons_with_texture_coordinates_and_face_colours_are_not_said_to_lose_them(tmp_path, capsys):
    # Beside texture coordinates trimesh also files face colours as a per-polygon 'color' attribute: it was
    # said to be left out (kept topology) or out of step (a new topology), while red, green, blue were written.
    text = ("ply\nformat ascii 1.0\nelement vertex 6\nproperty float x\nproperty float y\nproperty float z\n"
            "property float s\nproperty float t\nelement face 2\nproperty list uchar int vertex_indices\n"
            "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n"
            "0 0 0 0 0\n1 0 0 0.5 0\n1 1 0 0.5 1\n0 1 0 0 1\n2 0 0 1 0\n2 1 0 1 1\n"
            "4 0 1 2 3 255 0 0\n4 1 4 5 2 0 0 255\n")
    source = tmp_path / "q.ply"
    source.write_text(text)
    for extra in ([], ["--subdivide", "1"]):
        out = tmp_path / "out.ply"
        assert run("displace", source, out, "--amplitude", "0", *extra, "--device", "cpu") == 0
        err = capsys.readouterr().err
        assert "'color'" not in err, err
        face = read_ply(out)["face"]
        assert set(column(face, "red")) == {0, 255} and len(column(face, "red")) == (2 if not extra else 16)


def test_a_mask_of_16_bit_colours_reads_them_as_written(tmp_path):
    # --mask red took trimesh's bytes: 16-bit values quantised to 1/255 (1000 / 65535 read as 4 / 255).
    source = ushort_colours_ply(tmp_path)
    heights = {}
    for mask in (None, "red"):
        out = tmp_path / f"{mask}.ply"
        extra = [] if mask is None else ["--mask", mask]
        assert run("displace", source, out, "--absolute", "--amplitude", "0.1", "--feature-size", "0.7",
                   "--no-antialias", *extra, *FAST) == 0
        heights[mask] = np.array(column(read_ply(out)["vertex"], "height"))
    red = np.array([c[0] for c in USHORT_COLOURS]) / 65535
    np.testing.assert_allclose(heights["red"], heights[None] * red, rtol=1e-6, atol=1e-9)


def test_vertex_and_face_lists_of_varying_length_are_written_back(tmp_path):
    # The face element's were; the vertex element's were left out ("cannot be written back as read").
    points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (2, 0, 0), (2, 1, 0)]
    faces = [[0, 1, 2, 3], [1, 4, 5], [1, 5, 2]]
    header = ["ply", "format binary_little_endian 1.0", "element vertex 6", "property float x", "property float y",
              "property float z", "property list uchar int nbrs", "element face 3",
              "property list uchar int vertex_indices", "property list uchar int tags", "end_header\n"]
    body = b"".join(struct.pack("<3fB", *p, i % 3) + struct.pack(f"<{i % 3}i", *range(i % 3))
                    for i, p in enumerate(points))
    body += b"".join(struct.pack("<B", len(f)) + struct.pack(f"<{len(f)}i", *f) + struct.pack("<B", i)
                     + struct.pack(f"<{i}i", *range(i)) for i, f in enumerate(faces))
    source = tmp_path / "lists.ply"
    source.write_bytes("\n".join(header).encode() + body)
    out = tmp_path / "out.ply"
    assert run("displace", source, out, "--amplitude", "0", *FAST) == 0
    written = read_ply(out)
    assert column(written["vertex"], "nbrs") == [list(range(i % 3)) for i in range(6)]
    assert column(written["face"], "tags") == [list(range(i)) for i in range(3)]


def test_triangles_beside_an_element_with_no_bytes_are_read_as_trimesh_reads_them(tmp_path):
    # trimesh drops a trailing list element the file holds no bytes of; the reader of varying lists refused it.
    header = ["ply", "format binary_little_endian 1.0", "element vertex 4", "property float x", "property float y",
              "property float z", "element face 2", "property list uchar int vertex_indices", "element material 3",
              "property list uchar int foo", "end_header\n"]
    body = struct.pack("<12f", *[c for p in SQUARE for c in p]) + struct.pack("<B3iB3i", 3, 0, 1, 2, 3, 0, 2, 3)
    source = tmp_path / "t.ply"
    source.write_bytes("\n".join(header).encode() + body)
    assert run("displace", source, tmp_path / "out.ply", *FAST) == 0


@pytest.mark.parametrize("kind", ["off", "ply"])
def test_face_colours_of_rows_of_under_3_corners_do_not_shift(tmp_path, capsys, kind):
    # A red quad and a blue row of 2 corners: trimesh drops the short row and splits the quad into 2
    # triangles, as many as the rows, so the rows were taken for the triangles: the quad's second one blue.
    if kind == "off":
        text = "OFF\n5 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n2 0 0\n4 0 1 2 3 255 0 0\n2 1 4 0 0 255\n"
    else:
        text = ("ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\nproperty float z\n"
                "element face 2\nproperty list uchar int vertex_indices\nproperty uchar red\nproperty uchar green\n"
                "property uchar blue\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n2 0 0\n4 0 1 2 3 255 0 0\n2 1 4 0 0 255\n")
    source = tmp_path / f"in.{kind}"
    source.write_text(text)
    out = tmp_path / "out.ply"
    assert run("displace", source, out, "--amplitude", "0", "--subdivide", "1", "--device", "cpu") == 0
    face = read_ply(out)["face"]
    assert len(column(face, "red")) == 8 and set(column(face, "red")) == {255} and set(column(face, "blue")) == {0}
    if kind == "off":
        assert "1 face row of fewer than 3 corners (lines, points): left out" in capsys.readouterr().err


@pytest.mark.parametrize("binary", [True, False])
def test_face_rows_of_fewer_than_3_corners_are_said_to_be_left_out(tmp_path, capsys, binary):
    # They were taken without a word (an OFF's were said): a binary file whose header declares one vertex too many
    # reads its first face's bytes as that vertex and the face as 0 corners, and that went unsaid too.
    points = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)]
    faces = [[0, 2, 1], [0, 1], [0, 1, 3], [], [1, 2, 3]]
    if binary:
        source = ply_file(tmp_path / "short.ply", points, faces)
    else:
        source = tmp_path / "short.ply"
        source.write_text("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
                          "property float z\nelement face 5\nproperty list uchar int vertex_indices\nend_header\n"
                          + "".join("%d %d %d\n" % p for p in points)
                          + "".join(" ".join(map(str, [len(f), *f])) + "\n" for f in faces))
    assert run("displace", source, tmp_path / "out.obj", "--amplitude", "0", *FAST) == 0
    assert (f"{str(source)!r} has 2 face rows of fewer than 3 corners (lines, points): left out of the surface "
            "(a PLY output keeps the rows as written)") in capsys.readouterr().err
    assert open(tmp_path / "out.obj").read().count("\nf ") == 3
