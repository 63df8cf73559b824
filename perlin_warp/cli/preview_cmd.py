"""``perlin-warp preview IN``: look at the bumps before exporting (a window, a picture off-screen, or live sliders).

Options resolve exactly as ``perlin-warp displace`` resolves them (the same
scale-relative defaults from the same diagonal and mean edge length, the
same octave report and coarse-mesh warning), on a mesh prepared once.
"""

from __future__ import annotations

import os
import warnings

from ..displace import CoarseMeshWarning
from ..file_targets import replaced_file
from ..polygons import PolygonWarning
from ..surface import PrecisionWarning
from .displace_cmd import (
    check_output_size,
    check_surface,
    checked_diagonal,
    compiling_ahead,
    device_option,
    extension_of_image,
    help_formatter,
    image_beside,
    report_octaves,
    scale_of,
    target_edge_length_of,
    warn_unused_options,
)
from .errors import CliError, UsageError, raise_if_signalled
from .pyvista_loading import load_pyvista
from .files import check_input, check_output, load, vertex_mask
from .options import (
    DEFAULTS,
    add_common_options,
    add_displace_options,
    add_noise_options,
    check_options,
    resolved_amplitude,
    resolved_noise,
    settings,
)
from .progress import Progress

HELP = "show the original and the displaced mesh side by side, or tune the noise live (needs pyvista)"

EXAMPLES = """\
examples:
  perlin-warp preview bunny.obj                                  interactive window
  perlin-warp preview bunny.obj --screenshot bunny.png           off-screen picture (.png or .jpg; no display needed)
  perlin-warp preview low.obj --scalars resolution --screenshot check.png
      colour by the angle between analytic and geometric normals: large angles mean subdivide
  perlin-warp preview bunny.obj --tune --octaves 6
      sliders for amplitude, feature size, octaves and seed; key c prints the matching
      'perlin-warp displace' command, key t saves the settings as a --preset TOML

The noise and displacement options resolve exactly as in 'perlin-warp displace' (its --help gives the
defaults); -v prints the resolved values.

up axis (--up auto, the default): a height field (terrain) keeps the axis it faces; otherwise the
axis whose lowest 5% spreads widest across the other two (the model stands on it, as the y-up
data/WusonOBJ.obj does) when it clearly does (1.5 times the next); otherwise z.
"""


def add_parser(subparsers):
    parser = subparsers.add_parser("preview", help=HELP, description=HELP, epilog=EXAMPLES, formatter_class=help_formatter())
    parser.add_argument("input", metavar="IN", help="mesh file: .obj .ply .stl .off .glb")
    add_noise_options(parser)
    add_displace_options(parser)
    g = parser.add_argument_group("preview")
    g.add_argument("--screenshot", metavar="IMAGE", help="render off-screen to this .png or .jpg, no window")
    g.add_argument("--scalars", choices=("height", "resolution", "none"), default="height",
                   help="colour the displaced mesh by height (default), by normal disagreement, or not")
    g.add_argument("--show-normals", action="store_true", help="draw normal glyphs")
    g.add_argument("--up", choices=("auto", "x", "y", "z"), default="auto",
                   help="axis shown as up (default auto: see 'up axis' below)")
    g.add_argument("--tune", action="store_true",
                   help="the displaced mesh with sliders for amplitude, feature size, octaves and seed")
    g.add_argument("--save-preset", metavar="TOML",
                   help="where --tune's t key saves the settings (default: IN's name + '-preset.toml' here)")
    add_common_options(parser)
    parser.set_defaults(run=run)
    return parser


def _check_args(args) -> None:
    if args.tune and args.screenshot:
        raise UsageError("--tune opens a window with sliders; it cannot take --screenshot")
    if args.tune and args.show_normals:
        raise UsageError("--tune does not draw normal glyphs; drop --show-normals")
    if args.save_preset and not args.tune:
        raise UsageError("--save-preset names the file --tune's t key writes; add --tune")
    if args.screenshot:
        if extension_of_image(args.screenshot) is None:
            raise UsageError(f"--screenshot must name a .png or .jpg file, got {args.screenshot!r}")
        check_output(args.screenshot, None, True, mesh=False, others=[("the input", args.input)],
                     what="--screenshot image")
    if args.save_preset:
        check_output(args.save_preset, None, True, mesh=False, others=[("the input", args.input)],
                     what="--save-preset file")


