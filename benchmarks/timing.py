"""Timing helper shared by the benchmark scripts."""

import statistics
import time

import warp as wp


def timed(fn, device, repeat: int, before=None) -> float:
    """Median wall time of ``fn()`` over ``repeat`` runs after one warm-up, synchronising ``device`` each run.

    ``before()``, if given, runs untimed ahead of every run (e.g. ``prepare_cache.clear``: time a first call).
    """
    fn()
    wp.synchronize_device(device)
    times = []
    for _ in range(repeat):
        if before is not None:
            before()
            wp.synchronize_device(device)
        start = time.perf_counter()
        fn()
        wp.synchronize_device(device)
        times.append(time.perf_counter() - start)
    return statistics.median(times)
