"""Displacing meshes by fractal noise: :func:`displace` and :func:`bump`.

The displaced surface is ``p' = p + A (h(p) - midlevel) d(p)``, with ``h`` the
fractal noise at the *original* position, ``A`` the amplitude and ``d`` the
direction. Its normals come from the noise gradient (``normals="analytic"``)
or from the displaced triangles (``normals="geometric"``).

Analytic normals are exact for the smooth surface the mesh samples (derivations in
:mod:`perlin_warp._displace_kernels`).

Bump mapping (:func:`bump`) keeps the positions and outputs these normals.

The ``height`` attribute is the scalar displacement in world units,
``A (h - midlevel)`` (for vector displacement: its component along the base
normal).
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from . import _host_parallel, _pool, prepare_cache
from ._displace_blocks import MODES, displace_block_kernel, displace_curl_block_kernel
from ._hessian_blocks import curl_supported
from ._noise_blocks import LANES, supported
from ._displace_kernels import add_offsets, displace_curl_kernel, displace_kernels
from ._launch import Rows, launch_rows, resolve_device, unused_argument
from ._noise_struct import fade_weights, noise_params
from ._warn import warn
from .defaults import DEFAULT_OCTAVES, FEATURE_FRACTION, default_amplitude, default_feature_size
from ._specialize import specialization
from .meshes import DisplacedMesh
from .results import check_source_unchanged, write_mesh
from .params import Noise, check_flag, check_hessian_frequencies, check_noise, is_finite_real
from ._float32_range import check_displacement_range, mask_reach
from .surface import DEFAULT_MAX_TRIANGLES, PreparedMesh, check_prepare_options

# Anti-aliasing: an octave has full weight at wavelengths of 4 mean edge
# lengths or more and fades out linearly to 0 at 2 (the Nyquist limit).
FADE_FULL_EDGES = 4.0
FADE_ZERO_EDGES = 2.0


class CoarseMeshWarning(UserWarning):
    """The mesh is too coarse to show the noise's first octave (it is faded out by anti-aliasing)."""


_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


def relative_noise(diagonal: float, *, feature_size: float = FEATURE_FRACTION, **noise_options) -> Noise:
    """A :class:`Noise` whose first-octave wavelength is ``feature_size * diagonal``.

    ``noise_options`` are the other :class:`Noise` fields (octaves defaults
    to 4 here). Use it to get the same look on meshes of any size.
    """
    _positive("feature_size", feature_size)
    _positive("diagonal", diagonal)
    if "frequency" in noise_options:  # (Noise() would say it got two, naming itself)
        raise TypeError("relative_noise() sets the frequency from diagonal and feature_size; do not pass frequency=")
    noise_options.setdefault("octaves", DEFAULT_OCTAVES)
    wavelength = float(feature_size) * float(diagonal)
    if not 0.0 < wavelength < math.inf:
        raise ValueError(f"feature_size * diagonal = {float(feature_size):g} * {float(diagonal):g}, the first octave's "
                         "wavelength, is outside the float range")
    return Noise(frequency=1.0 / wavelength, **noise_options)


def octave_weights(noise: Noise, edge_length: float, antialias: bool = True) -> list:
    """Anti-aliasing weight of each octave on a mesh with this mean edge length (host mirror of the kernels).

    ``edge_length``: a finite number >= 0 (0: nothing to fade by, all weights 1);
    ``noise``: a :class:`Noise` (None: ``Noise()``).
    """
    noise = check_noise(noise)
    if not (is_finite_real(edge_length) and edge_length >= 0):
        raise ValueError(f"edge_length = {edge_length!r} is invalid: must be a finite number >= 0")
    return fade_weights(noise, _fade(edge_length, check_flag("antialias", antialias)))


def first_octave_fades(noise: Noise, edge_length: float, antialias: bool = True) -> bool:
    """Whether anti-aliasing fades even the first octave on a mesh with this mean edge length.

    True when the first wavelength spans under ``FADE_FULL_EDGES`` (4) mean
    edges: the bumps then barely show (the API warns with
    :class:`CoarseMeshWarning`, the CLI suggests a subdivision).
    """
    return bool(antialias) and edge_length > 0 and 1.0 / noise.frequency < FADE_FULL_EDGES * edge_length


