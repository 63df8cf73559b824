"""displace() on every mesh kind: same results, inputs untouched, seams welded, data carried over."""

import copy
import gc
import weakref
import warnings

import numpy as np
import pytest
import trimesh
import warp as wp
from meshes_for_tests import grid_plane, icosphere, split_every_face, uv_seamed_sphere

import perlin_warp as pw
from perlin_warp import Noise, displace

NOISE = Noise(frequency=1.7, octaves=4, seed=11)


def test_all_mesh_kinds_give_the_same_result(device):
    pv = pytest.importorskip("pyvista")
    vertices, faces = icosphere(3)
    ref = displace((vertices, faces), NOISE, amplitude=0.1, device=device)
    tri = displace(trimesh.Trimesh(vertices, faces, process=False), NOISE, amplitude=0.1, device=device)
    poly = displace(pv.PolyData.from_regular_faces(vertices, faces), NOISE, amplitude=0.1, device=device)
    warp_in = (wp.array(vertices, dtype=wp.vec3, device=device), wp.array(faces.astype(np.int32), dtype=wp.vec3i, device=device))
    warped = displace(warp_in, NOISE, amplitude=0.1)
    assert isinstance(tri, trimesh.Trimesh) and isinstance(poly, pv.PolyData)
    assert isinstance(warped.vertices, wp.array) and warped.vertices.device == warp_in[0].device
    np.testing.assert_allclose(tri.vertices, ref.vertices, rtol=0, atol=0)
    np.testing.assert_allclose(poly.points, ref.vertices, rtol=0, atol=1e-7)  # pyvista stores float32
    np.testing.assert_allclose(warped.vertices.numpy(), ref.vertices, rtol=0, atol=1e-6)  # float32 sum
    np.testing.assert_array_equal(tri.vertex_normals, ref.normals)
    np.testing.assert_array_equal(poly.point_data["Normals"], ref.normals)
    np.testing.assert_array_equal(warped.normals.numpy(), ref.normals)
    np.testing.assert_array_equal(tri.vertex_attributes["height"], ref.height)
    np.testing.assert_array_equal(poly.point_data["height"], ref.height)
    assert poly.point_data.active_normals_name == "Normals"


def test_inputs_are_never_modified(device):
    pv = pytest.importorskip("pyvista")
    vertices, faces = icosphere(2)
    tri = trimesh.Trimesh(vertices.copy(), faces.copy(), process=False)
    tri.visual = trimesh.visual.TextureVisuals(uv=vertices[:, :2].copy())
    poly = pv.PolyData.from_regular_faces(vertices.copy(), faces.copy())
    poly.point_data["weight"] = np.arange(len(vertices), dtype=float)
    before = (copy.deepcopy(tri.vertices), copy.deepcopy(tri.faces), poly.copy(deep=True))
    tuple_in = (vertices.copy(), faces.copy())
    for mesh in (tri, poly, tuple_in):
        for kwargs in ({}, {"normals": "geometric"}, {"direction": "vector"}, {"subdivide": 1}):
            displace(mesh, NOISE, amplitude=0.1, device=device, **kwargs)
    np.testing.assert_array_equal(tri.vertices, before[0])
    np.testing.assert_array_equal(tri.faces, before[1])
    assert "vertex_normals" not in tri._cache  # we did not make trimesh compute its own
    np.testing.assert_array_equal(poly.points, before[2].points)
    assert set(poly.point_data.keys()) == set(before[2].point_data.keys())
    np.testing.assert_array_equal(tuple_in[0], vertices)


