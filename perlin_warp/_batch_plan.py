"""The driver's plan of a batch: which files go in, where each output goes, its seed, what is done already.

Nothing here imports Dask: planning is plain Python, so it is tested
without a cluster and the engine (:mod:`perlin_warp.batching`) only runs what
the plan says.

Rules (stated in ``perlin-warp batch --help`` and the README):

* **Inputs.** A folder is searched recursively for the supported formats
  (hidden files and folders, and the output folder, are left out); a glob
  pattern (``*``, ``?``, ``[``; ``**`` crosses folders) matches files or
  folders; anything else is one file. Paths may be fsspec URLs
  (``file://``, ``s3://``, ...); ``file://`` URLs become local paths.
* **Relative path** of an input (the key of its seed and of its place in the
  output tree): relative to the folder given, or to the fixed part of the glob
  before its first wildcard; plain files are relative to the deepest folder
  that holds them all.
* **Output name**: ``OUT_DIR/RELATIVE``, with the extension of ``--format``
  when given; with K > 1 variants, ``STEM_vNNN.EXT`` for variant 0 .. K-1
  (three digits, more when K > 1000).
* **Seed** of (input, variant): the first 4 bytes, little-endian, of BLAKE2b
  (4-byte digest) of the UTF-8 text ``"BASE:VARIANT:RELATIVE"``, ``BASE``
  being ``--seed`` (0 when not given): :func:`derive_seed`.
* **Done before** (resume): the output's last manifest record is ``ok`` or
  ``skipped`` for the same input path, input size and modification time, the
  same settings (seed included), and the output exists as it was made: the
  size and the modification time recorded, so that a file written over it
  since (by a task of an interrupted run that finished late, say) is made
  again even at the same size.
"""

from __future__ import annotations

import datetime
import hashlib
import json
import os
import posixpath
import uuid
from dataclasses import dataclass

from ._batch_manifest import read_manifest
from .cli.errors import CliError, UsageError
from .cli.files import FORMATS
from .cli.options import Settings, check_options
from .file_targets import unwritable_reason

# Names of a run's private folder under the output folder (see Task.staging).
STAGING_DIR = ".perlin-warp-staging"
MANIFEST_NAME = "manifest.jsonl"
# One task per input and variant is planned in memory: past this, a typo (1e11) would exhaust it.
MAX_VARIANTS = 100_000
_WILDCARDS = "*?["


@dataclass(frozen=True)
class Input:
    """One mesh file found: where it is, its path relative to its root, and its size and modification stamp."""

    path: str  # absolute local path, or a URL for other filesystems
    relative: str  # posix path relative to the folder or glob root it came from
    size: int
    modified: str  # modification time (local) or the filesystem's version stamp, as text


@dataclass(frozen=True)
class Task:
    """One output to make: a pure function of (input file, settings, seed), run by :func:`._batch_task.run_task`."""

    input: str
    output: str
    relative: str  # the input's relative path: the seed's key
    variant: int
    seed: int
    settings: dict  # perlin_warp.cli.options.Settings.values, with "seed" set to ``seed``
    input_size: int
    input_modified: str
    # A folder of this run inside the output folder: the task writes there and renames into place,
    # so whatever a killed worker leaves behind is inside it. None for outputs on remote filesystems.
    staging: str | None
    # Subdivide past displace's output size check (``--force``); the bytes do not depend on it.
    force: bool = False


@dataclass
class Job:
    """A planned batch: the tasks to run, the records of outputs done before, and where things go."""

    tasks: list
    skipped: list  # manifest records (status "skipped") of outputs complete from an earlier run
    out_dir: str
    manifest: str
    staging: str | None  # this run's staging folder (removed at the end), None for a remote output folder
    variants: int = 1
    # Folders the plan made (the local output folder, the manifest's inside it), innermost first: a job
    # refused at its start removes them again (those still empty).
    created_folders: tuple = ()


