"""How far the defaults move each mesh: ``displace(mesh)`` with no options, at three scales.

    python benchmarks/defaults_footprint.py [--before /path/to/older/checkout]

Prints, per mesh of ``tests/test_defaults.py`` (a 117-vertex UV sphere to a
655k-vertex icosphere, plus the two bundled models), the 95th percentile of
the displacement as a percentage of the bounding-box diagonal, with the mesh
scaled by 1e-3, 1 and 1e10. Scale-relative defaults give the same figure in
all three columns. ``--before`` adds the same columns for an older checkout
(its own process and imports).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

from checkouts import run_in_checkout

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
SCALES = (1e-3, 1.0, 1e10)

WORKER = r"""
import json, os, sys, warnings
import numpy as np
import trimesh
import warp as wp
wp.config.log_level = wp.LOG_WARNING
sys.path.insert(0, sys.argv[1])
from meshes_for_tests import icosphere, uv_seamed_sphere
import perlin_warp as pw
meshes = {
    "uv sphere 12x8 (117 v)": uv_seamed_sphere(rings=8, segments=12)[:2],
    "uv sphere 30x18 (589 v)": uv_seamed_sphere(rings=18, segments=30)[:2],
    "icosphere 2562 v": icosphere(4),
    "icosphere 655k v": icosphere(8),
}
for name in ("WusonOBJ.obj", "spider.obj"):
    mesh = trimesh.load(os.path.join(sys.argv[2], name), process=False, force="mesh")
    meshes[name] = (np.asarray(mesh.vertices), np.asarray(mesh.faces))
out = {}
for name, (vertices, faces) in meshes.items():
    row = []
    for scale in (1e-3, 1.0, 1e10):
        v = vertices * scale
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            moved = pw.displace((v, faces), device="cpu").vertices
        diagonal = np.linalg.norm(v.max(axis=0) - v.min(axis=0))
        row.append(100.0 * np.percentile(np.linalg.norm(moved - v, axis=1), 95) / diagonal)
    out[name] = row
print("MODULE " + pw.__file__)
print("RESULT " + json.dumps(out))
"""


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", help="an older checkout of this repository, for comparison")
    args = parser.parse_args(argv)
    paths = (os.path.join(ROOT, "tests"), os.path.join(ROOT, "data"))
    now = run_in_checkout(WORKER, ROOT, *paths)
    before = run_in_checkout(WORKER, args.before, *paths) if args.before else None
    print(f"# defaults: 95th percentile displacement, % of the diagonal, {time.strftime('%Y-%m-%d')}\n")
    heads = [f"x{s:g} now" for s in SCALES] + ([f"x{s:g} before" for s in SCALES] if before else [])
    print(f"| {'mesh':<26} | " + " | ".join(f"{h:>12}" for h in heads) + " |")
    print(f"|{'-' * 28}|" + "|".join("-" * 13 + ":" for _ in heads) + "|")
    for name, row in now.items():
        cells = row + (before.get(name, [float("nan")] * 3) if before else [])
        print(f"| {name:<26} | " + " | ".join(f"{c:>12.3f}" for c in cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
