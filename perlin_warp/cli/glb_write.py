"""COLOR_0 in a GLB output at the precision of the colours it was made from.

trimesh's glTF writer writes COLOR_0 as normalized unsigned bytes, RGBA,
whatever it is given: a float PLY's colours, a GLB's float or 16-bit
COLOR_0, an OBJ's ``v x y z r g b`` numbers came out rounded to 1/255. The
command lets trimesh write the file, then :func:`with_colour_0` rewrites
that one accessor and its buffer view in the GLB's chunks, as glTF 2.0
allows COLOR_0 to be stored: FLOAT, or normalized UNSIGNED_BYTE /
UNSIGNED_SHORT, VEC3 or VEC4.

Layout rules kept (glTF 2.0, "Binary glTF Layout" and "Data Alignment"):
each element of a vertex attribute starts on a 4-byte boundary, so a row
that is not a multiple of 4 bytes (unsigned short VEC3: 6) is padded and
its buffer view gets a ``byteStride``; every buffer view starts on a 4-byte
boundary; the JSON chunk is padded with spaces and the BIN chunk with zeros
to 4 bytes; the buffer's ``byteLength``, both chunk lengths and the file
length are those of the bytes written.
"""

from __future__ import annotations

import json
import struct

import numpy as np

FLOAT, UNSIGNED_BYTE, UNSIGNED_SHORT = 5126, 5121, 5123
# What a component type stores colours as: numpy type, and the number 1.0 is written as (None: as is).
_STORED = {FLOAT: (np.dtype("<f4"), None), UNSIGNED_BYTE: (np.dtype("u1"), 255.0),
           UNSIGNED_SHORT: (np.dtype("<u2"), 65535.0)}
_JSON, _BIN = 0x4E4F534A, 0x004E4942


def colour_0_type(source_type: int | None) -> int:
    """The component type a GLB output's COLOR_0 takes for fine colours read from a file whose own is ``source_type``.

    A GLB's 16-bit COLOR_0 stays 16-bit; everything else finer than bytes
    (a GLB's float COLOR_0, a PLY's float colours, an OBJ's text numbers:
    ``source_type`` None) is written as float32, the finest glTF holds.
    """
    return UNSIGNED_SHORT if source_type == UNSIGNED_SHORT else FLOAT


def with_colour_0(glb: bytes, colours: np.ndarray, component_type: int) -> bytes:
    """``glb`` with its COLOR_0 holding ``colours`` as ``component_type``; ``glb`` itself where it has no such COLOR_0.

    Parameters
    ----------
    glb : bytes
        A GLB 2.0 file with its buffer in its BIN chunk, as trimesh writes it.
    colours : (n, 3|4) float
        In 0..1, one row per vertex: VEC3 or VEC4 as wide as this.
    component_type : int
        :data:`FLOAT`, :data:`UNSIGNED_SHORT` or :data:`UNSIGNED_BYTE`
        (the two integer types normalized).

    Only a file of one mesh primitive whose COLOR_0 has ``n`` rows is
    rewritten (what trimesh writes of one mesh with vertex colours). Its
    accessor takes the new type and a buffer view of its own (the one it had
    when nothing else uses that; trimesh shares views of equal bytes), and
    the buffer is laid out again view by view, so no old bytes are left
    unreferenced. Everything else in the JSON is kept as it was.
    """
    colours = np.asarray(colours, dtype=np.float64)
    if colours.ndim != 2 or colours.shape[1] not in (3, 4):
        raise ValueError(f"colours must be (n, 3) or (n, 4), got shape {colours.shape}")
    if component_type not in _STORED:
        raise ValueError(f"component_type must be one of {sorted(_STORED)}, got {component_type!r}")
    gltf, binary = _chunks(glb)
    primitives = [p for mesh in gltf.get("meshes", []) for p in mesh.get("primitives", [])]
    index = primitives[0].get("attributes", {}).get("COLOR_0") if len(primitives) == 1 else None
    if not isinstance(index, int) or not len(colours) or gltf["accessors"][index].get("count") != len(colours):
        return glb
    accessor = gltf["accessors"][index]
    values = _stored(colours, component_type)
    rows, stride = _padded(values)
    old_view = accessor.get("bufferView")
    view = {"buffer": 0, "byteOffset": 0, "byteLength": len(rows)}
    if stride != values.shape[1] * values.itemsize:
        view["byteStride"] = stride
    views = gltf["bufferViews"]
    contents = [binary[v.get("byteOffset", 0):v.get("byteOffset", 0) + v["byteLength"]] for v in views]
    if isinstance(old_view, int) and _references(gltf).count(old_view) == 1:
        views[old_view], contents[old_view] = view, rows
    else:
        views.append(view)
        contents.append(rows)
        old_view = len(views) - 1
    for key in ("byteOffset", "normalized", "sparse", "min", "max"):  # (they described trimesh's bytes)
        accessor.pop(key, None)
    accessor.update({"bufferView": old_view, "componentType": component_type, "type": f"VEC{colours.shape[1]}",
                     "max": values.max(axis=0).tolist(), "min": values.min(axis=0).tolist()})
    if component_type != FLOAT:
        accessor["normalized"] = True  # (glTF: never set for FLOAT)
    return _glb(gltf, _laid_out(views, contents))


