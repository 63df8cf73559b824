"""Reading Wavefront OBJ files: :func:`read_obj`.

How it works
------------
The file is memory-mapped (no copy) and cut on the host into pieces of about
64 KiB that end at line ends. Warp CPU kernels (:mod:`perlin_warp._obj_kernels`)
read the pieces in parallel, one thread per piece, in two passes: the first
counts what each piece holds, so that every output array is allocated once at
its exact size and each piece knows its first row; the second parses numbers
and indices straight into those rows. Launches are split across the cores by
:func:`perlin_warp._launch.launch_rows`; no Python runs per line or value.
Numbers are converted exactly (see :mod:`perlin_warp._obj_numbers`); the rare
tokens the kernels leave to the host (``nan``, ``inf``, exact halfway cases,
subnormals, overflow) are parsed by Python's ``float``.

Memory: the outputs, plus the file's pages while a group of pieces is being
read (the pages of each 32 MiB group are released from this process once it is
done; they stay in the operating system's file cache for the writer). Limits:
a line shorter than 2 GiB and fewer than 2**31 elements of each kind (Warp
indexes with 32-bit integers); the file itself may be larger.
"""

from __future__ import annotations

import mmap
import os

import numpy as np

from .obj_file import F, V, VN, VT, Layout, ObjError, ObjFile

__all__ = ["read_obj"]

