"""OFF (and COFF) files written by the OBJ writer's number kernels instead of Python's ``%`` formatting.

Python formatted every number of an OFF output (``%r`` per float, ``%d`` per
index): 2.5 s of a 5.7 s command on a mesh of 655k vertices and 1.3M
triangles. The rows are now measured and written in Warp CPU kernels
(:func:`perlin_warp._obj_write_kernels.measure_number_rows` and the others
there), by blocks of rows, each float as the shortest decimal that reads
back as the same float64 (Ryu, :mod:`perlin_warp._obj_numbers`), in
``repr``'s layout except that integral values have no ``.0`` (``1``, not
``1.0``; ``-0`` for negative zero).
"""

from __future__ import annotations

import numpy as np

_BLOCK = 1 << 20  # rows per kernel launch: its text stays far under Warp's 2 GiB


def off_bytes(vertices, faces, colours: np.ndarray | None = None, polygons=None,
              face_colours: np.ndarray | None = None) -> bytes:
    """An OFF file of ``vertices`` (n, 3) float and triangles ``faces`` (m, 3) int, laid out as trimesh does.

    Every coordinate is written as the shortest decimal that reads back as
    the same float64, so the file holds exactly the values given (float32
    values, widened, read back exactly too). ``colours`` (n, 3|4): a COFF
    instead, ``x y z r g b a`` on each vertex row; integers as 0..255,
    floats (0..1) as their shortest decimals; opaque where they have no
    alpha. ``polygons``: face rows to write instead of ``faces`` (a file's
    own polygons, which ``faces`` triangulate): an (m', k) int array or a
    sequence of index sequences. ``face_colours`` (one row per face row
    written, uint8 RGBA): written after each row's indices, as integers
    0..255 (RGB where all are opaque).
    """
    vertices = np.ascontiguousarray(vertices, dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    keyword, floats, whole = "OFF", vertices, np.zeros((len(vertices), 0), dtype=np.int64)
    if colours is not None:
        colours = np.asarray(colours)
        integers = colours.dtype.kind in "iu"
        if colours.shape[1] == 3:
            colours = np.column_stack([colours, np.full(len(colours), 255 if integers else 1.0, dtype=colours.dtype)])
        keyword = "COFF"
        if integers:
            whole = np.ascontiguousarray(colours, dtype=np.int64)
        else:
            floats = np.ascontiguousarray(np.column_stack([vertices, colours.astype(np.float64)]))
    row_start, items = _index_rows(faces, polygons)
    face_whole = np.zeros((len(row_start) - 1, 0), dtype=np.int64)
    if face_colours is not None:
        face_whole = np.asarray(face_colours, dtype=np.int64)
        if face_whole.shape[1] == 4 and (face_whole[:, 3] == 255).all():
            face_whole = face_whole[:, :3]  # (opaque: as most files write them)
        face_whole = np.ascontiguousarray(face_whole)
    header = f"{keyword}\n{len(vertices)} {len(row_start) - 1} 0\n".encode("ascii")
    return b"".join([header, *_number_rows(floats, whole), *_face_rows(row_start, items, face_whole)])


def _index_rows(faces: np.ndarray, polygons) -> tuple[np.ndarray, np.ndarray]:
    """``(row_start (m + 1,) int64, items int64)``: the face rows' indices, back to back."""
    if polygons is None:
        return np.arange(len(faces) + 1, dtype=np.int64) * 3, faces.reshape(-1)
    if isinstance(polygons, np.ndarray) and polygons.ndim == 2:
        k = polygons.shape[1]
        return np.arange(len(polygons) + 1, dtype=np.int64) * k, np.ascontiguousarray(polygons, dtype=np.int64).reshape(-1)
    lengths = np.fromiter((len(p) for p in polygons), dtype=np.int64, count=len(polygons))
    row_start = np.zeros(len(polygons) + 1, dtype=np.int64)
    np.cumsum(lengths, out=row_start[1:])
    items = np.concatenate([np.asarray(p, dtype=np.int64).reshape(-1) for p in polygons]) if len(polygons) else \
        np.zeros(0, dtype=np.int64)
    return row_start, items


def _number_rows(floats: np.ndarray, whole: np.ndarray) -> list[bytes]:
    """The text of rows of ``floats`` (n, w) float64 then ``whole`` (n, c) int64, by blocks."""
    import warp as wp

    from .. import _obj_write_kernels as K
    from ..obj_write import _tables

    device = _cpu()
    tables = _tables(wp, device)
    parts = []
    for lo in range(0, len(floats), _BLOCK):
        hi = min(len(floats), lo + _BLOCK)
        bits = wp.array(np.ascontiguousarray(floats[lo:hi]).view(np.uint64), dtype=wp.uint64, device=device)
        ints = wp.array(np.ascontiguousarray(whole[lo:hi]), dtype=wp.int64, device=device)
        digits = wp.empty(bits.shape, dtype=wp.uint64, device=device)
        meta = wp.empty(bits.shape, dtype=wp.int32, device=device)
        parts.append(_text(hi - lo, K.measure_number_rows, [bits, ints, *tables], [digits, meta],
                           K.emit_number_rows, [digits, meta, ints], device))
    return parts


def _face_rows(row_start: np.ndarray, items: np.ndarray, whole: np.ndarray) -> list[bytes]:
    """The text of face rows ``k i0 ... [c ...]``, by blocks."""
    import warp as wp

    from .. import _obj_write_kernels as K

    device = _cpu()
    parts = []
    rows = len(row_start) - 1
    for lo in range(0, rows, _BLOCK):
        hi = min(rows, lo + _BLOCK)
        a, b = int(row_start[lo]), int(row_start[hi])
        starts = wp.array(row_start[lo:hi + 1] - a, dtype=wp.int64, device=device)
        block_items = wp.array(np.ascontiguousarray(items[a:b]), dtype=wp.int64, device=device)
        ints = wp.array(np.ascontiguousarray(whole[lo:hi]), dtype=wp.int64, device=device)
        parts.append(_text(hi - lo, K.measure_index_rows, [starts, block_items, ints], [],
                           K.emit_index_rows, [starts, block_items, ints], device))
    return parts


def _cpu():
    import warp as wp

    from .._launch import init_quietly

    init_quietly()
    return wp.get_device("cpu")


def _text(n: int, measure, measure_inputs: list, kept: list, emit, emit_inputs: list, device) -> bytes:
    """``n`` rows' text: ``measure`` gives each row's length (and fills ``kept``), ``emit`` writes it at its offset."""
    import warp as wp

    from .._launch import ROW_OFFSET, launch_rows

    lengths = wp.empty(n, dtype=wp.int64, device=device)
    launch_rows(measure, n, [*measure_inputs, ROW_OFFSET], [*kept, lengths], device, min_rows=4096)
    offsets, out = _placed(lengths.numpy())
    launch_rows(emit, n, [wp.array(offsets, dtype=wp.int64, device=device), *emit_inputs, ROW_OFFSET],
                [wp.array(out, dtype=wp.uint8, copy=False, device=device)], device, min_rows=4096)
    return out.tobytes()


def _placed(lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each row's offset in a block's text, and the (uninitialised) text: every byte of it is written."""
    offsets = np.zeros(len(lengths), dtype=np.int64)
    np.cumsum(lengths[:-1], out=offsets[1:])
    return offsets, np.empty(int(lengths.sum()), dtype=np.uint8)
