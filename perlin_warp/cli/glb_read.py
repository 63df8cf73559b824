"""What a GLB holds that trimesh's glTF reader does not hand on to the command: COLOR_0 beside a texture,
TEXCOORD_0 without a material, materials.

trimesh reads a primitive's COLOR_0 beside its TEXCOORD_0 into the texture
visual's ``color`` attribute, and ``Scene.to_mesh`` (a GLB is read as a
scene, and merged into one mesh) leaves that out: the colours were lost
without a word. Where it keeps them (no texture) it keeps them as bytes.
It reads TEXCOORD_0 only for a primitive with a material: without one the
texture coordinates were lost too (an OBJ output had no ``vt``). This
module reads both from the file itself: the JSON chunk's accessor, its
bufferView, and the bytes it names in the binary chunk, as glTF 2.0 defines
them (float, or unsigned byte / unsigned short with ``normalized: true``,
sparse substitutions applied; COLOR_0 VEC3 or VEC4 with values in 0..1,
TEXCOORD_0 VEC2, its V turned as trimesh turns it: ``v = 1 - v``, the
origin at the lower left).

They are only read where they are trimesh's vertices one for one: a
file of one mesh primitive, placed by one node, whose attribute has a row for
each of them (trimesh keeps a primitive's vertices as they are, in order,
when it reads without processing). Otherwise :attr:`GlbFacts.problem` says
why the colours were left out, for the command's warning (and
:attr:`GlbFacts.texcoord_problem` why the texture coordinates were).

Two things trimesh misreads in any primitive, merged or placed however:
it never applies an accessor's ``sparse`` substitutions (a POSITION whose
sparse entries move vertices was written with the base values, without a
word), and it reads quantised attributes (``KHR_mesh_quantization``, as
gltfpack writes: a POSITION, NORMAL or TEXCOORD_0 of normalized integers)
as the integers stored (positions 127-65535 times too large, without a word;
``vt 32768 1``, and in a file of several primitives a warning that they
were left out). For these
:func:`trimesh_readable` rewrites the file before trimesh reads it: each
such accessor a mesh primitive uses becomes a plain one (its values as
glTF defines them, sparse entries applied, texture coordinates as float
fractions) in new bytes at the end of the binary chunk, so that trimesh's
own merging of primitives and placing by nodes carries the right values,
with no mapping of rows to guess here.

trimesh also ignores ``KHR_texture_transform``: where a primitive's
material transforms the texture coordinates it samples TEXCOORD_0 at,
:func:`trimesh_readable` gives that primitive a new float TEXCOORD_0 of
the transformed values and takes the extension off the material
(:mod:`perlin_warp.cli.glb_uv_transform`).
"""

from __future__ import annotations

import contextlib
import json
import struct
from dataclasses import dataclass

import numpy as np

from .errors import CliError
from .glb_uv_transform import strip_applied, transformed, uv_transforms

# glTF's component types that COLOR_0 and TEXCOORD_0 may have: numpy type, and the number 1.0 stands for.
_COLOUR_TYPES = {5126: (np.dtype("<f4"), 1.0), 5121: (np.dtype("u1"), 255.0), 5123: (np.dtype("<u2"), 65535.0)}
# Their accessor types: how many numbers a row.
_WIDTHS = {"COLOR_0": {"VEC3": 3, "VEC4": 4}, "TEXCOORD_0": {"VEC2": 2}}
# Every component type, and the accessor types a primitive's attributes and indices have (matrices are not).
_COMPONENTS = {5120: np.dtype("i1"), 5121: np.dtype("u1"), 5122: np.dtype("<i2"), 5123: np.dtype("<u2"),
               5125: np.dtype("<u4"), 5126: np.dtype("<f4")}
_ROW = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}
# The component types sparse indices may have.
_SPARSE_INDICES = {5121: np.dtype("u1"), 5123: np.dtype("<u2"), 5125: np.dtype("<u4")}
# glTF 2.0's material defaults (a material that sets only these looks like none).
_DEFAULTS = {"baseColorFactor": [1, 1, 1, 1], "metallicFactor": 1, "roughnessFactor": 1, "emissiveFactor": [0, 0, 0],
             "alphaMode": "OPAQUE", "alphaCutoff": 0.5, "doubleSided": False, "extras": {}}
