"""An STL's triangle corners made shared vertices before the displacement.

STL holds three corner positions per triangle and no vertex indices:
trimesh reads a closed mesh of 655k vertices as 3.9M unshared ones (six a
vertex). The displacement welds coincident vertices anyway (by their exact
float32 bits, :mod:`perlin_warp.weld`), so that every copy of a vertex gets
the same result; it did so for six times the vertices it needed (prepare
0.53 s and displace 1.21 s on the 1.3M-triangle icosphere against 0.09 and
0.15 s for the same mesh from a PLY). Merging the copies first, by the same
weld, gives each triangle the same corner positions and the STL output the
same bytes (its normals are its triangles'); only the summary counts the
vertices merged.
"""

from __future__ import annotations

import dataclasses

import numpy as np


def shared_corners(loaded):
    """``loaded`` (a :class:`~perlin_warp.cli.files.LoadedMesh` of an STL) with its coincident corners merged.

    Corners coincide when their float32 positions are bit-identical (an STL
    stores float32), as the displacement's weld has them; each merged vertex
    keeps the first corner's position, and the triangles stay in their order.
    The same ``loaded`` when no corners coincide. Only for a weld the
    command would do anyway (not ``--no-weld``).
    """
    import trimesh
    import warp as wp

    from .._launch import init_quietly
    from ..weld import weld_map

    mesh = loaded.mesh
    vertices = np.asarray(mesh.vertices)
    if not len(vertices):
        return loaded
    init_quietly()
    with np.errstate(over="ignore", invalid="ignore"):  # (a corner past float32: the range check that follows names it)
        corners = vertices.astype(np.float32)
    rep = weld_map(wp.array(corners, dtype=wp.vec3, device="cpu")).numpy()
    first = rep == np.arange(len(rep))
    if first.all():
        return loaded
    index = np.cumsum(first) - 1  # (a kept vertex's new number)
    merged = trimesh.Trimesh(vertices[first], index[rep[np.asarray(mesh.faces)]], process=False)
    merged.metadata.update(mesh.metadata)
    if getattr(mesh.visual, "kind", None) == "face":  # (triangles keep their order, and so their colours)
        merged.visual = trimesh.visual.ColorVisuals(mesh=merged, face_colors=np.asarray(mesh.visual.face_colors))
    return dataclasses.replace(loaded, mesh=merged, n_vertices=len(merged.vertices))
