"""``perlin-warp displace IN OUT``: make a mesh file bumpy.

:func:`displace_file` is the whole job for one file (read, resolve the
scale-relative defaults, prepare, displace, write atomically); the command
and ``perlin-warp batch`` both run it, so a batch output is byte for byte
what ``displace`` writes with the same options.
"""

from __future__ import annotations

import math
import os
import time
import warnings
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from .. import __version__, _pool, prepare_cache
from ..displace import FADE_FULL_EDGES, CoarseMeshWarning
from ..file_targets import kept_old_content, other_names, replaced_file
from ..meshes import nonfinite_rows
from ..normals import box_diagonal
from ..polygons import PolygonWarning
from ..results import HeightRenamedWarning, SubdivisionWarning, result_arrays
from ..surface import DEFAULT_MAX_TRIANGLES, PrecisionWarning, float32_bounds, prepare_uncopied
from . import kept_input
from .errors import CliError, UsageError, raise_if_signalled
from .pyvista_loading import load_pyvista
from .files import check_input, check_output, extension, load, nonfinite_texture_coordinates, save, vertex_mask
from .glb_write import UNSIGNED_BYTE
from .left_out import say_what_reading_lost
from .options import (
    DEFAULTS,
    Settings,
    add_common_options,
    add_displace_options,
    add_noise_options,
    check_options,
    resolved_amplitude,
    resolved_noise,
    resolved_target_edge_length,
    settings,
)
from .progress import Progress

HELP = "displace a mesh file by fractal Perlin noise and write it with correct normals"

EXAMPLES = """\
examples:
  perlin-warp displace bunny.obj bumpy.obj
      sane defaults at any scale and resolution (see "defaults" below)
  perlin-warp displace ant.obj ant_rock.obj --fractal ridged --midlevel 0.5 --octaves 6 --amplitude 0.02
  perlin-warp displace terrain.ply hills.ply --direction z --feature-size 0.25 --amplitude 0.05
  perlin-warp displace plane.obj plane_fine.obj --absolute --feature-size 40 --amplitude 2 --target-edge-length 5
  perlin-warp displace low.obj bumped.obj --bump          (normals only: bump mapping)
  perlin-warp displace in.obj out.obj --preset rocky.toml --seed 7 --preview out.png

defaults (when --feature-size / --frequency / --amplitude are not given):
  feature size = the larger of 0.1 x the bounding-box diagonal and 6 mean edge lengths, at most the
  diagonal (so the first octave survives anti-aliasing even on a low-poly mesh); amplitude = 0.2 x the
  feature size; 4 octaves. -v prints the values resolved for the mesh.

A preset is a TOML file of option names, e.g.:  octaves = 6   fractal = "ridged"   amplitude = 0.02
OBJ -> OBJ keeps the file as written (vertex order, polygons, vt, groups, materials) and replaces v and vn.
"""


def add_parser(subparsers):
    parser = subparsers.add_parser("displace", help=HELP, description=HELP, epilog=EXAMPLES,
                                   formatter_class=help_formatter())
    parser.add_argument("input", metavar="IN", help="mesh file: .obj .ply .stl .off .glb")
    parser.add_argument("output", metavar="OUT", help="mesh file to write (format from the extension)")
    add_noise_options(parser)
    add_displace_options(parser)
    parser.add_argument("--preview", metavar="IMAGE", help="also render a side-by-side preview to this .png or .jpg (needs pyvista)")
    parser.add_argument("--force", action="store_true", help="allow OUT to be IN (overwrite the input)")
    add_common_options(parser)
    parser.set_defaults(run=run)
    return parser


def help_formatter():
    import argparse

    return argparse.RawDescriptionHelpFormatter


@dataclass
class FileResult:
    """What :func:`displace_file` did: counts, the height range and the absolute settings it resolved."""

    input: str
    output: str
    n_vertices: int
    n_faces: int
    height_range: tuple
    # Absolute values (world units) of every setting, after the scale-relative defaults.
    resolved: dict
    # Sum of the octave weights after anti-aliasing, and the levels of subdivision that would keep all octaves.
    octaves_fit: float
    subdivide_for_all: int
    seconds: float


