"""Noise throughput, side by side in one run: value-only vs the ways to get a gradient.

    python benchmarks/bench_noise.py [--points 1000000] [--octaves 6] [--device cpu cuda:0]

Rows (all 6-octave fBm of 3D Perlin noise unless noted, points resident on the device):

* value only / value + analytic gradient: perlin_warp's kernels;
* value + central differences: 7 value evaluations per point (the value and
  6 offset samples), the usual way to get a gradient without derivatives;
* value + wp.Tape gradient: Warp's reverse-mode autodiff of the value kernel
  (octave loop unrolled, see perlin_warp/_tape.py), forward + backward;
* wp.noise value only: Warp's built-in Perlin noise in the same octave loop;
* FastNoiseLite value only (CPU): pyfastnoiselite's 3D Perlin fBm, the most
  widely used noise library, one thread (``gen_from_coords`` holds the GIL).

On the CPU every ratio compares one core with one core; the "2 cores" rows
are perlin_warp's own threaded launch (sample() splits a launch per core).
Timing: median of --repeat runs after a warm-up, synchronised per run.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time

import numpy as np
import warp as wp

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import perlin_warp as pw  # noqa: E402
from timing import timed  # noqa: E402
from perlin_warp._launch import configure_kernel_module, cpu_threads  # noqa: E402
from perlin_warp._noise_struct import noise_params  # noqa: E402
from perlin_warp._tape import fractal_value_kernel  # noqa: E402
from perlin_warp.fractal import NoiseParams, fractal  # noqa: E402
from perlin_warp._specialize import specialization  # noqa: E402
from perlin_warp.sample import sample_kernels  # noqa: E402

configure_kernel_module(__name__)


@wp.kernel
def _central_differences(
    points_in: wp.array(dtype=wp.vec3),
    prm: NoiseParams,
    h: float,
    values_out: wp.array(dtype=float),
    gradients_out: wp.array(dtype=wp.vec3),
):
    tid = wp.tid()
    p = points_in[tid]
    dx = wp.vec3(h, 0.0, 0.0)
    dy = wp.vec3(0.0, h, 0.0)
    dz = wp.vec3(0.0, 0.0, h)
    values_out[tid] = fractal(p, prm)
    gradients_out[tid] = wp.vec3(
        fractal(p + dx, prm) - fractal(p - dx, prm),
        fractal(p + dy, prm) - fractal(p - dy, prm),
        fractal(p + dz, prm) - fractal(p - dz, prm),
    ) / (2.0 * h)


@wp.kernel
def _warp_builtin_fbm(
    points_in: wp.array(dtype=wp.vec3),
    octaves: int,
    frequency: float,
    values_out: wp.array(dtype=float),
):
    tid = wp.tid()
    p = points_in[tid]
    freq = frequency
    amp = float(1.0)
    total = float(0.0)
    for k in range(octaves):
        total += amp * wp.noise(wp.uint32(17 + k), p * freq)
        freq *= 2.0
        amp *= 0.5
    values_out[tid] = total


def run_device(device: str, n: int, octaves: int, repeat: int):
    rng = np.random.default_rng(0)
    host_points = rng.uniform(-50.0, 50.0, (n, 3)).astype(np.float32)
    points = wp.array(host_points, dtype=wp.vec3, device=device)
    values = wp.empty(n, dtype=float, device=device)
    gradients = wp.empty(n, dtype=wp.vec3, device=device)
    noise = pw.Noise(octaves=octaves, frequency=0.1)
    prm = noise_params(noise, device)

    def launch(kernel, inputs, outputs):
        return lambda: wp.launch(kernel, n, inputs=inputs, outputs=outputs, device=device)

    values_kernel, gradients_kernel = sample_kernels(*specialization(prm))
    generic_values, generic_gradients = sample_kernels(None, None)
    rows = []  # (label, seconds, baseline label)
    value_only = timed(launch(values_kernel, [points, prm], [values]), device, repeat)
    rows.append(("value only", value_only))
    rows.append(("value + analytic gradient", timed(launch(gradients_kernel, [points, prm], [values, gradients]), device, repeat)))
    # The version before kernels were specialised by fractal type and hash.
    rows.append(("value only, generic kernel", timed(launch(generic_values, [points, prm], [values]), device, repeat)))
    rows.append(("value + gradient, generic kernel", timed(launch(generic_gradients, [points, prm], [values, gradients]), device, repeat)))
    rows.append(("value + central differences (7 samples)", timed(launch(_central_differences, [points, prm, 1e-3], [values, gradients]), device, repeat)))

    tape_points = wp.array(host_points, dtype=wp.vec3, device=device, requires_grad=True)
    tape_values = wp.zeros(n, dtype=float, device=device, requires_grad=True)
    ones = wp.ones(n, dtype=float, device=device)
    tape_kernel = fractal_value_kernel(octaves)

    def tape_gradient():
        tape = wp.Tape()
        with tape:
            wp.launch(tape_kernel, n, inputs=[tape_points, prm], outputs=[tape_values], device=device)
        tape.backward(grads={tape_values: ones})
        tape.zero()

    rows.append(("value + wp.Tape gradient (fwd + bwd)", timed(tape_gradient, device, repeat)))
    rows.append(("wp.noise value only", timed(launch(_warp_builtin_fbm, [points, octaves, 0.1], [values]), device, repeat)))

    extra = []
    if wp.get_device(device).is_cpu:
        threads = cpu_threads()
        extra.append((f"value only, {threads} cores (sample)", timed(lambda: pw.sample(points, noise, gradient=False), device, repeat)))
        extra.append((f"value + analytic gradient, {threads} cores (sample)", timed(lambda: pw.sample(points, noise), device, repeat)))
        try:
            import pyfastnoiselite.pyfastnoiselite as fnl

            gen = fnl.FastNoiseLite(1337)
            gen.noise_type = fnl.NoiseType.NoiseType_Perlin
            gen.fractal_type = fnl.FractalType.FractalType_FBm
            gen.fractal_octaves = octaves
            gen.frequency = 0.1
            coords = np.ascontiguousarray(host_points.T)
            extra.append(("FastNoiseLite value only, 1 core", timed(lambda: gen.gen_from_coords(coords), device, repeat)))
        except ImportError:
            extra.append(("FastNoiseLite (pip install pyfastnoiselite)", float("nan")))
    return value_only, rows, extra


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=1_000_000)
    parser.add_argument("--octaves", type=int, default=6)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--device", nargs="*", default=None, help="default: cpu and every CUDA device")
    args = parser.parse_args(argv)
    wp.config.log_level = wp.LOG_WARNING  # no banner, no module-load lines
    wp.init()
    devices = args.device or [str(d) for d in wp.get_devices()]

    print(f"# perlin_warp noise benchmark, {time.strftime('%Y-%m-%d')}, warp {wp.__version__}, {platform.processor() or platform.machine()}")
    print(f"# {args.points:,} points x {args.octaves} octaves; median of {args.repeat}")
    for device in devices:
        name = wp.get_device(device).name
        value_only, rows, extra = run_device(device, args.points, args.octaves, args.repeat)
        print(f"\n## {device} ({name}){', one core per row unless noted' if device == 'cpu' else ''}\n")
        print(f"| {'method':<46} | {'M points/s':>10} | {'ms':>9} | {'x value-only':>12} |")
        print(f"|{'-' * 48}|{'-' * 12}:|{'-' * 10}:|{'-' * 13}:|")
        for label, seconds in rows + extra:
            rate = args.points / seconds / 1e6
            print(f"| {label:<46} | {rate:>10.2f} | {seconds * 1e3:>9.2f} | {seconds / value_only:>12.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
