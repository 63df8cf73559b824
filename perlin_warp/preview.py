"""Side-by-side pyvista preview: the base mesh and the displaced one, with linked cameras.

pyvista (and so VTK) is imported inside the functions only: ``import
perlin_warp`` stays free of VTK, and only a caller who previews pays for it.

Shading uses the normals perlin_warp computed, not VTK's: pyvista 0.49's
smooth-shading stage passes a PolyData through unchanged when it has active
point normals and ``split_sharp_edges`` is off (``SmoothShadingAlgorithm``),
so both meshes get their ``"Normals"`` set active before ``add_mesh``.
"""

from __future__ import annotations

import os
import sys

import numpy as np

from .displace import displace
from .meshes import result_arrays
from .resolution import PREPARE_OPTIONS, normal_disagreement
from .surface import PreparedMesh, prepare

SCALARS = ("height", "resolution", None)
# Normal glyphs: at most this many arrows, each this fraction of the diagonal long.
MAX_GLYPHS = 2000
GLYPH_LENGTH = 0.025
_BASE_COLOR = "lightgray"


def _host(array) -> np.ndarray:
    return np.asarray(array.numpy() if hasattr(array, "numpy") else array)


def _polydata(mesh, normals=None, height=None):
    """A new pyvista.PolyData of any supported mesh kind; ``normals`` set active when given.

    Never modifies ``mesh``: a pyvista input is shallow-copied (new point
    data, shared arrays), so activating arrays does not touch the caller's.
    """
    import pyvista as pv

    if isinstance(mesh, pv.PolyData):
        poly = mesh.copy(deep=False)
    elif hasattr(mesh, "vertices") and hasattr(mesh, "faces"):  # Trimesh or DisplacedMesh
        poly = pv.PolyData.from_regular_faces(_host(mesh.vertices), _host(mesh.faces).reshape(len(mesh.faces), -1))
    elif isinstance(mesh, (tuple, list)):
        faces = _host(mesh[1])
        poly = pv.PolyData.from_regular_faces(_host(mesh[0]), faces.reshape(faces.shape[0], -1))
    else:
        raise TypeError(f"cannot preview a {type(mesh).__name__}")
    if normals is not None:
        poly.point_data["Normals"] = np.asarray(normals, dtype=np.float32)
        poly.point_data.active_normals_name = "Normals"
    if height is not None:
        poly.point_data["height"] = np.asarray(height, dtype=np.float32)
    return poly


def _off_screen(off_screen, screenshot) -> bool:
    if screenshot is not None:
        return True
    if off_screen is not None:
        return bool(off_screen)
    # No display server on Linux: an interactive window could not open.
    headless = sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return headless


def _plotter(off_screen: bool, window_size):
    try:
        import pyvista as pv

        from vtkmodules.vtkCommonCore import vtkLogger

        # Off-screen, VTK first tries an X window and logs "bad X server
        # connection" before falling back to EGL/OSMesa: not news to the user.
        verbosity = vtkLogger.GetCurrentVerbosityCutoff()
        if off_screen:
            vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_ERROR)
        try:
            plotter = pv.Plotter(shape=(1, 2), off_screen=off_screen, window_size=tuple(window_size))
            supported = bool(plotter.ren_win.SupportsOpenGL())
        finally:
            vtkLogger.SetStderrVerbosity(verbosity)
    except Exception as error:  # VTK raises many kinds here; all mean "no rendering"
        raise RuntimeError(f"pyvista cannot open a VTK render window here ({error})") from error
    if not supported:
        plotter.close()
        raise RuntimeError("pyvista cannot render here: VTK found no usable OpenGL context (no display, EGL or OSMesa)")
    return plotter


def _bar(title: str) -> dict:
    # Bottom of the right panel, narrow enough that the end labels stay inside it.
    return {
        "title": title,
        "n_labels": 3,
        "fmt": "%.3g",
        "position_x": 0.2,
        "position_y": 0.03,
        "width": 0.6,
        "height": 0.08,
        "title_font_size": 14,
        "label_font_size": 12,
    }


def _add_glyphs(plotter, poly, normals):
    """Arrows along ``normals`` at up to :data:`MAX_GLYPHS` evenly spread vertices."""
    import pyvista as pv

    n = poly.n_points
    picked = np.unique(np.linspace(0, n - 1, min(n, MAX_GLYPHS)).round().astype(np.int64))
    seeds = pv.PolyData(np.asarray(poly.points)[picked])
    seeds.point_data["Normals"] = np.asarray(normals)[picked]
    arrows = seeds.glyph(orient="Normals", scale=False, factor=GLYPH_LENGTH * poly.length, geom=pv.Arrow())
    plotter.add_mesh(arrows, color="crimson", name="normal glyphs")


