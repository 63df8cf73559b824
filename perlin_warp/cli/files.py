"""Mesh files for the CLI: checks before any work, loading by extension, atomic saving.

OBJ -> OBJ without subdivision goes through :mod:`perlin_warp.obj`, which
keeps the file as written (vertex order, polygons, ``vt`` indices, groups,
materials, smoothing groups, comments, line endings) and replaces only ``v``
and ``vn`` (for a bump, only ``vn``: the ``v`` lines are copied). When the
topology changes (subdivision) or the formats differ, the mesh travels as a
trimesh.Trimesh (vertices split at UV seams, per-vertex UVs). OBJ -> OBJ with
subdivision then writes each input face's triangles where that face was, so
``usemtl`` / ``g`` / ``o`` / ``s`` and ``mtllib`` still apply
(:func:`perlin_warp.obj.subdivided_obj`), and the numbers after x y z on
``v`` lines (colours) are interpolated to the new vertices (:data:`OBJ_V_EXTRA`). OFF and PLY are written by
:mod:`perlin_warp.cli.mesh_formats` (OFF coordinates that read back exactly;
PLY positions in the input's precision, and a PLY input's own properties kept
while its topology is), STL and GLB by trimesh (a GLB's COLOR_0 then as finely as
the input held its colours: :mod:`perlin_warp.cli.glb_write`).
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import secrets
import urllib.parse
import warnings
from dataclasses import dataclass

import numpy as np

from ..file_targets import NotAFileError, OtherFormatError, checked_target, replaced_file, same_file, unwritable_reason
from .errors import CliError, UsageError, raise_if_signalled
from .glb_check import faceless_primitives, glb_problem
from .glb_read import trimesh_readable
from .off_read import (give_off_face_colours, off_header, off_polygons, off_variant, off_without_comments,
                       read_coff_colours, read_off_face_colours, read_off_rows, read_plain_off, rgba,
                       rows_after_counts)
from .ply_check import header_problem
from .ply_rows import row_problem
from .ply_header import header_lines, readable_ply, relinked, texture_files
from .ply_lists import load_polygons

FORMATS = (".obj", ".ply", ".stl", ".off", ".glb")

# The numbers after x y z on an OBJ's v lines (colours), carried through a topology change as a vertex
# attribute of the loaded trimesh, so that subdivision interpolates them in float64 like the positions
# (trimesh's colours are 0..255 bytes); an OBJ output writes them back, a PLY output takes its colours
# from them beside texture coordinates (a trimesh holds one or the other), no output sees the attribute.
OBJ_V_EXTRA = "_perlin_warp_obj_v_extra"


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


def check_output(path: str, input_path: str | None, force: bool, mesh: bool = True, others=(), what: str = "output"
                 ) -> None:
    """Fail before any work if ``path`` cannot be written, or would overwrite the input.

    ``mesh=False`` skips the mesh-format check (for PNG previews). A
    symbolic link is checked as the file it names, which is what is written
    (:func:`perlin_warp.file_targets.replaced_file`). ``others``: ``(name,
    path)`` of files the output must never replace (a picture must not land
    on the input or on OUT through a link), ``--force`` or not. ``what``
    names the file in the messages (``"--preview image"``).
    """
    if mesh:
        extension(path)
    try:
        target = replaced_file(path)
    except OSError as exc:
        raise CliError(f"cannot write {path!r}: {exc.strerror}") from None
    named = f"{what} {path!r}" if target == path else f"{what} {path!r} (a link to {target!r})"
    directory = os.path.dirname(os.path.abspath(target))
    if not os.path.isdir(directory):
        raise CliError(f"{named}: its directory {directory!r} does not exist")
    if not os.access(directory, os.W_OK):
        raise CliError(f"cannot write to the {what}'s directory {directory!r}: {unwritable_reason(directory)}")
    if os.path.isdir(target):
        raise CliError(f"{named} is a directory")
    try:
        checked_target(path)
    except NotAFileError:
        # The output replaces a file by renaming a finished one over it: that would swap out a device node
        # or a pipe (when run as root), not write into it.
        raise CliError(f"{named} is not a regular file (a device, pipe or socket); name a file") from None
    except OtherFormatError as exc:  # (a usage error: another name fixes it)
        raise UsageError(str(exc)) from None
    if input_path is not None and os.path.exists(target) and os.path.samefile(target, input_path) and not force:
        raise UsageError(f"{named} is the input file; refusing to overwrite it (use --force)")
    for name, other in others:
        if other is not None and same_file(path, other):
            raise UsageError(f"{named} is {name} {other!r}: name another file")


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
    # The float type of the file's positions, which a PLY output writes them in: float64 for text (OBJ,
    # OFF) and double PLY, float32 for STL, glTF and float PLY.
    vertex_dtype: np.dtype = np.dtype(np.float64)
    # An OBJ read for a topology change, with numbers after x y z on its v lines (colours): for each of the
    # trimesh's vertices (split at UV seams), the v line it comes from (-1: used by no triangle).
    source_vertex: np.ndarray | None = None
    # A PLY's own numbers carried to a new topology as the mesh's attributes: ``(element, name)`` pairs
    # (:func:`perlin_warp.cli.ply_carry.carry_ply_properties`).
    carried: tuple = ()
    # What reading the file merged or left out, in words: one warning line each, at every job.
    notes: tuple = ()
    # A GLB's or a COFF's float vertex colours as written (n, 3|4) float64 in 0..1, one row per vertex (trimesh's
    # are bytes).
    colour_fractions: np.ndarray | None = None
    # The glTF component type a GLB's COLOR_0 was stored as (5126 float, 5121 / 5123 normalized bytes / shorts).
    colour_type: int | None = None
    # The materials a GLB's primitives use, in words (only a GLB output writes them), else None.
    materials: str | None = None
    # A PLY's own comment and obj_info header lines (:mod:`perlin_warp.cli.ply_header`), for a PLY output.
    ply_header: tuple = ()
    # A PLY or an OFF of polygons (faces of more than 3 corners): the file's face row of each of the mesh's
    # triangles (:mod:`perlin_warp.cli.polygon_files`, :mod:`perlin_warp.cli.ply_lists`), else None.
    face_row: np.ndarray | None = None
    # An OFF of polygons (trimesh split them): the file's face rows, each an int array of vertex indices,
    # which an OFF output of its topology writes back as they are. Else None.
    off_polygons: list | None = None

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
    from ..obj import ObjError, read_obj
    from ..obj_file import split_with_sources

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

    vertices, triangles, texcoords, normals, triangle_face, source_v = split_with_sources(obj)
    source_vertex = None if obj._v_extra is None else source_v
    visual = _texture_coordinates(texcoords[:, :2]) if texcoords is not None else None
    if visual is None and source_vertex is not None:
        visual = _obj_colours(obj._v_extra, source_vertex)
    mesh = trimesh.Trimesh(vertices, triangles, vertex_normals=normals, visual=visual, process=False, validate=False)
    if source_vertex is not None:
        extra = obj._v_extra[np.maximum(source_vertex, 0)]
        extra[source_vertex < 0] = np.nan  # (in no triangle: written with no numbers)
        mesh.vertex_attributes[OBJ_V_EXTRA] = extra
    raise_if_signalled()
    return LoadedMesh(path, mesh, None, len(vertices), n_faces, source_obj=obj, triangle_face=triangle_face,
                      source_vertex=source_vertex)


def _obj_colours(extra: np.ndarray, source_vertex: np.ndarray):
    """``v x y z r g b [a]`` colours as trimesh vertex colours of the split vertices; None unless every line has them in 0..1."""
    import trimesh

    colours = extra[np.maximum(source_vertex, 0)]
    return trimesh.visual.ColorVisuals(vertex_colors=colours) if _are_colours(colours) else None


def _are_colours(numbers: np.ndarray) -> bool:
    """Whether an OBJ's numbers after x y z, (n, k), are colours: ``r g b [a]``, every one finite in 0..1."""
    return numbers.shape[1] in (3, 4) and bool(np.isfinite(numbers).all() and (numbers >= 0).all()
                                               and (numbers <= 1).all())


