"""``perlin-warp displace IN OUT``: make a mesh file bumpy."""

from __future__ import annotations

import math
import warnings

import numpy as np

from .. import __version__
from ..displace import CoarseMeshWarning
from .errors import CliError, UsageError
from .files import check_input, check_output, extension, load, save
from .options import add_common_options, add_displace_options, add_noise_options, resolved_lengths, resolved_noise, settings
from .progress import Progress

HELP = "displace a mesh file by fractal Perlin noise and write it with correct normals"

EXAMPLES = """\
examples:
  perlin-warp displace bunny.obj bumpy.obj
      sane defaults at any scale: features 10% and bumps 2% of the bounding-box diagonal
  perlin-warp displace ant.obj ant_rock.obj --fractal ridged --midlevel 0.5 --octaves 6 --amplitude 0.02
  perlin-warp displace terrain.ply hills.ply --direction z --feature-size 0.25 --amplitude 0.05
  perlin-warp displace plane.obj plane_fine.obj --absolute --feature-size 40 --amplitude 2 --target-edge-length 5
  perlin-warp displace low.obj bumped.obj --bump          (normals only: bump mapping)
  perlin-warp displace in.obj out.obj --preset rocky.toml --seed 7 --preview out.png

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


def run(args) -> int:
    s = settings(args)
    progress = Progress(quiet=args.quiet, verbose=args.verbose)
    check_input(args.input)
    check_output(args.output, args.input, args.force)
    if args.preview:
        if not args.preview.lower().endswith(".png"):
            raise UsageError(f"--preview must name a .png file, got {args.preview!r}")
        check_output(args.preview, None, True, mesh=False)
    subdividing = bool(s.subdivide) or s.target_edge_length is not None
    faithful = extension(args.input) == ".obj" and extension(args.output) == ".obj" and not subdividing
    device = _device(s.device)

    with progress.stage("load"):
        loaded = load(args.input, faithful_obj=faithful)
    progress.enable_for(loaded.n_vertices)
    vertices = np.asarray(loaded.vertices, dtype=np.float64)
    if not np.isfinite(vertices).all():
        bad = int((~np.isfinite(vertices).all(axis=1)).sum())
        raise CliError(f"{args.input!r} has {bad} vertex(es) with NaN or infinite coordinates")
    diagonal = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))
    if diagonal == 0.0:
        raise CliError(f"{args.input!r} has all its vertices at one point: no size to scale by")
    noise, resolved = resolved_noise(s, diagonal)
    lengths = resolved_lengths(s, diagonal)

    import perlin_warp as pw

    with progress.stage("prepare" + (" and subdivide" if subdividing else "")):
        try:
            prepared = pw.prepare(
                loaded.mesh,
                weld=s.weld,
                weighting=s.weighting,
                subdivide=int(s.subdivide),
                target_edge_length=lengths["target_edge_length"],
                device=device,
            )
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    _report(progress, s, noise, resolved, lengths, prepared, diagonal)

    with progress.stage("bump" if s.bump else "displace"), warnings.catch_warnings():
        warnings.simplefilter("ignore", CoarseMeshWarning)  # _report said it already
        function = pw.bump if s.bump else pw.displace
        try:
            result = function(
                prepared,
                noise,
                amplitude=lengths["amplitude"],
                direction=s.direction,
                normals=s.normals,
                midlevel=s.midlevel,
                antialias=s.antialias,
            )
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    heights = np.asarray(result.vertex_attributes["height"] if hasattr(result, "vertex_attributes") else result.height)

    with progress.stage("save"):
        header = f"perlin-warp {__version__}: displaced by {noise!r}, amplitude {lengths['amplitude']:.6g}"
        try:
            n_vertices, n_faces = save(loaded, result, args.output, header)
        except OSError as exc:
            raise CliError(f"cannot write {args.output!r}: {exc.strerror or exc}") from None

    if args.preview:
        with progress.stage("preview"):
            from ..preview import save_preview

            try:
                save_preview(loaded.mesh, result, args.preview)
            except (ImportError, RuntimeError) as exc:
                raise CliError(f"cannot render the preview: {exc}") from None

    low, high = (float(heights.min()), float(heights.max())) if len(heights) else (0.0, 0.0)
    print(
        f"wrote {args.output}: {n_vertices} vertices, {n_faces} faces, "
        f"{'normals bumped' if s.bump else 'displaced'} {low:.4g} .. {high:.4g} (world units), {progress.elapsed:.2f} s"
    )
    return 0


def _device(name):
    import warp as wp

    name = str(name).lower()
    if name == "auto":
        return None
    if name == "cuda":
        name = "cuda:0"
    if name.startswith("cuda") and not wp.is_cuda_available():
        raise UsageError(f"--device {name}: no CUDA device is available here (use --device cpu)")
    try:
        wp.get_device(name)
    except Exception:
        raise UsageError(f"--device {name!r} is not a Warp device (cpu, cuda, cuda:N or auto)") from None
    return name


def _report(progress: Progress, s, noise, resolved, lengths, prepared, diagonal):
    """Warn when the mesh is too coarse for the noise; with --verbose, print the resolved values."""
    import perlin_warp as pw

    edge = prepared.mean_edge_length
    weights = pw.octave_weights(noise, edge, antialias=s.antialias)
    wavelength = 1.0 / noise.frequency
    progress.note(f"bounding-box diagonal {diagonal:.6g}, mean edge length {edge:.6g}, "
                  f"{prepared.n_vertices} vertices, {prepared.n_triangles} triangles, device {prepared.device}")
    progress.note(f"frequency {noise.frequency:.6g} (feature size {wavelength:.6g}), amplitude {lengths['amplitude']:.6g}"
                  + (f", period {resolved['period']}" if resolved["period"] else ""))
    progress.note("octave weights after anti-aliasing: " + ", ".join(f"{w:.2f}" for w in weights))
    if wavelength < 4.0 * edge:
        levels = max(1, math.ceil(math.log2(8.0 * edge / wavelength)))
        progress.warn(
            f"the mesh is too coarse for this feature size: features of {wavelength:.4g} span under 4 edges "
            f"(mean edge {edge:.4g}), so the bumps will barely show; subdivide first with --subdivide {levels} "
            f"or --target-edge-length, or use a larger --feature-size"
        )
