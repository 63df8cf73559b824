"""The resolution check and the framing (numerics, no pyvista), the side-by-side preview (off-screen rendering)
and the ``perlin-warp preview`` command."""

import itertools
import math
import os
import subprocess
import sys

import numpy as np
import pytest

import perlin_warp as pw
from meshes_for_tests import grid_plane, icosphere
from perlin_warp.cli import main
from perlin_warp.framing import camera, check_extent, facing, up_axis, view_direction
from perlin_warp.obj import read_obj
from perlin_warp.preview import preview, save_preview
from perlin_warp.resolution import angles_between, normal_disagreement, resolution_summary
from perlin_warp.scene import use_off_screen

DATA = os.path.join(os.path.dirname(__file__), "..", "data")
WUSON = os.path.join(DATA, "WusonOBJ.obj")
SPIDER = os.path.join(DATA, "spider.obj")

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
    # masked entries are left out (np.asarray alone would read them): the same as the unmasked ones alone
    masked = np.ma.array([0.0, 1.0, 170.0, 2.0, 10.0], mask=[0, 0, 1, 0, 0])
    assert resolution_summary(masked) == summary


@pytest.mark.parametrize("angles, message", [
    (None, "must be a 1-D array of numbers"), (["a"], "must be a 1-D array of numbers"),
    ([True, False], "type bool"), (3.0, r"shape \(\)"), (np.ones((2, 2)), r"shape \(2, 2\)"),
    ([[1.0, 2.0], [3.0]], "must be a 1-D array of numbers"), ([True, 2.0], "must be a 1-D array of numbers"),
    (np.ma.array(np.ones((2, 2)), mask=[[0, 1], [0, 0]]), r"shape \(2, 2\)"),
    ([np.nan, 1.0], r"in \[0, 180\].*1 are not \(first: nan\)"), ([-30.0, 400.0], r"2 are not \(first: -30\)"),
])
def test_resolution_summary_refuses_what_no_angle_is(angles, message):
    with pytest.raises(ValueError, match=message):
        resolution_summary(angles)


# --- framing: the up axis and the camera (numpy only) ----------------------------------------


def _obj(path):
    obj = read_obj(path)
    return obj.vertices, obj.triangles()[0]


def _terrain(n=48, size=4.0):
    """A z-up height field with real relief (about 14% of its width), built analytically."""
    v, f = grid_plane(n, size)
    x, y = v[:, 0], v[:, 1]
    v[:, 2] = 0.4 * np.sin(1.7 * x) * np.cos(2.3 * y) + 0.15 * np.sin(4.1 * x + 0.5 * y)
    return v, f


@pytest.mark.parametrize("path", [WUSON, SPIDER])
def test_bundled_models_are_y_up(path):
    # Both stand on y = their minimum: four hooves, eight leg tips (seen in renders from each axis).
    assert up_axis(*_obj(path)) == 1


@pytest.mark.parametrize("path", [WUSON, SPIDER])
@pytest.mark.parametrize("order", list(itertools.permutations(range(3))))
def test_the_guess_follows_the_model_when_its_axes_are_permuted(path, order):
    v, f = _obj(path)
    # Column k of the permuted mesh is old axis order[k]; y (old axis 1) is now column order.index(1).
    # An odd permutation mirrors the mesh: flip the faces' winding so it stays outward.
    faces = f if _even(order) else f[:, ::-1]
    assert up_axis(v[:, order], faces) == order.index(1)


def _even(order) -> bool:
    inversions = sum(order[i] > order[j] for i in range(3) for j in range(i + 1, 3))
    return inversions % 2 == 0


def test_terrain_keeps_the_axis_it_faces():
    v, f = _terrain()
    assert up_axis(v, f) == 2
    assert up_axis(v[:, [0, 2, 1]], f[:, ::-1]) == 1  # the same terrain as a y-up asset
    # Without faces only the footprint rule is left, and a terrain's lowest 5% is a few
    # valley floors: the faces are what recognise it.
    assert up_axis(v) != 2


def test_shapes_without_a_base_get_z():
    v, f = icosphere(3)
    assert up_axis(v, f) == 2
    assert up_axis(v[:, [2, 0, 1]], f) == 2


def test_zero_size_mesh_is_a_clear_error():
    v = np.ones((3, 3))
    with pytest.raises(ValueError, match="one point"):
        up_axis(v, np.array([[0, 1, 2]]))
    with pytest.raises(ValueError, match="one point"):
        check_extent(v)


