"""The live tuner (off-screen, sliders driven from the test) and the option values <-> command line / preset module."""

import io
import os
import shlex

import numpy as np
import pytest

import perlin_warp as pw
from meshes_for_tests import icosphere
from perlin_warp.cli import build_parser, main
from perlin_warp.cli.command_line import displace_arguments, displace_command, preset_toml, values_from_api
from perlin_warp.cli.options import DEFAULTS, resolved_amplitude, resolved_noise, settings

DATA = os.path.join(os.path.dirname(__file__), "..", "data")
WUSON = os.path.join(DATA, "WusonOBJ.obj")
SMALL = (320, 260)


def parsed(argv):
    """The merged option values of ``perlin-warp displace IN OUT argv``, as the CLI computes them."""
    return settings(build_parser().parse_args(["displace", "in.obj", "out.obj", *argv])).values


# --- option values <-> command line and preset (no pyvista) ----------------------------------

COMMANDS = [
    [],
    ["--feature-size", "0.05", "--amplitude", "0.013", "--octaves", "6", "--seed", "0"],
    ["--frequency", "2.5", "--lacunarity", "3", "--gain", "0.45", "--fractal", "ridged", "--ridge-offset", "0.9",
     "--midlevel", "0.5", "--offset=-1.5,0,2e-7", "--direction=-0.2,0,1", "--no-antialias", "--no-weld"],
    ["--absolute", "--feature-size", "40", "--amplitude", "-2", "--target-edge-length", "5", "--weighting", "angle",
     "--normals", "geometric", "--device", "cpu", "--bump", "--period", "0.5,none,0.25", "--direction", "z"],
    ["--subdivide", "2", "--seed", "-7", "--amplitude", "0.1234567890123"],
]  # fmt: skip


@pytest.mark.parametrize("argv", COMMANDS)
def test_command_line_reads_back_as_the_same_settings(argv):
    values = parsed(argv)
    again = parsed(displace_arguments(values))
    assert again == values


@pytest.mark.parametrize("argv", COMMANDS)
def test_preset_reads_back_as_the_same_settings(argv, tmp_path):
    values = parsed(argv)
    path = tmp_path / "p.toml"
    path.write_text(preset_toml(values, header="a comment\non two lines"))
    assert parsed(["--preset", str(path)]) == values


def test_only_changed_options_are_written():
    assert displace_arguments(dict(DEFAULTS)) == []
    assert preset_toml(dict(DEFAULTS)).strip() == ""
    # A frequency wins over a feature size: only the winner is written.
    values = dict(DEFAULTS, frequency=2.0, feature_size=0.3)
    assert displace_arguments(values) == ["--frequency", "2.0"]


def test_a_preset_period_with_a_none_axis_is_the_flags_period(tmp_path):
    # The tuner writes the command line (key c) and the preset (key t) of what it read from a preset.
    path = tmp_path / "p.toml"
    path.write_text('period = [0.5, "none", 0.5]\n')
    from_preset = parsed(["--preset", str(path)])
    assert from_preset == parsed(["--period", "0.5,none,0.5"])
    assert displace_arguments(from_preset) == ["--period", "0.5,none,0.5"]
    assert 'period = [0.5, "none", 0.5]' in preset_toml(from_preset)
    path.write_text('period = "none"\n')
    assert parsed(["--preset", str(path)]) == parsed([])


def test_unknown_options_are_refused():
    with pytest.raises(ValueError, match="unknown"):
        displace_arguments({"colour": "red"})


def test_command_is_quoted_for_the_shell():
    command = displace_command(parsed(["--seed", "3"]), "my mesh.obj", "out dir/o.obj")
    assert shlex.split(command) == ["perlin-warp", "displace", "my mesh.obj", "out dir/o.obj", "--seed", "3"]


