"""Reading and writing polygon PLY files through the command: this checkout against an earlier one, in one run.

    python benchmarks/bench_ply_files.py --before /path/to/older/checkout [--repeat 5] [--rounds 3]

Files: a grid of 1,000,000 quads (1001 x 1001 vertices, float32, ``list uchar
uint``), written as binary little-endian PLY in two layouts: every face a
quad (lists of one length: trimesh's reader), and every tenth quad split into
two triangles (lengths vary by row: Blender's export of a mixed mesh, which
trimesh refused). Rows: the command's ``load`` of each file (what reading
costs before the displacement), and a whole ``displace`` + ``save`` of the
quads to PLY (the polygons written back, where the checkout does). A row a
checkout cannot do (an error) is shown as nan. Each checkout runs in its own
process; median of --repeat runs after a warm-up, the fastest of --rounds
alternating runs of the two checkouts.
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
from perlin_warp.cli.files import load, save

repeat = int(sys.argv[1])
n = 1000
u, v = np.meshgrid(np.arange(n + 1, dtype=np.float32), np.arange(n + 1, dtype=np.float32))
points = np.stack([u.ravel(), v.ravel(), np.sin(u.ravel() / 50) * np.cos(v.ravel() / 70)], 1).astype(np.float32) / n
a = (np.arange(n)[:, None] * (n + 1) + np.arange(n)[None, :]).ravel()
quads = np.stack([a, a + 1, a + n + 2, a + n + 1], 1).astype(np.uint32)

def ply(path, rows):
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(points)}\nproperty float x\n"
              f"property float y\nproperty float z\nelement face {sum(len(r) for r in rows)}\n"
              "property list uchar uint vertex_indices\nend_header\n")
    with open(path, "wb") as f:
        f.write(header.encode() + points.tobytes() + b"".join(r.tobytes() for r in rows))

def lists(faces):
    k = faces.shape[1]
    rows = np.zeros(len(faces), dtype=[("n", "u1"), ("i", "<u4", (k,))])
    rows["n"], rows["i"] = k, faces
    return rows

def median(fn):
    try:
        fn()
    except BaseException:
        return None
    times = []
    for _ in range(repeat):
        t = time.perf_counter(); fn(); times.append(time.perf_counter() - t)
    return statistics.median(times)

out = {}
noise = pw.Noise(frequency=2.0, octaves=1, seed=1)
with tempfile.TemporaryDirectory() as folder:
    quads_path, mixed_path = os.path.join(folder, "quads.ply"), os.path.join(folder, "mixed.ply")
    ply(quads_path, [lists(quads)])
    split = np.arange(len(quads)) % 10 == 0
    ply(mixed_path, [lists(quads[~split]), lists(quads[split][:, [0, 1, 2]]), lists(quads[split][:, [0, 2, 3]])])
    out["load: binary PLY of 1M quads"] = median(lambda: load(quads_path, False))
    out["load: binary PLY, 900k quads + 200k triangles"] = median(lambda: load(mixed_path, False))

    def whole():
        loaded = load(quads_path, False)
        result = pw.displace(loaded.mesh, noise, amplitude=0.001, device="cpu")
        save(loaded, result, os.path.join(folder, "out.ply"), "bench")
    out["load + displace + save: the quads to PLY"] = median(whole)
print("MODULE " + pw.__file__)
print("RESULT " + json.dumps({k: v for k, v in out.items() if v is not None}))
"""


def main(argv=None) -> int:
    return before_now_main(WORKER, __doc__.splitlines()[0], "polygon PLY files through the command", 48, argv)


if __name__ == "__main__":
    sys.exit(main())
