"""Concave polygons of PLY and OFF files, triangulated as :mod:`perlin_warp.polygons` does (not across their outside).

trimesh splits a PLY's or an OFF's polygons into triangles as it reads them, each by a
fan from its first corner: a concave quad listed from beside its reflex
corner gets an inverted triangle, and the vertex it alone holds a normal
pointing the other way (``vn 0 0 -1`` on a flat dart). Here the file's own
polygons (trimesh's record of them) are triangulated again, and the
triangles of each polygon whose fan was wrong replace trimesh's in the rows
trimesh gave them: its per-triangle face attributes stay in step. Which rows
those are is found by trimesh's own splitting of the polygons' corner
numbers, checked against the faces it read (nothing is changed where it
does not match).
"""

from __future__ import annotations

import numpy as np


def retriangulated_ply(mesh) -> None:
    """Give ``mesh`` (a trimesh read from a PLY) this package's triangles for its polygons no first-corner fan fits."""
    raw = (mesh.metadata.get("_ply_raw") or {}).get("face", {}).get("data", {})
    lists = raw.get("vertex_indices", raw.get("vertex_index")) if isinstance(raw, dict) else None
    if lists is not None:
        retriangulated(mesh, lists)


def retriangulated(mesh, lists) -> None:
    """The same for the polygons ``lists`` trimesh split (an (m, k) array, or a sequence of index arrays)."""
    if lists is None or len(lists) == 0:
        return
    ragged = isinstance(lists, list) or lists.dtype == object  # (trimesh splits a list as it splits an array)
    if ragged:
        sizes = np.array([len(p) for p in lists], dtype=np.int64)
        if sizes.max() <= 3 or sizes.min() < 3:
            return
        connectivity = np.concatenate([np.asarray(p, dtype=np.int64) for p in lists])
    else:
        lists = np.asarray(lists).reshape(len(lists), -1)
        if lists.shape[1] <= 3:
            return
        sizes = np.full(len(lists), lists.shape[1], dtype=np.int64)
        connectivity = lists.reshape(-1).astype(np.int64)
    _retriangulate(mesh, np.concatenate([[0], np.cumsum(sizes)]), connectivity, ragged)


def _retriangulate(mesh, offsets: np.ndarray, connectivity: np.ndarray, ragged: bool) -> None:
    import trimesh

    from ..polygons import triangulation

    faces = np.asarray(mesh.faces)
    if len(connectivity) and (connectivity.min() < 0 or connectivity.max() >= len(mesh.vertices)):
        return  # (trimesh's own check names such indices)
    ours, polygon, first_fan = triangulation(offsets, connectivity, np.asarray(mesh.vertices))
    wrong = np.flatnonzero(~first_fan)  # (the others got the fan trimesh made: nothing changes)
    if not len(wrong):
        return
    # trimesh's rows, from its own splitting of the corners' numbers.
    corners = np.arange(len(connectivity), dtype=np.int64)
    pieces = np.split(corners, offsets[1:-1]) if ragged else corners.reshape(len(offsets) - 1, -1)
    rows = trimesh.geometry.triangulate_quads(pieces)
    if rows.shape != faces.shape or not np.array_equal(connectivity[rows], faces):
        return
    of_corner = np.repeat(np.arange(len(offsets) - 1), np.diff(offsets))
    row_polygon = of_corner[rows[:, 0]]
    order = np.argsort(row_polygon, kind="stable")  # (each polygon's rows, in trimesh's order)
    new = faces.copy()
    new[order[np.isin(row_polygon[order], wrong)]] = ours[np.isin(polygon, wrong)]
    mesh.faces = new
