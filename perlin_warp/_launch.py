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
on them, have the same bits on any machine. (On CUDA the library gathers in
a fixed order instead of scattering: :mod:`perlin_warp.normals`.)
"""

from __future__ import annotations

import os
import queue
import threading
import types
from concurrent.futures import Future, ThreadPoolExecutor, wait
from contextlib import contextmanager
from typing import Any

import warp as wp

from . import _pch_store
from ._pool import empty as pooled_empty

# Below this many rows per core, a thread hand-off costs more than it saves.
_MIN_ROWS_PER_THREAD = 16384
# CPU chunks of a scatter. Each chunk past the first zeroes and re-reads a
# copy of the outputs: with one chunk per core, the H200 machine's 16 cores
# took 3x longer over prepare() of a 1M-vertex mesh than this project's
# 2-core machine, and there 4 chunks took 15-20 ms longer than 2
# (benchmarks/RESULTS.md). Two serve 2-core machines and the batch's
# one-thread workers best; machines with more cores run the scatters on two.
MAX_SCATTER_THREADS = 2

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
    flags = getattr(wp.config, "cpu_compiler_flags", None)
    flags = "-march=native" if flags is None else flags
    return {"enable_backward": enable_backward, "cpu_compiler_flags": f"{flags} -ffp-contract=fast".strip()}


def configure_kernel_module(module_name: str) -> None:
    """Apply :func:`kernel_module_options` to the Warp module of ``module_name``."""
    # An object with a __name__: older Warp takes no module name as a string here.
    wp.set_module_options(kernel_module_options(), module=types.SimpleNamespace(__name__=module_name))


# Caps the CPU threads a process launches with (e.g. per worker of a batch, so that N workers
# on N cores do not run N^2 threads). Results do not depend on it.
THREADS_VARIABLE = "PERLIN_WARP_THREADS"


def cpu_threads() -> int:
    """Cores this process may run on, at most ``$PERLIN_WARP_THREADS`` when that is set."""
    try:
        cores = max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        cores = max(1, os.cpu_count() or 1)
    cap = os.environ.get(THREADS_VARIABLE, "")
    return min(cores, int(cap)) if cap.isdigit() and int(cap) > 0 else cores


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
    init_quietly()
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


# Parts are added in a fixed order: the same chunking gives the same bits.
@wp.func
def scatter_total(sums: wp.array(dtype=Any), parts: wp.array2d(dtype=Any), i: int):
    """``sums[i]`` plus the other chunks' parts of it (:func:`launch_scatter` with ``add_parts=False``).

    Generic over the accumulator type: a function's overload is resolved when
    its caller compiles, not at launch.
    """
    s = sums[i]
    for t in range(parts.shape[0]):
        s += parts[t, i]
    return s


# One explicit kernel per accumulator type (a generic kernel would resolve its
# overload at launch time, from several threads at once).
@wp.kernel
def _add_vec3_parts(
    # inputs
    parts_in: wp.array2d(dtype=wp.vec3),
    # outputs
    total_out: wp.array(dtype=wp.vec3),
):
    i = wp.tid()
    total_out[i] = scatter_total(total_out, parts_in, i)


@wp.kernel
def _add_vec4_parts(
    # inputs
    parts_in: wp.array2d(dtype=wp.vec4),
    # outputs
    total_out: wp.array(dtype=wp.vec4),
):
    i = wp.tid()
    total_out[i] = scatter_total(total_out, parts_in, i)


_ADD_PARTS = {wp.vec3: _add_vec3_parts, wp.vec4: _add_vec4_parts}


_UNUSED: dict = {}


def unused_argument(dtype, device) -> wp.array:
    """A one-element zeroed array of ``dtype`` on ``device``, for an argument the launched kernel variant never reads.

    Kernels keep one signature across their variants (with or without a
    mask, edge sums, Jacobians); a variant that skips an array still needs
    one of the right type. Cached per device and type.
    """
    key = (str(device), dtype)
    if key not in _UNUSED:
        _UNUSED[key] = wp.zeros(1, dtype=dtype, device=device)
    return _UNUSED[key]


class Rows:
    """Marks a launch argument whose first axis is split with the launch."""

    __slots__ = ("array",)

    def __init__(self, array: wp.array):
        self.array = array


class Columns(Rows):
    """Marks a 2-D launch argument whose second axis is split with the launch."""

    __slots__ = ()


class _RowOffset:
    """Marks the launch argument that receives the first row of the chunk (``ROW_OFFSET``)."""

    __slots__ = ()


# For kernels that need the global row (``i = wp.tid() + row_offset``) to read
# neighbours or write elsewhere: pass ``ROW_OFFSET`` as an ``int`` argument.
ROW_OFFSET = _RowOffset()


def _unwrap(args, start, stop):
    # A whole array is passed as itself: slicing makes a new wp.array (~15 us each on CUDA).
    return [_split(a, start, stop) if isinstance(a, Rows) else start if a is ROW_OFFSET else a for a in args]


def _split(arg: Rows, start: int, stop: int) -> wp.array:
    array = arg.array
    axis = 1 if isinstance(arg, Columns) else 0
    if start == 0 and stop == array.shape[axis]:
        return array
    return array[:, start:stop] if axis else array[start:stop]


def launch_rows(kernel, n: int, inputs: list, outputs: list, device, min_rows: int | None = None,
                chunks_per_thread: int = 1, items_per_thread: int = 1) -> None:
    """``wp.launch(kernel, n, ...)`` for a kernel whose thread ``i`` only touches row ``i``.

    Arguments wrapped in :class:`Rows` are per-row arrays (sliced per chunk),
    :data:`ROW_OFFSET` becomes the chunk's first row (for kernels that index
    whole arrays by ``wp.tid() + row_offset``); the others are passed
    unchanged. On the CPU the rows are split across cores, each core getting
    at least ``min_rows`` rows (default :data:`_MIN_ROWS_PER_THREAD`; lower it for rows that are each a lot of
    work); ``chunks_per_thread > 1`` cuts them finer, so that a core slowed
    by other work takes fewer chunks. On CUDA this is one ordinary launch. A
    thread may also write rows other than its own as long as no two threads
    write the same element. ``items_per_thread > 1``: a kernel thread takes
    that many consecutive rows of its chunk (the last one fewer; see
    :func:`launch_scatter`).
    """
    if n == 0:
        return
    min_rows = _MIN_ROWS_PER_THREAD if min_rows is None else min_rows
    threads = min(cpu_threads(), n // max(1, min_rows)) if device.is_cpu else 1
    if threads <= 1:
        launch(kernel, _threads_for(n, items_per_thread), _unwrap(inputs, 0, n), _unwrap(outputs, 0, n), device)
        return
    chunks = min(n, threads * max(1, chunks_per_thread))
    _launch_chunks(kernel, n, chunks, inputs, lambda t, start, stop: _unwrap(outputs, start, stop), device,
                   items_per_thread=items_per_thread)


class Accumulator:
    """Marks an output (wp.vec3, wp.vec4, float ...) that a scatter kernel adds into."""

    __slots__ = ("array",)

    def __init__(self, array: wp.array):
        self.array = array


def launch_scatter(kernel, n: int, inputs: list, outputs: list, device, add_parts: bool = True,
                   items_per_thread: int = 1) -> list:
    """``wp.launch`` of a kernel over ``n`` items that atomically adds into :class:`Accumulator` outputs.

    ``inputs`` may hold :class:`Rows` (split per chunk); ``outputs`` are
    :class:`Accumulator` (zeroed here: pass ``wp.empty``), :class:`Rows`
    written per item, or arrays passed whole. CPU
    only in the library (CUDA callers gather in a fixed order instead: float
    atomics there add in a different order each run); on CUDA this is one
    plain launch.

    With ``add_parts=False`` the other chunks' sums are not added here:
    returned, one 2-D array per accumulator (a row per extra chunk, maybe
    none), for the kernel that reads the sums to add in this order,
    ``out[i] + parts[0, i] + parts[1, i] + ...`` (:func:`scatter_total`; one
    pass over the sums fewer).

    ``items_per_thread > 1``: a kernel thread takes that many consecutive
    items of its chunk (the last thread fewer); the launch has
    ``ceil(items / items_per_thread)`` threads a chunk.
    """
    accumulators = [o.array for o in outputs if isinstance(o, Accumulator)]
    unadded = [wp.empty((0, a.shape[0]), dtype=a.dtype, device=device) for a in accumulators]
    if n == 0:
        for a in accumulators:
            a.zero_()
        return unadded

    def chunk_outputs(t, start, stop):
        # Accumulators: the output itself for chunk 0, a row of its part for the others; Rows: sliced.
        out, k = [], 0
        for o in outputs:
            if isinstance(o, Accumulator):
                out.append(o.array if t == 0 else parts[k][t - 1])
                k += 1
            else:
                out.extend(_unwrap([o], start, stop))
        return out

    def zero_chunk(t):
        for k, a in enumerate(accumulators):
            (a if t == 0 else parts[k][t - 1]).zero_()

    parts = []
    # The chunk count depends on n alone, never on the cores: each chunk sums
    # in its own order, so the same mesh gives the same bits on any machine.
    threads = 1 if device.is_cuda else min(n // _MIN_ROWS_PER_THREAD, MAX_SCATTER_THREADS)
    if threads <= 1:
        zero_chunk(0)
        launch(kernel, _threads_for(n, items_per_thread), _unwrap(inputs, 0, n), chunk_outputs(0, 0, n), device)
        return unadded
    # Chunk 0 adds into the output itself, chunk t > 0 into row t - 1 of its part; each chunk's
    # thread zeroes its own rows first (in parallel: a memset of the whole output per chunk).
    parts.extend(pooled_empty((threads - 1, a.shape[0]), dtype=a.dtype, device=device) for a in accumulators)
    _launch_chunks(kernel, n, threads, inputs, chunk_outputs, device, before=zero_chunk,
                   items_per_thread=items_per_thread)
    if not add_parts:
        return parts
    for a, p in zip(accumulators, parts):
        launch_rows(_ADD_PARTS[a.dtype], a.shape[0], [Columns(p)], [Rows(a)], device)
    return unadded


def _threads_for(items: int, items_per_thread: int) -> int:
    return -(-items // items_per_thread)


def _launch_chunks(kernel, n: int, threads: int, inputs: list, chunk_outputs, device, before=None,
                   items_per_thread: int = 1) -> None:
    """Launch ``kernel`` over ``threads`` contiguous chunks of ``range(n)`` from the pool, and wait.

    ``chunk_outputs(t, start, stop)`` gives chunk ``t``'s output arguments;
    ``before(t)``, if given, runs in chunk ``t``'s thread just before its launch.
    Each launch has a thread per ``items_per_thread`` items of its chunk.
    """
    _ensure_loaded(kernel, device)
    bounds = [n * t // threads for t in range(threads + 1)]

    def run(t, dim, inputs, outputs):
        if before is not None:
            before(t)
        wp.launch(kernel, dim=dim, inputs=inputs, outputs=outputs, device=device)

    chunks = [(t, _threads_for(stop - start, items_per_thread), _unwrap(inputs, start, stop),
               chunk_outputs(t, start, stop))
              for t, (start, stop) in enumerate(zip(bounds[:-1], bounds[1:]))]
    if in_pool_thread():  # (the same chunks one after another: see in_pool_thread)
        for chunk in chunks:
            run(*chunk)
        return
    futures = [_executor().submit(run, *chunk) for chunk in chunks]
    # Every chunk finishes before anything is returned or raised: a failed
    # chunk must not hand back outputs that other chunks are still writing.
    wait(futures)
    for f in futures:
        f.result()


_quiet_lock = threading.Lock()
_quiet_depth = 0
_quiet_saved = None


@contextmanager
def quiet_warp():
    """Warp's informational output (banner, module-load lines) off inside, unless the user asked for debug output.

    A library prints nothing but warnings unless asked: perlin_warp's own
    Warp initialisation and module loads happen inside this scope. Warp's
    setting is global, so overlapping scopes (modules loaded ahead from
    several threads, :func:`prefetch`) count: the first raises it, the last
    one out restores it.
    """
    global _quiet_depth, _quiet_saved
    with _quiet_lock:
        if _quiet_depth == 0:
            _quiet_saved = _raise_warp_log_level()
        _quiet_depth += 1
    try:
        yield
    finally:
        with _quiet_lock:
            _quiet_depth -= 1
            if _quiet_depth == 0:
                _restore_warp_log_level(_quiet_saved)


def _raise_warp_log_level():
    """Warp's log level raised to warnings; returns what restores it (None: nothing was changed)."""
    level = getattr(wp.config, "log_level", None)
    if level is not None:
        if getattr(wp, "LOG_DEBUG", 10) < level < getattr(wp, "LOG_WARNING", 30):
            wp.config.log_level = getattr(wp, "LOG_WARNING", 30)
            return ("log_level", level)
        return None
    saved = getattr(wp.config, "quiet", True)  # Warp before log levels: a boolean
    wp.config.quiet = True
    return ("quiet", saved)


