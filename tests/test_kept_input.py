"""The file a batch worker keeps between jobs (perlin_warp.cli.kept_input): same bytes as a fresh job, never stale."""

import io
import os

import numpy as np
import pytest
import trimesh

from meshes_for_tests import icosphere, uv_seamed_sphere
from perlin_warp import prepare_cache, surface
from perlin_warp.cli import displace_cmd, files, kept_input
from perlin_warp.cli.displace_cmd import displace_file
from perlin_warp.cli.errors import CliError
from perlin_warp.cli.options import DEFAULTS, Settings
from perlin_warp.cli.progress import Progress


def seamed_obj(path, scale=1.0):
    """A sphere with a UV seam (coincident vertices), written as v / vt / f v/vt lines, with a group."""
    v, f, uv = uv_seamed_sphere()
    with open(path, "w") as out:
        out.write("# seamed\no sphere\n")
        out.writelines(f"v {a * scale:.9g} {b * scale:.9g} {c * scale:.9g}\n" for a, b, c in v)
        out.writelines(f"vt {a:.9g} {b:.9g}\n" for a, b in uv)
        out.write("g half\n")
        out.writelines(f"f {a}/{a} {b}/{b} {c}/{c}\n" for a, b, c in f + 1)
    return str(path)


def uv_ply(path, texture=None):
    """An ASCII PLY of the seamed sphere with per-vertex (s, t), naming ``texture`` as its image if given."""
    v, f, uv = uv_seamed_sphere()
    comment = f"comment TextureFile {texture}\n" if texture else ""
    with open(path, "w") as out:
        out.write(f"ply\nformat ascii 1.0\n{comment}element vertex {len(v)}\n"
                  "property float x\nproperty float y\nproperty float z\nproperty float s\nproperty float t\n"
                  f"element face {len(f)}\nproperty list uchar int vertex_indices\nend_header\n")
        out.writelines(f"{a:.7g} {b:.7g} {c:.7g} {p:.7g} {q:.7g}\n" for (a, b, c), (p, q) in zip(v, uv))
        out.writelines(f"3 {a} {b} {c}\n" for a, b, c in f)
    return path


def job(source, output, keep, **options):
    values = dict(DEFAULTS, device="cpu", quiet=True)
    values.update(options)
    notes = io.StringIO()
    done = displace_file(str(source), str(output), Settings(values), progress=Progress(quiet=True, stream=notes),
                         keep_input=keep)
    return done, notes.getvalue()


@pytest.fixture(autouse=True)
def settled_at_once(monkeypatch):
    """Files made by a test just now count as settled (kept_input waits SETTLED_SECONDS after a change)."""
    monkeypatch.setattr(kept_input, "SETTLED_SECONDS", -1.0)


@pytest.fixture
def counted(monkeypatch):
    """``{"load": n, "prepare": m}``: how often a file was really read and a mesh really prepared."""
    counts = {"load": 0, "prepare": 0}
    real_load, real_prepare = files.load, surface.prepare_read

    def load(*args, **kwargs):
        counts["load"] += 1
        return real_load(*args, **kwargs)

    def prepare_read(*args, **kwargs):
        counts["prepare"] += 1
        return real_prepare(*args, **kwargs)

    monkeypatch.setattr(files, "load", load)
    monkeypatch.setattr(displace_cmd, "load", load)
    monkeypatch.setattr(surface, "prepare_read", prepare_read)
    return counts


@pytest.mark.parametrize("options", [
    {},  # faithful OBJ -> OBJ
    {"bump": True},
    {"octaves": 6, "fractal": "ridged", "normals": "geometric"},
    {"subdivide": 1},  # read for a topology change (split at the seam), prepared again each job
    {"crease_angle": 40.0},
], ids=["faithful", "bump", "ridged-geometric", "subdivide", "creases"])
def test_variants_write_the_bytes_of_fresh_jobs(tmp_path, options, counted):
    source = seamed_obj(tmp_path / "in.obj")
    fresh = []
    for seed in (1, 2, 3):
        job(source, tmp_path / f"fresh{seed}.obj", False, seed=seed, **options)
        fresh.append((tmp_path / f"fresh{seed}.obj").read_bytes())
    loads = counted["load"]
    kept = []
    for seed in (1, 2, 3):
        job(source, tmp_path / f"kept{seed}.obj", True, seed=seed, **options)
        kept.append((tmp_path / f"kept{seed}.obj").read_bytes())
    assert kept == fresh
    assert len(set(kept)) == 3  # the seeds did change the outputs
    assert counted["load"] - loads == 1  # read once for the three jobs


