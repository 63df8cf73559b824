"""Writing OBJ files back: :func:`write_obj`.

How it works
------------
The layout's runs become *units*: a generated ``v`` / ``vn`` / ``vt`` / ``f``
line, or a piece of up to 256 KiB of the input copied byte for byte. Units go
in batches (about 65536 lines' worth) through two Warp CPU kernels
(:mod:`perlin_warp._obj_write_kernels`), split across the cores by
:func:`perlin_warp._launch.launch_rows`: the first finds the shortest
round-trip decimals of the float lines (see :mod:`perlin_warp._obj_numbers`)
and measures every unit, the second writes each unit's text at its offset (a
prefix sum on the host) into one buffer, which goes to the file. No Python
runs per line or value; batches keep the memory small (one batch buffer,
never the whole file), and the input's pages a batch copied are released.
"""

from __future__ import annotations

import os
import secrets
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from .file_targets import checked_target
from .obj_file import ELEMENT, F, MTLLIB, RAW, V, V_GEN, VN, VT, VT_GEN, Layout, ObjFile
from .obj_read import _release

__all__ = ["write_obj"]

_COPY_PIECE = 1 << 18  # bytes of input per copy unit
_BATCH = 1 << 16  # weight of a batch (a line weighs 1, a copy unit its bytes / 64); also its most units
_TABLES = {}


def _check_rows(name, array, n):
    """``array`` as (n, 3) float32 (kept: written at float32 precision) or float64, all finite."""
    array = np.asarray(array)
    if array.dtype != np.float32:
        array = np.asarray(array, dtype=np.float64)
    if array.shape != (n, 3):
        raise ValueError(f"{name} must have shape ({n}, 3), got {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name} contains NaN or infinite values")
    return np.ascontiguousarray(array)


def _check_structure(obj: ObjFile) -> None:
    """ValueError unless every index the kernels will follow stays inside its array (no out-of-bounds access)."""
    offsets = np.asarray(obj.face_offsets)
    cv, cvt, cvn = obj._columns()
    ends_right = offsets.ndim == 1 and len(offsets) >= 1 and offsets[0] == 0 and offsets[-1] == len(cv)
    # (a comparison, not np.diff: a bool temporary instead of an int64 copy of the offsets)
    if not ends_right or (offsets[1:] < offsets[:-1]).any():
        raise ValueError("face_offsets must rise from 0 to the number of corners")
    for name, column in (("vt", cvt), ("vn", cvn)):
        if column is not None and len(column) != len(cv):
            raise ValueError(f"the {name} column of corners has {len(column)} rows for {len(cv)} corners")
    if len(cv) and (int(cv.min()) < 0):
        raise ValueError("every face corner needs a vertex index")
    if obj._v_extra is not None and obj._v_extra.shape[0] != obj.n_vertices:
        raise ValueError("the extra v numbers do not match the vertices")
    layout = obj._layout
    sizes = {V: obj.n_vertices, V_GEN: obj.n_vertices, VT_GEN: len(obj.texcoords), F: len(offsets) - 1}
    for kind, size in sizes.items():
        at = layout.kind == kind
        if at.any() and (int(layout.stop[at].max()) > size or int(layout.first[at].min()) < 0):
            raise ValueError(f"the layout refers to elements beyond the arrays (run kind {kind})")
    text_size = 0 if layout.text is None else len(layout.text)
    copied = np.isin(layout.kind, (RAW, ELEMENT, MTLLIB, V, VT, VN))
    if copied.any() and (layout.text is None or int(layout.hi[copied].max()) > text_size):
        raise ValueError("the layout copies text the ObjFile does not hold")


