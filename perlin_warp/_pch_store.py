"""Warp's CPU precompiled header, kept for later processes and threads.

Warp's CPU compiler (its clang) reads Warp's builtin headers for every
module it builds, unless a precompiled header (PCH) of them is at hand.
Warp 1.20 builds that PCH on a thread's first CPU compile, in a temporary
folder of that thread alone, deleted at exit. On the 2-core dev VM the PCH
takes about 2.4 s; a one-kernel module then builds in 0.16 s (1.5 s with no
PCH). So every process that compiled anything (a first use of a noise
variant, a test run on a fresh cache) paid the 2.4 s again, in each thread
that compiled.

Here the PCH Warp built is kept in the kernel cache (a folder per Warp
install and CPU target, named ``wp_...`` so that ``wp.clear_kernel_cache()``
removes it with the modules), and copied into a thread's own PCH folder before
that thread compiles one of our modules: Warp then finds it there and uses
it (its file name says what it was built for: block size, optimisation
level, a digest of the compiler flags).

Contract
--------
* CPU builds only, and only around the loads of :mod:`perlin_warp._launch`
  (which know when a module is not in the cache, so a warm run copies
  nothing). Warp's own handling of the PCH is unchanged.
* Uses Warp internals (``runtime.get_clang_pch_dir``, the CPU target digest
  of the module hashes): with any other Warp this does nothing.
* A kept PCH that clang refuses (a stale one) costs one failed attempt:
  Warp deletes the thread's copy and builds without it, and it is then
  dropped from the store too. A kept file is whole: it is written under a
  name of its own, then renamed (``os.replace``).
* ``PERLIN_WARP_KEEP_PCH=0`` in the environment turns this off; a store that
  cannot be written or read turns it off silently (compiles then cost what
  they cost before).
"""

from __future__ import annotations

import os
import shutil
import threading

import warp as wp

_PREFIX = "builtin_"
_SUFFIX = ".pch"
_thread = threading.local()  # .seeded: names this thread's PCH folder got from the store


def enabled() -> bool:
    return os.environ.get("PERLIN_WARP_KEEP_PCH", "1") != "0"


def store_folder() -> str | None:
    """The folder of kept PCH files for this Warp install and CPU target; None when this Warp cannot say.

    A PCH holds the paths, sizes and times of the headers it was built
    from, and clang refuses it when they differ: two installs of one Warp
    version (two virtual environments, a reinstall) share the kernel cache
    but not their headers, so the folder is named by a digest of those too.
    """
    try:
        from warp._src import context

        flags = context._resolve_cpu_compiler_flags(None, wp.config.cpu_compiler_flags)
        target = context._get_cpu_target_hash(flags)
        cache = wp.config.kernel_cache_dir
        headers = _headers_digest(os.path.join(os.path.dirname(os.path.abspath(wp.__file__)), "native"))
    except Exception:
        return None
    if not target or not cache or headers is None:
        return None
    return os.path.join(cache, f"wp_perlin_warp_pch_{wp.__version__}_{target}_{headers}")


def _headers_digest(include: str) -> str | None:
    """A digest of the real path, size and modification time of every header under ``include``."""
    import hashlib

    root = os.path.realpath(include)
    if not os.path.isdir(root):
        return None
    digest = hashlib.sha256(root.encode())
    for folder, subfolders, files in os.walk(root):
        subfolders.sort()
        for name in sorted(files):
            if name.endswith((".h", ".hpp", ".cuh")):
                path = os.path.join(folder, name)
                st = os.stat(path)
                digest.update(f"{os.path.relpath(path, root)}:{st.st_size}:{st.st_mtime_ns};".encode())
    return digest.hexdigest()[:12]


def _thread_folder() -> str | None:
    """This thread's PCH folder, Warp's own (made on first use); None when this Warp has none."""
    try:
        from warp._src import context

        folder = context.runtime.get_clang_pch_dir()
    except Exception:
        return None
    return folder if folder and os.path.isdir(folder) else None


def _names(folder: str) -> set:
    """The CPU PCH files in ``folder`` (Warp names them ``builtin_bd...``; NVRTC's may share the folder)."""
    try:
        return {name for name in os.listdir(folder) if name.startswith(_PREFIX) and name.endswith(_SUFFIX)}
    except OSError:
        return set()


def _remove_stale_parts(folder: str) -> None:
    """Partial copies left by a process killed while copying (older than an hour: none is still being written)."""
    import time

    try:
        names = [name for name in os.listdir(folder) if name.endswith(".part")]
        for name in names:
            path = os.path.join(folder, name)
            if time.time() - os.stat(path).st_mtime > 3600:
                os.remove(path)
    except OSError:
        pass


def _copy_whole(source: str, folder: str, name: str) -> None:
    """``source`` copied to ``folder/name`` under a name of its own first, so no reader sees part of it."""
    partial = os.path.join(folder, f".{name}.{os.getpid()}.{threading.get_ident()}.part")
    try:
        shutil.copyfile(source, partial)
        os.replace(partial, os.path.join(folder, name))
    finally:
        if os.path.exists(partial):
            os.remove(partial)


def before_compile(device) -> None:
    """Before this thread builds a CPU module: the kept PCH files it lacks, copied into its PCH folder."""
    if not (enabled() and wp.get_device(device).is_cpu):
        return
    store = store_folder()
    if store is None or not os.path.isdir(store):
        return
    folder = _thread_folder()
    if folder is None:
        return
    seeded = getattr(_thread, "seeded", None)
    if seeded is None:
        seeded = _thread.seeded = set()
    have = _names(folder)
    for name in _names(store) - have:
        try:
            _copy_whole(os.path.join(store, name), folder, name)
        except OSError:
            continue  # (taken away meanwhile, or unreadable: Warp builds its own)
        seeded.add(name)


def after_compile(device) -> None:
    """After this thread built a CPU module: the PCH Warp made here kept; one Warp refused dropped."""
    if not (enabled() and wp.get_device(device).is_cpu):
        return
    store = store_folder()
    folder = _thread_folder()
    if store is None or folder is None:
        return
    have = _names(folder)
    seeded = getattr(_thread, "seeded", set())
    for name in seeded - have:  # Warp deleted the copy it could not use: a stale file
        seeded.discard(name)
        try:
            os.remove(os.path.join(store, name))
        except OSError:
            pass
    try:
        os.makedirs(store, exist_ok=True)
        kept = _names(store)
        for name in have - kept - seeded:
            _copy_whole(os.path.join(folder, name), store, name)
    except OSError:
        pass  # a cache that cannot be written: nothing kept
    _remove_stale_parts(store)