# A material's texture slots, in words.
_MAPS = (("baseColorTexture", "base colour"), ("metallicRoughnessTexture", "metallic-roughness"),
         ("normalTexture", "normal"), ("occlusionTexture", "occlusion"), ("emissiveTexture", "emissive"))


@dataclass(frozen=True)
class GlbFacts:
    """What :func:`glb_facts` found in a GLB.

    ``colours``: (n, 3 or 4) float64 in 0..1, COLOR_0 as written, one row
    per vertex of the mesh trimesh read; None when absent or not read.
    ``colour_type``: the glTF component type they were stored as (5126
    float, 5121 / 5123 normalized unsigned byte / short), beside ``colours``.
    ``problem``: why a COLOR_0 the file has was not read (a sentence's end),
    else None. ``materials``: the materials its primitives use, in words to
    follow "the" ("material ('skin': base colour and normal textures)"), else None.
    ``texcoords``: (n, 2) float64, TEXCOORD_0 with ``v`` turned to ``1 - v``
    (trimesh's convention), only for a primitive without a material (trimesh
    reads it otherwise); ``texcoord_problem`` as ``problem``.
    """

    colours: np.ndarray | None = None
    colour_type: int | None = None
    problem: str | None = None
    materials: str | None = None
    texcoords: np.ndarray | None = None
    texcoord_problem: str | None = None


# GlbFacts.problem for float colours past 0..1 (which glTF's COLOR_0 may not hold; trimesh clamps them).
COLOURS_OUTSIDE = "some of its values are not in 0..1"


class _Unreadable(ValueError):
    """COLOR_0 cannot be read as the specification defines it (the message says why)."""


def glb_facts(path: str, n_vertices: int) -> GlbFacts:
    """Read ``path``'s COLOR_0 and TEXCOORD_0 (for a mesh of ``n_vertices``) and what materials it uses.

    Empty for what cannot be read: a file trimesh read but whose chunks
    cannot be parsed here gives empty facts (nothing said): trimesh's
    reading stands.
    """
    try:
        with open(path, "rb") as f:
            gltf, binary_at = _chunks(f)
            primitives = [p for mesh in gltf.get("meshes", []) for p in mesh.get("primitives", [])]
            facts = {"materials": _materials_in_words(gltf, primitives)}
            wanted = [("COLOR_0", "colours", "problem")]
            if not any("material" in p for p in primitives):  # (quantised ones: :func:`trimesh_readable`)
                wanted.append(("TEXCOORD_0", "texcoords", "texcoord_problem"))
            for name, values, problem in wanted:
                if any(name in p.get("attributes", {}) for p in primitives):
                    try:
                        facts[values] = _attribute_rows(f, gltf, binary_at, primitives, n_vertices, name)
                    except _Unreadable as exc:
                        facts[problem] = str(exc)
                    else:
                        if name == "COLOR_0":  # (a GLB output writes them back as finely)
                            facts["colour_type"] = gltf["accessors"][primitives[0]["attributes"][name]]["componentType"]
    except (OSError, ValueError, KeyError, TypeError, IndexError, struct.error):
        return GlbFacts()
    return GlbFacts(**facts)


def _mesh_instances(gltf: dict) -> int:
    """How many times the scene places a mesh: nodes with a mesh reached from its scenes (all nodes without any)."""
    nodes = gltf.get("nodes", [])
    scenes = gltf.get("scenes")
    if not scenes:
        return sum(1 for node in nodes if isinstance(node, dict) and "mesh" in node)
    count, stack, seen = 0, [i for scene in scenes for i in scene.get("nodes", [])], set()
    while stack:
        i = stack.pop()
        if not isinstance(i, int) or not 0 <= i < len(nodes) or i in seen:
            continue  # (a malformed or cyclic graph: each node counted once)
        seen.add(i)
        count += "mesh" in nodes[i]
        stack.extend(nodes[i].get("children", []))
    return count


