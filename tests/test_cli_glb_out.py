"""What a GLB output holds of its input's colours and texture, in-process.

COLOR_0 at the precision the input held its colours in (trimesh's glTF
writer writes normalized unsigned bytes whatever it is given), and a PLY's
``TextureFile`` at full strength (trimesh's PLY material is grey 0.4). Every
input is built here (PLY rows with numpy, GLB chunks with struct, OBJ text);
every output is parsed here from its chunks with struct, json and numpy and
checked against the layout rules of glTF 2.0, never read with trimesh
(the writer under test) except to show that it still loads what is written.
All at ``--amplitude 0``: the output's vertices and colours are the input's.
"""

import io
import json
import struct

import numpy as np
import pytest
import trimesh
from glb_chunks import glb_bytes
from meshes_for_tests import icosphere

from perlin_warp.cli import main

FAST = ["--device", "cpu", "-q", "--amplitude", "0"]

FLOAT, UBYTE, USHORT, UINT = 5126, 5121, 5123, 5125
_NUMPY = {FLOAT: np.dtype("<f4"), UBYTE: np.dtype("u1"), USHORT: np.dtype("<u2"), UINT: np.dtype("<u4")}
_WIDTHS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}


def run(*argv):
    return main([str(a) for a in argv])


# --------------------------------------------------------------------------- inputs, written here


def binary_ply(path, v, f, vertex=(), header=()):
    """A binary little-endian PLY: x y z float, ``vertex`` [(name, ply type, values)], triangles."""
    types = {"float": "<f4", "double": "<f8", "uchar": "u1"}
    columns = [("x", "float", v[:, 0]), ("y", "float", v[:, 1]), ("z", "float", v[:, 2]), *vertex]
    lines = ["ply", "format binary_little_endian 1.0", *header, f"element vertex {len(v)}"]
    lines += [f"property {kind} {name}" for name, kind, _ in columns]
    lines += [f"element face {len(f)}", "property list uchar int vertex_indices", "end_header"]
    rows = np.zeros(len(v), dtype=[(name, types[kind]) for name, kind, _ in columns])
    for name, _, values in columns:
        rows[name] = values
    faces = np.zeros(len(f), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    faces["n"], faces["i"] = 3, f
    with open(path, "wb") as out:
        out.write(("\n".join(lines) + "\n").encode() + rows.tobytes() + faces.tobytes())
    return str(path)


def glb_input(path, v, f, attributes, share=None):
    """A GLB of one primitive: POSITION, indices and ``attributes`` {name: (values, component type)}.

    Integer attributes are normalized; rows are padded to 4-byte strides
    (``byteStride``) with 0xEE filler, as glTF requires of vertex attributes.
    ``share``: (name, other) gives attribute ``name`` the buffer view of
    ``other`` too (the same bytes, read as another accessor).
    """
    blobs, views, accessors = [], [], []

    def add(values, kind, attribute=True):
        rows = np.ascontiguousarray(values, dtype=_NUMPY[kind]).reshape(len(values), -1)
        row = rows.shape[1] * rows.itemsize
        stride = -(-row // 4) * 4 if attribute else row
        data = bytearray(b"\xee" * (stride * len(rows)))
        for i, r in enumerate(rows):
            data[i * stride:i * stride + row] = r.tobytes()
        view = {"buffer": 0, "byteOffset": sum(len(b) for b in blobs), "byteLength": len(data)}
        if attribute and stride != row:
            view["byteStride"] = stride
        blobs.append(bytes(data) + b"\0" * (-len(data) % 4))
        views.append(view)
        accessor = {"bufferView": len(views) - 1, "componentType": kind, "count": len(rows),
                    "type": [None, "SCALAR", "VEC2", "VEC3", "VEC4"][rows.shape[1]] if attribute else "SCALAR"}
        if kind != FLOAT and attribute:
            accessor["normalized"] = True
        if kind == FLOAT and rows.shape[1] == 3:
            accessor["min"], accessor["max"] = rows.min(axis=0).tolist(), rows.max(axis=0).tolist()
        accessors.append(accessor)
        return len(accessors) - 1

    primitive = {"attributes": {"POSITION": add(v, FLOAT)},
                 "indices": add(np.asarray(f).reshape(-1), UINT, attribute=False)}
    for name, (values, kind) in attributes.items():
        primitive["attributes"][name] = add(values, kind)
    if share is not None:
        name, other = (accessors[primitive["attributes"][a]] for a in share)
        name["bufferView"] = other["bufferView"]
    gltf = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
            "meshes": [{"primitives": [primitive]}], "accessors": accessors, "bufferViews": views}
    binary = b"".join(blobs)
    gltf["buffers"] = [{"byteLength": len(binary)}]
    data = glb_bytes(gltf, binary)
    with open(path, "wb") as out:
        out.write(data)
    return str(path)


def png_bytes(pixels):
    """An RGB PNG of ``pixels`` (h, w, 3) uint8, written here with zlib."""
    import zlib

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    h, w, _ = pixels.shape
    rows = b"".join(b"\0" + pixels[y].tobytes() for y in range(h))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(rows)) + chunk(b"IEND", b""))


