"""Batch displacement of a whole dataset on Dask distributed: :func:`batch` and the engine of ``perlin-warp batch``.

The only module of perlin_warp that imports Dask (``import perlin_warp``
does not load it; ``perlin_warp.batch`` is exported lazily).

How a batch runs:

1. The driver plans (:mod:`perlin_warp._batch_plan`): inputs, output names,
   seeds, and which outputs a previous run completed (they get a ``skipped``
   record and are not rewritten).
2. It starts a Dask ``LocalCluster`` of worker processes (spawned, one
   thread each, bound to 127.0.0.1, no dashboard), or connects to a
   scheduler's address, or uses the caller's ``distributed.Client``.
3. Warp is initialised once per worker (by a worker plugin on the local
   cluster, by the first task elsewhere). One worker per host then compiles
   the job's kernels into that host's Warp cache
   (:func:`perlin_warp._batch_task.warm_up`) before the fan-out, so workers
   never compile one cold cache together.
4. ``client.map`` of :func:`perlin_warp._batch_task.run_task` over the tasks,
   largest input first (the short ones fill the end); ``as_completed`` feeds
   the manifest (written by the driver alone) and the progress bar.
5. Ctrl-C (or SIGTERM): scheduling stops, the workers are shut down, the run's staging
   folder (every temporary file of its tasks) is removed, the manifest is
   already whole; the next run does the rest. The driver notes the signal
   and stops at its next look at the cluster, never inside a call into Dask
   (:mod:`perlin_warp._batch_signals`).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import signal
import threading
import time
import uuid
from dataclasses import dataclass, field

import dask
import distributed
from distributed.diagnostics.plugin import WorkerPlugin

from . import __version__, _batch_connect
from ._batch_manifest import ManifestWriter
from ._batch_plan import Job, plan_job
from ._batch_progress import BatchProgress
from ._batch_signals import POLL_SECONDS, signals_held, signals_noted
from ._batch_staging import StagingArea
from ._batch_task import WORKER_VARIABLE, ignore_interrupts, init_worker, new_record, release_kept, run_task, warm_up
from .cli.errors import CliError, Terminated, UsageError
from .cli.files import extension
from .cli.options import DEFAULTS, check_options, option_problem, renamed_flags, settings

# Seconds to wait for a scheduler given by address before saying it cannot be reached.
CONNECT_TIMEOUT = 30
# Dask settings for the local cluster (an existing cluster keeps its own):
LOCAL_CLUSTER_CONFIG = {
    # Spawned workers (Dask's default, kept even if a user's config says fork): a forked worker would
    # inherit this process's state, CUDA's included, which CUDA does not survive.
    "distributed.worker.multiprocessing-method": "spawn",
    # Dask sets MALLOC_TRIM_THRESHOLD_=65536 in its workers, which also fixes glibc's mmap threshold:
    # every mesh-sized array is then mapped and unmapped afresh: the page faults added about 1 s of system
    # time to 2.5 s of work over 40 files (1.1M vertices) on the dev box. glibc's adaptive default instead.
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
    # The statistical profiler feeds the dashboard, which a batch does not start.
    "distributed.worker.profile.enabled": False,
    # Slower health checks (memory, system load, event-loop ticks): an idle 2-worker cluster took 10% of a
    # core with the defaults (100 ms, 500 ms, 20 ms), 3.5% with these, on the dev box.
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.admin.tick.interval": "100ms",
}
# Every field of Noise, each an option of the same name (tests/test_batch.py checks the two lists agree).
_NOISE_FIELDS = ("frequency", "octaves", "lacunarity", "gain", "seed", "fractal", "period", "offset", "ridge_offset",
                 "basis", "warp", "warp_octaves")


class WarpSetup(WorkerPlugin):
    """On each worker of the local cluster: Warp initialised (quietly), and Ctrl-C left to the driver.

    Also tornado's log off: these workers share the driver's terminal, and a
    callback of a worker's event loop that meets the closed scheduler after
    Ctrl-C logs "Exception in callback" with a traceback. The driver quiets it
    on Ctrl-C, but a worker busy then (on a slow, cold start: once in CI) hears
    too late. Task failures reach the driver as results, not through this log.
    """

    idempotent = True
    name = "perlin-warp-setup"

    def setup(self, worker):
        ignore_interrupts()
        logging.getLogger("tornado").setLevel(logging.CRITICAL)
        init_worker()


@dataclass
class Outcome:
    """What a run did: this run's records (skipped ones included), the counts, and whether Ctrl-C cut it short."""

    records: list = field(default_factory=list)
    ok: int = 0
    skipped: int = 0
    failed: int = 0
    left: int = 0  # outputs neither made nor failed (the run was interrupted)
    interrupted: bool = False
    terminated: bool = False  # the interruption was SIGTERM (the CLI exits 143 then, 130 for Ctrl-C)

    def add(self, record: dict) -> None:
        self.records.append(record)
        setattr(self, record["status"], getattr(self, record["status"]) + 1)

    def summary(self, manifest: str) -> str:
        """``87 ok, 74 skipped (done before), 3 failed: see DIR/manifest.jsonl``."""
        parts = [f"{self.ok} ok"]
        if self.skipped:
            parts.append(f"{self.skipped} skipped (done before)")
        if self.failed:
            parts.append(f"{self.failed} failed")
        if self.left:
            parts.append(f"{self.left} not done (interrupted: run the same command again to finish)")
        return ", ".join(parts) + (f": see {manifest}" if self.failed else "")