def _chunks(f) -> tuple[dict, tuple[int, int] | None]:
    """A GLB's JSON (parsed) and its binary chunk's ``(offset in the file, length)`` (None without one)."""
    magic, version, _ = struct.unpack("<4sII", f.read(12))
    if magic != b"glTF" or version != 2:
        raise ValueError("not a glTF 2.0 binary")
    length, kind = struct.unpack("<I4s", f.read(8))
    if kind != b"JSON":
        raise ValueError("the first chunk is not JSON")
    gltf = json.loads(f.read(length))
    header = f.read(8)
    if len(header) < 8:
        return gltf, None
    length, kind = struct.unpack("<I4s", header)
    return gltf, ((f.tell(), length) if kind == b"BIN\0" else None)


def _attribute_rows(f, gltf: dict, binary_at, primitives: list, n_vertices: int, name: str) -> np.ndarray:
    """The one primitive's ``name`` (COLOR_0, TEXCOORD_0) as (n, width) float64; _Unreadable saying why it cannot be.

    COLOR_0 in 0..1; TEXCOORD_0 finite, its ``v`` turned to ``1 - v``.
    """
    placed = _mesh_instances(gltf)
    if len(primitives) != 1 or placed > 1:
        raise _Unreadable("they are read only from a file of one mesh primitive placed once (this one: "
                          f"{len(primitives)} primitives, {placed} nodes placing meshes)")
    accessor = gltf["accessors"][primitives[0]["attributes"][name]]
    if accessor.get("count") != n_vertices:
        raise _Unreadable(f"its {accessor.get('count')} rows do not match the {n_vertices} vertices read")
    kind, width = accessor.get("componentType"), _WIDTHS[name].get(accessor.get("type"))
    if kind not in _COLOUR_TYPES or width is None or (kind != 5126 and not accessor.get("normalized")):
        raise _Unreadable(f"{name} must be float, or normalized unsigned byte or short, "
                          f"{' or '.join(_WIDTHS[name])} (this one is component type {kind}, {accessor.get('type')}, "
                          f"normalized {accessor.get('normalized', False)})")
    if "sparse" not in accessor and "bufferView" not in accessor:
        raise _Unreadable("its accessor has no buffer view (compressed by an extension)")
    values = _accessor_rows(f, gltf, binary_at, accessor, _COLOUR_TYPES[kind][0], width)
    values = values.astype(np.float64) / _COLOUR_TYPES[kind][1]
    if not np.isfinite(values).all():
        raise _Unreadable("some of its values are not finite")
    if name == "COLOR_0" and not ((values >= 0).all() and (values <= 1).all()):
        raise _Unreadable(COLOURS_OUTSIDE)
    if name == "TEXCOORD_0":
        values[:, 1] = 1.0 - values[:, 1]
    return values


def _accessor_rows(f, gltf: dict, binary_at, accessor: dict, dtype: np.dtype, width: int) -> np.ndarray:
    """An accessor's ``count`` rows of ``width`` ``dtype`` values as glTF defines them; _Unreadable saying why not.

    Read from the binary chunk (strides honoured), or zeros where the
    accessor has no buffer view; then its ``sparse`` substitutions applied.
    """
    count = accessor["count"]
    if "bufferView" in accessor:
        rows = _view_rows(f, gltf, binary_at, accessor["bufferView"], accessor.get("byteOffset", 0), count, dtype,
                          width, strided=True)
    else:
        rows = np.zeros((count, width), dtype)
    if "sparse" in accessor:
        _substitute(f, gltf, binary_at, accessor["sparse"], rows)
    return rows