def checked_diagonal(path: str, vertices) -> float:
    """The bounding-box diagonal of a loaded file's vertices; CliError if one is not finite or it is 0."""
    vertices = np.asarray(vertices, dtype=np.float64)
    bad = nonfinite_rows(vertices)
    if len(bad):
        raise CliError(f"{path!r} has {len(bad)} vertex(es) with NaN or infinite coordinates")
    try:  # (the range first: a diagonal past it would overflow, with a numpy warning)
        lo, hi = float32_bounds(vertices)
    except ValueError as exc:
        raise CliError(f"{path!r}: {exc}") from None
    diagonal = box_diagonal(lo, hi)
    if not diagonal > 0.0:
        raise CliError(f"{path!r} has all its vertices at one point: no size to scale by")
    return diagonal


def target_edge_length_of(s: Settings, loaded, diagonal: float) -> float | None:
    """``--target-edge-length`` in world units; a relative one is taken of the vertices the faces use.

    (As the relative units are after preparing, :func:`scale_of`: a stray
    vertex no face uses would otherwise lengthen it; ``displace`` and
    ``preview`` both resolve it here.)
    """
    relative = s.target_edge_length is not None and not s.absolute
    return resolved_target_edge_length(s, _used_diagonal(loaded, diagonal) if relative else diagonal)


def scale_of(prepared, diagonal: float) -> float:
    """The diagonal the relative units and defaults follow: of the vertices with a normal once prepared.

    Vertices no face uses (left by an exporter) do not size the bumps, as in the API's defaults.
    """
    return prepared.surface_diagonal if prepared.surface_diagonal != prepared.diagonal else diagonal


def _used_diagonal(loaded, diagonal: float) -> float:
    """The bounding-box diagonal of the vertices some face uses (``diagonal``, all of them, when every one is)."""
    vertices = np.asarray(loaded.vertices)
    triangles = np.asarray(_triangles(loaded)).ravel()
    if len(triangles) == 0 or triangles.min() < 0 or triangles.max() >= len(vertices):
        return diagonal  # (bad indices: the preparation names them)
    used = np.zeros(len(vertices), dtype=bool)
    used[triangles] = True
    if used.all():
        return diagonal
    corners = vertices[used].astype(np.float64)
    return box_diagonal(corners.min(axis=0), corners.max(axis=0))


def _triangles(loaded):
    """The loaded mesh's triangles (m, 3) (a faithful OBJ's, or trimesh's)."""
    return loaded.mesh[1] if loaded.obj is not None else loaded.mesh.faces


def image_beside(path: str) -> str:
    """A new temporary name beside the image ``path`` (:func:`perlin_warp.image_files.temporary_beside`)."""
    from ..image_files import temporary_beside

    return temporary_beside(path)


def _render_preview(loaded, result, preview_path: str, bump: bool, progress) -> str:
    """Render the preview to a new file beside ``preview_path``; returns that file's path."""
    from ..preview import save_preview

    rendered = image_beside(preview_path)
    with progress.stage("preview"):
        load_pyvista()
        try:
            save_preview(loaded.mesh, result, rendered, bump=bump)
        except BaseException as exc:
            if os.path.exists(rendered):
                os.unlink(rendered)
            if not isinstance(exc, (ImportError, RuntimeError, OSError)):
                raise
            raise_if_signalled()  # (a Ctrl-C inside VTK's imports and library loads fails them)
            detail = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
            raise CliError(f"cannot render the preview {preview_path!r}: {detail}") from None
    return rendered


