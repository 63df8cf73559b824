"""OBJ read / write speed and memory: perlin_warp.obj against VTK's vtkOBJReader / vtkOBJWriter.

    python benchmarks/bench_obj_io.py [--subdivisions 8] [--repeat 3] [--keep DIR] [--old]

The mesh is ``trimesh.creation.icosphere(subdivisions)`` (8: 655,362 vertices,
1,310,720 triangles, 148 MB) written once as OBJ with spherical ``vt`` and
unit ``vn`` (``f v/vt/vn``, like most exporters; ``%.8f``), in the same
temporary folder as the outputs. Rows:

* read: ``read_obj`` vs ``vtkOBJReader.Update()``;
* write: ``write_obj`` with new vertices (float64) and normals (float32), what
  the CLI does, vs ``vtkOBJWriter.Write()`` of the polydata VTK read (points,
  normals, tcoords);
* write, v kept: ``write_obj(..., None, normals)``, what ``--bump`` does;
* read + write: the sum; "CLI-like" adds a displacement along the normals
  (numpy, a stand-in for the Warp kernel) between our read and write.

Each row runs in fresh processes (a CLI run is a fresh process, and first-touch
page faults are part of the cost): the median wall time of --repeat runs of the
step alone (interpreter start and imports excluded), and the largest peak RSS
of those processes (imports included: about 180 MiB for Warp or VTK alone).
Every step of a row runs before the next row's (ours and VTK interleaved), so
the ratios compare like with like on a busy machine. ``--old`` adds the numpy
reader perlin_warp had before (tests/obj_old_reader.py).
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
sys.path.insert(0, ROOT)


def make_mesh_file(path, subdivisions):
    """Write the icosphere with spherical UVs and vertex normals; returns (n_vertices, n_faces)."""
    import trimesh

    mesh = trimesh.creation.icosphere(subdivisions=subdivisions)
    v = np.asarray(mesh.vertices)
    f = np.asarray(mesh.faces) + 1
    n = v / np.linalg.norm(v, axis=1, keepdims=True)
    u = 0.5 + np.arctan2(n[:, 1], n[:, 0]) / (2 * np.pi)
    uv = np.stack([u, 0.5 + np.arcsin(np.clip(n[:, 2], -1, 1)) / np.pi], axis=1)
    with open(path, "w") as out:
        out.write("# icosphere benchmark mesh\n")
        for fmt, rows in (("v %.8f %.8f %.8f\n", v), ("vt %.8f %.8f\n", uv), ("vn %.8f %.8f %.8f\n", n),
                          ("f %d/%d/%d %d/%d/%d %d/%d/%d\n", np.repeat(f, 3, axis=1))):
            for lo in range(0, len(rows), 65536):  # in pieces: the formatted text of all rows at once is large
                part = rows[lo:lo + 65536]
                out.write((fmt * len(part)) % tuple(part.ravel().tolist()))
    return len(v), len(f)


def _one(op, src, folder):
    """Run one operation in this (fresh) process; return its wall time."""
    if op.startswith("ours") or op == "old_read":
        import warp as wp

        wp.config.quiet = True
        wp.init()
        from perlin_warp.obj import read_obj, write_obj

        import perlin_warp._obj_kernels  # noqa: F401  (imported, as the CLI does before it reads or writes)
        import perlin_warp._obj_write_kernels  # noqa: F401
    t0 = time.perf_counter()
    if op == "ours_read":
        read_obj(src)
    elif op == "old_read":
        sys.path.insert(0, os.path.join(ROOT, "tests"))
        import obj_old_reader

        t0 = time.perf_counter()
        obj_old_reader.read_obj(src)
    elif op in ("ours_write", "ours_write_keep"):
        obj = read_obj(src)
        n = obj.vertex_normals().astype(np.float32)
        v = obj.vertices * 1.01
        t0 = time.perf_counter()
        write_obj(os.path.join(folder, op + ".obj"), obj, v if op == "ours_write" else None, n)
    elif op == "ours_cli":
        obj = read_obj(src)
        n = obj.vertex_normals()
        write_obj(os.path.join(folder, "cli.obj"), obj, obj.vertices + 0.01 * n, n.astype(np.float32))
    else:
        import vtk

        r = vtk.vtkOBJReader()
        r.SetFileName(src)
        r.Update()
        if op == "vtk_write":
            t0 = time.perf_counter()
            w = vtk.vtkOBJWriter()
            w.SetFileName(os.path.join(folder, "vtk.obj"))
            w.SetInputData(r.GetOutput())
            w.Write()
    return time.perf_counter() - t0


def _peak_mib() -> float:
    """This process's peak RSS (VmHWM; ru_maxrss would include the parent's before exec)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def run_once(op, src, folder):
    """(seconds, peak RSS MiB) of ``op`` in a fresh process."""
    out = subprocess.run([sys.executable, __file__, "--one", op, src, folder], check=True, capture_output=True,
                         text=True).stdout.split()
    return float(out[-2]), float(out[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--subdivisions", type=int, default=8)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--keep", help="folder for the mesh and outputs (default: a temporary one)")
    parser.add_argument("--old", action="store_true", help="also time the numpy reader perlin_warp had before")
    parser.add_argument("--one", nargs=3, metavar=("OP", "SRC", "FOLDER"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one:
        seconds = _one(*args.one)
        print(seconds, _peak_mib())
        return 0

    import vtk

    folder = args.keep or tempfile.mkdtemp(prefix="bench_obj_")
    os.makedirs(folder, exist_ok=True)
    src = os.path.join(folder, f"icosphere{args.subdivisions}.obj")
    if not os.path.exists(src):
        make_mesh_file(src, args.subdivisions)
    size_mb = os.path.getsize(src) / 1e6
    ops = ["ours_read", "vtk_read", "ours_write", "ours_write_keep", "vtk_write", "ours_cli"] + (["old_read"] if args.old else [])
    samples = {op: [] for op in ops}
    for _ in range(args.repeat):
        for op in ops:  # interleaved: a busy machine slows ours and VTK's alike
            samples[op].append(run_once(op, src, folder))
    t = {op: statistics.median(s[0] for s in samples[op]) for op in ops}
    peak = {op: max(s[1] for s in samples[op]) for op in ops}

    from perlin_warp.obj import read_obj

    obj = read_obj(src)
    n_faces = len(obj.face_offsets) - 1
    print(f"# OBJ I/O, {time.strftime('%Y-%m-%d %H:%M')}: icosphere({args.subdivisions}) {obj.n_vertices} v / vt / vn, "
          f"{n_faces} faces, {size_mb:.0f} MB")
    print(f"# machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores (load average "
          f"{os.getloadavg()[0]:.1f}), python {platform.python_version()}, numpy {np.__version__}, "
          f"vtk {vtk.vtkVersion.GetVTKVersion()}")
    print(f"# median of {args.repeat} fresh processes per row (step alone); peak RSS: the largest of them, imports included\n")
    vtk_rw = t["vtk_read"] + t["vtk_write"]
    rows = [
        ("read", "ours_read", "vtk_read", t["ours_read"], t["vtk_read"]),
        ("write (new v + vn)", "ours_write", "vtk_write", t["ours_write"], t["vtk_write"]),
        ("write (v kept, new vn: --bump)", "ours_write_keep", "vtk_write", t["ours_write_keep"], t["vtk_write"]),
        ("read + write (new v + vn)", "ours_write", "vtk_write", t["ours_read"] + t["ours_write"], vtk_rw),
        ("CLI-like read + displace + write", "ours_cli", "vtk_write", t["ours_cli"], vtk_rw),
    ]
    if args.old:
        rows.append(("read, the numpy reader before", "old_read", "vtk_read", t["old_read"], t["vtk_read"]))
    print(f"| {'step':34s} | ours (s) | VTK (s) | x VTK | ours peak MiB | VTK peak MiB | x VTK |")
    print(f"|{'-' * 36}|---------:|--------:|------:|--------------:|-------------:|------:|")
    for name, ours_op, vtk_op, ours, theirs in rows:
        print(f"| {name:34s} | {ours:8.3f} | {theirs:7.3f} | {ours / theirs:5.2f} | {peak[ours_op]:13.0f} | "
              f"{peak[vtk_op]:12.0f} | {peak[ours_op] / peak[vtk_op]:5.2f} |")
    mb = size_mb
    print(f"\nthroughput: read {mb / t['ours_read']:.0f} MB/s (VTK {mb / t['vtk_read']:.0f} MB/s), "
          f"write {os.path.getsize(os.path.join(folder, 'ours_write.obj')) / 1e6 / t['ours_write']:.0f} MB/s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