def _restore_warp_log_level(saved) -> None:
    if saved is not None:
        setattr(wp.config, *saved)


_initialised = False
_init_lock = threading.Lock()


def init_quietly() -> None:
    """``wp.init()`` without Warp's banner (once, also from several threads at once; cheap afterwards).

    Call it before anything else of Warp's on a path a process may take
    first: Warp initialises itself on first use (``wp.get_device``,
    ``wp.array``...) without a lock, so threads making a process's first
    calls each built a runtime, and one's start marked every module changed
    while another loaded one (a KeyError inside Warp).
    """
    global _initialised
    if _initialised:
        return
    with _init_lock:
        if not _initialised:
            with quiet_warp():
                wp.init()
            _initialised = True


# Called as hook(device), once per device, when a launch of ours first waits for a compile for that
# device (a module not in Warp's kernel cache, built by the launch itself or still building ahead):
# the CLI says it in one line on stderr. Not when prefetch() merely queues builds: a command that
# then fails on its input, or whose builds finished ahead, never waited for them.
first_compile_hook = None
_announced: set = set()


def _ensure_loaded(kernel, device) -> None:
    key = (kernel.module.name, str(device))
    if key in _loaded:
        return
    with _load_lock:  # (never held over a compile or a wait for one, so other modules load meanwhile)
        if key in _loaded:
            return
        ahead = _loading_ahead.get(key)
        if ahead is not None and ahead.cancel():  # still queued: cancelled, and loaded below instead of waiting
            del _loading_ahead[key]
            ahead = None
        module_lock = _module_locks.setdefault(key, threading.Lock())
        if ahead is None:  # loaded below, by this thread or one before it: prefetch() leaves it alone
            _loading_here[key] = _loading_here.get(key, 0) + 1
    if ahead is not None:
        if not ahead.done():
            _announce(device)  # a compile started ahead is not finished: the command waits for it
        try:
            ahead.result()  # loaded by prefetch(); its build error, if any, is raised here, where it is needed
        except BaseException:
            with _load_lock:
                if ahead.done() and _loading_ahead.get(key) is ahead:
                    del _loading_ahead[key]  # (a build error: the next launch loads it itself)
            raise
        with _load_lock:
            if _loading_ahead.get(key) is ahead:
                del _loading_ahead[key]
            _loaded.add(key)
        return
    try:
        with module_lock:  # one load per module, also when several threads launch it
            if key in _loaded:
                return
            announce = first_compile_hook is not None and str(device) not in _announced
            # (The module's hash, computed here for its cache path, is the one its load uses. A CPU module
            # whose cache entry went since Warp loaded it, wp.clear_kernel_cache() meanwhile, reads as not
            # built where expected: prefetching then stops for the process, which costs only speed.)
            binary = _cache_path(kernel.module, device) if announce or wp.get_device(device).is_cpu else None
            building = binary is not None and not os.path.exists(binary)
            if announce and building:
                _announce(device)
            if building:
                _pch_store.before_compile(device)
            # Loaded once here (compiled if need be), quietly.
            with quiet_warp():
                wp.load_module(kernel.module, device=device)
            if building:
                _pch_store.after_compile(device)
            if binary is not None and not os.path.exists(binary):
                _layout_proved_unknown()
            with _load_lock:
                _loaded.add(key)
    finally:
        with _load_lock:
            if _loading_here[key] == 1:
                del _loading_here[key]
            else:
                _loading_here[key] -= 1


