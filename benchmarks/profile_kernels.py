"""One launch of each hot kernel at benchmark size, for a profiler (``ncu``) to read.

    ncu --clock-control none -k regex:"sample_values|displace_along|copy" python benchmarks/profile_kernels.py

Runs on cuda:0: the library's value-only and value + gradient fBm (16M
points, 6 octaves, reference hash) and the displacement kernel along normals
(10M-vertex torus, analytic normals). Each kernel runs twice (warm-up, then
the launch to profile) and nothing is timed here.
"""

import os
import sys

import numpy as np
import warp as wp

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import perlin_warp as pw  # noqa: E402
from bench_displace import torus  # noqa: E402
from perlin_warp._noise_struct import noise_params  # noqa: E402
from perlin_warp._specialize import specialization  # noqa: E402
from perlin_warp._displace_kernels import displace_kernels  # noqa: E402
from perlin_warp.sample import sample_kernels  # noqa: E402


def main():
    wp.config.log_level = wp.LOG_WARNING
    device = "cuda:0"
    n = 16_000_000
    rng = np.random.default_rng(0)
    points = wp.array(rng.uniform(-50.0, 50.0, (n, 3)).astype(np.float32), dtype=wp.vec3, device=device)
    values = wp.empty(n, dtype=float, device=device)
    gradients = wp.empty(n, dtype=wp.vec3, device=device)
    prm = noise_params(pw.Noise(octaves=6, frequency=0.1), device)
    vertices, faces = torus(10_000_000)
    prepared = pw.prepare((wp.array(vertices, dtype=wp.vec3, device=device), wp.array(faces, dtype=wp.vec3i, device=device)))
    m = prepared.n_vertices
    moved, bent, heights = (wp.empty(m, dtype=t, device=device) for t in (wp.vec3, wp.vec3, float))
    displace_prm = noise_params(pw.Noise(frequency=3.0, octaves=6, seed=1), device)
    no_mask = [wp.zeros(1, dtype=float, device=device), wp.zeros(1, dtype=wp.vec3, device=device)]
    no_jacobian = wp.zeros(1, dtype=wp.mat33, device=device)
    inputs = [prepared.points, prepared.normals, prepared.normals_valid, prepared.shape, displace_prm, 0.02, 0.0, 1] + no_mask
    values_kernel, gradients_kernel = sample_kernels(*specialization(prm))
    along_normals = displace_kernels(*specialization(displace_prm), True)[0]
    for _ in range(2):
        wp.launch(values_kernel, n, inputs=[points, prm], outputs=[values], device=device)
        wp.launch(gradients_kernel, n, inputs=[points, prm], outputs=[values, gradients], device=device)
        wp.launch(along_normals, m, inputs=inputs, outputs=[moved, bent, heights, no_jacobian], device=device)
    wp.synchronize_device(device)
    print("profiled launches done")


if __name__ == "__main__":
    main()
