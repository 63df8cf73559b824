"""The noise vocabulary's cost, side by side in one run: simplex, warp, erosion, Hessians, curl vs Perlin value+gradient.

    python benchmarks/bench_noise_vocabulary.py [--points 1000000] [--octaves 6] [--device cpu cuda:0]

Every row is one launch of the library's own specialised kernel over points
resident on the device (no host copies), one CPU core (Warp's CPU backend
runs a launch on one thread; ``sample()`` would split it across cores, which
these rows leave out so the ratios compare like with like). The baseline is
6-octave Perlin fBm, value + gradient (``sample()``'s default). Timing:
the rows take turns, one launch each per round, for --repeat rounds after a
warm-up (synchronised per launch), and each row reports its fastest round:
on a shared machine the minimum is what the kernel costs, the rest is other
people's work. Compile times
are those of the first launch of each kernel module in this process (cached
modules load in milliseconds: run with an empty ``WARP_CACHE_PATH`` to see
cold compiles).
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
from perlin_warp._noise_struct import noise_params  # noqa: E402
from perlin_warp._specialize import specialization  # noqa: E402
from perlin_warp.curl import curl_kernels  # noqa: E402
from perlin_warp.sample import sample_hessian_kernel, sample_kernels  # noqa: E402


def cases(octaves: int):
    """(label, noise, what): what is 'value', 'gradient', 'hessian', 'curl' or 'curl+jacobian'."""
    perlin = pw.Noise(octaves=octaves, frequency=0.1, seed=1)
    simplex = pw.Noise(octaves=octaves, frequency=0.1, seed=1, basis="simplex")
    return [
        ("Perlin value + gradient (baseline)", perlin, "gradient"),
        ("Perlin value only", perlin, "value"),
        ("simplex value + gradient", simplex, "gradient"),
        ("simplex value only", simplex, "value"),
        ("simplex, seed=None (Gustavson), value + gradient", pw.Noise(octaves=octaves, frequency=0.1, basis="simplex"), "gradient"),
        ("Perlin, seed=None (Perlin's table), value + gradient", pw.Noise(octaves=octaves, frequency=0.1), "gradient"),
        ("Perlin value + gradient + Hessian", perlin, "hessian"),
        ("simplex value + gradient + Hessian", simplex, "hessian"),
        ("erosion (Perlin) value + gradient", pw.Noise(octaves=octaves, frequency=0.1, seed=1, fractal="erosion"), "gradient"),
        ("erosion (simplex) value + gradient", pw.Noise(octaves=octaves, frequency=0.1, seed=1, fractal="erosion", basis="simplex"), "gradient"),
        ("erosion (Perlin) + Hessian", pw.Noise(octaves=octaves, frequency=0.1, seed=1, fractal="erosion"), "hessian"),
        (f"warp, {octaves}-octave warp fields, value + gradient", pw.Noise(octaves=octaves, frequency=0.1, seed=1, warp=1.0), "gradient"),
        ("warp, 2-octave warp fields, value + gradient", pw.Noise(octaves=octaves, frequency=0.1, seed=1, warp=1.0, warp_octaves=2), "gradient"),
        ("warp, 2-octave warp fields, + Hessian", pw.Noise(octaves=octaves, frequency=0.1, seed=1, warp=1.0, warp_octaves=2), "hessian"),
        ("curl (3 Perlin channels), vectors", perlin, "curl"),
        ("curl (3 Perlin channels), vectors + Jacobian", perlin, "curl+jacobian"),
        ("curl (3 simplex channels), vectors", simplex, "curl"),
    ]


def kernel_and_outputs(noise, what, prm, n, device):
    kind, seeded = specialization(prm)
    vec = lambda: wp.empty(n, dtype=wp.vec3, device=device)  # noqa: E731
    mat = lambda: wp.empty(n, dtype=wp.mat33, device=device)  # noqa: E731
    values = wp.empty(n, dtype=float, device=device)
    if what == "value":
        return sample_kernels(kind, seeded)[0], [values]
    if what == "gradient":
        return sample_kernels(kind, seeded)[1], [values, vec()]
    if what == "hessian":
        return sample_hessian_kernel(kind, seeded), [values, vec(), mat()]
    if what == "curl":
        return curl_kernels(kind, False), [vec()]
    return curl_kernels(kind, True), [vec(), mat()]


def run_device(device: str, n: int, octaves: int, repeat: int):
    rng = np.random.default_rng(0)
    points = wp.array(rng.uniform(-50.0, 50.0, (n, 3)).astype(np.float32), dtype=wp.vec3, device=device)
    launches, loads = [], []
    for label, noise, what in cases(octaves):
        prm = noise_params(noise, device)
        kernel, outputs = kernel_and_outputs(noise, what, prm, n, device)
        start = time.perf_counter()
        wp.load_module(kernel.module, device=device)
        loads.append(time.perf_counter() - start)
        launch = lambda kernel=kernel, prm=prm, outputs=outputs: wp.launch(kernel, n, inputs=[points, prm], outputs=outputs, device=device)  # noqa: E731
        launch()  # warm-up
        launches.append((label, launch))
    wp.synchronize_device(device)
    best = [float("inf")] * len(launches)
    for _ in range(repeat):
        for i, (_, launch) in enumerate(launches):
            start = time.perf_counter()
            launch()
            wp.synchronize_device(device)
            best[i] = min(best[i], time.perf_counter() - start)
    return [(label, seconds, load) for (label, _), seconds, load in zip(launches, best, loads)]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=1_000_000)
    parser.add_argument("--octaves", type=int, default=6)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--device", nargs="*", default=None, help="default: cpu and every CUDA device")
    args = parser.parse_args(argv)
    wp.config.log_level = wp.LOG_WARNING
    wp.init()
    devices = args.device or [str(d) for d in wp.get_devices()]
    print(f"# perlin_warp noise vocabulary, {time.strftime('%Y-%m-%d')}, warp {wp.__version__}, {platform.processor() or platform.machine()}")
    print(f"# {args.points:,} points x {args.octaves} octaves (seeded hash unless noted); fastest of {args.repeat} interleaved rounds; one launch, one CPU core")
    for device in devices:
        rows = run_device(device, args.points, args.octaves, args.repeat)
        baseline = rows[0][1]
        print(f"\n## {device} ({wp.get_device(device).name})\n")
        print(f"| {'kernel':<52} | {'M points/s':>10} | {'ms':>9} | {'x baseline':>10} | {'first load s':>12} |")
        print(f"|{'-' * 54}|{'-' * 11}:|{'-' * 10}:|{'-' * 11}:|{'-' * 13}:|")
        for label, seconds, load in rows:
            print(f"| {label:<52} | {args.points / seconds / 1e6:>10.2f} | {seconds * 1e3:>9.2f} | {seconds / baseline:>10.2f} | {load:>12.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
