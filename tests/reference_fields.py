"""Independent float64 transcription of the noise fields (every Noise option), for the tests.

Written from the definitions in the docstrings of ``perlin_warp.octaves``,
``perlin_warp.domain_warp`` and ``perlin_warp.fractal`` (seeds, octave
shifts, the four fractal sums, the warp, the curl's potential), in
vectorised numpy on top of ``reference_noise`` (Perlin) and
``reference_simplex``, sharing no code with the package. Derivatives here
come from the definitions' own formulas only where a sum needs one (each
octave's gradient for erosion, written per corner); tests compare the
library's derivatives with central differences of these values.
"""

import numpy as np
import reference_noise as ref
import reference_simplex as rs

OCTAVE_SHIFT = np.array([3.14159265, 2.71828183, 1.41421356])
OCTAVE_SEED_STEP = 0x9E3779B9
CHANNEL_SEED_STEP = 0x9E3779B9
WARP_SEED_STEP = 0x85EBCA6B


def field_seed(noise, channel=0):
    """The field's uint32 seed, or None for Perlin's reference table (no seed, channel 0)."""
    if noise.seed is None and channel == 0:
        return None
    return ((0 if noise.seed is None else noise.seed) + channel * CHANNEL_SEED_STEP) % 2**32


def octave_seed(seed, k):
    return None if seed is None else int(ref.mix32((seed + k * OCTAVE_SEED_STEP) % 2**32))


def perlin_gradient(p, seed=None, period=(0, 0, 0)):
    """Improved noise and its gradient at lattice points p (n, 3), by the product rule over the 8 corners."""
    p = np.asarray(p, dtype=np.float64)
    cell = np.floor(p).astype(np.int64)
    f = p - cell
    s = ref.fade(f)
    ds = 30 * f**2 * (f - 1) ** 2
    value = np.zeros(len(p))
    grad = np.zeros((len(p), 3))
    for corner in np.ndindex(2, 2, 2):
        c = np.array(corner)
        idx = [(cell[:, a] + c[a]) % period[a] if period[a] > 0 else cell[:, a] + c[a] for a in range(3)]
        if seed is None:
            h = ref.P[ref.P[ref.P[idx[0] & 255] + (idx[1] & 255)] + (idx[2] & 255)]
        else:
            h = ref.seeded_hash(idx[0], idx[1], idx[2], seed)
        g = np.stack([ref.grad(h, 1.0, 0.0, 0.0), ref.grad(h, 0.0, 1.0, 0.0), ref.grad(h, 0.0, 0.0, 1.0)], axis=1)
        d = (g * (f - c)).sum(axis=1)
        w1 = np.where(c == 1, s, 1 - s)  # per-axis weights
        dw1 = np.where(c == 1, ds, -ds)
        weight = w1.prod(axis=1)
        value += weight * d
        grad += weight[:, None] * g
        grad[:, 0] += dw1[:, 0] * w1[:, 1] * w1[:, 2] * d
        grad[:, 1] += w1[:, 0] * dw1[:, 1] * w1[:, 2] * d
        grad[:, 2] += w1[:, 0] * w1[:, 1] * dw1[:, 2] * d
    return value, grad


def octave_noise(p, basis, seed, period, gradient=False):
    """One octave of the basis at lattice points p: value (and its lattice-unit gradient)."""
    if basis == "simplex":
        return rs.simplex(p, seed=seed, gradient=gradient)
    if gradient:
        return perlin_gradient(p, seed, period)
    return ref.perlin(p, seed, period)


def octave_sum(z, noise, fractal, seed, octaves, details=False):
    """The fractal sum of perlin_warp.octaves at world points z (offset already added), float64.

    With ``details`` also returns, per point, the smallest |n_k| over the
    octaves and the smallest distance of the ridged weight 2 r_k to its clamp
    bounds 0 and 1: where these are tiny, the function has a kink nearby.
    """
    period = np.array(noise.lattice_period, dtype=np.int64)
    growth = int(round(noise.lacunarity)) if noise.period is not None else 1
    freq, amp = noise.frequency, 1.0
    weight = np.ones(len(z))
    slope = np.zeros((len(z), 3))
    total = np.zeros(len(z))
    min_abs = np.full(len(z), np.inf)
    min_clamp = np.full(len(z), np.inf)
    for k in range(octaves):
        q = z * freq + k * OCTAVE_SHIFT
        if fractal == "erosion":
            n, g = octave_noise(q, noise.basis, octave_seed(seed, k), tuple(period), gradient=True)
            slope += g
            total += amp * n / (1 + (slope * slope).sum(axis=1))
        else:
            n = octave_noise(q, noise.basis, octave_seed(seed, k), tuple(period))
            min_abs = np.minimum(min_abs, np.abs(n))
            if fractal == "fbm":
                total += amp * n
            elif fractal == "turbulence":
                total += amp * np.abs(n)
            else:
                s = noise.ridge_offset - np.abs(n)
                r = s * s * weight
                total += amp * r
                min_clamp = np.minimum(min_clamp, np.minimum(np.abs(2 * r), np.abs(2 * r - 1)))
                weight = np.clip(2 * r, 0, 1)
        freq *= noise.lacunarity
        amp *= noise.gain
        period = period * growth
    total /= sum(noise.gain**k for k in range(octaves))
    if details:
        return total, min_abs, min_clamp
    return total


