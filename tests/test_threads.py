"""Calls from several Python threads at once (a ThreadPoolExecutor augmenting a data set): the bits one
thread gets, no hang, and no state handed across threads wrongly (kernel variants, Warp's start, the
memory pool, the kept preparation)."""

import gc
import importlib
import json
import os
import subprocess
import sys
import threading
import time
import warnings

import numpy as np
import pytest
import trimesh
import warp as wp

import perlin_warp as pw
from perlin_warp import _host_parallel, _launch, _pool, prepare_cache
from perlin_warp._specialize import FieldKind
from perlin_warp.obj import read_obj, triangle_obj, write_obj
from perlin_warp.octaves import RIDGED, SIMPLEX, TURBULENCE

from meshes_for_tests import grid_plane, icosphere, uv_seamed_sphere

DATA = os.path.join(os.path.dirname(__file__), "..", "data")
THREADS = 8
# A thread still running after this long is taken for a deadlock (every test here takes seconds).
JOIN_SECONDS = 120

# The kernel variants the other tests compile (seeded fBm, and the default noise's reference fBm).
NOISE = pw.Noise(frequency=3.0, octaves=3, seed=4)
OTHER_NOISE = pw.Noise(frequency=5.0, octaves=2, seed=9)


def _in_threads(work, n=THREADS):
    """``[work(0), ..., work(n - 1)]``, each in a thread of its own, all started together.

    Fails when a thread is still running after :data:`JOIN_SECONDS`; raises
    the first error a thread raised.
    """
    start = threading.Barrier(n)
    results, errors = [None] * n, []

    def run(k):
        try:
            start.wait()
            with warnings.catch_warnings():  # (CoarseMeshWarning on the small meshes: not the point here)
                warnings.simplefilter("ignore")
                results[k] = work(k)
        except BaseException as error:  # raised in the test's thread below
            errors.append(error)

    threads = [threading.Thread(target=run, args=(k,), name=f"test_threads_{k}", daemon=True) for k in range(n)]
    for t in threads:
        t.start()
    deadline = time.monotonic() + JOIN_SECONDS
    for t in threads:
        t.join(max(0.0, deadline - time.monotonic()))
    stuck = [t.name for t in threads if t.is_alive()]
    assert not stuck, f"still running after {JOIN_SECONDS} s (a deadlock?): {stuck}"
    if errors:
        raise errors[0]
    return results


def _bits(result) -> list:
    """Copies of every array of a result (pooled memory is reused once the result is gone)."""
    if isinstance(result, np.ndarray):
        return [result.copy()]
    if isinstance(result, wp.array):
        return [result.numpy().copy()]
    if isinstance(result, trimesh.Trimesh):
        arrays = [result.vertices, result.faces, result.vertex_normals]
        arrays += [result.vertex_attributes[k] for k in sorted(result.vertex_attributes)]
        return [np.array(a) for a in arrays]
    if isinstance(result, bytes):
        return [np.frombuffer(result, np.uint8).copy()]
    if isinstance(result, (tuple, list)):  # (DisplacedMesh too)
        return [a for part in result for a in _bits(part)]
    raise TypeError(f"no arrays known for {type(result).__name__}")


def _assert_same_bits(got: list, want: list, what: str = ""):
    assert len(got) == len(want), what
    for a, b in zip(got, want):
        assert a.dtype == b.dtype and a.shape == b.shape, what
        np.testing.assert_array_equal(np.ascontiguousarray(a).view(np.uint8), np.ascontiguousarray(b).view(np.uint8),
                                      err_msg=what)


def _serially(calls: dict) -> dict:
    """Each call's result alone in this thread, from a fresh preparation."""
    want = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name, call in calls.items():
            prepare_cache.clear()
            want[name] = _bits(call())
    prepare_cache.clear()
    return want


