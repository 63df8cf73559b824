"""Clear answers at the edges: devices, attribute names, colours, silence on stdout."""

import os
import subprocess
import sys

import numpy as np
import pytest
import trimesh
from meshes_for_tests import icosphere

import perlin_warp as pw
from perlin_warp.cli import main

NOISE = pw.Noise(frequency=1.3, octaves=2, seed=4)
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_prepared_mesh_takes_device_auto():
    prepared = pw.prepare(icosphere(2))
    out = pw.displace(prepared, NOISE, amplitude=0.05, device="auto")
    np.testing.assert_array_equal(out.vertices, pw.displace(prepared, NOISE, amplitude=0.05).vertices)


def test_users_own_height_is_kept_and_ours_named_apart():
    vertices, faces = icosphere(2)
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    theirs = np.arange(len(vertices), dtype=np.float64)
    mesh.vertex_attributes["height"] = theirs
    with pytest.warns(UserWarning, match="perlin_warp_height"):
        out = pw.displace(mesh, NOISE, amplitude=0.05, device="cpu")
    np.testing.assert_array_equal(out.vertex_attributes["height"], theirs)
    ours = out.vertex_attributes["perlin_warp_height"]
    np.testing.assert_allclose(ours, pw.displace((vertices, faces), NOISE, amplitude=0.05, device="cpu").height)
    # a result displaced again replaces its own height, silently
    plain = pw.displace(trimesh.Trimesh(vertices, faces, process=False), NOISE, amplitude=0.05, device="cpu")
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        warnings.simplefilter("ignore", pw.CoarseMeshWarning)
        again = pw.displace(plain, NOISE, amplitude=0.05, device="cpu")
    assert "perlin_warp_height" not in again.vertex_attributes
    assert not np.array_equal(again.vertex_attributes["height"], plain.vertex_attributes["height"])


def test_users_own_height_is_kept_in_pyvista_too():
    pv = pytest.importorskip("pyvista")
    vertices, faces = icosphere(2)
    poly = pv.PolyData.from_regular_faces(vertices, faces)
    poly.point_data["height"] = np.ones(len(vertices))
    with pytest.warns(UserWarning, match="perlin_warp_height"):
        out = pw.displace(poly, NOISE, amplitude=0.05, device="cpu")
    np.testing.assert_array_equal(out.point_data["height"], 1.0)
    from perlin_warp.results import result_arrays

    _, _, height = result_arrays(out)
    np.testing.assert_array_equal(height, out.point_data["perlin_warp_height"])


@pytest.mark.parametrize("subdivide, creases", [("0", []), ("1", []), ("0", ["--crease-angle", "30"])])
def test_face_coloured_ply_keeps_its_colours(tmp_path, subdivide, creases):
    mesh = trimesh.creation.icosphere(subdivisions=2)
    colours = np.random.default_rng(0).integers(0, 256, (len(mesh.faces), 4)).astype(np.uint8)
    colours[:, 3] = 255
    mesh.visual.face_colors = colours
    src, out = tmp_path / "c.ply", tmp_path / "o.ply"
    mesh.export(src)
    assert main(["displace", str(src), str(out), "--device", "cpu", "-q", "--subdivide", subdivide, *creases]) == 0
    loaded = trimesh.load(out, process=False)
    assert loaded.visual.kind == "face"
    np.testing.assert_array_equal(loaded.visual.face_colors, np.repeat(colours, 4 ** int(subdivide), axis=0))


