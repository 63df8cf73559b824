"""Candidate formulations of the noise kernels, timed side by side in one run (made for the GPU).

    python benchmarks/bench_noise_variants.py [--points 16000000] [--device cuda:0] [--check]

On an H100 the library's value-only fBm runs far below the arithmetic rate
(hundreds of lane-cycles per point-octave): the reference hash reads
Perlin's 512-entry permutation 14 times per octave at scattered indices, and
each corner's gradient vector comes from a 16-entry table, so a warp's loads
touch many L1 cache lines. These candidates change where the corner data
comes from, or how the gradient is blended, and nothing else:

* ``library locate (uint8 perm) + table``: the library's corner fetch
  (``locate``: reference or seeded hash; Perlin's permutation stored as bytes,
  512 B, since 2026-12-13) and its gradient table;
* ``reference-only locate``: the reference hash without the seeded branch,
  with the permutation as bytes or as int32 (2 KB: four times the cache
  lines a scattered warp load touches; the library's layout before);
* ``... + bits``: gradient vectors decoded from the 4-bit hash with shifts
  (each component is a 2-bit field of one constant), no table;
* ``seeded``: the branchless integer hash (``Noise(seed=1)``), no permutation;
* ``dual``: value and gradient carried together as vec4 through the lerps
  (dual numbers) instead of the library's separate sums.

Every variant is plain fBm in one identical octave loop (no anti-aliasing
fade, no fractal-type branches), so rows compare with each other; the
library's own kernels are listed first for reference, then (CUDA only)
the same kernels compiled with a cap on registers per thread. ``--check``
compares each variant with the library (float32 rounding only) before timing.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Any

import numpy as np
import warp as wp

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import perlin_warp as pw  # noqa: E402
from timing import timed  # noqa: E402
from perlin_warp._launch import kernel_module_options  # noqa: E402
from perlin_warp._noise_struct import noise_params  # noqa: E402
from perlin_warp._tables import GRADIENT_X, GRADIENT_Y, GRADIENT_Z, PERLIN_PERMUTATION  # noqa: E402
from perlin_warp.fractal import NoiseParams, octave_seed, octave_shift  # noqa: E402
from perlin_warp.noise import blend_value, blend_value_gradient, cell_corners, fade, fade_derivative, floor_mod, locate  # noqa: E402
from perlin_warp._specialize import specialization  # noqa: E402
from perlin_warp.sample import sample_kernels  # noqa: E402


def _two_bit_fields(components) -> int:
    # component + 1 in {0, 1, 2}, two bits per gradient index h
    return sum((c + 1) << (2 * h) for h, c in enumerate(components))


_FIELDS_X = wp.constant(wp.uint32(_two_bit_fields(GRADIENT_X)))
_FIELDS_Y = wp.constant(wp.uint32(_two_bit_fields(GRADIENT_Y)))
_FIELDS_Z = wp.constant(wp.uint32(_two_bit_fields(GRADIENT_Z)))


@wp.func
def gradient_from_bits(h: wp.uint32):
    """Perlin's gradient vector number ``h`` (0..15) without a table."""
    shift = h * wp.uint32(2)
    return wp.vec3(
        float(int((_FIELDS_X >> shift) & wp.uint32(3)) - 1),
        float(int((_FIELDS_Y >> shift) & wp.uint32(3)) - 1),
        float(int((_FIELDS_Z >> shift) & wp.uint32(3)) - 1),
    )


@wp.func
def reference_hashes(p: wp.vec3, period: wp.vec3i, perm: wp.array(dtype=Any)):
    """``locate`` for the reference hash only (no seeded branch), the permutation as bytes or int32."""
    fx = wp.floor(p[0])
    fy = wp.floor(p[1])
    fz = wp.floor(p[2])
    x0 = floor_mod(int(fx), period[0]) & 255
    y0 = floor_mod(int(fy), period[1]) & 255
    z0 = floor_mod(int(fz), period[2]) & 255
    x1 = floor_mod(int(fx) + 1, period[0]) & 255
    y1 = floor_mod(int(fy) + 1, period[1]) & 255
    z1 = floor_mod(int(fz) + 1, period[2]) & 255
    px0 = int(perm[x0])
    px1 = int(perm[x1])
    a00 = int(perm[px0 + y0])
    a10 = int(perm[px1 + y0])
    a01 = int(perm[px0 + y1])
    a11 = int(perm[px1 + y1])
    return (
        p[0] - fx,
        p[1] - fy,
        p[2] - fz,
        wp.uint32(perm[a00 + z0]) & wp.uint32(15),
        wp.uint32(perm[a10 + z0]) & wp.uint32(15),
        wp.uint32(perm[a01 + z0]) & wp.uint32(15),
        wp.uint32(perm[a11 + z0]) & wp.uint32(15),
        wp.uint32(perm[a00 + z1]) & wp.uint32(15),
        wp.uint32(perm[a10 + z1]) & wp.uint32(15),
        wp.uint32(perm[a01 + z1]) & wp.uint32(15),
        wp.uint32(perm[a11 + z1]) & wp.uint32(15),
    )


