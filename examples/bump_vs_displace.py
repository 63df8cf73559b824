"""Bump mapping vs displacement on a low-poly sphere, side by side.

    python examples/bump_vs_displace.py [--subdivide 3] [--out DIR] [--device cpu] [--no-render]

Both start from an icosphere with 162 vertices and its exact normals, and
subdivide it ``--subdivide`` times (midpoint: the facets stay flat) so the
normals can carry the bumps. ``bump`` keeps those flat positions and only
perturbs the normals; ``displace`` moves the vertices. Same noise, same
normals (``bump`` returns exactly the normals ``displace`` gives): the shading
agrees, the silhouette tells them apart. Writes ``bumped.obj``,
``displaced.obj`` and ``bump_vs_displace.png`` (low-poly base | bump | displace).
"""

import argparse
import sys
from pathlib import Path

import numpy as np
import trimesh

import perlin_warp as pw


def meshes(levels: int, device=None) -> tuple:
    """``(base, bumped, displaced)`` Trimeshes; the last two have ``levels`` of subdivision."""
    ico = trimesh.creation.icosphere(subdivisions=2)
    base = trimesh.Trimesh(ico.vertices, ico.faces, vertex_normals=ico.vertices, process=False)
    noise = pw.Noise(frequency=2.0, octaves=4, seed=2)
    options = dict(amplitude=0.12, subdivide=levels, device=device)
    return base, pw.bump(base, noise, **options), pw.displace(base, noise, **options)


def _polydata(mesh):
    import pyvista as pv

    poly = pv.PolyData.from_regular_faces(np.asarray(mesh.vertices), np.asarray(mesh.faces))
    # Active point normals: pyvista's smooth shading then keeps ours.
    poly.point_data["Normals"] = np.asarray(mesh.vertex_normals, dtype=np.float32)
    poly.point_data.active_normals_name = "Normals"
    return poly


def render(panels, path, window_size=(900, 300)) -> None:
    """Write ``panels`` (``[(title, Trimesh), ...]``) side by side, linked cameras, to the PNG ``path``."""
    from perlin_warp.scene import plotter as new_plotter  # (VTK's "bad X server" note kept off a headless run)

    plotter = new_plotter(True, window_size, shape=(1, len(panels)))
    try:
        for column, (title, mesh) in enumerate(panels):
            plotter.subplot(0, column)
            plotter.add_text(title, font_size=10)
            plotter.add_mesh(_polydata(mesh), color="tan", smooth_shading=True)
        plotter.link_views()
        plotter.view_isometric()
        plotter.camera.zoom(1.15)
        plotter.screenshot(str(path))
    finally:
        plotter.close()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--subdivide", type=int, default=3, help="midpoint subdivision levels (default: 3)")
    parser.add_argument("--out", type=Path, default=Path("."), help="output folder (default: current)")
    parser.add_argument("--device", default=None, help="Warp device, e.g. cpu or cuda:0 (default: auto)")
    parser.add_argument("--no-render", action="store_true", help="write the meshes only (no pyvista needed)")
    args = parser.parse_args(argv)
    if not 0 <= args.subdivide <= 6:
        parser.error("--subdivide must be in 0 .. 6")
    args.out.mkdir(parents=True, exist_ok=True)

    base, bumped, displaced = meshes(args.subdivide, args.device)
    for name, mesh in (("bumped", bumped), ("displaced", displaced)):
        mesh.export(args.out / f"{name}.obj", include_normals=True)
        print(f"wrote {args.out / name}.obj: {len(mesh.vertices)} vertices")
    if not args.no_render:
        panels = [("low-poly base", base), ("bump: normals only", bumped), ("displace: moved vertices", displaced)]
        render(panels, args.out / "bump_vs_displace.png")
        print(f"wrote {args.out / 'bump_vs_displace.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