def test_the_library_prints_nothing_and_quiet_cli_neither(tmp_path):
    # A library prints nothing but warnings: no Warp banner, no "Module ... load" lines on stdout.
    script = ("import numpy as np, perlin_warp as pw, trimesh; "
              "pw.displace(trimesh.creation.icosphere(subdivisions=2), pw.Noise(octaves=3, seed=1), device='cpu'); "
              "pw.sample(np.zeros((4, 3)), device='cpu')")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([ROOT] + sys.path))
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout == ""
    src = tmp_path / "s.ply"
    trimesh.creation.icosphere(subdivisions=2).export(src)
    done = subprocess.run([sys.executable, "-m", "perlin_warp", "displace", str(src), str(tmp_path / "o.ply"), "-q",
                           "--device", "cpu"], capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0 and done.stdout == "" and done.stderr == "", done.stderr


def test_a_prepared_mesh_keeps_its_weighting(tmp_path):
    vertices, faces = icosphere(2)
    prepared = pw.prepare((vertices, faces), weighting="angle", device="cpu")
    out = pw.displace(prepared, NOISE, amplitude=0.05, normals="geometric")
    fresh = pw.displace((vertices, faces), NOISE, amplitude=0.05, normals="geometric", weighting="angle", device="cpu")
    np.testing.assert_array_equal(out.normals, fresh.normals)
    with pytest.raises(ValueError, match="fixed by prepare"):
        pw.displace(prepared, NOISE, weighting="area")
    src = tmp_path / "s.ply"
    trimesh.Trimesh(vertices, faces, process=False).export(src)
    assert main(["displace", str(src), str(tmp_path / "o.ply"), "--weighting", "angle", "--device", "cpu", "-q"]) == 0


def test_trimesh_objects_without_faces_get_a_type_error_naming_them():
    scene = trimesh.Scene([trimesh.Trimesh(*icosphere(1), process=False)])
    with pytest.raises(TypeError, match="Scene: join its meshes first"):
        pw.displace(scene, NOISE, amplitude=0.05, device="cpu")
    with pytest.raises(TypeError, match="PointCloud: it has no faces"):
        pw.displace(trimesh.PointCloud(icosphere(1)[0]), NOISE, amplitude=0.05, device="cpu")


@pytest.mark.parametrize("option", ["weld", "antialias"])
def test_flags_take_booleans_only(option):
    with pytest.raises(ValueError, match=f"{option} = 'no' is invalid"):
        pw.displace(icosphere(2), NOISE, amplitude=0.05, device="cpu", **{option: "no"})
    pw.displace(icosphere(2), NOISE, amplitude=0.05, device="cpu", **{option: np.bool_(False)})


def test_prepare_refuses_a_weld_that_is_not_a_flag():
    with pytest.raises(ValueError, match="weld = 0 is invalid"):
        pw.prepare(icosphere(2), weld=0, device="cpu")


@pytest.mark.parametrize("value", [float("nan"), 0, -5, "x"])
def test_max_triangles_is_checked_with_a_target_edge_length(value):
    with pytest.raises(ValueError, match="max_triangles"):
        pw.displace(icosphere(2), NOISE, amplitude=0.05, device="cpu", target_edge_length=1e-3, max_triangles=value)


def test_a_prepared_mesh_keeps_its_own_copy_of_the_vertices():
    v, f = icosphere(3)
    reference = pw.displace((v.copy(), f), NOISE, amplitude=0.05, device="cpu")
    prepared = pw.prepare((v, f), device="cpu")
    v += 10.0  # the caller's array changes after prepare(): the preparation must not follow
    again = pw.displace(prepared, NOISE, amplitude=0.05)
    np.testing.assert_array_equal(again.vertices, reference.vertices)
    np.testing.assert_array_equal(again.normals, reference.normals)


def test_out_arrays_that_share_memory_are_refused():
    import warp as wp

    v, f = icosphere(2)
    mesh = (wp.array(v, dtype=wp.vec3, device="cpu"), wp.array(f.astype(np.int32), dtype=wp.vec3i, device="cpu"))
    out = pw.displace(mesh, NOISE, amplitude=0.05)
    n = len(v)
    big = wp.zeros(n + 1, dtype=wp.vec3, device="cpu")
    overlapping = pw.DisplacedMesh(big[0:n], out.faces, big[1:n + 1], out.height)
    with pytest.raises(ValueError, match="no shared memory"):
        pw.displace(mesh, NOISE, amplitude=0.05, out=overlapping)
    apart = pw.DisplacedMesh(wp.zeros(n, dtype=wp.vec3, device="cpu"), out.faces, big[1:n + 1], out.height)
    pw.displace(mesh, NOISE, amplitude=0.05, out=apart)  # separate arrays, one of them a slice: fine


def test_a_complex_mask_is_refused():
    with pytest.raises(ValueError, match="complex128"):
        pw.displace(icosphere(2), NOISE, amplitude=0.05, device="cpu", mask=np.ones(162, dtype=complex))


@pytest.mark.parametrize("edge", [float("nan"), -1.0, float("inf"), 10**400])
def test_octave_weights_refuses_a_bad_edge_length(edge):
    with pytest.raises(ValueError, match="edge_length"):
        pw.octave_weights(NOISE, edge)


def test_pyvista_cell_data_out_of_step_with_the_cells_is_left_behind_on_subdivision():
    pv = pytest.importorskip("pyvista")
    v, f = icosphere(2)
    mesh = pv.PolyData.from_regular_faces(v, f)
    mesh.cell_data["id"] = np.arange(mesh.n_cells)
    mesh.cell_data["kept"] = np.arange(mesh.n_cells) * 2.0
    mesh.strips = np.array([3, 0, 1, 2])  # one more cell: "id" and "kept" are now one short
    with pytest.warns(pw.SubdivisionWarning, match="cell data arrays 'id', 'kept': their lengths differ from the number"):
        out = pw.displace(mesh, NOISE, amplitude=0.05, device="cpu", subdivide=1)
    assert "id" not in out.cell_data and out.n_points > mesh.n_points


def test_subdivision_says_what_it_leaves_out():
    v, f = icosphere(2)
    mesh = trimesh.Trimesh(v, f, process=False)
    mesh.vertex_attributes["label"] = np.array(["a"] * len(v))
    mesh.vertex_attributes["weight"] = np.linspace(0.0, 1.0, len(v))
    with pytest.warns(pw.SubdivisionWarning, match="vertex attribute 'label'"):
        out = pw.displace(mesh, NOISE, amplitude=0.05, device="cpu", subdivide=1)
    assert "weight" in out.vertex_attributes and "label" not in out.vertex_attributes
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", pw.SubdivisionWarning)
        pw.displace(trimesh.Trimesh(v, f, process=False), NOISE, amplitude=0.05, device="cpu", subdivide=1)


def test_octave_weights_takes_noise_as_sample_does():
    assert pw.octave_weights(None, 0.1) == pw.octave_weights(pw.Noise(), 0.1)
    with pytest.raises(TypeError, match="noise must be a perlin_warp.Noise, got dict"):
        pw.octave_weights({}, 0.1)


@pytest.mark.parametrize("diagonal, feature_size", [(1e-200, 1e-200), (1e200, 1e200)])
def test_relative_noise_names_a_wavelength_past_the_float_range(diagonal, feature_size):
    with pytest.raises(ValueError, match=r"feature_size \* diagonal = .* the first octave's wavelength"):
        pw.relative_noise(diagonal, feature_size=feature_size)


@pytest.mark.parametrize("name", ["diagonal", "feature_size"])
def test_relative_noise_names_an_int_past_the_float_range(name):
    with pytest.raises(ValueError, match=rf"^{name} = 1000"):
        pw.relative_noise(**{"diagonal": 1.0, name: 10**400})


def test_timedelta_faces_and_vertices_are_refused_by_name():
    v, f = icosphere(1)
    with pytest.raises(ValueError, match="faces must be an integer array"):
        pw.displace((v, f.astype("m8[s]")), NOISE, amplitude=0.05, device="cpu")
    with pytest.raises(ValueError, match="vertices must be a real-valued"):
        pw.displace((v.astype(np.int64).astype("m8[s]"), f), NOISE, amplitude=0.05, device="cpu")


def test_periodic_noise_is_refused_where_its_cell_index_would_pass_32_bits():
    noise = pw.Noise(period=(3.0, None, None), seed=7)
    near = np.array([[0.0, 0.5, 0.25], [3.0 * 2**28, 0.5, 0.25]])
    values, _ = pw.sample(near, noise, device="cpu")
    assert values[0] == values[1]  # still tiles exactly here
    with pytest.raises(ValueError, match="periodic noise tiles exactly only within"):
        pw.sample(np.array([[3.0 * 2**30, 0.5, 0.25]]), noise, device="cpu")
    pw.sample(np.array([[3.0 * 2**30, 0.5, 0.25]]), pw.Noise(seed=7), device="cpu")  # unperiodic: no such limit


@pytest.mark.parametrize("target", [True, "0.1", 10**400, float("nan")])
def test_target_edge_length_takes_only_a_finite_positive_number(target):
    with pytest.raises(ValueError, match="target_edge_length = .* is invalid: must be a finite number > 0"):
        pw.displace(icosphere(1), NOISE, amplitude=0.05, target_edge_length=target, device="cpu")


def test_ragged_face_rows_in_a_tuple_are_named():
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0.0]])
    with pytest.raises(ValueError, match="faces must be an integer array .*: its rows have different lengths"):
        pw.displace((v, [[0, 1, 2], [0, 2, 3, 1]]), NOISE, amplitude=0.05, device="cpu")


