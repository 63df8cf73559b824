"""A PLY's own numbers carried to a new topology, as :func:`perlin_warp.displace` carries a trimesh's attributes.

A PLY written back as PLY keeps every property of its input when the
topology is kept (:mod:`perlin_warp.cli.mesh_formats`). Subdivision, or
vertices split at creases, make new vertices and triangles: the file's
rows no longer match them. The API carries a trimesh's ``vertex_attributes``
to new vertices (interpolated, integers rounded, the type kept) and its
``face_attributes`` to the triangles made from each face, so the command
hands the file's properties to it that way.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .files import LoadedMesh, face_rows_match, ply_source, polygon_rows
from .mesh_formats import COLOUR, FACE_INDICES, FACE_UV, NORMAL, POSITION, UV_NAMES

# What the result's own data stands for (positions, normals, texture coordinates, the faces; colours
# where the mesh's visual holds them, :func:`_own`).
_VERTEX_OWN = set(POSITION + NORMAL + UV_NAMES)
_FACE_OWN = set(FACE_INDICES + (FACE_UV,))


def carry_ply_properties(loaded: LoadedMesh) -> LoadedMesh:
    """``loaded`` with its PLY's per-row numbers as attributes of its mesh (the same ``loaded`` if there are none).

    Each vertex property of one number per row that the result's own data
    does not stand for (``quality``, ``label``, the file's own ``height``,
    ...) becomes a ``vertex_attributes`` entry; each such face property a
    ``face_attributes`` entry, when the file's face rows are the mesh's
    triangles or polygons whose triangles are known
    (:attr:`~perlin_warp.cli.files.LoadedMesh.face_row`: each triangle
    takes its polygon's value). Only for PLY input whose
    vertex rows are the mesh's vertices (one for one, after any split at
    texture seams). Lists per row and other elements are not carried: the
    PLY writer's warning names them.

    The loaded mesh itself is not changed (a batch's workers keep it for
    the next job: :mod:`perlin_warp.cli.kept_input`): the result holds a new
    Trimesh on the same (unchanged, uncopied) arrays, with attribute
    dictionaries of its own, and ``carried`` lists ``(element, name)``.
    """
    if loaded.obj is not None or loaded.source_obj is not None:
        return loaded
    mesh = loaded.mesh
    source, one_for_one = ply_source(mesh)
    if not one_for_one:
        return loaded
    by_name = {e.name: e for e in source}
    faces = np.asarray(mesh.faces)
    wanted = [("vertex", mesh.vertex_attributes, len(mesh.vertices), _own(mesh, "vertex", by_name.get("vertex")),
               None)]
    if face_rows_match(source, faces):
        wanted.append(("face", mesh.face_attributes, len(faces), _own(mesh, "face", by_name.get("face")), None))
    elif polygon_rows(loaded, source):  # (each triangle takes its polygon's numbers)
        wanted.append(("face", mesh.face_attributes, by_name["face"].size, _own(mesh, "face", by_name.get("face")),
                       loaded.face_row))
    found = {"vertex": {}, "face": {}}
    for element, attributes, rows, own, row_of in wanted:
        for prop in by_name[element].properties if element in by_name else ():
            values = prop.values
            if prop.name not in own and prop.name not in attributes and values is not None and values.shape == (rows,):
                found[element][prop.name] = values if row_of is None else values[row_of]
    if not (found["vertex"] or found["face"]):
        return loaded
    twin = attribute_twin(mesh)
    twin.vertex_attributes.update(found["vertex"])
    twin.face_attributes.update(found["face"])
    carried = tuple((element, name) for element in ("vertex", "face") for name in found[element])
    return dataclasses.replace(loaded, mesh=twin, carried=carried)


def _own(mesh, element: str, element_in) -> set:
    """The ``element``'s property names the result's own data stands for (``element_in``: the file's element).

    Its colours only where trimesh's visual holds them (``kind`` vertex or
    face) as the file wrote them: bytes, red green blue and alpha. trimesh
    keeps one kind, so a file's face colours beside vertex colours (or
    colours beside texture coordinates) are carried as numbers, and so are
    colours of other types or without alpha (trimesh's visual holds RGBA
    bytes: a subdivided PLY wrote float or 16-bit colours as uchar, and an
    alpha the file did not have).
    """
    own = _VERTEX_OWN if element == "vertex" else _FACE_OWN
    if getattr(mesh.visual, "kind", None) != element or not _rgba_bytes(element_in):
        return own
    return own | set(COLOUR)


def _rgba_bytes(element_in) -> bool:
    """Whether the file's element ``element_in`` (a PlyElement or None) holds its colours as uchar red, green, blue, alpha."""
    channels = [element_in.get(name) for name in COLOUR] if element_in is not None else []
    return all(c is not None and c.values is not None and c.values.dtype == np.uint8 for c in channels)


def attribute_twin(mesh):
    """A Trimesh that is ``mesh`` (arrays, cache, visual, metadata: shared) with attribute dictionaries of its own.

    Not ``mesh.copy()``: that copies every array and deep-copies the
    metadata, the PLY reader's record of every value included. Nothing here
    writes into what the two share (the displacement reads its input).
    """
    twin = object.__new__(type(mesh))
    twin.__dict__.update(mesh.__dict__)
    twin.vertex_attributes = dict(mesh.vertex_attributes)
    twin.face_attributes = dict(mesh.face_attributes)
    return twin
