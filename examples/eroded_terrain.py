"""Eroded terrain: the same 8 octaves as plain fBm and as erosion fBm (detail damped on slopes), side by side.

    python examples/eroded_terrain.py [--resolution 256] [--out DIR] [--device cpu] [--no-render]

Writes ``eroded_terrain.ply`` (positions, analytic normals, height) and
``eroded_terrain.png`` (fBm | erosion fBm, coloured by height). Erosion
divides each octave by ``1 + |sum of the slopes so far|^2``: steep flanks come
out smooth while valleys and plateaus keep more detail, and the normals stay
exact (the gradient of that sum needs each octave's Hessian). The damping
also lowers the relief as a whole, so the eroded terrain gets twice the
amplitude here.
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
    return trimesh.Trimesh(vertices, faces, vertex_normals=np.tile([0.0, 0.0, 1.0], (n * n, 1)), process=False)


def terrains(resolution: int, device=None) -> tuple:
    """``(fbm, eroded)``: a grid displaced along z by 8-octave fBm and by erosion fBm (same lattice and seed)."""
    plane = grid_plane(resolution)
    # Mountains 5 units across, detail down to 1/128 of that.
    options = dict(frequency=0.2, octaves=8, seed=3, gain=0.5)
    fbm = pw.displace(plane, pw.Noise(**options), amplitude=2.5, direction="z", device=device)
    eroded = pw.displace(plane, pw.Noise(fractal="erosion", **options), amplitude=5.0, direction="z", device=device)
    return fbm, eroded


def render(fbm: trimesh.Trimesh, eroded: trimesh.Trimesh, path: Path) -> None:
    """Two panels with linked cameras, shaded with the analytic normals, coloured by height."""
    import pyvista as pv

    from perlin_warp.scene import plotter as new_plotter  # (VTK's "bad X server" note kept off a headless run)

    plotter = new_plotter(True, (1000, 440), shape=(1, 2), border=False)
    heights = np.concatenate([fbm.vertex_attributes["height"], eroded.vertex_attributes["height"]])
    for column, (mesh, label) in enumerate(((fbm, "fBm"), (eroded, "erosion fBm"))):
        poly = pv.PolyData.from_regular_faces(np.asarray(mesh.vertices), np.asarray(mesh.faces))
        poly.point_data["Normals"] = np.asarray(mesh.vertex_normals, dtype=np.float32)
        poly.point_data.active_normals_name = "Normals"
        poly.point_data["height"] = mesh.vertex_attributes["height"]
        plotter.subplot(0, column)
        plotter.add_text(label, font_size=10)
        plotter.add_mesh(poly, scalars="height", cmap="gist_earth", clim=(heights.min(), heights.max()), smooth_shading=True, show_scalar_bar=False)
        plotter.camera_position = [(11.0, -11.0, 9.0), (0.0, 0.0, -0.5), (0.0, 0.0, 1.0)]
    plotter.link_views()
    try:
        image = plotter.screenshot(return_img=True)
    finally:
        plotter.close()
    save_png(image, path)


def save_png(image: np.ndarray, path: Path) -> None:
    """A 256-colour PNG: a fifth of the bytes of the full-colour screenshot, for the README."""
    from PIL import Image

    Image.fromarray(image[..., :3]).quantize(colors=256, dither=Image.Dither.NONE).save(path, optimize=True)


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

    fbm, eroded = terrains(args.resolution, args.device)
    eroded.export(args.out / "eroded_terrain.ply")
    h = eroded.vertex_attributes["height"]
    print(f"wrote {args.out / 'eroded_terrain.ply'}: {len(eroded.vertices)} vertices, height {h.min():.3f} .. {h.max():.3f}")
    if not args.no_render:
        render(fbm, eroded, args.out / "eroded_terrain.png")
        print(f"wrote {args.out / 'eroded_terrain.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
