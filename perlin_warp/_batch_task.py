"""What a batch worker does: one output per task, by exactly ``perlin-warp displace``'s own job.

:func:`run_task` is a pure function of (input file, settings, seed): it runs
:func:`perlin_warp.cli.displace_cmd.displace_file` and returns the manifest
record; nothing in it depends on the worker or on the order of tasks, so a
batch output is byte for byte what ``perlin-warp displace IN OUT --seed S``
writes with the same options. It never raises for a bad input: the record
says ``failed`` with the one-sentence message. A worker keeps the last local
input it read, and its preparation, for its next task on the same bytes
(:mod:`perlin_warp.cli.kept_input`): the variants of one input that reach a
worker one after another are read once there. The outputs do not depend on
it (a worker that runs tasks in several threads may read a file in each).

Writing: a local output is made inside the run's staging folder (see
:class:`perlin_warp._batch_plan.Task`) and renamed into place, so the output
appears whole or not at all and a worker killed mid-write leaves its
temporaries only there (the driver removes that folder). Remote inputs and
outputs (fsspec URLs) go through a local scratch folder.

Nothing here imports Dask.
"""

from __future__ import annotations

import contextlib
import functools
import io
import os
import shutil
import signal
import stat
import socket
import tempfile
import threading
import time
import uuid
import warnings

from ._batch_plan import Task, normalized, output_stamp
from .cli.errors import CliError
from .file_targets import kept_old_content, other_names


@functools.cache
def init_worker() -> str:
    """Once per process: Warp initialised without its banner, module-load lines or no-GPU notice; its version."""
    from .cli import _quiet_warp

    _quiet_warp()
    import warp as wp

    return wp.config.version


# Set to "1" in the environment of a local cluster's workers: ``import perlin_warp`` there (the spawned
# process's first import of the driver's main module, before Dask's worker starts) ignores Ctrl-C at once.
WORKER_VARIABLE = "PERLIN_WARP_BATCH_WORKER"


def ignore_interrupts() -> None:
    """Leave Ctrl-C and SIGTERM to the driver: a worker of a local cluster shares its process group.

    The driver stops scheduling and shuts the workers down itself; a worker
    dying on the same SIGINT, or on the SIGTERM that ``timeout`` or a job
    scheduler sends the whole group, would drop its task mid-write, or the
    result of an output it had just put in place (which then had no record).
    """
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)


def run_task(task: Task) -> dict:
    """Make ``task.output`` from ``task.input``; return its manifest record (``status`` ok or failed)."""
    from .cli.displace_cmd import displace_file
    from .cli.options import Settings
    from .cli.progress import Progress

    warp_version = init_worker()
    start = time.perf_counter()
    record = new_record(task, warp_version)
    notes = io.StringIO()  # displace_file's warnings (coarse mesh, ...) go to the record, not the terminal
    paths = None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            paths = _Paths(task)
            # The next variant of a local input on this worker reads and prepares it no more (a URL's
            # scratch copy is a new file each time: not kept, and what an earlier task kept goes).
            keep = "://" not in task.input
            if not keep:
                release_kept()
            source = paths.local_input()
            done = displace_file(source, paths.staged, Settings(dict(task.settings)), force=task.force,
                                 progress=Progress(quiet=True, stream=notes), keep_input=keep,
                                 mtllib_folder=paths.mtllib_folder(source))
            record["output_size"], record["output_stamp"] = paths.publish()
            record.update(status="ok", vertices=done.n_vertices, faces=done.n_faces,
                          resolved=normalized(done.resolved), device=done.resolved.get("device"))
        except CliError as exc:
            record["error"] = _shown(paths, str(exc))
        except Exception as exc:  # a bug or a resource limit: still one line, still only this output
            record["error"] = _shown(paths, f"{type(exc).__name__}: {exc}")
        finally:
            if paths is not None:
                paths.clean()
    record["warnings"] = [str(w.message) for w in caught]
    record["warnings"] += [line.removeprefix("perlin-warp: ") for line in notes.getvalue().splitlines() if line]
    record["seconds"] = time.perf_counter() - start
    return record


def release_kept() -> None:
    """Let go of the input file and preparation this worker kept for the next variant (end of a run)."""
    from . import prepare_cache
    from .cli import kept_input

    kept_input.clear()
    prepare_cache.clear()


def new_record(task: Task, warp_version: str | None = None) -> dict:
    """The manifest record of ``task`` before it ran: status ``failed``, nothing measured yet."""
    return {
        "input": task.input,
        "output": task.output,
        "relative": task.relative,
        "variant": task.variant,
        "seed": task.seed,
        "status": "failed",
        "error": None,
        "vertices": None,
        "faces": None,
        "seconds": None,
        "resolved": None,
        "settings": normalized(task.settings),
        "input_size": task.input_size,
        "input_modified": task.input_modified,
        "output_size": None,
        "output_stamp": None,
        "warnings": [],
        "warp": warp_version,
        "device": None,
        "perlin_warp": _version(),
    }


