"""The resolution check (numerics, no pyvista) and the side-by-side preview (off-screen rendering)."""

import subprocess
import sys

import numpy as np
import pytest

import perlin_warp as pw
from meshes_for_tests import icosphere
from perlin_warp.preview import _off_screen, preview, save_preview
from perlin_warp.resolution import angles_between, normal_disagreement, resolution_summary

SMALL = (300, 150)
NOISE = pw.Noise(frequency=1.5, octaves=3, seed=7)


def test_import_does_not_load_vtk():
    code = "import perlin_warp, sys; assert 'vtk' not in sys.modules and 'pyvista' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)


# --- normal_disagreement: truths that hold exactly --------------------------------------


def test_zero_amplitude_geometric_base_agrees(device):
    # No input normals: both results carry the geometric normals of the same
    # undisplaced float32 triangles, so only rounding separates them.
    v, f = icosphere(3)
    angles = normal_disagreement((v, f), NOISE, amplitude=0.0, device=device)
    assert angles.shape == (len(v),)
    np.testing.assert_allclose(angles, 0.0, atol=1e-3)


def test_zero_amplitude_exact_normals_give_the_estimate_error(device):
    # Exact sphere normals given: the analytic result keeps them, the geometric
    # one is the face-normal estimate; the angle is that estimate's error.
    v, f = icosphere(3)
    angles = normal_disagreement((v, f, v), NOISE, amplitude=0.0, device=device)
    estimate = pw.vertex_normals(v, f, device=device)
    np.testing.assert_allclose(angles, angles_between(v, estimate), atol=1e-3)
    assert 0.0 < angles.max() < 2.0


def test_disagreement_falls_with_refinement(device):
    # One octave, no anti-aliasing fade: the same surface on finer meshes;
    # the error of flat triangles is second order, ~4x less per level.
    noise = pw.Noise(frequency=1.5, octaves=1)
    medians = []
    for level in (2, 3, 4):
        v, f = icosphere(level)
        angles = normal_disagreement((v, f), noise, amplitude=0.1, antialias=False, device=device)
        medians.append(resolution_summary(angles)["median"])
    assert medians[0] > 2.0 > medians[2]
    assert medians[0] > 2 * medians[1] > 4 * medians[2]


def test_disagreement_passes_subdivision_through(device):
    v, f = icosphere(1)
    angles = normal_disagreement((v, f), NOISE, amplitude=0.05, subdivide=2, device=device)
    assert angles.shape == (len(icosphere(3)[0]),)


def test_normals_option_is_refused():
    v, f = icosphere(1)
    with pytest.raises(TypeError, match="normals"):
        normal_disagreement((v, f), normals="analytic", device="cpu")


def test_resolution_summary():
    summary = resolution_summary([0.0, 1.0, 2.0, 10.0])
    assert summary["median"] == 1.5
    assert summary["over_5deg"] == 0.25
    np.testing.assert_allclose(summary["p95"], np.percentile([0, 1, 2, 10], 95))
    assert np.isnan(resolution_summary([])["median"])


# --- preview ------------------------------------------------------------------------------


def test_bad_scalars_is_a_value_error():
    v, f = icosphere(1)
    with pytest.raises(ValueError, match="'curvature'"):
        preview((v, f), scalars="curvature")


def test_off_screen_choice(monkeypatch):
    assert _off_screen(False, "x.png") is True
    assert _off_screen(True, None) is True
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert _off_screen(None, None) is sys.platform.startswith("linux")
    monkeypatch.setenv("DISPLAY", ":0")
    assert _off_screen(None, None) is False


@pytest.fixture(scope="module")
def pv():
    """pyvista, when installed and able to render here; else the test is skipped."""
    pyvista = pytest.importorskip("pyvista")
    try:
        preview((icosphere(0)), amplitude=0.0, screenshot=None, off_screen=True, window_size=SMALL, device="cpu").close()
    except RuntimeError as error:
        pytest.skip(f"no off-screen rendering here: {error}")
    return pyvista


@pytest.fixture(scope="module")
def sphere():
    v, f = icosphere(3)
    return v, f, v


def _displaced_actor(plotter):
    return plotter.renderers[1].actors["displaced"]


def test_screenshot_is_an_image_and_halves_differ(pv, sphere, tmp_path):
    path = tmp_path / "preview.png"
    image = preview(sphere, noise=NOISE, amplitude=0.1, screenshot=path, window_size=SMALL, device="cpu")
    assert image.shape[:2] == (SMALL[1], SMALL[0]) and image.shape[2] in (3, 4)
    assert path.stat().st_size > 0
    assert image.astype(float).std() > 10.0, "blank image"
    left, right = image[:, : SMALL[0] // 2], image[:, SMALL[0] // 2 :]
    assert np.abs(left.astype(float) - right.astype(float)).mean() > 5.0


def test_height_colouring_uses_the_height_range(pv, sphere):
    result = pw.displace(sphere, NOISE, amplitude=0.1, device="cpu")
    plotter = preview(sphere, result, off_screen=True, window_size=SMALL, device="cpu")
    try:
        mapper = _displaced_actor(plotter).mapper
        np.testing.assert_allclose(mapper.scalar_range, (result.height.min(), result.height.max()), rtol=1e-6)
        assert "height" in list(plotter.scalar_bars.keys())[0]
        # Shaded with the result's own normals, not normals pyvista recomputed.
        shown = mapper.dataset
        assert shown.point_data.active_normals_name == "Normals"
        np.testing.assert_array_equal(shown.point_data["Normals"], result.normals)
        np.testing.assert_array_equal(shown.points, result.vertices)
    finally:
        plotter.close()


def test_resolution_view_shows_normal_disagreement(pv, sphere):
    plotter = preview(sphere, noise=NOISE, amplitude=0.1, scalars="resolution", off_screen=True, window_size=SMALL, device="cpu")
    try:
        shown = _displaced_actor(plotter).mapper.dataset
        expected = normal_disagreement(sphere, NOISE, amplitude=0.1, device="cpu")
        np.testing.assert_allclose(shown.point_data["resolution"], expected, atol=1e-9)
        assert "degrees" in list(plotter.scalar_bars.keys())[0]
    finally:
        plotter.close()


def test_plain_view_and_normal_glyphs(pv, sphere):
    counts = []
    for show in (False, True):
        plotter = preview(sphere, noise=NOISE, scalars=None, show_normals=show, off_screen=True, window_size=SMALL, device="cpu")
        counts.append(len(plotter.renderers[1].actors))
        assert not plotter.scalar_bars.keys()
        plotter.close()
    assert counts[1] == counts[0] + 1


@pytest.mark.parametrize("kind", ["trimesh", "pyvista", "warp"])
def test_other_mesh_kinds(pv, sphere, kind, tmp_path):
    v, f, _ = sphere
    if kind == "trimesh":
        trimesh = pytest.importorskip("trimesh")
        mesh = trimesh.Trimesh(v, f, process=False)
    elif kind == "pyvista":
        mesh = pv.PolyData.from_regular_faces(v, f)
    else:
        import warp as wp

        mesh = (wp.array(v.astype(np.float32), dtype=wp.vec3, device="cpu"), wp.array(f.astype(np.int32), dtype=wp.vec3i, device="cpu"))
    save_preview(mesh, pw.displace(mesh, NOISE, amplitude=0.1, device="cpu"), tmp_path / "p.png", window_size=SMALL)
    assert (tmp_path / "p.png").stat().st_size > 0
    if kind == "pyvista":
        assert "height" not in mesh.point_data and mesh.point_data.active_normals_name is None  # input untouched
