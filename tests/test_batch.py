"""``perlin-warp batch`` and ``perlin_warp.batch`` on a Dask LocalCluster (2 workers, 127.0.0.1), CPU, small meshes.

One cluster serves the module (start-up costs seconds); the command line
starts its own where the test is about it (worker count, exit codes).
"""

import contextlib
import os
import signal
import socket
import threading
from pathlib import Path

import numpy as np
import pytest
import trimesh
from meshes_for_tests import icosphere, uv_seamed_sphere

import perlin_warp as pw
from perlin_warp.cli import main
from perlin_warp.cli.errors import CliError

distributed = pytest.importorskip("distributed")

from perlin_warp._batch_manifest import read_records  # noqa: E402
from perlin_warp._batch_plan import plan_job  # noqa: E402
from perlin_warp.batching import _api_settings, run_job  # noqa: E402

OPTIONS = ["--octaves", "3", "--fractal", "ridged", "--seed", "11", "--device", "cpu"]


@pytest.fixture(scope="module")
def client():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address="127.0.0.1:0", scheduler_kwargs={"dashboard": False}) as cluster, \
            distributed.Client(cluster) as c:
        yield c


def write_obj_with_uv(path, vertices, faces, uv):
    with open(path, "w") as f:
        f.writelines(f"v {a:.9g} {b:.9g} {c:.9g}\n" for a, b, c in vertices)
        f.writelines(f"vt {a:.9g} {b:.9g}\n" for a, b in uv)
        f.writelines(f"f {a}/{a} {b}/{b} {c}/{c}\n" for a, b, c in faces + 1)


def dataset(root, broken=True):
    """A small dataset: textured OBJ, PLY, STL, a nested folder; with ``broken``, two files that are not meshes."""
    (root / "rocks" / "big").mkdir(parents=True)
    v, f, uv = uv_seamed_sphere(8, 16)
    write_obj_with_uv(root / "rocks" / "seamed.obj", v, f, uv)
    v, f = icosphere(2)
    trimesh.Trimesh(v * 3.0, f, process=False).export(root / "rocks" / "big" / "ico.ply")
    trimesh.Trimesh(v, f, process=False).export(root / "ico.stl")
    trimesh.creation.torus(2.0, 0.5).export(root / "torus.obj")
    if broken:
        (root / "rocks" / "broken.obj").write_text("v 0 0 0\nf 1 2 3\n")  # index out of range
        (root / "empty.ply").write_bytes(b"")
    return root


def displace_reference(record, tmp_path, options):
    """The same output through ``perlin-warp displace IN OUT --seed S`` with the same options."""
    out = tmp_path / ("reference" + os.path.splitext(record["output"])[1])
    assert main(["displace", record["input"], str(out), *options, "--seed", str(record["seed"]), "-q"]) == 0
    return out.read_bytes()


def tree(folder):
    """``{relative path: bytes}`` of every file under ``folder`` but the manifest."""
    files = {}
    for path in sorted(folder.rglob("*")):
        if path.is_file() and path.name != "manifest.jsonl":
            files[str(path.relative_to(folder))] = path.read_bytes()
    return files


def test_failures_stay_local_and_records_reproduce_through_displace(client, tmp_path):
    data = dataset(tmp_path / "data")
    out = tmp_path / "out"
    records = pw.batch(str(data), str(out), client=client, variants=2, octaves=3, fractal="ridged", seed=11,
                       device="cpu")

    by_status = {}
    for r in records:
        by_status.setdefault(r["status"], []).append(os.path.relpath(r["output"], out))
    assert sorted(by_status["ok"]) == sorted(f"{stem}_v00{v}.{ext}" for stem, ext in
                                             [("ico", "stl"), ("rocks/big/ico", "ply"), ("rocks/seamed", "obj"),
                                              ("torus", "obj")] for v in range(2))
    assert sorted(by_status["failed"]) == ["empty_v000.ply", "empty_v001.ply", "rocks/broken_v000.obj",
                                           "rocks/broken_v001.obj"]
    for r in records:
        if r["status"] == "failed":
            assert r["input"] in r["error"] and not os.path.exists(r["output"])
    assert tree(out).keys() == set(by_status["ok"])  # no temporary, no staging folder, nothing half-written
    assert os.listdir(out) and not any(name.startswith(".") for name in os.listdir(out))

    ok = [r for r in records if r["status"] == "ok"]
    assert len({r["seed"] for r in ok}) == len(ok)  # every (input, variant) its own seed
    for r in ok:
        assert r["warp"] and r["device"] == "cpu" and r["vertices"] > 0 and r["faces"] > 0
        assert r["resolved"]["absolute"] is True and r["resolved"]["amplitude"] > 0
        assert Path(r["output"]).read_bytes() == displace_reference(r, tmp_path, OPTIONS), r["output"]
    first, second = ((out / f"torus_v00{v}.obj").read_bytes() for v in range(2))
    assert first != second  # variants differ

    from perlin_warp._batch_manifest import read_records

    written = read_records(str(out / "manifest.jsonl"))  # one line per output, the driver's records
    assert sorted((r["output"], r["status"], r["seed"]) for r in written) == \
        sorted((r["output"], r["status"], r["seed"]) for r in records)


