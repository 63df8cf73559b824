"""Weld groups' corners and members: both grouping methods equal a plain numpy construction."""

import numpy as np
import pytest
import warp as wp
from meshes_for_tests import uv_seamed_sphere

from perlin_warp.adjacency import corner_groups, member_groups
from perlin_warp.topology import weld_map


def expected_groups(keys: np.ndarray, n_groups: int):
    # Group g: the item indices with key g, in increasing order.
    order = np.argsort(keys, kind="stable")
    offsets = np.searchsorted(keys[order], np.arange(n_groups + 1), side="left")
    return offsets, order


@pytest.fixture
def seamed(device):
    vertices, faces = uv_seamed_sphere(rings=12, segments=20)[:2]
    points = wp.array(vertices.astype(np.float32), dtype=wp.vec3, device=device)
    triangles = wp.array(faces.astype(np.int32), dtype=wp.vec3i, device=device)
    return faces, points, triangles, weld_map(points)


@pytest.mark.parametrize("method", ["sort", "count"])
def test_corner_groups_list_each_weld_groups_corners_in_order(device, seamed, method):
    faces, points, triangles, rep = seamed
    reps = rep.numpy()
    assert len(np.unique(reps)) < len(reps)  # the seam is welded: some groups have several members
    groups = corner_groups(triangles, rep, method)
    offsets, items = expected_groups(reps[faces.reshape(-1)], len(reps))
    np.testing.assert_array_equal(groups.offsets.numpy(), offsets)
    np.testing.assert_array_equal(groups.items.numpy(), items)


@pytest.mark.parametrize("method", ["sort", "count"])
def test_member_groups_list_each_weld_group(device, seamed, method):
    _, _, _, rep = seamed
    reps = rep.numpy()
    groups = member_groups(rep, method)
    offsets, items = expected_groups(reps, len(reps))
    np.testing.assert_array_equal(groups.offsets.numpy(), offsets)
    np.testing.assert_array_equal(groups.items.numpy(), items)
    # a representative's group is its whole weld group, the others are empty
    sizes = np.diff(offsets)
    assert sizes.sum() == len(reps) and np.all(sizes[reps != np.arange(len(reps))] == 0)


def test_no_triangles_give_empty_groups(device):
    rep = wp.array(np.arange(5, dtype=np.int32), dtype=int, device=device)
    triangles = wp.empty(0, dtype=wp.vec3i, device=device)
    for method in ("sort", "count"):
        groups = corner_groups(triangles, rep, method)
        np.testing.assert_array_equal(groups.offsets.numpy(), np.zeros(6, dtype=np.int32))
        assert groups.items.shape[0] == 0
