"""Scale-relative defaults: every mesh of ~100 vertices or more gets visible bumps, at any size and resolution."""

import os

import re

import numpy as np
import pytest
import trimesh
from meshes_for_tests import icosphere, uv_seamed_sphere

import perlin_warp as pw
from perlin_warp.cli import main
from perlin_warp.defaults import default_amplitude, default_feature_size

DATA = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "data")


def relative_p95(original: np.ndarray, displaced: np.ndarray) -> float:
    """95th percentile of the displacement, as a fraction of the bounding-box diagonal."""
    diagonal = np.linalg.norm(original.max(axis=0) - original.min(axis=0))
    return float(np.percentile(np.linalg.norm(displaced - original, axis=1), 95) / diagonal)


def meshes():
    """From a 96-vertex low-poly sphere to a 655k-vertex icosphere, plus the two bundled models."""
    out = {
        "uv sphere 12x8 (117 v)": uv_seamed_sphere(rings=8, segments=12)[:2],
        "uv sphere 30x18 (589 v)": uv_seamed_sphere(rings=18, segments=30)[:2],
        "icosphere 2562 v": icosphere(4),
        "icosphere 655k v": icosphere(8),
    }
    for name in ("WusonOBJ.obj", "spider.obj"):
        mesh = trimesh.load(os.path.join(DATA, name), process=False, force="mesh")
        out[name] = (np.asarray(mesh.vertices), np.asarray(mesh.faces))
    return out


MESHES = meshes()


@pytest.mark.parametrize("name", list(MESHES))
@pytest.mark.parametrize("scale", [1e-25, 1e-3, 1.0, 1e10, 1e25])
def test_default_bumps_show_on_every_mesh_at_any_scale(name, scale):
    vertices, faces = MESHES[name]
    vertices = vertices * scale
    out = pw.displace((vertices, faces), device="cpu")
    p95 = relative_p95(vertices, out.vertices)
    assert 0.001 <= p95 <= 0.1, f"{name} at scale {scale:g}: 95th percentile displacement {p95:.5f} of the diagonal"
    assert np.isfinite(out.normals).all() and np.isfinite(out.vertices).all()


def test_the_rule_as_documented():
    # fine mesh: 10% of the diagonal; coarse: 6 mean edges; coarsest: capped at the diagonal
    assert default_feature_size(10.0, 0.01) == pytest.approx(1.0)
    assert default_feature_size(10.0, 0.5) == pytest.approx(3.0)
    assert default_feature_size(10.0, 5.0) == pytest.approx(10.0)
    assert default_amplitude(3.0) == pytest.approx(0.6)
    with pytest.raises(ValueError, match="diagonal"):
        default_feature_size(0.0, 1.0)


def test_api_defaults_follow_the_mesh_and_keep_the_first_octave():
    vertices, faces = MESHES["uv sphere 30x18 (589 v)"]
    prepared = pw.prepare((vertices, faces), device="cpu")
    noise = pw.displace.__globals__["default_noise"](prepared)
    assert 1.0 / noise.frequency == pytest.approx(default_feature_size(prepared.diagonal, prepared.mean_edge_length))
    assert pw.octave_weights(noise, prepared.mean_edge_length)[0] == 1.0  # the first octave survives anti-aliasing
    # a given noise is honoured exactly (amplitude follows its feature size), with the coarse-mesh warning
    with pytest.warns(pw.CoarseMeshWarning):
        given = pw.displace(prepared, pw.Noise(frequency=20.0, octaves=2))
    np.testing.assert_allclose(np.abs(given.height).max(), 0.0, atol=default_amplitude(1 / 20.0))


