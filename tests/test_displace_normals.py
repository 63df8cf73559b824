"""Analytic normals are exact: identity, height fields, spheres, vector maps; geometric ones converge."""

import os

import numpy as np
import pytest
import warp as wp
from map_normals import angles_deg, difference_normals
from meshes_for_tests import grid_plane, icosphere

import perlin_warp as pw
from perlin_warp import Noise, bump, displace, sample, vertex_normals


NOISE = Noise(frequency=1.3, octaves=3, seed=2)


@pytest.mark.parametrize("direction", ["normal", "z", (1.0, 2.0, 2.0), "vector"])
@pytest.mark.parametrize("normals", ["analytic", "geometric"])
def test_zero_amplitude_is_the_identity(device, direction, normals):
    vertices, faces = icosphere(2)
    out = displace((vertices, faces, vertices), NOISE, amplitude=0.0, direction=direction, normals=normals, device=device)
    np.testing.assert_array_equal(out.vertices, vertices)
    np.testing.assert_array_equal(out.height, 0.0)
    if normals == "analytic":
        # The given normals (here the exact ones) come back, to float32 rounding.
        np.testing.assert_allclose(out.normals, vertices, atol=1e-6)
    else:
        np.testing.assert_array_equal(out.normals, vertex_normals(vertices, faces, device=device))


def test_height_field_normals_are_exact(device):
    vertices, faces = grid_plane()
    A = 0.3
    out = displace((vertices, faces), NOISE, amplitude=A, direction="z", antialias=False, device=device)
    h, g = sample(vertices, NOISE, device=device)
    expected = np.stack([-A * g[:, 0], -A * g[:, 1], np.ones(len(vertices))], axis=1)
    expected /= np.linalg.norm(expected, axis=1, keepdims=True)
    np.testing.assert_allclose(out.normals, expected, atol=1e-6)
    np.testing.assert_allclose(out.vertices[:, 2], A * h, atol=1e-7)
    np.testing.assert_array_equal(out.vertices[:, :2], vertices[:, :2])
    np.testing.assert_allclose(out.height, A * h, atol=1e-7)


def test_tilted_direction_normals_match_finite_differences_of_the_map(device):
    # p(u, v) on the plane, F = p + A h(p) d: the normal is the cross product of dF/du, dF/dv.
    vertices, faces = grid_plane(24)
    d = np.array([1.0, -2.0, 2.0]) / 3.0
    A, eps = 0.25, 1e-4
    out = displace((vertices, faces), NOISE, amplitude=A, direction=tuple(d * 5), antialias=False, device=device)

    def F(p):
        return p + A * sample(p, NOISE, gradient=False, device=device)[:, None].astype(np.float64) * d

    assert np.percentile(angles_deg(out.normals, difference_normals(F, vertices, eps)), 99) < 0.05


def test_vector_displacement_normals_match_finite_differences_of_the_map(device):
    vertices, faces = grid_plane(24)
    A, eps = 0.2, 1e-4
    out = displace((vertices, faces), NOISE, amplitude=A, direction="vector", antialias=False, device=device)
    offsets = out.vertices - vertices
    # the offset field is A h(p) per channel: rebuild it from displace itself at shifted points
    def F(p):
        shifted = displace((p, faces), NOISE, amplitude=A, direction="vector", antialias=False, device=device)
        return shifted.vertices

    assert np.abs(offsets).max() > 0.05  # a real 3D displacement
    assert np.percentile(angles_deg(out.normals, difference_normals(F, vertices, eps)), 99) < 0.1
    # the three channels are different fields
    assert np.corrcoef(offsets.T)[np.triu_indices(3, 1)].__abs__().max() < 0.5


@pytest.mark.parametrize("A", [0.05, 0.2])
def test_sphere_normals_equal_the_closed_form(device, A):
    vertices, faces = icosphere(4)
    noise = Noise(frequency=1.5, octaves=3, seed=4)
    out = displace((vertices, faces, vertices), noise, amplitude=A, antialias=False, device=device)
    h, g = sample(vertices, noise, device=device)
    n = vertices
    grad_s = g - (g * n).sum(1, keepdims=True) * n
    closed = n - A * grad_s / (1 + A * h)[:, None]
    error = angles_deg(out.normals, closed)
    mikkelsen = angles_deg(n - A * grad_s, closed)
    assert np.median(error) < 0.02
    assert np.percentile(error, 99) < 0.1
    # dropping the shape operator (Mikkelsen's bump formula) is clearly worse
    assert np.median(mikkelsen) > 3 * np.median(error)
    np.testing.assert_allclose(np.linalg.norm(out.vertices, axis=1), 1 + A * h, atol=2e-6)


