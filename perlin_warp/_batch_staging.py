"""The staging folder of a batch run: where its tasks write before renaming outputs into place.

``OUT_DIR/.perlin-warp-staging/RUN/`` belongs to one run, which holds an
exclusive lock on ``RUN.lock`` beside it while it lives. At the end the run
removes its folder (whatever a stopped worker left half-written is in it).
A run killed outright (SIGKILL, power loss) cannot, so each run first removes
the folders of runs whose lock nobody holds any more; folders of runs still
going (another batch on the same output folder) are left alone.

A run that stops early (Ctrl-C) first moves its folder aside
(:meth:`StagingArea.withdraw`): a task still running on a worker then has no
file left to rename into place, so no output appears that the manifest does
not record.
"""

from __future__ import annotations

import os
import shutil

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: no sweeping of dead runs' folders
    fcntl = None

LOCK_SUFFIX = ".lock"


class StagingArea:
    """``with StagingArea(".../.perlin-warp-staging/RUN"):`` the run's folder, locked; dead runs' swept; gone after."""

    def __init__(self, folder: str):
        self.folder = folder
        self.root = os.path.dirname(folder)
        self._lock = None
        self._lock_path = folder + LOCK_SUFFIX
        self._now_at = folder  # where the folder is: moved aside by withdraw()

    def __enter__(self):
        os.makedirs(self.root, exist_ok=True)
        self._lock = _hold(self._lock_path)
        os.makedirs(self.folder, exist_ok=True)
        self._sweep()
        return self

    def withdraw(self) -> None:
        """Move the folder aside (one rename): the tasks' staged files can no longer be renamed into place."""
        aside = self.folder + ".stopped"
        try:
            os.rename(self.folder, aside)
            self._now_at = aside
        except OSError:
            pass  # (gone already): nothing left to publish from it either

    def __exit__(self, *exc):
        shutil.rmtree(self._now_at, ignore_errors=True)
        shutil.rmtree(self.folder, ignore_errors=True)  # (after withdraw(): made again by nothing of ours)
        if self._lock is not None:
            _release(self._lock_path, self._lock)
        try:
            os.rmdir(self.root)  # only when no other run is using it
        except OSError:
            pass

    def _sweep(self) -> None:
        if fcntl is None:
            return
        runs = {name.removesuffix(LOCK_SUFFIX) for name in os.listdir(self.root)}
        for run in sorted(runs - {os.path.basename(self.folder)}):
            path = os.path.join(self.root, run)
            lock = _hold(path + LOCK_SUFFIX, wait=False)
            if lock is None:
                continue  # a live run holds it
            shutil.rmtree(path, ignore_errors=True)
            _release(path + LOCK_SUFFIX, lock)


def _hold(path: str, wait: bool = True):
    """An open file descriptor holding an exclusive lock on ``path``; None if another process holds it."""
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    if fcntl is None:
        return fd
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
    except OSError:
        os.close(fd)
        return None
    return fd


def _release(path: str, fd: int) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass
    os.close(fd)
