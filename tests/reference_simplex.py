"""Independent float64 transcriptions of 3D simplex noise, for the tests.

Written from the published algorithm (Perlin's simplex noise as given in
Stefan Gustavson's "Simplex noise demystified", 2005, and his public-domain
``SimplexNoise.java``, 2012) and, for the seeded variant, from the
specification in ``perlin_warp/simplex.py``'s docstring, sharing no code
with the package:

* :func:`simplex_java`: a line-by-line transcription of the Java ``noise(x, y,
  z)`` (scalar; its own skew, ``fastfloor``, decision tree, ``permMod12``).
* :func:`simplex`: the same algorithm vectorised in numpy, with the seeded
  hash and the radius/scale choice, plus its analytic gradient written per
  corner from ``n_c = t^4 (g . d)``.
"""

import numpy as np
from reference_noise import PERM, mix32

# Gustavson's grad3, as printed in SimplexNoise.java.
GRAD3 = np.array(
    [[1, 1, 0], [-1, 1, 0], [1, -1, 0], [-1, -1, 0], [1, 0, 1], [-1, 0, 1], [1, 0, -1], [-1, 0, -1],
     [0, 1, 1], [0, -1, 1], [0, 1, -1], [0, -1, -1]],
    dtype=np.float64,
)  # fmt: skip
PERM512 = np.concatenate([PERM, PERM])
PERM_MOD12 = PERM512 % 12

F3 = 1.0 / 3.0
G3 = 1.0 / 6.0
# The seeded hash's radius and scale, as the library documents them.
CONTINUOUS_RADIUS2 = 0.5
CONTINUOUS_SCALE = 76.88075003182


def _fastfloor(x):
    xi = int(x)
    return xi - 1 if x < xi else xi


def simplex_java(xin, yin, zin):
    """SimplexNoise.noise(double xin, double yin, double zin), transcribed line by line."""
    s = (xin + yin + zin) * F3
    i = _fastfloor(xin + s)
    j = _fastfloor(yin + s)
    k = _fastfloor(zin + s)
    t = (i + j + k) * G3
    X0 = i - t
    Y0 = j - t
    Z0 = k - t
    x0 = xin - X0
    y0 = yin - Y0
    z0 = zin - Z0
    if x0 >= y0:
        if y0 >= z0:
            i1, j1, k1, i2, j2, k2 = 1, 0, 0, 1, 1, 0
        elif x0 >= z0:
            i1, j1, k1, i2, j2, k2 = 1, 0, 0, 1, 0, 1
        else:
            i1, j1, k1, i2, j2, k2 = 0, 0, 1, 1, 0, 1
    else:
        if y0 < z0:
            i1, j1, k1, i2, j2, k2 = 0, 0, 1, 0, 1, 1
        elif x0 < z0:
            i1, j1, k1, i2, j2, k2 = 0, 1, 0, 0, 1, 1
        else:
            i1, j1, k1, i2, j2, k2 = 0, 1, 0, 1, 1, 0
    x1 = x0 - i1 + G3
    y1 = y0 - j1 + G3
    z1 = z0 - k1 + G3
    x2 = x0 - i2 + 2.0 * G3
    y2 = y0 - j2 + 2.0 * G3
    z2 = z0 - k2 + 2.0 * G3
    x3 = x0 - 1.0 + 3.0 * G3
    y3 = y0 - 1.0 + 3.0 * G3
    z3 = z0 - 1.0 + 3.0 * G3
    ii = i & 255
    jj = j & 255
    kk = k & 255
    gi0 = PERM_MOD12[ii + PERM512[jj + PERM512[kk]]]
    gi1 = PERM_MOD12[ii + i1 + PERM512[jj + j1 + PERM512[kk + k1]]]
    gi2 = PERM_MOD12[ii + i2 + PERM512[jj + j2 + PERM512[kk + k2]]]
    gi3 = PERM_MOD12[ii + 1 + PERM512[jj + 1 + PERM512[kk + 1]]]

    def corner(gi, x, y, z):
        t = 0.6 - x * x - y * y - z * z
        if t < 0:
            return 0.0
        t *= t
        g = GRAD3[gi]
        return t * t * (g[0] * x + g[1] * y + g[2] * z)

    return 32.0 * (corner(gi0, x0, y0, z0) + corner(gi1, x1, y1, z1) + corner(gi2, x2, y2, z2) + corner(gi3, x3, y3, z3))


def _seeded_gradient_index(i, j, k, seed):
    """mix32(i*73856093 ^ j*19349663 ^ k*83492791 ^ seed), mapped to 0..11 by (h >> 8) * 12 >> 24."""
    m = np.uint64(0xFFFFFFFF)

    def u32(a):
        return np.asarray(a, dtype=np.int64).astype(np.uint64) & m

    h = ((u32(i) * np.uint64(73856093)) & m) ^ ((u32(j) * np.uint64(19349663)) & m) ^ ((u32(k) * np.uint64(83492791)) & m)
    h = mix32(h ^ u32(seed))
    return (((h >> np.uint64(8)) * np.uint64(12)) >> np.uint64(24)).astype(np.int64)


