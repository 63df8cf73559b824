"""The parsed OBJ file (:class:`ObjFile`) and OBJ files built from arrays (numpy only).

An :class:`ObjFile` holds the arrays a mesh needs (positions, texture
coordinates, normals, polygons) and a :class:`Layout`: the file as a sequence
of *runs* of consecutive lines of one kind, each with its byte range in the
file's text and, for ``v`` / ``vt`` / ``vn`` / ``f`` runs, the range of the
elements it defines. :func:`perlin_warp.obj_write.write_obj` walks the runs to
write the file back: statements it does not regenerate are copied from the
text byte for byte.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .polygons import corner_slots, triangulate

__all__ = ["ObjError", "ObjFile", "Layout", "split_by_texcoords", "subdivided_obj", "triangle_obj"]

# Run kinds. Those of a read file (the line kinds of perlin_warp._obj_kernels) ...
RAW, V, VT, VN, F, MTLLIB, ELEMENT = 0, 1, 2, 3, 4, 5, 6
# ... and those of built layouts, always formatted from the arrays.
V_GEN, VT_GEN = 7, 8


class ObjError(ValueError):
    """A malformed OBJ file; the message names the file and the line."""


@dataclass(eq=False)
class Layout:
    """Where every statement of an OBJ file goes when it is written back.

    Attributes
    ----------
    kind : (r,) int8
        Run kinds: ``RAW`` (comments, groups, materials, blank and unknown
        lines), ``V``, ``VT``, ``VN``, ``F``, ``MTLLIB``, ``ELEMENT``
        (``l`` / ``p``), and in built layouts ``V_GEN`` / ``VT_GEN``.
    lo, hi : (r,) int64
        Byte range of each run in ``text``, line ends included.
    first, stop : (r,) int64
        Element range of ``v`` / ``vt`` / ``vn`` / ``f`` runs (vertex, texture
        coordinate, normal or face indices); 0, 0 for the others.
    text : (s,) uint8 or None
        The file's bytes (a read-only view of the file, memory-mapped where
        possible); None for built layouts.
    eol : bytes
        ``b"\\n"`` or ``b"\\r\\n"``: how the file ends its lines (its first
        line end decides); generated lines use it.
    bom : bool
        The file starts with a UTF-8 byte-order mark (written first again).
    v_comments, f_comments : (m, 3) int64
        ``(vertex or face, start, end)`` of trailing comments (``# ...``) on
        ``v`` and ``f`` lines, sorted by element; written after the
        regenerated line.
    """

    kind: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    first: np.ndarray
    stop: np.ndarray
    text: np.ndarray | None = field(default=None, repr=False)
    eol: bytes = b"\n"
    bom: bool = False
    v_comments: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.int64))
    f_comments: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.int64))
    # Keeps the memory map of ``text`` open.
    holder: object = field(default=None, repr=False)

    @classmethod
    def built(cls, runs) -> "Layout":
        """A layout of generated runs ``[(kind, first, stop), ...]`` (no text)."""
        kind = np.array([r[0] for r in runs], np.int8)
        first = np.array([r[1] for r in runs], np.int64)
        stop = np.array([r[2] for r in runs], np.int64)
        zeros = np.zeros(len(runs), np.int64)
        return cls(kind=kind, lo=zeros, hi=zeros.copy(), first=first, stop=stop)

    def select(self, keep: np.ndarray) -> "Layout":
        """The runs where ``keep`` is true (same text and comments)."""
        return Layout(self.kind[keep], self.lo[keep], self.hi[keep], self.first[keep], self.stop[keep],
                      self.text, self.eol, self.bom, self.v_comments, self.f_comments, self.holder)


class ObjFile:
    """A parsed OBJ file: the arrays, plus what is needed to write it back.

    Attributes
    ----------
    vertices : (n, 3) float64
        The ``v`` lines in file order (extra ``w`` / colour numbers are kept
        privately and written back).
    texcoords : (t, k) float64
        The ``vt`` lines, ``k`` = the most numbers any ``vt`` line has (1..3);
        shorter lines are padded with 0, the OBJ default; (0, 2) without ``vt``.
    normals : (q, 3) float64
        The ``vn`` lines as written (not normalised).
    face_offsets : (p + 1,) int64
        CSR offsets of the faces (``f`` lines, file order) into ``corners``.
    corners : (c, 3) int64
        Zero-based absolute ``(v, vt, vn)`` per face corner, -1 where absent.
        Held as int32 columns, a column absent everywhere not at all (a
        third of the memory for ``f v v v``, half for ``f v/vt/vn``: this is
        a mesh's largest array); this int64 array is made on first access.
        :meth:`triangles`, :meth:`vertex_normals` and the writer use the columns.

    Notes
    -----
    :func:`perlin_warp.obj.write_obj` writes the ``vt`` lines, the kept ``vn``
    lines and all other statements from the text that was read, not from
    ``texcoords`` / ``normals``; faces are written from ``corners``. The text
    is a read-only memory map of the file (its pages are dropped from memory
    after reading and paged in again from the file cache when written), so an
    ``ObjFile`` keeps the file open and cannot be pickled.
    """

    def __init__(self, vertices: np.ndarray, texcoords: np.ndarray, normals: np.ndarray, face_offsets: np.ndarray,
                 corners: np.ndarray, _v_extra: np.ndarray | None = None, _layout: "Layout | None" = None,
                 _path: str = ""):
        self.vertices = vertices
        self.texcoords = texcoords
        self.normals = normals
        self.face_offsets = face_offsets
        self.corners = corners
        # (n, e) float64 numbers after x y z on each v line, NaN past a line's end; None when no line has any.
        self._v_extra = _v_extra
        self._layout = _layout
        self._path = _path

    @property
    def corners(self) -> np.ndarray:
        if self._corners64 is None:
            out = np.full((len(self._cv), 3), -1, np.int64)
            for k, column in enumerate(self._columns()):
                if column is not None:
                    out[:, k] = column
            self._corners64 = out
        return self._corners64

    @corners.setter
    def corners(self, value) -> None:
        value = np.asarray(value)
        if value.ndim != 2 or value.shape[1] != 3 or value.dtype.kind not in "iu":
            raise ValueError(f"corners must be an integer array of shape (c, 3), got {value.dtype} {value.shape}")
        if value.size and (int(value.min()) < -1 or int(value.max()) >= 2**31 - 1):
            raise ValueError("corners must hold indices in [-1, 2**31 - 1)")
        columns = [np.ascontiguousarray(value[:, k], dtype=np.int32) for k in range(3)]
        self._set_columns(*[c if k == 0 or (c >= 0).any() else None for k, c in enumerate(columns)])

    def _set_columns(self, v: np.ndarray, vt: np.ndarray | None, vn: np.ndarray | None) -> None:
        """The corners as (c,) int32 columns; None for a column absent at every corner."""
        self._cv, self._cvt, self._cvn = v, vt, vn
        self._corners64 = None

    def _columns(self):
        return self._cv, self._cvt, self._cvn

    def __repr__(self) -> str:
        return (f"ObjFile({self.n_vertices} vertices, {len(self.texcoords)} texcoords, {len(self.normals)} normals, "
                f"{len(self.face_offsets) - 1} faces, path={self._path!r})")

    @property
    def n_vertices(self) -> int:
        """Number of ``v`` lines."""
        return len(self.vertices)

    def triangles(self) -> tuple[np.ndarray, np.ndarray]:
        """The faces as triangles (:func:`perlin_warp.polygons.triangulate`).

        Returns
        -------
        triangles : (t, 3) int32
            Vertex indices, ``k - 2`` per face of ``k`` corners: the fan
            ``(c0, ci, ci+1)`` of a convex face, a fan from another corner or
            ear clipping for a concave one (never across its outside); each
            triangle wound as its face.
        face_index : (t,) int64
            Index of the face each triangle comes from.
        """
        # One contiguous int32 copy of the vertex column (a strided int64 view would be copied twice).
        return triangulate(self.face_offsets, self._cv, self.vertices)

    def corner_slots(self) -> np.ndarray:
        """Per face corner, a corner ``3 t + slot`` of :meth:`triangles` that holds it (shape (c,) int64)."""
        return corner_slots(self.face_offsets, self._cv, self.vertices)

    def material_libraries(self) -> list[str]:
        """The file names its ``mtllib`` statements give, in order (empty without any, or for a built file)."""
        layout = self._layout
        if layout is None or layout.text is None:
            return []
        names = []
        for run in np.flatnonzero(layout.kind == MTLLIB).tolist():
            for line in bytes(layout.text[int(layout.lo[run]):int(layout.hi[run])]).splitlines():
                words = line.split(b"#", 1)[0].split()
                names += [w.decode("utf-8", "replace") for w in words[1:]] if words[:1] == [b"mtllib"] else []
        return names

    def vertex_normals(self) -> np.ndarray | None:
        """Per-``v`` normals from the corners' ``vn``.

        Returns
        -------
        (n, 3) float64 or None
            For each vertex, the unit-length mean of the ``vn`` of every face
            corner that uses it together with a ``vn`` (a normal used by k
            corners counts k times). Rows of vertices no such corner uses, and
            rows whose normals cancel, are 0. None when the file has no ``vn``
            or no corner references one.
        """
        if len(self.normals) == 0 or self._cvn is None:
            return None
        used = self._cvn >= 0
        if not used.any():
            return None
        n = self.n_vertices
        v, vn = self._cv, self._cvn
        if len(self.normals) == n and np.array_equal(v, vn):
            # The common export layout: normal i belongs to vertex i (f v/vt/v or v//v).
            acc = np.array(self.normals, dtype=np.float64)
            unused = np.ones(n, bool)
            unused[v] = False
            acc[unused] = 0.0
        else:
            if not used.all():
                v, vn = v[used], vn[used]
            # Most files give each vertex one normal: then the mean is that normal and one gather
            # replaces three weighted bincounts.
            which = np.full(n, -1, np.int64)
            which[v] = vn
            if (which[v] == vn).all():
                acc = np.where((which >= 0)[:, None], self.normals[np.maximum(which, 0)], 0.0)
            else:
                acc = np.stack([np.bincount(v, weights=self.normals[vn, j], minlength=n) for j in range(3)], axis=1)
        length = np.square(acc)
        length = np.sqrt(np.add.reduce(length, axis=1))  # as np.linalg.norm(acc, axis=1)
        nonzero = (length > 0)[:, None]
        np.divide(acc, length[:, None], out=acc, where=nonzero)
        np.copyto(acc, 0.0, where=~nonzero)
        return acc


def triangle_obj(vertices: np.ndarray, triangles: np.ndarray, texcoords: np.ndarray | None = None,
                 v_extra: np.ndarray | None = None) -> ObjFile:
    """A new OBJ of triangles with per-vertex texture coordinates, for :func:`perlin_warp.obj.write_obj`.

    The result has ``v`` (and ``vt``, one per vertex, when ``texcoords``
    (n, k) is given) and ``f`` lines whose corners use the same index for
    ``v`` and ``vt``. ``v_extra`` (n, e): numbers written after x y z on each
    ``v`` line (colours ``r g b [a]``); a NaN ends its line's numbers there.
    """
    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    triangles = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    n, m = len(vertices), len(triangles)
    corners = np.full((3 * m, 3), -1, np.int64)
    corners[:, 0] = triangles.reshape(-1)
    runs = [(V_GEN, 0, n)]
    if texcoords is not None:
        texcoords = np.ascontiguousarray(texcoords, dtype=np.float64).reshape(n, -1)
        corners[:, 1] = corners[:, 0]
        runs.append((VT_GEN, 0, n))
    else:
        texcoords = np.zeros((0, 2))
    runs.append((F, 0, m))
    if v_extra is not None:
        v_extra = np.ascontiguousarray(v_extra, dtype=np.float64).reshape(n, -1)
        v_extra = v_extra if v_extra.shape[1] and not np.isnan(v_extra).all() else None
    return ObjFile(
        vertices=vertices,
        texcoords=texcoords,
        normals=np.zeros((0, 3)),
        face_offsets=np.arange(0, 3 * m + 1, 3, dtype=np.int64),
        corners=corners,
        _v_extra=v_extra,
        _layout=Layout.built(runs),
    )


def subdivided_obj(obj: ObjFile, vertices: np.ndarray, triangles: np.ndarray, triangle_face: np.ndarray,
                   texcoords: np.ndarray | None = None, v_extra: np.ndarray | None = None) -> ObjFile:
    """``obj`` with its faces replaced by the triangles they were subdivided into, everything else in place.

    Parameters
    ----------
    obj : ObjFile
        As read (its layout and text are reused).
    vertices : (n, 3) float
        The new vertices; ``texcoords`` (n, k) and ``v_extra`` (n, e) optional, one
        row per vertex (``v_extra``: as for :func:`triangle_obj`).
    triangles : (t, 3) int
        The new triangles, grouped by the input face they came from, in face order.
    triangle_face : (t,) int
        For each triangle, the index of the face of ``obj`` it came from (non-decreasing).

    Returns
    -------
    ObjFile
        All new ``v`` (and ``vt``) lines are written where the first ``v``
        line was; every face's triangles where that face was, so each keeps
        the ``usemtl`` / ``g`` / ``o`` / ``s`` statements before it; corners
        are ``v/vt`` (or ``v``) with the same index. The input's other ``v`` /
        ``vt`` / ``vn`` lines are dropped, and so are ``l`` / ``p`` statements,
        whose vertex indices no longer exist. ``mtllib``, comments and unknown
        statements are kept.

    Raises
    ------
    ValueError
        When ``triangle_face`` is not non-decreasing or refers to faces ``obj`` does not have.
    """
    layout = obj._layout
    if layout is None or layout.text is None:
        raise ValueError("subdivided_obj needs an ObjFile read from a file")
    triangle_face = np.asarray(triangle_face, dtype=np.int64).reshape(-1)
    triangles = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    n_faces = len(obj.face_offsets) - 1
    if len(triangle_face) != len(triangles):
        raise ValueError(f"triangle_face has {len(triangle_face)} entries for {len(triangles)} triangles")
    if len(triangle_face) and (np.any(np.diff(triangle_face) < 0) or triangle_face[0] < 0 or triangle_face[-1] >= n_faces):
        raise ValueError(f"triangle_face must be non-decreasing face indices in [0, {n_faces})")
    base = triangle_obj(vertices, triangles, texcoords, v_extra)
    n = len(base.vertices)
    kind = layout.kind
    v_runs = np.flatnonzero(kind == V)
    at = int(v_runs[0]) if len(v_runs) else 0
    keep = (kind == RAW) | (kind == MTLLIB) | (kind == F)
    before = np.flatnonzero(keep[:at])
    after = at + 1 + np.flatnonzero(keep[at + 1:])
    # The first v run becomes all the new v (and vt) lines; faces map to their triangles.
    generated = [(V_GEN, 0, n)] + ([(VT_GEN, 0, n)] if texcoords is not None else [])
    faces = kind == F
    first, stop = layout.first.copy(), layout.stop.copy()
    first[faces] = np.searchsorted(triangle_face, first[faces], side="left")
    stop[faces] = np.searchsorted(triangle_face, stop[faces], side="left")

    def pick(values, column):
        made = np.array([g[column] for g in generated], np.int64) if column is not None else np.zeros(len(generated), np.int64)
        return np.concatenate([values[before], made, values[after]])

    out = Layout(
        kind=pick(kind.astype(np.int64), 0).astype(np.int8),
        lo=pick(layout.lo, None),
        hi=pick(layout.hi, None),
        first=pick(first, 1),
        stop=pick(stop, 2),
        text=layout.text,
        eol=layout.eol,
        bom=layout.bom,
        holder=layout.holder,
        # (the comments of the old v and f lines belong to elements that no longer exist)
    )
    base._layout = out
    base._path = obj._path
    return base


def split_by_texcoords(obj: ObjFile):
    """One vertex per distinct (v, vt) pair, as renderers and trimesh store UV seams.

    Returns ``(vertices (n', 3), triangles (t, 3) int32, texcoords (n', k) or None,
    normals (n', 3) or None)``: the faces triangulated as :meth:`ObjFile.triangles`, over the split
    vertices (triangle ``i`` comes from face ``obj.triangles()[1][i]``); a
    split vertex takes its ``v``'s normal from :meth:`ObjFile.vertex_normals`
    (the mean of the ``vn`` of every corner of that ``v``), as the faithful
    path does, so that both give the mesh the same base normals (normals
    None unless every split vertex's first corner has a ``vn``).
    """
    return split_with_sources(obj)[:4]


def split_with_sources(obj: ObjFile):
    """:func:`split_by_texcoords`, then ``triangle_face (t,) int64, source_v (n',) int64``.

    ``triangle_face`` is ``obj.triangles()[1]`` (from the same
    triangulation: no second one), ``source_v`` the ``v`` each split vertex
    is a copy of (-1 for one in no triangle: only faces of under 3 corners
    use it).
    """
    cv, cvt, cvn = obj._columns()
    has_vt = len(obj.texcoords) > 0 and cvt is not None and (cvt >= 0).all()
    key = cv.astype(np.int64) * (len(obj.texcoords) + 1) + (cvt + 1 if has_vt else 0)
    unique, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    vertices = obj.vertices[cv[first]]
    texcoords = obj.texcoords[cvt[first]] if has_vt else None
    normals = None
    if len(obj.normals) and cvn is not None and (cvn[first] >= 0).all():
        normals = obj.vertex_normals()[cv[first]]
    triangles, triangle_face = triangulate(obj.face_offsets, cv, obj.vertices, labels=inverse)  # (as obj.triangles())
    source_v = np.full(len(first), -1, np.int64)
    used = np.asarray(triangles).reshape(-1)
    source_v[used] = cv[first][used]
    return vertices, triangles, texcoords, normals, triangle_face, source_v
