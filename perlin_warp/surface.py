"""Preparing a mesh for displacement: upload, subdivide, weld, base normals, measures.

Everything that depends only on the base mesh (not on the noise) is done once
here and kept on the device in a :class:`PreparedMesh`, so that displacing the
same mesh again (animation, parameter sweeps) only runs the noise kernel.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from numbers import Real

import numpy as np
import warp as wp

from . import _host_parallel, _pool, meshes
from ._checks import check_device_mesh
from ._float32_range import mask_reach
from ._launch import ROW_OFFSET, Rows, configure_kernel_module, launch, launch_rows, resolve_device
from ._warn import warn
from .crease_split import CreaseSplit
from .meshes import MeshInput, check_host_values, device_mask, device_vertices, own_triangles, read_mesh, upload_checked
from .results import source_stamp
from .params import check_flag
from .normals import (
    Groups,
    averaged_normals,
    box_diagonal,
    corner_adjacency,
    face_perimeter,
    geometric_normals,
    group_means,
    inverse_scale,
    shape_operator,
    surface_gradient,
    weighting_code,
    weld_members,
)
from .weld import weld_map

configure_kernel_module(__name__)
# Creases and subdivision (their kernels: ~25 ms of Warp parsing at import) load when a mesh asks for them.

# Subdivision stops before the mesh would exceed this many triangles.
DEFAULT_MAX_TRIANGLES = 40_000_000


@wp.kernel
def _edge_length_sums(
    # inputs
    points_in: wp.array(dtype=wp.vec3),
    triangles_in: wp.array(dtype=wp.vec3i),
    inv_scale: float,
    # outputs
    sums_out: wp.array(dtype=wp.float64),
):
    f = wp.tid()
    t = triangles_in[f]
    sums_out[f] = face_perimeter(points_in[t[0]], points_in[t[1]], points_in[t[2]], inv_scale)


@wp.kernel
def _bounds(
    # inputs
    points_in: wp.array(dtype=wp.vec3),
    # outputs
    lo_out: wp.array(dtype=float),
    hi_out: wp.array(dtype=float),
):
    # min / max are exact and order-free: atomics give the same bits in any order.
    i = wp.tid()
    p = points_in[i]
    for k in range(3):
        wp.atomic_min(lo_out, k, p[k])
        wp.atomic_max(hi_out, k, p[k])


@wp.kernel
def _prefer_given_normals(
    # inputs
    given_in: wp.array(dtype=wp.vec3),
    given_valid_in: wp.array(dtype=wp.int8),
    # outputs
    normals_out: wp.array(dtype=wp.vec3),
    valid_out: wp.array(dtype=wp.int8),
):
    i = wp.tid()
    if given_valid_in[i] == wp.int8(1):
        normals_out[i] = given_in[i]
        valid_out[i] = wp.int8(1)


@dataclass
class PreparedMesh:
    """A base mesh on the device, ready for :func:`perlin_warp.displace` / :func:`perlin_warp.bump`.

    Attributes
    ----------
    mesh : MeshInput
        The input as read (kind, source object, host arrays).
    device : wp.context.Device
    points : wp.array of wp.vec3, (n,)
        Base positions in float32 (after subdivision, if any).
    triangles : wp.array of wp.vec3i, (m,)
    rep : wp.array of int32, (n,)
        Weld representative of each vertex (see :mod:`perlin_warp.weld`).
    normals : wp.array of wp.vec3, (n,)
        Unit base directions: the input's normals averaged over each weld
        group when it has them, else area/angle-weighted geometric normals.
    normals_valid : wp.array of int8, (n,)
        0 where no normal could be found (isolated vertex, only degenerate
        faces): those vertices get ``(0, 0, 1)`` and are not moved along it.
    levels : int
        Midpoint-subdivision levels applied.
    vertices : (n, 3) numpy array or None
        Host positions at the input's precision (float64 stays float64);
        None for Warp input.
    attributes : dict or None
        Subdivided per-vertex attributes (host), None without subdivision.
    triangle_face : (m,) int array or None
        Input face each triangle comes from (host kinds); None where
        triangle ``i`` is input face ``i`` (triangles, not subdivided) and
        for Warp input.
    mean_edge_length, bounds_min, bounds_max
        Measured on the prepared mesh (world units).
    mask : wp.array of float, (n,), or None
        The strength mask (after subdivision), averaged over weld groups.
    mask_reach : float
        The mask's largest ``|value|`` (1 without one, or for a mask given as
        a CUDA array, which is not read back): bounds the displacement.
    crease_angle, crease
        The crease angle in degrees and the split it makes
        (:class:`perlin_warp.crease_split.CreaseSplit`), or None.
    weld, target_edge_length, max_triangles
        As given to :func:`prepare` (a displacement of the prepared mesh
        refuses others).
    adjacency : perlin_warp.normals.Groups or None
        Each weld group's face corners in a fixed order (4 bytes per corner
        and 8 per vertex): CUDA gathers normals and curvature over them,
        without float atomics (:attr:`gather`); on the CPU, which scatters,
        only the crease classes use them (None without a crease angle).
    """

    mesh: MeshInput
    device: object
    points: wp.array
    triangles: wp.array
    rep: wp.array
    normals: wp.array
    normals_valid: wp.array
    weighting: str
    levels: int
    vertices: np.ndarray | None
    attributes: dict | None
    triangle_face: np.ndarray | None
    mean_edge_length: float
    bounds_min: np.ndarray
    bounds_max: np.ndarray
    adjacency: Groups | None = None
    mask: wp.array | None = None
    mask_reach: float = 1.0
    crease_angle: float | None = None
    crease: CreaseSplit | None = None
    weld: bool = True
    target_edge_length: float | None = None
    max_triangles: float = DEFAULT_MAX_TRIANGLES
    _shape: wp.array | None = field(default=None, repr=False)
    _unwelded_places: wp.array | None = field(default=None, repr=False)
    _mask_gradient: wp.array | None = field(default=None, repr=False)
    _surface_bounds: tuple | None = field(default=None, repr=False)
    _any_normal: bool | None = field(default=None, repr=False)

    @property
    def n_vertices(self) -> int:
        return self.points.shape[0]

    @property
    def n_output_vertices(self) -> int:
        """Vertices of a displace() result: :attr:`n_vertices`, plus the copies a crease split adds."""
        return self.n_vertices if self.crease is None else self.crease.n_out

    @property
    def n_triangles(self) -> int:
        return self.triangles.shape[0]

    @property
    def diagonal(self) -> float:
        """Length of the bounding-box diagonal (world units)."""
        return box_diagonal(self.bounds_min, self.bounds_max)

    @property
    def surface_diagonal(self) -> float:
        """Bounding-box diagonal of the vertices that have a normal (world units): the defaults' scale.

        Vertices that no face with an area uses (stray points an exporter
        left behind) do not count: one such point far away would otherwise
        size the default bumps to it. Equal to :attr:`diagonal` when every
        vertex has a normal, or none has; computed once, with
        :attr:`any_normal` (on CUDA: the flags read back once).
        """
        return box_diagonal(*self.surface_bounds)

    @property
    def surface_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lo, hi)`` of the vertices that have a normal (float64, world units); read with :attr:`any_normal`."""
        if self._surface_bounds is None:
            self._read_normal_flags()
        return self._surface_bounds

    @property
    def any_normal(self) -> bool:
        """Whether some vertex has a normal (some face has an area); read with :attr:`surface_diagonal`."""
        if self._any_normal is None:
            self._read_normal_flags()
        return self._any_normal

    def _read_normal_flags(self) -> None:
        valid = self.normals_valid.numpy().astype(bool)
        self._any_normal = bool(valid.any())
        if valid.all() or not self._any_normal:
            self._surface_bounds = (self.bounds_min, self.bounds_max)
        else:
            points = self.vertices if self.vertices is not None else self.points.numpy()
            used = np.asarray(points, dtype=np.float64)[valid]
            self._surface_bounds = (used.min(axis=0), used.max(axis=0))

    @property
    def inv_scale(self) -> float:
        """``1 / diagonal``: kernels measure lengths relative to the mesh (:mod:`perlin_warp.normals`)."""
        return inverse_scale(self.diagonal)

    @property
    def gather(self) -> Groups | None:
        """:attr:`adjacency` where normals and curvature are gathered (CUDA); None where they are scattered (CPU).

        So a crease angle that splits nothing gives the bits of no crease angle.
        """
        return self.adjacency if self.device.is_cuda else None

    @property
    def shape(self) -> wp.array:
        """Per-vertex shape operator of :attr:`normals` (computed on first use, then kept)."""
        if self._shape is None:
            self._shape = shape_operator(self.points, self.normals, self.triangles, self.rep,
                                         inv_scale=self.inv_scale, adjacency=self.gather, places=self._places())
        return self._shape

    @property
    def mask_gradient(self) -> wp.array | None:
        """Surface gradient of :attr:`mask` (computed on first use, then kept); None without a mask."""
        if self.mask is not None and self._mask_gradient is None:
            self._mask_gradient = self.surface_gradient(self.mask)
        return self._mask_gradient

    def surface_gradient(self, values: wp.array) -> wp.array:
        """Per-vertex surface gradient of ``values`` (one float per vertex, shared by weld groups)."""
        return surface_gradient(self.points, self.normals, self.triangles, self.rep, values, inv_scale=self.inv_scale,
                                adjacency=self.gather, places=self._places())

    def _places(self) -> wp.array | None:
        """Each vertex's place for the fits' test of faces of no surface: None (the weld's groups) when welded.

        Not welded, two distinct vertices may be at one place: the weld's map
        of the positions tells (computed for the fits, and kept).
        """
        if self.weld:
            return None
        if self._unwelded_places is None:
            self._unwelded_places = weld_map(self.points)
        return self._unwelded_places

    def geometric_normals(self, positions: wp.array) -> wp.array:
        """Normals of this mesh's triangles at other ``positions`` (e.g. displaced), weld groups shared."""
        normals, _ = geometric_normals(positions, self.triangles, self.rep, self.weighting, inv_scale=self.inv_scale,
                                       adjacency=self.gather)
        return normals


