"""Where a file that is written by replacing it lands: through symbolic links, at the file they name."""

from __future__ import annotations

import errno
import os
import stat

# As the kernel's own limit on the links one path may pass through (Linux: 40).
MAX_LINKS = 40
# Extensions that name the same format (what a link and the file it names may differ by).
_SAME_FORMAT = {".jpeg": ".jpg"}


class NotAFileError(ValueError):
    """The target exists and is not a regular file (renaming over it would replace the node itself)."""


class OtherFormatError(ValueError):
    """A link names a file of another extension than its own."""


def replaced_file(path) -> str:
    """The file a write to ``path`` replaces: the one a symbolic link names (followed to its end), else ``path``.

    Outputs are written to a temporary file beside their target and renamed
    over it (so a failed write leaves the old file whole). Renamed over a
    link, they would replace the link itself and leave the file it names as
    it was, where ``open(path, "w")`` (and ``cp``) write into that file: the
    rename goes to the named file instead, and the temporary file beside it
    (a rename cannot cross file systems). A link to nothing names the file
    to create; a path that is no link is returned as given.

    Raises OSError as ``open`` would: ``ELOOP`` for a loop of links (or more
    than :data:`MAX_LINKS`), ``EACCES`` for a link that Linux's
    ``fs.protected_symlinks`` would not follow (one in a world-writable
    sticky folder such as ``/tmp``, owned neither by this user nor by the
    folder's owner: planted there, it could aim a write at this user's files).
    """
    path = os.fspath(path)
    current, passed = path, 0
    while os.path.islink(current):
        passed += 1
        if passed > MAX_LINKS:
            raise OSError(errno.ELOOP, os.strerror(errno.ELOOP), path)
        _check_may_follow(current, path)
        current = os.path.join(os.path.dirname(current), os.readlink(current))  # (relative: to the link's folder)
    return current


def checked_target(path, what: str = "output") -> str:
    """:func:`replaced_file` of ``path``, refused (ValueError, naming both) where writing there is not writing a file.

    A target that exists and is not a regular file (a device, a pipe, a
    folder: renaming over it would replace the node itself), and a link to a
    file of another extension (``shot.png`` naming ``pic.jpg`` would get PNG
    bytes under a JPEG name) are refused: :class:`NotAFileError` and
    :class:`OtherFormatError`, both ValueErrors.
    """
    path = os.fspath(path)
    target = replaced_file(path)
    named = f"{what} {path!r}" if target == path else f"{what} {path!r} (a link to {target!r})"
    if os.path.exists(target) and not os.path.isfile(target):
        raise NotAFileError(f"{named} is not a regular file (a folder, device, pipe or socket); name a file")
    if target != path and _format(target) != _format(path):
        raise OtherFormatError(f"{named} names a file of another format; name the file itself")
    return target


def same_file(a, b) -> bool:
    """Whether writing ``a`` and writing ``b`` would replace the same file (through links, existing or not)."""
    a, b = replaced_file(a), replaced_file(b)
    if os.path.exists(a) and os.path.exists(b):
        return os.path.samefile(a, b)
    return os.path.realpath(a) == os.path.realpath(b)


def other_names(path) -> int:
    """How many other hard links name the file a write to ``path`` replaces (0 when it does not exist).

    The write renames a new file over that name: the other names keep the
    old content (as ``sed -i`` and most editors do), where ``cp`` would
    write into the file every name shares.
    """
    try:
        return max(0, os.stat(replaced_file(path)).st_nlink - 1)
    except OSError:
        return 0


def kept_old_content(path, shared: int) -> str:
    """What to say once a write replaced ``path``'s file, which had ``shared`` (>= 1) other hard links."""
    return (f"{path!r} had {shared} other hard link{'s' if shared > 1 else ''}: it was replaced by a new file, and "
            f"{'they keep' if shared > 1 else 'that one keeps'} the old content")


def _format(path: str) -> str:
    ext = os.path.splitext(path)[1].lower()
    return _SAME_FORMAT.get(ext, ext)


def _check_may_follow(link: str, path: str) -> None:
    """EACCES where ``fs.protected_symlinks`` would refuse to follow ``link`` (see :func:`replaced_file`)."""
    try:
        folder = os.stat(os.path.dirname(os.path.abspath(link)))
        owner = os.lstat(link).st_uid
    except OSError:
        return  # (the write that follows fails with the reason)
    sticky_and_open = folder.st_mode & stat.S_ISVTX and folder.st_mode & stat.S_IWOTH
    if sticky_and_open and owner not in (getattr(os, "geteuid", lambda: owner)(), folder.st_uid):
        raise OSError(errno.EACCES, "a symbolic link in a world-writable sticky folder, owned by another user "
                      "(not followed)", path)


def unwritable_reason(folder: str) -> str:
    """Why a folder ``os.access(folder, os.W_OK)`` refused cannot be written: a read-only file system, or permissions."""
    try:
        if os.statvfs(folder).f_flag & os.ST_RDONLY:
            return "it is on a read-only file system"
    except (OSError, AttributeError):  # (no statvfs on Windows)
        pass
    return "permission denied"