def write_obj(path, obj: ObjFile, vertices: np.ndarray | None, normals: np.ndarray | None = None, *,
              header: str | None = None, corner_normals: np.ndarray | None = None,
              folder: str | None = None) -> None:
    """Write ``obj`` back with new vertex positions and, optionally, new normals.

    Parameters
    ----------
    path : str or os.PathLike
        Destination; replaced atomically (written to a temporary file in the
        same directory, then ``os.replace``). On any error the temporary file
        is removed and an existing ``path`` is left untouched. A symbolic
        link is written through: the file it names is replaced.
    obj : ObjFile
        What :func:`perlin_warp.obj.read_obj` (or :func:`triangle_obj`,
        :func:`subdivided_obj`) returned.
    vertices : (n, 3) float or None
        New ``v`` positions, ``n == obj.n_vertices``, in file order; the ``w``
        or colour numbers of each ``v`` line and its trailing comment are
        kept. None: the ``v`` lines are copied as read, byte for byte (for
        bump mapping, where positions do not change).
    normals : (n, 3) float, optional
        When given, the file's ``vn`` lines are dropped and one ``vn`` per
        vertex is written (after each block of ``v`` lines), and every face
        corner's normal index becomes its vertex index (``v/vt/v`` or
        ``v//v``). When None, the ``vn`` lines and indices are kept.
    corner_normals : (c,) int, optional
        Split normals (hard edges): with ``normals`` of shape (k, 3), k >= n,
        the normal (0-based row of ``normals``) of each face corner, in the
        order of ``obj.corners``. Rows below n are written after their ``v``
        blocks as above, the others after the last block.
    header : str, optional
        Written first as ``#`` comment lines (one per line of ``header``).
    folder : str, optional
        The folder the file is meant for, when it is written elsewhere first
        and moved there afterwards (a batch's staging folder): ``mtllib``
        paths are made relative to it. Default: ``path``'s own folder.

    Raises
    ------
    ValueError
        When ``vertices`` / ``normals`` do not have shape (n, 3) or are not
        finite, ``obj`` is inconsistent (faces or runs beyond its arrays), or
        ``path`` exists and is not a regular file (a device, a pipe), or is a
        link to a file of another extension
        (:func:`perlin_warp.file_targets.checked_target`).

    Notes
    -----
    Each float is written as the shortest decimal that reads back as the same
    value at its own precision (float64 arrays as float64, float32 arrays as
    float32: ``0.1f`` is written ``0.1``), like Python's ``repr``. Faces are
    written with absolute indices; generated lines end like the input's lines
    (``\\r\\n`` when its first line does); copied lines are as read. ``mtllib``
    paths are rewritten relative to the output's folder when it is not the
    input's, so the materials (and the textures they name) are still found.
    Same inputs give the same bytes, on any number of cores.
    """
    n = obj.n_vertices
    layout = obj._layout
    copy_v = vertices is None and layout is not None and layout.text is not None
    if layout is None:
        # An ObjFile made from arrays: its v (vt) and f lines.
        runs = [(V_GEN, 0, n)] + ([(VT_GEN, 0, len(obj.texcoords))] if len(obj.texcoords) else [])
        obj._layout = Layout.built(runs + [(F, 0, len(obj.face_offsets) - 1)])
    _check_structure(obj)
    vertices = obj.vertices if vertices is None else vertices
    vertices = _check_rows("vertices", vertices, n)
    if corner_normals is not None:
        if normals is None:
            raise ValueError("corner_normals needs the normals they index")
        normals = np.asarray(normals, dtype=np.float64)
        normals = _check_rows("normals", normals, max(n, len(normals)))
        corner_normals = np.ascontiguousarray(corner_normals, dtype=np.int32).reshape(-1)
        if len(corner_normals) != len(obj._columns()[0]):
            raise ValueError(f"corner_normals has {len(corner_normals)} entries for {len(obj._columns()[0])} corners")
        if len(corner_normals) and (corner_normals.min() < 0 or corner_normals.max() >= len(normals)):
            raise ValueError(f"corner_normals must index the {len(normals)} normals")
    elif normals is not None:
        normals = _check_rows("normals", normals, n)
    # Through a symbolic link, to the file it names; not over a device or pipe (os.replace would swap the
    # node itself for a file: as root, /dev/null would become a plain file).
    path = checked_target(path, "path")
    directory = os.path.dirname(os.path.abspath(path))
    tmp = os.path.join(directory, f".{os.path.basename(path)}.{secrets.token_hex(6)}.tmp")
    fd = open_replacement(tmp, path)
    try:
        with os.fdopen(fd, "wb") as f:
            _write(f, obj, vertices, normals, copy_v, header, directory if folder is None else os.path.abspath(folder),
                   corner_normals)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def open_replacement(tmp: str, path: str) -> int:
    """Create ``tmp`` (exclusively) to be renamed over ``path``; returns its file descriptor.

    It gets the mode a plain ``open(path, "w")`` would leave: an existing
    file's own (a private 0600 output stays private), else 0o666 less the
    umask (``mkstemp`` would force 0o600).
    """
    try:
        existing = os.stat(path)
        mode = existing.st_mode & 0o1777 if os.path.isfile(path) else None  # (new content: no setuid/setgid)
    except OSError:
        mode = None
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
    if mode is not None:
        try:
            os.fchmod(fd, mode)
        except (AttributeError, OSError):  # (no fchmod on Windows; a file system without modes)
            pass
    return fd