def sphere_colours(v, channels):
    """(n, channels) colours in 0..1, none on a 1/255 step: red = (z + 1) / 2, alpha not opaque."""
    colours = np.column_stack([(v[:, 2] + 1) / 2, np.full(len(v), 0.3), (v[:, 0] + 1) / 3, np.full(len(v), 0.6)])
    return colours[:, :channels]


# --------------------------------------------------------------------------- outputs, read here


class Glb:
    """A GLB output parsed here: ``gltf`` (its JSON), ``binary`` (its BIN chunk), after checking its layout."""

    def __init__(self, path):
        data = open(path, "rb").read()
        magic, version, length = struct.unpack_from("<4sII", data, 0)
        assert (magic, version, length) == (b"glTF", 2, len(data))
        json_length, kind = struct.unpack_from("<I4s", data, 12)
        assert kind == b"JSON" and json_length % 4 == 0
        text = data[20:20 + json_length]
        assert text == text.rstrip(b" ") + b" " * (len(text) - len(text.rstrip(b" ")))  # (padded with spaces)
        self.gltf = json.loads(text)
        at = 20 + json_length
        bin_length, kind = struct.unpack_from("<I4s", data, at)
        assert kind == b"BIN\0" and bin_length % 4 == 0 and at + 8 + bin_length == len(data)
        self.binary = data[at + 8:]
        (buffer,) = self.gltf["buffers"]
        assert "uri" not in buffer and buffer["byteLength"] <= bin_length < buffer["byteLength"] + 4
        for view in self.gltf["bufferViews"]:
            assert view.get("buffer", 0) == 0 and view.get("byteOffset", 0) % 4 == 0
            assert view.get("byteOffset", 0) + view["byteLength"] <= buffer["byteLength"]
            if "byteStride" in view:
                assert 4 <= view["byteStride"] <= 252 and view["byteStride"] % 4 == 0
        for accessor in self.gltf["accessors"]:
            view = self.gltf["bufferViews"][accessor["bufferView"]]
            row = _NUMPY[accessor["componentType"]].itemsize * _WIDTHS[accessor["type"]]
            stride = view.get("byteStride", row)
            assert stride >= row and accessor.get("byteOffset", 0) % _NUMPY[accessor["componentType"]].itemsize == 0
            assert accessor.get("byteOffset", 0) + stride * (accessor["count"] - 1) + row <= view["byteLength"]
            if accessor["componentType"] == FLOAT:
                assert "normalized" not in accessor or accessor["normalized"] is False
        (mesh,) = self.gltf["meshes"]
        (self.primitive,) = mesh["primitives"]
        self.n = self.gltf["accessors"][self.primitive["attributes"]["POSITION"]]["count"]
        for name, index in self.primitive["attributes"].items():
            accessor = self.gltf["accessors"][index]
            view = self.gltf["bufferViews"][accessor["bufferView"]]
            assert accessor["count"] == self.n, name
            # (a vertex attribute's every element at a 4-byte boundary)
            assert (view.get("byteOffset", 0) + accessor.get("byteOffset", 0)) % 4 == 0, name
            assert view.get("byteStride", 4) % 4 == 0, name
        indices = self.values(self.primitive["indices"])
        assert indices.max() < self.n

    def values(self, index) -> np.ndarray:
        """Accessor ``index``'s rows as stored, (count, width)."""
        accessor = self.gltf["accessors"][index]
        view = self.gltf["bufferViews"][accessor["bufferView"]]
        kind, width = _NUMPY[accessor["componentType"]], _WIDTHS[accessor["type"]]
        stride = view.get("byteStride", kind.itemsize * width)
        start = view.get("byteOffset", 0) + accessor.get("byteOffset", 0)
        return np.ndarray((accessor["count"], width), dtype=kind, buffer=self.binary, offset=start,
                          strides=(stride, kind.itemsize)).copy()

    def attribute(self, name) -> tuple[np.ndarray, dict]:
        index = self.primitive["attributes"][name]
        return self.values(index), self.gltf["accessors"][index]

    def material(self) -> dict:
        return self.gltf["materials"][self.primitive["material"]] if "material" in self.primitive else {}


