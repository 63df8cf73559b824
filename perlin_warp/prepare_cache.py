"""The last preparations of host arrays, kept while the same arrays come back.

``displace(mesh, noise)`` on a mesh that is not a :class:`PreparedMesh`
prepares it first (weld, base normals, curvature: about three quarters of a
one-octave call on 655k vertices). Calling it again on the same mesh with
other noise (a slider, a seed sweep, augmenting one mesh many ways) would
redo all of that; Blender's Displace modifier likewise keeps its base mesh's
normals between evaluations. This module keeps the last few preparations
and reuses one when a call reads the same arrays with the same options.

Contract
--------
* Same bytes: a reused preparation is the one the same call would make
  (prepare() is deterministic), so results are identical with or without it.
* Keyed by content, not identity: a 128-bit xxh3 digest of every array the
  preparation reads (vertices, faces, explicit normals, mask; their dtypes and
  shapes) plus every option, the device and the module settings that change
  a preparation's bits. Changing an array in place gives a new digest and a
  fresh preparation. The digest of a 655k-vertex float64 / int64 mesh (47 MB)
  took 2-4 ms on the 2-core dev VM (blocks hashed side by side:
  :func:`perlin_warp._host_parallel.digest`).
* Inputs it cannot key exactly (a mask that is not a numeric array, Warp
  arrays) are prepared each call, with the same checks and messages.
* What is kept: the device arrays only (our own copies; never the caller's
  memory or mesh object). Results never share memory with the kept arrays.
* Kept for host input (numpy, trimesh, pyvista) without subdivision or
  creases; Warp input, subdivided and creased meshes are prepared each call
  (use :func:`perlin_warp.prepare` to keep those).
* At most :data:`max_entries` preparations (4; so that threads, or calls
  alternating between a few meshes, each find theirs) and at most
  :data:`max_bytes` of kept arrays in all, as :func:`kept_bytes` counts
  them (on their devices: GPU memory for CUDA runs; 42.6 MB for a
  655k-vertex mesh with its curvature). The least recently used go first.
  Before a mesh is prepared, as many go as its points, normals and faces
  need room for; what a call then computes (curvature, a mask's gradient:
  up to a quarter more) makes room again when it is kept, and preparations
  being made at the same moment by other threads are not counted. So the
  kept ones stay within the limit, and one call's new arrays come on top.
  (Pooled CPU buffers may be up to 1/8 larger than the arrays in them.)
  ``max_entries = 1`` keeps one at a time. :func:`clear` or
  ``perlin_warp.release_pooled_memory()`` lets them go. Thread-safe, each
  thread getting its own correct preparation.
"""

from __future__ import annotations

import collections
import dataclasses
import threading

import numpy as np
import warp as wp

from . import _host_parallel

# The kept preparations' arrays, in bytes, all together (a 655k-vertex mesh takes 42.6 MB, so 10M
# ~650 MB). 0 turns the reuse off.
max_bytes = 1 << 30
# How many preparations are kept at most (the least recently used dropped first). 0 turns the reuse off.
max_entries = 4

_lock = threading.Lock()
# key -> PreparedMesh with its host parts removed, the least recently used first
_kept: collections.OrderedDict = collections.OrderedDict()


def _limit() -> float:
    """:data:`max_bytes` as set; ValueError naming it when it is not a number of bytes >= 0."""
    limit = max_bytes
    if isinstance(limit, bool) or not isinstance(limit, (int, float, np.integer, np.floating)) or not limit >= 0:
        raise ValueError(f"perlin_warp.prepare_cache.max_bytes = {limit!r} is invalid: must be a number of bytes "
                         ">= 0 (0 turns the reuse off)")
    return limit


def _entries() -> int:
    """:data:`max_entries` as set; ValueError naming it when it is not a whole number >= 0."""
    limit = max_entries
    if isinstance(limit, bool) or not isinstance(limit, (int, np.integer)) or not limit >= 0:
        raise ValueError(f"perlin_warp.prepare_cache.max_entries = {limit!r} is invalid: must be a whole number "
                         ">= 0 (0 turns the reuse off)")
    return int(limit)


