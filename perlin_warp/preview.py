"""Side-by-side pyvista preview: the base mesh and the displaced one, with linked cameras.

pyvista (and so VTK) is imported inside the functions only: ``import
perlin_warp`` stays free of VTK, and only a caller who previews pays for it.

Framing (:mod:`perlin_warp.framing`): the up axis is guessed (height fields
keep the axis they face; models stand on their widest footprint, so y-up
figures such as the bundled Wuson stand upright; else z), and the shared
camera is placed so that both meshes fill their panels, with room for the
title above and the colour bar below.

Shading uses the normals perlin_warp computed, not VTK's: pyvista 0.49's
smooth-shading stage passes a PolyData through unchanged when it has active
point normals and ``split_sharp_edges`` is off (``SmoothShadingAlgorithm``),
so both meshes get their ``"Normals"`` set active before ``add_mesh``.
"""

from __future__ import annotations

import numbers
import os
import warnings

import numpy as np

from .displace import CoarseMeshWarning, displace
from .displace import bump as bump_mesh
from .file_targets import checked_target
from .framing import check_extent, face_points
from .image_files import image_extension, temporary_beside
from .results import result_arrays
from .resolution import PREPARE_OPTIONS, normal_disagreement
from .scene import (
    BASE_COLOR,
    UP_CHOICES,
    add_colored,
    add_glyphs,
    font_size,
    frame,
    has_display,
    plotter,
    polydata,
    resolve_up,
    use_off_screen,
)
from .surface import PreparedMesh, prepare

SCALARS = ("height", "resolution", None)
WINDOW = (1200, 600)
TUNER_WINDOW = (1000, 800)
__all__ = ["has_display", "preview", "save_preview"]


