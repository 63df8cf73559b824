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
version and CPU target, named ``wp_...`` so that ``wp.clear_kernel_cache()``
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

_SUFFIX = ".pch"
_thread = threading.local()  # .seeded: names this thread's PCH folder got from the store


def enabled() -> bool:
    return os.environ.get("PERLIN_WARP_KEEP_PCH", "1") != "0"


def store_folder() -> str | None:
    """The folder of kept PCH files for this Warp and CPU target; None when this Warp cannot say."""
    try:
        from warp._src import context

        flags = context._resolve_cpu_compiler_flags(None, wp.config.cpu_compiler_flags)
        target = context._get_cpu_target_hash(flags)
        cache = wp.config.kernel_cache_dir
    except Exception:
        return None
    if not target or not cache:
        return None
    return os.path.join(cache, f"wp_perlin_warp_pch_{wp.__version__}_{target}")


def _thread_folder() -> str | None:
    """This thread's PCH folder, Warp's own (made on first use); None when this Warp has none."""
    try:
        from warp._src import context

        folder = context.runtime.get_clang_pch_dir()
    except Exception:
        return None
    return folder if folder and os.path.isdir(folder) else None


def _names(folder: str) -> set:
    try:
        return {name for name in os.listdir(folder) if name.endswith(_SUFFIX)}
    except OSError:
        return set()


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
