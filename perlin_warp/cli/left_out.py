"""Warnings for what an input holds that the output will not: meshes merged, materials and textures.

Each is one line on stderr at every job (a batch's kept input was read
once: its notes stay with it). An OBJ output keeps an OBJ's ``mtllib`` as
written, a GLB output the materials trimesh read from a GLB or a PLY (a
PLY's ``TextureFile`` image), and a PLY output a PLY's ``TextureFile``
line; nothing else carries materials (an OBJ is read by
:mod:`perlin_warp.obj`, not by trimesh: a GLB output holds none of its
``.mtl``).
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
