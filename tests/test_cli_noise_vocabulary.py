"""The CLI's noise-vocabulary flags (--basis, --warp, --warp-octaves, --fractal erosion, --direction curl) and presets."""

import numpy as np
import pytest
import trimesh
from meshes_for_tests import icosphere

from perlin_warp import Noise, displace
from perlin_warp.cli import main


@pytest.fixture
def sphere_ply(tmp_path):
    vertices, faces = icosphere(3)
    path = tmp_path / "sphere.ply"
    trimesh.Trimesh(vertices, faces, process=False).export(path)
    return path


def run(*argv):
    return main([str(a) for a in argv])


FLAGS = [
    (["--basis", "simplex", "--seed", "4"], dict(basis="simplex", seed=4), "normal"),
    (["--fractal", "erosion", "--octaves", "3"], dict(fractal="erosion", octaves=3), "normal"),
    (["--warp", "0.8", "--warp-octaves", "2", "--octaves", "3"], dict(warp=0.8, warp_octaves=2, octaves=3), "normal"),
    (["--direction", "curl", "--octaves", "2"], dict(octaves=2), "curl"),
]


@pytest.mark.parametrize("flags, options, direction", FLAGS, ids=[" ".join(f[0]) for f in FLAGS])
def test_flags_give_the_api_result(sphere_ply, tmp_path, flags, options, direction):
    out = tmp_path / "out.ply"
    common = ["--absolute", "--frequency", "1.5", "--amplitude", "0.05", "--device", "cpu", "-q"]
    assert run("displace", sphere_ply, out, *common, *flags, "--direction", direction) == 0
    mesh = trimesh.load(sphere_ply, process=False)
    expected = displace(mesh, Noise(frequency=1.5, **{"octaves": 4, **options}), amplitude=0.05, direction=direction, device="cpu")
    written = trimesh.load(out, process=False)
    np.testing.assert_allclose(np.asarray(written.vertices), np.asarray(expected.vertices), rtol=0, atol=1e-6)
    assert np.abs(np.asarray(written.vertices) - np.asarray(mesh.vertices)).max() > 1e-3


def test_preset_sets_the_new_options(sphere_ply, tmp_path):
    preset = tmp_path / "marble.toml"
    preset.write_text('[noise]\nbasis = "simplex"\nwarp = 1.2\nwarp_octaves = 2\nfractal = "erosion"\nseed = 3\n')
    assert run("displace", sphere_ply, tmp_path / "a.ply", "--preset", preset, "--device", "cpu", "-q") == 0
    # A flag overrides the preset.
    assert run("displace", sphere_ply, tmp_path / "b.ply", "--preset", preset, "--warp", "0", "--device", "cpu", "-q") == 0
    a, b = (np.asarray(trimesh.load(tmp_path / f, process=False).vertices) for f in ("a.ply", "b.ply"))
    assert np.abs(a - b).max() > 1e-4


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--basis", "value"], "invalid choice: 'value'"),
        (["--warp", "-1"], "--warp = -1.0 is invalid"),
        (["--warp-octaves", "0"], "--warp-octaves = 0 is invalid"),
        (["--basis", "simplex", "--period", "1"], "--period = (1.0, 1.0, 1.0) is invalid: must be None with basis='simplex'"),
    ],
)
def test_bad_values_are_one_line_and_exit_2(sphere_ply, tmp_path, capsys, flags, message):
    out = tmp_path / "out.ply"
    assert run("displace", sphere_ply, out, "--device", "cpu", *flags) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not out.exists()
