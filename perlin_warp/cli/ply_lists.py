"""Binary PLY files whose lists vary in length from row to row: faces of 3, 4, ... corners, as Blender writes them.

trimesh's binary PLY reader takes every row's list to be as long as the
first row's. A binary file of triangles and quads (Blender's PLY export of
any mesh with both) was refused as invalid ("PLY is unexpected length!"),
and where the lengths happened to add up (rows of 4, 3 and 5 corners) it was
read misaligned: indices made of count bytes, faces that are not the file's.

Here such a file is read itself (and so is a binary file of polygons of one
length, which trimesh fans from their first corners): the header by
trimesh's own parser, then each element whose lists vary is scanned row by
row in a kernel (:func:`perlin_warp._ply_kernels.scan_rows`) and its
properties gathered into arrays (:func:`perlin_warp._ply_kernels.copy_runs`). A list that varies
becomes a :class:`RaggedList`; the faces are triangulated as the API
triangulates polygons (:func:`perlin_warp.polygons.triangulation`: not across
a concave polygon's outside), each triangle knowing its face row; and the
mesh is built from them by trimesh's own translation of PLY elements (its
colours, texture coordinates, normals), so it is the mesh trimesh would
have read had it read the rows right. Files of triangles in lists of one
length are left to trimesh as before.
"""

from __future__ import annotations

import dataclasses
import io
import re
from dataclasses import dataclass

import numpy as np

from .errors import CliError
from .ply_check import rows_word
from .ply_header import HEADER_BYTES, readable_header

# trimesh's spelling of a list property's type: "<u1, ($LIST,)<i4".
_LIST = re.compile(r"^(?P<count>[<>=|]?[a-z]\d+), \(\$LIST,\)(?P<item>[<>=|]?[a-z]\d+)$")
# Warp indexes arrays with 32-bit integers (:mod:`perlin_warp._ply_kernels`).
_MOST_BYTES = 2**31 - 1
_INDEX_NAMES = ("vertex_indices", "vertex_index")


@dataclass(frozen=True)
class RaggedList:
    """A list property whose length varies by row: row ``r`` holds ``items[offsets[r]:offsets[r + 1]]``.

    ``offsets`` (n + 1,) int64 from 0; ``items`` (offsets[-1],) of the
    property's declared type, native byte order. ``len()`` is the row count
    (what trimesh's record of an element's rows answers).
    """

    offsets: np.ndarray
    items: np.ndarray

    def __len__(self) -> int:
        return len(self.offsets) - 1

    @property
    def lengths(self) -> np.ndarray:
        return np.diff(self.offsets)


def ragged_from_rows(rows, item_type) -> RaggedList:
    """A :class:`RaggedList` of ``rows`` (a sequence of 1-D arrays: trimesh's record of an ASCII file's lists)."""
    lengths = np.fromiter((len(r) for r in rows), dtype=np.int64, count=len(rows))
    offsets = np.zeros(len(rows) + 1, dtype=np.int64)
    np.cumsum(lengths, out=offsets[1:])
    items = np.concatenate([np.asarray(r).reshape(-1) for r in rows]) if len(rows) else np.zeros(0)
    return RaggedList(offsets, np.asarray(items).astype(np.dtype(item_type).newbyteorder("="), copy=False))


@dataclass
class _Read:
    elements: dict  # trimesh's record of the file (``_ply_raw``), each element's "data" filled in
    image_name: str | None
    own: bool  # read here: some list varies in length, or faces have more than 3 corners (else trimesh's)


def load_polygons(path: str, resolver):
    """``(mesh, face_row)`` for a binary PLY of polygons or of lists that vary in length by row, else None.

    None: the file is ASCII, or its faces are triangles in lists of one
    length (trimesh reads it as it is). Otherwise ``mesh`` is a
    ``trimesh.Trimesh`` (``process=False``) with ``metadata["_ply_raw"]``
    trimesh's record of the file (a varying list as a :class:`RaggedList`),
    its polygons triangulated as the API does; ``face_row`` (t,) int64 is the
    file's face row of each of its triangles. Raises CliError for a file cut
    short, a negative list length, faces naming vertices the file does not
    have, or bytes after the last element.
    """
    read = _read(path)
    if read is None or not read.own:
        return None
    return _mesh(path, read, resolver)


