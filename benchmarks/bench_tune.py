"""What one slider change of the live tuner costs on a ~100k-vertex mesh.

    python benchmarks/bench_tune.py [--rings 224] [--repeat 20] [--device cpu] [--render]

A latitude-longitude sphere of ``2 + (rings - 1) * 2 rings`` vertices (224
rings: 99,906 vertices, 199,808 triangles), opened in the tuner off-screen
(``preview(..., tune=True, off_screen=True)``), 4 octaves of fBm, analytic
normals. Rows:

* ``displace(prepared, out=last)``: the displacement alone, into the previous
  result's arrays (what every change runs);
* ``Tuner.set(...)`` for each slider: displacement, the copies into the
  pyvista mesh's arrays and the colour range; not the redraw;
* with ``--render``: the same plus one off-screen redraw. Off-screen VTK on a
  machine without a GPU renders in software (llvmpipe/OSMesa), so this row says
  little about a desktop window; it is printed for completeness.

Timing: median (and minimum) of --repeat changes after a warm-up; each change
alternates between two values so that every call does real work.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import numpy as np
import warp as wp

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import perlin_warp as pw  # noqa: E402
from perlin_warp.preview import preview  # noqa: E402


def sphere(rings: int):
    """Unit latitude-longitude sphere: ``rings - 1`` latitude circles of ``2 rings`` vertices plus two poles."""
    segments = 2 * rings
    theta = np.linspace(0.0, np.pi, rings + 1)[1:-1]
    phi = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    body = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1).reshape(-1, 3)
    vertices = np.concatenate([[[0.0, 0.0, 1.0]], body, [[0.0, 0.0, -1.0]]])
    idx = 1 + np.arange(len(body)).reshape(rings - 1, segments)
    nxt = np.roll(idx, -1, axis=1)
    quads_a = np.stack([idx[:-1], idx[1:], nxt[1:]], -1).reshape(-1, 3)
    quads_b = np.stack([idx[:-1], nxt[1:], nxt[:-1]], -1).reshape(-1, 3)
    top = np.stack([np.zeros(segments, int), idx[0], nxt[0]], -1)
    bottom_index = len(vertices) - 1
    bottom = np.stack([np.full(segments, bottom_index), nxt[-1], idx[-1]], -1)
    return vertices, np.concatenate([top, quads_a, quads_b, bottom])


def timed_changes(change, values, repeat: int, device):
    change(values[1])  # warm-up (and first-use compilation)
    wp.synchronize_device(device)
    times = []
    for i in range(repeat):
        start = time.perf_counter()
        change(values[i % 2])
        wp.synchronize_device(device)
        times.append(time.perf_counter() - start)
    return statistics.median(times), min(times)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rings", type=int, default=224)
    parser.add_argument("--repeat", type=int, default=20)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--render", action="store_true", help="also time a change with its off-screen redraw")
    args = parser.parse_args(argv)
    wp.config.log_level = wp.LOG_WARNING
    wp.init()

    vertices, faces = sphere(args.rings)
    noise = pw.Noise(frequency=2.0, octaves=4, seed=3)
    tuner = preview((vertices, faces), noise=noise, amplitude=0.03, tune=True, off_screen=True,
                    window_size=(1000, 800), device=args.device)  # fmt: skip
    n = tuner.prepared.n_vertices
    print(f"# Tuner: one slider change, {n:,} vertices, {tuner.prepared.n_triangles:,} triangles, "
          f"device {tuner.prepared.device}, 4 octaves fBm, analytic normals\n")  # fmt: skip
    print(f"sliders apply {'while dragging' if tuner.live_drag else 'on release'}\n")
    print(f"| {'what':<52} | {'median ms':>9} | {'min ms':>7} |")
    print(f"|{'-' * 54}|{'-' * 10}:|{'-' * 8}:|")

    def row(label, change, values):
        median, best = timed_changes(change, values, args.repeat, tuner.prepared.device)
        print(f"| {label:<52} | {median * 1e3:>9.1f} | {best * 1e3:>7.1f} |")

    def displace_only(amplitude):
        pw.displace(tuner.prepared, tuner.noise, amplitude=amplitude, out=tuner.result)

    row("displace(prepared, out=last) alone", displace_only, (0.03, 0.04))
    row("Tuner.set(amplitude=...)", lambda a: tuner.set(amplitude=a), (0.03, 0.04))
    row("Tuner.set(feature_size=...)", lambda f: tuner.set(feature_size=f), (0.5, 0.6))
    row("Tuner.set(octaves=...)", lambda o: tuner.set(octaves=o), (4, 5))
    row("Tuner.set(seed=...)", lambda s: tuner.set(seed=s), (3, 4))
    if args.render:
        tuner.plotter.screenshot(return_img=True)  # the first render: later set() calls redraw
        row("Tuner.set(amplitude=...) + off-screen redraw", lambda a: tuner.set(amplitude=a), (0.03, 0.04))
    tuner.close()


if __name__ == "__main__":
    main()