def derive_seed(base: int | None, relative: str, variant: int) -> int:
    """The seed of variant ``variant`` of the input at ``relative``: an integer in ``[0, 2**32)``.

    ``BLAKE2b(f"{base}:{variant}:{relative}", digest_size=4)`` read little-endian,
    with ``base = 0`` when None. Depends on nothing else (no absolute path, no
    worker, no order), so the same dataset gets the same seeds anywhere.
    """
    text = f"{0 if base is None else int(base)}:{int(variant)}:{relative}"
    return int.from_bytes(hashlib.blake2b(text.encode("utf-8"), digest_size=4).digest(), "little")


def output_relative(relative: str, variant: int, variants: int, fmt: str | None) -> str:
    """The output's path under the output folder: ``relative`` (new extension ``fmt``), ``STEM_vNNN.EXT`` if K > 1."""
    stem, ext = posixpath.splitext(relative)
    ext = fmt or ext
    if variants > 1:
        stem = f"{stem}_v{variant:0{max(3, len(str(variants - 1)))}d}"
    return stem + ext


def format_extension(fmt: str | None) -> str | None:
    """``--format`` as an extension (``ply``, ``.PLY`` -> ``.ply``); UsageError if unsupported."""
    if fmt is None:
        return None
    ext = "." + str(fmt).lower().lstrip(".")
    if ext not in FORMATS:
        raise UsageError(f"--format {fmt!r} is not a supported mesh format (supported: {' '.join(FORMATS)})")
    return ext


def normalized(settings: dict) -> dict:
    """``settings`` as JSON gives it back (tuples become lists): the form stored and compared in the manifest."""
    return json.loads(json.dumps(settings, sort_keys=True))


def find_inputs(arguments: list, out_dir: str) -> list:
    """The mesh files named by ``arguments`` (files, folders, glob patterns), each once, sorted by path.

    Raises CliError when an argument names nothing or no mesh file, and
    UsageError when two inputs have the same relative path (they would share
    outputs and seeds).
    """
    if not arguments:
        raise UsageError("no INPUT given: name mesh files, folders or glob patterns")
    out_fs, out_root = _filesystem(out_dir)
    in_output = _OutputFolder(out_fs, out_root)
    found, plain = [], []
    for argument in arguments:
        fs, path = _filesystem(argument)
        if not _has_wildcards(path) or fs.exists(path):
            if not fs.exists(path):
                raise CliError(f"input {argument!r} does not exist")
            if fs.isdir(path):
                if in_output.is_the_folder(fs, path):
                    raise UsageError(f"--out-dir {out_dir!r} is the input folder {argument!r}: its outputs would be "
                                     "found as inputs by the next run; choose another --out-dir")
                matches = _search(fs, path, path, in_output)
                if not matches:
                    raise CliError(f"no mesh files ({' '.join(FORMATS)}) in folder {argument!r}"
                                   + _linked_folders_said(fs, path))
                found += matches
            else:
                plain.append((fs, path, fs.info(path)))
            continue
        root = _glob_root(path)
        matches = []
        for match in sorted(fs.glob(path)):
            if in_output.leaves_out(fs, match, root):
                continue
            if fs.isdir(match):
                matches += _search(fs, match, root, in_output)
            elif _is_mesh(match) and not _hidden(_relative(match, root)):
                info = _file_info(fs, match)
                if info is not None:  # (a link to nothing names no file)
                    matches.append(_input(fs, match, root, info))
        if not matches:
            raise CliError(f"no mesh files ({' '.join(FORMATS)}) match {argument!r}")
        found += matches
    found += _plain_files(plain)
    unique, named = {}, set()
    for item in found:
        if item.path in named:  # (named twice, in a folder searched and on its own: once, as the folder's)
            continue
        named.add(item.path)
        other = unique.setdefault(item.relative, item)
        if other.path != item.path:
            raise UsageError(f"{other.path!r} and {item.path!r} have the same relative path {item.relative!r}: "
                             f"their outputs would collide (give their folders separately or rename one)")
    return sorted(unique.values(), key=lambda item: item.relative)


