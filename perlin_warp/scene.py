"""pyvista scene pieces shared by the preview and the tuner: window, meshes, colour bar, glyphs, camera.

pyvista (and so VTK) is imported inside the functions only, as everywhere in
perlin_warp; this module itself loads without it.
"""

from __future__ import annotations

import os
import sys

import numpy as np

from .framing import AXES, camera, facing, up_axis

UP_CHOICES = ("auto", "x", "y", "z")
# Normal glyphs: at most this many arrows, each this fraction of the diagonal long.
MAX_GLYPHS = 2000
GLYPH_LENGTH = 0.025
BASE_COLOR = "lightgray"
# Panel margins (top, right, bottom, left) the mesh stays out of: the title above, the colour bar below.
MARGINS = (0.08, 0.05, 0.05, 0.05)
MARGINS_WITH_BAR = (0.08, 0.05, 0.22, 0.05)
TITLES = {"height": "height (world units)", "resolution": "normal error (degrees)"}


def has_display() -> bool:
    """Whether an interactive window can open: False on Linux without ``DISPLAY`` or ``WAYLAND_DISPLAY``.

    With only ``DISPLAY`` set, the X server is asked (Xlib's ``XOpenDisplay``,
    when libX11 loads): a display left over from a closed session gave two
    VTK warnings, no window and exit code 0.
    """
    if not sys.platform.startswith("linux"):
        return True
    if os.environ.get("WAYLAND_DISPLAY"):
        return True
    return bool(os.environ.get("DISPLAY")) and _x_server_answers()


def _x_server_answers() -> bool:
    """Whether the X server of ``DISPLAY`` accepts a connection (True when libX11 cannot be loaded to ask)."""
    import ctypes
    import ctypes.util

    name = ctypes.util.find_library("X11")
    try:
        xlib = ctypes.CDLL(name or "libX11.so.6")
    except OSError:
        return True  # (VTK then says what it finds)
    xlib.XOpenDisplay.restype = ctypes.c_void_p
    xlib.XOpenDisplay.argtypes = [ctypes.c_char_p]
    xlib.XCloseDisplay.argtypes = [ctypes.c_void_p]
    display = xlib.XOpenDisplay(None)
    if not display:
        return False
    xlib.XCloseDisplay(display)
    return True


def host(array) -> np.ndarray:
    return np.asarray(array.numpy() if hasattr(array, "numpy") else array)


def polydata(points, faces, normals=None, height=None):
    """A new pyvista.PolyData of ``points`` (n, 3) and ``faces`` (m, k); ``normals`` set active when given.

    ``faces`` may be numpy, a ``wp.array`` of ``wp.vec3i`` or anything with
    ``.numpy()``; polygons of one size ``k >= 3`` stay polygons.
    """
    import pyvista as pv

    faces = host(faces)
    poly = pv.PolyData.from_regular_faces(host(points), faces.reshape(len(faces), -1))
    if normals is not None:
        poly.point_data["Normals"] = np.asarray(normals, dtype=np.float32)
        poly.point_data.active_normals_name = "Normals"
    if height is not None:
        poly.point_data["height"] = np.asarray(height, dtype=np.float32)
    return poly


def use_off_screen(off_screen, screenshot=None) -> bool:
    """Off-screen when there is a ``screenshot`` to take, else as asked, else when no display is available."""
    if screenshot is not None:
        return True
    if off_screen is not None:
        return bool(off_screen)
    return not has_display()  # an interactive window could not open


def plotter(off_screen: bool, window_size, shape=(1, 2), **options):
    """A pyvista.Plotter of ``shape`` subplots; RuntimeError when VTK cannot render here.

    ``options``: other keywords of ``pyvista.Plotter`` (``border``, ...).
    """
    try:
        import pyvista as pv
        from vtkmodules.vtkCommonCore import vtkLogger

        # Off-screen, VTK first tries an X window and logs "bad X server
        # connection" before falling back to EGL/OSMesa: not news to the user.
        verbosity = vtkLogger.GetCurrentVerbosityCutoff()
        if off_screen:
            vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_ERROR)
        try:
            result = pv.Plotter(shape=shape, off_screen=off_screen, window_size=tuple(window_size), **options)
            supported = bool(result.ren_win.SupportsOpenGL())
        finally:
            vtkLogger.SetStderrVerbosity(verbosity)
    except TypeError:  # (a keyword pyvista.Plotter does not take: the caller's mistake, not the machine's)
        raise
    except Exception as error:  # VTK raises many kinds here; all mean "no rendering"
        raise RuntimeError(f"pyvista cannot open a VTK render window here ({error})") from error
    if not supported:
        result.close()
        raise RuntimeError("pyvista cannot render here: VTK found no usable OpenGL context (no display, EGL or OSMesa)")
    return result


# The colour bar, in fractions of its panel: a horizontal bar at the bottom centre.
BAR_X, BAR_Y, BAR_WIDTH, BAR_HEIGHT = 0.2, 0.02, 0.6, 0.09
# Its labels sit under the bar, its title above it.
BAR_TITLE_GAP = 0.01