@wp.func
def corners_library(
    p: wp.vec3, period: wp.vec3i, seed: wp.uint32, seeded: int, prm: NoiseParams, perm32: wp.array(dtype=int)
):
    return cell_corners(p, period, seed, seeded, prm.perm, prm.gradients)


@wp.func
def corners_library_bits(
    p: wp.vec3, period: wp.vec3i, seed: wp.uint32, seeded: int, prm: NoiseParams, perm32: wp.array(dtype=int)
):
    x0, y0, z0, h000, h100, h010, h110, h001, h101, h011, h111 = locate(p, period, seed, seeded, prm.perm)
    return (
        x0, y0, z0,
        gradient_from_bits(h000), gradient_from_bits(h100), gradient_from_bits(h010), gradient_from_bits(h110),
        gradient_from_bits(h001), gradient_from_bits(h101), gradient_from_bits(h011), gradient_from_bits(h111),
    )  # fmt: skip


@wp.func
def corners_int32_bits(
    p: wp.vec3, period: wp.vec3i, seed: wp.uint32, seeded: int, prm: NoiseParams, perm32: wp.array(dtype=int)
):
    x0, y0, z0, h000, h100, h010, h110, h001, h101, h011, h111 = reference_hashes(p, period, perm32)
    return (
        x0, y0, z0,
        gradient_from_bits(h000), gradient_from_bits(h100), gradient_from_bits(h010), gradient_from_bits(h110),
        gradient_from_bits(h001), gradient_from_bits(h101), gradient_from_bits(h011), gradient_from_bits(h111),
    )  # fmt: skip


@wp.func
def corners_reference_int32(
    p: wp.vec3, period: wp.vec3i, seed: wp.uint32, seeded: int, prm: NoiseParams, perm32: wp.array(dtype=int)
):
    x0, y0, z0, h000, h100, h010, h110, h001, h101, h011, h111 = reference_hashes(p, period, perm32)
    g = prm.gradients
    return x0, y0, z0, g[int(h000)], g[int(h100)], g[int(h010)], g[int(h110)], g[int(h001)], g[int(h101)], g[int(h011)], g[int(h111)]


@wp.func
def corners_u8(
    p: wp.vec3, period: wp.vec3i, seed: wp.uint32, seeded: int, prm: NoiseParams, perm32: wp.array(dtype=int)
):
    x0, y0, z0, h000, h100, h010, h110, h001, h101, h011, h111 = reference_hashes(p, period, prm.perm)
    g = prm.gradients
    return x0, y0, z0, g[int(h000)], g[int(h100)], g[int(h010)], g[int(h110)], g[int(h001)], g[int(h101)], g[int(h011)], g[int(h111)]


@wp.func
def corners_u8_bits(
    p: wp.vec3, period: wp.vec3i, seed: wp.uint32, seeded: int, prm: NoiseParams, perm32: wp.array(dtype=int)
):
    x0, y0, z0, h000, h100, h010, h110, h001, h101, h011, h111 = reference_hashes(p, period, prm.perm)
    return (
        x0, y0, z0,
        gradient_from_bits(h000), gradient_from_bits(h100), gradient_from_bits(h010), gradient_from_bits(h110),
        gradient_from_bits(h001), gradient_from_bits(h101), gradient_from_bits(h011), gradient_from_bits(h111),
    )  # fmt: skip


@wp.func
def _corner4(g: wp.vec3, x: float, y: float, z: float):
    return wp.vec4(g[0] * x + g[1] * y + g[2] * z, g[0], g[1], g[2])


@wp.func
def _dual_lerp(a: wp.vec4, b: wp.vec4, s: float, ds: float, axis: int):
    """lerp(a, b, s(t)) of dual numbers (value, d/dx, d/dy, d/dz): a + s (b - a), plus s' (b - a).value on ``axis``."""
    k = b - a
    r = a + s * k
    r[axis] = r[axis] + ds * k[0]
    return r