def preview(
    mesh,
    displaced=None,
    *,
    noise=None,
    amplitude=None,
    bump=False,
    scalars="height",
    up="auto",
    tune=False,
    screenshot=None,
    off_screen=None,
    show_normals=False,
    window_size=None,
    cmap="viridis",
    **displace_kwargs,
):
    """Show ``mesh`` (left) and its displaced version (right) with linked cameras.

    Parameters
    ----------
    mesh : any mesh :func:`perlin_warp.displace` accepts, or a PreparedMesh
        Not modified. Shown (left) as the triangles displace works on,
        before the subdivision ``displace_kwargs`` may ask for (a
        PreparedMesh: as prepared), smooth-shaded with the base normals
        displace uses (the input's own, welded; else area/angle-weighted
        geometric).
    displaced : displace() or bump() result for ``mesh``, optional
        Shown as given, shaded with its ``normals``. None: computed as
        ``displace(mesh, noise, amplitude=amplitude, **displace_kwargs)``
        (:func:`perlin_warp.bump` with ``bump=True``).
    noise, amplitude, **displace_kwargs
        As in :func:`perlin_warp.displace`. With a precomputed ``displaced``
        they matter only for ``scalars="resolution"`` and must then be the
        ones that made it.
    bump : bool
        Show the bump mapping: positions kept, bumped normals (right panel
        "bumped").
    scalars : {"height", "resolution", None}
        Colouring of the displaced mesh: ``"height"`` (its height attribute,
        world units, colour range = its min..max), ``"resolution"`` (degrees
        between analytic and geometric normals,
        :func:`perlin_warp.resolution.normal_disagreement`: bright means the
        mesh is too coarse there), or None (plain).
    up : {"auto", "x", "y", "z"}
        The axis shown as up. "auto" guesses it from the base mesh
        (:func:`perlin_warp.framing.up_axis`): a height field keeps the axis
        it faces; otherwise the axis whose lowest 5% spreads widest (the
        model stands on it) when it clearly does; otherwise z.
    tune : bool
        Open the live tuner instead (:class:`perlin_warp.tune.Tuner`): the
        displaced mesh alone, with sliders for amplitude, feature size,
        octaves and seed. Not with ``displaced`` or ``screenshot``.
    screenshot : str or path-like, optional
        Render off-screen, write this image (.png, or .jpg/.jpeg, in any case),
        close the plotter and return the image. Written beside its place and
        moved in: an existing picture is replaced whole or kept.
    off_screen : bool, optional
        None: off-screen when ``screenshot`` is given or no display is
        available (Linux without ``DISPLAY``/``WAYLAND_DISPLAY``), else an
        interactive window. Ignored with ``screenshot`` (always off-screen).
    show_normals : bool
        Add arrows along the displaced mesh's normals at up to 2000 vertices.
    window_size : (width, height) in pixels
        Default (1200, 600) side by side, (1000, 800) for the tuner.
    cmap : str
        Matplotlib colour map name for ``scalars``.

    Returns
    -------
    numpy.ndarray (H, W, 3 or 4) uint8 when ``screenshot`` is given; a
    :class:`perlin_warp.tune.Tuner` with ``tune=True`` (call ``.show()``);
    else the ``pyvista.Plotter`` (1 x 2 subplots), not yet shown: call ``.show()``.

    Raises
    ------
    ValueError
        ``scalars`` or ``up`` not one of the above; a mesh with all its
        vertices at one point (nothing to frame); a ``displaced`` whose
        vertex count does not match the recomputed resolution angles;
        ``tune`` with ``displaced`` or ``screenshot``.
    RuntimeError
        pyvista/VTK cannot render on this machine (no OpenGL context).
    ImportError
        pyvista is not installed.
    """
    if scalars not in SCALARS:
        raise ValueError(f"scalars = {scalars!r} is invalid: must be 'height', 'resolution' or None")
    if up not in UP_CHOICES:
        raise ValueError(f"up = {up!r} is invalid: must be 'auto', 'x', 'y' or 'z'")
    _check_window_size(window_size)
    target = None
    if screenshot is not None:
        if image_extension(screenshot) is None:
            raise ValueError(f"screenshot must name a .png or .jpg file, got {os.fspath(screenshot)!r}")
        # Through a link, the file it names: not a device or pipe, nor a file of another format.
        target = checked_target(screenshot, "screenshot")
        folder = os.path.dirname(os.path.abspath(target))
        if not os.path.isdir(folder):  # (before the render; its error would name the temporary file)
            raise FileNotFoundError(f"no folder {folder!r} to write the screenshot {os.fspath(screenshot)!r} in")
    try:
        import pyvista  # noqa: F401  (fail early with the plain ImportError)
    except ImportError as error:
        raise ImportError("preview() needs pyvista: pip install pyvista") from error
    if tune:
        if displaced is not None or screenshot is not None:
            raise ValueError("tune=True displaces the mesh itself in a window: do not pass displaced or screenshot")
        from .tune import Tuner

        return Tuner.open(
            mesh, noise=noise, amplitude=amplitude, bump=bump, scalars=scalars, up=up, off_screen=off_screen,
            window_size=window_size or TUNER_WINDOW, cmap=cmap, **displace_kwargs,
        )  # fmt: skip

    base, work, options = prepared_pair(mesh, displace_kwargs)
    base_points, base_triangles = base.points.numpy(), base.triangles.numpy()
    lo, hi = check_extent(face_points(base_points, base_triangles))
    if displaced is None:
        displaced = (bump_mesh if bump else displace)(work, noise, amplitude=amplitude, **options)
    try:
        _, normals, height = result_arrays(displaced)
    except (AttributeError, KeyError, TypeError):
        raise TypeError(f"displaced must be what displace() or bump() returned for mesh (with its normals and "
                        f"height), got {type(displaced).__name__}") from None
    left = polydata(base_points, base_triangles, normals=base.normals.numpy())
    right = _result_polydata(displaced, normals, height)

    values = None
    if scalars == "height":
        values = height
    elif scalars == "resolution":
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", CoarseMeshWarning)  # displace() above has said it once
            values = normal_disagreement(work, noise, amplitude=amplitude, **options)
        if len(values) != right.n_points:
            raise ValueError(
                f"displaced has {right.n_points} vertices but the resolution check gave {len(values)}: "
                "pass the options that made it"
            )
        right.point_data["resolution"] = values

    left, right, base_points = _shown_at_a_renderable_size(left, right, base_points, lo, hi)
    shown = plotter(use_off_screen(off_screen, screenshot), window_size or WINDOW)
    shown.subplot(0, 0)
    shown.add_text("original", font_size=font_size(shown, 10))
    shown.add_mesh(left, color=BASE_COLOR, smooth_shading=True, name="original")
    shown.subplot(0, 1)
    shown.add_text("bumped (normals only)" if bump else "displaced", font_size=font_size(shown, 10))
    add_colored(shown, right, scalars, values, cmap)
    if show_normals:
        add_glyphs(shown, right, normals)
    shown.link_views()
    up_index = resolve_up(up, base_points, base_triangles)
    frame(shown, np.concatenate([face_points(base_points, base_triangles), _face_points_of(right)]), up_index,
          surface=(base_points, base_triangles))
    if screenshot is None:
        return shown
    rendered = temporary_beside(target)  # then moved into place: an old picture is replaced whole, or kept
    try:
        image = shown.screenshot(rendered, return_img=True)
        os.replace(rendered, target)
    finally:
        shown.close()
        if os.path.exists(rendered):
            os.unlink(rendered)
    return image


