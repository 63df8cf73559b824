"""The OBJ reader perlin_warp had before its compiled one (perlin_warp/obj.py at commit 4c4e490, numpy only),
kept verbatim (reading part only) as the reference the new reader must agree with on valid files.

Original module docstring:

Faithful Wavefront OBJ reading and writing, numpy only.

:func:`read_obj` parses a file into an :class:`ObjFile`; :func:`write_obj`
writes it back with new ``v`` positions (and optionally one new ``vn`` per
vertex) and *everything else* as it was: faces as written (quads stay quads,
corner order kept), ``vt`` lines and indices, ``mtllib`` / ``usemtl`` / ``o`` /
``g`` / ``s`` / ``l`` / ``p``, comments and unknown statements, each in its
place relative to the faces.

How it is fast
--------------
Big meshes are millions of lines, so no Python loop runs per line of the big
sections. The whole file is read as bytes; tabs, ``\r`` and line
continuations are overwritten by spaces (same length, so byte offsets, and
hence line numbers, stay those of the file); every line is classified from its
first bytes with numpy; each run of consecutive ``v`` / ``vt`` / ``vn`` / ``f``
lines is parsed in pieces of about 2 MB by ``np.fromstring`` after blanking
the keywords (and the ``/`` of faces), with per-line token and slash counts
(numpy) checking every line's shape. Only rare lines (comments, groups,
materials, lines with leading blanks) see Python. When a piece fails a check
its run is re-parsed line by line to name the first bad line.

Working in pieces matters as much as vectorising: on some machines touching
fresh memory costs more than the numpy pass that fills it, so temporaries are
kept piece-sized and the output is streamed to the file chunk by chunk.

Writing formats floats with one ``%`` per 65536 rows (``%.9g``: float32
values round-trip exactly; faster than any numpy formatting tried), faces as
NUL-padded fixed-width cells filled from a digit table and squeezed with
``bytes.translate``, and copies the ``vt`` (and, when kept, ``vn``) lines as
the bytes that were read.

Conventions
-----------
* Indices are stored zero-based and absolute (relative, negative indices are
  resolved against the count read so far); faces are written back absolute.
* Output lines end in ``\\n``; kept lines are byte-for-byte as read otherwise.
* Absolute indices may refer forward (to elements defined later in the file),
  as most readers allow; relative ones may not.
"""

from __future__ import annotations

import os
import secrets
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["ObjError", "ObjFile", "read_obj"]


class ObjError(ValueError):
    """A malformed OBJ file; the message names the file and the line."""


# Line kinds.
_RAW, _V, _VT, _VN, _F = 0, 1, 2, 3, 4
_KEYWORDS = {b"v": _V, b"vt": _VT, b"vn": _VN, b"f": _F}
_NAMES = {_V: "v", _VT: "vt", _VN: "vn", _F: "f"}
# Numbers a line may hold: v x y z [w] or v x y z r g b [a]; vt u [v [w]].
_COUNT_RANGE = {_V: (3, 7), _VT: (1, 3), _VN: (3, 3)}
_FMT = "%.9g"
# Marks an index a face corner does not have, while indices are still as written (0 is an error there).
# Pieces hold indices as int32 (half the fresh memory of int64); written indices are clipped to
# +-(2**31 - 1), far beyond any count, so they still fail the range check.
_ABSENT = np.iinfo(np.int32).min
_INT32_MAX = np.iinfo(np.int32).max


