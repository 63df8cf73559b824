"""Live tuning: the displaced mesh in a window with sliders for amplitude, feature size, octaves and seed.

The mesh is uploaded to the device once as a ``wp.array`` mesh and prepared
once (:func:`prepare_on_device`); every slider change re-displaces that
PreparedMesh into the previous result's arrays (``displace(..., out=last)``:
no allocation) and writes the new points, normals and colours into the
pyvista mesh's own arrays, so VTK redraws the same mesh object.

Slider values are rounded to 3 significant digits (feature size: to a whole
number of lattice cells per period when the noise tiles), so the command
line the ``c`` key prints is short and reproduces exactly what the window
shows; the ``t`` key saves the same settings as a ``--preset`` TOML.

pyvista is imported when a window is built, as in :mod:`perlin_warp.preview`.
"""

from __future__ import annotations

import dataclasses
import sys
import time
import warnings

import numpy as np
import warp as wp

from .cli.command_line import displace_command, preset_toml, values_from_api
from .defaults import default_amplitude
from .displace import CoarseMeshWarning, bump, check_prepared_options, default_noise, displace, octave_weights
from .framing import check_extent, face_points
from .meshes import read_mesh
from .params import check_noise, whole_cell_step
from .resolution import PREPARE_OPTIONS, normal_disagreement
from .surface import DEFAULT_MAX_TRIANGLES, PreparedMesh, prepare

SLIDERS = ("amplitude", "feature_size", "octaves", "seed")
# Slider ranges around the starting value.
RANGE_FACTOR = 4.0
MIN_OCTAVE_RANGE = 8
MIN_SEED_RANGE = 99
# The reference noise (seed=None) sits at this end of the seed slider; negative seeds are for the command line.
REFERENCE_SEED = -1
# Space kept free above the mesh for the two rows of sliders (fraction of the window height).
SLIDER_MARGINS = (0.27, 0.04, 0.22, 0.04)
DISPLACE_OPTIONS = ("direction", "normals", "midlevel", "antialias")
# Sliders follow the mouse while dragging when a change takes less than this; else they apply on release.
LIVE_DRAG_SECONDS = 0.1
KEYS = {"c": "print the displace command", "t": "save a preset"}


def prepare_on_device(mesh, **prepare_kwargs) -> PreparedMesh:
    """``mesh`` uploaded once as ``(wp.array vertices, wp.array faces[, normals])`` and prepared.

    ``prepare_kwargs`` are :func:`perlin_warp.prepare`'s. A PreparedMesh of a
    ``wp.array`` mesh is returned as it is. Only a Warp mesh takes ``out=``,
    which is what makes re-displacing cheap.
    """
    if isinstance(mesh, PreparedMesh):
        k = prepare_kwargs  # refused as displace() refuses them for a PreparedMesh
        check_prepared_options(mesh, k.get("weld", True), k.get("weighting"), k.get("subdivide", 0),
                               k.get("target_edge_length"), k.get("max_triangles", DEFAULT_MAX_TRIANGLES),
                               k.get("crease_angle"))
        if mesh.mesh.kind != "warp":
            raise ValueError(
                "tune takes the mesh itself (or a PreparedMesh of a wp.array mesh), not a PreparedMesh of a "
                "host mesh: it prepares a device copy once, so that every change can write in place"
            )
        return mesh
    info = read_mesh(mesh)
    if info.kind == "warp":
        return prepare(mesh, **prepare_kwargs)
    from ._launch import resolve_device

    device = resolve_device(prepare_kwargs.pop("device", None))
    points = wp.array(np.ascontiguousarray(info.vertices, dtype=np.float32), dtype=wp.vec3, device=device)
    triangles = wp.array(np.ascontiguousarray(info.triangles, dtype=np.int32), dtype=wp.vec3i, device=device)
    arrays = (points, triangles)
    if info.normals is not None:
        arrays += (wp.array(np.ascontiguousarray(info.normals, dtype=np.float32), dtype=wp.vec3, device=device),)
    return prepare(arrays, device=device, **prepare_kwargs)


def _round(value: float) -> float:
    """``value`` to 3 significant digits (0 stays 0)."""
    return 0.0 if value == 0 else float(f"{value:.3g}")


