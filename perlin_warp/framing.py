"""Which way is up, and where the camera goes: the preview's framing, in numpy only (no pyvista).

Up axis (:func:`up_axis`), the first rule that decides wins:

1. **Height field.** If the surface faces one way along the axis it faces
   most (of the area-weighted normals' components along that axis, at least
   90% have one sign), that axis is up: terrain, height maps, relief plates.
   A closed surface never qualifies (its normals sum to zero).
2. **Footprint.** A model stands on its lowest points. For each axis, take
   the vertices in the lowest 5% of the mesh's extent along it and measure
   the bounding rectangle they span across the other two axes, as a fraction
   of the mesh's own extent across them. The axis with the widest footprint
   is up when it is at least 1.5 times the runner-up: four hooves spread under
   a bison (y-up Wuson), eight leg tips under a spider, the base of a part.
3. **Otherwise z** (the CAD, VTK and pyvista convention): spheres, cubes and
   other shapes without a base.

Axis-aligned models only: the rule picks an axis, never a tilt or a
downward axis. Pass the axis (``up=`` / ``--up``) when the guess is wrong.

Camera (:func:`camera`): looking at the mesh from 30 degrees above the
horizon, halfway between the positive directions of the two other axes, at
the distance where the mesh's points just fit the panel inside its margins
(room for a title above and a colour bar below). A one-sided surface
(:func:`facing`: a relief, a terrain patch, a scan) that this view would
see edge-on or from behind, because it is tilted off the axes, is looked at
from 30 degrees above its own mean plane instead, on the side it faces; the
up axis stays up on screen.
"""

from __future__ import annotations

import math

import numpy as np

AXES = "xyz"
# Rule 1: share of the projected area that must face one way along the axis.
HEIGHT_FIELD_SIDEDNESS = 0.9
# Rule 2: the lowest slab's thickness (fraction of the extent) and the winning margin.
FOOTPRINT_SLAB = 0.05
FOOTPRINT_MARGIN = 1.5
DEFAULT_UP = 2
ELEVATION_DEGREES = 30.0