def _read(path: str) -> _Read | None:
    from trimesh.exchange.ply import _parse_header

    with open(path, "rb") as f:
        readable = readable_header(f.read(HEADER_BYTES))  # (a comment not in UTF-8, which trimesh's parser refuses)
        f.seek(0)
        source = f if readable is None else io.BytesIO(readable)
        try:
            elements, is_ascii, image_name = _parse_header(source)
        except Exception:
            return None  # (trimesh's own reading names what is wrong)
        if is_ascii or not any(_LIST.match(str(t)) for e in elements.values() for t in e["properties"].values()):
            return None
        begin = source.tell()  # (the same offset in the file: one byte for one)
    data = np.memmap(path, dtype=np.uint8, mode="r") if begin < _file_size(path) else np.zeros(0, np.uint8)
    at, varying = begin, False
    for name, element in elements.items():
        try:
            at, element_varies = _read_element(path, data, name, element, at)
        except CliError:
            if varying or name in ("vertex", "face") or "data" not in elements.get("face", {}) or _most_corners(
                    elements.get("face")) > 3:
                raise
            # Another element after faces of triangles: the file is trimesh's, which drops an element whose
            # bytes are missing, and has its own word on the rest.
            return None
        varying |= element_varies
    # (trimesh splits polygons of one length too, from their first corners and in an order of its own)
    if not varying and _most_corners(elements.get("face")) <= 3:
        return _Read(elements, image_name, False)
    if at != len(data):
        raise CliError(f"cannot read {path!r}: {len(data) - at} bytes follow its last element (an invalid PLY file)")
    for element in elements.values():
        if isinstance(element.get("data"), np.ndarray):
            element["data"] = element["data"].copy()  # (not views of the file's map: the file may change)
    return _Read(elements, image_name, True)


def _columns(element: dict) -> dict:
    """An element's properties by name: a list as a :class:`RaggedList`, a number per row as an (n,) array.

    From either record of its rows: a dict of columns (lists that vary), or
    trimesh's structured array (each list a (count, items) pair of one length).
    """
    data = element.get("data")
    if isinstance(data, dict):
        return dict(data)
    out = {}
    for name in data.dtype.names or ():
        column = data[name]
        if column.dtype.names:  # a list of one length
            items = column[column.dtype.names[1]]
            k = items.shape[1] if items.ndim == 2 else 1
            flat = np.ascontiguousarray(items).reshape(-1)
            out[name] = RaggedList(np.arange(len(column) + 1, dtype=np.int64) * k,
                                   flat.astype(flat.dtype.newbyteorder("="), copy=False))
        else:
            out[name] = column.astype(column.dtype.newbyteorder("="), copy=False)
    return out


def _most_corners(face: dict | None) -> int:
    """The most corners of a face of the face element's vertex index lists (0 without)."""
    if face is None or face.get("data") is None or not face.get("length"):
        return 0
    data = face["data"]
    names = data.keys() if isinstance(data, dict) else (data.dtype.names or ())
    name = next((k for k in _INDEX_NAMES if k in names), None)
    if name is None:
        return 0
    if isinstance(data, dict):
        column = data[name]
        return int(column.lengths.max()) if isinstance(column, RaggedList) else 0
    field = data.dtype[name]
    return int(field[1].shape[0]) if field.names and field[1].shape else 0


def _file_size(path: str) -> int:
    import os

    return os.path.getsize(path)