@pytest.mark.parametrize("path", [WUSON, SPIDER])
@pytest.mark.parametrize("up", [0, 1, 2])
@pytest.mark.parametrize("aspect", [1.0, 1.6])
def test_camera_fits_the_points_in_the_margins_and_fills_them(path, up, aspect):
    v, _ = _obj(path)
    margins = (0.08, 0.05, 0.17, 0.05)  # top, right, bottom, left
    position, focal, view_up = camera(v, up, aspect=aspect, view_angle=30.0, margins=margins)
    # An independent pinhole projection: depth along the view, offsets along right and up.
    forward = (focal - position) / np.linalg.norm(focal - position)
    assert abs(forward @ view_up) < 1e-12 and view_up[up] > 0.5
    right = np.cross(forward, view_up)
    q = v - position
    depth = q @ forward
    assert depth.min() > 0
    t = math.tan(math.radians(15.0))
    x, y = (q @ right) / (depth * t * aspect), (q @ view_up) / (depth * t)
    lo_x, hi_x, lo_y, hi_y = -1 + 2 * margins[3], 1 - 2 * margins[1], -1 + 2 * margins[2], 1 - 2 * margins[0]
    eps = 1e-6
    assert x.min() >= lo_x - eps and x.max() <= hi_x + eps and y.min() >= lo_y - eps and y.max() <= hi_y + eps
    # It fills the box: it spans it fully along one direction, and is centred in it along both.
    assert max((x.max() - x.min()) / (hi_x - lo_x), (y.max() - y.min()) / (hi_y - lo_y)) > 0.995
    assert abs((x.min() + x.max()) - (lo_x + hi_x)) < 0.01 and abs((y.min() + y.max()) - (lo_y + hi_y)) < 0.01


def _rotation(axis, degrees):
    """Rodrigues' rotation matrix about ``axis`` (independent of the code under test)."""
    k = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    t = math.radians(degrees)
    return np.eye(3) + math.sin(t) * K + (1 - math.cos(t)) * K @ K


# Sheets tilted off the axes, toward the usual camera and away from it (the z axis rotated is their normal).
TILTS = [([1, 0, 0], 45), ([1, 0, 0], -45), ([1, 0.3, 0], -50), ([1, -2, 0.5], 60), ([0, 1, 0], 55), ([1, -1, 0], 70)]


@pytest.mark.parametrize("axis, degrees", TILTS)
@pytest.mark.parametrize("up", ["auto", 0, 1, 2])
@pytest.mark.parametrize("winding", [1, -1])
def test_a_tilted_sheet_is_seen_from_30_degrees_above_its_plane(axis, degrees, up, winding):
    rotation = _rotation(axis, degrees) * [1, 1, winding]  # (winding -1: the sheet faces the other way)
    v, f = grid_plane(24, 2.0)
    f = f[:, ::winding]
    v = v @ rotation.T + [3.0, -1.0, 2.0]
    normal = rotation[:, 2]
    assert facing(v, f) == pytest.approx(normal, abs=1e-12)
    up = up_axis(v, f) if up == "auto" else up
    # The side of the sheet looked at: the one the up axis points to (a sheet with flipped winding, facing
    # down, is still looked at from above).
    seen = normal if normal[up] >= 0 else -normal
    position, focal, view_up = camera(v, up, aspect=1.5, faces_toward=facing(v, f))
    back = (position - focal) / np.linalg.norm(position - focal)
    assert view_up[up] > 0 and abs(view_up @ back) < 1e-12
    usual = view_direction(up)
    if usual @ seen >= 0.5:  # seen at least as an axis-aligned terrain is: the usual view
        assert back == pytest.approx(usual, abs=1e-12)
    else:  # turned toward the normal, in the plane of the two, to 30 degrees above the sheet
        assert back @ seen == pytest.approx(0.5, abs=1e-9)
        assert np.linalg.det(np.array([back, usual, seen])) == pytest.approx(0.0, abs=1e-9)
        assert back @ usual > usual @ seen


def test_the_tilts_tried_include_sheets_the_usual_view_sees_edge_on_or_from_behind():
    seen = [view_direction(2) @ _rotation(axis, degrees)[:, 2] for axis, degrees in TILTS]
    assert min(seen) < 0.0 and any(abs(d) < 0.1 for d in seen) and max(seen) > 0.5


