"""Whether an ASCII PLY's last row is whole: a file cut short inside it is refused, not read as a shorter row.

trimesh's ASCII reader takes a list property's items from what its row holds:
a file cut inside its last face row (``3 32 24`` of ``3 32 24 28``) read as a
face of 2 corners, and the command wrote it out and exited 0 (the row counts
agreed with the header). Binary PLYs say where they end short already. Only the
last row is looked at: that is where a partial copy ends, and reading it costs
one small read, however large the file.
"""

from __future__ import annotations

from .ply_header import HEADER_BYTES

# How much of the file's end is read for its last row (a longer row is not checked).
_TAIL_BYTES = 1 << 16


def cut_short_row(path: str) -> str | None:
    """The name of the element whose last row ``path`` (an ASCII PLY) ends inside, or None when it ends whole.

    The row is walked along the element's properties as the header declares
    them (a list: its count, then that many items); a row with fewer numbers
    than that is cut short. None also for a binary PLY, a header that cannot
    be read, and a last row longer than 64 KiB.
    """
    try:
        with open(path, "rb") as f:
            head = f.read(HEADER_BYTES)
            end = head.find(b"end_header")
            if end < 0:
                return None
            elements = _elements(head[:end])
            if elements is None:
                return None
            size = f.seek(0, 2)
            f.seek(max(end, size - _TAIL_BYTES))
            tail = f.read()
    except OSError:
        return None
    rows = [line.split() for line in tail.splitlines()]
    rows = [words for words in rows if words]
    last = next(((name, properties) for name, count, properties in reversed(elements) if count > 0), None)
    if last is None or not rows or len(tail) >= _TAIL_BYTES and len(rows) < 2:
        return None
    name, properties = last
    words, at = rows[-1], 0
    for is_list in properties:
        if at >= len(words):
            return name
        if is_list:
            try:
                count = int(words[at])
            except ValueError:
                return None  # (not a count: the reader's own errors say so)
            at += 1 + max(count, 0)
        else:
            at += 1
    return name if at > len(words) else None


def _elements(header: bytes) -> list | None:
    """``[(name, count, [is_list, ...]), ...]`` of an ASCII PLY's header; None for another format or a bad one."""
    elements, ascii_ = [], False
    for line in header.splitlines():
        words = line.split()
        if words[:2] == [b"format", b"ascii"]:
            ascii_ = True
        elif words[:1] == [b"element"] and len(words) >= 3:
            try:
                elements.append((words[1].decode("ascii", "replace"), int(words[2]), []))
            except ValueError:
                return None
        elif words[:1] == [b"property"] and elements:
            elements[-1][2].append(words[1:2] == [b"list"])
    return elements if ascii_ else None
