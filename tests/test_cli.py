"""The perlin-warp CLI, in-process: round trips, failure behaviour, determinism, presets."""

import os
import pickle
import stat
import subprocess
import sys

import numpy as np
import pytest
import trimesh
from meshes_for_tests import icosphere

from perlin_warp.cli import main
from perlin_warp.cli.errors import CliError

# A textured, grouped OBJ with quads, an n-gon, materials and smoothing groups:
# a cube (8 v) with a seam in UV space (14 vt) plus a pentagon cap on top.
CUBE_OBJ = """\
# test cube
mtllib cube.mtl
o cube
v -1 -1 -1
v 1 -1 -1
v 1 1 -1
v -1 1 -1
v -1 -1 1
v 1 -1 1
v 1 1 1
v -1 1 1
v 0 0 1.5
v 0.8 0.6 1.2
vt 0 0
vt 1 0
vt 1 1
vt 0 1
vt 0.5 0.5
vn 0 0 1
g bottom
usemtl stone
s 1
f 1/1 4/4 3/3 2/2
g sides
f 1/1 2/2 6/3 5/4
f 2/1 3/2 7/3 6/4
usemtl moss
s off
f 3/1 4/2 8/3 7/4
f 4/1 1/2 5/3 8/4
g top
s 2
f 5/1 6/2 10/5 9/3 8/4
f 6/1 7/2 10/3
f 7/1 8/2 9/3 10/4
"""


def write(path, text):
    path.write_text(text)
    return str(path)


def parse_obj_text(path):
    """Independent of perlin_warp.obj: statements, v/vn rows and face corners (v, vt) from the text."""
    other, v, vn, faces = [], [], [], []
    for line in open(path).read().splitlines():
        tokens = line.split()
        if not tokens or tokens[0] == "#":
            continue
        if tokens[0] == "v":
            v.append([float(t) for t in tokens[1:4]])
        elif tokens[0] == "vn":
            vn.append([float(t) for t in tokens[1:4]])
        elif tokens[0] == "f":
            corners = [c.split("/") for c in tokens[1:]]
            faces.append(tuple((int(c[0]), int(c[1]) if len(c) > 1 and c[1] else None) for c in corners))
            other.append(("f", len(faces) - 1))
        else:
            other.append(tuple(tokens))
    return other, np.array(v), np.array(vn), faces


@pytest.fixture
def cube(tmp_path):
    return write(tmp_path / "cube.obj", CUBE_OBJ)


@pytest.fixture
def sphere_ply(tmp_path):
    vertices, faces = icosphere(3)
    path = str(tmp_path / "sphere.ply")
    trimesh.Trimesh(vertices, faces, process=False).export(path)
    return path


def run(*argv):
    return main([str(a) for a in argv])


def test_obj_round_trip_keeps_everything_but_v_and_vn(cube, tmp_path):
    out = tmp_path / "out.obj"
    # --no-antialias: on this 10-vertex cube every octave would fade out (by design)
    assert run("displace", cube, out, "--device", "cpu", "--amplitude", "0.05", "--no-antialias", "-q") == 0
    statements_in, v_in, _, faces_in = parse_obj_text(cube)
    statements_out, v_out, vn_out, faces_out = parse_obj_text(out)
    # groups, objects, materials, smoothing groups, mtllib: same, same order, same place among faces
    assert [s for s in statements_out if s[0] not in ("vt",)] == [s for s in statements_in if s[0] not in ("vt", "vn")]
    # faces as written: quads stay quads, the pentagon a pentagon, same v and vt indices per corner
    assert faces_out == faces_in
    assert v_out.shape == v_in.shape and not np.allclose(v_out, v_in)
    # one unit normal per vertex, and face corners point at them
    assert vn_out.shape == v_in.shape
    np.testing.assert_allclose(np.linalg.norm(vn_out[:9], axis=1), 1.0, atol=1e-5)
    for line in open(out):
        if line.startswith("f "):
            for corner in line.split()[1:]:
                v, vt, vn = corner.split("/")
                assert vn == v


def test_output_loads_in_trimesh_pyvista_and_meshio(cube, sphere_ply, tmp_path):
    out_obj = tmp_path / "out.obj"
    assert run("displace", cube, out_obj, "--device", "cpu", "-q") == 0
    loaded = trimesh.load(out_obj, process=False, force="mesh")
    assert len(loaded.faces) == 2 + 4 * 2 + 3 + 1 + 2  # every polygon fan-triangulated by trimesh
    out_ply = tmp_path / "out.ply"
    assert run("displace", sphere_ply, out_ply, "--device", "cpu", "-q") == 0
    vertices, faces = icosphere(3)
    for reader in ("trimesh", "pyvista", "meshio"):
        if reader == "trimesh":
            mesh = trimesh.load(out_ply, process=False)
            n_v, n_f = len(mesh.vertices), len(mesh.faces)
        elif reader == "pyvista":
            pv = pytest.importorskip("pyvista")
            mesh = pv.read(out_ply)
            n_v, n_f = mesh.n_points, mesh.n_cells
        else:
            meshio = pytest.importorskip("meshio")
            mesh = meshio.read(out_ply)
            n_v, n_f = len(mesh.points), sum(len(c.data) for c in mesh.cells)
        assert (n_v, n_f) == (len(vertices), len(faces)), reader
    pv = pytest.importorskip("pyvista")
    obj_mesh = pv.read(str(out_obj))
    assert obj_mesh.n_cells == 8  # VTK keeps the polygons


@pytest.mark.parametrize("ext", [".ply", ".stl", ".off", ".glb", ".obj"])
def test_other_formats(sphere_ply, tmp_path, ext):
    out = tmp_path / f"out{ext}"
    assert run("displace", sphere_ply, out, "--device", "cpu", "-q") == 0
    mesh = trimesh.load(out, process=False, force="mesh")
    assert len(mesh.faces) == len(icosphere(3)[1])
    radii = np.linalg.norm(np.asarray(mesh.vertices), axis=1)
    assert 0.9 < radii.min() < 1.0 < radii.max() < 1.1


def test_same_command_twice_is_byte_identical(cube, sphere_ply, tmp_path):
    for source, ext in ((cube, ".obj"), (sphere_ply, ".ply")):
        a, b = tmp_path / f"a{ext}", tmp_path / f"b{ext}"
        for out in (a, b):
            assert run("displace", source, out, "--device", "cpu", "--seed", "3", "--octaves", "5", "--no-antialias", "-q") == 0
        assert a.read_bytes() == b.read_bytes()


def test_bump_keeps_positions(cube, tmp_path):
    out = tmp_path / "bump.obj"
    assert run("displace", cube, out, "--bump", "--device", "cpu", "-q") == 0
    _, v_in, _, _ = parse_obj_text(cube)
    _, v_out, vn_out, _ = parse_obj_text(out)
    np.testing.assert_allclose(v_out, v_in, atol=1e-6)
    assert len(vn_out) == len(v_in)


def test_scale_relative_defaults_on_a_small_and_a_huge_mesh(tmp_path):
    vertices, faces = icosphere(4)
    relative = []
    for size in (15.0, 750.0):  # a 30-unit ant and a 1500-unit airplane
        src = tmp_path / f"s{size}.ply"
        trimesh.Trimesh(vertices * size, faces, process=False).export(src)
        out = tmp_path / f"o{size}.ply"
        assert run("displace", src, out, "--device", "cpu", "-q") == 0
        moved = np.linalg.norm(np.asarray(trimesh.load(out, process=False).vertices), axis=1) - size
        relative.append(moved / (2 * np.sqrt(3) * size))
    assert 0.002 < np.abs(relative[0]).max() <= 0.02
    np.testing.assert_allclose(relative[0], relative[1], atol=1e-6)


def test_absolute_units_and_verbose_report(sphere_ply, tmp_path, capsys):
    out = tmp_path / "out.ply"
    code = run("displace", sphere_ply, out, "--device", "cpu", "--absolute", "--feature-size", "0.5", "--amplitude", "0.1", "-v")
    assert code == 0
    err = capsys.readouterr().err
    assert "frequency 2 (feature size 0.5), amplitude 0.1" in err
    assert "mean edge length" in err and "octave weights" in err


