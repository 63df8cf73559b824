"""Warnings for what an input holds that the output will not: meshes merged, materials, textures, PLY properties.

Each is one line on stderr at every job (a batch's kept input was read
once: its notes stay with it). An OBJ output keeps an OBJ's ``mtllib`` as
written, a GLB output the materials trimesh read from a GLB or a PLY (a
PLY's ``TextureFile`` image), and a PLY output a PLY's ``TextureFile``
line; nothing else carries materials (an OBJ is read by
:mod:`perlin_warp.obj`, not by trimesh: a GLB output holds none of its
``.mtl``). A PLY's own properties (``quality``, per-face labels, other
elements) only a PLY output holds. Texture coordinates reach OBJ, PLY and
GLB outputs, vertex colours those and OFF (COFF), face colours PLY and OFF
outputs (a GLB output averages them into vertex colours); STL holds none.
"""

from __future__ import annotations

from .files import LoadedMesh, extension
from .ply_header import texture_files


def say_what_reading_lost(progress, loaded: LoadedMesh, output_path: str) -> None:
    """Warn through ``progress`` of each thing of ``loaded`` that an output at ``output_path`` will not hold."""
    out = extension(output_path)
    what = out[1:].upper()
    for note in loaded.notes:
        progress.warn(note)
    if loaded.materials is not None and out != ".glb":
        from .glb_read import materials_left_out

        has_uv = getattr(getattr(loaded.mesh, "visual", None), "uv", None) is not None
        progress.warn(materials_left_out(loaded.materials, loaded.path, out, has_uv))
    obj = loaded.obj if loaded.obj is not None else loaded.source_obj
    libraries = obj.material_libraries() if obj is not None and out != ".obj" else []
    if libraries:
        progress.warn(f"the {what} output leaves out the materials of {loaded.path!r} (mtllib {' '.join(libraries)}): "
                      "only an OBJ output holds them")
    textures = texture_files(loaded.ply_header) if out not in (".ply", ".glb") else []
    if textures:
        progress.warn(f"the {what} output leaves out the texture {' '.join(map(repr, textures))} that "
                      f"{loaded.path!r} names (comment TextureFile): only a PLY or GLB output holds it")
    for line in _format_losses(loaded, out):
        progress.warn(line)
    dropped = _ply_properties_left_out(loaded, out)
    if dropped:
        from .mesh_formats import listed

        progress.warn(f"the {what} output leaves out the {listed(dropped)} of {loaded.path!r}: only a PLY output "
                      "holds them")


def _ply_properties_left_out(loaded: LoadedMesh, out: str) -> list[tuple[str, str]]:
    """``(what, name)`` of each of a PLY input's own properties and elements that only a PLY output holds.

    Not its positions, normals, colours or texture coordinates: other
    formats hold those too (or, an STL's, hold none of any input's).
    """
    from .mesh_formats import COLOUR, FACE_INDICES, FACE_UV, NORMAL, POSITION, UV_NAMES

    raw = getattr(loaded.mesh, "metadata", {}).get("_ply_raw") if loaded.obj is None and out != ".ply" else None
    if not raw:
        return []
    held = {"vertex": set(POSITION + NORMAL + UV_NAMES + COLOUR), "face": set(FACE_INDICES + (FACE_UV,) + COLOUR)}
    dropped = []
    for name, element in raw.items():
        if name not in held:
            dropped.append(("element", str(name)))
            continue
        dropped += [(f"{name} property", str(p)) for p in element.get("properties", {}) if str(p) not in held[name]]
    return dropped


def _ply_face_colours(loaded: LoadedMesh) -> bool:
    """Whether ``loaded`` is a PLY whose face element has colour properties (which trimesh drops beside vertex ones)."""
    from .mesh_formats import COLOUR

    raw = getattr(loaded.mesh, "metadata", {}).get("_ply_raw") if loaded.obj is None else None
    face = (raw or {}).get("face")
    properties = face.get("properties", {}) if isinstance(face, dict) else {}
    return any(str(p) in COLOUR for p in properties)


_HOLDS = {"texture coordinates": (".obj", ".ply", ".glb"), "vertex colours": (".obj", ".ply", ".off", ".glb"),
          "face colours": (".ply", ".off")}


def _format_losses(loaded: LoadedMesh, out: str) -> list[str]:
    """A warning for each thing ``loaded`` holds that an ``out`` file cannot hold."""
    obj = loaded.obj if loaded.obj is not None else loaded.source_obj
    visual = getattr(loaded.mesh, "visual", None) if loaded.obj is None else None
    kind = getattr(visual, "kind", None)
    has = {"texture coordinates": (len(obj.texcoords) > 0) if obj is not None else getattr(visual, "uv", None) is not None,
           "vertex colours": (loaded.colour_fractions is not None or kind == "vertex"
                              or (obj is not None and obj._v_extra is not None and obj._v_extra.shape[1] >= 3)
                              or "color" in getattr(loaded.mesh, "vertex_attributes", {})),
           "face colours": kind == "face" or _ply_face_colours(loaded)}
    output = f"the {out[1:].upper()} output"
    lines = []
    for what, holders in _HOLDS.items():
        if what == "face colours" and kind != "face":
            holders = (".ply",)  # (a PLY's face colours beside its vertex colours: trimesh kept the vertices')
        if not has[what] or out in holders:
            continue
        if what == "face colours" and out == ".glb" and kind == "face":
            lines.append(f"{output} holds the face colours of {loaded.path!r} as vertex colours (averaged where "
                         "faces meet)")
            continue
        names = [h[1:].upper() for h in holders]
        if len(names) == 1:  # (a PLY's face colours beside its vertex colours)
            tail = f"only a {names[0]} output holds them beside its vertex colours"
        else:
            tail = f"only {', '.join(names[:-1])} or {names[-1]} outputs hold them"
        lines.append(f"{output} leaves out the {what} of {loaded.path!r}: {tail}")
    return lines