@wp.func
def blend_dual(
    x0: float, y0: float, z0: float,
    g000: wp.vec3, g100: wp.vec3, g010: wp.vec3, g110: wp.vec3,
    g001: wp.vec3, g101: wp.vec3, g011: wp.vec3, g111: wp.vec3,
):  # fmt: skip
    """``blend_value_gradient`` with (value, gradient) carried as one vec4 through each lerp."""
    x1 = x0 - 1.0
    y1 = y0 - 1.0
    z1 = z0 - 1.0
    u = fade(x0)
    v = fade(y0)
    w = fade(z0)
    du = fade_derivative(x0)
    dv = fade_derivative(y0)
    dw = fade_derivative(z0)
    c000 = _corner4(g000, x0, y0, z0)
    c100 = _corner4(g100, x1, y0, z0)
    c010 = _corner4(g010, x0, y1, z0)
    c110 = _corner4(g110, x1, y1, z0)
    c001 = _corner4(g001, x0, y0, z1)
    c101 = _corner4(g101, x1, y0, z1)
    c011 = _corner4(g011, x0, y1, z1)
    c111 = _corner4(g111, x1, y1, z1)
    a00 = _dual_lerp(c000, c100, u, du, 1)
    a10 = _dual_lerp(c010, c110, u, du, 1)
    a01 = _dual_lerp(c001, c101, u, du, 1)
    a11 = _dual_lerp(c011, c111, u, du, 1)
    b0 = _dual_lerp(a00, a10, v, dv, 2)
    b1 = _dual_lerp(a01, a11, v, dv, 2)
    r = _dual_lerp(b0, b1, w, dw, 3)
    return r[0], wp.vec3(r[1], r[2], r[3])


def with_register_cap(kernel, registers: int):
    """A copy of library ``kernel`` compiled with CUDA ``__maxnreg__(registers)`` (more warps per SM, maybe spills)."""
    return wp.kernel(kernel.func, cuda_max_registers=registers, module="unique", module_options=kernel_module_options())


def _octave_loop_kernel(corners, blend, with_gradient: bool):
    """Plain fBm with these corner and blend functions; value only unless ``with_gradient``."""

    @wp.kernel(module="unique", module_options=kernel_module_options())
    def fbm(
        points_in: wp.array(dtype=wp.vec3),
        prm: NoiseParams,
        perm32: wp.array(dtype=int),
        values_out: wp.array(dtype=float),
        gradients_out: wp.array(dtype=wp.vec3),
    ):
        tid = wp.tid()
        q = points_in[tid] + prm.offset
        freq = prm.frequency
        amp = float(1.0)
        period = prm.period
        total = float(0.0)
        total_grad = wp.vec3(0.0)
        for k in range(prm.octaves):
            x0, y0, z0, g000, g100, g010, g110, g001, g101, g011, g111 = corners(
                q * freq + octave_shift(k), period, octave_seed(prm.seed, k), prm.seeded, prm, perm32
            )
            if wp.static(with_gradient):
                n, g = blend(x0, y0, z0, g000, g100, g010, g110, g001, g101, g011, g111)
                total += amp * n
                total_grad += (amp * freq) * g
            else:
                total += amp * blend_value(x0, y0, z0, g000, g100, g010, g110, g001, g101, g011, g111)
            freq *= prm.lacunarity
            amp *= prm.gain
            period = period * prm.period_growth
        values_out[tid] = total * prm.normalization
        if wp.static(with_gradient):
            gradients_out[tid] = total_grad * prm.normalization

    return fbm


# (label, corner function, blend function, seeded)
VARIANTS = [
    ("library locate (uint8 perm) + table", corners_library, blend_value_gradient, False),
    ("library locate (uint8 perm) + table, dual", corners_library, blend_dual, False),
    ("library locate (uint8 perm) + bits", corners_library_bits, blend_value_gradient, False),
    ("reference-only locate, uint8 perm + table", corners_u8, blend_value_gradient, False),
    ("reference-only locate, uint8 perm + bits", corners_u8_bits, blend_value_gradient, False),
    ("reference-only locate, int32 perm + table", corners_reference_int32, blend_value_gradient, False),
    ("reference-only locate, int32 perm + bits", corners_int32_bits, blend_value_gradient, False),
    ("seeded hash + table (library functions)", corners_library, blend_value_gradient, True),
    ("seeded hash + table, dual", corners_library, blend_dual, True),
    ("seeded hash + bits", corners_library_bits, blend_value_gradient, True),
]


# CUDA register caps tried on the library's own kernels (generic kernels uncapped:
# 72 value-only, 115 value + gradient on sm_90, cuobjdump 2026-12-13).
REGISTER_CAPS = (56, 64, 80, 96)


