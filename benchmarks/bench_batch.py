"""``perlin-warp batch`` on a dataset of ~80 meshes (2k-100k vertices) against the I/O floor, in one run.

    python benchmarks/bench_batch.py [--files 80] [--workers 1,2] [--repeat 1] [--device cpu] [--keep DIR]
                                     [--variants K]

The dataset (made in a temporary folder, or in --keep DIR): tori of exact
vertex counts spread log-uniformly over 2k-100k and a few icospheres, half
OBJ (most with ``vt``) and half binary PLY. Rows, each a whole command in a
fresh process (interpreter start, imports and, for the batch, cluster
start-up and kernel warm-up counted), median of --repeat:

* VTK loop: one process reading and writing every file with VTK's readers and
  writers (vtkOBJReader / vtkPLYReader, vtkOBJWriter / vtkPLYWriter): the I/O floor
  (with ``--variants K``: each file read once and written K times);
* displace_file loop: one process running perlin-warp's per-file job on every
  file, no Dask (the batch's work without its engine); with ``--variants K``
  > 1, K jobs per file, each reading the file afresh, and again keeping the
  file and its preparation between a file's variants (``keep_input``, what a
  batch worker does);
* ``perlin-warp batch --workers N`` for each N of --workers;
* ``perlin-warp batch`` over one tiny file: the fixed cost of a batch (cluster
  start, Warp start-up, warm-up, shutdown), with the fewest and the most workers.

Each row also gives the CPU time of the command's whole process tree, which
the load of a shared machine disturbs less than the wall time.

Targets on the 2-core dev box: 2 workers at most 0.65x the time of 1 worker,
and at most 1.5x the VTK loop. On a many-core machine pass e.g.
``--workers 1,2,4,8,16``.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")

VTK_LOOP = """
import os, sys, vtk
src, dst, variants = sys.argv[1], sys.argv[2], int(sys.argv[3])
for name in sorted(os.listdir(src)):
    stem, ext = os.path.splitext(name)
    reader = vtk.vtkOBJReader() if ext == ".obj" else vtk.vtkPLYReader()
    reader.SetFileName(os.path.join(src, name)); reader.Update()
    for v in range(variants):  # one read, one write per output
        writer = vtk.vtkOBJWriter() if ext == ".obj" else vtk.vtkPLYWriter()
        if ext == ".ply": writer.SetFileTypeToBinary()
        writer.SetFileName(os.path.join(dst, f"{stem}_v{v}{ext}")); writer.SetInputData(reader.GetOutput()); writer.Write()
"""

DISPLACE_LOOP = """
import os, sys
from perlin_warp.cli import _quiet_warp
from perlin_warp.cli.displace_cmd import displace_file
from perlin_warp.cli.options import DEFAULTS, Settings
_quiet_warp()
src, dst, device, variants, keep = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]), sys.argv[5] == "keep"
for i, name in enumerate(sorted(os.listdir(src))):
    stem, ext = os.path.splitext(name)
    for v in range(variants):
        displace_file(os.path.join(src, name), os.path.join(dst, f"{stem}_v{v}{ext}"),
                      Settings(dict(DEFAULTS, seed=i * variants + v, device=device)), keep_input=keep)
