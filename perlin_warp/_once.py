"""Kernel and ``@wp.func`` factories that run once per key, also when several threads ask at once.

``functools.cache`` lets two threads run a factory for the same key side
by side. For our factories that is a wrong result, not only wasted work:
each run creates kernels under the same names in the same Warp module,
Warp keeps the last one registered, and launching any of the others fails
(an ``AttributeError`` deep in Warp) for the rest of the process when the
cache kept one of them. :func:`cache` runs a factory once per key under a
lock of that key's own: threads asking for the same key wait for the
first one's result, others go on (building the public run-time functions
takes about a second, a ``displace`` variant milliseconds; compiling
comes later, at a kernel's first launch). A key already built is a dict
lookup, no lock.
"""

from __future__ import annotations

import functools
import threading


def cache(factory):
    """``functools.cache(factory)`` for positional arguments, each key's value made once (see the module docstring).

    Factories may call other factories (each key's lock is re-entrant; the
    factories call each other without cycles, so no two threads can wait
    on each other's keys).
    """
    results: dict = {}
    locks: dict = {}
    guard = threading.Lock()

    @functools.wraps(factory)
    def once(*args):
        try:
            return results[args]
        except KeyError:
            pass
        with guard:
            lock = locks.setdefault(args, threading.RLock())
        with lock:
            if args not in results:
                results[args] = factory(*args)
            return results[args]

    return once
