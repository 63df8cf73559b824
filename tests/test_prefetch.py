"""Compiling ahead on a first run: _launch.prefetch and displace.kernel_modules."""

import numpy as np
import pytest
import warp as wp
from meshes_for_tests import icosphere

import perlin_warp as pw
from perlin_warp import _launch, prepare_cache
from perlin_warp.displace import kernel_modules


def _module_kernels(tag: str):
    """Two tiny kernels in a module of their own (its name says which test made it)."""
    module = f"perlin_warp_test_prefetch_{tag}"

    @wp.kernel(module=module)
    def scale(values: wp.array(dtype=float), factor: float, out: wp.array(dtype=float)):
        i = wp.tid()
        out[i] = values[i] * factor

    return scale


@pytest.fixture
def cold_cache(tmp_path, monkeypatch):
    """An empty Warp kernel cache for this test (what a first run on a fresh machine sees)."""
    monkeypatch.setattr(wp.config, "kernel_cache_dir", str(tmp_path))
    return tmp_path


def _run(kernel):
    values = wp.array(np.arange(5, dtype=np.float32), dtype=float, device="cpu")
    out = wp.zeros(5, dtype=float, device="cpu")
    _launch.launch(kernel, 5, [values, 3.0], [out], "cpu")
    return out.numpy()


@pytest.fixture
def compiles(monkeypatch):
    """``{module name: [thread name, ...]}`` of every module build (not cache hit) during the test."""
    import threading

    from warp._src.context import Module

    seen = {}
    original = Module._compile

    def recorded(self, *args, **kwargs):
        try:
            built = original(self, *args, **kwargs)
        except Exception:
            seen.setdefault(self.name, []).append(threading.current_thread().name)
            raise
        if built:
            seen.setdefault(self.name, []).append(threading.current_thread().name)
        return built

    monkeypatch.setattr(Module, "_compile", recorded)
    return seen


def test_prefetch_compiles_cold_modules_once_and_launches_wait_for_them(cold_cache, compiles):
    a, b = _module_kernels("a"), _module_kernels("b")
    assert _launch.prefetch([a.module, b.module, a.module], "cpu") == 2  # duplicates count once
    assert _launch.prefetch([a.module, b.module], "cpu") == 0  # already on their way
    _launch._loading_ahead[(a.module.name, "cpu")].result(timeout=120)  # (else the launch may find it queued)
    np.testing.assert_array_equal(_run(a), np.arange(5) * 3.0)
    np.testing.assert_array_equal(_run(b), np.arange(5) * 3.0)
    assert compiles[a.module.name][0].startswith("perlin_warp_compile")  # built ahead, the launch took it
    assert len(compiles[a.module.name]) == 1 and len(compiles[b.module.name]) == 1  # each built once
    assert not any(name.startswith("perlin_warp_test_prefetch") for name, _ in _launch._loading_ahead)
    assert _launch.prefetch([a.module, b.module], "cpu") == 0  # loaded


def test_a_launch_builds_a_module_still_queued_itself(cold_cache, compiles, monkeypatch):
    import queue

    monkeypatch.setattr(_launch, "_compile_queue", queue.SimpleQueue())  # no compile thread takes anything
    c, d = _module_kernels("c"), _module_kernels("d")
    assert _launch.prefetch([c.module, d.module], "cpu") == 2
    queued_c = _launch._loading_ahead[(c.module.name, "cpu")]
    np.testing.assert_array_equal(_run(c), np.arange(5) * 3.0)
    assert queued_c.cancelled() and compiles[c.module.name] == ["MainThread"]
    queued_d = _launch._loading_ahead[(d.module.name, "cpu")]
    _launch.cancel_prefetch()  # a command ending early drops what is still queued
    assert queued_d.cancelled() and (d.module.name, "cpu") not in _launch._loading_ahead
    assert d.module.name not in compiles


def test_prefetch_skips_modules_in_the_cache_and_says_nothing(cold_cache, compiles, monkeypatch):
    said = []
    monkeypatch.setattr(_launch, "first_compile_hook", said.append)
    monkeypatch.setattr(_launch, "_announced", set())
    e = _module_kernels("e")
    wp.load_module(e.module, device="cpu")  # compiled into the cache, as by an earlier run
    assert _launch.prefetch([e.module], "cpu") == 0
    assert said == [] and compiles[e.module.name] == ["MainThread"]  # the one build, by load_module above
    f = _module_kernels("f")
    assert _launch.prefetch([f.module], "cpu") == 1
    assert said == []  # only queued: a command that fails on its input now never waited for it
    _launch._loading_ahead[(f.module.name, "cpu")].result(timeout=120)
    _run(f)
    assert said == []  # built ahead, before it was needed: nothing was waited for