def _segments(obj: ObjFile, copy_v: bool, with_normals: bool, aux_lines, extra_normals=None):
    """``(type, a, b)`` arrays of the output in order: byte ranges to copy or element ranges to generate.

    ``extra_normals = (lo, hi)``: normals beyond the vertices' own, written after the last ``v`` block.
    """
    from . import _obj_write_kernels as K

    layout = obj._layout
    kind = layout.kind
    r = len(kind)
    kind_type = np.full(9, -1, np.int32)  # -1: nothing written
    kind_type[[RAW, ELEMENT, MTLLIB, VT]] = K.U_COPY
    kind_type[V] = K.U_COPY if copy_v else K.U_V
    kind_type[V_GEN] = K.U_V
    kind_type[VT_GEN] = K.U_VT
    kind_type[VN] = -1 if with_normals else K.U_COPY
    kind_type[F] = K.U_F
    primary = kind_type[kind]
    is_copy = primary == K.U_COPY
    a = np.where(is_copy, layout.lo, layout.first)
    b = np.where(is_copy, layout.hi, layout.stop)
    for run, (lo, hi) in aux_lines.items():
        primary[run], a[run], b[run] = K.U_AUX, lo, hi
    # After each block of v lines, its vn lines when normals are new.
    secondary = np.full(r, -1, np.int32)
    if with_normals:
        secondary[(kind == V) | (kind == V_GEN)] = K.U_VN
    types = np.stack([primary, secondary], axis=1).reshape(-1)
    starts = np.stack([a, layout.first], axis=1).reshape(-1)
    stops = np.stack([b, layout.stop], axis=1).reshape(-1)
    if extra_normals is not None and extra_normals[1] > extra_normals[0]:
        blocks = np.flatnonzero((kind == V) | (kind == V_GEN))
        at = 2 * int(blocks[-1]) + 2 if len(blocks) else 0
        types = np.insert(types, at, K.U_VN)
        starts = np.insert(starts, at, extra_normals[0])
        stops = np.insert(stops, at, extra_normals[1])
    keep = (types >= 0) & (stops > starts)
    return types[keep], starts[keep], stops[keep]


def _mtllib_rewrites(obj: ObjFile, out_directory: str):
    """``({run: (lo, hi) in aux}, aux bytes)``: ``mtllib`` lines rewritten relative to ``out_directory``.

    Nothing is rewritten when the output goes to the input's folder (or the
    input is not a file).
    """
    layout = obj._layout
    runs = np.flatnonzero(layout.kind == MTLLIB)
    if not len(runs) or not obj._path or layout.text is None:
        return {}, b""
    in_directory = os.path.dirname(os.path.abspath(obj._path))
    if os.path.realpath(in_directory) == os.path.realpath(out_directory):
        return {}, b""
    rewritten, aux = {}, bytearray()
    for run in runs.tolist():
        lo, hi = int(layout.lo[run]), int(layout.hi[run])
        lines = bytes(layout.text[lo:hi]).splitlines(keepends=True)
        start = len(aux)
        for line in lines:
            aux += _relinked(line, in_directory, out_directory)
        rewritten[run] = (start, len(aux))
    return rewritten, bytes(aux)