@dataclass(eq=False)  # arrays have no single truth value; compare fields explicitly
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

    Notes
    -----
    :func:`write_obj` writes the ``vt`` lines, the kept ``vn`` lines and all
    other statements from the text that was read, not from ``texcoords`` /
    ``normals``; faces are written from ``corners``. Those kept lines are
    views of the file's bytes, so an ``ObjFile`` keeps the file's content in
    memory (and cannot be pickled).
    """

    vertices: np.ndarray
    texcoords: np.ndarray
    normals: np.ndarray
    face_offsets: np.ndarray
    corners: np.ndarray
    # (n, e) float64 numbers after x y z on each v line, NaN past a line's end; None when no line has any.
    _v_extra: np.ndarray | None = field(default=None, repr=False)
    # The file in order: (kind, start, stop[, text]) element ranges of the v / vt / vn / f runs, with
    # the run's text (bytes or a memoryview of the file) for vt / vn, and (_RAW, bytes) for the rest.
    _layout: list = field(default_factory=list, repr=False)
    _path: str = field(default="", repr=False)

    @property
    def n_vertices(self) -> int:
        """Number of ``v`` lines."""
        return len(self.vertices)

    def triangles(self) -> tuple[np.ndarray, np.ndarray]:
        """Fan triangulation of the faces.

        Returns
        -------
        triangles : (t, 3) int32
            Vertex indices ``(c0, ci, ci+1)`` for each face ``c0 .. c(k-1)``,
            so triangle winding follows the face's.
        face_index : (t,) int64
            Index of the face each triangle comes from.
        """
        return _fan_triangulate(self.face_offsets, self.corners[:, 0])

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
        used = self.corners[:, 2] >= 0
        if len(self.normals) == 0 or not used.any():
            return None
        v, vn = (self.corners[:, 0], self.corners[:, 2]) if used.all() else (self.corners[used, 0],
                                                                               self.corners[used, 2])
        n = self.n_vertices
        # Most files give each vertex one normal (often vn index == v index): then the mean is that
        # normal and one gather replaces three weighted bincounts.
        which = np.full(n, -1, np.int64)
        which[v] = vn
        if (which[v] == vn).all():
            acc = np.where((which >= 0)[:, None], self.normals[np.maximum(which, 0)], 0.0)
        else:
            acc = np.stack([np.bincount(v, weights=self.normals[vn, j], minlength=n) for j in range(3)], axis=1)
        length = np.linalg.norm(acc, axis=1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            out = np.where(length > 0, acc / length, 0.0)
        return out


# --------------------------------------------------------------------------- reading


def _line_number(data: bytes, offset: int) -> int:
    return data.count(b"\n", 0, offset) + 1


def _fail(path, data, offset, problem):
    raise ObjError(f"{path}, line {_line_number(data, offset)}: {problem}.")


# Bytes per piece of a run. The byte-level passes work piece by piece so that their temporaries
# stay small and get reused: fresh pages of a file-sized temporary cost more than the pass itself.
_PIECE = 1 << 21


def _pieces(buf, starts, ends, key_len, rare):
    """Writable copies of consecutive pieces of a run of lines, keywords blanked.

    Yields ``(i0, i1, seg, idx)``: lines ``i0:i1`` of the run, their bytes plus one
    trailing blank, and each line's start in ``seg``. ``rare`` maps the start
    of a line with leading blanks to how many bytes to blank instead.
    """
    n = len(starts)
    targets = np.arange(int(starts[0]) + _PIECE, int(ends[-1]), _PIECE)
    cuts = np.unique(np.concatenate([[0], np.searchsorted(starts, targets), [n]])).tolist()
    rare_at = np.array(sorted(rare), dtype=np.int64)
    for i0, i1 in zip(cuts[:-1], cuts[1:]):
        s, e = int(starts[i0]), int(ends[i1 - 1])
        seg = np.empty(e - s + 1, np.uint8)
        seg[:-1] = buf[s:e]
        seg[-1] = 32
        idx = starts[i0:i1] - s
        for j in range(key_len):
            seg[idx + j] = 32
        for r in rare_at[np.searchsorted(rare_at, s):np.searchsorted(rare_at, e)].tolist():
            seg[r - s:r - s + rare[r]] = 32
        yield i0, i1, seg, idx


def _token_counts(seg, idx):
    """Whitespace-separated tokens on each line of a piece (each line starts with a blank)."""
    blank = seg <= 32
    # A token starts where a blank is followed by a non-blank.
    # (Summing uint8 into int32 is about 2x faster than summing bool into int64.)
    return np.add.reduceat(np.greater(blank[:-1], blank[1:]).view(np.uint8), idx, dtype=np.int32)


def _fromstring(seg, dtype):
    with warnings.catch_warnings():
        # At an unparsable token fromstring stops (older numpy: with a DeprecationWarning) or raises;
        # either way the counts disagree and the slow path finds and names the line.
        warnings.simplefilter("ignore", DeprecationWarning)
        try:
            return np.fromstring(seg.tobytes(), dtype=dtype, sep=" ")
        except ValueError:
            return np.zeros(0, dtype)


def _slow_numbers(path, data, kind, starts, ends):
    """Re-parse a failed run line by line; raises ObjError at the first bad line."""
    lo, hi = _COUNT_RANGE[kind]
    for s, e in zip(starts.tolist(), ends.tolist()):
        tokens = data[s:e].replace(b"\\\r\n", b" ").replace(b"\\\n", b" ").split()[1:]
        try:
            for t in tokens:
                if b"_" in t:  # float() takes '1_0', numpy (and every other reader) does not
                    raise ValueError(t)
                float(t)
        except ValueError:
            _fail(path, data, s, f"non-numeric value in a '{_NAMES[kind]}' statement")
        if not lo <= len(tokens) <= hi:
            want = f"{lo}" if lo == hi else f"{lo} to {hi}"
            _fail(path, data, s, f"'{_NAMES[kind]}' has {len(tokens)} numbers, expected {want}")
    # Python's float() accepts a few spellings numpy does not (e.g. '1_000'): still an error here.
    _fail(path, data, int(starts[0]), f"unreadable numbers in this run of '{_NAMES[kind]}' statements")


def _parse_numbers(path, data, buf, kind, starts, ends, rare):
    """Numbers of a run of v / vt / vn lines.

    Returns ``values (m, k)`` where ``k`` is the largest count on a line and
    shorter rows are NaN-padded.
    """
    counts, flats = [], []
    for _, _, seg, idx in _pieces(buf, starts, ends, 1 if kind == _V else 2, rare):
        c = _token_counts(seg, idx)
        flat = _fromstring(seg, np.float64)
        if flat.size != c.sum():
            _slow_numbers(path, data, kind, starts, ends)
        counts.append(c)
        flats.append(flat)
    counts = np.concatenate(counts) if len(counts) > 1 else counts[0]
    flat = np.concatenate(flats) if len(flats) > 1 else flats[0]
    lo, hi = _COUNT_RANGE[kind]
    if counts.min() < lo or counts.max() > hi:
        _slow_numbers(path, data, kind, starts, ends)
    k = int(counts.max())
    if counts.min() == k:
        return flat.reshape(-1, k)
    out = np.full((len(counts), k), np.nan)
    row = np.repeat(np.arange(len(counts)), counts)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    out[row, np.arange(flat.size) - first[row]] = flat
    return out


def _slow_faces(path, data, starts, ends):
    """Re-parse a failed run of faces line by line; raises ObjError at the first bad line."""
    for s, e in zip(starts.tolist(), ends.tolist()):
        tokens = data[s:e].replace(b"\\\r\n", b" ").replace(b"\\\n", b" ").split()[1:]
        if len(tokens) < 3:
            _fail(path, data, s, f"face has {len(tokens)} corners, a face needs at least 3")
        shapes = set()
        for t in tokens:
            parts = t.split(b"/")
            if len(parts) > 3 or parts[0] == b"" or (len(parts) == 3 and parts[2] == b"") or (
                    len(parts) == 2 and parts[1] == b""):
                _fail(path, data, s, f"malformed face corner {t.decode(errors='replace')!r}")
            try:
                [int(p) for p in parts if p]
            except ValueError:
                _fail(path, data, s, f"non-integer index in face corner {t.decode(errors='replace')!r}")
            shapes.add(tuple(p != b"" for p in parts))
        if len(shapes) > 1:
            _fail(path, data, s, "face corners mix v, v/vt, v//vn and v/vt/vn forms")
    _fail(path, data, int(starts[0]), "unreadable indices in this run of 'f' statements")


def _face_piece(seg, idx):
    """Corners of one piece of f lines, indices as written; None when a line breaks the rules."""
    n_corner = _token_counts(seg, idx)
    slash = seg == 47
    n_slash = np.add.reduceat(slash.view(np.uint8), idx, dtype=np.int32)
    # Most files have no v//vn at all; finding that out on the bytes is cheaper than counting.
    n_double = (np.add.reduceat((slash[1:] & slash[:-1]).view(np.uint8), idx, dtype=np.int32)
                if b"//" in seg.tobytes() else 0 * n_slash)
    per_corner = n_slash // np.maximum(n_corner, 1)
    double = n_double == n_corner
    # A face's corners all share one form: v (0 slashes), v/vt (1), v/vt/vn (2) or v//vn (2, doubled).
    ok = (n_corner >= 3) & (n_slash == per_corner * n_corner) & (per_corner <= 2)
    ok &= (n_double == 0) | (double & (per_corner == 2))
    has_vt = (per_corner >= 1) & ~double
    has_vn = per_corner == 2
    fields = 1 + has_vt + has_vn
    seg[slash] = 32
    flat = _fromstring(seg, np.int64)
    if not ok.all() or flat.size != (fields * n_corner).sum():
        return None
    if flat.size and (int(flat.max()) > _INT32_MAX or int(flat.min()) < -_INT32_MAX):
        flat = np.clip(flat, -_INT32_MAX, _INT32_MAX)
    flat = flat.astype(np.int32)
    corners = np.full((int(n_corner.sum()), 3), _ABSENT, dtype=np.int32)
    if (n_corner == n_corner[0]).all() and (fields == fields[0]).all() and (has_vt == has_vt[0]).all():
        # The common case: one face shape for the whole piece.
        cols = [0] + ([1] if has_vt[0] else []) + ([2] if has_vn[0] else [])
        corners[:, cols] = flat.reshape(-1, int(fields[0]))
        return corners, n_corner
    c_fields = np.repeat(fields, n_corner)
    c_vt = np.repeat(has_vt, n_corner)
    c_vn = np.repeat(has_vn, n_corner)
    first = np.concatenate([[0], np.cumsum(c_fields)[:-1]])
    corners[:, 0] = flat[first]
    corners[c_vt, 1] = flat[first[c_vt] + 1]
    corners[c_vn, 2] = flat[first[c_vn] + 1 + c_vt[c_vn]]
    return corners, n_corner


def _parse_faces(path, data, buf, starts, ends, rare):
    """Corners of a run of f lines, indices as written (one-based, maybe negative).

    Returns ``(corners (c, 3) int64, _ABSENT where absent; corners per face (p,))``.
    """
    pieces, per_face = [], []
    for _, _, seg, idx in _pieces(buf, starts, ends, 1, rare):
        got = _face_piece(seg, idx)
        if got is None:
            _slow_faces(path, data, starts, ends)
        pieces.append(got[0])
        per_face.append(got[1])
    corners = np.empty((sum(len(p) for p in pieces), 3), np.int64)
    row = 0
    for p in pieces:
        corners[row:row + len(p)] = p
        row += len(p)
    return corners, np.concatenate(per_face)


class _LineOfCorner:
    """Start offset of the line of a run's i-th corner (only needed for error messages)."""

    def __init__(self, starts, line_lo, per_face):
        self.starts, self.line_lo, self.per_face = starts, line_lo, per_face

    def __getitem__(self, i):
        face = int(np.searchsorted(np.cumsum(self.per_face), i, side="right"))
        return int(self.starts[self.line_lo + face])