@pytest.mark.parametrize("normals", ["analytic", "geometric"])
def test_seams_stay_closed(device, normals):
    vertices, faces, _ = uv_seamed_sphere()
    out = displace((vertices, faces), NOISE, amplitude=0.15, normals=normals, device=device)
    _, first, inverse = np.unique(vertices, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    assert len(first) < len(vertices)  # the seam and the poles really duplicate positions
    # every vertex equals the first vertex at its position: bit for bit
    np.testing.assert_array_equal(out.vertices, out.vertices[first][inverse])
    np.testing.assert_array_equal(out.normals, out.normals[first][inverse])
    # and without welding the same mesh cracks open
    cracked = displace((vertices, faces), NOISE, amplitude=0.15, normals=normals, weld=False, device=device)
    assert np.abs(cracked.vertices - cracked.vertices[first][inverse]).max() > 1e-3


def test_triangle_soup_is_welded_into_a_smooth_surface(device):
    vertices, faces = icosphere(3)
    soup_v, soup_f = split_every_face(vertices, faces)
    welded = displace((soup_v, soup_f), NOISE, amplitude=0.1, device=device)
    smooth = displace((vertices, faces), NOISE, amplitude=0.1, device=device)
    # Not bit-identical: the soup's normals are summed in another order (float atomics).
    np.testing.assert_allclose(welded.vertices, smooth.vertices[faces.reshape(-1)], atol=1e-7)
    np.testing.assert_allclose(welded.normals, smooth.normals[faces.reshape(-1)], atol=2e-6)


def test_trimesh_uvs_colors_and_attributes_are_carried(device):
    vertices, faces, uv = uv_seamed_sphere()
    mesh = trimesh.Trimesh(vertices, faces, process=False, visual=trimesh.visual.TextureVisuals(uv=uv))
    mesh.vertex_attributes["temperature"] = np.linspace(0, 1, len(vertices))
    out = displace(mesh, NOISE, amplitude=0.1, device=device)
    np.testing.assert_array_equal(out.visual.uv, uv)
    np.testing.assert_array_equal(out.vertex_attributes["temperature"], mesh.vertex_attributes["temperature"])
    np.testing.assert_array_equal(out.faces, faces)
    colored = trimesh.Trimesh(vertices, faces, process=False, vertex_colors=np.tile([10, 20, 30, 255], (len(vertices), 1)))
    np.testing.assert_array_equal(displace(colored, NOISE, amplitude=0.1, device=device).visual.vertex_colors, colored.visual.vertex_colors)


def test_pyvista_polygons_and_data_are_kept(device):
    pv = pytest.importorskip("pyvista")
    plane = pv.Plane(i_resolution=12, j_resolution=9)  # quads, with texture coordinates and normals
    plane.cell_data["cell_id"] = np.arange(plane.n_cells)
    out = displace(plane, NOISE, amplitude=0.05, device=device)
    np.testing.assert_array_equal(out.faces, plane.faces)
    np.testing.assert_array_equal(out.active_texture_coordinates, plane.active_texture_coordinates)
    np.testing.assert_array_equal(out.cell_data["cell_id"], plane.cell_data["cell_id"])
    # pv.Plane's normals are +z: displacement goes along them
    np.testing.assert_array_equal(out.points[:, :2], plane.points[:, :2])
    assert np.abs(out.points[:, 2]).max() > 0.005


def test_pyvista_mixed_polygons_and_strips(device):
    pv = pytest.importorskip("pyvista")
    points = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0], [2, 1, 0], [1.5, 2, 0], [3, 0, 0], [3, 1, 0]], float)
    mesh = pv.PolyData(points, faces=[4, 0, 1, 2, 3, 5, 1, 4, 5, 6, 2], strips=[4, 4, 7, 5, 8])
    out = displace(mesh, NOISE, amplitude=0.1, device=device)
    assert out.n_cells == mesh.n_cells
    np.testing.assert_array_equal(out.faces, mesh.faces)
    np.testing.assert_allclose(np.abs(out.point_data["Normals"][:, 2]), 1.0, atol=0.5)  # upward-ish, all finite
    assert np.isfinite(out.points).all()


def test_degenerate_faces_and_isolated_vertices_stay_finite(device):
    vertices, faces = icosphere(2)
    extra = np.array([[5.0, 5.0, 5.0], [0.0, 0.0, 2.0], [0.0, 0.0, 2.0]])
    vertices = np.concatenate([vertices, extra])
    n = len(vertices)
    faces = np.concatenate([faces, [[n - 2, n - 1, n - 1], [0, 0, 0], [n - 2, n - 1, n - 2]]])  # zero-area faces
    for direction in ("normal", "z", "vector"):
        for normals in ("analytic", "geometric"):
            out = displace((vertices, faces), NOISE, amplitude=0.1, direction=direction, normals=normals, device=device)
            assert np.isfinite(out.vertices).all() and np.isfinite(out.normals).all()
            np.testing.assert_allclose(np.linalg.norm(out.normals, axis=1), 1.0, atol=1e-5)
            if direction == "normal":
                # no normal: not moved, documented fallback normal +z
                np.testing.assert_array_equal(out.vertices[-3:], vertices[-3:])
                np.testing.assert_array_equal(out.normals[-3:], [[0, 0, 1]] * 3)