def test_geometric_normals_converge_to_the_analytic_ones(device):
    noise = Noise(frequency=1.0, octaves=2, seed=9)
    errors = []
    for level in (2, 3, 4, 5):
        vertices, faces = icosphere(level)
        analytic = displace((vertices, faces, vertices), noise, amplitude=0.1, antialias=False, device=device)
        geometric = displace((vertices, faces, vertices), noise, amplitude=0.1, normals="geometric", antialias=False, device=device)
        np.testing.assert_array_equal(analytic.vertices, geometric.vertices)
        errors.append(np.median(angles_deg(analytic.normals, geometric.normals)))
    assert all(b < 0.6 * a for a, b in zip(errors, errors[1:])), errors


def test_bump_keeps_positions_and_gives_displace_normals(device):
    vertices, faces = icosphere(3)
    for direction in ("normal", "y", "vector"):
        kwargs = dict(amplitude=0.1, direction=direction, device=device)
        bumped = bump((vertices, faces), NOISE, **kwargs)
        displaced = displace((vertices, faces), NOISE, **kwargs)
        np.testing.assert_array_equal(bumped.vertices, vertices)
        np.testing.assert_array_equal(bumped.normals, displaced.normals)
        np.testing.assert_array_equal(bumped.height, displaced.height)
    baked = bump((vertices, faces), NOISE, amplitude=0.1, normals="geometric", device=device)
    geometric = displace((vertices, faces), NOISE, amplitude=0.1, normals="geometric", device=device)
    np.testing.assert_array_equal(baked.normals, geometric.normals)


def test_midlevel_shifts_the_zero(device):
    vertices, faces = grid_plane(16)
    out = displace((vertices, faces), NOISE, amplitude=0.5, direction="z", midlevel=0.25, antialias=False, device=device)
    h = sample(vertices, NOISE, gradient=False, device=device)
    np.testing.assert_allclose(out.vertices[:, 2], 0.5 * (h - 0.25), atol=1e-7)


def test_vertex_normals_area_and_angle_weighting(device):
    # A vertex shared by one big and one small face at right angles: area
    # weighting leans to the big face, angle weighting (90 deg each) does not.
    vertices = np.array([[0, 0, 0], [4, 0, 0], [0, 4, 0], [0, 0, 1], [1, 0, 0], [0, 1, 0]], dtype=float)
    faces = np.array([[0, 1, 2], [0, 4, 3]])  # z-up face of area 8, y-facing face of area 0.5
    area = vertex_normals(vertices, faces, weighting="area", device=device)[0]
    angle = vertex_normals(vertices, faces, weighting="angle", device=device)[0]
    np.testing.assert_allclose(area, np.array([0, -0.5, 8]) / np.hypot(0.5, 8), atol=1e-6)
    np.testing.assert_allclose(angle, np.array([0, -1, 1]) / np.sqrt(2), atol=1e-6)
    sphere_v, sphere_f = icosphere(3)
    for weighting in ("area", "angle"):
        normals = vertex_normals(sphere_v, sphere_f, weighting=weighting, device=device)
        assert angles_deg(normals, sphere_v).max() < 1.0  # 642 vertices: facets 5 degrees wide


@pytest.mark.parametrize("scale", [1.0, 1e-20, 1e20])
def test_geometric_normals_of_a_huge_displacement_are_its_faces_normals(device, scale):
    # Displaced by 1e12 sizes (the range checks allow 1e18 mean edges), the faces' summed area
    # vectors square past float32's range: they came back as zero normals marked valid.
    v, f = icosphere(3)
    r = displace((v * scale, f), Noise(frequency=1.0 / scale, octaves=3, seed=2), amplitude=1e12 * scale,
                 normals="geometric", device=device)
    moved = np.asarray(r.vertices, dtype=np.float64)
    corners = moved[f]
    area = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])  # (twice the area, along the normal)
    sums = np.zeros_like(moved)
    for k in range(3):
        np.add.at(sums, f[:, k], area)
    np.testing.assert_allclose(np.linalg.norm(r.normals, axis=1), 1.0, atol=1e-6)
    assert angles_deg(r.normals, sums).max() < 1e-3


