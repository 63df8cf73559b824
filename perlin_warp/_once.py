"""Kernel and ``@wp.func`` factories that run once per key, also when several threads ask at once.

``functools.cache`` lets two threads run a factory for the same key side
by side. For our factories that is a wrong result, not only wasted work:
each run creates kernels under the same names in the same Warp module,
Warp keeps the last one registered, and launching any of the others fails
(an ``AttributeError`` deep in Warp) for the rest of the process when the
cache kept one of them. :func:`cache` serialises the runs under one
re-entrant lock (factories call other factories). Building a variant is
Python work of milliseconds (compiling comes later, at its first launch),
so the lock is held briefly; a cache hit takes it too (well under a
microsecond here).
"""

from __future__ import annotations

import functools
import threading

_lock = threading.RLock()


def cache(factory):
    """``functools.cache(factory)``, run by one thread at a time (see the module docstring)."""
    cached = functools.cache(factory)

    @functools.wraps(factory)
    def once(*args, **kwargs):
        with _lock:
            return cached(*args, **kwargs)

    once.cache_info, once.cache_clear = cached.cache_info, cached.cache_clear
    return once