def _each_in_turn(calls: dict, want: dict, rounds: int):
    """Work for thread k: every call ``rounds`` times, starting at call k (so that different calls overlap)."""
    names = list(calls)

    def work(k):
        for r in range(rounds):
            for name in names[k % len(names):] + names[:k % len(names)]:
                _assert_same_bits(_bits(calls[name]()), want[name], f"{name} (thread {k}, round {r})")

    return work


def test_concurrent_calls_give_the_bits_of_serial_ones():
    sphere, big, plane = icosphere(4), icosphere(6), grid_plane(160)  # big: chunked launches and scatters
    seamed = uv_seamed_sphere()[:2]
    one_trimesh = trimesh.Trimesh(*big, process=False)  # one object read by every thread
    ramp = np.linspace(0.0, 1.0, len(sphere[0]))
    points = np.random.default_rng(5).uniform(-3.0, 3.0, (60_000, 3))
    calls = {
        "displace a sphere": lambda: pw.displace(sphere, NOISE, device="cpu"),
        "displace a finer sphere": lambda: pw.displace(big, OTHER_NOISE, device="cpu"),
        "bump with geometric normals": lambda: pw.bump(seamed, NOISE, normals="geometric", device="cpu"),
        "displace a plane along z": lambda: pw.displace(plane, NOISE, direction="z", device="cpu"),
        "displace one trimesh": lambda: pw.displace(one_trimesh, NOISE, device="cpu"),
        "displace with a mask": lambda: pw.displace(sphere, OTHER_NOISE, mask=ramp, device="cpu"),
        "sample": lambda: pw.sample(points, NOISE, device="cpu"),
        "vertex normals": lambda: pw.vertex_normals(*big, device="cpu"),
    }
    want = _serially(calls)
    _in_threads(_each_in_turn(calls, want, rounds=3))


def test_one_prepared_mesh_serves_threads_as_it_serves_one():
    vertices, faces = icosphere(6)
    calls = [(pw.displace, NOISE, "analytic"), (pw.displace, OTHER_NOISE, "geometric"),
             (pw.bump, OTHER_NOISE, "analytic"), (pw.bump, NOISE, "geometric")]
    want = [_bits(f(pw.prepare((vertices, faces), device="cpu"), n, normals=m)) for f, n, m in calls]
    shared = pw.prepare((vertices, faces), device="cpu")  # its curvature: made by whichever thread needs it first

    def host_work(k):
        for i in [(k + j) % len(calls) for j in range(2 * len(calls))]:
            f, n, m = calls[i]
            _assert_same_bits(_bits(f(shared, n, normals=m)), want[i], f"call {i}, thread {k}")

    _in_threads(host_work)

    points = wp.array(vertices.astype(np.float32), dtype=wp.vec3, device="cpu")
    triangles = wp.array(faces.astype(np.int32), dtype=wp.vec3i, device="cpu")
    displacements = calls[:2]
    want = [_bits(pw.displace(pw.prepare((points, triangles)), n, normals=m)) for _, n, m in displacements]
    on_device = pw.prepare((points, triangles))

    def warp_work(k):
        out = pw.displace(on_device, NOISE)  # this thread's own buffers, written again each call
        for i in [(k + j) % 2 for j in range(6)]:
            _, n, m = displacements[i]
            result = pw.displace(on_device, n, normals=m, out=out)
            assert result.vertices is out.vertices
            _assert_same_bits(_bits(result), want[i], f"call {i}, thread {k}")

    _in_threads(warp_work)