def test_sheets_facing_an_axis_or_away_from_it_and_closed_shapes_keep_the_usual_view():
    v, f = grid_plane(16, 2.0)
    for up in range(3):
        for sign in (1.0, -1.0):  # a terrain with flipped winding is still looked at from above
            normal = np.zeros(3)
            normal[up] = sign
            assert view_direction(up, normal) == pytest.approx(view_direction(up), abs=1e-15)
    assert facing(v, f) == pytest.approx([0, 0, 1]) and facing(v, f[:, ::-1]) == pytest.approx([0, 0, -1])
    sphere = icosphere(2)
    assert facing(*sphere) is None and facing(_terrain()[0], _terrain()[1]) is not None
    assert facing(v, np.zeros((0, 3), dtype=int)) is None and facing(np.zeros((3, 3)), [[0, 1, 2]]) is None


def test_a_sheet_steep_enough_to_be_looked_at_straight_down_keeps_a_view_up():
    # 60 degrees from z, leaning away from the usual azimuth: 30 degrees above its plane is straight down z.
    normal = np.array([-math.sqrt(0.5) * math.sin(math.radians(60)), -math.sqrt(0.5) * math.sin(math.radians(60)), 0.5])
    back = view_direction(2, normal)
    assert back == pytest.approx([0, 0, 1], abs=1e-12)
    points = np.random.default_rng(0).normal(size=(50, 3))
    position, focal, view_up = camera(points, 2, aspect=1.0, faces_toward=normal)
    assert np.isfinite(view_up).all() and abs(np.linalg.norm(view_up) - 1) < 1e-12 and abs(view_up @ back) < 1e-9


# --- preview ------------------------------------------------------------------------------


def test_bad_scalars_is_a_value_error():
    v, f = icosphere(1)
    with pytest.raises(ValueError, match="'curvature'"):
        preview((v, f), scalars="curvature")


def test_off_screen_choice(monkeypatch):
    assert use_off_screen(False, "x.png") is True
    assert use_off_screen(True, None) is True
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert use_off_screen(None, None) is sys.platform.startswith("linux")
    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setattr("perlin_warp.scene._x_server_answers", lambda: True)  # (an X server there)
    assert use_off_screen(None, None) is False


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


def test_bump_keeps_positions_and_shows_the_bumped_normals(pv, sphere):
    v, f, _ = sphere
    plotter = preview(sphere, noise=NOISE, amplitude=0.1, bump=True, off_screen=True, window_size=SMALL, device="cpu")
    try:
        shown = _displaced_actor(plotter).mapper.dataset
        np.testing.assert_array_equal(shown.points, v)
        expected = pw.bump(sphere, NOISE, amplitude=0.1, device="cpu")
        np.testing.assert_array_equal(shown.point_data["Normals"], expected.normals)
        assert angles_between(shown.point_data["Normals"], v).max() > 5.0  # bumped, not the sphere's own
    finally:
        plotter.close()


def test_zero_size_mesh_is_a_value_error_not_a_crash():
    pytest.importorskip("pyvista")
    v = np.full((4, 3), 2.5)
    with pytest.raises(ValueError, match="one point"):
        preview((v, np.array([[0, 1, 2], [0, 2, 3]])), device="cpu")


def test_jpeg_screenshot(pv, sphere, tmp_path):
    path = tmp_path / "p.jpg"
    preview(sphere, noise=NOISE, amplitude=0.1, screenshot=path, window_size=SMALL, device="cpu")
    assert path.read_bytes()[:2] == b"\xff\xd8"


