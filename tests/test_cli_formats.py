"""The CLI's OFF and PLY outputs and OBJ colour masks, in-process.

OFF coordinates read back as the exact result at any scale, PLY keeps the
input's precision and its own properties, and ``--mask red`` reads an OBJ's
``v x y z r g b`` colours on every path. Files are written and read back here
with numpy and trimesh's readers, independently of the writers under test.
"""


import numpy as np
import pytest
import trimesh
from meshes_for_tests import icosphere

from perlin_warp.cli import main

FAST = ["--device", "cpu", "-q"]
# Explicit settings: the same noise whatever the output format or the path through the CLI.
FIXED = ["--absolute", "--feature-size", "0.7", "--amplitude", "0.1", "--no-antialias", "--seed", "3"]


def run(*argv):
    return main([str(a) for a in argv])


def write_ply(path, elements: dict, fmt="binary_little_endian"):
    """A binary PLY written here with numpy: ``elements`` is {element: {property: (ply type, values)}}.

    (n,) values are one number per row, (n, k) ones a ``list uchar`` property of k.
    """
    endian = ">" if fmt == "binary_big_endian" else "<"
    types = {"float": "f4", "double": "f8", "short": "i2", "uchar": "u1", "int": "i4"}
    header, blobs = ["ply", f"format {fmt} 1.0"], []
    for name, columns in elements.items():
        n = len(next(iter(columns.values()))[1])
        header.append(f"element {name} {n}")
        fields = []
        for prop, (kind, values) in columns.items():
            if np.ndim(values) == 2:
                header.append(f"property list uchar {kind} {prop}")
                fields += [(prop + "_n", "u1"), (prop, endian + types[kind], (np.shape(values)[1],))]
            else:
                header.append(f"property {kind} {prop}")
                fields.append((prop, endian + types[kind]))
        rows = np.zeros(n, dtype=fields)
        for prop, (_, values) in columns.items():
            rows[prop] = values
            if prop + "_n" in rows.dtype.names:
                rows[prop + "_n"] = np.shape(values)[1]
        blobs.append(rows.tobytes())
    with open(path, "wb") as f:
        f.write(("\n".join(header + ["end_header"]) + "\n").encode() + b"".join(blobs))
    return str(path)


def mesh_ply(path, vertices, faces, kind="double"):
    vertex = {c: (kind, vertices[:, j]) for j, c in enumerate("xyz")}
    return write_ply(path, {"vertex": vertex, "face": {"vertex_indices": ("int", faces)}})


def ply_header(path) -> list[str]:
    data = open(path, "rb").read()
    return [line for line in data[:data.index(b"end_header")].decode().splitlines() if not line.startswith("comment")]


def ply_raw(path):
    """trimesh's reading of a PLY's elements: {element: structured array}."""
    raw = trimesh.load(path, process=False).metadata["_ply_raw"]
    return {name: element["data"] for name, element in raw.items()}


def read_off(path):
    """The text of an OFF file, parsed here: (first two lines, vertices float64, face rows int)."""
    lines = open(path).read().splitlines()
    n, m, _ = (int(t) for t in lines[1].split())
    vertices = np.array([line.split() for line in lines[2:2 + n]], dtype=np.float64)
    faces = np.array([line.split() for line in lines[2 + n:2 + n + m]], dtype=np.int64)
    assert len(lines) == 2 + n + m
    return lines[:2], vertices, faces


def obj_vertices(path):
    return np.array([line.split()[1:4] for line in open(path) if line.startswith("v ")], dtype=np.float64)


def vertices_of(path):
    return obj_vertices(path) if str(path).endswith(".obj") else np.asarray(trimesh.load(path, process=False).vertices)


# --------------------------------------------------------------------------- OFF


@pytest.mark.parametrize("scale", [1e-30, 1e-20, 1e-6, 1e20, 1e30])
def test_off_holds_the_exact_result_at_any_scale(tmp_path, scale):
    v, f = icosphere(2)
    src = mesh_ply(tmp_path / "in.ply", v * scale, f)
    assert run("displace", src, tmp_path / "out.off", *FAST) == 0
    assert run("displace", src, tmp_path / "out.obj", *FAST) == 0
    head, off, faces = read_off(tmp_path / "out.off")
    # The OFF and OBJ writers hold the same float64 result; each number is the shortest decimal that reads back
    # as it: Python's repr, an independent writer (integral values without its ".0").
    np.testing.assert_array_equal(off, obj_vertices(tmp_path / "out.obj"))
    tokens = [line.split() for line in (tmp_path / "out.off").read_text().splitlines()[2:2 + len(v)]]
    shortest = [[repr(x).removesuffix(".0") for x in row] for row in off.tolist()]
    assert tokens == shortest
    moved = np.abs(off / scale - v).max()
    assert 1e-3 < moved < 0.5  # displaced, and at this scale (a rounding to 10 places would leave 0 or noise)
    assert head == ["OFF", f"{len(v)} {len(f)} 0"]  # trimesh's layout
    np.testing.assert_array_equal(faces, np.column_stack([np.full(len(f), 3), f]))
    np.testing.assert_array_equal(np.asarray(trimesh.load(tmp_path / "out.off", process=False).vertices), off)


def test_an_off_bump_holds_the_input_positions_exactly(tmp_path):
    v, f = icosphere(2)
    v = v * 1e-20 + 3e-19  # digits far below 10 decimal places
    src = mesh_ply(tmp_path / "in.ply", v, f)
    assert run("displace", src, tmp_path / "out.off", "--bump", *FAST) == 0
    _, off, _ = read_off(tmp_path / "out.off")
    np.testing.assert_array_equal(off, v)
    # and it reads back as a mesh of its own size
    assert run("displace", tmp_path / "out.off", tmp_path / "again.off", *FAST) == 0


def test_an_off_output_of_coloured_vertices_is_a_coff(tmp_path):
    # The OFF writer wrote no colours (as trimesh's does), without a word: a COFF in gave an OFF out.
    sphere = trimesh.Trimesh(*icosphere(1), process=False)
    rgba = np.random.default_rng(4).integers(0, 256, (len(sphere.vertices), 4)).astype(np.uint8)
    sphere.visual.vertex_colors = rgba
    src = tmp_path / "painted.ply"
    sphere.export(src)
    out = tmp_path / "out.off"
    assert run("displace", src, out, "--amplitude", "0", *FAST) == 0
    lines = out.read_text().splitlines()
    n = len(sphere.vertices)
    assert lines[:2] == ["COFF", f"{n} {len(sphere.faces)} 0"]
    rows = [line.split() for line in lines[2:2 + n]]
    assert all(len(r) == 7 for r in rows)
    np.testing.assert_array_equal(np.array([r[3:] for r in rows], dtype=np.int64), rgba)
    positions = sphere.vertices.astype(np.float32)  # (trimesh's PLY holds float32 positions)
    np.testing.assert_array_equal(np.array([r[:3] for r in rows], dtype=np.float64), positions)
    # read back (the command reads a COFF's colours; trimesh its positions), colours and all
    assert run("displace", out, tmp_path / "again.off", "--amplitude", "0", *FAST) == 0
    assert (tmp_path / "again.off").read_text() == out.read_text()
    np.testing.assert_array_equal(trimesh.load(out, process=False).vertices, positions)


def test_float_colours_reach_an_off_output_as_written(tmp_path):
    v, f = icosphere(1)
    red = np.linspace(0, 1, len(v), dtype=np.float32) / 3
    write_ply(tmp_path / "in.ply", {"vertex": {"x": ("float", v[:, 0]), "y": ("float", v[:, 1]),
                                               "z": ("float", v[:, 2]), "red": ("float", red),
                                               "green": ("float", 1 - red), "blue": ("float", red * 0)},
                                    "face": {"vertex_indices": ("int", f)}})
    assert run("displace", tmp_path / "in.ply", tmp_path / "out.off", "--amplitude", "0", *FAST) == 0
    lines = (tmp_path / "out.off").read_text().splitlines()
    rows = np.array([line.split() for line in lines[2:2 + len(v)]], dtype=np.float64)
    np.testing.assert_array_equal(rows[:, 3].astype(np.float32), red)  # float32 read back bit for bit
    np.testing.assert_array_equal(rows[:, 4].astype(np.float32), np.float32(1) - red)
    np.testing.assert_array_equal(rows[:, 6], 1.0)


@pytest.mark.parametrize("out", ["out.obj", "out.stl", "out.off", "out.glb", "out.ply"])
def test_what_only_a_ply_output_holds_is_said_by_the_others(tmp_path, capsys, out):
    src, v, f = painted_ply(tmp_path)
    assert run("displace", src, tmp_path / out, *FAST) == 0
    err = capsys.readouterr().err
    said = (f"leaves out the vertex properties 'height', 'quality' and face property 'flags' of {src!r}: only a PLY "
            "output holds them")
    assert (said in err) == (out != "out.ply"), err


