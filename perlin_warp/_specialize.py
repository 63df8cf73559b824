"""Kernel modules specialised by fractal type and lattice hash.

The octave loop (:func:`perlin_warp.fractal.fractal_of`) branches on the
fractal type and the hash kind. As run-time values those branches cost
registers and instructions in every kernel, whichever field is evaluated;
passed as compile-time constants they vanish. Each kernel factory of the
library therefore builds one Warp module per ``(kind, seeded)`` pair, on
first use only: a program that only ever uses seeded fBm compiles one.
``kind=None`` gives the generic kernels that read both at run time (kept to
measure what specialisation buys, in ``benchmarks/``).
"""

from __future__ import annotations

import functools

import warp as wp

from ._launch import configure_kernel_module
from .fractal import FBM, RIDGED, TURBULENCE, NoiseParams, fractal, fractal_gradient, fractal_gradient_of, fractal_of

_KIND_NAMES = {int(FBM): "fbm", int(RIDGED): "ridged", int(TURBULENCE): "turbulence", None: "generic"}
_HASH_NAMES = {0: "reference", 1: "seeded", None: "generic"}


def specialization(prm: NoiseParams) -> tuple[int, int]:
    """``(kind, seeded)`` of ``prm``: the key of the kernels specialised for it."""
    return int(prm.fractal), int(prm.seeded)


def specialized_module(base: str, kind: int | None, seeded: int | None, variant: str = "") -> str:
    """Name of the Warp module of ``base``'s kernels for ``(kind, seeded)``, with the library's module options.

    ``variant`` tells apart further kernel sets of ``base`` for the same pair.
    """
    _check(kind, seeded)
    name = f"{base}.{_KIND_NAMES[kind]}_{_HASH_NAMES[seeded]}{variant}"
    configure_kernel_module(name)
    return name


def _check(kind, seeded) -> None:
    if kind not in _KIND_NAMES or seeded not in _HASH_NAMES or (kind is None) != (seeded is None):
        raise ValueError(f"no kernel specialisation for kind={kind!r}, seeded={seeded!r}")


@functools.cache
def field_functions(kind: int | None, seeded: int | None) -> tuple:
    """``(value, value_and_gradient)``: ``@wp.func`` of ``(x, prm)`` for this specialisation.

    They are :func:`~perlin_warp.fractal.fractal_of` and
    :func:`~perlin_warp.fractal.fractal_gradient_of` with ``kind`` and
    ``seeded`` fixed at compile time, or the run-time
    :func:`~perlin_warp.fractal.fractal` pair for ``None, None``.
    """
    if kind is None and seeded is None:
        return fractal, fractal_gradient
    _check(kind, seeded)
    # Distinct names: a module may hold two specialisations (vector
    # displacement's channels), and Warp keys functions by name.
    suffix = f"{_KIND_NAMES[kind]}_{_HASH_NAMES[seeded]}"

    @wp.func(name=f"field_{suffix}", inline=True)
    def field(x: wp.vec3, prm: NoiseParams):
        return fractal_of(x, prm, wp.static(kind), wp.static(seeded))

    @wp.func(name=f"field_gradient_{suffix}", inline=True)
    def field_gradient(x: wp.vec3, prm: NoiseParams):
        return fractal_gradient_of(x, prm, wp.static(kind), wp.static(seeded))

    return field, field_gradient
