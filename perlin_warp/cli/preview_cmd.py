"""``perlin-warp preview IN``: look at the bumps before exporting (a window, or a PNG off-screen)."""

from __future__ import annotations

import numpy as np

from .displace_cmd import _device, _formatter
from .errors import CliError, UsageError
from .files import check_input, check_output, load
from .options import (
    add_common_options,
    add_displace_options,
    add_noise_options,
    resolved_amplitude,
    resolved_noise,
    resolved_target_edge_length,
    settings,
)
from .progress import Progress

HELP = "show the original and the displaced mesh side by side (needs pyvista)"

EXAMPLES = """\
examples:
  perlin-warp preview bunny.obj                                  interactive window
  perlin-warp preview bunny.obj --screenshot bunny.png           off-screen PNG (no display needed)
  perlin-warp preview low.obj --scalars resolution --screenshot check.png
      colour by the angle between analytic and geometric normals: large angles mean subdivide
"""


def add_parser(subparsers):
    parser = subparsers.add_parser("preview", help=HELP, description=HELP, epilog=EXAMPLES, formatter_class=_formatter())
    parser.add_argument("input", metavar="IN", help="mesh file: .obj .ply .stl .off .glb")
    add_noise_options(parser)
    add_displace_options(parser)
    parser.add_argument("--screenshot", metavar="PNG", help="render off-screen to this PNG instead of opening a window")
    parser.add_argument("--scalars", choices=("height", "resolution", "none"), default="height",
                        help="colour the displaced mesh by height (default), by normal disagreement, or not")
    parser.add_argument("--show-normals", action="store_true", help="draw normal glyphs")
    add_common_options(parser)
    parser.set_defaults(run=run)
    return parser


def run(args) -> int:
    s = settings(args)
    progress = Progress(quiet=args.quiet, verbose=args.verbose)
    check_input(args.input)
    if args.screenshot:
        if not args.screenshot.lower().endswith(".png"):
            raise UsageError(f"--screenshot must name a .png file, got {args.screenshot!r}")
        check_output(args.screenshot, None, True, mesh=False)
    try:
        from .. import preview as preview_module
    except ImportError as exc:  # pragma: no cover - pyvista is a dependency
        raise CliError(f"the preview needs pyvista: {exc}") from None
    with progress.stage("load"):
        loaded = load(args.input, faithful_obj=True)
    vertices = np.asarray(loaded.vertices, dtype=np.float64)
    diagonal = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))
    import perlin_warp as pw

    target_edge_length = resolved_target_edge_length(s, diagonal)
    try:
        work = pw.prepare(loaded.mesh, weld=s.weld, weighting=s.weighting, subdivide=int(s.subdivide),
                          target_edge_length=target_edge_length, device=_device(s.device))
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    noise, _ = resolved_noise(s, diagonal, work.mean_edge_length)
    options = dict(
        noise=noise,
        amplitude=resolved_amplitude(s, diagonal, noise),
        direction=s.direction,
        normals=s.normals,
        midlevel=s.midlevel,
        antialias=s.antialias,
        weld=s.weld,
        weighting=s.weighting,
        subdivide=int(s.subdivide),
        target_edge_length=target_edge_length,
        device=_device(s.device),
    )
    scalars = None if args.scalars == "none" else args.scalars
    if scalars == "resolution":
        del options["normals"]  # the resolution view compares both kinds itself
    with progress.stage("render"):
        try:
            if args.screenshot:
                preview_module.preview(loaded.mesh, scalars=scalars, screenshot=args.screenshot,
                                       show_normals=args.show_normals, **options)
            else:
                preview_module.preview(loaded.mesh, scalars=scalars, show_normals=args.show_normals, **options).show()
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        except RuntimeError as exc:
            raise CliError(f"cannot render: {exc}") from None
    if args.screenshot:
        print(f"wrote {args.screenshot}")
    return 0

