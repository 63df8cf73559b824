"""Mesh files for the CLI: checks before any work, loading by extension, atomic saving.

OBJ -> OBJ without subdivision goes through :mod:`perlin_warp.obj`, which
keeps the file as written (vertex order, polygons, ``vt`` indices, groups,
materials, smoothing groups, comments, line endings) and replaces only ``v``
and ``vn`` (for a bump, only ``vn``: the ``v`` lines are copied). When the
topology changes (subdivision) or the formats differ, the mesh travels as a
trimesh.Trimesh (vertices split at UV seams, per-vertex UVs). OBJ -> OBJ with
subdivision then writes each input face's triangles where that face was, so
``usemtl`` / ``g`` / ``o`` / ``s`` and ``mtllib`` still apply
(:func:`perlin_warp.obj.subdivided_obj`); other formats are written by trimesh.
"""

from __future__ import annotations

import os
import secrets
import warnings
from dataclasses import dataclass

import numpy as np

from .errors import CliError, UsageError, raise_if_signalled

FORMATS = (".obj", ".ply", ".stl", ".off", ".glb")


def extension(path: str) -> str:
    ext = os.path.splitext(path)[1].lower()
    if ext not in FORMATS:
        shown = ext or "(none)"
        raise UsageError(f"unknown mesh format {shown} for {path!r} (supported: {' '.join(FORMATS)})")
    return ext


def check_input(path: str) -> None:
    """Fail early, with one sentence, on an input that cannot be a mesh file."""
    extension(path)
    if not os.path.exists(path):
        raise CliError(f"input file {path!r} does not exist")
    if os.path.isdir(path):
        raise CliError(f"input {path!r} is a directory, not a mesh file")
    if not os.path.isfile(path):  # the readers seek and map their input: a pipe or device cannot be read so
        raise CliError(f"input {path!r} is not a regular file (a pipe or a device): save it to a file first")
    if not os.access(path, os.R_OK):
        raise CliError(f"cannot read input file {path!r}: permission denied")
    if os.path.getsize(path) == 0:
        raise CliError(f"input file {path!r} is empty")


def check_output(path: str, input_path: str | None, force: bool, mesh: bool = True) -> None:
    """Fail before any work if ``path`` cannot be written, or would overwrite the input.

    ``mesh=False`` skips the mesh-format check (for PNG previews).
    """
    if mesh:
        extension(path)
    directory = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(directory):
        raise CliError(f"output directory {directory!r} does not exist")
    if not os.access(directory, os.W_OK):
        raise CliError(f"cannot write to output directory {directory!r}: permission denied")
    if os.path.isdir(path):
        raise CliError(f"output {path!r} is a directory")
    if os.path.exists(path) and not os.path.isfile(path):
        # The output replaces a file by renaming a finished one over it: that would swap out a device node
        # or a pipe (when run as root), not write into it.
        raise CliError(f"output {path!r} is not a regular file (a device, pipe or socket); name a file")
    if input_path is not None and os.path.exists(path) and os.path.samefile(path, input_path) and not force:
        raise UsageError(f"output {path!r} is the input file; refusing to overwrite it (use --force)")


@dataclass
class LoadedMesh:
    """A mesh file in memory: what :func:`perlin_warp.displace` gets, and how to write it back."""

    path: str
    mesh: object  # (vertices, triangles, normals) for faithful OBJ, else trimesh.Trimesh
    obj: object | None  # perlin_warp.obj.ObjFile when the OBJ is rewritten faithfully
    n_vertices: int
    n_faces: int
    # An OBJ read for a topology change: the file, and the face of each of the trimesh's triangles.
    source_obj: object | None = None
    triangle_face: np.ndarray | None = None
    # Whether reading it also looked at other files (a PLY's texture image, a glTF buffer): trimesh asked
    # its resolver for them.
    read_other_files: bool = False

    @property
    def vertices(self) -> np.ndarray:
        return self.mesh[0] if self.obj is not None else np.asarray(self.mesh.vertices)


