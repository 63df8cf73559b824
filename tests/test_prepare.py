"""prepare(): welding, fixed-order gathers, device input checks, scale-free thresholds, trimesh's cached normals."""

import os
import warnings

import numpy as np
import pytest
import trimesh
import warp as wp
from meshes_for_tests import icosphere, split_every_face, uv_seamed_sphere

import perlin_warp as pw
from perlin_warp import _launch, normals, weld

NOISE = pw.Noise(frequency=1.3, octaves=3, seed=5)


def _kernel_keys(points: np.ndarray) -> np.ndarray:
    """The weld's own 32-bit position keys, straight from its kernel."""
    n = len(points)
    pts = wp.array(points, dtype=wp.vec3, device="cpu")
    keys = wp.empty(2 * n, dtype=wp.uint32, device="cpu")
    order = wp.empty(2 * n, dtype=int, device="cpu")
    _launch.launch_rows(weld._position_keys, n, [pts, wp.uint32(0xFFFFFFFF), _launch.ROW_OFFSET], [keys, order],
                        pts.device)
    return keys.numpy()[:n]


def test_weld_groups_exact_positions_even_when_keys_collide():
    rng = np.random.default_rng(1)
    candidates = rng.random((300_000, 3)).astype(np.float32)
    keys = _kernel_keys(candidates)
    unique, counts = np.unique(keys, return_counts=True)
    colliding = np.flatnonzero(np.isin(keys, unique[counts > 1]))
    assert len(colliding) >= 4, "no key collisions among the candidates: enlarge the sample"
    # Each colliding position three times, interleaved with the others, plus -0.0 vs +0.0.
    points = np.concatenate([candidates[colliding]] * 3 + [[[0.0, -0.0, 1.0], [-0.0, 0.0, 1.0], [0.0, 0.0, 2.0]]])
    points = points[rng.permutation(len(points))].astype(np.float32)
    device_points = wp.array(points, dtype=wp.vec3, device="cpu")
    # Independent truth: the smallest index of each exact position (with -0.0 == 0.0).
    _, first, inverse = np.unique(points + np.float32(0.0), axis=0, return_index=True, return_inverse=True)
    truth = first[inverse.reshape(-1)]
    np.testing.assert_array_equal(weld.weld_map(device_points).numpy(), truth)
    np.testing.assert_array_equal(weld.sorted_weld_map(device_points).numpy(), truth)  # what CUDA runs
    # The CPU's hash table, on any number of blocks (cores), and with a table barely larger than the
    # distinct positions: long probe chains, slots shared by many positions.
    slot_bits = int(len(first) - 1).bit_length() + 1
    for blocks in (1, 2, 4, 16):
        for bits in (None, slot_bits):
            rep = weld.table_weld_map(device_points, slot_bits=bits, blocks=blocks)
            np.testing.assert_array_equal(rep.numpy(), truth, err_msg=f"blocks={blocks}, slot_bits={bits}")


def test_a_full_hash_table_block_falls_back_to_the_sort():
    points = np.random.default_rng(2).random((5000, 3)).astype(np.float32)
    points = np.concatenate([points, points[::7]])
    device_points = wp.array(points, dtype=wp.vec3, device="cpu")
    # 4096 slots in 4 blocks for 5000 distinct positions: some block must fill.
    assert weld.table_weld_map(device_points, slot_bits=12, blocks=4) is None
    assert weld.table_weld_map(device_points, slot_bits=32) is None  # beyond int32 slots: the sort's job
    for blocks in (0, 3, -2):
        with pytest.raises(ValueError, match="power of two"):
            weld.table_weld_map(device_points, blocks=blocks)
    _, first, inverse = np.unique(points, axis=0, return_index=True, return_inverse=True)
    np.testing.assert_array_equal(weld.weld_map(device_points).numpy(), first[inverse.reshape(-1)])


def _cpu_mesh(vertices, faces):
    device = wp.get_device("cpu")
    points = wp.array(vertices, dtype=wp.vec3, device=device)
    triangles = wp.array(faces.astype(np.int32), dtype=wp.vec3i, device=device)
    return points, triangles, weld.weld_map(points)