def test_threads_on_several_meshes_each_get_their_own_preparation():
    # 3 meshes, masked and not: 6 preparations against prepare_cache's 4 places, so threads replace each
    # other's, and publish the curvature and mask gradients they compute into them, all the time.
    meshes = [icosphere(4), uv_seamed_sphere()[:2], icosphere(5)]
    calls = {}
    for k, mesh in enumerate(meshes):
        ramp = np.linspace(0.0, 1.0, len(mesh[0]))
        calls[f"mesh {k} displaced"] = lambda mesh=mesh: pw.displace(mesh, NOISE, device="cpu")
        calls[f"mesh {k} masked"] = lambda mesh=mesh, ramp=ramp: pw.displace(mesh, OTHER_NOISE, mask=ramp, device="cpu")
        calls[f"mesh {k} bumped"] = lambda mesh=mesh: pw.bump(mesh, OTHER_NOISE, normals="geometric", device="cpu")
    want = _serially(calls)
    _in_threads(_each_in_turn(calls, want, rounds=2))
    for name, call in calls.items():  # whatever is kept now is a true preparation of its mesh
        _assert_same_bits(_bits(call()), want[name], f"{name}, after the threads")


def test_pooled_buffers_are_never_handed_to_two_threads(monkeypatch):
    """Live pooled arrays never overlap and keep what their thread wrote, with buffers coming back
    from other threads and from the garbage collector, and a limit small enough to evict all the time."""
    monkeypatch.setattr(_pool, "limit_bytes", 16 << 20)
    _pool.release()
    live, lock, problems = {}, threading.Lock(), []
    handed = []  # arrays another thread lets go of

    class Cycle:  # freed only by the garbage collector
        def __init__(self, array):
            self.array, self.me = array, self

    def work(k):
        rng = np.random.default_rng(k)
        mine = []
        for i in range(250):
            n = int(rng.choice([1 << 18, (1 << 18) + 1000, 300_000, 1 << 19]))  # 1-2 MiB of int32: shared size classes
            array = _pool.empty(n, dtype=wp.int32, device="cpu")
            lo, hi = array.ptr, array.ptr + 4 * n
            with lock:
                problems.extend(f"thread {k}: overlap" for a, b in live.values() if lo < b and a < hi)
                live[id(array)] = (lo, hi)
            values = array.numpy()
            values[:] = k * 1000 + i
            mine.append((array, values, k * 1000 + i))
            if len(mine) > 3:
                old, old_values, value = mine.pop(0)
                if not (old_values == value).all():
                    problems.append(f"thread {k}: changed under it")
                with lock:
                    del live[id(old)]
                    if i % 3 == 0:
                        handed.append(old)
                    elif i % 3 == 1:
                        Cycle(old)
                    if i % 3 != 0 and handed:
                        handed.pop()  # one another thread handed over: let go of here
                del old, old_values
            if i % 50 == 0:
                gc.collect()
        for old, old_values, value in mine:
            if not (old_values == value).all():
                problems.append(f"thread {k}: changed under it")
            with lock:
                del live[id(old)]  # (before they go, as the function returns)

    try:
        _in_threads(work)
        assert not problems, problems[:5]
    finally:
        handed.clear()
        gc.collect()
        _pool.release()


@pytest.fixture
def small_launch_pool(monkeypatch):
    """``make(threads)``: a launch pool of that many threads for this test, small inputs split into many chunks.

    The test's pool is shut down after it (before monkeypatch puts the usual one back).
    """
    def make(threads: int) -> None:
        monkeypatch.setattr(_launch, "cpu_threads", lambda: threads)
        monkeypatch.setattr(_launch, "_MIN_ROWS_PER_THREAD", 256)
        monkeypatch.setattr(_launch, "_pool", None)
        monkeypatch.setattr(_host_parallel, "cpu_threads", lambda: threads)
        monkeypatch.setattr(_host_parallel, "MIN_PARALLEL_BYTES", 1 << 16)

    yield make
    if _launch._pool is not None:
        _launch._pool.shutdown(wait=True)


