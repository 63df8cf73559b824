"""``perlin-warp batch`` on a real ``dask scheduler`` + ``dask worker`` cluster, and as a process under Ctrl-C.

Every process here listens on 127.0.0.1 only, on ports the OS picks.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import trimesh
from meshes_for_tests import icosphere

from perlin_warp._batch_manifest import read_manifest, read_records
from perlin_warp.cli import main

pytest.importorskip("distributed")

DASK = shutil.which("dask", path=os.path.dirname(sys.executable)) or shutil.which("dask")
# A driver whose SIGINT is Python's own even when the test runner was started in the background
# (a non-interactive shell starts background jobs with SIGINT ignored, and children inherit that).
# It also says whether Warp (and so CUDA) was started in the driver: only the workers should start it.
DRIVER = (
    "import signal, sys\n"
    "if __name__ == '__main__':\n"
    "    signal.signal(signal.SIGINT, signal.default_int_handler)\n"
    "    from perlin_warp.cli import main\n"
    "    code = main(sys.argv[1:])\n"
    "    import warp._src.context\n"
    "    print(f'driver started Warp: {warp._src.context.runtime is not None}', file=sys.stderr)\n"
    "    sys.exit(code)\n"
)


def meshes(folder, n, level=3):
    folder.mkdir(parents=True, exist_ok=True)
    v, f = icosphere(level)
    for i in range(n):
        trimesh.Trimesh(v * (1 + i % 3), f, process=False).export(folder / f"sphere{i:03d}.{'obj' if i % 2 else 'ply'}")
    return folder


def stop(process, timeout=20):
    if process.poll() is None:
        process.send_signal(signal.SIGTERM)
        try:
            process.wait(timeout)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


@pytest.fixture
def dask_cluster(tmp_path):
    """A ``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1; yields the scheduler's address."""
    if DASK is None:
        pytest.skip("the 'dask' command (distributed's CLI) is not on PATH next to this Python")
    scheduler_file = tmp_path / "scheduler.json"
    log = open(tmp_path / "dask.log", "w")
    common = ["--no-dashboard", "--dashboard-address", "127.0.0.1:0"]  # even the HTTP health endpoint on 127.0.0.1
    processes = [subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--scheduler-file",
                                   str(scheduler_file), *common], stdout=log, stderr=subprocess.STDOUT, cwd=tmp_path)]
    try:
        deadline = time.monotonic() + 60
        while not scheduler_file.exists() and time.monotonic() < deadline and processes[0].poll() is None:
            time.sleep(0.1)
        if not scheduler_file.exists():
            pytest.fail("dask scheduler did not start: " + (tmp_path / "dask.log").read_text()[-2000:])
        for i in range(2):
            processes.append(subprocess.Popen(
                [DASK, "worker", "--scheduler-file", str(scheduler_file), "--host", "127.0.0.1", "--nthreads", "1",
                 "--nworkers", "1", "--local-directory", str(tmp_path / f"worker{i}"), *common],
                stdout=log, stderr=subprocess.STDOUT, cwd=tmp_path))
        address = json.loads(scheduler_file.read_text())["address"]
        import distributed

        with distributed.Client(address, timeout=30) as client:
            client.wait_for_workers(2, timeout=60)
        yield address
    finally:
        for process in reversed(processes):
            stop(process)
        log.close()


def test_dask_scheduler_and_workers(dask_cluster, tmp_path, capsys):
    data = meshes(tmp_path / "data", 6)
    out = tmp_path / "out"
    options = ["--octaves", "2", "--seed", "4", "--device", "cpu"]
    assert main(["batch", str(data), "--out-dir", str(out), "--scheduler", dask_cluster, "--variants", "2",
                 "--quiet", *options]) == 0
    assert capsys.readouterr().out.strip() == "12 ok"
    records = list(read_manifest(str(out / "manifest.jsonl")).values())
    assert len(records) == 12 and {r["status"] for r in records} == {"ok"}
    for r in records[:4]:  # each reproduced by `perlin-warp displace IN OUT --seed S`
        reference = tmp_path / ("reference" + os.path.splitext(r["output"])[1])
        assert main(["displace", r["input"], str(reference), *options, "--seed", str(r["seed"]), "-q"]) == 0
        assert reference.read_bytes() == Path(r["output"]).read_bytes()
    assert sorted(os.listdir(out)) == sorted(["manifest.jsonl"] + [os.path.basename(r["output"]) for r in records])


def batch_driver(tmp_path, n):
    """``(out, manifest, argv)`` of a 2-worker CPU batch over ``n`` level-4 spheres, run by DRIVER."""
    data = meshes(tmp_path / "data", n, level=4)
    out = tmp_path / "out"
    argv = [sys.executable, "-c", DRIVER, "batch", str(data), "--out-dir", str(out), "--workers", "2",
            "--device", "cpu", "--octaves", "2"]
    return out, out / "manifest.jsonl", argv


