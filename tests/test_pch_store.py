"""Warp's CPU precompiled header kept between processes (perlin_warp._pch_store)."""

import os
import subprocess
import sys
import textwrap

import pytest

from perlin_warp import _pch_store

_COMPILE_ONE_KERNEL = textwrap.dedent(
    """
    import sys
    import warp as wp
    wp.config.log_level = wp.LOG_DEBUG  # (Warp's CPU compiler says whether it made or found a PCH)
    from perlin_warp import _launch, _pch_store

    @wp.kernel(module="perlin_warp_test_pch_" + sys.argv[1])
    def scale(values: wp.array(dtype=float), factor: float):
        i = wp.tid()
        values[i] = values[i] * factor

    values = wp.ones(4, dtype=float, device="cpu")
    _launch.launch(scale, 4, [values, float(sys.argv[2])], [], wp.get_device("cpu"))
    assert values.numpy().tolist() == [float(sys.argv[2])] * 4
    print("STORE", _pch_store.store_folder())
    """
)


def _compile_in_new_process(folder, name, factor, **env):
    """Output and store folder of a new process that builds a one-kernel module on a kernel cache in ``folder``."""
    script = folder / "compile_one_kernel.py"  # (Warp reads a kernel's source from its file)
    script.write_text(_COMPILE_ONE_KERNEL)
    env = dict(os.environ, WARP_CACHE_PATH=str(folder / "cache"), PERLIN_WARP_KEEP_PCH="1", **env)
    done = subprocess.run([sys.executable, str(script), name, str(factor)], capture_output=True, text=True,
                          timeout=600, env=env)
    assert done.returncode == 0, done.stderr[-3000:]
    store = next(line[len("STORE "):] for line in done.stdout.splitlines() if line.startswith("STORE "))
    return done.stdout + done.stderr, store


def test_a_later_process_compiles_with_the_pch_an_earlier_one_built(tmp_path):
    output, store = _compile_in_new_process(tmp_path, "first", 2.0)
    assert "Generating precompiled header" in output  # a fresh cache: Warp builds one
    kept = [name for name in os.listdir(store) if name.endswith(".pch")]
    assert kept, "the PCH was not kept"
    assert os.path.basename(store).startswith("wp_")  # (so that wp.clear_kernel_cache() takes it too)
    output, _ = _compile_in_new_process(tmp_path, "second", 3.0)  # another module: a compile
    assert "Using existing precompiled header" in output
    assert "Generating precompiled header" not in output
    assert not [name for name in os.listdir(store) if name.endswith(".part")]


@pytest.fixture
def folders(tmp_path, monkeypatch):
    """A store and a thread PCH folder of their own, with Warp's CPU device."""
    store, thread = tmp_path / "store", tmp_path / "thread"
    store.mkdir()
    thread.mkdir()
    monkeypatch.setattr(_pch_store, "store_folder", lambda: str(store))
    monkeypatch.setattr(_pch_store, "_thread_folder", lambda: str(thread))
    monkeypatch.setattr(_pch_store._thread, "seeded", set(), raising=False)
    monkeypatch.delenv("PERLIN_WARP_KEEP_PCH", raising=False)
    return store, thread


def test_a_kept_pch_that_warp_refused_is_dropped_and_the_next_one_kept(folders):
    store, thread = folders
    (store / "builtin_a.pch").write_bytes(b"stale")
    _pch_store.before_compile("cpu")
    assert (thread / "builtin_a.pch").read_bytes() == b"stale"  # copied in before the compile
    (thread / "builtin_a.pch").unlink()  # what Warp does with a PCH its compiler refuses
    _pch_store.after_compile("cpu")
    assert not (store / "builtin_a.pch").exists()  # dropped from the store too
    (thread / "builtin_a.pch").write_bytes(b"fresh")  # the one Warp builds at the thread's next compile
    _pch_store.after_compile("cpu")
    assert (store / "builtin_a.pch").read_bytes() == b"fresh"
    assert sorted(os.listdir(store)) == ["builtin_a.pch"]  # no partial copies left


def test_nothing_is_copied_or_kept_when_turned_off(folders, monkeypatch):
    store, thread = folders
    (store / "builtin_a.pch").write_bytes(b"kept")
    monkeypatch.setenv("PERLIN_WARP_KEEP_PCH", "0")
    _pch_store.before_compile("cpu")
    (thread / "builtin_b.pch").write_bytes(b"new")
    _pch_store.after_compile("cpu")
    assert sorted(os.listdir(thread)) == ["builtin_b.pch"]
    assert sorted(os.listdir(store)) == ["builtin_a.pch"]


def test_the_store_is_named_by_the_headers_a_pch_was_built_from(tmp_path):
    # Two installs of one Warp version share the kernel cache, not their headers (clang refuses a PCH of
    # other headers, after printing its errors): each gets a store of its own, and so does a reinstall.
    import shutil
    import time

    first = tmp_path / "a" / "native"
    first.mkdir(parents=True)
    (first / "builtin.h").write_text("// header\n")
    (first / "notes.txt").write_text("not a header")
    second = tmp_path / "b" / "native"
    shutil.copytree(first, second)
    times = os.stat(first / "builtin.h")
    os.utime(second / "builtin.h", ns=(times.st_atime_ns, times.st_mtime_ns))  # the same size and time
    digest = _pch_store._headers_digest(str(first))
    assert digest == _pch_store._headers_digest(str(first))
    assert _pch_store._headers_digest(str(second)) != digest  # same files, another place
    time.sleep(0.01)
    (first / "builtin.h").touch()  # what a reinstall does
    touched = _pch_store._headers_digest(str(first))
    assert touched != digest
    (first / "notes.txt").write_text("still not a header")  # other files do not count
    assert _pch_store._headers_digest(str(first)) == touched