@pytest.mark.parametrize("weighting", ["area", "angle"])
def test_cuda_gathers_equal_the_cpu_scatters(weighting):
    # The gather path (what CUDA runs) against the scatter path (what the CPU runs), both on the CPU here.
    vertices, faces, _ = uv_seamed_sphere(rings=16, segments=32)
    vertices = vertices * np.array([1.0, 0.7, 1.3])
    points, triangles, rep = _cpu_mesh(vertices, faces)
    adjacency = normals.corner_adjacency(triangles, rep)
    scattered, valid_s = normals.geometric_normals(points, triangles, rep, weighting, inv_scale=0.4)
    gathered, valid_g = normals.geometric_normals(points, triangles, rep, weighting, inv_scale=0.4, adjacency=adjacency)
    np.testing.assert_allclose(gathered.numpy(), scattered.numpy(), atol=1e-6)
    np.testing.assert_array_equal(valid_g.numpy(), valid_s.numpy())
    shape_s = normals.shape_operator(points, scattered, triangles, rep, inv_scale=0.4).numpy()
    shape_g = normals.shape_operator(points, scattered, triangles, rep, inv_scale=0.4, adjacency=adjacency).numpy()
    np.testing.assert_allclose(shape_g, shape_s, rtol=1e-5, atol=1e-5)
    given = wp.array(np.random.default_rng(0).normal(size=vertices.shape), dtype=wp.vec3, device="cpu")
    avg_s, _ = normals.averaged_normals(given, rep)
    avg_g, _ = normals.averaged_normals(given, rep, normals.weld_members(rep))
    np.testing.assert_allclose(avg_g.numpy(), avg_s.numpy(), atol=1e-6)
    # welded copies at the seam share their normals bit for bit on both paths
    r = rep.numpy()
    seam = r != np.arange(len(r))
    for result in (scattered, gathered, avg_g):
        np.testing.assert_array_equal(result.numpy()[seam], result.numpy()[r[seam]])


@pytest.mark.parametrize("faces_kept", [1, 23, 24, 25, 71, 200])
def test_the_blocked_fit_scatter_takes_every_face_once(monkeypatch, faces_kept):
    # The CPU fit scatter takes 24 faces a thread, in chunks of the face list; face counts around a block and
    # three chunks that start inside blocks, against the gather (each vertex's corners, one vertex at a time).
    monkeypatch.setattr(_launch, "_MIN_ROWS_PER_THREAD", 5)
    monkeypatch.setattr(_launch, "MAX_SCATTER_THREADS", 3)
    vertices, faces, _ = uv_seamed_sphere(rings=10, segments=14)
    vertices = vertices + np.random.default_rng(faces_kept).normal(scale=0.03, size=vertices.shape)
    points, triangles, rep = _cpu_mesh(vertices, faces[:faces_kept])
    normal_field = wp.array(_unit(np.random.default_rng(1).normal(size=vertices.shape)), dtype=wp.vec3, device="cpu")
    adjacency = normals.corner_adjacency(triangles, rep)
    scattered = normals.shape_operator(points, normal_field, triangles, rep, inv_scale=0.4).numpy()
    gathered = normals.shape_operator(points, normal_field, triangles, rep, inv_scale=0.4, adjacency=adjacency).numpy()
    assert np.abs(gathered).max() > 0.1  # (random normals: every used vertex gets a large fit)
    np.testing.assert_allclose(scattered, gathered, rtol=1e-4, atol=1e-4 * np.abs(gathered).max())


def _unit(v):
    return (v / np.linalg.norm(v, axis=1, keepdims=True)).astype(np.float32)