def test_coarse_mesh_warning_suggests_subdivision(tmp_path, capsys):
    vertices, faces = icosphere(1)
    src = tmp_path / "coarse.ply"
    trimesh.Trimesh(vertices, faces, process=False).export(src)
    assert run("displace", src, tmp_path / "o.ply", "--device", "cpu", "--feature-size", "0.05") == 0
    err = capsys.readouterr().err
    assert "too coarse" in err and "--subdivide" in err
    # subdividing (opt-in) changes the topology and silences the warning
    assert run("displace", src, tmp_path / "s.ply", "--device", "cpu", "--feature-size", "0.05", "--subdivide", "4") == 0
    err = capsys.readouterr().err
    assert "too coarse" not in err
    assert len(trimesh.load(tmp_path / "s.ply", process=False).faces) == len(faces) * 4**4
    # Features no subdivision within 8 levels could resolve: the advice is the feature size, said once.
    assert run("displace", src, tmp_path / "t.ply", "--device", "cpu", "--feature-size", "0.00001") == 0
    err = capsys.readouterr().err
    assert "too coarse" in err and "--subdivide" not in err and err.count("--feature-size") == 1, err


def test_presets_and_flags_override_them(sphere_ply, tmp_path, capsys):
    preset = write(tmp_path / "p.toml", 'octaves = 2\nfractal = "ridged"\n[displace]\namplitude = 0.02\n')
    assert run("displace", sphere_ply, tmp_path / "a.ply", "--preset", preset, "--device", "cpu", "-v") == 0

    def octaves_reported(err):
        line = err.split("octave weights after anti-aliasing: ")[1].splitlines()[0]
        return len(line.split(","))

    assert octaves_reported(capsys.readouterr().err) == 2
    assert run("displace", sphere_ply, tmp_path / "b.ply", "--preset", preset, "--octaves", "3", "--device", "cpu", "-v") == 0
    assert octaves_reported(capsys.readouterr().err) == 3
    bad = write(tmp_path / "bad.toml", "octavez = 2\n")
    assert run("displace", sphere_ply, tmp_path / "c.ply", "--preset", bad) == 2
    assert "unknown option 'octavez'" in capsys.readouterr().err


def test_help_and_version(capsys):
    assert run("--help") == 0
    assert "exit codes" in capsys.readouterr().out
    assert run("displace", "--help") == 0
    assert "examples:" in capsys.readouterr().out
    assert run("--version") == 0
    assert capsys.readouterr().out.startswith("perlin-warp ")


def test_a_command_loads_only_the_obj_kernels_it_uses(cube, sphere_ply, tmp_path):
    from perlin_warp import _launch, _obj_kernels, _obj_write_kernels

    reader, writer = (_obj_kernels.count_pieces.module.name, "cpu"), (_obj_write_kernels.measure_units.module.name, "cpu")
    _launch._loaded.clear()  # (everything is compiled by now: loading again is cheap)
    assert run("displace", sphere_ply, tmp_path / "from_ply.obj", "--device", "cpu", "-q") == 0
    assert writer in _launch._loaded and reader not in _launch._loaded
    _launch._loaded.clear()
    assert run("displace", cube, tmp_path / "from_obj.ply", "--device", "cpu", "-q") == 0
    assert reader in _launch._loaded and writer not in _launch._loaded


def test_console_entry_returns_mains_exit_code_and_freezes_the_heap(monkeypatch, capsys):
    import gc

    from perlin_warp.cli import console_main

    import signal

    monkeypatch.setattr(sys, "argv", ["perlin-warp", "--version"])
    handlers = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    try:
        assert console_main() == 0
        assert gc.get_freeze_count() > 0  # the collections at interpreter exit will skip what is alive now
        gc.unfreeze()
        monkeypatch.setattr(sys, "argv", ["perlin-warp", "displace"])  # missing IN and OUT: a usage error
        assert console_main() == 2
        assert "error" in capsys.readouterr().err
    finally:
        gc.unfreeze()  # this test process goes on
        signal.signal(signal.SIGINT, handlers[0])
        signal.signal(signal.SIGTERM, handlers[1])