def displace_file(input_path: str, output_path: str, s: Settings, *, force: bool = False,
                  progress: Progress | None = None, preview_path: str | None = None,
                  keep_input: bool = False, mtllib_folder: str | None = None) -> FileResult:
    """Displace the mesh file ``input_path`` and write ``output_path`` atomically.

    ``s`` holds the merged options (:func:`perlin_warp.cli.options.settings`);
    lengths are resolved against this file's own size. Raises
    :class:`UsageError` for bad options and :class:`CliError` for files that
    cannot be read or written; ``output_path`` is then untouched.

    ``keep_input``: keep the file read and its preparation for the next call
    on the same bytes (:mod:`perlin_warp.cli.kept_input`,
    :mod:`perlin_warp.prepare_cache`; what a batch worker does between the
    variants of one input). The output is the same bytes either way.
    ``mtllib_folder``: where the output is meant to be, when ``output_path``
    is a staging copy moved there afterwards (an OBJ's ``mtllib`` paths are
    made relative to it).
    """
    start = time.perf_counter()
    progress = progress or Progress(quiet=True)
    check_options(s)  # bad option values fail before any file is read
    warn_unused_options(progress, s)
    check_input(input_path)
    check_output(output_path, input_path, force)
    shared = other_names(output_path)  # (counted before the write replaces the file; said once it has)
    subdividing = s.subdivides
    faithful = extension(input_path) == ".obj" and extension(output_path) == ".obj" and not subdividing
    device = device_option(s.device)

    progress.enable_for_file(input_path)
    with compiling_ahead(s, input_path, extension(output_path) == ".obj", device), \
            progress.warnings_as_lines(PolygonWarning), progress.stage("load"):
        # An STL's corners are welded anyway: merged once, before six copies of each vertex are displaced.
        merged = extension(input_path) == ".stl" and s.weld
        if keep_input:
            loaded = kept_input.load_keeping(input_path, faithful, stl_merged=merged)
        else:
            loaded = load(input_path, faithful_obj=faithful)
            if merged:
                from .stl_corners import shared_corners

                loaded = shared_corners(loaded)
    progress.enable_for(loaded.n_vertices)
    say_what_reading_lost(progress, loaded, output_path)
    if extension(input_path) == extension(output_path) == ".ply" and (subdividing or s.crease_angle is not None):
        from .ply_carry import carry_ply_properties

        loaded = carry_ply_properties(loaded)  # the new vertices get the file's other numbers too, interpolated
    # trimesh's colours are bytes: an OBJ or OFF output writes the file's own numbers, a GLB output its COLOR_0 as
    # finely as the file held them (a GLB's 8-bit COLOR_0 is trimesh's already: left to it).
    if extension(output_path) in (".obj", ".off") or (extension(output_path) == ".glb"
                                                        and loaded.colour_type != UNSIGNED_BYTE):
        from .fine_colours import carry_fine_colours

        loaded = carry_fine_colours(loaded, keep_alpha=extension(output_path) == ".glb")
    diagonal = checked_diagonal(input_path, loaded.vertices)
    bad_uv = nonfinite_texture_coordinates(loaded) if extension(output_path) in (".obj", ".ply", ".glb") else 0
    if bad_uv:  # (STL and OFF outputs hold no texture coordinates)
        how = "interpolated where the subdivision adds vertices" if subdividing else "as they are"
        progress.warn(f"{input_path!r} has {bad_uv} texture coordinate{'s' if bad_uv > 1 else ''} with NaN or "
                      f"infinite numbers: the output carries them, {how}")

    import perlin_warp as pw

    target_edge_length = target_edge_length_of(s, loaded, diagonal)
    if subdividing and not force:
        check_output_size(input_path, loaded, int(s.subdivide), target_edge_length)
    stage = "prepare" + (" and subdivide" if subdividing else "")
    with progress.warnings_as_lines(PrecisionWarning, PolygonWarning), progress.stage(stage):
        options = dict(weld=s.weld, weighting=s.weighting, subdivide=int(s.subdivide),
                       target_edge_length=target_edge_length, mask=None if s.mask is None else vertex_mask(loaded, s.mask),
                       crease_angle=s.crease_angle, device=device)
        reuse_key = None
        try:
            if keep_input:
                prepared, reuse_key = prepare_cache.prepare_reusing(loaded.mesh, max_triangles=DEFAULT_MAX_TRIANGLES,
                                                                    **options)
            else:
                prepared = prepare_uncopied(loaded.mesh, **options)  # (the loaded mesh is ours: no copy)
        except ValueError as exc:  # the options were checked: this is the mesh's content
            raise CliError(f"{input_path!r}: {exc}") from None
    check_surface(input_path, prepared, s)
    diagonal = scale_of(prepared, diagonal)
    noise, resolved = resolved_noise(s, diagonal, prepared.mean_edge_length)
    amplitude = resolved_amplitude(s, diagonal, noise)
    fit = report_octaves(progress, s, noise, resolved, amplitude, prepared, diagonal)

    with progress.warnings_as_lines(SubdivisionWarning), progress.stage("bump" if s.bump else "displace"), \
            warnings.catch_warnings():
        warnings.simplefilter("ignore", CoarseMeshWarning)  # report_octaves said it already
        if loaded.carried:  # the file's own height among them: the PLY writer says so, naming the file
            warnings.simplefilter("ignore", HeightRenamedWarning)
        function = pw.bump if s.bump else pw.displace
        try:
            result = function(prepared, noise, amplitude=amplitude, direction=s.direction, normals=s.normals,
                              midlevel=s.midlevel, antialias=s.antialias)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    if reuse_key is not None:
        prepare_cache.keep_computed(reuse_key, prepared)  # the curvature this job computed, for the next variant
    moved, _, heights = result_arrays(result)
    if not s.bump:
        warn_folds(progress, s, prepared, moved, amplitude, diagonal)

    # The preview is rendered first, beside its place, and moved there once OUT is saved: a command that
    # fails leaves neither a new OUT nor a new preview.
    rendered = _render_preview(loaded, result, preview_path, bool(s.bump), progress) if preview_path else None
    try:
        # (What the writers warn of, a file's property left out or renamed, as one line each.)
        with progress.warnings_as_lines(SubdivisionWarning, UserWarning), progress.stage("save"):
            header = f"perlin-warp {__version__}: displaced by {noise!r}, amplitude {amplitude:.6g}"
            try:
                n_vertices, n_faces = save(loaded, result, output_path, header, keep_positions=bool(s.bump),
                                           mtllib_folder=mtllib_folder)
            except OSError as exc:
                raise CliError(f"cannot write {output_path!r}: {exc.strerror or exc}") from None
        if shared:  # (the write is a rename, so that a failed one leaves the old file whole)
            progress.warn(kept_old_content(replaced_file(output_path), shared))
        if rendered is not None:
            try:
                os.replace(rendered, replaced_file(preview_path))
            except OSError as exc:
                raise CliError(f"cannot write the preview {preview_path!r}: {exc.strerror or exc}") from None
            rendered = None
    finally:
        if rendered is not None and os.path.exists(rendered):
            os.unlink(rendered)

    settings_out = dict(s.values)
    settings_out.update(
        frequency=noise.frequency,
        feature_size=1.0 / noise.frequency,
        period=resolved["period"],
        amplitude=amplitude,
        target_edge_length=target_edge_length,
        absolute=True,
        device=str(prepared.device),
    )
    height_range = (float(heights.min()), float(heights.max())) if len(heights) else (0.0, 0.0)
    return FileResult(input_path, output_path, n_vertices, n_faces, height_range, settings_out, fit[0], fit[1],
                      time.perf_counter() - start)


