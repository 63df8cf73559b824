"""The examples run at tiny sizes, in-process, and write non-empty outputs."""

import importlib.util
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
CASES = [
    ("terrain", ["--resolution", "12"], ["terrain.ply"], "terrain.png"),
    ("asteroid", ["--subdivisions", "2"], ["asteroid.obj"], "asteroid.png"),
    ("bump_vs_displace", ["--subdivide", "1"], ["bumped.obj", "displaced.obj"], "bump_vs_displace.png"),
    ("eroded_terrain", ["--resolution", "12"], ["eroded_terrain.ply"], "eroded_terrain.png"),
    ("marble_rock", ["--subdivisions", "2"], ["marble_rock.obj"], "marble_rock.png"),
    ("curl_blob", ["--subdivisions", "2"], ["curl_blob.obj"], "curl_blob.png"),
]


def _load(name):
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _can_render() -> str:
    """Empty when pyvista can render off-screen here, else the reason it cannot."""
    try:
        import pyvista as pv
    except ImportError:
        return "pyvista is not installed"
    plotter = pv.Plotter(off_screen=True, window_size=(64, 64))
    try:
        return "" if plotter.ren_win.SupportsOpenGL() else "VTK found no OpenGL context"
    finally:
        plotter.close()


@pytest.mark.parametrize("render", [False, True], ids=["mesh", "render"])
@pytest.mark.parametrize("name, size, meshes, picture", CASES, ids=[c[0] for c in CASES])
def test_example_runs(name, size, meshes, picture, render, tmp_path):
    argv = size + ["--out", str(tmp_path), "--device", "cpu"]
    if render:
        reason = _can_render()
        if reason:
            pytest.skip(f"cannot render: {reason}")
    else:
        argv.append("--no-render")
    assert _load(name).main(argv) == 0
    expected = meshes + ([picture] if render else [])
    for file in expected:
        assert (tmp_path / file).stat().st_size > 0, file
    assert (tmp_path / picture).exists() == render