def load(path: str, faithful_obj: bool) -> LoadedMesh:
    """Read ``path``; raise CliError with one sentence if it is not a usable mesh.

    OBJ files are always read with :mod:`perlin_warp.obj` (trimesh's OBJ
    reader is slow on large textured files). With ``faithful_obj`` the file
    will be written back as it was; otherwise (the topology will change) its
    vertices are split at UV seams into a trimesh.Trimesh with per-vertex UVs.
    """
    if extension(path) != ".obj":
        loaded = _load_trimesh(path)
        raise_if_signalled()  # a Ctrl-C that trimesh's lazy imports swallowed
        return loaded
    from ..obj import ObjError, read_obj, split_by_texcoords

    try:
        obj = read_obj(path)
    except ObjError as exc:
        raise CliError(str(exc)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CliError(f"cannot read {path!r}: {exc}") from None
    n_faces = len(obj.face_offsets) - 1
    if n_faces == 0:
        raise CliError(f"{path!r} has no faces: there is no surface to displace")
    if faithful_obj:
        triangles, _ = obj.triangles()
        return LoadedMesh(path, (obj.vertices, triangles, obj.vertex_normals()), obj, obj.n_vertices, n_faces)
    import trimesh

    vertices, triangles, texcoords, normals = split_by_texcoords(obj)
    visual = trimesh.visual.TextureVisuals(uv=texcoords[:, :2]) if texcoords is not None else None
    mesh = trimesh.Trimesh(vertices, triangles, vertex_normals=normals, visual=visual, process=False, validate=False)
    raise_if_signalled()
    return LoadedMesh(path, mesh, None, len(vertices), n_faces, source_obj=obj, triangle_face=obj.triangles()[1])


def _load_trimesh(path: str) -> LoadedMesh:
    import trimesh

    kind = extension(path)[1:].upper()
    resolver = _recording_resolver(path)
    try:
        with warnings.catch_warnings():
            # numpy's overflow warnings from casting a file's huge numbers: the value checks that follow
            # name the problem in one line.
            warnings.simplefilter("ignore", RuntimeWarning)
            loaded = trimesh.load(path, process=False, resolver=resolver)
        if isinstance(loaded, trimesh.Scene):
            if not loaded.geometry:
                raise CliError(f"cannot read {path!r}: no mesh in it (an empty, truncated or invalid {kind} file)")
            if not any(isinstance(g, trimesh.Trimesh) for g in loaded.geometry.values()):
                raise CliError(f"{path!r} holds no mesh with faces (a {kind} scene of {len(loaded.geometry)} "
                               "geometries: points or lines only)")
            loaded = loaded.to_mesh()
    except CliError:
        raise
    except Exception as exc:  # trimesh raises many kinds for malformed files
        raise CliError(f"cannot read {path!r}: not a valid {kind} mesh file ({type(exc).__name__}: {exc})") from None
    if isinstance(loaded, trimesh.PointCloud):
        raise CliError(f"{path!r} is a point cloud ({len(loaded.vertices)} points, no faces): there is no surface to displace")
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.vertices) == 0:
        raise CliError(f"{path!r} holds no vertices: there is no surface to displace")
    if len(loaded.faces) == 0:
        raise CliError(f"{path!r} has no faces: there is no surface to displace")
    return LoadedMesh(path, loaded, None, len(loaded.vertices), len(loaded.faces),
                      read_other_files=bool(resolver.asked))


def _recording_resolver(path: str):
    """The resolver trimesh makes for ``path`` (files beside it), noting in ``.asked`` every file asked for."""
    from trimesh.resolvers import FilePathResolver

    class Recording(FilePathResolver):
        def __init__(self, source, asked):
            super().__init__(source)
            self.asked = asked

        def get(self, name):
            self.asked.append(name)
            return super().get(name)

        def absolute(self, name):
            self.asked.append(name)
            return super().absolute(name)

        def keys(self):
            self.asked.append("*")
            return super().keys()

        def namespaced(self, namespace):
            return Recording(os.path.join(self.parent, namespace), self.asked)

    return Recording(path, [])


