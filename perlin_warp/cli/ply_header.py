"""A PLY input's own header lines (``comment``, ``obj_info``), kept in a PLY output.

trimesh's PLY reader keeps none of them (it looks for ``comment TextureFile``
alone), so a PLY output lost its input's notes (the scanner, the units, the
author, what made it). They are read here from the file's header, as
written, and written back in their order, before the command's own
``comment`` line. (All at the top: a comment between two elements' lines
moves up with the others.) A ``TextureFile`` name relative to the input's
folder is made relative to the output's, as an OBJ's ``mtllib`` is.
"""

from __future__ import annotations

import io
import os

# The most header read looking for end_header (a header is rarely more than a few hundred bytes).
HEADER_BYTES = 1 << 20
_KEPT = (b"comment", b"obj_info")


def header_lines(path: str) -> tuple[str, ...]:
    """The ``comment`` and ``obj_info`` lines of the PLY ``path``'s header, in order, without line endings.

    Bytes that are not UTF-8 are kept as they were (``surrogateescape``:
    :func:`perlin_warp.cli.mesh_formats.ply_bytes` writes them back so).
    Empty when the header cannot be read.
    """
    try:
        with open(path, "rb") as f:
            rows = header_rows(f.read(HEADER_BYTES))
    except OSError:
        return ()
    if rows is None:
        return ()  # (no end_header within the bytes read: nothing is kept rather than part)
    return tuple(line.decode("utf-8", "surrogateescape") for line, words in rows if words[:1] and words[0] in _KEPT)


def header_rows(head: bytes) -> list[tuple[bytes, list[bytes]]] | None:
    """The lines of a PLY's header after ``ply``, each with its words, up to ``end_header``; None without one.

    ``head``: the file's first bytes. ``end_header`` is a line's first word
    (as trimesh reads it), not those bytes anywhere: a comment may name
    ``end_header_notes.txt``. Lines without their ``\\r``.
    """
    rows = []
    for line in head.split(b"\n")[1:]:
        line = line.rstrip(b"\r")
        words = line.split()
        if words[:1] == [b"end_header"]:
            return rows
        rows.append((line, words))
    return None


def readable_header(head: bytes) -> bytes | None:
    """``head`` (a PLY's first bytes) with each byte of its header outside ASCII made ``?``; None when it is UTF-8.

    trimesh's header reader decodes every line as UTF-8: a comment in
    Latin-1 (``caf\\xe9``) failed the whole file. One byte for one, so the
    body starts where it did; the comments themselves are kept from the
    file as written (:func:`header_lines`).
    """
    end = head.find(b"end_header")
    if end < 0:
        return None
    try:
        head[:end].decode("utf-8")
        return None
    except UnicodeDecodeError:
        pass
    return head[:end].decode("ascii", "replace").replace("\ufffd", "?").encode("ascii") + head[end:]


def readable_ply(path: str):
    """A stream of the PLY ``path`` with :func:`readable_header` (the whole file in memory); None when not needed."""
    import io

    try:
        with open(path, "rb") as f:
            head = f.read(HEADER_BYTES)
            readable = readable_header(head)
            if readable is None:
                return None
            return io.BytesIO(readable + f.read())
    except OSError:
        return None


def _texture_file(line: str) -> str | None:
    """The file name a ``comment TextureFile NAME`` line gives; None for any other line."""
    words = line.split(None, 2)
    if len(words) == 3 and words[0] == "comment" and words[1].lower() == "texturefile":
        return words[2].strip()
    return None


def texture_files(lines: tuple[str, ...]) -> list[str]:
    """The file names ``comment TextureFile NAME`` lines give, in order."""
    return [name for name in map(_texture_file, lines) if name is not None]


def relinked(lines: tuple[str, ...], in_folder: str, out_folder: str) -> list[str]:
    """``lines`` with a ``comment TextureFile NAME`` naming the same file from ``out_folder`` as from ``in_folder``."""
    if os.path.realpath(in_folder) == os.path.realpath(out_folder):
        return list(lines)
    out = []
    for line in lines:
        name = _texture_file(line)
        if name is not None and not os.path.isabs(name):
            target = os.path.normpath(os.path.join(in_folder, name))
            try:
                name = os.path.relpath(target, out_folder)
            except ValueError:  # another drive (Windows): only an absolute path reaches it
                name = target
            words = line.split(None, 2)
            line = f"{words[0]} {words[1]} {name.replace(os.sep, '/')}"
        out.append(line)
    return out


def ascii_header(f) -> tuple[dict, bytes] | None:
    """``(elements, header)`` of the PLY open as ``f`` when it is ASCII: trimesh's record of its elements and the
    header's bytes; ``f`` is left at the first data byte. None for a binary PLY, or a header trimesh's parser
    cannot read (its reader's own error says what is wrong).
    """
    from trimesh.exchange.ply import _parse_header

    head = f.read(HEADER_BYTES)
    header = io.BytesIO(readable_header(head) or head)  # (a comment not in UTF-8 read too)
    try:
        elements, is_ascii, _ = _parse_header(header)
    except Exception:
        return None
    if not is_ascii:
        return None
    f.seek(header.tell())
    return elements, head[:header.tell()]