def check_displace_options(direction, normals, midlevel) -> None:
    """ValueError naming the option, for ``direction``, ``normals`` or ``midlevel`` values displace cannot take."""
    _direction(direction)
    if not is_finite_real(midlevel):
        raise ValueError(f"midlevel = {midlevel!r} is invalid: must be a finite number")
    if normals not in ("analytic", "geometric"):
        raise ValueError(f"normals = {normals!r} is invalid: must be 'analytic' or 'geometric'")


def _fade(edge_length: float, antialias: bool):
    if not antialias or edge_length <= 0:
        return None
    return (FADE_ZERO_EDGES * edge_length, FADE_FULL_EDGES * edge_length)


def _positive(name, value):
    if not is_finite_real(value) or value <= 0:
        raise ValueError(f"{name} = {value!r} is invalid: must be a finite number > 0")


def has_bool(values) -> bool:
    """Whether ``values`` is a bool or holds one at any depth (numpy would convert True to 1.0)."""
    if isinstance(values, (bool, np.bool_)):
        return True
    if isinstance(values, np.ndarray):
        return values.dtype.kind == "b" or (values.dtype.kind == "O" and any(has_bool(v) for v in values.flat))
    if isinstance(values, (list, tuple)):
        return any(has_bool(v) for v in values)
    return False