def run(args) -> int:
    s = settings(args)
    progress = Progress(quiet=args.quiet, verbose=args.verbose)
    _check_args(args)
    check_options(s)  # bad option values fail before any file is read, as in displace
    warn_unused_options(progress, s)
    check_input(args.input)
    from .. import preview as preview_module  # no VTK yet: pyvista is imported when drawing

    if not args.screenshot and not preview_module.has_display():
        why = (f"the X server of DISPLAY={os.environ['DISPLAY']} does not answer" if os.environ.get("DISPLAY")
               else "DISPLAY and WAYLAND_DISPLAY are not set")
        if args.tune:  # (--tune cannot take --screenshot: say what to run instead)
            raise CliError(f"--tune opens a window with sliders, and there is no display ({why}); without --tune, "
                           "--screenshot out.png renders a picture off-screen")
        raise CliError(f"no display to open a window on ({why}); add --screenshot out.png to render a picture "
                       "off-screen")

    progress.enable_for_file(args.input)
    with compiling_ahead(s, args.input, False, device_option(s.device), checks_folds=False), \
            progress.warnings_as_lines(PolygonWarning), progress.stage("load"):
        loaded = load(args.input, faithful_obj=True)
    progress.enable_for(loaded.n_vertices)
    diagonal = checked_diagonal(args.input, loaded.vertices)
    if s.subdivides:  # as displace's, without its --force: a window of millions of vertices is no preview
        check_output_size(args.input, loaded, int(s.subdivide), target_edge_length_of(s, loaded, diagonal),
                          advice="subdivide less (perlin-warp displace --force makes such a mesh)")

    load_pyvista()  # (say it before the work, not after)
    prepared = _prepare(args, s, loaded, diagonal, progress)
    check_surface(args.input, prepared, s)
    diagonal = scale_of(prepared, diagonal)  # (as displace does: vertices no face uses do not count)
    noise, resolved = resolved_noise(s, diagonal, prepared.mean_edge_length)
    amplitude = resolved_amplitude(s, diagonal, noise)
    report_octaves(progress, s, noise, resolved, amplitude, prepared, diagonal)
    options = dict(direction=s.direction, normals=s.normals, midlevel=s.midlevel, antialias=s.antialias)
    scalars = None if args.scalars == "none" else args.scalars
    if scalars == "resolution" and not args.tune:
        del options["normals"]  # the resolution view compares both kinds itself
        if s.normals != DEFAULTS["normals"]:
            progress.warn(f"--normals {s.normals} does nothing with --scalars resolution (it compares the analytic "
                          "and the geometric normals)")

    # A screenshot is rendered beside its place and moved there: a failed render leaves the old picture.
    shot = image_beside(args.screenshot) if args.screenshot else None
    with progress.stage("render"), warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("ignore", CoarseMeshWarning)  # report_octaves has said it
        try:
            if args.tune:
                _tune(args, s, prepared, noise, amplitude, scalars, diagonal, options)
            else:
                shown = preview_module.preview(
                    prepared, noise=noise, amplitude=amplitude, bump=bool(s.bump), scalars=scalars, up=args.up,
                    screenshot=shot, show_normals=args.show_normals, **options,
                )  # fmt: skip
                if shot is None:
                    shown.show()
                else:
                    os.replace(shot, replaced_file(args.screenshot))
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        except RuntimeError as exc:
            raise_if_signalled()  # (VTK's library loads fail on a Ctrl-C as on a missing OpenGL)
            raise CliError(f"cannot render: {exc}") from None
        except OSError as exc:
            raise CliError(f"cannot write {args.screenshot!r}: {exc.strerror or exc}") from None
        finally:
            if shot is not None and os.path.exists(shot):
                os.unlink(shot)
    for message in dict.fromkeys(str(w.message) for w in caught):  # one clean line each, in order
        progress.warn(message)
    if args.screenshot and not args.quiet:
        print(f"wrote {args.screenshot}")
    return 0


def _prepare(args, s, loaded, diagonal, progress):
    """The mesh prepared once: on the host kinds for a picture, as a wp.array mesh for the tuner (out=)."""
    import perlin_warp as pw

    mesh = loaded.mesh
    subdividing = s.subdivides
    kwargs = dict(weld=s.weld, weighting=s.weighting, subdivide=int(s.subdivide),
                  target_edge_length=target_edge_length_of(s, loaded, diagonal), device=device_option(s.device),
                  mask=None if s.mask is None else vertex_mask(loaded, s.mask), crease_angle=s.crease_angle)  # fmt: skip
    stage = "prepare" + (" and subdivide" if subdividing else "")
    with progress.warnings_as_lines(PrecisionWarning, PolygonWarning), progress.stage(stage):
        try:
            if args.tune:
                from ..tune import prepare_on_device

                return prepare_on_device(mesh, **kwargs)
            return pw.prepare(mesh, **kwargs)
        except ValueError as exc:  # the options were checked: this is the mesh's content, as in displace
            raise CliError(f"{args.input!r}: {exc}") from None


def _tune(args, s, prepared, noise, amplitude, scalars, diagonal, options) -> None:
    from ..tune import Tuner

    stem, ext = os.path.splitext(args.input)
    tuner = Tuner.open(
        prepared, noise=noise, amplitude=amplitude, bump=bool(s.bump), scalars=scalars, up=args.up,
        off_screen=False, values=s.values, scale=1.0 if s.absolute else diagonal, input_path=args.input,
        output_path=f"{stem}-displaced{ext}",
        preset_path=args.save_preset or f"{os.path.basename(stem)}-preset.toml", **options,
    )  # fmt: skip
    started = dict(tuner.values)
    tuner.show()
    if tuner.values != started:
        print(tuner.command())