@contextlib.contextmanager
def _trimesh_logs_dropped():
    """trimesh's log records dropped while it reads a file (a command's process: its logging is ours).

    trimesh logs what it could not make of a file ("unable to convert
    colors!") as warnings, which Python prints on stderr without a handler:
    a second line beside the command's one, in words of trimesh's.
    """
    logger = logging.getLogger("trimesh")
    handler = logging.NullHandler()
    propagate = logger.propagate
    logger.addHandler(handler)
    logger.propagate = False
    try:
        yield
    finally:
        logger.propagate = propagate
        logger.removeHandler(handler)


def _load_trimesh(path: str) -> LoadedMesh:
    import trimesh

    kind = extension(path)[1:].upper()
    resolver = _recording_resolver(path)
    merged, textured, face_row, notes, plain = 1, 0, None, [], None
    try:
        with warnings.catch_warnings(), _trimesh_logs_dropped():
            # numpy's overflow warnings from casting a file's huge numbers: the value checks that follow
            # name the problem in one line.
            warnings.simplefilter("ignore", RuntimeWarning)
            if kind == "PLY" and (problem := header_problem(path) or row_problem(path)) is not None:
                raise CliError(f"cannot read {path!r}: not a valid PLY file: {problem}")
            if kind == "GLB" and (problem := glb_problem(path)) is not None:
                raise CliError(f"cannot read {path!r}: {problem}")
            own = load_polygons(path, resolver) if kind == "PLY" else None  # (polygons trimesh misreads or fans)
            if own is not None:
                loaded, face_row = own
            elif kind == "OFF":
                refusal, variant_left_out = off_variant(path)
                if refusal is not None:
                    raise CliError(f"cannot read {path!r}: {refusal}")
                notes += [f"the {what} of {path!r} are left out: the OFF reader takes positions, faces and COFF "
                          "colours" for what in variant_left_out]
                text = off_without_comments(path)
                plain = read_plain_off(text)
                if plain is not None:  # (numpy's compiled reader; trimesh splits every line in Python)
                    loaded = trimesh.Trimesh(plain.vertices, trimesh.geometry.triangulate_quads(plain.faces),
                                             process=False)
                else:  # (colours, polygons of several sizes, counts on the keyword's line ...)
                    loaded = trimesh.Trimesh(*read_off_rows(text), process=False)
            elif kind == "GLB" and (readable := trimesh_readable(path, notes)) is not None:
                # (its sparse accessors, quantised and transformed texture coordinates, which trimesh misreads,
                # made plain)
                loaded = trimesh.load(io.BytesIO(readable), file_type="glb", process=False, resolver=resolver)
            elif kind == "PLY" and (readable := readable_ply(path)) is not None:  # (a header comment not in UTF-8)
                loaded = trimesh.load(readable, file_type="ply", process=False, resolver=resolver)
            else:
                loaded = trimesh.load(path, process=False, resolver=resolver)
        if isinstance(loaded, trimesh.Scene):
            if not loaded.geometry and kind == "GLB" and (drawn := faceless_primitives(path)) is not None:
                raise CliError(f"{path!r} holds no mesh with faces (its primitives are {drawn}): there is no surface "
                               "to displace")
            if not loaded.geometry:
                raise CliError(f"cannot read {path!r}: no mesh in it (an empty, truncated or invalid {kind} file)")
            if not any(isinstance(g, trimesh.Trimesh) for g in loaded.geometry.values()):
                raise CliError(f"{path!r} holds no mesh with faces (a {kind} scene of {len(loaded.geometry)} "
                               "geometries: points or lines only)")
            placed = _placed_meshes(loaded)
            merged, textured = len(placed), sum(getattr(g.visual, "uv", None) is not None for g in placed)
            with warnings.catch_warnings():  # (numpy's, of a NaN transform: the value checks name the problem)
                warnings.simplefilter("ignore", RuntimeWarning)
                loaded = loaded.to_mesh()  # (each placed by its node's transform)
    except CliError:
        raise
    except Exception as exc:  # trimesh raises many kinds for malformed files
        raise CliError(f"cannot read {path!r}: not a valid {kind} mesh file ({type(exc).__name__}: {exc})") from None
    if isinstance(loaded, trimesh.PointCloud):
        raise CliError(f"{path!r} is a point cloud ({len(loaded.vertices)} points, no faces): there is no surface to displace")
    if not isinstance(loaded, trimesh.Trimesh):  # (a Path3D: an edges-only PLY, lines of an OBJ read by trimesh)
        raise CliError(f"{path!r} holds lines or points but no faces: there is no surface to displace")
    if len(loaded.vertices) == 0:
        raise CliError(f"{path!r} holds no vertices: there is no surface to displace")
    if plain is None:
        polygons = _check_declared_rows(path, kind, loaded)
    else:  # (its counts are the rows it read; its polygons those rows, where they are not triangles)
        polygons = plain.faces if plain.faces.shape[1] > 3 else None
    coff_fractions, off_face_colours = None, None
    if kind == "OFF" and getattr(loaded.visual, "kind", None) is None:
        coff_fractions = read_coff_colours(path, loaded, notes)
    if kind == "OFF":
        counts = off_header(path)[1]
        off_face_colours, only_triangles = read_off_face_colours(path, counts, notes)
        if off_face_colours is not None and not only_triangles and polygons is None:
            # (rows of other than 3 corners, as many triangles as rows all the same: which colour is whose)
            polygons = off_polygons(path, counts)
    if len(loaded.faces) == 0:
        raise CliError(f"{path!r} has no faces: there is no surface to displace")
    _unreadable_images_dropped(path, loaded, notes)
    if kind == "PLY":
        _ply_texture_material(loaded)
    if (kind == "PLY" and own is None) or polygons is not None and len(polygons):
        from .polygon_files import retriangulated, retriangulated_ply

        # (trimesh fanned the polygons from their first corners)
        face_row = retriangulated(loaded, polygons) if polygons is not None else retriangulated_ply(loaded)
    if merged > 1:
        notes.append(f"{path!r} holds {merged} meshes: they are displaced and written as one mesh (merged, each placed "
                     "by its node's transform)")
    if kind == "PLY":
        from .polygon_files import ply_face_lists, short_face_rows

        short = short_face_rows(ply_face_lists(loaded))
    else:
        short = sum(len(p) < 3 for p in polygons) if isinstance(polygons, list) else 0
    if short:
        kept = " of the surface (a PLY output keeps the rows as written)" if kind == "PLY" else ""
        notes.append(f"{path!r} has {short} face row{'s' if short > 1 else ''} of fewer than 3 corners (lines, "
                     f"points): left out{kept}")
    if own is None:  # (ply_lists gave its triangles their faces' numbers itself)
        _face_data_on_triangles(path, loaded, face_row, _file_face_rows(path, kind, loaded), notes)
    if off_face_colours is not None:
        give_off_face_colours(path, loaded, off_face_colours, None if only_triangles else face_row, only_triangles,
                               notes)
    facts = _glb_extras(path, loaded, notes) if kind == "GLB" else None
    if textured and getattr(loaded.visual, "uv", None) is None:
        # (trimesh merges texture visuals only with texture visuals: else every mesh's become colours)
        notes.append(f"the texture coordinates and materials of {path!r} are left out: only {textured} of its {merged} "
                     "meshes have them as read, and the one mesh they are merged into cannot keep them for some")
    return LoadedMesh(path, loaded, None, len(loaded.vertices), len(loaded.faces),
                      read_other_files=bool(resolver.asked), vertex_dtype=_vertex_dtype(path, loaded),
                      notes=tuple(notes), colour_fractions=coff_fractions if facts is None else facts.colours,
                      colour_type=None if facts is None else facts.colour_type,
                      materials=None if facts is None else facts.materials,
                      ply_header=header_lines(path) if kind == "PLY" else (),
                      face_row=face_row if kind in ("PLY", "OFF") else None,
                      off_polygons=polygons if kind == "OFF" and face_row is not None and not short else None)