def _direction(direction):
    """``("normal" | "vector" | "curl" | "constant", unit vector or None)``."""
    if isinstance(direction, str):
        key = direction.lower()
        if key in ("normal", "vector", "curl"):
            return key, None
        if key in _AXES:
            return "constant", _AXES[key]
        raise ValueError(f"direction = {direction!r} is invalid: must be 'normal', 'x', 'y', 'z', 'vector', 'curl' or a 3-vector")
    try:
        d = np.zeros(0) if has_bool(direction) else np.asarray(direction, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        d = np.zeros(0)
    if d.shape != (3,) or not np.isfinite(d).all() or not np.abs(d).max() > 0:
        raise ValueError(f"direction = {direction!r} is invalid: a direction vector must be 3 finite numbers (not bools), not all 0")
    d = d / np.abs(d).max()  # first: the norm of (1e200, 1e200, 0) overflows, that of (1e-200, 0, 0) underflows
    return "constant", tuple(d / np.linalg.norm(d))


def default_noise(prepared: PreparedMesh) -> Noise:
    """The noise :func:`displace` uses when given none: 4 octaves of the reference noise at the default feature size.

    The feature size is :func:`perlin_warp.defaults.default_feature_size` of
    the prepared mesh (after subdivision, if any): the larger of 10% of the
    bounding-box diagonal and 6 mean edge lengths, at most the diagonal. The
    diagonal is that of the vertices with a normal
    (:attr:`PreparedMesh.surface_diagonal`: stray vertices no face uses do not count).
    """
    diagonal = prepared.surface_diagonal  # (vertices no face uses do not count)
    if not diagonal > 0:
        return Noise(octaves=DEFAULT_OCTAVES)  # all vertices at one point: nothing to scale by
    feature = default_feature_size(diagonal, prepared.mean_edge_length)
    try:
        return Noise(frequency=1.0 / feature, octaves=DEFAULT_OCTAVES)
    except ValueError:
        size = "large" if feature > 1.0 else "small"
        raise ValueError(f"the mesh is too {size} for the default noise in float32 (diagonal "
                         f"{diagonal:.3g}: its octaves would span {1.0 / feature:.3g} .. "
                         f"{2.0 ** (DEFAULT_OCTAVES - 1) / feature:.3g} per unit length): scale the mesh by a power "
                         "of ten, or pass a noise") from None


def _resolve(prepared: PreparedMesh, noise, amplitude, direction, midlevel, normals):
    noise = default_noise(prepared) if noise is None else check_noise(noise)
    if amplitude is None:
        amplitude = default_amplitude(1.0 / noise.frequency) if prepared.surface_diagonal > 0 else 0.0
    if not is_finite_real(amplitude):
        raise ValueError(f"amplitude = {amplitude!r} is invalid: must be a finite number (world units)")
    check_displace_options(direction, normals, midlevel)
    return noise, float(amplitude), float(midlevel)


def _run(prepared: PreparedMesh, noise, amplitude, direction, analytic, midlevel, antialias, add_points, buffers=None,
         mask=None, jacobian=False):
    """Launch the displacement kernel; returns (moved, normals, heights, jacobians) device arrays.

    ``buffers``: ``(vertices, normals, heights)`` checked by :func:`_output_buffers`
    to write into instead of allocating. ``mask``: ``(values, surface gradient)``
    device arrays, or None. ``jacobian``: also return each vertex's
    displacement Jacobian (for creases), else None.
    """
    dev = prepared.device
    n = prepared.n_vertices
    fade = _fade(prepared.mean_edge_length, antialias)
    if first_octave_fades(noise, prepared.mean_edge_length, antialias):
        warn(
            f"the mesh is too coarse for this noise: the first octave's wavelength {1.0 / noise.frequency:.4g} spans "
            f"under {FADE_FULL_EDGES:g} mean edge lengths ({prepared.mean_edge_length:.4g}), so anti-aliasing fades "
            "it out; subdivide (subdivide= or target_edge_length=) or lower the frequency",
            CoarseMeshWarning,
        )
    mode, vector = _direction(direction)
    if mode == "curl" and analytic:  # these normals need the curl's Jacobian (geometric ones do not)
        check_hessian_frequencies(noise, 'direction="curl" with analytic normals',
                                  ', or use normals="geometric" (--normals geometric)')
    if buffers is None:
        moved = _pool.empty(n, dtype=wp.vec3, device=dev)
        normals = _pool.empty(n, dtype=wp.vec3, device=dev) if analytic else prepared.normals
        heights = _pool.empty(n, dtype=float, device=dev)
    else:
        moved, normals, heights = buffers
        normals = normals if analytic else prepared.normals
    outputs = [Rows(moved), Rows(normals), Rows(heights)]
    points, base = Rows(prepared.points), Rows(prepared.normals)
    if mask is None:
        mask_arrays = [unused_argument(float, dev), unused_argument(wp.vec3, dev)]
    else:
        mask_arrays = [Rows(mask[0]), Rows(mask[1])]
    scalars = [amplitude, midlevel, int(add_points)] + mask_arrays
    jacobians = _pool.empty(n, dtype=wp.mat33, device=dev) if jacobian else None
    outputs.append(Rows(jacobians) if jacobian else unused_argument(wp.mat33, dev))
    prm = noise_params(noise, dev, fade=fade)
    kind, seeded = specialization(prm)
    masked = mask is not None
    channels = [noise_params(noise, dev, channel=c, fade=fade) for c in (1, 2)] if mode == "vector" else []
    if mode == "normal":  # (prepared.shape is computed on first use: only here, and only when analytic)
        valid_and_shape = [Rows(prepared.normals_valid), Rows(prepared.shape) if analytic else Rows(prepared.points)]
    else:  # (unread: only the block kernel, which takes every mode's arguments, is passed them)
        valid_and_shape = [unused_argument(wp.int8, dev), unused_argument(wp.vec3, dev)]
    if _blocked(mode, kind, dev):
        kernel = displace_block_kernel(mode, kind, seeded, bool(analytic), masked, bool(jacobian))
        along = wp.vec3(*vector) if mode == "constant" else wp.vec3(0.0)
        inputs = [points, base, *valid_and_shape, prm, *(channels or [prm, prm]), along] + scalars
        launch_rows(kernel, n, inputs, outputs, dev, items_per_thread=LANES)
    elif mode == "curl":
        per_thread = LANES if _curl_blocked(kind, analytic, dev) else 1
        curl_kernel = displace_curl_block_kernel if per_thread > 1 else displace_curl_kernel
        kernel = curl_kernel(kind, bool(analytic), masked, bool(jacobian))
        launch_rows(kernel, n, [points, base, prm] + scalars, outputs, dev, items_per_thread=per_thread)
    else:
        along_normals, along_direction, vector_field = displace_kernels(kind, seeded, bool(analytic), masked,
                                                                        bool(jacobian))
        if mode == "normal":
            launch_rows(along_normals, n, [points, base, *valid_and_shape, prm] + scalars, outputs, dev)
        elif mode == "constant":
            launch_rows(along_direction, n, [points, base, prm, wp.vec3(*vector)] + scalars, outputs, dev)
        else:
            launch_rows(vector_field, n, [points, base, prm, *channels] + scalars, outputs, dev)
    return moved, normals, heights, jacobians


def _blocked(mode: str, kind, device) -> bool:
    """Whether the noise of this displacement runs on blocks of vertices, on SIMD lanes.

    On the CPU, along the normals, a direction or by a vector, for the fields
    that have block kernels (:mod:`perlin_warp._displace_blocks`); CUDA runs a
    vertex a thread (its threads are its lanes).
    """
    return mode in MODES and device.is_cpu and supported(kind)


def _curl_blocked(kind, analytic: bool, device) -> bool:
    """Whether the curl displacement runs on blocks of vertices: on the CPU, for the kinds that have them."""
    return device.is_cpu and curl_supported(kind, bool(analytic))


def _mask_fields(prepared: PreparedMesh, mask):
    """``(values, surface gradient)`` of the mask for this call: a given one (checked, welded), else the prepared one."""
    if mask is None:
        return None if prepared.mask is None else (prepared.mask, prepared.mask_gradient)
    from .meshes import device_mask
    from .normals import group_means, weld_members

    values = device_mask(mask, prepared.n_vertices, prepared.device)
    values = group_means(values, prepared.rep, weld_members(prepared.rep) if prepared.device.is_cuda else None)
    return values, prepared.surface_gradient(values)


def _displaced_points(prepared: PreparedMesh, moved: wp.array, add_points: bool) -> wp.array:
    """Absolute displaced float32 positions (``moved`` itself, or the base plus these offsets)."""
    if add_points:
        return moved
    positions = _pool.empty(moved.shape, dtype=wp.vec3, device=prepared.device)
    launch_rows(add_offsets, moved.shape[0], [Rows(prepared.points), Rows(moved)], [Rows(positions)], prepared.device)
    return positions


def _into(buffers, index: int, array: wp.array) -> wp.array:
    """``array`` copied into ``buffers[index]`` (and that returned) when there are buffers, else ``array``."""
    if buffers is None:
        return array
    wp.copy(buffers[index], array)
    return buffers[index]


def _output_buffers(prepared: PreparedMesh, out):
    """``out``'s (vertices, normals, height) arrays after checking they can take this mesh's results."""
    if out is None:
        return None
    if prepared.mesh.kind != "warp":
        raise ValueError("out= takes the result of a wp.array mesh (device results); host meshes always get new arrays")
    if not isinstance(out, DisplacedMesh):
        raise ValueError(f"out must be the DisplacedMesh of an earlier call, not {type(out).__name__}")
    n = prepared.n_output_vertices
    expected = (("vertices", wp.vec3), ("normals", wp.vec3), ("height", wp.float32))
    arrays = []
    for name, dtype in expected:
        array = getattr(out, name)
        if not isinstance(array, wp.array) or array.dtype != dtype or array.shape != (n,) or not array.is_contiguous:
            raise ValueError(
                f"out.{name} is invalid: must be a contiguous wp.array of {dtype.__name__} with shape ({n},), the "
                "result of an earlier call on the same mesh"
            )
        if array.device != prepared.device:
            raise ValueError(f"out.{name} is on {array.device}, the mesh on {prepared.device}")
        arrays.append(array)
    inputs = [prepared.points, prepared.normals, prepared.mesh.points]
    if prepared.mesh.normals is not None:
        inputs.append(prepared.mesh.normals)
    for name, array in zip(("vertices", "normals", "height"), arrays):
        if any(_overlaps(array, a) for a in inputs if a is not None):
            raise ValueError(f"out.{name} shares memory with the mesh being displaced; pass another result as out=")
    if any(_overlaps(a, b) for i, a in enumerate(arrays) for b in arrays[i + 1:]):
        raise ValueError("out's vertices, normals and height must be three separate arrays (no shared memory)")
    return tuple(arrays)


def _overlaps(a: wp.array, b: wp.array) -> bool:
    if a.device != b.device or a.ptr is None or b.ptr is None:
        return False
    a_end = a.ptr + a.capacity
    b_end = b.ptr + b.capacity
    return a.ptr < b_end and b.ptr < a_end


def _finish(prepared: PreparedMesh, positions, normals: wp.array, heights: wp.array):
    """The output object: host kinds get numpy results, Warp input keeps wp.arrays."""
    info = prepared.mesh
    subdivided = None
    # A crease split that split no vertex (a smooth mesh, or one split at its creases already) keeps the
    # topology: its faces are the input's, and so is everything carried with them.
    crease = prepared.crease if prepared.crease is not None and prepared.crease.n_out != prepared.n_vertices else None
    triangles = prepared.triangles if crease is None else crease.triangles()
    if prepared.levels or crease is not None:
        if info.kind == "warp":
            subdivided = (triangles, None, None)
        else:
            attributes = prepared.attributes if prepared.levels else info.attributes
            if crease is not None:  # split vertices copy their source's attributes
                source = crease.source.numpy()
                attributes = {name: np.asarray(values)[source] for name, values in attributes.items()}
            face_of = prepared.triangle_face
            if face_of is None:  # split by creases only: triangle i is still input face i
                face_of = np.arange(prepared.n_triangles)
            subdivided = (triangles.numpy().reshape(-1, 3), face_of, attributes)
    if info.kind == "warp":
        return write_mesh(info, positions, normals, heights, subdivided)
    return write_mesh(info, positions, _pool.host_array(normals), _pool.host_array(heights), subdivided)


def _prepared(mesh, weld, weighting, subdivide, target_edge_length, max_triangles, device, mask=None,
              crease_angle=None) -> tuple:
    """``(prepared mesh, reuse key)``: ``mesh`` itself when prepared, else its (maybe kept) preparation."""
    if isinstance(mesh, PreparedMesh):
        check_prepared_options(mesh, weld, weighting, subdivide, target_edge_length, max_triangles, crease_angle)
        if device is not None and str(device).lower() != "auto" and mesh.device != resolve_device(device):
            raise ValueError(f"device={str(device)!r} differs from the prepared mesh's device {str(mesh.device)!r}")
        check_source_unchanged(mesh.mesh)
        return mesh, None
    # A kept preparation of the same host arrays is reused (perlin_warp.prepare_cache).
    return prepare_cache.prepare_reusing(
        mesh,
        weld=weld,
        weighting="area" if weighting is None else weighting,
        subdivide=subdivide,
        target_edge_length=target_edge_length,
        max_triangles=max_triangles,
        mask=mask,
        crease_angle=crease_angle,
        device=device,
    )


def check_prepared_options(mesh: PreparedMesh, weld, weighting, subdivide, target_edge_length, max_triangles,
                            crease_angle) -> None:
    """ValueError naming an option given to displace() that differs from what ``mesh`` was prepared with.

    The defaults (weld on, no subdivision, the default triangle limit) cannot
    be told from options left out: they are accepted; the same value again is too.
    """
    check_prepare_options(mesh.weighting if weighting is None else weighting, 0, None, crease_angle, max_triangles)
    by_edge = mesh.target_edge_length is not None  # (its levels came from the edge length, not subdivide=)
    given = [
        ("weld", weld, mesh.weld, not weld and mesh.weld),
        ("weighting", weighting, mesh.weighting, weighting not in (None, mesh.weighting)),
        ("subdivide", subdivide, mesh.levels, bool(subdivide) and subdivide != mesh.levels),
        ("target_edge_length", target_edge_length, mesh.target_edge_length,
         target_edge_length is not None and target_edge_length != mesh.target_edge_length),
        # (read only with a target edge length, as prepare() reads it)
        ("max_triangles", max_triangles, mesh.max_triangles,
         by_edge and max_triangles != DEFAULT_MAX_TRIANGLES and max_triangles != mesh.max_triangles),
        ("crease_angle", crease_angle, mesh.crease_angle, crease_angle not in (None, mesh.crease_angle)),
    ]
    fixed = ("weld, weighting, subdivide, target_edge_length, max_triangles and crease_angle are fixed by "
             "prepare(); pass them there")
    if by_edge and subdivide:
        raise ValueError(f"subdivide={subdivide!r} cannot be given for a mesh prepared with target_edge_length="
                         f"{mesh.target_edge_length!r} (its {mesh.levels} levels came from the edge length): {fixed}")
    for name, value, prepared, differs in given:
        if differs:
            raise ValueError(f"{name}={value!r} differs from the prepared mesh's {prepared!r}: {fixed}")


def _displaced_normals(
    mesh, noise, amplitude, direction, normals, midlevel, antialias,
    weld, weighting, subdivide, target_edge_length, max_triangles, device, out, mask, crease_angle,
):  # fmt: skip
    """What :func:`displace` and :func:`bump` share: ``(prepared, buffers, moved, normals, heights)``.

    All three per output vertex (after a crease split, if any).
    """
    check_flag("weld", weld)
    check_flag("antialias", antialias)
    prepared_here = not isinstance(mesh, PreparedMesh)
    prepared, reuse_key = _prepared(mesh, weld, weighting, subdivide, target_edge_length, max_triangles, device,
                                    mask if prepared_here else None, crease_angle)
    noise, amplitude, midlevel = _resolve(prepared, noise, amplitude, direction, midlevel, normals)
    given_mask = mask if not prepared_here else None
    check_displacement_range(noise, amplitude, midlevel,
                             mask_reach(given_mask) if given_mask is not None else prepared.mask_reach,
                             prepared.bounds_min, prepared.bounds_max, prepared.mean_edge_length,
                             analytic=normals == "analytic", direction_kind=_direction(direction)[0])
    buffers = _output_buffers(prepared, out)
    add_points = prepared.vertices is None
    analytic = normals == "analytic"
    masks = _mask_fields(prepared, None if prepared_here else mask)
    crease = prepared.crease
    # With creases the per-vertex results are intermediate: the split outputs go into the buffers.
    moved, out_normals, heights, jacobians = _run(prepared, noise, amplitude, direction, analytic, midlevel, antialias,
                                                  add_points, buffers if crease is None else None, masks,
                                                  jacobian=crease is not None)
    if not analytic:
        positions = _displaced_points(prepared, moved, add_points)
        out_normals = prepared.geometric_normals(positions)
        if crease is None:
            out_normals = _into(buffers, 1, out_normals)
    if crease is not None:
        if analytic:
            moved, out_normals, heights = crease.analytic_outputs(moved, out_normals, heights, jacobians, buffers)
        else:
            moved, out_normals, heights = crease.geometric_outputs(moved, positions, out_normals, heights, prepared,
                                                                   buffers)
    if reuse_key is not None:  # the curvature (or mask gradient) this call computed serves the next one too
        prepare_cache.keep_computed(reuse_key, prepared)
    return prepared, buffers, moved, out_normals, heights


def displace(
    mesh,
    noise: Noise | None = None,
    *,
    amplitude: float | None = None,
    direction="normal",
    normals: str = "analytic",
    midlevel: float = 0.0,
    antialias: bool = True,
    weld: bool = True,
    weighting: str | None = None,
    subdivide: int = 0,
    target_edge_length: float | None = None,
    max_triangles: int = DEFAULT_MAX_TRIANGLES,
    device=None,
    out: DisplacedMesh | None = None,
    mask=None,
    crease_angle: float | None = None,
):
    """Displace a mesh by fractal Perlin noise and give it correct normals.

    Parameters
    ----------
    mesh : trimesh.Trimesh, pyvista.PolyData, (vertices, faces[, normals]), the same of wp.array, or PreparedMesh
        Not modified. See :mod:`perlin_warp.meshes` for what each kind keeps
        (:mod:`perlin_warp.results` builds the output).
        A host mesh's preparation is kept for the next call on the same
        arrays and options (:mod:`perlin_warp.prepare_cache`: same results,
        faster).
    noise : Noise, optional
        The field, in world units. Default (:func:`default_noise`): 4 octaves
        of the reference noise whose first wavelength is the larger of 10% of
        the bounding-box diagonal and 6 mean edge lengths (at most the
        diagonal), so that even a low-poly mesh shows bumps.
    amplitude : float, optional
        World units per unit of noise. Default 0.2 times the noise's feature
        size ``1 / noise.frequency`` (2% of the diagonal at a 10% feature size).
    direction : "normal", "x", "y", "z", a 3-vector, "vector" or "curl"
        Along the base normals (the input's, welded; else geometric), along a
        fixed unit direction (height fields: a plane displaced along "z"), by
        three decorrelated noise channels (a 3D offset), or by curl noise (a
        divergence-free 3D offset that swirls without compressing:
        :func:`perlin_warp.curl`, ``midlevel`` subtracted per component; its
        analytic normals need octave frequencies within 1e-18 .. 1e18 per
        unit: with the default noise, a mesh from about 1e-16 to 1e18 units
        across; geometric normals work at any size).
    normals : {"analytic", "geometric"}
        From the noise gradient (exact, see the module docstring) or from the
        displaced triangles (area/angle weighted, ``weighting``).
    midlevel : float
        Noise value that means "no displacement" (0 for fbm; 0.5 suits the
        ridged and turbulence fractals, of about [0, 1]).
    antialias : bool
        Fade out octaves whose wavelength is under 4 mean edge lengths (gone
        at 2): they can only alias on this mesh. Default on.
    weld, weighting, subdivide, target_edge_length, max_triangles, device
        As in :func:`perlin_warp.prepare` (``weighting=None``: "area"). A
        PreparedMesh keeps those it was prepared with (passing others is an error).
    mask : (n,) float array-like or wp.array of float, optional
        Per-vertex strength multiplying the displacement (a vertex group,
        like Blender's Displace modifier takes): 0 keeps a vertex in place,
        1 displaces it fully. Linear over faces; the normals include its
        gradient. For a fresh mesh it has the input's vertex count (it is
        subdivided with the mesh); for a PreparedMesh, the prepared count
        (None: the mask given to :func:`perlin_warp.prepare`, if any).
    crease_angle : float, optional
        Degrees: keep hard edges sharp (:mod:`perlin_warp.creases`). Faces
        meeting at more than this angle do not share normals; positions stay
        welded. A vertex whose faces fall on several sides of a crease is
        split (one vertex per side, appended after the input's; polygons
        become triangles), so the result may have more vertices.
    out : DisplacedMesh of wp.array, optional
        Warp input only: an earlier result for a mesh with the same vertex
        count on the same device (typically the same PreparedMesh, frame after
        frame). Its ``vertices``, ``normals`` and ``height`` arrays are
        overwritten in place and returned instead of allocating 28 bytes a
        vertex per call (geometric normals still use scratch memory). It must
        not share memory with the mesh being displaced.

    Returns
    -------
    The same kind as ``mesh``, a new object with the same vertex count and
    order (unless subdivided) carrying normals where its library expects them
    (trimesh ``vertex_normals``; pyvista point data ``"Normals"``, active; the
    tuple's third item) and the scalar displacement ``"height"`` (trimesh
    ``vertex_attributes``, pyvista point data, the tuple's fourth item).
    Host positions keep their precision (the offset is computed in float32);
    Warp input gives wp.arrays on the same device with no host copies.
    """
    prepared, _, moved, out_normals, heights = _displaced_normals(
        mesh, noise, amplitude, direction, normals, midlevel, antialias,
        weld, weighting, subdivide, target_edge_length, max_triangles, device, out, mask, crease_angle,
    )  # fmt: skip
    add_points = prepared.vertices is None
    if add_points:
        positions = moved
    else:
        base = _host_base(prepared)
        offsets = _pool.host_array(moved)
        # numpy's type for base + offsets (float16 input gets float32 results, float64 stays float64).
        out = _pool.host_empty(base.shape, np.result_type(base.dtype, offsets.dtype))
        positions = _host_parallel.add(base, offsets, out)
    return _finish(prepared, positions, out_normals, heights)


def kernel_modules(noise: Noise | None = None, *, direction="normal", normals: str = "analytic", weld: bool = True,
                   subdivide: bool = False, masked: bool = False, crease_angle: float | None = None,
                   device=None) -> list:
    """The Warp modules that :func:`displace` or :func:`bump` with these options loads on ``device``.

    Roughly the largest first (the noise kernels), the order a queue of
    compiles wants. For compiling them ahead and in parallel on a first run
    (:func:`perlin_warp._launch.prefetch`); every module listed is loaded by
    such a call on host input (a tuple, trimesh or pyvista mesh), but the list
    may miss some (those then load on first use, as always). One exception:
    on a mesh too coarse for every warp octave, anti-aliasing fades the domain
    warp out and the call runs the unwarped kernels instead of the listed
    warped ones. ``noise``: only its kind matters (fractal type, basis, warp,
    seeded or not); None is the default noise's. ``subdivide``: whether the
    call subdivides.
    """
    from .normals import _GATHER_MODULE

    dev = resolve_device(device)
    mode, _ = _direction(direction)
    analytic = normals == "analytic"
    jacobian = crease_angle is not None and analytic
    kind = specialization(noise_params(noise if noise is not None else Noise(), dev))
    if mode == "curl" and _curl_blocked(kind[0], analytic, dev):
        field = displace_curl_block_kernel(kind[0], analytic, masked, jacobian)
    elif mode == "curl":
        field = displace_curl_kernel(kind[0], analytic, masked, jacobian)
    elif _blocked(mode, kind[0], dev):
        field = displace_block_kernel(mode, *kind, analytic, masked, jacobian)
    else:
        field = displace_kernels(*kind, analytic, masked, jacobian)[0]
    names = [field.module.name]
    if crease_angle is None and not dev.is_cuda:  # the CPU's scatters (CUDA's gathers: the next module)
        names.append("perlin_warp.normals")
    if dev.is_cuda or crease_angle is not None:  # CUDA gathers in a fixed order; creases gather on the CPU too
        names.append(_GATHER_MODULE)
    if crease_angle is not None:  # imported only when used (so that a plain call does not import them)
        from . import creases

        names.append(creases.__name__)
    if subdivide:
        from . import subdivision

        names.append(subdivision.__name__)
    if weld or masked or (analytic and mode == "normal"):  # (unwelded, the curvature and mask fits use its map)
        names.append("perlin_warp.weld")
    names.append("perlin_warp.surface")
    if not analytic:
        names.append(add_offsets.module.name)
    return [wp.get_module(name) for name in names]


def _host_base(prepared: PreparedMesh) -> np.ndarray:
    """The base positions at the input's precision, one row per output vertex."""
    if prepared.crease is None:
        return prepared.vertices
    return prepared.vertices[prepared.crease.source.numpy()]


def bump(
    mesh,
    noise: Noise | None = None,
    *,
    amplitude: float | None = None,
    direction="normal",
    normals: str = "analytic",
    midlevel: float = 0.0,
    antialias: bool = True,
    weld: bool = True,
    weighting: str | None = None,
    subdivide: int = 0,
    target_edge_length: float | None = None,
    max_triangles: int = DEFAULT_MAX_TRIANGLES,
    device=None,
    out: DisplacedMesh | None = None,
    mask=None,
    crease_angle: float | None = None,
):
    """Bump mapping: positions unchanged, normals as if the surface had been displaced.

    Same parameters and output kinds as :func:`displace`. The normals equal
    the ones :func:`displace` returns with the same arguments
    (``normals="geometric"`` bakes the displaced mesh's geometric normals onto
    the undisplaced one). Positions are bit-identical to the input's
    (after subdivision, if requested).
    """
    prepared, buffers, moved, out_normals, heights = _displaced_normals(
        mesh, noise, amplitude, direction, normals, midlevel, antialias,
        weld, weighting, subdivide, target_edge_length, max_triangles, device, out, mask, crease_angle,
    )  # fmt: skip
    add_points = prepared.vertices is None
    if add_points:
        positions = prepared.points if prepared.levels else prepared.mesh.points
        if prepared.crease is not None:
            positions = prepared.crease.rows_of(positions)
        # moved (buffers[0] with out=) is no longer needed: it takes the positions.
        positions = _into(buffers, 0, positions) if buffers else wp.clone(positions)
    else:
        positions = _host_base(prepared).copy()
    return _finish(prepared, positions, out_normals, heights)