COLOUR_CHANNELS = {"red": 0, "green": 1, "blue": 2, "alpha": 3}


def vertex_mask(loaded: LoadedMesh, name: str) -> np.ndarray:
    """Per-vertex strength from the file: a vertex colour channel or a named vertex attribute, as float64 (n,).

    Colours stored as 0..255 integers are divided by 255 (OBJ ``v x y z r g b``
    colours are 0..1 already). Raises CliError naming what the file has.
    """
    key = name.lower()
    if loaded.obj is not None:
        extra = getattr(loaded.obj, "_v_extra", None)
        if key in COLOUR_CHANNELS and extra is not None and extra.shape[1] >= 3 and COLOUR_CHANNELS[key] < extra.shape[1]:
            values = extra[:, COLOUR_CHANNELS[key]]
            if np.isfinite(values).all():
                return values.astype(np.float64)
        raise CliError(f"{loaded.path!r} has no vertex colour {name!r} (OBJ colours are 'v x y z r g b' lines)")
    mesh = loaded.mesh
    if key in COLOUR_CHANNELS:
        if getattr(mesh.visual, "kind", None) != "vertex":
            raise CliError(f"{loaded.path!r} has no vertex colours to take {name!r} from")
        return np.asarray(mesh.visual.vertex_colors, dtype=np.float64)[:, COLOUR_CHANNELS[key]] / 255.0
    attributes = {k: v for k, v in mesh.vertex_attributes.items()}
    raw = mesh.metadata.get("_ply_raw", {}).get("vertex", {}).get("data")
    if raw is not None and getattr(raw, "dtype", None) is not None and raw.dtype.names:
        attributes.update({k: raw[k] for k in raw.dtype.names if k not in ("x", "y", "z")})
    elif isinstance(raw, dict):  # trimesh keeps an ASCII PLY's properties as a dict of arrays
        attributes.update({k: v for k, v in raw.items() if k not in ("x", "y", "z")})
    if name not in attributes:
        known = ", ".join(sorted(attributes)) or "none"
        raise CliError(f"{loaded.path!r} has no vertex attribute {name!r} (it has: {known}; or a colour channel: "
                       f"{', '.join(COLOUR_CHANNELS)})")
    values = np.asarray(attributes[name], dtype=np.float64).reshape(len(mesh.vertices), -1)
    if values.shape[1] != 1:
        raise CliError(f"vertex attribute {name!r} of {loaded.path!r} has {values.shape[1]} values per vertex, not 1")
    return values[:, 0]


def save(loaded: LoadedMesh, result, path: str, header: str, keep_positions: bool = False,
         mtllib_folder: str | None = None) -> tuple[int, int]:
    """Write ``result`` (from displace/bump on ``loaded.mesh``) to ``path`` atomically.

    ``keep_positions``: the result is a bump (positions unchanged), so a
    faithful OBJ keeps its ``v`` lines as written. ``mtllib_folder``: the
    folder an OBJ output is meant for when ``path`` is a staging copy (its
    ``mtllib`` paths are made relative to it; default ``path``'s folder).
    Returns (vertices, faces) written. The file appears complete or not at
    all: everything goes to a temporary file in the same directory first.
    """
    raise_if_signalled()
    if loaded.obj is not None and extension(path) == ".obj":
        from ..obj import write_obj

        n = loaded.n_vertices
        vertices = None if keep_positions else np.asarray(result.vertices)[:n]
        corner_normals = None
        if len(result.vertices) > n:
            # Split at creases: the input's vertices come first, in order; the copies only carry normals,
            # so the v lines stay as they were and each face corner takes its own vn.
            corner_normals = np.asarray(result.faces).reshape(-1)[_fan_corners(loaded.obj.face_offsets)]
        write_obj(path, loaded.obj, vertices, result.normals, header=header, corner_normals=corner_normals,
                  folder=mtllib_folder)
        return loaded.n_vertices, loaded.n_faces
    mesh = result
    if extension(path) == ".obj" and loaded.source_obj is not None:
        written = _save_subdivided_obj(loaded, mesh, path, header, mtllib_folder)
        if written is not None:
            return written
    if extension(path) == ".obj":
        # trimesh's OBJ export is slow on big meshes: our writer, triangles + per-vertex UVs.
        from ..obj import triangle_obj, write_obj

        uv = getattr(mesh.visual, "uv", None)
        write_obj(path, triangle_obj(mesh.vertices, mesh.faces, uv), mesh.vertices, mesh.vertex_normals, header=header)
        return len(mesh.vertices), len(mesh.faces)
    for name, values in (("vertices", mesh.vertices), ("normals", mesh.vertex_normals)):
        if not np.isfinite(np.asarray(values)).all():  # (the OBJ writer refuses them itself)
            raise CliError(f"the result's {name} are not all finite: nothing written to {path!r}")
    data = mesh.export(file_type=extension(path)[1:])
    raise_if_signalled()
    write_atomically(path, data if isinstance(data, bytes) else data.encode())
    return len(mesh.vertices), len(mesh.faces)