def test_python_dash_m_entry_point(cube, tmp_path):
    out = tmp_path / "m.obj"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([os.path.dirname(os.path.dirname(__file__))] + sys.path))
    done = subprocess.run([sys.executable, "-m", "perlin_warp", "displace", cube, str(out), "--device", "cpu"],
                          capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("wrote ")
    # no Warp banner or no-GPU notice, no traceback: only our own (coarse-mesh) warning
    assert "Warp" not in done.stderr and "Traceback" not in done.stderr
    assert out.exists()


def test_a_closed_stdout_after_the_output_is_written_ends_quietly(cube, tmp_path):
    # ``perlin-warp displace IN OUT | true``: the output was whole, yet "error: BrokenPipeError", exit 1.
    out = tmp_path / "m.obj"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([os.path.dirname(os.path.dirname(__file__))] + sys.path))
    command = subprocess.Popen([sys.executable, "-m", "perlin_warp", "displace", cube, str(out), "--device", "cpu"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    command.stdout.close()  # (no reader: the summary line's write breaks the pipe)
    err = command.stderr.read()
    assert command.wait(timeout=300) == 141, err  # (128 + SIGPIPE, as a shell reports it)
    assert "error" not in err and "Traceback" not in err and "Exception ignored" not in err, err
    assert sum(line.startswith("v ") for line in open(out)) == sum(line.startswith("v ") for line in open(cube))


OUT_OF_RANGE_PLY = """ply
format ascii 1.0
element vertex 3
property float x
property float y
property float z
element face 1
property list uchar int vertex_indices
end_header
0 0 0
1 0 0
0 1 0
3 0 1 7
"""
# An ASCII PLY cut short in its vertex rows (trimesh reads the rows it finds, and no faces).
TRUNCATED_ASCII_PLY = ("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
                       "element face 2\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n")
CUT_ASCII_PLY = ("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
                 "element face 2\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n1 1 0\n"
                 "3 0 1 2\n")
CUT_OFF = "OFF\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n1 1 0\n3 0 1 2\n"
# Quads cut inside their faces: trimesh splits each into two triangles, so its face count passed the
# header's (4 triangles from 2 of 3 quads), and a row cut short became a triangle of what it held.
QUADS_OFF = ("OFF\n8 3 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n0 0 1\n1 0 1\n1 1 1\n0 1 1\n4 0 1 2 3\n4 4 5 6 7\n"
             "4 0 1 5 4\n")
CUT_QUADS_OFF = QUADS_OFF[:QUADS_OFF.rindex("4 0 1 5 4")]
CUT_ROW_OFF = QUADS_OFF[:-4] + "\n"
SHORT_PLY = ("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
             "end_header\n1 2\n")
EDGES_PLY = ("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
             "element edge 2\nproperty int vertex1\nproperty int vertex2\nend_header\n0 0 0\n1 0 0\n0 1 0\n0 1\n1 2\n")


def point_cloud_ply(folder):
    path = str(folder / "points.ply")
    trimesh.PointCloud(np.random.default_rng(0).random((50, 3))).export(path)
    return path


def fifo(path):
    os.mkfifo(path)  # (nothing ever writes to it: a read would wait forever)
    return str(path)


NAN_OBJ = "v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n"
NO_FACES_OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\n"
GARBAGE = "this is not a mesh\n\x00\x01\x02"


@pytest.mark.parametrize(
    "setup, argv_tail, code, message",
    [
        (lambda d: str(d / "missing.obj"), [], 1, "does not exist"),
        (lambda d: write(d / "empty.obj", ""), [], 1, "is empty"),
        (lambda d: str(d), [], 2, "unknown mesh format"),
        (lambda d: write(d / "mesh.xyz", "1 2 3"), [], 2, "unknown mesh format"),
        (lambda d: write(d / "garbage.obj", GARBAGE), [], 1, "garbage.obj"),
        (lambda d: write(d / "garbage.ply", GARBAGE), [], 1, "garbage.ply"),
        (lambda d: write(d / "noface.obj", NO_FACES_OBJ), [], 1, "no faces"),
        (lambda d: write(d / "nan.obj", NAN_OBJ), [], 1, "NaN"),
        (lambda d: write(d / "c.obj", CUBE_OBJ), ["--octaves", "0"], 2, "--octaves"),
        (lambda d: write(d / "c.obj", CUBE_OBJ), ["--fractal", "wobbly"], 2, "--fractal"),
        (lambda d: write(d / "c.obj", CUBE_OBJ), ["--feature-size", "-1"], 2, "--feature-size"),
        (lambda d: write(d / "c.obj", CUBE_OBJ), ["--target-edge-length", "0"], 2, "--target-edge-length"),
        (lambda d: write(d / "c.obj", CUBE_OBJ), ["--amplitude", "big"], 2, "--amplitude"),
        (lambda d: write(d / "c.obj", CUBE_OBJ), ["--direction", "1,2"], 2, "--direction"),
        (lambda d: write(d / "c.obj", CUBE_OBJ), ["--subdivide", "1", "--target-edge-length", "0.1"], 2, "not allowed"),
        (lambda d: write(d / "c.obj", CUBE_OBJ), ["--device", "tpu"], 2, "--device"),
        (lambda d: write(d / "c.obj", CUBE_OBJ), ["--preset", "/no/such.toml"], 2, "preset"),
        (lambda d: write(d / "c.obj", CUBE_OBJ), ["--direction", "5"], 2, "three numbers"),
        (lambda d: write(d / "c.obj", CUBE_OBJ), ["--direction", "up"], 2, "normal, x, y, z, vector"),
        (lambda d: write(d / "c.obj", CUBE_OBJ), ["--direction", "0,0,0"], 2, "not all 0"),
        (lambda d: write(d / "oor.ply", OUT_OF_RANGE_PLY), [], 1, "faces refer to vertex 7"),
        (lambda d: write(d / "oor.ply", OUT_OF_RANGE_PLY), ["--target-edge-length", "0.1", "--force"], 1,
         "faces refer to vertex 7"),
        (lambda d: write(d / "short.ply", SHORT_PLY), [], 1,
         "not a valid PLY file: line 8: its 'vertex' row holds 2 numbers, not the 3 properties its header declares"),
        (lambda d: write(d / "trunc.ply", TRUNCATED_ASCII_PLY), [], 1, "its header declares 4 vertices but only 3 could"),
        # Cut inside the faces: trimesh reads the rows it finds (the command wrote the partial mesh, exit 0).
        (lambda d: write(d / "cut.ply", CUT_ASCII_PLY), [], 1, "its header declares 2 faces but only 1 could be read"),
        (lambda d: write(d / "cut.off", CUT_OFF), [], 1, "its header declares 2 faces but only 1 could be read"),
        (lambda d: write(d / "cut.off", CUT_QUADS_OFF), [], 1, "its header declares 3 faces but only 2 could be read"),
        (lambda d: write(d / "cut.off", CUT_ROW_OFF), [], 1, "its header declares 3 faces but only 2 could be read"),
        (lambda d: point_cloud_ply(d), [], 1, "is a point cloud (50 points, no faces)"),
        (lambda d: write(d / "edges.ply", EDGES_PLY), [], 1, "holds lines or points but no faces"),
        (lambda d: write(d / "c.obj", CUBE_OBJ), ["--target-edge-length", "0.00001"], 2,
         "the target edge length (3.775e-05 world units) subdivides"),
        (lambda d: write(d / "c.obj", CUBE_OBJ), ["--target-edge-length", "0.00001"], 2,
         "pass --force to make it anyway, or use a longer --target-edge-length"),
        (lambda d: write(d / "c.obj", CUBE_OBJ), ["--amplitude", "1e308"], 2,
         "--amplitude 1e+308 times the mesh's diagonal (3.77492) is past the float range"),
        (lambda d: fifo(d / "pipe.obj"), [], 1, "is not a regular file (a pipe or a device)"),
    ],
)
def test_failures_one_line_exit_code_no_output(tmp_path, capsys, setup, argv_tail, code, message):
    source = setup(tmp_path)
    out = tmp_path / "out.obj"
    assert run("displace", source, out, *argv_tail) == code
    err = capsys.readouterr().err
    # (a read that had to compile its kernels first said so: a progress line, before the file was known bad)
    err = "".join(line for line in err.splitlines(True) if not line.startswith("perlin-warp: compiling kernels"))
    assert err.count("\n") == 1 and err.startswith("perlin-warp: error: ")
    assert message in err
    assert "Traceback" not in err
    assert not out.exists()
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".perlin-warp-")]


def test_an_output_with_other_hard_links_is_replaced_and_the_warning_says_they_keep_the_old_file(cube, tmp_path,
                                                                                                  capsys):
    out, other = tmp_path / "out.obj", tmp_path / "other-name.obj"
    out.write_text("old\n")
    os.link(out, other)
    assert run("displace", cube, out, "--device", "cpu", "-q") == 0
    assert (f"warning: {str(out)!r} had 1 other hard link: it was replaced by a new file, and that one keeps the "
            "old content") in capsys.readouterr().err
    assert other.read_text() == "old\n" and out.read_text() != "old\n"
    assert os.stat(out).st_nlink == 1
    assert run("displace", cube, out, "--device", "cpu", "-q") == 0  # now a file of its own: nothing to say
    assert "hard link" not in capsys.readouterr().err


def test_output_location_failures(cube, tmp_path, capsys):
    assert run("displace", cube, tmp_path / "no" / "dir" / "out.obj") == 1
    assert "does not exist" in capsys.readouterr().err
    blocker = write(tmp_path / "file", "x")
    assert run("displace", cube, os.path.join(blocker, "out.obj")) == 1
    capsys.readouterr()
    assert run("displace", cube, cube) == 2
    assert "--force" in capsys.readouterr().err
    before = open(cube).read()
    assert run("displace", cube, cube, "--force", "--device", "cpu", "-q") == 0
    assert open(cube).read() != before
    if hasattr(os, "mkfifo"):
        # not a file to replace: renaming the result over it would swap the pipe (or, as root, a device) away
        pipe = tmp_path / "pipe.obj"
        os.mkfifo(pipe)
        assert run("displace", cube, pipe, "--device", "cpu") == 1
        assert "not a regular file" in capsys.readouterr().err
        assert stat.S_ISFIFO(os.stat(pipe).st_mode)


@pytest.mark.skipif(not hasattr(os, "statvfs"), reason="no statvfs here")
def test_an_unwritable_output_folder_says_whether_it_is_read_only(cube, tmp_path, monkeypatch, capsys):
    import types

    folder = tmp_path / "out"
    folder.mkdir()
    real_access, real_statvfs = os.access, os.statvfs
    monkeypatch.setattr(os, "access", lambda p, mode, **kw: False if mode == os.W_OK and str(p) == str(folder)
                        else real_access(p, mode, **kw))
    assert run("displace", cube, folder / "o.obj") == 1
    err = capsys.readouterr().err
    assert "cannot write to the output's directory" in err and err.rstrip().endswith("permission denied")
    read_only = types.SimpleNamespace(f_flag=os.ST_RDONLY)
    monkeypatch.setattr(os, "statvfs", lambda p: read_only if str(p) == str(folder) else real_statvfs(p))
    assert run("displace", cube, folder / "o.obj") == 1
    err = capsys.readouterr().err
    assert "it is on a read-only file system" in err and "permission denied" not in err
    assert not os.listdir(folder)