# Meshes whose size lies outside this range are drawn scaled to a unit box: VTK's camera and depth
# buffer lose a mesh under ~1e-20 units across (empty panels, no error). Only the picture changes.
RENDERABLE_SIZES = (1e-6, 1e12)


def _shown_at_a_renderable_size(left, right, base_points, lo, hi):
    """``(left, right, base_points)``, centred and scaled to a unit box when the mesh's size is outside RENDERABLE_SIZES."""
    size = float(np.max(np.asarray(hi, dtype=np.float64) - np.asarray(lo, dtype=np.float64)))
    if RENDERABLE_SIZES[0] <= size <= RENDERABLE_SIZES[1]:
        return left, right, base_points
    center = 0.5 * (np.asarray(lo, dtype=np.float64) + np.asarray(hi, dtype=np.float64))

    def scaled(points):
        return ((np.asarray(points, dtype=np.float64) - center) / size).astype(np.float32)

    left, right = left.copy(deep=True), right.copy(deep=True)  # (right may share the caller's points)
    left.points, right.points = scaled(left.points), scaled(right.points)
    return left, right, scaled(base_points)


# The largest preview window side in pixels (a typo of 100000 x 100000 aborted the interpreter in VTK),
# and the smallest (under 4 pixels VTK's colour bar printed texture errors; 8 shows nothing useful either).
MAX_WINDOW_SIDE = 8192
MIN_WINDOW_SIDE = 8


def _check_window_size(window_size) -> None:
    """ValueError unless ``window_size`` is None or ``(width, height)``, whole pixels in [MIN_WINDOW_SIDE, MAX_WINDOW_SIDE]."""
    if window_size is None:
        return
    try:
        sides = list(window_size)
    except TypeError:
        sides = None
    if sides is None or len(sides) != 2 or not all(
            isinstance(v, numbers.Integral) and not isinstance(v, bool) and MIN_WINDOW_SIDE <= v <= MAX_WINDOW_SIDE
            for v in sides):
        raise ValueError(f"window_size = {window_size!r} is invalid: must be (width, height), whole pixels in "
                         f"[{MIN_WINDOW_SIDE}, {MAX_WINDOW_SIDE}]")


def _face_points_of(poly) -> np.ndarray:
    """The points of a PolyData that its polygons and strips use (:func:`perlin_warp.framing.face_points`)."""
    from .meshes import cell_arrays

    ids = np.concatenate([cell_arrays(cells)[1] for cells in (poly.GetPolys(), poly.GetStrips())])
    return face_points(poly.points, ids)


def _result_polydata(displaced, normals, height):
    """The displaced mesh as a new PolyData shaded with ``normals`` (a pyvista result is shallow-copied)."""
    import pyvista as pv

    if isinstance(displaced, pv.PolyData):
        poly = displaced.copy(deep=False)  # new point data, shared arrays: the caller's stays as it was
        poly.point_data["Normals"] = np.asarray(normals, dtype=np.float32)
        poly.point_data.active_normals_name = "Normals"
        poly.point_data["height"] = np.asarray(height, dtype=np.float32)
        return poly
    return polydata(displaced.vertices, displaced.faces, normals=normals, height=height)


def prepared_pair(mesh, displace_kwargs):
    """``(base, work, options)``: the base mesh as shown, the mesh to displace, displace()'s other options.

    Each is prepared once. ``work`` differs from ``base`` only when displace
    must subdivide, split creases or apply a mask; the left panel shows the
    mesh as given.
    """
    options = dict(displace_kwargs)
    if isinstance(mesh, PreparedMesh):
        base = work = mesh
    else:
        prepare_kwargs = {k: options.pop(k) for k in PREPARE_OPTIONS if k in options}
        base_kwargs = {k: v for k, v in prepare_kwargs.items() if k in ("weld", "weighting", "device")}
        base = prepare(mesh, **base_kwargs)
        # Its own preparation when the options change the mesh displaced (subdivision, crease splits) or
        # ride on it (a mask).
        own = (prepare_kwargs.get("subdivide") or prepare_kwargs.get("target_edge_length") is not None
               or prepare_kwargs.get("crease_angle") is not None or prepare_kwargs.get("mask") is not None)
        work = prepare(mesh, **prepare_kwargs) if own else base
    return base, work, options


def save_preview(mesh, displaced, path, *, scalars="height", up="auto", bump=False, window_size=(1200, 600)) -> None:
    """Write the side-by-side preview of ``mesh`` and its ``displaced`` result to the image ``path`` (.png, .jpg).

    ``bump=True`` titles the right panel as a bump (pass it for bump() results).
    Off-screen; raises like :func:`preview` (RuntimeError when rendering is
    impossible here).
    """
    preview(mesh, displaced, scalars=scalars, up=up, bump=bump, screenshot=path, window_size=window_size)