def _announce(device) -> None:
    """The first-compile hook, once per device: the OBJ kernels build for the CPU, the rest maybe for CUDA."""
    with _load_lock:
        if first_compile_hook is None or str(device) in _announced:
            return
        _announced.add(str(device))
        hook = first_compile_hook
    hook(device)


# Over _loaded, _loading_ahead, _loading_here, _module_locks and _announced; never over a compile (but
# prefetch() hashes modules under it, for their cache paths).
_load_lock = threading.RLock()
_module_locks: dict = {}  # (module name, device) -> Lock held while that module loads
_loading_here: dict = {}  # (module name, device) -> threads in _ensure_loaded loading it themselves
# (module name, device) -> Future of its load started by prefetch(), until _ensure_loaded takes it.
_loading_ahead: dict = {}
_compile_queue: queue.SimpleQueue = queue.SimpleQueue()
_compile_threads: list = []
# Set by _layout_proved_unknown: prefetch() stops (a warm run must not rebuild or announce).
_layout_unknown = False


def prefetch(modules, device) -> int:
    """Start compiling the Warp ``modules`` that are not in Warp's kernel cache for ``device``, in parallel.

    For a cold cache (a first run): compiling one module runs on one core,
    and a command needs several (the OBJ kernels alone take ~4 s on the
    2-core machine). Loads run on ``cpu_threads() - 1`` background threads
    (at least one), beside the caller, which goes on and compiles what it
    needs first itself; a launch of a module being loaded ahead waits for
    it (or, while its load is still queued, loads it itself). Modules
    already cached, loaded or being loaded are skipped, so with a warm cache
    this does nothing. The threads are daemons: a command that ends early
    does not wait for compiles it no longer needs (Warp builds in a folder
    of its own per thread and renames it when done, so an interrupted
    build leaves no broken cache entry). ``modules``: Warp modules (a
    kernel's ``.module``); a hint only, anything missing still loads on
    first use. Returns how many loads it started.
    """
    device = wp.get_device(device)
    with _load_lock:
        if _layout_unknown:
            return 0
        cold = []
        for module in modules:
            key = (module.name, str(device))
            if key in _loaded or key in _loading_ahead or key in _loading_here or any(m is module for m in cold):
                continue
            binary = _cache_path(module, device)
            if binary is not None and not os.path.exists(binary):
                cold.append(module)
        if not cold:
            return 0
        while len(_compile_threads) < max(1, cpu_threads() - 1):
            thread = threading.Thread(target=_compile_worker, name=f"perlin_warp_compile_{len(_compile_threads)}",
                                      daemon=True)
            thread.start()
            _compile_threads.append(thread)
        for module in cold:
            future = Future()
            _loading_ahead[(module.name, str(device))] = future
            _compile_queue.put((future, module, device))
        return len(cold)


