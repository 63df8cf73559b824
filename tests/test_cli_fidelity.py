"""What the command's file handling used to lose without a word, in-process.

GLB colours beside a texture, the COLOR_0 a GLB output writes, a GLB's
material and its several meshes, float PLY colours in an OBJ, a PLY's face
index types and its header comments. Every input is built here byte by byte
(GLB chunks, PLY rows with struct and numpy) or with trimesh's own writers,
and every output is read back here (its JSON and binary chunks, its text, its
header) or with trimesh's readers: never with the code under test.
"""

import json
import struct

import numpy as np
import pytest
import trimesh
from glb_chunks import glb_bytes
from meshes_for_tests import icosphere

from perlin_warp.cli import main

FAST = ["--device", "cpu", "-q"]
FIXED = ["--absolute", "--feature-size", "0.7", "--amplitude", "0.1", "--no-antialias", "--seed", "3"]

FLOAT, UBYTE, USHORT, UINT = 5126, 5121, 5123, 5125
_NUMPY = {FLOAT: "<f4", UBYTE: "u1", USHORT: "<u2", UINT: "<u4"}
_TYPES = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4"}


def run(*argv):
    return main([str(a) for a in argv])


# --------------------------------------------------------------------------- GLB, written and read here


def glb_file(path, primitives, materials=(), images=()):
    """A GLB of one mesh (one node) with ``primitives``: [(positions, triangles, {name: (values, type, normalized)})].

    Each attribute's rows are padded to 4-byte strides (``byteStride``), as
    glTF requires of vertex attributes, with 0xEE filler. ``materials``:
    glTF material dicts (each primitive uses material 0 when there is one);
    ``images``: PNG bytes, each a texture of its own.
    """
    blobs, views, accessors = [], [], []

    def add(values, kind, normalized=False, attribute=True):
        values = np.ascontiguousarray(values, dtype=_NUMPY[kind])
        rows = values.reshape(len(values), -1)
        row = rows.shape[1] * values.itemsize
        stride = -(-row // 4) * 4 if attribute else row
        data = bytearray(b"\xee" * (stride * len(rows)))
        for i, r in enumerate(rows):
            data[i * stride:i * stride + row] = r.tobytes()
        offset = sum(len(b) for b in blobs)
        blobs.append(bytes(data) + b"\0" * (-len(data) % 4))
        view = {"buffer": 0, "byteOffset": offset, "byteLength": len(data)}
        if attribute and stride != row:
            view["byteStride"] = stride
        views.append(view)
        accessor = {"bufferView": len(views) - 1, "componentType": kind, "count": len(rows),
                    "type": _TYPES[rows.shape[1]] if attribute else "SCALAR"}
        if normalized:
            accessor["normalized"] = True
        if kind == FLOAT and rows.shape[1] == 3:
            accessor["min"], accessor["max"] = rows.min(axis=0).tolist(), rows.max(axis=0).tolist()
        accessors.append(accessor)
        return len(accessors) - 1

    out = []
    for positions, triangles, attributes in primitives:
        primitive = {"attributes": {"POSITION": add(positions, FLOAT)},
                     "indices": add(np.asarray(triangles).reshape(-1), UINT, attribute=False)}
        for name, (values, kind, normalized) in attributes.items():
            primitive["attributes"][name] = add(values, kind, normalized)
        if materials:
            primitive["material"] = 0
        out.append(primitive)
    gltf = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
            "meshes": [{"primitives": out}], "accessors": accessors, "bufferViews": views}
    if materials:
        gltf["materials"] = list(materials)
    for image in images:
        offset = sum(len(b) for b in blobs)
        blobs.append(image + b"\0" * (-len(image) % 4))
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(image)})
        gltf.setdefault("images", []).append({"bufferView": len(views) - 1, "mimeType": "image/png"})
        gltf.setdefault("textures", []).append({"source": len(gltf["images"]) - 1})
    binary = b"".join(blobs)
    gltf["buffers"] = [{"byteLength": len(binary)}]
    with open(path, "wb") as f:
        f.write(glb_bytes(gltf, binary))
    return str(path)


def glb_primitive(path) -> tuple[dict, dict]:
    """A GLB's first primitive: ({attribute: (n, k) values as stored}, {attribute: its accessor}), from its chunks."""
    data = open(path, "rb").read()
    assert data[:4] == b"glTF"
    (json_length,) = struct.unpack_from("<I", data, 12)
    gltf = json.loads(data[20:20 + json_length])
    binary = data[20 + json_length + 8:]
    widths = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}
    values, accessors = {}, {}
    for name, index in gltf["meshes"][0]["primitives"][0]["attributes"].items():
        accessor = gltf["accessors"][index]
        view = gltf["bufferViews"][accessor["bufferView"]]
        kind, width = np.dtype(_NUMPY[accessor["componentType"]]), widths[accessor["type"]]
        stride = view.get("byteStride", kind.itemsize * width)
        start = view.get("byteOffset", 0) + accessor.get("byteOffset", 0)
        values[name] = np.ndarray((accessor["count"], width), dtype=kind, buffer=binary, offset=start,
                                  strides=(stride, kind.itemsize)).copy()
        accessors[name] = accessor
    return values, accessors


