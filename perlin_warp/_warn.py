"""Warnings that point at the user's line, whichever entry point led there.

A fixed ``stacklevel`` is right for one call path only: the same warning is
raised from ``displace`` on a numpy tuple, a trimesh, a pyvista mesh or a
prepared mesh, through different depths of perlin_warp's own frames.
"""

from __future__ import annotations

import os
import sys
import warnings

_PACKAGE = os.path.dirname(os.path.abspath(__file__)) + os.sep


def _outside_level() -> int:
    """:func:`warn`'s ``stacklevel`` for the first frame outside perlin_warp (:func:`warn` itself being 1)."""
    frame, level = sys._getframe(2), 2  # frame 1 is warn(), frame 2 the package function calling it
    while frame.f_back is not None and os.path.abspath(frame.f_code.co_filename).startswith(_PACKAGE):
        frame, level = frame.f_back, level + 1
    return level  # the outermost frame when all are the package's (a thread running perlin_warp code only)


def warn(message: str, category: type[Warning]) -> None:
    """``warnings.warn(message, category)`` attributed to the first frame outside perlin_warp."""
    warnings.warn(message, category, stacklevel=_outside_level())