def _compile_worker() -> None:
    while True:
        future, module, device = _compile_queue.get()
        if not future.set_running_or_notify_cancel():
            continue  # cancelled while queued
        try:
            _load_ahead(module, device)
        except BaseException as error:  # handed to the launch that needs the module
            future.set_exception(error)
        else:
            future.set_result(None)


def _load_ahead(module, device) -> None:
    """What a compile thread runs for one module (one :func:`prefetch` found not in the cache)."""
    _pch_store.before_compile(device)
    with quiet_warp():
        wp.load_module(module, device=device)
    _pch_store.after_compile(device)
    binary = _cache_path(module, device)
    if binary is not None and not os.path.exists(binary):
        _layout_proved_unknown()


def _layout_proved_unknown() -> None:
    """A module just built is not where :func:`_cache_path` said: this Warp keeps its binaries elsewhere.

    Cold can then not be told from cached: no more announcing (it would be
    wrong on every warm run) and no more prefetching.
    """
    global _layout_unknown, first_compile_hook
    _layout_unknown = True
    first_compile_hook = None


def cancel_prefetch(wait_running: bool = False) -> None:
    """Drop the loads :func:`prefetch` queued that have not started; with ``wait_running``, wait for the others.

    Loads already running finish (their modules stay in Warp's cache) or,
    at exit, are dropped with their daemon threads.
    """
    with _load_lock:
        for key, future in list(_loading_ahead.items()):
            if future.cancel():
                del _loading_ahead[key]
        running = list(_loading_ahead.values())
    if wait_running:
        wait(running)