def png_bytes(width=2, height=2) -> bytes:
    """A small RGB PNG, written here with zlib."""
    import zlib

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    rows = b"".join(b"\0" + bytes([200, 30, 30] * width) for _ in range(height))
    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(rows)) + chunk(b"IEND", b"")


def sphere_colours(v, kind, channels):
    """(n, channels) COLOR_0 values of ``kind`` whose red is (z + 1) / 2, and those colours as the numbers meant."""
    meant = np.column_stack([(v[:, 2] + 1) / 2, np.full(len(v), 0.3), np.full(len(v), 0.7), np.full(len(v), 0.6)])
    meant = meant[:, :channels]
    if kind == FLOAT:
        stored = meant.astype(np.float32)
        return stored, stored.astype(np.float64)
    scale = 255 if kind == UBYTE else 65535
    stored = np.rint(meant * scale).astype(_NUMPY[kind])
    return stored, stored / scale


def obj_v_rows(path):
    rows = [line.split()[1:] for line in open(path) if line.startswith("v ")]
    assert len({len(r) for r in rows}) == 1
    return np.array(rows, dtype=np.float64)


def warning_lines(err: str) -> list[str]:
    return [line for line in err.splitlines() if "warning:" in line]


COLOUR_KINDS = [(FLOAT, 4), (UBYTE, 3), (USHORT, 4), (USHORT, 3)]


