"""Polygon meshes on the CPU: this checkout against an earlier one, in one run.

    python benchmarks/bench_polygons.py --before /path/to/older/checkout [--repeat 5] [--rounds 3]

What the triangulation of polygons (:mod:`perlin_warp.polygons`) costs where
users meet it: an OBJ of quads read once and its ``triangles()`` taken, and
a whole first ``displace`` (nothing kept from an earlier call) of the same
quads as a numpy tuple and as a pyvista PolyData (when pyvista is
installed). The mesh: a torus of 1,000,000 quads (1,000 x 1,000), convex
faces (the common case: a fan from each face's first corner is right).
Each checkout runs in its own process; median of --repeat runs after a
warm-up, the fastest of --rounds alternating runs of the two checkouts.
"""

from __future__ import annotations

import sys

from checkouts import before_now_main

WORKER = r"""
import json, os, statistics, sys, tempfile, time
import numpy as np
import warp as wp
wp.config.log_level = wp.LOG_WARNING
wp.init()
import perlin_warp as pw
from perlin_warp.obj import read_obj
try:
    from perlin_warp.prepare_cache import clear as forget
except ImportError:
    forget = lambda: None

repeat = int(sys.argv[1])
n = 1000
u, v = np.meshgrid(np.linspace(0, 2 * np.pi, n, endpoint=False), np.linspace(0, 2 * np.pi, n, endpoint=False),
                   indexing="ij")
vertices = np.stack([(3 + np.cos(v)) * np.cos(u), (3 + np.cos(v)) * np.sin(u), np.sin(v)], -1).reshape(-1, 3)
i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
quads = np.stack([i * n + j, ((i + 1) % n) * n + j, ((i + 1) % n) * n + (j + 1) % n, i * n + (j + 1) % n],
                 -1).reshape(-1, 4)

def median(fn):
    fn()
    times = []
    for _ in range(repeat):
        forget()
        t = time.perf_counter(); fn(); times.append(time.perf_counter() - t)
    return statistics.median(times)

out = {}
with tempfile.TemporaryDirectory() as folder:
    path = os.path.join(folder, "quads.obj")
    with open(path, "w") as f:
        np.savetxt(f, vertices, fmt="v %.6f %.6f %.6f")
        np.savetxt(f, quads + 1, fmt="f %d %d %d %d")
    obj = read_obj(path)
    out["OBJ of 1M quads: triangles()"] = median(obj.triangles)
noise = pw.Noise(frequency=2.0, octaves=1, seed=1)
out["numpy quads: displace, first call, 1 octave"] = median(
    lambda: pw.displace((vertices, quads), noise, amplitude=0.01, device="cpu"))
try:
    import pyvista
except ImportError:
    pyvista = None
if pyvista is not None:
    poly = pyvista.PolyData(vertices, np.hstack([np.full((len(quads), 1), 4), quads]).ravel())
    out["pyvista quads: displace, first call, 1 octave"] = median(
        lambda: pw.displace(poly, noise, amplitude=0.01, device="cpu"))
print("MODULE " + pw.__file__)
print("RESULT " + json.dumps(out))
"""


def main(argv=None) -> int:
    return before_now_main(WORKER, __doc__.splitlines()[0], "polygon meshes", 48, argv)


if __name__ == "__main__":
    sys.exit(main())
