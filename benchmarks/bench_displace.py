"""Displacement + normals throughput, side by side in one run.

    python benchmarks/bench_displace.py pyvista [--subdivisions 8]        # CPU: us vs the pyvista pipeline
    python benchmarks/bench_displace.py device [--vertices 10000000] [--device cuda:0 cpu]

``pyvista``: a ~655k-vertex icosphere (trimesh subdivisions=8) as a
pyvista.PolyData with point normals, displaced along its normals and given
new normals, mesh in -> mesh out. The peer is what a pyvista user writes
today: ``pyvista.perlin_noise`` evaluated at the points (the usual Python
loop over ``EvaluateFunction``, and VTK's vectorised
``vtkSampleImplicitFunctionFilter`` as the best case), ``warp_by_scalar``,
``compute_normals``.

``device``: a device-resident torus of --vertices vertices (a periodic grid,
curved both ways), Warp arrays in and out. Times ``prepare`` (weld, base
normals, shape operator), ``displace`` on the prepared mesh (6 octaves,
analytic normals) and the full call from raw arrays, next to the floors:
the same noise alone (value + gradient kernel at the same points) and the
memory traffic ``displace`` must do (reads position, normal, validity,
shape operator; writes position, normal, height: 65 bytes a vertex) at the
device-to-device copy bandwidth measured in the same run; plus the
host<->device transfer of the mesh.

Timing: median of --repeat runs after a warm-up, synchronised per run.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np
import warp as wp

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import perlin_warp as pw  # noqa: E402
from bench_noise_variants import with_register_cap  # noqa: E402
from timing import timed  # noqa: E402
from perlin_warp._launch import Rows, launch_rows  # noqa: E402
from perlin_warp._noise_struct import noise_params  # noqa: E402
from perlin_warp._specialize import specialization  # noqa: E402
from perlin_warp._displace_kernels import displace_kernels  # noqa: E402
from perlin_warp.sample import sample_kernels  # noqa: E402

BYTES_PER_VERTEX = 12 + 12 + 1 + 12 + 12 + 12 + 4
DISPLACE_REGISTER_CAPS = (64, 80, 96, 128)


def table(title, rows, n, baseline=None):
    print(f"\n## {title}\n")
    print(f"| {'what':<58} | {'ms':>9} | {'M vertices/s':>12} | {'speed-up':>8} |")
    print(f"|{'-' * 60}|{'-' * 10}:|{'-' * 13}:|{'-' * 9}:|")
    for label, seconds in rows:
        speedup = f"{baseline / seconds:.2f}" if baseline else ""
        print(f"| {label:<58} | {seconds * 1e3:>9.1f} | {n / seconds / 1e6:>12.2f} | {speedup:>8} |")


def bench_pyvista(subdivisions: int, repeat: int):
    import pyvista as pv
    import trimesh
    import vtk

    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    mesh = pv.PolyData.from_regular_faces(np.asarray(sphere.vertices), np.asarray(sphere.faces))
    mesh = mesh.compute_normals(point_normals=True, cell_normals=False, split_vertices=False)
    n = mesh.n_points
    vtk_noise = pv.perlin_noise(0.05, (4.0, 4.0, 4.0), (0.0, 0.0, 0.0))

    def pyvista_loop():
        m = mesh.copy()
        m.point_data["noise"] = np.array([vtk_noise.EvaluateFunction(p) for p in m.points])
        warped = m.warp_by_scalar("noise", factor=1.0)
        return warped.compute_normals(point_normals=True, cell_normals=False, split_vertices=False)

    def pyvista_filter():
        f = vtk.vtkSampleImplicitFunctionFilter()
        f.SetImplicitFunction(vtk_noise)
        f.SetInputData(mesh)
        f.Update()
        sampled = pv.wrap(f.GetOutput())
        warped = sampled.warp_by_scalar("Implicit scalars", factor=1.0)
        return warped.compute_normals(point_normals=True, cell_normals=False, split_vertices=False)

    one = pw.Noise(frequency=4.0, octaves=1)
    six = pw.Noise(frequency=4.0, octaves=6)
    from perlin_warp import prepare_cache  # (here: bench_prepare imports this file into older checkouts)

    first = prepare_cache.clear
    kwargs = dict(amplitude=0.05, device="cpu", antialias=False)
    vertices, faces = np.asarray(sphere.vertices), np.asarray(sphere.faces)
    prepared = pw.prepare((vertices, faces, vertices), device="cpu")
    loop = timed(pyvista_loop, "cpu", max(1, repeat // 2))
    rows = [
        ("pyvista: perlin_noise loop + warp_by_scalar + compute_normals", loop),
        ("pyvista: vtkSampleImplicitFunctionFilter + warp + normals", timed(pyvista_filter, "cpu", repeat)),
        # A first call on the mesh (nothing kept from the one before: perlin_warp.prepare_cache).
        ("perlin_warp PolyData, 1 octave, geometric normals", timed(lambda: pw.displace(mesh, one, normals="geometric", **kwargs), "cpu", repeat, first)),
        ("perlin_warp PolyData, 1 octave, analytic normals", timed(lambda: pw.displace(mesh, one, **kwargs), "cpu", repeat, first)),
        ("perlin_warp PolyData, 6 octaves, analytic normals", timed(lambda: pw.displace(mesh, six, **kwargs), "cpu", repeat, first)),
        ("  the same PolyData again, 1 octave (preparation kept)", timed(lambda: pw.displace(mesh, one, **kwargs), "cpu", repeat)),
        ("perlin_warp prepared mesh, 1 octave, analytic normals", timed(lambda: pw.displace(prepared, one, amplitude=0.05, antialias=False), "cpu", repeat)),
        ("perlin_warp prepared mesh, 6 octaves, analytic normals", timed(lambda: pw.displace(prepared, six, amplitude=0.05, antialias=False), "cpu", repeat)),
    ]
    table(f"CPU, icosphere of {n:,} vertices, mesh in -> mesh out (speed-up vs the pyvista loop)", rows, n, loop)


def torus(n_vertices: int):
    """A periodic (u, v) grid on a torus (R = 1, r = 0.4): about ``n_vertices`` vertices, 2 triangles a cell."""
    side = int(np.sqrt(n_vertices))
    u = np.linspace(0, 2 * np.pi, side, endpoint=False)
    U, V = np.meshgrid(u, u, indexing="ij")
    R, r = 1.0, 0.4
    vertices = np.stack([(R + r * np.cos(V)) * np.cos(U), (R + r * np.cos(V)) * np.sin(U), r * np.sin(V)], -1).reshape(-1, 3)
    i = np.arange(side)
    I, J = np.meshgrid(i, i, indexing="ij")
    a = I * side + J
    b = ((I + 1) % side) * side + J
    c = ((I + 1) % side) * side + (J + 1) % side
    d = I * side + (J + 1) % side
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return vertices.astype(np.float32), faces.astype(np.int32)


def bench_device(device: str, n_vertices: int, repeat: int, trimesh_vertices: int = 0):
    vertices, faces = torus(n_vertices)
    n = len(vertices)
    dev = wp.get_device(device)

    def upload():
        return wp.array(vertices, dtype=wp.vec3, device=device), wp.array(faces, dtype=wp.vec3i, device=device)

    points, triangles = upload()
    noise = pw.Noise(frequency=3.0, octaves=6, seed=1)
    prepared = pw.prepare((points, triangles))
    _ = prepared.shape
    out = pw.displace(prepared, noise, amplitude=0.02, antialias=False)

    # floors
    big = wp.empty(256 * 1024 * 1024 // 4 if dev.is_cuda else 32 * 1024 * 1024 // 4, dtype=float, device=device)
    big2 = wp.empty_like(big)
    copy_s = timed(lambda: wp.copy(big2, big), device, repeat)
    bandwidth = 2 * big.size * 4 / copy_s
    values = wp.empty(n, dtype=float, device=device)
    gradients = wp.empty(n, dtype=wp.vec3, device=device)
    prm = noise_params(noise, device)
    along_normals = displace_kernels(*specialization(prm), True)[0]
    generic_along_normals = displace_kernels(None, None, True)[0]
    sample_gradients = sample_kernels(*specialization(prm))[1]
    # Same launcher as displace (split across cores on the CPU).
    noise_s = timed(lambda: launch_rows(sample_gradients, n, [Rows(points), prm], [Rows(values), Rows(gradients)], dev), device, repeat)

    displace_s = timed(lambda: pw.displace(prepared, noise, amplitude=0.02, antialias=False), device, repeat)
    # The kernel alone, outputs allocated once: what displace() costs beyond it is host work.
    moved = wp.empty(n, dtype=wp.vec3, device=device)
    bent = wp.empty(n, dtype=wp.vec3, device=device)
    heights = wp.empty(n, dtype=float, device=device)
    no_mask = [wp.zeros(1, dtype=float, device=device), wp.zeros(1, dtype=wp.vec3, device=device)]
    no_jacobian = wp.zeros(1, dtype=wp.mat33, device=device)
    kernel_inputs = [points, prepared.normals, prepared.normals_valid, prepared.shape, prm, 0.02, 0.0, 1] + no_mask
    kernel_s = timed(
        lambda: wp.launch(along_normals, n, inputs=kernel_inputs, outputs=[moved, bent, heights, no_jacobian], device=device),
        device,
        repeat,
    )
    generic_s = timed(
        lambda: wp.launch(generic_along_normals, n, inputs=kernel_inputs, outputs=[moved, bent, heights, no_jacobian], device=device),
        device,
        repeat,
    )
    capped_s = {}
    if dev.is_cuda:
        for registers in DISPLACE_REGISTER_CAPS:
            capped = with_register_cap(along_normals, registers)
            capped_s[registers] = timed(
                lambda: wp.launch(capped, n, inputs=kernel_inputs, outputs=[moved, bent, heights, no_jacobian], device=device),
                device,
                repeat,
            )
    geometric_s = timed(lambda: pw.displace(prepared, noise, amplitude=0.02, antialias=False, normals="geometric"), device, repeat)
    full_s = timed(lambda: pw.displace((points, triangles), noise, amplitude=0.02, antialias=False), device, repeat)

    def prepare_all():
        p = pw.prepare((points, triangles))
        return p.shape

    prepare_s = timed(prepare_all, device, repeat)
    # prepare's parts (weld groups, CUDA's fixed-order corner lists, base normals, curvature)
    from perlin_warp.normals import corner_adjacency, geometric_normals
    from perlin_warp.weld import weld_map

    inv_scale = prepared.inv_scale
    weld_s = timed(lambda: weld_map(points), device, repeat)
    adjacency_s = timed(lambda: corner_adjacency(triangles, prepared.rep), device, repeat) if dev.is_cuda else float("nan")
    normals_s = timed(lambda: geometric_normals(points, triangles, prepared.rep, inv_scale=inv_scale,
                                                adjacency=prepared.adjacency), device, repeat)
    shape_s = timed(lambda: pw.normals.shape_operator(points, prepared.normals, triangles, prepared.rep, inv_scale=inv_scale,
                                                      adjacency=prepared.adjacency), device, repeat)
    moved_points = out.vertices
    geometric_only_s = timed(lambda: prepared.geometric_normals(moved_points), device, repeat)
    reused_s = timed(lambda: pw.displace(prepared, noise, amplitude=0.02, antialias=False, out=out), device, repeat)

    def allocate_outputs():
        return [wp.empty(n, dtype=dtype, device=device) for dtype in (wp.vec3, wp.vec3, float)]

    allocate_s = timed(allocate_outputs, device, repeat)
    pooled_s = float("nan")
    if dev.is_cuda:
        # CUDA's default pool release threshold is 0: memory goes back to the driver at every
        # synchronize, so each call's fresh outputs are mapped again. Keep it in the pool:
        wp.set_mempool_release_threshold(device, 0.5)
        pooled_s = timed(lambda: pw.displace(prepared, noise, amplitude=0.02, antialias=False), device, repeat)
        wp.set_mempool_release_threshold(device, 0)
    upload_s = timed(upload, device, repeat)
    download_s = timed(lambda: (out.vertices.numpy(), out.normals.numpy()), device, repeat)
    # What a host result gets (perlin_warp._pool.host_array): reused pageable buffers, or reused pinned ones.
    from perlin_warp import _pool

    def pooled_download(pinned):
        default = _pool.PINNED_DOWNLOADS
        _pool.PINNED_DOWNLOADS = pinned
        try:
            return timed(lambda: (_pool.host_array(out.vertices), _pool.host_array(out.normals)), device, repeat)
        finally:
            _pool.PINNED_DOWNLOADS = default

    reused_download_s = pooled_download(False) if dev.is_cuda else float("nan")
    pinned_download_s = pooled_download(True) if dev.is_cuda else float("nan")
    floor_bytes = BYTES_PER_VERTEX * n / bandwidth

    rows = [
        ("displace, prepared mesh: 6 octaves + analytic normals", displace_s),
        ("  the same writing into the last result (out=)", reused_s),
        ("  the same with the CUDA pool keeping freed memory", pooled_s),
        ("  allocating its 3 outputs alone (wp.empty x 3)", allocate_s),
        ("  its kernel alone (outputs preallocated, one launch)", kernel_s),
        ("  its generic kernel (type and hash read at run time)", generic_s),
        *[(f"  its kernel compiled with <= {r} registers", t) for r, t in capped_s.items()],
        ("  floor: the noise alone (value + gradient, 6 octaves)", noise_s),
        (f"  floor: {BYTES_PER_VERTEX} B/vertex at the copy bandwidth", floor_bytes),
        ("displace, prepared mesh: 6 octaves + geometric normals", geometric_s),
        ("prepare: weld + base normals + shape operator", prepare_s),
        ("  weld groups (sort of 32-bit position keys)", weld_s),
        ("  corner lists per weld group (CUDA only: sort of corners)", adjacency_s),
        ("  base normals (fixed-order gather on CUDA, scatter on CPU)", normals_s),
        ("  shape operator", shape_s),
        ("geometric normals of the displaced mesh alone", geometric_only_s),
        ("displace from raw wp.arrays (prepare included)", full_s),
        ("host -> device: vertices + faces", upload_s),
        ("device -> host: vertices + normals", download_s),
        ("  the same into reused host memory (a host result's)", reused_download_s),
        ("  the same into reused pinned host memory", pinned_download_s),
    ]
    table(f"{device} ({dev.name}), torus of {n:,} vertices, {len(faces):,} triangles, device-resident", rows, n)
    if trimesh_vertices:
        bench_trimesh(device, trimesh_vertices, repeat)
    print(f"\ncopy bandwidth {bandwidth / 1e9:.0f} GB/s (read + write); displace at {displace_s / noise_s:.2f}x the noise "
          f"alone (its kernel {kernel_s / noise_s:.2f}x, with out= {reused_s / noise_s:.2f}x) and {displace_s / floor_bytes:.1f}x the memory floor; "
          f"{n / displace_s / 1e9:.2f} G vertices/s ({n / kernel_s / 1e9:.2f} for the kernel alone)")
    return n / displace_s, n / reused_s


def bench_trimesh(device: str, n_vertices: int, repeat: int):
    """A host trimesh.Trimesh in, a Trimesh out (upload, prepare, displace, read back, build the result)."""
    import trimesh

    vertices, faces = torus(n_vertices)
    mesh = trimesh.Trimesh(vertices.astype(np.float64), faces, process=False)
    noise = pw.Noise(frequency=3.0, octaves=6, seed=1)
    from perlin_warp import prepare_cache

    first = prepare_cache.clear  # each timed call prepares the mesh, as a first call on it does
    pw.displace(mesh, noise, amplitude=0.02, device=device)
    whole_s = timed(lambda: pw.displace(mesh, noise, amplitude=0.02, device=device), device, repeat, first)
    again_s = timed(lambda: pw.displace(mesh, noise, amplitude=0.02, device=device), device, repeat)
    upload_s = timed(lambda: pw.prepare(mesh, device=device), device, repeat)
    rows = [
        ("trimesh in -> trimesh out (6 octaves, analytic normals)", whole_s),
        ("  the same trimesh again (preparation kept)", again_s),
        ("  prepare() of the trimesh (upload included)", upload_s),
    ]
    if wp.get_device(device).is_cuda:
        # The other path on CUDA (perlin_warp.meshes.CHECK_ON_DEVICE): vertices and faces uploaded as
        # given and narrowed and checked on the device, or checked and narrowed by numpy, then uploaded.
        from perlin_warp import meshes

        default = meshes.CHECK_ON_DEVICE
        meshes.CHECK_ON_DEVICE = not default
        where = "on the host" if default else "on the device"
        try:
            rows += [
                (f"  the same, checked and narrowed {where}", timed(lambda: pw.displace(mesh, noise, amplitude=0.02, device=device), device, repeat, first)),
                ("  its prepare()", timed(lambda: pw.prepare(mesh, device=device), device, repeat)),
            ]
        finally:
            meshes.CHECK_ON_DEVICE = default
    if wp.get_device(device).is_cuda:
        from perlin_warp import _pool

        default = _pool.PINNED_DOWNLOADS
        _pool.PINNED_DOWNLOADS = True  # (perlin_warp._pool: results copied into page-locked buffers)
        try:
            rows.append(("  the same, results read back into pinned memory",
                         timed(lambda: pw.displace(mesh, noise, amplitude=0.02, device=device), device, repeat, first)))
        finally:
            _pool.PINNED_DOWNLOADS = default
    table(f"{device}, trimesh torus of {len(vertices):,} vertices, host mesh in -> host mesh out", rows, len(vertices))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="which", required=True)
    a = sub.add_parser("pyvista")
    a.add_argument("--subdivisions", type=int, default=8)
    a.add_argument("--repeat", type=int, default=5)
    b = sub.add_parser("device")
    b.add_argument("--vertices", type=int, default=1_000_000)
    b.add_argument("--cpu-vertices", type=int, default=None, help="size for the CPU when several devices are given")
    b.add_argument("--device", nargs="*", default=None)
    b.add_argument("--repeat", type=int, default=10)
    b.add_argument("--trimesh-vertices", type=int, default=0, help="also time a host trimesh of this size end to end")
    args = parser.parse_args(argv)
    wp.config.log_level = wp.LOG_WARNING
    wp.init()
    print(f"# perlin_warp displacement benchmark, {time.strftime('%Y-%m-%d')}, warp {wp.__version__}")
    if args.which == "pyvista":
        bench_pyvista(args.subdivisions, args.repeat)
        return 0
    rates = {}
    for device in args.device or [str(d) for d in wp.get_devices()]:
        size = args.cpu_vertices if (device == "cpu" and args.cpu_vertices) else args.vertices
        rates[device] = bench_device(device, size, args.repeat, args.trimesh_vertices)
    if len(rates) > 1 and "cpu" in rates:
        for device, rate in rates.items():
            if device != "cpu":
                print(f"{device} / cpu throughput (displace, prepared): {rate[0] / rates['cpu'][0]:.0f}x; "
                      f"writing into the last result (out=): {rate[1] / rates['cpu'][1]:.0f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
