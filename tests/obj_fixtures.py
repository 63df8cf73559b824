"""Small hand-written OBJ texts for tests/test_obj.py, each with its expected arrays worked out by hand."""

import numpy as np

# A unit cube of quads: UV seams (every v meets several vt), one vn per side, an object, groups,
# materials switching between faces, smoothing groups, a comment between faces, l / p elements and
# a statement no reader knows.
CUBE = """\
# cube with seams
mtllib cube.mtl
o cube
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
v 0 0 1
v 1 0 1
v 1 1 1
v 0 1 1
vt 0 0
vt 1 0
vt 1 1
vt 0 1
vn 0 0 -1
vn 0 0 1
vn 0 -1 0
vn 1 0 0
vn 0 1 0
vn -1 0 0
g bottom
usemtl red
s 1
f 1/1/1 4/4/1 3/3/1 2/2/1
g top
f 5/1/2 6/2/2 7/3/2 8/4/2
usemtl blue
s off
# sides
f 1/1/3 2/2/3 6/3/3 5/4/3
f 2/1/4 3/2/4 7/3/4 6/4/4
g back
usemtl red
f 3/1/5 4/2/5 8/3/5 7/4/5
f 4/1/6 1/2/6 5/3/6 8/4/6
l 1 2
p 7
frobnicate  foo   bar
"""

CUBE_VERTICES = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],
                          [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], dtype=float)
CUBE_TEXCOORDS = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
CUBE_NORMALS = np.array([[0, 0, -1], [0, 0, 1], [0, -1, 0], [1, 0, 0], [0, 1, 0], [-1, 0, 0]], dtype=float)
CUBE_OFFSETS = np.arange(0, 25, 4)
# (v, vt, vn), zero-based: the f lines above minus one.
CUBE_CORNERS = np.array([
    [0, 0, 0], [3, 3, 0], [2, 2, 0], [1, 1, 0],
    [4, 0, 1], [5, 1, 1], [6, 2, 1], [7, 3, 1],
    [0, 0, 2], [1, 1, 2], [5, 2, 2], [4, 3, 2],
    [1, 0, 3], [2, 1, 3], [6, 2, 3], [5, 3, 3],
    [2, 0, 4], [3, 1, 4], [7, 2, 4], [6, 3, 4],
    [3, 0, 5], [0, 1, 5], [4, 2, 5], [7, 3, 5],
])
# Statements other than v / vt / vn / f, in file order, with the face count before each.
CUBE_OTHERS = [
    (0, "# cube with seams"), (0, "mtllib cube.mtl"), (0, "o cube"), (0, "g bottom"), (0, "usemtl red"),
    (0, "s 1"), (1, "g top"), (2, "usemtl blue"), (2, "s off"), (2, "# sides"), (4, "g back"),
    (4, "usemtl red"), (6, "l 1 2"), (6, "p 7"), (6, "frobnicate  foo   bar"),
]

# The same cube with CRLF endings and tabs between tokens.
CUBE_CRLF_TABS = CUBE.replace(" ", "\t").replace("\n", "\r\n")

# Quads without vt (v//vn): readers that split vertices at UV seams keep all 8 here.
CUBE_NO_VT = "\n".join(
    line if not line.startswith("f ") else "f " + " ".join(c.split("/")[0] + "//" + c.split("/")[2]
                                                         for c in line.split()[1:])
    for line in CUBE.splitlines() if not line.startswith("vt ")) + "\n"

# An n-gon with relative indices, a v with w, vt lines of 1, 2 and 3 numbers, a face continued over
# two lines, and every corner form (v, v/vt, v//vn) across faces.
NGON = """\
v 0 0 0
v 1 0 0
v 1.5 1 0
v 0.5 1.5 0
v -0.5 1 0
f -5 -4 -3 -2 -1

v 0 0 1 1.0
v 1 0 1 0.5
v 1 1 1 0.25
vt 0.5
vt 0.25 0.75
vt 0.1 0.2 0.3
f 6/-3 7/-2 \\
  8/-1
vn 0 0 1
f -3//1 -2//-1 -1//1
f 1/1 2/2 3/3
"""

NGON_VERTICES = np.array([[0, 0, 0], [1, 0, 0], [1.5, 1, 0], [0.5, 1.5, 0], [-0.5, 1, 0],
                          [0, 0, 1], [1, 0, 1], [1, 1, 1]])
NGON_W = [None, None, None, None, None, 1.0, 0.5, 0.25]
NGON_TEXCOORDS = np.array([[0.5, 0, 0], [0.25, 0.75, 0], [0.1, 0.2, 0.3]])
NGON_OFFSETS = np.array([0, 5, 8, 11, 14])
NGON_CORNERS = np.array([
    [0, -1, -1], [1, -1, -1], [2, -1, -1], [3, -1, -1], [4, -1, -1],
    [5, 0, -1], [6, 1, -1], [7, 2, -1],
    [5, -1, 0], [6, -1, 0], [7, -1, 0],
    [0, 0, -1], [1, 1, -1], [2, 2, -1],
])

# v x y z r g b
COLOURED = """\
v 0 0 0 1 0 0
v 1 0 0 0 1 0
v 0 1 0 0 0 0.5
f 1 2 3
"""

# Only v / vn / f (quads): no groups or materials for readers to split the mesh by.
CUBE_PLAIN = "".join(line + "\n" for line in CUBE_NO_VT.splitlines() if line.split()[0] in ("v", "vn", "f"))