def test_screenshots_from_python_are_checked_and_replace_the_old_picture_whole(pv, sphere, tmp_path, monkeypatch):
    path = tmp_path / "p.PNG"  # any case, as the command line takes it
    preview(sphere, noise=NOISE, amplitude=0.1, screenshot=path, window_size=SMALL, device="cpu")
    good = path.read_bytes()
    assert good[:4] == b"\x89PNG"
    for bad in ("p.bmp", "p", "p.tiff"):  # (pyvista would write these, or add .png to the name)
        with pytest.raises(ValueError, match="screenshot must name a .png or .jpg file"):
            preview(sphere, noise=NOISE, amplitude=0.1, screenshot=tmp_path / bad, window_size=SMALL, device="cpu")
    with pytest.raises(FileNotFoundError, match="no folder .*nowhere"):
        preview(sphere, noise=NOISE, screenshot=tmp_path / "nowhere" / "p.png", window_size=SMALL, device="cpu")
    import pyvista

    def broken(self, filename, **kwargs):  # a write cut off part way
        with open(filename, "wb") as f:
            f.write(b"\x89PNG...")
        raise OSError("disk full")

    monkeypatch.setattr(pyvista.Plotter, "screenshot", broken)
    with pytest.raises(OSError, match="disk full"):
        preview(sphere, noise=NOISE, amplitude=0.2, screenshot=path, window_size=SMALL, device="cpu")
    assert path.read_bytes() == good and sorted(p.name for p in tmp_path.iterdir()) == ["p.PNG"]


def test_a_stray_vertex_does_not_shrink_the_picture(pv, tmp_path):
    # One vertex no face uses, far away: the picture is framed by the faces, as if it were not there.
    v, f = icosphere(2)
    images = []
    for extra in ([], [[100.0, 100.0, 100.0]]):
        vertices = np.vstack([v, extra]) if extra else v
        images.append(preview((vertices, f), noise=NOISE, amplitude=0.1, screenshot=tmp_path / "p.png",
                              window_size=SMALL, device="cpu"))
    # The same picture but a few pixels (the camera's depth range still spans the stray point); framed by
    # all points, the sphere was a dot.
    assert np.mean(images[0] != images[1]) < 1e-3
    covered = [float(np.mean(image != 255)) for image in images]
    assert covered[0] > 0.2 and covered[1] == pytest.approx(covered[0], abs=1e-3)


def test_a_tilted_relief_fills_its_panel_rather_than_showing_an_edge(pv, tmp_path):
    v, f = _terrain(32, 4.0)
    v[:, 2] *= 0.1  # a shallow relief plate
    v = v @ _rotation([1, 0, 0], 40).T  # tilted away from the usual camera
    image = preview((v, f), noise=NOISE, amplitude=0.0, scalars=None, screenshot=tmp_path / "p.png",
                    window_size=(400, 200), device="cpu")
    for panel in (image[:, 3:197], image[:, 203:-3]):
        panel = panel.copy()
        panel[: int(0.07 * 200), : int(0.4 * 200)] = 255  # the panel's title
        ink = np.abs(panel[..., :3].astype(float) - 255.0).sum(axis=2) > 60
        # Seen nearly edge-on (as before), the plate covered under 2% of the panel.
        assert ink.mean() > 0.3


def test_a_long_screenshot_name_that_the_folder_takes_is_written(pv, sphere, tmp_path, capsys):
    name = tmp_path / ("a" * 240 + ".png")  # 244 characters: the temporary name beside it must fit too
    assert main(["preview", WUSON, "--screenshot", str(name), "--device", "cpu", "-q"]) == 0
    assert name.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("up, axis", [("auto", 1), ("z", 2), ("x", 0)])
def test_up_axis_reaches_the_camera(pv, up, axis):
    plotter = preview(_obj(WUSON), noise=NOISE, amplitude=0.0, up=up, off_screen=True, window_size=SMALL, device="cpu")
    try:
        view_up = np.asarray(plotter.camera.up)
        assert int(np.argmax(np.abs(view_up))) == axis and view_up[axis] > 0
        assert plotter.renderers[1].camera is plotter.renderers[0].camera  # linked: one framing for both
    finally:
        plotter.close()
    with pytest.raises(ValueError, match="'w'"):
        preview(_obj(WUSON), up="w")


def _mesh_box(panel: np.ndarray):
    """Rows and columns that hold mesh pixels: anything far from the white background."""
    ink = np.abs(panel[..., :3].astype(float) - 255.0).sum(axis=2) > 60
    rows, cols = np.flatnonzero(ink.any(axis=1)), np.flatnonzero(ink.any(axis=0))
    return rows.min(), rows.max(), cols.min(), cols.max()