def test_subdivision_interpolates_uvs_and_keeps_the_shape(device):
    vertices, faces, uv = uv_seamed_sphere(6, 12)
    mesh = trimesh.Trimesh(vertices, faces, process=False, visual=trimesh.visual.TextureVisuals(uv=uv))
    flat = displace(mesh, NOISE, amplitude=0.0, subdivide=2, device=device)
    assert len(flat.faces) == 16 * len(faces)
    np.testing.assert_array_equal(flat.vertices[: len(vertices)], vertices)
    np.testing.assert_array_equal(flat.visual.uv[: len(uv)], uv)
    # Each child's corners are the same affine combination of its parent's
    # corners in UV and in space: UVs interpolated, shape kept (midpoints).
    parents = faces[np.arange(len(flat.faces)) // 16]
    uv_parent = np.concatenate([uv[parents], np.ones(parents.shape + (1,))], axis=2)  # (t, 3, 3)
    uv_child = np.concatenate([flat.visual.uv[flat.faces], np.ones(parents.shape + (1,))], axis=2)
    bary = np.linalg.solve(np.transpose(uv_parent, (0, 2, 1)), np.transpose(uv_child, (0, 2, 1)))  # (t, 3, 3)
    expected = np.einsum("tpc,tpk->tck", bary, vertices[parents])
    np.testing.assert_allclose(flat.vertices[flat.faces], expected, atol=1e-12)
    # Displaced after subdivision: still crack-free at the seam and the poles.
    bumpy = displace(mesh, NOISE, amplitude=0.1, subdivide=2, device=device)
    _, first, inverse = np.unique(flat.vertices, axis=0, return_index=True, return_inverse=True)
    np.testing.assert_array_equal(bumpy.vertices, bumpy.vertices[first][inverse.reshape(-1)])


def test_target_edge_length_subdivides_enough(device):
    vertices, faces = grid_plane(5, size=4.0)  # edges of 1 and sqrt(2)
    prepared = pw.prepare((vertices, faces), target_edge_length=0.2, device=device)
    assert prepared.levels == 3 and prepared.mean_edge_length <= 0.2
    capped = pw.prepare((vertices, faces), target_edge_length=0.001, max_triangles=2000, device=device)
    assert capped.levels == 2 and capped.n_triangles == 32 * 16  # a third level would exceed 2000


def test_antialias_fades_octaves_below_two_edges(device):
    vertices, faces = grid_plane(41, size=4.0)  # edge 0.1 (diagonals 0.14)
    noise = Noise(frequency=1.0, octaves=6)  # wavelengths 1, .5, .25, .125, ...
    prepared = pw.prepare((vertices, faces), device=device)
    weights = pw.octave_weights(noise, prepared.mean_edge_length)
    L = prepared.mean_edge_length
    assert weights[0] == 1.0 and weights[-1] == 0.0
    assert all(w == min(1, max(0, (1 / 2**k - 2 * L) / (2 * L))) for k, w in enumerate(weights))
    # the faded field is the octave sum with those weights: compare to sample() of truncated fields
    faded = displace(prepared, noise, amplitude=1.0, direction="z")
    full = displace(prepared, noise, amplitude=1.0, direction="z", antialias=False)
    assert not np.allclose(faded.height, full.height)
    expected = np.zeros(len(vertices))
    for k, w in enumerate(weights):
        single = Noise(frequency=1.0, octaves=k + 1)
        lower = Noise(frequency=1.0, octaves=k) if k else None
        part = pw.sample(vertices, single, gradient=False, device=device) * single.amplitude_sum
        if lower is not None:
            part -= pw.sample(vertices, lower, gradient=False, device=device) * lower.amplitude_sum
        expected += w * part
    np.testing.assert_allclose(faded.height, expected / noise.amplitude_sum, atol=2e-6)


def test_coarse_mesh_warns(device):
    vertices, faces = icosphere(1)  # edges ~0.6: a wavelength of 0.5 cannot show
    with pytest.warns(pw.CoarseMeshWarning, match="too coarse"):
        displace((vertices, faces), Noise(frequency=2.0), amplitude=0.1, device=device)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        displace((vertices, faces), Noise(frequency=0.2), amplitude=0.1, device=device)
        displace((vertices, faces), Noise(frequency=2.0), amplitude=0.1, antialias=False, device=device)


def test_prepared_mesh_reuse_gives_identical_results(device):
    vertices, faces = icosphere(3)
    prepared = pw.prepare((vertices, faces), device=device)
    a = displace(prepared, NOISE, amplitude=0.1)
    b = displace((vertices, faces), NOISE, amplitude=0.1, device=device)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)


def test_a_source_changed_after_prepare_is_refused_not_mixed_into_the_result():
    # A host mesh's result is rebuilt from its source object: a changed topology would mix two meshes.
    pv = pytest.importorskip("pyvista")
    vertices, faces = icosphere(2)
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    prepared = pw.prepare(mesh, device="cpu")
    first = displace(prepared, NOISE, amplitude=0.1)
    mesh.vertices[0] += 0.5  # positions: the preparation keeps its own copy (documented), still fine
    np.testing.assert_array_equal(displace(prepared, NOISE, amplitude=0.1).vertices, first.vertices)
    mesh.faces[:, [0, 1]] = mesh.faces[:, [1, 0]]  # the winding flipped in place
    with pytest.raises(ValueError, match="trimesh.Trimesh this PreparedMesh was made from has changed since prepare"):
        displace(prepared, NOISE, amplitude=0.1)
    mesh.faces[:, [0, 1]] = mesh.faces[:, [1, 0]]  # and back: as prepared again
    np.testing.assert_array_equal(displace(prepared, NOISE, amplitude=0.1).faces, faces)
    fewer = pw.prepare(mesh, device="cpu")
    mesh.faces = mesh.faces[:10]
    with pytest.raises(ValueError, match="has changed since prepare"):
        pw.bump(fewer, NOISE, amplitude=0.1)
    poly = pv.PolyData.from_regular_faces(vertices, faces)
    prepared = pw.prepare(poly, device="cpu")
    assert displace(prepared, NOISE, amplitude=0.1).n_cells == len(faces)
    poly.copy_from(poly.merge(pv.Sphere(center=(3, 0, 0))))
    with pytest.raises(ValueError, match="pyvista.PolyData this PreparedMesh was made from has changed"):
        displace(prepared, NOISE, amplitude=0.1)


