"""The :class:`Noise` parameter set: a frozen, self-validating dataclass."""

from __future__ import annotations

import fractions
import math
import numbers
from dataclasses import dataclass, field

FRACTALS = ("fbm", "ridged", "turbulence", "erosion")
BASES = ("perlin", "simplex")
MAX_OCTAVES = 24
# Warp strength in first-octave wavelengths; beyond this the lookups jump
# many features per feature and the gradient (which grows with W) is noise.
MAX_WARP = 16.0
MAX_LACUNARITY = 16.0
MAX_GAIN = 4.0
# Lattice coordinates beyond 2^24 have no fractional bits left in float32.
MAX_LATTICE_PERIOD = 2**24
# The kernels compute in float32: its largest finite value and its smallest normal one.
FLOAT32_MAX = 3.4028234663852886e38
FLOAT32_TINY = 1.1754943508222875e-38
# Bounds of one octave in lattice units, for every basis and fractal kind, with room: |value| <=
# VALUE_BOUND, |gradient| <= GRADIENT_BOUND. Measured maxima of the gradient: 27.9 (simplex, ridged,
# ridge_offset 2), 27.3 (simplex erosion, whose gradient has a Hessian term); Perlin fBm under 3.
VALUE_BOUND = 4.0
GRADIENT_BOUND = 64.0
# Bounds of one octave's lattice-unit Hessian (its Frobenius norm), per basis and fractal kind, with
# at least 2x room over the maxima measured at 400k random points (2026-12-17; ridged at ridge_offset
# 2): Perlin fBm / turbulence 15, ridged 52, erosion 178; simplex 54, 198, 3424. Summed over octaves
# the fBm and turbulence sums stay under the sum of their bounds; the ridged and erosion ones need not
# (each octave's weight or damping carries the earlier octaves' Hessians: 9.5x the sum at 24 ridged
# octaves of gain 4, 1.3x at 8 eroded ones of gain 3), so host results are checked as well
# (perlin_warp.sample.check_second_derivatives).
HESSIAN_BOUNDS = {
    ("perlin", "fbm"): 32.0, ("perlin", "turbulence"): 32.0, ("perlin", "ridged"): 128.0, ("perlin", "erosion"): 512.0,
    ("simplex", "fbm"): 128.0, ("simplex", "turbulence"): 128.0, ("simplex", "ridged"): 512.0,
    ("simplex", "erosion"): 8192.0,
}
# One fBm octave's lattice-unit gradient, per basis, with 2x room (measured maxima 3.05 and 6.95): the
# domain warp's fields.
FBM_GRADIENT_BOUNDS = {"perlin": 8.0, "simplex": 16.0}


def _fail(name, value, allowed):
    shown = repr(value)
    if isinstance(value, int) and len(shown) > 24:  # an int past float's range: its size, not its 400 digits
        shown = f"an integer of {len(str(abs(value)))} digits"
    raise ValueError(f"Noise.{name} = {shown} is invalid: {allowed}")