def test_interrupted_write_leaves_no_partial_file(cube, tmp_path, monkeypatch, capsys):
    out = tmp_path / "out.obj"
    out.write_text("previous content\n")

    def explode(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", explode)
    assert run("displace", cube, out, "--device", "cpu") == 1
    assert "No space left on device" in capsys.readouterr().err
    assert out.read_text() == "previous content\n"
    assert sorted(os.listdir(tmp_path)) == ["cube.obj", "out.obj"]


def test_debug_shows_the_traceback(tmp_path):
    # --debug lets the error propagate (Python prints the traceback) instead of the one-line message
    with pytest.raises(CliError, match="does not exist"):
        run("displace", tmp_path / "missing.obj", tmp_path / "o.obj", "--debug")


@pytest.mark.parametrize("scalars", ["height", "resolution", "none"])
def test_preview_command_writes_a_png(sphere_ply, tmp_path, capsys, scalars):
    pytest.importorskip("pyvista")
    png = tmp_path / f"{scalars}.png"
    code = run("preview", sphere_ply, "--screenshot", png, "--scalars", scalars, "--device", "cpu", "--subdivide", "1")
    if code == 1 and "cannot render" in capsys.readouterr().err:
        pytest.skip("VTK cannot render off-screen here")
    assert code == 0 and png.stat().st_size > 1000


def test_a_failed_screenshot_leaves_the_old_picture(sphere_ply, tmp_path, capsys, monkeypatch):
    pytest.importorskip("pyvista")
    from perlin_warp import preview

    png = tmp_path / "p.png"
    png.write_bytes(b"the old picture")
    real = preview.preview

    def render_then_fail(*args, screenshot=None, **kwargs):  # a disk that fills up mid-write
        real(*args, screenshot=screenshot, **kwargs)
        with open(screenshot, "r+b") as f:
            f.truncate(10)
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(preview, "preview", render_then_fail)
    assert run("preview", sphere_ply, "--screenshot", png, "--device", "cpu") == 1
    err = capsys.readouterr().err
    if "cannot render" in err:
        pytest.skip("VTK cannot render off-screen here")
    assert f"cannot write {str(png)!r}: No space left on device" in err
    assert png.read_bytes() == b"the old picture" and sorted(os.listdir(tmp_path)) == ["p.png", "sphere.ply"]


def test_image_extensions_in_upper_case(cube, sphere_ply, tmp_path, capsys):
    pytest.importorskip("pyvista")
    code = run("preview", sphere_ply, "--screenshot", tmp_path / "A.PNG", "--device", "cpu", "-q")
    if code == 1 and "cannot render" in capsys.readouterr().err:
        pytest.skip("VTK cannot render off-screen here")
    assert code == 0 and (tmp_path / "A.PNG").read_bytes()[:4] == b"\x89PNG"
    assert run("displace", cube, tmp_path / "o.obj", "--preview", tmp_path / "B.JPEG", "--device", "cpu", "-q") == 0
    assert (tmp_path / "B.JPEG").read_bytes()[:2] == b"\xff\xd8"


def test_preview_says_a_broken_mesh_is_the_files_fault(tmp_path, capsys):
    pytest.importorskip("pyvista")
    bad = tmp_path / "bad.ply"  # trimesh reads it; its face 2 names vertex 9, which does not exist
    bad.write_text("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
                   "element face 2\nproperty list uchar int vertex_indices\nend_header\n"
                   "0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 1 2\n3 0 2 9\n")
    assert run("preview", bad, "--screenshot", tmp_path / "p.png", "--device", "cpu") == 1
    err = capsys.readouterr().err
    assert "bad.ply" in err and err.count("\n") == 1 and not (tmp_path / "p.png").exists()


def test_displace_with_preview(cube, tmp_path, capsys):
    pytest.importorskip("pyvista")
    code = run("displace", cube, tmp_path / "o.obj", "--preview", tmp_path / "p.png", "--device", "cpu", "-q")
    if code == 1 and "cannot render" in capsys.readouterr().err:
        pytest.skip("VTK cannot render off-screen here")
    assert code == 0 and (tmp_path / "p.png").stat().st_size > 1000
    # JPEG as the API takes it; other image types are usage errors
    assert run("displace", cube, tmp_path / "o.obj", "--preview", tmp_path / "p.jpg", "--force", "-q") == 0
    assert (tmp_path / "p.jpg").read_bytes()[:2] == b"\xff\xd8"
    assert run("displace", cube, tmp_path / "o.obj", "--preview", tmp_path / "p.gif", "--force") == 2


def test_mask_from_a_colour_channel_and_from_an_attribute(tmp_path, capsys):
    sphere = trimesh.creation.icosphere(subdivisions=3)
    colours = np.zeros((len(sphere.vertices), 4), np.uint8)
    north = sphere.vertices[:, 2] > 0
    colours[north, 0] = 255
    colours[:, 3] = 255
    sphere.visual.vertex_colors = colours
    src = tmp_path / "painted.ply"
    sphere.export(src)
    out = tmp_path / "o.ply"
    assert run("displace", src, out, "--mask", "red", "--device", "cpu", "-q") == 0
    radius = np.linalg.norm(np.asarray(trimesh.load(out, process=False).vertices), axis=1)
    south = sphere.vertices[:, 2] < -0.1
    assert np.abs(radius[south] - 1).max() < 1e-6  # mask 0: not moved
    assert np.abs(radius[sphere.vertices[:, 2] > 0.1] - 1).max() > 1e-3
    assert run("displace", src, out, "--mask", "weight", "--device", "cpu") == 1
    assert "no vertex attribute 'weight'" in capsys.readouterr().err


def test_crease_angle_splits_a_cube_file(tmp_path):
    box = trimesh.creation.box(extents=(2, 2, 2))
    src, out = tmp_path / "box.ply", tmp_path / "o.ply"
    box.export(src)
    assert run("displace", src, out, "--crease-angle", "30", "--device", "cpu", "-q") == 0
    result = trimesh.load(out, process=False)
    assert len(result.vertices) == 24  # 8 corners x 3 sides
    assert run("displace", src, out, "--crease-angle", "200", "--device", "cpu") == 2


def test_outputs_get_the_usual_file_mode(sphere_ply, tmp_path):
    # as a plain open() would make them: 0o666 less the umask (mkstemp's 0o600 would hide them from others)
    umask = os.umask(0o022)
    try:
        for ext in (".ply", ".obj", ".stl"):
            out = tmp_path / f"mode{ext}"
            assert run("displace", sphere_ply, out, "--device", "cpu", "-q") == 0
            assert out.stat().st_mode & 0o777 == 0o644, ext
    finally:
        os.umask(umask)


CUBE_WITH_COLOURS = "".join(
    f"v {x} {y} {z} {0.5 + 0.5 * z} 0 0\n" for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)
) + "g box\n" + "".join(f"f {a} {b} {c}\n" for a, b, c in (
    (1, 3, 2), (2, 3, 4), (5, 6, 7), (6, 8, 7), (1, 2, 5), (2, 6, 5), (3, 7, 4), (4, 7, 8), (1, 5, 3), (3, 5, 7),
    (2, 4, 6), (4, 8, 6)))


def test_obj_creases_keep_v_lines_and_give_each_corner_its_normal(tmp_path):
    src, out = write(tmp_path / "cube.obj", CUBE_WITH_COLOURS), tmp_path / "o.obj"
    assert run("displace", src, out, "--crease-angle", "30", "--bump", "--device", "cpu", "-q") == 0
    lines_in = [line for line in open(src) if line.startswith("v ")]
    lines_out = [line for line in open(out) if line.startswith("v ")]
    assert lines_out == lines_in  # 8 v lines, as written (colours too)
    _, v, vn, faces = parse_obj_text(out)
    assert len(vn) == 24  # 8 corners x 3 sides
    # every corner's vn is its face's normal (independent: from the file's own positions)
    normal_of = {}
    for line in open(out):
        if line.startswith("f "):
            corners = [c.split("//") for c in line.split()[1:]]
            idx = [int(c[0]) - 1 for c in corners]
            n = np.cross(v[idx[1]] - v[idx[0]], v[idx[2]] - v[idx[0]])
            n /= np.linalg.norm(n)
            for c in corners:
                np.testing.assert_allclose(vn[int(c[1]) - 1], n, atol=1e-6)
                normal_of.setdefault(int(c[1]), n)
    assert len(normal_of) == 24


