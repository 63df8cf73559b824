"""Faces a displacement turns over (perlin_warp.folds) and the CLI's warning of them."""

import os
import re

import numpy as np
import pytest
import trimesh
from meshes_for_tests import icosphere

from perlin_warp.cli import main
from perlin_warp.folds import fold_scales, folds

DATA = os.path.join(os.path.dirname(__file__), "..", "data")


def _face_normals(vertices, faces):
    v = np.asarray(vertices, dtype=np.float64)
    return np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]])


def test_a_squeeze_along_x_turns_each_face_over_where_its_normal_says():
    # x -> (1 - 2 s) x maps a face normal (nx, ny, nz) to (nx, (1 - 2s) ny, (1 - 2s) nz): its component
    # along the old one is 1 - 2s (1 - nx^2), zero at s = 1 / (2 (1 - nx^2)).
    vertices, faces = icosphere(3)
    moved = vertices * np.array([-1.0, 1.0, 1.0])  # s = 1
    scales, folded = fold_scales(vertices, moved, faces)
    n = _face_normals(vertices, faces)
    nx2 = n[:, 0] ** 2 / (n * n).sum(1)
    np.testing.assert_allclose(scales, 1.0 / (2.0 * (1.0 - nx2)), rtol=1e-9)
    np.testing.assert_array_equal(folded, (1.0 - 2.0 * (1.0 - nx2) < 0).astype(np.int8))
    assert folds(vertices, moved, faces).count == int(folded.sum()) > 0


def test_the_first_fold_scale_is_where_a_random_displacement_first_turns_a_face_over():
    vertices, faces = icosphere(2)
    offsets = np.random.default_rng(5).normal(scale=0.3, size=vertices.shape)
    scales, folded = fold_scales(vertices, vertices + offsets, faces)
    base = _face_normals(vertices, faces)

    def along(s):  # each face's displaced normal, along its base normal (unnormalised)
        return (_face_normals(vertices + s * offsets, faces) * base).sum(1)

    np.testing.assert_array_equal(folded, (along(1.0) < 0).astype(np.int8))
    finite = np.isfinite(scales)
    assert finite.any() and (~finite).any()
    for f in np.flatnonzero(finite)[:40]:
        s = scales[f]
        grid = np.linspace(0.0, s, 50)[1:-1]
        g = [along(x)[f] for x in grid]
        assert min(g) > 0  # positive up to its scale
        assert abs(along(s)[f]) <= 1e-9 * np.abs(base[f]).sum() + 1e-12  # and zero there
    assert folds(vertices, vertices + offsets, faces).safe_scale == scales.min()


def test_slivers_never_count():
    # A sliver (height 1/10^4 of its length, a T-junction's) turns over when its apex moves a hair sideways.
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.5, 1e-4, 0], [2, 0, 0], [1.5, 1e-4, 0.0]], float)
    faces = np.array([[0, 1, 2], [1, 4, 5]])  # a proper triangle, then the sliver
    moved = vertices.copy()
    moved[5, 1] -= 3e-4  # the sliver's apex through its base
    moved[2, 0] += 3.0  # the proper one sheared, not turned over
    scales, folded = fold_scales(vertices, moved, faces)
    assert folded.tolist() == [0, 0] and scales[1] == np.inf
    moved[2] = [0.2, -1.0, 0.0]  # the proper one through its base: counted
    assert folds(vertices, moved, faces).count == 1


def _run(*argv):
    return main([str(a) for a in argv])


def _turned_over(before, after):
    a = trimesh.load(before, process=False, force="mesh")
    b = trimesh.load(after, process=False, force="mesh")
    return int(((_face_normals(a.vertices, a.faces) * _face_normals(b.vertices, b.faces)).sum(1) < 0).sum())


def test_the_cli_says_when_faces_turn_over_and_its_amplitude_turns_none(tmp_path, capsys):
    spider = os.path.join(DATA, "spider.obj")  # thin legs: the default amplitude pushes them through themselves
    out = tmp_path / "default.obj"
    assert _run("displace", spider, out, "--device", "cpu") == 0
    err = capsys.readouterr().err
    found = re.search(r"warning: (\d+) of (\d+) triangles turned over .* at --amplitude (\S+) or nearer 0 none do", err)
    assert found, err
    assert int(found.group(1)) == _turned_over(spider, out) > 0  # the count is what the file shows
    safe = tmp_path / "safe.obj"
    assert _run("displace", spider, safe, "--device", "cpu", "--amplitude", found.group(3)) == 0
    assert "turned over" not in capsys.readouterr().err
    assert _turned_over(spider, safe) == 0
    bump = tmp_path / "bump.obj"
    assert _run("displace", spider, bump, "--device", "cpu", "--bump") == 0  # positions kept: nothing turns
    assert "turned over" not in capsys.readouterr().err


@pytest.mark.parametrize("change, words", [
    (lambda v, f: (v, v * 1.1, np.array([[0, 1, 10**8]])), "vertex 100000000"),  # (read past the end: a crash)
    (lambda v, f: (v, v * 1.1, np.array([[0, 1, -5]])), "vertex -5"),
    (lambda v, f: (v, v * 1.1, np.array([[0, 1, 2**32 + 2]])), "vertex 4294967298"),  # (was narrowed to 2)
    (lambda v, f: (v, v[:10] * 1.1, f), "shape (10, 3)"),
    (lambda v, f: (v, np.where(np.arange(len(v))[:, None] == 0, np.nan, -v), f), "NaN"),
    (lambda v, f: (v, v, np.hstack([f, f[:, :1]])), "shape (m, 3)"),
    (lambda v, f: (v, v, f.astype(np.float64)), "integer"),
    (lambda v, f: (v[:, :2], v[:, :2], f), "base_vertices must have shape (n, 3)"),
])
def test_bad_input_is_one_value_error_naming_it(change, words):
    # folds() is public: its kernel reads the indices it is given, so they are checked first.
    vertices, faces = icosphere(1)
    with pytest.raises(ValueError, match=re.escape(words)):
        folds(*change(vertices, faces))