def _kept_on_worker():
    from perlin_warp import prepare_cache
    from perlin_warp.cli import kept_input

    return kept_input._kept is not None, prepare_cache.kept_bytes()


def test_workers_of_a_callers_cluster_keep_nothing_after_the_run(client, tmp_path):
    import time

    from perlin_warp._batch_plan import plan_job
    from perlin_warp._batch_task import run_task
    from perlin_warp.cli import kept_input
    from perlin_warp.cli.options import DEFAULTS

    data = dataset(tmp_path / "data", broken=False)
    time.sleep(kept_input.SETTLED_SECONDS + 0.2)  # files changed moments ago are never kept
    # A task alone keeps its input on its worker ...
    task = plan_job([str(data)], str(tmp_path / "alone"), dict(DEFAULTS, device="cpu")).tasks[0]
    os.makedirs(task.staging)  # (what the driver's StagingArea makes)
    assert client.submit(run_task, task, pure=False).result()["status"] == "ok"
    assert (True, True) in {(kept, size > 0) for kept, size in client.run(_kept_on_worker).values()}
    # ... and a run lets go of everything its workers kept.
    records = pw.batch(str(data), str(tmp_path / "out"), client=client, variants=3, device="cpu")
    assert {r["status"] for r in records} == {"ok"}
    assert set(client.run(_kept_on_worker).values()) == {(False, 0)}


def test_resume_skips_what_is_done_and_redoes_what_changed(client, tmp_path):
    data = dataset(tmp_path / "data", broken=False)
    out = tmp_path / "out"
    first = pw.batch(str(data), str(out), client=client, device="cpu")
    assert {r["status"] for r in first} == {"ok"}
    stamps = {r["output"]: os.stat(r["output"]).st_mtime_ns for r in first}

    again = pw.batch(str(data), str(out), client=client, device="cpu")
    assert {r["status"] for r in again} == {"skipped"}
    assert {r["output"]: os.stat(r["output"]).st_mtime_ns for r in again} == stamps  # not rewritten

    deleted, touched = str(out / "torus.obj"), data / "ico.stl"
    os.unlink(deleted)
    os.utime(touched, ns=(10**9, 10**9))
    third = {os.path.relpath(r["output"], out): r["status"] for r in pw.batch(str(data), str(out), client=client,
                                                                              device="cpu")}
    assert third == {"torus.obj": "ok", "ico.stl": "ok", "rocks/seamed.obj": "skipped",
                     "rocks/big/ico.ply": "skipped"}
    assert tree(out).keys() == set(third)

    redone = pw.batch(str(data), str(out), client=client, device="cpu", overwrite=True)
    assert {r["status"] for r in redone} == {"ok"}
    assert {r["output"]: r["seed"] for r in redone} == {r["output"]: r["seed"] for r in first}


def test_an_overwritten_output_with_other_hard_links_says_they_keep_the_old_file(client, tmp_path):
    data = dataset(tmp_path / "data", broken=False)
    source, out = data / "torus.obj", tmp_path / "out"
    (first,) = pw.batch(str(source), str(out), client=client, device="cpu")
    other = tmp_path / "other-name.obj"
    os.link(first["output"], other)
    before = other.read_bytes()
    (again,) = pw.batch(str(source), str(out), client=client, device="cpu", overwrite=True, seed=7)
    assert again["status"] == "ok"
    assert (f"{first['output']!r} had 1 other hard link: it was replaced by a new file, and that one keeps the old "
            "content") in again["warnings"]
    assert other.read_bytes() == before != Path(again["output"]).read_bytes()
    (third,) = pw.batch(str(source), str(out), client=client, device="cpu", overwrite=True)
    assert not [w for w in third["warnings"] if "hard link" in w]  # a file of its own now