def _substitute(f, gltf: dict, binary_at, sparse: dict, rows: np.ndarray) -> None:
    """Write an accessor's ``sparse`` values into its ``rows`` at its sparse indices; _Unreadable saying why not."""
    count, indices = sparse["count"], sparse["indices"]
    if not isinstance(count, int) or not 1 <= count <= len(rows):
        raise _Unreadable(f"its sparse count {count!r} is not one of 1..{len(rows)} (its rows)")
    kind = indices.get("componentType")
    if kind not in _SPARSE_INDICES:
        raise _Unreadable(f"its sparse indices have component type {kind!r}, not unsigned byte, short or int")
    at = _view_rows(f, gltf, binary_at, indices["bufferView"], indices.get("byteOffset", 0), count,
                    _SPARSE_INDICES[kind], 1, strided=False)[:, 0].astype(np.int64)
    if at.max() >= len(rows):
        raise _Unreadable(f"its sparse index {at.max()} is past its {len(rows)} rows")
    if (np.diff(at) <= 0).any():  # (glTF requires it: a repeated index would have two values)
        raise _Unreadable("its sparse indices do not strictly increase")
    values = sparse["values"]
    rows[at] = _view_rows(f, gltf, binary_at, values["bufferView"], values.get("byteOffset", 0), count, rows.dtype,
                          rows.shape[1], strided=False)


def _view_rows(f, gltf: dict, binary_at, view_index: int, offset: int, count: int, dtype: np.dtype, width: int,
               strided: bool) -> np.ndarray:
    """``count`` rows of ``width`` ``dtype`` values at ``offset`` in a buffer view of the binary chunk.

    ``strided``: its ``byteStride`` applies (an accessor's own data; sparse
    indices and values are tightly packed whatever the view says).
    """
    view = gltf["bufferViews"][view_index]
    buffer = gltf["buffers"][view.get("buffer", 0)]
    if view.get("buffer", 0) != 0 or "uri" in buffer or binary_at is None:
        raise _Unreadable("its data is in a file outside the GLB")
    row = dtype.itemsize * width
    stride = (view.get("byteStride") if strided else None) or row
    start = view.get("byteOffset", 0) + offset
    span = stride * (count - 1) + row if count else 0
    if stride < row or start + span > min(view.get("byteOffset", 0) + view["byteLength"], binary_at[1]):
        raise _Unreadable("its accessor reaches past its buffer view")
    f.seek(binary_at[0] + start)
    data = f.read(span)
    if len(data) != span:
        raise _Unreadable("the file ends inside its data")
    return np.ndarray((count, width), dtype=dtype, buffer=data, strides=(stride, dtype.itemsize)).copy()


@contextlib.contextmanager
def _accessor_errors(path: str, index: int, use: str):
    """One CliError naming accessor ``index`` (``use``: what reads it) for what reading it raised."""
    try:
        yield
    except _Unreadable as exc:
        raise CliError(f"cannot read {path!r}: its accessor {index} ({use}) cannot be read as glTF defines it: "
                       f"{exc}") from None
    except (KeyError, TypeError, IndexError, ValueError, AttributeError) as exc:
        raise CliError(f"cannot read {path!r}: its accessor {index} ({use}) is not a valid glTF accessor "
                       f"({type(exc).__name__}: {exc})") from None


