"""The batch's progress on stderr: files, vertices/s, failures (a live tqdm bar, or log lines).

On a terminal, one tqdm bar redrawn in place. Elsewhere (a log file, a
pipe, a job scheduler's output), plain lines instead, at most one per
:data:`LOG_INTERVAL` seconds: a bar redraws with carriage returns, which
a log keeps as one ever-growing line.
"""

from __future__ import annotations

import sys
import time

# Seconds between two progress lines when stderr is not a terminal.
LOG_INTERVAL = 15.0


class BatchProgress:
    """Progress over the outputs to make; ``quiet`` hides it. :meth:`say` prints a line above it (always)."""

    def __init__(self, total: int, quiet: bool = False, stream=None):
        self.stream = stream or sys.stderr
        self.total = total
        self.quiet = quiet
        self.live = bool(getattr(self.stream, "isatty", lambda: False)())
        self._bar = None
        if self.live and not quiet:
            from tqdm import tqdm

            self._tqdm = tqdm
            self._bar = tqdm(total=total, unit="file", desc="perlin-warp batch", file=self.stream,
                             dynamic_ncols=True, mininterval=0.5, smoothing=0.05)
        self.vertices = 0
        self.failed = 0
        self.finished = 0
        self._start = None
        self._last_line = None  # when the last log line was written, and at what count
        self._last_count = 0

    def stage(self, text: str) -> None:
        """What the batch is doing before the first file (starting workers, warming up kernels)."""
        if self._bar is not None:
            self._bar.set_postfix_str(text)
        elif not self.quiet:
            self._line(f"perlin-warp batch: {text}")

    def started(self) -> None:
        """The fan-out began: rates count from now."""
        self._start = time.perf_counter()
        self._last_line = self._start
        if self._bar is not None:
            self._bar.set_postfix_str("")

    def done(self, record: dict) -> None:
        if record["status"] == "ok":
            self.vertices += record["vertices"] or 0
        else:
            self.failed += 1
        self.finished += 1
        if self._bar is not None:
            self._bar.set_postfix_str(f"{_si(self._rate())} vertices/s, {self.failed} failed", refresh=False)
            self._bar.update(1)
        elif not self.quiet:
            now = time.perf_counter()
            if self.finished == self.total or self._last_line is None or now - self._last_line >= LOG_INTERVAL:
                self._count_line(now)

    def say(self, line: str) -> None:
        """One line on stderr that the bar does not overwrite (failures are said even with --quiet)."""
        if self._bar is not None:
            self._tqdm.write(line, file=self.stream)
        else:
            self._line(line)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
        elif not self.quiet and self.finished != self._last_count:
            self._count_line(time.perf_counter())  # where an interrupted run stopped

    def _rate(self) -> float:
        seconds = time.perf_counter() - (self._start or time.perf_counter())
        return self.vertices / seconds if seconds > 0 else 0.0

    def _count_line(self, now: float) -> None:
        self._last_line, self._last_count = now, self.finished
        self._line(f"perlin-warp batch: {self.finished}/{self.total} files, {_si(self._rate())} vertices/s, "
                   f"{self.failed} failed")

    def _line(self, text: str) -> None:
        print(text, file=self.stream, flush=True)


def _si(value: float) -> str:
    for unit, scale in (("G", 1e9), ("M", 1e6), ("k", 1e3)):
        if value >= scale:
            return f"{value / scale:.3g}{unit}"
    return f"{value:.3g}"
