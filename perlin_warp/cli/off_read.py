"""Plain OFF files read by numpy's compiled text reader instead of trimesh's Python loop over lines.

trimesh splits every line of an OFF in Python: 8.3 s of an 11.6 s command on
a 56 MB file of 655k vertices and 1.3M triangles (the CPU machine,
benchmarks/RESULTS.md). Most OFF files (ModelNet's, Princeton's, what tools
export) are plain: ``OFF``, the counts, one row of three numbers per vertex,
one row of ``k`` and ``k`` indices per face, the same ``k`` on every row.
Those are read here with ``numpy.loadtxt`` (C), block by block; anything
else (colours, rows of varying length, blank lines, a keyword other than
``OFF``, a file cut short) is left to trimesh's reader and the command's
checks, as before.
"""

from __future__ import annotations

import io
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
