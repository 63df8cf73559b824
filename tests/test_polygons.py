"""Fan triangulation of polygons: concave polygons are fanned from a corner that keeps every triangle facing up."""

import numpy as np
import pytest

import perlin_warp as pw
from perlin_warp.polygons import fan_starts, fan_triangulate

# A dart (arrowhead) in z = 0, counter-clockwise seen from +z; corner 2 is reflex.
DART = np.array([[0.0, 0.0, 0.0], [2.0, 1.0, 0.0], [0.6, 0.6, 0.0], [1.0, 2.0, 0.0]])
# A pentagon with one reflex corner (3), counter-clockwise.
NOTCHED = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 2.0, 0.0], [1.0, 0.8, 0.0], [0.0, 2.0, 0.0]])
# An M with three reflex corners: no corner sees all the others, so no fan triangulates it.
EM = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [3.0, 3.0, 0.0], [2.0, 1.0, 0.0], [1.5, 0.5, 0.0],
               [1.0, 1.0, 0.0], [0.0, 3.0, 0.0]])


def triangle_normals_z(points, triangles):
    """Independent of perlin_warp: the z of each triangle's cross product."""
    a, b, c = (points[triangles[:, k]] for k in range(3))
    return np.cross(b - a, c - a)[:, 2]


@pytest.mark.parametrize("points", [DART, NOTCHED], ids=["dart", "notched-pentagon"])
def test_every_listing_of_a_concave_polygon_gives_triangles_that_face_up(points):
    k = len(points)
    for first in range(k):
        polygon = (np.arange(k) + first) % k
        offsets = np.array([0, k])
        starts = fan_starts(offsets, polygon, points)
        triangles, face = fan_triangulate(offsets, polygon, starts)
        assert (triangle_normals_z(points, triangles) > 0).all(), (first, starts)
        assert len(triangles) == k - 2 and set(triangles.ravel()) <= set(range(k)) and (face == 0).all()
        # the area is the polygon's (the triangles tile it)
        assert np.isclose(triangle_normals_z(points, triangles).sum() / 2, 0.5 * np.cross(
            points, np.roll(points, -1, axis=0))[:, 2].sum())


def test_convex_polygons_triangles_and_polygons_no_fan_fits_keep_their_first_corner():
    square = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
    assert fan_starts(np.array([0, 4]), np.arange(4), square) is None
    assert fan_starts(np.array([0, 3, 6]), np.array([0, 1, 2, 0, 2, 3]), square) is None
    assert fan_starts(np.array([0, 7]), np.arange(7), EM) is None  # (the module docstring's limit)


@pytest.mark.parametrize("first", range(4))
def test_a_dart_is_displaced_up_whatever_corner_it_is_listed_from(device, first):
    quad = (np.arange(4) + first) % 4
    result = pw.displace((DART, quad[None, :]), pw.Noise(frequency=1.0, seed=1), amplitude=0.05, device=device)
    assert (result.normals[:, 2] > 0.99).all()  # the plane's normal, at every vertex
