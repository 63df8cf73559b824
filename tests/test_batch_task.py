"""A batch task in this process, without Dask: local files, fsspec URLs (memory://), failures, the staging folder."""

import os

import fsspec
import pytest
from meshes_for_tests import icosphere

from perlin_warp._batch_plan import plan_job
from perlin_warp._batch_task import run_task
from perlin_warp.cli import main
from perlin_warp.cli.errors import UsageError
from perlin_warp.cli.options import DEFAULTS


def run_staged(task):
    """run_task after making the run's staging folder, as the driver's StagingArea does."""
    if task.staging is not None:
        os.makedirs(task.staging, exist_ok=True)
    return run_task(task)


def write_obj(path, level=2):
    v, f = icosphere(level)
    with open(path, "w") as out:
        out.writelines(f"v {a:.9g} {b:.9g} {c:.9g}\n" for a, b, c in v)
        out.writelines(f"f {a} {b} {c}\n" for a, b, c in f + 1)
    return path


def test_local_task_writes_through_its_staging_folder(tmp_path):
    (tmp_path / "in").mkdir()
    write_obj(tmp_path / "in" / "a.obj")
    (tmp_path / "in" / "b.obj").write_text("v 0 0 0\nf 1 2 3\n")
    job = plan_job([str(tmp_path / "in")], str(tmp_path / "out"), dict(DEFAULTS, device="cpu", seed=3))
    good, bad = sorted(job.tasks, key=lambda t: t.relative)
    record = run_staged(good)
    assert record["status"] == "ok" and record["error"] is None
    assert record["output_size"] == (tmp_path / "out" / "a.obj").stat().st_size
    reference = tmp_path / "reference.obj"
    assert main(["displace", good.input, str(reference), "--device", "cpu", "--seed", str(good.seed), "-q"]) == 0
    assert reference.read_bytes() == (tmp_path / "out" / "a.obj").read_bytes()

    failed = run_staged(bad)
    assert failed["status"] == "failed" and bad.input in failed["error"] and "out of range" in failed["error"]
    assert ".perlin-warp-staging" not in failed["error"]  # the message names the real paths
    assert not (tmp_path / "out" / "b.obj").exists()
    # Each task removed its own folder inside the run's staging folder (the driver removes that one).
    assert [str(p) for p in (tmp_path / "out" / ".perlin-warp-staging").rglob("*")] == [job.staging]


@pytest.fixture
def memory():
    """fsspec's in-memory filesystem (one per process), emptied afterwards."""
    fs = fsspec.filesystem("memory")
    yield fs
    fs.rm("/", recursive=True)


def test_fsspec_urls_in_and_out(tmp_path, memory):
    memory.pipe("/dataset/rocks/a.obj", write_obj(tmp_path / "a.obj").read_bytes())
    job = plan_job(["memory://dataset"], "memory://bumpy", dict(DEFAULTS, device="cpu"),
                   manifest=str(tmp_path / "manifest.jsonl"))
    (task,) = job.tasks
    assert (task.input, task.output, task.relative, job.staging) == \
        ("memory:///dataset/rocks/a.obj", "memory:///bumpy/rocks/a.obj", "rocks/a.obj", None)  # fsspec spelling
    record = run_staged(task)
    assert record["status"] == "ok", record["error"]
    reference = tmp_path / "reference.obj"
    assert main(["displace", str(tmp_path / "a.obj"), str(reference), "--device", "cpu", "--seed", str(task.seed),
                 "-q"]) == 0
    assert memory.cat("/bumpy/rocks/a.obj") == reference.read_bytes()
    assert record["output_size"] == len(reference.read_bytes())

    memory.pipe("/dataset/rocks/a.obj", b"v 0 0 0\n")  # no faces
    again = plan_job(["memory://dataset"], "memory://bumpy", dict(DEFAULTS, device="cpu"),
                     manifest=str(tmp_path / "manifest.jsonl"))
    failed = run_staged(again.tasks[0])
    assert failed["status"] == "failed" and "memory:///dataset/rocks/a.obj" in failed["error"], failed["error"]


def test_remote_output_needs_a_local_manifest(tmp_path):
    write_obj(tmp_path / "a.obj")
    with pytest.raises(UsageError, match="give --manifest a local file"):
        plan_job([str(tmp_path / "a.obj")], "memory://bumpy", dict(DEFAULTS))


