"""The ``perlin-warp`` command line: ``main(argv) -> exit code``, one module per subcommand.

Exit codes: 0 success; 1 the work failed (unreadable or invalid mesh file,
unwritable output, rendering impossible); 2 the command line is wrong
(unknown option, bad option value, unknown file format, OUT equal to IN).
Errors print one line on stderr, with a traceback only under ``--debug``.
"""

from __future__ import annotations

import argparse
import os
import re
import sys

from .errors import EXIT_FAILURE, EXIT_USAGE, CliError, Terminated, UsageError, handle_signals

DESCRIPTION = """\
Make meshes bumpy the right way: fractal 3D Perlin noise with its exact analytic
gradient displaces the surface (or only its normals), in NVIDIA Warp kernels.

exit codes: 0 success, 1 failure (bad input file, unwritable output), 2 usage error.
Run 'perlin-warp COMMAND --help' for a command's options and examples.
"""


# A negative number, list of numbers (X,Y,Z) or number in exponent form; never an option name.
_NEGATIVE_VALUE = re.compile(r"^-\.?[0-9][0-9.eE+,-]*$")


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line and an exception, not a printed usage block and exit.

    A value such as ``-1,0,0`` or ``-2e-2`` is a value: argparse's own test
    of negative numbers knows only ``-1`` and ``-0.5``, and took the others
    for options ("expected one argument").
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_VALUE

    def error(self, message):
        raise UsageError(f"{message} (see '{self.prog} --help')")


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__
    from . import batch_cmd, displace_cmd, preview_cmd

    parser = _Parser(prog="perlin-warp", description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"perlin-warp {__version__}")
    subparsers = parser.add_subparsers(title="commands", metavar="COMMAND", parser_class=_Parser)
    displace_cmd.add_parser(subparsers)
    preview_cmd.add_parser(subparsers)
    batch_cmd.add_parser(subparsers)
    return parser


def _command_parser(parser: argparse.ArgumentParser, argv: list, unknown: str) -> argparse.ArgumentParser:
    """The parser ``unknown`` was given to: the subcommand's when it came after the command's name."""
    commands = next((a.choices for a in parser._actions if isinstance(a, argparse._SubParsersAction)), {})
    at = next((i for i, word in enumerate(argv) if word in commands), None)
    if at is None or unknown not in argv[at + 1:]:
        return parser
    return commands[argv[at]]


def main(argv=None) -> int:
    """Run the command line ``argv`` (default ``sys.argv[1:]``); return the exit code."""
    argv = sys.argv[1:] if argv is None else list(argv)
    debug = "--debug" in argv
    try:
        parser = build_parser()
        args, unknown = parser.parse_known_args(argv)
        if unknown:  # said by the command's own parser, so that the message points at its --help
            _command_parser(parser, argv, unknown[0]).error(f"unrecognized arguments: {' '.join(unknown)}")
        if not hasattr(args, "run"):
            raise UsageError("a command is required: displace, preview or batch (see 'perlin-warp --help')")
        if getattr(args, "init_warp", True):
            _quiet_warp()
            if not getattr(args, "quiet", False):
                _announce_compiling()
        try:
            return args.run(args)
        finally:
            launch = sys.modules.get("perlin_warp._launch")  # (not imported for --help: Warp stays unloaded)
            if launch is not None:
                launch.cancel_prefetch()  # kernels queued to compile ahead that an early end no longer needs
    except SystemExit as exc:  # --help and --version
        return int(exc.code or 0)
    except CliError as exc:
        if debug:
            raise
        print(f"perlin-warp: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except BrokenPipeError:
        # (stdout's reader went away, ``| head`` or ``| true``: what was asked is written, there is no one to tell.
        # The shell's code for a command ended by SIGPIPE, and no second error when Python flushes stdout at exit.)
        _stdout_to_devnull()
        return EXIT_BROKEN_PIPE
    except KeyboardInterrupt as exc:
        terminated = isinstance(exc, Terminated)
        print(f"perlin-warp: {'terminated' if terminated else 'interrupted'}", file=sys.stderr)
        return Terminated.exit_code if terminated else 130
    except Exception as exc:
        if debug:
            raise
        print(f"perlin-warp: error: {type(exc).__name__}: {exc} (run with --debug for the traceback)", file=sys.stderr)
        return EXIT_FAILURE


# 128 + SIGPIPE, as a shell reports a command that wrote to a closed pipe.
EXIT_BROKEN_PIPE = 141


def _stdout_to_devnull() -> None:
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        pass  # (no file descriptor: a test's captured stdout, which never breaks)


def console_main() -> int:
    """The installed ``perlin-warp`` script and ``python -m perlin_warp``: :func:`main`, then a quick exit.

    Python's shutdown runs full garbage collections over every object still
    alive: after a command that is Warp's ~170,000 (its builtins, the loaded
    kernels), and the collections took 0.15 s of a 1.4 s command on a
    655k-vertex OBJ (benchmarks/RESULTS.md). Frozen, they are skipped. Nothing
    else changes: atexit handlers, flushes and file closes run as before.
    (Not in :func:`main`, which tests and scripts call in a process that goes on.)
    """
    import gc

    handle_signals()
    code = main()
    gc.freeze()
    return code


def _announce_compiling() -> None:
    """One stderr line when a first run must compile kernels (seconds, once), instead of a silent pause."""
    from .. import _launch

    def announce(device):
        print(f"perlin-warp: compiling kernels for {device} on first use (a few seconds, once: Warp caches them)",
              file=sys.stderr, flush=True)

    _launch.first_compile_hook = announce


def _quiet_warp() -> None:
    """Keep Warp's start-up banner, module-load lines and no-GPU notice off the CLI's output.

    Warp's native library prints "could not load the CUDA driver" straight to
    file descriptor 2 on machines without a GPU; that is not news to a CPU
    user, so stderr is pointed at /dev/null while Warp initialises.
    """
    import os

    import warp as wp

    wp.config.log_level = wp.LOG_WARNING  # no banner, no module-load lines
    saved = os.dup(2)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        wp.init()
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


__all__ = ["main", "console_main", "EXIT_USAGE", "EXIT_FAILURE"]
