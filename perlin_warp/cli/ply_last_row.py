"""Whether an ASCII PLY's last row is whole: a file cut short inside it is refused, not read as a shorter row.

trimesh's ASCII reader takes a list property's items from what its row holds:
a file cut inside its last face row (``3 32 24`` of ``3 32 24 28``) read as a
face of 2 corners, and the command wrote it out and exited 0 (the row counts
agreed with the header). Binary PLYs say where they end short already. Only the
last row is looked at: that is where a partial copy ends, and reading it costs
one small read, however large the file.
"""

from __future__ import annotations

from .ply_header import ascii_header

# How much of the file's end is read for its last row (a longer row is not checked).
_TAIL_BYTES = 1 << 16


def cut_short_row(path: str) -> str | None:
    """The name of the element whose last row ``path`` (an ASCII PLY) ends inside, or None when it ends whole.

    The row is walked along the element's properties as the header declares
    them (trimesh's header parser, as :mod:`perlin_warp.cli.ply_lists` reads
    it; a list: its count, then that many items); a row with fewer numbers
    than that is cut short. None also for a binary PLY, a header that cannot
    be read, and a last row longer than 64 KiB.
    """
    from .ply_lists import _LIST

    try:
        with open(path, "rb") as f:
            parsed = ascii_header(f)
            if parsed is None:
                return None
            elements, _ = parsed
            end = f.tell()
            size = f.seek(0, 2)
            f.seek(max(end, size - _TAIL_BYTES))
            tail = f.read()
    except OSError:
        return None
    rows = [line.split() for line in tail.splitlines()]
    rows = [words for words in rows if words]
    last = next(((name, e["properties"]) for name, e in reversed(elements.items()) if e.get("length")), None)
    if last is None or not rows or len(tail) >= _TAIL_BYTES and len(rows) < 2:
        return None
    name, properties = last
    words, at = rows[-1], 0
    for kind in properties.values():
        if at >= len(words):
            return name
        if _LIST.match(str(kind)):
            try:
                count = int(words[at])
            except ValueError:
                return None  # (not a count: the reader's own errors say so)
            at += 1 + max(count, 0)
        else:
            at += 1
    return name if at > len(words) else None