def batch(inputs, out_dir, *, noise=None, variants=1, workers=None, client=None, manifest=None, overwrite=False,
          format=None, preset=None, progress=False, force=False, **options) -> list:
    """Displace every mesh file of ``inputs`` into ``out_dir`` on Dask workers; return this run's manifest records.

    The Python face of ``perlin-warp batch`` (same rules: see the README's
    "Batch" section); call it under ``if __name__ == "__main__":`` in a script,
    since the local cluster spawns worker processes.

    Parameters
    ----------
    inputs : str or list of str
        Mesh files, folders (searched recursively) and glob patterns; local
        paths or fsspec URLs.
    out_dir : str
        Output folder (created); the output tree mirrors the inputs' relative paths.
    noise : Noise, optional
        The same noise for every file (its frequency in world units, its
        ``seed`` the base of the derived seeds; a ``period`` needs
        ``absolute=True``). Without it, the noise options below or the
        scale-relative defaults apply per file.
    variants : int
        Outputs per input (``STEM_vNNN.EXT`` when > 1), each with its own seed.
    workers : int, optional
        Worker processes of the local cluster (default: the cores here). Not
        with ``client``.
    client : distributed.Client, optional
        Run on this client's cluster instead of a local one (left open).
    manifest : str, optional
        JSON Lines file to append to (default ``out_dir/manifest.jsonl``).
    overwrite : bool
        Redo every output, even those complete from an earlier run.
    format : str, optional
        Output format (``"ply"``, ...); default: each input's own.
    preset : str, optional
        TOML preset, as ``--preset`` (keywords override it).
    progress : bool
        Show the progress bar, and a line per failed output, on stderr.
    force : bool
        Subdivide even where an output would pass ``perlin-warp displace``'s
        size check (about 4M vertices), as ``--force``.
    **options
        The options of ``perlin-warp displace`` by their Python names, with the
        same meanings (lengths relative to the bounding-box diagonal unless
        ``absolute=True``): ``feature_size``, ``octaves``, ``seed``,
        ``amplitude``, ``direction``, ``bump``, ``subdivide``, ``device``, ...

    Returns
    -------
    list of dict
        One record per output of this run (``ok``, ``failed`` or ``skipped``),
        sorted by output path, as written to the manifest.

    Raises
    ------
    ValueError
        Bad options or inputs (one sentence naming the problem); per-file
        failures are records, not exceptions.
    KeyboardInterrupt
        After a clean stop (no temporary files left, the manifest whole).
    """
    values = _api_settings(noise, preset, options)
    try:
        check_engine(workers, None, client)
        arguments = [inputs] if isinstance(inputs, (str, os.PathLike)) else list(inputs)
        if not isinstance(force, bool):
            raise UsageError(f"force must be True or False, got {force!r}")
        job = plan_job([os.fspath(a) for a in arguments], os.fspath(out_dir), values, variants=variants, fmt=format,
                       manifest=manifest, overwrite=overwrite, force=force)
        outcome = run_job(job, workers=workers, client=client, quiet=not progress, say_failures=progress)
    except CliError as exc:
        raise ValueError(_keyword_names(str(exc), set(options) | _BATCH_KEYWORDS)) from None
    if outcome.interrupted:
        raise Terminated() if outcome.terminated else KeyboardInterrupt()
    return sorted(outcome.records, key=lambda r: r["output"])


