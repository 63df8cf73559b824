"""Adapters, writing: the displaced arrays  ->  a new object of the input's kind.

:func:`write_mesh` builds a *new* trimesh, PolyData or tuple from a
:class:`perlin_warp.meshes.MeshInput` and the results, carrying over what
:mod:`perlin_warp.meshes` says each kind keeps (UVs, colours, attributes,
point / cell / field data; interpolated or mapped through a subdivision or a
crease split). A trimesh or PolyData result shares no array with the
input but trimesh's record of a PLY file's values (``metadata["_ply_raw"]``);
a tuple's result hands back the input's own faces, as documented. A
PreparedMesh's results are rebuilt from its source object:
:func:`source_stamp` and :func:`check_source_unchanged` keep them true to it.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from . import _host_parallel, _pool
from ._warn import warn
from .meshes import DisplacedMesh, MeshInput, cell_arrays


# The scalar displacement's attribute name on trimesh / pyvista results; the alternative when the
# input already has a "height" of its own (which is kept). The name used is recorded in the result
# (trimesh metadata, pyvista field data) under HEIGHT_KEY, so that a result displaced again
# replaces its own height, not the user's.
HEIGHT = "height"
ALTERNATE_HEIGHT = "perlin_warp_height"
HEIGHT_KEY = "perlin_warp_height_name"


def _height_name(existing_names, ours) -> str:
    """Where the height goes: "height", unless the input has a "height" that is not ours.

    ``ours``: the name an earlier displacement stored its height under (the
    mesh's ``HEIGHT_KEY`` metadata), written over again. Otherwise the first
    of ``perlin_warp_height``, ``perlin_warp_height_2``, ... the mesh does not
    hold: an attribute of the user's is never written over.
    """
    existing_names = set(existing_names)
    if HEIGHT not in existing_names or ours == HEIGHT:
        return HEIGHT
    name, k = ALTERNATE_HEIGHT, 1
    while name in existing_names and name != ours:
        k += 1
        name = f"{ALTERNATE_HEIGHT}_{k}"
    warn(
        f"the mesh already has a {HEIGHT!r} attribute of its own: it is kept, and the displacement is "
        f"stored as {name!r}",
        HeightRenamedWarning,
    )
    return name


def result_arrays(result):
    """``(vertices, normals, height)`` of any :func:`perlin_warp.displace` / :func:`perlin_warp.bump` result.

    Host numpy arrays (Warp results are copied to the host): vertices (n, 3)
    at the result's precision, normals (n, 3) and height (n,) float32.
    """

    def host(array):
        return np.asarray(array.numpy() if isinstance(array, wp.array) else array)

    if hasattr(result, "point_data"):  # pyvista.PolyData
        name = _pyvista_height_name(result) or HEIGHT
        return host(result.points), host(result.point_data["Normals"]), host(result.point_data[name])
    if hasattr(result, "vertex_attributes"):  # trimesh.Trimesh
        name = result.metadata.get(HEIGHT_KEY, HEIGHT)
        return host(result.vertices), host(result.vertex_normals), host(result.vertex_attributes[name])
    return host(result.vertices), host(result.normals), host(result.height)  # DisplacedMesh


def write_mesh(mesh: MeshInput, vertices, normals, heights, subdivided=None):
    """A new mesh of the input's kind with the results.

    Parameters
    ----------
    vertices : (n, 3) float array of the input's float dtype (host kinds) or wp.vec3 array
    normals : (n, 3) float32 or wp.vec3 array, unit length
    heights : (n,) float32 or wp.float32 array
    subdivided : (triangles (t, 3) int32, triangle_face (t,), attributes dict) or None
        Set when the topology changed; attributes are interpolated per vertex.
    """
    if mesh.kind == "warp":
        faces = mesh.source[1] if subdivided is None else subdivided[0]
        return DisplacedMesh(vertices, faces, normals, heights)
    if mesh.kind == "tuple":
        # The caller's own faces, as for Warp input: displacement never changes them, and a copy of a
        # large mesh's faces costs more than the displacement itself.
        faces = np.asarray(mesh.source[1]) if subdivided is None else subdivided[0]
        return DisplacedMesh(vertices, faces, normals, heights)
    if mesh.kind == "trimesh":
        return _write_trimesh(mesh, vertices, normals, heights, subdivided)
    return _write_pyvista(mesh, vertices, normals, heights, subdivided)


def _write_trimesh(mesh: MeshInput, vertices, normals, heights, subdivided):
    import copy

    import trimesh

    src = mesh.source
    if subdivided is None:
        faces = _pool.host_copy(np.asarray(src.faces))  # trimesh would alias the input's TrackedArray
        visual = _copied_visual(src.visual)
        vertex_attributes = {k: np.array(v, copy=True) for k, v in src.vertex_attributes.items()}
        face_attributes = {k: np.array(v, copy=True) for k, v in src.face_attributes.items()}
    else:
        faces, triangle_face, attributes = subdivided
        visual = _subdivided_visual(src.visual, attributes, triangle_face)
        vertex_attributes = {
            k.split("/", 1)[1]: _restore(v, src.vertex_attributes.get(k.split("/", 1)[1]))
            for k, v in attributes.items()
            if k.startswith("vertex_attributes/")
        }
        _warn_dropped("vertex attribute", set(src.vertex_attributes) - set(vertex_attributes))
        n_faces = len(src.faces)
        face_attributes = {k: np.asarray(v)[triangle_face] for k, v in src.face_attributes.items() if len(v) == n_faces}
        _warn_out_of_step("face attribute", set(src.face_attributes) - set(face_attributes))
    out = trimesh.Trimesh(
        vertices=vertices,
        faces=faces,
        visual=visual,
        # A copy, but for the PLY reader's own record of the file (every value it read: copied per call,
        # it cost as much as the displacement on large meshes); the result only shares it.
        metadata={k: v if k == "_ply_raw" else copy.deepcopy(v) for k, v in src.metadata.items()},
        process=False,
        validate=False,
    )
    # Before the first use of trimesh's cache (setting the normals is one).
    _give_content_hashes(out, src.faces if subdivided is None else None)
    _set_vertex_normals(out, _pool.host_copy(normals, np.float64))  # what trimesh keeps (it would convert)
    for key, value in vertex_attributes.items():
        out.vertex_attributes[key] = value
    for key, value in face_attributes.items():
        out.face_attributes[key] = value
    name = _height_name(src.vertex_attributes.keys(), src.metadata.get(HEIGHT_KEY))
    out.vertex_attributes[name] = heights
    out.metadata[HEIGHT_KEY] = name
    return out


def source_stamp(info: MeshInput, trust_record: bool = False) -> tuple | None:
    """The topology of a trimesh or pyvista source in a few numbers (None for other kinds).

    A host mesh's result is rebuilt from its source object (faces, cells,
    visual, attributes), so a PreparedMesh whose source was changed after
    :func:`perlin_warp.prepare` would give a result mixing two meshes:
    :func:`check_source_unchanged` compares this. A trimesh's faces are
    hashed as trimesh hashes them, and trimesh's own record of that hash is
    set (it is the value trimesh would compute), so checking an unchanged
    mesh again costs nothing; a PolyData's cell arrays are digested each time
    (a few ms per million cells). ``trust_record``: take trimesh's record of
    the faces' hash when it is current (it is, unless the faces were edited
    through a plain numpy view, which trimesh's own caches do not see either);
    :func:`perlin_warp.prepare` hashes them afresh.
    """
    src = info.source
    if info.kind == "trimesh":
        return "trimesh", len(src.vertices), _tracked_hash(src.faces, trust_record=trust_record)
    if info.kind == "pyvista":
        parts = ["pyvista", src.n_points]
        for cells in (src.GetVerts(), src.GetLines(), src.GetPolys(), src.GetStrips()):
            parts += [_host_parallel.digest(a) for a in cell_arrays(cells)]
        return tuple(parts)
    return None


def check_source_unchanged(info: MeshInput) -> None:
    """ValueError when a prepared trimesh or pyvista source no longer has the topology it was prepared with."""
    if info.source_stamp is not None and source_stamp(info, trust_record=True) != info.source_stamp:
        what = "trimesh.Trimesh" if info.kind == "trimesh" else "pyvista.PolyData"
        raise ValueError(f"the {what} this PreparedMesh was made from has changed since prepare() (its faces, "
                         "cells or vertex count): its result would mix the two meshes; prepare() it again")


def _tracked_hash(array, trust_record: bool = True) -> int:
    """trimesh's content hash of a TrackedArray (of any array: the same function of its bytes), computed without a copy.

    trimesh hashes ``tobytes()``, a copy; ``hash_fast`` of the array's own
    C-contiguous memory is the same value. A TrackedArray keeps it, as its own
    ``__hash__`` would, until it is modified. ``trust_record``: return that
    kept value when it is current (else the bytes are hashed again, and the
    record set to the value).
    """
    from trimesh import caching

    tracked = isinstance(array, caching.TrackedArray) and hasattr(array, "_dirty_hash")
    if (trust_record and tracked and array._dirty_hash is False
            and isinstance(getattr(array, "_hashed", None), int)):
        return array._hashed
    value = caching.hash_fast(np.ascontiguousarray(array.view(np.ndarray)).reshape(-1).view(np.uint8))
    if tracked and array.flags.c_contiguous:
        array._hashed = value
        array._dirty_hash = False
    return value


def _give_content_hashes(mesh, faces_copied_from=None) -> None:
    """Hand a new Trimesh the content hashes of its vertices and faces, computed without a copy.

    trimesh's cache checks its data by hashing every array (``TrackedArray.__hash__``:
    its ``hash_fast`` of ``tobytes()``) the first time the cache is used. For a
    1M-vertex result that copy of 72 MB took 40-80 ms, more than the rest of
    the call on CUDA. The same function over the arrays' own C-contiguous
    memory gives the same value (the same bytes) without the copy; a later
    change to an array marks it modified as before, so trimesh then rehashes.
    ``faces_copied_from``: the TrackedArray the faces are a byte-for-byte copy
    of; its hash, when trimesh holds a current one, is the faces' hash too (the
    larger of the two arrays, not hashed again). Skipped for any array without
    the bookkeeping this relies on (another trimesh version): trimesh then
    hashes it itself, slower but correct.
    """
    from trimesh import caching

    def tracked(array):
        return (isinstance(array, caching.TrackedArray) and array.flags.c_contiguous
                and getattr(array, "_dirty_hash", None) is True)

    source = faces_copied_from
    if (tracked(mesh.faces) and isinstance(source, caching.TrackedArray)
            and getattr(source, "_dirty_hash", None) is False and isinstance(getattr(source, "_hashed", None), int)
            and source.dtype == mesh.faces.dtype and source.shape == mesh.faces.shape):
        mesh.faces._hashed = source._hashed
        mesh.faces._dirty_hash = False
    unhashed = [array for array in (mesh.vertices, mesh.faces) if tracked(array)]
    # xxh3 leaves the GIL while it hashes: the two arrays side by side (an array cannot be split, the
    # value is trimesh's hash of all its bytes).
    _host_parallel.side_by_side([lambda a=a: _tracked_hash(a) for a in unhashed])


def _set_vertex_normals(mesh, values: np.ndarray) -> None:
    """``mesh.vertex_normals = values`` (float64, the vertices' shape), without the setter's debug-only pass.

    trimesh's setter takes ``np.ptp`` of every value to log all-zero normals
    at debug level (5 ms at 1M vertices, a quarter of building the result),
    then files them in its cache: filed there directly. Through the setter
    when the cache is not what this trimesh version is known to keep.
    """
    from trimesh import caching

    cache = getattr(mesh, "_cache", None)
    if isinstance(cache, caching.Cache) and values.dtype == np.float64 and values.shape == mesh.vertices.shape:
        cache["vertex_normals"] = values
    else:
        mesh.vertex_normals = values


def _copied_visual(visual):
    """A copy of a trimesh visual that keeps its kind.

    ``ColorVisuals.copy()`` of face colours converts them to vertex colours
    first, which needs scipy (not a dependency): colours are copied as they are.
    """
    import trimesh

    if not isinstance(visual, trimesh.visual.ColorVisuals):
        return visual.copy()
    kind = visual.kind
    if kind == "face":
        return trimesh.visual.ColorVisuals(face_colors=np.array(visual.face_colors, copy=True))
    if kind == "vertex":
        return trimesh.visual.ColorVisuals(vertex_colors=np.array(visual.vertex_colors, copy=True))
    return trimesh.visual.ColorVisuals()


def _restore(values: np.ndarray, like) -> np.ndarray:
    """Interpolated float values back to the shape and dtype of the original attribute (None: as they are)."""
    if like is None:  # (taken from the source after its preparation)
        return values
    like = np.asarray(like)
    if np.issubdtype(like.dtype, np.integer):
        values = np.rint(values)
    return values.reshape((len(values),) + like.shape[1:]).astype(like.dtype)


def _subdivided_visual(visual, attributes, triangle_face):
    import trimesh

    material = getattr(visual, "material", None)
    if "uv" in attributes:
        return trimesh.visual.TextureVisuals(uv=attributes["uv"], material=_copied(material))
    if "vertex_colors" in attributes:
        return trimesh.visual.ColorVisuals(vertex_colors=_restore(attributes["vertex_colors"], visual.vertex_colors))
    if getattr(visual, "kind", None) == "face":
        return trimesh.visual.ColorVisuals(face_colors=np.asarray(visual.face_colors)[triangle_face])
    if isinstance(visual, trimesh.visual.TextureVisuals) and material is not None:
        return trimesh.visual.TextureVisuals(material=_copied(material))  # a material without UVs: kept as is
    return None


def _copied(material):
    """A copy of a trimesh material (and its image): shared, an edit of the result's would reach the input's."""
    return None if material is None else material.copy()


def _write_pyvista(mesh: MeshInput, vertices, normals, heights, subdivided):
    import pyvista as pv

    src = mesh.source
    if subdivided is None:
        out = src.copy(deep=True)
        out.points = vertices
    else:
        triangles, triangle_face, attributes = subdivided
        out = pv.PolyData.from_regular_faces(vertices, triangles)
        for key, values in attributes.items():
            if key.startswith("point_data/"):
                name = key.split("/", 1)[1]
                out.point_data[name] = _restore(values, src.point_data[name] if name in src.point_data.keys() else None)
        _warn_dropped("point data array", set(src.point_data.keys()) - set(out.point_data.keys())
                      - {"Normals", HEIGHT, _pyvista_height_name(src)})
        degenerate = int((np.diff(cell_arrays(src.GetPolys())[0]) < 3).sum())  # (no triangle: nothing to carry)
        _warn_dropped("cell kind", {kind for kind, n in (("lines", src.n_lines), ("vertices", src.n_verts),
                                                         ("polygons of under 3 points", degenerate)) if n})
        for name in src.cell_data.keys():
            values = np.asarray(src.cell_data[name])
            if len(values) == src.n_cells:  # pyvista lets an array fall out of step with the cells: not carried
                out.cell_data[name] = values[triangle_face]
        _warn_out_of_step("cell data array", set(src.cell_data.keys()) - set(out.cell_data.keys()))
        for name in src.field_data.keys():
            out.field_data[name] = np.array(src.field_data[name], copy=True)  # (pyvista would share the array)
    out.point_data["Normals"] = normals
    out.point_data.active_normals_name = "Normals"
    name = _height_name(src.point_data.keys(), _pyvista_height_name(src))
    out.point_data[name] = heights
    out.field_data[HEIGHT_KEY] = [name]
    if subdivided is not None:
        _carry_active_roles(src, out, name)
    return out


def _carry_active_roles(src, out, height_name: str) -> None:
    """The source's active scalars, vectors and texture coordinates, on a rebuilt (subdivided) PolyData.

    As a copy keeps them: its arrays are carried, but a new PolyData marks
    none of them as the UVs (texturing and writers then ignore them). Where
    the source has no active point scalars, the height is, as on a copy.
    """
    point, cell = src.point_data, src.cell_data
    uv = point.active_texture_coordinates_name
    if uv is not None and uv in out.point_data.keys():
        out.point_data.active_texture_coordinates_name = uv
    scalars = point.active_scalars_name
    out.point_data.active_scalars_name = scalars if scalars in out.point_data.keys() else height_name
    for data, source in ((out.point_data, point), (out.cell_data, cell)):
        vectors = source.active_vectors_name
        if vectors is not None and vectors in data.keys():
            data.active_vectors_name = vectors
    if cell.active_scalars_name is not None and cell.active_scalars_name in out.cell_data.keys():
        out.cell_data.active_scalars_name = cell.active_scalars_name


class HeightRenamedWarning(UserWarning):
    """The input has a ``height`` of its own (kept): the displacement's height is stored under another name."""


class SubdivisionWarning(UserWarning):
    """A new topology (subdivision, or vertices split at creases) left out per-vertex data it cannot carry
    (text, booleans) or cells that are not faces."""


def _warn_out_of_step(what: str, names: set) -> None:
    """One warning naming per-face data whose length is not the number of faces (a new topology cannot map it)."""
    names = sorted(str(n) for n in names)
    if names:
        warn(f"the new topology (subdivide / target_edge_length / crease_angle) leaves out the {what}"
             f"{'s' if len(names) > 1 else ''} {', '.join(repr(n) for n in names)}: "
             f"{'their lengths differ' if len(names) > 1 else 'its length differs'} from the number of faces",
             SubdivisionWarning)


def _warn_dropped(what: str, names: set) -> None:
    """One warning naming what a subdivision did not carry over (nothing when ``names`` is empty)."""
    names = sorted(str(n) for n in names if n is not None)
    if names:
        listed = ", ".join(repr(n) for n in names)
        warn(f"the new topology (subdivide / target_edge_length / crease_angle) leaves out the {what}"
             f"{'s' if len(names) > 1 else ''} {listed}: only numeric per-vertex data is carried to the new "
             "vertices, and only faces are kept", SubdivisionWarning)


def _pyvista_height_name(mesh) -> str | None:
    """The height attribute a previous displace() recorded on this PolyData, if any."""
    if HEIGHT_KEY not in mesh.field_data.keys():
        return None
    return str(np.asarray(mesh.field_data[HEIGHT_KEY]).reshape(-1)[0])