def plan_job(inputs: list, out_dir: str, settings: dict, *, variants: int = 1, fmt: str | None = None,
             manifest: str | None = None, overwrite: bool = False, force: bool = False) -> Job:
    """Find the inputs, name the outputs, derive the seeds, and split what is to do from what is done.

    ``settings`` are :class:`perlin_warp.cli.options.Settings` values (their
    ``seed`` is the base seed); ``force`` lets every task subdivide past
    ``displace``'s output size check. Creates ``out_dir``. Raises UsageError /
    CliError with one sentence naming the problem.
    """
    if isinstance(variants, bool) or not isinstance(variants, int) or not 1 <= variants <= MAX_VARIANTS:
        raise UsageError(f"--variants must be an integer in [1, {MAX_VARIANTS:,}], got {variants!r}")
    check_options(Settings(dict(settings)))  # bad options fail before any cluster starts, as in displace
    ext = format_extension(fmt)
    if not str(out_dir).strip():  # (an unset variable in a script: the current folder would take the outputs)
        raise UsageError("--out-dir is empty: name the output folder")
    fs, root = _filesystem(out_dir)
    local = _is_local(fs)
    out_base = root if local else fs.unstrip_protocol(root)
    if local and os.path.exists(root) and not os.path.isdir(root):
        raise UsageError(f"--out-dir {out_dir!r} is a file, not a folder")
    manifest_path = _manifest_path(manifest, out_base, local)
    found = find_inputs(list(inputs), out_dir)
    for item in found:
        try:
            item.path.encode("utf-8")
        except UnicodeEncodeError:  # (Dask's messages carry text as UTF-8)
            shown = os.fsencode(item.path) if local else item.path
            raise UsageError(f"input {shown!r} has a name that is not UTF-8: rename it (or leave it out)") from None
    _check_mask_formats(found, settings.get("mask"))
    staging = posixpath.join(root, STAGING_DIR, uuid.uuid4().hex) if local else None
    previous = {} if overwrite else read_manifest(manifest_path)
    existing = _existing(fs, root) if previous else {}
    inputs_at = {item.path for item in found}
    input_files = _FileIds(inputs_at) if local else None
    tasks, skipped, made_from = [], [], {}
    for item in found:
        for variant in range(variants):
            output = posixpath.join(out_base, output_relative(item.relative, variant, variants, ext))
            other = made_from.setdefault(output, item.path)
            if other != item.path:
                raise UsageError(f"{other!r} and {item.path!r} would both be written to {output!r}: "
                                 f"rename one, or keep their formats (no --format)")
            if output in inputs_at or (local and input_files.holds(output)):
                raise UsageError(f"output {output!r} would overwrite an input: choose another --out-dir")
            seed = derive_seed(settings.get("seed"), item.relative, variant)
            task = Task(item.path, output, item.relative, variant, seed, dict(settings, seed=seed),
                        item.size, item.modified, staging, bool(force))
            record = previous.get(output)
            if record is not None and _done(record, task, existing.get(_strip(fs, output))):
                skipped.append(dict(record, status="skipped", error=None, seconds=0.0))
            else:
                tasks.append(task)
    if local and _names_file(manifest_path, inputs_at, input_files):
        raise UsageError(f"--manifest {manifest_path!r} is one of the inputs: name another file")
    if local and _names_file(manifest_path, set(made_from)):
        raise UsageError(f"--manifest {manifest_path!r} is one of the outputs: name another file")
    manifest_folder = os.path.dirname(os.path.abspath(manifest_path))
    created = [] if not local else [f for f in _missing_folders(manifest_folder) if f == os.path.abspath(root)
                                    or f.startswith(os.path.abspath(root).rstrip("/") + "/")]
    if local and not os.path.exists(root):
        created = sorted(set(created) | set(_missing_folders(os.path.abspath(root))), key=len, reverse=True)
    try:  # only once the plan holds: a refused command creates nothing
        fs.makedirs(root, exist_ok=True)
        os.makedirs(manifest_folder, exist_ok=True)
    except OSError as exc:
        raise CliError(f"cannot create the output folder {out_dir!r}: {exc.strerror or exc}") from None
    if local and not os.access(root, os.W_OK):
        raise CliError(f"cannot write to the output folder {out_dir!r}: {unwritable_reason(root)}")
    return Job(tasks, skipped, out_base, manifest_path, staging, variants, tuple(created))


