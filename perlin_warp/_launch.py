"""Device choice and kernel launches shared by the host API.

Library code never picks a device behind the caller's back: a ``wp.array``
input decides, an explicit ``device`` must agree with it, and only plain host
input with ``device=None`` (or ``"auto"``) picks ``cuda:0`` when present, else
the CPU.

Warp's CPU backend runs the threads of one launch one after another, but a
launch releases the GIL. :func:`launch_rows` therefore splits element-wise
("map") launches on the CPU into one chunk per core, launched from a small
thread pool. Kernels that scatter into shared outputs with atomics use
:func:`launch_scatter`: each CPU chunk accumulates into its own zeroed copy
of the outputs, and the copies are summed afterwards in one pass (CPU
atomics are plain read-modify-writes, so two threads must never share an
accumulator). Each copy costs a zeroing and a read of the whole output, so
scatters use at most ``MAX_SCATTER_THREADS`` chunks; their number depends on
the item count only (not on the cores), so the sums, and every result built
on them, have the same bits on any machine. On
CUDA a scatter is launched in slices of at most ``MAX_SCATTER_ROWS`` items,
one after another: Warp's deterministic mode (used by the normals module)
sorts every atomic of a launch in one workspace, which must stay under 2^31
bytes (about 130 bytes per item for three vec3 atomics: a 20M-triangle mesh
in one launch does not fit).
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor, wait

import warp as wp

# Below this many rows per core, a thread hand-off costs more than it saves.
_MIN_ROWS_PER_THREAD = 16384
# CPU chunks of a scatter. Each chunk past the first zeroes and re-reads a
# copy of the outputs: with one chunk per core, the H200 machine's 16 cores
# took 3x longer over prepare() of a 1M-vertex mesh than this project's
# 2-core machine (benchmarks/RESULTS.md).
MAX_SCATTER_THREADS = 4
# Items per CUDA scatter launch: a few hundred MB of deterministic-mode workspace at most.
MAX_SCATTER_ROWS = 1 << 20

_pool = None
_pool_lock = threading.Lock()
_loaded = set()


def kernel_module_options(enable_backward: bool = False) -> dict:
    """Warp module options shared by perlin_warp's kernel modules.

    * No backward pass by default: it would double compile time, and the
      library never differentiates through a launch (the gradient is analytic).
    * ``-ffp-contract=fast`` on the CPU: Warp emits each arithmetic operation
      as its own inline function, so without it clang fuses no multiply-adds;
      with it the noise ran roughly 1.5x faster here (exploratory runs). The rest of Warp's
      CPU flags (``wp.config.cpu_compiler_flags``) are kept.
    """
    flags = wp.config.cpu_compiler_flags
    flags = "-march=native" if flags is None else flags
    return {"enable_backward": enable_backward, "cpu_compiler_flags": f"{flags} -ffp-contract=fast".strip()}


def configure_kernel_module(module_name: str) -> None:
    """Apply :func:`kernel_module_options` to the Warp module of ``module_name``."""
    wp.set_module_options(kernel_module_options(), module=module_name)


def cpu_threads() -> int:
    """Cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def device_name(name) -> str | None:
    """A device name as users type it (``cpu``, ``cuda``, ``cuda:N``, ``auto``), checked; None for ``auto``.

    ``cuda`` means ``cuda:0``. Raises ValueError naming the problem when the
    device is unknown or not present here.
    """
    text = str(name).strip().lower()
    if text == "auto":
        return None
    if text == "cuda":
        text = "cuda:0"
    if text.startswith("cuda") and not wp.is_cuda_available():
        raise ValueError(f"device {str(name)!r} is not available here: no CUDA device (use cpu)")
    _get_device(text)
    return text


def resolve_device(device=None, like=None) -> wp.context.Device:
    """The Warp device to run on.

    Parameters
    ----------
    device : str, wp.context.Device or None
        ``None`` or ``"auto"``: follow ``like`` when it is a ``wp.array``, else
        ``cuda:0`` when CUDA is available, else ``cpu``.
    like : object, optional
        The caller's input; a ``wp.array`` fixes the device.

    Raises
    ------
    ValueError
        Unknown or unavailable device, or one that differs from ``like``'s.
    """
    if isinstance(device, str):
        device = device_name(device)
    if isinstance(like, wp.array):
        if device is not None and _get_device(device) != like.device:
            raise ValueError(f"device={str(device)!r} differs from the input array's device {str(like.device)!r}")
        return like.device
    if device is None:
        return wp.get_device("cuda:0" if wp.is_cuda_available() else "cpu")
    return _get_device(device)


def _get_device(device):
    try:
        return wp.get_device(device)
    except Exception:
        available = ", ".join(str(d) for d in wp.get_devices())
        raise ValueError(f"device {str(device)!r} is not available here (available: {available})") from None


@wp.kernel
def _add_parts(
    # inputs
    parts_in: wp.array2d(dtype=wp.vec3),
    # outputs
    total_out: wp.array(dtype=wp.vec3),
):
    # Parts in a fixed order: the same chunking gives the same bits.
    i = wp.tid()
    s = total_out[i]
    for t in range(parts_in.shape[0]):
        s += parts_in[t, i]
    total_out[i] = s