def textured_coloured_glb(tmp_path, kind, channels):
    """A sphere GLB whose one primitive has COLOR_0 (of ``kind``) beside TEXCOORD_0; (path, vertices, colours meant)."""
    v, f = icosphere(1)
    stored, meant = sphere_colours(v, kind, channels)
    uv = ((v[:, :2] + 1) / 2).astype(np.float32)
    src = glb_file(tmp_path / "textured.glb", [(v, f, {"TEXCOORD_0": (uv, FLOAT, False),
                                                       "COLOR_0": (stored, kind, kind != FLOAT)})],
                   materials=[{"pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1]}}])
    return src, v, meant


@pytest.mark.parametrize("kind, channels", COLOUR_KINDS)
def test_colour_0_beside_a_texture_reaches_an_obj_as_written(tmp_path, kind, channels):
    # trimesh's glTF reader keeps one visual, the texture: the colours were dropped (and a float or 16-bit
    # COLOR_0 would have come through 8 bits).
    src, v, meant = textured_coloured_glb(tmp_path, kind, channels)
    assert run("displace", src, tmp_path / "out.obj", "--bump", *FAST) == 0
    rows = obj_v_rows(tmp_path / "out.obj")
    np.testing.assert_array_equal(rows[:, :3], v.astype(np.float32))  # (a bump: positions as read, in order)
    opaque_alpha = channels == 3
    assert rows.shape[1] == 3 + (3 if opaque_alpha else 4)
    np.testing.assert_allclose(rows[:, 3:], meant, rtol=0, atol=1e-15)


@pytest.mark.parametrize("subdivide", [[], ["--subdivide", "1"]])
@pytest.mark.parametrize("kind, channels", [(FLOAT, 4), (UBYTE, 3)])
def test_colour_0_beside_a_texture_reaches_a_ply_and_a_glb(tmp_path, kind, channels, subdivide):
    src, v, meant = textured_coloured_glb(tmp_path, kind, channels)
    assert run("displace", src, tmp_path / "out.ply", "--bump", *subdivide, *FAST) == 0
    rows = trimesh.load(tmp_path / "out.ply", process=False).metadata["_ply_raw"]["vertex"]["data"]
    expected = np.rint(meant * 255)
    n = len(v)  # (subdivision keeps the input's vertices first)
    for j, name in enumerate(["red", "green", "blue", "alpha"][:channels]):
        np.testing.assert_array_equal(rows[name][:n], expected[:, j])
    assert "s" in rows.dtype.names and "color" not in rows.dtype.names
    assert run("displace", src, tmp_path / "out.glb", "--bump", *subdivide, *FAST) == 0
    values, accessors = glb_primitive(tmp_path / "out.glb")
    assert {"POSITION", "TEXCOORD_0", "COLOR_0"} <= set(values) and "_color" not in values
    colour = accessors["COLOR_0"]
    if kind == FLOAT:  # (written as finely as the file held them, as wide)
        assert colour["componentType"] == FLOAT and not colour.get("normalized") and colour["type"] == f"VEC{channels}"
        np.testing.assert_array_equal(values["COLOR_0"][:n], meant.astype(np.float32))
    else:
        assert colour["componentType"] == UBYTE and colour["normalized"] is True and colour["type"] == "VEC4"
        np.testing.assert_array_equal(values["COLOR_0"][:n, :channels], expected)


def test_colour_0_beside_a_texture_is_a_mask(tmp_path):
    src, v, meant = textured_coloured_glb(tmp_path, FLOAT, 4)
    assert run("displace", src, tmp_path / "m.obj", "--mask", "red", *FIXED, *FAST) == 0
    assert run("displace", src, tmp_path / "u.obj", *FIXED, *FAST) == 0
    masked, unmasked = (obj_v_rows(tmp_path / f"{p}.obj")[:, :3] for p in "mu")
    base = v.astype(np.float32).astype(np.float64)
    np.testing.assert_allclose(masked - base, meant[:, :1] * (unmasked - base), rtol=0, atol=2e-7)
    assert np.abs(unmasked - base).max() > 1e-2


def test_colour_0_of_two_primitives_is_said_to_be_left_out(tmp_path, capsys):
    # Two primitives merge into one mesh: no guess at which colour row is which vertex's.
    v, f = icosphere(1)
    stored, _ = sphere_colours(v, FLOAT, 4)
    uv = ((v[:, :2] + 1) / 2).astype(np.float32)
    attributes = {"TEXCOORD_0": (uv, FLOAT, False), "COLOR_0": (stored, FLOAT, False)}
    src = glb_file(tmp_path / "two.glb", [(v, f, attributes), (v + [3, 0, 0], f, attributes)],
                   materials=[{"pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1]}}])
    assert run("displace", src, tmp_path / "out.glb", *FAST) == 0
    lines = warning_lines(capsys.readouterr().err)
    assert any("COLOR_0" in line and "left out" in line and "2 primitives" in line for line in lines), lines


@pytest.mark.parametrize("subdivide", [[], ["--subdivide", "1"]])
def test_ply_colours_beside_texture_coordinates_reach_a_glb_as_colour_0(tmp_path, subdivide):
    # trimesh files them as a 'color' attribute, which its glTF writer wrote as a custom '_color'.
    v, f = icosphere(1)
    rgba = np.column_stack([np.rint((v[:, 2] + 1) / 2 * 255), np.full(len(v), 40), np.arange(len(v)) % 256,
                            np.full(len(v), 200)]).astype(int)
    uv = (v[:, :2] + 1) / 2
    src = tmp_path / "uvc.ply"
    with open(src, "w") as out:
        properties = "".join(f"property {kind} {name}\n" for kind, name in [
            ("float", "x"), ("float", "y"), ("float", "z"), ("uchar", "red"), ("uchar", "green"), ("uchar", "blue"),
            ("uchar", "alpha"), ("float", "s"), ("float", "t")])
        out.write(f"ply\nformat ascii 1.0\nelement vertex {len(v)}\n{properties}element face {len(f)}\n"
                  "property list uchar int vertex_indices\nend_header\n")
        for p, c, t in zip(v.tolist(), rgba.tolist(), uv.tolist()):
            out.write("%r %r %r %d %d %d %d %r %r\n" % (*p, *c, *t))
        out.writelines("3 %d %d %d\n" % tuple(t) for t in f.tolist())
    assert run("displace", src, tmp_path / "out.glb", *subdivide, *FAST) == 0
    values, accessors = glb_primitive(tmp_path / "out.glb")
    assert "_color" not in values and {"COLOR_0", "TEXCOORD_0"} <= set(values)
    colour = accessors["COLOR_0"]
    assert colour["componentType"] == UBYTE and colour["normalized"] is True and colour["type"] == "VEC4"
    np.testing.assert_array_equal(values["COLOR_0"][:len(v)], rgba)


# --------------------------------------------------------------------------- a GLB's material and its meshes


@pytest.mark.parametrize("ext", [".obj", ".ply"])
def test_a_textured_glb_says_once_that_its_material_is_left_out(tmp_path, capsys, ext):
    # An OBJ could name a material library, but trimesh's would be made-up Phong numbers in a fixed-name
    # 'material.mtl' beside any output: said, not half-kept.
    v, f = icosphere(1)
    uv = ((v[:, :2] + 1) / 2).astype(np.float32)
    material = {"name": "skin", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}
    src = glb_file(tmp_path / "skin.glb", [(v, f, {"TEXCOORD_0": (uv, FLOAT, False)})], materials=[material],
                   images=[png_bytes()])
    assert run("displace", src, tmp_path / f"out{ext}", *FAST) == 0
    lines = [line for line in warning_lines(capsys.readouterr().err) if "material" in line]
    assert len(lines) == 1 and "'skin'" in lines[0] and "base colour texture" in lines[0], lines
    assert run("displace", src, tmp_path / "out.glb", *FAST) == 0  # a GLB holds it
    assert not [line for line in warning_lines(capsys.readouterr().err) if "material" in line]


def test_a_glb_of_two_meshes_is_merged_with_its_node_transforms_and_says_so(tmp_path, capsys):
    box = trimesh.creation.box(extents=[1, 2, 3])
    ball = trimesh.creation.icosphere(subdivisions=1)
    parent = trimesh.transformations.translation_matrix([5, 0, 0])
    child = trimesh.transformations.rotation_matrix(np.pi / 2, [0, 0, 1]) @ np.diag([2.0, 2.0, 2.0, 1.0])
    scene = trimesh.Scene()
    scene.add_geometry(box, node_name="box", geom_name="box")
    scene.graph.update(frame_to="holder", frame_from=scene.graph.base_frame, matrix=parent)
    scene.add_geometry(ball, node_name="ball", geom_name="ball", parent_node_name="holder", transform=child)
    scene.export(tmp_path / "two.glb")
    assert run("displace", tmp_path / "two.glb", tmp_path / "out.obj", "--amplitude", "0", *FAST) == 0
    lines = warning_lines(capsys.readouterr().err)
    assert len([line for line in lines if "2 meshes" in line and "one mesh" in line]) == 1, lines
    written = obj_v_rows(tmp_path / "out.obj")[:, :3]
    homogeneous = np.column_stack([ball.vertices, np.ones(len(ball.vertices))])
    expected = np.concatenate([box.vertices, (homogeneous @ (parent @ child).T)[:, :3]])
    assert len(written) == len(expected)
    # each expected vertex is written (float32 as the GLB holds it), and nothing else is
    distance = np.linalg.norm(written[:, None, :] - expected[None, :, :], axis=2)
    assert distance.min(axis=0).max() < 1e-6 and distance.min(axis=1).max() < 1e-6


# --------------------------------------------------------------------------- PLY


def binary_ply(path, v, f, *, vertex=(), face_list="list uchar int", header=()):
    """A binary little-endian PLY written here: x y z float, ``vertex`` [(name, ply type, values)], triangles."""
    types = {"float": "<f4", "double": "<f8", "uchar": "u1", "char": "i1", "ushort": "<u2", "short": "<i2",
             "uint": "<u4", "int": "<i4"}
    columns = [("x", "float", v[:, 0]), ("y", "float", v[:, 1]), ("z", "float", v[:, 2]), *vertex]
    lines = ["ply", "format binary_little_endian 1.0", *header, f"element vertex {len(v)}"]
    lines += [f"property {kind} {name}" for name, kind, _ in columns]
    lines += [f"element face {len(f)}", f"property {face_list} vertex_indices", "end_header"]
    rows = np.zeros(len(v), dtype=[(name, types[kind]) for name, kind, _ in columns])
    for name, _, values in columns:
        rows[name] = values
    _, count, item = face_list.split()
    faces = np.zeros(len(f), dtype=[("n", types[count]), ("i", types[item], (3,))])
    faces["n"], faces["i"] = 3, f
    with open(path, "wb") as out:
        out.write(("\n".join(lines) + "\n").encode() + rows.tobytes() + faces.tobytes())
    return str(path)


def ply_header_lines(path) -> list[str]:
    data = open(path, "rb").read()
    return data[:data.index(b"end_header")].decode().splitlines()


@pytest.mark.parametrize("topology", [[], ["--subdivide", "1"], ["--crease-angle", "30"]])
def test_float_ply_colours_reach_an_obj_as_written(tmp_path, topology):
    # trimesh reads PLY colours as 0..255 bytes: an OBJ output's numbers were 1/255 steps.
    v, f = icosphere(1)
    red, green, blue = ((v[:, 2] + 1) / 2).astype(np.float32), np.float32(0.123456), np.float32(0.987654)
    src = binary_ply(tmp_path / "floats.ply", v, f, vertex=[("red", "float", red), ("green", "float", green),
                                                            ("blue", "float", blue)])
    assert run("displace", src, tmp_path / "out.obj", "--bump", *topology, *FAST) == 0
    rows = obj_v_rows(tmp_path / "out.obj")
    assert rows.shape[1] == 6 and len(rows) >= len(v)
    assert (rows[:, 4] == float(green)).all() and (rows[:, 5] == float(blue)).all()
    # the input's vertices keep their red exactly; subdivision interpolates it linearly, as it does z
    at = [np.flatnonzero((rows[:, :3] == p).all(axis=1))[0] for p in v.astype(np.float32)]
    np.testing.assert_array_equal(rows[at, 3], red.astype(np.float64))
    np.testing.assert_allclose(rows[:, 3], (rows[:, 2] + 1) / 2, rtol=0, atol=1e-7)


@pytest.mark.parametrize("face_list, levels", [("list uchar uint", 1), ("list int int", 1), ("list ushort ushort", 2),
                                               ("list char short", 1), ("list uchar uchar", 1),
                                               ("list uchar uchar", 2)])
def test_subdivision_keeps_the_ply_face_index_types(tmp_path, face_list, levels):
    v, f = icosphere(1)  # 42 vertices; 162 after one level, 642 after two
    src = binary_ply(tmp_path / "in.ply", v, f, face_list=face_list)
    out = tmp_path / "out.ply"
    assert run("displace", src, out, "--subdivide", levels, *FAST) == 0
    n = len(trimesh.load(out, process=False).vertices)
    _, count, item = face_list.split()
    if item == "uchar" and n > 256:
        item = "uint"  # (too small for the new vertices: widened, unsigned still)
    assert f"property list {count} {item} vertex_indices" in ply_header_lines(out)
    faces = np.asarray(trimesh.load(out, process=False).faces)
    assert len(faces) == len(f) * 4**levels and faces.min() == 0 and faces.max() == n - 1


@pytest.mark.parametrize("subdivide", [[], ["--subdivide", "1"]])
def test_a_ply_output_keeps_the_inputs_comments_and_obj_info(tmp_path, subdivide):
    v, f = icosphere(1)
    own = ["comment scanned by hand", "obj_info units: mm", "comment  spaced   as  written"]
    src = binary_ply(tmp_path / "in.ply", v, f, header=own)
    assert run("displace", src, tmp_path / "out.ply", *subdivide, *FAST) == 0
    lines = [line for line in ply_header_lines(tmp_path / "out.ply") if line.startswith(("comment", "obj_info"))]
    assert lines[:3] == own and len(lines) == 4 and lines[3].startswith("comment perlin-warp ")


def test_a_ply_outputs_texture_file_names_the_same_image_from_its_own_folder(tmp_path):
    v, f = icosphere(1)
    (tmp_path / "scans").mkdir()
    (tmp_path / "scans" / "skin.png").write_bytes(png_bytes(3, 5))
    uv = ((v[:, :2] + 1) / 2).astype(np.float32)
    src = binary_ply(tmp_path / "scans" / "in.ply", v, f, vertex=[("s", "float", uv[:, 0]), ("t", "float", uv[:, 1])],
                     header=["comment TextureFile skin.png"])
    out = tmp_path / "out.ply"
    assert run("displace", src, out, *FAST) == 0
    assert "comment TextureFile scans/skin.png" in ply_header_lines(out)
    image = trimesh.load(out, process=False).visual.material.image  # found from the output's folder
    assert image is not None and image.size == (3, 5)


@pytest.mark.parametrize("suffix", [".off", ".glb", ".ply"])
def test_a_texture_cut_short_is_left_out_with_a_warning(tmp_path, capsys, suffix):
    # PIL decodes an image's pixels when first used: a PNG cut short passed the load and failed in any output
    # (an OFF too), as an internal error naming no file.
    v, f = icosphere(1)
    (tmp_path / "skin.png").write_bytes(png_bytes(40, 40)[:-30])
    uv = ((v[:, :2] + 1) / 2).astype(np.float32)
    src = binary_ply(tmp_path / "in.ply", v, f, vertex=[("s", "float", uv[:, 0]), ("t", "float", uv[:, 1])],
                     header=["comment TextureFile skin.png"])
    out = tmp_path / f"out{suffix}"
    assert run("displace", src, out, "--device", "cpu") == 0
    err = capsys.readouterr().err
    assert "the texture image 'skin.png' of " in err and "cannot be read" in err, err
    assert len(trimesh.load(out, force="mesh", skip_materials=True).vertices) == len(v)


def test_a_texture_file_is_named_from_the_folder_a_linked_output_lands_in(tmp_path):
    # OUT is a link in another folder: the file is written where the link points, so the image is named from
    # there (it was named from the link's folder: ../../scans/skin.png from real/, which does not exist).
    v, f = icosphere(1)
    for folder in ("scans", "real", "links/deep"):
        (tmp_path / folder).mkdir(parents=True)
    (tmp_path / "scans" / "skin.png").write_bytes(png_bytes(3, 5))
    uv = ((v[:, :2] + 1) / 2).astype(np.float32)
    src = binary_ply(tmp_path / "scans" / "in.ply", v, f, vertex=[("s", "float", uv[:, 0]), ("t", "float", uv[:, 1])],
                     header=["comment TextureFile skin.png"])
    (tmp_path / "real" / "out.ply").write_text("old")
    (tmp_path / "links" / "deep" / "out.ply").symlink_to(tmp_path / "real" / "out.ply")
    assert run("displace", src, tmp_path / "links" / "deep" / "out.ply", *FAST) == 0
    assert "comment TextureFile ../scans/skin.png" in ply_header_lines(tmp_path / "real" / "out.ply")


@pytest.mark.parametrize("topology", [["--subdivide", "1"], ["--crease-angle", "20"]])
def test_float_ply_colours_reach_a_ply_with_a_new_topology_as_floats(tmp_path, topology):
    # trimesh's visual holds them as bytes: a new topology wrote them as uchar, with an alpha the file lacked.
    v, f = icosphere(1)
    red = ((v[:, 2] + 1) / 2).astype(np.float32)
    green = ((v[:, 0] + 1) / 2).astype(np.float32)
    blue = np.full(len(v), 0.123456, np.float32)
    src = binary_ply(tmp_path / "floats.ply", v, f, vertex=[("red", "float", red), ("green", "float", green),
                                                            ("blue", "float", blue)])
    out = tmp_path / "out.ply"
    assert run("displace", src, out, "--amplitude", "0", *topology, *FAST) == 0
    header = ply_header_lines(out)
    assert {"property float red", "property float green", "property float blue"} <= set(header)
    assert not any(line.endswith((" red", " green", " blue", " alpha")) and "float" not in line for line in header)
    raw = trimesh.load(out, process=False).metadata["_ply_raw"]["vertex"]["data"]
    positions = np.column_stack([raw["x"], raw["y"], raw["z"]]).astype(np.float64)
    assert len(positions) > len(v)
    # the input's vertices keep their colours exactly; new ones are linear in the position, as red and green are
    at = [np.flatnonzero((positions == p).all(axis=1))[0] for p in v.astype(np.float32).astype(np.float64)]
    np.testing.assert_array_equal(raw["red"][at], red)
    np.testing.assert_array_equal(raw["green"][at], green)
    np.testing.assert_allclose(raw["blue"], 0.123456, rtol=0, atol=1e-7)
    if topology[0] == "--subdivide":  # (midpoints: the mean of the edge's ends, in position and in colour)
        np.testing.assert_allclose(raw["red"], (positions[:, 2] + 1) / 2, rtol=0, atol=1e-6)
        np.testing.assert_allclose(raw["green"], (positions[:, 0] + 1) / 2, rtol=0, atol=1e-6)


def obj_vt_rows(path):
    return np.array([line.split()[1:3] for line in open(path) if line.startswith("vt ")], dtype=np.float64)


@pytest.mark.parametrize("coloured", [False, True])
def test_texcoord_0_without_a_material_reaches_obj_ply_and_glb_outputs(tmp_path, coloured):
    # trimesh reads TEXCOORD_0 only for a primitive with a material: without one they were lost (no vt).
    v, f = icosphere(1)
    uv = np.column_stack([(v[:, 0] + 1) / 2, (v[:, 1] + 1) / 4]).astype(np.float32)  # (glTF: origin top left)
    attributes = {"TEXCOORD_0": (uv, FLOAT, False)}
    if coloured:
        stored, meant = sphere_colours(v, FLOAT, 3)
        attributes["COLOR_0"] = (stored, FLOAT, False)
    src = glb_file(tmp_path / "uv.glb", [(v, f, attributes)])
    flipped = np.column_stack([uv[:, 0], 1.0 - uv[:, 1].astype(np.float64)])  # (OBJ and PLY: origin bottom left)
    assert run("displace", src, tmp_path / "out.obj", "--bump", *FAST) == 0
    vt = obj_vt_rows(tmp_path / "out.obj")
    corners = [line.split()[1:] for line in open(tmp_path / "out.obj") if line.startswith("f ")]
    v_of = np.array([[int(c.split("/")[0]) - 1 for c in row] for row in corners])
    vt_of = np.array([[int(c.split("/")[1]) - 1 for c in row] for row in corners])
    np.testing.assert_allclose(vt[vt_of.ravel()], flipped[v_of.ravel()], rtol=0, atol=1e-7)
    if coloured:
        np.testing.assert_allclose(obj_v_rows(tmp_path / "out.obj")[:, 3:6], meant, rtol=0, atol=1e-7)
    assert run("displace", src, tmp_path / "out.ply", "--bump", *FAST) == 0
    rows = trimesh.load(tmp_path / "out.ply", process=False).metadata["_ply_raw"]["vertex"]["data"]
    np.testing.assert_allclose(np.column_stack([rows["s"], rows["t"]]), flipped, rtol=0, atol=1e-7)
    assert run("displace", src, tmp_path / "out.glb", "--bump", *FAST) == 0
    values, _ = glb_primitive(tmp_path / "out.glb")
    np.testing.assert_allclose(values["TEXCOORD_0"], uv, rtol=0, atol=1e-7)
    assert ("COLOR_0" in values) == coloured


@pytest.mark.parametrize("names", [("s", "t"), ("u", "v"), ("texture_u", "texture_v")])
def test_float_ply_texture_coordinates_stay_float_through_a_new_topology(tmp_path, names):
    # They were written as double after a subdivision (trimesh's visual holds them in float64).
    v, f = icosphere(1)
    s_, t_ = ((v[:, 0] + 1) / 2).astype(np.float32), ((v[:, 1] + 1) / 2).astype(np.float32)
    src = binary_ply(tmp_path / "uv.ply", v, f, vertex=[(names[0], "float", s_), (names[1], "float", t_)])
    out = tmp_path / "out.ply"
    assert run("displace", src, out, "--subdivide", "1", "--amplitude", "0", *FAST) == 0
    header = ply_header_lines(out)
    assert "property float s" in header and "property float t" in header
    raw = trimesh.load(out, process=False).metadata["_ply_raw"]["vertex"]["data"]
    np.testing.assert_array_equal(raw["s"][:len(v)], s_)  # (subdivision keeps the input's vertices first)
    np.testing.assert_allclose(raw["s"], (raw["x"].astype(np.float64) + 1) / 2, rtol=0, atol=1e-6)


@pytest.mark.parametrize("ext", [".ply", ".stl", ".off", ".glb"])
def test_an_obj_with_materials_says_which_outputs_leave_them_out(tmp_path, capsys, ext):
    (tmp_path / "m.mtl").write_text("newmtl red\nKd 1 0 0\n")
    (tmp_path / "m.obj").write_text("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nusemtl red\n"
                                    "f 1 3 2\nf 1 2 4\nf 2 3 4\nf 3 1 4\n")
    assert run("displace", tmp_path / "m.obj", tmp_path / f"out{ext}", *FIXED, *FAST) == 0
    lines = [line for line in warning_lines(capsys.readouterr().err) if "materials" in line]
    assert len(lines) == 1 and "mtllib m.mtl" in lines[0] and ext[1:].upper() in lines[0]
    assert run("displace", tmp_path / "m.obj", tmp_path / "out.obj", *FIXED, *FAST) == 0
    assert not any("materials" in line for line in warning_lines(capsys.readouterr().err))


@pytest.mark.parametrize("ext", [".obj", ".stl", ".off"])
def test_a_ply_naming_a_texture_says_which_outputs_leave_it_out(tmp_path, capsys, ext):
    v, f = icosphere(1)
    uv = [("s", "float", ((v[:, 0] + 1) / 2).astype(np.float32)), ("t", "float", ((v[:, 1] + 1) / 2).astype(np.float32))]
    src = binary_ply(tmp_path / "in.ply", v, f, vertex=uv, header=["comment TextureFile tex.png"])
    (tmp_path / "tex.png").write_bytes(png_bytes())
    assert run("displace", src, tmp_path / f"out{ext}", *FIXED, *FAST) == 0
    lines = [line for line in warning_lines(capsys.readouterr().err) if "texture" in line]
    assert len([line for line in lines if "'tex.png'" in line]) == 1
    assert len(lines) == 1 + (ext in (".stl", ".off"))  # (and its texture coordinates, which only OBJ also holds)
    for kept in (".ply", ".glb"):
        assert run("displace", src, tmp_path / f"out{kept}", *FIXED, *FAST) == 0
        assert not any("texture" in line for line in warning_lines(capsys.readouterr().err))


def glb_json(path) -> dict:
    data = open(path, "rb").read()
    (length,) = struct.unpack_from("<I", data, 12)
    return json.loads(data[20:20 + length])


def test_a_glb_without_a_material_gets_none_of_substance(tmp_path):
    # Its TEXCOORD_0 made a texture visual, and trimesh's default material (grey, with a made-up 2x2 grey
    # texture) reached the GLB output: the mesh showed dark grey.
    v, f = icosphere(1)
    uv = ((v[:, :2] + 1) / 2).astype(np.float32)
    stored, _ = sphere_colours(v, FLOAT, 3)
    src = glb_file(tmp_path / "uv.glb", [(v, f, {"TEXCOORD_0": (uv, FLOAT, False), "COLOR_0": (stored, FLOAT, False)})])
    assert run("displace", src, tmp_path / "out.glb", "--bump", *FAST) == 0
    gltf = glb_json(tmp_path / "out.glb")
    assert "images" not in gltf and "textures" not in gltf
    for material in gltf.get("materials", []):
        pbr = material.get("pbrMetallicRoughness", {})
        assert pbr.get("baseColorFactor", [1, 1, 1, 1]) == [1, 1, 1, 1] and "baseColorTexture" not in pbr


def test_float_ply_colours_beside_texture_coordinates_reach_a_glb_as_colour_0(tmp_path):
    # trimesh files them as a float 'color' attribute, which the GLB writer made a custom '_color'.
    v, f = icosphere(1)
    red = ((v[:, 2] + 1) / 2).astype(np.float32)
    rows = [("s", "float", ((v[:, 0] + 1) / 2).astype(np.float32)), ("t", "float", ((v[:, 1] + 1) / 2).astype(np.float32)),
            ("red", "float", red), ("green", "float", np.full(len(v), 0.25, np.float32)),
            ("blue", "float", np.full(len(v), 0.75, np.float32))]
    src = binary_ply(tmp_path / "in.ply", v, f, vertex=rows)
    assert run("displace", src, tmp_path / "out.glb", "--bump", *FAST) == 0
    values, accessors = glb_primitive(tmp_path / "out.glb")
    assert "COLOR_0" in values and "_color" not in values and "TEXCOORD_0" in values
    assert accessors["COLOR_0"]["componentType"] == FLOAT and accessors["COLOR_0"]["type"] == "VEC3"
    np.testing.assert_array_equal(values["COLOR_0"][:, 0], red)  # (float32, as the file holds them)


def test_quantised_texture_coordinates_beside_a_material_are_the_fractions_they_stand_for(tmp_path):
    # Normalized unsigned shorts (gltfpack, KHR_mesh_quantization): trimesh read them as 0..65535.
    v, f = icosphere(1)
    uv = np.column_stack([(v[:, 0] + 1) / 2, (v[:, 1] + 1) / 2])
    stored = np.rint(uv * 65535).astype(np.uint16)
    src = glb_file(tmp_path / "q.glb", [(v, f, {"TEXCOORD_0": (stored, USHORT, True)})],
                   materials=[{"pbrMetallicRoughness": {"baseColorFactor": [1, 0, 0, 1]}}])
    assert run("displace", src, tmp_path / "out.obj", "--bump", *FAST) == 0
    vt = obj_vt_rows(tmp_path / "out.obj")
    assert vt.max() <= 1.0
    corners = [line.split()[1:] for line in open(tmp_path / "out.obj") if line.startswith("f ")]
    v_of = np.array([int(c.split("/")[0]) - 1 for row in corners for c in row])
    vt_of = np.array([int(c.split("/")[1]) - 1 for row in corners for c in row])
    expected = np.column_stack([stored[:, 0] / 65535, 1 - stored[:, 1] / 65535])
    np.testing.assert_allclose(vt[vt_of], expected[v_of], rtol=0, atol=1e-7)


def test_nodes_in_no_scene_do_not_keep_colour_0_from_being_read(tmp_path):
    v, f = icosphere(1)
    stored, meant = sphere_colours(v, FLOAT, 4)
    uv = ((v[:, :2] + 1) / 2).astype(np.float32)
    src = glb_file(tmp_path / "stray.glb", [(v, f, {"TEXCOORD_0": (uv, FLOAT, False), "COLOR_0": (stored, FLOAT, False)})],
                   materials=[{"pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1]}}])
    data = bytearray(open(src, "rb").read())
    (length,) = struct.unpack_from("<I", data, 12)
    gltf = json.loads(data[20:20 + length])
    gltf["nodes"].append({"mesh": 0, "translation": [5, 0, 0]})  # (in no scene: not drawn, not read by trimesh)
    text = json.dumps(gltf).encode()
    text += b" " * (-len(text) % 4)
    rest = data[20 + length:]
    out = data[:12] + struct.pack("<I4s", len(text), b"JSON") + text + rest
    struct.pack_into("<I", out, 8, len(out))
    open(src, "wb").write(bytes(out))
    assert run("displace", src, tmp_path / "out.obj", "--bump", *FAST) == 0
    np.testing.assert_allclose(obj_v_rows(tmp_path / "out.obj")[:, 3:], meant, rtol=0, atol=1e-7)


DART_CORNERS = [[0.0, 0.0, 0.0], [2.0, 1.0, 0.0], [0.6, 0.6, 0.0], [1.0, 2.0, 0.0]]  # corner 2 reflex


def dart_rows_ply(path, faces, face_values):
    """An ASCII PLY of darts side by side (4 corners each, listed as ``faces``), a float face ``quality`` beside."""
    v = np.array([np.add(c, [3.0 * d, 0, 0]) for d in range(len(faces)) for c in DART_CORNERS])
    lines = ["ply", "format ascii 1.0", f"element vertex {len(v)}", "property float x", "property float y",
             "property float z", f"element face {len(faces)}", "property list uchar int vertex_indices",
             "property float quality", "end_header"]
    lines += [" ".join(map(str, p)) for p in v]
    lines += [f"{len(face)} {' '.join(map(str, face))} {q}" for face, q in zip(faces, face_values)]
    path.write_text("\n".join(lines) + "\n")
    return path


def dart_rows_off(path, faces):
    """The same darts as an OFF file."""
    v = np.array([np.add(c, [3.0 * d, 0, 0]) for d in range(len(faces)) for c in DART_CORNERS])
    lines = ["OFF", f"{len(v)} {len(faces)} 0"] + [" ".join(map(str, p)) for p in v]
    lines += [f"{len(face)} {' '.join(map(str, face))}" for face in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("kind", ["ply", "off"])
@pytest.mark.parametrize("mixed", [False, True])
def test_concave_ply_and_off_polygons_are_not_fanned_across_their_outside(tmp_path, mixed, kind):
    # trimesh fans a PLY's or an OFF's polygons from their first corner: a dart listed from beside its
    # reflex corner got an inverted triangle, and the reflex corner's normal pointed down.
    faces = [[4 * d + (j + s) % 4 for j in range(4)] for d, s in enumerate([1, 0, 3, 2])]
    if mixed:
        faces.append([16, 17, 18])  # (a triangle of a fifth dart's corners: trimesh's other order of rows)
    if kind == "ply":
        src = dart_rows_ply(tmp_path / "darts.ply", faces, [0.5, 1.5, 2.5, 3.5, 4.5][:len(faces)])
    else:
        src = dart_rows_off(tmp_path / "darts.off", faces)
    assert run("displace", src, tmp_path / "out.obj", "--amplitude", "0", *FAST) == 0
    normals = np.array([line.split()[1:] for line in open(tmp_path / "out.obj") if line.startswith("vn ")], float)
    assert len(normals) == 4 * len(faces) and (normals[:, 2] > 0.99).all()
    # A subdivided PLY output: every triangle faces up, and they tile the darts (each of area 0.6).
    assert run("displace", src, tmp_path / "out.ply", "--amplitude", "0", "--subdivide", "1", *FAST) == 0
    out = trimesh.load(tmp_path / "out.ply", process=False)
    corners = np.asarray(out.vertices)[np.asarray(out.faces)]
    up = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])[:, 2] / 2
    assert (up > 0).all()
    np.testing.assert_allclose(up.sum(), 4 * 0.6 + 0.3 * mixed, rtol=1e-6)
