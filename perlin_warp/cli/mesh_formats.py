"""PLY writing for the CLI, for the cases where trimesh's writer loses data (OFF: :mod:`perlin_warp.cli.off_write`).

trimesh's OFF export rounds every coordinate to 10 decimal places (fixed point),
so a mesh 1e-20 units across comes out as a single point and one 1e-6 across
keeps about 4 digits; the command writes OFF itself
(:mod:`perlin_warp.cli.off_write`: the shortest decimals, COFF colours, the
file's own polygons). trimesh's PLY export writes positions as float32 (a float64
mesh at 200 km offsets moves by millimetres) and writes only positions,
normals, colours, UVs and the mesh's ``vertex_attributes``. The writer here
keeps the rest of what trimesh wrote (the layout, the elements, the property
names) and loses none of those values.

PLY
---
Binary little-endian, as trimesh writes it, with the CLI's header line as a
``comment`` (where trimesh names itself). :func:`result_ply` builds the
elements from a displaced trimesh:

* positions in the precision given, which for the CLI is the input's
  (``double`` in, ``double`` out);
* normals (float32), vertex or face colours (RGBA uchar), UVs (``s``, ``t``),
  ``vertex_attributes`` (the height among them) and ``face_attributes``, all
  as trimesh writes them;
* when the topology is the input's, the input PLY's own elements
  (:func:`read_ply_elements`) in their place instead: every property keeps
  its name, type and values, except that positions and normals take the
  result's (normals in the file's float type). What the input does not hold
  is added: normals after the positions, the height after the rest. The
  result's height is renamed when the input has a property of that name
  (``height`` -> ``perlin_warp_height`` -> ``perlin_warp_height_2`` ...), so
  that no property of the input is overwritten.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from ..results import ALTERNATE_HEIGHT, HEIGHT, HEIGHT_KEY
from .ply_lists import RaggedList, ragged_from_rows, ragged_rows, widened_counts

POSITION = ("x", "y", "z")
NORMAL = ("nx", "ny", "nz")
COLOUR = ("red", "green", "blue", "alpha")
# The vertex property pairs trimesh's reader takes as texture coordinates, and the face list it takes as UVs.
UV_NAMES = ("texture_u", "texture_v", "u", "v", "s", "t")
FACE_UV = "texcoord"
FACE_INDICES = ("vertex_indices", "vertex_index")

# PLY's type names of numpy's types. int64, uint64 and float16 are not in the PLY specification: named
# as trimesh names them (its reader takes them back).
_PLY_TYPES = {"i1": "char", "u1": "uchar", "i2": "short", "u2": "ushort", "i4": "int", "u4": "uint",
              "f4": "float", "f8": "double", "i8": "int64", "u8": "uint64", "f2": "float16"}

# trimesh's spelling of a list property's type: "<u1, ($LIST,)<i4" (or with the length read from the
# file's first row in place of $LIST).
_LIST_TYPE = re.compile(r"^(?P<count>[<>=|]?[a-z]\d+), \((?:\$LIST|\d+),\)(?P<item>[<>=|]?[a-z]\d+)$")

# --------------------------------------------------------------------------- PLY elements


@dataclass
class PlyProperty:
    """One property of a PLY element.

    ``values`` is (n,) for one number per row or (n, k) for a list of k per
    row (``count_type``: the list length's type), at the type to write;
    None when the input's values cannot be written back as read (a list whose
    length varies from row to row, a property the reader did not fill).
    """

    name: str
    values: np.ndarray | None
    count_type: np.dtype | None = None
    # The declared type of its numbers, also where ``values`` is None (a list of varying length).
    item_type: np.dtype | None = None
    # A list of varying length, as read (``values`` None): written back by :func:`ply_bytes`.
    ragged: RaggedList | None = None


@dataclass
class PlyElement:
    name: str
    size: int
    properties: list = field(default_factory=list)

    def names(self) -> list[str]:
        return [p.name for p in self.properties]

    def get(self, name: str) -> PlyProperty | None:
        return next((p for p in self.properties if p.name == name), None)


def read_ply_elements(raw) -> list[PlyElement]:
    """The elements of trimesh's ``mesh.metadata["_ply_raw"]``, as :class:`PlyElement` in file order.

    trimesh keeps a binary file's element as a structured array (a list
    property as a ``(count, values)`` pair), an ASCII file's as a dict of
    (n, 1) or (n, k) arrays, and lists of varying length as object arrays:
    each becomes (n,) or (n, k) values of its declared type (little-endian),
    or ``values=None`` when it cannot be written back as read.
    """
    elements = []
    for name, element in (raw or {}).items():
        size = int(element.get("length", 0) or 0)
        data = element.get("data")
        properties = []
        for prop, spelled in element.get("properties", {}).items():
            properties.append(_read_property(str(prop), str(spelled), data, size))
        elements.append(PlyElement(str(name), size, properties))
    return elements


def _read_property(name: str, spelled: str, data, size: int) -> PlyProperty:
    as_list = _LIST_TYPE.match(spelled)
    try:
        item = np.dtype(as_list["item"] if as_list else spelled).newbyteorder("<")
        count = np.dtype(as_list["count"]).newbyteorder("<") if as_list else None
    except TypeError:
        return PlyProperty(name, None)
    values = None
    if size == 0:  # (trimesh stores no data for an empty element)
        return PlyProperty(name, np.zeros((0, 1) if as_list else 0, dtype=item), count)
    if isinstance(data, np.ndarray) and data.dtype.names and name in data.dtype.names:
        values = data[name]
        if values.dtype.names:  # a binary list: (count, values) with one length for every row
            counts, values = values[values.dtype.names[0]], values[values.dtype.names[1]]
            if not np.all(counts == (values.shape[1] if values.ndim == 2 else 1)):
                values = None
    elif isinstance(data, dict) and name in data:
        column = data[name]
        if isinstance(column, RaggedList):  # (a binary file's list of varying length: cli.ply_lists)
            return PlyProperty(name, None, count, item, ragged=column if as_list and len(column) == size else None)
        values = np.asarray(column)
    if values is not None and values.ndim == 0:
        values = values.reshape(1)  # (trimesh squeezes the one row of a 1-row ASCII element to a scalar)
    if values is not None and values.dtype == object and as_list and len(values) == size:
        # an ASCII file's list of varying length, one array per row
        return PlyProperty(name, None, count, item, ragged=ragged_from_rows(values, item))
    if values is None or values.dtype == object or len(values) != size:
        return PlyProperty(name, None, count, item)
    if as_list:
        values = values.reshape(size, -1)
    elif values.ndim != 1:
        if values.ndim != 2 or values.shape[1] != 1:
            return PlyProperty(name, None)
        values = values[:, 0]  # (ASCII scalars come as (n, 1) columns)
    return PlyProperty(name, np.ascontiguousarray(values, dtype=item), count)


def split_at_seams(elements: list[PlyElement], vertices, faces) -> list[PlyElement] | None:
    """The file's ``elements`` renumbered for a mesh whose vertices the reader split at texture seams, or None.

    A PLY with per-face texture coordinates has one vertex row per position;
    trimesh gives each (position, UV) pair a vertex of its own, so its
    ``vertices`` (n, 3) outnumber the file's rows. Where the file's face rows
    are ``faces`` (m, 3) one for one (triangles, in order), each corner names
    the file row of its vertex: the vertex element becomes one row per split
    vertex (a copy of its file row, every property), and the face element
    takes ``faces`` as its indices (in the file's index type where it holds
    them). None when that does not hold: polygons that were triangulated, a
    vertex no face uses, a position that is not its row's. Another element
    with a property named ``vertex...`` refers to rows by number and cannot
    be renumbered: its values become None (left out, and said).
    """
    by_name = {e.name: e for e in elements}
    vertex_in, face_in = by_name.get("vertex"), by_name.get("face")
    faces = np.asarray(faces)
    if vertex_in is None or face_in is None or faces.ndim != 2 or not len(faces):
        return None
    indices = next((face_in.get(name) for name in FACE_INDICES if face_in.get(name) is not None), None)
    if indices is None or indices.values is None or indices.values.shape != faces.shape:
        return None
    old, new = indices.values.astype(np.int64).reshape(-1), faces.reshape(-1).astype(np.int64)
    n = len(vertices)
    if old.min() < 0 or old.max() >= vertex_in.size or new.min() < 0 or new.max() >= n:
        return None
    rows = np.full(n, -1, dtype=np.int64)
    rows[new] = old
    if (rows < 0).any() or not np.array_equal(rows[new], old):
        return None  # a vertex no face uses, or one vertex for two rows
    columns = [vertex_in.get(c) for c in POSITION]
    if any(c is None or c.values is None or c.values.ndim != 1 for c in columns):
        return None
    if not np.array_equal(np.stack([c.values[rows] for c in columns], axis=1).astype(np.float64),
                          np.asarray(vertices, dtype=np.float64)):
        return None
    index_type = indices.values.dtype
    if index_type.kind not in "iu" or n - 1 > np.iinfo(index_type).max:
        index_type = np.dtype("<i4")  # (more vertices than the file's index type holds)
    out = []
    for element in elements:
        if element is vertex_in:
            out.append(PlyElement("vertex", n, [PlyProperty(p.name, None if p.values is None else p.values[rows],
                                                            p.count_type) for p in element.properties]))
        elif element is face_in:
            out.append(PlyElement("face", element.size, [
                PlyProperty(p.name, np.ascontiguousarray(faces, dtype=index_type), p.count_type) if p is indices else p
                for p in element.properties]))
        elif any(p.name.startswith("vertex") for p in element.properties):
            out.append(PlyElement(element.name, element.size,
                                  [PlyProperty(p.name, None, p.count_type) for p in element.properties]))
        else:
            out.append(element)
    return out


def _property_line(prop: PlyProperty) -> str:
    """The header line of a property whose rows :func:`perlin_warp.cli.ply_lists.ragged_rows` writes."""
    if prop.ragged is not None:
        item = prop.ragged.items.dtype
        return f"property list {_PLY_TYPES[prop.count_type.str[1:]]} {_PLY_TYPES[item.newbyteorder('<').str[1:]]} {prop.name}"
    values = prop.values
    item = _PLY_TYPES[values.dtype.newbyteorder("<").str[1:]]
    if values.ndim == 2 or prop.count_type is not None:
        return f"property list {_PLY_TYPES[(prop.count_type or np.dtype('u1')).str[1:]]} {item} {prop.name}"
    return f"property {item} {prop.name}"


def ply_bytes(elements: list[PlyElement], comments=(), kept=()) -> bytes:
    """A binary little-endian PLY file of ``elements`` (every property's ``values`` or ``ragged`` set), with header ``comments``.

    ``kept``: header lines written as they are, before the comments (an
    input's own ``comment`` and ``obj_info`` lines).
    """
    header = ["ply", "format binary_little_endian 1.0", *kept]
    header += [f"comment {' '.join(str(c).split())}" for c in comments]
    blobs = []
    for element in elements:
        header.append(f"element {element.name} {element.size}")
        if any(p.ragged is not None for p in element.properties):
            properties = widened_counts(element.properties)
            header += [_property_line(p) for p in properties]
            blobs.append(ragged_rows(element.size, properties))
            continue
        fields = []
        for i, prop in enumerate(element.properties):
            values = prop.values
            item = _PLY_TYPES[values.dtype.str[1:]]
            if values.ndim == 2 or prop.count_type is not None:
                k = values.shape[1] if values.ndim == 2 else 1
                count_type = prop.count_type if prop.count_type is not None else np.dtype("u1")
                header.append(f"property list {_PLY_TYPES[count_type.str[1:]]} {item} {prop.name}")
                fields += [(f"c{i}", count_type.newbyteorder("<")), (f"p{i}", values.dtype.newbyteorder("<"), (k,))]
            else:
                header.append(f"property {item} {prop.name}")
                fields.append((f"p{i}", values.dtype.newbyteorder("<")))
        rows = np.zeros(element.size, dtype=fields)
        for i, prop in enumerate(element.properties):
            if f"c{i}" in rows.dtype.names:
                rows[f"c{i}"] = rows.dtype[f"p{i}"].shape[0]
            rows[f"p{i}"] = prop.values.reshape(rows[f"p{i}"].shape)
        blobs.append(rows.tobytes())
    header.append("end_header\n")
    return "\n".join(header).encode("utf-8", "surrogateescape") + b"".join(blobs)


# --------------------------------------------------------------------------- a displaced mesh as PLY


@dataclass
class PlyResult:
    """What :func:`result_ply` wrote: the file, the input's properties it left out, and the height's name."""

    data: bytes
    dropped: list[tuple[str, str]]  # (what, name): ("vertex property", "quality"), ("element", "edge"), ...
    height_name: str | None  # the height's name in the file when it is not the result's own (renamed), else None
    faces: int = 0  # face rows written: the result's triangles, or the input's polygons (``polygons``)


def result_ply(result, positions_dtype, *, source: list[PlyElement] = (), keep_vertices: bool = False,
               keep_faces: bool = False, polygons: bool = False, comments=(), colours: np.ndarray | None = None,
               carried=(), kept_header=()) -> PlyResult:
    """A displaced ``trimesh.Trimesh`` as PLY bytes.

    Parameters
    ----------
    result : trimesh.Trimesh
        From :func:`perlin_warp.displace` / :func:`perlin_warp.bump`; its
        height is the vertex attribute named by its metadata.
    positions_dtype : float32 or float64
        The type the positions are written in.
    source : list of PlyElement
        The input file's elements (empty for an input that is not PLY).
    keep_vertices : bool
        The result's vertices are the input file's, one for one and in order:
        its vertex element is written with all its properties (and its other
        elements, which may refer to vertex indices), else only the result's.
    keep_faces : bool
        The result's triangles are the input file's face rows, in order: its
        face element is written with all its properties.
    polygons : bool
        With ``keep_faces``: the input's face rows are polygons the result's
        triangles split (the input's own triangles, the topology kept), and
        are written as read, polygons and all.
    colours : (n, 3 or 4) uint8, optional
        Vertex colours for a result whose visual holds none (a trimesh holds
        colours or texture coordinates, not both; an OBJ can have both).
    carried : sequence of (element, name)
        The input's properties the result holds as its attributes (carried
        to a new topology: :mod:`perlin_warp.cli.ply_carry`), so not left out.
    kept_header : sequence of str
        Header lines written as they are, before ``comments`` (the input's
        own: :mod:`perlin_warp.cli.ply_header`).

    Returns
    -------
    PlyResult
        ``dropped`` names each input property (and element) the file does not
        hold, which includes any that could not be written back as read.
    """
    positions_dtype = np.dtype(positions_dtype)
    n, m = len(result.vertices), len(result.faces)
    by_name = {e.name: e for e in source}
    vertex_in, face_in = by_name.get("vertex"), by_name.get("face")
    keep_vertices = keep_vertices and vertex_in is not None and vertex_in.size == n
    keep_faces = keep_faces and keep_vertices and face_in is not None and (face_in.size == m or polygons)
    polygons = polygons and keep_faces
    dropped = []

    height = str(result.metadata.get(HEIGHT_KEY, HEIGHT))
    taken = set(vertex_in.names()) if vertex_in is not None else set()
    height_name = _free_name(height if height not in taken else ALTERNATE_HEIGHT, taken)
    attributes = {str(k): v for k, v in result.vertex_attributes.items()}
    if height in attributes and height_name != height:
        attributes = {height_name if k == height else k: v for k, v in attributes.items()}

    vertices = _vertex_properties(result, positions_dtype, vertex_in if keep_vertices else None, attributes, dropped,
                                  colours, _uv_dtype(vertex_in))
    indices = _index_property(result.faces, n, face_in)
    faces = _face_properties(result, face_in if keep_faces else None, dropped, indices, polygons)
    elements = []
    for element in source if keep_vertices else ():
        if element.name == "vertex":
            elements.append(PlyElement("vertex", n, vertices))
        elif element.name == "face":
            elements.append(PlyElement("face", face_in.size if polygons else m, faces))
        elif all(p.values is not None or p.ragged is not None for p in element.properties):
            elements.append(element)
        else:
            dropped.append(("element", element.name))
    if not keep_vertices:
        elements = [PlyElement("vertex", n, vertices), PlyElement("face", m, faces)]
        covered = _covered(result, carried)
        for element in source:
            if element.name in ("vertex", "face"):
                dropped += [(f"{element.name} property", p.name) for p in element.properties
                            if p.name not in covered[element.name]]
            else:
                dropped.append(("element", element.name))
    elif not keep_faces and face_in is not None:
        dropped += [("face property", p.name) for p in face_in.properties
                    if p.name not in _covered(result, carried)["face"]]
    data = ply_bytes(elements, comments, kept_header)
    return PlyResult(data, dropped, height_name if height_name != height else None, face_in.size if polygons else m)


def listed(dropped: list[tuple[str, str]]) -> str:
    """``dropped`` in words: "vertex properties 'a', 'b', face property 'c' and element 'edge'"."""
    groups: dict[str, list[str]] = {}
    for what, name in dropped:
        groups.setdefault(what, []).append(repr(name))
    plural = {"vertex property": "vertex properties", "face property": "face properties"}
    parts = [f"{plural.get(what, what + 's') if len(names) > 1 else what} {', '.join(names)}"
             for what, names in groups.items()]
    return parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and " + parts[-1]


def _free_name(name: str, taken: set) -> str:
    """``name``, or ``name_2``, ``name_3``, ... : the first not in ``taken``."""
    k, free = 2, name
    while free in taken:
        free, k = f"{name}_{k}", k + 1
    return free


def _covered(result, carried=()) -> dict:
    """The input properties the result's own data stands for, per element, when the input's are not written.

    ``carried``: ``(element, name)`` of the input's properties the result holds as attributes.
    """
    kind = getattr(result.visual, "kind", None)
    uv = _uv(result) is not None
    return {
        "vertex": set(POSITION + NORMAL + (COLOUR if kind == "vertex" else ()) + (UV_NAMES if uv else ())
                      + tuple(name for element, name in carried if element == "vertex")),
        "face": set(FACE_INDICES + (COLOUR if kind == "face" else ()) + ((FACE_UV,) if uv else ())
                    + tuple(name for element, name in carried if element == "face")),
    }


def _uv(result):
    uv = getattr(result.visual, "uv", None)
    return uv if uv is not None and np.shape(uv) == (len(result.vertices), 2) else None


def _without_trimesh_colour(attributes: dict, element_in) -> dict:
    """``attributes`` less trimesh's ``color`` where the file's own ``red``, ``green``, ``blue`` are written too.

    trimesh's PLY reader files a file's colours as a ``color`` attribute
    as well when its visual holds texture coordinates: written, it was a
    second copy of them (``property list uchar uchar color``).
    """
    names = set(attributes) | (set(element_in.names()) if element_in is not None else set())
    if "color" in attributes and set(COLOUR[:3]) <= names:
        return {k: v for k, v in attributes.items() if k != "color"}
    return attributes


def _colour_attribute(attributes: dict, n: int) -> tuple[dict, np.ndarray | None]:
    """``attributes`` less a ``color`` of (n, 3|4) integers, and those colours (None when there is none).

    The ``color`` trimesh's PLY reader (and the command's GLB reader) files
    colours under beside texture coordinates, where the file's own ``red``,
    ``green``, ``blue`` are not written: they are the colours, written as
    ``red`` ... ``alpha`` (not as a list named ``color``).
    """
    values = attributes.get("color")
    values = None if values is None else np.asarray(values)
    if values is None or values.shape not in ((n, 3), (n, 4)) or values.dtype.kind not in "iu":
        return attributes, None
    return {k: v for k, v in attributes.items() if k != "color"}, values.astype(np.uint8)


def _uv_dtype(vertex_in) -> np.dtype:
    """The float type of the input's texture coordinates (float64 without them: an OBJ's ``vt`` are text)."""
    props = [vertex_in.get(name) for name in UV_NAMES] if vertex_in is not None else []
    kinds = {p.values.dtype for p in props if p is not None and p.values is not None and p.values.dtype.kind == "f"}
    return kinds.pop() if len(kinds) == 1 else np.dtype(np.float64)


def _vertex_properties(result, positions_dtype, vertex_in, attributes, dropped, colours=None,
                       uv_dtype=np.dtype(np.float64)) -> list[PlyProperty]:
    attributes = _without_trimesh_colour(attributes, vertex_in)
    positions = np.asarray(result.vertices)
    normals = np.asarray(result.vertex_normals)
    own = [PlyProperty(name, np.ascontiguousarray(positions[:, j], dtype=positions_dtype))
           for j, name in enumerate(POSITION)]
    own += [PlyProperty(name, np.ascontiguousarray(normals[:, j], dtype=np.float32)) for j, name in enumerate(NORMAL)]
    if any(name in attributes for name in COLOUR):
        pass  # the file's own (float) colours, carried to a new topology as numbers: they are written instead
    elif getattr(result.visual, "kind", None) == "vertex":
        colours = np.asarray(result.visual.vertex_colors, dtype=np.uint8)
    elif colours is None:
        attributes, colours = _colour_attribute(attributes, len(positions))
    if colours is not None:
        own += [PlyProperty(name, np.ascontiguousarray(colours[:, j])) for j, name in enumerate(COLOUR[:colours.shape[1]])]
    uv = _uv(result)
    if uv is not None:
        own += [PlyProperty(name, np.asarray(uv[:, j], dtype=uv_dtype)) for j, name in enumerate(("s", "t"))]
    own += _attribute_properties(attributes, len(positions), "vertex", dropped)
    if vertex_in is None:
        return own
    # The input's properties in their order; positions and normals take the result's.
    out = []
    for prop in vertex_in.properties:
        if prop.name in POSITION:
            out.append(own[POSITION.index(prop.name)])
        elif prop.name in NORMAL:
            values = own[3 + NORMAL.index(prop.name)].values
            kind = prop.values.dtype if prop.values is not None and prop.values.dtype.kind == "f" else values.dtype
            out.append(PlyProperty(prop.name, values.astype(kind)))
        elif prop.values is None and prop.ragged is None:
            dropped.append(("vertex property", prop.name))
        else:
            out.append(prop)
    # Then what the input's properties do not hold: normals after the positions (where trimesh puts
    # them), the rest (the height) at the end.
    names = set(vertex_in.names())
    has_colour, has_uv = bool(names & set(COLOUR[:3])), bool(names & set(UV_NAMES))
    for prop in own:
        if prop.name in names or (prop.name in COLOUR and has_colour) or (prop.name in ("s", "t") and has_uv):
            continue
        if prop.name in NORMAL:
            at = max((i for i, p in enumerate(out) if p.name in POSITION + NORMAL), default=len(out) - 1) + 1
            out.insert(at, prop)
        else:
            out.append(prop)
    return out


def _index_property(faces, n: int, face_in: PlyElement | None) -> PlyProperty:
    """The triangles ``faces`` of ``n`` vertices as a face list, named and typed as the input's own.

    ``list uchar int vertex_indices`` (trimesh's) without one; an index type
    too small for ``n`` vertices (a subdivision's) is widened to 4 bytes of
    its signedness.
    """
    name, count, item = "vertex_indices", np.dtype("u1"), np.dtype("<i4")
    indices = next((face_in.get(k) for k in FACE_INDICES if face_in is not None and face_in.get(k) is not None), None)
    if indices is not None:
        declared = indices.values.dtype if indices.values is not None else indices.item_type
        if declared is not None and declared.kind in "iu" and getattr(indices.count_type, "kind", "") in "iu":
            name, count = indices.name, indices.count_type
            item = declared if np.iinfo(declared).max >= n - 1 else np.dtype("<u4" if declared.kind == "u" else "<i4")
    return PlyProperty(name, np.ascontiguousarray(faces, dtype=item.newbyteorder("<")), count)


def _face_properties(result, face_in, dropped, indices: PlyProperty, polygons: bool = False) -> list[PlyProperty]:
    """The face element's properties: the result's own, or (``face_in``) the input's with the result's added.

    ``polygons``: ``face_in``'s rows are polygons the result's triangles
    split; they are written as read, and the result's per-triangle numbers
    not among them are left out (and named in ``dropped``).
    """
    faces = np.asarray(result.faces)
    if polygons:
        names = set(face_in.names())
        attributes = _without_trimesh_colour({str(k): v for k, v in result.face_attributes.items()}, face_in)
        dropped += [("face attribute", k) for k in attributes if k not in names]
        return _as_read(face_in, dropped)
    own = [indices]
    attributes = _without_trimesh_colour({str(k): v for k, v in result.face_attributes.items()}, face_in)
    # (a file's float colours, carried as numbers to a new topology, are written instead of the visual's bytes)
    if getattr(result.visual, "kind", None) == "face" and not any(name in attributes for name in COLOUR):
        colours = np.asarray(result.visual.face_colors, dtype=np.uint8)
        own += [PlyProperty(name, colours[:, j]) for j, name in enumerate(COLOUR)]
    own += _attribute_properties(attributes, len(faces), "face", dropped)
    if face_in is None:
        return own
    out = _as_read(face_in, dropped)
    names = set(face_in.names())
    has_colour = bool(names & set(COLOUR[:3]))
    out += [p for p in own if p.name not in names and p.name not in FACE_INDICES and not (p.name in COLOUR and has_colour)]
    return out


def _as_read(face_in: PlyElement, dropped: list) -> list[PlyProperty]:
    """The input's face properties that can be written back as read (the others named in ``dropped``)."""
    out = []
    for prop in face_in.properties:
        if prop.values is None and prop.ragged is None:
            dropped.append(("face property", prop.name))
        else:
            out.append(prop)
    return out


def _attribute_properties(attributes: dict, n: int, element: str, dropped: list) -> list[PlyProperty]:
    """trimesh's ``vertex_attributes`` / ``face_attributes`` as PLY properties (an (n, k) one as a list of k)."""
    out = []
    for name, values in attributes.items():
        values = np.asarray(values)
        if values.dtype == np.bool_:
            values = values.astype(np.uint8)
        if len(values) != n or values.ndim not in (1, 2) or values.dtype.str[1:] not in _PLY_TYPES:
            dropped.append((f"{element} attribute", name))  # (trimesh's writer would refuse it)
            continue
        values = np.ascontiguousarray(values, dtype=values.dtype.newbyteorder("<"))
        out.append(PlyProperty(name, values, np.dtype("u1") if values.ndim == 2 else None))
    return out