class Tuner:
    """A displaced mesh on screen whose noise settings change live.

    Build it with :meth:`open` (or ``preview(mesh, tune=True)``); :meth:`set`
    changes settings from code exactly as the sliders do; :meth:`command`
    and :meth:`save_preset` give the settings back as a ``perlin-warp
    displace`` command line or a ``--preset`` file.

    Attributes
    ----------
    prepared : PreparedMesh of a wp.array mesh
    noise : Noise
        The current field (world units).
    amplitude : float
        The current amplitude (world units).
    values : dict
        The current settings as :data:`perlin_warp.cli.options.DEFAULTS`
        option values (what the command line and the preset hold).
    scale : float
        World units per slider unit of amplitude and feature size (the
        bounding-box diagonal for the CLI's relative lengths, else 1).
    result : DisplacedMesh of wp.array
        The latest displacement; each change overwrites its arrays.
    poly : pyvista.PolyData
        The mesh on screen; each change overwrites its points and point data.
    plotter : pyvista.Plotter
    sliders : dict of vtkSliderWidget
        By name: ``amplitude``, ``feature_size``, ``octaves``, ``seed``.
    seconds : float
        Wall time of the latest change (displacement and mesh update, not the redraw).
    live_drag : bool
        Whether the sliders apply while dragging (a change took under
        :data:`LIVE_DRAG_SECONDS` when the window was built) or on release.
    """

    def __init__(self, prepared, *, noise, amplitude, values, scale, bump=False, scalars="height",
                 input_path="IN", output_path="OUT", preset_path="perlin-warp-preset.toml", stream=None,
                 **displace_options):  # fmt: skip
        self.prepared = prepared
        self.noise = noise
        self.amplitude = float(amplitude)
        self.values = dict(values)
        self.scale = float(scale)
        self.bump = bool(bump)
        self.scalars = scalars
        self.input_path, self.output_path, self.preset_path = input_path, output_path, preset_path
        self.stream = stream
        self.options = {k: v for k, v in displace_options.items() if k in DISPLACE_OPTIONS}
        self.result = self._displaced(out=None)
        self.poly = None
        self.plotter = None
        self.actor = None
        self.sliders = {}
        self._shown = {}  # slider name -> the value it shows (slider units)
        self.seconds = 0.0
        self.live_drag = False

    # --- building -------------------------------------------------------------------------

    @classmethod
    def open(cls, mesh, *, noise=None, amplitude=None, bump=False, scalars="height", up="auto", off_screen=None,
             window_size=(1000, 800), cmap="viridis", values=None, scale=1.0, input_path="IN", output_path="OUT",
             preset_path="perlin-warp-preset.toml", stream=None, **displace_kwargs):  # fmt: skip
        """Prepare ``mesh`` on the device once, displace it, and build the window (not shown yet: :meth:`show`).

        ``mesh``, ``noise``, ``amplitude``, ``bump``, ``scalars``, ``up`` and
        ``displace_kwargs`` are as in :func:`perlin_warp.preview.preview`
        (None: displace()'s defaults for this mesh). ``values`` and ``scale``
        say how the settings read as options (default: ``--absolute`` world
        units, from the API arguments); the CLI passes its own, with the
        paths the printed command names. Raises ValueError for a mesh with
        all its vertices at one point.
        """
        options = dict(displace_kwargs)
        prepare_kwargs = {k: options.pop(k) for k in PREPARE_OPTIONS if k in options}
        prepared = prepare_on_device(mesh, **prepare_kwargs)
        check_extent(face_points(prepared.points.numpy(), prepared.triangles.numpy()))
        noise = default_noise(prepared) if noise is None else check_noise(noise)
        if amplitude is None:
            amplitude = default_amplitude(1.0 / noise.frequency)
        if values is None:
            if isinstance(mesh, PreparedMesh):  # what prepare() fixed, as options
                prepare_kwargs.update(subdivide=mesh.levels, weighting=mesh.weighting)
            values = values_from_api(noise, amplitude, bump=bump, **prepare_kwargs, **options)
        tuner = cls(prepared, noise=noise, amplitude=amplitude, values=values, scale=scale, bump=bump,
                    scalars=scalars, input_path=input_path, output_path=output_path, preset_path=preset_path,
                    stream=stream, **options)  # fmt: skip
        tuner.build(up=up, off_screen=off_screen, window_size=window_size, cmap=cmap)
        return tuner

    def build(self, *, up="auto", off_screen=None, window_size=(1000, 800), cmap="viridis") -> None:
        """The window: the displaced mesh, its colour bar, four sliders, the key help and a status line."""
        from . import scene

        # Copies: the window's arrays must not alias the device result's memory (they are written separately).
        result = self.result
        vertices, normals, height = (np.array(a.numpy()) for a in (result.vertices, result.normals, result.height))
        triangles = self.prepared.triangles.numpy()
        self.poly = scene.polydata(vertices, triangles, normals=normals, height=height)
        values = self._colours()
        if self.scalars == "resolution":
            self.poly.point_data["resolution"] = values
        self.plotter = scene.plotter(scene.use_off_screen(off_screen), window_size, shape=(1, 1))
        self.actor = scene.add_colored(self.plotter, self.poly, self.scalars, values, cmap)
        start = time.perf_counter()
        self.result = self._displaced(out=self.result)  # the same settings again, warm: what a change costs
        self.live_drag = time.perf_counter() - start < LIVE_DRAG_SECONDS
        self._add_sliders()
        help_text = "   ".join(f"{key}: {what}" for key, what in KEYS.items())
        self.plotter.add_text(help_text, position="lower_left", font_size=scene.font_size(self.plotter, 8), name="keys")
        self.plotter.add_key_event("c", self.print_command)
        self.plotter.add_key_event("t", self._save_preset_key)
        self._show_status()
        base = self.prepared.points.numpy()
        up_index = scene.resolve_up(up, base, triangles)
        scene.frame(self.plotter, face_points(np.asarray(self.poly.points), triangles), up_index, margins=SLIDER_MARGINS,
                    surface=(base, triangles))

    def _add_sliders(self) -> None:
        unit = "world units" if self.values.get("absolute") else "x diagonal"
        amplitude = self.amplitude / self.scale
        feature = 1.0 / (self.noise.frequency * self.scale)
        if amplitude != 0:
            amplitude_range = sorted((0.0, RANGE_FACTOR * amplitude))
        else:
            amplitude_range = (0.0, RANGE_FACTOR * default_amplitude(feature))
        seed = REFERENCE_SEED if self.noise.seed is None else self.noise.seed
        specs = {
            "amplitude": (amplitude_range, amplitude, f"amplitude ({unit})", "%.3g", (0.04, 0.92), (0.46, 0.92)),
            "feature_size": ((feature / RANGE_FACTOR, feature * RANGE_FACTOR), feature, f"feature size ({unit})",
                             "%.3g", (0.54, 0.92), (0.96, 0.92)),
            "octaves": ((1, max(MIN_OCTAVE_RANGE, self.noise.octaves)), self.noise.octaves, "octaves", "%.0f",
                        (0.04, 0.79), (0.46, 0.79)),
            "seed": ((min(REFERENCE_SEED, seed), max(MIN_SEED_RANGE, seed)), seed, "seed (-1: Perlin's reference)", "%.0f",
                     (0.54, 0.79), (0.96, 0.79)),
        }  # fmt: skip
        self._shown = {name: spec[1] for name, spec in specs.items()}
        for name, (rng, value, title, fmt, a, b) in specs.items():
            self.sliders[name] = self.plotter.add_slider_widget(
                self._slider_callback(name), rng, value=value, title=title, pointa=a, pointb=b, fmt=fmt,
                pass_widget=True, interaction_event="always" if self.live_drag else "end", style="modern",
                title_height=0.022,
            )  # fmt: skip

    def _slider_callback(self, name):
        def on_change(value, widget):
            if name not in self.sliders:  # pyvista calls back once while adding the slider: not a change
                return
            if name in ("octaves", "seed"):
                value = int(round(value))
                setting = {name: None if name == "seed" and value == REFERENCE_SEED else value}
            else:
                value = _round(value)
                setting = {name: value}
            if value != self._shown[name]:
                try:
                    self.set(**setting)
                except ValueError as exc:
                    self._say(f"tuner: {exc}", error=True)
            widget.GetRepresentation().SetValue(self._shown[name])

        return on_change

    # --- changing -------------------------------------------------------------------------

    _UNSET = object()

    def set(self, *, amplitude=None, feature_size=None, octaves=None, seed=_UNSET) -> None:
        """Change settings as the sliders do and re-displace once.

        ``amplitude`` and ``feature_size`` are in slider units (world units
        times :attr:`scale`: fractions of the diagonal for the CLI's relative
        lengths); ``seed`` None is Perlin's reference noise. A feature size
        on a periodic noise snaps to a whole number of lattice cells per
        period. Raises ValueError (the Noise's message) for values the noise
        cannot take; nothing changes then.
        """
        values = dict(self.values)
        amplitude_world = self.amplitude
        changes = {}
        if amplitude is not None:
            values["amplitude"] = float(amplitude)
            amplitude_world = float(amplitude) * self.scale
        if feature_size is not None:
            feature_size = self._whole_cells(float(feature_size))
            values["feature_size"], values["frequency"] = feature_size, None
            changes["frequency"] = 1.0 / (feature_size * self.scale)  # as the CLI resolves --feature-size
            if values.get("amplitude") is None:
                # The window keeps the amplitude it shows; the command must say it, or displace would work
                # out a default from the new feature size.
                values["amplitude"] = _round(self.amplitude / self.scale)  # (as a slider would: a short number)
                amplitude_world = values["amplitude"] * self.scale
        if octaves is not None:
            values["octaves"] = changes["octaves"] = int(octaves)
        if seed is not self._UNSET:
            values["seed"] = changes["seed"] = seed
        noise = dataclasses.replace(self.noise, **changes) if changes else self.noise  # ValueError: nothing changed
        start = time.perf_counter()
        before = self.values, self.noise, self.amplitude, dict(self._shown)
        self.values, self.noise, self.amplitude = values, noise, amplitude_world
        self._shown.update(self._slider_values(amplitude, feature_size, octaves, seed))
        try:
            self.result = self._displaced(out=self.result)  # (its checks come before it writes)
        except ValueError:
            self.values, self.noise, self.amplitude, self._shown = before  # refused: nothing changed
            raise
        if self.poly is not None:
            self._update_mesh()
        self.seconds = time.perf_counter() - start
        for name, widget in self.sliders.items():  # a change from code moves the sliders too
            widget.GetRepresentation().SetValue(self._shown[name])
        if self.plotter is not None:
            self._show_status()
            self.plotter.render()

    def _slider_values(self, amplitude, feature_size, octaves, seed) -> dict:
        shown = {"amplitude": amplitude, "feature_size": feature_size, "octaves": octaves}
        shown = {k: v for k, v in shown.items() if v is not None}
        if seed is not self._UNSET:
            shown["seed"] = REFERENCE_SEED if seed is None else seed
        return shown

    def _whole_cells(self, feature_size: float) -> float:
        """``feature_size`` (slider units) nudged so that every periodic axis holds a whole number of cells.

        The cells across the first periodic axis are rounded to the nearest
        multiple of :func:`perlin_warp.params.whole_cell_step` (at least one
        such multiple), as the command line's default frequency is.
        """
        period = self.noise.period
        if period is None:
            return feature_size
        first = next(p for p in period if p is not None)
        step = whole_cell_step(period)
        cells = max(step, round(first / (feature_size * self.scale) / step) * step)
        return first / cells / self.scale

    def _displaced(self, out):
        function = bump if self.bump else displace
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", CoarseMeshWarning)  # the status line says how many octaves fit
            return function(self.prepared, self.noise, amplitude=self.amplitude, out=out, **self.options)

    def _colours(self):
        if self.scalars == "height":
            return self.result.height.numpy()
        if self.scalars == "resolution":
            options = {k: v for k, v in self.options.items() if k != "normals"}
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", CoarseMeshWarning)
                return normal_disagreement(self.prepared, self.noise, amplitude=self.amplitude, **options)
        return None

    def _update_mesh(self) -> None:
        """Write the latest result into the pyvista mesh's own arrays (no new VTK objects)."""
        from .scene import color_range

        poly = self.poly
        poly.points[:] = self.result.vertices.numpy()
        poly.GetPoints().Modified()
        poly.point_data["Normals"][:] = self.result.normals.numpy()
        poly.point_data["height"][:] = self.result.height.numpy()
        values = self._colours()
        if self.scalars == "resolution":
            poly.point_data["resolution"][:] = values
        for name in poly.point_data:
            poly.GetPointData().GetArray(name).Modified()
        poly.Modified()
        if values is not None and self.actor is not None:
            self.actor.mapper.scalar_range = color_range(values)

    def _show_status(self) -> None:
        fit = sum(octave_weights(self.noise, self.prepared.mean_edge_length, self.options.get("antialias", True)))
        status = f"{fit:.1f} of {self.noise.octaves} octaves fit this mesh"
        if self.seconds:
            status += f"   last change {1e3 * self.seconds:.0f} ms"
        from .scene import font_size

        self.plotter.add_text(status, position="lower_right", font_size=font_size(self.plotter, 8), name="status")

    # --- giving the settings back ---------------------------------------------------------

    def command(self) -> str:
        """The ``perlin-warp displace IN OUT ...`` command line that gives the current settings."""
        return displace_command(self.values, self.input_path, self.output_path)

    def print_command(self) -> None:
        self._say(self.command())

    def save_preset(self, path=None) -> str:
        """Write the current settings to the TOML ``path`` (default :attr:`preset_path`) for ``--preset``; the path.

        Written atomically. Raises ValueError for settings TOML cannot hold
        (a period with a 'none' axis) and OSError when it cannot be written.
        """
        from .cli.files import write_atomically

        path = str(path or self.preset_path)
        header = f"perlin-warp preset, saved by the tuner\nuse: perlin-warp displace IN OUT --preset {path}"
        write_atomically(path, preset_toml(self.values, header=header).encode())
        return path

    def _save_preset_key(self) -> None:
        try:
            path = self.save_preset()
        except (ValueError, OSError) as exc:
            self._say(f"tuner: cannot save the preset: {exc}", error=True)
            return
        self._say(f"saved preset {path}   (perlin-warp displace {self.input_path} OUT --preset {path})")

    def _say(self, message: str, error: bool = False) -> None:
        stream = self.stream or (sys.stderr if error else sys.stdout)
        print(message, file=stream, flush=True)

    def show(self) -> None:
        """Open the window (blocks until it is closed)."""
        self.plotter.show()

    def close(self) -> None:
        if self.plotter is not None:
            self.plotter.close()