def test_a_prepared_warp_mesh_keeps_its_vertices_when_the_callers_array_changes(device):
    vertices, faces = icosphere(3)
    points = wp.array(vertices, dtype=wp.vec3, device=device)
    triangles = wp.array(faces.astype(np.int32), dtype=wp.vec3i, device=device)
    prepared = pw.prepare((points, triangles))
    before = displace(prepared, NOISE, amplitude=0.1)
    points.assign(wp.array(vertices * [3.0, 1.0, 1.0], dtype=wp.vec3, device=device))  # the caller's next frame
    for result in (displace(prepared, NOISE, amplitude=0.1), pw.bump(prepared, NOISE, amplitude=0.1)):
        # All of it the mesh as prepared (positions and normals alike), not new positions with old normals.
        np.testing.assert_array_equal(result.normals.numpy(), before.normals.numpy())
    np.testing.assert_array_equal(displace(prepared, NOISE, amplitude=0.1).vertices.numpy(), before.vertices.numpy())
    np.testing.assert_array_equal(pw.bump(prepared, NOISE, amplitude=0.1).vertices.numpy(), vertices.astype(np.float32))


def test_a_stale_trimesh_hash_record_before_prepare_does_not_refuse_an_unchanged_mesh():
    # Faces edited through a plain numpy view leave trimesh's record of their hash stale: prepare() hashes them.
    mesh = trimesh.creation.icosphere(subdivisions=2)
    _ = mesh.face_normals  # (trimesh records the faces' hash)
    np.asarray(mesh.faces)[:] = np.asarray(mesh.faces)[:, [0, 2, 1]]
    prepared = pw.prepare(mesh, device="cpu")
    _ = mesh.faces[:, 0]  # a read that marks trimesh's record out of date
    np.testing.assert_array_equal(displace(prepared, NOISE, amplitude=0.1).faces, mesh.faces)


def test_per_face_data_out_of_step_and_data_removed_after_prepare_are_handled():
    pv = pytest.importorskip("pyvista")
    vertices, faces = icosphere(2)
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    mesh.face_attributes["short"] = np.arange(len(faces) - 5)  # trimesh allows it; no face can be mapped
    mesh.face_attributes["good"] = np.arange(len(faces))
    with pytest.warns(pw.SubdivisionWarning, match="face attribute 'short': its length differs from the number of faces"):
        out = displace(mesh, NOISE, amplitude=0.1, subdivide=1, device="cpu")
    assert "short" not in out.face_attributes
    np.testing.assert_array_equal(out.face_attributes["good"], np.repeat(np.arange(len(faces)), 4))
    poly = pv.PolyData.from_regular_faces(vertices, faces)
    poly.point_data["temp"] = np.arange(len(vertices), dtype=float)
    prepared = pw.prepare(poly, subdivide=1, device="cpu")
    poly.point_data.remove("temp")  # the preparation interpolated it already: the result still has it
    out = displace(prepared, NOISE, amplitude=0.1)
    np.testing.assert_array_equal(out.point_data["temp"][:len(vertices)], np.arange(len(vertices)))


def test_scale_relative_defaults(device):
    # The same call gives the same relative bumps on a 2 cm and a 3 km sphere.
    vertices, faces = icosphere(5)
    heights = []
    for scale in (0.01, 1.0, 1500.0):
        out = displace((vertices * scale, faces), device=device)
        relative = out.height / (2 * np.sqrt(3) * scale)  # over the bounding-box diagonal
        assert 4e-3 < np.abs(relative).max() <= 0.02
        heights.append(relative)
    np.testing.assert_allclose(heights[0], heights[1], atol=1e-6)
    np.testing.assert_allclose(heights[2], heights[1], atol=1e-6)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"direction": "sideways"}, "direction"),
        ({"direction": (0, 0, 0)}, "direction"),
        ({"direction": (1, np.nan, 0)}, "direction"),
        ({"direction": (True, False, False)}, r"direction = \(True, False, False\) is invalid.*not bools"),
        ({"direction": [1.0, True, 0.5]}, r"direction = .* is invalid.*not bools"),
        ({"direction": np.array([0, 0, 1], dtype=bool)}, "not bools"),
        ({"direction": [[1.0, True, 0.0]]}, "not bools"), ({"direction": (np.array(True), 0, 1)}, "not bools"),
        ({"normals": "smooth"}, "normals"),
        ({"amplitude": np.nan}, "amplitude"),
        ({"amplitude": "1"}, "amplitude"),
        ({"midlevel": np.inf}, "midlevel"),
        ({"weighting": "cotan"}, "weighting"),
        ({"subdivide": -1}, "subdivide"),
        ({"subdivide": 1, "target_edge_length": 0.1}, "either"),
        ({"target_edge_length": -1.0}, "target_edge_length"),
        ({"device": "cuda:9"}, "not available"),
    ],
)
def test_bad_options_raise_one_clear_error(kwargs, message):
    vertices, faces = icosphere(1)
    with pytest.raises(ValueError, match=message):
        displace((vertices, faces), NOISE, **kwargs)


