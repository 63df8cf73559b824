"""Build the device-side :class:`~perlin_warp.fractal.NoiseParams` from a :class:`~perlin_warp.Noise`."""

from __future__ import annotations

import numpy as np
import warp as wp

from ._launch import resolve_device
from ._tables import GRADIENT_X, GRADIENT_Y, GRADIENT_Z, PERLIN_PERMUTATION
from .octaves import EROSION, FBM, PERLIN, RIDGED, SIMPLEX, TURBULENCE, NoiseParams
from .params import Noise, check_noise

_FRACTAL_CODES = {"fbm": int(FBM), "ridged": int(RIDGED), "turbulence": int(TURBULENCE), "erosion": int(EROSION)}
_BASIS_CODES = {"perlin": int(PERLIN), "simplex": int(SIMPLEX)}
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


def fade_weights(noise: Noise, fade: tuple | None = None, octaves: int | None = None) -> list:
    """Anti-aliasing weight in [0, 1] of each octave (all 1 for ``fade=None``).

    ``fade = (zero, full)``: an octave's weight falls linearly from 1 at
    wavelength ``full`` to 0 at ``zero`` (``0 <= zero < full``). ``octaves``:
    how many (default ``noise.octaves``; the warp fields may have more).
    """
    octaves = noise.octaves if octaves is None else octaves
    if fade is None:
        return [1.0] * octaves
    zero, full = float(fade[0]), float(fade[1])
    weights, freq = [], noise.frequency
    for _ in range(octaves):
        weights.append(min(1.0, max(0.0, (1.0 / freq - zero) / (full - zero))))
        freq *= noise.lacunarity
    return weights


def warp_params(noise: Noise, device=None) -> NoiseParams:
    """``noise`` as the argument of Warp kernels of your own (``perlin_warp.warp_params``).

    Pass it to the ``@wp.func`` of :mod:`perlin_warp.fractal`:
    ``fractal(x, prm)``, ``fractal_gradient(x, prm)``, ``fractal_hessian(x,
    prm)``, ``curl_noise(x, prm)`` (everything read at run time), or
    ``fractal_of`` / ``fractal_gradient_of`` / ``fractal_hessian_of`` with the
    fractal type and hash as constants. Every option of
    :class:`~perlin_warp.Noise` (basis, warp, erosion, ...) is carried, and the
    functions have exact adjoints for ``wp.Tape``. The struct refers to
    lookup tables on ``device`` (``None``: ``cuda:0`` when present, else the
    CPU): launch on that device. ``noise=None`` is ``Noise()``, as in
    :func:`perlin_warp.sample`; TypeError for anything but a
    :class:`~perlin_warp.Noise`, ValueError for an unavailable device.
    """
    return noise_params(check_noise(noise), resolve_device(device))


def noise_params(noise: Noise, device, channel: int = 0, fade: tuple | None = None) -> NoiseParams:
    """The kernel argument for ``noise`` on ``device`` (see :func:`warp_params`).

    ``channel`` > 0 gives an independent field with the same statistics (the
    seeded hash with a seed derived from ``noise.seed`` and ``channel``, also
    when ``noise.seed`` is None), used for the components of vector
    displacement. ``fade = (zero, full)`` wavelengths enable the octave
    anti-aliasing fade (see :class:`~perlin_warp.fractal.NoiseParams`).
    """
    prm = NoiseParams()
    warp_octaves = noise.warp_octave_count
    # One weight per octave of the main sum and of the warp fields, whichever has more.
    weights = fade_weights(noise, fade, max(noise.octaves, warp_octaves))
    prm.frequency = noise.frequency
    prm.octaves = noise.octaves
    # The finest octaves with weight 0 are skipped; a weight of 0 never
    # comes back at finer octaves (wavelengths only shrink).
    prm.active_octaves = sum(1 for w in weights[: noise.octaves] if w > 0.0)
    prm.inverse_lacunarity = 1.0 / noise.lacunarity
    prm.lacunarity = noise.lacunarity
    prm.gain = noise.gain
    prm.fractal = _FRACTAL_CODES[noise.fractal]
    prm.basis = _BASIS_CODES[noise.basis]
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
    # Warp fields: octave k shares octave k's wavelength, hence its fade weight (they may have more
    # octaves than the main sum: the finest faded ones are skipped the same way).
    prm.warp = noise.warp / noise.frequency
    prm.warp_octaves = sum(1 for w in weights[:warp_octaves] if w > 0.0) if noise.warp > 0.0 else 0
    prm.warp_normalization = 1.0 / sum(noise.gain**k for k in range(warp_octaves))
    if fade is None:
        prm.fade_slope, prm.fade_bias = 0.0, 1.0
    else:
        zero, full = float(fade[0]), float(fade[1])
        prm.fade_slope, prm.fade_bias = 1.0 / (full - zero), -zero / (full - zero)
    prm.perm, prm.gradients = lattice_tables(device)
    return prm