def interrupted_batch(argv, manifest, interrupt):
    """Start the batch driver ``argv`` in a session of its own, call ``interrupt(driver)`` once two outputs
    are recorded in ``manifest``; ``(returncode, stdout, stderr)``."""
    driver = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and driver.poll() is None:
            if manifest.exists() and manifest.read_text().count("\n") >= 2:
                break
            time.sleep(0.02)
        assert driver.poll() is None, "the batch ended before it could be interrupted: " + driver.stderr.read()
        interrupt(driver)
        stdout, stderr = driver.communicate(timeout=60)
    finally:
        if driver.poll() is None:
            os.killpg(driver.pid, signal.SIGKILL)
            driver.wait()
    return driver.returncode, stdout, stderr


def test_ctrl_c_stops_cleanly_and_the_rerun_finishes(tmp_path):
    out, manifest, argv = batch_driver(tmp_path, 80)
    # SIGINT to the whole group: what a terminal's Ctrl-C does to the driver and its workers.
    code, stdout, stderr = interrupted_batch(argv, manifest, lambda driver: os.killpg(driver.pid, signal.SIGINT))
    assert code == 130, stderr
    assert "Traceback" not in stderr and "perlin-warp: interrupted" in stderr
    assert "not done (interrupted" in stdout

    leftovers = [p for p in out.rglob("*") if p.name.startswith(".") or p.suffix == ".tmp"]
    assert leftovers == []
    text = manifest.read_text()
    assert text.endswith("\n")
    done = read_records(str(manifest))
    assert len(done) == text.count("\n") and 2 <= len(done) < 80  # whole lines only; really interrupted
    assert {r["status"] for r in done} == {"ok"}
    for r in done:  # every output that has a record is whole: it reads back with its vertex count
        assert len(trimesh.load(r["output"], process=False).vertices) == r["vertices"]
    assert outputs_on_disk(out) == {r["output"] for r in done}  # and every output made has its record

    rerun = subprocess.run(argv + ["--quiet"], capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    assert rerun.stderr.strip() == "driver started Warp: False"  # --quiet: nothing else on stderr
    assert rerun.stdout.strip() == f"{80 - len(done)} ok, {len(done)} skipped (done before)"
    last = read_manifest(str(manifest))
    assert len(last) == 80 and {r["status"] for r in last.values()} <= {"ok", "skipped"}
    assert not [p for p in out.rglob("*") if p.name.startswith(".")]


def test_sigterm_to_the_driver_stops_cleanly_with_exit_143(tmp_path):
    # What a job scheduler or `kill PID` sends: to the driver alone, which stops its workers itself.
    out, manifest, argv = batch_driver(tmp_path, 40)
    code, stdout, stderr = interrupted_batch(argv, manifest, lambda driver: driver.send_signal(signal.SIGTERM))
    assert code == 143, stderr
    assert "Traceback" not in stderr and "perlin-warp: terminated" in stderr
    assert "not done (interrupted" in stdout
    assert [p for p in out.rglob("*") if p.name.startswith(".") or p.suffix == ".tmp"] == []
    done = read_records(str(manifest))
    assert 2 <= len(done) < 40 and {r["status"] for r in done} == {"ok"}
    assert outputs_on_disk(out) == {r["output"] for r in done}


def test_sigterm_to_the_whole_group_records_every_output_made(tmp_path):
    # What `timeout`, SLURM and systemd send: the driver and its workers at once. A worker dying of it lost
    # the result of an output it had just put in place, and results read together were dropped at the stop:
    # outputs without records. The workers leave SIGTERM to the driver, which records what they made.
    out, manifest, argv = batch_driver(tmp_path, 40)
    code, stdout, stderr = interrupted_batch(argv, manifest, lambda driver: os.killpg(driver.pid, signal.SIGTERM))
    assert code == 143, stderr
    assert "Traceback" not in stderr and "perlin-warp: terminated: stopping the workers" in stderr
    done = read_records(str(manifest))
    assert 2 <= len(done) < 40 and {r["status"] for r in done} == {"ok"}
    assert outputs_on_disk(out) == {r["output"] for r in done}
    assert [p for p in out.rglob("*") if p.name.startswith(".") or p.suffix == ".tmp"] == []


def outputs_on_disk(out) -> set:
    """The mesh files in the output folder ``out`` (not the manifest, not the staging)."""
    return {str(p) for p in out.iterdir() if p.is_file() and p.suffix in (".obj", ".ply")}


# DRIVER as a script file: the local cluster's spawned workers first import the driver's main module (as
# the installed `perlin-warp` script, this imports perlin_warp at its top).
SCRIPT_DRIVER = "from perlin_warp.cli import main\n" + DRIVER


def _spawned_workers(group: int) -> list[int]:
    """Pids of the processes of session ``group`` that multiprocessing is spawning or has spawned (Linux /proc)."""
    pids = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit() or int(entry) == group:
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            with open(f"/proc/{entry}/cmdline", "rb") as f:
                command = f.read()
        except OSError:
            continue
        if int(fields[3]) == group and b"spawn_main" in command:  # (fields[3]: the process group)
            pids.append(int(entry))
    return pids


def _script_batch(tmp_path, n):
    """:func:`batch_driver` run as a script file (SCRIPT_DRIVER): ``(out, manifest, argv)``."""
    script = tmp_path / "driver.py"
    script.write_text(SCRIPT_DRIVER)
    out, manifest, argv = batch_driver(tmp_path, n)
    return out, manifest, [sys.executable, str(script), *argv[3:]]


def _ctrl_c_when(argv, ready):
    """Start the batch driver ``argv`` in a session of its own and send the terminal's Ctrl-C (SIGINT to
    the driver and every worker) once ``ready(driver, stderr_lines)`` holds; ``(driver, stdout, stderr)``."""
    import threading

    driver = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(driver.stderr), daemon=True)
    reader.start()
    try:
        deadline = time.monotonic() + 60
        while not ready(driver, lines) and time.monotonic() < deadline:
            assert driver.poll() is None, "".join(lines)
            time.sleep(0.005)
        os.killpg(driver.pid, signal.SIGINT)
        # Bounded: a driver that hangs fails the test (TimeoutExpired) instead of holding the suite up; its
        # few stdout lines fit the pipe, so it can exit before they are read.
        driver.wait(timeout=60)
        stdout = driver.stdout.read()
        reader.join(timeout=10)
    finally:
        if driver.poll() is None:
            os.killpg(driver.pid, signal.SIGKILL)
            driver.wait()
    return driver, stdout, "".join(lines)