def test_many_callers_on_the_launch_pool_finish_with_the_serial_bits(small_launch_pool):
    # Many more chunks than pool threads, queued by many callers at once; every caller waits on its own.
    small_launch_pool(3)
    sphere = icosphere(4)
    points = np.random.default_rng(6).uniform(-2.0, 2.0, (20_000, 3))
    table = np.random.default_rng(7).random((200_000, 3))
    calls = {
        "displace": lambda: pw.displace(sphere, NOISE, device="cpu"),
        "bump": lambda: pw.bump(sphere, OTHER_NOISE, normals="geometric", device="cpu"),
        "sample": lambda: pw.sample(points, OTHER_NOISE, device="cpu"),
        "digest": lambda: np.frombuffer(_host_parallel.digest(table).to_bytes(16, "little"), np.uint8),
        "cast": lambda: _host_parallel.copyto(np.empty(table.shape, np.float32), table),
        "extremes": lambda: _host_parallel.column_extremes(table),
    }
    want = _serially(calls)
    _in_threads(_each_in_turn(calls, want, rounds=4), n=16)


def test_library_calls_made_on_the_launch_pools_own_threads_run_there_without_waiting_on_it(small_launch_pool):
    # Every pool thread busy with a call that would split itself over the pool again: its parts run
    # inline there (they used to be queued behind the calls themselves, and wait forever).
    small_launch_pool(2)
    points = np.random.default_rng(10).uniform(-2.0, 2.0, (20_000, 3))
    table = np.random.default_rng(11).random((100_000, 3))
    calls = {
        "sample": lambda: pw.sample(points, NOISE, device="cpu"),
        "displace": lambda: pw.displace(icosphere(4), OTHER_NOISE, device="cpu"),
        "digest": lambda: np.frombuffer(_host_parallel.digest(table).to_bytes(16, "little"), np.uint8),
        "cast": lambda: _host_parallel.copyto(np.empty(table.shape, np.float32), table),
    }
    want = _serially(calls)
    for name, call in calls.items():
        futures = [_launch._executor().submit(call) for _ in range(2)]  # (both pool threads)
        for future in futures:
            _assert_same_bits(_bits(future.result(timeout=JOIN_SECONDS)), want[name], name)


def test_obj_files_read_and_written_from_threads_have_the_serial_bytes(tmp_path):
    wuson = read_obj(os.path.join(DATA, "WusonOBJ.obj"))  # one ObjFile written by every thread
    normals = wuson.vertices / np.linalg.norm(wuson.vertices, axis=1, keepdims=True).clip(1e-9)
    big = np.random.default_rng(8).normal(size=(60_000, 3))
    big_faces = np.random.default_rng(9).integers(0, len(big), (120_000, 3)).astype(np.int32)
    generated = [triangle_obj(big, big_faces)]  # its layout is made by its first write (the threads race to it)
    count = iter(range(10**9))
    lock = threading.Lock()

    def written(obj, *args, **kwargs):
        with lock:
            path = tmp_path / f"out_{next(count)}.obj"
        write_obj(path, obj, *args, **kwargs)
        return path.read_bytes()

    def spider():
        obj = read_obj(os.path.join(DATA, "spider.obj"))
        return [obj.vertices, obj.texcoords, obj.normals, obj.face_offsets, obj.corners]

    calls = {
        "read": spider,
        "copy the v lines": lambda: written(wuson, None),
        "new v and vn": lambda: written(wuson, 2.0 * wuson.vertices, normals, header="augmented"),
        "float32 v": lambda: written(wuson, (3.0 * wuson.vertices).astype(np.float32)),
        "a generated file": lambda: written(triangle_obj(big, big_faces), None),
        "one generated file": lambda: written(generated[0], 0.5 * big),
    }
    want = _serially(calls)
    generated[0] = triangle_obj(big, big_faces)
    _in_threads(_each_in_turn(calls, want, rounds=2))


def _meeting_in(monkeypatch, module, n: int) -> list:
    """Make the kernel factories of ``module`` wait at their first step until ``n`` threads are in one.

    A factory that lets one thread build at a time waits a second there, alone,
    and goes on. Returns the list of builds (one entry per factory run).
    """
    real = module.specialized_module
    meeting = threading.Barrier(n)
    builds = []

    def specialized_module(*args, **kwargs):
        builds.append(args)
        try:
            meeting.wait(timeout=1.0)
        except threading.BrokenBarrierError:
            pass
        return real(*args, **kwargs)

    monkeypatch.setattr(module, "specialized_module", specialized_module)
    return builds