def _placed_meshes(scene) -> list:
    """The meshes (with faces) ``scene`` places: a Trimesh geometry once per node instance of it."""
    import trimesh

    return [g for node in scene.graph.nodes_geometry
            if isinstance(g := scene.geometry.get(scene.graph[node][1]), trimesh.Trimesh)]


def _glb_extras(path: str, mesh, notes: list):
    """A GLB's :class:`~perlin_warp.cli.glb_read.GlbFacts`, and on ``mesh`` what trimesh lost of them.

    trimesh loses COLOR_0 beside a texture and TEXCOORD_0 without a material
    (:mod:`perlin_warp.cli.glb_read`). The texture coordinates become the
    mesh's texture visual; colours beside them the ``color`` attribute its
    PLY reader files colours under beside texture coordinates
    (:func:`vertex_colours`; a colour visual the texture replaces moves
    there too). Each that cannot be read here adds a note.
    """
    from .glb_read import COLOURS_OUTSIDE, glb_facts

    facts = glb_facts(path, len(mesh.vertices))
    if facts.texcoord_problem is not None:
        notes.append(f"the TEXCOORD_0 texture coordinates of {path!r} are left out: {facts.texcoord_problem}")
    elif facts.texcoords is not None and getattr(mesh.visual, "uv", None) is None:
        colours = vertex_colours(mesh)
        mesh.visual = _texture_coordinates(facts.texcoords)
        if colours is not None:
            mesh.vertex_attributes["color"] = rgba(colours)
    if vertex_colours(mesh) is not None:  # (trimesh kept them, as bytes)
        if facts.problem == COLOURS_OUTSIDE:
            notes.append(f"the COLOR_0 vertex colours of {path!r} are clamped to 0..1: {facts.problem} (glTF's "
                         "colours lie in 0..1)")
        return facts
    if facts.problem is not None:
        notes.append(f"the COLOR_0 vertex colours of {path!r} are left out: {facts.problem}")
    elif facts.colours is not None:
        mesh.vertex_attributes["color"] = rgba(np.rint(facts.colours * 255.0))
    return facts


