"""The batch manifest: JSON Lines, one record per output per run, appended by the driver alone.

A record (a JSON object on one line) holds ``input``, ``output``, ``relative``
(the input's relative path, the seed's key), ``variant``, ``seed``, ``status``
(``ok`` / ``failed`` / ``skipped``), ``error`` (the one-sentence message, or
null), ``vertices``, ``faces``, ``seconds``, ``resolved`` (the absolute
settings used: feature size, amplitude, ... in world units), ``settings`` (the
settings asked for, compared on resume), ``input_size`` / ``input_modified``
(the input as it was read), ``output_size`` / ``output_stamp`` (the output
as made: its modification time, compared on resume), ``warnings``, ``warp`` (Warp's
version), ``device``, ``perlin_warp`` (version) and ``time`` (UTC, when the
driver wrote the record).

Each run appends; the last record of an output is its state. Every record is
one ``write`` of one whole line to a file opened for appending, without
buffering, so a reader (or a run after Ctrl-C) only ever sees whole lines.
"""

from __future__ import annotations

import contextlib
import json
import os
import time

from .cli.errors import CliError


class ManifestWriter:
    """Appends records to ``path``, one whole line per write (already in the OS's hands when ``write`` returns)."""

    def __init__(self, path: str):
        self.path = path
        self.created = not os.path.exists(path)  # (for a job refused at its start: see discard_if_unused)
        self.records_written = 0
        try:
            self._fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
            # A line cut short by a crash (power loss, kill -9 of a writer) must not swallow the next record.
            size = os.fstat(self._fd).st_size
            if size and _last_byte(path, size) != b"\n":
                os.write(self._fd, b"\n")
        except OSError as exc:  # (the job's folders go again: run_job removes what it created)
            if getattr(self, "_fd", None) is not None:
                os.close(self._fd)
            self._fd = None
            raise CliError(f"cannot write the manifest {path!r}: {exc.strerror or exc}") from None

    def write(self, record: dict) -> dict:
        """Append ``record`` with its ``time``; return it as written."""
        record = dict(record, time=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()))
        data = (json.dumps(record, sort_keys=True) + "\n").encode("utf-8")
        size = None
        try:
            status = os.fstat(self._fd)
            if status.st_nlink == 0:  # (a removed file takes appends without a word)
                raise CliError(f"the manifest {self.path!r} was removed during the run (with its output folder?): "
                               "the run stops, as what it records would be lost")
            size = status.st_size
            # One system call per line: an interrupt lands before or after it, never inside a line.
            written = os.write(self._fd, data)
            while written < len(data):  # short writes happen only on full disks and the like
                written += os.write(self._fd, data[written:])
        except OSError as exc:
            if size is not None:  # a line the disk took only part of goes: a reader sees whole lines only
                with contextlib.suppress(OSError):
                    os.ftruncate(self._fd, size)
            raise CliError(f"cannot write the manifest {self.path!r}: {exc.strerror or exc} (the outputs made since "
                           "its last record have none: a run again makes them again)") from None
        self.records_written += 1
        return record

    def discard_if_unused(self) -> None:
        """Close, and remove the file if this writer created it and wrote nothing (a job that never started)."""
        try:
            self.close()
        except CliError:  # (the error on its way out says what went wrong first)
            pass
        if self.created and not self.records_written:
            try:
                os.unlink(self.path)
            except OSError:
                pass

    def close(self) -> None:
        """Flush to the disk and close; CliError naming the manifest if the disk refuses."""
        if self._fd is not None:
            fd, self._fd = self._fd, None
            try:
                os.fsync(fd)
            except OSError as exc:
                raise CliError(f"cannot write the manifest {self.path!r}: {exc.strerror or exc}") from None
            finally:
                os.close(fd)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def read_manifest(path: str) -> dict:
    """``{output: last record}`` of the manifest at ``path`` ({} if there is none)."""
    try:
        records = read_records(path)
    except FileNotFoundError:
        return {}
    return {r["output"]: r for r in records if isinstance(r, dict) and isinstance(r.get("output"), str)}


def read_records(path: str) -> list:
    """Every record of the manifest at ``path``, in the order written.

    Lines that are not JSON (a line cut short by a crash or a full disk, bytes
    that are not UTF-8) are left out.
    """
    records = []
    with open(path, "rb") as handle:
        for line in handle:
            try:
                records.append(json.loads(line.decode("utf-8")))
            except ValueError:  # (UnicodeDecodeError is one)
                continue
    return records


def _last_byte(path: str, size: int) -> bytes:
    with open(path, "rb") as f:
        f.seek(size - 1)
        return f.read(1)
