"""Where a file that is written by replacing it lands: through symbolic links, at the file they name."""

from __future__ import annotations

import os


def replaced_file(path) -> str:
    """The file a write to ``path`` replaces: the one a symbolic link names (followed to its end), else ``path``.

    Outputs are written to a temporary file beside their target and renamed
    over it (so a failed write leaves the old file whole). Renamed over a
    link, they would replace the link itself and leave the file it names as
    it was, where ``open(path, "w")`` (and ``cp``) write into that file: the
    rename goes to the named file instead, and the temporary file beside it
    (a rename cannot cross file systems). A link to nothing names the file
    to create; a path that is no link is returned as given.
    """
    path = os.fspath(path)
    return os.path.realpath(path) if os.path.islink(path) else path
