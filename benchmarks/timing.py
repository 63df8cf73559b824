"""Timing helper shared by the benchmark scripts."""

import statistics
import time

import warp as wp


def timed(fn, device, repeat: int) -> float:
    """Median wall time of ``fn()`` over ``repeat`` runs after one warm-up, synchronising ``device`` each run."""
    fn()
    wp.synchronize_device(device)
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        wp.synchronize_device(device)
        times.append(time.perf_counter() - start)
    return statistics.median(times)