@pytest.mark.parametrize("path", [WUSON, SPIDER])
def test_the_mesh_fills_its_panel_on_a_real_picture(pv, path, tmp_path):
    width, height = 480, 240
    image = preview(_obj(path), scalars=None, screenshot=tmp_path / "p.png", window_size=(width, height), device="cpu")
    half = width // 2
    for panel in (image[:, 3 : half - 3], image[:, half + 3 : -3]):  # inside the border between the panels
        panel = panel.copy()
        panel[: int(0.07 * height), : int(0.4 * half)] = 255  # the panel's title, upper left
        top, bottom, left, right = _mesh_box(panel)
        rows, cols = panel.shape[:2]
        # Not clipped at any side, and spanning most of the panel in at least one direction.
        assert top > 0 and left > 0 and bottom < rows - 1 and right < cols - 1
        assert max((bottom - top) / rows, (right - left) / cols) > 0.75


def test_colour_bar_title_sits_above_the_bar_and_its_labels_below(pv, sphere):
    plotter = preview(sphere, noise=NOISE, amplitude=0.1, off_screen=True, window_size=SMALL, device="cpu")
    try:
        (key, bar), = plotter.scalar_bars.items()
        assert "height" in key and bar.GetTitle() == ""
        assert bar.GetTextPosition() == bar.PrecedeScalarBar  # labels under the bar (horizontal)
        title = plotter.renderers[1].actors[f"colour bar title {key}"]
        assert title.GetInput() == key
        bar_top = bar.GetPositionCoordinate().GetValue()[1] + bar.GetPosition2Coordinate().GetValue()[1]
        assert title.GetPositionCoordinate().GetValue()[1] > bar_top
    finally:
        plotter.close()


# --- perlin-warp preview ---------------------------------------------------------------------


def cli(*argv):
    return main([str(a) for a in argv])


@pytest.fixture
def zero_size_obj(tmp_path):
    path = tmp_path / "point.obj"
    path.write_text("v 1 2 3\nv 1 2 3\nv 1 2 3\nf 1 2 3\n")
    return path


def test_no_display_and_no_screenshot_says_so_and_fails(monkeypatch, capsys):
    monkeypatch.setattr("perlin_warp.preview.has_display", lambda: False)
    assert cli("preview", WUSON, "--device", "cpu") == 1
    out, err = capsys.readouterr()
    assert out == "" and len(err.splitlines()) == 1
    assert "no display" in err and "--screenshot" in err
    assert cli("preview", WUSON, "--tune", "--device", "cpu") == 1  # the tuner needs a window too
    err = capsys.readouterr().err
    # not "add --screenshot": --tune refuses it (a usage error); the advice is a picture without --tune
    assert len(err.splitlines()) == 1 and "--tune opens a window" in err and "without --tune, --screenshot" in err


def test_a_display_whose_x_server_does_not_answer_is_no_display(monkeypatch, tmp_path):
    # A DISPLAY left over from a closed session: a window cannot open (VTK printed two warnings, exit 0).
    import ctypes.util

    from perlin_warp import scene

    if ctypes.util.find_library("X11") is None:
        pytest.skip("no libX11 here to ask an X server with")
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setenv("DISPLAY", ":987")  # (no server there)
    monkeypatch.setenv("XAUTHORITY", str(tmp_path / "none"))
    assert scene.has_display() is False
    monkeypatch.delenv("DISPLAY")
    assert scene.has_display() is False
    monkeypatch.setenv("WAYLAND_DISPLAY", "wayland-0")
    assert scene.has_display() is True


def test_zero_size_mesh_is_one_clear_line(zero_size_obj, tmp_path, capsys):
    assert cli("preview", zero_size_obj, "--screenshot", tmp_path / "p.png", "--device", "cpu") == 1
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "one point" in err and "Error" not in err


def test_usage_errors(tmp_path, capsys):
    assert cli("preview", WUSON, "--screenshot", tmp_path / "p.gif") == 2
    assert cli("preview", WUSON, "--tune", "--screenshot", tmp_path / "p.png") == 2
    assert cli("preview", WUSON, "--save-preset", tmp_path / "p.toml") == 2
    assert cli("preview", WUSON, "--up", "w") == 2
    assert all(line.startswith("perlin-warp: error:") for line in capsys.readouterr().err.splitlines())