# Font sizes are chosen for a 600-pixel-high window and scale with it (within these bounds).
REFERENCE_HEIGHT = 600
FONT_SCALE_RANGE = (0.5, 2.0)


def font_size(plotter, size: float) -> int:
    """``size`` (points at a 600-pixel-high window) for this plotter's window height."""
    lo, hi = FONT_SCALE_RANGE
    scale = min(hi, max(lo, plotter.window_size[1] / REFERENCE_HEIGHT))
    return max(5, round(size * scale))


def scalar_bar_args(title: str, label_size: int = 12) -> dict:
    """pyvista ``scalar_bar_args`` for the colour bar; :func:`title_above` then moves the title out of it."""
    return {
        "title": title,
        "n_labels": 3,
        "fmt": "%.3g",
        "position_x": BAR_X,
        "position_y": BAR_Y,
        "width": BAR_WIDTH,
        "height": BAR_HEIGHT,
        "label_font_size": label_size,
        "unconstrained_font_size": True,
    }


def title_above(plotter) -> None:
    """Labels under each colour bar, its title in a text of its own above it: they cannot overlap.

    VTK lays out a horizontal bar's title and labels on the same side, in
    the bar's own box, where the centred title covers the middle label
    whatever the font sizes (seen on 1200 x 600 screenshots).
    """
    for key, bar in plotter.scalar_bars.items():
        title = bar.GetTitle() or key
        bar.SetTitle("")
        bar.SetTextPositionToPrecedeScalarBar()
        text = plotter.add_text(
            title, position=(BAR_X + BAR_WIDTH / 2, BAR_Y + BAR_HEIGHT + BAR_TITLE_GAP), viewport=True,
            font_size=font_size(plotter, 10), color="black", name=f"colour bar title {key}",
        )  # fmt: skip
        text.GetTextProperty().SetJustificationToCentered()


def add_glyphs(plotter, poly, normals):
    """Arrows along ``normals`` at up to :data:`MAX_GLYPHS` evenly spread vertices."""
    import pyvista as pv

    n = poly.n_points
    picked = np.unique(np.linspace(0, n - 1, min(n, MAX_GLYPHS)).round().astype(np.int64))
    seeds = pv.PolyData(np.asarray(poly.points)[picked])
    seeds.point_data["Normals"] = np.asarray(normals)[picked]
    arrows = seeds.glyph(orient="Normals", scale=False, factor=GLYPH_LENGTH * poly.length, geom=pv.Arrow())
    plotter.add_mesh(arrows, color="crimson", name="normal glyphs")


def add_colored(plotter, poly, scalars, values, cmap):
    """Add ``poly`` coloured by ``values`` (named ``scalars``), or plain when ``values`` is None; the actor."""
    if values is None:
        return plotter.add_mesh(poly, color=BASE_COLOR, smooth_shading=True, name="displaced")
    actor = plotter.add_mesh(
        poly, scalars=scalars, cmap=cmap, clim=color_range(values), smooth_shading=True, name="displaced",
        scalar_bar_args=scalar_bar_args(TITLES[scalars], font_size(plotter, 12)),
    )  # fmt: skip
    title_above(plotter)
    return actor


def color_range(values) -> tuple:
    lo, hi = float(np.min(values)), float(np.max(values))
    return lo, (hi if hi > lo else lo + max(abs(lo), 1.0) * 1e-6)


def resolve_up(up, points, triangles) -> int:
    """Axis index for ``up`` ("auto" guesses: :func:`perlin_warp.framing.up_axis`); ValueError otherwise."""
    if up not in UP_CHOICES:
        raise ValueError(f"up = {up!r} is invalid: must be 'auto', 'x', 'y' or 'z'")
    return up_axis(points, triangles) if up == "auto" else AXES.index(up)


def frame(plotter, points, up: int, margins=None, surface=None) -> None:
    """Point the (linked) camera of ``plotter`` so ``points`` fill each panel (:func:`perlin_warp.framing.camera`).

    ``margins`` (top, right, bottom, left; fractions of the panel) default
    to :data:`MARGINS_WITH_BAR` when the plotter has a colour bar, else :data:`MARGINS`.
    ``surface``: ``(points, triangles)`` of the mesh shown, so that a
    one-sided one is looked at from the side it faces (:func:`perlin_warp.framing.facing`).
    """
    width, height = plotter.window_size
    rows, cols = plotter.shape
    aspect = (width / cols) / (height / rows)
    if margins is None:
        margins = MARGINS_WITH_BAR if plotter.scalar_bars else MARGINS
    view_angle = plotter.camera.view_angle
    faces_toward = facing(*surface) if surface is not None else None
    position, focal, view_up = camera(points, up, aspect=aspect, view_angle=view_angle, margins=margins,
                                      faces_toward=faces_toward)
    plotter.camera.position = tuple(position)
    plotter.camera.focal_point = tuple(focal)
    plotter.camera.up = tuple(view_up)
    for renderer in plotter.renderers:
        renderer.reset_camera_clipping_range()