# --------------------------------------------------------------------------- PLY precision


def geo_sphere():
    """A 10 m sphere 200 km from the origin: float32 would move it by up to 8 mm."""
    v, f = icosphere(3)
    return v * 10 + np.array([200000.123456, 200000.654321, 100.0]), f


def test_a_double_ply_stays_double_and_a_bump_keeps_its_positions(tmp_path):
    v, f = geo_sphere()
    src = mesh_ply(tmp_path / "geo.ply", v, f)
    assert run("displace", src, tmp_path / "bump.ply", "--bump", *FAST) == 0
    assert ply_header(tmp_path / "bump.ply")[3:6] == ["property double x", "property double y", "property double z"]
    np.testing.assert_array_equal(vertices_of(tmp_path / "bump.ply"), v)
    # displaced: the same float64 values as the OBJ writer's shortest decimals
    assert run("displace", src, tmp_path / "out.ply", *FAST) == 0
    assert run("displace", src, tmp_path / "out.obj", *FAST) == 0
    np.testing.assert_array_equal(vertices_of(tmp_path / "out.ply"), obj_vertices(tmp_path / "out.obj"))


def test_a_float_ply_stays_float(tmp_path):
    v, f = icosphere(2)
    v32 = v.astype(np.float32)
    src = mesh_ply(tmp_path / "in.ply", v32, f, "float")
    assert run("displace", src, tmp_path / "bump.ply", "--bump", *FAST) == 0
    assert ply_header(tmp_path / "bump.ply")[3:6] == ["property float x", "property float y", "property float z"]
    np.testing.assert_array_equal(vertices_of(tmp_path / "bump.ply"), v32)
    assert run("displace", src, tmp_path / "out.ply", *FAST) == 0
    assert run("displace", src, tmp_path / "out.obj", *FAST) == 0
    np.testing.assert_array_equal(vertices_of(tmp_path / "out.ply"),
                                  obj_vertices(tmp_path / "out.obj").astype(np.float32).astype(np.float64))


# --------------------------------------------------------------------------- PLY properties


def painted_ply(tmp_path, name="in.ply"):
    """An ASCII PLY with a 'height' of its own, a 'quality', and a face property."""
    v, f = icosphere(2)
    lines = ["ply", "format ascii 1.0", f"element vertex {len(v)}", "property float x", "property float y",
             "property float z", "property float height", "property float quality", f"element face {len(f)}",
             "property list uchar int vertex_indices", "property uchar flags", "end_header"]
    v32 = v.astype(np.float32).tolist()
    lines += [f"{a!r} {b!r} {c!r} 7.5 {i / 4}" for i, (a, b, c) in enumerate(v32)]
    lines += [f"3 {a} {b} {c} {i % 5}" for i, (a, b, c) in enumerate(f.tolist())]
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return str(path), np.asarray(v32, dtype=np.float64), f


def test_ply_properties_are_kept_and_the_height_is_stored_beside_them(tmp_path, capsys):
    src, v, f = painted_ply(tmp_path)
    assert run("displace", src, tmp_path / "out.ply", *FAST) == 0
    assert ("warning: " in capsys.readouterr().err.split("'height' of its own: it is kept, and the displacement is "
                                                        "stored as 'perlin_warp_height'")[0])
    raw = ply_raw(tmp_path / "out.ply")
    np.testing.assert_array_equal(raw["vertex"]["height"], 7.5)
    np.testing.assert_array_equal(raw["vertex"]["quality"], np.arange(len(v)) / 4)
    np.testing.assert_array_equal(raw["face"]["flags"], np.arange(len(f)) % 5)
    # the noise's height is the displacement: each vertex moved that far along its unit normal
    out = np.column_stack([raw["vertex"][c] for c in "xyz"]).astype(np.float64)
    np.testing.assert_allclose(np.linalg.norm(out - v, axis=1), np.abs(raw["vertex"]["perlin_warp_height"]), atol=1e-6)
    assert np.abs(raw["vertex"]["perlin_warp_height"]).max() > 1e-3
    # a mask from a carried property reads it
    assert run("displace", tmp_path / "out.ply", tmp_path / "masked.ply", "--mask", "quality", *FAST) == 0
    assert "stored as 'perlin_warp_height_2'" in capsys.readouterr().err


def test_displacing_an_output_again_keeps_both_heights(tmp_path, capsys):
    src, v, f = painted_ply(tmp_path)
    assert run("displace", src, tmp_path / "once.ply", *FAST) == 0
    first = ply_raw(tmp_path / "once.ply")["vertex"]
    assert run("displace", tmp_path / "once.ply", tmp_path / "twice.ply", "--seed", "5", *FAST) == 0
    assert "stored as 'perlin_warp_height_2'" in capsys.readouterr().err
    second = ply_raw(tmp_path / "twice.ply")["vertex"]
    for name in ("height", "quality", "perlin_warp_height"):
        np.testing.assert_array_equal(second[name], first[name])
    assert not np.array_equal(second["perlin_warp_height_2"], first["perlin_warp_height"])


def test_binary_ply_types_lists_and_other_elements_are_kept(tmp_path, capsys):
    v, f = icosphere(2)
    n, m = len(v), len(f)
    edges = np.array([[0, 1], [1, 2]])
    src = write_ply(tmp_path / "in.ply", {
        "vertex": {**{c: ("double", v[:, j]) for j, c in enumerate("xyz")}, "label": ("short", np.arange(n) % 7 - 3),
                   "w": ("float", np.stack([np.arange(n), -np.arange(n)], 1)),
                   **{c: ("double", v[:, j]) for j, c in enumerate(("nx", "ny", "nz"))}},
        "face": {"vertex_indices": ("int", f), "flags": ("uchar", np.arange(m) % 4)},
        "edge": {"vertex1": ("int", edges[:, 0]), "vertex2": ("int", edges[:, 1])},
    }, fmt="binary_big_endian")
    assert run("displace", src, tmp_path / "out.ply", "--bump", *FAST) == 0
    assert "warning" not in capsys.readouterr().err  # nothing to say: everything is carried
    header = ply_header(tmp_path / "out.ply")
    for line in ("property short label", "property list uchar float w", "property double nx", "property uchar flags",
                 "element edge 2", "property int vertex1"):
        assert line in header
    raw = ply_raw(tmp_path / "out.ply")
    np.testing.assert_array_equal(raw["vertex"]["label"], np.arange(n) % 7 - 3)
    np.testing.assert_array_equal(raw["vertex"]["w"]["f1"], np.stack([np.arange(n), -np.arange(n)], 1))
    np.testing.assert_array_equal(np.column_stack([raw["vertex"][c] for c in "xyz"]), v)
    np.testing.assert_array_equal(raw["face"]["flags"], np.arange(m) % 4)
    np.testing.assert_array_equal(raw["face"]["vertex_indices"]["f1"], f)
    np.testing.assert_array_equal(np.column_stack([raw["edge"]["vertex1"], raw["edge"]["vertex2"]]), edges)
    # the bumped normals replace the file's, in its type: unit vectors, not the input's exact ones
    normals = np.column_stack([raw["vertex"][c] for c in ("nx", "ny", "nz")])
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-6)
    assert not np.allclose(normals, v, atol=1e-4)


