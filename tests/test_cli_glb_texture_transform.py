"""A GLB whose material transforms TEXCOORD_0 with ``KHR_texture_transform``, in-process.

trimesh ignores the extension: an OBJ output wrote the untransformed
``vt`` (for gltfpack's quantised TEXCOORD_0, ``q / 65535``) and a GLB output
dropped the transform, the texture mapped wrongly in both, exit 0, no word.
Every GLB is built here byte by byte (JSON and binary chunks, a PNG written
with zlib); every output is read back here (OBJ text, GLB chunks with
struct and json), never with the code under test. The transform meant is
written here from the specification: ``T(offset) R(rotation) S(scale)`` as
3 x 3 homogeneous matrices, the rotation as the specification prints it
(``cos sin / -sin cos`` by rows), which its example fixes: ``offset [0, 1]``,
``rotation`` pi/2, ``scale [0.5, 0.5]`` is "the lower left quadrant".
"""

import json
import math
import struct
import zlib

import numpy as np
import pytest
from glb_chunks import glb_bytes
from meshes_for_tests import icosphere

from perlin_warp.cli import main

FAST = ["--device", "cpu", "-q", "--amplitude", "0"]
FLOAT, UBYTE, USHORT, UINT = 5126, 5121, 5123, 5125
_NUMPY = {FLOAT: np.dtype("<f4"), UBYTE: np.dtype("u1"), USHORT: np.dtype("<u2"), UINT: np.dtype("<u4")}
_WIDTHS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}
KHR = "KHR_texture_transform"
# Not on any 1/255 or 1/65535 step, a rotation of no special angle, a scale of each sign.
OFFSET, ROTATION, SCALE = [0.25, -0.375], 0.7, [0.5, -1.25]


def run(*argv):
    return main([str(a) for a in argv])


def meant_uv(uv, offset=(0, 0), rotation=0.0, scale=(1, 1)):
    """``uv`` (n, 2) mapped by T(offset) R(rotation) S(scale), homogeneous 3 x 3 matrices, in float64."""
    c, s = math.cos(rotation), math.sin(rotation)
    t = np.array([[1, 0, offset[0]], [0, 1, offset[1]], [0, 0, 1]], np.float64)
    r = np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]], np.float64)
    k = np.array([[scale[0], 0, 0], [0, scale[1], 0], [0, 0, 1]], np.float64)
    rows = np.column_stack([uv, np.ones(len(uv))]) @ (t @ r @ k).T
    return rows[:, :2]


# --------------------------------------------------------------------------- inputs, written here


def png_bytes():
    """A 2 x 2 RGB PNG, written here with zlib."""
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    rows = b"".join(b"\0" + bytes([200, 10, 10, 10, 200, 10]) for _ in range(2))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 2, 2, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(rows)) + chunk(b"IEND", b""))


def textured_glb(path, v, f, stored, kind, infos, extensions_used=(KHR,), required=()):
    """A GLB of one primitive (POSITION, TEXCOORD_0 ``stored`` as ``kind``, normalized if an integer) and one material.

    ``infos``: {slot: textureInfo extras} for the material's textureInfos,
    each of texture 0 (one PNG); slots ``baseColorTexture`` and
    ``metallicRoughnessTexture`` go under ``pbrMetallicRoughness``.
    """
    binary, views, accessors = bytearray(), [], []

    def add(values, component, **extra):
        rows = np.ascontiguousarray(values, dtype=_NUMPY[component])
        rows = rows.reshape(len(rows), -1)
        binary.extend(b"\0" * (-len(binary) % 4))
        views.append({"buffer": 0, "byteOffset": len(binary), "byteLength": rows.nbytes})
        binary.extend(rows.tobytes())
        accessors.append({"bufferView": len(views) - 1, "componentType": component, "count": len(rows),
                          "type": ["", "SCALAR", "VEC2", "VEC3", "VEC4"][rows.shape[1]], **extra})
        return len(accessors) - 1

    v32 = np.asarray(v, np.float32)
    texcoord = add(stored, kind, **({} if kind == FLOAT else {"normalized": True}))
    primitive = {"attributes": {"POSITION": add(v32, FLOAT, min=v32.min(0).tolist(), max=v32.max(0).tolist()),
                                "TEXCOORD_0": texcoord},
                 "indices": add(np.asarray(f).reshape(-1), UINT), "material": 0}
    image = png_bytes()
    binary.extend(b"\0" * (-len(binary) % 4))
    views.append({"buffer": 0, "byteOffset": len(binary), "byteLength": len(image)})
    binary.extend(image)
    material = {"name": "atlas"}
    for slot, extra in infos.items():
        holder = material.setdefault("pbrMetallicRoughness", {}) if slot in (
            "baseColorTexture", "metallicRoughnessTexture") else material
        holder[slot] = {"index": 0, **extra}
    gltf = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
            "meshes": [{"primitives": [primitive]}], "materials": [material], "textures": [{"source": 0}],
            "images": [{"bufferView": len(views) - 1, "mimeType": "image/png"}], "accessors": accessors,
            "bufferViews": views, "buffers": [{"byteLength": len(binary)}]}
    if extensions_used:
        gltf["extensionsUsed"] = list(extensions_used)
    if required:
        gltf["extensionsRequired"] = list(required)
    with open(path, "wb") as out:
        out.write(glb_bytes(gltf, bytes(binary)))
    return str(path)


