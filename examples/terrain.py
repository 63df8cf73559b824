"""Terrain from a plane: a grid displaced along z by 6-octave fbm, with analytic normals.

    python examples/terrain.py [--resolution 256] [--out DIR] [--device cpu] [--no-render]

Writes ``terrain.ply`` (positions, normals, and the height as a vertex
attribute) and ``terrain.png`` (flat plane | terrain coloured by height).
"""

import argparse
import sys
from pathlib import Path

import numpy as np
import trimesh

import perlin_warp as pw

SIZE = 10.0  # world units along x and y


def grid_plane(n: int, size: float = SIZE) -> trimesh.Trimesh:
    """An ``n`` x ``n`` vertex grid on z = 0 centred at the origin, two triangles per cell, normals +z."""
    axis = np.linspace(-size / 2, size / 2, n)
    x, y = np.meshgrid(axis, axis)
    vertices = np.stack([x.ravel(), y.ravel(), np.zeros(n * n)], axis=1)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    normals = np.tile([0.0, 0.0, 1.0], (n * n, 1))
    return trimesh.Trimesh(vertices, faces, vertex_normals=normals, process=False)


def terrain(resolution: int, device=None) -> tuple:
    """``(plane, terrain)``: the base grid and its height-field displacement (Trimesh, analytic normals)."""
    plane = grid_plane(resolution)
    # Hills 4 units across (40% of the plane), detail down to 1/32 of that.
    noise = pw.Noise(frequency=0.25, octaves=6, gain=0.5, seed=3)
    return plane, pw.displace(plane, noise, amplitude=2.0, direction="z", device=device)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--resolution", type=int, default=256, help="grid vertices per side (default: 256)")
    parser.add_argument("--out", type=Path, default=Path("."), help="output folder (default: current)")
    parser.add_argument("--device", default=None, help="Warp device, e.g. cpu or cuda:0 (default: auto)")
    parser.add_argument("--no-render", action="store_true", help="write the mesh only (no pyvista needed)")
    args = parser.parse_args(argv)
    if args.resolution < 2:
        parser.error("--resolution must be at least 2")
    args.out.mkdir(parents=True, exist_ok=True)

    plane, result = terrain(args.resolution, args.device)
    result.export(args.out / "terrain.ply")
    h = result.vertex_attributes["height"]
    print(f"wrote {args.out / 'terrain.ply'}: {len(result.vertices)} vertices, height {h.min():.3f} .. {h.max():.3f}")
    if not args.no_render:
        from perlin_warp.preview import preview

        # Earth tones: low ground blue-green, peaks light.
        preview(plane, result, screenshot=args.out / "terrain.png", window_size=(800, 400), cmap="gist_earth")
        print(f"wrote {args.out / 'terrain.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