def warped(z, noise, seed):
    """``z + warp / frequency * q(z)``: the domain warp's lookup point, q three seeded fBm fields."""
    if noise.warp == 0:
        return z
    base = 0 if seed is None else seed
    q = np.stack(
        [
            octave_sum(z, noise, "fbm", int(ref.mix32((base + (m + 1) * WARP_SEED_STEP) % 2**32)), noise.warp_octave_count)
            for m in range(3)
        ],
        axis=1,
    )
    return z + noise.warp / noise.frequency * q


def fractal(x, noise, channel=0, details=False):
    """Channel ``channel`` of the noise field at world points x (n, 3), float64 (see :func:`octave_sum`)."""
    seed = field_seed(noise, channel)
    z = np.asarray(x, dtype=np.float64) + np.asarray(noise.offset)
    return octave_sum(warped(z, noise, seed), noise, noise.fractal, seed, noise.octaves, details)


def curl(x, noise, h=1e-5):
    """The curl of the potential (f_1, f_2, f_3) / frequency (channels 1..3), by float64 central differences."""
    g = [ref.central_gradient(lambda p, c=c: fractal(p, noise, channel=c), x, h) for c in (1, 2, 3)]
    return np.stack([g[2][:, 1] - g[1][:, 2], g[0][:, 2] - g[2][:, 0], g[1][:, 0] - g[0][:, 1]], axis=1) / noise.frequency


def central_hessian(func, x, h=1e-4):
    """Second central differences of func at points x (n, 3), float64: (n, 3, 3)."""
    x = np.asarray(x, dtype=np.float64)
    hess = np.empty((len(x), 3, 3))
    steps = np.eye(3) * h
    for a in range(3):
        for b in range(a, 3):
            ea, eb = steps[a], steps[b]
            hab = (func(x + ea + eb) - func(x + ea - eb) - func(x - ea + eb) + func(x - ea - eb)) / (4 * h * h)
            hess[:, a, b] = hess[:, b, a] = hab
    return hess


def lattice_face_distance(x, noise):
    """Smallest distance, in lattice cells, from x to a cell face of any octave (Perlin): where third derivatives jump."""
    z = np.asarray(x, dtype=np.float64) + np.asarray(noise.offset)
    freq = noise.frequency
    best = np.full(len(z), np.inf)
    for k in range(noise.octaves):
        q = z * freq + k * OCTAVE_SHIFT
        frac = q - np.floor(q)
        best = np.minimum(best, np.minimum(frac, 1 - frac).min(axis=1))
        freq *= noise.lacunarity
    return best


def simplex_face_distance(x, noise):
    """Smallest distance (skewed lattice units) from x to a simplex face of any octave."""
    z = np.asarray(x, dtype=np.float64) + np.asarray(noise.offset)
    freq = noise.frequency
    best = np.full(len(z), np.inf)
    for k in range(noise.octaves):
        best = np.minimum(best, rs.face_distance(z * freq + k * OCTAVE_SHIFT))
        freq *= noise.lacunarity
    return best


# Bounds of |grad n| of one octave, lattice units: what a step can change |n_k| by.
MAX_SLOPE = {"perlin": 1.5, "simplex": 7.0}


def stencil_margin(noise, world_step):
    """A world-space step as lattice cells of the finest octave at the lookup point (stretched by the warp)."""
    top_frequency = noise.frequency * noise.lacunarity ** (noise.octaves - 1)
    # |dy/dx| <= 1 + warp / frequency * |grad q| <= 1 + warp * MAX_SLOPE.
    return world_step * top_frequency * (1 + noise.warp * MAX_SLOPE[noise.basis])


def smooth_points(x, noise, margin, order=1):
    """Points around which (``margin`` lattice cells of the finest octave) the derivatives up to ``order`` exist.

    ``margin``: see :func:`stencil_margin`. Kinks of the gradient:
    ``|n_k| = 0`` and the ridged weight's clamp (turbulence, ridged), simplex
    faces of ``seed=None`` simplex noise (radius 0.6). Second-order checks
    (``order=2``) also avoid Perlin cell faces, where third derivatives jump
    (the Hessian of eroded Perlin noise jumps there; every Perlin Hessian is
    only C0 there, so differences of it converge slowly). All are measured at
    the lookup point, after the warp.
    """
    x = np.asarray(x, dtype=np.float64)
    _, min_abs, min_clamp = fractal(x, noise, details=True)
    keep = np.ones(len(x), dtype=bool)
    slope = MAX_SLOPE[noise.basis]
    if noise.fractal in ("ridged", "turbulence"):
        # 2 r_k moves by at most 4 s |dn| (r = s^2 w), s <= ridge_offset.
        keep &= (min_abs > 1.5 * slope * margin) & (min_clamp > 6 * noise.ridge_offset * slope * margin)
    offset = np.asarray(noise.offset)
    lookup = warped(x + offset, noise, field_seed(noise)) - offset
    if noise.basis == "simplex" and noise.seed is None:
        keep &= simplex_face_distance(lookup, noise) > 1.5 * margin
    if order >= 2 and noise.basis == "perlin":
        keep &= lattice_face_distance(lookup, noise) > 1.5 * margin
    return keep
