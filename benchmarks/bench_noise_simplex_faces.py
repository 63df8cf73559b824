"""How much simplex noise jumps across simplex faces, for Gustavson's radius (0.6) and the continuous one (0.5).

    python benchmarks/bench_noise_simplex_faces.py [--faces 200000] [--device cpu]

A corner contributes ``t^4 (g . d)`` with ``t = r^2 - |d|^2``; with
``r^2 = 0.6`` its sphere of influence reaches past the simplices that have
the corner, and the contribution is cut off where the point crosses into one
that does not. This script samples random points on simplex faces (the
planes ``a_i = a_j`` and ``a_i = 0`` in skewed cell coordinates), evaluates
``Noise(basis="simplex")`` (``seed=None``: r^2 = 0.6, scale 32) and
``Noise(basis="simplex", seed=1)`` (r^2 = 0.5) at ``p +- eps n`` (``n`` the
face normal) with perlin_warp's own value, gradient and Hessian, and removes
the smooth part:

    value jump    = v+ - v- - s . (g+ + g-) / 2
    gradient jump = (g+ - H+ s / 2) - (g- + H- s / 2)

with ``s`` the step between the two float32 points (for a continuous field
what is left is O(eps^3) and rounding). It also reports what a
gradient jump does to a height field displaced by the default amplitude
(0.2 feature sizes): the angle between the analytic normals on both sides.
One octave at frequency 1 (lattice units).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np
import warp as wp

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import perlin_warp as pw  # noqa: E402

F3, G3 = 1.0 / 3.0, 1.0 / 6.0


def face_points(n: int, rng) -> tuple[np.ndarray, np.ndarray]:
    """``n`` random points on simplex faces and the faces' unit normals (unskewed space)."""
    a = rng.random((n, 3))
    cells = rng.integers(-20, 20, (n, 3))
    kind = rng.integers(0, 6, n)
    normals = np.zeros((n, 3))
    # Faces between the six simplices of a cube: a_i = a_j; normal (e_i - e_j) (S^T keeps it).
    for k, (i, j) in enumerate([(0, 1), (0, 2), (1, 2)]):
        sel = kind == k
        a[sel, j] = a[sel, i]
        normals[sel, i], normals[sel, j] = 1.0, -1.0
    # Cube faces a_i = 0; normal S^T e_i = e_i + F3 (1, 1, 1).
    for i in range(3):
        sel = kind == 3 + i
        a[sel, i] = 0.0
        normals[sel] = F3
        normals[sel, i] += 1.0
    skewed = cells + a
    points = skewed - G3 * skewed.sum(axis=1, keepdims=True)
    return points, normals / np.linalg.norm(normals, axis=1, keepdims=True)


def jumps(noise: pw.Noise, points, normals, eps: float, device):
    # The float32 points the kernels see, and the step between them as it really is.
    lo = (points - eps * normals).astype(np.float32)
    hi = (points + eps * normals).astype(np.float32)
    step = hi.astype(np.float64) - lo
    v_lo, g_lo, h_lo = (r.astype(np.float64) for r in pw.sample(lo, noise, hessian=True, device=device))
    v_hi, g_hi, h_hi = (r.astype(np.float64) for r in pw.sample(hi, noise, hessian=True, device=device))
    value = np.abs(v_hi - v_lo - 0.5 * np.einsum("ni,ni->n", step, g_hi + g_lo))
    # Each side's gradient extrapolated to the face.
    g_lo_face = g_lo + 0.5 * np.einsum("nij,nj->ni", h_lo, step)
    g_hi_face = g_hi - 0.5 * np.einsum("nij,nj->ni", h_hi, step)
    gradient = np.linalg.norm(g_hi_face - g_lo_face, axis=1)
    # Height field z = A h(x, y) with A = 0.2 wavelengths: normal ~ (-A h_x, -A h_y, 1) (frequency 1).
    n_lo = np.stack([-0.2 * g_lo_face[:, 0], -0.2 * g_lo_face[:, 1], np.ones(len(g_lo))], axis=1)
    n_hi = np.stack([-0.2 * g_hi_face[:, 0], -0.2 * g_hi_face[:, 1], np.ones(len(g_hi))], axis=1)
    cos = np.einsum("ni,ni->n", n_lo, n_hi) / np.linalg.norm(n_lo, axis=1) / np.linalg.norm(n_hi, axis=1)
    angle = np.degrees(np.arccos(np.clip(cos, -1, 1)))
    return value, gradient, angle, np.abs(np.concatenate([g_lo, g_hi])).max()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--faces", type=int, default=200_000)
    parser.add_argument("--eps", type=float, default=1e-4)
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args(argv)
    wp.config.log_level = wp.LOG_WARNING
    wp.init()
    rng = np.random.default_rng(0)
    points, normals = face_points(args.faces, rng)
    print(f"# simplex-face jumps, {time.strftime('%Y-%m-%d')}, {args.faces:,} face points, eps {args.eps:g}, one octave, lattice units")
    print(f"\n| {'noise':<36} | {'value max':>9} | {'value p99':>9} | {'grad max':>8} | {'grad p99':>8} | {'max |grad|':>10} | {'normal max':>10} | {'normal p99':>10} |")
    print(f"|{'-' * 38}|{'-' * 10}:|{'-' * 10}:|{'-' * 9}:|{'-' * 9}:|{'-' * 11}:|{'-' * 11}:|{'-' * 11}:|")
    for label, noise in (("seed=None (Gustavson, r^2 = 0.6)", pw.Noise(basis="simplex")), ("seed=1 (continuous, r^2 = 0.5)", pw.Noise(basis="simplex", seed=1))):
        value, gradient, angle, top = jumps(noise, points, normals, args.eps, args.device)
        print(
            f"| {label:<36} | {value.max():>9.2e} | {np.percentile(value, 99):>9.2e} | {gradient.max():>8.2e} | "
            f"{np.percentile(gradient, 99):>8.2e} | {top:>10.2f} | {angle.max():>9.2f}° | {np.percentile(angle, 99):>9.2f}° |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