def _texture_coordinates(uv: np.ndarray):
    """A texture visual holding ``uv`` and no material of substance (glTF's defaults).

    trimesh's own default is a grey material with a made-up 2x2 grey
    texture: a GLB output showed the mesh dark grey (its colours times
    0.16) where the input had no material.
    """
    import trimesh

    return trimesh.visual.TextureVisuals(uv=uv, material=trimesh.visual.material.PBRMaterial())


_IMAGE_SLOTS = ("image", "baseColorTexture", "metallicRoughnessTexture", "normalTexture", "occlusionTexture",
                "emissiveTexture")


def _unreadable_images_dropped(path: str, mesh, notes: list) -> None:
    """Leave out (said in ``notes``) the texture images of ``mesh``'s material that cannot be decoded.

    PIL reads an image's header when it opens it and its pixels when they
    are first used: a texture cut short (a partial copy) passed the load and
    failed later in any output, a GLB or an OFF alike, as an internal error
    naming no file. They are decoded here; the mesh keeps its texture
    coordinates.
    """
    material = getattr(getattr(mesh, "visual", None), "material", None)
    for slot in _IMAGE_SLOTS:
        image = getattr(material, slot, None)
        if image is None or not hasattr(image, "load"):
            continue
        try:
            image.load()
        except Exception as exc:  # (PIL raises OSError, SyntaxError, ValueError ... for a broken file)
            setattr(material, slot, None)
            named = getattr(image, "filename", "")
            if not named and extension(path) == ".ply":
                named = (texture_files(header_lines(path))[:1] or [""])[0]
            what = f"texture image {named!r}" if named else "a texture image"
            notes.append(f"the {what} of {path!r} cannot be read ({type(exc).__name__}: {exc}): it is left out, the "
                         "texture coordinates kept")


def _file_face_rows(path: str, kind: str, mesh) -> int | None:
    """The face rows a PLY's or an OFF's header declares (None for other files, or unknown)."""
    if kind == "PLY":
        length = ((mesh.metadata.get("_ply_raw") or {}).get("face") or {}).get("length")
        return length if isinstance(length, int) else None
    if kind == "OFF":
        counts = off_header(path)[1]
        return None if counts is None else counts[1]
    return None


def _face_data_on_triangles(path: str, mesh, face_row: np.ndarray | None, rows: int | None, notes: list) -> None:
    """Give each triangle its polygon's colour and face attributes: trimesh keeps one per file row as it splits polygons.

    Those rows are the polygons', not the triangles' (two quads: two
    colours for four triangles; a quad and a row of 2 corners: two colours
    for two triangles, the second the wrong one), which every writer and the
    subdivision then read as the triangles'. With ``face_row`` (each
    triangle's row of the file's ``rows``) they are repeated per triangle;
    without it colours that are not one per triangle are left out, said in
    ``notes`` (attributes stay, and are said to be out of step where they
    are carried).
    """
    import trimesh

    faces = len(mesh.faces)
    mapped = face_row is not None and len(face_row) == faces and rows is not None and (
        not faces or int(face_row.max()) < rows)
    for name, values in list(mesh.face_attributes.items()):
        if mapped and len(values) == rows:
            mesh.face_attributes[name] = np.asarray(values)[face_row]
    visual = mesh.visual
    if getattr(visual, "kind", None) != "face":
        return
    colours = np.asarray(visual.face_colors)
    if mapped and len(colours) == rows:
        mesh.visual = trimesh.visual.ColorVisuals(mesh=mesh, face_colors=colours[face_row])
        return
    if face_row is None and len(colours) == faces:
        return  # (the file's rows are the triangles)
    mesh.visual = trimesh.visual.ColorVisuals(mesh=mesh)
    notes.append(f"the face colours of {path!r} are left out: its {len(colours)} polygons could not be matched to the "
                 f"{faces} triangles they were split into")


def _ply_texture_material(mesh) -> None:
    """Give a PLY's texture visual the material the file states: its ``TextureFile`` image, else glTF's defaults.

    A PLY holds no material, only a texture's name: trimesh makes it a
    SimpleMaterial of its default grey diffuse 0.4 (and glossiness), with a
    made-up 2x2 grey image where the file names none or it cannot be read.
    A GLB output wrote that as ``baseColorFactor`` 0.4: the texture shown
    at 40 % (or the mesh dark grey), as :func:`_texture_coordinates` says
    of trimesh's default material.
    """
    import trimesh

    material = getattr(mesh.visual, "material", None)
    if not isinstance(material, trimesh.visual.material.SimpleMaterial) or mesh.visual.kind != "texture":
        return
    # PIL names the format of an image it read from a file; trimesh's made-up one is built from an array.
    image = material.image if getattr(material.image, "format", None) else None
    mesh.visual.material = trimesh.visual.material.PBRMaterial(baseColorTexture=image)