def assert_colour_0(out, meant, kind):
    """``out``'s COLOR_0 is ``meant`` (n, k) as ``kind`` stores it, exactly: float32 bit for bit, integers equal."""
    values, accessor = Glb(out).attribute("COLOR_0")
    assert accessor["componentType"] == kind
    assert accessor.get("normalized", False) is (kind != FLOAT)
    assert accessor["type"] == f"VEC{meant.shape[1]}"
    if kind == FLOAT:
        np.testing.assert_array_equal(values.view(np.uint32), meant.astype(np.float32).view(np.uint32))
    else:
        np.testing.assert_array_equal(values, np.rint(meant * (65535 if kind == USHORT else 255)))
    assert accessor["min"] == values.min(axis=0).tolist() and accessor["max"] == values.max(axis=0).tolist()


def assert_trimesh_loads(out, n):
    loaded = trimesh.load(out, process=False, force="mesh")
    assert len(loaded.vertices) == n


# --------------------------------------------------------------------------- COLOR_0 at the input's precision


@pytest.mark.parametrize("channels", [3, 4])
@pytest.mark.parametrize("textured", [False, True])
def test_float_ply_colours_reach_a_glb_as_float32_bit_for_bit(tmp_path, channels, textured):
    # trimesh reads them as bytes (or, beside texture coordinates, a float 'color' that its writer made bytes).
    v, f = icosphere(1)
    stored = sphere_colours(v, channels).astype(np.float32)
    rows = [(name, "float", stored[:, j]) for j, name in enumerate(["red", "green", "blue", "alpha"][:channels])]
    if textured:
        rows += [("s", "float", (v[:, 0] + 1) / 2), ("t", "float", (v[:, 1] + 1) / 2)]
    src = binary_ply(tmp_path / "in.ply", v, f, vertex=rows)
    out = tmp_path / "out.glb"
    assert run("displace", src, out, *FAST) == 0
    assert_colour_0(out, stored, FLOAT)
    glb = Glb(out)
    assert glb.n == len(v) and ("TEXCOORD_0" in glb.primitive["attributes"]) is textured
    assert_trimesh_loads(out, len(v))


@pytest.mark.parametrize("kind, channels, opaque", [(FLOAT, 3, False), (FLOAT, 4, False), (FLOAT, 4, True),
                                                     (USHORT, 3, False), (USHORT, 4, False)])
@pytest.mark.parametrize("textured", [False, True])
def test_a_glb_colour_0_keeps_its_component_type_and_width(tmp_path, kind, channels, opaque, textured):
    v, f = icosphere(1)
    meant = sphere_colours(v, channels)
    if opaque:
        meant[:, 3] = 1.0  # (kept VEC4: a GLB output writes COLOR_0 as wide as the file's)
    stored = meant.astype(np.float32) if kind == FLOAT else np.rint(meant * 65535).astype(np.uint16)
    attributes = {"COLOR_0": (stored, kind)}
    if textured:
        attributes["TEXCOORD_0"] = (((v[:, :2] + 1) / 2).astype(np.float32), FLOAT)
    src = glb_input(tmp_path / "in.glb", v, f, attributes)
    out = tmp_path / "out.glb"
    assert run("displace", src, out, *FAST) == 0
    assert_colour_0(out, stored.astype(np.float64) / (1 if kind == FLOAT else 65535), kind)
    assert_trimesh_loads(out, len(v))


