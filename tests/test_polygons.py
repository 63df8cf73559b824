"""Triangulation of polygons: fans that keep every triangle facing up, ear clipping where no fan fits.

Every check here is independent of perlin_warp: triangle orientation and area with numpy cross products,
coverage with an even-odd point-in-polygon test.
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import perlin_warp as pw
from perlin_warp.polygons import EAR_CLIP_CORNERS, corner_slots, triangulate

SQUARE = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
# A dart (arrowhead) in z = 0, counter-clockwise seen from +z; corner 2 is reflex.
DART = np.array([[0.0, 0.0, 0.0], [2.0, 1.0, 0.0], [0.6, 0.6, 0.0], [1.0, 2.0, 0.0]])
# A pentagon with one reflex corner (3), counter-clockwise.
NOTCHED = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 2.0, 0.0], [1.0, 0.8, 0.0], [0.0, 2.0, 0.0]])
# An M with three reflex corners: no corner sees all the others, so no fan triangulates it.
EM = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [3.0, 3.0, 0.0], [2.0, 1.0, 0.0], [1.5, 0.5, 0.0],
               [1.0, 1.0, 0.0], [0.0, 3.0, 0.0]])
# A U (a wall with a door opening, as CAD tools write one n-gon): no fan fits it either.
YOU = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [3.0, 3.0, 0.0], [2.0, 3.0, 0.0], [2.0, 1.0, 0.0],
                [1.0, 1.0, 0.0], [1.0, 3.0, 0.0], [0.0, 3.0, 0.0]])

# A square with a square hole, as one polygon through a bridge (CAD exports write holes so): the bridge's
# ends appear twice, at the same positions.
KEYHOLE = np.array([[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [4.0, 4.0, 0.0], [0.0, 4.0, 0.0], [0.0, 0.0, 0.0],
                    [1.0, 1.0, 0.0], [1.0, 3.0, 0.0], [3.0, 3.0, 0.0], [3.0, 1.0, 0.0], [1.0, 1.0, 0.0]])


def spiral(turns: int, per_turn: int) -> np.ndarray:
    """A band wound ``turns`` times, counter-clockwise (``2 turns per_turn`` corners): most of its convex corners
    are no ear (the band's next turn lies across them), the costly case of ear clipping."""
    n = turns * per_turn
    angle = np.linspace(0, 2 * np.pi * turns, n)
    radius = 1 + angle / (2 * np.pi) * 0.1
    inner = np.column_stack([radius * np.cos(angle), radius * np.sin(angle), np.zeros(n)])
    outer = np.column_stack([(radius + 0.05) * np.cos(angle), (radius + 0.05) * np.sin(angle), np.zeros(n)])
    return np.vstack([inner, outer[::-1]])[::-1]


def comb(teeth: int) -> np.ndarray:
    """A comb of ``teeth`` teeth (``4 teeth`` corners), counter-clockwise; every gap's corners are reflex."""
    points = [[0.0, 0.0], [2.0 * teeth - 1.0, 0.0]]
    for i in reversed(range(teeth)):  # right to left along the top: tooth i spans x in [2i, 2i + 1]
        points += [[2 * i + 1.0, 3.0], [2 * i + 0.0, 3.0]]
        if i:
            points += [[2 * i - 0.0, 1.0], [2 * i - 1.0, 1.0]]
    return np.array([[x, y, 0.0] for x, y in points])


def signed_areas_z(points, triangles):
    a, b, c = (points[triangles[:, k]] for k in range(3))
    return 0.5 * np.cross(b - a, c - a)[:, 2]


def polygon_area_z(points):
    return 0.5 * np.cross(points, np.roll(points, -1, axis=0))[:, 2].sum()


def inside_polygon(points, queries):
    """Even-odd rule in the xy plane, for points off the polygon's edges."""
    x, y = queries[:, 0][:, None], queries[:, 1][:, None]
    x0, y0 = points[:, 0][None, :], points[:, 1][None, :]
    x1, y1 = np.roll(points[:, 0], -1)[None, :], np.roll(points[:, 1], -1)[None, :]
    crosses = ((y0 > y) != (y1 > y)) & (x < x0 + (y - y0) * (x1 - x0) / np.where(y1 == y0, 1.0, y1 - y0))
    return crosses.sum(axis=1) % 2 == 1


def assert_tiles(points, triangles):
    """Up-facing triangles of the polygon's corners whose areas add up to its area, each inside it."""
    areas = signed_areas_z(points, triangles)
    assert len(triangles) == len(points) - 2
    assert (areas > 0).all(), areas
    assert np.isclose(areas.sum(), polygon_area_z(points))
    centroids = points[triangles].mean(axis=1)
    assert inside_polygon(points, centroids).all()


@pytest.mark.parametrize("points", [DART, NOTCHED, EM, YOU, comb(5), KEYHOLE, spiral(3, 16)],
                         ids=["dart", "notched", "em", "u", "comb", "keyhole", "spiral"])
def test_every_listing_of_a_concave_polygon_is_tiled_by_up_facing_triangles(points):
    k = len(points)
    for first in range(k):
        polygon = (np.arange(k) + first) % k
        triangles, face = triangulate(np.array([0, k]), polygon, points)
        assert triangles.dtype == np.int32 and face.dtype == np.int64 and (face == 0).all()
        assert_tiles(points, triangles)


def test_a_long_spiral_is_tiled_within_the_ear_clippings_budget():
    points = spiral(10, 51)  # 1,020 corners
    triangles, _ = triangulate(np.array([0, len(points)]), np.arange(len(points)), points)
    assert_tiles(points, triangles)


@pytest.mark.parametrize("scale", [1e-20, 1e-12, 1e12, 1e20])
@pytest.mark.parametrize("points", [DART, YOU, EM], ids=["dart", "u", "em"])
def test_the_triangles_do_not_depend_on_the_polygons_size_or_place(points, scale):
    # The tests' products went as size^4 in float32: under about 1e-11 they were 0, over 1e19 inf or NaN.
    k = len(points)
    polygon = (np.arange(k) + 1) % k
    expected, _ = triangulate(np.array([0, k]), polygon, points)
    for offset in (0.0, 3.0 * scale):
        moved, _ = triangulate(np.array([0, k]), polygon, points * scale + offset)
        np.testing.assert_array_equal(moved, expected)


@pytest.mark.parametrize("points", [YOU, EM, comb(3)], ids=["u", "em", "comb"])
def test_repeated_corners_are_clipped_away(points):
    # A corner listed twice in a row (f 1 2 3 3 4 ...): it made no ear, and the clipping fell back to
    # clipping in order, inverted triangles and all.
    k = len(points)
    rng = np.random.default_rng(k)
    for twice in [np.arange(k)] + [rng.choice(k, size=2, replace=False) for _ in range(10)]:
        polygon = np.repeat(np.arange(k), np.where(np.isin(np.arange(k), twice), 2, 1))
        for first in range(0, len(polygon), 3):
            listed = np.roll(polygon, -first)
            triangles, _ = triangulate(np.array([0, len(listed)]), listed, points)
            areas = signed_areas_z(points, triangles)
            assert len(triangles) == len(listed) - 2 and (areas >= 0).all(), (twice, first, areas)
            assert np.isclose(areas.sum(), polygon_area_z(points))


def test_convex_polygons_keep_the_plain_fan_and_triangles_are_kept_as_they_are():
    triangles, face = triangulate(np.array([0, 4]), np.arange(4), SQUARE)
    np.testing.assert_array_equal(triangles, [[0, 1, 2], [0, 2, 3]])
    two = np.array([0, 1, 2, 0, 2, 3])
    triangles, face = triangulate(np.array([0, 3, 6]), two, SQUARE)
    np.testing.assert_array_equal(triangles, two.reshape(2, 3))
    np.testing.assert_array_equal(face, [0, 1])


def test_mixed_polygons_labels_and_polygons_under_three_corners():
    # A square, a segment (2 corners: no triangle), a dart listed from beside its reflex corner, a U.
    points = np.concatenate([SQUARE, DART, YOU])
    polygons = [np.arange(4), np.array([0, 1]), 4 + (np.arange(4) + 3) % 4, 8 + np.arange(8)]
    offsets = np.cumsum([0] + [len(p) for p in polygons])
    connectivity = np.concatenate(polygons)
    triangles, face = triangulate(offsets, connectivity, points)
    np.testing.assert_array_equal(np.bincount(face, minlength=4), [2, 0, 2, 6])
    assert (signed_areas_z(points, triangles) > 0).all()
    assert_tiles(YOU, triangles[face == 3] - 8)  # (the U's corners are 8 .. 15, in order)
    # Labels: the same triangles, written in other numbers of the same corners.
    labels = 100 + np.arange(len(connectivity))
    labelled, labelled_face = triangulate(offsets, connectivity, points, labels=labels)
    np.testing.assert_array_equal(connectivity[labelled - 100], triangles)
    np.testing.assert_array_equal(labelled_face, face)
    # Every corner's slot holds that corner.
    slots = corner_slots(offsets, connectivity, points)
    holder = (labelled.reshape(-1) - 100)[slots]
    keep = np.repeat(np.diff(offsets) >= 3, np.diff(offsets))
    np.testing.assert_array_equal(holder[keep], np.arange(len(connectivity))[keep])


def test_polygons_with_no_ear_still_get_their_triangles():
    # Self-intersecting (a bow tie with a fifth corner), collinear, and all corners at one point:
    # k - 2 triangles of the polygon's own corners, whatever their shape.
    bow = np.array([[0.0, 0.0, 0.0], [2.0, 2.0, 0.0], [2.0, 0.0, 0.0], [0.0, 2.0, 0.0], [-1.0, 1.0, 0.0]])
    line = np.array([[float(i), 0.0, 0.0] for i in range(6)])
    point = np.zeros((5, 3))
    # a star polygon {1024/337}: every corner reflex or crossing, so the ear clipping's budget runs out
    turns = 2 * np.pi * ((np.arange(1024) * 337) % 1024) / 1024
    star = np.column_stack([np.cos(turns), np.sin(turns), np.zeros(1024)])
    for points in (bow, line, point, star):
        k = len(points)
        triangles, face = triangulate(np.array([0, k]), np.arange(k), points)
        assert len(triangles) == k - 2 and triangles.min() >= 0 and triangles.max() < k
        assert all(len(set(t)) == 3 for t in triangles.tolist())


def test_a_polygon_over_the_ear_clipping_limit_keeps_its_first_corners_fan_with_a_warning():
    teeth = EAR_CLIP_CORNERS // 4 + 1
    points = comb(teeth)
    k = len(points)
    assert k > EAR_CLIP_CORNERS
    with pytest.warns(pw.PolygonWarning, match="1 polygon of over 16384 corners that no fan triangulates"):
        triangles, _ = triangulate(np.array([0, k]), np.arange(k), points)
    np.testing.assert_array_equal(triangles[:, 0], 0)
    np.testing.assert_array_equal(triangles[:, 1], np.arange(1, k - 1))


@pytest.mark.parametrize("k", [1026, 4002])
def test_a_spiky_star_of_thousands_of_corners_keeps_every_normal(device, k, recwarn):
    # Concave from every corner (no fan fits), past the 1024 corners once ear-clipped: its first
    # corner's fan turned the normals of 188 of 1026 vertices over, without a word.
    turn = np.linspace(0, 2 * np.pi, k, endpoint=False)
    radius = np.where(np.arange(k) % 2 == 0, 1.0, 0.4)
    points = np.column_stack([radius * np.cos(turn), radius * np.sin(turn), np.zeros(k)])
    triangles, _ = triangulate(np.array([0, k]), np.arange(k), points)
    assert (signed_areas_z(points, triangles) > 0).all()
    np.testing.assert_allclose(signed_areas_z(points, triangles).sum(), polygon_area_z(points), rtol=1e-9)
    result = pw.bump((points, np.arange(k)[None]), pw.Noise(seed=1), amplitude=0.0, device=device)
    assert (result.normals[:, 2] > 0.999).all()
    assert not [w for w in recwarn if issubclass(w.category, pw.PolygonWarning)]


@pytest.mark.parametrize("first", range(4))
def test_a_dart_is_displaced_up_whatever_corner_it_is_listed_from(device, first):
    quad = (np.arange(4) + first) % 4
    result = pw.displace((DART, quad[None, :]), pw.Noise(frequency=1.0, seed=1), amplitude=0.05, device=device)
    assert (result.normals[:, 2] > 0.99).all()  # the plane's normal, at every vertex


@pytest.mark.parametrize("first", [0, 3, 5])
def test_a_u_shaped_ngon_is_displaced_up(device, first):
    polygon = (np.arange(8) + first) % 8
    result = pw.displace((YOU, polygon[None, :]), pw.Noise(frequency=1.0, seed=1), amplitude=0.05, device=device)
    assert (result.normals[:, 2] > 0.99).all()


# Random simple polygons: corners at random radii around a centre, in angle order with gaps under half a turn
# (star-shaped from the centre, mostly not from any corner), moved into a random plane; judged in their own plane.
@settings(max_examples=200, deadline=None, derandomize=True, database=None)
@given(st.integers(4, 40), st.integers(0, 2**32 - 1))
def test_random_simple_polygons_are_tiled_by_triangles_facing_their_normal(k, seed):
    rng = np.random.default_rng(seed)
    angles = np.sort(rng.uniform(0, 2 * np.pi, k))
    if np.diff(np.r_[angles, angles[0] + 2 * np.pi]).max() > 0.95 * np.pi:  # (the centre outside: not simple)
        angles = np.linspace(0, 2 * np.pi, k, endpoint=False) + rng.uniform(0, 1.5 / k, k)
    radii = rng.uniform(0.2, 1.0, k)
    flat = np.column_stack([radii * np.cos(angles), radii * np.sin(angles), np.zeros(k)])
    orthogonal, _ = np.linalg.qr(rng.normal(size=(3, 3)))  # (a rotation or a reflection: either keeps the tiling)
    points = flat @ orthogonal.T + rng.uniform(-5, 5, 3)
    triangles, face = triangulate(np.array([0, k]), np.arange(k), points)
    assert len(triangles) == k - 2 and (face == 0).all()
    areas = signed_areas_z(flat, triangles)
    assert (areas > -1e-6).all(), areas.min()
    assert np.isclose(areas.sum(), polygon_area_z(flat), rtol=1e-5)
    assert inside_polygon(flat, flat[triangles].mean(axis=1)[areas > 1e-6]).all()


@settings(max_examples=100, deadline=None, derandomize=True, database=None)
@given(st.lists(st.integers(0, 9), min_size=3, max_size=30), st.integers(0, 2**32 - 1))
def test_any_corner_sequence_gets_its_triangles(corners, seed):
    # Repeated corners, self-intersections, collinear and coincident points: k - 2 triangles of its own corners.
    points = np.round(np.random.default_rng(seed).uniform(-1, 1, (10, 3)), 1) * [1, 1, 0]
    k = len(corners)
    triangles, face = triangulate(np.array([0, k]), np.array(corners), points)
    assert len(triangles) == k - 2 and set(triangles.ravel()) <= set(corners)


def test_the_command_says_so_in_one_line_for_such_a_polygon_in_a_file(tmp_path, capsys):
    from perlin_warp.cli import main

    points = comb(EAR_CLIP_CORNERS // 4 + 1)
    src = tmp_path / "comb.obj"
    src.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in points) + "f " + " ".join(map(str, range(1, len(points) + 1)))
                   + "\n")
    assert main(["displace", str(src), str(tmp_path / "out.obj"), "--device", "cpu"]) == 0
    err = capsys.readouterr().err
    said = [line for line in err.splitlines() if "no fan triangulates" in line]
    assert len(said) == 1 and said[0].startswith("perlin-warp: warning: 1 polygon of over 16384 corners"), err
    assert "PolygonWarning" not in err