@pytest.mark.parametrize(
    "mesh, message",
    [
        ((np.zeros((4, 3)), np.zeros((0, 3), dtype=int)), "no faces"),
        ((np.array([[0, 0, 0], [1, 0, np.nan], [0, 1, 0]]), np.array([[0, 1, 2]])), "NaN"),
        ((np.zeros((3, 3)), np.array([[0, 1, 3]])), "vertex 3"),
        ((np.zeros((3, 2)), np.array([[0, 1, 2]])), r"shape \(n, 3\)"),
        ((np.zeros((3, 3)), np.array([[0.0, 1.0, 2.0]])), "integer"),
        ((np.zeros((3, 3)), np.array([[0, 1, 2]]), np.zeros((2, 3))), "normals"),
        # Finite in float64, infinite in the kernels' float32.
        ((np.array([[0, 0, 0], [-1e39, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]])), r"reach 1e\+39, beyond float32"),
    ],
)
def test_bad_meshes_raise_one_clear_error(mesh, message):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the one message, not a numpy warning on the way to it
        with pytest.raises(ValueError, match=message):
            displace(mesh, NOISE, device="cpu")


def test_unsupported_objects_raise_type_error():
    with pytest.raises(TypeError, match="trimesh.Trimesh"):
        displace("bunny.obj")


def test_cpu_and_cuda_agree():
    if not wp.is_cuda_available():
        pytest.skip("no CUDA device here")
    vertices, faces = icosphere(4)
    for direction in ("normal", "z", "vector"):
        cpu = displace((vertices, faces), NOISE, amplitude=0.1, direction=direction, device="cpu")
        gpu = displace((vertices, faces), NOISE, amplitude=0.1, direction=direction, device="cuda:0")
        np.testing.assert_allclose(gpu.vertices, cpu.vertices, atol=1e-6)
        np.testing.assert_allclose(gpu.normals, cpu.normals, atol=1e-5)


def test_cuda_results_repeat_bit_for_bit_and_agree_with_the_cpu():
    # CUDA gathers in a fixed order (no float atomics, no deterministic mode): every run gives the same bits.
    if not wp.is_cuda_available():
        pytest.skip("no CUDA device here")
    vertices, faces = uv_seamed_sphere(rings=24, segments=48)[:2]
    runs = []
    for _ in range(3):
        prepared = pw.prepare((vertices, faces), device="cuda:0")
        runs.append([prepared.normals.numpy(), prepared.shape.numpy(),
                     displace(prepared, NOISE, amplitude=0.1, normals="geometric").normals,
                     displace(prepared, NOISE, amplitude=0.1).normals])
    for other in runs[1:]:
        for a, b in zip(runs[0], other):
            np.testing.assert_array_equal(a, b)
    cpu = displace((vertices, faces), NOISE, amplitude=0.1, device="cpu")
    np.testing.assert_allclose(runs[0][3], cpu.normals, atol=1e-5)


def test_warp_input_path_makes_no_host_copies(device, monkeypatch):
    # wp.array in -> wp.array out: no array bigger than a few scalars may come to the host
    # (the mean edge length and the bounding box are read back as 1-3 numbers).
    vertices, faces = icosphere(3)
    points = wp.array(vertices, dtype=wp.vec3, device=device)
    triangles = wp.array(faces.astype(np.int32), dtype=wp.vec3i, device=device)
    real_numpy = wp.array.numpy

    def guarded(self):
        assert self.size <= 3, f"host copy of a {self.shape} {self.dtype} array"
        return real_numpy(self)

    monkeypatch.setattr(wp.array, "numpy", guarded)
    monkeypatch.setattr(np, "asarray", _no_warp_arrays(np.asarray))
    for kwargs in ({}, {"normals": "geometric"}, {"direction": "vector"}, {"subdivide": 1}):
        out = displace((points, triangles), NOISE, amplitude=0.1, **kwargs)
        assert all(isinstance(a, wp.array) and a.device == points.device for a in (out.vertices, out.normals, out.height))
    bumped = pw.bump((points, triangles), NOISE, amplitude=0.1)
    assert isinstance(bumped.normals, wp.array)


def _no_warp_arrays(asarray):
    def checked(a, *args, **kwargs):
        assert not (isinstance(a, wp.array) and a.size > 3), "np.asarray of a wp.array"
        return asarray(a, *args, **kwargs)

    return checked


