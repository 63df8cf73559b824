"""Hard edges: split normals at creases, positions welded, smooth surfaces untouched."""

import numpy as np
import pytest
import trimesh
import warp as wp
from map_normals import angles_deg, difference_normals
from meshes_for_tests import icosphere, split_every_face

import perlin_warp as pw

NOISE = pw.Noise(frequency=1.3, octaves=2, seed=3)


def welded_cube():
    mesh = trimesh.creation.box(extents=(2.0, 2.0, 2.0))
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


def fine_cube(n=6):
    """A welded cube whose faces are n x n grids (every face flat, 90 degree edges)."""
    mesh = trimesh.creation.box(extents=(2.0, 2.0, 2.0))
    mesh = mesh.subdivide_to_size(2.0 / n)
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


def face_normal_at(vertices, faces):
    """Unit normal of every face, independent of perlin_warp."""
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    n = np.cross(b - a, c - a)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


@pytest.mark.parametrize("split_input", [False, True])
def test_cube_keeps_its_faces_flat_shaded(device, split_input):
    vertices, faces = welded_cube()
    if split_input:
        vertices, faces = split_every_face(vertices, faces)
    out = pw.displace((vertices, faces), NOISE, amplitude=0.0, crease_angle=30.0, device=device)
    # every output corner's normal is its face's normal, and positions of coincident vertices agree
    corner_normals = out.normals[out.faces.reshape(-1)]
    expected = np.repeat(face_normal_at(vertices, faces), 3, axis=0)
    np.testing.assert_allclose(corner_normals, expected, atol=1e-6)
    # 8 corners x 3 sides: a welded cube is split into 24 vertices; a triangle soup stays as it is
    assert len(out.vertices) == (len(vertices) if split_input else 24)
    np.testing.assert_array_equal(out.vertices[: len(vertices)], vertices)
    # without creases every corner of the cube shares one slanted normal
    smooth = pw.displace((vertices, faces), NOISE, amplitude=0.0, device=device)
    assert np.abs(smooth.normals).max(axis=1).max() < 0.95


@pytest.mark.parametrize("level", [3, 6])  # (6: 81,920 faces, which the CPU scatters in two chunks)
def test_smooth_surfaces_are_untouched_bit_for_bit(device, level):
    vertices, faces = icosphere(level)
    plain = pw.displace((vertices, faces), NOISE, amplitude=0.1, device=device)
    creased = pw.displace((vertices, faces), NOISE, amplitude=0.1, crease_angle=40.0, device=device)
    assert len(creased.vertices) == len(vertices)
    np.testing.assert_array_equal(creased.vertices, plain.vertices)
    np.testing.assert_array_equal(creased.normals, plain.normals)
    np.testing.assert_array_equal(creased.faces, faces)