def _check_declared_rows(path: str, kind: str, loaded) -> list | None:
    """CliError when the file's header declares more rows than trimesh read (a truncated ASCII PLY or OFF).

    Returns an OFF's polygons (lists of vertex indices) when trimesh split
    them into triangles, else None.

    trimesh reads such a file as the rows it found, and a text cut short in
    a row of many properties as garbage: the command wrote a partial mesh
    and exited 0. A PLY's every element is compared with its header
    (``_ply_raw``, trimesh's record of what it read); an OFF's vertices and
    faces with its counts line (the faces of a file of polygons, which
    trimesh splits into triangles, as its face rows counted here, each with
    as many indices as it says).
    """
    declared, polygons = [], None
    if kind == "PLY":
        for name, element in (loaded.metadata.get("_ply_raw") or {}).items():
            data = element.get("data") if isinstance(element, dict) else None
            length = element.get("length") if isinstance(element, dict) else None
            if isinstance(data, dict) and data and isinstance(length, int):
                declared.append((name, length, min(len(v) for v in data.values())))
    elif kind == "OFF":
        _, counts = off_header(path)
        if counts is not None:
            declared.append(("vertex", counts[0], len(loaded.vertices)))
            # trimesh splits polygons into triangles: then its face count says nothing of the rows read.
            if len(loaded.faces) != counts[1]:
                polygons = off_polygons(path, counts)
            declared.append(("face", counts[1], len(loaded.faces) if polygons is None else len(polygons)))
    for name, length, read in declared:
        if read < length:
            what = {"vertex": "vertices", "face": "faces"}.get(name, f"'{name}' rows")
            counted = ""
            if kind == "OFF" and len(declared) == 2:
                # (an OFF short of a vertex row reads its first face row as a vertex: its faces come out short)
                rows, total = rows_after_counts(path), declared[0][1] + declared[1][1]
                if rows is not None and rows < total:
                    counted = f": {rows} rows follow its counts, not the {total} they declare"
            raise CliError(f"cannot read {path!r}: its header declares {length} {what} but only {read} could be "
                           f"read (a truncated or invalid {kind} file{counted})")
    if kind == "PLY":
        from .ply_last_row import cut_short_row

        cut = cut_short_row(path)
        if cut is not None:
            raise CliError(f"cannot read {path!r}: it ends inside its last '{cut}' row, which holds fewer numbers than "
                           "its header and its count say (a truncated PLY file)")
    return polygons


def _vertex_dtype(path: str, mesh) -> np.dtype:
    """The float type ``path`` holds its positions in (trimesh reads all of them as float64)."""
    kind = extension(path)
    if kind == ".off":
        return np.dtype(np.float64)  # text
    if kind != ".ply":
        return np.dtype(np.float32)  # STL and glTF positions are float32
    spelled = mesh.metadata.get("_ply_raw", {}).get("vertex", {}).get("properties", {})
    try:
        types = [np.dtype(spelled[name]) for name in ("x", "y", "z")]
    except (KeyError, TypeError):
        return np.dtype(np.float32)
    # float32 holds float and the small integer types exactly; double, int and int64 need float64.
    return np.dtype(np.float64) if np.result_type(np.float32, *types).itemsize >= 8 else np.dtype(np.float32)


def _recording_resolver(path: str):
    """The resolver trimesh makes for ``path`` (files beside it), noting in ``.asked`` every file asked for."""
    from trimesh.resolvers import FilePathResolver

    class Recording(FilePathResolver):
        def __init__(self, source, asked):
            super().__init__(source)
            self.asked = asked

        def get(self, name):
            self.asked.append(name)
            try:
                return super().get(name)
            except FileNotFoundError:
                # (a glTF uri is percent-encoded, 'my%20buffer.bin', which trimesh looks for as written)
                plain = urllib.parse.unquote(name)
                if plain == name:
                    raise
                return super().get(plain)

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


def nonfinite_texture_coordinates(loaded: LoadedMesh) -> int:
    """How many texture coordinates of ``loaded`` hold NaN or infinity (an OBJ's ``vt`` rows, a mesh's UVs).

    They are not positions, so nothing refuses them: an output that holds
    texture coordinates carries them (an OBJ's ``vt`` lines copied, or
    interpolated by a subdivision), and the command says so.
    """
    obj = loaded.obj if loaded.obj is not None else loaded.source_obj
    rows = obj.texcoords if obj is not None else getattr(getattr(loaded.mesh, "visual", None), "uv", None)
    if rows is None or np.ndim(rows) != 2 or not np.size(rows):
        return 0
    return int((~np.isfinite(np.asarray(rows, dtype=np.float64))).any(axis=1).sum())