def clear() -> None:
    """Forget the kept preparations (their arrays go back to the memory pool)."""
    with _lock:
        _kept.clear()


def kept_bytes() -> int:
    """Bytes of arrays held by the kept preparations (0 when none)."""
    with _lock:
        return sum(_nbytes(p) for p in _kept.values())


def kept_count() -> int:
    """How many preparations are kept."""
    with _lock:
        return len(_kept)


def _make_room(count: int, nbytes: float, keep_key=None) -> None:
    """Drop the least recently used until ``count`` more entries of ``nbytes`` fit both limits (``_lock`` held).

    ``keep_key``: an entry that stays (the one being grown).
    """
    entries, limit = _entries(), _limit()
    total = sum(_nbytes(p) for p in _kept.values())
    for key in list(_kept):
        if len(_kept) + count <= entries and total + nbytes <= limit:
            return
        if key != keep_key:
            total -= _nbytes(_kept.pop(key))


def _digest(array) -> tuple:
    a = np.asarray(array)
    return a.dtype.str, a.shape, _host_parallel.digest(a)


def _mask_digest(mask):
    """The digest of a host mask as its check will read it; None when it is not a plain numeric array.

    (Such masks are prepared afresh each call, so that the mask's own check gives its message.)
    """
    try:
        m = np.asarray(mask)
    except (TypeError, ValueError):  # ragged lists and the like
        return None
    return _digest(m) if m.dtype.kind in "biuf" else None


def _settings() -> tuple:
    """Module settings a preparation's bits or checks depend on (changed only by tests and benchmarks)."""
    from . import _launch, meshes, surface

    return (_launch.MAX_SCATTER_THREADS, _launch._MIN_ROWS_PER_THREAD, meshes.CHECK_ON_DEVICE,
            surface.MAX_VERTICES, surface.MAX_TRIANGLES, surface.MIN_DIAGONAL)


def key_of(info, mask, options: tuple, device) -> tuple | None:
    """The reuse key of a host input read by ``read_mesh(..., check_values=False)``; None: not reusable."""
    if _limit() <= 0 or _entries() == 0 or info.kind == "warp" or isinstance(info.normals, wp.array) or isinstance(mask, wp.array):
        return None
    # Too large to be kept (its points, normals, rep, validity flags and faces alone): not even hashed.
    if _least_bytes(info) > _limit():
        return None
    mask_part = None
    if mask is not None:
        mask_part = _mask_digest(mask)
        if mask_part is None:
            return None
    parts = [info.kind, _digest(info.vertices), _digest(info.triangles)]
    parts.append(None if info.normals is None else _digest(info.normals))
    parts.append(mask_part)
    parts.append(None if info.triangle_face is None else _digest(info.triangle_face))
    return tuple(parts) + options + _settings() + (str(device),)


def _least_bytes(info) -> int:
    """Bytes a preparation of ``info`` holds at least (points, normals, rep, validity flags, faces)."""
    return info.n_vertices * 29 + len(info.triangles) * 12


def reuse(key, info):
    """The kept preparation for ``key``, as a PreparedMesh of this call's ``info``; None if not kept."""
    with _lock:
        prepared = _kept.get(key)
        if prepared is not None:
            _kept.move_to_end(key)  # (the most recently used)
    if prepared is None:
        return None
    # This call's host arrays (equal to the kept ones' by digest) and our checked faces.
    own = dataclasses.replace(info, triangles=prepared.mesh.triangles, values_checked=True)
    return dataclasses.replace(prepared, mesh=own, vertices=info.vertices, triangle_face=info.triangle_face)


