"""What is wrong with a PLY header that trimesh's parser reads without a word, or with an error of its own code.

trimesh's header parser (``trimesh.exchange.ply._parse_header``) takes the
second line for the format whatever it says (a file without one was read as
binary, its first element's line lost), reads counts with ``int()`` (a
negative vertex count became "no faces"), keeps the last of two properties of
one name, and finds the faces by their list's name only after reading the
rows (a face list not called ``vertex_indices`` or ``vertex_index`` ended in
an ``UnboundLocalError``); a header without ``end_header`` or a vertex
without ``x``, ``y`` or ``z`` ended in an ``IndexError`` or ``KeyError``.
This walk over the header's words says each of
these in a sentence before any reader runs; it checks, it does not parse
(the readers keep trimesh's parser and its record of the file).
"""

from __future__ import annotations

from .ply_header import HEADER_BYTES, header_rows

_FORMATS = (b"ascii", b"binary_little_endian", b"binary_big_endian")
# The names trimesh (and Blender, MeshLab, Open3D) take a face's corners from.
FACE_LISTS = (b"vertex_indices", b"vertex_index")


def header_problem(path: str) -> str | None:
    """The first thing wrong with the PLY ``path``'s header, as a sentence; None when none is (or it cannot be read).

    A file that is not a PLY, or a header without ``end_header`` in a first
    :data:`HEADER_BYTES` that is not the whole file, is left to the readers.
    """
    try:
        with open(path, "rb") as f:
            head = f.read(HEADER_BYTES)
    except OSError:
        return None
    rows = header_rows(head) if head.startswith(b"ply") else None
    if rows is None:
        if head.startswith(b"ply\r") and b"\n" not in head:
            return ("its lines end in a carriage return alone (classic Mac OS line ends), which PLY readers do not "
                    "split: convert them to LF or CR LF line ends")
        if head.startswith(b"ply") and len(head) < HEADER_BYTES:  # (trimesh: an IndexError of its own code)
            return "its header has no end_header line"
        return None
    lines = [words for _, words in rows]
    blank = next((n for n, words in enumerate(lines) if not words), None)
    if blank is not None:  # (trimesh's parser fails on it with an IndexError)
        return f"its header's line {blank + 2} is empty"
    if not lines or lines[0][:1] != [b"format"] or len(lines[0]) != 3 or lines[0][1] not in _FORMATS:
        return ("its second line is not a format line ('format ascii 1.0', 'format binary_little_endian 1.0' or "
                "'format binary_big_endian 1.0')")
    elements: list[tuple[str, int, list]] = []  # (name, rows, [(property name, is a list), ...])
    for words in lines[1:]:
        if words[:1] == [b"element"]:
            if len(words) != 3:
                return f"its header's line {_text(b' '.join(words))!r} is not 'element NAME COUNT'"
            if not words[2].isdigit():
                return (f"its header declares {_text(words[2])} {rows_word(_text(words[1]))} "
                        "(a count is a whole number, 0 or more)")
            elements.append((_text(words[1]), int(words[2]), []))
        elif words[:1] == [b"property"]:
            if not elements:
                return f"its header declares the property {_text(words[-1])!r} before any element"
            name, _, properties = elements[-1]
            prop = _text(words[-1])
            if any(prop == p for p, _ in properties):
                return f"its element {name!r} declares the property {prop!r} twice"
            properties.append((prop, words[1:2] == [b"list"]))
    vertex = next((properties for name, _, properties in elements if name == "vertex"), None)
    missing = [axis for axis in ("x", "y", "z") if vertex is not None and axis not in (p for p, _ in vertex)]
    if missing:  # (trimesh: a KeyError naming the axis)
        return (f"its vertex element lacks the propert{'y' if len(missing) == 1 else 'ies'} "
                f"{', '.join(map(repr, missing))} (a position is x, y, z)")
    return _face_list_problem(elements, lines[0][1] == b"ascii")


def _face_list_problem(elements: list, ascii: bool) -> str | None:
    for name, rows, properties in elements:
        if name != "face" or rows == 0:
            continue
        if any(p.encode() in FACE_LISTS for p, _ in properties):
            return None
        if not ascii and len(properties) == 1:
            return None  # (trimesh reads a binary face element's one property as the corners, whatever its name)
        lists = [p for p, is_list in properties if is_list]
        named = f"its lists: {', '.join(map(repr, lists))}" if lists else "it has no list property"
        return f"its face element has no vertex_indices list, which holds the faces' corners ({named})"
    return None


def rows_word(name: str) -> str:
    """What rows of the PLY element ``name`` are called in a message: ``vertices``, ``faces``, ``'edge' rows``."""
    return {"vertex": "vertices", "face": "faces"}.get(name, f"'{name}' rows")


def _text(word: bytes) -> str:
    return word.decode("utf-8", "replace")