@pytest.mark.parametrize("seams", [False, True])
def test_obj_colours_reach_a_glb_as_float32(tmp_path, seams):
    # Full-precision numbers on the v lines: trimesh wrote them as bytes.
    v, f = icosphere(1)
    colours = sphere_colours(v, 3)
    lines = [f"v {a!r} {b!r} {c!r} {r!r} {g!r} {bl!r}" for (a, b, c), (r, g, bl) in zip(v.tolist(), colours.tolist())]
    if seams:  # (every vertex has two vt, alternating between faces: the GLB's vertices are split copies)
        lines += [f"vt {i / len(v)!r} {k / 2}" for i in range(len(v)) for k in range(2)]
        lines += ["f " + " ".join(f"{a + 1}/{2 * a + 1 + j % 2}" for a in face) for j, face in enumerate(f.tolist())]
    else:
        lines += ["f " + " ".join(str(a + 1) for a in face) for face in f.tolist()]
    src = tmp_path / "in.obj"
    src.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out.glb"
    assert run("displace", src, out, *FAST) == 0
    glb = Glb(out)
    positions, _ = glb.attribute("POSITION")
    # Each vertex written is a copy of the v line at its place (split at seams, in another order).
    source = np.array([np.flatnonzero((v.astype(np.float32) == p).all(axis=1))[0] for p in positions])
    assert_colour_0(out, colours[source], FLOAT)
    assert_trimesh_loads(out, len(positions))


@pytest.mark.parametrize("kind", [FLOAT, USHORT])
def test_subdivided_colours_are_interpolated_and_written_at_the_inputs_precision(tmp_path, kind):
    v, f = icosphere(1)
    meant = sphere_colours(v, 4)
    stored = meant.astype(np.float32) if kind == FLOAT else np.rint(meant * 65535).astype(np.uint16)
    if kind == FLOAT:
        rows = [(name, "float", stored[:, j]) for j, name in enumerate(["red", "green", "blue", "alpha"])]
        src = binary_ply(tmp_path / "in.ply", v, f, vertex=rows)
    else:
        src = glb_input(tmp_path / "in.glb", v, f, {"COLOR_0": (stored, USHORT)})
    out = tmp_path / "out.glb"
    assert run("displace", src, out, "--subdivide", "1", *FAST) == 0
    glb = Glb(out)
    values, accessor = glb.attribute("COLOR_0")
    positions, _ = glb.attribute("POSITION")
    assert accessor["componentType"] == kind and accessor["type"] == "VEC4" and glb.n > 2 * len(v)
    scale = 1.0 if kind == FLOAT else 65535.0
    # The input's vertices come first, as they were; the new ones are midpoints, red linear in z as meant.
    np.testing.assert_array_equal(values[:len(v)], stored)
    red = (positions[len(v):, 2].astype(np.float64) + 1) / 2
    np.testing.assert_allclose(values[len(v):, 0] / scale, red, rtol=0, atol=1e-6 if kind == FLOAT else 1 / 65535)


@pytest.mark.parametrize("source", ["glb", "ply"])
def test_byte_colours_stay_trimeshs_normalized_bytes(tmp_path, source):
    # (A guard, as before the change: 8-bit colours are written as trimesh writes them, RGBA bytes.)
    v, f = icosphere(1)
    stored = np.rint(sphere_colours(v, 3) * 255).astype(np.uint8)
    if source == "glb":
        src = glb_input(tmp_path / "in.glb", v, f, {"COLOR_0": (stored, UBYTE)})
    else:
        rows = [(name, "uchar", stored[:, j]) for j, name in enumerate(["red", "green", "blue"])]
        src = binary_ply(tmp_path / "in.ply", v, f, vertex=rows)
    out = tmp_path / "out.glb"
    assert run("displace", src, out, *FAST) == 0
    values, accessor = Glb(out).attribute("COLOR_0")
    assert accessor["componentType"] == UBYTE and accessor["normalized"] is True and accessor["type"] == "VEC4"
    np.testing.assert_array_equal(values, np.column_stack([stored, np.full(len(v), 255)]))


