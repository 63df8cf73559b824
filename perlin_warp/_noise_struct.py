"""Build the device-side :class:`~perlin_warp.fractal.NoiseParams` from a :class:`~perlin_warp.Noise`."""

from __future__ import annotations

import numpy as np
import warp as wp

from ._tables import GRADIENT_X, GRADIENT_Y, GRADIENT_Z, PERLIN_PERMUTATION
from .fractal import FBM, RIDGED, TURBULENCE, NoiseParams
from .params import Noise

_FRACTAL_CODES = {"fbm": int(FBM), "ridged": int(RIDGED), "turbulence": int(TURBULENCE)}
# Perlin's permutation doubled to 512 entries and his 16 gradients; one
# read-only copy per device.
_PERMUTATION_512 = np.array(PERLIN_PERMUTATION * 2, dtype=np.uint8)
_GRADIENTS = np.array([GRADIENT_X, GRADIENT_Y, GRADIENT_Z], dtype=np.float32).T.copy()
_tables: dict = {}


def lattice_tables(device) -> tuple:
    """``(permutation, gradients)`` as Warp arrays on ``device``."""
    key = str(device)
    if key not in _tables:
        _tables[key] = (
            wp.array(_PERMUTATION_512, dtype=wp.uint8, device=device),
            wp.array(_GRADIENTS, dtype=wp.vec3, device=device),
        )
    return _tables[key]


def noise_params(noise: Noise, device, channel: int = 0, fade: tuple | None = None) -> NoiseParams:
    """The kernel argument for ``noise`` on ``device``.

    ``channel`` > 0 gives an independent field with the same statistics (the
    seeded hash with a seed derived from ``noise.seed`` and ``channel``, also
    when ``noise.seed`` is None), used for the components of vector
    displacement. ``fade = (zero, full)`` wavelengths enable the octave
    anti-aliasing fade (see :class:`~perlin_warp.fractal.NoiseParams`).
    """
    prm = NoiseParams()
    prm.frequency = noise.frequency
    prm.octaves = noise.octaves
    prm.lacunarity = noise.lacunarity
    prm.gain = noise.gain
    prm.fractal = _FRACTAL_CODES[noise.fractal]
    prm.ridge_offset = noise.ridge_offset
    prm.offset = wp.vec3(*noise.offset)
    if noise.seed is None and channel == 0:
        prm.seeded = 0
        prm.seed = wp.uint32(0)
    else:
        prm.seeded = 1
        base = 0 if noise.seed is None else noise.seed
        # Golden-ratio steps keep channel seeds far apart before the octave mix.
        prm.seed = wp.uint32((base + channel * 0x9E3779B9) % 2**32)
    prm.period = wp.vec3i(*noise.lattice_period)
    prm.period_growth = int(round(noise.lacunarity)) if noise.period is not None else 1
    prm.normalization = 1.0 / noise.amplitude_sum
    prm.fade_zero, prm.fade_full = (-1.0, 0.0) if fade is None else (float(fade[0]), float(fade[1]))
    prm.perm, prm.gradients = lattice_tables(device)
    return prm