@pytest.mark.parametrize("options", [{"subdivide": 1}, {"crease_angle": 30.0}])
def test_a_material_without_uvs_survives_a_new_topology(options):
    # trimesh TextureVisuals with a material but no UVs came back as default colours after subdivide/crease_angle.
    v, f = icosphere(1)
    mesh = trimesh.Trimesh(v, f, process=False)
    material = trimesh.visual.material.PBRMaterial(baseColorFactor=[255, 0, 0, 255])
    mesh.visual = trimesh.visual.TextureVisuals(material=material)
    out = pw.displace(mesh, NOISE, amplitude=0.05, device="cpu", **options)
    assert isinstance(out.visual, trimesh.visual.TextureVisuals)
    # A copy: an edit of the result's material must not reach the input's.
    assert out.visual.material is not material and isinstance(out.visual.material, trimesh.visual.material.PBRMaterial)
    np.testing.assert_array_equal(out.visual.material.baseColorFactor, [255, 0, 0, 255])


def test_a_crease_split_names_itself_in_the_warning_of_what_it_leaves_out():
    pv = pytest.importorskip("pyvista")
    cube = pv.Cube().triangulate().clean()
    poly = pv.PolyData(np.asarray(cube.points), faces=cube.faces, lines=[2, 0, 1])
    with pytest.warns(pw.SubdivisionWarning, match=r"new topology \(subdivide / target_edge_length / crease_angle\) "
                                                    r"leaves out the cell kind 'lines'"):
        pw.displace(poly, NOISE, amplitude=0.05, crease_angle=30.0, device="cpu")


