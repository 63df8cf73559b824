"""Option values -> a ``perlin-warp displace`` command line or a ``--preset`` TOML, and API arguments -> option values.

The values are a dict keyed by the names of :data:`perlin_warp.cli.options.DEFAULTS`
(what :func:`perlin_warp.cli.options.settings` merges). Both forms list only
the values that differ from the defaults, and each reads back as the same
values: :func:`displace_arguments` parsed by the CLI's parser, or
:func:`preset_toml` read as ``--preset``, give back what went in (numbers
are written in their shortest round-trip form). Where the CLI lets one value
win over another (``frequency`` over ``feature_size``), only the winner is written.
"""

from __future__ import annotations

import json
import math
import shlex

from .options import DEFAULTS

# Boolean options whose flag says the opposite of the value name.
_NEGATED_FLAGS = {"antialias": "--no-antialias", "weld": "--no-weld"}
# displace() keywords that are options of the same name.
_API_OPTIONS = ("direction", "normals", "midlevel", "antialias", "weld", "weighting", "subdivide", "target_edge_length",
                "crease_angle")
# Options of the displace command, in the order --help lists them.
OPTION_ORDER = tuple(DEFAULTS)


def _number(value) -> str:
    if isinstance(value, bool):
        raise ValueError(f"expected a number, got {value!r}")
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"cannot write the non-finite number {value!r}")
        return repr(value)  # shortest text that parses back to the same float
    return str(int(value))


def _triple_text(value) -> str:
    if isinstance(value, (tuple, list)):
        return ",".join("none" if v is None else _number(v) for v in value)
    return _number(value)


def _text(name: str, value) -> str:
    """The argument text of option ``name`` for ``value``."""
    if name in ("period", "offset") or (name == "direction" and not isinstance(value, str)):
        return _triple_text(value)
    if isinstance(value, str):
        return value
    return _number(value)


def changed_values(values: dict) -> dict:
    """The entries of ``values`` that differ from :data:`DEFAULTS`, in DEFAULTS order.

    ``feature_size`` is dropped when a ``frequency`` is given (the frequency wins).
    """
    unknown = sorted(set(values) - set(DEFAULTS))
    if unknown:
        raise ValueError(f"unknown option(s) {', '.join(unknown)} (known: {', '.join(sorted(DEFAULTS))})")
    changed = {}
    for name in OPTION_ORDER:
        value = values.get(name, DEFAULTS[name])
        if name == "feature_size" and values.get("frequency") is not None:
            continue
        if value is None or _same(value, DEFAULTS[name]):
            continue
        changed[name] = value
    return changed


def _same(a, b) -> bool:
    if isinstance(a, (tuple, list)) and isinstance(b, (tuple, list)):
        return tuple(a) == tuple(b)
    return type(a) is type(b) and a == b or (not isinstance(a, bool) and not isinstance(b, bool) and a == b)


def displace_arguments(values: dict) -> list:
    """``perlin-warp displace`` options (argv items, without IN and OUT) that give ``values``."""
    argv = []
    for name, value in changed_values(values).items():
        flag = "--" + name.replace("_", "-")
        if name in _NEGATED_FLAGS:
            if value is False:
                argv.append(_NEGATED_FLAGS[name])
            continue
        if isinstance(value, bool):  # bump, absolute
            if value:
                argv.append(flag)
            continue
        text = _text(name, value)
        # "--offset=-1,0,0": a value that starts with '-' would read as an option of its own.
        argv.extend([f"{flag}={text}"] if text.startswith("-") else [flag, text])
    return argv


def displace_command(values: dict, input_path: str = "IN", output_path: str = "OUT") -> str:
    """The shell command ``perlin-warp displace IN OUT ...`` for ``values``, quoted for a POSIX shell."""
    # A path that starts with '-' would read as an option: "./-name" is the same file.
    paths = [f"./{p}" if str(p).startswith("-") else str(p) for p in (input_path, output_path)]
    argv = ["perlin-warp", "displace", *paths] + displace_arguments(values)
    return shlex.join(argv)


def preset_toml(values: dict, header: str | None = None) -> str:
    """A ``--preset`` TOML file (text) for ``values``: one ``name = value`` line per changed option.

    A ``period`` axis that is not periodic is written ``"none"`` (TOML has
    no null), as the preset reader takes it.
    """
    lines = [f"# {line}" for line in (header or "").splitlines()]
    for name, value in changed_values(values).items():
        lines.append(f"{name} = {_toml_value(name, value)}")
    return "\n".join(lines) + "\n"


def _toml_value(name: str, value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a valid TOML basic string
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join('"none"' if v is None else _number(v) for v in value) + "]"
    return _number(value)


def values_from_api(noise, amplitude: float, *, bump: bool = False, **displace_options) -> dict:
    """Option values (``--absolute``: world units) for ``displace(mesh, noise, amplitude=..., **displace_options)``.

    ``noise`` is a :class:`perlin_warp.Noise`; ``displace_options`` the
    other keywords of :func:`perlin_warp.displace` (``max_triangles`` has no
    option and is left out). ``device`` is kept only when it is a string.
    """
    values = dict(DEFAULTS)
    values.update(
        absolute=True,
        frequency=float(noise.frequency),
        octaves=int(noise.octaves),
        lacunarity=float(noise.lacunarity),
        gain=float(noise.gain),
        seed=noise.seed,
        fractal=noise.fractal,
        period=None if noise.period is None else tuple(None if p is None else float(p) for p in noise.period),
        offset=tuple(float(o) for o in noise.offset),
        ridge_offset=float(noise.ridge_offset),
        basis=noise.basis,
        warp=float(noise.warp),
        warp_octaves=noise.warp_octaves,
        amplitude=float(amplitude),
        bump=bool(bump),
    )
    for name in _API_OPTIONS:
        if name in displace_options:
            value = displace_options[name]
            if name == "direction" and not isinstance(value, str):
                value = tuple(float(v) for v in value)
            elif name in ("midlevel", "target_edge_length", "crease_angle") and value is not None:
                value = float(value)
            values[name] = value
    device = displace_options.get("device")
    if isinstance(device, str):
        values["device"] = device
    return values