def trimesh_readable(path: str, notes: list) -> bytes | None:
    """The GLB ``path`` with what trimesh misreads made plain, for trimesh to read; None if it has none.

    An accessor a mesh primitive uses (an attribute, its indices) with
    ``sparse`` substitutions becomes its values as glTF defines them; a
    quantised POSITION, NORMAL or TEXCOORD_0 (normalized integers: :data:`_QUANTISED`) becomes the
    float32 fractions it stands for (trimesh then turns ``v`` as it turns
    float ones). A primitive whose material transforms TEXCOORD_0 with
    ``KHR_texture_transform`` gets a new float TEXCOORD_0 accessor of the
    transformed values (its old one stays for any other primitive), and the
    extension is taken off the textureInfos it stood for; where a material's
    textures on TEXCOORD_0 differ in their transforms, a line in ``notes``
    says which are not applied. A primitive drawn as a triangle fan gets
    its triangles' indices (trimesh reads no fans). Each is new bytes
    appended to the binary chunk, named by a new buffer view; the rest of
    the file is as it was.
    None, too, for a file that cannot be parsed here: trimesh's reading,
    and its error, stand. CliError naming the file and the accessor where one of these
    cannot be read (its sparse indices out of range, its data outside the
    GLB, ...) or a texture transform is not valid glTF: trimesh would read
    it wrong without a word.
    """
    try:
        with open(path, "rb") as f:
            gltf, binary_at = _chunks(f)
            transforms = uv_transforms(gltf, path)
            notes.extend(transforms.notes)
            if not transforms.matrices and not _misread(gltf) and not _fans(gltf):
                return None  # (an identity transform alone: nothing trimesh reads differs)
            data = bytearray()
            if binary_at is not None:
                f.seek(binary_at[0])
                data = bytearray(f.read(binary_at[1]))
            _transform_texcoords(f, gltf, binary_at, transforms.matrices, data, path)
            strip_applied(gltf, transforms.applied)
            # (after the transforms: an accessor only transformed primitives used is no longer anyone's)
            for index, (name, use) in _misread(gltf).items():
                with _accessor_errors(path, index, use):
                    _make_plain(f, gltf, binary_at, index, name, data)
            for primitive in _fans(gltf):  # (after: their indices are plain now)
                _fan_as_triangles(f, gltf, binary_at, primitive, data)
    except (OSError, ValueError, KeyError, TypeError, IndexError, AttributeError, struct.error):
        return None
    gltf["buffers"][0]["byteLength"] = len(data)
    data += b"\0" * (-len(data) % 4)
    text = json.dumps(gltf).encode()
    text += b" " * (-len(text) % 4)
    body = struct.pack("<I4s", len(text), b"JSON") + text + struct.pack("<I4s", len(data), b"BIN\0") + bytes(data)
    return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body


# The normalized integer component types (KHR_mesh_quantization) that trimesh reads as the integers stored, not
# the fractions they stand for: a POSITION's signed or unsigned bytes or shorts (positions 127-65535 times too
# large), a NORMAL's signed ones, a TEXCOORD_0's unsigned ones.
_QUANTISED = {"POSITION": (5120, 5121, 5122, 5123), "NORMAL": (5120, 5122), "TEXCOORD_0": (5121, 5123)}


def _misread(gltf: dict) -> dict:
    """The accessors a mesh primitive uses that trimesh misreads: {index: (attribute name, its use in words)}."""
    accessors = gltf.get("accessors", [])
    found = {}
    for m, mesh in enumerate(gltf.get("meshes", [])):
        for k, primitive in enumerate(mesh.get("primitives", [])):
            for name, index in [*primitive.get("attributes", {}).items(), ("indices", primitive.get("indices"))]:
                if not isinstance(index, int) or not 0 <= index < len(accessors) or index in found:
                    continue
                accessor = accessors[index]
                quantised = ("bufferView" in accessor and accessor.get("normalized")
                             and accessor.get("componentType") in _QUANTISED.get(name, ()))
                if "sparse" in accessor or quantised:
                    found[index] = (name, f"{name} of mesh {m}'s primitive {k}")
    return found


# glTF's primitive modes: TRIANGLES, TRIANGLE_FAN.
_TRIANGLES, _TRIANGLE_FAN = 4, 6


def _fans(gltf: dict) -> list:
    """The mesh primitives drawn as triangle fans (mode 6), which trimesh does not read (it found "no mesh")."""
    return [p for mesh in gltf.get("meshes", []) for p in mesh.get("primitives", []) if p.get("mode") == _TRIANGLE_FAN]