def test_a_new_topology_carries_the_input_properties_interpolated(tmp_path, capsys):
    src, v, f = painted_ply(tmp_path)
    assert run("displace", src, tmp_path / "out.ply", "--subdivide", "1", "--amplitude", "0", *FAST) == 0
    err = capsys.readouterr().err
    assert "leaves out" not in err and "UserWarning" not in err, err
    # One line, naming the file, for the file's own 'height' (as when the topology is kept).
    assert err.count("already has a vertex property 'height' of its own: it is kept, and the displacement is "
                     "stored as 'perlin_warp_height'") == 1, err
    raw = ply_raw(tmp_path / "out.ply")
    out = raw["vertex"]
    assert len(out) > len(v) and {"height", "quality", "perlin_warp_height"} <= set(out.dtype.names)
    np.testing.assert_array_equal(out["height"], 7.5)
    np.testing.assert_array_equal(out["perlin_warp_height"], 0.0)
    # A midpoint's value is the mean of its edge's ends': with no displacement each new vertex is its edge's
    # midpoint, so both give the same affine function of position (quality is one of the vertex index, so
    # test it through the input rows: an edge midpoint's quality is the mean of its two ends' indices / 4).
    positions = np.column_stack([out[c] for c in "xyz"]).astype(np.float64)
    ends = np.sort(f[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    ends = np.unique(ends, axis=0)
    midpoints = (v[ends[:, 0]] + v[ends[:, 1]]) / 2
    nearest = np.array([np.argmin(np.linalg.norm(positions - p, axis=1)) for p in midpoints])
    np.testing.assert_allclose(positions[nearest], midpoints, atol=1e-6)
    np.testing.assert_allclose(out["quality"][nearest], (ends[:, 0] + ends[:, 1]) / 8, rtol=1e-6)
    # Every triangle made from an input face carries that face's number.
    faces = raw["face"]
    assert len(faces) == 4 * len(f)
    corners = positions[faces["vertex_indices"]["f1"]].mean(axis=1)  # inside its input face
    centroids = v[f].mean(axis=1)
    parent = np.array([np.argmin(np.linalg.norm(centroids - c, axis=1)) for c in corners])
    np.testing.assert_array_equal(faces["flags"], parent % 5)


def test_carrying_leaves_the_loaded_mesh_as_it_was(tmp_path):
    # A batch's worker keeps the loaded file for the next job (perlin_warp.cli.kept_input): no job writes into it.
    from perlin_warp.cli.files import load
    from perlin_warp.cli.ply_carry import carry_ply_properties

    src, v, f = painted_ply(tmp_path)
    loaded = load(src, faithful_obj=False)
    carried = carry_ply_properties(loaded)
    assert carried.carried == (("vertex", "height"), ("vertex", "quality"), ("face", "flags"))
    assert set(carried.mesh.vertex_attributes) == {"height", "quality"} and set(carried.mesh.face_attributes) == {"flags"}
    assert carried.mesh is not loaded.mesh and carried.mesh.vertices is loaded.mesh.vertices  # (shared, not copied)
    assert dict(loaded.mesh.vertex_attributes) == {} and dict(loaded.mesh.face_attributes) == {} and loaded.carried == ()
    again = carry_ply_properties(loaded)  # the next job: the same, from the same unchanged mesh
    assert again.carried == carried.carried


def test_a_ply_whose_rows_are_not_its_vertices_says_what_a_new_topology_leaves_out(tmp_path, capsys):
    # A cube of quads with per-face texture coordinates: read split at the seams and triangulated, so the
    # file's rows (its own height among them) cannot follow. Its height is said to be left out, not kept.
    corners = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
    quads = np.array([[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]])
    src = write_ply(tmp_path / "quads.ply", {
        "vertex": {**{c: ("float", corners[:, j]) for j, c in enumerate("xyz")}, "height": ("float", np.full(8, 0.5))},
        "face": {"vertex_indices": ("int", quads), "texcoord": ("float", np.tile([0, 0, 1, 0, 1, 1, 0, 1], (6, 1)))},
    })
    assert run("displace", src, tmp_path / "out.ply", "--subdivide", "1", *FAST) == 0
    err = capsys.readouterr().err
    assert "it is kept" not in err and "stored as 'perlin_warp_height'" in err, err
    (dropped,) = [line for line in err.splitlines() if "leaves out" in line]
    assert "'height'" in dropped and "split at texture seams" in dropped, dropped
    assert "height" not in ply_raw(tmp_path / "out.ply")["vertex"].dtype.names


def test_a_new_topology_leaves_out_what_it_cannot_carry_with_one_warning(tmp_path, capsys):
    v, f = icosphere(2)
    n = len(v)
    src = write_ply(tmp_path / "in.ply", {
        "vertex": {**{c: ("float", v[:, j]) for j, c in enumerate("xyz")}, "label": ("short", np.full(n, -3)),
                   "w": ("float", np.stack([np.arange(n), -np.arange(n)], 1))},
        "face": {"vertex_indices": ("int", f)},
        "edge": {"vertex1": ("int", [0, 1]), "vertex2": ("int", [1, 2])},
    })
    assert run("displace", src, tmp_path / "out.ply", "--subdivide", "1", *FAST) == 0
    dropped = [line for line in capsys.readouterr().err.splitlines() if "leaves out" in line]
    assert len(dropped) == 1 and "vertex property 'w' and element 'edge'" in dropped[0], dropped
    raw = ply_raw(tmp_path / "out.ply")
    assert "property short label" in ply_header(tmp_path / "out.ply")  # its type kept
    np.testing.assert_array_equal(raw["vertex"]["label"], -3)
    assert "w" not in raw["vertex"].dtype.names and "edge" not in raw


def seams_ply(tmp_path, index_type="int"):
    """A PLY with per-face texture coordinates that differ between faces at shared vertices (so a reader
    splits those vertices), a vertex property, a face property and an edge element."""
    v, f = icosphere(2)
    n, m = len(v), len(f)
    texcoord = np.tile(np.arange(6, dtype=np.float64) / 8.0, (m, 1)) + (np.arange(m) % 3)[:, None] * 0.1
    return write_ply(tmp_path / "seams.ply", {
        "vertex": {**{c: ("float", v[:, j]) for j, c in enumerate("xyz")}, "quality": ("float", np.arange(n) / 4)},
        "face": {"vertex_indices": (index_type, f), "texcoord": ("float", texcoord), "flags": ("uchar", np.arange(m) % 5)},
        "edge": {"vertex1": ("int", [0, 1]), "vertex2": ("int", [1, 2])},
    }), v, f, texcoord


@pytest.mark.parametrize("bump", [False, True])
def test_vertex_properties_of_a_ply_split_at_texture_seams_follow_each_split_vertex(tmp_path, capsys, bump):
    src, v, f, texcoord = seams_ply(tmp_path)
    assert len(trimesh.load(src, process=False).vertices) > len(v)  # the reader splits them
    assert run("displace", src, tmp_path / "out.ply", *(["--bump"] if bump else []), *FAST) == 0
    dropped = [line for line in capsys.readouterr().err.splitlines() if "leaves out" in line]
    # Only the edge element, whose vertex numbers name the file's rows, cannot follow (it used to be
    # 'quality' too, with every face property).
    assert len(dropped) == 1 and "element 'edge'" in dropped[0] and "quality" not in dropped[0], dropped
    raw = ply_raw(tmp_path / "out.ply")
    out_faces = raw["face"]["vertex_indices"]["f1"]
    # Corner by corner: the vertex at corner k of face i carries the file row f[i, k]'s property.
    np.testing.assert_array_equal(raw["vertex"]["quality"][out_faces], (np.arange(len(v)) / 4)[f])
    np.testing.assert_array_equal(raw["face"]["flags"], np.arange(len(f)) % 5)
    np.testing.assert_array_equal(raw["face"]["texcoord"]["f1"], texcoord.astype(np.float32))
    positions = np.column_stack([raw["vertex"][c] for c in "xyz"]).astype(np.float64)
    if bump:
        np.testing.assert_array_equal(positions[out_faces], v.astype(np.float32)[f])
    assert "edge" not in raw
    # A carried property works as a mask on such a file too (it was refused: "split at texture seams").
    assert run("displace", src, tmp_path / "masked.ply", "--mask", "quality", *FAST) == 0


def test_a_split_beyond_the_files_index_type_writes_wider_indices(tmp_path):
    src, v, f, _ = seams_ply(tmp_path, index_type="uchar")  # 162 rows fit a uchar; the split vertices do not
    assert len(trimesh.load(src, process=False).vertices) > 256
    assert run("displace", src, tmp_path / "out.ply", "--bump", *FAST) == 0
    raw = ply_raw(tmp_path / "out.ply")
    out_faces = raw["face"]["vertex_indices"]["f1"]
    assert out_faces.max() > 255
    np.testing.assert_array_equal(raw["vertex"]["quality"][out_faces], (np.arange(len(v)) / 4)[f])


# --------------------------------------------------------------------------- OBJ colours as a mask


def coloured_obj(tmp_path, seams=True):
    """An icosphere OBJ with ``v x y z r g b`` colours, red = (z + 1) / 2; with ``seams`` every vertex has two
    ``vt`` that alternate between faces, so reading it for a topology change splits most vertices in two."""
    v, f = icosphere(2)
    red = (v[:, 2] + 1) / 2
    lines = [f"v {a!r} {b!r} {c!r} {r!r} 0.5 0.25" for (a, b, c), r in zip(v.tolist(), red.tolist())]
    if seams:
        lines += [f"vt {i / len(v)!r} {k / 2}" for i in range(len(v)) for k in range(2)]
        lines += ["f " + " ".join(f"{a + 1}/{2 * a + 1 + j % 2}" for a in face) for j, face in enumerate(f.tolist())]
    else:
        lines += ["f " + " ".join(str(a + 1) for a in face) for face in f.tolist()]
    path = tmp_path / ("seams.obj" if seams else "plain.obj")
    path.write_text("\n".join(lines) + "\n")
    return str(path), v, f


def test_an_obj_colour_mask_works_into_ply_and_matches_the_obj_path(tmp_path):
    src, v, _ = coloured_obj(tmp_path)
    assert run("displace", src, tmp_path / "a.obj", "--mask", "red", *FIXED, *FAST) == 0  # faithful: per v line
    assert run("displace", src, tmp_path / "a.ply", "--mask", "red", *FIXED, *FAST) == 0
    assert run("displace", src, tmp_path / "u.ply", *FIXED, *FAST) == 0
    assert run("displace", src, tmp_path / "b.ply", "--bump", *FIXED, *FAST) == 0
    masked, unmasked, base = (vertices_of(tmp_path / p) for p in ("a.ply", "u.ply", "b.ply"))
    assert len(base) > len(v)  # split at the seams, in another order
    # The PLY's vertices are copies of v lines: the one at the same place in the input.
    source = np.array([np.flatnonzero((v == b).all(axis=1))[0] for b in base])
    np.testing.assert_allclose(masked, vertices_of(tmp_path / "a.obj")[source], rtol=0, atol=1e-9)
    # the displacement is the unmasked one times red = (z + 1) / 2, vertex by vertex
    red = (base[:, 2] + 1) / 2
    np.testing.assert_allclose(masked - base, red[:, None] * (unmasked - base), rtol=0, atol=1e-7)
    assert np.abs(unmasked - base).max() > 1e-2


@pytest.mark.parametrize("ext", [".obj", ".ply"])
def test_an_obj_colour_mask_works_with_subdivision(tmp_path, ext):
    src, v, _ = coloured_obj(tmp_path)
    sub = ["--subdivide", "1", *FIXED, *FAST]
    assert run("displace", src, tmp_path / f"a{ext}", "--mask", "red", *sub) == 0
    assert run("displace", src, tmp_path / f"u{ext}", *sub) == 0
    assert run("displace", src, tmp_path / f"b{ext}", "--bump", *sub) == 0
    masked, unmasked, base = (vertices_of(tmp_path / f"{p}{ext}") for p in "aub")
    assert len(base) > 2 * len(v)
    # Midpoint subdivision interpolates the mask linearly, as it does z: the mask is still (z + 1) / 2.
    red = (base[:, 2] + 1) / 2
    np.testing.assert_allclose(masked - base, red[:, None] * (unmasked - base), rtol=0, atol=1e-7)
    assert np.abs(unmasked - base).max() > 1e-2


@pytest.mark.parametrize("subdivide", [[], ["--subdivide", "1"]])
@pytest.mark.parametrize("ext", [".ply", ".glb"])
def test_obj_colours_reach_ply_and_glb(tmp_path, ext, subdivide):
    src, v, _ = coloured_obj(tmp_path, seams=False)
    out = tmp_path / f"out{ext}"
    assert run("displace", src, out, "--mask", "red", *subdivide, *FAST) == 0
    colours = trimesh.load(out, process=False, force="mesh").visual.vertex_colors
    expected = np.round(np.column_stack([(v[:, 2] + 1) / 2, np.full(len(v), 0.5), np.full(len(v), 0.25),
                                         np.ones(len(v))]) * 255)
    np.testing.assert_array_equal(colours[:len(v)], expected)  # (subdivision keeps the input's vertices first)


@pytest.mark.parametrize("subdivide", [[], ["--subdivide", "1"]])
@pytest.mark.parametrize("ext", [".ply", ".glb"])
def test_ply_colours_still_reach_ply_and_glb_with_a_mask(tmp_path, ext, subdivide):
    v, f = icosphere(2)
    sphere = trimesh.Trimesh(v, f, process=False)
    colours = np.zeros((len(v), 4), np.uint8)
    colours[:, 0] = np.round((v[:, 2] + 1) / 2 * 255)
    colours[:, 1], colours[:, 3] = 7, 200
    sphere.visual.vertex_colors = colours
    sphere.export(tmp_path / "painted.ply")
    out = tmp_path / f"out{ext}"
    assert run("displace", tmp_path / "painted.ply", out, "--mask", "red", *subdivide, *FAST) == 0
    np.testing.assert_array_equal(trimesh.load(out, process=False, force="mesh").visual.vertex_colors[:len(v)], colours)


def obj_v_rows(path):
    """Every number on the v lines of an OBJ (rows of equal length asserted)."""
    rows = [line.split()[1:] for line in open(path) if line.startswith("v ")]
    assert len({len(r) for r in rows}) == 1
    return np.array(rows, dtype=np.float64)


@pytest.mark.parametrize("seams", [False, True])
def test_obj_colours_survive_subdivision_into_obj(tmp_path, seams):
    src, v, _ = coloured_obj(tmp_path, seams=seams)
    out = tmp_path / "out.obj"
    assert run("displace", src, out, "--subdivide", "2", "--bump", *FAST) == 0  # (a bump: positions are the midpoints')
    rows = obj_v_rows(out)
    assert rows.shape[1] == 6 and len(rows) > 4 * len(v)
    # Colours are interpolated like the positions, in float64: red = (z + 1) / 2 holds at every new vertex.
    np.testing.assert_allclose(rows[:, 3], (rows[:, 2] + 1) / 2, rtol=0, atol=1e-12)
    assert (rows[:, 4] == 0.5).all() and (rows[:, 5] == 0.25).all()
    # The input's own vertices keep their colour exactly (not through trimesh's 0..255 bytes).
    for original in v[:5]:
        at = np.flatnonzero((rows[:, :3] == original).all(axis=1))
        assert len(at) and (rows[at, 3] == (original[2] + 1) / 2).all()


@pytest.mark.parametrize("alpha", [255, 200])
def test_ply_colours_reach_an_obj_and_come_back(tmp_path, alpha):
    v, f = icosphere(2)
    sphere = trimesh.Trimesh(v, f, process=False)
    colours = np.zeros((len(v), 4), np.uint8)
    colours[:, 0] = np.round((v[:, 2] + 1) / 2 * 255)
    colours[:, 1], colours[:, 2], colours[:, 3] = 7, 255, alpha
    sphere.visual.vertex_colors = colours
    sphere.export(tmp_path / "painted.ply")
    assert run("displace", tmp_path / "painted.ply", tmp_path / "out.obj", *FAST) == 0
    rows = obj_v_rows(tmp_path / "out.obj")
    assert rows.shape[1] == (6 if alpha == 255 else 7)  # alpha written only where some vertex is not opaque
    np.testing.assert_array_equal(np.round(rows[:, 3:] * 255), colours[:, :rows.shape[1] - 3])
    assert run("displace", tmp_path / "out.obj", tmp_path / "back.ply", "--bump", *FAST) == 0
    np.testing.assert_array_equal(trimesh.load(tmp_path / "back.ply", process=False).visual.vertex_colors, colours)


@pytest.mark.parametrize("ext", [".ply", ".glb", ".obj"])
def test_the_carried_obj_numbers_reach_no_output_as_an_attribute(tmp_path, ext):
    src, _, _ = coloured_obj(tmp_path)
    out = tmp_path / f"out{ext}"
    assert run("displace", src, out, "--subdivide", "1", *FAST) == 0
    assert b"_perlin_warp" not in open(out, "rb").read()


@pytest.mark.parametrize("subdivide", [[], ["--subdivide", "1"]])
def test_an_obj_with_texture_coordinates_and_colours_keeps_both_in_a_ply(tmp_path, subdivide):
    src, v, _ = coloured_obj(tmp_path, seams=True)
    out = tmp_path / "out.ply"
    assert run("displace", src, out, "--bump", *subdivide, *FAST) == 0  # (a bump: positions as read, or midpoints)
    assert {"red", "green", "blue", "s", "t"} <= set(" ".join(ply_header(out)).split())
    rows = ply_raw(out)["vertex"]
    np.testing.assert_array_equal(rows["red"], np.rint((rows["z"] + 1) / 2 * 255))
    assert (rows["green"] == 128).all() and (rows["blue"] == 64).all()  # 0.5 and 0.25 of 255, rounded


def glb_attributes(path) -> dict:
    """The first primitive's vertex attributes of a GLB, decoded here from its JSON and binary chunks."""
    import json
    import struct

    data = open(path, "rb").read()
    (json_length,) = struct.unpack_from("<I", data, 12)
    gltf = json.loads(data[20:20 + json_length])
    binary = data[20 + json_length + 8:]
    kinds = {5121: np.uint8, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
    widths = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}
    out = {}
    for name, index in gltf["meshes"][0]["primitives"][0]["attributes"].items():
        accessor = gltf["accessors"][index]
        view = gltf["bufferViews"][accessor["bufferView"]]
        start = view.get("byteOffset", 0) + accessor.get("byteOffset", 0)
        count, width, kind = accessor["count"], widths[accessor["type"]], kinds[accessor["componentType"]]
        out[name] = np.frombuffer(binary, dtype=kind, count=count * width, offset=start).reshape(count, width)
    return out


def test_an_obj_with_texture_coordinates_and_colours_keeps_both_in_a_glb(tmp_path):
    # trimesh reads such an OBJ as a texture (one visual): the colours used to be dropped from a GLB.
    src, v, _ = coloured_obj(tmp_path, seams=True)
    out = tmp_path / "out.glb"
    assert run("displace", src, out, "--bump", *FAST) == 0
    attributes = glb_attributes(out)
    assert {"POSITION", "TEXCOORD_0", "COLOR_0"} <= set(attributes)
    colours, z = attributes["COLOR_0"], attributes["POSITION"][:, 2].astype(np.float64)
    # float32 r g b, as finely as a GLB holds the v lines' numbers (no alpha on them: none in the GLB)
    assert colours.dtype == np.float32 and colours.shape[1] == 3
    np.testing.assert_allclose(colours[:, 0], (z + 1) / 2, rtol=0, atol=1e-7)
    assert (colours[:, 1] == np.float32(0.5)).all() and (colours[:, 2] == np.float32(0.25)).all()


def test_a_float_ply_colour_mask_is_read_as_written(tmp_path):
    # trimesh rounds PLY colours to 0..255 bytes (1/510 off at worst): the mask takes the file's floats.
    v, f = icosphere(2)
    red = ((v[:, 2] + 1) / 2).astype(np.float32)
    ply = write_ply(tmp_path / "float_colours.ply", {
        "vertex": {"x": ("float", v[:, 0]), "y": ("float", v[:, 1]), "z": ("float", v[:, 2]), "red": ("float", red),
                   "green": ("float", 0 * red), "blue": ("float", 0 * red)},
        "face": {"vertex_indices": ("int", f)}})
    fixed = [*FIXED, *FAST]
    assert run("displace", ply, tmp_path / "m.ply", "--mask", "red", *fixed) == 0
    assert run("displace", ply, tmp_path / "u.ply", *fixed) == 0
    assert run("displace", ply, tmp_path / "b.ply", "--bump", *fixed) == 0
    masked, unmasked, base = (vertices_of(tmp_path / f"{p}.ply") for p in "mub")
    np.testing.assert_allclose(masked - base, red[:, None].astype(np.float64) * (unmasked - base), rtol=0, atol=2e-7)
    assert np.abs(unmasked - base).max() > 1e-2


def test_an_obj_gets_the_same_shape_written_as_obj_or_as_ply(tmp_path):
    # The faithful OBJ path (v as written) and the split one (a vertex per v/vt pair, for other formats)
    # must give the mesh the same base normals: each v the mean of its corners' vn. With the split
    # vertices taking their first corner's vn, the spider's legs came out up to 1.1 (of 193) apart.
    import os

    from perlin_warp.obj import read_obj, split_by_texcoords

    spider = os.path.join(os.path.dirname(__file__), "..", "data", "spider.obj")
    for ext in ("obj", "ply"):
        assert main(["displace", spider, str(tmp_path / f"out.{ext}"), "--device", "cpu", "-q", "--seed", "2",
                     "--amplitude", "0.005"]) == 0
    source = read_obj(spider)
    split = split_by_texcoords(source)[0]
    as_obj = read_obj(tmp_path / "out.obj").vertices  # v by v, in the file's order
    as_ply = np.asarray(trimesh.load(tmp_path / "out.ply", process=False).vertices)  # the split vertices, in order
    assert len(as_ply) == len(split) > len(as_obj)
    # each split vertex against a v at its base position (coincident ones are welded: moved alike)
    v_at = {tuple(p): v for v, p in enumerate(source.vertices)}
    sources = np.array([v_at[tuple(p)] for p in split])
    np.testing.assert_allclose(as_ply, as_obj[sources], rtol=0, atol=1e-5 * np.ptp(as_obj, axis=0).max())


def test_a_ply_with_colours_beside_texture_coordinates_keeps_them_as_colours(tmp_path):
    # trimesh keeps one visual (the texture coordinates) and files the colours as a 'color' attribute: an OBJ
    # output lost them, --mask red said there were none, and a PLY output wrote them twice.
    mesh = trimesh.creation.icosphere(subdivisions=2)
    v = np.asarray(mesh.vertices)
    red = np.where(v[:, 0] > 0, 255, 0)
    rgba = np.column_stack([red, np.full(len(v), 40), np.arange(len(v)) % 256, np.full(len(v), 200)])
    uv = (v[:, :2] + 1) / 2
    src = tmp_path / "uvc.ply"
    with open(src, "w") as f:
        f.write(f"ply\nformat ascii 1.0\nelement vertex {len(v)}\nproperty float x\nproperty float y\nproperty float z\n"
                "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\n"
                f"property float s\nproperty float t\nelement face {len(mesh.faces)}\n"
                "property list uchar int vertex_indices\nend_header\n")
        f.writelines("%r %r %r %d %d %d %d %r %r\n" % (*p, *c, *t) for p, c, t in zip(v.tolist(), rgba.tolist(), uv.tolist()))
        f.writelines("3 %d %d %d\n" % tuple(t) for t in mesh.faces.tolist())
    assert run("displace", src, tmp_path / "o.obj", "--amplitude", "0", *FAST) == 0
    numbers = np.array([[float(x) for x in line.split()[1:]] for line in open(tmp_path / "o.obj") if line.startswith("v ")])
    np.testing.assert_allclose(numbers[:, 3:], rgba / 255.0, atol=1e-9)
    assert run("displace", src, tmp_path / "o.ply", "--mask", "red", *FAST) == 0
    header = ply_header(tmp_path / "o.ply")
    assert not [line for line in header if line.endswith(" color")] and "property uchar red" in header, header
    out = ply_raw(tmp_path / "o.ply")["vertex"]
    np.testing.assert_array_equal(out["red"], red)
    assert (out["height"][red == 0] == 0).all() and (out["height"][red == 255] != 0).mean() > 0.9


@pytest.mark.parametrize("colours", ["255 0 0 255\n0 255 0 255\n0 0 255 255\n255 255 255 255\n",
                                     "1.0 0.0 0.0\n0.0 1.0 0.0\n0.0 0.0 1.0\n1.0 1.0 1.0\n"], ids=["bytes", "floats"])
def test_coff_colours_reach_the_output(tmp_path, colours):
    # trimesh's OFF reader reads no colours: they were dropped without a word.
    positions = ["0 0 0", "1 0 0", "0 1 0", "0 0 1"]
    rows = "".join(f"{p} {c}\n" for p, c in zip(positions, colours.splitlines()))
    src = tmp_path / "tet.off"
    src.write_text("COFF\n4 4 0\n" + rows + "3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n")
    assert run("displace", src, tmp_path / "o.obj", "--amplitude", "0", *FAST) == 0
    numbers = np.array([[float(x) for x in line.split()[1:]] for line in open(tmp_path / "o.obj") if line.startswith("v ")])
    np.testing.assert_array_equal(numbers[:, 3:], [[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]])


@pytest.mark.parametrize("text", [
    "OFF\n4 2 0\n# the vertices\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n3 2 3 0\n",
    "OFF\n4 2 0\n0 0 0 # first\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2 # a face\n3 2 3 0\n",
    "# made by hand\nOFF\n# counts\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n3 2 3 0 #\n",
], ids=["line", "trailing", "leading"])
def test_off_comments_anywhere_are_cut(tmp_path, text):
    # trimesh's comment cutting repeated the text between the first line end and the first '#': the counts
    # line was read as a vertex and every row after it one row late (exit 0, a vertex and a face lost).
    src = tmp_path / "c.off"
    src.write_text(text)
    out = tmp_path / "o.off"
    assert run("displace", src, out, "--amplitude", "0", *FAST) == 0
    rows = [line.split() for line in out.read_text().splitlines()[1:]]
    assert rows[0][:2] == ["4", "2"]
    assert [[float(x) for x in r] for r in rows[1:5]] == [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]
    assert rows[5:7] == [["3", "0", "1", "2"], ["3", "2", "3", "0"]]


@pytest.mark.parametrize("base", [5, 16, 100])
def test_an_off_of_polygons_of_several_sizes_is_read(tmp_path, base):
    # A pyramid on a regular polygon: one face of 5 or more corners beside triangles. trimesh's OFF reader
    # kept the indices as words and fanned such a face by multiplying strings (numpy 2: a TypeError, so every
    # such valid file was refused). Its polygons stay polygons in an OFF output.
    angles = 2 * np.pi * np.arange(base) / base
    points = np.column_stack([np.cos(angles), np.sin(angles), np.zeros(base)]).tolist() + [[0.0, 0.0, 1.0]]
    faces = [list(range(base - 1, -1, -1))] + [[i, (i + 1) % base, base] for i in range(base)]
    src = tmp_path / "pyramid.off"
    src.write_text(f"OFF\n{len(points)} {len(faces)} 0\n" + "".join("%r %r %r\n" % tuple(p) for p in points)
                   + "".join(f"{len(f)} {' '.join(map(str, f))}\n" for f in faces))
    out = tmp_path / "o.off"
    assert run("displace", src, out, "--amplitude", "0", *FAST) == 0
    rows = [line.split() for line in out.read_text().splitlines()[2 + len(points):]]
    assert [[int(x) for x in r[1:]] for r in rows] == faces
    assert run("displace", src, tmp_path / "o.ply", "--amplitude", "0", *FAST) == 0
    written = trimesh.load(tmp_path / "o.ply", process=False)  # (an independent reader of the triangles)
    assert len(written.faces) == (base - 2) + base
    assert np.isclose(written.area, trimesh.Trimesh(points, [[0, i, i + 1] for i in range(1, base - 1)]
                                                   + faces[1:], process=False).area)


@pytest.mark.parametrize("keyword, rows, said", [
    ("4OFF", ["0 0 0 2", "2 0 0 2", "0 2 0 2"], "homogeneous coordinates (x y z w), which are not read"),
    ("NOFF", ["0 0 0 0 0 1", "1 0 0 0 0 1", "0 1 0 0 0 1"], "the vertex normals (N) of"),
    ("STOFF", ["0 0 0 0 0", "1 0 0 1 0", "0 1 0 0 1"], "the texture coordinates (ST) of"),
])
def test_off_variants_are_refused_or_say_what_is_left_out(tmp_path, capsys, keyword, rows, said):
    # A 4OFF's w was ignored (the mesh came out w times its size); NOFF's normals and STOFF's texture
    # coordinates went without a word.
    src = tmp_path / "v.off"
    src.write_text(f"{keyword}\n3 1 0\n" + "".join(r + "\n" for r in rows) + "3 0 1 2\n")
    code = run("displace", src, tmp_path / "o.obj", "--amplitude", "0", "--device", "cpu")
    err = capsys.readouterr().err
    assert said in err, err
    if keyword == "4OFF":
        assert code == 1 and not (tmp_path / "o.obj").exists()
    else:
        assert code == 0
        np.testing.assert_array_equal(obj_vertices(tmp_path / "o.obj"), [[0, 0, 0], [1, 0, 0], [0, 1, 0]])


def test_an_stl_corner_past_float32_is_one_error_without_numpys_warning(tmp_path, capsys):
    # Merging the corners cast them to float32 first: numpy's overflow warning (and its source line) came
    # before the range check's error line.
    import warnings

    facet = "facet normal 0 0 0\nouter loop\nvertex {} 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\n"
    src = tmp_path / "far.stl"
    src.write_text("solid far\n" + facet.format("1e39") + facet.format("0") + "endsolid far\n")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert run("displace", src, tmp_path / "o.ply", "--device", "cpu") == 1
    assert [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)] == []
    err = [line for line in capsys.readouterr().err.splitlines() if "error" in line]
    assert len(err) == 1 and "beyond float32's range" in err[0], err


def test_an_stl_is_displaced_as_the_mesh_its_corners_make(tmp_path):
    # STL holds three corners per triangle: trimesh reads six unshared copies of each vertex, which the
    # displacement welded anyway. They are merged first: the STL output is the one the same mesh gives from a
    # PLY (shared vertices), an OBJ output holds each vertex once, and --no-weld keeps the copies apart.
    v, f = icosphere(2)
    sphere = trimesh.Trimesh(v.astype(np.float32), f, process=False)
    sphere.export(tmp_path / "in.stl")
    sphere.export(tmp_path / "in.ply")
    for src in ("in.stl", "in.ply"):
        assert run("displace", tmp_path / src, tmp_path / f"{src}.stl", *FIXED, *FAST) == 0
    assert (tmp_path / "in.stl.stl").read_bytes()[80:] == (tmp_path / "in.ply.stl").read_bytes()[80:]
    assert run("displace", tmp_path / "in.stl", tmp_path / "out.obj", *FIXED, *FAST) == 0
    assert len(obj_vertices(tmp_path / "out.obj")) == len(v)
    assert run("displace", tmp_path / "in.stl", tmp_path / "apart.obj", "--no-weld", *FIXED, *FAST) == 0
    assert len(obj_vertices(tmp_path / "apart.obj")) == 3 * len(f)


def test_off_face_colours_are_kept(tmp_path):
    # Numbers after a face row's indices are its colour (Geomview's OFF): trimesh reads none, and they were
    # dropped without a word from an OFF or a PLY output.
    src = tmp_path / "in.off"
    src.write_text("OFF\n6 2 0\n0 0 0\n1 0 0\n1 1 0.2\n0 1 0\n2 0 0.1\n2 1 0\n4 0 1 2 3 255 0 0\n4 1 4 5 2 0 255 0\n")
    assert run("displace", src, tmp_path / "out.off", *FAST) == 0
    rows = [line.split() for line in (tmp_path / "out.off").read_text().splitlines()[-2:]]
    assert rows == [["4", "0", "1", "2", "3", "255", "0", "0"], ["4", "1", "4", "5", "2", "0", "255", "0"]]
    assert run("displace", src, tmp_path / "out.ply", *FAST) == 0
    face = ply_raw(tmp_path / "out.ply")["face"]
    assert sorted(zip(face["red"].tolist(), face["green"].tolist())) == [(0, 255), (0, 255), (255, 0), (255, 0)]


def test_coff_float_colours_are_kept_as_written(tmp_path):
    # They were read as bytes: 0.3 came out as 76 (COFF) and 0.2980392156862745 (OBJ).
    src = tmp_path / "in.off"
    src.write_text("COFF\n4 2 0\n0 0 0 0.3 0.5 0.7 1\n1 0 0 0.1 0.2 0.3 1\n1 1 0 0 0 0 1\n0 1 0 1 1 1 1\n"
                   "3 0 1 2\n3 0 2 3\n")
    assert run("displace", src, tmp_path / "out.off", "--amplitude", "0", *FAST) == 0
    assert (tmp_path / "out.off").read_text().splitlines()[2].split()[3:] == ["0.3", "0.5", "0.7", "1"]
    assert run("displace", src, tmp_path / "out.obj", "--amplitude", "0", *FAST) == 0
    first = next(line for line in (tmp_path / "out.obj").read_text().splitlines() if line.startswith("v "))
    assert first.split()[4:7] == ["0.3", "0.5", "0.7"]


@pytest.mark.parametrize("out, said", [
    ("o.stl", ["texture coordinates", "vertex colours"]), ("o.off", ["texture coordinates"]),
    ("o.obj", []), ("o.ply", []), ("o.glb", [])])
def test_what_an_output_format_cannot_hold_is_said(tmp_path, capsys, out, said):
    v, f = icosphere(1)
    text = "".join(f"v {x!r} {y!r} {z!r} 0.5 0.25 1\n" for x, y, z in v.tolist())
    text += "".join(f"vt {(x + 1) / 2!r} {(y + 1) / 2!r}\n" for x, y, _ in v.tolist())
    text += "".join(f"f {a + 1}/{a + 1} {b + 1}/{b + 1} {c + 1}/{c + 1}\n" for a, b, c in f.tolist())
    src = tmp_path / "in.obj"
    src.write_text(text)
    assert run("displace", src, tmp_path / out, *FAST) == 0
    err = capsys.readouterr().err
    for what in ("texture coordinates", "vertex colours"):
        assert (f"leaves out the {what} of " in err) == (what in said), err


@pytest.mark.parametrize("out, said", [("o.obj", "leaves out the face colours"), ("o.stl", "leaves out the face colours"),
                                       ("o.glb", "as vertex colours (averaged where faces meet)"), ("o.ply", None),
                                       ("o.off", None)])
def test_face_colours_an_output_cannot_hold_are_said(tmp_path, capsys, out, said):
    sphere = trimesh.Trimesh(*icosphere(1), process=False)
    sphere.visual.face_colors = np.tile([200, 10, 10, 255], (len(sphere.faces), 1)).astype(np.uint8)
    src = tmp_path / "in.ply"
    sphere.export(src)
    assert run("displace", src, tmp_path / out, *FAST) == 0
    err = capsys.readouterr().err
    assert ("face colours" in err) == (said is not None) and (said is None or said in err), err


@pytest.mark.parametrize("out", ["o.off", "o.obj", "o.glb", "o.ply"])
def test_face_colours_beside_vertex_colours_are_said_where_left_out(tmp_path, capsys, out):
    # trimesh keeps one of the two (the vertices'): the face colours went without a word but into a PLY output.
    v, f = icosphere(1)
    colours = np.tile([10, 200, 10], (len(v), 1))
    face_colours = np.tile([200, 10, 10], (len(f), 1))
    write_ply(tmp_path / "in.ply", {
        "vertex": {"x": ("float", v[:, 0]), "y": ("float", v[:, 1]), "z": ("float", v[:, 2]),
                   "red": ("uchar", colours[:, 0]), "green": ("uchar", colours[:, 1]),
                   "blue": ("uchar", colours[:, 2])},
        "face": {"vertex_indices": ("int", f), "red": ("uchar", face_colours[:, 0]),
                 "green": ("uchar", face_colours[:, 1]), "blue": ("uchar", face_colours[:, 2])}})
    assert run("displace", tmp_path / "in.ply", tmp_path / out, *FAST) == 0
    err = capsys.readouterr().err
    said = "leaves out the face colours of" in err and "only a PLY output holds them beside its vertex colours" in err
    assert said == (out != "o.ply"), err
    if out == "o.ply":  # (kept there, as the file's face properties: read back independently)
        raw = trimesh.load(tmp_path / out, process=False).metadata["_ply_raw"]["face"]["data"]
        np.testing.assert_array_equal(np.column_stack([raw[c] for c in ("red", "green", "blue")]), face_colours)


def test_an_ascii_ply_cut_inside_its_last_row_is_refused(tmp_path, capsys):
    # trimesh's ASCII reader took a list's items from what the row held: a file cut inside its last face row
    # read that row as a face of fewer corners, and the command wrote it out and exited 0.
    v, f = icosphere(1)
    full = tmp_path / "full.ply"
    trimesh.Trimesh(v, f, process=False).export(full, encoding="ascii")
    data = full.read_bytes().rstrip(b"\n")
    last = data.rsplit(b"\n", 1)[1]
    assert last.split() == [b"3"] + [str(i).encode() for i in f[-1]]
    assert run("displace", full, tmp_path / "whole.ply", *FAST) == 0
    for keep in (1, 3, len(last) - len(last.rsplit(b" ", 1)[1]) - 1):  # (after its count, ..., before its last index)
        cut = tmp_path / f"cut{keep}.ply"
        cut.write_bytes(data[: len(data) - len(last) + keep] + b"\n")
        assert run("displace", cut, tmp_path / "o.ply", *FAST) == 1
        said = capsys.readouterr().err
        assert "its 'face' row holds" in said and "(the file ends inside it: a truncated PLY file)" in said, said
        assert not (tmp_path / "o.ply").exists()


@pytest.mark.parametrize("kind", ["ascii triangles", "binary triangles", "binary quads"])
def test_a_ply_comment_not_in_utf8_is_read_and_kept(tmp_path, kind):
    # trimesh's header parser decodes UTF-8: a Latin-1 comment ("caf\xe9") failed the whole file, though the
    # PLY output keeps a header's comments as their bytes. (Quads take this package's own reader.)
    src = tmp_path / "latin1.ply"
    if kind == "binary quads":
        n = 5
        grid = np.arange(n * n).reshape(n, n)
        quads = np.column_stack([grid[:-1, :-1].ravel(), grid[1:, :-1].ravel(), grid[1:, 1:].ravel(),
                                 grid[:-1, 1:].ravel()])
        x, y = np.meshgrid(np.arange(n, dtype=float), np.arange(n, dtype=float), indexing="ij")
        columns = {"x": ("float", x.ravel()), "y": ("float", y.ravel()), "z": ("float", 0.1 * x.ravel() ** 2)}
        write_ply(src, {"vertex": columns, "face": {"vertex_indices": ("int", quads)}})
        data, faces = src.read_bytes(), len(quads)
    else:
        mesh = trimesh.Trimesh(*icosphere(1), process=False)
        data, faces = mesh.export(file_type="ply", encoding=kind.split()[0]), len(mesh.faces)
    comment = b"comment scanned at caf\xe9"
    src.write_bytes(data.replace(b"\nelement vertex", b"\n" + comment + b"\nelement vertex", 1))
    assert run("displace", src, tmp_path / "o.ply", *FAST) == 0
    header = (tmp_path / "o.ply").read_bytes().split(b"end_header")[0]
    assert comment + b"\n" in header
    assert b"element face %d\n" % faces in header  # (trimesh itself cannot read it back: the comment)


_TRIANGLE_PLY_ROWS = b"0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"


def _ascii_ply_header(vertex_lines=(b"property float x", b"property float y", b"property float z"),
                      face_list=b"vertex_indices", fmt=b"format ascii 1.0\n", vertices=b"3", extra=b""):
    return (b"ply\n" + fmt + b"element vertex " + vertices + b"\n" + b"\n".join(vertex_lines) + b"\n"
            + b"element face 1\nproperty list uchar int " + face_list + b"\n" + extra + b"end_header\n")


@pytest.mark.parametrize("header, said", [
    # trimesh took the second line for the format whatever it said: this file was read as binary
    (_ascii_ply_header(fmt=b""), "its second line is not a format line"),
    # trimesh's int() took a negative count, and the file was "no faces"
    (_ascii_ply_header(vertices=b"-3"), "its header declares -3 vertices (a count is a whole number, 0 or more)"),
    (_ascii_ply_header(extra=b"element extra -1\nproperty float a\n"), "its header declares -1 'extra' rows"),
    (_ascii_ply_header(extra=b"element extra\n"), "its header's line 'element extra' is not 'element NAME COUNT'"),
    # trimesh kept the second x: the file's y column was read for nothing, z for the second x
    (_ascii_ply_header(vertex_lines=(b"property float x", b"property float y", b"property float x")),
     "its element 'vertex' declares the property 'x' twice"),
    # trimesh's ASCII path found no corners list and failed with an UnboundLocalError of its own code
    (_ascii_ply_header(face_list=b"corners"), "its face element has no vertex_indices list, which holds the faces' "
                                              "corners (its lists: 'corners')"),
    # trimesh: "KeyError: 'z'", and an IndexError for a header that never ends
    (_ascii_ply_header(vertex_lines=(b"property float x", b"property float y", b"property float w")),
     "its vertex element lacks the property 'z' (a position is x, y, z)"),
    (_ascii_ply_header().replace(b"end_header\n", b""), "its header has no end_header line"),
])
def test_a_ply_header_trimesh_misreads_is_refused_in_one_sentence(tmp_path, capsys, header, said):
    src = tmp_path / "bad.ply"
    src.write_bytes(header + _TRIANGLE_PLY_ROWS)
    assert run("displace", src, tmp_path / "o.ply", *FAST) == 1
    err = capsys.readouterr().err
    assert f"cannot read {str(src)!r}: not a valid PLY file: {said}" in err, err
    assert "Error" not in err and err.count("\n") == 1
    assert not (tmp_path / "o.ply").exists()


def test_the_header_checks_accept_both_face_list_names_and_a_binary_face_of_one_named_list(tmp_path):
    for name in (b"vertex_indices", b"vertex_index"):
        src = tmp_path / f"{name.decode()}.ply"
        src.write_bytes(_ascii_ply_header(face_list=name) + _TRIANGLE_PLY_ROWS)
        assert run("displace", src, tmp_path / "o.ply", *FAST) == 0
    # (trimesh reads a binary face element's only property as the corners, whatever its name)
    v, f = icosphere(1)
    src = tmp_path / "named.ply"
    write_ply(src, {"vertex": {"x": ("float", v[:, 0]), "y": ("float", v[:, 1]), "z": ("float", v[:, 2])},
                    "face": {"corners": ("int", f)}})
    assert run("displace", src, tmp_path / "o.ply", *FAST) == 0
    out = trimesh.load(tmp_path / "o.ply", process=False)
    np.testing.assert_array_equal(out.faces, f)


_SQUARE_ROWS = [b"0 0 0", b"1 0 0", b"0 1 0", b"1 1 0"]


@pytest.mark.parametrize("colours, said", [
    ([b"255 0 0", b"0 300 0", b"0 0 255", b"9 9 9"], "vertex row 2's colour (0 300 0) is not integers in 0..255"),
    ([b"1 0 0", b"0 0.5 0", b"0 0 nan", b"0.1 0.1 0.1"], "vertex row 3's colour (0 0 nan) is not finite"),
    ([b"1 0 0", b"0 1.5 0", b"0 0 1", b"0.1 0.1 0.1"], "vertex row 2's colour (0 1.5 0) is not fractions in 0..1"),
    ([b"1 0 0", b"0 0.5", b"0 0 1", b"0.1 0.1 0.1"], "vertex row 2 holds 5 numbers, not 6 or 7 (x y z r g b [a])"),
    ([b"1 0 0", b"0 x 0", b"0 0 1", b"0.1 0.1 0.1"], "vertex row 2's colour (0 x 0) holds a word that is not a number"),
])
def test_coff_colours_that_cannot_be_read_are_said_to_be_left_out(tmp_path, capsys, colours, said):
    # They were dropped without a word: the output had no colours, and nothing said why.
    src = tmp_path / "c.off"
    rows = [p + b" " + c for p, c in zip(_SQUARE_ROWS, colours)]
    src.write_bytes(b"COFF\n4 2 0\n" + b"\n".join(rows) + b"\n3 0 1 2\n3 1 3 2\n")
    assert run("displace", src, tmp_path / "o.ply", *FAST) == 0
    assert f"the vertex colours of {str(src)!r} are left out: {said}" in capsys.readouterr().err
    assert "red" not in trimesh.load(tmp_path / "o.ply", process=False).metadata["_ply_raw"]["vertex"]["properties"]


def test_off_face_colours_on_only_some_rows_are_said_to_be_left_out(tmp_path, capsys):
    src = tmp_path / "f.off"
    src.write_bytes(b"OFF\n4 2 0\n" + b"\n".join(_SQUARE_ROWS) + b"\n3 0 1 2\n3 1 3 2 255 0 0\n")
    assert run("displace", src, tmp_path / "o.ply", *FAST) == 0
    assert (f"the face colours of {str(src)!r} are left out: its face rows hold colours of unequal length "
            "(face row 1: none, face row 2: 3)") in capsys.readouterr().err
    src.write_bytes(b"OFF\n4 2 0\n" + b"\n".join(_SQUARE_ROWS) + b"\n3 0 1 2 0 255 0\n3 1 3 2 255 0 0\n")
    assert run("displace", src, tmp_path / "o.ply", *FAST) == 0  # (every row: read, nothing said)
    assert "left out" not in capsys.readouterr().err


def test_a_ply_comment_naming_end_header_is_read_and_a_blank_header_line_refused(tmp_path, capsys):
    # The check looked for the bytes "end_header" anywhere: a comment naming end_header_notes.txt cut the header
    # there, and the file was refused ("no vertex_indices list"); trimesh stops at the word alone.
    src = tmp_path / "c.ply"
    src.write_bytes(_ascii_ply_header(extra=b"comment see end_header_notes.txt\n").replace(
        b"element face", b"comment end_header_notes.txt\nelement face") + _TRIANGLE_PLY_ROWS)
    assert run("displace", src, tmp_path / "o.ply", *FAST) == 0
    blank = tmp_path / "blank.ply"
    blank.write_bytes(_ascii_ply_header().replace(b"element face", b"\nelement face") + _TRIANGLE_PLY_ROWS)
    assert run("displace", blank, tmp_path / "o2.ply", *FAST) == 1  # (trimesh: an IndexError of its own code)
    assert "not a valid PLY file: its header's line 7 is empty" in capsys.readouterr().err


@pytest.mark.parametrize("colours, said", [
    # (a float anywhere makes every row fractions: the integer row stands for 255, past 1)
    ([b"0.5 0 0", b"255 0 0", b"0 0 1", b"0 0 0"], "its vertex rows mix fractions (0..1) and integers (0..255): "
                                                   "vertex row 1 (0.5 0 0) holds fractions, vertex row 2 (255 0 0)"),
    ([b"255 0 0", b"0 255 0", b"0 0 300.5", b"9 9 9"], "vertex row 3's colour (0 0 300.5) is not fractions in 0..1"),
])
def test_a_coff_colour_message_names_the_row_at_fault(tmp_path, capsys, colours, said):
    src = tmp_path / "c.off"
    rows = [p + b" " + c for p, c in zip(_SQUARE_ROWS, colours)]
    src.write_bytes(b"COFF\n4 2 0\n" + b"\n".join(rows) + b"\n3 0 1 2\n3 1 3 2\n")
    assert run("displace", src, tmp_path / "o.ply", *FAST) == 0
    assert said in capsys.readouterr().err


@pytest.mark.parametrize("faces, said", [
    (b"4 0 1 2\n3 1 3 2\n", "line 7: a face row of 4 corners holds 3 indices"),
    (b"3 0 1 2\n4 1 3 2\n", "line 8: a face row of 4 corners holds 3 indices"),  # (the last row too)
])
def test_an_off_face_row_holding_fewer_indices_than_its_count_is_one_error_naming_its_line(tmp_path, capsys, faces,
                                                                                           said):
    # trimesh took what each row held: '4 0 1 2' was read as the triangle 0 1 2, exit 0, without a word.
    src = tmp_path / "short.off"
    src.write_bytes(b"OFF\n4 2 0\n" + b"\n".join(_SQUARE_ROWS) + b"\n" + faces)
    assert run("displace", src, tmp_path / "o.obj", *FAST) == 1
    err = capsys.readouterr().err
    assert said in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert not (tmp_path / "o.obj").exists()


_TETRA_PLY_HEADER = (b"ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
                     b"element face 3\nproperty list uchar int vertex_indices\nend_header\n")  # (rows from line 10)
_TETRA_VERTICES = [b"0 0 0", b"1 0 0", b"0 1 0", b"0 0 1"]
_TETRA_FACES = [b"3 0 2 1", b"3 0 1 3", b"3 1 2 3"]


@pytest.mark.parametrize("row, text, said", [
    (4, b"4 0 1 3", "line 14: its 'face' row holds 4 numbers, not the 5 its list count (4) and its header ask for"),
    (4, b"3 0 1 3 2", "line 14: its 'face' row holds 5 numbers, not the 4 its list count (3) and its header ask for"),
    (4, b"300 0 1 3", "line 14: its 'face' row holds 4 numbers, not the 301 its list count (300)"),
    (4, b"3 0 1.5 3", "line 14: its 'face' row holds '1.5', not an integer as its header declares"),
    (4, b"3.5 0 1 3", "line 14: its 'face' row's list count '3.5' is not a whole number"),
    (4, b"", "line 14: its 'face' row is blank, too few for its properties"),
    (1, b"1 0 0 5", "line 11: its 'vertex' row holds 4 numbers, not the 3 properties its header declares"),
    (1, b"1 0", "line 11: its 'vertex' row holds 2 numbers, not the 3 properties its header declares"),
])
def test_an_ascii_ply_row_that_disagrees_with_its_header_is_one_error_naming_its_line(tmp_path, capsys, row, text,
                                                                                       said):
    # trimesh took what each line held: '4 0 1 3' was the triangle 0 1 3, '3 0 1 3 2' lost its 2, '1.5' was 1 and
    # '1 0 0 5' dropped its 5, exit 0, without a word ('1 0': numpy's "setting an array element with a sequence").
    rows = _TETRA_VERTICES + _TETRA_FACES
    rows[row] = text
    src = tmp_path / "t.ply"
    src.write_bytes(_TETRA_PLY_HEADER + b"\n".join(rows) + b"\n")
    assert run("displace", src, tmp_path / "o.obj", *FAST) == 1
    err = capsys.readouterr().err
    assert f"not a valid PLY file: {said}" in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "o.obj").exists()