def is_finite_real(value) -> bool:
    """Whether ``value`` is a real number (not a bool) that is finite as a float (an int past float's range is not)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def whole_cell_step(period) -> int:
    """What the cells across the first periodic axis of ``period`` must be a multiple of, for every axis to hold
    whole cells at the same frequency.

    The least common multiple of the denominators of the other axes' ratios
    to the first (as fractions of denominator up to 1000: periods 0.5 and
    0.25 give 1, 0.2 and 0.3 give 2). An axis in no such ratio adds nothing
    (only the first axis can then be made whole; Noise says what is wrong).
    """
    axes = [p for p in (period or ()) if p is not None]
    step = 1
    for p in axes[1:]:
        ratio = fractions.Fraction(p / axes[0]).limit_denominator(1000)
        if abs(float(ratio) - p / axes[0]) <= 1e-9 * (p / axes[0]):
            step = math.lcm(step, ratio.denominator)
    return step


def check_flag(name: str, value) -> bool:
    """``value`` as a bool; ValueError naming ``name`` unless it is True or False (numpy's too).

    (Truthiness would read ``"no"`` as True and ``2`` as a second flag.)
    """
    numpy_bool = type(value).__module__ == "numpy" and type(value).__name__ in ("bool_", "bool")  # (no numpy import)
    if not (isinstance(value, bool) or numpy_bool):
        raise ValueError(f"{name} = {value!r} is invalid: must be True or False")
    return bool(value)


def _finite_real(name, value, allowed, shown=None):
    """``value`` as a finite float; the error shows ``shown`` (the whole argument) if given."""
    if not is_finite_real(value):
        _fail(name, value if shown is None else shown, allowed)
    return float(value)


def _integer(name, value, allowed):
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        _fail(name, value, allowed)
    return int(value)


def _triple(name, value, allowed):
    """A scalar broadcast to three axes, or exactly three items."""
    if value is None or isinstance(value, (numbers.Number, str)):
        return (value, value, value)
    if isinstance(value, (set, frozenset, dict)):  # no order of their own: which axis gets what is chance
        _fail(name, value, allowed + " in order (a tuple or list; not a set or dict)")
    try:
        items = tuple(value)
    except TypeError:
        _fail(name, value, allowed)
    if len(items) != 3:
        _fail(name, value, allowed)
    return items


@dataclass(frozen=True)
class Noise:
    """Parameters of a fractal noise field (Perlin or simplex); validated on construction.

    Parameters
    ----------
    frequency : float
        Lattice cells per world unit of the first octave (``> 0``); the feature
        size is ``1 / frequency``.
    octaves : int
        Number of octaves summed, ``1 .. 24``.
    lacunarity : float
        Frequency ratio between octaves, ``(1, 16]``. Must be an integer when
        ``period`` is set.
    gain : float
        Amplitude ratio between octaves (persistence), ``(0, 4]``.
    seed : int or None
        ``None`` uses Ken Perlin's reference permutation: with one octave and
        frequency 1 the value equals his ``ImprovedNoise.noise(x, y, z)``
        (``basis="perlin"``) or Stefan Gustavson's ``SimplexNoise.noise(x, y,
        z)`` (``basis="simplex"``). An integer in ``[-2**31, 2**32)`` selects
        a seeded lattice hash with the same gradient set; seeds give
        independent fields. Compared modulo 2**32 (``Noise(seed=-1) ==
        Noise(seed=2**32 - 1)``: the same field).
    fractal : {"fbm", "ridged", "turbulence", "erosion"}
        How octaves combine (see :mod:`perlin_warp.octaves`). The sum is
        normalised by the total octave amplitude, so each keeps one
        octave's range: fbm within [-1.0364, 1.0364] (the exact extrema of 3D
        improved noise; simplex as :mod:`perlin_warp.simplex` says),
        turbulence in [0, 1.0364], ridged in [0, 1] at ``ridge_offset`` 1
        (see ``ridge_offset``); erosion is fbm whose octaves are damped by
        the slope accumulated so far (``1 / (1 + |sum grad|^2)``), within
        fbm's range and mostly smaller.
    period : None, float or 3 of (float or None)
        World-space period per axis (``None`` = not periodic on that axis). The
        lattice then wraps exactly, for negative coordinates too: values at
        ``x`` and ``x + period`` are equal in the first octave and to float32
        rounding (about 2e-6) in later ones, whose per-octave shifts are not
        whole cells, so ``x + period`` rounds differently there. Each period
        times ``frequency`` must be a whole number of lattice cells. Perlin
        basis only.
    offset : float or 3 floats
        World-space translation of the pattern: the noise at ``x`` is the
        untranslated noise at ``x + offset``. Use it to animate or to pick
        another patch of the same field.
    ridge_offset : float
        Musgrave's offset of the ridged fractal, ``(0, 2]``: ridges sit where
        an octave crosses zero, with height ``ridge_offset^2``. The fractal
        lies in ``[0, max(ridge_offset^2, (1.0364 - ridge_offset)^2)]``: under
        about 0.52 the troughs (``|n|`` near 1) rise above the ridges.
    basis : {"perlin", "simplex"}
        The noise summed by the octaves: Perlin's improved noise (8 corners,
        a cubic lattice) or 3D simplex noise (4 corners, no axis-aligned
        artefacts; see :mod:`perlin_warp.simplex`). The seeded simplex hash
        uses the continuous radius (``r^2 = 0.5``); ``seed=None`` keeps
        Gustavson's 0.6, whose value and gradient jump slightly across
        simplex faces.
    warp : float
        Domain warp, in wavelengths of the first octave (``1 / frequency``),
        ``[0, 16]``: the noise at ``x`` is looked up at ``x + warp / frequency
        * q(x)`` with ``q`` three decorrelated fBm fields (``|q| <~ 1``). 0 (the
        default) is exactly the unwarped noise. See :mod:`perlin_warp.domain_warp`.
    warp_octaves : int or None
        Octaves of each warp field, ``1 .. 24``; None: as many as ``octaves``.
        Fewer are cheaper and give a smoother warp.

    Raises
    ------
    ValueError
        Naming the parameter, the value received and what is allowed.
    """

    frequency: float = 1.0
    octaves: int = 1
    lacunarity: float = 2.0
    gain: float = 0.5
    seed: int | None = field(default=None, compare=False)  # (compared as seed_modulo: the field's own seed)
    fractal: str = "fbm"
    period: float | tuple | None = None
    offset: float | tuple = (0.0, 0.0, 0.0)
    ridge_offset: float = 1.0
    basis: str = "perlin"
    warp: float = 0.0
    warp_octaves: int | None = None
    # Derived lattice periods of octave 0 (0 = not periodic), set in __post_init__.
    lattice_period: tuple = field(init=False, repr=False, compare=False)
    # The seed modulo 2**32, as the hash takes it (None: Perlin's table): seeds that give one field
    # (-1 and 2**32 - 1) compare and hash equal, while ``seed`` stays as given.
    seed_modulo: int | None = field(init=False, repr=False)

    def __post_init__(self):
        def set_(name, value):
            object.__setattr__(self, name, value)

        frequency = _finite_real("frequency", self.frequency, "must be a finite number > 0")
        if frequency <= 0.0:
            _fail("frequency", self.frequency, "must be a finite number > 0")
        set_("frequency", frequency)

        octaves = _integer("octaves", self.octaves, f"must be an integer in [1, {MAX_OCTAVES}]")
        if not 1 <= octaves <= MAX_OCTAVES:
            _fail("octaves", self.octaves, f"must be an integer in [1, {MAX_OCTAVES}]")
        set_("octaves", octaves)

        allowed = f"must be a finite number in (1, {MAX_LACUNARITY:g}]"
        lacunarity = _finite_real("lacunarity", self.lacunarity, allowed)
        if not 1.0 < lacunarity <= MAX_LACUNARITY:
            _fail("lacunarity", self.lacunarity, allowed)
        set_("lacunarity", lacunarity)

        allowed = f"must be a finite number in (0, {MAX_GAIN:g}]"
        gain = _finite_real("gain", self.gain, allowed)
        if not 0.0 < gain <= MAX_GAIN:
            _fail("gain", self.gain, allowed)
        set_("gain", gain)

        if self.seed is not None:
            allowed = "must be None (Perlin's reference table) or an integer in [-2**31, 2**32)"
            seed = _integer("seed", self.seed, allowed)
            if not -(2**31) <= seed < 2**32:
                _fail("seed", self.seed, allowed)
            set_("seed", seed)
        set_("seed_modulo", None if self.seed is None else self.seed % 2**32)

        if not isinstance(self.fractal, str) or self.fractal.lower() not in FRACTALS:
            _fail("fractal", self.fractal, f"must be one of {', '.join(FRACTALS)}")
        set_("fractal", self.fractal.lower())

        allowed = "must be 3 finite numbers (or one, for all axes)"
        offset = tuple(_finite_real("offset", c, allowed, self.offset) for c in _triple("offset", self.offset, allowed))
        set_("offset", offset)

        allowed = "must be a finite number in (0, 2]"
        ridge_offset = _finite_real("ridge_offset", self.ridge_offset, allowed)
        if not 0.0 < ridge_offset <= 2.0:
            _fail("ridge_offset", self.ridge_offset, allowed)
        set_("ridge_offset", ridge_offset)

        if not isinstance(self.basis, str) or self.basis.lower() not in BASES:
            _fail("basis", self.basis, f"must be one of {', '.join(BASES)}")
        set_("basis", self.basis.lower())

        allowed = f"must be a finite number in [0, {MAX_WARP:g}] (wavelengths of the first octave)"
        warp = _finite_real("warp", self.warp, allowed)
        if not 0.0 <= warp <= MAX_WARP:
            _fail("warp", self.warp, allowed)
        set_("warp", warp)

        if self.warp_octaves is not None:
            allowed = f"must be None (as many as octaves) or an integer in [1, {MAX_OCTAVES}]"
            warp_octaves = _integer("warp_octaves", self.warp_octaves, allowed)
            if not 1 <= warp_octaves <= MAX_OCTAVES:
                _fail("warp_octaves", self.warp_octaves, allowed)
            set_("warp_octaves", warp_octaves)

        self._check_float32_reach()

        given_period = self.period
        set_("period", self._checked_period())
        if self.period is not None and self.basis == "simplex":
            _fail(
                "period",
                given_period,
                "must be None with basis='simplex' (the simplex lattice does not tile along the axes); "
                "use basis='perlin' for periodic noise",
            )
        set_("lattice_period", self._lattice_period())

    def _check_float32_reach(self):
        """ValueError when an octave's frequency or the offset leaves float32's range.

        (The summed gradient's range is checked where gradients are evaluated:
        :func:`perlin_warp._float32_range.check_gradient_range`.)
        """
        top = self.highest_frequency
        if self.frequency < FLOAT32_TINY or top > FLOAT32_MAX:
            _fail("frequency", self.frequency,
                  f"its octaves span {self.frequency:.3g} .. {top:.3g} per unit length, beyond float32's range "
                  f"({FLOAT32_TINY:.2g} .. {FLOAT32_MAX:.2g}): scale the mesh and the noise by a power of ten")
        if any(abs(c) > FLOAT32_MAX for c in self.offset):
            _fail("offset", self.offset, f"must be within float32's range (+-{FLOAT32_MAX:.2g})")
        # The kernels hold the warp's world-space shift, warp / frequency, as a float32 (and scale a warp
        # field of a few units by it).
        if self.warp and self.warp / self.frequency > FLOAT32_MAX / 16.0:
            _fail("warp", self.warp,
                  f"over the frequency ({self.frequency:.3g}) is a shift of {self.warp / self.frequency:.3g} world "
                  "units, beyond float32's range: raise the frequency (scale the mesh and the noise)")

    @property
    def gradient_bound(self) -> float:
        """An upper bound of the kernels' summed gradient magnitude (per unit length, before normalising).

        ``GRADIENT_BOUND * sum_k gain^k * frequency * lacunarity^k``; with a
        domain warp, times ``1 + warp / frequency`` times the warp fields' own bound.
        """
        def summed(octaves):
            return GRADIENT_BOUND * sum(self.gain**k * self.frequency * self.lacunarity**k for k in range(octaves))

        bound = summed(self.octaves)
        if self.warp:
            bound *= 1.0 + self.warp / self.frequency * summed(self.warp_octave_count)
        return bound

    @property
    def hessian_bound(self) -> float:
        """The kernels' summed Hessian at most (per unit length squared), for float32's range.

        ``HESSIAN_BOUNDS[basis, fractal] * sum_k gain^k (frequency lacunarity^k)^2``;
        with a domain warp ``w(x)`` (fBm fields of the same basis), the chain
        rule's ``J^T H J + sum_i g_i H_w,i`` bounded term by term. A bound for
        fBm and turbulence; for ridged and eroded octaves, which compound, an
        estimate (host results are checked as well).
        """
        def summed(octaves, per_octave, power):
            return per_octave * sum(self.gain**k * (self.frequency * self.lacunarity**k) ** power
                                    for k in range(octaves))

        bound = summed(self.octaves, HESSIAN_BOUNDS[self.basis, self.fractal], 2)
        if self.warp:
            shift = self.warp / self.frequency  # world units per unit of the warp fields
            warp_gradient = shift * summed(self.warp_octave_count, FBM_GRADIENT_BOUNDS[self.basis], 1)
            warp_hessian = shift * summed(self.warp_octave_count, HESSIAN_BOUNDS[self.basis, "fbm"], 2)
            gradient = summed(self.octaves, GRADIENT_BOUND, 1)
            bound = bound * (1.0 + warp_gradient) ** 2 + gradient * warp_hessian
        return bound

    def _checked_period(self):
        if self.period is None:
            return None
        allowed = "must be None, a number > 0, or 3 of (number > 0 or None)"
        period = []
        for c in _triple("period", self.period, allowed):
            if c is None:
                period.append(None)
                continue
            c = _finite_real("period", c, allowed, self.period)
            if c <= 0.0:
                _fail("period", self.period, allowed)
            period.append(c)
        if all(c is None for c in period):
            return None
        return tuple(period)

    def _lattice_period(self):
        if self.period is None:
            return (0, 0, 0)
        octaves = self.evaluated_octaves  # (the warp fields' octaves tile too)
        if octaves > 1 and self.lacunarity != round(self.lacunarity):
            _fail("lacunarity", self.lacunarity, "must be an integer when period is set (octave periods must nest)")
        cells = []
        for c in self.period:
            if c is None:
                cells.append(0)
                continue
            exact = c * self.frequency
            whole = round(exact)
            # Within a millionth of a cell (not relative: at 10^6 cells a relative tolerance let the noise
            # tile at a period a whole cell away from the one asked for).
            if whole < 1 or abs(exact - whole) > 1e-6:
                nearest = max(1, whole) / c
                _fail(
                    "period",
                    self.period,
                    f"period * frequency must be a whole number of cells (got {exact:.10g}); "
                    f"for example frequency={nearest:.10g}",
                )
            if whole * self.lacunarity ** (octaves - 1) > MAX_LATTICE_PERIOD:
                _fail("period", self.period, "is too many lattice cells for float32 at the highest octave")
            cells.append(int(whole))
        return tuple(cells)

    @property
    def amplitude_sum(self) -> float:
        """``sum_k gain^k`` over the octaves: the fractal sum's normaliser."""
        return sum(self.gain**k for k in range(self.octaves))

    @property
    def warp_octave_count(self) -> int:
        """Octaves of each warp field: ``warp_octaves``, or ``octaves`` when that is None."""
        return self.octaves if self.warp_octaves is None else self.warp_octaves

    @property
    def evaluated_octaves(self) -> int:
        """Octaves the kernels evaluate: ``octaves``, or the warp fields' when there are more of those."""
        return max(self.octaves, self.warp_octave_count) if self.warp else self.octaves

    @property
    def highest_frequency(self) -> float:
        """Frequency of the highest octave evaluated (warp fields included), ``frequency * lacunarity^(n-1)``."""
        return self.frequency * self.lacunarity ** (self.evaluated_octaves - 1)

    @property
    def finest_wavelength(self) -> float:
        """World-space wavelength of the highest octave, ``1 / (frequency * lacunarity^(octaves-1))``."""
        return 1.0 / (self.frequency * self.lacunarity ** (self.octaves - 1))