def test_corner_adjacency_lists_each_group_in_ascending_order():
    vertices, faces = split_every_face(*icosphere(1))
    points, triangles, rep = _cpu_mesh(vertices, faces)
    groups = normals.corner_adjacency(triangles, rep)
    items, first, end = groups.items.numpy(), groups.first.numpy(), groups.end.numpy()
    r = rep.numpy()
    corner_rep = r[faces.reshape(-1)]
    for v in np.unique(r):
        expected = np.flatnonzero(corner_rep == v)  # ascending corner ids of the group
        np.testing.assert_array_equal(items[first[v]:end[v]], expected)


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda v, f: (v, np.where(f == 7, len(v), f)), "faces refer to vertex"),
        (lambda v, f: (v, np.where(f == 7, -1, f)), "faces refer to vertex -1"),
        (lambda v, f: (np.where(np.arange(len(v))[:, None] == 3, np.nan, v), f), "NaN"),
    ],
)
def test_device_inputs_are_checked_on_the_device(device, change, message):
    vertices, faces = icosphere(2)
    bad_v, bad_f = change(vertices, faces)
    with pytest.raises(ValueError, match=message):
        pw.displace((bad_v, bad_f), NOISE)  # host arrays: the reference message
    mesh = (wp.array(bad_v, dtype=wp.vec3, device=device), wp.array(bad_f.astype(np.int32), dtype=wp.vec3i, device=device))
    with pytest.raises(ValueError, match=message):
        pw.displace(mesh, NOISE)
    with pytest.raises(ValueError, match=message):
        pw.prepare(mesh)


def test_nan_normals_on_the_device_are_refused(device):
    vertices, faces = icosphere(2)
    bad = vertices.copy()
    bad[5] = np.nan
    mesh = tuple(wp.array(a, dtype=wp.vec3, device=device) for a in (vertices,)) + (
        wp.array(faces.astype(np.int32), dtype=wp.vec3i, device=device), wp.array(bad, dtype=wp.vec3, device=device))
    with pytest.raises(ValueError, match="normals has 1 row"):
        pw.displace(mesh, NOISE)