def check_extent(points: np.ndarray) -> np.ndarray:
    """``(lo, hi)`` of ``points`` (n, 3); ValueError when there is nothing to frame.

    Raises ``ValueError`` for no points, non-finite coordinates, or all
    points at one place (a zero-size mesh has no size to frame or scale by).
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
        raise ValueError(f"cannot frame a mesh without vertices (points of shape {points.shape})")
    lo, hi = points.min(axis=0), points.max(axis=0)
    if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
        raise ValueError("cannot frame a mesh with NaN or infinite coordinates")
    if not np.max(hi - lo) > 0.0:  # (not a norm: its squares underflow for a mesh of 1e-200 units)
        raise ValueError("the mesh has all its vertices at one point: it has no size to show")
    return lo, hi


def face_points(points, triangles) -> np.ndarray:
    """The ``points`` (n, 3) that some of ``triangles`` (m, 3) use; all of them when there are none.

    What a picture is sized and framed by: a stray vertex that an exporter
    left far away, in no face, would shrink the mesh to a dot (the command
    line's lengths leave such vertices out too).
    """
    points = np.asarray(points)
    triangles = np.asarray(triangles).reshape(-1)
    if not triangles.size:
        return points
    used = np.zeros(len(points), dtype=bool)
    used[triangles] = True  # (a mask, not np.unique: no sort of every corner)
    return points[used]


def up_axis(points, triangles=None) -> int:
    """The axis (0 x, 1 y, 2 z) the preview shows as up, by the rule of the module docstring.

    Parameters
    ----------
    points : (n, 3) float
    triangles : (m, 3) int, optional
        Needed for rule 1 (height fields); without them, rules 2 and 3 only.
    """
    points = np.asarray(points, dtype=np.float64)
    lo, hi = check_extent(points)
    if triangles is not None and len(triangles):
        axis = _height_field_axis(points, np.asarray(triangles).reshape(-1, 3))
        if axis is not None:
            return axis
    footprints = footprint_fractions(points, lo, hi)
    order = np.argsort(footprints)[::-1]
    best, runner_up = footprints[order[0]], footprints[order[1]]
    if best > 0 and best >= FOOTPRINT_MARGIN * runner_up:
        return int(order[0])
    return DEFAULT_UP


def _height_field_axis(points: np.ndarray, triangles: np.ndarray):
    a, b, c = points[triangles[:, 0]], points[triangles[:, 1]], points[triangles[:, 2]]
    n = np.cross(b - a, c - a)  # twice the area times the unit normal
    projected = np.abs(n).sum(axis=0)  # projected area per axis (doubled)
    axis = int(np.argmax(projected))
    if projected[axis] > 0 and abs(n[:, axis].sum()) >= HEIGHT_FIELD_SIDEDNESS * projected[axis]:
        return axis
    return None


def facing(points, triangles) -> np.ndarray | None:
    """The unit direction a one-sided surface faces, or None for any other.

    The direction of the area-weighted mean normal of ``triangles`` (m, 3)
    over ``points`` (n, 3), when the surface passes rule 1's test along it
    rather than along an axis: of the area projected along it, at least
    :data:`HEIGHT_FIELD_SIDEDNESS` faces one way. A terrain, relief or
    gently curved sheet at any tilt. None for closed or folded surfaces
    (their normals cancel), no faces, or no area.
    """
    points = np.asarray(points, dtype=np.float64)
    triangles = np.asarray(triangles).reshape(-1, 3)
    if not len(triangles):
        return None
    a, b, c = points[triangles[:, 0]], points[triangles[:, 1]], points[triangles[:, 2]]
    n = np.cross(b - a, c - a)  # twice the area times the unit normal
    mean = n.sum(axis=0)
    length = float(np.linalg.norm(mean))
    if not (length > 0.0 and np.isfinite(length)):
        return None
    direction = mean / length
    projected = float(np.abs(n @ direction).sum())  # the signed sum along it is the length
    return direction if length >= HEIGHT_FIELD_SIDEDNESS * projected else None


def footprint_fractions(points: np.ndarray, lo=None, hi=None) -> np.ndarray:
    """Rule 2's footprint per axis: (3,) fractions in [0, 1]."""
    points = np.asarray(points, dtype=np.float64)
    if lo is None:
        lo, hi = points.min(axis=0), points.max(axis=0)
    extent = hi - lo
    fractions = np.zeros(3)
    for axis in range(3):
        across = [k for k in range(3) if k != axis]
        slab = points[points[:, axis] <= lo[axis] + FOOTPRINT_SLAB * extent[axis]][:, across]
        span = slab.max(axis=0) - slab.min(axis=0)
        full = extent[across]
        fractions[axis] = np.prod(span) / np.prod(full) if np.prod(full) > 0 else 0.0
    return fractions


def view_direction(up: int, faces_toward=None) -> np.ndarray:
    """Unit vector from the focal point to the camera: 30 degrees above the horizon, between the other two axes.

    ``faces_toward`` (:func:`facing`; None for a surface of two sides): when
    that view sees the surface at less than 30 degrees from its plane (or
    from behind), it is turned toward the surface's normal, in the plane of
    the two, until it is 30 degrees above the surface: the least change that
    sees a tilted sheet as an axis-aligned terrain is seen. A surface that
    faces down along ``up`` counts as facing up (a terrain exported with its
    winding flipped is still looked at from above).
    """
    horizontal = np.zeros(3)
    horizontal[[k for k in range(3) if k != up]] = 1.0 / math.sqrt(2.0)
    vertical = np.zeros(3)
    vertical[up] = 1.0
    elevation = math.radians(ELEVATION_DEGREES)
    usual = math.cos(elevation) * horizontal + math.sin(elevation) * vertical
    if faces_toward is None:
        return usual
    normal = np.array(faces_toward, dtype=np.float64)
    if normal[up] < 0.0:
        normal = -normal  # its other side: the one above
    if usual @ normal >= math.sin(elevation) - 1e-12:
        return usual
    # The usual view's part in the surface's plane (the up axis's when the usual view is the surface's back).
    for candidate in (usual, vertical, horizontal):
        along = candidate - normal * (candidate @ normal)
        if np.linalg.norm(along) > 1e-6:
            break
    return math.cos(elevation) * along / np.linalg.norm(along) + math.sin(elevation) * normal


def camera(points, up: int, *, aspect: float, view_angle: float = 30.0, margins=(0.08, 0.05, 0.05, 0.05),
           faces_toward=None):
    """``(position, focal_point, view_up)`` that fit ``points`` into a perspective view.

    Parameters
    ----------
    points : (n, 3) float
        What must be visible (both panels' meshes, for linked views).
    up : int
        Axis shown as up (:func:`up_axis`).
    aspect : float
        Panel width / height in pixels.
    view_angle : float
        Vertical field of view in degrees (VTK's default is 30).
    margins : (top, right, bottom, left)
        Fractions of the panel's height (top, bottom) and width (sides) kept
        free: the title sits in the top one, the colour bar in the bottom one.
    faces_toward : (3,) float, optional
        The direction a one-sided surface faces (:func:`facing`): see
        :func:`view_direction`.

    Every point projects inside the panel less its margins, and the mesh
    touches the margins' box on at least one side (it fills the panel as far
    as its shape allows); the focal point is moved in the view plane to
    centre the mesh in that box.
    """
    points = np.asarray(points, dtype=np.float64)
    lo, hi = check_extent(points)
    back = view_direction(up, faces_toward)
    view_up = np.zeros(3)
    view_up[up] = 1.0
    view_up = view_up - back * (view_up @ back)
    if np.linalg.norm(view_up) < 1e-6:  # looking straight down the up axis (a steep sheet): its normal is up on screen
        view_up = np.asarray(faces_toward, dtype=np.float64) - back * (np.asarray(faces_toward) @ back)
    view_up /= np.linalg.norm(view_up)
    right = np.cross(view_up, back)
    top, right_margin, bottom, left_margin = margins
    tan_y = math.tan(math.radians(view_angle) / 2.0)
    # The box the mesh may use, in normalised device coordinates ([-1, 1] across the panel).
    box = np.array([-1.0 + 2.0 * left_margin, 1.0 - 2.0 * right_margin, -1.0 + 2.0 * bottom, 1.0 - 2.0 * top])
    scale = np.array([tan_y * aspect, tan_y])
    focal = (lo + hi) / 2.0
    for attempt in range(4):  # centring changes the distance a little: a few rounds settle it
        q = points - focal
        x, y, z = q @ right, q @ view_up, q @ back
        # Smallest distance d with box_lo <= coordinate / ((d - z) * scale) <= box_hi for every point.
        need = [x / (box[1] * scale[0]), x / (box[0] * scale[0]), y / (box[3] * scale[1]), y / (box[2] * scale[1])]
        distance = float(np.max(z + np.max(need, axis=0)))
        depth = distance - z
        ndc_x, ndc_y = x / (depth * scale[0]), y / (depth * scale[1])
        shift_x = (ndc_x.min() + ndc_x.max() - box[0] - box[1]) / 2.0
        shift_y = (ndc_y.min() + ndc_y.max() - box[2] - box[3]) / 2.0
        if attempt == 3 or max(abs(shift_x), abs(shift_y)) < 1e-3:
            break
        # Move the focal point in the view plane by the offset, at the mesh's mean depth.
        mean_depth = float(np.mean(depth))
        focal = focal + right * (shift_x * mean_depth * scale[0]) + view_up * (shift_y * mean_depth * scale[1])
    return focal + back * distance, focal, view_up