def test_the_preparation_and_its_curvature_are_made_once(tmp_path, counted):
    source = seamed_obj(tmp_path / "in.obj")
    for seed in range(3):
        job(source, tmp_path / f"out{seed}.obj", True, seed=seed)
    assert counted["prepare"] == 1
    (kept,) = prepare_cache._kept.values()  # (one input: one preparation)
    assert kept._shape is not None  # the first job's curvature, kept for the others


def test_other_formats_and_a_mask(tmp_path):
    v, f = icosphere(3)
    colours = np.zeros((len(v), 4), np.uint8)
    colours[:, 0] = (255 * (v[:, 2] > 0)).astype(np.uint8)
    colours[:, 3] = 255
    source = tmp_path / "in.ply"
    trimesh.Trimesh(v, f, vertex_colors=colours, process=False).export(source)
    for seed in (4, 5):
        job(source, tmp_path / f"fresh{seed}.ply", False, seed=seed, mask="red")
        job(source, tmp_path / f"kept{seed}.ply", True, seed=seed, mask="red")
        assert (tmp_path / f"kept{seed}.ply").read_bytes() == (tmp_path / f"fresh{seed}.ply").read_bytes()


def test_a_rewritten_file_is_read_again_whatever_its_size_and_times_say(tmp_path, counted):
    source = seamed_obj(tmp_path / "in.obj", scale=1.0)
    job(source, tmp_path / "first.obj", True, seed=1)
    stat = os.stat(source)
    text = open(source).read()
    assert "\nv 0 0 1\n" in text
    text = text.replace("\nv 0 0 1\n", "\nv 0 0 2\n", 1)  # a pole vertex moved: other bytes, the same size
    with open(source, "w") as out:
        out.write(text)
    os.utime(source, ns=(stat.st_atime_ns, stat.st_mtime_ns))
    assert os.stat(source).st_size == stat.st_size and os.stat(source).st_mtime_ns == stat.st_mtime_ns
    loads = counted["load"]
    job(source, tmp_path / "kept.obj", True, seed=1)
    assert counted["load"] == loads + 1
    job(source, tmp_path / "fresh.obj", False, seed=1)
    assert (tmp_path / "kept.obj").read_bytes() == (tmp_path / "fresh.obj").read_bytes()
    assert (tmp_path / "kept.obj").read_bytes() != (tmp_path / "first.obj").read_bytes()


def test_a_bad_file_is_refused_at_every_job_and_not_kept(tmp_path):
    source = tmp_path / "bad.obj"
    source.write_text("v 0 0 0\nf 1 2 3\n")
    for _ in range(2):
        with pytest.raises(CliError, match="out of range"):
            job(source, tmp_path / "out.obj", True)
    assert kept_input._kept is None
    assert not (tmp_path / "out.obj").exists()


def test_a_new_file_replaces_the_kept_one_which_goes_first(tmp_path, monkeypatch):
    a = seamed_obj(tmp_path / "a.obj")
    b = seamed_obj(tmp_path / "b.obj", scale=2.0)
    job(a, tmp_path / "a_out.obj", True)
    held_while_reading = []
    real_load = files.load

    def load(*args, **kwargs):
        held_while_reading.append(kept_input._kept)
        return real_load(*args, **kwargs)

    monkeypatch.setattr(files, "load", load)
    job(b, tmp_path / "b_out.obj", True)
    assert held_while_reading == [None]
    assert kept_input._kept[0][0] == (b, None)  # (the path as spelled: absolute here)
    kept_input.clear()
    assert kept_input._kept is None


def test_the_kept_arrays_are_read_only(tmp_path):
    source = seamed_obj(tmp_path / "in.obj")
    job(source, tmp_path / "out.obj", True)
    loaded = kept_input._kept[1]
    for array in (loaded.obj.vertices, loaded.mesh[0], loaded.mesh[1], loaded.obj.face_offsets):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 0


def test_files_over_the_limit_are_read_each_time(tmp_path, monkeypatch, counted):
    source = seamed_obj(tmp_path / "in.obj")
    monkeypatch.setattr(kept_input, "max_file_bytes", os.path.getsize(source) - 1)
    for seed in range(2):
        job(source, tmp_path / f"out{seed}.obj", True, seed=seed)
    assert counted["load"] == 2 and kept_input._kept is None


