"""Whether every row of an ASCII PLY holds what its header and its list count say, before it is trusted.

trimesh's ASCII reader takes each line's numbers as they come: a face row
``4 0 1 2`` (its count says 4, it lists 3) was read as the triangle 0 1 2,
``3 0 1 2 3`` lost its last index, ``300 0 1 3`` was a triangle, an index
``2.5`` was vertex 2 and a vertex row ``1 0 0 5`` dropped its 5, all with
exit 0 and no word. Here the data section's lines
are cut into numbers once with numpy (no Python loop over lines), and each
element's rows are held to the header: as many numbers as its properties
(a list: its count, then that many items), a count that is a whole number,
and whole numbers wherever every property is an integer (written as
trimesh reads them: ``3``, ``+3`` or ``3.0``; ``2.5`` is refused). (A count past its
type's range is read: in ASCII it is what it says, and an output widens
the type.)
Elements of several list properties are left to the readers.
"""

from __future__ import annotations

import numpy as np

from .ply_header import ascii_header
from .ply_lists import _LIST

# The bytes an integer's digits are made of (its sign too); whitespace separates numbers.
_INTEGER_BYTES = np.zeros(256, dtype=bool)
_INTEGER_BYTES[list(b"0123456789+-")] = True
# Longest list count read here (a longer one is not a count of any PLY type).
_COUNT_WIDTH = 20


def row_problem(path: str) -> str | None:
    """The first row of the ASCII PLY ``path`` that disagrees with its header, in words with its line; else None.

    None also for a binary PLY or a header that cannot be read (the
    readers' own errors say so), and for rows past the last declared one.
    """
    try:
        with open(path, "rb") as f:
            parsed = ascii_header(f)
            if parsed is None:
                return None
            elements, header = parsed
            body = f.read()
    except OSError:
        return None
    first_line = header.count(b"\n") + 1
    lines = _Lines(np.frombuffer(body, dtype=np.uint8))
    row = 0
    for name, element in elements.items():
        length = element.get("length") or 0
        if not isinstance(length, int) or length <= 0:
            continue
        rows = np.arange(row, min(row + length, lines.count))
        row += length
        problem = _element_problem(name, list(element["properties"].values()), rows, lines)
        if problem is not None:
            cut = problem[0] >= lines.last_row and problem[2]
            ends = " (the file ends inside it: a truncated PLY file)" if cut else ""
            return f"line {first_line + problem[0]}: {problem[1]}{ends}"
    return None


class _Lines:
    """The data section's lines as ``str.splitlines`` cuts them (as trimesh reads them), and the numbers on each."""

    def __init__(self, data: np.ndarray):
        self.data = data
        cr, lf = data == 13, data == 10
        ends = lf.copy()
        ends[:-1] |= cr[:-1] & ~lf[1:]  # (a lone CR ends a line; CR LF ends one line)
        ends[-1:] |= cr[-1:]
        self.ends = np.flatnonzero(ends)
        self.count = len(self.ends) + (1 if len(data) and not ends[-1] else 0)
        space = data <= 32
        before = np.concatenate([[True], space[:-1]])
        after = np.concatenate([space[1:], [True]])
        self.starts = np.flatnonzero(~space & before)  # (each number's first byte)
        self.stops = np.flatnonzero(~space & after) + 1  # (one past its last)
        self.line_of = np.searchsorted(self.ends, self.starts)  # (the line each number is on)
        self.first = np.searchsorted(self.line_of, np.arange(self.count + 1))  # (line k's numbers: first[k]..)
        self.last_row = int(self.line_of[-1]) if len(self.line_of) else -1  # (the last line holding numbers)

    def numbers(self, rows: np.ndarray) -> np.ndarray:
        return self.first[rows + 1] - self.first[rows]

    def word(self, index: int) -> str:
        return bytes(self.data[self.starts[index]:self.stops[index]]).decode("ascii", "replace")

    def whole_numbers(self, indices: np.ndarray) -> np.ndarray:
        """The numbers at ``indices`` read as non-negative integers; -1 where one is not digits alone."""
        width = self.stops[indices] - self.starts[indices]
        if not len(width):
            return np.zeros(0, dtype=np.int64)
        columns = np.arange(min(int(width.max()), _COUNT_WIDTH))  # (counts are short: as wide as the widest)
        at = self.starts[indices][:, None] + columns
        inside = columns < width[:, None]
        digits = self.data[np.minimum(at, len(self.data) - 1)].astype(np.int64) - 48
        ok = ((digits >= 0) & (digits <= 9) | ~inside).all(axis=1) & (width <= 18)
        digits = np.where(inside, digits, 0)
        powers = np.where(inside, width[:, None] - 1 - columns, 0).clip(0, 18)
        values = np.where(ok, (digits * 10 ** powers).sum(axis=1), -1)
        for k in np.flatnonzero(~ok):  # (rare: '3.0' or '+3', which trimesh reads as 3: whole numbers too)
            whole = _whole_value(self.word(indices[k]))
            values[k] = -1 if whole is None or whole < 0 else whole
        return values

    def not_integers(self, begin: int, end: int) -> np.ndarray:
        """The numbers ``begin .. end - 1`` that are not integers as written ('2.5', 'x'; '2.0' is one)."""
        span = self.data[self.starts[begin]:self.stops[end - 1]]
        wrong = np.flatnonzero(~_INTEGER_BYTES[span] & (span > 32)) + self.starts[begin]
        numbers = np.unique(np.searchsorted(self.starts, wrong, side="right") - 1)
        return np.array([n for n in numbers if _whole_value(self.word(n)) is None], dtype=np.int64)