# batch()'s own keywords that the command line's messages name as flags.
_BATCH_KEYWORDS = {"workers", "variants", "format", "manifest", "overwrite", "force"}


def _keyword_names(message: str, names: set) -> str:
    """The command line's message with ``--octaves`` as ``octaves`` for the ``names`` given as keywords here."""
    return renamed_flags(message, lambda name: name if name in names else None)


def _api_settings(noise, preset, options) -> dict:
    """The CLI's settings from the API's keywords: ``noise`` and ``options``, over the preset, over the defaults."""
    unknown = sorted(set(options) - set(DEFAULTS))
    if unknown:
        raise ValueError(f"unknown option(s) {', '.join(unknown)} (known: {', '.join(sorted(DEFAULTS))})")
    options = {name: tuple(value) if isinstance(value, list) else value for name, value in options.items()}
    for name, value in options.items():
        problem = option_problem(name, value)
        if problem is not None:
            raise ValueError(f"{name} = {value!r} is invalid: {problem}")
    if noise is not None:
        from .params import check_noise

        noise = check_noise(noise)
        both = sorted(set(options) & set(_NOISE_FIELDS + ("feature_size",)))
        if both:
            raise ValueError(f"give the noise either as noise= or as options, not both ({', '.join(both)})")
        if noise.period is not None and not options.get("absolute"):
            raise ValueError("noise.period is in world units: pass absolute=True with it (amplitude= and the "
                             "other lengths are then world units too)")
        options.update({name: getattr(noise, name) for name in _NOISE_FIELDS})
    try:
        merged = settings(argparse.Namespace(preset=preset, **options))
        check_options(merged)  # (a preset's values named as its file's; the plan checks them again)
        return merged.values
    except CliError as exc:
        raise ValueError(_keyword_names(str(exc), set(options) | _BATCH_KEYWORDS)) from None


def run_job(job: Job, *, workers: int | None = None, client=None, scheduler: str | None = None,
            quiet: bool = False, verbose: bool = False, say_failures: bool = True) -> Outcome:
    """Run a planned job; append every record to its manifest; return the :class:`Outcome`.

    ``workers`` sizes a local cluster (default: the cores here); ``scheduler``
    (an address) or ``client`` run on an existing cluster instead. ``quiet``
    hides the progress bar; ``say_failures`` prints one stderr line per
    failed output; ``verbose`` one per output made. Ctrl-C (or SIGTERM)
    returns an outcome with ``interrupted`` set (and ``terminated`` for
    SIGTERM), after a clean stop. Raises CliError / UsageError for what stops
    the whole job (no workers, options the workers reject).
    """
    check_engine(workers, scheduler, client)
    outcome = Outcome()
    try:
        _check_shared_files(job, client)
        _run_job(job, outcome, workers, client, scheduler, quiet, verbose, say_failures)
    except CliError:
        # Refused at its start (a device or options the workers reject): nothing of it is left behind.
        for folder in job.created_folders:  # innermost first
            with contextlib.suppress(OSError):
                os.rmdir(folder)  # (only if empty)
        raise
    outcome.left = len(job.tasks) - (outcome.ok + outcome.failed)
    return outcome


def _run_job(job, outcome, workers, client, scheduler, quiet, verbose, say_failures) -> None:
    """The run of :func:`run_job`: the manifest records (skipped ones first), then the fan-out; Ctrl-C caught."""
    manifest = ManifestWriter(job.manifest)
    try:
        for record in job.skipped:
            outcome.add(manifest.write(record))
        if job.tasks:
            _interruptible_fan_out(job, manifest, outcome, workers, client, scheduler, quiet, verbose, say_failures)
    except CliError:
        manifest.discard_if_unused()
        raise
    finally:
        manifest.close()