def _resolve(path, data, raw, before, total, what, line_of):
    """One-based, possibly negative indices -> zero-based absolute, in place; _ABSENT -> -1."""
    lo = int(raw.min())
    if lo > 0:  # the common case: all present and absolute
        raw -= 1
        bad = raw >= total if int(raw.max()) >= total else None
    elif lo == _ABSENT and int(raw.max()) == _ABSENT:  # none present
        raw[:] = -1
        bad = None
    else:
        absent = raw == _ABSENT
        raw_in = raw.copy()
        raw[:] = np.where(raw > 0, raw - 1, np.where(absent, -1, before + raw))
        bad = ~absent & ((raw < 0) | (raw >= total))
        if bad.any():
            i = int(np.argmax(bad))
            if raw_in[i] == 0:
                problem = f"{what} index 0 ({total} defined, indices start at 1)"
            else:
                shown = f"{int(raw_in[i])}" if abs(int(raw_in[i])) < _INT32_MAX else "beyond 2**31"
                problem = f"{what} index {shown} is out of range ({total} defined)"
            _fail(path, data, line_of[i], problem)
        bad = None
    if bad is not None:
        i = int(np.argmax(bad))
        shown = f"{int(raw[i]) + 1}" if int(raw[i]) + 1 < _INT32_MAX else "beyond 2**31"
        _fail(path, data, line_of[i], f"{what} index {shown} is out of range ({total} defined)")
    return raw