def run(args) -> int:
    limit = _pool.limit_bytes
    if _pool.LIMIT_VARIABLE not in os.environ:
        # One mesh: reuse within the one call is rare, and idle buffers raised the peak memory by
        # ~85 MB on a 655k-vertex OBJ. A batch keeps reusing them from file to file. (This sets the
        # process-wide limit while the command runs: the CLI's process does nothing else.)
        _pool.limit_bytes = 0
    try:
        return _run(args)
    finally:
        _pool.limit_bytes = limit


def _run(args) -> int:
    s = settings(args)
    progress = Progress(quiet=args.quiet, verbose=args.verbose)
    if args.preview:
        if extension_of_image(args.preview) is None:
            raise UsageError(f"--preview must name a .png or .jpg file, got {args.preview!r}")
        check_output(args.preview, None, True, mesh=False, others=[("the input", args.input), ("OUT", args.output)],
                     what="--preview image")
    done = displace_file(args.input, args.output, s, force=args.force, progress=progress, preview_path=args.preview)
    if not args.quiet:
        low, high = done.height_range
        print(
            f"wrote {args.output}: {done.n_vertices} vertices, {done.n_faces} faces, "
            f"{'normals bumped' if s.bump else 'displaced'} {low:.4g} .. {high:.4g} (world units), "
            f"{progress.elapsed:.2f} s"
        )
    return 0


