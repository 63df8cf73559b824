"""``perlin-warp batch INPUT... --out-dir DIR``: a whole dataset in, a bumpy dataset out, on Dask workers.

Each output is made by :func:`perlin_warp.cli.displace_cmd.displace_file`,
the whole job of ``perlin-warp displace``; the engine is
:mod:`perlin_warp.batching` (imported when the command runs, so the rest of
the CLI never loads Dask).
"""

from __future__ import annotations

import contextlib
import sys

from .displace_cmd import help_formatter
from .errors import EXIT_FAILURE, EXIT_OK, Terminated
from .options import add_common_options, add_displace_options, add_noise_options, check_options, settings

HELP = "displace a whole dataset (files, folders, globs) on Dask workers, resumable, with a manifest"

EXAMPLES = """\
examples:
  perlin-warp batch meshes/ --out-dir bumpy/
      every .obj .ply .stl .off .glb under meshes/, on one worker per core
  perlin-warp batch "scans/**/*.ply" --out-dir rocks/ --variants 8 --seed 3 --fractal ridged
  perlin-warp batch meshes/ --out-dir bumpy/ --scheduler tcp://10.0.0.5:8786     an existing Dask cluster
  perlin-warp batch s3://bucket/meshes/ --out-dir s3://bucket/bumpy/ --manifest bumpy.jsonl   (needs s3fs)

outputs: DIR/RELATIVE, RELATIVE being the input's path relative to the folder given (to the part of a
  glob before its first wildcard; plain files: to the deepest folder holding them all); --format changes
  the extension. With --variants K > 1: STEM_v000.EXT .. STEM_v{K-1}.EXT (3 digits, more past 1000).

seeds: variant V of the input at RELATIVE gets
  int.from_bytes(hashlib.blake2b(f"{BASE}:{V}:{RELATIVE}".encode(), digest_size=4).digest(), "little")
  with BASE = --seed (0 when not given). The manifest records it:
  'perlin-warp displace IN OUT --seed S' with the same options writes the same bytes.

manifest: JSON Lines (default DIR/manifest.jsonl), one record per output and run: input, output, variant,
  seed, status (ok / failed / skipped), error, vertices, faces, seconds, the resolved absolute settings,
  Warp version, device. Runs append; the last record of an output is its state.

resume: a rerun skips an output whose last record is ok (or skipped) for the same input (same path,
  size and modification time), the same settings, and whose file still has the recorded size and
  modification time;
  it makes the missing, failed and changed ones. --overwrite redoes everything.

exit codes: 0 all ok (or done before), 1 some failed (see the manifest), 2 usage error, 130 Ctrl-C,
  143 SIGTERM (no temporary or half-written file is left; run the same command again to finish).
"""


def add_parser(subparsers):
    parser = subparsers.add_parser("batch", help=HELP, description=HELP, epilog=EXAMPLES, formatter_class=help_formatter())
    parser.add_argument("inputs", metavar="INPUT", nargs="+",
                        help="mesh files, folders (searched recursively) or glob patterns; local paths or fsspec URLs")
    job = parser.add_argument_group("batch")
    job.add_argument("--out-dir", required=True, metavar="DIR", help="output folder (created; mirrors the inputs)")
    job.add_argument("--variants", type=int, default=1, metavar="K",
                     help="outputs per input, each with its own seed (names: see 'outputs' below)")
    job.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: the cores here)")
    job.add_argument("--scheduler", metavar="ADDRESS",
                     help="run on an existing Dask cluster (tcp://host:port) instead of local workers")
    job.add_argument("--manifest", metavar="FILE", help="JSON Lines manifest to append to (default DIR/manifest.jsonl)")
    job.add_argument("--overwrite", action="store_true", help="redo every output, even those done before")
    job.add_argument("--force", action="store_true",
                     help="subdivide even where an output would pass displace's size check (about 4M vertices)")
    job.add_argument("--format", metavar="EXT", help="output format (obj ply stl off glb; default: the input's)")
    add_noise_options(parser)
    add_displace_options(parser)
    add_common_options(parser)
    # The shared option means something else here: the base of every output's derived seed.
    parser._option_string_actions["--seed"].help = "base of the derived seeds (default 0; see 'seeds' below)"
    # The driver needs no Warp: only the workers initialise it (and CUDA), after they start.
    parser.set_defaults(run=run, init_warp=False)
    return parser


def run(args) -> int:
    from .. import batching
    from .._batch_plan import plan_job

    s = settings(args)
    check_options(s)  # (here, where a preset's values are told from the flags: the plan checks them again)
    values = s.values
    batching.check_engine(args.workers, args.scheduler, None)
    # An existing cluster is reached before planning: if it cannot be, nothing is created.
    if args.scheduler is not None and not args.quiet:
        print(f"perlin-warp: connecting to {args.scheduler}", file=sys.stderr, flush=True)
    client = batching.connect(args.scheduler) if args.scheduler is not None else contextlib.nullcontext()
    with client:
        job = plan_job(args.inputs, args.out_dir, values, variants=args.variants, fmt=args.format,
                       manifest=args.manifest, overwrite=args.overwrite, force=args.force)
        outcome = batching.run_job(job, workers=args.workers, client=client if args.scheduler else None,
                                   quiet=args.quiet, verbose=args.verbose)
    print(outcome.summary(job.manifest), flush=True)
    if outcome.interrupted:
        # perlin-warp's main: "interrupted" / "terminated" on stderr, exit 130 / 143
        raise Terminated() if outcome.terminated else KeyboardInterrupt()
    return EXIT_FAILURE if outcome.failed else EXIT_OK
