"""Independent normals for the tests: of a map ``F`` by float64 central differences, compared by angle."""

import numpy as np


def angles_deg(a, b):
    """Angles between row vectors (any lengths), in float64 and by atan2 (arccos of a dot near 1 loses half the digits)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), (a * b).sum(axis=1)))


def difference_normals(F, points, eps, t1=(1.0, 0.0, 0.0), t2=(0.0, 1.0, 0.0)):
    """``dF/dt1 x dF/dt2`` at ``points`` (unnormalised), by central differences of step ``eps``.

    ``t1``, ``t2``: one tangent pair for all points, or one row per point.
    """
    t1, t2 = np.asarray(t1, dtype=np.float64), np.asarray(t2, dtype=np.float64)
    du = (F(points + eps * t1) - F(points - eps * t1)) / (2 * eps)
    dv = (F(points + eps * t2) - F(points - eps * t2)) / (2 * eps)
    return np.cross(du, dv)
