"""OBJ read / write speed: perlin_warp.obj against VTK's vtkOBJReader / vtkOBJWriter.

    python benchmarks/bench_obj_io.py [--subdivisions 8] [--repeat 3] [--keep DIR]

The mesh is ``trimesh.creation.icosphere(subdivisions)`` (8: 655,362 vertices,
1,310,720 triangles) written once as OBJ with spherical ``vt`` and unit ``vn``
(``f v/vt/vn``, like most exporters), in the same temporary folder as the
outputs. Rows:

* read: ``read_obj`` vs ``vtkOBJReader.Update()``;
* write: ``write_obj`` with new vertices and normals (what the CLI does) vs
  ``vtkOBJWriter.Write()`` of the polydata VTK read (points, normals, tcoords);
* read + write: the sum; "CLI-like" adds a displacement along the normals
  (numpy, a stand-in for the Warp kernel) between our read and write.

Each number is the median over --repeat fresh processes (wall clock, excluding
interpreter start and imports), because a CLI run is a fresh process and
first-touch page faults can be a large share of the cost.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from perlin_warp.obj import read_obj, write_obj  # noqa: E402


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
        out.write(("v %.8f %.8f %.8f\n" * len(v)) % tuple(v.ravel().tolist()))
        out.write(("vt %.8f %.8f\n" * len(uv)) % tuple(uv.ravel().tolist()))
        out.write(("vn %.8f %.8f %.8f\n" * len(n)) % tuple(n.ravel().tolist()))
        out.write(("f %d/%d/%d %d/%d/%d %d/%d/%d\n" * len(f)) % tuple(np.repeat(f, 3, axis=1).ravel().tolist()))
    return len(v), len(f)


def _one(op, src, folder):
    """Run one operation in this (fresh) process; return its wall time."""
    t0 = time.perf_counter()
    if op == "ours_read":
        read_obj(src)
    elif op in ("ours_write", "ours_write_keep"):
        obj = read_obj(src)
        n = obj.vertex_normals()
        v = obj.vertices * 1.01
        t0 = time.perf_counter()
        write_obj(os.path.join(folder, op + ".obj"), obj, v, n if op == "ours_write" else None)
    elif op == "ours_cli":
        obj = read_obj(src)
        n = obj.vertex_normals()
        write_obj(os.path.join(folder, "cli.obj"), obj, obj.vertices + 0.01 * n, n)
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


def timed(op, src, folder, repeat):
    """Median wall time of ``op`` over ``repeat`` fresh processes (a CLI run is a fresh process,
    and on some machines first-touch page faults are a large part of the cost)."""
    times = []
    for _ in range(repeat):
        out = subprocess.run([sys.executable, __file__, "--one", op, src, folder], check=True,
                             capture_output=True, text=True).stdout
        times.append(float(out.split()[-1]))
    return statistics.median(times)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--subdivisions", type=int, default=8)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--keep", help="folder for the mesh and outputs (default: a temporary one)")
    parser.add_argument("--one", nargs=3, metavar=("OP", "SRC", "FOLDER"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one:
        print(_one(*args.one))
        return 0

    import vtk

    folder = args.keep or tempfile.mkdtemp(prefix="bench_obj_")
    os.makedirs(folder, exist_ok=True)
    src = os.path.join(folder, f"icosphere{args.subdivisions}.obj")
    if not os.path.exists(src):
        make_mesh_file(src, args.subdivisions)
    size_mb = os.path.getsize(src) / 1e6
    obj = read_obj(src)
    n_faces = len(obj.face_offsets) - 1
    t = {op: timed(op, src, folder, args.repeat)
         for op in ("ours_read", "ours_write", "ours_write_keep", "ours_cli", "vtk_read", "vtk_write")}

    print(f"mesh: icosphere({args.subdivisions}) {obj.n_vertices} v / vt / vn, {n_faces} faces, {size_mb:.1f} MB")
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"python {platform.python_version()}, numpy {np.__version__}, vtk {vtk.vtkVersion.GetVTKVersion()}")
    print(f"median of {args.repeat} fresh processes per row\n")
    vtk_rw = t["vtk_read"] + t["vtk_write"]
    rows = [
        ("read", t["ours_read"], t["vtk_read"]),
        ("write (new v + vn)", t["ours_write"], t["vtk_write"]),
        ("write (new v, vn kept)", t["ours_write_keep"], t["vtk_write"]),
        ("read + write (new v + vn)", t["ours_read"] + t["ours_write"], vtk_rw),
        ("CLI-like read + displace + write", t["ours_cli"], vtk_rw),
    ]
    print(f"| {'step':34s} | perlin_warp.obj (s) | VTK (s) | ratio |")
    print(f"|{'-' * 36}|---------------------|---------|-------|")
    for name, ours, theirs in rows:
        print(f"| {name:34s} | {ours:19.3f} | {theirs:7.3f} | {ours / theirs:5.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