"""


def torus(vertices: int, rng):
    """A torus with about ``vertices`` vertices (minor sections 16..128), with (u, v) texture coordinates."""
    minor = int(np.clip(round(np.sqrt(vertices / 4)), 16, 128))
    major = max(8, vertices // minor)
    u, v = np.meshgrid(np.arange(major) / major, np.arange(minor) / minor, indexing="ij")
    r_major, r_minor = 1.0 + rng.random(), 0.2 + 0.3 * rng.random()
    a, b = 2 * np.pi * u.ravel(), 2 * np.pi * v.ravel()
    points = np.stack([(r_major + r_minor * np.cos(b)) * np.cos(a), (r_major + r_minor * np.cos(b)) * np.sin(a),
                       r_minor * np.sin(b)], 1)
    idx = np.arange(major * minor).reshape(major, minor)
    i00, i10 = idx, np.roll(idx, -1, 0)
    i01, i11 = np.roll(idx, -1, 1), np.roll(np.roll(idx, -1, 0), -1, 1)
    faces = np.concatenate([np.stack([i00, i10, i11], -1).reshape(-1, 3), np.stack([i00, i11, i01], -1).reshape(-1, 3)])
    return points, faces, np.stack([u.ravel(), v.ravel()], 1)


def write_obj(path, points, faces, uv=None):
    with open(path, "w") as f:
        f.write(("v %.7g %.7g %.7g\n" * len(points)) % tuple(points.ravel().tolist()))
        if uv is not None:
            f.write(("vt %.6g %.6g\n" * len(uv)) % tuple(uv.ravel().tolist()))
            corners = np.repeat(faces + 1, 2, axis=1)
            f.write(("f %d/%d %d/%d %d/%d\n" * len(faces)) % tuple(corners.ravel().tolist()))
        else:
            f.write(("f %d %d %d\n" * len(faces)) % tuple((faces + 1).ravel().tolist()))


def make_dataset(folder: str, n_files: int, seed: int = 0) -> tuple[int, int]:
    """``n_files`` meshes of 2k-100k vertices in ``folder``; returns (files, total vertices)."""
    import trimesh

    rng = np.random.default_rng(seed)
    total = 0
    for i in range(n_files):
        if i % 10 == 9:  # a few icospheres: 2562, 10242 or 40962 vertices
            sphere = trimesh.creation.icosphere(subdivisions=4 + (i // 10) % 3)
            points, faces, uv = np.asarray(sphere.vertices), np.asarray(sphere.faces), None
        else:
            points, faces, uv = torus(int(np.exp(rng.uniform(np.log(2000), np.log(100000)))), rng)
        if i % 2:
            write_obj(os.path.join(folder, f"mesh{i:03d}.obj"), points, faces, uv if i % 4 != 3 else None)
        else:
            trimesh.Trimesh(points, faces, process=False).export(os.path.join(folder, f"mesh{i:03d}.ply"))
        total += len(points)
    return n_files, total


def timed(argv, repeat: int) -> tuple[float, float]:
    """Median wall time and CPU time (user + system of the whole process tree) of ``repeat`` runs."""
    times, cpus = [], []
    for _ in range(repeat):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        done = subprocess.run(argv(), capture_output=True, text=True, env=dict(os.environ, PYTHONPATH=os.pathsep.join(
            [ROOT] + ([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else []))))
        times.append(time.perf_counter() - start)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
        if done.returncode != 0:
            raise RuntimeError(f"{argv()} failed ({done.returncode}): {done.stderr[-2000:]}")
    return statistics.median(times), statistics.median(cpus)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--files", type=int, default=80)
    parser.add_argument("--workers", default="1,2", help="comma-separated worker counts (default 1,2)")
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--keep", metavar="DIR", help="make the dataset (and outputs) here, not in a temporary folder")
    parser.add_argument("--no-vtk", action="store_true", help="leave out the VTK row (for machines without VTK)")
    parser.add_argument("--variants", type=int, default=1, help="outputs per input (perlin-warp batch --variants)")
    args = parser.parse_args(argv)
    counts = [int(w) for w in args.workers.split(",")]

    with tempfile.TemporaryDirectory() as tmp:
        base = args.keep or tmp
        src, tiny = os.path.join(base, "dataset"), os.path.join(base, "tiny")
        os.makedirs(src, exist_ok=True)
        os.makedirs(tiny, exist_ok=True)
        n_files, n_vertices = make_dataset(src, args.files)
        make_dataset(tiny, 1)
        size_mb = sum(os.path.getsize(os.path.join(src, f)) for f in os.listdir(src)) / 1e6
        runs = iter(range(10**6))

        def fresh():
            path = os.path.join(base, f"out{next(runs)}")
            os.makedirs(path)
            return path

        py = sys.executable
        batch = [py, "-m", "perlin_warp", "batch"]
        rows = [] if args.no_vtk else [("VTK read + write loop, one process (I/O floor)",
                                        lambda: [py, "-c", VTK_LOOP, src, fresh(), str(args.variants)])]
        k = str(args.variants)
        rows += [("displace_file loop, one process, no Dask",
                  lambda: [py, "-c", DISPLACE_LOOP, src, fresh(), args.device, k, "read"])]
        if args.variants > 1:
            rows += [("  the same, each file kept for its variants",
                      lambda: [py, "-c", DISPLACE_LOOP, src, fresh(), args.device, k, "keep"])]
        rows += [(f"perlin-warp batch --workers {n}",
                  lambda n=n: batch + [src, "--out-dir", fresh(), "--workers", str(n), "--device", args.device, "-q",
                                       "--variants", k])
                 for n in counts]
        rows += [(f"  fixed cost: batch of 1 tiny file, --workers {n}",
                  lambda n=n: batch + [tiny, "--out-dir", fresh(), "--workers", str(n), "--device", args.device, "-q"])
                 for n in sorted({min(counts), max(counts)})]
        results = [(label, timed(cmd, args.repeat)) for label, cmd in rows]

    floor = float("nan") if args.no_vtk else results[0][1][0]
    one = dict(results).get("perlin-warp batch --workers 1", (None,))[0]
    load = os.getloadavg()[0]
    print(f"# perlin-warp batch benchmark, {time.strftime('%Y-%m-%d')}, {platform.node()} ({os.cpu_count()} cores, "
          f"load {load:.1f} at the end), device {args.device}: {n_files} files, {n_vertices:,} vertices, "
          f"{size_mb:.0f} MB, {args.variants} output(s) each; whole commands, median of {args.repeat}\n")
    print(f"| {'command':<52} | {'s':>6} | {'x VTK loop':>10} | {'x 1 worker':>10} | {'outputs/s':>9} | {'CPU s':>6} |")
    print(f"|{'-' * 54}|{'-' * 7}:|{'-' * 11}:|{'-' * 11}:|{'-' * 10}:|{'-' * 7}:|")
    for label, (seconds, cpu) in results:
        fixed = label.strip().startswith("fixed")
        rel = f"{seconds / one:>10.2f}" if one and label.startswith("perlin-warp batch") else f"{'':>10}"
        rate = f"{'':>9}" if fixed else f"{n_files * args.variants / seconds:>9.1f}"
        print(f"| {label:<52} | {seconds:>6.2f} | {seconds / floor:>10.2f} | {rel} | {rate} | {cpu:>6.2f} |")
    print("\nCPU s: user + system time of the command's whole process tree (less sensitive to a shared machine's "
          "load).")
    return 0


if __name__ == "__main__":
    sys.exit(main())