def test_a_users_own_perlin_warp_height_is_not_written_over_either():
    vertices, faces = icosphere(2)
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    theirs = np.arange(len(vertices), dtype=np.float64)
    mesh.vertex_attributes["height"] = theirs
    mesh.vertex_attributes["perlin_warp_height"] = -theirs
    with pytest.warns(UserWarning, match="'perlin_warp_height_2'"):
        out = pw.displace(mesh, NOISE, amplitude=0.05, device="cpu")
    np.testing.assert_array_equal(out.vertex_attributes["height"], theirs)
    np.testing.assert_array_equal(out.vertex_attributes["perlin_warp_height"], -theirs)
    ours = out.vertex_attributes["perlin_warp_height_2"]
    np.testing.assert_allclose(ours, pw.displace((vertices, faces), NOISE, amplitude=0.05, device="cpu").height)


def test_a_prepared_mesh_takes_its_own_options_again_and_refuses_others_by_name():
    vertices, faces = icosphere(2)
    unwelded = pw.prepare((vertices, faces), weld=False, device="cpu")
    again = pw.displace(unwelded, NOISE, amplitude=0.05, weld=False)  # the same option restated (was refused)
    np.testing.assert_array_equal(again.vertices, pw.displace(unwelded, NOISE, amplitude=0.05).vertices)
    subdivided = pw.prepare((vertices, faces), subdivide=1, max_triangles=10**6, device="cpu")
    pw.displace(subdivided, NOISE, amplitude=0.05, subdivide=1, max_triangles=10**5)  # unread without an edge length
    welded = pw.prepare((vertices, faces), device="cpu")
    for option, message in [({"weld": False}, "weld=False differs from the prepared mesh's True"),
                            ({"subdivide": 2}, "subdivide=2 differs from the prepared mesh's 0"),
                            ({"target_edge_length": 0.1}, "target_edge_length=0.1 differs"),
                            ({"crease_angle": 30.0}, "crease_angle=30.0 differs")]:
        with pytest.raises(ValueError, match=f"^{message}.*fixed by prepare"):
            pw.displace(welded, NOISE, amplitude=0.05, **option)
    with pytest.raises(ValueError, match="max_triangles = 'junk' is invalid"):
        pw.displace(welded, NOISE, amplitude=0.05, max_triangles="junk")
    with pytest.raises(ValueError, match="subdivide=2 differs from the prepared mesh's 1"):
        pw.displace(subdivided, NOISE, subdivide=2)
    edge = welded.mean_edge_length
    by_edge = pw.prepare((vertices, faces), target_edge_length=edge / 3, max_triangles=10**6, device="cpu")
    with pytest.raises(ValueError, match="max_triangles=100 differs from the prepared mesh's 1000000"):
        pw.displace(by_edge, NOISE, max_triangles=100)
    # (prepare() takes one or the other, not both)
    with pytest.raises(ValueError, match=rf"^subdivide={by_edge.levels} cannot be given for a mesh prepared with "
                                         rf"target_edge_length=.* \(its {by_edge.levels} levels came from the edge "
                                         r"length\).*fixed by prepare"):
        pw.displace(by_edge, NOISE, subdivide=by_edge.levels)