def transform(offset=OFFSET, rotation=ROTATION, scale=SCALE, **extra):
    return {"extensions": {KHR: {"offset": list(offset), "rotation": rotation, "scale": list(scale), **extra}}}


def sphere_uv(v):
    """(n, 2) float64 in 0..1, none on a quantisation step: u from x, v from y."""
    return np.column_stack([(v[:, 0] + 1) / 2.1 + 0.01, (v[:, 1] + 1) / 2.3 + 0.02])


def stored_as(uv, kind):
    """``uv`` as ``kind`` stores it, and the values glTF reads back from that (q / max for the integers)."""
    if kind == FLOAT:
        stored = uv.astype(np.float32)
        return stored, stored.astype(np.float64)
    top = np.iinfo(_NUMPY[kind]).max
    stored = np.rint(uv * top).astype(_NUMPY[kind])
    return stored, stored / top


# --------------------------------------------------------------------------- outputs, read here


def obj_rows(path, key):
    return np.array([line.split()[1:] for line in open(path) if line.startswith(key + " ")], dtype=np.float64)


def obj_uv_per_vertex(path, v):
    """The ``vt`` of each of the input's vertices ``v`` (n, 2), from the OBJ's f lines (one vt per v here)."""
    written = obj_rows(path, "v")[:, :3]
    row = np.argmin(np.linalg.norm(written[:, None, :] - np.asarray(v)[None], axis=2), axis=1)
    corners = [c.split("/") for line in open(path) if line.startswith("f ") for c in line.split()[1:]]
    vt = obj_rows(path, "vt")
    uv = np.full((len(v), 2), np.nan)
    for c in corners:
        uv[row[int(c[0]) - 1]] = vt[int(c[1]) - 1]
    return uv


def glb_chunks(path):
    """A GLB's JSON (parsed) and its BIN chunk, from its bytes."""
    data = open(path, "rb").read()
    assert data[:4] == b"glTF" and struct.unpack_from("<I", data, 8)[0] == len(data)
    json_length, kind = struct.unpack_from("<I4s", data, 12)
    assert kind == b"JSON"
    gltf = json.loads(data[20:20 + json_length])
    at = 20 + json_length
    bin_length, kind = struct.unpack_from("<I4s", data, at)
    assert kind == b"BIN\0"
    return gltf, data[at + 8:at + 8 + bin_length]


def glb_uv_per_vertex(path, v):
    """The output's TEXCOORD_0 as glTF reads it (float, or normalized integers / max) for each input vertex."""
    gltf, binary = glb_chunks(path)
    (primitive,) = gltf["meshes"][0]["primitives"]

    def values(index):
        accessor = gltf["accessors"][index]
        view = gltf["bufferViews"][accessor["bufferView"]]
        kind, width = _NUMPY[accessor["componentType"]], _WIDTHS[accessor["type"]]
        stride = view.get("byteStride", kind.itemsize * width)
        rows = np.ndarray((accessor["count"], width), dtype=kind, buffer=binary,
                          offset=view.get("byteOffset", 0) + accessor.get("byteOffset", 0),
                          strides=(stride, kind.itemsize)).astype(np.float64)
        return rows / np.iinfo(kind).max if accessor.get("normalized") else rows

    written = values(primitive["attributes"]["POSITION"])
    row = np.argmin(np.linalg.norm(written[:, None, :] - np.asarray(v)[None], axis=2), axis=1)
    uv = np.full((len(v), 2), np.nan)
    uv[row] = values(primitive["attributes"]["TEXCOORD_0"])
    return uv, gltf