def test_vertex_normals_on_warp_arrays_stay_on_device(device):
    vertices, faces = icosphere(2)
    wv = wp.array(vertices, dtype=wp.vec3, device=device)
    wf = wp.array(faces.astype(np.int32), dtype=wp.vec3i, device=device)
    normals = vertex_normals(wv, wf)
    assert isinstance(normals, wp.array) and normals.device == wv.device
    np.testing.assert_allclose(normals.numpy(), vertex_normals(vertices, faces, device=device), atol=1e-7)


def test_vertex_normals_check_their_input_as_displace_does(device):
    vertices, faces = icosphere(1)
    wv = wp.array(vertices, dtype=wp.vec3, device=device)
    for bad in (len(vertices), 2**30, -1):  # a bad index read memory it does not own (2**30: a crash)
        wf = wp.array(np.array([[0, 1, bad]], np.int32), dtype=wp.vec3i, device=device)
        with pytest.raises(ValueError, match=f"faces refer to vertex {bad}, but the mesh has {len(vertices)} vertices"):
            vertex_normals(wv, wf)
    holed = vertices.astype(np.float32).copy()
    holed[3, 1] = np.nan
    wf = wp.array(faces.astype(np.int32), dtype=wp.vec3i, device=device)
    with pytest.raises(ValueError, match="vertices has 1 row"):
        vertex_normals(wp.array(holed, dtype=wp.vec3, device=device), wf)
    with pytest.raises(ValueError, match="weld = 'no' is invalid"):
        vertex_normals(vertices, faces, weld="no", device=device)
    for weighting in (["area"], {"area"}, np.array("area")):  # (unhashable ones raised a bare TypeError)
        with pytest.raises(ValueError, match="weighting = .* is invalid: must be one of area, angle"):
            vertex_normals(vertices, faces, weighting=weighting, device=device)
        with pytest.raises(ValueError, match="weighting = .* is invalid"):
            displace((vertices, faces), weighting=weighting, device=device)
    with pytest.raises(ValueError, match="real-valued"):
        vertex_normals(vertices > 0, faces, device=device)
    # No face: every vertex gets (0, 0, 1), as documented, for host and Warp input.
    np.testing.assert_array_equal(vertex_normals(vertices, np.zeros((0, 3), int), device=device),
                                  np.tile([0, 0, 1.0], (len(vertices), 1)))
    none = vertex_normals(wv, wp.empty(0, dtype=wp.vec3i, device=device))
    assert isinstance(none, wp.array) and (none.numpy() == [0, 0, 1]).all()


def test_cpu_results_have_the_same_bits_on_any_core_count(monkeypatch):
    # The scatter's chunk count depends on the mesh alone, so 1, 2, 3 or 16 cores sum in the same order.
    from perlin_warp import _launch

    vertices, faces = icosphere(6)  # 40962 vertices, 81920 faces: enough rows for several chunks
    results = []
    for threads in (1, 2, 3, 16):
        monkeypatch.setattr(_launch, "cpu_threads", lambda threads=threads: threads)
        prepared = pw.prepare((vertices, faces), device="cpu")
        out = pw.displace(prepared, pw.Noise(frequency=2.0, octaves=3), amplitude=0.05, normals="geometric")
        results.append([prepared.normals.numpy(), prepared.shape.numpy(), out.vertices, out.normals])
    for other in results[1:]:
        for a, b in zip(results[0], other):
            np.testing.assert_array_equal(a, b)
    # and they are the right sums: the unit sphere's shape operator is I
    assert abs(np.median(results[0][1][:, 0] + results[0][1][:, 2]) - 2.0) < 0.01


def test_cli_writes_the_same_bytes_on_one_core_and_on_all(tmp_path):
    import subprocess
    import sys

    import trimesh

    if len(os.sched_getaffinity(0)) < 2:
        pytest.skip("needs a machine with 2 cores or more")
    vertices, faces = icosphere(6)
    src = tmp_path / "sphere.ply"
    trimesh.Trimesh(vertices, faces, process=False).export(src)
    script = (
        "import os, sys; cores = int(sys.argv[1]); os.sched_setaffinity(0, set(sorted(os.sched_getaffinity(0))[:cores]));"
        "from perlin_warp.cli import main; sys.exit(main(sys.argv[2:]))"
    )
    outputs = []
    for cores in (1, len(os.sched_getaffinity(0))):
        out = tmp_path / f"out{cores}.ply"
        done = subprocess.run([sys.executable, "-c", script, str(cores), "displace", str(src), str(out), "--device", "cpu",
                               "--normals", "geometric", "-q"], capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr
        outputs.append(out.read_bytes())
    assert outputs[0] == outputs[1]
