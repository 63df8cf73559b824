"""What is wrong with a GLB's mesh data (an extension it needs, where its data lies), said before trimesh reads it.

A file whose ``extensionsRequired`` names a compression or instancing
extension (Draco, meshopt, GPU instancing) has its mesh in a form trimesh
does not read: it failed with "has all its vertices at one point", an
``IndexError``, or read the fallback bytes and drew something else, exit 0.

trimesh's glTF reader takes an accessor's bytes as its buffer view holds
them: a view reaching past the binary chunk failed with an empty
``AssertionError``, an accessor reaching past its view with numpy's "cannot
reshape array of size 123 into shape (42,3)", and a ``byteStride`` shorter
than the accessor's elements was read as overlapping rows (each vertex made
of the last one's bytes), without a word. Here every accessor a mesh
primitive uses (its attributes and its indices) is checked against glTF
2.0's layout rules, in the byte ranges alone (no data is read).
"""

from __future__ import annotations

import base64
import binascii
import os
import struct
import urllib.parse

from .glb_read import _COMPONENTS, _ROW, _chunks


# Extensions that change how a mesh's vertices or instances are read, which neither trimesh nor perlin-warp reads.
_UNREAD_EXTENSIONS = {
    "KHR_draco_mesh_compression": "Draco mesh compression",
    "EXT_meshopt_compression": "meshopt compression",
    "KHR_meshopt_compression": "meshopt compression",
    "EXT_mesh_gpu_instancing": "GPU instancing",
}


def glb_problem(path: str) -> str | None:
    """What keeps the GLB ``path``'s meshes from being read as glTF defines them; None if nothing does.

    An extension it requires that is not read here (:data:`_UNREAD_EXTENSIONS`),
    then the first accessor or buffer view of its mesh primitives whose
    bytes lie wrong. A file that cannot be parsed here, data in files
    outside the GLB, and accessors of types this check does not size
    (matrices) are left to trimesh's reading.
    """
    try:
        with open(path, "rb") as f:
            gltf, binary_at = _chunks(f)
        required = gltf.get("extensionsRequired") or []
        unread = [name for name in required if isinstance(name, str) and name in _UNREAD_EXTENSIONS]
        if unread:
            words = ", ".join(f"{name} ({_UNREAD_EXTENSIONS[name]})" for name in unread)
            return f"it requires the glTF extension {words}, which perlin-warp does not read: export it without"
        for b, buffer in enumerate(gltf.get("buffers", [])):
            if isinstance(buffer, dict) and isinstance(buffer.get("uri"), str):
                problem = _outside_buffer_problem(path, b, buffer)
                if problem is not None:
                    return problem
        for m, mesh in enumerate(gltf.get("meshes", [])):
            for p, primitive in enumerate(mesh.get("primitives", [])):
                uses = list(primitive.get("attributes", {}).items())
                if "indices" in primitive:
                    uses.append(("indices", primitive["indices"]))
                for name, index in uses:
                    problem = _accessor_problem(gltf, binary_at, index, f"{name} of mesh {m}, primitive {p}")
                    if problem is not None:
                        return f"not a valid GLB file: {problem}"
                mode = primitive.get("mode", 4)
                if mode not in _MODES:
                    return (f"not a valid GLB file: its mesh {m}, primitive {p} is drawn in mode {mode!r}, which glTF "
                            "does not define (0-6)")
                problem = _triangle_count_problem(gltf, primitive, f"mesh {m}, primitive {p}")
                if problem is not None:
                    return f"not a valid GLB file: {problem}"
    except (OSError, ValueError, KeyError, TypeError, IndexError, AttributeError, struct.error):
        return None
    return None