def vertex_mask(loaded: LoadedMesh, name: str) -> np.ndarray:
    """Per-vertex strength from the file: a vertex colour channel or a named vertex attribute, as float64 (n,).

    One value per vertex of ``loaded.mesh``. Colours stored as 0..255
    integers are divided by 255 (OBJ ``v x y z r g b`` colours, a PLY's
    float colours and a GLB's COLOR_0 are read as written, in 0..1, an OBJ's
    also when it was split at UV seams for a topology change). Raises CliError
    naming what the file has.
    """
    key = name.lower()
    obj = loaded.obj if loaded.obj is not None else loaded.source_obj
    if obj is not None:
        extra = getattr(obj, "_v_extra", None)
        if key in COLOUR_CHANNELS and extra is not None and extra.shape[1] >= 3 and COLOUR_CHANNELS[key] < extra.shape[1]:
            values = extra[:, COLOUR_CHANNELS[key]].astype(np.float64)
            if np.isfinite(values).all():
                if loaded.obj is None:  # the vertices were split at UV seams: each copy takes its v line's value
                    source = loaded.source_vertex
                    values = np.where(source >= 0, values[np.maximum(source, 0)], 0.0)
                return values
        raise CliError(f"{loaded.path!r} has no vertex colour {name!r} (OBJ colours are 'v x y z r g b' lines)")
    mesh = loaded.mesh
    if key in COLOUR_CHANNELS:
        exact = _float_ply_channel(loaded, key)
        fractions = loaded.colour_fractions  # (a GLB's COLOR_0 as written)
        if exact is None and fractions is not None and COLOUR_CHANNELS[key] < fractions.shape[1]:
            exact = fractions[:, COLOUR_CHANNELS[key]]
        if exact is not None:
            return exact
        colours = vertex_colours(mesh)
        if colours is None or COLOUR_CHANNELS[key] >= colours.shape[1]:
            raise CliError(f"{loaded.path!r} has no vertex colours to take {name!r} from")
        return colours[:, COLOUR_CHANNELS[key]].astype(np.float64) / 255.0
    attributes = {k: v for k, v in mesh.vertex_attributes.items()}
    source, one_for_one = ply_source(mesh)
    vertex = next((e for e in source if e.name == "vertex"), None)
    properties = {p.name: p for p in vertex.properties if p.name not in ("x", "y", "z")} if vertex else {}
    if name in properties and name not in attributes:
        if not one_for_one:
            raise CliError(f"{loaded.path!r}: its vertices were split at texture seams when read, so its vertex "
                           f"attribute {name!r} no longer matches them (a colour channel still does)")
        if properties[name].values is None:
            raise CliError(f"vertex attribute {name!r} of {loaded.path!r} is a list of varying length, not one value")
        attributes[name] = properties[name].values
    if name not in attributes:
        attributes.update(properties)  # (for the names only)
        known = ", ".join(sorted(attributes)) or "none"
        raise CliError(f"{loaded.path!r} has no vertex attribute {name!r} (it has: {known}; or a colour channel: "
                       f"{', '.join(COLOUR_CHANNELS)})")
    values = np.asarray(attributes[name], dtype=np.float64).reshape(len(mesh.vertices), -1)
    if values.shape[1] != 1:
        raise CliError(f"vertex attribute {name!r} of {loaded.path!r} has {values.shape[1]} values per vertex, not 1")
    return values[:, 0]


def _float_ply_channel(loaded: LoadedMesh, key: str) -> np.ndarray | None:
    """A PLY's float or 16-bit colour property ``key`` in 0..1 as read (trimesh rounds colours to bytes); None otherwise.

    A ushort channel divided by 65535. Only when the file's vertex rows are
    the loaded mesh's vertices, one for one.
    """
    source, one_for_one = ply_source(loaded.mesh)
    vertex = next((e for e in source if e.name == "vertex"), None)
    prop = vertex.get(key) if vertex is not None and one_for_one else None
    if prop is None or prop.values is None or prop.values.ndim != 1 or prop.values.dtype not in (
            np.float32, np.float64, np.uint16):
        return None
    values = prop.values.astype(np.float64) / (65535.0 if prop.values.dtype == np.uint16 else 1.0)
    if not np.isfinite(values).all():
        raise CliError(f"{loaded.path!r}: its vertex colour {key!r} has NaN or infinite values")
    return values


def ply_source(mesh) -> tuple[list, bool]:
    """A PLY input's elements (:func:`perlin_warp.cli.mesh_formats.read_ply_elements`; [] for other files),
    and whether its vertex rows are ``mesh``'s vertices, one for one.

    When trimesh split the vertices at texture seams as it read them (a PLY
    with per-face UVs), the elements are renumbered to its vertices where
    they can be (:func:`perlin_warp.cli.mesh_formats.split_at_seams`), and
    are then one for one too.
    """
    from .mesh_formats import read_ply_elements, split_at_seams

    raw = getattr(mesh, "metadata", {}).get("_ply_raw")
    if not raw:
        return [], False
    source = read_ply_elements(raw)
    vertex = next((e for e in source if e.name == "vertex"), None)
    columns = [vertex.get(c) for c in ("x", "y", "z")] if vertex is not None else [None]
    if (not any(c is None or c.values is None or c.values.ndim != 1 for c in columns)
            and vertex.size == len(mesh.vertices)
            and np.array_equal(np.stack([c.values for c in columns], axis=1).astype(np.float64),
                               np.asarray(mesh.vertices))):
        return source, True
    split = split_at_seams(source, mesh.vertices, mesh.faces)
    return (split, True) if split is not None else (source, False)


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
            corner_normals = np.asarray(result.faces).reshape(-1)[loaded.obj.corner_slots()]
        write_obj(path, loaded.obj, vertices, result.normals, header=header, corner_normals=corner_normals,
                  folder=mtllib_folder)
        return loaded.n_vertices, loaded.n_faces
    v_extra = result.vertex_attributes.pop(OBJ_V_EXTRA, None)  # (no other format writes it)
    try:
        return _save_mesh(loaded, result, path, header, mtllib_folder, v_extra)
    finally:
        if v_extra is not None:
            result.vertex_attributes[OBJ_V_EXTRA] = v_extra  # the result stays as it was