def _read_element(path: str, data: np.ndarray, name: str, element: dict, at: int) -> tuple[int, bool]:
    """Fill ``element["data"]`` from ``data[at:]``; returns where it ends and whether a list in it varies."""
    rows = int(element.get("length", 0) or 0)  # (0 or more: :func:`perlin_warp.cli.ply_check.header_problem`)
    spelled = [(str(k), str(t)) for k, t in element["properties"].items()]
    lists = [_LIST.match(t) for _, t in spelled]
    fixed = _first_row_layout(data, spelled, lists, at) if rows else [(k, t.replace("$LIST", "0")) for k, t in spelled]
    if fixed is not None:
        dtype = np.dtype(fixed)
        end = at + rows * dtype.itemsize
        if end <= len(data):
            # Every row read with the first row's list lengths has those lengths: then they are the rows
            # (by induction from the first), laid out as trimesh lays out a binary element.
            rows_read = np.frombuffer(data, dtype=dtype, count=rows, offset=at) if rows else np.zeros(0, dtype)
            if all(m is None or bool((rows_read[k]["f0"] == rows_read[k]["f1"].shape[-1]).all())
                   for (k, _), m in zip(spelled, lists)):
                element["data"] = rows_read  # (a view of the file's map: copied if the file is read here)
                return end, False
        elif not any(lists):
            raise _ends_inside(path, name, rows)
    # Every row holds at least its numbers and its lists' counts: a header declaring more rows than the
    # bytes left could hold is refused before anything the size of its rows is made.
    least = sum(np.dtype(m["count"]).itemsize if m else np.dtype(t).itemsize for (_, t), m in zip(spelled, lists))
    if rows * least > len(data) - at:
        raise _ends_inside(path, name, rows)
    positions, counts, end = _scan(path, data, name, rows, spelled, lists, at)
    columns = {}
    for p, (key, spelled_type) in enumerate(spelled):
        if lists[p] is None:
            item = np.dtype(spelled_type)
            columns[key] = _gather(data, positions[:, p], np.full(rows, item.itemsize, np.int64), item)
        else:
            count_type, item = np.dtype(lists[p]["count"]), np.dtype(lists[p]["item"])
            offsets = np.zeros(rows + 1, dtype=np.int64)
            np.cumsum(counts[:, p], out=offsets[1:])
            items = _gather(data, positions[:, p] + count_type.itemsize, counts[:, p] * item.itemsize, item)
            columns[key] = RaggedList(offsets, items)
    element["data"] = columns
    return end, True


def _first_row_layout(data: np.ndarray, spelled: list, lists: list, at: int) -> list | None:
    """The element's numpy fields with each list as long as in its first row (None: that row is cut short)."""
    fields = []
    for (key, spelled_type), m in zip(spelled, lists):
        if m is None:
            fields.append((key, spelled_type))
            at += np.dtype(spelled_type).itemsize
            continue
        count_type, item = np.dtype(m["count"]), np.dtype(m["item"])
        if at + count_type.itemsize > len(data):
            return None
        n = int(np.frombuffer(data, dtype=count_type, count=1, offset=at)[0])
        if n < 0 or at + count_type.itemsize + n * item.itemsize > len(data):
            return None  # (the scan names the row: one past the file's end, or a negative count)
        fields.append((key, [("f0", count_type), ("f1", item, (n,))]))
        at += count_type.itemsize + n * item.itemsize
    return fields


def _ends_inside(path: str, name: str, rows: int) -> CliError:
    return CliError(f"cannot read {path!r}: its header declares {rows} {rows_word(name)} but the file ends inside "
                    "them (a truncated or invalid PLY file)")


def _scan(path, data, name, rows, spelled, lists, at):
    """Per row and property: where it starts, and its length (kernel :func:`~perlin_warp._ply_kernels.scan_rows`)."""
    import warp as wp

    from .. import _ply_kernels as K
    from .._launch import init_quietly, launch

    if len(data) > _MOST_BYTES:
        raise CliError(f"cannot read {path!r}: a binary PLY of over 2 GiB whose lists vary in length is not "
                       "supported (write it as ASCII PLY, or as OBJ)")
    init_quietly()
    device = wp.get_device("cpu")
    n_props = len(spelled)
    item_size = np.array([np.dtype(m["item"] if m else t).itemsize for (_, t), m in zip(spelled, lists)], np.int32)
    count_types = [np.dtype(m["count"]) if m else None for m in lists]
    count_size = np.array([c.itemsize if c is not None else 0 for c in count_types], np.int32)
    count_signed = np.array([int(c is not None and c.kind == "i") for c in count_types], np.int32)
    big_endian = int(spelled[0][1].startswith(">"))  # (trimesh's parser prefixes every type with the file's order)
    positions = wp.empty((rows, n_props), dtype=wp.int64, device=device)
    counts = wp.empty((rows, n_props), dtype=wp.int64, device=device)
    end = wp.zeros(1, dtype=wp.int64, device=device)
    status = wp.zeros(2, dtype=wp.int64, device=device)
    if rows:
        launch(K.scan_rows, 1,
               [wp.array(data, dtype=wp.uint8, copy=False, device=device), wp.int64(at), wp.int64(rows),
                wp.array(item_size, dtype=wp.int32, device=device), wp.array(count_size, dtype=wp.int32, device=device),
                wp.array(count_signed, dtype=wp.int32, device=device), big_endian],
               [positions, counts, end, status], device)
    code, row = (int(v) for v in status.numpy())
    if code == int(K.SCAN_NEGATIVE_COUNT):
        raise CliError(f"cannot read {path!r}: row {row} of its '{name}' element has a negative list length "
                       "(an invalid PLY file)")
    if code == int(K.SCAN_PAST_END):
        raise CliError(f"cannot read {path!r}: its header declares {rows} {rows_word(name)} but the file ends in "
                       f"row {row} (a truncated or invalid PLY file)")
    return positions.numpy(), counts.numpy(), int(end.numpy()[0]) if rows else at