def _whole_value(word: str) -> int | None:
    """``word`` as a whole number when it is one however written ('3', '3.0', '+3'); None otherwise."""
    try:
        value = float(word)
    except ValueError:
        return None
    return int(value) if np.isfinite(value) and value == int(value) else None


def _holds(numbers: int) -> str:
    """``holds 4 numbers``, ``holds 1 number``, or ``is blank`` (trimesh counts a blank line as a row)."""
    return "is blank" if numbers == 0 else f"holds {numbers} number{'' if numbers == 1 else 's'}"


def _element_problem(name: str, kinds: list, rows: np.ndarray, lines: _Lines) -> tuple[int, str, bool] | None:
    """``(row, words, too few)`` for the first of ``rows`` (lines from 0) that disagrees with ``kinds``; else None.

    ``too few``: the row holds fewer numbers than it should.
    """
    lists = [k for k, kind in enumerate(kinds) if _LIST.match(str(kind))]
    if len(lists) > 1 or not len(rows):
        return None
    held = lines.numbers(rows)
    if not lists:
        bad = np.flatnonzero(held != len(kinds))
        if len(bad):
            k = bad[0]
            declared = f"{len(kinds)} propert{'y' if len(kinds) == 1 else 'ies'}"
            return int(rows[k]), (f"its '{name}' row {_holds(held[k])}, not the {declared} its header declares"), bool(
                held[k] < len(kinds))
    else:
        at = lists[0]
        short = np.flatnonzero(held <= at)
        counted = rows if not len(short) else rows[:short[0]]
        counts = lines.whole_numbers(lines.first[counted] + at)
        bad = np.flatnonzero(counts < 0)
        if len(bad):
            k = bad[0]
            return int(counted[k]), (f"its '{name}' row's list count {lines.word(lines.first[counted[k]] + at)!r} is "
                                     "not a whole number"), False
        expected = len(kinds) + counts
        bad = np.flatnonzero(held[:len(counted)] != expected)
        if len(bad) or len(short):
            k = bad[0] if len(bad) else len(counted)
            if k == len(counted):
                return int(rows[k]), f"its '{name}' row {_holds(held[k])}, too few for its properties", True
            return int(counted[k]), (f"its '{name}' row {_holds(held[k])}, not the {expected[k]} its list count "
                                     f"({counts[k]}) and its header ask for"), bool(held[k] < expected[k])
    if all(np.dtype(_LIST.match(str(kind))["item"] if _LIST.match(str(kind)) else kind).kind in "iu"
           for kind in kinds):
        begin, end = lines.first[rows[0]], lines.first[rows[-1] + 1]
        wrong = lines.not_integers(begin, end) if end > begin else []
        if len(wrong):
            number = int(wrong[0])
            return int(lines.line_of[number]), (f"its '{name}' row holds {lines.word(number)!r}, not an integer "
                                                "as its header declares"), False
    return None
