"""``perlin-warp displace IN OUT``: make a mesh file bumpy.

:func:`displace_file` is the whole job for one file (read, resolve the
scale-relative defaults, prepare, displace, write atomically); the command
and ``perlin-warp batch`` both run it, so a batch output is byte for byte
what ``displace`` writes with the same options.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass

import numpy as np

from .. import __version__
from ..displace import FADE_FULL_EDGES, CoarseMeshWarning
from ..meshes import result_arrays
from .errors import CliError, UsageError
from .files import check_input, check_output, extension, load, save
from .options import (
    Settings,
    add_common_options,
    add_displace_options,
    add_noise_options,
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
                                   formatter_class=_formatter())
    parser.add_argument("input", metavar="IN", help="mesh file: .obj .ply .stl .off .glb")
    parser.add_argument("output", metavar="OUT", help="mesh file to write (format from the extension)")
    add_noise_options(parser)
    add_displace_options(parser)
    parser.add_argument("--preview", metavar="PNG", help="also render a side-by-side preview to this PNG (needs pyvista)")
    parser.add_argument("--force", action="store_true", help="allow OUT to be IN (overwrite the input)")
    add_common_options(parser)
    parser.set_defaults(run=run)
    return parser


def _formatter():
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


def displace_file(input_path: str, output_path: str, s: Settings, *, force: bool = False,
                  progress: Progress | None = None, preview_path: str | None = None) -> FileResult:
    """Displace the mesh file ``input_path`` and write ``output_path`` atomically.

    ``s`` holds the merged options (:func:`perlin_warp.cli.options.settings`);
    lengths are resolved against this file's own size. Raises
    :class:`UsageError` for bad options and :class:`CliError` for files that
    cannot be read or written; ``output_path`` is then untouched.
    """
    start = time.perf_counter()
    progress = progress or Progress(quiet=True)
    resolved_noise(s, 1.0)  # bad noise options fail before any file is read
    check_input(input_path)
    check_output(output_path, input_path, force)
    subdividing = bool(s.subdivide) or s.target_edge_length is not None
    faithful = extension(input_path) == ".obj" and extension(output_path) == ".obj" and not subdividing
    device = _device(s.device)

    with progress.stage("load"):
        loaded = load(input_path, faithful_obj=faithful)
    progress.enable_for(loaded.n_vertices)
    vertices = np.asarray(loaded.vertices, dtype=np.float64)
    if not np.isfinite(vertices).all():
        bad = int((~np.isfinite(vertices).all(axis=1)).sum())
        raise CliError(f"{input_path!r} has {bad} vertex(es) with NaN or infinite coordinates")
    diagonal = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))
    if not diagonal > 0.0:
        raise CliError(f"{input_path!r} has all its vertices at one point: no size to scale by")

    import perlin_warp as pw

    with progress.stage("prepare" + (" and subdivide" if subdividing else "")):
        try:
            prepared = pw.prepare(
                loaded.mesh,
                weld=s.weld,
                weighting=s.weighting,
                subdivide=int(s.subdivide),
                target_edge_length=resolved_target_edge_length(s, diagonal),
                device=device,
            )
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    noise, resolved = resolved_noise(s, diagonal, prepared.mean_edge_length)
    amplitude = resolved_amplitude(s, diagonal, noise)
    fit = _octaves_fit(progress, s, noise, resolved, amplitude, prepared, diagonal)

    with progress.stage("bump" if s.bump else "displace"), warnings.catch_warnings():
        warnings.simplefilter("ignore", CoarseMeshWarning)  # _octaves_fit said it already
        function = pw.bump if s.bump else pw.displace
        try:
            result = function(prepared, noise, amplitude=amplitude, direction=s.direction, normals=s.normals,
                              midlevel=s.midlevel, antialias=s.antialias)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    heights = result_arrays(result)[2]

    with progress.stage("save"):
        header = f"perlin-warp {__version__}: displaced by {noise!r}, amplitude {amplitude:.6g}"
        try:
            n_vertices, n_faces = save(loaded, result, output_path, header, keep_positions=bool(s.bump))
        except OSError as exc:
            raise CliError(f"cannot write {output_path!r}: {exc.strerror or exc}") from None

    if preview_path:
        with progress.stage("preview"):
            from ..preview import save_preview

            try:
                save_preview(loaded.mesh, result, preview_path)
            except (ImportError, RuntimeError) as exc:
                raise CliError(f"cannot render the preview: {exc}") from None

    settings_out = dict(s.values)
    settings_out.update(
        frequency=noise.frequency,
        feature_size=1.0 / noise.frequency,
        period=resolved["period"],
        amplitude=amplitude,
        target_edge_length=resolved_target_edge_length(s, diagonal),
        absolute=True,
        device=str(prepared.device),
    )
    height_range = (float(heights.min()), float(heights.max())) if len(heights) else (0.0, 0.0)
    return FileResult(input_path, output_path, n_vertices, n_faces, height_range, settings_out, fit[0], fit[1],
                      time.perf_counter() - start)


def run(args) -> int:
    s = settings(args)
    progress = Progress(quiet=args.quiet, verbose=args.verbose)
    if args.preview:
        if extension_of_image(args.preview) is None:
            raise UsageError(f"--preview must name a .png or .jpg file, got {args.preview!r}")
        check_output(args.preview, None, True, mesh=False)
    done = displace_file(args.input, args.output, s, force=args.force, progress=progress, preview_path=args.preview)
    if not args.quiet:
        low, high = done.height_range
        print(
            f"wrote {args.output}: {done.n_vertices} vertices, {done.n_faces} faces, "
            f"{'normals bumped' if s.bump else 'displaced'} {low:.4g} .. {high:.4g} (world units), "
            f"{progress.elapsed:.2f} s"
        )
    return 0


def extension_of_image(path: str) -> str | None:
    """``.png`` / ``.jpg`` (``.jpeg`` too) for an image path pyvista can write, else None."""
    ext = path.lower().rsplit(".", 1)[-1] if "." in path else ""
    return {"png": ".png", "jpg": ".jpg", "jpeg": ".jpg"}.get(ext)


def _device(name):
    import warp as wp  # noqa: F401  (Warp is initialised by the CLI's main)

    from .._launch import device_name

    try:
        return device_name(name)
    except ValueError as exc:
        raise UsageError(f"--device: {exc}") from None


def _octaves_fit(progress: Progress, s, noise, resolved, amplitude, prepared, diagonal) -> tuple[float, int]:
    """Report how many octaves the mesh resolves; ``(sum of octave weights, levels of subdivision for all)``.

    With --verbose, prints the resolved values. Says it on stderr (unless
    --quiet) when anti-aliasing fades octaves, with the ``--subdivide`` that
    would keep them all; warns when even the first octave fades.
    """
    import perlin_warp as pw

    edge = prepared.mean_edge_length
    weights = pw.octave_weights(noise, edge, antialias=s.antialias)
    wavelength = 1.0 / noise.frequency
    progress.note(f"bounding-box diagonal {diagonal:.6g}, mean edge length {edge:.6g}, "
                  f"{prepared.n_vertices} vertices, {prepared.n_triangles} triangles, device {prepared.device}")
    progress.note(f"frequency {noise.frequency:.6g} (feature size {wavelength:.6g}), amplitude {amplitude:.6g}"
                  + (f", period {resolved['period']}" if resolved["period"] else ""))
    progress.note("octave weights after anti-aliasing: " + ", ".join(f"{w:.2f}" for w in weights))
    fit = float(sum(weights))
    levels = 0
    if s.antialias and edge > 0:
        levels = max(0, math.ceil(math.log2(FADE_FULL_EDGES * edge / noise.finest_wavelength)))
    if wavelength < FADE_FULL_EDGES * edge:
        first = max(1, math.ceil(math.log2(FADE_FULL_EDGES * 2.0 * edge / wavelength)))
        progress.warn(
            f"the mesh is too coarse for this feature size: features of {wavelength:.4g} span under 4 edges "
            f"(mean edge {edge:.4g}), so the bumps will barely show; subdivide first with --subdivide {first} "
            f"or --target-edge-length, or use a larger --feature-size"
        )
    elif fit < noise.octaves - 1e-9:
        progress.tell(f"{fit:.1f} of {noise.octaves} octaves fit this mesh (finer ones would alias); "
                      f"--subdivide {levels} for all")
    return fit, levels