def _classify(buf):
    """Line start / end offsets and kind of every line; rare lines are classified in Python."""
    a = np.frombuffer(buf, dtype=np.uint8)
    nl = np.concatenate([np.zeros(0, np.int64)] + [np.flatnonzero(a[lo:lo + _PIECE] == 10) + lo
                                                   for lo in range(0, len(a), _PIECE)])
    starts = np.concatenate([[0], nl + 1])
    ends = np.concatenate([nl, [len(a)]])
    if starts[-1] == len(a):  # the file ends with a newline: no last line after it
        starts, ends = starts[:-1], ends[:-1]
    # First three bytes of each line; only the last line can be shorter than that and reach past
    # the end, so only its index is clipped (a short last line then shows '\n', i.e. not a keyword).
    c = []
    for j in range(3):
        at = starts + j
        if len(at) and at[-1] >= len(a):
            at[-1] = len(a) - 1
        got = a[at]
        if len(at) and starts[-1] + j >= len(a):
            got[-1] = 10
        c.append(got)
    c0, c1, c2 = c
    kind = np.zeros(len(starts), np.int8)
    is_v = c0 == ord("v")
    kind[is_v & (c1 == 32)] = _V
    kind[is_v & (c1 == ord("t")) & (c2 == 32)] = _VT
    kind[is_v & (c1 == ord("n")) & (c2 == 32)] = _VN
    kind[(c0 == ord("f")) & (c1 == 32)] = _F
    # Lines with leading blanks, a BOM or a bare keyword are looked at one by one; ``rare`` maps
    # the start of those that turn out to be statements to the bytes to blank.
    rare = {}
    for i in np.flatnonzero(kind == _RAW).tolist():
        s, e = int(starts[i]), int(ends[i])
        line = buf[s:e]
        body = line.lstrip(b" ")
        if body.startswith(b"\xef\xbb\xbf"):
            body = body[3:].lstrip(b" ")
        token = body.split(b" ", 1)[0]
        if token in _KEYWORDS:
            kind[i] = _KEYWORDS[token]
            rare[s] = len(line) - len(body) + len(token)
    return starts, ends, kind, rare