def _relinked(line: bytes, in_directory: str, out_directory: str) -> bytes:
    """One ``mtllib`` line with its relative file names made relative to ``out_directory``."""
    body = line.rstrip(b"\r\n")
    ending = line[len(body):]
    stripped = body.strip()
    if not stripped.startswith(b"mtllib"):
        return line
    rest = stripped[len(b"mtllib"):].strip()
    comment = b""
    if b"#" in rest:
        rest, comment = rest.split(b"#", 1)
        rest, comment = rest.strip(), b" #" + comment
    if not rest:
        return line
    # One name with blanks in it if that file exists, else blank-separated names.
    names = [rest] if os.path.isfile(os.path.join(in_directory, os.fsdecode(rest))) else rest.split()
    out = []
    for name in names:
        text = os.fsdecode(name)
        if os.path.isabs(text):
            out.append(name)
            continue
        target = os.path.normpath(os.path.join(in_directory, text))
        try:
            relative = os.path.relpath(target, out_directory)
        except ValueError:  # another drive (Windows): only an absolute path reaches it
            relative = target
        out.append(os.fsencode(relative.replace(os.sep, "/")))
    return b"mtllib " + b" ".join(out) + comment + ending


def _tables(wp, device):
    if str(device) not in _TABLES:
        from . import _obj_numbers as num

        inverse, positive = num.ryu_tables()
        _TABLES[str(device)] = [
            wp.array(np.array(inverse, np.uint64), dtype=wp.uint64, device=device),
            wp.array(np.array(positive, np.uint64), dtype=wp.uint64, device=device),
        ]
    return _TABLES[str(device)]


def _bits(wp, array, device):
    """(float64 bits, float32 bits) views of a float array; the other is empty."""
    if array is None:
        array = np.zeros((0, 0))
    array = np.ascontiguousarray(array)
    empty64 = wp.empty((0, 0), dtype=wp.uint64, device=device)
    empty32 = wp.empty((0, 0), dtype=wp.uint32, device=device)
    if array.dtype == np.float32:
        return empty64, wp.array(array.view(np.uint32), dtype=wp.uint32, copy=False, device=device)
    array = np.ascontiguousarray(array, dtype=np.float64)
    return wp.array(array.view(np.uint64), dtype=wp.uint64, copy=False, device=device), empty32