def mean_edge_length(points: wp.array, triangles: wp.array, edge_sums: wp.array | None = None, *,
                     inv_scale: float = 1.0) -> float:
    """Mean edge length over the triangles' edges (interior edges counted twice); one scalar read back.

    Faces of two coincident corners (no surface) and of no size count for
    nothing (:func:`perlin_warp.normals.face_perimeter`); 0.0 when no face
    is left. ``inv_scale``: :func:`perlin_warp.normals.inverse_scale` of
    the mesh's diagonal; the edges are measured in units of it, so that any
    mesh size float32 holds works. ``edge_sums``: each triangle's
    :func:`~perlin_warp.normals.face_perimeter` (float64), when already
    measured with the same ``inv_scale``.
    """
    m = triangles.shape[0]
    if m == 0:
        return 0.0
    sums = edge_sums
    if sums is None:
        sums = _pool.empty(m, dtype=wp.float64, device=points.device)
        launch_rows(_edge_length_sums, m, [points, Rows(triangles), float(inv_scale)], [Rows(sums)], points.device)
    total, faces = _total(sums)
    if faces == 0:
        return 0.0
    # The kernels scaled by the float32 inv_scale: divided by exactly that, a mesh scaled by 2 gets twice the bits.
    return float(total) / (3 * faces) / float(np.float32(inv_scale))