def test_a_kernel_variant_asked_for_by_several_threads_at_once_is_built_once(monkeypatch):
    # Variants no other test asks for (no compile: nothing is launched). The kernels each thread gets
    # must be the ones later calls get, built once.
    # (the modules: the package binds sample and curl to the functions)
    sample, kernels, curl = (importlib.import_module(f"perlin_warp.{name}")
                             for name in ("sample", "_displace_kernels", "curl"))
    kind = FieldKind(int(TURBULENCE), int(SIMPLEX), True)
    factories = [
        (sample, lambda: sample.sample_kernels(kind, 0)),
        (kernels, lambda: kernels.displace_kernels(FieldKind(int(RIDGED), int(SIMPLEX), True), 0, False, True, False)),
        (curl, lambda: curl.curl_kernels(kind, False)),
    ]
    for module, make in factories:
        builds = _meeting_in(monkeypatch, module, THREADS)
        got = _in_threads(lambda k: make())
        if not builds:
            pytest.skip(f"{module.__name__}: this variant was built before this test (by another test?)")
        assert len(builds) == 1, f"{module.__name__}: built {len(builds)} times for {THREADS} threads"
        assert all(g is got[0] for g in got) and make() is got[0]


COLD_START = """
import json, sys, threading, time, traceback, warnings

import numpy as np
import warp._src.context as context  # Warp imported, not initialised

constructed = []
real_init = context.Runtime.__init__


def slow_init(self, *args, **kwargs):
    constructed.append(threading.current_thread().name)
    real_init(self, *args, **kwargs)
    time.sleep(0.2)  # a slower start (a busy machine): the other threads arrive meanwhile


context.Runtime.__init__ = slow_init

import perlin_warp as pw
from perlin_warp.obj import read_obj, triangle_obj, write_obj

v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
points = np.linspace(-1.0, 1.0, 300).reshape(-1, 3)
each = [  # (no two threads build the same kernel variant here: that is the other test's race)
    lambda k: pw.vertex_normals(v, f, device="cpu"),
    lambda k: pw.prepare((v, f), device="cpu"),
    lambda k: read_obj(sys.argv[1]),
    lambda k: write_obj(f"{sys.argv[2]}/{k}.obj", triangle_obj(v, f), None),
]
calls = [lambda: pw.sample(points, pw.Noise(), device="cpu")] + [lambda c=c, k=k: c(k) for k in range(2) for c in each]
start = threading.Barrier(len(calls))
errors = []


def work(call):
    start.wait()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            call()
    except Exception:
        errors.append(traceback.format_exc(limit=-4))


threads = [threading.Thread(target=work, args=(c,), daemon=True) for c in calls]
for t in threads:
    t.start()
for t in threads:
    t.join(100)
print(json.dumps({"runtimes": len(constructed), "errors": errors, "alive": sum(t.is_alive() for t in threads)}))
"""


def test_the_first_calls_of_a_process_made_from_threads_start_warp_once(tmp_path):
    context = importlib.import_module("warp._src.context")
    if not hasattr(context, "Runtime"):  # (the child counts constructions of this Warp internal)
        pytest.skip("this Warp has no warp._src.context.Runtime to count")
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    environment = dict(os.environ, PYTHONPATH=os.pathsep.join([root, os.environ.get("PYTHONPATH", "")]))
    done = subprocess.run([sys.executable, "-c", COLD_START, os.path.join(DATA, "spider.obj"), str(tmp_path)],
                          capture_output=True, text=True, env=environment, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report["alive"] == 0, "a thread still ran after 100 s (a deadlock?)"
    assert report["errors"] == [], report["errors"][0]
    assert report["runtimes"] == 1, f"Warp's Runtime was constructed {report['runtimes']} times"