# Subdivision that would write more vertices than this needs --force (a typo in
# --target-edge-length can otherwise mean minutes of work and gigabytes on disk).
MAX_OUTPUT_VERTICES = 4_000_000
# Roughly what a vertex costs in an OBJ with v, vn and vt, faces included.
OBJ_BYTES_PER_VERTEX = 110


def warn_unused_options(progress, s: Settings) -> None:
    """A warning line for each option given that the others make do nothing (it was likely meant to)."""
    if s.ridge_offset != DEFAULTS["ridge_offset"] and s.fractal != "ridged":
        progress.warn(f"--ridge-offset {s.ridge_offset:g} does nothing without --fractal ridged")
    if s.warp_octaves is not None and not s.warp:
        progress.warn("--warp-octaves does nothing without --warp")
    # One octave (and warp fields of one) has no next octave for the ratios to scale.
    single = s.octaves == 1 and (not s.warp or (s.warp_octaves or s.octaves) == 1)
    unused = [f"--{key} {getattr(s, key):g}" for key in ("lacunarity", "gain") if getattr(s, key) != DEFAULTS[key]]
    if single and unused:
        progress.warn(f"{' and '.join(unused)} {'do' if len(unused) > 1 else 'does'} nothing with --octaves 1")


def check_surface(path: str, prepared, s: Settings) -> None:
    """CliError when no vertex has a normal to move along: every face is degenerate (zero area)."""
    along_normals = s.direction == "normal" or s.bump
    if along_normals and prepared.n_triangles and not prepared.any_normal:
        raise CliError(f"{path!r}: every face has zero area, so no vertex has a normal to displace along "
                       "(--direction x, y, z or a vector moves them anyway)")


def warn_folds(progress, s: Settings, prepared, moved: np.ndarray, amplitude: float, diagonal: float) -> None:
    """A warning line when the displacement turned triangles over, naming the ``--amplitude`` that turns none.

    ``moved``: the result's vertices; its first ``prepared``'s vertices are
    the prepared ones (a crease split appends copies, at the same places).
    Counted in the prepared triangles (polygons are split into them). The
    amplitude named is in the user's units (of the diagonal unless
    ``--absolute``), rounded toward 0 to two digits.
    """
    from ..folds import folds

    found = folds(prepared.vertices, moved[: len(prepared.vertices)], prepared.triangles)
    if not found.count:
        return
    what = (f"{found.count} of {found.faces} triangles turned over (their normals by more than 90 degrees: the "
            "displacement folds the surface over itself there)")
    limit = abs(amplitude) * found.safe_scale / (1.0 if s.absolute else diagonal)
    if not (found.safe_scale < 1.0 and limit > 0.0):  # (no smaller amplitude to name)
        progress.warn(what)
        return
    step = 10.0 ** (math.floor(math.log10(limit)) - 1)
    safe = math.copysign(math.floor(limit / step) * step, amplitude)
    progress.warn(f"{what}; at --amplitude {safe:.2g} or nearer 0 none do")


