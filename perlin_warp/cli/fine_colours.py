"""Vertex colours finer than bytes, carried to an OBJ or GLB output as the file wrote them.

trimesh holds vertex colours as 0..255 bytes, and an OBJ output wrote its
``v x y z r g b [a]`` numbers (text, in 0..1) from those: a PLY's float or 16-bit
colours, a GLB's float or 16-bit COLOR_0, came out rounded to 1/255. They
are carried instead as the numbers an OBJ input's ``v`` lines hold after
x y z (:data:`~perlin_warp.cli.files.OBJ_V_EXTRA`): subdivision
interpolates them in float64 like the positions, a crease split copies
them, the OBJ writer writes them as they are and a GLB output's COLOR_0
holds them as finely as the file did (:mod:`perlin_warp.cli.glb_write`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .files import OBJ_V_EXTRA, LoadedMesh, ply_source
from .mesh_formats import COLOUR
from .ply_carry import attribute_twin

# The PLY types of colour channels read here: floats in 0..1, and bytes beside them (trimesh reads no other).
_CHANNEL_TYPES = (np.float32, np.float64, np.uint8, np.uint16)


def carry_fine_colours(loaded: LoadedMesh, *, keep_alpha: bool = False) -> LoadedMesh:
    """``loaded`` with its file's colours as its mesh's OBJ_V_EXTRA numbers (the same ``loaded`` when there are none).

    A GLB's COLOR_0 as read (:attr:`~perlin_warp.cli.files.LoadedMesh.colour_fractions`),
    or a PLY's colours where one of them is a float property and its vertex
    rows are the mesh's vertices. Alpha only where some vertex is not
    opaque, as for byte colours, unless ``keep_alpha`` (a GLB output writes
    COLOR_0 as wide as the file's). The loaded mesh itself is not changed
    (:func:`perlin_warp.cli.ply_carry.attribute_twin`).
    """
    if loaded.obj is not None or loaded.source_obj is not None:
        return loaded  # (an OBJ's own numbers travel already)
    fractions = loaded.colour_fractions
    if fractions is None:
        fractions = ply_float_colours(loaded.mesh)
    if fractions is None or len(fractions) != len(loaded.mesh.vertices):
        return loaded
    if fractions.shape[1] == 4 and not keep_alpha and (fractions[:, 3] == 1.0).all():
        fractions = fractions[:, :3]
    twin = attribute_twin(loaded.mesh)
    twin.vertex_attributes[OBJ_V_EXTRA] = np.asarray(fractions, dtype=np.float64)
    return dataclasses.replace(loaded, mesh=twin)


def ply_float_colours(mesh) -> np.ndarray | None:
    """A PLY's ``red green blue [alpha]`` in 0..1 as written, (n, 3|4) float64, where one is finer than a byte.

    Float channels as they are, ushort ones divided by 65535, uchar ones
    beside them by 255. None when every channel is uchar, when the file's
    rows are not the mesh's vertices one for one, or when a value is not
    finite in 0..1 (trimesh's bytes stand then).
    """
    source, one_for_one = ply_source(mesh)
    vertex = next((e for e in source if e.name == "vertex"), None)
    if vertex is None or not one_for_one:
        return None
    channels = [vertex.get(name) for name in COLOUR]
    channels = channels[:3] + [c for c in channels[3:] if c is not None]
    if any(c is None or c.values is None or c.values.ndim != 1 or c.values.dtype not in _CHANNEL_TYPES
           for c in channels) or all(c.values.dtype == np.uint8 for c in channels):
        return None
    scale = {np.dtype(np.uint8): 255.0, np.dtype(np.uint16): 65535.0}
    columns = [c.values.astype(np.float64) / scale.get(c.values.dtype, 1.0) for c in channels]
    fractions = np.stack(columns, axis=1)
    if not (np.isfinite(fractions).all() and (fractions >= 0).all() and (fractions <= 1).all()):
        return None
    return fractions