def test_a_launch_that_waits_for_a_compile_says_it_once(cold_cache, compiles, monkeypatch):
    import queue

    said = []
    monkeypatch.setattr(_launch, "first_compile_hook", said.append)
    monkeypatch.setattr(_launch, "_announced", set())
    monkeypatch.setattr(_launch, "_compile_queue", queue.SimpleQueue())  # no compile thread takes anything
    g, h = _module_kernels("g"), _module_kernels("h")
    assert _launch.prefetch([g.module, h.module], "cpu") == 2 and said == []
    _run(g)  # still queued: the launch builds it itself, and says so
    _run(h)
    assert [str(d) for d in said] == ["cpu"]  # one line, once per device


def test_a_module_loading_on_one_thread_holds_up_only_launches_of_that_module(cold_cache, compiles, monkeypatch):
    import threading

    slow, other = _module_kernels("slow"), _module_kernels("other")
    release, loading, slow_loaded = threading.Event(), threading.Event(), threading.Event()
    real_load = wp.load_module

    def load_module(module, *args, **kwargs):
        if module is not slow.module:
            return real_load(module, *args, **kwargs)
        loading.set()
        release.wait(timeout=20)  # (a long compile, until the other module is done)
        loaded = real_load(module, *args, **kwargs)
        slow_loaded.set()
        return loaded

    monkeypatch.setattr(wp, "load_module", load_module)
    results = {}
    threads = [threading.Thread(target=lambda k=k: results.setdefault(k, _run(slow))) for k in range(2)]
    threads[0].start()
    assert loading.wait(timeout=60)
    threads[1].start()  # the same module: waits for the first thread's load, never builds it again
    assert _launch.prefetch([slow.module], "cpu") == 0  # (being loaded: not queued for a second build)
    np.testing.assert_array_equal(_run(other), np.arange(5) * 3.0)  # meanwhile, another module loads
    slow_still_loading = not slow_loaded.is_set()
    release.set()
    for t in threads:
        t.join(timeout=120)
    assert slow_still_loading, "the other module's launch waited for the slow module's load"
    assert all(not t.is_alive() for t in threads)
    for k in range(2):
        np.testing.assert_array_equal(results[k], np.arange(5) * 3.0)
    _launch.cancel_prefetch(wait_running=True)
    assert len(compiles[slow.module.name]) == 1 and len(compiles[other.module.name]) == 1
    assert not _launch._loading_here  # (every count given back)


def test_a_build_error_in_a_module_loaded_ahead_is_raised_where_it_is_launched(cold_cache, compiles):
    @wp.kernel(module="perlin_warp_test_prefetch_broken")
    def broken(values: wp.array(dtype=float), factor: float, out: wp.array(dtype=float)):
        i = wp.tid()
        out[i] = values[i] * wp.vec3(factor)  # a vec3 into a float: fails to build

    assert _launch.prefetch([broken.module], "cpu") == 1
    _launch._loading_ahead[(broken.module.name, "cpu")].exception(timeout=120)  # failed on the compile thread
    with pytest.raises(Exception, match="float|vec3|type"):
        _run(broken)
    assert compiles[broken.module.name][0].startswith("perlin_warp_compile")


def test_overlapping_quiet_scopes_restore_warps_log_level_once_all_have_ended(monkeypatch):
    if getattr(wp.config, "log_level", None) is None:
        pytest.skip("this Warp has no log levels")
    monkeypatch.setattr(wp.config, "log_level", wp.LOG_INFO)
    first, second = _launch.quiet_warp(), _launch.quiet_warp()
    first.__enter__()
    second.__enter__()
    assert wp.config.log_level == wp.LOG_WARNING
    first.__exit__(None, None, None)  # another thread's load (second) is still running: stay quiet
    assert wp.config.log_level == wp.LOG_WARNING
    second.__exit__(None, None, None)
    assert wp.config.log_level == wp.LOG_INFO


OPTION_SETS = [
    {},
    {"normals": "geometric"},
    {"direction": "curl"},
    {"direction": "vector"},
    {"direction": "z"},
    {"weld": False},
    {"subdivide": 1},
    {"crease_angle": 30.0},
    {"mask": "ramp"},
    {"noise": pw.Noise(frequency=1.0, octaves=3, seed=5, fractal="ridged")},
    {"noise": pw.Noise(frequency=1.0, octaves=3, basis="simplex", warp=0.5)},
]


