"""The whole ``perlin-warp displace`` process against a Python script that reads and writes the same OBJ with VTK.

    python benchmarks/bench_cli.py [--subdivisions 8] [--repeat 3] [--layouts vvtvn,vf,quads] [--keep DIR] [--out-folder DIR]

Meshes: ``trimesh.creation.icosphere(subdivisions)`` (8: 655,362 vertices) as
OBJ in two layouts: ``vvtvn``, what bench_obj_io.py writes (``%.8f`` v, vt,
vn; ``f v/vt/vn``; 148 MB), and ``vf`` (``%.9g`` v and ``f v v v`` only;
about 69 MB, the file issue 14 first measured); and ``quads`` (a torus of quads
with about as many vertices, ``v`` and ``f v v v v``). Every command runs as its own
process, so start-up and imports count for all and each peak RSS (the
process's, read by ``os.wait4``) is that command's alone:

* VTK: ``vtkOBJReader`` + ``vtkOBJWriter`` (bare read + write, no work);
* ``perlin-warp displace IN OUT`` (defaults: 4 octaves, analytic normals, CPU);
* with ``--octaves 1 --normals geometric``; with ``--bump`` (normals only).

Each row: median wall time of --repeat runs, its ratio to the VTK row of the
same layout, and the largest peak RSS with its ratio. The commands of one
repeat run back to back, so a busy machine slows them alike, in an order
rotated from repeat to repeat (use a multiple of 4 for --repeat).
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
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

VTK = """
import sys, vtk
r = vtk.vtkOBJReader(); r.SetFileName(sys.argv[1]); r.Update()
w = vtk.vtkOBJWriter(); w.SetFileName(sys.argv[2]); w.SetInputData(r.GetOutput()); w.Write()
"""


def make_vf(path: str, subdivisions: int) -> None:
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    v, f = np.asarray(sphere.vertices), np.asarray(sphere.faces) + 1
    with open(path, "w") as out:
        for fmt, rows in (("v %.9g %.9g %.9g\n", v), ("f %d %d %d\n", f)):
            for lo in range(0, len(rows), 65536):
                part = rows[lo:lo + 65536]
                out.write((fmt * len(part)) % tuple(part.ravel().tolist()))


def make_quads(path: str, subdivisions: int) -> None:
    """A torus of quads with about the icosphere's vertex count (``v %.9g``, ``f v v v v``)."""
    n = int(round(np.sqrt(10 * 4**subdivisions + 2)))
    u, w = np.meshgrid(np.linspace(0, 2 * np.pi, n, endpoint=False), np.linspace(0, 2 * np.pi, n, endpoint=False),
                       indexing="ij")
    v = np.stack([(3 + np.cos(w)) * np.cos(u), (3 + np.cos(w)) * np.sin(u), np.sin(w)], -1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    f = np.stack([i * n + j, ((i + 1) % n) * n + j, ((i + 1) % n) * n + (j + 1) % n, i * n + (j + 1) % n],
                 -1).reshape(-1, 4) + 1
    with open(path, "w") as out:
        for fmt, rows in (("v %.9g %.9g %.9g\n", v), ("f %d %d %d %d\n", f)):
            for lo in range(0, len(rows), 65536):
                part = rows[lo:lo + 65536]
                out.write((fmt * len(part)) % tuple(part.ravel().tolist()))


# As an installed command runs: Python keeps compiled bytecode (pip writes it at install). A
# PYTHONDONTWRITEBYTECODE=1 from the caller's shell would recompile this checkout's ~45 modules on
# every run (60 ms measured) while VTK's site-packages bytecode is cached.
ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"} | {"PYTHONPATH": ROOT}


def run(argv) -> tuple[float, float]:
    """(wall seconds, peak RSS MiB) of one process."""
    start = time.perf_counter()
    process = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=ENV)
    _, status, usage = os.wait4(process.pid, 0)
    seconds = time.perf_counter() - start
    stderr = process.stderr.read().decode(errors="replace")
    process.stderr.close()
    if status != 0:
        raise RuntimeError(f"{argv} failed: {stderr}")
    return seconds, usage.ru_maxrss / 1024


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--subdivisions", type=int, default=8)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--layouts", default="vvtvn,vf", help="comma-separated: vvtvn, vf, quads")
    parser.add_argument("--keep", help="folder for the meshes (default: a temporary one)")
    parser.add_argument("--out-folder", help="where every command writes its output (default: the meshes' folder); "
                        "/dev/shm keeps the disk's dirty-page throttling out of the times")
    args = parser.parse_args(argv)
    from bench_obj_io import make_mesh_file

    folder = args.keep or tempfile.mkdtemp(prefix="bench_cli_")
    os.makedirs(folder, exist_ok=True)
    py = sys.executable
    print(f"# perlin-warp CLI benchmark, {time.strftime('%Y-%m-%d %H:%M')}: icosphere({args.subdivisions}) OBJ, "
          f"{os.cpu_count()} cores (load average {os.getloadavg()[0]:.1f}), median of {args.repeat} whole processes\n")
    print(f"| {'layout':6} | {'command':<52} | {'s':>6} | {'x VTK':>6} | {'peak RSS MiB':>12} | {'x VTK':>6} |")
    print(f"|{'-' * 8}|{'-' * 54}|{'-' * 7}:|{'-' * 7}:|{'-' * 13}:|{'-' * 7}:|")
    for layout in args.layouts.split(","):
        src = os.path.join(folder, f"sphere{args.subdivisions}_{layout}.obj")
        if not os.path.exists(src):
            {"vvtvn": make_mesh_file, "vf": make_vf, "quads": make_quads}[layout](src, args.subdivisions)
        out = os.path.join(args.out_folder or folder, "out.obj")
        ours = [py, "-m", "perlin_warp", "displace", src, out, "--device", "cpu", "-q", "--force"]
        rows = [
            ("VTK vtkOBJReader + vtkOBJWriter (bare read + write)", [py, "-c", VTK, src, out]),
            ("perlin-warp displace IN OUT (4 octaves, analytic)", ours),
            ("perlin-warp displace --octaves 1 --normals geometric", ours + ["--octaves", "1", "--normals", "geometric"]),
            ("perlin-warp displace --bump", ours + ["--bump"]),
        ]
        for _, cmd in rows:  # untimed: Warp's kernel cache and the bytecode are warm for every timed run
            run(cmd)
        samples = {label: [] for label, _ in rows}
        for r in range(args.repeat):
            # Rotated each repeat: the command run right after another's exit meets the memory and file
            # cache state that one left (measured here: up to 0.2 s for the same command), so no command
            # may always have the same place.
            for label, cmd in rows[r % len(rows):] + rows[:r % len(rows)]:
                samples[label].append(run(cmd))
        base_s = statistics.median(s for s, _ in samples[rows[0][0]])
        base_m = max(m for _, m in samples[rows[0][0]])
        size = os.path.getsize(src) / 1e6
        for label, _ in rows:
            seconds = statistics.median(s for s, _ in samples[label])
            peak = max(m for _, m in samples[label])
            name = f"{layout} {size:.0f} MB"
            print(f"| {name:6} | {label:<52} | {seconds:>6.2f} | {seconds / base_s:>6.2f} | {peak:>12.0f} | "
                  f"{peak / base_m:>6.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