def _cache_path(module, device) -> str | None:
    """Where Warp's kernel cache keeps ``module`` built for ``device``; None when this Warp cannot say.

    Uses Warp internals (1.20: CPU builds use block size 1), so any surprise
    means "do not know" rather than an error.
    """
    try:
        device = wp.get_device(device)
        block_dim = 1 if device.is_cpu else module.options["block_dim"]
        name = module.get_module_identifier(block_dim)
        output = module._get_compile_output_name(device, block_dim=block_dim)
        return os.path.join(wp.config.kernel_cache_dir, name, output)
    except Exception:
        return None


def launch(kernel, dim: int, inputs: list, outputs: list, device) -> None:
    """``wp.launch`` of one of the library's kernels, its module loaded quietly first."""
    if dim == 0:
        return
    _ensure_loaded(kernel, device)
    wp.launch(kernel, dim=dim, inputs=inputs, outputs=outputs, device=device)


_pool_thread = threading.local()


def _mark_pool_thread() -> None:
    _pool_thread.active = True


def in_pool_thread() -> bool:
    """Whether this thread is one of the launch pool's.

    Work running there that splits itself over the pool again must run its
    parts inline instead: waiting on parts queued behind itself deadlocks
    once every pool thread waits so.
    """
    return getattr(_pool_thread, "active", False)


def _executor() -> ThreadPoolExecutor:
    global _pool
    with _pool_lock:
        if _pool is None:
            _pool = ThreadPoolExecutor(max_workers=cpu_threads(), thread_name_prefix="perlin_warp",
                                       initializer=_mark_pool_thread)
        return _pool
