"""Command-line options shared by the subcommands, TOML presets, and scale-relative resolution.

Every option's parser default is "not given" (None); :func:`settings` merges,
in order of precedence, the command line, the ``--preset`` file and
:data:`DEFAULTS`. Lengths (feature size, amplitude, target edge length) are
fractions of the mesh's bounding-box diagonal unless ``--absolute`` is given,
so one command suits a 30-unit ant and a 1500-unit airplane alike.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from dataclasses import dataclass

from ..defaults import default_amplitude, default_feature_size
from ..params import BASES, FRACTALS, Noise, is_finite_real, whole_cell_step
from .errors import UsageError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

# None for feature_size and amplitude: the scale-relative rule of perlin_warp.defaults.
DEFAULTS = {
    "feature_size": None,
    "frequency": None,
    "octaves": 4,
    "lacunarity": 2.0,
    "gain": 0.5,
    "seed": None,
    "fractal": "fbm",
    "period": None,
    "offset": (0.0, 0.0, 0.0),
    "ridge_offset": 1.0,
    "basis": "perlin",
    "warp": 0.0,
    "warp_octaves": None,
    "amplitude": None,
    "direction": "normal",
    "normals": "analytic",
    "bump": False,
    "midlevel": 0.0,
    "subdivide": 0,
    "target_edge_length": None,
    "antialias": True,
    "weld": True,
    "weighting": "area",
    "crease_angle": None,
    "mask": None,
    "device": "auto",
    "absolute": False,
}


def _positive_float(text: str) -> float:
    value = _float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}")
    return value


def _float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return value


def _angle(text: str) -> float:
    value = _float(text)
    if not 0.0 < value < 180.0:
        raise argparse.ArgumentTypeError(f"must be an angle in degrees in (0, 180), got {text!r}")
    return value


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None


def _triple(text: str) -> tuple:
    parts = text.replace(",", " ").split()
    if len(parts) == 1:
        parts = parts * 3
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"must be one number or three (x,y,z), got {text!r}")
    return tuple(_float(p) for p in parts)


def _period(text: str) -> tuple:
    parts = text.replace(",", " ").split()
    if len(parts) == 1:
        parts = parts * 3
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"must be one period or three (x,y,z; 'none' for an axis), got {text!r}")
    return tuple(None if p.lower() == "none" else _positive_float(p) for p in parts)


DIRECTIONS = ("normal", "x", "y", "z", "vector", "curl")


def _direction(text: str):
    if text.lower() in DIRECTIONS:
        return text.lower()
    parts = text.replace(",", " ").split()
    allowed = f"must be {', '.join(DIRECTIONS)} or three numbers X,Y,Z (not all 0), got {text!r}"
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(allowed)
    try:
        vector = tuple(float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(allowed) from None
    if not all(math.isfinite(c) for c in vector) or not any(vector):
        raise argparse.ArgumentTypeError(allowed)
    return vector


def add_noise_options(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("noise")
    size = g.add_mutually_exclusive_group()
    size.add_argument("--feature-size", type=_positive_float, metavar="S",
                      help="wavelength of the first octave (default: the larger of 0.1 of the bounding-box "
                           "diagonal and 6 mean edge lengths, at most the diagonal)")
    size.add_argument("--frequency", type=_positive_float, metavar="F",
                      help="lattice cells per world unit of the first octave (absolute; instead of --feature-size)")
    g.add_argument("--octaves", type=_int, metavar="N", help="octaves summed, 1..24 (default 4)")
    g.add_argument("--lacunarity", type=_float, metavar="L", help="frequency ratio between octaves (default 2)")
    g.add_argument("--gain", type=_float, metavar="G", help="amplitude ratio between octaves (default 0.5)")
    g.add_argument("--seed", type=_int, metavar="N", help="integer seed (default: Ken Perlin's reference permutation)")
    g.add_argument("--fractal", choices=FRACTALS, help="how octaves combine (default fbm)")
    g.add_argument("--period", type=_period, metavar="P",
                   help="tile the noise: world-space period, one value or x,y,z ('none' for an axis); "
                        "relative to the diagonal unless --absolute")
    g.add_argument("--offset", type=_triple, metavar="X,Y,Z", help="translate the pattern (world units)")
    g.add_argument("--ridge-offset", type=_float, metavar="R", help="ridged fractal's offset (default 1)")
    g.add_argument("--basis", choices=BASES, help="noise summed by the octaves (default perlin; simplex: no axis-aligned artefacts)")
    g.add_argument("--warp", type=_float, metavar="W",
                   help="domain warp, in wavelengths of the first octave (default 0: none; about 0.5-2 for marble)")
    g.add_argument("--warp-octaves", type=_int, metavar="N", help="octaves of the warp fields (default: --octaves)")


def add_displace_options(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("displacement")
    g.add_argument("--amplitude", type=_float, metavar="A",
                   help="displacement per unit of noise (default 0.2 feature sizes: 0.02 of the diagonal "
                        "at the default feature size on a fine mesh)")
    g.add_argument("--direction", type=_direction, metavar="D",
                   help="normal (default), x, y, z, a vector x,y,z, vector (3D noise offset) or curl "
                        "(divergence-free 3D offset)")
    g.add_argument("--normals", choices=("analytic", "geometric"), help="output normals (default analytic)")
    g.add_argument("--bump", action="store_true", default=None, help="keep positions; write the bumped normals only")
    g.add_argument("--midlevel", type=_float, metavar="M", help="noise value that means no displacement (default 0)")
    sub = g.add_mutually_exclusive_group()
    sub.add_argument("--subdivide", type=_int, metavar="N",
                     help="midpoint-subdivide N times first (changes the topology; default 0: keep it)")
    sub.add_argument("--target-edge-length", type=_positive_float, metavar="E",
                     help="subdivide until the mean edge is at most E (relative to the diagonal unless --absolute)")
    g.add_argument("--no-antialias", dest="antialias", action="store_false", default=None,
                   help="keep octaves of under 4 edge lengths at full weight (by default they fade out, gone at 2: they alias)")
    g.add_argument("--no-weld", dest="weld", action="store_false", default=None,
                   help="do not treat coincident vertices as one (seams may crack)")
    g.add_argument("--weighting", choices=("area", "angle"), help="face-normal weighting (default area)")
    g.add_argument("--crease-angle", type=_angle, metavar="DEG",
                   help="keep edges where faces meet at more than DEG degrees sharp (split normals, welded "
                        "positions), as Blender's auto smooth; default: smooth normals everywhere")
    g.add_argument("--mask", metavar="NAME",
                   help="scale the displacement per vertex by a vertex attribute or colour channel (red, green, "
                        "blue, alpha: colours 0..255 or 0..1 read as 0..1), like a vertex group")


def add_common_options(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("general")
    g.add_argument("--absolute", action="store_true", default=None,
                   help="read --feature-size, --amplitude, --period, --target-edge-length in world units")
    g.add_argument("--preset", metavar="FILE", help="TOML file of option values (flags given here override it)")
    g.add_argument("--device", metavar="DEV", help="cpu, cuda, cuda:N or auto (default: CUDA if present)")
    g.add_argument("-q", "--quiet", action="store_true", help="no progress messages")
    g.add_argument("-v", "--verbose", action="store_true", help="print the resolved absolute values and stage timings")
    g.add_argument("--debug", action="store_true", help="show tracebacks")


def _read_preset(path: str) -> tuple[dict, dict]:
    """``(values, keys)`` of the TOML preset at ``path``: option values, and each option's key as written."""
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except OSError as exc:
        raise UsageError(f"cannot read preset {path!r}: {exc.strerror}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise UsageError(f"preset {path!r} is not valid TOML: {exc}") from None
    items = []
    for key, value in data.items():
        if isinstance(value, dict):  # [noise] / [displace] tables are just grouping
            items += value.items()
        else:
            items.append((key, value))
    result, keys = {}, {}
    for key, value in items:
        name = key.replace("-", "_")
        if name not in DEFAULTS:
            raise UsageError(f"preset {path!r}: unknown option {key!r} (known: {', '.join(sorted(DEFAULTS))})")
        if name in keys:  # in two tables, or as feature-size and feature_size: which one was meant?
            raise UsageError(f"preset {path!r}: {key} is given twice (as {keys[name]!r} too): keep one")
        keys[name] = key
        result[name] = tuple(value) if isinstance(value, list) else value
        _check_preset_value(path, key, name, result[name])
    for a, b in _EXCLUSIVE:
        if result.get(a) not in (None, 0) and result.get(b) is not None:  # (subdivide = 0 subdivides nothing)
            raise UsageError(f"preset {path!r}: give {keys[a]} or {keys[b]}, not both")
    if isinstance(result.get("period"), tuple):  # "none" axes as None, as --period gives them
        result["period"] = tuple(None if isinstance(v, str) else v for v in result["period"])
    elif isinstance(result.get("period"), str):
        result["period"] = None
    return result, keys


# Pairs of options of which one at most applies: a preset gives one at most, and a flag wins over the
# other one from a preset.
_EXCLUSIVE = (("subdivide", "target_edge_length"), ("frequency", "feature_size"))


# Preset values and the batch API's keywords skip argparse's types: the options whose values nothing
# later checks as strictly.
_FLAGS = ("bump", "antialias", "weld", "absolute")
_POSITIVE = ("frequency", "feature_size", "target_edge_length")


def option_problem(name: str, value) -> str | None:
    """What is wrong with ``value`` for option ``name`` (a preset's or a keyword's, not argparse's); None if fine."""
    if name in _FLAGS and not isinstance(value, bool):
        return "must be true or false"
    if name in _POSITIVE and value is not None and not (is_finite_real(value) and value > 0):
        return "must be a finite number > 0"
    if name == "amplitude" and value is not None and not is_finite_real(value):
        return "must be a finite number"
    if name == "period" and value is not None:
        axes = value if isinstance(value, tuple) else (value,)
        if len(axes) not in (1, 3) or not all((isinstance(v, str) and v.lower() == "none") or (is_finite_real(v) and v > 0)
                                              for v in axes):
            return 'must be a number > 0 or 3 of them (x, y, z; "none" for an axis)'
    if name == "mask" and value is not None and not isinstance(value, str):
        return "must be the name of a vertex colour channel or attribute"
    return None


def _check_preset_value(path: str, key: str, name: str, value) -> None:
    """UsageError naming the preset key when its value has the wrong kind (a flag given as "no", ...)."""
    problem = option_problem(name, value)
    if problem is not None:
        raise UsageError(f"preset {path!r}: {key} = {value!r} is invalid: {problem}")


@dataclass
class Settings:
    """All option values after merging command line, preset and defaults.

    ``origin``: ``(path, names, keys)`` when a preset gave values: its file,
    the options whose values are its own (the command line left them as
    they are) and each option's key as written there, so that
    :func:`check_options` names those in its messages as the file does.
    """

    values: dict
    origin: tuple | None = None

    def __getattr__(self, name):
        try:
            return self.values[name]
        except KeyError:
            raise AttributeError(name) from None

    @property
    def subdivides(self) -> bool:
        """Whether the mesh gets subdivided (``--subdivide`` or ``--target-edge-length``)."""
        return bool(self.values.get("subdivide")) or self.values.get("target_edge_length") is not None


def settings(args: argparse.Namespace) -> Settings:
    path = getattr(args, "preset", None)
    preset, keys = _read_preset(path) if path else ({}, {})
    values = dict(DEFAULTS)
    values.update(preset)
    kept = set(preset)  # the options whose values are the preset's (the command line leaves them as they are)
    for name in DEFAULTS:
        given = getattr(args, name, None)
        if given is not None:
            values[name] = given
            kept.discard(name)
    # A flag wins over the other of its pair given by the preset (--feature-size over its frequency, ...).
    for pair in _EXCLUSIVE:
        for flag, other in (pair, pair[::-1]):
            if getattr(args, flag, None) is not None and other in preset and getattr(args, other, None) is None:
                values[other] = DEFAULTS[other]
                kept.discard(other)
    return Settings(values, (path, frozenset(kept), keys) if kept else None)


# A flag as messages name it.
_FLAG = re.compile(r"--([a-z][a-z0-9-]*)")


def renamed_flags(message: str, new_name) -> str:
    """``message`` with each ``--flag`` as ``new_name(option)`` (the option's Python name) where that is not None."""
    return _FLAG.sub(lambda m: new_name(m.group(1).replace("-", "_")) or m.group(0), message)


def _named_by_the_preset(message: str, path: str, kept: frozenset, keys: dict) -> str | None:
    """``message`` naming the preset's file and keys when the option it names has the preset's value, else None.

    The checks name an option as its flag (``--octaves = 40 is invalid``) or
    its keyword (``crease_angle = 400 is invalid``): the user typed neither
    when the value came from the preset (``kept``), so the message names the
    file and the key as written there (``preset 'p.toml': crease-angle =
    400 is invalid``). Other failures are the command line's (None).
    """
    def key(name: str) -> str | None:
        name = name.replace("-", "_")
        return keys[name] if name in kept else None

    flags = _FLAG.findall(message)
    keyword = re.match(r"([a-z][a-z0-9_]*) = ", message)  # (the surface's and displacement's own checks)
    if not any(key(name) for name in flags + ([keyword.group(1)] if keyword else [])):
        return None
    message = renamed_flags(message, key)
    if keyword and key(keyword.group(1)):
        message = key(keyword.group(1)) + message[keyword.end(1):]
    return f"preset {path!r}: {message}"


def check_options(s: Settings) -> None:
    """UsageError for option values that cannot work, whatever the mesh (``displace``, and a batch's plan).

    A value that came from a preset is named as the preset's file and key
    (:attr:`Settings.origin`), one typed as its flag.
    """
    try:
        _check_options(s)
    except UsageError as exc:
        named = _named_by_the_preset(str(exc), *s.origin) if s.origin is not None else None
        if named is None:
            raise
        raise UsageError(named) from None


def _check_options(s: Settings) -> None:
    from ..displace import check_displace_options
    from ..surface import check_prepare_options

    if not isinstance(s.device, str):  # (which devices exist is the workers' to say: not checked here)
        raise UsageError(f"--device = {s.device!r} is invalid: must be a device name (auto, cpu, cuda or cuda:N)")
    # At a diagonal of 1: relative lengths scale with the mesh, so what fails here fails on every mesh. Not
    # a relative period with an absolute frequency: whether they fit together depends on each mesh's size.
    mesh_dependent = s.period is not None and s.frequency is not None and not s.absolute
    resolved_noise(Settings(dict(s.values, period=None)) if mesh_dependent else s, 1.0)
    try:
        target = None if s.target_edge_length is None else float(s.target_edge_length)
        check_prepare_options(s.weighting, s.subdivide, target, s.crease_angle)
        check_displace_options(s.direction, s.normals, s.midlevel)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def resolved_noise(s: Settings, diagonal: float, mean_edge_length: float = 0.0) -> tuple[Noise, dict]:
    """The Noise for this mesh and the absolute values it used (for ``--verbose``).

    ``mean_edge_length`` (world units, of the mesh as displaced, i.e. after
    subdivision) sets the default feature size with the diagonal
    (:func:`perlin_warp.defaults.default_feature_size`). Raises UsageError for
    invalid values (the Noise validation message).
    """
    scale = 1.0 if s.absolute else diagonal
    period = None
    if s.period is not None:
        period = tuple(None if p is None or isinstance(p, str) else float(p) * scale for p in _as_triple(s.period))
    if s.frequency is not None:
        frequency = float(s.frequency)
    elif s.feature_size is not None:
        frequency = 1.0 / (float(s.feature_size) * scale)
    else:
        frequency = 1.0 / default_feature_size(diagonal, mean_edge_length)
        frequency = _whole_cells(frequency, period)
    try:
        noise = Noise(
            frequency=frequency,
            octaves=s.octaves,
            lacunarity=s.lacunarity,
            gain=s.gain,
            seed=s.seed,
            fractal=s.fractal,
            period=period,
            offset=s.offset,
            ridge_offset=s.ridge_offset,
            basis=s.basis,
            warp=s.warp,
            warp_octaves=s.warp_octaves,
        )
    except ValueError as exc:
        message = str(exc)
        if message.startswith("Noise.frequency = ") and s.frequency is None:
            # The frequency nobody typed: name what made it (a feature size, or the default and a period).
            source = (f"--feature-size {s.feature_size!r}" if s.feature_size is not None
                      else "the default feature size" + (f" with --period {s.period!r}" if period else ""))
            message = re.sub(r"^Noise\.frequency = (\S+) is invalid", rf"{source} gives the frequency \1, which is invalid",
                             message)
        # "Noise.ridge_offset = ..." -> "--ridge-offset = ...": name the flag the user typed.
        message = re.sub(r"Noise\.(\w+)", lambda m: "--" + m.group(1).replace("_", "-"), message)
        if message.startswith("--period") and s.frequency is not None and not s.absolute:
            message += (" (a relative --period is a fraction of each mesh's diagonal, a --frequency is not: give "
                        "--feature-size instead, or --absolute)")
        raise UsageError(message) from None
    return noise, {"frequency": frequency, "feature size": 1.0 / frequency, "period": period}


def _whole_cells(frequency: float, period) -> float:
    """The default frequency made to hold a whole number of cells across every periodic axis.

    The cells across the first periodic axis are rounded down (to at least
    one), to a multiple of each other axis's ratio's denominator: periods in
    simple ratios (0.5 and 0.25; 3 and 2) share such frequencies. UsageError
    when the smallest such frequency is over twice the default (periods 0.5
    and 0.499 share one only at 500 cells: the features would be 1/100 of
    the size asked for). Periods in no ratio of denominator up to 1000 make
    only the first axis whole (and Noise says what is wrong).
    """
    if period is None:
        return frequency
    axes = [p for p in period if p is not None]
    if not axes:  # "none" on every axis: not periodic
        return frequency
    first = axes[0]
    step = whole_cell_step(period)
    if step > 1 and step / first > 2.0 * frequency:
        raise UsageError(f"the periods {tuple(period)} hold whole numbers of cells together only at frequencies of "
                         f"{step / first:.6g} and its multiples, over twice the default {frequency:.3g}: give "
                         "--frequency or --feature-size, or periods in a simpler ratio")
    return max(step, math.floor(first * frequency / step) * step) / first


def _as_triple(value):
    if isinstance(value, (list, tuple)):
        return tuple(value)
    return (value, value, value)


def resolved_amplitude(s: Settings, diagonal: float, noise: Noise) -> float:
    """Absolute amplitude: the given one (times the diagonal unless ``--absolute``), else 0.2 feature sizes."""
    if s.amplitude is None:
        return default_amplitude(1.0 / noise.frequency)
    if not is_finite_real(s.amplitude):
        raise UsageError(f"--amplitude must be a finite number, got {s.amplitude!r}")
    return _scaled("--amplitude", float(s.amplitude), s.absolute, diagonal)


def resolved_target_edge_length(s: Settings, diagonal: float) -> float | None:
    """Absolute target edge length for subdivision, or None."""
    if s.target_edge_length is None:
        return None
    return _scaled("--target-edge-length", float(s.target_edge_length), s.absolute, diagonal)


def _scaled(option: str, value: float, absolute: bool, diagonal: float) -> float:
    """``value`` in world units (times ``diagonal`` unless ``absolute``); UsageError if that is past float range."""
    if absolute:
        return value
    scaled = value * diagonal
    if not math.isfinite(scaled):
        raise UsageError(f"{option} {value:g} times the mesh's diagonal ({diagonal:.6g}) is past the float range")
    return scaled
