"""The last mesh file read, kept for the next job on the same bytes (``perlin-warp batch --variants``).

A batch with ``--variants K`` runs K jobs on each input that differ only in
their seed. Each would read the file again (the 55 MB, 655k-vertex OBJ: a
third of its job on the 2-core dev VM) and prepare the same mesh again. A
worker keeps the file it read last, and :mod:`perlin_warp.prepare_cache`
keeps that mesh's preparation, so the variants after the first start at
the noise (or at the subdivision, for jobs that subdivide or keep creases:
those are prepared at every job).

Contract
--------
* Keyed by content: the path as spelled (with the working folder, when it
  is relative), how it is read (faithful OBJ or not) and a 128-bit xxh3
  digest of its bytes, read and hashed at every job (about 12 ms for 55 MB
  from the page cache on the dev VM, with ``read`` calls: a file truncated
  meanwhile gives short reads, never a SIGBUS). A file rewritten between
  two jobs is read again, whatever its size and timestamps say.
* Kept only when no write reached the file while it was hashed and
  parsed: its status (size, modification and change times, inode) is the
  same before the hash and after the parse, and it last changed more than
  :data:`SETTLED_SECONDS` before it was first looked at (a write in the
  same clock tick as that look leaves the change time as it was: the rule
  git uses for its "racy" index entries). Otherwise the job uses what it
  read, as a fresh job does, and keeps nothing. Not seen: a program that
  changes the file through a memory map of its own (on ext4 such writes
  need not touch the times), or a file system whose times are cached or
  skewed (NFS, SMB); if such a change is undone before the next job, the
  digest cannot tell either.
* Not kept: meshes whose reading looked at other files too (a PLY's
  texture image, a GLB's outside buffer: trimesh asked its resolver for
  them, :attr:`~perlin_warp.cli.files.LoadedMesh.read_other_files`), and
  files over :data:`max_file_bytes`.
* The same result as a fresh read: no job writes into the kept
  :class:`~perlin_warp.cli.files.LoadedMesh` (a faithful OBJ's arrays, the
  mesh tuple and the triangles' faces are made read-only, so a stray write
  raises instead of reaching the next job).
* One file at a time: on a miss the kept file goes before the new file is
  read, and the kept preparation too when the new file is another input.
  (The same file read again, because it changed or cannot be kept, may
  still reuse the preparation: :mod:`perlin_warp.prepare_cache` compares
  the arrays themselves.) That holds with one job at a time per process; a
  worker running jobs in several threads may read one file in each.
  :func:`clear` lets it go. A file that cannot be read is read (and
  refused) at every job. One refused after reading (NaN coordinates, no
  size) stays kept, and is refused at every job with the same message.

Only the batch uses this (its workers run one job after another); a single
``perlin-warp displace`` reads its file once and keeps nothing.
"""

from __future__ import annotations

import os
import threading
import time

# The largest file kept (its arrays take about as much again as its bytes).
max_file_bytes = 1 << 30

# A file changed less than this long ago is not kept (its change time may not show a write yet).
SETTLED_SECONDS = 2.0

_READ_BLOCK = 1 << 22

_lock = threading.Lock()
_kept: tuple | None = None  # (key, LoadedMesh)
_last_read: tuple | None = None  # (path, working folder) of the file read last


def clear() -> None:
    """Forget the kept file."""
    global _kept, _last_read
    with _lock:
        _kept = None
        _last_read = None


def _where(path: str) -> tuple:
    """``path`` as spelled, with the folder it is relative to (None when absolute)."""
    return path, None if os.path.isabs(path) else os.getcwd()


def _status(st: os.stat_result) -> tuple:
    return st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns


def content_key(path: str, faithful_obj: bool, stl_merged: bool = False) -> tuple | None:
    """``(key, status, seen_at)`` of ``path``'s current bytes read this way; None when it cannot be kept.

    ``status`` is the file's status when it was opened and ``seen_at`` the
    time (``time.time()``) it was read at, for :func:`load_keeping` to
    compare with its status after the parse.
    """
    import xxhash

    try:
        if not os.path.isfile(path):  # (a pipe would block the open)
            return None
        with open(path, "rb") as f:
            seen_at = time.time()
            st = os.fstat(f.fileno())
            if not 0 < st.st_size <= max_file_bytes:
                return None
            hasher = xxhash.xxh3_128()
            block = bytearray(_READ_BLOCK)
            view = memoryview(block)
            size = 0
            while True:
                got = f.readinto(block)
                if not got:
                    break
                hasher.update(view[:got])
                size += got
    except (OSError, ValueError):  # unreadable: read as usual (and refused there), not kept
        return None
    # The path as spelled (and the folder it is relative to): the kept mesh names it in messages and
    # resolves the OBJ's mtllib from it.
    return (_where(path), bool(faithful_obj), bool(stl_merged), size, hasher.intdigest()), _status(st), seen_at


def load_keeping(path: str, faithful_obj: bool, stl_merged: bool = False):
    """:func:`perlin_warp.cli.files.load` of ``path``: the kept LoadedMesh when its bytes are the same.

    ``stl_merged``: an STL's coincident corners merged too
    (:func:`perlin_warp.cli.stl_corners.shared_corners`), and kept merged,
    so that the variants after the first do not merge them again (a weld of
    six corners a vertex).
    """
    from .. import prepare_cache
    from . import files

    global _kept, _last_read
    found = content_key(path, faithful_obj, stl_merged)
    key = None if found is None else found[0]
    with _lock:
        kept = _kept if key is not None and _kept is not None and _kept[0] == key else None
        if kept is None:
            _kept = None  # before the new file is read: one of them in memory
    if kept is not None:
        return kept[1]
    where = _where(path)
    if where != _last_read:
        # Another input: the old one's preparation goes before this one is read. (The same file again,
        # changed or not keepable, may still match the kept preparation, which compares the arrays.)
        prepare_cache.clear()
    _last_read = where
    loaded = files.load(path, faithful_obj=faithful_obj)
    if stl_merged:
        from .stl_corners import shared_corners

        loaded = shared_corners(loaded)
    if found is not None and _unchanged_since(path, *found[1:]) and not loaded.read_other_files:
        _freeze(loaded)
        with _lock:
            _kept = (key, loaded)
    return loaded


def _unchanged_since(path: str, status: tuple, seen_at: float) -> bool:
    """Whether ``path`` still has ``status``, which it had for :data:`SETTLED_SECONDS` when first seen at ``seen_at``."""
    try:
        now = _status(os.stat(path))
    except OSError:
        return False
    changed = max(status[3], status[4]) / 1e9
    return now == status and seen_at - changed > SETTLED_SECONDS


def _freeze(loaded) -> None:
    """Make the numpy arrays a job reads from ``loaded`` read-only: a stray write raises instead of leaking into the next job."""
    import numpy as np

    arrays = []
    if loaded.obj is not None:
        arrays += [v for v in vars(loaded.obj).values() if isinstance(v, np.ndarray)]
        arrays += [a for a in loaded.mesh if isinstance(a, np.ndarray)]
    arrays += [a for a in (loaded.triangle_face, loaded.face_row) if a is not None]
    for a in arrays:
        a.flags.writeable = False  # (a view's flag only: its base may stay writeable, nothing here writes it)