def _interruptible_fan_out(job, manifest, outcome, workers, client, scheduler, quiet, verbose, say_failures):
    bar = BatchProgress(len(job.tasks), quiet=quiet)
    log_levels = {name: logging.getLogger(name).level for name in _shutdown_loggers()}
    try:
        # Ctrl-C and SIGTERM are noted, and raised by the loops below between their calls into Dask
        # (raised inside one, they could leave a lock of it taken: perlin_warp._batch_signals).
        with signals_noted() as signals:
            try:
                with StagingArea(job.staging) if job.staging else contextlib.nullcontext() as staging:
                    _fan_out(job, manifest, bar, outcome, workers, client, scheduler, verbose, say_failures,
                             staging, signals)
            except CliError:
                signals.poll()  # a signal noted as the run failed (its workers killed by it, say): an interruption
                raise
            signals.poll()  # (one noted as the cluster or the staging area closed)
    except KeyboardInterrupt as exc:
        outcome.interrupted = True
        outcome.terminated = isinstance(exc, Terminated)
    finally:
        bar.close()
        for name, level in log_levels.items():
            logging.getLogger(name).setLevel(level)


# fsspec file systems that live in one process's memory: workers in other processes read and write their own.
_PROCESS_LOCAL = ("memory",)


def _check_shared_files(job: Job, client) -> None:
    """UsageError when the workers cannot see the job's files: a ``memory://`` URL and workers in other processes.

    Each worker process has a memory file system of its own: the outputs
    went into the workers' memory and died with them while the run said
    "ok" (and inputs there "did not exist"). Only a client whose workers
    run in this process (``distributed.Client(processes=False)``) shares it.
    """
    from fsspec.utils import get_protocol

    urls = [u for t in job.tasks for u in (t.input, t.output) if "://" in u]
    local = next((u for u in urls if get_protocol(u) in _PROCESS_LOCAL), None)
    if local is None or (client is not None and _workers_in_this_process(client)):
        return
    raise UsageError(f"{local!r} is on fsspec's memory file system, which only this process sees: the workers are "
                     "other processes, with memories of their own (use a folder or a shared file system, or pass "
                     "batch() a client whose workers run in this process: distributed.Client(processes=False))")


def _workers_in_this_process(client) -> bool:
    try:
        pids = set(client.run(os.getpid).values())
    except Exception:  # (no answer: not known to share it)
        return False
    return pids == {os.getpid()}


def max_local_workers() -> int:
    """The most local worker processes a batch starts: 4 per core, at least 32.

    Each is a process with Warp of its own (about 200 MB): a typo of
    99999 made Dask's cluster start spin for ever, holding off Ctrl-C.
    """
    return max(32, 4 * (os.cpu_count() or 1))