def test_ascii_ply_rows_as_the_header_says_are_read_with_crlf_ends_and_wide_counts(tmp_path):
    rows = _TETRA_VERTICES + _TETRA_FACES
    src = tmp_path / "t.ply"
    src.write_bytes(_TETRA_PLY_HEADER.replace(b"\n", b"\r\n") + b"\r\n".join(rows) + b"\r\n")
    assert run("displace", src, tmp_path / "o.obj", "--amplitude", "0", *FAST) == 0
    src.write_bytes(_TETRA_PLY_HEADER + b"\n".join(rows).replace(b"3 1 2 3", b"3  1\t2 3  ") + b"\n\n")
    assert run("displace", src, tmp_path / "o2.obj", "--amplitude", "0", *FAST) == 0
    assert open(tmp_path / "o2.obj").read().count("\nf ") == 3
    # whole numbers written as floats, which trimesh reads as the integers they are
    src.write_bytes(_TETRA_PLY_HEADER + b"\n".join(rows).replace(b"3 1 2 3", b"3.0 1 2.0 +3") + b"\n")
    assert run("displace", src, tmp_path / "o3.obj", "--amplitude", "0", *FAST) == 0
    assert open(tmp_path / "o3.obj").read().count("\nf ") == 3


def test_an_off_short_of_a_vertex_row_says_how_many_rows_follow_its_counts(tmp_path, capsys):
    # Its first face row is read as the missing vertex, so the faces come out short: the message blamed them alone.
    src = tmp_path / "v.off"
    src.write_bytes(b"OFF\n5 2 0\n" + b"\n".join(_SQUARE_ROWS) + b"\n3 0 1 2\n3 1 3 2\n")
    assert run("displace", src, tmp_path / "o.obj", *FAST) == 1
    assert ("its header declares 2 faces but only 1 could be read (a truncated or invalid OFF file: 6 rows follow "
            "its counts, not the 7 they declare)") in capsys.readouterr().err


def test_a_ply_of_lines_ending_in_cr_alone_is_said_to_be_so(tmp_path, capsys):
    # It was "its header has no end_header line": the line ends were what was wrong.
    src = tmp_path / "mac.ply"
    src.write_bytes((_ascii_ply_header() + _TRIANGLE_PLY_ROWS).replace(b"\n", b"\r"))
    assert run("displace", src, tmp_path / "o.ply", *FAST) == 1
    assert "not a valid PLY file: its lines end in a carriage return alone" in capsys.readouterr().err
