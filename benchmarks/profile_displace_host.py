"""Where a device-resident ``displace`` call spends host time (cProfile), on cuda:0.

    python benchmarks/profile_displace_host.py [--vertices 10000000] [--calls 50]

Prepares a torus once, then profiles ``displace(prepared, out=...)`` calls
(each followed by a device synchronize, as the benchmark times them) and
prints the functions with the most cumulative time.
"""

import argparse
import cProfile
import os
import pstats
import sys

import warp as wp

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import perlin_warp as pw  # noqa: E402
from bench_displace import torus  # noqa: E402


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vertices", type=int, default=10_000_000)
    parser.add_argument("--calls", type=int, default=50)
    parser.add_argument("--device", default="cuda:0")
    args = parser.parse_args(argv)
    wp.config.log_level = wp.LOG_WARNING
    vertices, faces = torus(args.vertices)
    points = wp.array(vertices, dtype=wp.vec3, device=args.device)
    triangles = wp.array(faces, dtype=wp.vec3i, device=args.device)
    prepared = pw.prepare((points, triangles))
    noise = pw.Noise(frequency=3.0, octaves=6, seed=1)
    out = pw.displace(prepared, noise, amplitude=0.02, antialias=False)
    wp.synchronize_device(args.device)

    def calls():
        for _ in range(args.calls):
            pw.displace(prepared, noise, amplitude=0.02, antialias=False, out=out)
            wp.synchronize_device(args.device)

    profile = cProfile.Profile()
    profile.runcall(calls)
    pstats.Stats(profile).sort_stats("cumulative").print_stats(30)
    pstats.Stats(profile).sort_stats("tottime").print_stats(15)


if __name__ == "__main__":
    main()