def _fan_corners(face_offsets: np.ndarray) -> np.ndarray:
    """For each polygon corner, its triangle corner (``3 t + slot``) in the fan triangulation.

    Polygon ``c0 .. c(k-1)`` becomes triangles ``(c0, cj, cj+1)``: ``c0`` is
    slot 0 of the first, ``cj`` (0 < j < k-1) slot 1 of triangle j-1, and
    ``c(k-1)`` slot 2 of the last (:func:`perlin_warp.polygons.fan_triangulate`).
    """
    offsets = np.asarray(face_offsets, dtype=np.int64)
    sizes = np.diff(offsets)
    first_triangle = np.concatenate([[0], np.cumsum(sizes - 2)[:-1]])
    j = np.arange(offsets[-1]) - np.repeat(offsets[:-1], sizes)
    k = np.repeat(sizes, sizes)
    triangle = np.repeat(first_triangle, sizes) + np.clip(j - 1, 0, k - 3)
    slot = np.where(j == 0, 0, np.where(j == k - 1, 2, 1))
    return 3 * triangle + slot


def _save_subdivided_obj(loaded: LoadedMesh, mesh, path: str, header: str,
                         mtllib_folder: str | None = None) -> tuple[int, int] | None:
    """Write a subdivided OBJ with the input's groups, materials and smoothing groups; None if not subdivided.

    Subdivision splits triangle ``f`` of the input into triangles
    ``f * 4**levels .. (f + 1) * 4**levels - 1`` (:attr:`perlin_warp.PreparedMesh.triangle_face`),
    so each output triangle's OBJ face follows from its index.
    """
    from ..obj import subdivided_obj, write_obj

    faces = np.asarray(mesh.faces)
    m = len(loaded.triangle_face)
    ratio = len(faces) // m if m else 0
    if ratio < 1 or ratio * m != len(faces) or ratio & (ratio - 1) or (ratio.bit_length() - 1) % 2:
        return None  # not a 4**levels split of the input's triangles
    triangle_face = loaded.triangle_face[np.arange(len(faces)) // ratio]
    uv = getattr(mesh.visual, "uv", None)
    obj = subdivided_obj(loaded.source_obj, mesh.vertices, faces, triangle_face, uv)
    write_obj(path, obj, mesh.vertices, mesh.vertex_normals, header=header, folder=mtllib_folder)
    return len(mesh.vertices), len(faces)


def write_atomically(path: str, data: bytes) -> None:
    """Write ``data`` to a temporary file beside ``path``, then rename it over ``path``.

    The file gets the mode a plain ``open(path, "wb")`` would leave
    (:func:`perlin_warp.obj_write.open_replacement`).
    """
    directory = os.path.dirname(os.path.abspath(path))
    tmp = os.path.join(directory, f".perlin-warp-{secrets.token_hex(6)}.tmp")
    from ..obj_write import open_replacement

    fd = open_replacement(tmp, path)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
