"""The last mesh file read, kept for the next job on the same bytes (``perlin-warp batch --variants``).

A batch with ``--variants K`` runs K jobs on each input that differ only in
their seed. Each would read the file again (the 55 MB, 655k-vertex OBJ: a
third of its job on the 2-core dev VM) and prepare the same mesh again. A
worker keeps the file it read last, and :func:`perlin_warp.prepare_cache`
keeps that mesh's preparation, so the variants after the first start at
the noise.

Contract
--------
* Keyed by content: the file's absolute path, how it is read (faithful OBJ
  or not) and a 128-bit xxh3 digest of its bytes, hashed at every job (a
  few ms for 55 MB from the page cache: :func:`perlin_warp._host_parallel.digest`).
  A file rewritten between two jobs is read again, whatever its size and
  timestamps say.
* The same result as a fresh read: nothing of a job writes into the kept
  :class:`~perlin_warp.cli.files.LoadedMesh` (its arrays are read-only
  while kept), so every job's output is the bytes a fresh ``perlin-warp
  displace`` writes.
* One file at a time, at most :data:`max_file_bytes`; the kept one goes
  before a new file is read (one of them in memory, not two). :func:`clear`
  lets it go. Errors are never kept: a bad file is read (and refused) at
  every job, with its own message.

Only the batch uses this (its workers run one job after another); a single
``perlin-warp displace`` reads its file once and keeps nothing.
"""

from __future__ import annotations

import mmap
import os
import threading

import numpy as np

# The largest file kept (its arrays take about as much again as its bytes).
max_file_bytes = 1 << 30

_lock = threading.Lock()
_kept: tuple | None = None  # (key, LoadedMesh)


def clear() -> None:
    """Forget the kept file."""
    global _kept
    with _lock:
        _kept = None


def content_key(path: str, faithful_obj: bool) -> tuple | None:
    """The key of ``path``'s current bytes read this way; None when it cannot be kept (unreadable, too large)."""
    from .._host_parallel import digest

    try:
        with open(path, "rb") as f:
            size = os.fstat(f.fileno()).st_size
            if size > max_file_bytes:
                return None
            if size == 0:
                data = np.zeros(0, np.uint8)
                return os.path.abspath(path), bool(faithful_obj), 0, digest(data)
            with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as mapped:
                view = np.frombuffer(mapped, dtype=np.uint8)
                try:
                    return os.path.abspath(path), bool(faithful_obj), size, digest(view)
                finally:
                    del view  # the map cannot close while an array still points into it
    except (OSError, ValueError):  # not a regular, mappable file: read as usual, not kept
        return None


def load_keeping(path: str, faithful_obj: bool):
    """``(LoadedMesh, reused)``: :func:`perlin_warp.cli.files.load` of ``path``, the kept one when its bytes are the same."""
    from .files import load

    global _kept
    key = content_key(path, faithful_obj)
    with _lock:
        if key is not None and _kept is not None and _kept[0] == key:
            return _kept[1], True
        _kept = None  # before the new file is read: one of them in memory
    loaded = load(path, faithful_obj=faithful_obj)
    if key is not None:
        _freeze(loaded)
        with _lock:
            _kept = (key, loaded)
    return loaded, False


def _freeze(loaded) -> None:
    """Make the numpy arrays a job reads from ``loaded`` read-only: a stray write raises instead of leaking into the next job."""
    arrays = []
    if loaded.obj is not None:
        arrays += [v for v in vars(loaded.obj).values() if isinstance(v, np.ndarray)]
        arrays += [a for a in loaded.mesh if isinstance(a, np.ndarray)]
    if loaded.triangle_face is not None:
        arrays.append(loaded.triangle_face)
    for a in arrays:
        a.flags.writeable = False  # (a view's flag only: its base may stay writeable, nothing here writes it)
