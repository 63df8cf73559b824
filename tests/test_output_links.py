"""Outputs named through symbolic links are written into the files the links name, as ``open(path, "w")`` would.

Every output is written beside its target and renamed over it; renamed over a link, it used to replace the
link with a file and leave the named file (with ``--force``, the input itself) as it was.
"""

import importlib.util
import os

import numpy as np
import pytest
import trimesh

from meshes_for_tests import icosphere
from perlin_warp.cli import main
from perlin_warp.obj import read_obj, triangle_obj, write_obj

pytestmark = pytest.mark.skipif(not hasattr(os, "symlink"), reason="no symbolic links here")


def _obj(path, subdivisions=1):
    v, f = icosphere(subdivisions)
    write_obj(path, triangle_obj(v, f), v)
    return v


def _link(link, target):
    os.symlink(target, link)
    return link


def test_a_linked_obj_output_is_written_into_the_file_the_link_names(tmp_path):
    src = tmp_path / "in.obj"
    v = _obj(src)
    target = tmp_path / "real" / "out.obj"
    target.parent.mkdir()
    target.write_text("old\n")
    link = _link(tmp_path / "out.obj", target)
    assert main(["displace", str(src), str(link), "--device", "cpu", "-q", "--seed", "3"]) == 0
    assert os.path.islink(link) and os.readlink(link) == str(target)
    written = read_obj(target)
    assert written.n_vertices == len(v) and not np.array_equal(written.vertices, v)
    assert sorted(os.listdir(target.parent)) == ["out.obj"]  # no temporary file left beside it


def test_force_through_a_link_to_the_input_overwrites_the_input(tmp_path):
    src = tmp_path / "in.obj"
    v = _obj(src)
    link = _link(tmp_path / "same.obj", src.name)  # a relative link
    assert main(["displace", str(src), str(link), "--device", "cpu", "-q"]) == 2  # refused without --force
    assert np.array_equal(read_obj(src).vertices, v)
    assert main(["displace", str(src), str(link), "--device", "cpu", "-q", "--force"]) == 0
    assert os.path.islink(link) and not np.array_equal(read_obj(src).vertices, v)


@pytest.mark.parametrize("ext", [".ply", ".stl"])
def test_other_formats_are_written_through_links_too(tmp_path, ext):
    src = tmp_path / "in.obj"
    _obj(src)
    target = tmp_path / f"target{ext}"
    link = _link(tmp_path / f"out{ext}", target)  # a link to nothing yet: it names the file to make
    assert main(["displace", str(src), str(link), "--device", "cpu", "-q"]) == 0
    assert os.path.islink(link) and len(trimesh.load(target, process=False).vertices) > 0


def test_mtllib_is_made_relative_to_the_folder_the_file_lands_in(tmp_path):
    models, elsewhere = tmp_path / "models", tmp_path / "a" / "b"
    models.mkdir()
    elsewhere.mkdir(parents=True)
    (models / "m.mtl").write_text("newmtl stone\nKd 1 1 1\n")
    v, f = icosphere(1)
    src = models / "in.obj"
    src.write_text("mtllib m.mtl\n" + "".join(f"v {x} {y} {z}\n" for x, y, z in v)
                   + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in f))
    link = _link(tmp_path / "out.obj", elsewhere / "out.obj")
    assert main(["displace", str(src), str(link), "--device", "cpu", "-q"]) == 0
    line = next(s for s in (elsewhere / "out.obj").read_text().splitlines() if s.startswith("mtllib"))
    assert os.path.samefile(elsewhere / line.split(None, 1)[1], models / "m.mtl")


def test_write_obj_from_python_writes_through_a_link(tmp_path):
    v, f = icosphere(1)
    target = tmp_path / "t.obj"
    target.write_text("old\n")
    os.chmod(target, 0o600)
    link = _link(tmp_path / "l.obj", target)
    write_obj(link, triangle_obj(v, f), v * 2.0)
    assert os.path.islink(link) and np.allclose(read_obj(target).vertices, v * 2.0)
    assert os.stat(target).st_mode & 0o777 == 0o600  # the named file's mode is kept, as for a plain path