@pytest.mark.parametrize("options", OPTION_SETS, ids=lambda o: ",".join(f"{k}={v}" for k, v in o.items()) or "defaults")
def test_kernel_modules_lists_what_a_displace_call_loads(options):
    vertices, faces = icosphere(3)  # fine enough for every octave and the warp (none faded out)
    options = dict(options)
    noise = options.pop("noise", pw.Noise(frequency=1.0, octaves=3))
    if options.get("mask") == "ramp":
        options["mask"] = (vertices[:, 0] + 1.0) / 2.0
    predicted = {m.name for m in kernel_modules(
        noise, direction=options.get("direction", "normal"), normals=options.get("normals", "analytic"),
        weld=options.get("weld", True), subdivide=bool(options.get("subdivide")), masked="mask" in options,
        crease_angle=options.get("crease_angle"), device="cpu")}
    _launch._loaded.clear()  # forget what earlier tests loaded (loading again is cheap: all are compiled)
    prepare_cache.clear()  # a first call on this mesh: it prepares it
    pw.displace((vertices, faces), noise, amplitude=0.05, device="cpu", **options)
    loaded = {name for name, device in _launch._loaded if device == "cpu"}
    assert predicted <= loaded, f"listed but not loaded: {predicted - loaded}"
    if not options or list(options) in (["normals"], ["weld"]):
        assert predicted == loaded  # the common calls: complete, so a first run compiles all of it in parallel


@pytest.mark.skipif(not wp.get_cuda_device_count(), reason="no CUDA device here")
def test_kernel_modules_lists_what_a_displace_call_loads_on_cuda():
    vertices, faces = icosphere(2)
    noise = pw.Noise(frequency=2.0, octaves=3)
    predicted = {m.name for m in kernel_modules(noise, device="cuda:0")}
    _launch._loaded.clear()
    pw.displace((vertices, faces), noise, amplitude=0.05, device="cuda:0")
    loaded = {name for name, device in _launch._loaded if device == "cuda:0"}
    assert predicted <= loaded, f"listed but not loaded: {predicted - loaded}"


def test_a_first_run_compiling_ahead_writes_what_a_warm_run_writes(tmp_path):
    """The CLI on an empty kernel cache (its modules compiled in parallel) against the warm cache of this suite."""
    import os
    import subprocess
    import sys

    from perlin_warp.cli import main

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    source = os.path.join(root, "data", "WusonOBJ.obj")
    cold, warm = tmp_path / "cold.obj", tmp_path / "warm.obj"
    environment = dict(os.environ, WARP_CACHE_PATH=str(tmp_path / "cache"))
    done = subprocess.run([sys.executable, "-m", "perlin_warp", "displace", source, str(cold), "--device", "cpu"],
                          capture_output=True, text=True, env=environment, timeout=600)
    assert done.returncode == 0, done.stderr
    assert done.stderr.count("compiling kernels for cpu on first use") == 1
    assert main(["displace", source, str(warm), "--device", "cpu", "-q"]) == 0
    assert cold.read_bytes() == warm.read_bytes()


@pytest.mark.parametrize("out_suffix", [".obj", ".ply"])
def test_the_cli_queues_the_noise_then_the_writer_then_the_rest_and_the_reader_last(tmp_path, monkeypatch, out_suffix):
    # The order the background threads build in (one of them on 2 cores): the noise kernels first (the
    # largest), the writing kernels next (needed last but long), the small ones the command takes back
    # (the fold check's among them, needed after the displacement).
    import os

    from perlin_warp import _obj_kernels, _obj_write_kernels, folds
    from perlin_warp.cli import main

    queued = []
    monkeypatch.setattr(_launch, "prefetch", lambda modules, device: queued.extend(m.name for m in modules) or 0)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    source = os.path.join(root, "data", "WusonOBJ.obj")
    assert main(["displace", source, str(tmp_path / f"out{out_suffix}"), "--device", "cpu", "-q"]) == 0
    listed = [m.name for m in kernel_modules(device="cpu")]
    writer = [_obj_write_kernels.measure_units.module.name] if out_suffix == ".obj" else []
    assert queued == (listed[:1] + writer + listed[1:] + [folds.fold_kernel_module().name]
                      + [_obj_kernels.count_pieces.module.name])