def simplex_corners(p):
    """For points p (n, 3): the cell (n, 3) int, the corner steps (4, n, 3) int and offsets (4, n, 3) float64."""
    p = np.asarray(p, dtype=np.float64)
    s = p.sum(axis=1, keepdims=True) * F3
    cell = np.floor(p + s).astype(np.int64)
    t = cell.sum(axis=1, keepdims=True) * G3
    d0 = p - (cell - t)
    x0, y0, z0 = d0[:, 0], d0[:, 1], d0[:, 2]
    # Gustavson's decision tree, branch by branch.
    e1 = np.zeros_like(cell)
    e2 = np.zeros_like(cell)
    branches = [
        ((x0 >= y0) & (y0 >= z0), (1, 0, 0), (1, 1, 0)),
        ((x0 >= y0) & (y0 < z0) & (x0 >= z0), (1, 0, 0), (1, 0, 1)),
        ((x0 >= y0) & (y0 < z0) & (x0 < z0), (0, 0, 1), (1, 0, 1)),
        ((x0 < y0) & (y0 < z0), (0, 0, 1), (0, 1, 1)),
        ((x0 < y0) & (y0 >= z0) & (x0 < z0), (0, 1, 0), (0, 1, 1)),
        ((x0 < y0) & (y0 >= z0) & (x0 >= z0), (0, 1, 0), (1, 1, 0)),
    ]
    for mask, a, b in branches:
        e1[mask] = a
        e2[mask] = b
    steps = np.stack([np.zeros_like(cell), e1, e2, np.ones_like(cell)])
    offsets = np.stack([d0 - steps[c] + c * G3 for c in range(4)])
    return cell, steps, offsets


def simplex(p, seed=None, gradient=False):
    """Simplex noise at points p (n, 3), float64 (and its analytic gradient).

    ``seed=None``: Gustavson's table, ``r^2 = 0.6``, scale 32. Else the seeded
    hash with this uint32 seed, ``r^2 = 0.5`` and ``CONTINUOUS_SCALE``.
    """
    cell, steps, offsets = simplex_corners(p)
    if seed is None:
        r2, scale = 0.6, 32.0
    else:
        r2, scale = CONTINUOUS_RADIUS2, CONTINUOUS_SCALE
    value = np.zeros(len(cell))
    grad = np.zeros((len(cell), 3))
    for c in range(4):
        corner = cell + steps[c]
        if seed is None:
            ii, jj, kk = (corner[:, a] & 255 for a in range(3))
            gi = PERM_MOD12[ii + PERM512[jj + PERM512[kk]]]
        else:
            gi = _seeded_gradient_index(corner[:, 0], corner[:, 1], corner[:, 2], seed)
        g = GRAD3[gi]
        d = offsets[c]
        t = np.maximum(r2 - (d * d).sum(axis=1), 0.0)
        s = (g * d).sum(axis=1)
        value += t**4 * s
        grad += t[:, None] ** 4 * g - (8 * t**3 * s)[:, None] * d
    if gradient:
        return scale * value, scale * grad
    return scale * value


def face_distance(p):
    """Distance (in skewed coordinates) from each point to the nearest simplex face: where the noise may jump."""
    p = np.asarray(p, dtype=np.float64)
    skewed = p + p.sum(axis=1, keepdims=True) * F3
    a = skewed - np.floor(skewed)
    to_cell = np.minimum(a, 1 - a).min(axis=1)
    to_split = np.minimum.reduce([np.abs(a[:, 0] - a[:, 1]), np.abs(a[:, 0] - a[:, 2]), np.abs(a[:, 1] - a[:, 2])])
    return np.minimum(to_cell, to_split)


def largest_value(r2, rng, samples=200_000):
    """A lower bound of the largest |value| any gradient choice gives (unscaled), by a refined random search.

    A corner's best gradient makes ``g . d`` the sum of the two largest
    ``|d_a|``, independently of the other corners.
    """

    def best(a):
        d = simplex_corners(a - a.sum(axis=1, keepdims=True) * G3)[2]
        t = np.maximum(r2 - (d * d).sum(axis=2), 0.0)
        top2 = np.sort(np.abs(d), axis=2)[:, :, 1:].sum(axis=2)
        return (t**4 * top2).sum(axis=0)

    # Points given by their skewed position a in the unit cell (unskewed: a - G3 sum(a)).
    a = rng.random((samples, 3))
    v = best(a)
    top = a[np.argmax(v)]
    value = v.max()
    for scale in (1e-2, 1e-3, 1e-4, 1e-5, 1e-6):
        for _ in range(3):
            cand = np.clip(top + rng.normal(0, scale, (20000, 3)), 0, 1 - 1e-12)
            v = best(cand)
            if v.max() > value:
                value, top = v.max(), cand[np.argmax(v)]
    return value