def test_displaced_crease_normals_match_differences_of_the_map(device):
    # Each copy of a crease vertex moves along the vertex's smooth normal d; its normal is the normal of
    # its own (flat) side under that map F(q) = q + A h(q) d, differentiated in float64 along the side.
    vertices, faces = fine_cube()
    A, eps = 0.15, 1e-4
    prepared = pw.prepare((vertices, faces), crease_angle=30.0, device=device)
    out = pw.displace(prepared, NOISE, amplitude=A, antialias=False)
    smooth = prepared.normals.numpy().astype(np.float64)
    source = prepared.crease.source.numpy()
    # one corner of each output vertex: its face tells the side; compared where the vertex lies on a crease
    # (elsewhere the smooth normal applies, curvature of the direction field included)
    first = prepared.crease.first_corner.numpy()
    on_crease = prepared.crease.split.numpy()[np.maximum(first, 0)] == 1
    has = (first >= 0) & on_crease
    assert has.sum() > 50
    side = face_normal_at(vertices, faces)[first[has] // 3]
    p = vertices[source[has]]
    d = smooth[source[has]]
    t1 = np.cross(side, np.where(np.abs(side[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]]))
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(side, t1)

    def F(q):
        return q + A * pw.sample(q, NOISE, gradient=False, device=device).astype(np.float64)[:, None] * d

    angles = angles_deg(out.normals[has], difference_normals(F, p, eps, t1, t2))
    assert np.percentile(angles, 99) < 0.05
    # off the creases: exactly the smooth result
    plain = pw.displace((vertices, faces), NOISE, amplitude=A, antialias=False, device=device)
    off = (first >= 0) & ~on_crease
    np.testing.assert_array_equal(out.normals[off], plain.normals[source[off]])
    # positions stay welded: copies of a vertex moved by the same offset
    moved_by_source = {}
    for i, s in enumerate(source):
        moved_by_source.setdefault(int(s), out.vertices[i])
        np.testing.assert_array_equal(out.vertices[i], moved_by_source[int(s)])


def test_geometric_normals_split_at_creases_too(device):
    vertices, faces = fine_cube(4)
    out = pw.displace((vertices, faces), NOISE, amplitude=0.0, normals="geometric", crease_angle=30.0, device=device)
    corner_normals = out.normals[out.faces.reshape(-1)]
    np.testing.assert_allclose(corner_normals, np.repeat(face_normal_at(vertices, faces), 3, axis=0), atol=1e-6)


def test_kinds_out_and_bump_with_creases(device):
    vertices, faces = welded_cube()
    tri = pw.displace(trimesh.Trimesh(vertices, faces, process=False), NOISE, amplitude=0.05, crease_angle=30.0,
                      device=device)
    ref = pw.displace((vertices, faces), NOISE, amplitude=0.05, crease_angle=30.0, device=device)
    assert len(tri.vertices) == 24 and len(tri.faces) == 12
    np.testing.assert_array_equal(tri.vertex_normals, ref.normals)
    mesh = (wp.array(vertices, dtype=wp.vec3, device=device), wp.array(faces.astype(np.int32), dtype=wp.vec3i, device=device))
    prepared = pw.prepare(mesh, crease_angle=30.0)
    first = pw.displace(prepared, NOISE, amplitude=0.05)
    assert first.vertices.shape == (24,) and first.faces.shape == (12,)
    again = pw.displace(prepared, pw.Noise(frequency=2.0, seed=9), amplitude=0.05, out=first)
    assert again.vertices.ptr == first.vertices.ptr
    np.testing.assert_allclose(again.normals.numpy(), pw.displace(prepared, pw.Noise(frequency=2.0, seed=9),
                                                                  amplitude=0.05).normals.numpy(), atol=0)
    bumped = pw.bump((vertices, faces), NOISE, amplitude=0.05, crease_angle=30.0, device=device)
    np.testing.assert_array_equal(bumped.vertices, vertices[[*range(8)] + list(pw.prepare(
        (vertices, faces), crease_angle=30.0, device=device).crease.source.numpy()[8:])])
    np.testing.assert_array_equal(bumped.normals, ref.normals)


@pytest.mark.parametrize("angle", [0, 180, -5, np.nan, "sharp"])
def test_bad_crease_angles(angle):
    vertices, faces = welded_cube()
    with pytest.raises(ValueError, match="crease_angle"):
        pw.displace((vertices, faces), NOISE, crease_angle=angle, device="cpu")


@pytest.mark.parametrize("direction", ["z", "vector", "curl"])
def test_other_directions_keep_a_cube_flat_shaded_at_zero_amplitude(device, direction):
    vertices, faces = welded_cube()
    out = pw.displace((vertices, faces), NOISE, amplitude=0.0, direction=direction, crease_angle=30.0, device=device)
    corner_normals = out.normals[out.faces.reshape(-1)]
    np.testing.assert_allclose(corner_normals, np.repeat(face_normal_at(vertices, faces), 3, axis=0), atol=1e-6)
    smooth = pw.displace((vertices, faces), NOISE, amplitude=0.05, direction=direction, crease_angle=30.0,
                         device=device)
    assert np.isfinite(smooth.normals).all() and len(smooth.vertices) == 24


@pytest.mark.parametrize("radius", [1e-9, 1e-12])
def test_a_tiny_smooth_part_of_a_large_mesh_is_not_split(device, radius):
    # Its faces' unit normals square edges of 1e-10 of the scale and less twice: that underflowed float32,
    # every face had no normal, and every edge of the part counted as a crease (flat facets).
    small_vertices, small_faces = icosphere(3)
    big_vertices, big_faces = icosphere(2)
    vertices = np.concatenate([small_vertices * radius, big_vertices + [3.0, 0.0, 0.0]])
    faces = np.concatenate([small_faces, big_faces + len(small_vertices)])
    out = pw.displace((vertices, faces), NOISE, amplitude=0.0, crease_angle=60, device=device)
    assert len(out.vertices) == len(vertices)  # no edge of either sphere bends by 60 degrees
