"""Reading OFF files: plain ones by numpy's compiled text reader, the rest by trimesh with what it misses.

trimesh splits every line of an OFF in Python: 8.3 s of an 11.6 s command on
a 56 MB file of 655k vertices and 1.3M triangles (the CPU machine,
benchmarks/RESULTS.md). Most OFF files (ModelNet's, Princeton's, what tools
export) are plain: ``OFF``, the counts, one row of three numbers per vertex,
one row of ``k`` and ``k`` indices per face, the same ``k`` on every row.
Those are read here with ``numpy.loadtxt`` (C), block by block; anything
else (colours, rows of varying length, blank lines, a keyword other than
``OFF``, a file cut short) is left to trimesh's reader and the command's
checks, as before. What trimesh's reader misses is read here too: comments
after the counts (cut first), COFF vertex colours, face colours after a
row's indices, and the rows of polygons it splits.
"""

from __future__ import annotations

import io
import os
import re
from dataclasses import dataclass

import numpy as np

# The keyword and the counts, on one line or two: "OFF\n4 2 0\n", "OFF 4 2 0\n", ModelNet's "OFF4 2 0\n".
_HEADER = re.compile(rb"[ \t\r\n]*OFF[ \t]*\r?\n?[ \t]*(\d+)[ \t]+(\d+)[ \t]+(\d+)[ \t]*\r?\n")
# A line holding only blanks (rows are counted by line ends here).
_EMPTY_LINE = re.compile(rb"\n[ \t\r\v\f]*\n")


@dataclass
class PlainOff:
    """A plain OFF's rows: ``vertices`` (n, 3) float64, ``faces`` (m, k) int64 with ``k >= 3`` on every row."""

    vertices: np.ndarray
    faces: np.ndarray


def read_plain_off(data: bytes) -> PlainOff | None:
    """The rows of ``data`` (an OFF file's bytes, comments already cut) when it is plain, else None.

    Plain: the keyword ``OFF`` (alone, or with the counts on its line), then
    ``nv nf ne``, then exactly ``nv`` rows of 3 numbers and ``nf`` rows of
    ``k`` and ``k`` indices (``k >= 3``, one ``k`` for all), no blank lines
    between rows; anything may follow the face rows (trimesh reads no
    further either); every index names a vertex (else trimesh's reader
    says which does not).
    """
    header = _HEADER.match(data)
    if header is None:
        return None
    nv, nf = int(header[1]), int(header[2])
    if nv == 0 or nf == 0:
        return None
    body = data[header.end():]
    if _EMPTY_LINE.search(body) or body.startswith(b"\n"):
        return None
    ends = np.flatnonzero(np.frombuffer(body, dtype=np.uint8) == 10)
    if len(ends) < nv + nf - 1:
        return None  # (a file cut short: the command's checks say so)
    vertex_end = int(ends[nv - 1]) + 1
    face_end = int(ends[nv + nf - 1]) + 1 if len(ends) >= nv + nf else len(body)
    try:
        vertices = np.loadtxt(io.BytesIO(body[:vertex_end]), dtype=np.float64, ndmin=2)
        rows = np.loadtxt(io.BytesIO(body[vertex_end:face_end]), dtype=np.int64, ndmin=2)
    except ValueError:
        return None  # (rows of varying length, colours as floats, words that are not numbers)
    if vertices.shape != (nv, 3) or rows.shape[0] != nf or rows.shape[1] < 4:
        return None
    k = rows.shape[1] - 1
    if not (rows[:, 0] == k).all():
        return None  # (extra numbers after the indices: face colours)
    faces = rows[:, 1:]
    if faces.min() < 0 or faces.max() >= nv:
        return None  # (trimesh's reader names it)
    return PlainOff(vertices, faces)