def test_tuple_results_hand_back_the_input_faces_and_never_alias_the_input_vertices():
    vertices, faces = icosphere(2)
    faces = faces.astype(np.int64)
    before = vertices.copy()
    result = pw.displace((vertices, faces), pw.Noise(frequency=2.0, octaves=2, seed=1), amplitude=0.1, device="cpu")
    assert result.faces is faces  # never changed by displacement: not copied
    assert not np.shares_memory(result.vertices, vertices)
    np.testing.assert_array_equal(vertices, before)


def test_a_prepared_mesh_keeps_int32_warp_faces_alive(device):
    # (m, 3) int32 faces are viewed as wp.vec3i by pointer, which owns nothing: the prepared mesh
    # must hold the caller's array (it keeps the input mesh).
    vertices, faces = icosphere(2)
    points = wp.array(vertices, dtype=wp.vec3, device=device)
    triangles = wp.array(faces.astype(np.int32), dtype=wp.int32, device=device)
    alive = weakref.ref(triangles)
    prepared = pw.prepare((points, triangles))
    del triangles
    gc.collect()
    assert alive() is not None
    np.testing.assert_array_equal(prepared.triangles.numpy(), faces)
    del prepared
    gc.collect()
    assert alive() is None


def test_trimesh_results_carry_trimeshs_own_content_hashes_and_still_notice_changes():
    # The result's vertex and face hashes are handed over without trimesh's copy of every byte: they must
    # be exactly what trimesh computes, and a change to the result must still drop its cached normals.
    from trimesh import caching

    vertices, faces = icosphere(3)
    hashed = trimesh.Trimesh(vertices, faces, process=False)
    hashed.faces.__hash__()  # a trimesh that hashed its faces already: the result's copy takes that value
    for source in (trimesh.Trimesh(vertices, faces, process=False), hashed):
        result = displace(source, NOISE, amplitude=0.05, device="cpu")
        for array in (result.vertices, result.faces):
            assert array._dirty_hash is False
            assert array.__hash__() == caching.hash_fast(np.asarray(array).tobytes(order="C"))  # hash() would fold it
    given = np.array(result.vertex_normals, copy=True)
    assert "vertex_normals" in result._cache.cache
    result.vertices[0] += 0.5  # trimesh marks the array modified and rehashes at the next cache use
    assert result.vertices.__hash__() == caching.hash_fast(np.asarray(result.vertices).tobytes(order="C"))
    assert not np.array_equal(result.vertex_normals, given)  # recomputed by trimesh from the new geometry


def test_trimesh_results_hold_the_normals_trimeshs_own_setter_would_keep():
    # The result's normals are filed in trimesh's cache directly (the setter's pass over them only logs):
    # what the setter would keep, float64, and still dropped when the mesh changes.
    vertices, faces = icosphere(3)
    result = displace(trimesh.Trimesh(vertices, faces, process=False), NOISE, amplitude=0.05, device="cpu")
    kept = result._cache.cache["vertex_normals"]
    through_setter = trimesh.Trimesh(np.array(result.vertices), np.array(result.faces), process=False)
    through_setter.vertex_normals = np.array(kept, dtype=np.float32)
    assert kept.dtype == np.float64 and kept.flags.c_contiguous
    np.testing.assert_array_equal(through_setter.vertex_normals, kept)
    np.testing.assert_array_equal(result.vertex_normals, kept)
    result.faces = result.faces[::-1].copy()
    assert "vertex_normals" not in result._cache  # (the check rehashes the data)


def test_trimesh_results_are_hashed_without_a_copy_of_their_arrays(monkeypatch):
    from trimesh import caching

    def copy_refused(self, *args, **kwargs):
        raise AssertionError("TrackedArray.tobytes: a full copy of the array just to hash it")

    vertices, faces = icosphere(3)
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    monkeypatch.setattr(caching.TrackedArray, "tobytes", copy_refused)
    result = displace(mesh, NOISE, amplitude=0.05, device="cpu")
    assert result.vertex_normals.shape == (len(vertices), 3)


def test_polygon_indices_beyond_int32_are_refused_not_wrapped(device):
    vertices, faces = icosphere(3)
    quads = np.concatenate([faces, faces[:, :1]], axis=1)  # (m, 4): fan-triangulated
    quads[3, 3] = 2**32 + 5  # int32 would make it 5, a valid vertex
    with pytest.raises(ValueError, match=f"faces refer to vertex {2**32 + 5}"):
        pw.prepare((vertices, quads), device=device)


def test_pyvista_indices_beyond_int32_are_refused_not_wrapped():
    pv = pytest.importorskip("pyvista")
    points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [2, 0, 0], [0, 2, 0]], float)
    mesh = pv.PolyData(points, faces=np.array([3, 0, 1, 2, 3, 1, 3, 2**32 + 5], np.int64))
    with pytest.raises(ValueError, match=f"faces refer to vertex {2**32 + 5}"):
        pw.displace(mesh, pw.Noise(frequency=1.0), amplitude=0.1, device="cpu")


