"""Adapters, reading: trimesh / pyvista / numpy tuple / Warp arrays  ->  the arrays the kernels use.

:func:`read_mesh` turns any supported input into a :class:`MeshInput` without
touching the caller's object; :func:`perlin_warp.results.write_mesh` builds a
*new* object of the same kind from the results. Neither trimesh nor pyvista is
imported unless the input is one of theirs, so ``import perlin_warp`` stays free
of VTK.

Supported inputs
----------------
* ``trimesh.Trimesh``: its explicit vertex normals are used when it has them
  (loaded from a file or assigned); trimesh's own lazily computed normals are
  not forced. UVs, vertex colours and ``vertex_attributes`` are carried over.
* ``pyvista.PolyData``: polygons of any size (fan-triangulated for the
  kernels, kept as they are in the output), triangle strips; point data
  ``"Normals"`` (or the active normals) as input normals; all point and cell
  data are carried over.
* ``(vertices, faces)`` or ``(vertices, faces, normals)`` numpy-like, faces
  ``(m, k)`` with ``k >= 3`` (polygons fan-triangulated).
* The same tuple of ``wp.array``: vertices ``wp.vec3``, faces ``wp.vec3i`` of
  shape (m,) or int32 of shape (m, 3), optional normals ``wp.vec3``. Nothing
  is copied to the host.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import warp as wp

from . import _host_parallel, _pool
from .polygons import triangulate


class DisplacedMesh(NamedTuple):
    """Result for tuple input: numpy arrays (host input) or ``wp.array`` (Warp input).

    ``vertices`` (n, 3), ``faces`` the input's own faces array, not a copy
    (or new (m, 3) triangles after subdivision), unit ``normals`` (n, 3) float32, ``height`` (n,) float32:
    the scalar displacement in world units.
    """

    vertices: object
    faces: object
    normals: object
    height: object


@dataclass
class MeshInput:
    """What the kernels need from an input mesh, plus what rebuilding it needs."""

    kind: str  # "trimesh" | "pyvista" | "tuple" | "warp"
    source: object
    # host inputs: float64 or float32 (n, 3) vertices as given; Warp input: None
    vertices: np.ndarray | None
    points: wp.array | None  # Warp input: the caller's array
    # (m, 3) int32 triangles (host) or wp.vec3i array (Warp input, and host input checked on a CUDA
    # device by upload_checked); with ``values_checked`` False (host input read for a later check),
    # the (m, 3) integer faces as given
    triangles: object
    # for each triangle, the input face (polygon / cell) it came from; None when triangle i is face i
    # (triangle input, no array built for it) and for Warp input
    triangle_face: np.ndarray | None
    normals: object | None  # explicit input normals, host (n, 3) or wp.array
    # per-vertex values interpolated by subdivision: name -> array with n rows
    # (as the input holds them; converted to float64 only when subdividing)
    attributes: dict = field(default_factory=dict)
    # False: host vertices not yet checked for finiteness nor faces for their index range (read_mesh's
    # check_values=False); :func:`check_host_values` or :func:`upload_checked` does it
    values_checked: bool = True
    # Set by prepare() for trimesh and pyvista input (:func:`source_stamp`): what the source's topology
    # was, compared when the PreparedMesh is displaced (results are rebuilt from the source object).
    source_stamp: tuple | None = None

    @property
    def n_vertices(self) -> int:
        return self.points.shape[0] if self.vertices is None else self.vertices.shape[0]


def _module_of(obj) -> str:
    return type(obj).__module__.split(".")[0]


def read_mesh(mesh, check_values: bool = True) -> MeshInput:
    """Validate ``mesh`` and describe it as a :class:`MeshInput`.

    Raises ``TypeError`` for unsupported objects and ``ValueError`` (one
    sentence naming the problem) for bad contents: wrong shapes, non-finite
    coordinates, face indices out of range, no faces.

    ``check_values=False``: a trimesh or a (vertices, triangles) tuple keeps
    its vertices and faces as given, and the two checks that read every
    value (finite coordinates, indices in range) are left to
    :func:`check_host_values` or :func:`upload_checked` (``values_checked``
    is then False). Types and shapes are checked either way.
    """
    if _module_of(mesh) == "trimesh":
        if type(mesh).__name__ != "Trimesh" and not hasattr(mesh, "faces"):
            hint = (": join its meshes first, scene.to_geometry() (or scene.dump(concatenate=True))"
                    if hasattr(mesh, "geometry") else ": it has no faces to displace")
            raise TypeError(f"mesh must be a trimesh.Trimesh, got a trimesh {type(mesh).__name__}{hint}")
        return _read_trimesh(mesh, check_values)
    if _module_of(mesh) == "pyvista":
        return _read_pyvista(mesh)
    if isinstance(mesh, DisplacedMesh):  # chaining: displace a displaced mesh again
        mesh = (mesh.vertices, mesh.faces, mesh.normals)
    if isinstance(mesh, (tuple, list)) and len(mesh) in (2, 3):
        if isinstance(mesh[0], wp.array):
            return _read_warp(mesh)
        return _read_tuple(mesh, check_values)
    raise TypeError(
        "mesh must be a trimesh.Trimesh, a pyvista.PolyData, a (vertices, faces[, normals]) tuple of "
        f"arrays, or the same tuple of wp.array; got {type(mesh).__name__}"
    )


def _face_array(faces, allowed: str) -> np.ndarray:
    """``np.asarray(faces)``; ValueError with ``allowed`` for rows of different lengths (numpy's own says neither)."""
    try:
        return np.asarray(faces)
    except ValueError:
        raise ValueError(f"{allowed}: its rows have different lengths (mixed polygons: pass a trimesh or pyvista "
                         "mesh, or split them by size)") from None


def _host_vertices(vertices, name="vertices", check_values: bool = True) -> np.ndarray:
    try:
        arr = np.asarray(vertices)
    except ValueError:  # numpy's own message ("inhomogeneous shape") names neither the array nor the fix
        raise ValueError(f"{name} must be an (n, 3) array of numbers: its rows have different lengths") from None
    if arr.dtype.kind not in "fiu":  # (numpy counts timedelta64 as an integer type)
        raise ValueError(f"{name} must be a real-valued (n, 3) array, got dtype {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (n, 3), got {arr.shape}")
    if not np.issubdtype(arr.dtype, np.floating):
        arr = arr.astype(np.float64)
    if check_values:
        _check_finite(arr, name)
    return arr


def _check_finite(arr: np.ndarray, name: str) -> None:
    bad = nonfinite_rows(arr)
    if len(bad):
        raise ValueError(f"{name} has {len(bad)} vertex(es) with NaN or infinite coordinates (first: {int(bad[0])})")


def nonfinite_rows(rows: np.ndarray) -> np.ndarray:
    """Indices of the rows of a 2-D float array holding a NaN or an infinity (usually none).

    Cheap sums first (of spans of rows, side by side); the row-wise scan only
    when one is not finite (a sum of huge finite values can overflow: then no
    row is bad).
    """
    with np.errstate(over="ignore", invalid="ignore"):  # an overflowing sum is an expected answer, not news
        finite = _host_parallel.sums_are_finite(rows)
    if finite:
        return np.zeros(0, dtype=np.int64)
    return np.flatnonzero(~np.isfinite(rows).all(axis=1))


def _checked_triangles(triangles: np.ndarray, n: int) -> np.ndarray:
    """``triangles`` checked against ``n`` vertices, as an int32 C-contiguous array of our own.

    Never the caller's memory, so that a CPU device array can use it without
    a copy (:func:`own_triangles`).
    """
    _check_indices(_some_triangles(triangles), n)
    return _own_int32(triangles)


def _some_triangles(triangles: np.ndarray) -> np.ndarray:
    """``triangles`` as given; ValueError when there are none."""
    if triangles.size == 0:
        raise ValueError("mesh has no faces: displacement needs at least one triangle or polygon")
    return triangles


def _check_indices(indices: np.ndarray, n: int) -> None:
    """ValueError unless every vertex index in ``indices`` (any integer array) lies in ``[0, n)``."""
    if indices.size == 0:
        return
    info = np.iinfo(indices.dtype)
    if info.min < 0 and n <= info.max + 1:
        # One pass instead of min and max: read as unsigned, a negative index is at least 2^(bits-1) >= n.
        if int(_host_parallel.maximum(indices.view(indices.dtype.str.replace("i", "u")))) < n:
            return
    lo, hi = indices.min(), indices.max()
    if lo < 0 or hi >= n:
        raise ValueError(f"faces refer to vertex {int(lo if lo < 0 else hi)}, but the mesh has {n} vertices")


def _own_int32(triangles: np.ndarray) -> np.ndarray:
    return _pool.host_copy(triangles, np.int32)  # a C-contiguous int32 copy, never the caller's memory


def check_host_values(info: MeshInput) -> None:
    """The value checks ``read_mesh(..., check_values=False)`` left: finite vertices, face indices in range.

    Afterwards ``info.triangles`` is our own checked int32 copy, which :func:`own_triangles` uploads (or views).
    """
    if info.values_checked:
        return
    _check_finite(info.vertices, "vertices")
    info.triangles = _checked_triangles(info.triangles, len(info.vertices))
    info.values_checked = True


# True: host input on a CUDA device is narrowed and checked there (see upload_checked). Off until it
# has run on a GPU: its kernels are tested on the CPU device (tests/test_upload_checked.py), and
# benchmarks/bench_displace.py times both paths on CUDA.
CHECK_ON_DEVICE = False


def upload_checked(info: MeshInput, device) -> tuple[wp.array, wp.array]:
    """``(points, triangles)`` on ``device``: wp.vec3 and wp.vec3i, the input's values checked.

    For an unchecked input (``values_checked`` False) of float64 / float32
    vertices and int64 / int32 faces, the arrays go up as they are and are
    narrowed and checked on the device (:func:`perlin_warp._checks.narrowed_on_device`):
    the same results, bit for bit, as narrowing on the host. When a check
    fails there, the host check raises its own message. Everything else goes
    through :func:`check_host_values`, :func:`device_vertices` and :func:`own_triangles`.
    """
    from ._checks import NARROWED_ON_DEVICE, narrowed_on_device

    vertices, faces = info.vertices, info.triangles
    floats, ints = NARROWED_ON_DEVICE
    if not info.values_checked and vertices.dtype in floats and faces.dtype in ints:
        points, triangles, bad_rows, bad_faces = narrowed_on_device(vertices, faces, device)
        if not (bad_rows or bad_faces):
            # Our own checked copy from now on, never the caller's faces (which they may still change).
            info.triangles = triangles
            info.values_checked = True
            return points, triangles
    check_host_values(info)  # after a failed device check: raises, naming the first bad vertex or index
    return device_vertices(info.vertices, device, checked=True), own_triangles(info, device)


def own_triangles(info: "MeshInput", device) -> wp.array:
    """The host input's triangles as a wp.vec3i array on ``device``: on the CPU its own memory, no copy."""
    if isinstance(info.triangles, wp.array):  # checked on a device already (upload_checked)
        return info.triangles if info.triangles.device == device else info.triangles.to(device)
    return wp.array(info.triangles, dtype=wp.vec3i, device=device, copy=not device.is_cpu)


def _read_tuple(mesh, check_values: bool = True) -> MeshInput:
    vertices = _host_vertices(mesh[0], check_values=check_values)
    faces = _face_array(mesh[1], "faces must be an integer array of shape (m, k) with k >= 3")
    if faces.ndim != 2 or faces.shape[1] < 3 or faces.dtype.kind not in "iu":
        raise ValueError(f"faces must be an integer array of shape (m, k) with k >= 3, got {faces.dtype} {faces.shape}")
    k = faces.shape[1]
    if k == 3:
        triangles, triangle_face = faces, None  # each face its own triangle
    else:
        # Checked before the fans narrow the indices to int32 (an index of 2**32 + 5 would become 5).
        _check_indices(_some_triangles(faces), len(vertices))
        offsets = np.arange(0, faces.size + 1, k)
        corners = faces.reshape(-1)
        triangles, triangle_face = triangulate(offsets, corners, vertices)
    normals = None
    if len(mesh) == 3 and mesh[2] is not None:
        normals = _host_vertices(mesh[2], "normals")
        if len(normals) != len(vertices):
            raise ValueError(f"normals has {len(normals)} rows but vertices has {len(vertices)}")
    if k == 3:  # (the fans of k > 3 are a fresh int32 array of our own, their indices checked above)
        triangles = _checked_triangles(triangles, len(vertices)) if check_values else _some_triangles(triangles)
    result = MeshInput(
        kind="tuple",
        source=mesh,
        vertices=vertices,
        points=None,
        triangles=triangles,
        triangle_face=triangle_face,
        normals=normals,
        values_checked=check_values,
    )
    return result


def _read_trimesh(mesh, check_values: bool = True) -> MeshInput:
    # Cached normals are compared with trimesh's estimate right away, which needs checked values.
    check_values = check_values or mesh._cache.cache.get("vertex_normals") is not None
    vertices = _host_vertices(mesh.vertices, check_values=check_values)
    faces = np.asarray(mesh.faces).reshape(-1, 3)
    triangles = _checked_triangles(faces, len(vertices)) if check_values else _some_triangles(faces)
    normals = _trimesh_given_normals(mesh, vertices, triangles) if check_values else None
    result = MeshInput(
        kind="trimesh",
        source=mesh,
        vertices=vertices,
        points=None,
        triangles=triangles,
        triangle_face=None,  # each face its own triangle
        normals=normals,
        values_checked=check_values,
    )
    visual = mesh.visual
    uv = getattr(visual, "uv", None)
    if uv is not None and len(uv) == len(vertices):
        result.attributes["uv"] = uv
    if getattr(visual, "kind", None) == "vertex":
        result.attributes["vertex_colors"] = visual.vertex_colors
    for name, values in mesh.vertex_attributes.items():
        values = np.asarray(values)
        if len(values) == len(vertices) and np.issubdtype(values.dtype, np.number):
            result.attributes[f"vertex_attributes/{name}"] = values
    return result


def _trimesh_given_normals(mesh, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray | None:
    """The vertex normals a Trimesh was given (by its file or by assignment), else None.

    trimesh keeps given normals and its own lazily computed estimate in the
    same cache, so their presence says nothing: reading ``mesh.vertex_normals``
    once would otherwise change every later result. The estimate is the
    angle-weighted mean of the face normals at each vertex (trimesh's
    ``weighted_vertex_normals``); cached normals that are that estimate are
    ignored (the mesh's own geometry then gives the normals, with the
    ``weighting`` asked for). Told, cheapest first: trimesh's own function
    of the face normals and angles it cached while estimating
    (:func:`_is_trimesh_estimate`, bit for bit); else a sample of rows
    plainly off the estimate (:func:`_given_at_a_sample`: given normals);
    else every row against a float32 estimate, to 1e-5, and the rows further
    off computed again in float64 (:func:`_angle_weighted_normals`): where a
    vertex's face normals nearly cancel (a knife edge), float32's rounding
    of the positions alone moves the estimate by 1e-3.
    """
    cached = mesh._cache.cache.get("vertex_normals")
    if cached is None:
        return None
    cached = np.asarray(cached, dtype=np.float64)
    if cached.shape != vertices.shape or not np.isfinite(cached).all():
        return None
    from .normals import box_diagonal, geometric_normals, inverse_scale, unit_sized

    vertices, faces = np.asarray(vertices, dtype=np.float64), np.asarray(faces)
    recomputed = _is_trimesh_estimate(mesh, cached)
    if recomputed is not None:
        return None if recomputed else cached
    if _given_at_a_sample(cached, vertices, faces):
        return cached
    device = wp.get_device("cpu")
    # Normals do not depend on where the mesh is or its size, but float32's rounding of a mesh far from
    # the origin does (at 100 units from it, enough to miss the estimate): as vertex_normals() does.
    sized, (lo, hi) = unit_sized(vertices, with_bounds=True)
    points = device_vertices(sized, device)
    triangles = wp.array(faces, dtype=wp.vec3i, device=device)
    unwelded = wp.array(np.arange(len(vertices), dtype=np.int32), dtype=int, device=device)
    estimate, valid = geometric_normals(points, triangles, unwelded, "angle", inv_scale=inverse_scale(box_diagonal(lo, hi)))
    # Rows trimesh could not estimate (no face, degenerate faces) are zero there and are not compared.
    compared = (valid.numpy() == 1) & (np.einsum("ij,ij->i", cached, cached) > 0.5)
    off = np.flatnonzero(compared & (np.abs(cached - estimate.numpy()).max(axis=1) > 1e-5))
    if not len(off):
        return None
    # A few rows first: given normals differ almost everywhere, and one row tells (a pass over the faces).
    for rows in (off[:64], off[64:]):
        if len(rows) and np.abs(cached[rows] - _angle_weighted_normals(vertices, faces, rows)).max() > 1e-8:
            return cached
    return None


def _is_trimesh_estimate(mesh, cached: np.ndarray) -> bool | None:
    """Whether ``cached`` is bit for bit what trimesh estimates from the face normals and angles in its cache.

    Estimating the normals caches those two first, so a mesh whose normals
    were read holds them: the same function of the same arrays settles it
    (a third of the float32 check's time). None when they are not cached (a
    file's normals, an assignment) or this trimesh computes otherwise.
    """
    store = mesh._cache.cache
    face_normals, face_angles = store.get("face_normals"), store.get("face_angles")
    if face_normals is None or face_angles is None:
        return None
    try:
        from trimesh import geometry

        estimate = geometry.weighted_vertex_normals(vertex_count=len(cached), faces=mesh.faces,
                                                    face_normals=face_normals, face_angles=face_angles)
    except Exception:  # (another trimesh's signature or checks: the float32 check decides)
        return None
    return bool(np.array_equal(np.asarray(estimate, dtype=np.float64), cached))


# The sample of :func:`_given_at_a_sample`, and how many of its rows must be off the estimate.
GIVEN_SAMPLE_ROWS = 64
GIVEN_SAMPLE_OFF = 8


def _given_at_a_sample(cached: np.ndarray, vertices: np.ndarray, faces: np.ndarray) -> bool:
    """Whether the cached normals are plainly not trimesh's estimate: off it by more than 1e-5 (float32's
    test below) at :data:`GIVEN_SAMPLE_OFF` of :data:`GIVEN_SAMPLE_ROWS` vertices spread over the mesh.

    Given normals (a file's ``vn``, an assignment) differ from the estimate
    almost everywhere; the whole check (a float32 estimate of every normal)
    then costs nothing more. A few rows off are not enough: trimesh may have
    estimated from a file's float32 face normals (STL), a little off the
    float64 ones here, most at knife edges.
    """
    if len(vertices) <= GIVEN_SAMPLE_ROWS or not len(faces):
        return False
    rows = np.unique(np.linspace(0, len(vertices) - 1, GIVEN_SAMPLE_ROWS).astype(np.int64))
    exact = _angle_weighted_normals(vertices, faces, rows)
    compared = np.einsum("ij,ij->i", exact, exact) > 0.5  # (rows in no face, or whose faces cancel: not)
    off = np.abs(cached[rows] - exact).max(axis=1) > 1e-5
    return int((off & compared).sum()) >= GIVEN_SAMPLE_OFF


def _angle_weighted_normals(vertices: np.ndarray, faces: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """trimesh's vertex-normal estimate at vertex ``rows`` (sorted), in float64: unit face normals summed,
    weighted by each face's angle at the vertex, then normalised (zero where they cancel)."""
    marked = np.zeros(len(vertices), dtype=bool)
    marked[rows] = True
    corner_face, corner = np.nonzero(marked[faces])  # (np.isin sorts every corner: 3x slower)
    triangle = vertices[faces[corner_face]]  # (k, 3, 3): the faces at those rows
    normal = np.cross(triangle[:, 1] - triangle[:, 0], triangle[:, 2] - triangle[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), np.finfo(np.float64).tiny)
    k = np.arange(len(corner))
    at = triangle[k, corner]
    edges = [triangle[k, (corner + step) % 3] - at for step in (1, 2)]
    edges = [e / np.maximum(np.linalg.norm(e, axis=1, keepdims=True), np.finfo(np.float64).tiny) for e in edges]
    angle = np.arccos(np.clip(np.einsum("ij,ij->i", edges[0], edges[1]), -1.0, 1.0))
    sums = np.zeros((len(rows), 3))
    np.add.at(sums, np.searchsorted(rows, faces[corner_face, corner]), normal * angle[:, None])
    length = np.linalg.norm(sums, axis=1, keepdims=True)
    return np.divide(sums, length, out=np.zeros_like(sums), where=length > 0)


def cell_arrays(cells):
    """CSR ``(offsets, connectivity)`` of a vtkCellArray."""
    from vtkmodules.util.numpy_support import vtk_to_numpy

    # Views of VTK's own (64-bit) ids where they are int64: callers only read them.
    offsets = vtk_to_numpy(cells.GetOffsetsArray()).astype(np.int64, copy=False)
    connectivity = vtk_to_numpy(cells.GetConnectivityArray()).astype(np.int64, copy=False)
    return offsets, connectivity


def _strip_triangles(offsets: np.ndarray, connectivity: np.ndarray):
    """Triangles of triangle strips, alternate ones flipped to keep the orientation."""
    sizes = np.diff(offsets)
    count = np.maximum(sizes - 2, 0)
    strip = np.repeat(np.arange(len(sizes)), count)
    j = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    base = np.repeat(offsets[:-1], count) + j
    odd = (j % 2).astype(bool)
    a = np.where(odd, connectivity[base + 1], connectivity[base])
    b = np.where(odd, connectivity[base], connectivity[base + 1])
    return np.stack([a, b, connectivity[base + 2]], axis=1).astype(np.int32), strip


def _triangle_connectivity(cells) -> np.ndarray | None:
    """The (m, 3) corner ids of a vtkCellArray whose m >= 1 cells are all triangles (a view); else None."""
    from vtkmodules.util.numpy_support import vtk_to_numpy

    n = cells.GetNumberOfCells()
    if n == 0 or cells.GetNumberOfConnectivityIds() != 3 * n:
        return None
    # VTK >= 9.6 stores cells of one size with implicit offsets: with 3n ids, that size is 3.
    fixed = getattr(cells, "IsStorageFixedSize", None)
    if (fixed is None or not fixed()) and not np.array_equal(vtk_to_numpy(cells.GetOffsetsArray()),
                                                             np.arange(0, 3 * n + 1, 3)):
        return None
    return vtk_to_numpy(cells.GetConnectivityArray()).reshape(-1, 3)


def _read_pyvista(mesh) -> MeshInput:
    # hasattr on the class: on the instance it would build the whole face array.
    if not hasattr(type(mesh), "faces") or not hasattr(type(mesh), "n_strips"):
        raise TypeError(f"pyvista input must be a pyvista.PolyData (use .extract_surface() first), got {type(mesh).__name__}")
    vertices = _host_vertices(np.asarray(mesh.points))
    # Cell ids run over verts, lines, polys, strips in this order (VTK).
    first_poly = mesh.n_verts + mesh.n_lines
    corners = None if mesh.n_strips else _triangle_connectivity(mesh.GetPolys())
    if corners is not None:
        # Triangles only: narrowed once, straight into our own int32 copy (in parallel), after the
        # range check of VTK's 64-bit ids (2**32 + 5 would narrow to 5). Triangle i is cell
        # first_poly + i, and needs no map when the polys are the only cells.
        _check_indices(corners, len(vertices))
        triangles = _own_int32(corners)
        triangle_face = None if first_poly == 0 else first_poly + np.arange(len(corners))
    else:
        polys = cell_arrays(mesh.GetPolys())
        _check_indices(polys[1], len(vertices))  # (before the triangles narrow them to int32)
        triangles, poly = triangulate(*polys, vertices)
        triangle_face = first_poly + poly
        if mesh.n_strips:
            strips = cell_arrays(mesh.GetStrips())
            _check_indices(strips[1], len(vertices))
            strip_triangles, strip = _strip_triangles(*strips)
            triangles = np.concatenate([triangles, strip_triangles])
            triangle_face = np.concatenate([triangle_face, first_poly + mesh.GetPolys().GetNumberOfCells() + strip])
        triangles = _own_int32(_some_triangles(triangles))  # indices checked above
    normals = None
    name = mesh.point_data.active_normals_name or ("Normals" if "Normals" in mesh.point_data else None)
    if name is not None:
        normals = _host_vertices(np.asarray(mesh.point_data[name]), f"point data {name!r}")
    result = MeshInput(
        kind="pyvista",
        source=mesh,
        vertices=vertices,
        points=None,
        triangles=triangles,
        triangle_face=triangle_face,
        normals=normals,
    )
    for key in mesh.point_data.keys():
        values = mesh.point_data[key]
        if np.issubdtype(values.dtype, np.number) and len(values) == len(vertices):
            result.attributes[f"point_data/{key}"] = values
    return result


def _read_warp(mesh) -> MeshInput:
    points = mesh[0]
    if points.dtype != wp.vec3 or points.ndim != 1:
        raise ValueError(f"vertices as a wp.array must be 1-D wp.vec3 (float32), got {points.dtype} with {points.ndim} dimension(s)")
    triangles = as_triangle_array(mesh[1], points.device)
    if triangles.shape[0] == 0:
        raise ValueError("mesh has no faces: displacement needs at least one triangle")
    normals = mesh[2] if len(mesh) == 3 else None
    if normals is not None:
        if not isinstance(normals, wp.array) or normals.dtype != wp.vec3 or normals.shape != points.shape:
            raise ValueError("normals must be a wp.array of wp.vec3 with one row per vertex")
        if normals.device != points.device:
            raise ValueError(f"normals are on {normals.device} but vertices on {points.device}")
    result = MeshInput(
        kind="warp",
        source=mesh,
        vertices=None,
        points=points,
        triangles=triangles,
        triangle_face=None,
        normals=normals,
    )
    return result


def as_triangle_array(faces, device) -> wp.array:
    """Warp faces as a wp.vec3i array on ``device`` (a view when already so)."""
    if not isinstance(faces, wp.array):
        raise ValueError("faces must be a wp.array too when vertices are a wp.array")
    if faces.device != device:
        raise ValueError(f"faces are on {faces.device} but vertices on {device}")
    if faces.dtype == wp.vec3i and faces.ndim == 1:
        return faces
    if faces.dtype == wp.int32 and faces.ndim == 2 and faces.shape[1] == 3:
        if not faces.is_contiguous:  # (viewed as wp.vec3i by pointer: rows must follow one another)
            raise ValueError("faces as an int32 wp.array of shape (m, 3) must be contiguous (this one is a strided "
                             "view): pass faces.contiguous(), or wp.vec3i faces")
        return wp.array(ptr=faces.ptr, dtype=wp.vec3i, shape=(faces.shape[0],), device=device, copy=False)
    raise ValueError(f"faces as a wp.array must be wp.vec3i of shape (m,) or int32 of shape (m, 3), got {faces.dtype} {faces.shape}")


def device_vertices(vertices, device, checked: bool = False) -> wp.array:
    """(n, 3) host array or wp.vec3 array -> wp.vec3 float32 array on ``device``.

    ``checked``: ``vertices`` is :attr:`MeshInput.vertices` (already a finite float array; not checked again).
    """
    if isinstance(vertices, wp.array):
        if vertices.dtype != wp.vec3 or vertices.ndim != 1:
            raise ValueError("vertices as a wp.array must be 1-D wp.vec3 (float32)")
        return vertices
    given = vertices if checked else _host_vertices(vertices)
    if device.is_cpu and given.dtype != np.float32:
        # The float32 copy is the CPU array itself: converted straight into reused memory (over the cores).
        points = _pool.empty(given.shape[0], dtype=wp.vec3, device=device)
        _host_parallel.copyto(points.numpy(), given)
        return points
    # For CUDA, converted over the cores into reused host memory, then uploaded.
    host = given if given.dtype == np.float32 and given.flags.c_contiguous else _pool.host_copy(given, np.float32)
    # A fresh float32 copy (from float64 input) can become the CPU array itself; the caller's own
    # float32 array is copied, so that changing it later changes nothing prepared.
    return wp.array(host, dtype=wp.vec3, device=device, copy=not (device.is_cpu and host is not given))


def device_mask(mask, n_vertices: int, device) -> wp.array:
    """A strength mask, one finite float per vertex, as a wp.array of float32 on ``device``.

    Host arrays of shape (n,) or (n, 1) are copied; a wp.array of float32
    (n,) on ``device`` is used as it is (checked there). ValueError otherwise.
    """
    from ._checks import check_device_values

    if isinstance(mask, wp.array):
        if mask.dtype != wp.float32 or mask.ndim != 1 or mask.shape[0] != n_vertices:
            raise ValueError(f"mask as a wp.array must be float32 of shape ({n_vertices},), got {mask.dtype} {mask.shape}")
        if mask.device != device:
            raise ValueError(f"mask is on {mask.device} but the mesh on {device}")
        check_device_values(mask, "mask")
        return mask
    # Complex (its imaginary part dropped), text, dates and durations (day counts as strengths).
    if isinstance(mask, np.ndarray) and mask.dtype.kind in "cUSmM":
        raise ValueError(f"mask must be real numbers, one per vertex, got dtype {mask.dtype}")
    try:
        host = np.asarray(mask, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"mask must be one number per vertex, got {type(mask).__name__}") from None
    if host.ndim == 2 and host.shape[1] == 1:
        host = host[:, 0]
    if host.shape != (n_vertices,):
        raise ValueError(f"mask must have one value per vertex, shape ({n_vertices},), got {host.shape}")
    if not np.isfinite(host).all():
        missing = np.equal(np.asarray(mask, dtype=object), None)  # (None reads as NaN)
        if missing.any():
            raise ValueError(f"mask has {int(missing.sum())} missing value(s) (None): one number per vertex is needed")
        raise ValueError(f"mask has {int((~np.isfinite(host)).sum())} NaN or infinite value(s)")
    if host.size and np.abs(host).max() > np.finfo(np.float32).max:
        raise ValueError(f"mask reaches {np.abs(host).max():.3g}, beyond float32's range (3.4e38): the kernels "
                         "compute in float32")
    return wp.array(host.astype(np.float32), dtype=float, device=device)


def device_triangles(faces, n_vertices: int, device) -> wp.array:
    """(m, 3) host ints or Warp faces -> wp.vec3i array on ``device``, indices checked on the host."""
    if isinstance(faces, wp.array):
        return as_triangle_array(faces, device)
    faces = _face_array(faces, "faces must be an integer array of shape (m, 3)")
    if faces.ndim != 2 or faces.shape[1] != 3 or faces.dtype.kind not in "iu":
        raise ValueError(f"faces must be an integer array of shape (m, 3), got {faces.dtype} {faces.shape}")
    return wp.array(_checked_triangles(faces, n_vertices), dtype=wp.vec3i, device=device)