def test_obj_vertex_colours_as_a_mask(tmp_path):
    src, out = write(tmp_path / "cube.obj", CUBE_WITH_COLOURS), tmp_path / "o.obj"
    # red = 0.5 + 0.5 z: the bottom (z = -1) stays, the top moves
    assert run("displace", src, out, "--mask", "red", "--no-antialias", "--device", "cpu", "-q", "--absolute",
               "--feature-size", "1.3", "--amplitude", "0.3") == 0
    _, v_in, _, _ = parse_obj_text(src)
    _, v_out, _, _ = parse_obj_text(out)
    bottom = v_in[:, 2] < 0
    np.testing.assert_array_equal(v_out[bottom], v_in[bottom])
    assert np.abs(v_out[~bottom] - v_in[~bottom]).max() > 1e-3
    assert run("displace", src, out, "--mask", "alpha", "--device", "cpu") == 1  # 3 colour numbers, no alpha


def test_obj_creases_keep_quads_and_ngons(cube, tmp_path):
    out = tmp_path / "o.obj"
    assert run("displace", cube, out, "--crease-angle", "20", "--bump", "--device", "cpu", "-q") == 0
    _, v_in, _, faces_in = parse_obj_text(cube)
    _, v_out, vn_out, faces_out = parse_obj_text(out)
    assert faces_out == faces_in  # polygons and their v / vt indices as written
    assert len(vn_out) > len(v_in)  # split at the box's edges
    # a corner of a flat quad takes that quad's normal
    for line in open(out):
        tokens = line.split()
        if tokens[:1] == ["f"] and len(tokens) == 5:
            corners = [t.split("/") for t in tokens[1:]]
            p = v_out[[int(c[0]) - 1 for c in corners]]
            n = np.cross(p[1] - p[0], p[2] - p[0])
            if np.linalg.norm(n) > 0 and abs(np.dot(p[3] - p[0], n)) < 1e-9:  # planar
                n /= np.linalg.norm(n)
                for c in corners:
                    np.testing.assert_allclose(vn_out[int(c[2]) - 1], n, atol=1e-5)


@pytest.mark.parametrize("kept", [0.5, 0.9])
def test_a_truncated_ascii_ply_with_colours_is_one_line_on_stderr(tmp_path, kept):
    # Half of it: trimesh logged "unable to convert colors!" on stderr before the command's own line.
    # Nine tenths: trimesh read the face rows it found, and the command wrote that partial mesh (exit 0).
    mesh = trimesh.creation.icosphere(subdivisions=2)
    mesh.visual.vertex_colors = np.full((len(mesh.vertices), 4), 200, np.uint8)
    whole = trimesh.exchange.ply.export_ply(mesh, encoding="ascii").decode()
    src = write(tmp_path / "cut.ply", whole[: int(len(whole) * kept)])
    # A process of its own: pytest captures the logging that went to stderr.
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([os.path.dirname(os.path.dirname(__file__))] + sys.path))
    done = subprocess.run([sys.executable, "-m", "perlin_warp", "displace", src, str(tmp_path / "o.ply"), "--device",
                           "cpu"], capture_output=True, text=True, env=env, timeout=300)
    err = done.stderr
    assert done.returncode == 1
    assert err.count("\n") == 1 and "(the file ends inside it: a truncated PLY file)" in err, err
    assert not (tmp_path / "o.ply").exists()


def test_obj_creases_give_the_corners_of_a_concave_quad_its_normal(tmp_path):
    # A dart on the floor listed from a corner whose fan would cross its outside, and a wall on one of its
    # edges: split at that edge, each corner's vn is its own face's (mapped through the fan from its start).
    src = write(tmp_path / "dart.obj", "v 0 0 0\nv 2 1 0\nv 0.6 0.6 0\nv 1 2 0\nv 2 1 1\nv 1 2 1\n"
                                      "f 2 3 4 1\nf 2 4 6 5\n")
    out = tmp_path / "o.obj"
    assert run("displace", src, out, "--crease-angle", "30", "--amplitude", "0", "--device", "cpu", "-q") == 0
    _, v_out, vn_out, _ = parse_obj_text(out)
    faces = [[c.split("/") for c in line.split()[1:]] for line in open(out) if line.startswith("f ")]
    assert len(faces) == 2
    for corners in faces:
        p = v_out[[int(c[0]) - 1 for c in corners]]
        newell = np.cross(p, np.roll(p, -1, axis=0)).sum(axis=0)  # the face's own normal, whatever its shape
        newell /= np.linalg.norm(newell)
        for c in corners:
            np.testing.assert_allclose(vn_out[int(c[2]) - 1], newell, atol=1e-5)


def test_displace_keeps_no_idle_reused_memory_and_restores_the_limit(tmp_path, monkeypatch):
    # One mesh per command: pooled buffers would only raise its peak memory (a batch keeps them).
    from perlin_warp import _pool

    monkeypatch.delenv(_pool.LIMIT_VARIABLE, raising=False)
    monkeypatch.setattr(_pool, "limit_bytes", 1 << 30)
    monkeypatch.setattr(_pool, "_MIN_BYTES", 1 << 16)  # a small mesh's arrays are pooled too
    vertices, faces = icosphere(6)  # 40k vertices
    source, target = tmp_path / "in.obj", tmp_path / "out.obj"
    trimesh.Trimesh(vertices, faces, process=False).export(source)
    _pool.release()
    assert main(["displace", str(source), str(target), "--quiet"]) == 0
    assert target.exists()
    assert _pool.idle_bytes() == 0
    assert _pool.limit_bytes == 1 << 30
    monkeypatch.setenv(_pool.LIMIT_VARIABLE, "1024")  # asked for by the user: kept
    assert main(["displace", str(source), str(target), "--quiet", "--force"]) == 0
    assert _pool.idle_bytes() > 0
    _pool.release()


def test_the_read_is_timed_too_for_a_large_file_or_with_verbose(sphere_ply, tmp_path, capsys, monkeypatch):
    from perlin_warp.cli import progress

    assert run("displace", sphere_ply, tmp_path / "a.ply", "--device", "cpu", "-v") == 0
    assert capsys.readouterr().err.startswith("perlin-warp: load... ")
    assert run("displace", sphere_ply, tmp_path / "b.ply", "--device", "cpu") == 0
    assert "load..." not in capsys.readouterr().err  # a small file: no progress lines
    # a file of the large size is timed from its read on (the size stands in for the vertex count)
    monkeypatch.setattr(progress, "LARGE_FILE_BYTES", os.path.getsize(sphere_ply))
    monkeypatch.setattr(progress, "LARGE_MESH_VERTICES", 1)
    assert run("displace", sphere_ply, tmp_path / "c.ply", "--device", "cpu") == 0
    lines = capsys.readouterr().err.splitlines()
    assert lines[0].startswith("perlin-warp: load... ") and lines[1].startswith("perlin-warp: prepare... ")
    assert run("displace", sphere_ply, tmp_path / "d.ply", "--device", "cpu", "-q") == 0
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("text, key", [
    ('bump = "no"\n', "bump"), ('absolute = "false"\n', "absolute"), ("weld = 1\n", "weld"),
    ('feature_size = "abc"\n', "feature_size"), ("feature_size = 0\n", "feature_size"), ("period = 0\n", "period"),
    ("mask = 5\n", "mask"), ('target_edge_length = "abc"\n', "target_edge_length"),
    ('amplitude = "big"\n', "amplitude"), ("amplitude = 1e999\n", "amplitude"),
])
def test_preset_values_of_the_wrong_kind_are_usage_errors(sphere_ply, tmp_path, capsys, text, key):
    preset = write(tmp_path / "p.toml", text)
    assert run("displace", sphere_ply, tmp_path / "a.ply", "--preset", preset, "--device", "cpu") == 2
    err = capsys.readouterr().err
    assert f"{key} = " in err and "is invalid" in err and "Traceback" not in err
    assert not (tmp_path / "a.ply").exists()


