"""Is the mesh fine enough for the noise? Analytic vs geometric normals of the displaced mesh.

The analytic normals are exact for the smooth displaced surface; the geometric
normals are those of the displaced *triangles*. Where the triangles resolve the
bumps, both agree to a fraction of a degree; where an edge spans a large part
of a bump, the triangles cut corners and the two disagree by degrees. Their
per-vertex angle is therefore a direct, noise-aware measure of whether a mesh
must be subdivided before displacement (``subdivide`` / ``target_edge_length``
of :func:`perlin_warp.displace`).

Even at zero amplitude the angle is not exactly zero when the mesh carries its
own normals (e.g. the exact normals of a sphere): it is then the error of the
area-weighted face-normal estimate of the undisplaced mesh, a floor that
shrinks with refinement too.

Numpy and perlin_warp only: no pyvista/VTK here.
"""

from __future__ import annotations

import inspect

import numpy as np

from .displace import displace, has_bool
from .results import result_arrays
from .surface import PreparedMesh, prepare

# Keyword arguments of displace() that belong to prepare(): the base work
# (upload, weld, subdivision, base normals) is then done once for both calls.
PREPARE_OPTIONS = ("weld", "weighting", "subdivide", "target_edge_length", "max_triangles", "crease_angle", "mask",
                   "device")
# Vertices whose normals disagree by more than this count as unresolved.
UNRESOLVED_DEGREES = 5.0


def angles_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle in degrees between the rows of ``a`` and ``b``, both (n, 3); need not be unit.

    Computed as ``atan2(|a x b|, a . b)``, which stays accurate near 0 and 180
    degrees where ``arccos`` of the dot product loses all precision.
    """
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    cross = np.linalg.norm(np.cross(a, b), axis=1)
    return np.degrees(np.arctan2(cross, np.einsum("ij,ij->i", a, b)))


def normal_disagreement(mesh, noise=None, *, amplitude=None, direction="normal", **displace_kwargs) -> np.ndarray:
    """Per-vertex angle between the analytic and the geometric normals of the displaced mesh.

    Parameters
    ----------
    mesh : any mesh :func:`perlin_warp.displace` accepts, or a PreparedMesh
    noise, amplitude, direction
        As in :func:`perlin_warp.displace` (same defaults).
    **displace_kwargs
        Any other :func:`perlin_warp.displace` option except ``normals``
        (this function sets it): ``midlevel``, ``antialias``, ``subdivide``,
        ``device`` ...

    Returns
    -------
    angles : (n,) float64 numpy array
        Degrees in [0, 180], one per vertex of the displaced mesh (after
        subdivision, if requested), also for Warp input. Read it with
        :func:`resolution_summary`.

    Notes
    -----
    The mesh is prepared once and displaced twice (``normals="analytic"``
    and ``"geometric"``), so both see the same base normals and the same
    float32 positions; only the normals differ.
    """
    if "normals" in displace_kwargs:
        raise TypeError("normal_disagreement() compares both kinds of normals; do not pass normals=")
    unknown = sorted(set(displace_kwargs) - set(inspect.signature(displace).parameters))
    if unknown:  # (displace() would name itself)
        raise TypeError(f"normal_disagreement() got an unexpected keyword argument {unknown[0]!r}")
    if not isinstance(mesh, PreparedMesh):
        prepare_kwargs = {k: displace_kwargs.pop(k) for k in PREPARE_OPTIONS if k in displace_kwargs}
        mesh = prepare(mesh, **prepare_kwargs)
    options = dict(noise=noise, amplitude=amplitude, direction=direction, **displace_kwargs)
    analytic = displace(mesh, normals="analytic", **options)
    geometric = displace(mesh, normals="geometric", **options)
    return angles_between(result_arrays(analytic)[1], result_arrays(geometric)[1])


def resolution_summary(angles) -> dict:
    """Summarise :func:`normal_disagreement`: is the mesh fine enough for the noise?

    Parameters
    ----------
    angles : (n,) array-like of degrees
        Numbers in [0, 180]; entries of a masked array that are masked are
        left out. Booleans, scalars and 2-D arrays are refused.

    Returns
    -------
    dict with ``median`` and ``p95`` (degrees) and ``over_5deg`` (fraction of
    vertices above 5 degrees, in [0, 1]); all NaN for an empty input.

    How to read it
    --------------
    * median under ~1 degree and ``over_5deg`` near 0: the triangles resolve
      the bumps; geometric and analytic shading look the same.
    * median over ~2 degrees, or ``over_5deg`` above a few percent: the mesh is
      too coarse for the noise (facets and aliasing show); subdivide (each
      level halves the edge length) or lower the noise frequency / octaves.
    * a low median with a high ``p95``: mostly fine, with local trouble
      (long thin triangles, the finest octaves, folds where the displacement
      turns the surface over).
    """
    if isinstance(angles, np.ma.MaskedArray) and angles.ndim == 1:
        angles = angles.compressed()  # (np.asarray would read the masked entries too)
    try:
        given = np.asarray(angles)
    except ValueError:  # (ragged lists)
        given = np.asarray(None)
    if angles is None or given.dtype.kind not in "iuf" or given.ndim != 1 or has_bool(angles):
        raise ValueError("angles must be a 1-D array of numbers (degrees), as normal_disagreement() returns, got "
                         f"{type(angles).__name__} of shape {given.shape} and type {given.dtype}")
    angles = given.astype(np.float64)
    outside = ~((angles >= 0.0) & (angles <= 180.0))  # (NaN too)
    if outside.any():
        raise ValueError(f"angles must be degrees in [0, 180], as normal_disagreement() returns: "
                         f"{int(outside.sum())} are not (first: {float(angles[outside][0]):g})")
    if angles.size == 0:
        return {"median": float("nan"), "p95": float("nan"), "over_5deg": float("nan")}
    return {
        "median": float(np.median(angles)),
        "p95": float(np.percentile(angles, 95)),
        "over_5deg": float(np.mean(angles > UNRESOLVED_DEGREES)),
    }
