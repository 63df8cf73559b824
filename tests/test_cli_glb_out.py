"""What a GLB output holds of its input's texture, in-process.

A PLY's ``TextureFile`` at full strength (trimesh's PLY material is grey
0.4). Every input is built here (PLY rows with numpy, PNG with zlib);
every output is parsed here from its chunks with struct, json and numpy and
checked against the layout rules of glTF 2.0, never read with trimesh
(the writer under test) except to show that it still loads what is written.
All at ``--amplitude 0``: the output's vertices are the input's.
"""

import io
import json
import struct

import numpy as np
import pytest
import trimesh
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


def png_bytes(pixels):
    """An RGB PNG of ``pixels`` (h, w, 3) uint8, written here with zlib."""
    import zlib

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    h, w, _ = pixels.shape
    rows = b"".join(b"\0" + pixels[y].tobytes() for y in range(h))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(rows)) + chunk(b"IEND", b""))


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


def assert_trimesh_loads(out, n):
    loaded = trimesh.load(out, process=False, force="mesh")
    assert len(loaded.vertices) == n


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