def keep(key, prepared) -> None:
    """Keep ``prepared`` (made for ``key``) for later calls, if it qualifies and fits."""
    if key is None or prepared.levels or prepared.crease is not None or _nbytes(prepared) > _limit():
        return
    info = prepared.mesh
    # Without the caller's objects (only our own arrays stay alive); the faces as the device array,
    # as upload_checked leaves them (on the CPU the same memory as the host int32 copy).
    bare = dataclasses.replace(info, source=None, vertices=None, normals=None, attributes={},
                               triangles=prepared.triangles)
    stripped = dataclasses.replace(prepared, mesh=bare, vertices=None, triangle_face=None)
    with _lock:
        _kept.pop(key, None)  # (another thread's equal preparation: replaced)
        _make_room(1, _nbytes(stripped))
        _kept[key] = stripped


def keep_computed(key, prepared) -> None:
    """Give the kept preparation for ``key`` what ``prepared`` computed on first use (curvature, mask gradient)."""
    with _lock:
        kept = _kept.get(key)
    if kept is None or not _adds_to(kept, prepared):
        return  # nothing new to publish (the usual reused call): no wait on the stream either
    _wait_for_stream(prepared.device)
    with _lock:
        kept = _kept.get(key)
        if kept is None:
            return
        shape = kept._shape if kept._shape is not None else prepared._shape
        gradient = kept._mask_gradient if kept._mask_gradient is not None else prepared._mask_gradient
        grown = dataclasses.replace(kept, _shape=shape, _mask_gradient=gradient)
        if _nbytes(grown) > _limit():  # too large with them: not kept at all
            del _kept[key]
            return
        _make_room(0, _nbytes(grown) - _nbytes(kept), keep_key=key)  # (older ones make way for them)
        _kept[key] = grown


def _wait_for_stream(device) -> None:
    """Finish the work queued on ``device`` before another thread (maybe on another stream) can read it."""
    if device.is_cuda:
        wp.synchronize_stream(wp.get_stream(device))


def _adds_to(kept, prepared) -> bool:
    """Whether ``prepared`` computed a part that ``kept`` lacks."""
    return ((kept._shape is None and prepared._shape is not None)
            or (kept._mask_gradient is None and prepared._mask_gradient is not None))


def _nbytes(prepared) -> int:
    arrays = [prepared.points, prepared.triangles, prepared.rep, prepared.normals, prepared.normals_valid,
              prepared.mask, prepared._shape, prepared._mask_gradient]
    if prepared.adjacency is not None:
        arrays += [prepared.adjacency.items, prepared.adjacency.first, prepared.adjacency.end]
    return sum(a.capacity for a in arrays if a is not None)


def prepare_reusing(mesh, *, weld: bool, weighting: str, subdivide: int, target_edge_length, max_triangles: int,
                    mask, crease_angle, device):
    """``(prepare(mesh, ...), key)``: the kept preparation when this is the same input, else a new one (then kept).

    ``key`` (None when the input cannot be kept) is for :func:`keep_computed`
    once the call has used the preparation.
    """
    from .surface import prepare_read, read_for_prepare, warn_if_unresolved

    info, dev = read_for_prepare(mesh, weighting, subdivide, target_edge_length, crease_angle, device, max_triangles)
    # (max_triangles only matters with target_edge_length; the values as given: prepare checks them.)
    options = (bool(weld), weighting, target_edge_length, None if target_edge_length is None else max_triangles)
    key = None if subdivide or crease_angle is not None else key_of(info, mask, options, dev)
    prepared = None if key is None else reuse(key, info)
    if prepared is not None:
        # What prepare() would say again about this mesh.
        warn_if_unresolved(prepared)
        return prepared, key
    if key is not None:
        with _lock:  # the oldest kept go before the new one is made, as many as it needs room
            _make_room(1, _least_bytes(info))
    prepared = prepare_read(info, dev, weld=weld, weighting=weighting, subdivide=subdivide,
                            target_edge_length=target_edge_length, max_triangles=max_triangles, mask=mask,
                            crease_angle=crease_angle)
    keep(key, prepared)
    return prepared, key


def release_memory() -> int:
    """:func:`clear`, then free every idle pooled buffer (``perlin_warp.release_pooled_memory``); returns the bytes freed."""
    from . import _pool

    clear()
    return _pool.release()