def _gather(data: np.ndarray, starts: np.ndarray, lengths: np.ndarray, dtype: np.dtype) -> np.ndarray:
    """The bytes ``data[starts[r] : + lengths[r]]`` of every row back to back, as ``dtype`` in native byte order."""
    targets = np.zeros(len(lengths) + 1, dtype=np.int64)
    np.cumsum(lengths, out=targets[1:])
    out = np.empty(int(targets[-1]), dtype=np.uint8)
    _copy_runs(data, starts, targets[:-1], lengths, out)
    return out.view(dtype).astype(dtype.newbyteorder("="), copy=False)


def _copy_runs(source: np.ndarray, source_starts, target_starts, lengths, target: np.ndarray) -> None:
    """``target[target_starts[r] : + lengths[r]] = source[source_starts[r] : + lengths[r]]`` for every row, in parallel."""
    import warp as wp

    from .. import _ply_kernels as K
    from .._launch import Rows, init_quietly, launch_rows

    if len(source) > _MOST_BYTES or len(target) > _MOST_BYTES:
        raise CliError("a PLY element whose lists vary in length is read and written only under 2 GiB")
    init_quietly()
    device = wp.get_device("cpu")

    def rows(values):
        return Rows(wp.array(np.ascontiguousarray(values, dtype=np.int64), dtype=wp.int64, device=device))

    launch_rows(K.copy_runs, len(lengths),
                [wp.array(source, dtype=wp.uint8, copy=False, device=device), rows(source_starts), rows(target_starts),
                 rows(lengths)],
                [wp.array(target, dtype=wp.uint8, copy=False, device=device)], device, min_rows=1 << 15)


# --------------------------------------------------------------------------- writing


def widened_counts(properties: list) -> list:
    """PLY properties (:class:`perlin_warp.cli.mesh_formats.PlyProperty`) with each varying list's count type set.

    The declared one (default ``uchar``), little-endian, widened to 4 bytes
    of its signedness when a row is longer than it holds.
    """
    out = []
    for prop in properties:
        if prop.ragged is not None:
            count = np.dtype(prop.count_type if prop.count_type is not None else "u1").newbyteorder("<")
            longest = int(prop.ragged.lengths.max()) if len(prop.ragged) else 0
            if longest > np.iinfo(count).max:
                count = np.dtype("<i4" if count.kind == "i" else "<u4")
            prop = dataclasses.replace(prop, count_type=count)
        out.append(prop)
    return out


def ragged_rows(n: int, properties: list) -> bytes:
    """The binary little-endian rows of an element of ``n`` rows, some of whose lists vary in length.

    ``properties``: from :func:`widened_counts` (each with ``values`` (n,) or
    (n, k), or ``ragged``); the header lines are the caller's.
    """
    pieces = []  # (bytes, where each row's run starts in them, its length)
    rows = np.arange(n, dtype=np.int64)
    for prop in properties:
        if prop.ragged is not None:
            counts = prop.ragged.lengths.astype(prop.count_type)
            pieces.append((counts.view(np.uint8), rows * counts.itemsize, np.full(n, counts.itemsize, np.int64)))
            items = np.ascontiguousarray(prop.ragged.items, dtype=prop.ragged.items.dtype.newbyteorder("<"))
            pieces.append((items.view(np.uint8).reshape(-1), prop.ragged.offsets[:-1] * items.itemsize,
                           prop.ragged.lengths * items.itemsize))
            continue
        values = np.ascontiguousarray(prop.values, dtype=prop.values.dtype.newbyteorder("<")).reshape(n, -1)
        if prop.values.ndim == 2 or prop.count_type is not None:
            counts = np.full(n, values.shape[1], dtype=np.dtype(prop.count_type or "u1").newbyteorder("<"))
            pieces.append((counts.view(np.uint8), rows * counts.itemsize, np.full(n, counts.itemsize, np.int64)))
        width = values.itemsize * values.shape[1]
        pieces.append((values.view(np.uint8).reshape(-1), rows * width, np.full(n, width, np.int64)))
    at = np.zeros(n, dtype=np.int64)
    for _, _, lengths in pieces:
        at += lengths
    total = int(at.sum())
    at = np.cumsum(at) - at  # each row's start
    out = np.empty(total, dtype=np.uint8)
    for data, starts, lengths in pieces:
        _copy_runs(data, starts, at, lengths, out)
        at += lengths
    return out.tobytes()