def _missing_folders(folder: str) -> list:
    """``folder`` and those of its parents that do not exist yet, innermost first."""
    missing = []
    while folder and not os.path.exists(folder):
        missing.append(folder)
        parent = os.path.dirname(folder)
        if parent == folder:
            break
        folder = parent
    return missing


def _check_mask_formats(found: list, mask: str | None) -> None:
    """UsageError when ``--mask`` is given and some inputs are STL files, which hold no per-vertex data.

    Said once before the cluster starts, rather than as one failed output per STL file.
    """
    if mask is None:
        return
    stl = [item.path for item in found if posixpath.splitext(item.path)[1].lower() == ".stl"]
    if stl:
        more = f" (and {len(stl) - 1} more)" if len(stl) > 1 else ""
        raise UsageError(f"--mask {mask!r} reads per-vertex data, which STL files cannot hold: {stl[0]!r}{more}; "
                         "leave the STL files out, or run them without --mask")


def _names_file(path: str, paths: set, files: "_FileIds | None" = None) -> bool:
    """Whether local ``path`` is one of ``paths`` (after normalising) or, by inode, one of ``files``."""
    absolute = os.path.abspath(path)
    if any(os.path.abspath(p) == absolute for p in paths):
        return True
    return files is not None and files.holds(path)


def _done(record: dict, task: Task, output: dict | None) -> bool:
    """Whether ``record`` says ``task``'s output was made and the file ``output`` (fsspec info, None if absent) is it."""
    stamp = record.get("output_stamp")  # (None in records of older versions and where the stamp was unknown)
    return (
        record.get("status") in ("ok", "skipped")
        and record.get("input") == task.input
        and record.get("input_size") == task.input_size
        and record.get("input_modified") == task.input_modified
        and record.get("settings") == normalized(task.settings)
        and output is not None
        and record.get("output_size") == int(output.get("size") or 0)
        and (stamp is None or stamp in (output_stamp(output), _stamp(output, raw=True)))
    )


def _manifest_path(manifest: str | None, out_base: str, local: bool) -> str:
    if manifest is None:
        if not local:
            raise UsageError(f"the output folder {out_base!r} is not local: give --manifest a local file")
        return posixpath.join(out_base, MANIFEST_NAME)
    fs, path = _filesystem(manifest)
    if not _is_local(fs):
        raise UsageError(f"--manifest must be a local file (the driver appends to it line by line), got {manifest!r}")
    if os.path.isdir(path):
        raise UsageError(f"--manifest {manifest!r} is a folder: name a file")
    if os.path.exists(path) and not os.path.isfile(path):
        # (/dev/stdout is read back as the command's own pipe, and waits for ever; /dev/null cannot be synced)
        raise UsageError(f"--manifest {manifest!r} is not a regular file (a device or a pipe): it is read back and "
                         "appended to, name a file")
    folder = os.path.abspath(os.path.dirname(path))
    made_with_the_output = local and (folder + "/").startswith(os.path.abspath(out_base).rstrip("/") + "/")
    if not os.path.isdir(folder) and not made_with_the_output:  # (a folder inside --out-dir is made with it)
        raise CliError(f"the folder of --manifest {manifest!r} does not exist")
    return path


