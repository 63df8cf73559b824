"""``KHR_texture_transform`` on TEXCOORD_0, applied to the coordinates themselves: trimesh ignores the extension.

A glTF material's textureInfo may carry ``KHR_texture_transform``: an
``offset``, a ``rotation`` and a ``scale`` that map the primitive's texture
coordinates before the texture is sampled (gltfpack writes one beside
``KHR_mesh_quantization``, mapping quantised TEXCOORD_0 back to the UVs the
author had; atlas packers write one to place a texture in its atlas).
trimesh reads neither the extension nor anything like it, so an OBJ output
wrote the untransformed ``vt`` and a GLB output dropped the transform: the
texture mapped wrongly, without a word. :func:`uv_transforms` says, per
material, which transform its primitives' TEXCOORD_0 must take; the GLB
reader (:func:`perlin_warp.cli.glb_read.trimesh_readable`) writes the
transformed values as a plain float accessor and :func:`strip_applied`
takes the extension off what now holds it, so trimesh and every output see
the UVs the texture was meant to be sampled at.

The transform, as glTF defines it (``uv' = T(offset) R(rotation) S(scale) uv``)::

    u' = offset.x + scale.x * cos(r) * u + scale.y * sin(r) * v
    v' = offset.y - scale.x * sin(r) * u + scale.y * cos(r) * v

The rotation matrix is read as the specification prints it, row by row
(``cos sin / -sin cos``). Its GLSL listing, read as GLSL reads a ``mat3``
(column by column), gives the opposite sign; that listing is known to be
wrong (KhronosGroup/glTF issue 1563): the reading here is the one the
specification's own example needs (``offset [0, 1]``, ``rotation`` pi/2,
``scale [0.5, 0.5]`` "utilizes only the lower left quadrant ... rotated
clockwise 90 degrees"), and the one Blender, Babylon.js and the Khronos
sample model follow.

Only the five textureInfos of the core material are looked at (base
colour, metallic-roughness, normal, occlusion, emissive); a textureInfo
applies to TEXCOORD_0 when its ``texCoord`` (the extension's own
``texCoord`` overriding it) is 0. One set of texture coordinates holds one
transform: where a material's textureInfos on TEXCOORD_0 carry different
ones (one without any counts as the identity), the first in that order (the
base colour texture's, where it has one) is applied and the others are said
not to be, in one warning: the command does not refuse a valid file, and
the base colour texture is the one a viewer shows. A transform on another
texture coordinate set (``texCoord`` 1 and over) is left as it is: the
command reads TEXCOORD_0 alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import CliError

EXTENSION = "KHR_texture_transform"
# A material's textureInfos, in the order the transform to apply is chosen in: (where, key, in words).
_SLOTS = (("pbrMetallicRoughness", "baseColorTexture", "base colour"),
          ("pbrMetallicRoughness", "metallicRoughnessTexture", "metallic-roughness"),
          (None, "normalTexture", "normal"), (None, "occlusionTexture", "occlusion"),
          (None, "emissiveTexture", "emissive"))
_IDENTITY = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


@dataclass(frozen=True)
class UvTransforms:
    """What :func:`uv_transforms` found in a glTF's materials.

    ``matrices``: {material index: (2, 3) float64 affine} for each material
    whose TEXCOORD_0 must be transformed (identity ones are left out).
    ``applied``: the textureInfo dicts whose extension the matrix stands for
    (:func:`strip_applied` takes it off them). ``notes``: one warning line
    per material whose other transforms on TEXCOORD_0 are not applied.
    """

    matrices: dict
    applied: tuple
    notes: tuple


def uv_transforms(gltf: dict, path: str) -> UvTransforms:
    """The TEXCOORD_0 transform of each material of ``gltf`` (parsed JSON of the file ``path``).

    CliError naming the file, the material and the texture for an extension
    whose values are not what glTF allows (``offset`` and ``scale`` two
    finite numbers, ``rotation`` one, ``texCoord`` an integer of 0 or more).
    """
    matrices, applied, notes = {}, [], []
    for m, material in enumerate(gltf.get("materials", [])):
        if not isinstance(material, dict):
            continue
        on_0 = []  # (words, textureInfo, matrix) of each textureInfo sampled at TEXCOORD_0
        for where, key, words in _SLOTS:
            holder = material.get(where, {}) if where else material
            info = holder.get(key) if isinstance(holder, dict) else None
            if not isinstance(info, dict):
                continue
            extension = (info.get("extensions") or {}).get(EXTENSION)
            try:
                matrix, texcoord = _affine(extension, info.get("texCoord", 0))
            except ValueError as exc:
                raise CliError(f"cannot read {path!r}: the {words} texture of its material {m} has a {EXTENSION} "
                               f"that is not valid glTF: {exc}") from None
            if texcoord == 0:
                on_0.append((words, info, matrix, extension is not None))
        if not on_0:
            continue
        _, first, chosen, has_extension = on_0[0]
        if has_extension and not np.array_equal(chosen, _IDENTITY):
            matrices[m] = chosen
        if has_extension:
            applied.append(first)
        applied += [info for _, info, matrix, has in on_0[1:] if has and np.array_equal(matrix, chosen)]
        others = [words for words, _, matrix, _ in on_0[1:] if not np.array_equal(matrix, chosen)]
        if others:
            notes.append(_not_applied(path, m, material, on_0[0][0], others, has_extension))
    return UvTransforms(matrices, tuple(applied), tuple(notes))


def _affine(extension, texcoord) -> tuple[np.ndarray, object]:
    """A textureInfo's transform as a (2, 3) affine, and the texture coordinate set it applies to.

    ValueError saying which value is not what glTF allows.
    """
    if extension is None:
        return _IDENTITY, texcoord
    if not isinstance(extension, dict):
        raise ValueError(f"it is {extension!r}, not an object")
    offset = _numbers(extension, "offset", [0.0, 0.0], 2)
    (rotation,) = _numbers(extension, "rotation", [0.0], 1)
    scale = _numbers(extension, "scale", [1.0, 1.0], 2)
    texcoord = extension.get("texCoord", texcoord)
    if isinstance(texcoord, bool) or not isinstance(texcoord, int) or texcoord < 0:
        raise ValueError(f"its texCoord must be an integer of 0 or more (it is {texcoord!r})")
    c, s = math.cos(rotation), math.sin(rotation)
    return np.array([[scale[0] * c, scale[1] * s, offset[0]], [-scale[0] * s, scale[1] * c, offset[1]]]), texcoord


def _numbers(extension: dict, key: str, default: list, n: int) -> list[float]:
    """``extension[key]`` as ``n`` finite floats (a bare number for ``n`` 1), ``default`` when absent."""
    value = extension.get(key, default[0] if n == 1 else default)
    values = [value] if n == 1 else value
    if not isinstance(values, list) or len(values) != n or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in values):
        raise ValueError(f"its {key} must be {'a finite number' if n == 1 else f'{n} finite numbers'} "
                         f"(it is {value!r})")
    return [float(x) for x in values]


def transformed(uv: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """(n, 2) float32: ``uv`` (glTF's u, v: origin at the upper left) mapped by the (2, 3) affine ``matrix``.

    Worked in float64 and rounded once to float32 (what a glTF float
    accessor holds).
    """
    uv = np.asarray(uv, dtype=np.float64)
    return (uv @ matrix[:, :2].T + matrix[:, 2]).astype(np.float32)


def strip_applied(gltf: dict, applied: tuple) -> None:
    """Take :data:`EXTENSION` off each textureInfo in ``applied``, and off ``extensionsUsed`` / ``Required`` if unused.

    (An empty ``extensions`` object is removed too: glTF's schema wants at
    least one property in it.)
    """
    for info in applied:
        info["extensions"].pop(EXTENSION, None)
        if not info["extensions"]:
            del info["extensions"]
    if not _mentions(gltf, EXTENSION):
        for key in ("extensionsUsed", "extensionsRequired"):
            if isinstance(gltf.get(key), list):
                gltf[key] = [name for name in gltf[key] if name != EXTENSION]
                if not gltf[key]:
                    del gltf[key]


def _mentions(node, name: str) -> bool:
    """Whether any ``extensions`` object in the JSON tree ``node`` still holds ``name``."""
    if isinstance(node, dict):
        return (isinstance(node.get("extensions"), dict) and name in node["extensions"]) or any(
            _mentions(value, name) for key, value in node.items()
            if key not in ("extensionsUsed", "extensionsRequired"))
    if isinstance(node, list):
        return any(_mentions(value, name) for value in node)
    return False


def _not_applied(path: str, m: int, material: dict, first: str, others: list, first_has: bool) -> str:
    """The warning for material ``m``'s textureInfos on TEXCOORD_0 whose transforms differ from the first's."""
    name = f" ({material['name']!r})" if isinstance(material.get("name"), str) else ""
    textures = others[0] if len(others) == 1 else ", ".join(others[:-1]) + " and " + others[-1]
    kept = "" if first_has else " (none)"
    theirs = "textures' are" if len(others) > 1 else "texture's is"
    return (f"the {EXTENSION} transforms of material {m}{name} of {path!r} differ between its textures on "
            f"TEXCOORD_0, and one set of texture coordinates holds one: the {first} texture's{kept} is applied, "
            f"the {textures} {theirs} not (mapped wrongly)")