def preview(
    mesh,
    displaced=None,
    *,
    noise=None,
    amplitude=None,
    scalars="height",
    screenshot=None,
    off_screen=None,
    show_normals=False,
    window_size=(1200, 600),
    cmap="viridis",
    **displace_kwargs,
):
    """Show ``mesh`` (left) and its displaced version (right) with linked cameras.

    Parameters
    ----------
    mesh : any mesh :func:`perlin_warp.displace` accepts, or a PreparedMesh
        Not modified. Shown (left) as the triangles displace works on,
        before the subdivision ``displace_kwargs`` may ask for, smooth-shaded with the base normals displace
        uses (the input's own, welded; else area/angle-weighted geometric).
    displaced : displace() or bump() result for ``mesh``, optional
        Shown as given, shaded with its ``normals``. None: computed as
        ``displace(mesh, noise, amplitude=amplitude, **displace_kwargs)``.
    noise, amplitude, **displace_kwargs
        As in :func:`perlin_warp.displace`. With a precomputed ``displaced``
        they matter only for ``scalars="resolution"`` and must then be the
        ones that made it.
    scalars : {"height", "resolution", None}
        Colouring of the displaced mesh: ``"height"`` (its height attribute,
        world units, colour range = its min..max), ``"resolution"`` (degrees
        between analytic and geometric normals,
        :func:`perlin_warp.resolution.normal_disagreement`: bright means the
        mesh is too coarse there), or None (plain).
    screenshot : str or path-like, optional
        Render off-screen, write this PNG, close the plotter and return the image.
    off_screen : bool, optional
        None: off-screen when ``screenshot`` is given or no display is
        available (Linux without ``DISPLAY``/``WAYLAND_DISPLAY``), else an
        interactive window. Ignored with ``screenshot`` (always off-screen).
    show_normals : bool
        Add arrows along the displaced mesh's normals at up to 3000 vertices.
    window_size : (width, height) in pixels
    cmap : str
        Matplotlib colour map name for ``scalars``.

    Returns
    -------
    numpy.ndarray (H, W, 3 or 4) uint8 when ``screenshot`` is given, else the
    ``pyvista.Plotter`` (1 x 2 subplots), not yet shown: call ``.show()``.

    Raises
    ------
    ValueError
        ``scalars`` not one of the above, or a ``displaced`` whose vertex
        count does not match the recomputed resolution angles.
    RuntimeError
        pyvista/VTK cannot render on this machine (no OpenGL context).
    ImportError
        pyvista is not installed.
    """
    if scalars not in SCALARS:
        raise ValueError(f"scalars = {scalars!r} is invalid: must be 'height', 'resolution' or None")
    try:
        import pyvista  # noqa: F401  (fail early with the plain ImportError)
    except ImportError as error:
        raise ImportError("preview() needs pyvista: pip install pyvista") from error

    base, work, options = _prepared(mesh, displace_kwargs)
    if displaced is None:
        displaced = displace(work, noise, amplitude=amplitude, **options)
    _, normals, height = result_arrays(displaced)
    left = _polydata((base.points.numpy(), base.triangles.numpy()), normals=base.normals.numpy())
    right = _polydata(displaced, normals=normals, height=height)

    values, title = None, None
    if scalars == "height":
        values, title = height, "height (world units)"
    elif scalars == "resolution":
        values = normal_disagreement(work, noise, amplitude=amplitude, **options)
        if len(values) != right.n_points:
            raise ValueError(
                f"displaced has {right.n_points} vertices but the resolution check gave {len(values)}: "
                "pass the options that made it"
            )
        right.point_data["resolution"] = values
        title = "normal error (degrees)"

    plotter = _plotter(_off_screen(off_screen, screenshot), window_size)
    plotter.subplot(0, 0)
    plotter.add_text("original", font_size=10)
    plotter.add_mesh(left, color=_BASE_COLOR, smooth_shading=True, name="original")
    plotter.subplot(0, 1)
    plotter.add_text("displaced", font_size=10)
    if values is None:
        plotter.add_mesh(right, color=_BASE_COLOR, smooth_shading=True, name="displaced")
    else:
        lo, hi = float(np.min(values)), float(np.max(values))
        plotter.add_mesh(
            right,
            scalars=scalars,
            cmap=cmap,
            clim=(lo, hi if hi > lo else lo + 1e-12),
            smooth_shading=True,
            name="displaced",
            scalar_bar_args=_bar(title),
        )
    if show_normals:
        _add_glyphs(plotter, right, normals)
    plotter.link_views()
    plotter.view_isometric()
    plotter.camera.zoom(0.85)  # room for the scalar bar under the mesh
    if screenshot is None:
        return plotter
    try:
        image = plotter.screenshot(str(screenshot), return_img=True)
    finally:
        plotter.close()
    return image


def _prepared(mesh, displace_kwargs):
    """``(base, work, options)``: the base mesh as shown, the mesh to displace, displace()'s other options.

    Each is prepared once. ``work`` differs from ``base`` only when displace
    must subdivide; the left panel shows the mesh before subdivision.
    """
    if isinstance(mesh, PreparedMesh):
        return mesh, mesh, dict(displace_kwargs)
    options = dict(displace_kwargs)
    prepare_kwargs = {k: options.pop(k) for k in PREPARE_OPTIONS if k in options}
    base_kwargs = {k: v for k, v in prepare_kwargs.items() if k in ("weld", "weighting", "device")}
    base = prepare(mesh, **base_kwargs)
    subdivides = prepare_kwargs.get("subdivide") or prepare_kwargs.get("target_edge_length") is not None
    work = prepare(mesh, **prepare_kwargs) if subdivides else base
    return base, work, options


def save_preview(mesh, displaced, path, *, scalars="height", window_size=(1200, 600)) -> None:
    """Write the side-by-side preview of ``mesh`` and its ``displaced`` result to the PNG ``path``.

    Off-screen; raises like :func:`preview` (RuntimeError when rendering is
    impossible here).
    """
    preview(mesh, displaced, scalars=scalars, screenshot=path, window_size=window_size)