def _save_mesh(loaded: LoadedMesh, mesh, path: str, header: str, mtllib_folder: str | None,
               v_extra: np.ndarray | None) -> tuple[int, int]:
    """:func:`save` of a trimesh result; ``v_extra``: the OBJ numbers after x y z of its vertices, if any."""
    if extension(path) == ".obj" and loaded.source_obj is not None:
        written = _save_subdivided_obj(loaded, mesh, path, header, mtllib_folder, v_extra)
        if written is not None:
            return written
    if extension(path) == ".obj":
        # trimesh's OBJ export is slow on big meshes: our writer, triangles + per-vertex UVs (and colours).
        from ..obj import triangle_obj, write_obj

        uv = getattr(mesh.visual, "uv", None)
        if v_extra is None:
            v_extra = _obj_colour_numbers(mesh)
        write_obj(path, triangle_obj(mesh.vertices, mesh.faces, uv, v_extra), mesh.vertices, mesh.vertex_normals,
                  header=header)
        return len(mesh.vertices), len(mesh.faces)
    for name, values in (("vertices", mesh.vertices), ("normals", mesh.vertex_normals)):
        if not np.isfinite(np.asarray(values)).all():  # (the OBJ writer refuses them itself)
            raise CliError(f"the result's {name} are not all finite: nothing written to {path!r}")
    n_faces = len(mesh.faces)  # (the file's polygons, where an output writes them back)
    if extension(path) == ".off":
        from .off_write import off_bytes

        # (trimesh's OFF rounds to 10 decimal places, and writes no colours)
        fractions = _colour_fractions(v_extra)
        source = loaded.mesh
        kept = loaded.off_polygons is not None and len(mesh.vertices) == len(source.vertices) and np.array_equal(
            np.asarray(mesh.faces), np.asarray(source.faces))  # (the file's own polygons, where they are the result's)
        face_colours = np.asarray(mesh.visual.face_colors) if getattr(mesh.visual, "kind", None) == "face" else None
        if kept and face_colours is not None:  # (each polygon's: its first triangle's)
            face_colours = face_colours[np.unique(loaded.face_row, return_index=True)[1]]
        data = off_bytes(mesh.vertices, mesh.faces, fractions if fractions is not None else vertex_colours(mesh),
                         polygons=loaded.off_polygons if kept else None, face_colours=face_colours)
        n_faces = len(loaded.off_polygons) if kept else n_faces
    elif extension(path) == ".ply":
        folder = mtllib_folder or os.path.dirname(os.path.abspath(replaced_file(path)))  # (a link: where it lands)
        data, n_faces = _ply_bytes(loaded, mesh, header, folder, _colour_bytes(v_extra))
    elif extension(path) == ".glb":
        from .glb_write import colour_0_type, with_colour_0

        data = _glb_bytes(mesh, _colour_bytes(v_extra))
        fractions = _colour_fractions(v_extra)
        if fractions is not None:  # (trimesh wrote them as bytes: again, as finely as the file held them)
            data = with_colour_0(data, fractions, colour_0_type(loaded.colour_type))
    else:
        data = mesh.export(file_type=extension(path)[1:])
    raise_if_signalled()
    write_atomically(path, data if isinstance(data, bytes) else data.encode())
    return len(mesh.vertices), n_faces


def _glb_bytes(mesh, colours: np.ndarray | None) -> bytes:
    """``mesh`` as GLB, with its colours beside a texture's UVs written as the standard COLOR_0.

    A trimesh holds one visual: colours beside texture coordinates reach
    its glTF writer as the ``color`` attribute of the mesh (a PLY's, a
    GLB's: :func:`vertex_colours`), which it writes as a custom ``_color``
    attribute no viewer reads, or not at all (``colours`` (n, 3|4) uint8:
    an OBJ's ``v`` numbers). It writes COLOR_0 (normalized unsigned bytes,
    RGBA) from the texture visual's own ``color`` attribute: the colours are
    set there for the export alone.
    """
    visual = mesh.visual
    attributes = getattr(visual, "vertex_attributes", None)  # (a trimesh DataStore)
    if colours is None:
        colours = vertex_colours(mesh)
    carried = (colours is not None and getattr(visual, "kind", None) == "texture" and attributes is not None
               and "color" not in attributes and len(colours) == len(mesh.vertices))
    if not carried:
        return mesh.export(file_type="glb")
    own = mesh.vertex_attributes.pop("color", None)  # (not written twice, once as `_color`)
    attributes["color"] = rgba(colours)
    try:
        return mesh.export(file_type="glb")
    finally:
        del attributes["color"]
        if own is not None:
            mesh.vertex_attributes["color"] = own


def _colour_bytes(v_extra: np.ndarray | None) -> np.ndarray | None:
    """OBJ ``v x y z r g b [a]`` numbers as (n, 3|4) uint8 colours; None unless they are colours (all in 0..1)."""
    fractions = _colour_fractions(v_extra)
    return None if fractions is None else np.rint(fractions * 255.0).astype(np.uint8)


def _colour_fractions(v_extra: np.ndarray | None) -> np.ndarray | None:
    """OBJ ``v x y z r g b [a]`` numbers as (n, 3|4) colours in 0..1; None unless they are colours (all in 0..1)."""
    if v_extra is None:
        return None
    v_extra = np.where(np.isnan(v_extra).all(axis=1, keepdims=True), 0.0, v_extra)  # (vertices in no triangle)
    return v_extra if _are_colours(v_extra) else None