class Rows:
    """Marks a launch argument whose first axis is split with the launch."""

    __slots__ = ("array",)

    def __init__(self, array: wp.array):
        self.array = array


class Columns(Rows):
    """Marks a 2-D launch argument whose second axis is split with the launch."""

    __slots__ = ()


def _unwrap(args, start, stop):
    # A whole array is passed as itself: slicing makes a new wp.array (~15 us each on CUDA).
    return [_split(a, start, stop) if isinstance(a, Rows) else a for a in args]


def _split(arg: Rows, start: int, stop: int) -> wp.array:
    array = arg.array
    axis = 1 if isinstance(arg, Columns) else 0
    if start == 0 and stop == array.shape[axis]:
        return array
    return array[:, start:stop] if axis else array[start:stop]


def launch_rows(kernel, n: int, inputs: list, outputs: list, device, min_rows: int = _MIN_ROWS_PER_THREAD,
                chunks_per_thread: int = 1) -> None:
    """``wp.launch(kernel, n, ...)`` for a kernel whose thread ``i`` only touches row ``i``.

    Arguments wrapped in :class:`Rows` are per-row arrays (sliced per chunk);
    the others are passed unchanged. On the CPU the rows are split across
    cores, each core getting at least ``min_rows`` rows (lower it for rows
    that are each a lot of work); ``chunks_per_thread > 1`` cuts them finer,
    so that a core slowed by other work takes fewer chunks. On CUDA this is
    one ordinary launch.
    """
    if n == 0:
        return
    threads = min(cpu_threads(), n // max(1, min_rows)) if device.is_cpu else 1
    if threads <= 1:
        wp.launch(kernel, dim=n, inputs=_unwrap(inputs, 0, n), outputs=_unwrap(outputs, 0, n), device=device)
        return
    chunks = min(n, threads * max(1, chunks_per_thread))
    _launch_chunks(kernel, n, chunks, inputs, lambda t, start, stop: _unwrap(outputs, start, stop), device)


class Accumulator:
    """Marks a wp.vec3 output that a scatter kernel adds into (atomically on CUDA)."""

    __slots__ = ("array",)

    def __init__(self, array: wp.array):
        self.array = array


def launch_scatter(kernel, n: int, inputs: list, outputs: list, device) -> None:
    """``wp.launch`` of a kernel over ``n`` items that atomically adds into :class:`Accumulator` outputs.

    ``inputs`` may hold :class:`Rows` (split per chunk); ``outputs`` must be
    :class:`Accumulator` of wp.vec3, already zeroed (or holding a sum to add to).
    """
    if n == 0:
        return
    accumulators = [o.array for o in outputs]
    if device.is_cuda:
        # Slices run in stream order, so the result stays reproducible.
        for start in range(0, n, MAX_SCATTER_ROWS):
            stop = min(n, start + MAX_SCATTER_ROWS)
            wp.launch(kernel, dim=stop - start, inputs=_unwrap(inputs, start, stop), outputs=accumulators, device=device)
        return
    # The chunk count depends on n alone, never on the cores: each chunk sums
    # in its own order, so the same mesh gives the same bits on any machine.
    threads = min(n // _MIN_ROWS_PER_THREAD, MAX_SCATTER_THREADS)
    if threads <= 1:
        wp.launch(kernel, dim=n, inputs=_unwrap(inputs, 0, n), outputs=accumulators, device=device)
        return
    # Chunk 0 adds into the output itself, chunk t > 0 into row t - 1 of its part.
    parts = [wp.zeros((threads - 1, a.shape[0]), dtype=wp.vec3, device=device) for a in accumulators]
    _launch_chunks(kernel, n, threads, inputs, lambda t, start, stop: [a if t == 0 else p[t - 1] for a, p in zip(accumulators, parts)], device)
    for a, p in zip(accumulators, parts):
        launch_rows(_add_parts, a.shape[0], [Columns(p)], [Rows(a)], device)


def _launch_chunks(kernel, n: int, threads: int, inputs: list, chunk_outputs, device) -> None:
    """Launch ``kernel`` over ``threads`` contiguous chunks of ``range(n)`` from the pool, and wait.

    ``chunk_outputs(t, start, stop)`` gives chunk ``t``'s output arguments.
    """
    _ensure_loaded(kernel, device)
    bounds = [n * t // threads for t in range(threads + 1)]
    futures = [
        _executor().submit(
            wp.launch,
            kernel,
            dim=stop - start,
            inputs=_unwrap(inputs, start, stop),
            outputs=chunk_outputs(t, start, stop),
            device=device,
        )
        for t, (start, stop) in enumerate(zip(bounds[:-1], bounds[1:]))
    ]
    # Every chunk finishes before anything is returned or raised: a failed
    # chunk must not hand back outputs that other chunks are still writing.
    wait(futures)
    for f in futures:
        f.result()


def _ensure_loaded(kernel, device) -> None:
    key = (kernel.module.name, str(device))
    if key not in _loaded:
        # Compile once here, not from several threads at once.
        wp.load_module(kernel.module, device=device)
        _loaded.add(key)


def _executor() -> ThreadPoolExecutor:
    global _pool
    with _pool_lock:
        if _pool is None:
            _pool = ThreadPoolExecutor(max_workers=cpu_threads(), thread_name_prefix="perlin_warp")
        return _pool