def mentions(node, name):
    """Whether ``name`` appears anywhere in the JSON tree ``node`` (a key or a string)."""
    if isinstance(node, dict):
        return any(k == name or mentions(x, name) for k, x in node.items())
    if isinstance(node, list):
        return any(mentions(x, name) for x in node)
    return node == name


def warnings_about(err, word):
    return [line for line in err.splitlines() if word in line]


# --------------------------------------------------------------------------- the transform applied


@pytest.mark.parametrize("kind", [FLOAT, USHORT, UBYTE])
def test_an_obj_output_holds_the_transformed_texture_coordinates(tmp_path, capsys, kind):
    v, f = icosphere(1)
    stored, read = stored_as(sphere_uv(v), kind)
    src = textured_glb(tmp_path / "in.glb", v, f, stored, kind, {"baseColorTexture": transform()})
    assert run("displace", src, tmp_path / "out.obj", *FAST) == 0
    assert not warnings_about(capsys.readouterr().err, KHR)
    meant = meant_uv(read, OFFSET, ROTATION, SCALE)
    meant[:, 1] = 1 - meant[:, 1]  # (OBJ's v is glTF's 1 - v)
    np.testing.assert_allclose(obj_uv_per_vertex(tmp_path / "out.obj", v), meant, rtol=0, atol=2e-6)


@pytest.mark.parametrize("kind", [FLOAT, USHORT, UBYTE])
def test_a_glb_output_holds_the_transformed_texture_coordinates_and_no_transform(tmp_path, kind):
    v, f = icosphere(1)
    stored, read = stored_as(sphere_uv(v), kind)
    src = textured_glb(tmp_path / "in.glb", v, f, stored, kind, {"baseColorTexture": transform()},
                       extensions_used=["KHR_mesh_quantization", KHR], required=["KHR_mesh_quantization"])
    assert run("displace", src, tmp_path / "out.glb", *FAST) == 0
    uv, gltf = glb_uv_per_vertex(tmp_path / "out.glb", v)
    np.testing.assert_allclose(uv, meant_uv(read, OFFSET, ROTATION, SCALE), rtol=0, atol=2e-6)
    assert not mentions(gltf, KHR), gltf.get("materials")
    assert "baseColorTexture" in gltf["materials"][0]["pbrMetallicRoughness"]  # (the texture is still there)


def test_the_specifications_example_samples_the_lower_left_quadrant(tmp_path):
    # offset [0, 1], rotation pi/2, scale [0.5, 0.5]: "only the lower left quadrant of the source image, rotated
    # clockwise 90 degrees" (glTF's v down: the lower half is v in 0.5..1). The corners, worked by hand.
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float64)
    f = np.array([[0, 1, 2], [0, 2, 3]])
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)
    example = {"extensions": {KHR: {"offset": [0, 1], "rotation": math.pi / 2, "scale": [0.5, 0.5]}}}
    src = textured_glb(tmp_path / "in.glb", v, f, uv, FLOAT, {"emissiveTexture": example})
    assert run("displace", src, tmp_path / "out.glb", *FAST) == 0
    meant = [[0, 1], [0, 0.5], [0.5, 0.5], [0.5, 1]]
    np.testing.assert_allclose(glb_uv_per_vertex(tmp_path / "out.glb", v)[0], meant, rtol=0, atol=1e-7)


def test_the_extensions_own_texcoord_0_overrides_the_texture_infos_1(tmp_path):
    v, f = icosphere(1)
    uv = sphere_uv(v).astype(np.float32)
    info = {**transform(texCoord=0), "texCoord": 1}
    src = textured_glb(tmp_path / "in.glb", v, f, uv, FLOAT, {"baseColorTexture": info})
    assert run("displace", src, tmp_path / "out.glb", *FAST) == 0
    np.testing.assert_allclose(glb_uv_per_vertex(tmp_path / "out.glb", v)[0], meant_uv(uv, OFFSET, ROTATION, SCALE),
                               rtol=0, atol=2e-6)


