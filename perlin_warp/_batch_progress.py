"""The batch's one live progress bar on stderr (tqdm): files, vertices/s, failures, ETA."""

from __future__ import annotations

import sys
import time


class BatchProgress:
    """A tqdm bar over the outputs to make; ``quiet`` hides it. :meth:`say` prints a line above it (always)."""

    def __init__(self, total: int, quiet: bool = False, stream=None):
        from tqdm import tqdm

        self.stream = stream or sys.stderr
        self._tqdm = tqdm
        live = getattr(self.stream, "isatty", lambda: False)()
        # In a log file (not a terminal) every redraw is a line: a few per minute then.
        self._bar = tqdm(total=total, unit="file", desc="perlin-warp batch", file=self.stream, disable=quiet,
                         dynamic_ncols=True, mininterval=0.5 if live else 15.0, smoothing=0.05)
        self.vertices = 0
        self.failed = 0
        self._start = None

    def stage(self, text: str) -> None:
        """What the batch is doing before the first file (starting workers, warming up kernels)."""
        self._bar.set_postfix_str(text)

    def started(self) -> None:
        """The fan-out began: rates count from now."""
        self._start = time.perf_counter()
        self._bar.set_postfix_str("")

    def done(self, record: dict) -> None:
        if record["status"] == "ok":
            self.vertices += record["vertices"] or 0
        else:
            self.failed += 1
        seconds = time.perf_counter() - (self._start or time.perf_counter())
        rate = self.vertices / seconds if seconds > 0 else 0.0
        self._bar.set_postfix_str(f"{_si(rate)} vertices/s, {self.failed} failed", refresh=False)
        self._bar.update(1)

    def say(self, line: str) -> None:
        """One line on stderr that the bar does not overwrite (failures are said even with --quiet)."""
        if self._bar.disable:
            print(line, file=self.stream, flush=True)
        else:
            self._tqdm.write(line, file=self.stream)

    def close(self) -> None:
        self._bar.close()


def _si(value: float) -> str:
    for unit, scale in (("G", 1e9), ("M", 1e6), ("k", 1e3)):
        if value >= scale:
            return f"{value / scale:.3g}{unit}"
    return f"{value:.3g}"