def _fan_as_triangles(f, gltf: dict, binary_at, primitive: dict, data: bytearray) -> None:
    """Make triangle-fan ``primitive`` plain triangles: new indices appended to ``data``, mode 4.

    glTF's fan: triangle ``i`` is ``(v[i + 1], v[i + 2], v[0])`` of the
    primitive's vertex list (its indices, else its vertices in order), so
    each keeps the fan's winding.
    """
    if binary_at is None or "uri" in gltf["buffers"][0]:
        raise _Unreadable("the GLB has no binary chunk of its own to hold its triangles")
    index = primitive.get("indices")
    if index is None:
        corners = np.arange(gltf["accessors"][primitive["attributes"]["POSITION"]]["count"], dtype=np.uint32)
    else:
        accessor = gltf["accessors"][index]
        corners = _accessor_rows(f, gltf, binary_at, accessor, _COMPONENTS[accessor["componentType"]], 1)
        corners = corners.reshape(-1).astype(np.uint32)
    i = np.arange(max(len(corners) - 2, 0))
    triangles = np.column_stack([corners[i + 1], corners[i + 2], np.full(len(i), corners[0] if len(corners) else 0)])
    triangles = np.ascontiguousarray(triangles, dtype=np.uint32).reshape(-1)
    gltf["accessors"].append({"bufferView": _appended_view(gltf, triangles, data), "componentType": 5125,
                              "count": len(triangles), "type": "SCALAR"})
    primitive["indices"] = len(gltf["accessors"]) - 1
    primitive["mode"] = _TRIANGLES


def _make_plain(f, gltf: dict, binary_at, index: int, name: str, data: bytearray) -> None:
    """Append accessor ``index``'s values to ``data`` (the binary chunk) and point it there, plain."""
    accessor = gltf["accessors"][index]
    kind, width = accessor["componentType"], _ROW.get(accessor["type"])
    if kind not in _COMPONENTS or width is None:
        raise _Unreadable(f"its component type {kind!r} and type {accessor['type']!r} are not read here")
    if binary_at is None or "uri" in gltf["buffers"][0]:
        raise _Unreadable("the GLB has no binary chunk of its own to hold its values")
    rows = _accessor_rows(f, gltf, binary_at, accessor, _COMPONENTS[kind], width)
    if accessor.get("normalized") and kind in _QUANTISED.get(name, ()):
        rows = _fractions(rows).astype(np.float32)
        accessor["componentType"] = 5126
        for key in ("normalized", "min", "max"):  # (bounds in the integers stored)
            accessor.pop(key, None)
    accessor["bufferView"] = _appended_view(gltf, rows, data)
    accessor.pop("byteOffset", None)
    accessor.pop("sparse", None)


def _appended_view(gltf: dict, rows: np.ndarray, data: bytearray) -> int:
    """Append ``rows`` to ``data`` (the binary chunk) at a 4-byte boundary; the index of a new buffer view of them."""
    data += b"\0" * (-len(data) % 4)
    # Tightly packed rows without a byteStride: only trimesh reads these bytes, never a writer.
    gltf["bufferViews"].append({"buffer": 0, "byteOffset": len(data), "byteLength": rows.nbytes})
    data += np.ascontiguousarray(rows).tobytes()
    return len(gltf["bufferViews"]) - 1


def _transform_texcoords(f, gltf: dict, binary_at, matrices: dict, data: bytearray, path: str) -> None:
    """Point each primitive whose material is in ``matrices`` at a new float TEXCOORD_0 of its transformed values.

    A new accessor, not the old one rewritten: the same TEXCOORD_0 may be
    another primitive's under another material (one accessor per old one
    and material). CliError naming the file and the accessor where its
    values cannot be read as glTF defines them.
    """
    made = {}
    for m, mesh in enumerate(gltf.get("meshes", [])):
        for k, primitive in enumerate(mesh.get("primitives", [])):
            index, material = primitive.get("attributes", {}).get("TEXCOORD_0"), primitive.get("material")
            if not isinstance(index, int) or not isinstance(material, int) or material not in matrices:
                continue
            if (index, material) not in made:
                use = f"TEXCOORD_0 of mesh {m}'s primitive {k}, transformed by material {material}"
                with _accessor_errors(path, index, use):
                    uv = _texcoord_values(f, gltf, binary_at, gltf["accessors"][index])
                rows = transformed(uv, matrices[material])
                gltf["accessors"].append({"bufferView": _appended_view(gltf, rows, data), "componentType": 5126,
                                          "count": len(rows), "type": "VEC2"})
                made[index, material] = len(gltf["accessors"]) - 1
            primitive["attributes"]["TEXCOORD_0"] = made[index, material]