def test_one_worker_cli_gives_the_bytes_of_two_workers(client, tmp_path, capsys):
    data = dataset(tmp_path / "data")
    two = tmp_path / "two"
    pw.batch(str(data), str(two), client=client, octaves=3, fractal="ridged", seed=11, device="cpu", format="ply")

    one = tmp_path / "one"
    code = main(["batch", str(data), "--out-dir", str(one), "--workers", "1", "--format", "ply", *OPTIONS])
    captured = capsys.readouterr()
    assert code == 1  # two broken inputs
    assert captured.out.strip() == f"4 ok, 2 failed: see {one / 'manifest.jsonl'}"
    failures = [line for line in captured.err.splitlines() if line.startswith("perlin-warp: failed:")]
    assert len(failures) == 2 and any("broken.obj" in line for line in failures)
    assert any("empty.ply" in line for line in failures)
    assert "Traceback" not in captured.err
    assert tree(one) == tree(two) and len(tree(one)) == 4


def test_file_urls(client, tmp_path):
    data = dataset(tmp_path / "data", broken=False)
    records = pw.batch([f"file://{data / 'torus.obj'}", f"file://{data / 'rocks'}"], f"file://{tmp_path / 'out'}",
                       client=client, device="cpu")
    assert sorted(os.path.relpath(r["output"], tmp_path / "out") for r in records if r["status"] == "ok") == \
        ["big/ico.ply", "seamed.obj", "torus.obj"]
    assert all(r["input"].startswith(str(data)) for r in records)  # file:// URLs are local paths in the manifest


def test_options_no_file_can_satisfy_stop_the_job(client, tmp_path):
    data = dataset(tmp_path / "data", broken=False)
    with pytest.raises(ValueError, match="cuda:99"):
        pw.batch(str(data), str(tmp_path / "out"), client=client, device="cuda:99")
    assert not (tmp_path / "out").exists()  # refused at its start: no output folder, no empty manifest left
    (tmp_path / "kept").mkdir()
    with pytest.raises(ValueError, match="cuda:99"):
        pw.batch(str(data), str(tmp_path / "kept"), client=client, device="cuda:99")
    assert (tmp_path / "kept").is_dir() and not list((tmp_path / "kept").iterdir())  # the user's folder stays
    with pytest.raises(ValueError, match="cuda:99"):  # a manifest folder the plan made inside goes too
        pw.batch(str(data), str(tmp_path / "new" / "out"), client=client, device="cuda:99",
                 manifest=str(tmp_path / "new" / "out" / "logs" / "m.jsonl"))
    assert not (tmp_path / "new").exists()
    with pytest.raises(ValueError, match="unknown option"):
        pw.batch(str(data), str(tmp_path / "out"), client=client, wobble=3)
    with pytest.raises(ValueError, match=r"^octaves = -1 is invalid"):  # (the keyword, not the CLI's --octaves)
        pw.batch(str(data), str(tmp_path / "out"), client=client, octaves=-1)


def test_noise_object_sets_the_noise(client, tmp_path):
    data = dataset(tmp_path / "data", broken=False)
    noise = pw.Noise(frequency=0.7, octaves=2, seed=4)
    (record,) = pw.batch(str(data / "torus.obj"), str(tmp_path / "out"), client=client, noise=noise,
                         amplitude=0.05, device="cpu")
    assert record["resolved"]["frequency"] == pytest.approx(0.7) and record["resolved"]["octaves"] == 2
    reference = displace_reference(record, tmp_path, ["--frequency", "0.7", "--octaves", "2", "--amplitude", "0.05",
                                                      "--device", "cpu"])
    assert Path(record["output"]).read_bytes() == reference


