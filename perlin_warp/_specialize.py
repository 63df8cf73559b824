"""Kernel modules specialised by field kind (fractal type, basis, warp) and lattice hash.

The octave loops branch on the fractal type and the hash kind, and a field
may be Perlin or simplex noise, eroded or not, warped or not. Read at run
time, all of that costs registers and instructions in every kernel (and
compile time: every variant is compiled). Fixed when the kernel is
generated, it vanishes: the basis, the erosion sum and the warp are chosen
in Python (only the functions a variant calls are compiled), the fractal type
and the hash are passed as constants (the compiler drops the other
branches). Each kernel factory of the library therefore builds one Warp
module per ``(FieldKind, seeded)`` pair and per order of derivatives it needs
(value / gradient kernels in one module, Hessian kernels in another), on
first use only: a program that only ever displaces by seeded Perlin fBm
compiles one module. ``kind=None`` gives the generic kernels that read
everything at run time (kept to measure what specialisation buys, in
``benchmarks/``).
"""

from __future__ import annotations

from typing import NamedTuple

import warp as wp

from . import _once
from ._launch import configure_kernel_module
from . import fractal as _fractal
from .fractal import channel_seed
from .fractal import field_functions as _variant_functions
from .octaves import BASIS_NAMES, EROSION, FBM, PERLIN, RIDGED, TURBULENCE, NoiseParams

_FRACTAL_NAMES = {int(FBM): "fbm", int(RIDGED): "ridged", int(TURBULENCE): "turbulence", int(EROSION): "erosion"}
_HASH_NAMES = {0: "reference", 1: "seeded"}


class FieldKind(NamedTuple):
    """What a specialised kernel computes, apart from the hash: fractal type, basis, and whether it is warped."""

    fractal: int
    basis: int = int(PERLIN)
    warped: bool = False

    @property
    def name(self) -> str:
        """``fbm``, ``ridged_simplex``, ``erosion_warped``, ... (Perlin and unwarped are the unmarked defaults)."""
        basis = "" if self.basis == int(PERLIN) else f"_{BASIS_NAMES[self.basis]}"
        return f"{_FRACTAL_NAMES[self.fractal]}{basis}{'_warped' if self.warped else ''}"


def specialization(prm: NoiseParams) -> tuple[FieldKind, int]:
    """``(kind, seeded)`` of ``prm``: the key of the kernels specialised for it."""
    return FieldKind(int(prm.fractal), int(prm.basis), int(prm.warp_octaves) > 0), int(prm.seeded)


def specialized_module(base: str, kind: FieldKind | None, seeded: int | None, variant: str = "") -> str:
    """Name of the Warp module of ``base``'s kernels for ``(kind, seeded)``, with the library's module options.

    ``variant`` tells apart further kernel sets of ``base`` for the same pair.
    """
    _check(kind, seeded)
    key = "generic" if kind is None else f"{kind.name}_{_HASH_NAMES[seeded]}"
    name = f"{base}.{key}{variant}"
    configure_kernel_module(name)
    return name


def _check(kind, seeded) -> None:
    if kind is None and seeded is None:
        return
    valid = (
        isinstance(kind, FieldKind)
        and kind.fractal in _FRACTAL_NAMES
        and kind.basis in BASIS_NAMES
        and isinstance(kind.warped, bool)
        and seeded in _HASH_NAMES
    )
    if not valid:
        raise ValueError(f"no kernel specialisation for kind={kind!r}, seeded={seeded!r}")


def _variant(kind: FieldKind):
    return _variant_functions(kind.basis, kind.fractal == int(EROSION), kind.warped)


@_once.cache
def field_functions(kind: FieldKind | None, seeded: int | None) -> tuple:
    """``(value, value_and_gradient)``: ``@wp.func`` of ``(x, prm)`` for this specialisation.

    The field of ``prm`` (with ``prm.seed``) with the kind and hash fixed when
    the kernel is generated, or the run-time :func:`~perlin_warp.fractal.fractal`
    pair for ``None, None``.
    """
    if kind is None and seeded is None:
        return _fractal.fractal, _fractal.fractal_gradient
    _check(kind, seeded)
    variant = _variant(kind)
    value_fn, gradient_fn = variant.value, variant.gradient
    # Distinct names: a module may hold two specialisations (vector
    # displacement's channels), and Warp keys functions by name.
    suffix = f"{kind.name}_{_HASH_NAMES[seeded]}"

    @wp.func(name=f"field_{suffix}", inline=True)
    def field(x: wp.vec3, prm: NoiseParams):
        return value_fn(x, prm, wp.static(kind.fractal), wp.static(seeded), prm.seed)

    @wp.func(name=f"field_gradient_{suffix}", inline=True)
    def field_gradient(x: wp.vec3, prm: NoiseParams):
        return gradient_fn(x, prm, wp.static(kind.fractal), wp.static(seeded), prm.seed)

    return field, field_gradient


@_once.cache
def field_hessian_function(kind: FieldKind | None, seeded: int | None):
    """``@wp.func`` of ``(x, prm)`` returning ``(value, gradient, hessian)``, specialised as :func:`field_functions`."""
    if kind is None and seeded is None:
        return _fractal.fractal_hessian
    _check(kind, seeded)
    hessian_fn = _variant(kind).hessian

    @wp.func(name=f"field_hessian_{kind.name}_{_HASH_NAMES[seeded]}", inline=True)
    def field_hessian(x: wp.vec3, prm: NoiseParams):
        return hessian_fn(x, prm, wp.static(kind.fractal), wp.static(seeded), prm.seed)

    return field_hessian


@_once.cache
def channel_functions(kind: FieldKind) -> tuple:
    """``(gradient, hessian)``: ``@wp.func`` of ``(x, prm, channel)`` for channel ``channel`` of ``prm``'s noise.

    Channels always use the seeded hash, with the seed
    :func:`~perlin_warp.fractal.channel_seed` ``(prm.seed, channel)``; used
    by the curl kernels for the three components of the vector potential.
    """
    _check(kind, 1)
    variant = _variant(kind)
    gradient_fn, hessian_fn = variant.gradient, variant.hessian

    @wp.func(name=f"channel_gradient_{kind.name}", inline=True)
    def channel_gradient(x: wp.vec3, prm: NoiseParams, channel: int):
        return gradient_fn(x, prm, wp.static(kind.fractal), 1, channel_seed(prm.seed, channel))

    @wp.func(name=f"channel_hessian_{kind.name}", inline=True)
    def channel_hessian(x: wp.vec3, prm: NoiseParams, channel: int):
        return hessian_fn(x, prm, wp.static(kind.fractal), 1, channel_seed(prm.seed, channel))

    return channel_gradient, channel_hessian

