"""Plain OFF files read by numpy's compiled reader (perlin_warp.cli.off_read) give trimesh's mesh; others are left to it."""

import io

import numpy as np
import pytest
import trimesh
from meshes_for_tests import icosphere

from perlin_warp.cli.off_read import read_plain_off

SQUARE = "0 0 0\n1 0 0\n1 1 0.5\n0 1 0\n"


@pytest.mark.parametrize("text", [
    "OFF\n4 2 0\n" + SQUARE + "3 0 1 2\n3 0 2 3\n",
    "OFF 4 2 0\n" + SQUARE + "3 0 1 2\n3 0 2 3\n",
    "OFF4 2 0\n" + SQUARE + "3 0 1 2\n3 0 2 3\n",  # (ModelNet's header)
    ("OFF\n4 2 0\n" + SQUARE + "3 0 1 2\n3 0 2 3").replace("\n", "\r\n"),
    "OFF\n4 1 0\n" + SQUARE + "4 0 1 2 3",  # (no line end at the end)
    "OFF\n4 2 0\n" + SQUARE + "3 0 1 2\n3 0 2 3\nmore text trimesh does not read\n",
], ids=["two-lines", "one-line", "modelnet", "crlf", "quad-unended", "trailing"])
def test_plain_files_give_trimeshs_rows(text):
    data = text.encode()
    plain = read_plain_off(data)
    assert plain is not None
    theirs = trimesh.load(io.BytesIO(data), file_type="off", process=False)
    np.testing.assert_array_equal(plain.vertices, theirs.vertices)
    np.testing.assert_array_equal(trimesh.geometry.triangulate_quads(plain.faces), theirs.faces)


def test_a_large_file_gives_trimeshs_rows():
    v, f = icosphere(4)
    data = ("OFF\n%d %d 0\n" % (len(v), len(f)) + "".join("%r %r %r\n" % tuple(p) for p in v.tolist())
            + "".join("3 %d %d %d\n" % tuple(t) for t in f.tolist())).encode()
    plain = read_plain_off(data)
    np.testing.assert_array_equal(plain.vertices, v)  # (repr: the same doubles)
    np.testing.assert_array_equal(plain.faces, f)


@pytest.mark.parametrize("text", [
    "COFF\n4 2 0\n0 0 0 255 0 0 255\n1 0 0 0 255 0 255\n1 1 0 0 0 255 255\n0 1 0 9 9 9 255\n3 0 1 2\n3 0 2 3\n",
    "OFF\n4 2 0\n" + SQUARE + "3 0 1 2 255 0 0\n3 0 2 3 0 255 0\n",  # face colours
    "OFF\n5 2 0\n" + SQUARE + "2 0 0\n4 0 1 2 3\n3 0 2 4\n",  # rows of varying length
    "OFF\n4 2 0\n" + SQUARE + "\n3 0 1 2\n3 0 2 3\n",  # a blank line
    "OFF\n4 2 0\n" + SQUARE + "3 0 1 2\n",  # cut short
    "OFF\n4 2 0\n" + SQUARE + "3 0 1 2\n3 0 2 4\n",  # an index past the vertices
    "OFF\n4 2 0\n0 0 0 1\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n3 0 2 3\n",  # a vertex row of 4 numbers
    "NOFF\n4 2 0\n" + SQUARE + "3 0 1 2\n3 0 2 3\n",
], ids=["coff", "face-colours", "varying", "blank-line", "cut", "bad-index", "wide-row", "noff"])
def test_other_files_are_left_to_trimesh(text):
    assert read_plain_off(text.encode()) is None