def test_api_arguments_give_the_same_noise_and_amplitude():
    noise = pw.Noise(frequency=0.75, octaves=5, lacunarity=3.0, gain=0.4, seed=11, fractal="turbulence",
                     offset=(0.5, -1.0, 2.0), period=(4.0, None, 8.0), ridge_offset=0.8)  # fmt: skip
    values = values_from_api(noise, 0.0625, bump=True, direction=(0, 0, 1), midlevel=0.5, antialias=False,
                             subdivide=1, device="cpu")  # fmt: skip
    s = settings(build_parser().parse_args(["displace", "i.obj", "o.obj", *displace_arguments(values)]))
    diagonal = 123.0  # --absolute: the mesh's size must not matter
    assert resolved_noise(s, diagonal)[0] == noise
    assert resolved_amplitude(s, diagonal, noise) == 0.0625
    assert s.bump is True and s.direction == (0.0, 0.0, 1.0) and s.midlevel == 0.5 and s.antialias is False
    assert s.subdivide == 1 and s.device == "cpu"
    # The rest of the Noise, and a crease angle (they were left out).
    warped = pw.Noise(frequency=1.5, octaves=3, seed=5, basis="simplex", warp=0.8, warp_octaves=2)
    values = values_from_api(warped, 0.07, crease_angle=20, device="cpu")
    s = settings(build_parser().parse_args(["displace", "i.obj", "o.obj", *displace_arguments(values)]))
    assert resolved_noise(s, diagonal)[0] == warped and s.crease_angle == 20.0


# --- the tuner, off-screen -------------------------------------------------------------------


@pytest.fixture(scope="module")
def pv():
    """pyvista, when installed and able to render here; else the test is skipped."""
    pyvista = pytest.importorskip("pyvista")
    from perlin_warp.scene import plotter

    try:
        plotter(True, SMALL, shape=(1, 1)).close()
    except RuntimeError as error:
        pytest.skip(f"no off-screen rendering here: {error}")
    return pyvista


NOISE = pw.Noise(frequency=1.2, octaves=3, seed=5)


@pytest.fixture
def tuner(pv):
    from perlin_warp.preview import preview

    v, f = icosphere(3)
    t = preview((v, f, v), noise=NOISE, amplitude=0.05, tune=True, off_screen=True, window_size=SMALL, device="cpu")
    t.stream = io.StringIO()
    yield t
    t.close()


def drag(tuner, name, value):
    """Move slider ``name`` to ``value`` and release it, as a user's mouse does."""
    widget = tuner.sliders[name]
    widget.GetRepresentation().SetValue(value)
    widget.InvokeEvent("InteractionEvent" if tuner.live_drag else "EndInteractionEvent")


def assert_shows_a_fresh_displacement(tuner):
    """The window's mesh equals a new displace() of the prepared mesh with the tuner's current settings."""
    fresh = pw.displace(tuner.prepared, tuner.noise, amplitude=tuner.amplitude)
    np.testing.assert_array_equal(np.asarray(tuner.poly.points), fresh.vertices.numpy())
    np.testing.assert_array_equal(tuner.poly.point_data["Normals"], fresh.normals.numpy())
    np.testing.assert_array_equal(tuner.poly.point_data["height"], fresh.height.numpy())
    lo, hi = tuner.actor.mapper.scalar_range
    assert (lo, hi) == (float(fresh.height.numpy().min()), float(fresh.height.numpy().max()))