def test_a_preview_picture_through_a_link_replaces_the_picture_it_names(tmp_path):
    pytest.importorskip("pyvista")
    src = tmp_path / "in.obj"
    _obj(src, 2)
    target = tmp_path / "pictures" / "p.png"
    target.parent.mkdir()
    target.write_bytes(b"old")
    link = _link(tmp_path / "p.png", target)
    out = tmp_path / "out.obj"
    assert main(["displace", str(src), str(out), "--preview", str(link), "--device", "cpu", "-q"]) == 0
    assert os.path.islink(link) and target.read_bytes()[:4] == b"\x89PNG"
    target.write_bytes(b"old")
    assert main(["preview", str(src), "--screenshot", str(link), "--device", "cpu", "-q"]) == 0
    assert os.path.islink(link) and target.read_bytes()[:4] == b"\x89PNG"
    target.write_bytes(b"old")
    from perlin_warp.preview import preview

    preview(icosphere(2), screenshot=link, window_size=(64, 48), device="cpu")
    assert os.path.islink(link) and target.read_bytes()[:4] == b"\x89PNG"
    assert sorted(os.listdir(target.parent)) == ["p.png"]


def test_a_picture_through_a_link_never_lands_on_a_mesh(tmp_path, capsys):
    pytest.importorskip("pyvista")
    src = tmp_path / "in.obj"
    v = _obj(src)
    before = src.read_bytes()
    _link(tmp_path / "pin.png", src.name)  # a picture name that links to the input mesh
    assert main(["displace", str(src), str(tmp_path / "out.obj"), "--preview", str(tmp_path / "pin.png"),
                 "--device", "cpu", "-q"]) == 2
    assert "names a file of another format" in capsys.readouterr().err
    assert main(["preview", str(src), "--screenshot", str(tmp_path / "pin.png"), "--device", "cpu", "-q"]) == 2
    assert src.read_bytes() == before and not (tmp_path / "out.obj").exists()
    assert read_obj(src).n_vertices == len(v)


def test_links_to_pipes_loops_and_missing_folders_are_refused_by_name(tmp_path, capsys):
    src = tmp_path / "in.obj"
    _obj(src)
    out = ["--device", "cpu", "-q"]
    _link(tmp_path / "loop.obj", "loop.obj")
    assert main(["displace", str(src), str(tmp_path / "loop.obj"), *out]) == 1
    assert "symbolic links" in capsys.readouterr().err and os.path.islink(tmp_path / "loop.obj")
    _link(tmp_path / "nd.obj", tmp_path / "nodir" / "x.obj")
    assert main(["displace", str(src), str(tmp_path / "nd.obj"), *out]) == 1
    err = capsys.readouterr().err
    assert "nd.obj' (a link to" in err and "does not exist" in err
    if hasattr(os, "mkfifo"):
        os.mkfifo(tmp_path / "fifo")
        _link(tmp_path / "f.obj", tmp_path / "fifo")
        assert main(["displace", str(src), str(tmp_path / "f.obj"), *out]) == 1
        assert "not a regular file" in capsys.readouterr().err


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no named pipes here")
def test_python_writers_refuse_a_link_to_a_pipe(tmp_path):
    from perlin_warp.cli.files import write_atomically

    os.mkfifo(tmp_path / "fifo")
    for name in ("p.toml", "l.obj"):
        _link(tmp_path / name, tmp_path / "fifo")
    with pytest.raises(ValueError, match="not a regular file"):
        write_atomically(str(tmp_path / "p.toml"), b"x = 1\n")
    v, f = icosphere(1)
    with pytest.raises(ValueError, match="not a regular file"):
        write_obj(tmp_path / "l.obj", triangle_obj(v, f), v)
    assert (tmp_path / "fifo").is_fifo()
    if importlib.util.find_spec("pyvista") is not None:
        from perlin_warp.preview import preview

        _link(tmp_path / "s.png", tmp_path / "fifo")
        with pytest.raises(ValueError, match="not a regular file"):
            preview(icosphere(2), screenshot=tmp_path / "s.png", window_size=(64, 48), device="cpu")
        assert (tmp_path / "fifo").is_fifo()


@pytest.mark.skipif(getattr(os, "geteuid", lambda: 1)() != 0, reason="needs root to own a link as another user")
def test_a_link_planted_by_another_user_in_a_sticky_folder_is_not_followed(tmp_path, capsys):
    # As Linux's fs.protected_symlinks: /tmp-like folders, a link someone else owns, aimed at our files.
    src = tmp_path / "in.obj"
    _obj(src)
    victim = tmp_path / "mine.obj"
    victim.write_text("keep\n")
    shared = tmp_path / "shared"
    shared.mkdir()
    os.chmod(shared, 0o1777)
    link = _link(shared / "out.obj", victim)
    os.lchown(link, 4321, 4321)
    assert main(["displace", str(src), str(link), "--device", "cpu", "-q"]) == 1
    assert "not followed" in capsys.readouterr().err
    assert victim.read_text() == "keep\n"
    os.lchown(link, 0, 0)  # our own link there is followed
    assert main(["displace", str(src), str(link), "--device", "cpu", "-q"]) == 0
    assert read_obj(victim).n_vertices > 0