def _verbatim(data, start, end, has_cr):
    """Lines data[start:end] with their newline, '\r\n' made '\n'; a view (no copy) where possible."""
    if end < len(data) and not has_cr:
        return memoryview(data)[start:end + 1]
    return data[start:end].replace(b"\r\n", b"\n").rstrip(b"\r") + b"\n"


def read_obj(path) -> ObjFile:
    """Read a Wavefront OBJ file.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    ObjFile

    Raises
    ------
    OSError
        When the file cannot be read.
    ObjError
        Naming the file and line: a non-numeric or missing coordinate, a face
        with fewer than 3 corners or mixed corner forms, an index 0 or out of
        range, or a file without any ``v`` line.

    Notes
    -----
    Accepted: ``v x y z [w]``, ``v x y z r g b [a]``, ``vt u [v [w]]``,
    ``vn x y z``, ``f`` corners ``v``, ``v/vt``, ``v//vn`` or ``v/vt/vn``
    (one form per face), negative (relative) indices, ``\\``-continued lines,
    blank lines, ``\\r\\n`` endings, tabs; any other statement is kept verbatim.
    """
    path = os.fspath(path)
    data = Path(path).read_bytes()
    # Length-preserving normalisation, so offsets in buf are offsets in data.
    buf = data
    if b"\\" in buf:
        buf = buf.replace(b"\\\r\n", b"   ").replace(b"\\\n", b"  ")
    has_cr = b"\r" in buf
    if has_cr:
        buf = buf.replace(b"\r", b" ")
    if b"\t" in buf:
        buf = buf.replace(b"\t", b" ")
    starts, ends, kind, rare = _classify(buf)
    if len(starts) == 0:
        raise ObjError(f"{path}, line 1: the file is empty, it has no 'v' statement.")

    work = np.frombuffer(buf, dtype=np.uint8)

    # Runs of consecutive lines of one kind.
    change = np.flatnonzero(np.diff(kind)) + 1
    run_lo = np.concatenate([[0], change]).tolist()
    run_hi = np.concatenate([change, [len(kind)]]).tolist()

    blocks = {_V: [], _VT: [], _VN: [], _F: []}
    counts = {_V: 0, _VT: 0, _VN: 0}
    layout, raw_lines = [], []
    face_runs = []  # (corners one-based, corners per face, counts before, line index of each face)
    for lo, hi in zip(run_lo, run_hi):
        k = int(kind[lo])
        st, en = starts[lo:hi], ends[lo:hi]
        if k == _RAW:
            for s, e in zip(st.tolist(), en.tolist()):
                raw_lines.append(data[s:e].replace(b"\r\n", b"\n").rstrip(b"\r"))
            continue
        if raw_lines:
            layout.append((_RAW, b"\n".join(raw_lines) + b"\n"))
            raw_lines = []
        if k == _F:
            corners, per_face = _parse_faces(path, data, work, st, en, rare)
            face_runs.append((corners, per_face, dict(counts), lo))
            layout.append((_F, len(face_runs) - 1))
            continue
        values = _parse_numbers(path, data, work, k, st, en, rare)
        blocks[k].append(values)
        text = None
        if k in (_VT, _VN):
            text = _verbatim(data, int(st[0]), int(en[-1]), has_cr)
        layout.append((k, counts[k], counts[k] + len(values), text))
        counts[k] += len(values)
    if raw_lines:
        layout.append((_RAW, b"\n".join(raw_lines) + b"\n"))

    if counts[_V] == 0:
        last = max(len(starts), 1)
        raise ObjError(f"{path}, line {last}: the file ends without any 'v' statement.")

    v_all = np.concatenate([b[:, :3] for b in blocks[_V]]) if len(blocks[_V]) > 1 else blocks[_V][0][:, :3]
    e_max = max(v.shape[1] for v in blocks[_V]) - 3
    v_extra = None
    if e_max > 0:
        v_extra = np.full((counts[_V], e_max), np.nan)
        row = 0
        for v in blocks[_V]:
            v_extra[row:row + len(v), : v.shape[1] - 3] = v[:, 3:]
            row += len(v)
    vt_k = max([b.shape[1] for b in blocks[_VT]], default=2)
    texcoords = np.zeros((counts[_VT], vt_k))
    row = 0
    for b in blocks[_VT]:
        texcoords[row:row + len(b), : b.shape[1]] = np.nan_to_num(b, nan=0.0)
        row += len(b)
    normals = np.concatenate(blocks[_VN]) if blocks[_VN] else np.zeros((0, 3))

    all_corners, all_per_face, layout_faces = [], [], []
    n_faces = 0
    for corners, per_face, before, line_lo in face_runs:
        line_of = _LineOfCorner(starts, line_lo, per_face)
        for col, key, what in ((0, _V, "vertex"), (1, _VT, "texture coordinate"), (2, _VN, "normal")):
            _resolve(path, data, corners[:, col], before[key], counts[key], what, line_of)
        all_corners.append(corners)
        all_per_face.append(per_face)
        layout_faces.append((n_faces, n_faces + len(per_face)))
        n_faces += len(per_face)
    layout = [(_F, *layout_faces[item[1]]) if item[0] == _F else item for item in layout]
    corners = np.concatenate(all_corners) if all_corners else np.zeros((0, 3), np.int64)
    per_face = np.concatenate(all_per_face) if all_per_face else np.zeros(0, np.int64)
    face_offsets = np.concatenate([[0], np.cumsum(per_face)]).astype(np.int64)
    return ObjFile(vertices=np.ascontiguousarray(v_all[:, :3]), texcoords=texcoords, normals=normals,
                   face_offsets=face_offsets, corners=corners, _v_extra=v_extra, _layout=layout, _path=path)


def _fan_triangulate(offsets: np.ndarray, connectivity: np.ndarray):
    """Triangles ``(c0, cj, cj+1)`` of each polygon, from its first corner (perlin_warp/polygons.py then)."""
    offsets = np.asarray(offsets, dtype=np.int64)
    connectivity = np.asarray(connectivity)
    sizes = np.diff(offsets)
    fans = np.maximum(sizes - 2, 0)
    face = np.repeat(np.arange(len(sizes), dtype=np.int64), fans)
    first = np.repeat(offsets[:-1], fans)
    j = np.arange(int(fans.sum()), dtype=np.int64) - np.repeat(np.cumsum(fans) - fans, fans) + 1
    triangles = np.stack([connectivity[first], connectivity[first + j], connectivity[first + j + 1]], axis=1)
    return triangles.astype(np.int32), face