# Octave frequencies (per unit length) whose world-unit Hessians float32 holds: an octave's Hessian is
# its frequency squared times the lattice Hessian (up to ~100), and float32 spans 1.2e-38 .. 3.4e38.
HESSIAN_FREQUENCIES = (1e-18, 1e18)


def check_hessian_frequencies(noise: Noise, what: str, instead: str = "") -> None:
    """ValueError naming ``what`` when an octave's frequency is outside :data:`HESSIAN_FREQUENCIES`.

    For everything that computes second derivatives in world units (the
    curl's Jacobian, ``sample(hessian=True)``): beyond that range they would
    overflow to infinity or vanish in float32. Values and gradients have no
    such limit. ``instead``: what else the caller could do, appended to the message.
    """
    ends = (noise.frequency, noise.highest_frequency)
    lo, hi = HESSIAN_FREQUENCIES
    if min(ends) < lo or max(ends) > hi:
        raise ValueError(
            f"{what} needs octave frequencies within {lo:g} .. {hi:g} per unit length (second derivatives in "
            f"float32 world units); this noise spans {min(ends):.3g} .. {max(ends):.3g}: scale the points (or "
            f"mesh) and the noise by a power of ten{instead}")
    # Inside that range, gains, lacunarities, octaves and a warp can still sum second derivatives past float32.
    if noise.hessian_bound > FLOAT32_MAX / 4.0:
        raise ValueError(
            f"{what}: this noise's second derivatives sum to about {noise.hessian_bound:.2g} per unit length "
            f"squared ({noise.basis} {noise.fractal}, {noise_knobs(noise)}), beyond float32's range: lower "
            f"{noise_knobs(noise, names_only=True)}{instead}")


def noise_knobs(noise: Noise, names_only: bool = False) -> str:
    """The parameters that set a noise's derivative sums, as ``name value`` pairs or (``names_only``) 'a, b or c'."""
    pairs = [("the frequency", f"frequency {noise.frequency:.3g}")]
    if noise.evaluated_octaves > 1:
        octaves = "the octaves" if noise.evaluated_octaves == noise.octaves else "the warp octaves"
        pairs += [(octaves, f"{noise.evaluated_octaves} {octaves[4:]}"), ("the gain", f"gain {noise.gain:g}"),
                  ("the lacunarity", f"lacunarity {noise.lacunarity:g}")]
    if noise.warp:
        pairs.append(("the warp", f"warp {noise.warp:g}"))
    if not names_only:
        return ", ".join(value for _, value in pairs)
    names = [name for name, _ in pairs]
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " or " + names[-1]


def check_noise(noise) -> Noise:
    """``noise`` itself, or ``Noise()`` for None; TypeError for anything else."""
    if noise is None:
        return Noise()
    if not isinstance(noise, Noise):
        raise TypeError(f"noise must be a perlin_warp.Noise, got {type(noise).__name__}")
    return noise
