"""Scale-relative defaults: the feature size and amplitude used when the caller gives none.

The rule (the same for the Python API and the command line):

* **Feature size** (first-octave wavelength): the larger of 10% of the
  bounding-box diagonal and 6 mean edge lengths, at most the diagonal. Six
  edges per wavelength keep the first octave at full weight after
  anti-aliasing (which fades octaves under 4 edges and drops them at 2), so a
  low-poly mesh gets bumps on its own vertices instead of nothing.
* **Amplitude**: 0.2 feature sizes (2% of the diagonal when the feature size
  is 10% of it), so bumps keep their proportions whichever feature size wins;
  it follows a feature size the caller gave, too.
* **Octaves**: 4.

With these, the 95th percentile of the displacement of fBm lies near 0.5% of
the diagonal on fine meshes and stays under about 6% on the coarsest ones
(tests/test_defaults.py measures it from a few hundred to a million vertices
and from 1e-25 to 1e25 units).
"""

from __future__ import annotations

import math

# Feature size: a fraction of the bounding-box diagonal ...
FEATURE_FRACTION = 0.1
# ... but at least this many mean edge lengths (anti-aliasing keeps full weight from 4) ...
FEATURE_EDGES = 6.0
# ... and at most this fraction of the diagonal (one bump over the whole object).
FEATURE_MAX_FRACTION = 1.0
# Amplitude per unit of feature size.
AMPLITUDE_PER_FEATURE = 0.2
DEFAULT_OCTAVES = 4


def default_feature_size(diagonal: float, mean_edge_length: float) -> float:
    """First-octave wavelength (world units) for a mesh of this diagonal and mean edge length.

    ``max(0.1 diagonal, 6 mean_edge_length)``, capped at the diagonal; see the
    module docstring. Both inputs are world units, ``diagonal > 0``.
    """
    if not (math.isfinite(diagonal) and diagonal > 0):
        raise ValueError(f"diagonal = {diagonal!r} is invalid: the mesh must have a size (a finite diagonal > 0)")
    edge = mean_edge_length if math.isfinite(mean_edge_length) and mean_edge_length > 0 else 0.0
    return min(FEATURE_MAX_FRACTION * diagonal, max(FEATURE_FRACTION * diagonal, FEATURE_EDGES * edge))


def default_amplitude(feature_size: float) -> float:
    """Displacement per unit of noise (world units) for this first-octave wavelength: ``0.2 feature_size``."""
    return AMPLITUDE_PER_FEATURE * feature_size