def check_engine(workers, scheduler, client) -> None:
    """UsageError unless the engine options make sense: 1 <= workers <= max_local_workers(), only for a local cluster."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or not 1 <= workers <= max_local_workers()):
        raise UsageError(f"--workers must be an integer in [1, {max_local_workers()}] (at most 4 worker processes a "
                         f"core, at least 32), got {workers!r}")
    if workers is not None and (scheduler is not None or client is not None):
        raise UsageError("--workers sizes the local cluster: it cannot be combined with --scheduler (or a client)")
    if scheduler is not None and client is not None:
        raise UsageError("give a scheduler address or a client, not both")
    if scheduler is not None:
        from distributed.comm.addressing import get_address_host_port, parse_address

        try:
            if parse_address(scheduler)[0] in ("tcp", "tls"):  # others (ucx, inproc) have their own forms
                get_address_host_port(scheduler)
        except ValueError as exc:
            raise UsageError(f"--scheduler {scheduler!r} is not an address like tcp://host:8786 ({exc})") from None


def _fan_out(job, manifest, bar, outcome, workers, client, scheduler, verbose, say_failures, staging,
             signals) -> None:
    with _engine(workers, client, scheduler, bar, signals) as (engine, local):
        futures, tasks, recorded = [], {}, set()

        def record(future) -> dict:
            task = tasks[future.key]
            try:
                done = manifest.write(_record(future, task))
            except CliError:
                if staging is not None:
                    staging.withdraw()  # a task finishing from now on publishes nothing unrecorded
                raise
            recorded.add(future.key)
            future.release()
            outcome.add(done)
            bar.done(done)
            return done

        try:
            try:
                _submit_and_record(job, engine, local, bar, signals, futures, tasks, record, verbose, say_failures)
            except Exception:
                signals.poll()  # a signal noted as a call into Dask failed (its workers killed by it): the stop
                raise
        except KeyboardInterrupt:
            # Stop scheduling; a second Ctrl-C must not cut the shutdown (and the staging clean-up) short.
            if threading.current_thread() is threading.main_thread():
                signal.signal(signal.SIGINT, signal.SIG_IGN)
                signal.signal(signal.SIGTERM, signal.SIG_IGN)
            if staging is not None:
                staging.withdraw()  # first: a task finishing from now on publishes nothing unrecorded
            _quiet_distributed_logs()
            bar.say("perlin-warp: terminated: stopping the workers" if signals.terminated()
                    else "perlin-warp: interrupted: stopping the workers")
            _record_the_finished(futures, recorded, record, bar)
            if local:
                # Our workers share this terminal: quieted too before the cluster closes (a worker whose
                # heartbeat meets the closed scheduler logs an error with a traceback).
                with contextlib.suppress(Exception):
                    engine.run(_quiet_distributed_logs)
            if futures:
                with contextlib.suppress(Exception):
                    engine.cancel(futures)
            raise


# How long a stopped run waits for the tasks that may have published their outputs before it was stopped,
# to record them (a task's result reaches the driver a moment after its output is in place).
FINISHING_SECONDS = 1.0


def _record_the_finished(futures, recorded: set, record, bar) -> None:
    """Record every output made but not recorded yet (its task finished, or finishes within :data:`FINISHING_SECONDS`).

    A stop (Ctrl-C) leaves the loop with results unread: those of the
    futures that completed together with the one being recorded, and those
    of tasks that had renamed their output into place when the staging was
    withdrawn and were about to return. Each of these outputs is on disk, so
    it gets its record. The tasks still working publish nothing now; their
    failures, and any other failure not yet read, stay unrecorded (not
    done: a rerun makes them).
    """
    left = [f for f in futures if f.key not in recorded]
    if not left:
        return
    # Polled (the signals are ignored by now): distributed.wait() would need a default client, which ours is not.
    deadline = time.monotonic() + FINISHING_SECONDS
    while time.monotonic() < deadline and not all(f.done() for f in left):
        time.sleep(POLL_SECONDS)
    for future in left:
        try:
            made = future.status == "finished" and future.result(timeout=FINISHING_SECONDS)["status"] == "ok"
        except Exception:  # (its result lost with its worker, or slow to come: not made, as far as this run can tell)
            made = False
        if made:
            try:
                record(future)
            except CliError as exc:  # the manifest refused (the staging withdrawn already): said once, the stop goes on
                bar.say(f"perlin-warp: error: {exc}")
                return


def _submit_and_record(job, engine, local, bar, signals, futures, tasks, record, verbose, say_failures) -> None:
    """The run of :func:`_fan_out`: the warm-up, the tasks submitted, their records written as they complete."""
    signals.poll()
    if local:  # on a cluster of others, each task's cached initialiser starts Warp
        engine.register_plugin(WarpSetup())
    bar.stage("compiling kernels (once per host)")
    _warm_up(engine, job, bar, signals)
    order = sorted(job.tasks, key=lambda t: (-t.input_size, t.relative, t.variant))
    token = uuid.uuid4().hex[:8]
    # Keys in submission order (zero-padded, so ordering by key agrees): the largest inputs first.
    keys = [f"perlin-warp-{i:07d}-{token}" for i in range(len(order))]
    futures.extend(engine.map(run_task, order, key=keys, pure=False, retries=0))
    tasks.update(zip(keys, order))
    bar.started()
    said = set()  # (input, error) of the failures said: a broken input fails each of its variants alike, said once
    for future in _completed(futures, engine, signals):
        done = record(future)
        if done["status"] == "failed" and say_failures:
            if (done["input"], done["error"]) not in said:
                said.add((done["input"], done["error"]))
                bar.say(_failure_line(done, job.variants))
        elif verbose:
            bar.say(f"perlin-warp: wrote {done['output']}: {done['vertices']} vertices, "
                    f"{done['faces']} faces, {done['seconds']:.2f} s")
    if local:
        # The work is done: what the closing cluster says (a worker's heartbeat meeting the closed
        # scheduler logs an error with a traceback, on a busy machine) is noise.
        with contextlib.suppress(Exception):
            engine.run(_quiet_distributed_logs)
    else:
        # Workers that outlive this run let go of the last input and preparation they kept (all
        # of the process's kept preparation: perlin_warp.prepare_cache). Not after Ctrl-C: the
        # exit must not wait on busy workers, and a cancelled task still running keeps again.
        with contextlib.suppress(Exception):
            engine.run(release_kept)


def _failure_line(record: dict, variants: int) -> str:
    """``perlin-warp: failed: INPUT: ERROR [variant V]``, INPUT left out when the message names it already."""
    error, source = record["error"], record["input"]
    which = f" [variant {record['variant']}]" if variants > 1 else ""
    return f"perlin-warp: failed: {error if source in error else source + ': ' + error}{which}"


def _completed(futures, engine, signals):
    """The futures as they complete (``distributed.as_completed``), the noted signals polled in between."""
    completed = distributed.as_completed(futures, loop=engine.loop)
    while not completed.is_empty():
        ready = completed.next_batch(block=False)
        if not ready:
            signals.wait()
        for future in ready:
            yield future
            signals.poll()


# Loggers of what a stopping cluster says: Dask's own, and tornado's (a callback of a worker's event loop
# that meets the closed scheduler logs "Exception in callback" with a traceback through it).
_SHUTDOWN_LOGGERS = ("distributed", "tornado")


def _shutdown_loggers() -> list[str]:
    """:data:`_SHUTDOWN_LOGGERS` and every logger under them with a level of its own.

    Dask's logging config gives some their own (``tornado.application``:
    error, ``distributed.client``: warning), which a parent's level does not
    override: a Ctrl-C during ``sync()`` had tornado log Dask's NameError of
    its cancel callback, with a traceback, though "tornado" was quieted.
    """
    loggers = logging.root.manager.loggerDict
    own = [name for name, logger in loggers.items() if isinstance(logger, logging.Logger) and logger.level
           and any(name.startswith(prefix + ".") for prefix in _SHUTDOWN_LOGGERS)]
    return list(_SHUTDOWN_LOGGERS) + sorted(own)


def _quiet_distributed_logs() -> None:
    """In the driver and in each worker of the local cluster, on Ctrl-C: the shutdown's messages off."""
    for name in _shutdown_loggers():
        logging.getLogger(name).setLevel(logging.CRITICAL)