def test_each_slider_redisplaces_in_place(tuner):
    arrays = [a.ptr for a in (tuner.result.vertices, tuner.result.normals, tuner.result.height)]
    poly, points = tuner.poly, np.array(tuner.poly.points)
    assert_shows_a_fresh_displacement(tuner)
    drag(tuner, "amplitude", 0.0812345)
    assert tuner.amplitude == 0.0812  # 3 significant digits, world units (API scale 1)
    assert_shows_a_fresh_displacement(tuner)
    drag(tuner, "feature_size", 0.4567)
    assert tuner.noise.frequency == 1.0 / 0.457
    drag(tuner, "octaves", 5.4)
    drag(tuner, "seed", 17.2)
    assert (tuner.noise.octaves, tuner.noise.seed) == (5, 17)
    assert_shows_a_fresh_displacement(tuner)
    drag(tuner, "seed", -1.0)
    assert tuner.noise.seed is None  # the slider's end: Perlin's reference noise
    assert_shows_a_fresh_displacement(tuner)
    # Same arrays, same pyvista mesh, and that mesh is what the actor draws.
    assert [a.ptr for a in (tuner.result.vertices, tuner.result.normals, tuner.result.height)] == arrays
    assert tuner.poly is poly and not np.array_equal(np.asarray(poly.points), points)
    mapper = tuner.actor.mapper
    mapper.GetInputAlgorithm().Update()  # what the next redraw draws
    np.testing.assert_array_equal(np.asarray(mapper.dataset.points), np.asarray(poly.points))


def test_slow_meshes_apply_on_release(pv, monkeypatch):
    import perlin_warp.tune as tune
    from perlin_warp.preview import preview

    monkeypatch.setattr(tune, "LIVE_DRAG_SECONDS", 0.0)  # as if one change took longer than any budget
    v, f = icosphere(2)
    t = preview((v, f), noise=NOISE, amplitude=0.05, tune=True, off_screen=True, window_size=SMALL, device="cpu")
    try:
        assert not t.live_drag
        widget = t.sliders["octaves"]
        widget.GetRepresentation().SetValue(2)
        widget.InvokeEvent("InteractionEvent")  # dragging: nothing yet
        assert t.noise.octaves == NOISE.octaves
        widget.InvokeEvent("EndInteractionEvent")  # released
        assert t.noise.octaves == 2
        assert_shows_a_fresh_displacement(t)
    finally:
        t.close()


def test_the_printed_command_follows_the_sliders(tuner):
    before = tuner.command()
    drag(tuner, "amplitude", 0.0333)
    drag(tuner, "octaves", 2)
    tuner.print_command()
    printed = tuner.stream.getvalue().splitlines()[-1]
    assert printed != before and printed == tuner.command()
    s = settings(build_parser().parse_args(shlex.split(printed)[1:]))
    assert resolved_noise(s, 1.0)[0] == tuner.noise
    assert resolved_amplitude(s, 1.0, tuner.noise) == tuner.amplitude == 0.0333
    assert shlex.split(printed)[2:4] == ["IN", "OUT"]


def test_an_invalid_value_changes_nothing(tuner):
    before = (tuner.noise, tuner.amplitude, dict(tuner.values), np.array(tuner.poly.points))
    with pytest.raises(ValueError, match="octaves"):
        tuner.set(octaves=40)
    assert (tuner.noise, tuner.amplitude, tuner.values) == before[:3]
    np.testing.assert_array_equal(np.asarray(tuner.poly.points), before[3])


def test_a_change_the_displacement_refuses_changes_nothing(tuner):
    # Noise takes amplitude 1e30; displace() refuses it (past float32 in the normals): the tuner stays as it was.
    before = (tuner.noise, tuner.amplitude, dict(tuner.values), dict(tuner._shown), tuner.command())
    with pytest.raises(ValueError, match="float32"):
        tuner.set(amplitude=1e30)
    assert (tuner.noise, tuner.amplitude, tuner.values, tuner._shown, tuner.command()) == before
    tuner.set(octaves=2)  # and the next change works
    assert tuner.noise.octaves == 2


def test_periodic_noise_keeps_whole_cells_on_every_axis(pv):
    from perlin_warp.preview import preview

    v, f = icosphere(2)
    noise = pw.Noise(frequency=10.0, octaves=2, period=(0.2, None, 0.3))  # (2 and 3 cells)
    t = preview((v, f), noise=noise, amplitude=0.05, tune=True, off_screen=True, window_size=SMALL, device="cpu")
    try:
        for size in (0.0633, 0.07, 0.2):  # the first axis alone would take 0.2/3 (4.5 cells on the second), ...
            t.set(feature_size=size)
            for period in (0.2, 0.3):
                cells = period * t.noise.frequency
                assert cells == pytest.approx(round(cells), abs=1e-6) and round(cells) >= 1
    finally:
        t.close()