def read_off_rows(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """An OFF's vertices (nv, 3) float64 and triangles (t, 3) int64 from ``data`` (its bytes, comments cut).

    What trimesh's OFF reader gives (the same rows read the same way: from
    the first ``OFF`` / ``COFF`` keyword, blank lines skipped, the first
    three numbers of each vertex row, the first ``k`` indices after each
    face row's ``k``; its polygons split in trimesh's order,
    :func:`perlin_warp.cli.polygon_files.trimesh_rows`), with the indices
    read as integers: trimesh kept them as words, and fanning a face of 5
    or more corners beside faces of other sizes multiplied strings (a
    TypeError for every such valid file under numpy 2). Raises ValueError
    naming what is wrong.
    """
    from .polygon_files import trimesh_rows

    text = data.decode("utf-8", errors="replace")
    found = re.search("COFF|OFF", text)
    if found is None:
        raise ValueError("no OFF keyword (OFF or COFF, in capitals) before the counts")
    first_line = text[:found.end()].count("\n") + 1  # (the keyword's line; comments were cut, not their lines)
    numbered = [(first_line + k, line.split()) for k, line in enumerate(text[found.end():].splitlines())]
    line_of = [n for n, words in numbered if words]
    lines = [words for _, words in numbered if words]
    if not lines or len(lines[0]) < 2 or not all(w.isdigit() for w in lines[0][:2]):
        raise ValueError("no vertex and face counts after the OFF keyword")
    nv, nf = int(lines[0][0]), int(lines[0][1])
    vertex_rows = lines[1:nv + 1]
    if len(vertex_rows) < nv or any(len(words) < 3 for words in vertex_rows):
        raise ValueError(f"fewer than the {nv} vertex rows of 3 numbers its counts declare")
    vertices = np.array([words[:3] for words in vertex_rows], dtype=np.float64).reshape(nv, 3)
    sizes, corners = [], []
    for row, words in enumerate(lines[nv + 1:nv + 1 + nf], start=nv + 1):
        k = int(words[0])
        if k < 0:
            raise ValueError(f"line {line_of[row]}: a face row of {k} corners")
        # (trimesh took what the row holds: '4 0 1 2' was read as a triangle. A last row cut short of a face is
        # left to the count check, which says the file is truncated.)
        if len(words) < k + 1 and (row < len(lines) - 1 or len(words) >= 4):
            raise ValueError(f"line {line_of[row]}: a face row of {k} corners holds {len(words) - 1} indices")
        indices = np.array(words[1:k + 1], dtype=np.int64)
        sizes.append(len(indices))
        corners.append(indices)
    offsets = np.zeros(len(sizes) + 1, dtype=np.int64)
    np.cumsum(sizes, out=offsets[1:])
    connectivity = np.concatenate(corners) if corners else np.zeros(0, dtype=np.int64)
    rows, _ = trimesh_rows(offsets)
    triangles = connectivity[rows].reshape(-1, 3)
    if len(triangles) and (triangles.min() < 0 or triangles.max() >= nv):
        raise ValueError("a face index outside the range of its vertices")
    return vertices, triangles


def off_variant(path: str) -> tuple[str | None, list[str]]:
    """``(refusal, left out)`` for the Geomview variant an OFF's keyword names (``[ST][C][N][4][n]OFF``).

    ``refusal`` (a sentence, else None) for variants whose positions are
    not the first three numbers of each vertex row: ``4OFF`` (homogeneous
    ``x y z w``: read as they were, the mesh came out w times its size) and
    ``nOFF`` (a dimension line). ``left out``: what the reader does not
    take from the others (``N``: vertex normals; ``ST``: texture
    coordinates; ``C`` beside them: vertex colours), for one note each.
    """
    words = _head_words(path)  # (as off_header reads it, but in the case written: n and N differ)
    keyword = words[0] if words else b""
    if not keyword.endswith(b"OFF") or keyword in (b"OFF", b"COFF"):
        return None, []
    prefix = keyword[:-3].decode("ascii", "replace")
    if "4" in prefix:
        return (f"its keyword {prefix}OFF gives homogeneous coordinates (x y z w), which are not read: divide "
                "them by w into a plain OFF first"), []
    if prefix.endswith("n"):
        return f"its keyword {prefix}OFF gives the dimension on a line of its own, which is not read", []
    left = []
    if "N" in prefix:
        left.append("vertex normals (N)")
    if prefix.startswith("ST"):
        left.append("texture coordinates (ST)")
    if "C" in prefix and prefix != "C":
        left.append("vertex colours (C, beside the others)")
    return None, left


def rgba(colours: np.ndarray) -> np.ndarray:
    """(n, 3|4) uint8 colours as (n, 4) RGBA (opaque where there is no alpha)."""
    colours = np.asarray(colours, dtype=np.uint8)
    if colours.shape[1] == 3:
        colours = np.column_stack([colours, np.full(len(colours), 255, dtype=np.uint8)])
    return colours


def off_without_comments(path: str) -> bytes:
    """An OFF file's bytes with its comments (``#`` to the line's end) cut, for trimesh's reader.

    trimesh cuts them itself, but repeats the text between the file's first
    line end and its first ``#``: a comment after the counts line read the
    counts as a vertex, and the rows after it one row late (exit 0, the last
    vertex and a face lost).
    """
    with open(path, "rb") as f:
        data = f.read()
    return re.sub(rb"#[^\r\n]*", b"", data) if b"#" in data else data


def off_polygons(path: str, counts: tuple[int, int]) -> list:
    """An OFF's face rows that are there whole (as many indices as their first number says), as int arrays.

    The rows as trimesh reads them: comments cut, blank lines skipped, the
    counts line and ``counts[0]`` vertex rows first. Reading stops at the
    first row cut short.
    """
    whole = []
    for words in _face_rows(path, counts):
        if not words[0].isdigit() or len(words) < 1 + int(words[0]):
            break
        try:
            whole.append(np.array(words[1:1 + int(words[0])], dtype=np.int64))
        except ValueError:
            break
    return whole


def read_coff_colours(path: str, mesh, notes: list) -> np.ndarray | None:
    """A COFF file's vertex colours (``x y z r g b [a]``) as ``mesh``'s vertex colours (trimesh reads none).

    Integers are 0..255, floats 0..1 (the OFF convention); rows without all
    of them, or other numbers, leave the mesh as it is, and a line in
    ``notes`` says which row is why. Float colours are also returned as
    written, (n, 3|4) float64 (the mesh's are bytes).
    """
    import trimesh

    if off_header(path)[0] != b"COFF":
        return None  # (a plain OFF: its rows are not read again)
    lines = off_rows(path)
    if not lines or lines[0][0].upper() != b"COFF" or len(lines[0]) > 1:
        return None  # (a plain OFF; or counts on the header line, which this reader leaves to trimesh)
    n = len(mesh.vertices)
    rows = lines[2:2 + n]
    if len(rows) != n or not n:
        return None
    short = next((r for r, words in enumerate(rows) if len(words) not in (6, 7)), None)
    read = None if short is not None else _colours_as_written([words[3:] for words in rows])
    if read is None:
        problem = (f"vertex row {short + 1} holds {len(rows[short])} numbers, not 6 or 7 (x y z r g b [a])"
                   if short is not None else colour_problem([words[3:] for words in rows], "vertex row"))
        notes.append(f"the vertex colours of {path!r} are left out: {problem}")
        return None
    mesh.visual = trimesh.visual.ColorVisuals(mesh, vertex_colors=rgba(read[0]))
    return read[1]


def read_off_face_colours(path: str, counts: tuple[int, int] | None, notes: list) -> tuple[np.ndarray | None, bool]:
    """An OFF's face colours (numbers after each face row's indices, Geomview's OFF), and whether its rows are triangles.

    ``(colours (m, 4) uint8 RGBA or None, every row has 3 corners)``. trimesh
    reads none. Looked for only when the file's last row holds more numbers
    than its indices (the rows are read again only then); integers are
    0..255, floats 0..1. None also when the rows do not all hold 3 or 4
    colour numbers in range; a line in ``notes`` then says which row is why.
    """
    if counts is None or not counts[1] or not _has_extra_numbers(_last_row(path)):
        return None, True
    faces = _face_rows(path, counts)
    try:
        extra = [words[1 + int(words[0]):] for words in faces]
        only_triangles = all(int(words[0]) == 3 for words in faces)
    except ValueError:
        return None, True
    if len(extra) != counts[1]:
        return None, True
    read = _colours_as_written(extra)
    if read is None or read[0].shape[1] not in (3, 4):
        problem = (colour_problem(extra, "face row") if read is None else
                   f"its face rows hold {read[0].shape[1]} colour numbers each, not 3 or 4 (r g b [a])")
        notes.append(f"the face colours of {path!r} are left out: {problem}")
        return None, True
    return rgba(read[0]), only_triangles


def _face_rows(path: str, counts: tuple[int, int]) -> list[list[bytes]]:
    """An OFF's face rows as trimesh reads them: the words of each, after the counts line and the vertex rows."""
    rows = off_rows(path)
    if rows and rows[0][0].upper().endswith(b"OFF"):
        rows[0] = rows[0][1:]  # (the keyword may share its line with the counts)
        if not rows[0]:
            rows = rows[1:]
    return rows[1 + counts[0]:1 + counts[0] + counts[1]]


def _colours_as_written(rows: list[list[bytes]]) -> tuple[np.ndarray, np.ndarray | None] | None:
    """Colour numbers as an OFF writes them, rows of words: ``(values in 0..255, the 0..1 fractions or None)``.

    Integers are 0..255, floats 0..1 (the OFF convention); None for rows of
    unequal length, words that are not numbers, or numbers out of range.
    """
    try:
        numbers = np.array([[float(w) for w in words] for words in rows])
    except ValueError:
        return None
    if numbers.ndim != 2 or not len(numbers) or not np.isfinite(numbers).all() or numbers.min() < 0:
        return None
    if all(b"." not in w and b"e" not in w.lower() for words in rows for w in words) and numbers.max() <= 255:
        return numbers, None
    return (np.round(numbers * 255), numbers) if numbers.max() <= 1 else None


def colour_problem(rows: list[list[bytes]], row_name: str) -> str:
    """Why :func:`_colours_as_written` reads no colours from ``rows``: the first row at fault, in words."""
    shown = [" ".join(w.decode("utf-8", "replace") for w in words) for words in rows]
    numbers = []
    for r, words in enumerate(rows):
        try:
            numbers.append([float(w) for w in words])
        except ValueError:
            return f"{row_name} {r + 1}'s colour ({shown[r]}) holds a word that is not a number"
        if not np.isfinite(numbers[-1]).all():
            return f"{row_name} {r + 1}'s colour ({shown[r]}) is not finite"
    uneven = next((r for r, row in enumerate(numbers) if len(row) != len(numbers[0])), None)
    if uneven is not None:
        return (f"its {row_name}s hold colours of unequal length ({row_name} 1: {len(numbers[0]) or 'none'}, "
                f"{row_name} {uneven + 1}: {len(numbers[uneven]) or 'none'})")
    floats = [any(b"." in w or b"e" in w.lower() for w in words) for words in rows]
    if not any(floats):
        at = next((r for r, row in enumerate(numbers) if min(row, default=0) < 0 or max(row, default=0) > 255), 0)
        return f"{row_name} {at + 1}'s colour ({shown[at]}) is not integers in 0..255"
    # (a float anywhere makes every row fractions: integer rows then stand for 0 or 1)
    outside = [min(row, default=0) < 0 or max(row, default=0) > 1 for row in numbers]
    at = next((r for r in range(len(rows)) if outside[r] and floats[r]), None)
    if at is not None:
        return f"{row_name} {at + 1}'s colour ({shown[at]}) is not fractions in 0..1"
    f, i = floats.index(True), outside.index(True) if any(outside) else 0
    return (f"its {row_name}s mix fractions (0..1) and integers (0..255): {row_name} {f + 1} ({shown[f]}) holds "
            f"fractions, {row_name} {i + 1} ({shown[i]}) integers")


def _last_row(path: str) -> list[bytes]:
    """The words of an OFF file's last row with any (comments cut); [] when it cannot be read."""
    try:
        with open(path, "rb") as f:
            f.seek(0, os.SEEK_END)
            f.seek(max(0, f.tell() - (1 << 20)))  # (a row of more corners than that is a row of no colours here)
            tail = f.read()
    except OSError:
        return []
    for line in reversed(tail.splitlines()):
        words = line.split(b"#", 1)[0].split()
        if words:
            return words
    return []


def _has_extra_numbers(words: list[bytes]) -> bool:
    """Whether a face row's words hold numbers after its ``k`` indices."""
    return bool(words) and words[0].isdigit() and len(words) > 1 + int(words[0])


def give_off_face_colours(path: str, mesh, colours: np.ndarray, face_row: np.ndarray | None, triangles: bool,
                           notes: list) -> None:
    """``mesh``'s face colours from an OFF's rows, one per row: each triangle its row's (``face_row``), or one each.

    ``triangles``: every row has 3 corners (the rows are the faces). Else
    without ``face_row`` (the rows could not be matched to trimesh's
    triangles) they are left out, said in ``notes``; so are they beside
    vertex colours (a mesh holds one kind).
    """
    import trimesh

    matched = len(colours) == len(mesh.faces) if triangles else (
        face_row is not None and len(face_row) == len(mesh.faces))
    if not matched:
        notes.append(f"the face colours of {path!r} are left out: its polygons could not be matched to the "
                     "triangles they were split into")
        return
    if getattr(mesh.visual, "kind", None) == "vertex":
        notes.append(f"the face colours of {path!r} are left out: it has vertex colours too (a mesh holds one kind)")
        return
    mesh.visual = trimesh.visual.ColorVisuals(mesh=mesh, face_colors=colours if face_row is None else colours[face_row])


def off_rows(path: str) -> list[list[bytes]]:
    """An OFF file's rows as trimesh reads them: the words of each line, comments cut, blank lines skipped.

    Empty when the file cannot be read.
    """
    try:
        with open(path, "rb") as f:
            return [words for words in (line.split(b"#", 1)[0].split() for line in f) if words]
    except OSError:
        return []


def off_header(path: str) -> tuple[bytes | None, tuple[int, int] | None]:
    """An OFF file's keyword (``OFF``, ``COFF``, ..., upper case; None without) and its vertex and face counts.

    From its first 4 kB (``OFF`` then ``nv nf ne``, on one line or two); None
    for what cannot be read.
    """
    words = _head_words(path)
    keyword = None
    if words and words[0].upper().endswith(b"OFF"):
        keyword, words = words[0].upper(), words[1:]
    if len(words) >= 2 and words[0].isdigit() and words[1].isdigit():
        return keyword, (int(words[0]), int(words[1]))
    return keyword, None


def rows_after_counts(path: str) -> int | None:
    """How many rows (non-empty lines, comments cut) an OFF holds after its keyword and counts; None if unreadable."""
    try:
        lines = [line for line in off_without_comments(path).splitlines() if line.split()]
    except OSError:
        return None
    if not lines:
        return None
    counts_on_keyword_line = len(lines[0].split()) > 1  # ('OFF 4 4 0')
    return max(len(lines) - (1 if counts_on_keyword_line else 2), 0)


def _head_words(path: str) -> list[bytes]:
    """The first three or more words of an OFF file (comments cut, from its first 4 kB); empty when unreadable."""
    try:
        with open(path, "rb") as f:
            head = f.read(1 << 12)
    except OSError:
        return []
    words = []
    for line in head.splitlines():
        line = line.split(b"#", 1)[0].split()
        if line:
            words.extend(line)
        if len(words) >= 3:
            break
    return words