_PIECE = 1 << 16  # bytes per piece (one kernel thread)
_GROUP = 1 << 25  # bytes per launch group; its pages are released after each pass over it
_BOM = b"\xef\xbb\xbf"
_NAMES = {V: "v", VT: "vt", VN: "vn", F: "f"}
_COUNT_RANGE = {V: (3, 7), VT: (1, 3), VN: (3, 3)}
_WHAT = ("vertex", "texture coordinate", "normal")
_TABLES = {}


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
        with fewer than 3 corners, malformed corners or mixed corner forms, an
        index 0 or out of range, a file without any ``v`` line, or one whose
        lines end in a carriage return alone.

    Notes
    -----
    Accepted: ``v x y z [w]``, ``v x y z r g b [a]``, ``vt u [v [w]]``,
    ``vn x y z``, ``f`` corners ``v``, ``v/vt``, ``v//vn`` or ``v/vt/vn``
    (one form per face), negative (relative) indices, absolute indices that
    refer forward, ``\\``-continued lines, blank lines, ``\\r\\n`` endings,
    tabs, a byte-order mark, blanks before keywords, and trailing comments
    (``v 1 2 3 # note``: the comment is not data). Any other statement is
    kept verbatim. Numbers are read exactly (the nearest float64, as Python's
    ``float``); ``nan`` and ``inf`` are accepted here and left to the caller
    to refuse.
    """
    path = os.fspath(path)
    text, holder, finder = _open(path)
    size = len(text)
    if size == 0:
        raise ObjError(f"{path}, line 1: the file is empty, it has no 'v' statement.")
    bom = size >= 3 and bytes(text[:3]) == _BOM
    start = 3 if bom else 0
    newline = finder.find(b"\n")
    if newline < 0 and finder.find(b"\r") >= 0:  # (read as one line: "line 1: non-numeric value in a 'v' statement")
        raise ObjError(f"{path}, line 1: its lines end in a carriage return alone (classic Mac OS line ends), "
                       "which OBJ readers do not split: convert them to LF or CR LF line ends.")
    eol = b"\r\n" if newline > 0 and text[newline - 1] == 13 else b"\n"
    bounds = _piece_bounds(finder, text, start, size)
    # Finding the line ends near each piece boundary mapped the whole file (the kernel maps the pages
    # around each one it faults in): let go of them until each group is read.
    _release(holder, 0, size)
    if len(bounds) < 2:
        raise ObjError(f"{path}, line 1: the file is empty, it has no 'v' statement.")

    import warp as wp

    from . import _obj_kernels as K
    from ._launch import Rows, init_quietly, launch_rows

    init_quietly()  # (a read may be a process's first call into Warp, from several threads)
    device = wp.get_device("cpu")
    n_pieces = len(bounds) - 1
    groups = _groups(bounds)

    def group_text(g0, g1):
        # Warp indexes arrays with 32-bit ints: each launch sees its group's bytes, positions relative.
        g_lo, g_hi = int(bounds[g0]), int(bounds[g1])
        return g_lo, wp.array(text[g_lo:g_hi], dtype=wp.uint8, copy=False, device=device)

    def relative(values, g_lo):
        return wp.array(np.ascontiguousarray(values - g_lo), dtype=wp.int64, device=device)

    counts = np.zeros((n_pieces, K.N_COUNTS), np.int64)
    counts_wp = wp.array(counts, dtype=wp.int64, copy=False, device=device)
    for g0, g1 in groups:
        g_lo, text_wp = group_text(g0, g1)
        launch_rows(K.count_pieces, g1 - g0, [text_wp, Rows(relative(bounds[g0:g1], g_lo)),
                                               Rows(relative(bounds[g0 + 1:g1 + 1], g_lo))],
                    [Rows(counts_wp[g0:g1])], device, min_rows=1, chunks_per_thread=4)
        _release(holder, bounds[g0], bounds[g1])
    totals = counts[:, : K.N_BASES].sum(axis=0)
    n_v, n_vt, n_vn, n_f, n_corners, n_runs, n_vcom, n_fcom = (int(x) for x in totals)
    if n_v == 0:
        lines = int(np.count_nonzero(text == 10)) + (1 if text[-1] != 10 else 0)
        raise ObjError(f"{path}, line {max(lines, 1)}: the file ends without any 'v' statement.")
    base = np.zeros((n_pieces, K.N_BASES), np.int64)
    np.cumsum(counts[:-1, : K.N_BASES], axis=0, out=base[1:])

    n_extra = int(np.clip(counts[:, K.C_VMAX].max() - 3, 0, 4))
    n_tex = int(np.clip(counts[:, K.C_VTMAX].max(), 1, 3)) if n_vt else 2
    vertices = np.empty((n_v, 3))
    extras = np.empty((n_v, n_extra)) if n_extra else np.empty((0, 0))
    texcoords = np.empty((n_vt, n_tex))
    normals = np.empty((n_vn, 3))
    # Without any '/' in the faces no corner has a vt or vn: those columns are not even allocated.
    slashed = int(counts[:, K.C_SLASHES].sum()) > 0
    corner_v = np.empty(n_corners, np.int32)
    corner_vt = np.empty(n_corners if slashed else 0, np.int32)
    corner_vn = np.empty(n_corners if slashed else 0, np.int32)
    face_offsets = np.empty(n_f + 1, np.int64)
    face_offsets[0] = 0
    run_kind = np.empty(n_runs, np.int8)
    run_lo = np.empty(n_runs, np.int64)
    run_first = np.empty(n_runs, np.int64)
    v_comments = np.empty((n_vcom, 3), np.int64)
    f_comments = np.empty((n_fcom, 3), np.int64)
    piece_out = np.zeros((n_pieces, K.N_OUT), np.int64)

    def warp_of(array):
        dtype = {np.dtype(np.float64): wp.float64, np.dtype(np.int64): wp.int64, np.dtype(np.int32): wp.int32,
                 np.dtype(np.int8): wp.int8}[array.dtype]
        return wp.array(array, dtype=dtype, copy=False, device=device)

    tables = _tables(wp, device)
    outputs = [warp_of(a) for a in (vertices, extras, texcoords, normals, corner_v, corner_vt, corner_vn,
                                    face_offsets[1:], run_kind, run_lo, run_first, v_comments, f_comments)]
    scalars = [wp.int64(n_v), wp.int64(n_vt), wp.int64(n_vn)]

    def parse(g0, g1, pieces, fallback_base, records, out):
        """parse_pieces over ``pieces`` (indices, all in group g0:g1)."""
        g_lo, text_wp = group_text(g0, g1)
        launch_rows(K.parse_pieces, len(pieces),
                    [text_wp, wp.int64(g_lo), Rows(relative(bounds[pieces], g_lo)),
                     Rows(relative(bounds[pieces + 1], g_lo)), Rows(warp_of(np.ascontiguousarray(base[pieces]))),
                     Rows(warp_of(fallback_base)), *scalars, *tables],
                    [*outputs, records, Rows(out)], device, min_rows=1, chunks_per_thread=4)

    no_records = wp.empty((0, 5), dtype=wp.int64, device=device)
    out_wp = warp_of(piece_out)
    for g0, g1 in groups:
        parse(g0, g1, np.arange(g0, g1), np.zeros(g1 - g0, np.int64), no_records, out_wp[g0:g1])
        _release(holder, bounds[g0], bounds[g1])
    failed = np.flatnonzero(piece_out[:, 0] != K.ERR_NONE)
    if len(failed):
        _raise(path, text, piece_out[failed[0]])

    n_fallback = piece_out[:, K.OUT_FALLBACK]
    if n_fallback.any():
        # Tokens the kernels left to the host: the same pass again on their pieces, recording where
        # they are; then Python's float() on just those tokens.
        records = np.zeros((int(n_fallback.sum()), 5), np.int64)
        records_wp = warp_of(records)
        done = 0
        for g0, g1 in groups:
            pieces = g0 + np.flatnonzero(n_fallback[g0:g1])
            if not len(pieces):
                continue
            fb_base = done + np.concatenate([[0], np.cumsum(n_fallback[pieces])[:-1]])
            parse(g0, g1, pieces, fb_base, records_wp, warp_of(np.zeros((len(pieces), K.N_OUT), np.int64)))
            done += int(n_fallback[pieces].sum())
        values = np.array([float(bytes(text[a:b])) for a, b in records[:, 3:5].tolist()])
        # A 'v' line's values past x y z (colours, w) stand for themselves in the rewrite, where NaN marks
        # a value the line did not have: a written nan or inf there cannot be kept, so it is refused.
        bad = np.flatnonzero((records[:, 0] == K.T_EXTRA) & ~np.isfinite(values))
        if len(bad):
            a, b = (int(x) for x in records[bad[0], 3:5])
            number = int(np.count_nonzero(text[:a] == 10)) + 1
            token = bytes(text[a:b]).decode("utf-8", errors="replace")
            raise ObjError(f"{path}, line {number}: a 'v' value after x y z (a colour or w) is {token!r}, not a "
                           "finite number.")
        for target, array in enumerate((vertices, extras, texcoords, normals)):
            mask = records[:, 0] == target
            array[records[mask, 1], records[mask, 2]] = values[mask]
    del outputs

    # Runs of one kind are cut where pieces meet: merge them.
    if n_runs:
        keep = np.ones(n_runs, bool)
        keep[1:] = run_kind[1:] != run_kind[:-1]
        run_kind, run_lo, run_first = run_kind[keep], run_lo[keep], run_first[keep]
    run_hi = np.append(run_lo[1:], size)
    run_stop = np.zeros(len(run_kind), np.int64)
    for kind, total in ((V, n_v), (VT, n_vt), (VN, n_vn), (F, n_f)):
        at = np.flatnonzero(run_kind == kind)
        run_stop[at] = np.append(run_first[at[1:]], total)
    layout = Layout(kind=run_kind, lo=run_lo, hi=run_hi, first=run_first, stop=run_stop, text=text, eol=eol, bom=bom,
                    v_comments=v_comments, f_comments=f_comments, holder=holder)
    if not n_vt:
        texcoords = np.zeros((0, 2))
    obj = ObjFile(vertices=vertices, texcoords=texcoords, normals=normals, face_offsets=face_offsets,
                  corners=np.zeros((0, 3), np.int32), _v_extra=extras if n_extra else None, _layout=layout, _path=path)
    # A column with no index at all (f v//vn has no vt) is not kept.
    obj._set_columns(corner_v, corner_vt if slashed and (corner_vt >= 0).any() else None,
                     corner_vn if slashed and (corner_vn >= 0).any() else None)
    return obj


def _open(path):
    """``(bytes as a read-only uint8 array, the memory map or None, an object with .find)``.

    The file is memory-mapped when possible, else read.
    """
    with open(path, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        if size > 0:
            try:
                mapped = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
                return np.frombuffer(mapped, dtype=np.uint8), mapped, mapped
            except (OSError, ValueError):  # not mappable (a pipe, some file systems): read it
                pass
        data = f.read()
    return np.frombuffer(data, dtype=np.uint8), None, data


def _release(holder, start: int, stop: int) -> None:
    """Drop the pages of ``[start, stop)`` from this process (they stay in the file cache)."""
    if holder is None or not hasattr(holder, "madvise") or not hasattr(mmap, "MADV_DONTNEED"):
        return
    start -= start % mmap.PAGESIZE
    if stop > start:
        holder.madvise(mmap.MADV_DONTNEED, start, stop - start)


def _piece_bounds(finder, text, start: int, size: int) -> np.ndarray:
    """Piece boundaries: ``start``, then the first line end at least ``_PIECE`` bytes further, ..., ``size``.

    A line end preceded by ``\\`` (a continuation) is not one.
    """
    bounds = [start]
    pos = start + _PIECE
    while pos < size:
        nl = finder.find(b"\n", pos)
        while nl > 0 and (text[nl - 1] == 92 or (text[nl - 1] == 13 and nl > 1 and text[nl - 2] == 92)):
            nl = finder.find(b"\n", nl + 1)
        if nl < 0 or nl + 1 >= size:
            break
        bounds.append(nl + 1)
        pos = nl + 1 + _PIECE
    if size > start:
        bounds.append(size)
    return np.array(bounds, np.int64)


def _groups(bounds: np.ndarray):
    """Consecutive ranges of pieces of about ``_GROUP`` bytes."""
    n = len(bounds) - 1
    cuts = np.searchsorted(bounds, np.arange(bounds[0], bounds[-1], _GROUP), side="left")
    cuts = np.unique(np.concatenate([cuts, [n]]).clip(0, n))
    cuts = cuts[cuts > 0]
    return list(zip([0] + cuts[:-1].tolist(), cuts.tolist()))


def _tables(wp, device):
    """The exact number tables, built once (exact integer arithmetic in Python)."""
    if str(device) not in _TABLES:
        from . import _obj_numbers as num

        _TABLES[str(device)] = [
            wp.array(np.array(num.exact_pow10_table()), dtype=wp.float64, device=device),
            wp.array(np.array(num.pow10_table(), np.uint64), dtype=wp.uint64, device=device),
            wp.array(np.array(num.pow2_table()), dtype=wp.float64, device=device),
        ]
    return _TABLES[str(device)]


def _raise(path, text, record):
    """Raise the ObjError of a piece's error record ``(code, line start, a, b, what, n)``."""
    from . import _obj_kernels as K

    code, line, a, b, what, n = (int(x) for x in record[:6])

    def shown(lo, hi):
        token = bytes(text[lo:min(hi, lo + 40)]).decode("utf-8", errors="replace")
        return token + ("..." if hi - lo > 40 else "")

    if code == K.ERR_NONNUMERIC:
        problem = f"non-numeric value in a '{_NAMES[what]}' statement"
    elif code == K.ERR_COUNT:
        lo, hi = _COUNT_RANGE[what]
        want = f"{lo}" if lo == hi else f"{lo} to {hi}"
        problem = f"'{_NAMES[what]}' has {n} numbers, expected {want}"
    elif code == K.ERR_FEW_CORNERS:
        problem = f"face has {n} corners, a face needs at least 3"
    elif code == K.ERR_MALFORMED:
        problem = f"malformed face corner {shown(a, b)!r}"
    elif code == K.ERR_NONINTEGER:
        problem = f"non-integer index in face corner {shown(a, b)!r}"
    elif code == K.ERR_MIXED:
        problem = "face corners mix v, v/vt, v//vn and v/vt/vn forms"
    elif code == K.ERR_INDEX_ZERO:
        problem = f"{_WHAT[what]} index 0 ({n} defined, indices start at 1)"
    elif code == K.ERR_RANGE:
        problem = f"{_WHAT[what]} index {shown(a, b)} is out of range ({n} defined)"
    elif code == K.ERR_RELATIVE_RANGE:
        problem = f"{_WHAT[what]} index {shown(a, b)} is out of range ({n} defined before this line)"
    else:
        problem = "the reader's two passes disagree (an internal error; please report it)"
    number = int(np.count_nonzero(text[:line] == 10)) + 1
    raise ObjError(f"{path}, line {number}: {problem}.")