@pytest.fixture
def preview_calls(monkeypatch):
    """Every perlin_warp.preview.preview call the CLI makes, with the mesh each prepare() saw."""
    import perlin_warp.preview as preview_module
    import perlin_warp.surface as surface

    calls, prepared = [], []
    real_preview, real_read = preview_module.preview, surface.read_mesh

    def recording_preview(*args, **kwargs):
        calls.append((args, kwargs))
        return real_preview(*args, **kwargs)

    def counting_read(mesh, **kwargs):  # prepare() reads its input once
        prepared.append(mesh)
        return real_read(mesh, **kwargs)

    monkeypatch.setattr(preview_module, "preview", recording_preview)
    monkeypatch.setattr(surface, "read_mesh", counting_read)
    return calls, prepared


@pytest.mark.parametrize("options", [[], ["--subdivide", "1"], ["--feature-size", "0.3", "--amplitude", "0.01"]])
def test_cli_resolves_like_displace_and_prepares_once(pv, preview_calls, options, tmp_path, capsys):
    from perlin_warp.cli import build_parser
    from perlin_warp.cli.displace_cmd import displace_file
    from perlin_warp.cli.options import settings

    calls, prepared = preview_calls
    assert cli("preview", SPIDER, "--screenshot", tmp_path / "p.png", "--device", "cpu", *options) == 0
    assert len(prepared) == 1 and len(calls) == 1
    (mesh,), kwargs = calls[0]
    assert isinstance(mesh, pw.PreparedMesh)
    s = settings(build_parser().parse_args(["displace", SPIDER, "o.obj", "--device", "cpu", *options]))
    done = displace_file(SPIDER, str(tmp_path / "o.obj"), s)
    assert kwargs["noise"].frequency == done.resolved["frequency"]
    assert kwargs["amplitude"] == done.resolved["amplitude"]


def test_cli_bump_shows_the_bump(pv, preview_calls, tmp_path):
    calls, _ = preview_calls
    assert cli("preview", WUSON, "--bump", "--screenshot", tmp_path / "p.png", "--device", "cpu", "-q") == 0
    (mesh,), kwargs = calls[0]
    assert kwargs["bump"] is True
    kwargs = {k: v for k, v in kwargs.items() if k != "screenshot"}
    plotter = preview(mesh, off_screen=True, window_size=SMALL, **kwargs)
    try:
        shown = _displaced_actor(plotter).mapper.dataset
        np.testing.assert_array_equal(shown.points, mesh.vertices)  # positions as read
        assert angles_between(shown.point_data["Normals"], mesh.normals.numpy()).max() > 1.0
    finally:
        plotter.close()


def test_cli_resolution_view_prints_no_raw_python_warnings(pv, tmp_path, capsys):
    # A feature size far below the mesh's edges: the coarse-mesh warning, said once, cleanly.
    png = tmp_path / "r.png"
    assert cli("preview", WUSON, "--scalars", "resolution", "--feature-size", "0.005", "--screenshot", png,
               "--device", "cpu") == 0  # fmt: skip
    err = capsys.readouterr().err
    assert all(line.startswith("perlin-warp: ") for line in err.splitlines()), err
    assert err.count("too coarse") == 1
    assert "Warning:" not in err and ".py:" not in err


def test_cli_resolution_view_says_that_normals_does_nothing(pv, tmp_path, capsys):
    png = tmp_path / "r.png"
    assert cli("preview", WUSON, "--scalars", "resolution", "--normals", "geometric", "--screenshot", png,
               "--device", "cpu", "-q") == 0  # fmt: skip
    assert "--normals geometric does nothing with --scalars resolution" in capsys.readouterr().err
    assert cli("preview", WUSON, "--normals", "geometric", "--screenshot", png, "--device", "cpu", "-q") == 0
    assert "does nothing" not in capsys.readouterr().err  # the height view shows them


def test_cli_jpeg_screenshot(pv, tmp_path, capsys):
    path = tmp_path / "p.jpeg"
    assert cli("preview", SPIDER, "--screenshot", path, "--device", "cpu") == 0
    assert path.read_bytes()[:2] == b"\xff\xd8"
    assert capsys.readouterr().out == f"wrote {path}\n"
    assert cli("preview", SPIDER, "--screenshot", path, "--device", "cpu", "-q") == 0
    assert capsys.readouterr().out == ""


def test_cli_preview_with_angle_weighting(pv, preview_calls, tmp_path):
    # The prepared mesh carries weighting="angle"; displace() must be told the same, or it refuses.
    calls, prepared = preview_calls
    assert cli("preview", SPIDER, "--weighting", "angle", "--scalars", "resolution", "--screenshot",
               tmp_path / "p.png", "--device", "cpu", "-q") == 0  # fmt: skip
    (mesh,), _ = calls[0]
    assert mesh.weighting == "angle" and len(prepared) == 1


