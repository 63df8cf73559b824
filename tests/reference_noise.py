"""Independent float64 transcription of the noise definitions, for the tests.

Written from the specifications (Ken Perlin's 2002 Java ``ImprovedNoise`` and
the module docstrings of ``perlin_warp.noise`` / ``perlin_warp.fractal``), in
vectorised numpy and sharing no code with the package: the permutation table
and the gradient rule are typed in again here on purpose.
"""

import numpy as np

# Perlin's permutation, as printed in ImprovedNoise.java.
PERM = np.array([
    151, 160, 137, 91, 90, 15, 131, 13, 201, 95, 96, 53, 194, 233, 7, 225, 140, 36, 103, 30, 69, 142,
    8, 99, 37, 240, 21, 10, 23, 190, 6, 148, 247, 120, 234, 75, 0, 26, 197, 62, 94, 252, 219, 203, 117,
    35, 11, 32, 57, 177, 33, 88, 237, 149, 56, 87, 174, 20, 125, 136, 171, 168, 68, 175, 74, 165, 71,
    134, 139, 48, 27, 166, 77, 146, 158, 231, 83, 111, 229, 122, 60, 211, 133, 230, 220, 105, 92, 41,
    55, 46, 245, 40, 244, 102, 143, 54, 65, 25, 63, 161, 1, 216, 80, 73, 209, 76, 132, 187, 208, 89,
    18, 169, 200, 196, 135, 130, 116, 188, 159, 86, 164, 100, 109, 198, 173, 186, 3, 64, 52, 217, 226,
    250, 124, 123, 5, 202, 38, 147, 118, 126, 255, 82, 85, 212, 207, 206, 59, 227, 47, 16, 58, 17, 182,
    189, 28, 42, 223, 183, 170, 213, 119, 248, 152, 2, 44, 154, 163, 70, 221, 153, 101, 155, 167, 43,
    172, 9, 129, 22, 39, 253, 19, 98, 108, 110, 79, 113, 224, 232, 178, 185, 112, 104, 218, 246, 97,
    228, 251, 34, 242, 193, 238, 210, 144, 12, 191, 179, 162, 241, 81, 51, 145, 235, 249, 14, 239,
    107, 49, 192, 214, 31, 181, 199, 106, 157, 184, 84, 204, 176, 115, 121, 50, 45, 127, 4, 150, 254,
    138, 236, 205, 93, 222, 114, 67, 29, 24, 72, 243, 141, 128, 195, 78, 66, 215, 61, 156, 180,
], dtype=np.int64)
P = np.concatenate([PERM, PERM])

M32 = np.uint64(0xFFFFFFFF)


def fade(t):
    return t * t * t * (t * (t * 6 - 15) + 10)


def grad(h, x, y, z):
    """Perlin's grad(): the case analysis itself, not a table."""
    h = h & 15
    u = np.where(h < 8, x, y)
    v = np.where(h < 4, y, np.where((h == 12) | (h == 14), x, z))
    return np.where(h & 1, -u, u) + np.where(h & 2, -v, v)


def _u32(a):
    return np.asarray(a, dtype=np.int64).astype(np.uint64) & M32


def mix32(h):
    h = _u32(h)
    h ^= h >> np.uint64(16)
    h = (h * np.uint64(0x7FEB352D)) & M32
    h ^= h >> np.uint64(15)
    h = (h * np.uint64(0x846CA68B)) & M32
    h ^= h >> np.uint64(16)
    return h


def seeded_hash(x, y, z, seed):
    """Gradient index of corner (x, y, z): mix32(x*K1 ^ y*K2 ^ z*K3 ^ seed) >> 28."""
    hx = (_u32(x) * np.uint64(73856093)) & M32
    hy = (_u32(y) * np.uint64(19349663)) & M32
    hz = (_u32(z) * np.uint64(83492791)) & M32
    return (mix32(hx ^ hy ^ hz ^ _u32(seed)) >> np.uint64(28)).astype(np.int64)


def perlin(p, seed=None, period=(0, 0, 0)):
    """Improved noise at lattice points p (n, 3), float64.

    ``seed=None``: Perlin's table; else the seeded hash with this uint32 seed.
    ``period``: lattice period per axis, 0 = none.
    """
    p = np.asarray(p, dtype=np.float64)
    fl = np.floor(p)
    cell = fl.astype(np.int64)
    f = p - fl

    def wrap(i, axis):
        return i % period[axis] if period[axis] > 0 else i

    total = np.zeros(len(p))
    weights = fade(f)
    for cx in (0, 1):
        for cy in (0, 1):
            for cz in (0, 1):
                ix = wrap(cell[:, 0] + cx, 0)
                iy = wrap(cell[:, 1] + cy, 1)
                iz = wrap(cell[:, 2] + cz, 2)
                if seed is None:
                    h = P[P[P[ix & 255] + (iy & 255)] + (iz & 255)]
                else:
                    h = seeded_hash(ix, iy, iz, seed)
                d = grad(h, f[:, 0] - cx, f[:, 1] - cy, f[:, 2] - cz)
                w = (
                    np.where(cx, weights[:, 0], 1 - weights[:, 0])
                    * np.where(cy, weights[:, 1], 1 - weights[:, 1])
                    * np.where(cz, weights[:, 2], 1 - weights[:, 2])
                )
                total += w * d
    return total


def perlin_java(x, y, z):
    """Line-by-line transcription of ImprovedNoise.noise() for one point."""
    import math

    X, Y, Z = math.floor(x) & 255, math.floor(y) & 255, math.floor(z) & 255
    x, y, z = x - math.floor(x), y - math.floor(y), z - math.floor(z)
    u, v, w = fade(x), fade(y), fade(z)
    A = P[X] + Y
    AA = P[A] + Z
    AB = P[A + 1] + Z
    B = P[X + 1] + Y
    BA = P[B] + Z
    BB = P[B + 1] + Z

    def g(h, a, b, c):
        return float(grad(np.int64(h), a, b, c))

    def lerp(t, a, b):
        return a + t * (b - a)

    return lerp(
        w,
        lerp(v, lerp(u, g(P[AA], x, y, z), g(P[BA], x - 1, y, z)), lerp(u, g(P[AB], x, y - 1, z), g(P[BB], x - 1, y - 1, z))),
        lerp(
            v,
            lerp(u, g(P[AA + 1], x, y, z - 1), g(P[BA + 1], x - 1, y, z - 1)),
            lerp(u, g(P[AB + 1], x, y - 1, z - 1), g(P[BB + 1], x - 1, y - 1, z - 1)),
        ),
    )


def fractal(x, noise, channel=0, details=False):
    """The fractal sum of a perlin_warp.Noise at points x, float64 (all options: see reference_fields)."""
    import reference_fields  # it builds on this module

    return reference_fields.fractal(x, noise, channel=channel, details=details)


def central_gradient(func, x, h=1e-5):
    """Central differences of func at points x (n, 3), float64."""
    x = np.asarray(x, dtype=np.float64)
    g = np.empty_like(x)
    for a in range(3):
        e = np.zeros(3)
        e[a] = h
        g[:, a] = (func(x + e) - func(x - e)) / (2 * h)
    return g