def run(device: str, n: int, octaves: int, repeat: int, check: bool):
    rng = np.random.default_rng(0)
    points = wp.array(rng.uniform(-50.0, 50.0, (n, 3)).astype(np.float32), dtype=wp.vec3, device=device)
    values = wp.empty(n, dtype=float, device=device)
    gradients = wp.empty(n, dtype=wp.vec3, device=device)
    perm32 = wp.array(np.array(PERLIN_PERMUTATION * 2, dtype=np.int32), dtype=int, device=device)
    params = {seeded: noise_params(pw.Noise(octaves=octaves, frequency=0.1, seed=1 if seeded else None), device) for seeded in (False, True)}

    def launch(kernel, prm, outputs):
        return lambda: wp.launch(kernel, n, inputs=[points, prm], outputs=outputs, device=device)

    rows = []
    for seeded in (False, True):
        prm = params[seeded]
        label = "seeded hash" if seeded else "reference hash"
        for specialised in (True, False):
            value_kernel, both_kernel = sample_kernels(*specialization(prm)) if specialised else sample_kernels(None, None)
            value_s = timed(launch(value_kernel, prm, [values]), device, repeat)
            both_s = timed(launch(both_kernel, prm, [values, gradients]), device, repeat)
            kind = "library kernels" if specialised else "generic kernels (before specialising)"
            rows.append((f"{kind}, {label}", value_s, both_s))

    if wp.get_device(device).is_cuda:
        for registers in REGISTER_CAPS:
            prm = params[False]
            value_kernel, both_kernel = (with_register_cap(k, registers) for k in sample_kernels(*specialization(prm)))
            value_s = timed(launch(value_kernel, prm, [values]), device, repeat)
            both_s = timed(launch(both_kernel, prm, [values, gradients]), device, repeat)
            rows.append((f"library kernels, reference, <= {registers} registers", value_s, both_s))

    reference = {}
    for seeded in (False, True):
        both_kernel = sample_kernels(*specialization(params[seeded]))[1]
        wp.launch(both_kernel, n, inputs=[points, params[seeded]], outputs=[values, gradients], device=device)
        reference[seeded] = (values.numpy().copy(), gradients.numpy().copy())
    for label, corners, blend, seeded in VARIANTS:
        value_kernel = _octave_loop_kernel(corners, blend, False)
        both_kernel = _octave_loop_kernel(corners, blend, True)
        inputs = [points, params[seeded], perm32]
        outputs = [values, gradients]
        if check:
            for kernel in (value_kernel, both_kernel):
                values.fill_(np.nan)
                gradients.fill_(np.nan)
                wp.launch(kernel, n, inputs=inputs, outputs=outputs, device=device)
                value_error = np.abs(values.numpy() - reference[seeded][0]).max()
                assert value_error < 1e-5, (label, kernel.key, value_error)
            gradient_error = np.abs(gradients.numpy() - reference[seeded][1]).max()
            assert gradient_error < 1e-4, (label, gradient_error)
        value_s = timed(lambda: wp.launch(value_kernel, n, inputs=inputs, outputs=outputs, device=device), device, repeat)
        both_s = timed(lambda: wp.launch(both_kernel, n, inputs=inputs, outputs=outputs, device=device), device, repeat)
        rows.append((label, value_s, both_s))
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=1_000_000)
    parser.add_argument("--octaves", type=int, default=6)
    parser.add_argument("--repeat", type=int, default=10)
    parser.add_argument("--device", default=None, help="default: cuda:0 if there is one, else cpu")
    parser.add_argument("--check", action="store_true", help="compare every variant with the library first")
    args = parser.parse_args(argv)
    wp.config.log_level = wp.LOG_WARNING
    wp.init()
    args.device = args.device or ("cuda:0" if wp.is_cuda_available() else "cpu")
    name = wp.get_device(args.device).name
    rows = run(args.device, args.points, args.octaves, args.repeat, args.check)
    print(f"# noise kernel variants, {time.strftime('%Y-%m-%d')}, warp {wp.__version__}, {args.device} ({name})")
    print(f"# {args.points:,} points x {args.octaves} octaves fBm; median of {args.repeat}; M = 1e6 points/s\n")
    print(f"| {'corners / blend':<54} | {'value M/s':>9} | {'value+grad M/s':>14} | {'grad / value':>12} | {'value+grad vs library':>21} |")
    print(f"|{'-' * 56}|{'-' * 10}:|{'-' * 15}:|{'-' * 13}:|{'-' * 22}:|")
    library_both = rows[0][2]
    for label, value_s, both_s in rows:
        print(
            f"| {label:<54} | {args.points / value_s / 1e6:>9.1f} | {args.points / both_s / 1e6:>14.1f} | "
            f"{both_s / value_s:>12.2f} | {library_both / both_s:>20.2f}x |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