def test_cli_says_in_one_line_when_float32_does_not_resolve_the_mesh(pv, tmp_path, capsys):
    # a 0.1-edge sphere 5e6 units from the origin: the warning as one clean line after the prepare stage
    from meshes_for_tests import icosphere

    vertices, faces = icosphere(3)
    src = tmp_path / "far.obj"
    src.write_text("".join(f"v {x!r} {y!r} {z!r}\n" for x, y, z in (vertices + [3e6, 5e6, 100.0]).tolist())
                   + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in faces.tolist()))
    assert cli("preview", src, "--screenshot", tmp_path / "p.png", "--device", "cpu", "-v") == 0
    err = capsys.readouterr().err
    assert all(line.startswith("perlin-warp: ") for line in err.splitlines()), err
    assert err.count("float32 does not resolve this mesh") == 1 and ".py:" not in err


@pytest.mark.parametrize("window_size", [(0, 0), (3, 3), (300.5, 150), (-5, 100), (100000, 100000), (300,), "big", (True, 2)])
def test_a_bad_window_size_is_named_before_any_window_opens(tmp_path, window_size):
    # (0, 0) divided by zero in the framing; (-5, 100) ran out of memory; 100000 x 100000 aborted the interpreter.
    with pytest.raises(ValueError, match=r"window_size = .* is invalid: must be \(width, height\), whole pixels"):
        preview(icosphere(1), noise=NOISE, screenshot=str(tmp_path / "x.png"), window_size=window_size)


def test_a_displaced_that_is_no_displace_result_is_named(tmp_path):
    pytest.importorskip("pyvista")
    trimesh = pytest.importorskip("trimesh")
    v, f = icosphere(1)
    for wrong in ((v, f), trimesh.Trimesh(v, f, process=False)):
        with pytest.raises(TypeError, match="displaced must be what displace.. or bump.. returned"):
            save_preview((v, f), wrong, str(tmp_path / "x.png"))


def test_preview_takes_the_prepare_options_displace_takes(tmp_path):
    pytest.importorskip("pyvista")
    from perlin_warp.preview import prepared_pair

    v, f = icosphere(1)
    for options in (dict(crease_angle=30), dict(subdivide=1, mask=np.linspace(0, 1, len(v)))):
        image = preview((v, f), noise=NOISE, screenshot=str(tmp_path / "x.png"), window_size=SMALL, device="cpu",
                        **options)
        assert image.shape[:2] == (SMALL[1], SMALL[0])
    # What is displaced carries them, with or without a subdivision (alone they had been dropped).
    cube = (np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=float),
            np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                      [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]))
    base, work, rest = prepared_pair(cube, dict(crease_angle=30.0, device="cpu"))
    sizes = [len(pw.displace(m, NOISE, amplitude=0.1).vertices) for m in (base, work)]
    assert (sizes, rest) == ([8, 24], {})  # the creased cube has a vertex per side at each corner
    zeros = np.zeros(8)
    base, work, rest = prepared_pair(cube, dict(mask=zeros, device="cpu"))
    assert work.mask is not None and rest == {}
    flat = pw.displace(work, NOISE, amplitude=0.1)
    assert np.abs(flat.height).max() == 0.0


@pytest.mark.parametrize("scale", [1e-28, 1e30])
def test_meshes_of_any_accepted_size_fill_the_picture_as_a_unit_one_does(tmp_path, scale):
    # Under ~1e-20 units VTK drew nothing (empty panels, no error); such meshes are drawn scaled to a unit box.
    pytest.importorskip("pyvista")
    v, f = icosphere(2)

    def covered(image):
        return float((np.abs(image[20:].astype(int) - image[0, 0].astype(int)).sum(-1) > 10).mean())

    unit = preview((v, f), noise=NOISE, screenshot=str(tmp_path / "u.png"), window_size=SMALL, device="cpu")
    sized = preview((v * scale, f), noise=pw.Noise(frequency=1.5 / scale, octaves=3, seed=7),
                    screenshot=str(tmp_path / "s.png"), window_size=SMALL, device="cpu")
    assert covered(unit) > 0.2
    assert covered(sized) == pytest.approx(covered(unit), abs=0.03)