def _filesystem(url: str):
    import fsspec.core

    if "::" in str(url):
        if "://" not in str(url):  # a local name (a new output folder too), not fsspec's chain of file systems
            from fsspec.implementations.local import LocalFileSystem

            return LocalFileSystem(), os.path.abspath(url)
        # (A task's URL would lose the chain's outer file systems: zip://*::data.zip listed the archive's
        # files, then every task read zip://NAME, a file of no archive.)
        raise UsageError(f"{url!r} is a chain of file systems (fsspec's '::'), which batch does not read or write: "
                         "name files on one file system (extract an archive first)")
    try:
        fs, path = fsspec.core.url_to_fs(str(url))
    except (ImportError, ValueError) as exc:
        raise UsageError(f"cannot open {url!r}: {exc}") from None
    if _is_local(fs):
        # One spelling per file: out//x, out/./x and x/../x named the outputs and inputs otherwise, so a rerun
        # spelled so redid everything (and recorded the files under a second name).
        path = os.path.normpath(path)
    return fs, path


def _is_local(fs) -> bool:
    from fsspec.implementations.local import LocalFileSystem

    return isinstance(fs, LocalFileSystem)


def _strip(fs, path: str) -> str:
    return path if _is_local(fs) else fs._strip_protocol(path)


def _has_wildcards(path: str) -> bool:
    return any(c in path for c in _WILDCARDS)


def _glob_root(pattern: str) -> str:
    """The folder part of ``pattern`` before its first wildcard: ``a/b/*/c*.obj`` -> ``a/b``."""
    parts = pattern.split("/")
    fixed = []
    for part in parts[:-1]:
        if _has_wildcards(part):
            break
        fixed.append(part)
    return "/".join(fixed) or "/"


def _is_mesh(path: str) -> bool:
    return posixpath.splitext(path)[1].lower() in FORMATS


def _hidden(relative: str) -> bool:
    return any(part.startswith(".") for part in relative.split("/"))


def _relative(path: str, root: str) -> str:
    return posixpath.relpath(path, root) if root not in ("", "/") else path.lstrip("/")


def _input(fs, path: str, root: str, info: dict) -> Input:
    shown = path if _is_local(fs) else fs.unstrip_protocol(path)
    return Input(shown, _relative(path, root), int(info.get("size") or 0), _stamp(info))


def _stamp(info: dict, raw: bool = False) -> str:
    """The modification stamp of a file's fsspec info: local mtime, or the object store's version fields.

    A time given as a datetime is written as its POSIX timestamp: fsspec's
    memory file system gives ``info()`` a datetime and ``find()`` the float
    of the same time, so a recorded stamp never matched the listing (every
    rerun made everything again). ``raw``: the field as it is (how records
    of earlier versions wrote it).
    """
    for key in ("mtime", "LastModified", "last_modified", "updated", "ETag", "etag", "md5Hash", "created"):
        value = info.get(key)
        if value is not None:
            return str(value.timestamp()) if isinstance(value, datetime.datetime) and not raw else str(value)
    return ""


def output_stamp(info: dict) -> str:
    """The output file as made, from its fsspec info: its modification stamp (as for inputs).

    A rename keeps it, and so does a restore that keeps times (``cp -a``,
    rsync); a file written over it later (a late task of an interrupted run)
    changes it, whatever its size. Not the inode: Windows' directory listings
    report none, and a restored folder has new ones. (On a filesystem with
    2-second times, FAT, a file written over within the same 2 s passes.)
    """
    return _stamp(info)


def _search(fs, folder: str, root: str, in_output: "_OutputFolder") -> list:
    """Mesh files under ``folder`` (recursively), relative to ``root``; hidden ones and the output folder left out.

    Links to files count as the files (as a glob's matches do); links to nothing are left out.
    """
    matches = []
    for path, info in sorted(fs.find(folder, detail=True).items()):
        if not _is_mesh(path) or _hidden(_relative(path, folder)):
            continue
        if in_output.leaves_out(fs, path, folder):
            continue
        if info.get("type", "file") != "file":
            info = _file_info(fs, path) if info.get("islink") else None  # (fsspec says "other" for a link)
        if info is not None:
            matches.append(_input(fs, path, root, info))
    return matches