@pytest.mark.parametrize("dtype", ["int8", "int16", ">i4", "int64", "uint8", "uint32"])
@pytest.mark.parametrize("n", [5, 127, 128, 129, 300])
def test_face_indices_of_any_integer_type_are_checked_against_the_vertex_count(dtype, n):
    from perlin_warp.meshes import _check_indices

    top = min(n, int(np.iinfo(dtype).max) + 1)  # the indices this type can hold below n
    faces = (np.arange(30).reshape(10, 3) % top).astype(dtype)
    _check_indices(faces, n)  # all in range
    bad_values = [n, -1, int(np.iinfo(dtype).min), int(np.iinfo(dtype).max)]
    for bad in bad_values:
        if not (bad < 0 or bad >= n) or not np.iinfo(dtype).min <= bad <= np.iinfo(dtype).max:
            continue  # in range, or not representable in this type
        broken = faces.copy()
        broken[4, 2] = bad
        with pytest.raises(ValueError, match=f"faces refer to vertex {bad}, but the mesh has {n} vertices"):
            _check_indices(broken, n)
        with pytest.raises(ValueError, match=f"faces refer to vertex {bad}"):
            _check_indices(broken[:, ::-1], n)  # not contiguous


def _explicit_triangle_cells(faces):
    """A vtkCellArray of triangles with explicit (stored) offsets, as VTK before 9.6 always kept them."""
    from vtkmodules.util.numpy_support import numpy_to_vtk
    from vtkmodules.vtkCommonDataModel import vtkCellArray

    offsets = numpy_to_vtk(np.arange(0, 3 * len(faces) + 1, 3, dtype=np.int64), deep=True)
    connectivity = numpy_to_vtk(np.ascontiguousarray(faces, dtype=np.int64).reshape(-1), deep=True)
    cells = vtkCellArray()
    cells.SetData(offsets, connectivity)
    return cells


@pytest.mark.parametrize("offsets", ["as pyvista builds them", "explicit"])
def test_pyvista_triangles_read_the_same_as_the_same_tuple(offsets):
    pv = pytest.importorskip("pyvista")
    from perlin_warp.meshes import read_mesh

    vertices, faces = icosphere(2)
    mesh = pv.PolyData.from_regular_faces(vertices, faces)
    if offsets == "explicit":
        mesh.SetPolys(_explicit_triangle_cells(faces))
    info = read_mesh(mesh)
    np.testing.assert_array_equal(info.triangles, faces)
    assert info.triangles.dtype == np.int32 and info.triangle_face is None
    np.testing.assert_array_equal(pw.displace(mesh, NOISE, amplitude=0.05, device="cpu").points,
                                  pw.displace((mesh.points, faces), NOISE, amplitude=0.05, device="cpu").vertices)


def test_pyvista_vertex_cells_before_the_triangles_keep_their_cell_data_through_subdivision():
    pv = pytest.importorskip("pyvista")
    vertices, faces = icosphere(1)
    mesh = pv.PolyData.from_regular_faces(vertices, faces)
    mesh.verts = np.array([1, 0, 1, 5])  # two vertex cells: cell ids 0 and 1, the triangles 2 ..
    mesh.cell_data["cell_id"] = np.arange(mesh.n_cells)
    with pytest.warns(pw.SubdivisionWarning, match="cell kind 'vertices'"):
        out = pw.displace(mesh, NOISE, amplitude=0.05, device="cpu", subdivide=1)
    # Each input triangle becomes 4, in order; each keeps its cell's data (vertex cells are not surface).
    np.testing.assert_array_equal(out.cell_data["cell_id"], 2 + np.repeat(np.arange(len(faces)), 4))


def test_pyvista_polygons_of_under_three_points_are_said_to_be_left_out_by_a_subdivision():
    pv = pytest.importorskip("pyvista")
    points = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 0.5, 1.0]])
    mesh = pv.PolyData(points, faces=[2, 0, 1, 3, 0, 1, 4])  # a 2-point polygon, then a triangle
    mesh.cell_data["id"] = np.array([7, 8])
    with pytest.warns(pw.SubdivisionWarning, match="cell kind 'polygons of under 3 points'"):
        out = pw.displace(mesh, NOISE, amplitude=0.05, subdivide=1, device="cpu")
    np.testing.assert_array_equal(out.cell_data["id"], [8, 8, 8, 8])


def test_a_rebuilt_result_shares_no_data_with_its_input():
    # A subdivided (or split) result is built anew: arrays and materials it carries are copies.
    pv = pytest.importorskip("pyvista")
    from PIL import Image

    vertices, faces = icosphere(2)
    poly = pv.PolyData.from_regular_faces(vertices, faces)
    poly.field_data["run"] = np.arange(5.0)
    out = pw.displace(poly, NOISE, amplitude=0.05, subdivide=1, device="cpu")
    out.field_data["run"][0] = 99.0
    assert poly.field_data["run"][0] == 0.0
    tri = trimesh.Trimesh(vertices, faces, process=False)
    tri.visual = trimesh.visual.TextureVisuals(uv=vertices[:, :2], material=trimesh.visual.material.SimpleMaterial(
        image=Image.new("RGB", (4, 4))))
    for options in ({"subdivide": 1}, {"crease_angle": 20}):
        out = pw.displace(tri, NOISE, amplitude=0.05, device="cpu", **options)
        out.visual.material.image.putpixel((0, 0), (255, 0, 0))
        assert tri.visual.material.image.getpixel((0, 0)) == (0, 0, 0)


