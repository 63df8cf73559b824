"""Progress lines on stderr for the long stages of a command."""

from __future__ import annotations

import os
import sys
import time
import warnings
from contextlib import contextmanager

# Meshes smaller than this finish each stage in a blink: no progress lines.
LARGE_MESH_VERTICES = 200_000
# Before a file is read, its size stands in for the count: an OBJ of 200k vertices with its faces
# takes about 15-20 MB.
LARGE_FILE_BYTES = 16 * 2**20


class Progress:
    """Prints ``stage... 1.23 s`` on stderr when enabled; notes, messages and warnings go to stderr too.

    ``quiet`` silences progress, :meth:`note` and :meth:`tell` (warnings stay);
    ``verbose`` prints :meth:`note`.
    """

    def __init__(self, quiet: bool = False, verbose: bool = False, stream=None):
        self.quiet = quiet
        self.verbose = verbose and not quiet
        self.stream = stream or sys.stderr
        self.enabled = False
        self.start = time.perf_counter()

    def enable_for_file(self, path: str) -> None:
        """Show stage timings (the read's first) if the file is large (or ``--verbose``)."""
        try:
            large = os.path.getsize(path) >= LARGE_FILE_BYTES
        except OSError:
            large = False
        self.enabled = not self.quiet and (self.verbose or large)

    def enable_for(self, n_vertices: int) -> None:
        """Show stage timings from now on if the mesh is large (or ``--verbose``)."""
        self.enabled = not self.quiet and (self.verbose or n_vertices >= LARGE_MESH_VERTICES)

    @contextmanager
    def stage(self, name: str):
        t0 = time.perf_counter()
        if self.enabled:
            print(f"perlin-warp: {name}...", end="", file=self.stream, flush=True)
        try:
            yield
        finally:
            if self.enabled:
                print(f" {time.perf_counter() - t0:.2f} s", file=self.stream, flush=True)

    @contextmanager
    def warnings_as_lines(self, *categories):
        """Warnings of ``categories`` raised inside become one :meth:`warn` line each, after the block.

        Put it around a :meth:`stage`, so that the lines follow the stage's
        own. Each message once, in order, also when the block raises; other
        warnings are issued again as they came.
        """
        caught = []
        try:
            with warnings.catch_warnings(record=True) as caught:
                for category in categories:
                    warnings.simplefilter("always", category)
                yield
        finally:
            for w in caught:
                if not issubclass(w.category, categories):
                    warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
            for message in dict.fromkeys(str(w.message) for w in caught if issubclass(w.category, categories)):
                self.warn(message)

    def note(self, message: str) -> None:
        if self.verbose:
            print(f"perlin-warp: {message}", file=self.stream)

    def tell(self, message: str) -> None:
        """A line worth reading on every run (not only with --verbose); silenced by --quiet."""
        if not self.quiet:
            print(f"perlin-warp: {message}", file=self.stream)

    def warn(self, message: str) -> None:
        print(f"perlin-warp: warning: {message}", file=self.stream)

    @property
    def elapsed(self) -> float:
        return time.perf_counter() - self.start