@pytest.mark.parametrize("scale", [1e-7, 1e-3, 1e3, 1e7])
def test_scaling_the_mesh_scales_the_result(device, scale):
    # displace(s * mesh) == s * displace(mesh) when the noise and amplitude scale too: nothing absolute inside.
    vertices, faces = icosphere(3)
    vertices = vertices * np.array([1.0, 0.8, 1.2])
    noise = pw.Noise(frequency=1.3, octaves=3, seed=5)
    scaled_noise = pw.Noise(frequency=1.3 / scale, octaves=3, seed=5)
    for kwargs in ({}, {"normals": "geometric"}, {"direction": "z"}):
        unit = pw.displace((vertices, faces), noise, amplitude=0.1, device=device, **kwargs)
        big = pw.displace((vertices * scale, faces), scaled_noise, amplitude=0.1 * scale, device=device, **kwargs)
        np.testing.assert_allclose(big.vertices / scale, unit.vertices, rtol=0, atol=2e-5)
        np.testing.assert_allclose(big.height / scale, unit.height, rtol=0, atol=2e-5)
        np.testing.assert_allclose(big.normals, unit.normals, rtol=0, atol=2e-4)
    prepared = pw.prepare((vertices * scale, faces), device=device)
    assert prepared.normals_valid.numpy().all()
    # S scales like 1 / length; compare its basis-free trace and determinant (the tangent basis may
    # flip where n_z crosses 0 on a last-bit change of the normal).
    shapes = [prepared.shape.numpy() * scale, pw.prepare((vertices, faces), device=device).shape.numpy()]
    trace = [s[:, 0] + s[:, 2] for s in shapes]
    det = [s[:, 0] * s[:, 2] - s[:, 1] ** 2 for s in shapes]
    np.testing.assert_allclose(trace[0], trace[1], rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(det[0], det[1], rtol=1e-4, atol=1e-4)


@pytest.mark.parametrize("radius", [1e-3, 1e-5, 1e-6])
def test_a_tiny_part_of_a_large_mesh_gets_its_curvature(device, radius):
    # A sphere of radius r has S = I / r. Beside a unit sphere 5 units away its edges are ~1e-8 of the
    # scale at r = 1e-6: the shape fit's raw determinant (their cube) underflowed float32 and gave NaN.
    big_vertices, big_faces = icosphere(2)
    small_vertices, small_faces = icosphere(4)
    vertices = np.concatenate([big_vertices + [5.0, 0.0, 0.0], small_vertices * radius])
    faces = np.concatenate([big_faces, small_faces + len(big_vertices)])
    shape = pw.prepare((vertices, faces), device=device).shape.numpy()
    assert np.isfinite(shape).all()
    small = shape[len(big_vertices):] * radius
    alone = pw.prepare((small_vertices, small_faces), device=device).shape.numpy()
    # Basis-free trace and determinant: the same as the sphere's own at unit size (float32 rounding of
    # its positions beside the big one), and 2 and 1 on average (the icosphere's discretisation).
    for part in (small, alone):
        assert abs(np.mean(part[:, 0] + part[:, 2]) - 2.0) < 5e-3
    trace = [s[:, 0] + s[:, 2] for s in (small, alone)]
    det = [s[:, 0] * s[:, 2] - s[:, 1] ** 2 for s in (small, alone)]
    np.testing.assert_allclose(trace[0], trace[1], rtol=0, atol=1e-4)
    np.testing.assert_allclose(det[0], det[1], rtol=0, atol=1e-4)


@pytest.mark.parametrize("weighting", ["area", "angle"])
@pytest.mark.parametrize("radius", [1e-9, 1e-12, 1e-15])
def test_a_tiny_part_of_a_large_mesh_gets_its_normals_and_its_displacement(device, weighting, radius):
    # Edges of 1e-11 of the scale and less: the face test and the normals' lengths square them twice,
    # which underflowed float32 (such faces counted as degenerate: normal (0, 0, 1), nothing displaced).
    big_vertices, big_faces = icosphere(2)
    small_vertices, small_faces = icosphere(3)
    vertices = np.concatenate([big_vertices + [5.0, 0.0, 0.0], small_vertices * radius])
    faces = np.concatenate([big_faces, small_faces + len(big_vertices)])
    n = len(big_vertices)
    normals = pw.vertex_normals(vertices, faces, weighting=weighting, device=device)[n:]
    assert np.degrees(np.arccos(np.clip((normals * small_vertices).sum(1), -1, 1))).max() < 1.0  # radial
    noise = pw.Noise(frequency=1.5 / radius, octaves=2, seed=3)
    kwargs = dict(amplitude=0.1 * radius, antialias=False, weighting=weighting, device=device)
    together = pw.displace((vertices, faces), noise, **kwargs)
    alone = pw.displace((small_vertices * radius, small_faces), noise, **kwargs)
    assert np.abs(alone.height).max() > 0.01 * radius
    np.testing.assert_allclose(together.height[n:], alone.height, rtol=0, atol=1e-6 * radius)
    np.testing.assert_allclose(together.normals[n:], alone.normals, rtol=0, atol=1e-5)


def test_a_stray_vertex_far_away_changes_nothing(device):
    # One vertex no face uses, 1e11 away: it sets the scale, and the sphere's edges are 1e-11 of it.
    # (It also made the precision warning say the sphere's positions round by 79% of an edge.)
    vertices, faces = icosphere(3)
    with_stray = np.concatenate([vertices, [[1e11, 0.0, 0.0]]])
    noise = pw.Noise(frequency=2.0, octaves=3, seed=1)
    alone = pw.displace((vertices, faces), noise, amplitude=0.1, antialias=False, device=device)
    with warnings.catch_warnings():
        # Only the stray vertex's own position rounds (by 0.008): nothing drawn, nothing to warn of.
        warnings.simplefilter("error", pw.PrecisionWarning)
        stray = pw.displace((with_stray, faces), noise, amplitude=0.1, antialias=False, device=device)
    np.testing.assert_allclose(stray.height[:-1], alone.height, rtol=0, atol=1e-6)
    np.testing.assert_allclose(stray.normals[:-1], alone.normals, rtol=0, atol=1e-5)


@pytest.mark.parametrize("offset", [0.0, 100.0, 1e4], ids=["at-origin", "100-away", "1e4-away"])
def test_reading_trimesh_normals_does_not_change_the_result(offset):
    # (Away from the origin float32's rounding of the positions had made the estimate look given.)
    vertices, faces = icosphere(3)
    vertices = vertices * np.array([1.0, 0.6, 1.4]) + np.array([offset, 0.0, 0.0])
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    before = pw.displace(mesh, NOISE, amplitude=0.1, weighting="area", device="cpu")
    _ = mesh.vertex_normals  # trimesh computes and caches its estimate
    assert "vertex_normals" in mesh._cache
    after = pw.displace(mesh, NOISE, amplitude=0.1, weighting="area", device="cpu")
    np.testing.assert_array_equal(after.vertices, before.vertices)
    np.testing.assert_array_equal(after.vertex_normals, before.vertex_normals)
    # normals the mesh was given are still used
    radial = vertices - [offset, 0.0, 0.0]
    given = trimesh.Trimesh(vertices, faces, vertex_normals=radial / np.linalg.norm(radial, axis=1)[:, None],
                            process=False)
    with_given = pw.displace(given, NOISE, amplitude=0.1, device="cpu")
    assert np.abs(with_given.vertices - before.vertices).max() > 1e-4


def test_reading_trimesh_normals_at_knife_edges_does_not_change_the_result():
    # The Wuson has vertices whose face normals nearly cancel (a thin fin at x = 0): float32's rounding
    # of the positions moves the estimate there by up to 8e-4, and every normal of the result had
    # changed (some flipped) once mesh.vertex_normals had been read.
    path = os.path.join(os.path.dirname(__file__), "..", "data", "WusonOBJ.obj")
    source = trimesh.load(path, process=False, force="mesh")  # (force="mesh": without the file's vn)
    vertices, faces = np.array(source.vertices), np.array(source.faces)
    fresh, read = (trimesh.Trimesh(vertices, faces, process=False) for _ in range(2))
    _ = read.vertex_normals
    # The estimate handed over as normals (as a file written by trimesh holds them): no face angles in the
    # cache to recompute it from, so the float32 estimate decides, and the float64 one at the knife edges.
    handed = trimesh.Trimesh(vertices, faces, vertex_normals=np.array(read.vertex_normals), process=False)
    assert "face_angles" in read._cache.cache and "face_angles" not in handed._cache.cache
    results = [pw.displace(m, NOISE, amplitude=0.05, device="cpu") for m in (fresh, read, handed)]
    for result in results[1:]:
        np.testing.assert_array_equal(result.vertices, results[0].vertices)
        np.testing.assert_array_equal(result.vertex_normals, results[0].vertex_normals)
    # The float64 re-check is trimesh's own estimate (an independent computation, to float64 rounding).
    from perlin_warp.meshes import _angle_weighted_normals

    np.testing.assert_allclose(_angle_weighted_normals(vertices, faces, np.arange(len(vertices))),
                               read.vertex_normals, rtol=0, atol=1e-10)
    # Normals that differ from the estimate at one knife-edge vertex only are given normals, and used.
    given = np.array(read.vertex_normals)
    worst = int(np.argmax(np.abs(pw.vertex_normals(vertices, faces, weighting="angle", weld=False) - given).max(axis=1)))
    given[worst] = -given[worst]
    edited = trimesh.Trimesh(vertices, faces, vertex_normals=given, process=False)
    assert not np.array_equal(pw.displace(edited, NOISE, amplitude=0.05, device="cpu").vertices, results[0].vertices)


def test_prepared_mesh_type_hints_resolve_without_the_crease_kernels():
    import typing

    from perlin_warp.crease_split import CreaseSplit

    hints = typing.get_type_hints(pw.PreparedMesh)  # what documentation and validation tools call
    assert hints["crease"] == CreaseSplit | None