# --------------------------------------------------------------------------- the mesh


def _mesh(path: str, read: _Read, resolver):
    """The Trimesh of a read file and the face row of each of its triangles."""
    import trimesh
    from trimesh.exchange.ply import _elements_to_kwargs

    from ..polygons import triangulation

    elements = read.elements
    vertex = elements.get("vertex")
    if vertex is None or not vertex["length"]:
        raise CliError(f"{path!r} holds no vertices: there is no surface to displace")
    data = vertex["data"]
    points = np.column_stack([data[c] for c in "xyz"])  # (read in float32 by the triangulation)
    face = elements.get("face")
    # What trimesh's translation sees: the vertices, and the faces as triangles (an `edge` element would make
    # it add a path's arguments; the PLY writer takes the other elements from the file's record).
    view = {name: element for name, element in elements.items() if name in ("vertex", "face")}
    face_row = None
    if face is not None and face.get("data") is not None and face.get("length"):
        columns = _columns(face)
        index_name = next((k for k in _INDEX_NAMES if k in columns), None)
        polygons = columns.get(index_name)
        if isinstance(polygons, RaggedList):
            corners = polygons.items
            lo, hi = (int(corners.min()), int(corners.max())) if len(corners) else (0, 0)
            if lo < 0 or hi >= len(points):
                raise CliError(f"{path!r}: faces refer to vertex {lo if lo < 0 else hi}, but the mesh has "
                               f"{len(points)} vertices")
            if len(corners) >= 2**31:
                raise CliError(f"cannot read {path!r}: its faces have 2^31 corners or more")
            uv = columns.get("texcoord")
            per_corner = isinstance(uv, RaggedList) and np.array_equal(uv.lengths, 2 * polygons.lengths)
            # Each triangle's corner numbers where per-corner texture coordinates follow them, else its vertices.
            labels = np.arange(len(corners), dtype=np.int32) if per_corner else None
            made, face_row, _ = triangulation(polygons.offsets, corners, points, labels=labels)
            triangles = {index_name: corners[made] if per_corner else made}
            if per_corner:
                triangles["texcoord"] = uv.items.reshape(-1, 2)[made].reshape(len(made), 6)  # (u, v) per corner
            for key, values in columns.items():
                if key != index_name and not isinstance(values, RaggedList):
                    triangles[key] = values[face_row]
            view["face"] = {**face, "length": len(face_row), "data": triangles}
    image = _image(read.image_name, resolver)
    try:
        kwargs = _elements_to_kwargs(image=image, elements=view, fix_texture=True, prefer_color=None)
    except Exception as exc:
        raise CliError(f"cannot read {path!r}: not a valid PLY mesh file ({type(exc).__name__}: {exc})") from None
    kwargs["metadata"] = {"_ply_raw": elements}
    if "vertices" not in kwargs:
        raise CliError(f"{path!r} holds no vertices: there is no surface to displace")
    return trimesh.Trimesh(process=False, **kwargs), face_row


def _image(name: str | None, resolver):
    """The texture a ``TextureFile`` comment names, as trimesh's PLY reader loads it (None if absent)."""
    if name is None or resolver is None:
        return None
    try:
        import PIL.Image
        from trimesh import util

        return PIL.Image.open(util.wrap_as_stream(resolver.get(name)))
    except Exception:
        return None  # (trimesh reads the mesh without it too)