def test_every_variant_says_what_a_fresh_job_says(tmp_path):
    v, f = icosphere(3)
    source = tmp_path / "far.obj"
    with open(source, "w") as out:  # 0.1 units across, 2e4 from the origin: float32 does not resolve it
        out.writelines(f"v {a * 0.05 + 2e4:.12g} {b * 0.05:.12g} {c * 0.05:.12g}\n" for a, b, c in v)
        out.writelines(f"f {a} {b} {c}\n" for a, b, c in f + 1)
    _, fresh = job(source, tmp_path / "fresh.obj", False, seed=1)
    assert "float32 does not resolve" in fresh
    said = [job(source, tmp_path / f"kept{seed}.obj", True, seed=seed)[1] for seed in (1, 2, 3)]
    assert said == [fresh] * 3  # the reused preparation says it again (the batch records it per output)


def test_a_file_that_changed_while_it_was_read_is_not_kept(tmp_path, monkeypatch, counted):
    """A rewrite in place (cp, rsync --inplace) caught half way: the job reads what it read; nothing is kept."""
    source = seamed_obj(tmp_path / "in.obj")
    whole = open(source, "rb").read()
    faces_from = whole.index(b"\nf ")
    half = whole[:whole.index(b"\nf ", (faces_from + len(whole)) // 2) + 1]  # a valid OBJ with half the faces
    real_load = files.load

    def load_during_a_rewrite(path, faithful_obj):
        with open(path, "r+b") as f:
            f.truncate(0)
            f.write(half)
        try:
            return real_load(path, faithful_obj=faithful_obj)
        finally:
            with open(path, "r+b") as f:
                f.write(whole)  # the rewrite ends: the bytes the file had before

    monkeypatch.setattr(files, "load", load_during_a_rewrite)
    job(source, tmp_path / "racing.obj", True, seed=1)
    assert kept_input._kept is None
    monkeypatch.setattr(files, "load", real_load)
    assert open(source, "rb").read() == whole
    for seed in (2, 3):
        job(source, tmp_path / f"kept{seed}.obj", True, seed=seed)
        job(source, tmp_path / f"fresh{seed}.obj", False, seed=seed)
        assert (tmp_path / f"kept{seed}.obj").read_bytes() == (tmp_path / f"fresh{seed}.obj").read_bytes()


def test_a_file_changed_moments_ago_is_not_kept_yet(tmp_path, monkeypatch):
    monkeypatch.setattr(kept_input, "SETTLED_SECONDS", 3600.0)
    source = seamed_obj(tmp_path / "in.obj")
    job(source, tmp_path / "out.obj", True)
    assert kept_input._kept is None


def test_a_ply_that_names_a_texture_image_is_not_kept(tmp_path):
    """trimesh reads the image the PLY names; the key covers the PLY's bytes only."""
    from PIL import Image

    Image.new("RGB", (8, 8), (255, 0, 0)).save(tmp_path / "tex.png")
    source = uv_ply(tmp_path / "in.ply", texture="tex.png")
    job(source, tmp_path / "red.glb", True)
    assert kept_input._kept is None
    Image.new("RGB", (8, 8), (0, 0, 255)).save(tmp_path / "tex.png")  # repainted; the PLY's bytes the same
    job(source, tmp_path / "kept.glb", True)
    job(source, tmp_path / "fresh.glb", False)
    assert (tmp_path / "kept.glb").read_bytes() == (tmp_path / "fresh.glb").read_bytes()
    assert (tmp_path / "kept.glb").read_bytes() != (tmp_path / "red.glb").read_bytes()


def test_the_last_files_preparation_goes_before_another_file_is_read(tmp_path, monkeypatch):
    a = seamed_obj(tmp_path / "a.obj")
    b = seamed_obj(tmp_path / "b.obj", scale=2.0)
    job(a, tmp_path / "a_out.obj", True)
    assert prepare_cache.kept_bytes() > 0
    held_while_reading = []
    real_load = files.load

    def load(*args, **kwargs):
        held_while_reading.append(prepare_cache.kept_bytes())
        return real_load(*args, **kwargs)

    monkeypatch.setattr(files, "load", load)
    job(b, tmp_path / "b_out.obj", True, subdivide=1)  # a job that keeps no preparation of its own
    assert held_while_reading == [0] and prepare_cache.kept_bytes() == 0


def test_messages_name_the_path_as_this_job_spells_it(tmp_path, monkeypatch):
    source = seamed_obj(tmp_path / "in.obj")
    monkeypatch.chdir(tmp_path)
    job("in.obj", tmp_path / "out.obj", True)
    with pytest.raises(CliError, match=r"'\./in\.obj' has no vertex colour"):
        job("./in.obj", tmp_path / "out2.obj", True, mask="red")
    with pytest.raises(CliError, match=repr(source).replace(".", r"\.") + " has no vertex colour"):
        job(source, tmp_path / "out3.obj", True, mask="red")


def test_a_relative_path_from_another_folder_is_another_file(tmp_path, monkeypatch):
    """Kept by the path as given and the folder it is relative to: an OBJ's mtllib is resolved from it."""
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        seamed_obj(tmp_path / folder / "in.obj")
        with open(tmp_path / folder / "in.obj", "r+") as f:
            text = f.read()
            f.seek(0)
            f.write("mtllib in.mtl\n" + text)
        (tmp_path / folder / "in.mtl").write_text("newmtl rock\n")
    (tmp_path / "out").mkdir()
    monkeypatch.chdir(tmp_path / "a")
    job("in.obj", tmp_path / "out" / "from_a.obj", True)
    monkeypatch.chdir(tmp_path / "b")
    job("in.obj", tmp_path / "out" / "from_b.obj", True)  # the same bytes, another file
    assert b"mtllib ../b/in.mtl" in (tmp_path / "out" / "from_b.obj").read_bytes()


def test_a_glb_with_an_outside_buffer_is_not_kept_and_one_without_is(tmp_path):
    import json
    import struct

    v, f = icosphere(2)
    parts = trimesh.Trimesh(v, f, process=False).export(file_type="gltf", merge_buffers=True)
    tree = json.loads(parts["model.gltf"])
    (bin_name,) = [k for k in parts if k.endswith(".bin")]
    (tmp_path / "geometry.bin").write_bytes(parts[bin_name])
    tree["buffers"][0]["uri"] = "geometry.bin"  # valid glTF 2.0: the geometry in a file beside the GLB
    text = json.dumps(tree).encode()
    text += b" " * (-len(text) % 4)
    outside = tmp_path / "outside.glb"
    outside.write_bytes(struct.pack("<4sII", b"glTF", 2, 20 + len(text)) + struct.pack("<I4s", len(text), b"JSON") + text)
    job(outside, tmp_path / "out.glb", True)
    assert kept_input._kept is None
    inside = tmp_path / "inside.glb"
    trimesh.Trimesh(v, f, process=False).export(inside)
    job(inside, tmp_path / "out2.glb", True)
    assert kept_input._kept is not None


def test_a_ply_with_texture_coordinates_but_no_image_is_kept(tmp_path):
    source = uv_ply(tmp_path / "uv.ply")
    job(source, tmp_path / "out.ply", True)
    assert kept_input._kept is not None


def test_a_file_that_cannot_be_kept_still_reuses_its_preparation(tmp_path, monkeypatch, counted):
    monkeypatch.setattr(kept_input, "SETTLED_SECONDS", 3600.0)  # never settled: read at every job
    source = seamed_obj(tmp_path / "in.obj")
    for seed in range(3):
        job(source, tmp_path / f"kept{seed}.obj", True, seed=seed)
        job(source, tmp_path / f"fresh{seed}.obj", False, seed=seed)
        assert (tmp_path / f"kept{seed}.obj").read_bytes() == (tmp_path / f"fresh{seed}.obj").read_bytes()
    assert counted["load"] == 6  # 3 kept-input jobs + 3 fresh ones
    assert counted["prepare"] == 3 + 1  # the fresh jobs', and one for the three others


def test_an_stl_is_merged_once_for_its_variants(tmp_path, monkeypatch):
    # An STL's corners are merged into shared vertices before the weld (cli.stl_corners); the kept file is the
    # merged one, so that the variants after the first do not weld six corners a vertex again.
    from perlin_warp.cli import stl_corners

    v, f = icosphere(3)
    source = tmp_path / "in.stl"
    trimesh.Trimesh(v, f, process=False).export(source)
    merges = []
    real = stl_corners.shared_corners

    def shared_corners(loaded):
        merges.append(loaded.n_vertices)
        return real(loaded)

    monkeypatch.setattr(stl_corners, "shared_corners", shared_corners)
    for seed in (1, 2, 3):
        job(source, tmp_path / f"fresh{seed}.stl", False, seed=seed)
    assert merges == [3 * len(f)] * 3  # (a fresh job merges its 3 corners a triangle)
    for seed in (1, 2, 3):
        job(source, tmp_path / f"kept{seed}.stl", True, seed=seed)
        assert (tmp_path / f"kept{seed}.stl").read_bytes() == (tmp_path / f"fresh{seed}.stl").read_bytes()
    assert len(merges) == 4  # the kept variants merged once
    job(source, tmp_path / "unwelded.stl", True, seed=1, weld=False)  # (not merged: a kept file of its own)
    assert len(merges) == 4 and kept_input._kept[0][2] is False
