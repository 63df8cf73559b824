"""The record of a crease split (:func:`perlin_warp.creases.crease_split`), apart from its kernels.

:class:`perlin_warp.surface.PreparedMesh` names this type in its fields, so it
lives where importing it parses no kernels: the crease kernels load
with :mod:`perlin_warp.creases`, when a mesh asks for creases.
"""

from __future__ import annotations

from dataclasses import dataclass

import warp as wp

from ._launch import ROW_OFFSET, launch_rows
from .normals import WEIGHTINGS


@dataclass
class CreaseSplit:
    """The smooth classes of a prepared mesh's corners and the vertices they split into.

    Attributes
    ----------
    class_normals : wp.array of wp.vec3, (3 m,)
        Unit base normal of each face corner's class.
    split : wp.array of int8, (3 m,)
        1 where the corner's class is only part of its weld group (it lies
        on a crease), else 0 (the smooth normal applies).
    corner_vertex : wp.array of int32, (3 m,)
        Output vertex of each corner (``triangles`` re-indexed).
    source : wp.array of int32, (n_out,)
        Input vertex each output vertex copies (``source[i] == i`` for i < n).
    first_corner : wp.array of int32, (n_out,)
        One corner of each output vertex (-1 for vertices without a face).
    n_out : int
        Output vertices: n plus one per extra class.
    classes : wp.array of int32, (3 m,)
        Each corner's class: the smallest corner index in it.
    """

    class_normals: wp.array
    split: wp.array
    corner_vertex: wp.array
    source: wp.array
    first_corner: wp.array
    n_out: int
    classes: wp.array

    def triangles(self) -> wp.array:
        """The faces re-indexed to the output vertices: a new wp.vec3i (m,) array."""
        from . import creases as K  # its kernels (loaded with the crease split that made this)

        m = self.corner_vertex.shape[0] // 3
        triangles = wp.empty(m, dtype=wp.vec3i, device=self.corner_vertex.device)
        launch_rows(K._pack_triangles, m, [self.corner_vertex, ROW_OFFSET], [triangles], triangles.device)
        return triangles

    def rows_of(self, rows: wp.array) -> wp.array:
        """Per-vertex wp.vec3 ``rows`` (n,) copied to the output vertices (n_out,)."""
        from . import creases as K  # its kernels (loaded with the crease split that made this)

        out = wp.empty(self.n_out, dtype=wp.vec3, device=rows.device)
        launch_rows(K._copy_source_rows, self.n_out, [rows, self.source, ROW_OFFSET], [out], rows.device)
        return out

    def analytic_outputs(self, moved, smooth_normals, heights, jacobians, buffers=None):
        """``(moved, normals, heights)`` per output vertex; class normals bent by each vertex's Jacobian."""
        from . import creases as K  # its kernels (loaded with the crease split that made this)

        device = moved.device
        out = buffers or K._outputs(self.n_out, device)
        inputs = [moved, smooth_normals, heights, jacobians, self.class_normals, self.split, self.source,
                  self.first_corner, ROW_OFFSET]
        launch_rows(K._analytic_outputs, self.n_out, inputs, list(out), device)
        return out

    def geometric_outputs(self, moved, positions, smooth_normals, heights, prepared, buffers=None):
        """``(moved, normals, heights)`` per output vertex; normals of the displaced ``positions`` per class."""
        from . import creases as K  # its kernels (loaded with the crease split that made this)

        device = moved.device
        out = buffers or K._outputs(self.n_out, device)
        adjacency = prepared.adjacency
        inputs = [moved, positions, smooth_normals, heights, prepared.triangles, prepared.rep, adjacency.items,
                  adjacency.first, adjacency.end, self.classes, self.source, self.first_corner,
                  WEIGHTINGS[prepared.weighting], float(prepared.inv_scale), ROW_OFFSET]
        launch_rows(K._geometric_outputs, self.n_out, inputs, list(out), device)
        return out
