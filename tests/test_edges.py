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
    _, _, height = pw.meshes.result_arrays(out)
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