def test_periodic_noise_keeps_whole_cells(pv):
    from perlin_warp.preview import preview

    v, f = icosphere(2)
    noise = pw.Noise(frequency=2.0, octaves=2, period=(3.0, None, 3.0))
    t = preview((v, f), noise=noise, amplitude=0.05, tune=True, off_screen=True, window_size=SMALL, device="cpu")
    try:
        drag(t, "feature_size", 0.7)
        cells = 3.0 * t.noise.frequency
        assert cells == pytest.approx(round(cells), rel=1e-9) and round(cells) == 4  # 3 / 0.7 = 4.3 -> 4
        s = settings(build_parser().parse_args(shlex.split(t.command())[1:]))
        assert resolved_noise(s, 1.0)[0] == t.noise
    finally:
        t.close()


def test_bump_tuning_keeps_positions(pv):
    from perlin_warp.preview import preview

    v, f = icosphere(2)
    t = preview((v, f), noise=NOISE, bump=True, tune=True, off_screen=True, window_size=SMALL, device="cpu")
    try:
        drag(t, "amplitude", 0.2)
        np.testing.assert_array_equal(np.asarray(t.poly.points), v.astype(np.float32))
        fresh = pw.bump(t.prepared, t.noise, amplitude=t.amplitude)
        np.testing.assert_array_equal(t.poly.point_data["Normals"], fresh.normals.numpy())
        assert "--bump" in t.command()
    finally:
        t.close()


def test_resolution_colours_follow_the_change(pv):
    from perlin_warp.preview import preview

    v, f = icosphere(2)
    t = preview((v, f), noise=NOISE, amplitude=0.02, scalars="resolution", tune=True, off_screen=True,
                window_size=SMALL, device="cpu")  # fmt: skip
    try:
        drag(t, "amplitude", 0.1)
        expected = pw.normal_disagreement(t.prepared, t.noise, amplitude=t.amplitude)
        np.testing.assert_array_equal(t.poly.point_data["resolution"], expected)
    finally:
        t.close()


def test_the_window_redraws_the_change(tuner):
    first = tuner.plotter.screenshot(return_img=True)
    drag(tuner, "amplitude", 0.19)
    second = tuner.plotter.screenshot(return_img=True)
    assert np.abs(first.astype(float) - second.astype(float)).mean() > 1.0


def test_tune_refuses_what_it_cannot_do(pv, tmp_path):
    from perlin_warp.preview import preview

    v, f = icosphere(1)
    with pytest.raises(ValueError, match="screenshot"):
        preview((v, f), tune=True, screenshot=tmp_path / "x.png")
    with pytest.raises(ValueError, match="one point"):
        preview((np.zeros((3, 3)), np.array([[0, 1, 2]])), tune=True, off_screen=True, device="cpu")
    with pytest.raises(ValueError, match="PreparedMesh"):
        preview(pw.prepare((v, f), device="cpu"), tune=True, off_screen=True)
    import warp as wp

    on_device = pw.prepare((wp.array(v.astype(np.float32), dtype=wp.vec3, device="cpu"),
                            wp.array(f.astype(np.int32), dtype=wp.vec3i, device="cpu")))  # fmt: skip
    for fixed in ({"subdivide": 1}, {"weld": False}, {"weighting": "angle"}, {"target_edge_length": 0.1}):
        with pytest.raises(ValueError, match="fixed by prepare"):
            preview(on_device, tune=True, off_screen=True, **fixed)