def _write(f, obj: ObjFile, vertices, normals, copy_v: bool, header, out_directory: str,
           corner_normals=None) -> None:
    import warp as wp

    from . import _obj_write_kernels as K
    from ._launch import ROW_OFFSET, init_quietly, launch_rows

    init_quietly()  # (a write may be a process's first call into Warp, from several threads)
    device = wp.get_device("cpu")
    layout = obj._layout
    eol = layout.eol
    if layout.bom:
        f.write(b"\xef\xbb\xbf")
    if header is not None:
        f.write("".join((f"# {line}" if line else "#") + eol.decode() for line in header.split("\n")).encode())

    aux_runs, aux = _mtllib_rewrites(obj, out_directory)
    extra_normals = (obj.n_vertices, len(normals)) if corner_normals is not None else None
    types, starts, stops = _segments(obj, copy_v, normals is not None, aux_runs, extra_normals)
    if not len(types):
        return
    is_copy = (types == K.U_COPY) | (types == K.U_AUX)
    n_units = np.where(is_copy, -(-(stops - starts) // _COPY_PIECE), stops - starts)
    # A copy unit weighs about as much as the lines it holds (some 64 bytes each).
    weight = np.where(is_copy, np.maximum(1, np.minimum(stops - starts, _COPY_PIECE) // 64), 1)
    unit_start = np.zeros(len(types) + 1, np.int64)
    np.cumsum(n_units, out=unit_start[1:])
    # Batch boundaries: every _BATCH of cumulative weight, rounded down to a unit.
    heavy = np.zeros(len(types) + 1, np.int64)
    np.cumsum(n_units * weight, out=heavy[1:])
    targets = np.arange(_BATCH, heavy[-1], _BATCH)
    seg = np.searchsorted(heavy, targets, side="right") - 1
    cuts = unit_start[seg] + (targets - heavy[seg]) // weight[seg]
    cuts = np.unique(np.concatenate([[0], cuts, [unit_start[-1]]]))

    text = layout.text if layout.text is not None else np.zeros(0, np.uint8)
    missing_eol = int(len(text) > 0 and text[-1] != 10)
    aux_wp = wp.array(np.frombuffer(aux, np.uint8) if aux else np.zeros(0, np.uint8), dtype=wp.uint8, device=device)
    v_comments, f_comments, comment_text = _comments(layout, text, copy_v)
    v64, v32 = _bits(wp, vertices, device)
    extra64, _ = _bits(wp, obj._v_extra, device)
    n64, n32 = _bits(wp, normals if normals is not None else np.zeros((0, 3)), device)
    t64, _ = _bits(wp, obj.texcoords, device)
    t32 = wp.empty((0, 0), dtype=wp.uint32, device=device)
    face_offsets = wp.array(np.ascontiguousarray(obj.face_offsets, dtype=np.int64), dtype=wp.int64, copy=False, device=device)
    columns = list(obj._columns())
    if corner_normals is not None:
        columns[2] = corner_normals
    corners = [wp.array(c if c is not None else np.zeros(0, np.int32), dtype=wp.int32, copy=False, device=device)
               for c in columns]
    v_comments = wp.array(v_comments, dtype=wp.int64, device=device)
    f_comments = wp.array(f_comments, dtype=wp.int64, device=device)
    comment_text = wp.array(comment_text, dtype=wp.uint8, device=device)
    vn_from_v = int(normals is not None and corner_normals is None)
    eol_length = len(eol)
    extras = 0 if obj._v_extra is None else obj._v_extra.shape[1]
    width = max(3 + extras, 3, obj.texcoords.shape[1])  # numbers on a line
    tables = _tables(wp, device)
    unit_digits = wp.empty((_BATCH, width), dtype=wp.uint64, device=device)
    unit_meta = wp.empty((_BATCH, width), dtype=wp.int32, device=device)
    unit_numbers = wp.empty(_BATCH, dtype=wp.int32, device=device)
    unit_length = np.empty(_BATCH, np.int64)
    unit_length_wp = wp.array(unit_length, dtype=wp.int64, copy=False, device=device)
    # Two buffers: the file gets batch k from a writer thread while batch k + 1 is formatted (the
    # write releases the GIL, as the kernels do).
    buffers = [np.empty(0, np.uint8), np.empty(0, np.uint8)]
    pending = [None, None]
    turn = [0]
    writer = ThreadPoolExecutor(max_workers=1, thread_name_prefix="perlin_warp_obj_write")
    unit_end = unit_start[1:]
    # The segments, and each batch's units (type, range) found from them by locate_units.
    types_wp = wp.array(types.astype(np.int32), dtype=wp.int32, device=device)
    starts_wp = wp.array(starts.astype(np.int64), dtype=wp.int64, device=device)
    stops_wp = wp.array(stops.astype(np.int64), dtype=wp.int64, device=device)
    unit_start_wp = wp.array(unit_start, dtype=wp.int64, copy=False, device=device)
    t_wp = wp.empty(_BATCH, dtype=wp.int32, device=device)
    a_wp = wp.empty(_BATCH, dtype=wp.int64, device=device)
    b_wp = wp.empty(_BATCH, dtype=wp.int64, device=device)
    offsets = np.zeros(_BATCH + 1, np.int64)
    offsets_wp = wp.array(offsets[:-1], dtype=wp.int64, copy=False, device=device)

    def batch(u0: int, u1: int) -> None:
        s0 = int(np.searchsorted(unit_end, u0, side="right"))
        s1 = int(np.searchsorted(unit_start[:-1], u1, side="left"))
        # Warp indexes with 32-bit ints: each batch sees the window of the input it copies from, the
        # bytes from its first copied unit's start to its last one's end (from the segments: few).
        in_batch = np.arange(s0, s1)
        copied = in_batch[types[in_batch] == K.U_COPY]
        w_lo = w_hi = 0
        if len(copied):
            first_piece = np.maximum(u0, unit_start[copied]) - unit_start[copied]
            end_piece = np.minimum(u1, unit_end[copied]) - unit_start[copied]
            w_lo = int((starts[copied] + first_piece * _COPY_PIECE).min())
            w_hi = int(np.minimum(starts[copied] + end_piece * _COPY_PIECE, stops[copied]).max())
        if (w_hi - w_lo >= 2**31 or u1 - u0 > _BATCH) and u1 - u0 > 1:
            middle = (u0 + u1) // 2
            batch(u0, middle)
            batch(middle, u1)
            return
        window = wp.array(text[w_lo:w_hi], dtype=wp.uint8, copy=False, device=device)
        text_end = wp.int64(len(text) - w_lo)
        m = u1 - u0
        launch_rows(
            K.locate_units, m,
            [types_wp, starts_wp, stops_wp, unit_start_wp, s0, s1 - 1, wp.int64(u0), wp.int64(_COPY_PIECE),
             wp.int64(w_lo), ROW_OFFSET],
            [t_wp, a_wp, b_wp], device, min_rows=8192)
        # Whole arrays and ROW_OFFSET, not Rows: ~14 array views per chunk and batch cost ~35 ms a 655k-vertex file.
        launch_rows(
            K.measure_units, m,
            [t_wp, a_wp, b_wp, window, text_end, missing_eol, wp.int64(eol_length),
             v64, v32, extra64, n64, n32, t64, t32, face_offsets, *corners, vn_from_v, v_comments, f_comments, *tables,
             ROW_OFFSET],
            [unit_digits, unit_meta, unit_numbers, unit_length_wp], device, min_rows=1024, chunks_per_thread=4)
        np.cumsum(unit_length[:m], out=offsets[1:m + 1])
        total = int(offsets[m])
        k = turn[0]
        if pending[k] is not None:  # this buffer's previous batch must be on its way to the file first
            pending[k].result()
            pending[k] = None
        if total > len(buffers[k]):
            buffers[k] = np.empty(max(total, 2 * len(buffers[k])), np.uint8)
        out_wp = wp.array(buffers[k], dtype=wp.uint8, copy=False, device=device)
        launch_rows(
            K.emit_units, m,
            [t_wp, a_wp, b_wp, offsets_wp, window,
             text_end, aux_wp, comment_text, missing_eol, wp.int64(eol_length), unit_digits,
             unit_meta, unit_numbers, face_offsets, *corners, vn_from_v, v_comments, f_comments, ROW_OFFSET],
            [out_wp], device, min_rows=1024, chunks_per_thread=4)
        pending[k] = writer.submit(f.write, memoryview(buffers[k])[:total])
        turn[0] = 1 - k
        _release(layout.holder, w_lo, w_hi)  # the input's pages just copied (they stay in the file cache)

    try:
        for u0, u1 in zip(cuts[:-1].tolist(), cuts[1:].tolist()):
            batch(u0, u1)
        for future in pending:  # the last batches reach the file (and their errors, if any, are raised)
            if future is not None:
                future.result()
    finally:
        writer.shutdown(wait=True)  # never leave a write running on a file about to be closed


def _comments(layout, text, copy_v: bool):
    """The trailing comments as ``(v (m, 3), f (k, 3), their bytes)``, positions into those bytes.

    Only the comment bytes are gathered, so that the kernels need no window
    of the input for them. The ``v`` comments are not needed when the ``v``
    lines are copied. A comment that ends the file with ``\\`` gets a blank
    after it, so that the line end written after it does not continue it.
    """
    v = np.zeros((0, 3), np.int64) if copy_v else np.ascontiguousarray(layout.v_comments, dtype=np.int64)
    f = np.ascontiguousarray(layout.f_comments, dtype=np.int64)
    both = np.concatenate([v, f])
    lengths = both[:, 2] - both[:, 1]
    last = text[np.maximum(both[:, 2] - 1, 0)] if len(both) else np.zeros(0, np.uint8)
    padded = lengths + (last == 92)
    start = np.zeros(len(both) + 1, np.int64)
    np.cumsum(padded, out=start[1:])
    gathered = np.full(int(start[-1]), 32, np.uint8)
    if int(lengths.sum()):
        # byte j of all comments, unpadded: from text[source[j]] to gathered[at[j]] (the blanks stay)
        unpadded = np.concatenate([[0], np.cumsum(lengths)[:-1]])
        j = np.arange(int(lengths.sum()))
        source = np.repeat(both[:, 1] - unpadded, lengths) + j
        at = np.repeat(start[:-1] - unpadded, lengths) + j
        gathered[at] = text[source]
    moved = np.stack([both[:, 0], start[:-1], start[1:]], axis=1) if len(both) else both
    return np.ascontiguousarray(moved[: len(v)]), np.ascontiguousarray(moved[len(v):]), gathered
