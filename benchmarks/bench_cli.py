"""The whole ``perlin-warp displace`` command vs bare OBJ read + write, with peak memory.

    python benchmarks/bench_cli.py [--subdivisions 8] [--repeat 3]

Writes a ~655k-vertex icosphere OBJ (with ``vt`` and ``vn``) to a temporary
folder, then runs each variant as its own process (so peak RSS is that
variant's alone, and interpreter start-up and imports are counted for all):

* VTK: ``vtkOBJReader`` + ``vtkOBJWriter`` (bare read + write, no work);
* ``perlin-warp displace IN OUT`` (defaults: 4 octaves, analytic normals, CPU),
  and with ``--octaves 1 --normals geometric``.

Each row: median wall time of --repeat runs, ratio to the VTK row, peak RSS.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")

VTK = """
import sys, vtk
r = vtk.vtkOBJReader(); r.SetFileName(sys.argv[1]); r.Update()
w = vtk.vtkOBJWriter(); w.SetFileName(sys.argv[2]); w.SetInputData(r.GetOutput()); w.Write()
"""


def make_obj(path: str, subdivisions: int) -> int:
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    v = np.asarray(sphere.vertices)
    uv = np.stack([np.arctan2(v[:, 1], v[:, 0]) / (2 * np.pi) + 0.5, np.arccos(np.clip(v[:, 2], -1, 1)) / np.pi], 1)
    with open(path, "w") as f:
        f.write("".join(f"v {a:.9g} {b:.9g} {c:.9g}\n" for a, b, c in v))
        f.write("".join(f"vt {a:.9g} {b:.9g}\n" for a, b in uv))
        f.write("".join(f"vn {a:.9g} {b:.9g} {c:.9g}\n" for a, b, c in v))
        faces = np.asarray(sphere.faces) + 1
        f.write("".join(f"f {a}/{a}/{a} {b}/{b}/{b} {c}/{c}/{c}\n" for a, b, c in faces))
    return len(v)


def run(argv, repeat):
    times, peaks = [], []
    for _ in range(repeat):
        start = time.perf_counter()
        done = subprocess.run(
            argv,
            capture_output=True,
            text=True,
            env=dict(os.environ, PYTHONPATH=ROOT),
        )
        times.append(time.perf_counter() - start)
        if done.returncode != 0:
            raise RuntimeError(f"{argv} failed: {done.stderr}")
        peaks.append(_peak_kib(argv))
    return statistics.median(times), max(peaks)


def _peak_kib(argv) -> int:
    """Peak RSS (KiB) of one more run of ``argv``, read with GNU time's format or resource."""
    code = (
        "import resource, subprocess, sys; subprocess.run(sys.argv[1:], check=True, capture_output=True); "
        "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)"
    )
    out = subprocess.run([sys.executable, "-c", code] + argv, capture_output=True, text=True, env=dict(os.environ, PYTHONPATH=ROOT))
    return int(out.stdout.strip() or 0)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--subdivisions", type=int, default=8)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        src = os.path.join(tmp, "sphere.obj")
        n = make_obj(src, args.subdivisions)
        out = os.path.join(tmp, "out.obj")
        py = sys.executable
        rows = [
            ("VTK vtkOBJReader + vtkOBJWriter (bare read + write)", [py, "-c", VTK, src, out]),
            ("perlin-warp displace IN OUT (4 octaves, analytic normals)", [py, "-m", "perlin_warp", "displace", src, out, "--device", "cpu", "-q"]),
            ("perlin-warp displace --octaves 1 --normals geometric", [py, "-m", "perlin_warp", "displace", src, out, "--device", "cpu", "-q", "--octaves", "1", "--normals", "geometric"]),
        ]
        results = [(label, *run(cmd, args.repeat)) for label, cmd in rows]
        size_mb = os.path.getsize(src) / 1e6
    print(f"# perlin-warp CLI benchmark, {time.strftime('%Y-%m-%d')}: icosphere OBJ, {n:,} vertices, {size_mb:.0f} MB, "
          f"median of {args.repeat} whole processes\n")
    print(f"| {'command':<58} | {'s':>6} | {'x VTK':>6} | {'peak RSS MiB':>12} |")
    print(f"|{'-' * 60}|{'-' * 7}:|{'-' * 7}:|{'-' * 13}:|")
    base = results[0][1]
    for label, seconds, peak in results:
        print(f"| {label:<58} | {seconds:>6.2f} | {seconds / base:>6.2f} | {peak / 1024:>12.0f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
