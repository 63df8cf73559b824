"""Concave polygons of PLY and OFF files, triangulated as :mod:`perlin_warp.polygons` does (not across their outside).

trimesh splits a PLY's or an OFF's polygons into triangles as it reads them, each by a
fan from its first corner: a concave quad listed from beside its reflex
corner gets an inverted triangle, and the vertex it alone holds a normal
pointing the other way (``vn 0 0 -1`` on a flat dart). Here the file's own
polygons (trimesh's record of them) are triangulated again, and the
triangles of each polygon whose fan was wrong replace trimesh's in the rows
trimesh gave them: its per-triangle face attributes stay in step. Which rows
those are is found by splitting the polygons' corner numbers as trimesh
splits polygons (:func:`trimesh_rows`), checked against the faces it read
(nothing is changed where they do not match). Which polygon each triangle
comes from is returned, so that the file's face properties can follow their
faces.
"""

from __future__ import annotations

import numpy as np


def ply_face_lists(mesh):
    """The face lists of ``mesh`` (a trimesh read from a PLY) as its record holds them; None where it holds none.

    A :class:`~perlin_warp.cli.ply_lists.RaggedList` (lists varying in
    length, read by :mod:`perlin_warp.cli.ply_lists`), an (m, k) array, or a
    sequence of index arrays (trimesh's record of an ASCII file's rows).
    """
    raw = (mesh.metadata.get("_ply_raw") or {}).get("face", {}).get("data", {})
    if isinstance(raw, dict):
        return raw.get("vertex_indices", raw.get("vertex_index"))
    if isinstance(raw, np.ndarray) and raw.dtype.names:
        name = next((k for k in ("vertex_indices", "vertex_index") if k in raw.dtype.names), None)
        if name is not None and raw.dtype[name].names:  # (a binary list: trimesh's (count, items) pair)
            return raw[name][raw.dtype[name].names[1]]
    return None


def short_face_rows(lists) -> int:
    """How many of the face lists ``lists`` (as :func:`ply_face_lists` gives them) have fewer than 3 corners."""
    if lists is None:
        return 0
    if hasattr(lists, "lengths"):
        return int((lists.lengths < 3).sum())
    if isinstance(lists, list) or getattr(lists, "dtype", None) == object:
        return sum(len(np.asarray(p).reshape(-1)) < 3 for p in lists)
    lists = np.asarray(lists)
    return len(lists) if lists.ndim == 2 and lists.shape[1] < 3 or lists.ndim == 1 else 0


def retriangulated_ply(mesh) -> np.ndarray | None:
    """Give ``mesh`` (a trimesh read from a PLY) this package's triangles for its polygons no first-corner fan fits.

    Returns the file's face row of each of the mesh's triangles when its
    faces are polygons trimesh split (None for triangles, or when its rows
    cannot be told).
    """
    lists = ply_face_lists(mesh)
    return retriangulated(mesh, lists) if lists is not None else None


def retriangulated(mesh, lists) -> np.ndarray | None:
    """The same for the polygons ``lists`` trimesh split (an (m, k) array, or a sequence of index arrays)."""
    if lists is None or len(lists) == 0:
        return None
    ragged = isinstance(lists, list) or lists.dtype == object  # (trimesh splits a list as it splits an array)
    if ragged:
        sizes = np.fromiter((len(p) for p in lists), dtype=np.int64, count=len(lists))
        if (sizes == 3).all():
            return None  # (triangles: the rows are the faces)
        connectivity = np.concatenate([np.asarray(p, dtype=np.int64).reshape(-1) for p in lists])
    else:
        lists = np.asarray(lists).reshape(len(lists), -1)
        if lists.shape[1] <= 3:
            return None
        sizes = np.full(len(lists), lists.shape[1], dtype=np.int64)
        connectivity = lists.reshape(-1).astype(np.int64)
    offsets = np.zeros(len(sizes) + 1, dtype=np.int64)
    np.cumsum(sizes, out=offsets[1:])
    return _retriangulate(mesh, offsets, connectivity)


def trimesh_rows(offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """How trimesh splits polygons of at least 3 corners (``trimesh.geometry.triangulate_quads``), in numpy.

    Returns ``(rows, polygon)``: each triangle's three corner numbers (into
    the polygons' concatenated corners) and its polygon, in trimesh's order:
    the triangles, then the first halves of the quads, their second halves,
    then a fan from the first corner of each larger polygon.
    """
    sizes = np.diff(offsets)
    start = offsets[:-1]
    tri, quad, fan = (np.flatnonzero(sizes == 3), np.flatnonzero(sizes == 4), np.flatnonzero(sizes > 4))
    fans = sizes[fan] - 2
    fan_polygon = np.repeat(fan, fans)
    first = np.zeros(len(fan), dtype=np.int64)
    np.cumsum(fans[:-1], out=first[1:])
    j = np.arange(len(fan_polygon), dtype=np.int64) - np.repeat(first, fans) + 1  # corner of the fan's triangle
    rows = np.concatenate([start[tri, None] + [0, 1, 2], start[quad, None] + [0, 1, 2], start[quad, None] + [2, 3, 0],
                           np.stack([start[fan_polygon], start[fan_polygon] + j, start[fan_polygon] + j + 1], axis=1)])
    return rows.astype(np.int64).reshape(-1, 3), np.concatenate([tri, quad, quad, fan_polygon]).astype(np.int64)


def _retriangulate(mesh, offsets: np.ndarray, connectivity: np.ndarray) -> np.ndarray | None:
    from ..polygons import triangulation

    faces = np.asarray(mesh.faces)
    if len(connectivity) and (connectivity.min() < 0 or connectivity.max() >= len(mesh.vertices)):
        return None  # (trimesh's own check names such indices)
    rows, row_polygon = trimesh_rows(offsets)
    if rows.shape != faces.shape or not np.array_equal(connectivity[rows], faces):
        return None  # (not trimesh's split of these polygons: nothing is known of its rows)
    ours, polygon, first_fan = triangulation(offsets, connectivity, np.asarray(mesh.vertices))
    wrong = np.flatnonzero(~first_fan)  # (the others got the fan trimesh made: nothing changes)
    if len(wrong):
        order = np.argsort(row_polygon, kind="stable")  # (each polygon's rows, in trimesh's order)
        new = faces.copy()
        new[order[np.isin(row_polygon[order], wrong)]] = ours[np.isin(polygon, wrong)]
        mesh.faces = new
    return row_polygon