def test_every_noise_field_reaches_the_tasks(client, tmp_path):
    import dataclasses

    from perlin_warp import batching

    # A field added to Noise and not to the batch would be dropped silently (basis and warp once were).
    assert set(batching._NOISE_FIELDS) == {f.name for f in dataclasses.fields(pw.Noise) if f.init}
    data = dataset(tmp_path / "data", broken=False)
    noise = pw.Noise(frequency=0.7, octaves=2, basis="simplex", warp=0.4, warp_octaves=3, seed=4)
    (record,) = pw.batch(str(data / "torus.obj"), str(tmp_path / "out"), client=client, noise=noise,
                         amplitude=0.05, device="cpu")
    assert record["resolved"]["basis"] == "simplex" and record["settings"]["warp"] == 0.4
    reference = displace_reference(record, tmp_path, ["--frequency", "0.7", "--octaves", "2", "--basis", "simplex",
                                                      "--warp", "0.4", "--warp-octaves", "3", "--amplitude", "0.05",
                                                      "--device", "cpu"])
    assert Path(record["output"]).read_bytes() == reference


@pytest.mark.parametrize("name, value, problem", [
    ("bump", "no", "must be true or false"),  # a non-empty string is truthy: it ran a bump
    ("absolute", "false", "must be true or false"),
    ("weld", 0, "must be true or false"),
    ("mask", 3, "must be the name of a vertex colour"),
    ("feature_size", -1, "must be a finite number > 0"),  # it was blamed on --frequency
    ("period", -1.0, "must be a number > 0"),
])
def test_keywords_of_the_wrong_kind_are_refused_by_name_before_any_work(tmp_path, name, value, problem):
    data = dataset(tmp_path / "data", broken=False)
    with pytest.raises(ValueError, match=rf"^{name} = .* is invalid: {problem}"):
        pw.batch(str(data), str(tmp_path / "out"), **{name: value})
    assert not (tmp_path / "out").exists()


def test_a_presets_bad_value_is_named_as_the_preset_gives_it(tmp_path, capsys):
    data = dataset(tmp_path / "data", broken=False)
    preset = tmp_path / "p.toml"
    preset.write_text("[noise]\noctaves = 40\n")
    with pytest.raises(ValueError, match=r"^preset '.*p\.toml': octaves = 40 is invalid"):
        pw.batch(str(data), str(tmp_path / "out"), preset=str(preset))
    assert main(["batch", str(data), "--out-dir", str(tmp_path / "out"), "--preset", str(preset)]) == 2
    assert "preset " in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
    with pytest.raises(ValueError, match=r"^octaves = -1 is invalid"):  # a keyword's: named as the keyword
        pw.batch(str(data), str(tmp_path / "out"), preset=str(preset), octaves=-1)


def test_usage_errors_exit_2_without_starting_workers(tmp_path, capsys):
    data = dataset(tmp_path / "data", broken=False)
    for argv in (["--variants", "0"], ["--format", "xyz"], ["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"],
                 ["--octaves", "0"], ["--scheduler", "not an address"],
                 ["--workers", "99999"],  # (Dask's cluster start spun for ever, deaf to Ctrl-C)
                 ["--manifest", os.devnull]):  # (a device: read back, synced; /dev/stdout waited for ever)
        assert main(["batch", str(data), "--out-dir", str(tmp_path / "out"), *argv]) == 2, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("perlin-warp: error:"), err
    # An empty --out-dir (an unset variable in a script) put the outputs in the current folder.
    assert main(["batch", str(data), "--out-dir", ""]) == 2
    assert "--out-dir is empty" in capsys.readouterr().err
    assert main(["batch", str(tmp_path / "nothing"), "--out-dir", str(tmp_path / "out")]) == 1


