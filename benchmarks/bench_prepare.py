"""prepare() and mesh in -> mesh out on the CPU: this checkout against an earlier one, in one run.

    python benchmarks/bench_prepare.py --before /path/to/older/checkout [--repeat 5]

Each checkout runs in its own process (its own imports and kernel modules),
on the same meshes: the 655,362-vertex icosphere of the other benchmarks and
a 1M-vertex torus, as numpy tuples on Warp's CPU device. Rows: ``prepare``
plus the shape operator (what a first analytic displacement needs), a
whole ``displace`` from the host mesh at 1 and 6 octaves, and from a trimesh
(plain, with its estimated normals read first, with normals of its own). Median of
--repeat runs after a warm-up, the fastest of --rounds alternating runs of
the two checkouts; the ratio column is before / now.
"""

from __future__ import annotations

import os
import sys

from checkouts import before_now_main

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")

WORKER = r"""
import json, statistics, sys, time
import numpy as np
import warp as wp
wp.config.log_level = wp.LOG_WARNING
wp.init()
import trimesh
import perlin_warp as pw
sys.path.insert(0, sys.argv[2])
from bench_displace import torus

repeat = int(sys.argv[1])
sphere = trimesh.creation.icosphere(subdivisions=8)
meshes = {"icosphere 655k": (np.asarray(sphere.vertices), np.asarray(sphere.faces))}
v, f = torus(1_000_000)
meshes["torus 1M"] = (v.astype(np.float64), f.astype(np.int64))

try:  # a first call on each mesh: nothing kept from the call before (checkouts since 2026-12-17)
    from perlin_warp.prepare_cache import clear as forget
except ImportError:
    forget = lambda: None

def median(fn):
    fn()
    times = []
    for _ in range(repeat):
        forget()
        t = time.perf_counter(); fn(); times.append(time.perf_counter() - t)
    return statistics.median(times)

out = {}
for name, mesh in meshes.items():
    def prepared():
        p = pw.prepare(mesh, device="cpu")
        return p.shape
    out[f"{name}: prepare + shape operator"] = median(prepared)
    for octaves in (1, 6):
        noise = pw.Noise(frequency=4.0, octaves=octaves, seed=1)
        out[f"{name}: displace, mesh in -> mesh out, {octaves} octave(s)"] = median(
            lambda: pw.displace(mesh, noise, amplitude=0.01, device="cpu"))
    # A trimesh in -> a trimesh out with its normals read (what a trimesh user's pipeline does).
    tm = trimesh.Trimesh(*mesh, process=False)
    noise = pw.Noise(frequency=4.0, octaves=1, seed=1)
    out[f"{name}: trimesh in -> trimesh out + its normals, 1 octave"] = median(
        lambda: pw.displace(tm, noise, amplitude=0.01, device="cpu").vertex_normals)
    # A trimesh whose normals were read before (trimesh's own estimate in its cache: ignored), and one
    # with normals of its own (a file's vn; here the estimate tilted a little: used).
    read = trimesh.Trimesh(*mesh, process=False)
    estimate = np.array(read.vertex_normals)
    out[f"{name}: trimesh whose normals were read first, 1 octave"] = median(
        lambda: pw.displace(read, noise, amplitude=0.01, device="cpu"))
    tilted = estimate + 0.05 * np.random.default_rng(0).normal(size=estimate.shape)
    given = trimesh.Trimesh(*mesh, vertex_normals=tilted / np.linalg.norm(tilted, axis=1)[:, None], process=False)
    out[f"{name}: trimesh with normals of its own, 1 octave"] = median(
        lambda: pw.displace(given, noise, amplitude=0.01, device="cpu"))
print("MODULE " + pw.__file__)
print("RESULT " + json.dumps(out))
"""


def main(argv=None) -> int:
    return before_now_main(WORKER, __doc__.splitlines()[0], "prepare() and mesh in -> mesh out", 64, argv, os.path.join(ROOT, "benchmarks"))


if __name__ == "__main__":
    sys.exit(main())