@pytest.mark.parametrize("moves, tuned", [
    ([("amplitude", 0.0123), ("feature_size", 0.2), ("seed", 4)],
     ("--amplitude", "0.0123", "--feature-size", "0.2", "--seed", "4")),
    # The feature size alone: the window keeps the amplitude it showed, so the command must say it (displace
    # would work out another from the new feature size).
    ([("feature_size", 0.2)], ("--feature-size", "0.2", "--amplitude")),
])
def test_cli_tune_end_to_end(pv, monkeypatch, tmp_path, capsys, moves, tuned):
    """``preview --tune``: drag the sliders, press c and t; the printed command and the preset give the same file."""
    import perlin_warp.preview as preview_module
    import perlin_warp.scene as scene
    from perlin_warp.tune import Tuner

    seen = {}

    def user(self):  # what a user does in the window, instead of opening it
        for name, value in moves:
            drag(self, name, value)
        self.print_command()  # the c key
        self._save_preset_key()  # the t key
        seen["points"] = np.array(self.poly.points)

    monkeypatch.setattr(preview_module, "has_display", lambda: True)
    monkeypatch.setattr(scene, "use_off_screen", lambda *args: True)
    monkeypatch.setattr(Tuner, "show", user)
    preset = tmp_path / "tuned.toml"
    started = ["--octaves", "3", "--fractal", "ridged", "--midlevel", "0.5", "--device", "cpu"]
    assert main(["preview", WUSON, "--tune", *started, "--save-preset", str(preset), "-q"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].startswith("saved preset") and lines[2] == lines[0]  # the final command repeats the c key's
    argv = shlex.split(lines[0])
    assert argv[:3] == ["perlin-warp", "displace", WUSON]
    assert [a for a in started if a in argv] == started  # the options the preview started with ...
    for option in tuned:  # ... and the tuned values
        assert option in argv

    by_command, by_preset = tmp_path / "a.obj", tmp_path / "b.obj"
    assert main(argv[1:3] + [str(by_command)] + argv[4:] + ["-q"]) == 0
    assert main(["displace", WUSON, str(by_preset), "--preset", str(preset), "-q"]) == 0
    assert by_command.read_bytes() == by_preset.read_bytes()
    written = np.array([[float(t) for t in line.split()[1:4]] for line in by_command.read_text().splitlines()
                        if line.startswith("v ")])  # fmt: skip
    # The window's float32 mesh against the CLI's float64 one: the same surface to float32 rounding.
    diagonal = np.linalg.norm(written.max(axis=0) - written.min(axis=0))
    np.testing.assert_allclose(seen["points"], written, rtol=0, atol=1e-6 * diagonal)


def test_tuning_a_mesh_prepared_with_angle_weighting(pv):
    from perlin_warp.preview import preview

    v, f = icosphere(2)
    t = preview((v, f), noise=NOISE, amplitude=0.05, weighting="angle", tune=True, off_screen=True,
                window_size=SMALL, device="cpu")  # fmt: skip
    try:
        assert t.prepared.weighting == "angle" and "--weighting angle" in t.command()
        drag(t, "octaves", 2)
        fresh = pw.displace(t.prepared, t.noise, amplitude=t.amplitude, weighting="angle")
        np.testing.assert_array_equal(np.asarray(t.poly.points), fresh.vertices.numpy())
    finally:
        t.close()


def test_normal_disagreement_takes_every_prepare_option_displace_takes():
    # crease_angle and mask belong to the preparation (they were passed on to displace(PreparedMesh), refused).
    v, f = icosphere(2)
    noise = pw.Noise(frequency=2.0, seed=1)
    creased = pw.normal_disagreement((v, f), noise, amplitude=0.05, crease_angle=30, device="cpu")
    prepared = pw.prepare((v, f), crease_angle=30, device="cpu")
    np.testing.assert_array_equal(creased, pw.normal_disagreement(prepared, noise, amplitude=0.05))
    mask = np.linspace(0.0, 1.0, len(v))  # one value per input vertex, as displace() takes it
    masked = pw.normal_disagreement((v, f), noise, amplitude=0.05, subdivide=1, mask=mask, device="cpu")
    prepared = pw.prepare((v, f), subdivide=1, mask=mask, device="cpu")
    np.testing.assert_array_equal(masked, pw.normal_disagreement(prepared, noise, amplitude=0.05))