def _ply_bytes(loaded: LoadedMesh, result, header: str, folder: str,
               colours: np.ndarray | None = None) -> tuple[bytes, int]:
    """``result`` as PLY, and the faces it holds: positions in the input's precision, a PLY input's properties kept with its topology.

    A PLY input's own ``comment`` and ``obj_info`` lines are kept, before
    ``header`` (a ``TextureFile`` named from ``folder``, the output's).

    The input's own vertex (and face) properties are carried, unchanged, when
    the result has the input's vertices and triangles (no subdivision, no
    vertices split at creases) and the file's rows are those vertices (and
    triangles). Otherwise they are left out with one warning naming them: a
    new topology carries positions, normals, colours, UVs and the height only
    (and the input's other numbers, when :mod:`perlin_warp.cli.ply_carry`
    carried them). The height
    never takes the name of one of the input's properties (``height`` becomes
    ``perlin_warp_height``, with a warning, as in the API).
    """
    from .._warn import warn
    from ..results import HEIGHT, HEIGHT_KEY, SubdivisionWarning
    from .mesh_formats import listed, result_ply

    source_mesh = loaded.mesh
    source, one_for_one = ply_source(source_mesh)
    same_topology = (len(result.vertices) == len(source_mesh.vertices)
                     and np.array_equal(np.asarray(result.faces), np.asarray(source_mesh.faces)))
    keep_vertices = same_topology and one_for_one
    polygons = keep_vertices and polygon_rows(loaded, source)
    keep_faces = keep_vertices and (polygons or face_rows_match(source, np.asarray(source_mesh.faces)))
    kept = relinked(loaded.ply_header, os.path.dirname(os.path.abspath(loaded.path)), folder)
    written = result_ply(result, loaded.vertex_dtype, source=source, keep_vertices=keep_vertices,
                         keep_faces=keep_faces, polygons=polygons, comments=[header], colours=colours,
                         carried=loaded.carried, kept_header=kept)
    ours = result.metadata.get(HEIGHT_KEY, HEIGHT)
    # Renamed here (the file's rows written as they are), or by the displacement itself, when the file's
    # own height was carried to a new topology as an attribute.
    height_carried = ("vertex", HEIGHT) in loaded.carried
    renamed = written.height_name or (ours if ours != HEIGHT and height_carried else None)
    if renamed is not None:
        kept = "it is kept, and " if keep_vertices or height_carried else ""
        warn(f"{loaded.path!r} already has a vertex property {HEIGHT!r} of its own: {kept}the displacement is "
             f"stored as {renamed!r}", UserWarning)
    if written.dropped:
        what = listed(written.dropped)
        topology = "the new topology (--subdivide / --target-edge-length / --crease-angle)"
        if not same_topology and one_for_one:
            warn(f"{topology} leaves out the {what} of {loaded.path!r}: only properties of one number per row are "
                 "carried to the new vertices and triangles (face ones where each triangle's face in the file is known)",
                 SubdivisionWarning)
        elif not same_topology:
            warn(f"{topology} leaves out the {what} of {loaded.path!r}: its vertices were split at texture seams "
                 "when read, so they no longer match the file's rows", SubdivisionWarning)
        elif not one_for_one:
            warn(f"the PLY output leaves out the {what} of {loaded.path!r}: its vertices were split at texture "
                 "seams when read, so they no longer match the file's rows", UserWarning)
        else:
            warn(f"the PLY output leaves out the {what} of {loaded.path!r}: they cannot be written back as read "
                 "(lists of varying length, or faces read as triangles)", UserWarning)
    return written.data, written.faces


def polygon_rows(loaded: LoadedMesh, source: list) -> bool:
    """Whether the file's face rows are polygons of the loaded mesh's triangles (:attr:`LoadedMesh.face_row`)."""
    face = next((e for e in source if e.name == "face"), None)
    rows = loaded.face_row
    return (face is not None and rows is not None and len(rows) == len(loaded.mesh.faces)
            and (not len(rows) or int(rows.max()) < face.size))


def face_rows_match(source: list, triangles: np.ndarray) -> bool:
    """Whether the input's face rows are ``triangles``, one for one (not polygons trimesh triangulated)."""
    face = next((e for e in source if e.name == "face"), None)
    if face is None or face.size != len(triangles):
        return False
    indices = next((p for p in face.properties if p.name in ("vertex_indices", "vertex_index")), None)
    return (indices is not None and indices.values is not None and indices.values.shape == triangles.shape
            and bool(np.array_equal(indices.values, triangles)))


def vertex_colours(mesh) -> np.ndarray | None:
    """A trimesh's vertex colours, (n, 3 or 4) 0..255; None without.

    Its vertex-colour visual's, or, where the visual holds texture
    coordinates (trimesh keeps one), the ``color`` attribute its PLY reader
    files the colours under instead (they were taken for none: an OBJ
    output lost them, and ``--mask red`` said the file had no colours):
    integers as they are, a float PLY's 0..1 rounded to 0..255.
    """
    if getattr(mesh.visual, "kind", None) == "vertex":
        return np.asarray(mesh.visual.vertex_colors)
    colours = mesh.vertex_attributes.get("color")
    if colours is not None:
        colours = np.asarray(colours)
        if colours.ndim == 2 and colours.shape == (len(mesh.vertices), colours.shape[1]) and colours.shape[1] in (3, 4):
            if colours.dtype.kind in "iu":
                return colours
            if colours.dtype.kind == "f" and np.isfinite(colours).all() and (colours >= 0).all() \
                    and (colours <= 1).all():
                return np.rint(colours * 255.0).astype(np.uint8)  # (a float PLY's, in 0..1)
    return None


def _obj_colour_numbers(mesh) -> np.ndarray | None:
    """Vertex colours as OBJ ``v x y z r g b [a]`` numbers in 0..1 (alpha only where not all opaque); None without."""
    colours = vertex_colours(mesh)
    if colours is None:
        return None
    if colours.shape[1] == 4 and (colours[:, 3] == 255).all():
        colours = colours[:, :3]
    return colours / 255.0


def _save_subdivided_obj(loaded: LoadedMesh, mesh, path: str, header: str, mtllib_folder: str | None = None,
                         v_extra: np.ndarray | None = None) -> tuple[int, int] | None:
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
    obj = subdivided_obj(loaded.source_obj, mesh.vertices, faces, triangle_face, uv, v_extra)
    write_obj(path, obj, mesh.vertices, mesh.vertex_normals, header=header, folder=mtllib_folder)
    return len(mesh.vertices), len(faces)


def write_atomically(path: str, data: bytes) -> None:
    """Write ``data`` to a temporary file beside ``path``, then rename it over ``path``.

    The file gets the mode a plain ``open(path, "wb")`` would leave
    (:func:`perlin_warp.obj_write.open_replacement`); a symbolic link is
    written through, and refused as :func:`perlin_warp.file_targets.checked_target`
    refuses it (ValueError).
    """
    path = checked_target(path)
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