def check_output_size(path: str, loaded, subdivide: int, target_edge_length: float | None,
                      advice: str = "pass --force to make it anyway, or subdivide less") -> None:
    """UsageError when subdividing would make more than MAX_OUTPUT_VERTICES vertices (``--force`` skips this).

    With a target edge length the message names it (the levels came from it,
    not from --subdivide) and "subdivide less" in ``advice`` becomes "a longer
    --target-edge-length".
    """
    from ..surface import DEFAULT_MAX_TRIANGLES
    from ..subdivision import subdivision_levels

    vertices = np.asarray(loaded.vertices, dtype=np.float64)
    triangles = np.asarray(_triangles(loaded))
    levels = subdivide
    if target_edge_length is not None:
        corners = vertices[triangles]
        edges = np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2)
        levels = subdivision_levels(float(edges.mean()), target_edge_length, len(triangles), DEFAULT_MAX_TRIANGLES)
    out_triangles = len(triangles) * 4**levels
    # Each level adds one vertex per edge, about 1.5 per triangle of the level before.
    out_vertices = len(vertices) + int(1.5 * len(triangles) * (4**levels - 1) / 3)
    if out_vertices > MAX_OUTPUT_VERTICES:
        what = f"subdividing {path!r} {levels} times"
        if target_edge_length is not None:
            what = (f"the target edge length ({target_edge_length:.4g} world units) subdivides {path!r} {levels} "
                    "times, which")
            advice = advice.replace("subdivide less", "use a longer --target-edge-length")
        raise UsageError(
            f"{what} would make about {out_vertices / 1e6:.1f}M vertices and "
            f"{out_triangles / 1e6:.1f}M triangles (~{out_vertices * OBJ_BYTES_PER_VERTEX / 1e9:.1f} GB as OBJ); "
            f"{advice}"
        )


def extension_of_image(path: str) -> str | None:
    """``.png`` / ``.jpg`` (``.jpeg`` too) for an image path pyvista can write, else None."""
    from ..image_files import image_extension

    return image_extension(path)


@contextmanager
def compiling_ahead(s: Settings, input_path: str, writes_obj: bool, device, checks_folds: bool = True):
    """Around the read of ``input_path``: on a first run (a cold kernel cache), compile the kernels ahead.

    Starts :func:`perlin_warp._launch.prefetch` of the modules the command
    will load, in parallel: before the read when the read itself compiles
    (an OBJ: its reading kernels take ~3 s on the 2-core machine, and go
    last in the queue, so that the read takes them back and builds them
    itself while the background threads build the rest, the noise and the
    writing kernels first), else once the file has read
    well (a file that fails to read compiles nothing). With Warp's cache
    warm this does nothing. Only a hint: options it cannot resolve are left
    to the command to report. ``checks_folds``: the command counts the faces
    the displacement turns over (:func:`warn_folds`; not with ``--bump``).
    """
    reads_obj = extension(input_path) == ".obj"
    folds = checks_folds and not s.bump
    if reads_obj:
        _compile_ahead(s, True, writes_obj, device, folds)
    yield
    if not reads_obj:
        _compile_ahead(s, False, writes_obj, device, folds)


def _compile_ahead(s: Settings, reads_obj: bool, writes_obj: bool, device, checks_folds: bool) -> None:
    from .. import _launch
    from ..displace import kernel_modules

    try:
        noise, _ = resolved_noise(s, 1.0)  # only its kind matters here
        dev = _launch.resolve_device(device)
        modules = kernel_modules(noise, direction=s.direction, normals=s.normals, weld=s.weld,
                                 subdivide=s.subdivides, masked=s.mask is not None, crease_angle=s.crease_angle,
                                 device=dev)
    except (UsageError, ValueError):
        return  # said with the flag's name where the command resolves it
    # The queue's order is the background threads' (one on 2 cores): the noise kernels, the largest and
    # needed once the mesh is prepared; then the writing kernels, needed last but the next largest; then
    # the preparation's small modules, which the command, needing them first, mostly takes back and
    # builds itself meanwhile; the reading kernels last, taken back at once by the read.
    _launch.prefetch(modules[:1], dev)
    if writes_obj:
        from .._obj_write_kernels import measure_units

        _launch.prefetch([measure_units.module], "cpu")
    _launch.prefetch(modules[1:], dev)
    if checks_folds:
        from ..folds import fold_kernel_module

        _launch.prefetch([fold_kernel_module()], "cpu")
    if reads_obj:
        from .._obj_kernels import count_pieces

        _launch.prefetch([count_pieces.module], "cpu")