def _stored(colours: np.ndarray, component_type: int) -> np.ndarray:
    """``colours`` in 0..1 as the numbers ``component_type`` stores, (n, k) of its little-endian type."""
    dtype, scale = _STORED[component_type]
    if scale is None:
        return colours.astype(dtype)  # (a float32 colour read as float64 comes back bit for bit)
    return np.rint(np.clip(colours, 0.0, 1.0) * scale).astype(dtype)


def _padded(values: np.ndarray) -> tuple[bytes, int]:
    """``values``' rows, each padded with zeros to a multiple of 4 bytes (as vertex attributes are); (bytes, stride)."""
    row = values.shape[1] * values.itemsize
    stride = -(-row // 4) * 4
    padded = np.zeros((len(values), stride), dtype=np.uint8)
    padded[:, :row] = np.ascontiguousarray(values).view(np.uint8).reshape(len(values), row)
    return padded.tobytes(), stride


def _references(node) -> list[int]:
    """Every ``bufferView`` index named anywhere in a glTF JSON tree (accessors, sparse, images, extensions)."""
    found = []
    if isinstance(node, dict):
        for key, value in node.items():
            if key == "bufferView" and isinstance(value, int):
                found.append(value)
            else:
                found.extend(_references(value))
    elif isinstance(node, list):
        for value in node:
            found.extend(_references(value))
    return found


def _laid_out(views: list, contents: list) -> bytes:
    """The buffer of ``contents``, one after another, each at a 4-byte boundary; ``views``' offsets set to match."""
    parts, offset = [], 0
    for view, data in zip(views, contents):
        view["byteOffset"] = offset
        view["byteLength"] = len(data)
        parts.append(data + b"\0" * (-len(data) % 4))
        offset += len(parts[-1])
    return b"".join(parts)


def _chunks(glb: bytes) -> tuple[dict, bytes]:
    """A GLB's JSON (parsed) and its BIN chunk's bytes; ValueError for what trimesh would not have written."""
    magic, version, length = struct.unpack_from("<4sII", glb, 0)
    if magic != b"glTF" or version != 2 or length != len(glb):
        raise ValueError("not a whole glTF 2.0 binary")
    json_length, kind = struct.unpack_from("<II", glb, 12)
    if kind != _JSON:
        raise ValueError("the first chunk of the GLB is not JSON")
    gltf = json.loads(glb[20:20 + json_length])
    at = 20 + json_length
    if at + 8 > len(glb):
        raise ValueError("the GLB has no BIN chunk")
    bin_length, kind = struct.unpack_from("<II", glb, at)
    buffers = gltf.get("buffers", [])
    if kind != _BIN or len(buffers) != 1 or "uri" in buffers[0]:
        raise ValueError("the GLB's buffer is not its one BIN chunk")
    return gltf, glb[at + 8:at + 8 + bin_length]


def _glb(gltf: dict, binary: bytes) -> bytes:
    """A GLB 2.0 of ``gltf`` and its one buffer ``binary`` (JSON padded with spaces, BIN with zeros)."""
    gltf["buffers"][0]["byteLength"] = len(binary)
    text = json.dumps(gltf, separators=(",", ":")).encode("utf-8")
    text += b" " * (-len(text) % 4)
    binary += b"\0" * (-len(binary) % 4)
    total = 12 + 8 + len(text) + 8 + len(binary)
    return (struct.pack("<4sII", b"glTF", 2, total) + struct.pack("<II", len(text), _JSON) + text
            + struct.pack("<II", len(binary), _BIN) + binary)