def test_colour_0_on_a_shared_view_gets_its_own_and_the_buffer_is_laid_out_again(tmp_path):
    # trimesh gives equal bytes one view; an image or another accessor after COLOR_0 moves when it grows.
    from perlin_warp.cli.glb_write import with_colour_0

    v, f = icosphere(1)
    other = np.rint(sphere_colours(v, 4) * 255).astype(np.uint8)
    src = glb_input(tmp_path / "in.glb", v, f, {"COLOR_0": (other, UBYTE), "_OTHER": (other, UBYTE),
                                                "_LAST": (np.arange(len(v), dtype=np.float32), FLOAT)},
                    share=("COLOR_0", "_OTHER"))
    meant = sphere_colours(v, 3)
    out = tmp_path / "out.glb"
    out.write_bytes(with_colour_0(open(src, "rb").read(), meant, USHORT))
    before, after = Glb(src), Glb(out)
    assert_colour_0(out, meant, USHORT)
    assert after.gltf["bufferViews"][after.gltf["accessors"][after.primitive["attributes"]["COLOR_0"]]["bufferView"]] \
        ["byteStride"] == 8  # (3 shorts, padded to 4-byte elements)
    for name in ("POSITION", "_OTHER", "_LAST"):
        np.testing.assert_array_equal(after.attribute(name)[0], before.attribute(name)[0])
    np.testing.assert_array_equal(after.values(after.primitive["indices"]), before.values(before.primitive["indices"]))


# --------------------------------------------------------------------------- a PLY's texture


def test_a_ply_texture_file_reaches_a_glb_at_full_strength(tmp_path):
    # trimesh's PLY material is a SimpleMaterial of grey diffuse 0.4: the GLB's baseColorFactor was 0.4.
    v, f = icosphere(1)
    pixels = np.arange(4 * 3 * 3, dtype=np.uint8).reshape(4, 3, 3) * 7
    (tmp_path / "tex.png").write_bytes(png_bytes(pixels))
    uv = [("s", "float", (v[:, 0] + 1) / 2), ("t", "float", (v[:, 1] + 1) / 2)]
    src = binary_ply(tmp_path / "in.ply", v, f, vertex=uv, header=["comment TextureFile tex.png"])
    out = tmp_path / "out.glb"
    assert run("displace", src, out, *FAST) == 0
    glb = Glb(out)
    pbr = glb.material().get("pbrMetallicRoughness", {})
    assert pbr.get("baseColorFactor", [1, 1, 1, 1]) == [1, 1, 1, 1]
    assert set(pbr) <= {"baseColorTexture", "baseColorFactor"}  # (nothing made up: glTF's defaults)
    image = glb.gltf["images"][glb.gltf["textures"][pbr["baseColorTexture"]["index"]]["source"]]
    view = glb.gltf["bufferViews"][image["bufferView"]]
    from PIL import Image

    start = view.get("byteOffset", 0)
    embedded = Image.open(io.BytesIO(glb.binary[start:start + view["byteLength"]]))
    np.testing.assert_array_equal(np.asarray(embedded.convert("RGB")), pixels)
    assert "TEXCOORD_0" in glb.primitive["attributes"]
    assert_trimesh_loads(out, len(v))


@pytest.mark.parametrize("header", [[], ["comment TextureFile missing.png"]])
def test_ply_texture_coordinates_without_a_texture_get_no_made_up_material(tmp_path, header):
    # trimesh's default: grey 0.4 with a made-up 2x2 grey image, which the GLB output embedded.
    v, f = icosphere(1)
    uv = [("s", "float", (v[:, 0] + 1) / 2), ("t", "float", (v[:, 1] + 1) / 2)]
    src = binary_ply(tmp_path / "in.ply", v, f, vertex=uv, header=header)
    out = tmp_path / "out.glb"
    assert run("displace", src, out, *FAST) == 0
    glb = Glb(out)
    assert "images" not in glb.gltf and "textures" not in glb.gltf
    assert glb.material().get("pbrMetallicRoughness", {}).get("baseColorFactor", [1, 1, 1, 1]) == [1, 1, 1, 1]
    assert "TEXCOORD_0" in glb.primitive["attributes"]