def device_option(name):
    """``--device`` as the API takes it (None for auto); UsageError naming the flag otherwise."""
    from .._launch import device_name

    try:
        return device_name(name)
    except ValueError as exc:
        raise UsageError(f"--device: {exc}") from None


def report_octaves(progress: Progress, s, noise, resolved, amplitude, prepared, diagonal) -> tuple[float, int]:
    """Report how many octaves the mesh resolves; ``(sum of octave weights, levels of subdivision for all)``.

    With --verbose, prints the resolved values. Says it on stderr (unless
    --quiet) when anti-aliasing fades octaves, with the ``--subdivide`` that
    would keep them all; warns when even the first octave fades.
    """
    from ..displace import first_octave_fades, octave_weights

    edge = prepared.mean_edge_length
    weights = octave_weights(noise, edge, antialias=s.antialias)
    wavelength = 1.0 / noise.frequency
    progress.note(f"bounding-box diagonal {diagonal:.6g}, mean edge length {edge:.6g}, "
                  f"{prepared.n_vertices} vertices, {prepared.n_triangles} triangles, device {prepared.device}")
    progress.note(f"frequency {noise.frequency:.6g} (feature size {wavelength:.6g}), amplitude {amplitude:.6g}"
                  + (f", period {resolved['period']}" if resolved["period"] else ""))
    progress.note("octave weights after anti-aliasing: " + ", ".join(f"{w:.2f}" for w in weights))
    fit = float(sum(weights))
    levels = _levels_until_octave_fits(s, noise, diagonal, edge, noise.octaves - 1) if s.antialias else 0
    more = _finer_mesh(s, levels, edge, diagonal) if levels is not None else "a larger --feature-size"
    if first_octave_fades(noise, edge, s.antialias):
        first = _levels_until_octave_fits(s, noise, diagonal, edge, 0)
        if first is None:
            advice = "use a larger --feature-size (or subdivide, with --target-edge-length)"
        else:
            advice = f"subdivide first ({_finer_mesh(s, first, edge, diagonal)} for the first octave"
            if levels is not None and levels > first:
                advice += f", {_finer_mesh(s, levels, edge, diagonal)} for all"
            advice += "), or use a larger --feature-size"
        progress.warn(
            f"the mesh is too coarse for this feature size: features of {wavelength:.4g} span under "
            f"{FADE_FULL_EDGES:g} edges (mean edge {edge:.4g}), so the bumps will barely show; {advice}"
        )
    elif fit < noise.octaves - 1e-9:
        progress.tell(f"{fit:.1f} of {noise.octaves} octaves fit this mesh (finer ones would alias); {more} for all")
    return fit, levels if levels is not None else -1


def _finer_mesh(s, levels: int, edge: float, diagonal: float) -> str:
    """The option that subdivides ``levels`` more times than this command did (``edge``: the mean edge now).

    Counted from the mesh as given, in the option the user chose: ``--subdivide N`` with what was asked
    added, or ``--target-edge-length`` (in the user's units) when that was the one given.
    """
    if s.target_edge_length is not None:
        target = edge / 2**levels / (1.0 if s.absolute else diagonal)
        return f"--target-edge-length {target:.3g}"
    asked = int(s.subdivide)
    return f"--subdivide {asked + levels}" + (f" rather than {asked}" if asked else "")


def _levels_until_octave_fits(s, noise, diagonal: float, edge: float, octave: int) -> int | None:
    """Levels of subdivision after which octave ``octave`` (0: the first) keeps full weight (None: not within 8).

    With the default feature size, the feature size itself shrinks with the
    edges (6 mean edges) down to 10% of the diagonal: the count follows it.
    """
    from ..defaults import default_feature_size

    given = s.frequency is not None or s.feature_size is not None
    for levels in range(9):
        e = edge / 2**levels
        wavelength = 1.0 / noise.frequency if given else default_feature_size(diagonal, e)
        if wavelength / noise.lacunarity ** octave >= FADE_FULL_EDGES * e:
            return levels
    return None