@pytest.mark.parametrize("value", ["1", None, 0, float("nan"), True])
def test_max_triangles_is_checked_even_when_no_target_edge_length_uses_it(value):
    vertices, faces = icosphere(1)
    with pytest.raises(ValueError, match="max_triangles = .* is invalid"):
        pw.displace((vertices, faces), NOISE, amplitude=0.05, max_triangles=value, device="cpu")


def test_keyword_mistakes_are_named_by_the_function_called():
    vertices, faces = icosphere(1)
    with pytest.raises(TypeError, match=r"^normal_disagreement\(\) got an unexpected keyword argument 'amplitud'"):
        pw.normal_disagreement((vertices, faces), NOISE, amplitud=0.05, device="cpu")
    with pytest.raises(TypeError, match=r"^relative_noise\(\) sets the frequency .* do not pass frequency="):
        pw.relative_noise(2.0, frequency=3.0)
    assert pw.relative_noise(2.0, feature_size=0.25, octaves=2).frequency == 2.0


@pytest.mark.parametrize("direction", ["normal", "x", "vector", "curl"])
def test_a_zero_displacement_gives_positive_zero_heights_and_the_input_positions(direction):
    # 0 x a negative noise value is -0.0, which a CSV or PLY of the heights would print as "-0".
    vertices, faces = icosphere(3)
    noise = pw.Noise(frequency=0.5, seed=3)
    for options in ({"amplitude": 0.0}, {"amplitude": 0.1, "mask": np.zeros(len(vertices))}):
        result = pw.displace((vertices, faces), noise, direction=direction, **options)
        assert not np.signbit(result.height).any(), options
        np.testing.assert_array_equal(result.height, 0.0)
        np.testing.assert_array_equal(result.vertices, vertices)
    # (a nonzero amplitude still moves vertices both ways: the +0.0 changes only zeros' signs)
    moved = pw.displace((vertices, faces), noise, direction=direction, amplitude=0.1).height
    assert np.count_nonzero(moved < 0) > 0 and np.count_nonzero(moved > 0) > 0