class _Paths:
    """Where a task reads and writes: the real paths for local files, scratch copies for URLs."""

    def __init__(self, task: Task):
        self.task = task
        self._scratch = None
        self.source = task.input
        if "://" in task.output:
            self._folder = self._scratch_folder()
        else:
            self._folder = os.path.join(task.staging, uuid.uuid4().hex)
            try:  # mkdir, not makedirs: a run that has withdrawn its staging folder must not get it back
                os.mkdir(self._folder)
            except FileNotFoundError:
                raise CliError("the batch run was stopped (or its output folder removed) before this output started"
                               ) from None
        # The final name, in a private folder: a writer that names the file in it writes the same bytes.
        self.staged = os.path.join(self._folder, task.output.rsplit("/", 1)[-1])

    def _scratch_folder(self) -> str:
        if self._scratch is None:
            self._scratch = tempfile.mkdtemp(prefix="perlin-warp-batch-")
        return self._scratch

    def local_input(self) -> str:
        if "://" not in self.task.input:
            return self.task.input
        import fsspec.core

        fs, path = fsspec.core.url_to_fs(self.task.input)
        self.source = os.path.join(self._scratch_folder(), "in-" + path.rsplit("/", 1)[-1])
        try:
            fs.get_file(path, self.source)
        except OSError as exc:
            raise CliError(f"cannot read input {self.task.input!r}: {exc}") from None
        return self.source

    def mtllib_folder(self, source: str) -> str:
        """The folder an OBJ output's ``mtllib`` paths are made relative to: the output's own.

        With a URL input or output there is no local path between them: the
        lines stay as written (the folder given is the input's own).
        """
        if "://" in self.task.input or "://" in self.task.output:
            return os.path.dirname(os.path.abspath(source))
        return os.path.dirname(os.path.abspath(self.task.output))

    def publish(self) -> tuple[int, str | None]:
        """Move the finished output into place (one rename, or one upload); ``(size in bytes, stamp)``.

        The stamp (:func:`perlin_warp._batch_plan.output_stamp`) tells a later
        run that the file is still this one; None where the filesystem cannot
        say (the next run then compares the size alone). An output written over
        keeps its permission bits, as ``perlin-warp displace`` keeps them.
        """
        import fsspec.core

        size = os.path.getsize(self.staged)
        output = self.task.output
        try:
            if "://" in output:
                fs, path = fsspec.core.url_to_fs(output)
                fs.makedirs(path.rsplit("/", 1)[0], exist_ok=True)
                fs.put_file(self.staged, path)
            else:  # (a local name, "::" in it or not: not fsspec's chain of file systems)
                from fsspec.implementations.local import LocalFileSystem

                fs, path = LocalFileSystem(), output
                os.makedirs(os.path.dirname(output), exist_ok=True)
                with contextlib.suppress(OSError):  # (no file there yet: the new file's own mode)
                    there = os.lstat(output)
                    # A link the output replaces is not written over: the file it named (/dev/null, a
                    # program) does not give the output its mode.
                    if not stat.S_ISLNK(there.st_mode):
                        os.chmod(self.staged, stat.S_IMODE(there.st_mode))
                shared = other_names(output)  # (an --overwrite of a file with other names: they keep it)
                # A run stopped by Ctrl-C first moves its staging folder away, so a task still running
                # then finds no file to rename here and publishes nothing the manifest does not record.
                os.replace(self.staged, output)
                if shared:
                    warnings.warn(kept_old_content(output, shared), stacklevel=2)
        except OSError as exc:
            raise CliError(f"cannot write {output!r}: {exc.strerror or exc}") from None
        try:
            stamp = output_stamp(fs.info(path))
        except (OSError, ValueError):
            stamp = None
        return size, stamp

    def clean(self) -> None:
        shutil.rmtree(self._folder, ignore_errors=True)
        if self._scratch is not None:
            shutil.rmtree(self._scratch, ignore_errors=True)


def _shown(paths: _Paths | None, message: str) -> str:
    """``message`` naming the task's own paths instead of the staging and scratch copies."""
    if paths is None:
        return message
    return message.replace(paths.staged, paths.task.output).replace(paths.source, paths.task.input)