def _texcoord_values(f, gltf: dict, binary_at, accessor: dict) -> np.ndarray:
    """A TEXCOORD_0 accessor's (n, 2) float64 values as glTF and ``KHR_mesh_quantization`` define them.

    Float as stored; normalized unsigned integers ``c / max``, signed
    ``max(c / max, -1)``; integers not normalized as stored (the quantised
    forms a texture transform maps back). _Unreadable saying why not.
    """
    kind = accessor["componentType"]
    if kind not in _COMPONENTS or kind == 5125 or accessor["type"] != "VEC2":
        raise _Unreadable(f"TEXCOORD_0 must be VEC2 of float, or of bytes or shorts (this one is component type "
                          f"{kind!r}, {accessor['type']!r})")
    if binary_at is None or "uri" in gltf["buffers"][0]:
        raise _Unreadable("the GLB has no binary chunk of its own to hold its values")
    rows = _accessor_rows(f, gltf, binary_at, accessor, _COMPONENTS[kind], 2)
    rows = _fractions(rows) if kind != 5126 and accessor.get("normalized") else rows.astype(np.float64)
    if not np.isfinite(rows).all():
        raise _Unreadable("some of its values are not finite")
    return rows


def _fractions(rows: np.ndarray) -> np.ndarray:
    """Normalized integers as the float64 fractions glTF defines: unsigned ``c / max``, signed ``max(c / max, -1)``."""
    return np.maximum(rows / np.float64(np.iinfo(rows.dtype).max), -1.0)


def _materials_in_words(gltf: dict, primitives: list) -> str | None:
    """The materials ``primitives`` use, to follow "the" ("material ('skin': base colour texture)"); None: none."""
    materials = gltf.get("materials", [])
    indices = {p.get("material") for p in primitives}
    used = [materials[i] for i in sorted(i for i in indices if isinstance(i, int) and 0 <= i < len(materials))]
    used = [m for m in used if isinstance(m, dict) and not _all_defaults(m)]
    if not used:
        return None
    maps = [words for key, words in _MAPS
            if any(key in m or key in m.get("pbrMetallicRoughness", {}) for m in used)]
    textures = ""
    if maps:
        textures = (maps[0] if len(maps) == 1 else ", ".join(maps[:-1]) + " and " + maps[-1]) + \
            (" textures" if len(maps) > 1 else " texture")
    names = ", ".join(repr(m["name"]) for m in used if m.get("name"))
    detail = ": ".join(part for part in (names, textures) if part)
    noun = "material" if len(used) == 1 else f"{len(used)} materials"
    return f"{noun} ({detail})" if detail else noun


def _all_defaults(material: dict) -> bool:
    """Whether a glTF material holds nothing but the specification's defaults (a name aside): nothing to lose."""
    pbr = material.get("pbrMetallicRoughness", {})
    rest = {k: v for k, v in material.items() if k not in ("name", "pbrMetallicRoughness")}
    return all(_DEFAULTS.get(k, ()) == v for k, v in [*pbr.items(), *rest.items()])


def materials_left_out(materials: str, path: str, output_ext: str, has_uv: bool) -> str:
    """The warning for an output of ``output_ext`` (".obj", ...) that cannot hold the GLB ``path``'s ``materials``.

    An OBJ could name a material library: trimesh's OBJ export writes one,
    as ``material.mtl`` and ``material_0.png`` beside the OBJ whatever its
    name (a second output in the folder overwrites the first's), and turns
    the PBR material into Phong numbers it makes up (``Ks`` = the base
    colour), dropping the other maps. That is not the file's material, so it
    is said, not half-kept.
    """
    kept = " (its texture coordinates are kept)" if has_uv and output_ext in (".obj", ".ply") else ""
    return (f"the {output_ext[1:].upper()} output leaves out the {materials} of {path!r}: only a GLB output holds "
            f"glTF materials and textures{kept}")