@pytest.mark.parametrize("text, says, flag", [
    ("octaves = 40\n", "octaves = 40 is invalid", ["--octaves", "3"]),
    ("[noise]\nridge-offset = 9\n", "ridge-offset = 9 is invalid", ["--ridge-offset", "1"]),
    ('direction = "up"\n', "direction = 'up' is invalid", ["--direction", "z"]),
    ("[displace]\ncrease-angle = 400\n", "crease-angle = 400 is invalid", ["--crease-angle", "30"]),
])
def test_a_preset_value_checked_with_the_others_names_the_preset_and_its_key(sphere_ply, tmp_path, capsys, text,
                                                                             says, flag):
    # These values are checked with the rest of the options, whose messages name the flags ("--octaves = 40
    # is invalid"): the user typed no such flag, so the message names the file and the key as written.
    preset = write(tmp_path / "p.toml", text)
    assert run("displace", sphere_ply, tmp_path / "a.ply", "--preset", preset, "--device", "cpu") == 2
    err = capsys.readouterr().err
    assert f"preset {str(preset)!r}: {says}" in err and "--" not in err.split(says)[0], err
    assert not (tmp_path / "a.ply").exists()
    # The flag given on the command line wins over the preset's value, which is then not checked.
    assert run("displace", sphere_ply, tmp_path / "b.ply", "--preset", preset, *flag, "--device", "cpu", "-q") == 0


def test_a_preset_is_checked_with_the_flags_given(sphere_ply, tmp_path, capsys):
    # A periodic lacunarity must be a whole number unless there is one octave: --octaves 1 makes this preset fine.
    preset = write(tmp_path / "p.toml", "lacunarity = 1.5\nperiod = 1\n")
    assert run("displace", sphere_ply, tmp_path / "a.ply", "--preset", preset, "--octaves", "1", "--device", "cpu",
               "-q") == 0
    # A failure that the command line's own value causes names the flag, not the preset.
    preset = write(tmp_path / "q.toml", "period = 1\n")
    assert run("displace", sphere_ply, tmp_path / "b.ply", "--preset", preset, "--basis", "simplex") == 2
    err = capsys.readouterr().err
    assert "preset" in err and "period = (1.0, 1.0, 1.0) is invalid" in err  # (the preset's period is the one named)


@pytest.mark.parametrize("text, problem", [
    ("octaves = 2\n[noise]\noctaves = 3\n", "octaves is given twice"),  # which one was meant?
    ("[noise]\nfeature_size = 0.1\n[displace]\nfeature-size = 0.2\n", "is given twice"),
    ("feature_size = 0.1\nfrequency = 3.0\n", "give frequency or feature_size, not both"),
    ("subdivide = 1\ntarget_edge_length = 0.01\n", "give subdivide or target_edge_length, not both"),
])
def test_a_preset_that_says_two_things_at_once_is_a_usage_error(sphere_ply, tmp_path, capsys, text, problem):
    preset = write(tmp_path / "p.toml", text)
    assert run("displace", sphere_ply, tmp_path / "a.ply", "--preset", preset, "--device", "cpu") == 2
    assert problem in capsys.readouterr().err


def test_a_flag_wins_over_the_other_of_its_pair_from_a_preset(sphere_ply, tmp_path, capsys):
    # As --feature-size over a preset's frequency: --target-edge-length over its subdivide, and back.
    subdivide = write(tmp_path / "s.toml", "subdivide = 1\n")
    target = write(tmp_path / "t.toml", "target_edge_length = 0.02\n")
    common = ("--device", "cpu", "-q", "--seed", "4")
    assert run("displace", sphere_ply, tmp_path / "a.ply", "--preset", subdivide, "--target-edge-length", "0.02",
               *common) == 0
    assert run("displace", sphere_ply, tmp_path / "b.ply", "--target-edge-length", "0.02", *common) == 0
    assert (tmp_path / "a.ply").read_bytes() == (tmp_path / "b.ply").read_bytes()
    assert run("displace", sphere_ply, tmp_path / "c.ply", "--preset", target, "--subdivide", "1", *common) == 0
    assert run("displace", sphere_ply, tmp_path / "d.ply", "--subdivide", "1", *common) == 0
    assert (tmp_path / "c.ply").read_bytes() == (tmp_path / "d.ply").read_bytes()
    assert (tmp_path / "a.ply").read_bytes() != (tmp_path / "c.ply").read_bytes()


def test_a_preset_that_is_not_utf8_is_a_usage_error(sphere_ply, tmp_path, capsys):
    (tmp_path / "p.toml").write_bytes(b"\xff\xfeoctaves = 2\n")
    assert run("displace", sphere_ply, tmp_path / "a.ply", "--preset", str(tmp_path / "p.toml")) == 2
    assert "not valid TOML" in capsys.readouterr().err


def test_a_period_of_none_on_every_axis_is_not_periodic(sphere_ply, tmp_path):
    assert run("displace", sphere_ply, tmp_path / "a.ply", "--period", "none", "--device", "cpu", "-q", "--seed", "2") == 0
    assert run("displace", sphere_ply, tmp_path / "b.ply", "--device", "cpu", "-q", "--seed", "2") == 0
    assert (tmp_path / "a.ply").read_bytes() == (tmp_path / "b.ply").read_bytes()


def test_an_overwritten_output_keeps_its_mode(cube, sphere_ply, tmp_path):
    for source, name in ((cube, "private.obj"), (sphere_ply, "private.ply")):
        out = tmp_path / name
        out.write_text("old")
        out.chmod(0o600)
        assert run("displace", source, out, "--device", "cpu", "-q") == 0
        assert stat.S_IMODE(out.stat().st_mode) == 0o600 and out.read_bytes() != b"old"