def _no_process_outlives(group: int, seconds: float = 15.0) -> None:
    """Fail unless every process of session ``group`` is gone within ``seconds`` (a worker left running)."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        try:
            os.killpg(group, 0)
        except ProcessLookupError:
            return
        time.sleep(0.1)
    pytest.fail(f"processes of the batch are still running {seconds:g} s after the driver ended")


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="finds the spawned workers through /proc")
def test_ctrl_c_while_the_workers_are_spawned_stops_without_tracebacks(tmp_path):
    # The moment the first worker process exists: it is still importing (the driver's main module, then
    # Dask, for a second or two on 2 cores). It used to die there with a KeyboardInterrupt traceback, and
    # the driver then failed with "Nanny failed to start" (exit 1) instead of stopping (130); it stops now
    # even when the worker dies of it.
    out, manifest, argv = _script_batch(tmp_path, 6)
    driver, stdout, stderr = _ctrl_c_when(argv, lambda driver, lines: _spawned_workers(driver.pid))
    assert driver.returncode == 130, stderr
    assert "Nanny failed" not in stderr and "perlin-warp: interrupted" in stderr, stderr
    # No traceback from Dask's import or later. The worker's start before perlin_warp's import (the
    # interpreter's, then multiprocessing's own imports) stays a window of tens of ms, where the worker
    # still dies of the signal with a traceback of those; the driver stops as interrupted all the same.
    assert "distributed" not in stderr and f"{os.sep}perlin_warp{os.sep}" not in stderr, stderr
    assert not manifest.exists() or {r["status"] for r in read_records(str(manifest))} <= {"ok"}
    _no_process_outlives(driver.pid)


def test_ctrl_c_while_the_kernels_warm_up_stops_without_tracebacks(tmp_path):
    # After the workers started, while one compiles: the warm-up's gather was cut, and its asyncio task's
    # AllExit was printed with a traceback as the client closed. (Workers ignore Ctrl-C from their first
    # import of perlin_warp on, the test above: see perlin_warp/__init__.py.)
    out, manifest, argv = _script_batch(tmp_path, 6)
    driver, stdout, stderr = _ctrl_c_when(argv, lambda driver, lines: any("compiling kernels" in s for s in lines))
    assert driver.returncode == 130, stderr
    assert "Traceback" not in stderr and "Exception" not in stderr, stderr
    assert "not done (interrupted" in stdout
    _no_process_outlives(driver.pid)  # (by more than its own exit takes)
    assert [p for p in out.rglob("*") if p.name.startswith(".") or p.suffix == ".tmp"] == []
