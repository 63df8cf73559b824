"""Checks that a displacement's numbers stay inside float32, before anything is launched.

The options are validated as float64 numbers, but the kernels compute in
float32: an amplitude of 1e39, a mask of 1e30 times an amplitude of 1e10 or
lattice coordinates past 3.4e38 are finite on the host and infinite in the
kernels, and would come back as NaN positions and normals. These bounds are
cheap (scalars, the prepared bounds, the mask's largest value) and
conservative: they reject only displacements far beyond any visible use, by
many orders of magnitude.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .params import FLOAT32_MAX, VALUE_BOUND, Noise, noise_knobs

# Room left above each bound for the few sums and products the kernels form from it (a position
# plus its offset, an octave's shift, the tangent matrix ``I + k S``).
HEADROOM = 4.0
# Each factor of the normals' formulas (the displacement in mean edges, ``k S`` in ``I + k S`` with S
# the curvature, about 1 / edge at most; the slope ``A |grad h|``; the entries of ``I + A Dh``) at most
# this, and any product of two at most MAX_PRODUCT: what float32 holds with room (3.4e38).
MAX_FACTOR = 1e18
MAX_PRODUCT = 1e37
# Periodic noise reduces each lattice cell index modulo the period as a 32-bit integer: points must stay
# within this many cells of the origin at the highest octave (half of int32's range, for the octaves'
# shifts and the cell's far corner).
PERIODIC_LATTICE_REACH = 2.0**30


def mask_reach(mask) -> float:
    """Largest ``|value|`` of a mask as given (1.0 for None, or a CUDA ``wp.array``, which is not read back)."""
    if mask is None:
        return 1.0
    if isinstance(mask, wp.array):
        if not mask.device.is_cpu or mask.size == 0:
            return 1.0
        values = mask.numpy()
    else:
        try:
            values = np.asarray(mask, dtype=np.float64)
        except (TypeError, ValueError):
            return 1.0  # not a mask at all: device_mask names the problem
    if values.size == 0:
        return 1.0
    with np.errstate(invalid="ignore"):
        return float(np.max(np.abs(values)))


def check_lattice_range(reach: float, noise: Noise, name: str = "points") -> None:
    """ValueError when points reaching ``reach`` from the origin give lattice coordinates past float32's range.

    The kernels look the noise up at ``(x + offset) * frequency * lacunarity^k``
    (plus the domain warp's shift, at most ``warp / frequency``).
    """
    top = noise.highest_frequency
    offset = max(abs(c) for c in noise.offset)
    lattice = (reach + offset + noise.warp / noise.frequency) * top
    if lattice > FLOAT32_MAX / HEADROOM:
        reach = abs(reach) + 0.0  # (never "-0")
        shifted = f" shifted by the noise's offset {offset:.3g}" if offset else ""
        fix = "lower the frequency or the offset" if offset > reach else "lower the frequency or move them near the origin"
        raise ValueError(f"{name} reach {reach:.3g}{shifted}: at the noise's highest octave frequency {top:.3g} "
                         f"their lattice coordinates ({lattice:.2g}) leave float32's range; {fix}")
    if noise.period is not None and lattice > PERIODIC_LATTICE_REACH:
        raise ValueError(f"{name} reach {reach:.3g}: periodic noise tiles exactly only within {PERIODIC_LATTICE_REACH:.3g} "
                         f"lattice cells of the origin at its highest octave (these reach {lattice:.3g}; the kernels "
                         "index cells with 32-bit integers): move them toward the origin by a whole number of periods")


def check_gradient_range(noise: Noise, what: str = "the gradient") -> None:
    """ValueError when the octaves' summed gradient (before normalising) could pass float32's range.

    For everything that evaluates gradients (analytic normals, ``sample``,
    ``curl``); values alone have no such limit.
    """
    if noise.gradient_bound > FLOAT32_MAX / HEADROOM:
        raise ValueError(
            f"{what} of this noise ({noise_knobs(noise)}) sums to about {noise.gradient_bound:.2g} per unit length, "
            f"beyond float32's range: lower {noise_knobs(noise, names_only=True)}")


def check_displacement_range(noise: Noise, amplitude: float, midlevel: float, mask_largest: float,
                             bounds_min: np.ndarray, bounds_max: np.ndarray, mean_edge: float, *,
                             analytic: bool = True, direction_kind: str = "normal") -> None:
    """ValueError naming the option when this displacement would leave float32's range in the kernels.

    ``mask_largest``: the largest ``|mask|`` (1 without a mask);
    ``bounds_min``, ``bounds_max``, ``mean_edge``: of the prepared mesh;
    ``analytic``: the normals come from the gradient; ``direction_kind``:
    ``"normal"``, ``"constant"``, ``"vector"`` or ``"curl"``.

    The normals' formulas multiply at most two such factors before the
    normalisation, which divides by the largest component first when the
    squared length would overflow (``_displace_kernels._unit_or``): the displacement in mean edges
    (``|k S|``, S the curvature) and the slope ``A |grad h|`` must each stay
    under 1e18, their product under 1e37.
    """
    limit = FLOAT32_MAX / HEADROOM
    reach = float(max(np.abs(bounds_min).max(), np.abs(bounds_max).max())) if np.size(bounds_min) else 0.0
    check_lattice_range(reach, noise, "the mesh's vertices")
    height = abs(amplitude) * mask_largest * (abs(midlevel) + VALUE_BOUND)
    what = f"amplitude {amplitude:.3g}" + (f" with a mask up to {mask_largest:.3g}" if mask_largest != 1.0 else "")
    if reach + height > limit:
        raise ValueError(f"{what} and midlevel {midlevel:.3g} displace by up to {height:.2g}, too near float32's "
                         "largest value (3.4e38) for the kernels: lower them")
    bend = height / mean_edge if mean_edge > 0.0 else 0.0
    if bend > MAX_FACTOR:
        raise ValueError(f"{what} and midlevel {midlevel:.3g} displace by up to {bend:.2g} mean edges "
                         f"({mean_edge:.3g} long): past float32's range in the normals; lower the amplitude or the "
                         "midlevel")
    if not analytic:
        if direction_kind == "curl":  # its positions are the potential's gradients (the normals see only them)
            check_gradient_range(noise, "the gradient the curl field needs")
        return
    check_gradient_range(noise, "the gradient the normals need")
    slope = abs(amplitude) * mask_largest * noise.gradient_bound
    if direction_kind == "curl":
        # The curl of potentials h / frequency: its Jacobian is the Hessians over the frequency (of the
        # mesh's own scale, like the slope of any other direction), bounded by hessian_bound.
        slope = abs(amplitude) * mask_largest * noise.hessian_bound / noise.frequency
    if slope > MAX_FACTOR or slope * bend > MAX_PRODUCT:
        raise ValueError(f"{what} tilts the normals by slopes up to {slope:.2g} at this noise's frequencies, beyond "
                         "float32's range in the kernels: lower the amplitude or the noise's frequency")