def test_a_failed_preview_leaves_the_old_output(cube, tmp_path, monkeypatch, capsys):
    from perlin_warp import preview

    def no_space(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(preview, "save_preview", no_space)
    out = tmp_path / "out.obj"
    out.write_text("old")
    assert run("displace", cube, out, "--device", "cpu", "--preview", str(tmp_path / "p.png")) == 1
    err = capsys.readouterr().err
    assert "cannot render the preview" in err and "p.png" in err and "No space left" in err
    assert out.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cube.obj", "out.obj"]  # no preview, no temporary file


def test_a_swallowed_ctrl_c_is_raised_after_the_read(sphere_ply, tmp_path, monkeypatch, capsys):
    # trimesh's lazy imports catch BaseException: the signal the installed command noted is raised again.
    import signal

    from perlin_warp.cli import errors

    monkeypatch.setattr(errors, "_signal_time", None)  # (restored after: the raise below notes its time)
    monkeypatch.setattr(errors, "_signal_received", signal.SIGINT)
    assert run("displace", sphere_ply, tmp_path / "a.obj", "--device", "cpu") == 130
    assert "interrupted" in capsys.readouterr().err and not (tmp_path / "a.obj").exists()
    monkeypatch.setattr(errors, "_signal_received", signal.SIGTERM)
    assert run("displace", sphere_ply, tmp_path / "a.obj", "--device", "cpu") == 143
    assert "terminated" in capsys.readouterr().err


def test_a_signal_landing_in_a_finalizer_is_sent_again_not_dropped(monkeypatch):
    # Raised inside a __del__ (a wp.array freeing its memory), Python prints "Exception ignored" with a
    # traceback and drops the exception: the handler sends the signal again instead, to land outside it.
    import signal
    import threading

    from perlin_warp.cli import errors

    monkeypatch.setattr(errors, "_signal_received", None)
    monkeypatch.setattr(errors, "_signal_time", None)
    scheduled = []

    class Timer:
        def __init__(self, delay, function, args):
            scheduled.append((delay, function, args))
            self.daemon = False

        def start(self):
            pass

    monkeypatch.setattr(threading, "Timer", Timer)

    class Freed:
        def __del__(self):
            errors._raise_for_signal(signal.SIGTERM, sys._getframe())  # must not raise here

    Freed()  # (freed at once: its __del__ runs now)
    assert len(scheduled) == 1 and scheduled[0][2] == (os.getpid(), signal.SIGTERM)
    assert errors._signal_received == signal.SIGTERM and errors._signal_time is None
    with pytest.raises(errors.Terminated):  # sent again, outside a finalizer: raised
        errors._raise_for_signal(signal.SIGTERM, sys._getframe())
    errors._raise_for_signal(signal.SIGTERM, sys._getframe())  # a second one close behind: ignored


def test_sigterm_while_writing_leaves_no_temporary_file(tmp_path):
    # The installed command turns SIGTERM into an unwinding exception: the writer's clean-up runs.
    script = (
        "import os, signal, sys\n"
        "from perlin_warp import obj_write\n"
        "original = obj_write._write\n"
        "def slow(*args):\n"
        "    os.kill(os.getpid(), signal.SIGTERM)\n"
        "    return original(*args)\n"
        "obj_write._write = slow\n"
        "from perlin_warp.cli import console_main\n"
        "sys.argv = ['perlin-warp'] + sys.argv[1:]\n"
        "sys.exit(console_main())\n"
    )
    source = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "data", "WusonOBJ.obj")
    done = subprocess.run([sys.executable, "-c", script, "displace", source, str(tmp_path / "o.obj"), "--device", "cpu",
                           "-q"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 143, done.stderr
    assert "terminated" in done.stderr and "Traceback" not in done.stderr
    assert list(tmp_path.iterdir()) == []


def test_ctrl_c_while_warp_is_imported_is_one_line(tmp_path):
    # Warp's import takes half a second of every command: Ctrl-C there must reach the command's handler.
    # `import perlin_warp` (which the installed script's `from perlin_warp.cli import ...` runs) loads no
    # Warp, so the signal comes inside main(); it printed a KeyboardInterrupt traceback when it loaded Warp.
    script = (
        "import os, signal, sys\n"
        "class InterruptWarpsImport:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'warp':\n"
        "            os.kill(os.getpid(), signal.SIGINT)\n"
        "        return None\n"
        "sys.meta_path.insert(0, InterruptWarpsImport())\n"
        "from perlin_warp.cli import console_main\n"
        "assert 'warp' not in sys.modules and 'numpy' not in sys.modules\n"
        "sys.argv = ['perlin-warp'] + sys.argv[1:]\n"
        "sys.exit(console_main())\n"
    )
    source = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "data", "WusonOBJ.obj")
    done = subprocess.run([sys.executable, "-c", script, "displace", source, str(tmp_path / "o.obj"), "--device", "cpu"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 130, done.stderr
    assert done.stderr == "perlin-warp: interrupted\n"
    assert list(tmp_path.iterdir()) == []


def test_functions_that_use_the_package_can_be_shipped_to_workers():
    # cloudpickle (Dask, joblib, Ray) pickles a module a function refers to by name: ours too.
    cloudpickle = pytest.importorskip("cloudpickle")
    import perlin_warp as pw

    def frame(t):
        return pw.Noise(offset=(t, 0.0, 0.0))

    assert cloudpickle.loads(cloudpickle.dumps(frame))(1.5) == pw.Noise(offset=(1.5, 0.0, 0.0))
    assert pickle.loads(pickle.dumps(pw)) is pw and pickle.loads(pickle.dumps(pw.displace)) is pw.displace


def test_public_names_stay_bound_after_their_modules_load():
    # displace, curl and sample share their modules' names: loading a module must not replace the function.
    code = (
        "import importlib, pkgutil, sys, types, perlin_warp\n"
        "for info in pkgutil.iter_modules(perlin_warp.__path__):\n"
        "    if info.name not in ('__main__', 'batching', 'preview', '_batch_task'):\n"
        "        importlib.import_module('perlin_warp.' + info.name)\n"
        "for name in perlin_warp.__all__:\n"
        "    value = getattr(perlin_warp, name)\n"
        "    assert name == 'prepare_cache' or not isinstance(value, types.ModuleType), name\n"
        "assert perlin_warp.displace.__module__ == 'perlin_warp.displace'\n"
        "assert perlin_warp.release_pooled_memory is perlin_warp.prepare_cache.release_memory\n"
        "assert sorted(perlin_warp.__all__) == sorted(set(perlin_warp.__all__)) and set(perlin_warp.__all__) <= set(dir(perlin_warp))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr


def test_a_mask_from_an_ascii_ply_matches_the_binary_one(tmp_path):
    v, f = icosphere(2)
    v = v.astype(np.float32).astype(np.float64)  # what both files hold exactly
    quality = ((v[:, 2] + 1.0) / 2.0).astype(np.float32).astype(np.float64)
    header = ["ply", "format {} 1.0", f"element vertex {len(v)}", "property float x", "property float y",
              "property float z", "property float quality", f"element face {len(f)}",
              "property list uchar int vertex_indices", "end_header"]
    ascii_lines = "\n".join(header).format("ascii") + "\n"
    ascii_lines += "".join(f"{a:.9g} {b:.9g} {c:.9g} {q:.9g}\n" for (a, b, c), q in zip(v, quality))
    ascii_lines += "".join(f"3 {a} {b} {c}\n" for a, b, c in f)
    write(tmp_path / "a.ply", ascii_lines)
    rows = np.zeros(len(v), dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("quality", "<f4")])
    for name, column in zip(("x", "y", "z"), v.T):
        rows[name] = column
    rows["quality"] = quality
    faces = np.zeros(len(f), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    faces["n"], faces["i"] = 3, f
    with open(tmp_path / "b.ply", "wb") as out:
        out.write(("\n".join(header).format("binary_little_endian") + "\n").encode())
        out.write(rows.tobytes() + faces.tobytes())
    for name in ("a", "b"):
        assert run("displace", tmp_path / f"{name}.ply", tmp_path / f"{name}.obj", "--mask", "quality",
                   "--device", "cpu", "-q", "--seed", "1") == 0
    assert (tmp_path / "a.obj").read_bytes() == (tmp_path / "b.obj").read_bytes()


@pytest.mark.parametrize("value", ["1e200", "1e308"])
def test_a_coordinate_past_float32_gets_one_line_and_no_numpy_warning(tmp_path, capsys, value):
    import warnings

    source = write(tmp_path / "in.obj", f"v 0 0 0\nv 1 0 0\nv 0 1 0\nv {value} 0 0\nf 1 2 3\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # a numpy overflow warning would end the command here
        assert run("displace", source, tmp_path / "out.obj", "--device", "cpu") == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "beyond float32's range" in err, err


def test_a_broken_stl_says_it_is_broken(sphere_ply, tmp_path, capsys):
    trimesh.load(sphere_ply, process=False).export(tmp_path / "good.stl")
    data = (tmp_path / "good.stl").read_bytes()
    (tmp_path / "cut.stl").write_bytes(data[: len(data) // 2])  # the triangle count promises more
    assert run("displace", tmp_path / "cut.stl", tmp_path / "out.obj", "--device", "cpu") == 1
    assert "no mesh in it (an empty, truncated or invalid STL file)" in capsys.readouterr().err


@pytest.mark.parametrize("asked", [[], ["--subdivide", "2"], ["--target-edge-length", "0.02"]])
def test_the_octave_advice_counts_from_the_mesh_as_given(tmp_path, capsys, asked):
    # "--subdivide K for all": following it, in the option the user chose, makes every octave fit.
    import re

    vertices, faces = icosphere(2)
    src = tmp_path / "sphere.ply"
    trimesh.Trimesh(vertices, faces, process=False).export(src)
    assert run("displace", src, tmp_path / "a.ply", "--device", "cpu", *asked) == 0
    line = capsys.readouterr().err.splitlines()[0]
    advice = re.search(r"(--subdivide \d+|--target-edge-length [0-9.e-]+)( rather than \d+)? for all", line)
    assert advice is not None, line
    assert advice.group(1).split()[0] == (asked[0] if asked else "--subdivide")
    assert run("displace", src, tmp_path / "b.ply", "--device", "cpu", "--force", *advice.group(1).split()) == 0
    assert "octaves fit this mesh" not in capsys.readouterr().err


@pytest.mark.parametrize("asked", [[], ["--subdivide", "1"]])
def test_the_coarse_mesh_advice_names_what_clears_it_and_what_fits_all(tmp_path, capsys, asked):
    # An 8-vertex box: the first octave clears the warning at fewer levels than all octaves need.
    import re

    src = tmp_path / "box.obj"
    trimesh.creation.box().export(src)
    fixed = ["--device", "cpu", "--force", "--feature-size", "0.5"]
    assert run("displace", src, tmp_path / "a.obj", *fixed, *asked) == 0
    line = capsys.readouterr().err.splitlines()[0]
    found = re.search(r"subdivide first \(--subdivide (\d+)( rather than 1)? for the first octave, "
                      r"--subdivide (\d+)( rather than 1)? for all\)", line)
    assert found is not None and "((" not in line, line
    first, every = int(found.group(1)), int(found.group(3))
    assert first < every
    assert run("displace", src, tmp_path / "b.obj", *fixed, "--subdivide", str(first)) == 0
    err = capsys.readouterr().err
    assert "too coarse" not in err and "octaves fit this mesh" in err  # the first fits, finer ones still fade
    assert run("displace", src, tmp_path / "b.obj", *fixed, "--subdivide", str(first - 1)) == 0
    assert "too coarse" in capsys.readouterr().err  # (and one level fewer does not do)


def test_the_default_frequency_fits_every_periodic_axis(sphere_ply, tmp_path, capsys):
    # 0.5 and 0.25 of the diagonal: one frequency holds whole cells across both (it once fit the first only).
    assert run("displace", sphere_ply, tmp_path / "a.ply", "--period", "0.5,0.25,none", "--device", "cpu", "-v") == 0
    err = capsys.readouterr().err
    frequency = float(err.split("frequency ")[1].split()[0])
    diagonal = float(err.split("bounding-box diagonal ")[1].split(",")[0])
    for fraction in (0.5, 0.25):
        cells = frequency * fraction * diagonal  # (from values printed to 6 digits)
        assert round(cells) >= 1 and abs(cells - round(cells)) < 1e-4 * cells, (fraction, cells)


@pytest.mark.parametrize("argv, named", [
    (["--feature-size", "1e-300"], "--feature-size 1e-300 gives the frequency"),
    (["--period", "1e-300"], "the default feature size with --period"),
    (["--frequency", "8", "--period", "0.5"], "give --feature-size instead, or --absolute"),
])
def test_a_frequency_nobody_typed_is_blamed_on_what_made_it(sphere_ply, tmp_path, capsys, argv, named):
    assert run("displace", sphere_ply, tmp_path / "a.ply", "--device", "cpu", *argv) == 2
    err = capsys.readouterr().err
    assert named in err and err.count("\n") == 1, err


def test_a_mesh_of_only_zero_area_faces_is_refused_along_normals(tmp_path, capsys):
    flat = write(tmp_path / "flat.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 3 0 0\nf 1 2 3\nf 2 3 4\n")  # collinear
    assert run("displace", flat, tmp_path / "a.obj", "--device", "cpu") == 1
    err = capsys.readouterr().err
    assert "every face has zero area" in err and err.count("\n") == 1 and not (tmp_path / "a.obj").exists()
    assert run("displace", flat, tmp_path / "b.obj", "--direction", "z", "--device", "cpu", "-q") == 0


@pytest.mark.parametrize("argv, said", [
    (["--ridge-offset", "0.5"], "--ridge-offset 0.5 does nothing without --fractal ridged"),
    (["--warp-octaves", "3"], "--warp-octaves does nothing without --warp"),
])
def test_options_that_the_others_make_do_nothing_are_said(sphere_ply, tmp_path, capsys, argv, said):
    assert run("displace", sphere_ply, tmp_path / "a.ply", "--device", "cpu", "-q", *argv) == 0
    assert f"warning: {said}" in capsys.readouterr().err
    assert run("displace", sphere_ply, tmp_path / "b.ply", "--device", "cpu", "-q", "--fractal", "ridged",
               "--warp", "0.3", *argv) == 0
    assert "does nothing" not in capsys.readouterr().err


def test_octave_ratios_with_one_octave_are_said(sphere_ply, tmp_path, capsys):
    assert run("displace", sphere_ply, tmp_path / "a.ply", "--device", "cpu", "-q", "--octaves", "1",
               "--lacunarity", "3", "--gain", "0.25") == 0
    assert "warning: --lacunarity 3 and --gain 0.25 do nothing with --octaves 1" in capsys.readouterr().err
    # Warp fields of more octaves use them; so do more octaves.
    for extra in (["--octaves", "1", "--warp", "0.3", "--warp-octaves", "3"], ["--octaves", "2"]):
        assert run("displace", sphere_ply, tmp_path / "b.ply", "--device", "cpu", "-q", "--gain", "0.25", *extra) == 0
        assert "does nothing" not in capsys.readouterr().err


def test_two_sigterms_close_together_end_with_one_clean_line(sphere_ply, tmp_path):
    # GNU timeout signals the command, then its process group: the second SIGTERM lands in the first's clean-up.
    import signal
    import time

    out = tmp_path / "o.ply"
    command = subprocess.Popen([sys.executable, "-m", "perlin_warp", "displace", sphere_ply, str(out), "--subdivide", "6",
                                "--force", "--device", "cpu", "-q"], stderr=subprocess.PIPE, text=True,
                               env=dict(os.environ, PYTHONPATH=os.path.dirname(os.path.dirname(__file__))))
    time.sleep(2.0)  # (imports take about 1 s; the 2.6M-vertex subdivision, displacement and save some more)
    if command.poll() is not None:
        pytest.skip("the command ended before the signals")
    command.send_signal(signal.SIGTERM)
    time.sleep(0.05)
    command.send_signal(signal.SIGTERM)
    _, err = command.communicate(timeout=60)
    # 143, or killed by the second SIGTERM once Python's exit has reset its handler (a shell sees 143 too).
    assert command.returncode in (143, -signal.SIGTERM), err
    assert err.strip() == "perlin-warp: terminated", err
    assert sorted(os.listdir(tmp_path)) == ["sphere.ply"]


def test_periods_that_share_whole_cells_only_at_tiny_features_are_refused(sphere_ply, tmp_path, capsys):
    # 0.5 and 0.499 hold whole cells together only at 1000 cells per diagonal: features 1/100 of the default's.
    assert run("displace", sphere_ply, tmp_path / "a.ply", "--period", "0.5,0.499,none", "--device", "cpu") == 2
    err = capsys.readouterr().err
    assert "hold whole numbers of cells together only at frequencies of" in err and err.count("\n") == 1


@pytest.mark.parametrize("option, value", [("--direction", "-1,0,0"), ("--offset", "-1,0,0"), ("--amplitude", "-2e-2"),
                                           ("--midlevel", "-1e-3"), ("--offset", "-.5,2,3")])
def test_negative_lists_and_exponents_are_values_not_options(cube, tmp_path, option, value):
    # argparse knows only -1 and -0.5 as negative numbers: the others were "expected one argument" (exit 2),
    # while option=value worked. Both spellings now write the same bytes.
    spaced, joined = tmp_path / "spaced.obj", tmp_path / "joined.obj"
    common = ["--device", "cpu", "--seed", "3", "-q"]
    assert run("displace", cube, spaced, option, value, *common) == 0
    assert run("displace", cube, joined, f"{option}={value}", *common) == 0
    assert spaced.read_bytes() == joined.read_bytes()


def test_a_preview_image_in_a_missing_folder_is_named_as_the_image(cube, tmp_path, capsys):
    # The message called it the "output", as if OUT were in a missing folder.
    picture = tmp_path / "missing" / "p.png"
    assert run("displace", cube, tmp_path / "out.obj", "--preview", picture, "--device", "cpu", "-q") == 1
    err = capsys.readouterr().err
    assert f"--preview image {str(picture)!r}: its directory" in err and "does not exist" in err, err
    assert not (tmp_path / "out.obj").exists()


def test_a_preset_device_that_is_no_name_is_named_as_the_presets_key(sphere_ply, tmp_path, capsys):
    # It was "--device: device '5' is not available here", a flag the user never typed.
    preset = write(tmp_path / "p.toml", "device = 5\n")
    assert run("displace", sphere_ply, tmp_path / "a.ply", "--preset", preset) == 2
    err = capsys.readouterr().err
    assert f"preset {str(preset)!r}: device = 5 is invalid: must be a device name" in err, err