def _accessor_problem(gltf: dict, binary_at, index, use: str) -> str | None:
    accessors = gltf.get("accessors", [])
    if not _whole(index) or index >= len(accessors):
        return f"its {use} names the accessor {index!r}, which it does not have ({len(accessors)} accessors)"
    accessor = accessors[index]
    if not _whole(accessor.get("count")):
        return f"its accessor {index} ({use}) has the count {accessor.get('count')!r}, not a whole number"
    if "bufferView" not in accessor or accessor["componentType"] not in _COMPONENTS or accessor["type"] not in _ROW:
        return None  # (no view: zeros and sparse entries; a matrix: not sized here)
    view_index = accessor["bufferView"]
    views = gltf.get("bufferViews", [])
    if not _whole(view_index) or view_index >= len(views):
        return (f"its accessor {index} ({use}) names the buffer view {view_index!r}, which it does not have "
                f"({len(views)} buffer views)")
    view = views[view_index]
    buffer_index = view.get("buffer", 0)
    buffer = gltf["buffers"][buffer_index]
    outside = isinstance(buffer.get("uri"), str)
    if outside and _whole(buffer.get("byteLength")):
        # (glb_problem has checked that its data: URI or file holds its byteLength)
        size, holder = buffer["byteLength"], f"buffer {buffer_index}'s {buffer['byteLength']} bytes"
    elif buffer_index == 0 and not outside and binary_at is not None:
        size, holder = binary_at[1], f"binary chunk's {binary_at[1]} bytes"
    else:
        return None  # (a buffer this check cannot size: trimesh's reading says what is wrong)
    view_start, view_length = view.get("byteOffset", 0), view["byteLength"]
    if view_start + view_length > size:
        return (f"its buffer view {view_index} (bytes {view_start} to {view_start + view_length}) reaches past the "
                f"{holder}")
    row = _COMPONENTS[accessor["componentType"]].itemsize * _ROW[accessor["type"]]
    stride = view.get("byteStride") or row
    if stride < row:
        return (f"its buffer view {view_index} has a byteStride of {stride} bytes, under the {row} bytes of each "
                f"element of accessor {index} ({use}): its rows would overlap")
    count, offset = accessor["count"], accessor.get("byteOffset", 0)
    span = stride * (count - 1) + row if count else 0
    if offset + span > view_length:
        return (f"its accessor {index} ({use}) needs {span} bytes from byte {offset} of buffer view {view_index}, "
                f"which holds {view_length}")
    return None


def _outside_buffer_problem(path: str, index: int, buffer: dict) -> str | None:
    """What is wrong with a buffer held outside the GLB (a ``data:`` URI or a file beside it); None if nothing.

    trimesh's reader failed on these with an empty ``AssertionError`` (too
    few bytes), base64's own message, or advice for its Python API (a path
    outside the file's folder).
    """
    uri, declared = buffer["uri"], buffer.get("byteLength")
    if uri.startswith("data:"):
        head, _, payload = uri.partition(",")
        if not head.endswith(";base64"):
            return f"not a valid GLB file: its buffer {index}'s data: URI is not base64 (the form glTF defines)"
        try:
            held = len(base64.b64decode(payload, validate=True))
        except (binascii.Error, ValueError):
            return f"not a valid GLB file: its buffer {index}'s data: URI is not valid base64"
        where = "data: URI"
    else:
        folder = os.path.dirname(os.path.abspath(path))
        name = uri  # (as written, as trimesh looks for it first; then percent-decoded, as glTF means it)
        if not os.path.exists(os.path.join(folder, uri)):
            name = urllib.parse.unquote(uri)
        target = os.path.normpath(os.path.join(folder, name))
        if os.path.isabs(name) or os.path.commonpath([folder, target]) != folder:
            return (f"its buffer {index} is the file {name!r}, outside the GLB's folder: perlin-warp reads buffer "
                    "files only beside the GLB or below its folder")
        if not os.path.isfile(target):
            there = "a folder, not a file" if os.path.isdir(target) else "not there"
            return f"its buffer {index} is the file {name!r} beside it, which is {there}"
        held = os.path.getsize(target)
        where = f"file {name!r}"
    if _whole(declared) and held < declared:
        return (f"not a valid GLB file: its buffer {index} ({where}) holds {held} bytes, under the {declared} its "
                "byteLength declares")
    return None


# glTF's primitive modes; 4-6 have faces.
_MODES = {0: "points", 1: "lines", 2: "line loops", 3: "line strips", 4: "triangles", 5: "triangle strips",
          6: "triangle fans"}


def faceless_primitives(path: str) -> str | None:
    """What the GLB ``path``'s primitives are drawn as when none has faces (``'line strips and points'``); else None."""
    try:
        with open(path, "rb") as f:
            gltf, _ = _chunks(f)
        modes = sorted({p.get("mode", 4) for mesh in gltf.get("meshes", []) for p in mesh.get("primitives", [])})
    except (OSError, ValueError, KeyError, TypeError, IndexError, AttributeError, struct.error):
        return None
    if not modes or any(mode not in _MODES or mode >= 4 for mode in modes):
        return None
    return " and ".join(_MODES[mode] for mode in modes)


def _triangle_count_problem(gltf: dict, primitive: dict, use: str) -> str | None:
    """A triangle list (mode 4, the default) whose corners are not a multiple of 3 (trimesh: numpy's reshape error)."""
    if primitive.get("mode", 4) != 4:
        return None
    if "indices" in primitive:
        corners, what = gltf["accessors"][primitive["indices"]]["count"], "indices"
    elif "POSITION" in primitive.get("attributes", {}):
        corners, what = gltf["accessors"][primitive["attributes"]["POSITION"]]["count"], "vertices (no indices)"
    else:
        return None
    if corners % 3:
        return f"its {use} is a list of triangles, but its {corners} {what} are not a multiple of 3"
    return None


def _whole(value) -> bool:
    """A glTF index or count: an integer (not a bool), 0 or more."""
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0