def warm_up(settings: dict, formats: list, folder: str | None = None) -> dict:
    """Compile (or load from Warp's cache) every kernel a job needs, on this host, before the fan-out.

    Runs :func:`displace_file` with the job's ``settings`` on a tiny mesh for
    each ``(input extension, output extension)`` in ``formats``, then loads
    every perlin_warp kernel module. Several processes compiling into one cold
    kernel cache at once have crashed NVRTC (an old Warp), so the driver runs
    this on one worker per host and waits for it. ``folder``: where its
    temporary files go (the run's staging folder, which the driver removes
    even when a signal kills this worker; None: the system's temporary folder).

    Returns the host's ``{"host", "warp", "perlin_warp", "device"}``, or, when
    the job's options fail here (a device this host lacks, values no file could
    satisfy), ``{"error": message, "usage": True for a UsageError}``: returned,
    not raised, so that Dask logs no traceback for what is the user's one-line error.
    """
    from .cli.errors import UsageError

    try:
        return _warm_up(settings, formats, folder)
    except CliError as exc:
        return {"error": str(exc), "usage": isinstance(exc, UsageError)}


def _warm_up(settings: dict, formats: list, folder: str | None) -> dict:
    from ._launch import cancel_prefetch, resolve_device
    from .cli.displace_cmd import displace_file
    from .cli.options import Settings
    from .cli.progress import Progress

    warp_version = init_worker()
    import warp as wp

    # The tiny mesh has no attribute of the job's mask name, but vertex colours: a colour channel as the
    # mask builds the same masked kernels. Formats the tiny mesh keeps no colours in (OFF) warm up
    # unmasked: a masked job fails on such a file by itself, with its own message (STL, which holds no
    # per-vertex data at all, the plan refuses with a mask).
    masked = dict(settings, mask="red") if settings.get("mask") else dict(settings)
    unmasked = dict(settings, mask=None)
    parent = folder if folder is not None and os.path.isdir(folder) else None
    with tempfile.TemporaryDirectory(prefix="perlin-warp-warm-up-", dir=parent) as scratch:
        for i, (in_ext, out_ext) in enumerate(formats):
            warm = masked if in_ext.lower() in _COLOURED_FORMATS else unmasked
            source = _tiny_mesh(os.path.join(scratch, f"in{i}{in_ext}"), coloured=bool(warm.get("mask")))
            made = os.path.join(scratch, f"out{i}{out_ext}")
            try:
                displace_file(source, made, Settings(warm), progress=Progress(quiet=True, stream=io.StringIO()))
            except CliError as exc:  # (a full disk: named as the user knows it, not as the staging's inner path)
                where = os.path.dirname(os.path.dirname(parent)) if parent is not None else tempfile.gettempdir()
                raise type(exc)(str(exc).replace(repr(made), f"a warm-up file in {where!r}")) from None
    device = resolve_device(settings.get("device"))
    cancel_prefetch(wait_running=True)  # no module built twice at once: the CLI's loads ahead end first
    wp.load_module("perlin_warp", device=device, recursive=True)
    return {"host": socket.gethostname(), "warp": warp_version, "perlin_warp": _version(), "device": str(device)}


# Input formats whose vertex colours the warm-up's tiny mesh keeps (written by us or by trimesh).
_COLOURED_FORMATS = (".obj", ".ply", ".glb")


def _tiny_mesh(path: str, coloured: bool = False) -> str:
    """A 162-vertex icosphere at ``path`` (OBJ with ``vt``, so the textured path runs too).

    ``coloured``: with vertex colours (OBJ ``v x y z r g b``), for a job with a mask.
    """
    import numpy as np
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=2)
    colours = np.clip(np.asarray(sphere.vertices) * 0.5 + 0.5, 0.0, 1.0)
    if path.endswith(".obj"):
        v, f = np.asarray(sphere.vertices), np.asarray(sphere.faces) + 1
        uv = np.stack([np.arctan2(v[:, 1], v[:, 0]) / (2 * np.pi) + 0.5, np.arccos(np.clip(v[:, 2], -1, 1)) / np.pi], 1)
        with open(path, "w") as out:
            if coloured:
                out.writelines(f"v {a:.9g} {b:.9g} {c:.9g} {r:.4g} {g:.4g} {b_:.4g}\n"
                               for (a, b, c), (r, g, b_) in zip(v, colours))
            else:
                out.writelines(f"v {a:.9g} {b:.9g} {c:.9g}\n" for a, b, c in v)
            out.writelines(f"vt {a:.9g} {b:.9g}\n" for a, b in uv)
            out.writelines(f"f {a}/{a} {b}/{b} {c}/{c}\n" for a, b, c in f)
    else:
        if coloured:
            sphere.visual.vertex_colors = np.round(colours * 255).astype(np.uint8)
        sphere.export(path)
    return path


def _version() -> str:
    from . import __version__

    return __version__