@pytest.mark.parametrize("split", [["--subdivide", "1"], ["--crease-angle", "10"]])
def test_a_ply_with_vertex_and_face_colours_keeps_its_face_colours_through_a_new_topology(tmp_path, split):
    # trimesh keeps one kind of colour (the vertex colours): the face red, green and blue were dropped with a
    # warning that called them more than one number per row.
    mesh = trimesh.creation.icosphere(subdivisions=1)
    rng = np.random.default_rng(1)
    vertex_rgb = rng.integers(0, 256, (len(mesh.vertices), 3))
    face_rgb = rng.integers(0, 256, (len(mesh.faces), 3))
    src, out = tmp_path / "c.ply", tmp_path / "o.ply"
    with open(src, "w") as f:
        f.write(f"ply\nformat ascii 1.0\nelement vertex {len(mesh.vertices)}\nproperty float x\nproperty float y\n"
                "property float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n"
                f"element face {len(mesh.faces)}\nproperty list uchar int vertex_indices\nproperty uchar red\n"
                "property uchar green\nproperty uchar blue\nend_header\n")
        f.writelines("%r %r %r %d %d %d\n" % (*p, *c) for p, c in zip(mesh.vertices.tolist(), vertex_rgb.tolist()))
        f.writelines("3 %d %d %d %d %d %d\n" % (*t, *c) for t, c in zip(mesh.faces.tolist(), face_rgb.tolist()))
    assert main(["displace", str(src), str(out), "--device", "cpu", "-q", "--amplitude", "0", *split]) == 0
    header = open(out, "rb").read().split(b"end_header")[0].decode()
    face_part = header.split("element face")[1]
    assert all(f"property uchar {c}" in face_part for c in ("red", "green", "blue")), header
    # each output triangle lies inside one input face, whose colour it has (independent: trimesh's reader)
    written = trimesh.load(out, process=False)
    raw = written.metadata["_ply_raw"]["face"]["data"]
    got = np.column_stack([raw[c] for c in ("red", "green", "blue")])
    centroids = np.asarray(written.vertices)[np.asarray(written.faces)].mean(axis=1)
    inside = mesh.vertices[mesh.faces].mean(axis=1)
    parent = np.array([np.argmin(np.linalg.norm(inside - c, axis=1)) for c in centroids])
    np.testing.assert_array_equal(got, face_rgb[parent])


@pytest.mark.parametrize("extra, weld", [("repeated corner", True), ("coincident corner", True),
                                         ("coincident corner", False)])
def test_faces_of_two_corners_at_one_place_change_nothing(device, extra, weld):
    # Padded quads (a, b, c, c) and marching cubes' slivers add faces of no surface. Their edges went into
    # the mean edge (so into the anti-aliasing and the default feature size: heights 2.6% off on a grid)
    # and the curvature fit counted their edge twice more at both ends (normals 2e-4 off). Unwelded, the
    # copies are other vertices at the same places: their faces hold no surface either.
    vertices, faces = icosphere(3)
    if extra == "repeated corner":
        more_vertices, more_faces = vertices, np.concatenate([faces, faces[:, [0, 2, 2]], faces[::3, [1, 1, 0]]])
    else:  # a copy of each face's last corner: welded, it is the same place
        copies = vertices[faces[:, 2]]
        more_vertices = np.concatenate([vertices, copies])
        sliver = np.column_stack([faces[:, 0], faces[:, 2], len(vertices) + np.arange(len(faces))])
        more_faces = np.concatenate([faces, sliver])
    mask = 0.5 + 0.5 * vertices[:, 0]
    more_mask = np.concatenate([mask, mask[faces[:, 2]]]) if extra != "repeated corner" else mask
    plain = pw.displace((vertices, faces), mask=mask, weld=weld, device=device)
    more = pw.displace((more_vertices, more_faces), mask=more_mask, weld=weld, device=device)
    n = len(vertices)
    np.testing.assert_allclose(more.vertices[:n], plain.vertices, rtol=0, atol=1e-6)
    np.testing.assert_allclose(more.normals[:n], plain.normals, rtol=0, atol=1e-6)
    assert np.abs(plain.vertices - vertices).max() > 1e-3  # (a real displacement, by the defaults)