def test_an_unreachable_scheduler_leaves_nothing_behind(tmp_path, capsys, monkeypatch):
    from perlin_warp import batching

    monkeypatch.setattr(batching, "CONNECT_TIMEOUT", 1)
    data = dataset(tmp_path / "data", broken=False)
    out = tmp_path / "out"
    assert main(["batch", str(data), "--out-dir", str(out), "--scheduler", "tcp://127.0.0.1:1", "--quiet"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot reach the Dask scheduler at 'tcp://127.0.0.1:1'" in err, err
    assert not out.exists()  # no output folder and no manifest for a job that never started


@pytest.fixture
def silent_address():
    """The address of a TCP server that takes connections and never says a word (as a stopped process's port)."""
    server = socket.create_server(("127.0.0.1", 0))
    taken = []

    def accept():
        with contextlib.suppress(OSError):  # (closed at the end)
            while True:
                taken.append(server.accept()[0])

    threading.Thread(target=accept, daemon=True).start()
    yield f"tcp://127.0.0.1:{server.getsockname()[1]}"
    server.close()
    for connection in taken:
        connection.close()


@contextlib.contextmanager
def fails_after(seconds):
    """An AssertionError in the main thread if the block still runs after ``seconds``: a hang fails the test."""
    def hung(signum, frame):
        raise AssertionError(f"still waiting after {seconds} s")

    previous = signal.signal(signal.SIGALRM, hung)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def test_a_scheduler_address_that_never_answers_is_given_up(tmp_path, capsys, monkeypatch, silent_address):
    # Dask's timeout covers the TCP connection, not the handshake: this waited for ever, in the CLI and from Python.
    from perlin_warp import _batch_connect, batching

    monkeypatch.setattr(batching, "CONNECT_TIMEOUT", 0.5)
    monkeypatch.setattr(_batch_connect, "_GRACE_SECONDS", 0.5)
    data = dataset(tmp_path / "data", broken=False)
    out = tmp_path / "out"
    with fails_after(20):
        assert main(["batch", str(data), "--out-dir", str(out), "--scheduler", silent_address, "--quiet"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"cannot reach the Dask scheduler at '{silent_address}'" in err, err
    assert "did not answer in 1 s" in err, err
    assert not out.exists()
    # From Python: run_job connects inside the fan-out (signals noted), where the wait polls them.
    job = plan_job([str(data / "torus.obj")], str(out), _api_settings(None, None, {"device": "cpu"}))
    with fails_after(20), pytest.raises(CliError, match="did not answer"):
        run_job(job, scheduler=silent_address, quiet=True)


def test_outputs_keep_vertices_and_faces(client, tmp_path):
    # An independent look at one output: trimesh reads it back with the input's topology, moved by the noise.
    data = dataset(tmp_path / "data", broken=False)
    (record,) = pw.batch(str(data / "rocks" / "big" / "ico.ply"), str(tmp_path / "out"), client=client, device="cpu")
    before = trimesh.load(data / "rocks" / "big" / "ico.ply", process=False)
    after = trimesh.load(record["output"], process=False)
    np.testing.assert_array_equal(after.faces, before.faces)
    moved = np.linalg.norm(after.vertices - before.vertices, axis=1)
    assert record["vertices"] == len(before.vertices) and 0 < moved.max() < 0.5 * 3.0


def test_a_local_cluster_leaves_the_callers_environment_as_it_was(tmp_path):
    # Dask's nanny sets OMP_NUM_THREADS=1 and others in the parent process for its workers' sake.
    data = dataset(tmp_path / "data", broken=False)
    before = dict(os.environ)
    records = pw.batch(str(data / "torus.obj"), str(tmp_path / "out"), workers=1, device="cpu")
    assert [r["status"] for r in records] == ["ok"]
    assert dict(os.environ) == before


def test_a_signal_held_through_the_clusters_start_reaches_the_callers_own_handler():
    import signal

    from perlin_warp._batch_signals import signals_held

    seen = []
    saved = signal.signal(signal.SIGTERM, lambda signum, frame: seen.append(signum))
    try:
        with signals_held():
            os.kill(os.getpid(), signal.SIGTERM)
            assert seen == []  # held while the block runs
        assert seen == [signal.SIGTERM]  # then the caller's handler, not an exception of ours
    finally:
        signal.signal(signal.SIGTERM, saved)


def test_quieting_the_shutdown_reaches_the_loggers_dask_gives_levels_of_their_own():
    # Dask's logging config sets tornado.application to error: a parent's CRITICAL does not silence it, and
    # a Ctrl-C during sync() had tornado log Dask's cancel-callback NameError with a traceback.
    import logging

    import distributed  # noqa: F401  (its logging config)

    from perlin_warp.batching import _quiet_distributed_logs, _shutdown_loggers

    names = _shutdown_loggers()
    saved = {name: logging.getLogger(name).level for name in names}
    assert "tornado.application" in names and logging.getLogger("tornado.application").isEnabledFor(logging.ERROR)
    try:
        _quiet_distributed_logs()
        for name in ("tornado.application", "distributed.client", "distributed.core", "tornado.general"):
            assert not logging.getLogger(name).isEnabledFor(logging.ERROR), name
    finally:
        for name, level in saved.items():
            logging.getLogger(name).setLevel(level)


def one_mesh(folder, name):
    """``folder`` made, holding one small sphere named ``name``."""
    folder.mkdir()
    v, f = icosphere(1)
    trimesh.Trimesh(v, f, process=False).export(folder / name)
    return folder


def test_an_output_replacing_a_link_gets_a_new_files_mode(tmp_path):
    # The link's target (/dev/null, a program) gave the output its mode: world-writable, executable.
    data = one_mesh(tmp_path / "data", "a.obj")
    out = tmp_path / "out"
    out.mkdir()
    program = tmp_path / "program"
    program.write_text("#!/bin/sh\n")
    program.chmod(0o755)
    (out / "a.obj").symlink_to(program)
    assert main(["batch", str(data), "--out-dir", str(out), "--device", "cpu", "-q", "--workers", "1"]) == 0
    made = out / "a.obj"
    assert not made.is_symlink() and program.read_text() == "#!/bin/sh\n"
    umask = os.umask(0)
    os.umask(umask)
    assert made.stat().st_mode & 0o777 == 0o666 & ~umask


def test_an_input_named_with_two_colons_is_a_local_file(tmp_path):
    # fsspec reads "::" as a chain of file systems: the input "did not exist".
    data = one_mesh(tmp_path / "data", "a::b.obj")
    out = tmp_path / "out"
    assert main(["batch", str(data / "a::b.obj"), "--out-dir", str(out), "--device", "cpu", "-q", "--workers", "1"]) == 0
    assert (out / "a::b.obj").stat().st_size > 0


def test_a_rerun_spelling_the_folders_otherwise_skips_what_is_done(tmp_path, capsys):
    # out//x, out/./x, x/../x and data//sub named the outputs (and inputs) otherwise: every output was redone
    # and recorded under a second name.
    data = one_mesh(tmp_path / "data", "a.obj")
    out = tmp_path / "out"
    assert main(["batch", str(data), "--out-dir", str(out), "--device", "cpu", "-q", "--workers", "1"]) == 0
    capsys.readouterr()
    spelled = [(f"{data}//", f"{tmp_path}//out"), (f"{data}/.", f"{tmp_path}/./out/"),
               (f"{tmp_path}/data/../data", f"{tmp_path}/out/../out")]
    for inputs, folder in spelled:
        assert main(["batch", inputs, "--out-dir", folder, "--device", "cpu", "--workers", "1"]) == 0
        assert capsys.readouterr().out.strip() == "0 ok, 1 skipped (done before)"
    assert {r["output"] for r in read_records(str(out / "manifest.jsonl"))} == {str(out / "a.obj")}


def test_a_new_output_folder_named_with_two_colons_is_that_folder(tmp_path):
    # A new one was read as fsspec's chain: "out/dc::run1" wrote into out/dc (an existing one was used as named).
    data = one_mesh(tmp_path / "data", "a.obj")
    out = tmp_path / "dc::run1"
    assert main(["batch", str(data), "--out-dir", str(out), "--device", "cpu", "-q", "--workers", "1"]) == 0
    assert (out / "a.obj").stat().st_size > 0 and not (tmp_path / "dc").exists()


def test_a_chain_of_file_systems_is_refused_before_any_work(tmp_path, capsys):
    # zip://*::meshes.zip was listed, then each task read zip://NAME (the archive lost): every output failed
    # with "Is a directory".
    import zipfile

    data = one_mesh(tmp_path / "data", "a.obj")
    with zipfile.ZipFile(tmp_path / "meshes.zip", "w") as archive:
        archive.write(data / "a.obj", "a.obj")
    code = main(["batch", f"zip://*::{tmp_path / 'meshes.zip'}", "--out-dir", str(tmp_path / "out"), "--device", "cpu",
                 "-q"])
    assert code == 2 and "a chain of file systems" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_a_manifest_the_disk_refuses_is_one_error_naming_it(tmp_path, monkeypatch):
    # A full disk raised a bare OSError ("perlin-warp: error: OSError: [Errno 28] ..."), naming no file.
    import errno

    from perlin_warp import _batch_manifest

    path = tmp_path / "m.jsonl"
    writer = _batch_manifest.ManifestWriter(str(path))

    def full(fd, data):
        raise OSError(errno.ENOSPC, "No space left on device")

    with monkeypatch.context() as patched:
        patched.setattr(_batch_manifest.os, "write", full)
        with pytest.raises(CliError, match=r"cannot write the manifest '.*m\.jsonl': No space left on device"):
            writer.write({"output": "a.obj", "status": "ok"})
        patched.setattr(_batch_manifest.os, "fsync", lambda fd: full(fd, b""))
        with pytest.raises(CliError, match="cannot write the manifest"):
            writer.close()
    writer.discard_if_unused()  # (closed already: nothing raised)
    assert writer.records_written == 0


def test_a_line_the_disk_takes_only_part_of_is_taken_back(tmp_path, monkeypatch):
    # A full disk mid-line left a fragment of a record in the manifest (readers skip it, but the manifest
    # promises whole lines).
    import errno

    from perlin_warp import _batch_manifest
    from perlin_warp._batch_manifest import read_records

    path = tmp_path / "m.jsonl"
    writer = _batch_manifest.ManifestWriter(str(path))
    writer.write({"output": "a.obj", "status": "ok"})
    whole = path.read_bytes()
    real_write = os.write
    calls = []

    def half_then_full(fd, data):
        calls.append(len(data))
        if len(calls) == 1:
            return real_write(fd, data[: len(data) // 2])
        raise OSError(errno.ENOSPC, "No space left on device")

    with monkeypatch.context() as patched:
        patched.setattr(_batch_manifest.os, "write", half_then_full)
        with pytest.raises(CliError, match="No space left on device"):
            writer.write({"output": "b.obj", "status": "ok"})
    assert len(calls) == 2 and path.read_bytes() == whole
    writer.write({"output": "c.obj", "status": "ok"})
    writer.close()
    assert [r["output"] for r in read_records(str(path))] == ["a.obj", "c.obj"]


def test_a_manifest_that_cannot_be_opened_is_named_and_leaves_no_folder(tmp_path, monkeypatch):
    # An immutable (or, for other users than root, read-only) manifest: "PermissionError: [Errno 1] ..." (a
    # traceback's last line), and the new output folders stayed.
    import errno

    from perlin_warp import _batch_manifest

    v, f = icosphere(2)
    trimesh.Trimesh(v, f, process=False).export(tmp_path / "ico.ply")
    manifest = tmp_path / "m.jsonl"
    manifest.write_text("")

    def refused(path, *args):
        raise PermissionError(errno.EPERM, "Operation not permitted", path)

    monkeypatch.setattr(_batch_manifest.os, "open", refused)
    out = tmp_path / "new" / "deeper"
    with pytest.raises(ValueError, match=r"cannot write the manifest '.*m\.jsonl': Operation not permitted"):
        pw.batch(str(tmp_path / "ico.ply"), str(out), device="cpu", manifest=str(manifest))
    assert not (tmp_path / "new").exists()


def test_a_file_named_twice_is_one_input(tmp_path):
    # In a folder searched and on its own: it was displaced twice, under two names and seeds.
    data = dataset(tmp_path / "data", broken=False)
    twice = [str(data), str(data / "rocks" / "big" / "ico.ply")]  # (alone, it is "ico.ply")
    job = plan_job(twice, str(tmp_path / "out"), _api_settings(None, None, {"device": "cpu"}))
    once = plan_job([str(data)], str(tmp_path / "out2"), _api_settings(None, None, {"device": "cpu"}))
    assert [t.relative for t in job.tasks] == [t.relative for t in once.tasks]


def test_a_folder_of_only_linked_folders_says_links_are_not_followed(tmp_path, capsys):
    real = dataset(tmp_path / "real", broken=False)
    top = tmp_path / "top"
    top.mkdir()
    (top / "linked").symlink_to(real, target_is_directory=True)
    assert main(["batch", str(top), "--out-dir", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert "no mesh files" in err and "links to folders are not followed" in err, err


def test_a_warm_up_the_disk_refuses_names_the_output_folder(tmp_path, monkeypatch):
    # It named the staging's inner path (.../.perlin-warp-staging/RUN/perlin-warp-warm-up-XXXX/out0.obj).
    from perlin_warp import _batch_task
    from perlin_warp.cli import displace_cmd

    def full(source, output, settings, progress):
        raise CliError(f"cannot write {output!r}: No space left on device")

    monkeypatch.setattr(displace_cmd, "displace_file", full)
    staging = tmp_path / "out" / ".perlin-warp-staging" / "run"
    staging.mkdir(parents=True)
    said = _batch_task.warm_up(dict(_api_settings(None, None, {"device": "cpu"})), [(".obj", ".obj")], str(staging))
    assert said["error"] == f"cannot write a warm-up file in {str(tmp_path / 'out')!r}: No space left on device"


def test_a_memory_file_system_is_refused_where_the_workers_are_other_processes(client, tmp_path):
    # Each worker process has a memory:// of its own: the outputs went there, the run said "ok", and the
    # caller's memory file system held nothing.
    fsspec = pytest.importorskip("fsspec")
    v, f = icosphere(2)
    trimesh.Trimesh(v, f, process=False).export(tmp_path / "ico.ply")
    for run in (dict(), dict(client=client)):
        with pytest.raises(ValueError, match="memory file system, which only this process sees"):
            pw.batch(str(tmp_path / "ico.ply"), "memory://refused", device="cpu", manifest=str(tmp_path / "m.jsonl"),
                     **run)
    assert not fsspec.filesystem("memory").find("/refused")  # (nothing written)
    assert not (tmp_path / "m.jsonl").exists()


def test_a_memory_file_system_with_workers_in_this_process_is_written_and_resumed(tmp_path):
    # There it is shared. Its info() gives a file's time as a datetime and its listing as a float: the recorded
    # stamp never matched, so every rerun made every output again.
    fsspec = pytest.importorskip("fsspec")
    memory = fsspec.filesystem("memory")
    v, f = icosphere(2)
    trimesh.Trimesh(v, f, process=False).export(tmp_path / "ico.ply")
    memory.pipe("/shared-in/ico.ply", (tmp_path / "ico.ply").read_bytes())
    try:
        with distributed.Client(processes=False, n_workers=1, threads_per_worker=1, dashboard_address=None) as c:
            first = pw.batch("memory://shared-in", "memory://shared-out", client=c, device="cpu",
                             manifest=str(tmp_path / "m.jsonl"))
            again = pw.batch("memory://shared-in", "memory://shared-out", client=c, device="cpu",
                             manifest=str(tmp_path / "m.jsonl"))
        assert [r["status"] for r in first] == ["ok"] and [r["status"] for r in again] == ["skipped"]
        written = memory.cat("/shared-out/ico.ply")
        assert len(written) == first[0]["output_size"]
        read_back = trimesh.load(trimesh.util.wrap_as_stream(written), file_type="ply", process=False)
        assert len(read_back.vertices) == len(v)
    finally:
        for folder in ("/shared-in", "/shared-out"):
            if memory.exists(folder):
                memory.rm(folder, recursive=True)


def test_a_broken_input_is_said_once_for_all_its_variants(tmp_path, capsys):
    # It failed each variant alike: K identical lines but for "[variant N]" (and K records, as it should).
    data = one_mesh(tmp_path / "data", "a.obj")
    (data / "broken.obj").write_text("v 0 0 0\nf 1 2 3\n")  # (an index out of range)
    out = tmp_path / "out"
    code = main(["batch", str(data), "--out-dir", str(out), "--variants", "3", "--device", "cpu", "-q",
                 "--workers", "1"])
    assert code == 1
    said = [line for line in capsys.readouterr().err.splitlines() if "failed:" in line]
    assert len(said) == 1 and "broken.obj" in said[0] and "out of range" in said[0], said
    records = read_records(str(out / "manifest.jsonl"))
    assert sorted(r["status"] for r in records) == ["failed"] * 3 + ["ok"] * 3


def test_a_manifest_removed_during_the_run_stops_it(tmp_path):
    # With its output folder, say: the run wrote on into the removed file, and every later output failed as
    # "stopped", under a summary naming a manifest that was gone.
    from perlin_warp import _batch_manifest

    path = tmp_path / "m.jsonl"
    writer = _batch_manifest.ManifestWriter(str(path))
    writer.write({"output": "a.obj", "status": "ok"})
    path.unlink()
    with pytest.raises(CliError, match="was removed during the run"):
        writer.write({"output": "b.obj", "status": "ok"})
    writer.close()