@pytest.mark.parametrize("scale", [1e-25, 1e-3, 1e10, 1e25])
def test_cli_defaults_on_a_low_poly_file_at_tiny_and_huge_scale(tmp_path, scale, capsys):
    vertices, faces = MESHES["uv sphere 30x18 (589 v)"]
    src, out = tmp_path / "globe.ply", tmp_path / "out.ply"
    trimesh.Trimesh(vertices * scale, faces, process=False).export(src)
    assert main(["displace", str(src), str(out), "--device", "cpu", "-v"]) == 0
    err = capsys.readouterr().err
    assert "octave weights after anti-aliasing: 1.00" in err  # the first octave at full weight
    moved = np.asarray(trimesh.load(out, process=False).vertices)
    p95 = relative_p95(vertices * scale, moved)
    assert 0.001 <= p95 <= 0.1


def test_a_stray_vertex_no_face_uses_does_not_size_the_defaults(tmp_path):
    # One point an exporter left 1000 units away made the unit sphere's default bumps 18x larger.
    v, f = icosphere(4)
    stray = np.vstack([v, [[1000.0, 0.0, 0.0]]])
    alone = pw.displace((v, f), device="cpu")
    with_stray = pw.displace((stray, f), device="cpu")
    np.testing.assert_allclose(with_stray.vertices[:-1], alone.vertices, atol=1e-6)
    np.testing.assert_array_equal(with_stray.vertices[-1], stray[-1])  # no normal: it stays put
    prepared = pw.prepare((stray, f), device="cpu")
    assert prepared.diagonal > 900 and prepared.surface_diagonal == pytest.approx(np.sqrt(12), rel=1e-6)
    # The command line too (its relative units and defaults).
    for name, vertices in (("alone", v), ("stray", stray)):
        with open(tmp_path / f"{name}.obj", "w") as out:
            out.writelines(f"v {a:.9g} {b:.9g} {c:.9g}\n" for a, b, c in vertices)
            out.writelines(f"f {a} {b} {c}\n" for a, b, c in f + 1)
        assert main(["displace", str(tmp_path / f"{name}.obj"), str(tmp_path / f"{name}_out.obj"), "--device", "cpu",
                     "-q", "--seed", "3"]) == 0

    def moved(name, count):
        lines = [line.split()[1:4] for line in open(tmp_path / f"{name}_out.obj") if line.startswith("v ")][:count]
        return np.array(lines, dtype=np.float64)

    np.testing.assert_allclose(moved("stray", len(v)), moved("alone", len(v)), atol=1e-6)


def test_a_relative_target_edge_length_ignores_a_stray_vertex(tmp_path):
    # --target-edge-length is a fraction of the diagonal of what the faces use, like the other relative units:
    # the stray point 1000 units away would otherwise make the target ~290x longer (no subdivision at all).
    v, f = icosphere(1)  # edges ~0.6 on a diagonal of 2 sqrt(3)
    counts = {}
    for name, vertices in (("alone", v), ("stray", np.vstack([v, [[1000.0, 0.0, 0.0]]]))):
        # PLY: trimesh keeps a PLY's unused vertices (its OBJ reader drops them when it subdivides)
        trimesh.Trimesh(vertices, f, process=False).export(tmp_path / f"{name}.ply")
        assert main(["displace", str(tmp_path / f"{name}.ply"), str(tmp_path / f"{name}_out.ply"), "--device", "cpu",
                     "-q", "--target-edge-length", "0.05"]) == 0
        counts[name] = len(trimesh.load(tmp_path / f"{name}_out.ply", process=False).faces)
    assert counts["alone"] == len(f) * 4**2  # 0.6 / 0.17: two levels
    assert counts["stray"] == counts["alone"]
    # The preview command subdivides the same way (it resolves the target as displace does).
    pytest.importorskip("pyvista")
    import contextlib
    import io

    triangles = {}
    for name in ("alone", "stray"):
        err = io.StringIO()
        with contextlib.redirect_stderr(err):
            assert main(["preview", str(tmp_path / f"{name}.ply"), "--screenshot", str(tmp_path / f"{name}.png"),
                         "--device", "cpu", "-v", "--target-edge-length", "0.05"]) == 0
        triangles[name] = re.search(r"(\d+) triangles", err.getvalue()).group(1)
    assert triangles["stray"] == triangles["alone"] == str(len(f) * 4**2)
