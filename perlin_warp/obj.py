"""Faithful Wavefront OBJ reading and writing.

:func:`read_obj` parses a file into an :class:`ObjFile`; :func:`write_obj`
writes it back with new ``v`` positions (or the ``v`` lines as read) and
optionally one new ``vn`` per vertex, and *everything else* as it was: faces
as written (quads stay quads, corner order kept), ``vt`` lines and indices,
``mtllib`` / ``usemtl`` / ``o`` / ``g`` / ``s`` / ``l`` / ``p``, comments
(trailing ones on ``v`` and ``f`` lines too) and unknown statements, each in
its place relative to the faces; line endings follow the input's.
:func:`triangle_obj` and :func:`subdivided_obj` build files whose topology
changed.

Reading and writing run in compiled Warp CPU kernels, in parallel
(:mod:`perlin_warp.obj_read`, :mod:`perlin_warp.obj_write`); numbers are read
exactly and written as the shortest decimal that reads back the same.

Conventions
-----------
* Indices are stored zero-based and absolute (relative, negative indices are
  resolved against the count read so far); faces are written back absolute.
* Absolute indices may refer forward (to elements defined later in the file),
  as most readers allow; relative ones may not.
"""

from .obj_file import ObjError, ObjFile, split_by_texcoords, subdivided_obj, triangle_obj
from .obj_read import read_obj
from .obj_write import write_obj

__all__ = ["ObjError", "ObjFile", "read_obj", "split_by_texcoords", "subdivided_obj", "triangle_obj", "write_obj"]