def _linked_folders_said(fs, folder: str) -> str:
    """For a folder search that found nothing: the words saying it holds links to folders, which are not followed."""
    if not _is_local(fs):
        return ""
    for top, dirs, files in os.walk(folder):
        if any(os.path.islink(os.path.join(top, d)) for d in dirs):  # (os.walk lists them, and does not enter)
            return " (links to folders are not followed: name the folder a link points to itself)"
    return ""


def _file_info(fs, path: str) -> dict | None:
    """fsspec info of the file at ``path``, following links; None for a link to nothing or to a folder."""
    if _is_local(fs):
        if not os.path.isfile(path):
            return None
        st = os.stat(path)
        return {"name": path, "size": st.st_size, "type": "file", "mtime": st.st_mtime, "ino": st.st_ino}
    try:
        info = fs.info(path)
    except FileNotFoundError:
        return None
    return info if info.get("type", "file") == "file" else None


class _OutputFolder:
    """Which found paths lie in the output folder (left out of folder searches and globs, so reruns find only inputs).

    Local paths are compared with links resolved: an output folder reached
    through a link into the input folder is still the output folder. Folders
    are resolved once each (a tree of 50k files costs a resolution per folder,
    not per file); a file that is itself a link counts where it is.
    """

    def __init__(self, out_fs, out_root: str):
        self._fs = out_fs
        self._local = _is_local(out_fs)
        self._real = {}  # local folder -> its real path
        self._root = self._folder(out_root)

    def _folder(self, path: str) -> str:
        if not self._local:
            return path.rstrip("/")
        path = os.path.abspath(path)
        real = self._real.get(path)
        if real is None:
            real = self._real[path] = os.path.realpath(path)
        return real

    def _file(self, path: str) -> str:
        if not self._local:
            return path.rstrip("/")
        folder, name = os.path.split(os.path.abspath(path))
        return os.path.join(self._folder(folder), name)

    def _inside(self, resolved: str) -> bool:
        return resolved == self._root or resolved.startswith(self._root.rstrip("/") + "/")

    def is_the_folder(self, fs, path: str) -> bool:
        return type(fs) is type(self._fs) and self._folder(path) == self._root

    def leaves_out(self, fs, path: str, searched: str) -> bool:
        """Whether ``path``, found searching ``searched``, is in the output folder (and ``searched`` is not)."""
        if type(fs) is not type(self._fs):
            return False
        resolved = self._folder(path) if self._local and os.path.isdir(path) else self._file(path)
        return self._inside(resolved) and not self._inside(self._folder(searched))


def _plain_files(plain: list) -> list:
    """Files named one by one: relative to the deepest folder holding them all (per filesystem)."""
    by_fs = {}
    for fs, path, info in plain:
        by_fs.setdefault(type(fs).__name__ + ":" + str(getattr(fs, "protocol", "")), []).append((fs, path, info))
    result = []
    for group in by_fs.values():
        root = posixpath.commonpath([posixpath.dirname(path) for _, path, _ in group])
        for fs, path, info in group:
            if not _is_mesh(path):
                shown = path if _is_local(fs) else fs.unstrip_protocol(path)
                raise UsageError(f"unknown mesh format {posixpath.splitext(path)[1] or '(none)'} for {shown!r} "
                                 f"(supported: {' '.join(FORMATS)})")
            result.append(_input(fs, path, root, info))
    return result


def _existing(fs, root: str) -> dict:
    """fsspec infos of the files already under the output folder (one listing, not one request per output)."""
    try:
        return fs.find(root, detail=True)
    except (FileNotFoundError, OSError):
        return {}


class _FileIds:
    """Is an existing local path one of the inputs (a link to it, say)? Inputs are stat-ed once, on first need."""

    def __init__(self, paths):
        self._paths = [p for p in paths if "://" not in p]
        self._ids = None

    def holds(self, path: str) -> bool:
        try:
            st = os.stat(path)
        except OSError:
            return False
        if self._ids is None:
            self._ids = {(s.st_dev, s.st_ino) for s in map(os.stat, self._paths)}
        return (st.st_dev, st.st_ino) in self._ids