def test_mtllib_paths_are_made_relative_to_the_final_output_not_the_staging_folder(tmp_path):
    (tmp_path / "in").mkdir()
    source = write_obj(tmp_path / "in" / "a.obj")
    source.write_text("mtllib a.mtl\nusemtl rock\n" + source.read_text())
    (tmp_path / "in" / "a.mtl").write_text("newmtl rock\nKd 0.5 0.5 0.5\n")
    job = plan_job([str(tmp_path / "in")], str(tmp_path / "out"), dict(DEFAULTS, device="cpu", seed=3))
    (task,) = job.tasks
    assert run_staged(task)["status"] == "ok"
    reference = tmp_path / "out" / "reference.obj"
    assert main(["displace", task.input, str(reference), "--device", "cpu", "--seed", str(task.seed), "-q"]) == 0
    written = (tmp_path / "out" / "a.obj").read_bytes()
    assert b"\nmtllib ../in/a.mtl\n" in written
    assert written == reference.read_bytes()


@pytest.mark.parametrize("mask", ["red", "quality"])
def test_the_warm_up_runs_a_masked_job_whatever_the_mask_is_named(mask):
    # The warm-up's own mesh has neither the job's attribute nor, before, any colours: every --mask batch failed.
    from perlin_warp._batch_task import warm_up

    host = warm_up(dict(DEFAULTS, device="cpu", mask=mask), [(".obj", ".obj"), (".ply", ".ply"), (".stl", ".stl")])
    assert host["device"] == "cpu"


def test_a_masked_task_reads_the_mask_from_its_own_file(tmp_path):
    v, f = icosphere(2)
    with open(tmp_path / "in.obj", "w") as out:
        out.writelines(f"v {a:.9g} {b:.9g} {c:.9g} {abs(a):.3g} 0 0\n" for a, b, c in v)
        out.writelines(f"f {a} {b} {c}\n" for a, b, c in f + 1)
    job = plan_job([str(tmp_path / "in.obj")], str(tmp_path / "out"), dict(DEFAULTS, device="cpu", mask="red", seed=1))
    record = run_staged(job.tasks[0])
    assert record["status"] == "ok", record["error"]


def test_force_lets_a_task_subdivide_past_the_size_check(tmp_path, monkeypatch):
    from perlin_warp.cli import displace_cmd

    write_obj(tmp_path / "in.obj")  # 162 vertices; one subdivision makes 642
    monkeypatch.setattr(displace_cmd, "MAX_OUTPUT_VERTICES", 500)
    settings = dict(DEFAULTS, device="cpu", subdivide=1)
    refused = run_staged(plan_job([str(tmp_path / "in.obj")], str(tmp_path / "out"), settings).tasks[0])
    assert refused["status"] == "failed" and "pass --force to make it anyway" in refused["error"]
    made = run_staged(plan_job([str(tmp_path / "in.obj")], str(tmp_path / "out"), settings, force=True).tasks[0])
    assert made["status"] == "ok" and made["vertices"] == 642, made["error"]


def test_a_task_of_a_stopped_run_publishes_nothing(tmp_path):
    # After Ctrl-C the driver moves its staging folder aside: a task that starts (or finishes) then
    # must not bring an output into place that no record of the run describes.
    from perlin_warp._batch_staging import StagingArea

    write_obj(tmp_path / "in.obj")
    job = plan_job([str(tmp_path / "in.obj")], str(tmp_path / "out"), dict(DEFAULTS, device="cpu"))
    with StagingArea(job.staging) as staging:
        staging.withdraw()
        record = run_task(job.tasks[0])
    assert record["status"] == "failed" and "stopped" in record["error"]
    assert not (tmp_path / "out" / "in.obj").exists()
    assert not (tmp_path / "out" / ".perlin-warp-staging").exists()


def test_an_output_written_over_keeps_its_permissions_and_gets_a_new_stamp(tmp_path):
    write_obj(tmp_path / "in.obj")
    out = tmp_path / "out" / "in.obj"
    job = plan_job([str(tmp_path / "in.obj")], str(tmp_path / "out"), dict(DEFAULTS, device="cpu"))
    first = run_staged(job.tasks[0])
    os.chmod(out, 0o640)
    second = run_staged(job.tasks[0])
    assert first["status"] == second["status"] == "ok"
    assert oct(out.stat().st_mode & 0o777) == oct(0o640)
    assert first["output_size"] == second["output_size"] and first["output_stamp"] != second["output_stamp"]