def test_textures_sharing_texture_coordinates_with_other_transforms_are_said_not_to_be_transformed(tmp_path, capsys):
    # One set of coordinates holds one transform: the base colour texture's is applied, the others are named.
    v, f = icosphere(1)
    uv = sphere_uv(v).astype(np.float32)
    infos = {"baseColorTexture": transform(), "normalTexture": transform(offset=[0.5, 0.5]),
             "occlusionTexture": {}, "emissiveTexture": transform()}
    src = textured_glb(tmp_path / "in.glb", v, f, uv, FLOAT, infos)
    assert run("displace", src, tmp_path / "out.obj", *FAST) == 0
    (line,) = warnings_about(capsys.readouterr().err, KHR)
    assert "base colour texture's is applied" in line and "normal and occlusion textures' are not" in line, line
    assert "emissive" not in line and src in line
    meant = meant_uv(uv, OFFSET, ROTATION, SCALE)
    meant[:, 1] = 1 - meant[:, 1]
    np.testing.assert_allclose(obj_uv_per_vertex(tmp_path / "out.obj", v), meant, rtol=0, atol=2e-6)


@pytest.mark.parametrize("bad, words", [({"offset": [0.5]}, "offset must be 2 finite numbers"),
                                        ({"rotation": "1"}, "rotation must be a finite number"),
                                        ({"texCoord": -1}, "texCoord must be an integer")])
def test_a_transform_that_is_not_valid_gltf_is_one_error_naming_it(tmp_path, capsys, bad, words):
    v, f = icosphere(1)
    src = textured_glb(tmp_path / "in.glb", v, f, sphere_uv(v), FLOAT, {"normalTexture": {"extensions": {KHR: bad}}})
    assert run("displace", src, tmp_path / "out.obj", *FAST) == 1
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    assert "error:" in lines[0] and src in lines[0] and "normal texture of its material 0" in lines[0], lines[0]
    assert words in lines[0], lines[0]
    assert not (tmp_path / "out.obj").exists()


# --------------------------------------------------------------------------- what is left as it was


def test_a_transform_of_texcoord_1_is_left_and_nothing_said(tmp_path, capsys):
    # The command reads TEXCOORD_0 alone: a transform of another set is no concern of its coordinates.
    v, f = icosphere(1)
    uv = sphere_uv(v).astype(np.float32)
    src = textured_glb(tmp_path / "in.glb", v, f, uv, FLOAT, {"baseColorTexture": transform(texCoord=1)})
    assert run("displace", src, tmp_path / "out.obj", *FAST) == 0
    assert not warnings_about(capsys.readouterr().err, KHR)
    np.testing.assert_allclose(obj_uv_per_vertex(tmp_path / "out.obj", v), np.column_stack([uv[:, 0], 1 - uv[:, 1]]),
                               rtol=0, atol=1e-7)


def test_two_primitives_of_one_transformed_material_are_each_transformed(tmp_path):
    # gltfpack's shape: several primitives of quantised coordinates, one material, merged by the command into one
    # mesh; the second primitive shares the first's TEXCOORD_0 accessor (the same bytes, read once).
    v, f = icosphere(1)
    stored, read = stored_as(sphere_uv(v), USHORT)
    src = textured_glb(tmp_path / "in.glb", v, f, stored, USHORT, {"baseColorTexture": transform()})
    gltf, binary = glb_chunks(src)
    (first,) = gltf["meshes"][0]["primitives"]
    moved = (v + [3, 0, 0]).astype(np.float32)
    binary += moved.tobytes()
    gltf["bufferViews"].append({"buffer": 0, "byteOffset": len(binary) - moved.nbytes, "byteLength": moved.nbytes})
    gltf["accessors"].append({"bufferView": len(gltf["bufferViews"]) - 1, "componentType": FLOAT, "count": len(v),
                              "type": "VEC3", "min": moved.min(0).tolist(), "max": moved.max(0).tolist()})
    second = {**first, "attributes": {**first["attributes"], "POSITION": len(gltf["accessors"]) - 1}}
    gltf["meshes"][0]["primitives"].append(second)
    gltf["buffers"][0]["byteLength"] = len(binary)
    with open(src, "wb") as out:
        out.write(glb_bytes(gltf, binary))
    assert run("displace", src, tmp_path / "out.obj", *FAST) == 0
    meant = meant_uv(read, OFFSET, ROTATION, SCALE)
    meant[:, 1] = 1 - meant[:, 1]
    both = obj_uv_per_vertex(tmp_path / "out.obj", np.concatenate([v, v + [3, 0, 0]]))
    np.testing.assert_allclose(both, np.concatenate([meant, meant]), rtol=0, atol=2e-6)