# Values per block of the CPU's sum: blocks summed in parallel, then their totals in numpy.
_SUM_BLOCK = 4096


@wp.kernel
def _block_sums(
    # inputs
    values_in: wp.array(dtype=wp.float64),
    block: int,
    row_offset: int,
    # outputs
    sums_out: wp.array(dtype=wp.float64),
    counts_out: wp.array(dtype=wp.int32),
):
    b = wp.tid() + row_offset
    start = b * block
    s = wp.float64(0.0)
    count = int(0)
    for i in range(start, wp.min(start + block, values_in.shape[0])):
        v = values_in[i]
        s += v
        count += wp.where(v > wp.float64(0.0), 1, 0)
    sums_out[b] = s
    counts_out[b] = count


@wp.kernel
def _positive(
    # inputs
    values_in: wp.array(dtype=wp.float64),
    # outputs
    flags_out: wp.array(dtype=wp.float64),
):
    i = wp.tid()
    flags_out[i] = wp.where(values_in[i] > wp.float64(0.0), wp.float64(1.0), wp.float64(0.0))


def _total(values: wp.array) -> tuple[float, int]:
    """Sum of float64 ``values`` >= 0, in an order fixed by their count (the same bits on any core count), and
    how many are over 0.

    CUDA: Warp's reduction (one device, one order); CPU: blocks of
    ``_SUM_BLOCK`` summed on all cores (Warp's own sum runs on one, 4 ms for
    1.3M values here), then the block totals.
    """
    if values.device.is_cuda:
        flags = _pool.empty(values.shape[0], dtype=wp.float64, device=values.device)
        launch(_positive, values.shape[0], [values], [flags], values.device)
        return float(wp.utils.array_sum(values)), int(round(float(wp.utils.array_sum(flags))))
    blocks = -(-values.shape[0] // _SUM_BLOCK)
    sums = _pool.empty(blocks, dtype=wp.float64, device=values.device)
    counts = _pool.empty(blocks, dtype=wp.int32, device=values.device)
    launch_rows(_block_sums, blocks, [values, _SUM_BLOCK, ROW_OFFSET], [sums, counts], values.device, min_rows=4)
    return float(np.sum(sums.numpy())), int(np.sum(counts.numpy(), dtype=np.int64))


def host_bounds(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-axis ``(min, max)`` of (n, 3) host vertices, n >= 1, in float64."""
    lo, hi = _host_parallel.column_extremes(np.asarray(vertices))
    return lo.astype(np.float64), hi.astype(np.float64)


def float32_directions(vectors) -> np.ndarray:
    """(n, 3) direction vectors in float32, each row divided by its largest ``|component|`` first.

    Only their directions count (the kernels normalise them): scaled this
    way, given normals of any finite length, 1e-30 or 1e30 (or float64's
    1e300), keep their direction instead of underflowing or overflowing in
    float32. All-zero rows stay zero (no normal).
    """
    v = np.asarray(vectors, dtype=np.float64).reshape(-1, 3)
    magnitude = np.abs(v)
    # (Column by column: numpy's max along a 3-wide axis is several times slower.)
    largest = np.maximum(np.maximum(magnitude[:, 0], magnitude[:, 1]), magnitude[:, 2])[:, None]
    with np.errstate(invalid="ignore", divide="ignore"):
        scaled = np.divide(v, largest, out=np.zeros_like(v), where=largest > 0)
    return scaled.astype(np.float32)


def _reach(bounds_min: np.ndarray, bounds_max: np.ndarray) -> float:
    """The largest absolute coordinate within these bounds."""
    return float(max(np.abs(bounds_min).max(), np.abs(bounds_max).max()))


def float32_bounds(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`host_bounds` of finite host vertices; ValueError when one lies beyond float32's range.

    The kernels compute in float32: a float64 coordinate of 1e39 would
    become an infinity there, and quietly flatten everything it touches.
    """
    lo, hi = host_bounds(vertices)
    reach = _reach(lo, hi) if len(vertices) else 0.0
    if reach > float(np.finfo(np.float32).max):
        raise ValueError(f"vertices reach {reach:.3g}, beyond float32's range (3.4e38): the kernels compute in float32")
    return lo, hi


# Warp arrays have fewer than 2^31 entries, and the kernels index with int32. The largest arrays:
# the radix sorts' keys with their scratch, 2 per vertex (the weld's sort) and 2 per triangle corner,
# i.e. 6 per triangle, wherever corner lists are built (CUDA, creases, subdivision's edges); else one
# per triangle.
MAX_ENTRIES = 2**31 - 1
MAX_VERTICES = MAX_ENTRIES // 2
MAX_TRIANGLES = MAX_ENTRIES // 6


def _check_counts(n_vertices: int, n_triangles: int, levels: int, corner_lists: bool) -> None:
    """ValueError when the mesh, or what ``levels`` of subdivision make of it, is past Warp's array limit.

    ``corner_lists``: the triangles' corners get sorted (CUDA, creases, subdivision), 6 entries each.
    """
    if n_vertices > MAX_VERTICES:
        raise ValueError(f"the mesh has {n_vertices:,} vertices: at most {MAX_VERTICES:,} (Warp's arrays and int32 "
                         "indices); split it")
    limit = MAX_TRIANGLES if corner_lists or levels else MAX_ENTRIES
    made = n_triangles * 4**levels
    if made > limit:
        times = f"{levels} time{'s' if levels > 1 else ''}"
        what = f"subdividing {n_triangles:,} triangles {times} makes {made:,}" if levels else (
            f"the mesh has {n_triangles:,} triangles")
        where = " with corner lists (CUDA, creases, subdivision)" if limit == MAX_TRIANGLES else ""
        raise ValueError(f"{what}: at most {limit:,}{where} (Warp's arrays and int32 indices); "
                         + ("subdivide less" if levels else "split it"))


class PrecisionWarning(UserWarning):
    """float32 positions do not resolve the mesh's edges: it lies too far from the origin for its size."""


# Rounded to float32, a position moves by up to half an ulp of the largest coordinate (2^-24 of it).
# Above this fraction of the mean edge length, normals tilt by about as many radians and the noise
# is sampled as unevenly: warn.
UNRESOLVED_FRACTION = 0.01


def warn_if_unresolved(prepared: "PreparedMesh") -> None:
    """PrecisionWarning when float32 rounding of the positions is a visible part of an edge.

    Judged on the vertices that have a normal (:attr:`PreparedMesh.surface_bounds`):
    a stray vertex no face uses, far away, rounds nothing that is drawn (it
    is read only when the whole box would warn: on CUDA, a read-back).
    """
    edge = prepared.mean_edge_length
    if _unresolved(prepared.bounds_min, prepared.bounds_max, edge) is not None:
        message = _unresolved(*prepared.surface_bounds, edge)
        if message is not None:
            warn(message, PrecisionWarning)


def _unresolved(bounds_min: np.ndarray, bounds_max: np.ndarray, mean_edge: float) -> str | None:
    """What :func:`warn_if_unresolved` says of vertices within these bounds (None: nothing).

    ``mean_edge`` is measured on the float32 positions; 0 there while the
    (float64) bounds span a distance means the rounding merged the vertices,
    which is judged against the bounds' diagonal instead.
    """
    reach = _reach(bounds_min, bounds_max)
    rounding = reach * 2.0**-24
    if mean_edge > 0.0:
        if rounding > UNRESOLVED_FRACTION * mean_edge:
            return (f"float32 does not resolve this mesh: its coordinates reach {reach:.3g} but its mean edge is "
                    f"{mean_edge:.3g} long, so positions round by up to {rounding:.2g} ({rounding / mean_edge:.0%} of "
                    "an edge) and normals and noise will be uneven; translate the mesh near the origin first")
        return None
    diagonal = box_diagonal(bounds_min, bounds_max)
    if diagonal > 0.0 and rounding > UNRESOLVED_FRACTION * diagonal:
        return (f"float32 does not resolve this mesh: its coordinates reach {reach:.3g} but it is {diagonal:.3g} "
                f"across, so positions round by up to {rounding:.2g} and its edges to length 0: it comes out flat, "
                "with one normal; translate the mesh near the origin first")
    return None


# Below this bounding-box diagonal (world units) the float32 positions no longer resolve the
# edges: coordinates and edges approach float32's subnormals (1.2e-38).
MIN_DIAGONAL = 1e-30


def _check_size(diagonal: float) -> None:
    """ValueError for a mesh too small for the float32 kernels (0: all vertices at one point, allowed)."""
    if 0.0 < diagonal < MIN_DIAGONAL:
        raise ValueError(f"the mesh is {diagonal:.3g} units across (bounding-box diagonal), under the "
                         f"{MIN_DIAGONAL:g} the float32 kernels resolve: scale it up (and the noise with it)")


def device_bounds(points: wp.array) -> tuple[np.ndarray, np.ndarray]:
    """Per-axis ``(min, max)`` of device points (two 3-vectors read back)."""
    lo = wp.full(3, np.inf, dtype=float, device=points.device)
    hi = wp.full(3, -np.inf, dtype=float, device=points.device)
    if points.shape[0]:
        launch(_bounds, points.shape[0], [points], [lo, hi], points.device)
    return lo.numpy().astype(np.float64), hi.numpy().astype(np.float64)


def device_diagonal(points: wp.array) -> float:
    """Bounding-box diagonal of device points (0 for none)."""
    if points.shape[0] == 0:
        return 0.0
    lo, hi = device_bounds(points)
    return box_diagonal(lo, hi)


def check_prepare_options(weighting, subdivide, target_edge_length, crease_angle=None,
                          max_triangles=DEFAULT_MAX_TRIANGLES) -> None:
    """ValueError naming the option, for options :func:`prepare` cannot take (before any mesh work)."""
    weighting_code(weighting)
    # (Checked even when no target edge length uses it: a typo there would pass unseen.)
    if isinstance(max_triangles, bool) or not isinstance(max_triangles, Real) or not max_triangles >= 1:  # (NaN too)
        raise ValueError(f"max_triangles = {max_triangles!r} is invalid: must be a number >= 1 (inf: no limit "
                         "but MAX_TRIANGLES)")
    if crease_angle is not None:
        from .creases import check_crease_angle

        check_crease_angle(crease_angle)
    if isinstance(subdivide, bool) or not isinstance(subdivide, (int, np.integer)) or not 0 <= subdivide <= 8:
        raise ValueError(f"subdivide = {subdivide!r} is invalid: must be an integer in [0, 8]")
    if target_edge_length is not None and subdivide:
        raise ValueError("give either subdivide or target_edge_length, not both")
    if target_edge_length is not None:
        from .subdivision import subdivision_levels

        subdivision_levels(1.0, target_edge_length, 0, 1)  # validates the value


def prepare(
    mesh,
    *,
    weld: bool = True,
    weighting: str = "area",
    subdivide: int = 0,
    target_edge_length: float | None = None,
    max_triangles: int = DEFAULT_MAX_TRIANGLES,
    mask=None,
    crease_angle: float | None = None,
    device=None,
) -> PreparedMesh:
    """Upload and analyse a base mesh once, for repeated displacement.

    Parameters
    ----------
    mesh : trimesh.Trimesh, pyvista.PolyData, (vertices, faces[, normals]) or the same of wp.array
    weld : bool
        Treat vertices with bit-identical positions as one (UV seams, split
        normals): they get the same displacement and normal, so no cracks open.
    weighting : {"area", "angle"}
        Face-normal weighting for geometric normals.
    subdivide : int
        Levels of midpoint subdivision (each splits every triangle in 4; UVs
        and other per-vertex data are interpolated; polygons become triangles).
    target_edge_length : float, optional
        Instead of ``subdivide``: subdivide until the mean edge length is at
        most this (world units), within ``max_triangles``.
    max_triangles : int
        A number >= 1 (checked even when unused), read with ``target_edge_length``: the
        subdivision stops before the mesh would have more triangles than
        this (or than :data:`MAX_TRIANGLES`); the mesh as given is never reduced.
    crease_angle : float, optional
        Degrees (0, 180): keep edges where faces meet at more than this
        angle sharp (split normals, welded positions; see
        :mod:`perlin_warp.creases`). None: smooth normals everywhere.
    mask : (n,) float array-like or wp.array of float, optional
        Per-vertex strength (a vertex group): the displacement is multiplied
        by it, linearly interpolated over the faces (and through
        subdivision); normals follow its gradient exactly. Averaged over
        coincident vertices, so seams stay closed.
    device : str, optional
        Follows Warp input; else ``cuda:0`` when present, else ``cpu``.

    Raises
    ------
    TypeError, ValueError
        For unsupported or invalid meshes and options (one sentence each),
        meshes under 1e-30 units across (:data:`MIN_DIAGONAL`: float32
        would not resolve their edges), and meshes (or subdivisions) past
        :data:`MAX_VERTICES` or :data:`MAX_TRIANGLES` (Warp's array limit;
        on the CPU without creases or subdivision, 2^31 - 1 triangles).
        Warp input is checked on its device (face indices in range, finite
        vertices and normals), with a few scalars read back.

    Notes
    -----
    The vertices are copied (host arrays on the host, a ``wp.array`` on its
    device): the preparation describes the mesh as it was, whatever the
    caller does with its arrays afterwards. Faces are not copied (results
    share a Warp input's faces): a trimesh or PolyData whose faces or cells
    changed since is refused when displaced (for a trimesh, a change made
    through its own arrays, which record their edits: one made through a
    plain numpy view of them is not seen, as trimesh's own caches do not see
    it); a tuple's or ``wp.array``'s faces must not change while the
    preparation is used.
    """
    prepared = prepare_uncopied(mesh, weld=weld, weighting=weighting, subdivide=subdivide,
                                target_edge_length=target_edge_length, max_triangles=max_triangles, mask=mask,
                                crease_angle=crease_angle, device=device)
    if prepared.vertices is not None and prepared.vertices is prepared.mesh.vertices:
        # The base that later displacements add their offsets to: the caller's array may change after this
        # returns, the rest of the preparation would not follow it.
        prepared.vertices = _pool.host_copy(prepared.vertices)
    if prepared.mesh.kind == "warp" and prepared.points is prepared.mesh.points:
        # The same for Warp input (its positions are the base): a device copy, 12 bytes a vertex.
        base = wp.clone(prepared.points)
        prepared.points = base
        prepared.mesh = dataclasses.replace(prepared.mesh, points=base)
    prepared.mesh.source_stamp = source_stamp(prepared.mesh)
    return prepared


def prepare_uncopied(mesh, *, weld: bool = True, weighting: str = "area", subdivide: int = 0,
                     target_edge_length: float | None = None, max_triangles: int = DEFAULT_MAX_TRIANGLES, mask=None,
                     crease_angle: float | None = None, device=None) -> PreparedMesh:
    """:func:`prepare` that keeps a host mesh's own vertex array as the base (no copy of it).

    For callers that own ``mesh`` and do not change it while the preparation
    lives (the command line: a copy of a 655k-vertex mesh's float64 vertices
    is 15 MB more at its memory peak).
    """
    check_flag("weld", weld)
    info, dev = read_for_prepare(mesh, weighting, subdivide, target_edge_length, crease_angle, device, max_triangles)
    return prepare_read(info, dev, weld=weld, weighting=weighting, subdivide=subdivide,
                        target_edge_length=target_edge_length, max_triangles=max_triangles, mask=mask,
                        crease_angle=crease_angle)


def read_for_prepare(mesh, weighting, subdivide, target_edge_length, crease_angle, device,
                     max_triangles=DEFAULT_MAX_TRIANGLES) -> tuple:
    """``(MeshInput, device)`` for :func:`prepare_read`, after the option checks that need no mesh work."""
    check_prepare_options(weighting, subdivide, target_edge_length, crease_angle, max_triangles)
    # The value checks of host input wait for the device: on CUDA they can run there (upload_checked).
    info = read_mesh(mesh, check_values=False)
    return info, resolve_device(device, like=info.points)


def prepare_read(info: MeshInput, dev, *, weld: bool, weighting: str, subdivide: int,
                 target_edge_length: float | None, max_triangles: int, mask, crease_angle: float | None
                 ) -> PreparedMesh:
    """:func:`prepare` of a mesh already read by ``read_mesh(mesh, check_values=False)``, on device ``dev``.

    The options as :func:`prepare` takes them, already checked by :func:`check_prepare_options`.
    """
    _check_counts(info.n_vertices, info.triangles.shape[0], int(subdivide), dev.is_cuda or crease_angle is not None)
    if info.kind == "warp":
        check_device_mesh(info.points, info.triangles, info.normals)
        points, triangles = info.points, info.triangles
        input_bounds = device_bounds(points)
    elif dev.is_cuda and meshes.CHECK_ON_DEVICE:
        points, triangles = upload_checked(info, dev)
        input_bounds = float32_bounds(info.vertices)
    else:
        check_host_values(info)
        input_bounds = float32_bounds(info.vertices)  # before the float32 copy (numpy would warn)
        points, triangles = device_vertices(info.vertices, dev, checked=True), own_triangles(info, dev)
    given_normals = info.normals
    if given_normals is not None and not isinstance(given_normals, wp.array):
        given_normals = wp.array(float32_directions(given_normals), dtype=wp.vec3, device=dev)

    # The size check comes before any subdivision (and its work).
    input_diagonal = box_diagonal(*input_bounds)
    _check_size(input_diagonal)
    levels = int(subdivide)
    if target_edge_length is not None:
        from .subdivision import subdivision_levels

        edge = mean_edge_length(points, triangles, inv_scale=inverse_scale(input_diagonal))
        levels = subdivision_levels(edge, float(target_edge_length), triangles.shape[0],
                                    min(max_triangles, MAX_TRIANGLES))
    vertices, attributes, triangle_face = info.vertices, None, info.triangle_face
    given_mask = mask
    mask = None if mask is None else device_mask(mask, points.shape[0], dev)
    # Read from the mask as given, once device_mask has checked it (interpolation and means stay within it).
    largest_mask = mask_reach(given_mask)
    if levels:
        points, triangles, given_normals, mask, vertices, attributes = _subdivide(info, points, triangles, given_normals,
                                                                                   mask, levels)
        if vertices is not None:  # host kinds: each subdivided triangle's input face
            parent = np.arange(triangles.shape[0]) // 4**levels
            triangle_face = parent if triangle_face is None else triangle_face[parent]

    (bounds_min, bounds_max), diagonal = input_bounds, input_diagonal
    if levels:
        # Subdivision's midpoints stay inside the bounds, but they are measured again all the same.
        bounds_min, bounds_max = host_bounds(vertices) if vertices is not None else device_bounds(points)
        diagonal = box_diagonal(bounds_min, bounds_max)
    inv_scale = inverse_scale(diagonal)
    n = points.shape[0]
    rep = weld_map(points) if weld else wp.array(np.arange(n, dtype=np.int32), dtype=int, device=dev)
    # CUDA gathers each group's corners in a fixed order (reproducible without float atomics); the
    # crease classes need those lists on the CPU too.
    adjacency = corner_adjacency(triangles, rep) if dev.is_cuda or crease_angle is not None else None
    gather = adjacency if dev.is_cuda else None  # (the CPU scatters, creases or not: PreparedMesh.gather)
    # The CPU's scatter measures the edges in the same pass (CUDA's gather does not: a pass of its own).
    edge_sums = _pool.empty(triangles.shape[0], dtype=wp.float64, device=dev) if gather is None else None
    normals, valid = geometric_normals(points, triangles, rep, weighting, inv_scale=inv_scale, adjacency=gather,
                                       edge_sums=edge_sums)
    crease = None
    if crease_angle is not None:
        from .creases import crease_split

        crease = crease_split(points, triangles, rep, adjacency, weighting_code(weighting), inv_scale, float(crease_angle))
    if given_normals is not None:
        members = weld_members(rep) if dev.is_cuda else None
        given, given_valid = averaged_normals(given_normals, rep, members)
        launch_rows(_prefer_given_normals, n, [Rows(given), Rows(given_valid)], [Rows(normals), Rows(valid)], dev)
    if mask is not None:
        # Coincident vertices share one mask value: seams stay closed whatever was painted on each side.
        mask = group_means(mask, rep, weld_members(rep) if dev.is_cuda else None)

    edge = mean_edge_length(points, triangles, edge_sums, inv_scale=inv_scale)
    prepared = PreparedMesh(
        mesh=info,
        device=dev,
        points=points,
        triangles=triangles,
        rep=rep,
        normals=normals,
        normals_valid=valid,
        weighting=weighting,
        levels=levels,
        vertices=vertices,
        attributes=attributes,
        triangle_face=triangle_face,
        mean_edge_length=edge,
        bounds_min=bounds_min,
        bounds_max=bounds_max,
        adjacency=adjacency,
        mask=mask,
        mask_reach=largest_mask,
        crease_angle=None if crease_angle is None else float(crease_angle),
        crease=crease,
        weld=bool(weld),
        target_edge_length=None if target_edge_length is None else float(target_edge_length),
        max_triangles=max_triangles,
    )
    warn_if_unresolved(prepared)
    return prepared


def _subdivide(info: MeshInput, points, triangles, given_normals, mask, levels):
    """``levels`` of midpoint subdivision of positions, normals, mask and all per-vertex attributes.

    Host positions travel as float64 attributes, so the subdivided mesh keeps
    the input's precision; the float32 ``points`` drive the kernels. Warp
    input stays on the device (its normals and mask are its only attributes).
    Returns ``(points, triangles, normals, mask, host vertices, attributes)``.
    """
    from .subdivision import columns_to_table, subdivide_midpoint, table_to_columns

    dev = points.device
    if info.kind == "warp":
        columns = [c for c in (given_normals, mask) if c is not None]
        table = columns_to_table(columns) if columns else None
        for _ in range(levels):
            points, triangles, table = subdivide_midpoint(points, triangles, table)
        unpacked = table_to_columns(table, [c.dtype for c in columns]) if columns else []
        normals = unpacked.pop(0) if given_normals is not None else None
        mask = unpacked.pop(0) if mask is not None else None
        return points, triangles, normals, mask, None, None

    blocks = [("__vertices__", info.vertices.astype(np.float64))]
    if info.normals is not None:
        blocks.append(("__normals__", np.asarray(info.normals, dtype=np.float64)))
    if mask is not None:
        blocks.append(("__mask__", mask.numpy().astype(np.float64).reshape(-1, 1)))
    blocks.extend((name, np.asarray(values, dtype=np.float64).reshape(len(values), -1)) for name, values in info.attributes.items())
    columns, start = {}, 0
    for name, values in blocks:
        columns[name] = (start, start + values.shape[1])
        start += values.shape[1]
    host = np.ascontiguousarray(np.concatenate([b for _, b in blocks], axis=1))
    table = wp.array(host, dtype=wp.float64, device=dev)
    for _ in range(levels):
        points, triangles, table = subdivide_midpoint(points, triangles, table)
    host = table.numpy()
    unpacked = {name: host[:, a:b] for name, (a, b) in columns.items()}
    vertices = unpacked.pop("__vertices__").astype(info.vertices.dtype)
    if "__normals__" in unpacked:
        normals = unpacked.pop("__normals__")
        given_normals = wp.array(float32_directions(normals), dtype=wp.vec3, device=dev)
    if "__mask__" in unpacked:
        mask = wp.array(np.ascontiguousarray(unpacked.pop("__mask__")[:, 0], dtype=np.float32), dtype=float, device=dev)
    return points, triangles, given_normals, mask, vertices, unpacked