def test_a_crease_split_that_splits_nothing_keeps_the_topology_and_its_data():
    vertices, faces = icosphere(3)
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    mesh.vertex_attributes["selected"] = np.arange(len(vertices)) % 2 == 0  # (a new topology cannot carry bools)
    with warnings.catch_warnings():
        warnings.simplefilter("error", pw.SubdivisionWarning)
        out = pw.displace(mesh, NOISE, amplitude=0.05, crease_angle=60, device="cpu")  # a smooth sphere
    assert len(out.vertices) == len(vertices)
    np.testing.assert_array_equal(out.faces, faces)
    np.testing.assert_array_equal(out.vertex_attributes["selected"], mesh.vertex_attributes["selected"])
    np.testing.assert_array_equal(out.vertices, pw.displace(mesh, NOISE, amplitude=0.05, device="cpu").vertices)
    with pytest.warns(pw.SubdivisionWarning, match="'selected'"):  # a cube's edges do split
        cube = trimesh.creation.box()
        cube.vertex_attributes["selected"] = np.ones(len(cube.vertices), bool)
        assert len(pw.displace(cube, NOISE, amplitude=0.05, crease_angle=60, device="cpu").vertices) > 8


def test_pyvista_triangle_indices_out_of_range_are_refused():
    pv = pytest.importorskip("pyvista")
    vertices, faces = icosphere(1)
    bad = faces.copy()
    bad[3, 2] = len(vertices)
    mesh = pv.PolyData.from_regular_faces(vertices, faces)
    mesh.SetPolys(_explicit_triangle_cells(bad))
    with pytest.raises(ValueError, match=f"faces refer to vertex {len(vertices)}"):
        pw.displace(mesh, NOISE, amplitude=0.05, device="cpu")


@pytest.mark.parametrize("options", [{}, {"subdivide": 1}, {"crease_angle": 30.0}], ids=["copy", "subdivided", "creased"])
def test_pyvista_active_roles_survive_a_rebuilt_polydata(options):
    # A subdivided (or creased) result is a new PolyData: its UVs were carried but no longer marked as the UVs.
    pv = pytest.importorskip("pyvista")
    plane = pv.Plane(i_resolution=4, j_resolution=4).triangulate()
    plane.point_data["elevation"] = plane.points[:, 0]
    plane.point_data.active_scalars_name = "elevation"
    plane.cell_data["part"] = np.arange(plane.n_cells)
    plane.cell_data.active_scalars_name = "part"
    out = pw.displace(plane, pw.Noise(frequency=2.0, seed=1), amplitude=0.05, device="cpu", **options)
    assert out.point_data.active_texture_coordinates_name == plane.point_data.active_texture_coordinates_name
    assert out.point_data.active_scalars_name == "elevation" and out.cell_data.active_scalars_name == "part"
    assert out.point_data.active_normals_name == "Normals"


@pytest.mark.parametrize("call", ["displace", "prepare", "vertex_normals"])
def test_ragged_vertex_or_face_lists_are_named_in_the_message(call):
    # numpy's own "inhomogeneous shape" message named neither the array nor the fix.
    run = {"displace": lambda v, f: pw.displace((v, f), device="cpu"), "prepare": lambda v, f: pw.prepare((v, f)),
           "vertex_normals": lambda v, f: pw.vertex_normals(v, f, device="cpu")}[call]
    with pytest.raises(ValueError, match=r"^vertices must be an \(n, 3\) array of numbers: its rows have different"):
        run([[0, 0, 0], [1, 0, 0], [0, 1]], [[0, 1, 2]])
    with pytest.raises(ValueError, match=r"^faces must be .*its rows have different lengths"):
        run([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2], [0, 1]])


def test_strided_int32_warp_faces_are_refused_for_being_strided():
    vertices, faces = icosphere(1)
    wide = wp.array(np.hstack([faces, faces]).astype(np.int32), dtype=wp.int32, device="cpu")
    points = wp.array(vertices.astype(np.float32), dtype=wp.vec3, device="cpu")
    with pytest.raises(ValueError, match=r"must be contiguous \(this one is a strided view\)"):
        pw.displace((points, wide[:, :3]), NOISE, amplitude=0.05)
    np.testing.assert_array_equal(pw.displace((points, wide[:, :3].contiguous()), NOISE, amplitude=0.05).vertices.numpy(),
                                  pw.displace((vertices.astype(np.float32), faces), NOISE, amplitude=0.05,
                                              device="cpu").vertices)