def _record(future, task) -> dict:
    """The task's record, or a failed one saying why the task itself failed (e.g. its worker died)."""
    if future.status == "finished":
        return future.result()
    try:
        error = future.exception()
    except Exception as exc:  # cancelled
        error = exc
    record = new_record(task)
    record["error"] = f"{type(error).__name__}: {error}"
    return record


@contextlib.contextmanager
def _engine(workers, client, scheduler, bar, signals):
    """``(client, local)``: the caller's client, a client of the scheduler at ``scheduler``, or a local cluster's.

    ``signals``: the fan-out's :class:`perlin_warp._batch_signals.NotedSignals`.
    """
    if client is not None:
        yield client, False
        return
    if scheduler is not None:
        bar.stage(f"connecting to {scheduler}")
        with connect(scheduler, signals.poll) as remote:
            yield remote, False
        return
    from . import _pool
    from ._launch import THREADS_VARIABLE, cpu_threads

    n = workers or cpu_threads()
    bar.stage(f"starting {n} local worker{'s' if n > 1 else ''}")
    # Each worker launches Warp CPU kernels on its share of the cores (N workers x N threads would
    # oversubscribe them); the bytes do not depend on it.
    # They also share this process's limit of idle reused memory (N workers must not keep N times it).
    worker_environment = {
        f"distributed.nanny.pre-spawn-environ.{WORKER_VARIABLE}": "1",
        f"distributed.nanny.pre-spawn-environ.{THREADS_VARIABLE}": str(max(1, cpu_threads() // n)),
        f"distributed.nanny.pre-spawn-environ.{_pool.LIMIT_VARIABLE}": str(_pool.limit_bytes / n / 2**20),
    }
    cluster = local = failure = None
    with dask.config.set({**LOCAL_CLUSTER_CONFIG, **worker_environment}), _environment_kept():
        try:
            # Signals wait until the cluster is up (one cut short left workers behind). The workers ignore
            # the terminal's Ctrl-C from their first import of perlin_warp (WORKER_VARIABLE).
            with signals_held() as held:
                try:
                    # Everything on 127.0.0.1, on ports the OS picks; the scheduler's HTTP endpoint serves no
                    # dashboard.
                    cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                                       host="127.0.0.1", dashboard_address="127.0.0.1:0",
                                                       scheduler_kwargs={"dashboard": False},
                                                       silence_logs=logging.ERROR)
                    local = distributed.Client(cluster, set_as_default=False)
                except Exception as exc:
                    if not held:
                        raise
                    # The terminal's Ctrl-C also reached a worker whose interpreter was still starting,
                    # before that import: it died, and its nanny failed to start. The interruption is
                    # the cause: it is raised instead, as the block ends (Dask closed what had started).
                    failure = exc
            if failure is not None:
                signals.poll()  # the signal, noted as the block ended
                raise failure  # (a caller's own handler took the held signal without raising)
            yield local, True
        finally:
            with signals_held():  # a signal cutting the close short left workers behind for seconds
                if local is not None:
                    local.close()
                if cluster is not None:
                    cluster.close()


def connect(scheduler: str, poll=None):
    """A ``distributed.Client`` of the scheduler at address ``scheduler``; CliError if it cannot be reached.

    The CLI connects before planning, so that an unreachable cluster leaves
    no output folder or manifest behind. Within :data:`CONNECT_TIMEOUT`
    seconds and a few more, also when the address takes the connection and
    never answers (:mod:`perlin_warp._batch_connect`); ``poll`` as there.
    """
    timeout = CONNECT_TIMEOUT
    return _batch_connect.connect(lambda: distributed.Client(scheduler, timeout=timeout, set_as_default=False),
                                  scheduler, timeout, poll)


@contextlib.contextmanager
def _environment_kept():
    """``os.environ`` restored as it was when the block ends.

    Dask's nanny writes its workers' pre-spawn variables (OMP_NUM_THREADS=1,
    MKL_NUM_THREADS=1, ...) into this process's own environment and leaves
    them there: every process the caller starts afterwards would inherit them.
    """
    saved = dict(os.environ)
    try:
        yield
    finally:
        for key in set(os.environ) - set(saved):
            del os.environ[key]
        for key, value in saved.items():
            if os.environ.get(key) != value:
                os.environ[key] = value


def _warm_up(client, job: Job, bar, signals) -> None:
    """Compile the job's kernels on one worker per host, and wait, before any task runs."""
    if not _workers(client):
        bar.stage("waiting for a worker to join the cluster")
        while not _workers(client):
            signals.wait(0.2)
    first = {}
    for address, info in sorted(_workers(client).items()):
        first.setdefault(info.get("host", address), address)
    formats = sorted({(extension(t.input.rsplit("/", 1)[-1]), extension(t.output.rsplit("/", 1)[-1]))
                      for t in job.tasks})
    # Seeds differ per task, the compiled kernels do not. The tiny mesh subdivides once at most: the
    # same kernels as any level, and no subdivision limit that only the tiny mesh would hit.
    subdivides = bool(job.tasks[0].settings["subdivide"]) or job.tasks[0].settings["target_edge_length"] is not None
    settings_ = dict(job.tasks[0].settings, subdivide=int(subdivides), target_edge_length=None)
    futures = [client.submit(warm_up, settings_, formats, job.staging, workers=[address], allow_other_workers=False,
                             pure=False, key=f"perlin-warp-warm-up-{uuid.uuid4().hex[:8]}")
               for address in first.values()]
    try:
        # Polled, not a blocking gather: a gather cut by Ctrl-C left an asyncio task whose exception
        # (distributed's AllExit) was printed with a traceback as the client closed.
        while not all(future.done() for future in futures):
            signals.wait()
        hosts = client.gather(futures)
    except Exception as exc:
        raise CliError(f"the workers cannot run perlin-warp ({type(exc).__name__}: {exc}); "
                       f"is perlin-warp {__version__} installed where they run?") from None
    finally:
        client.cancel(futures)  # (after Ctrl-C: no warm-up left running, or its result unread)
    for host in hosts:
        if "error" in host:  # the job's options fail on this host: the user's error, said once
            raise (UsageError if host["usage"] else CliError)(host["error"])
    versions = sorted({h["perlin_warp"] for h in hosts} - {__version__})
    if versions:
        bar.say(f"perlin-warp: warning: workers run perlin-warp {', '.join(versions)}, this driver {__version__}")


def _workers(client) -> dict:
    """``{address: info}`` of every worker (recent Dask lists only a few unless asked for all)."""
    try:
        return client.scheduler_info(n_workers=-1)["workers"]
    except TypeError:  # Dask before the n_workers argument: it listed them all
        return client.scheduler_info()["workers"]


__all__ = ["Outcome", "WarpSetup", "batch", "run_job"]
