"""A bumpy asteroid: an icosphere with low-frequency fbm lumps, then ridged noise along the new normals.

    python examples/asteroid.py [--subdivisions 6] [--out DIR] [--device cpu] [--no-render]

Writes ``asteroid.obj`` (positions and normals) and ``asteroid.png``
(sphere | asteroid coloured by the total displacement).
"""

import argparse
import sys
from pathlib import Path

import trimesh

import perlin_warp as pw


def asteroid(subdivisions: int, device=None) -> tuple:
    """``(sphere, rock)``: a unit icosphere and the displaced Trimesh (analytic normals).

    Two passes: the second displaces the first result along *its* analytic
    normals (the shape operator is re-estimated on the lumpy mesh), so the
    ridges follow the lumps. The rock's ``height`` is the sum of both offsets.
    """
    base = trimesh.creation.icosphere(subdivisions=subdivisions)
    # The exact normals of the unit sphere, so the first pass starts from the truth.
    sphere = trimesh.Trimesh(base.vertices, base.faces, vertex_normals=base.vertices, process=False)
    lumps = pw.Noise(frequency=0.8, octaves=3, seed=11)
    ridges = pw.Noise(frequency=2.5, octaves=5, fractal="ridged", seed=5)
    lumpy = pw.displace(sphere, lumps, amplitude=0.35, device=device)
    rock = pw.displace(lumpy, ridges, amplitude=0.12, midlevel=0.5, device=device)
    rock.vertex_attributes["height"] = lumpy.vertex_attributes["height"] + rock.vertex_attributes["height"]
    return sphere, rock


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--subdivisions", type=int, default=6, help="icosphere subdivisions (default: 6, 40962 vertices)")
    parser.add_argument("--out", type=Path, default=Path("."), help="output folder (default: current)")
    parser.add_argument("--device", default=None, help="Warp device, e.g. cpu or cuda:0 (default: auto)")
    parser.add_argument("--no-render", action="store_true", help="write the mesh only (no pyvista needed)")
    args = parser.parse_args(argv)
    if not 0 <= args.subdivisions <= 8:
        parser.error("--subdivisions must be in 0 .. 8")
    args.out.mkdir(parents=True, exist_ok=True)

    sphere, rock = asteroid(args.subdivisions, args.device)
    rock.export(args.out / "asteroid.obj", include_normals=True)
    print(f"wrote {args.out / 'asteroid.obj'}: {len(rock.vertices)} vertices")
    if not args.no_render:
        from perlin_warp.preview import save_preview

        save_preview(sphere, rock, args.out / "asteroid.png", window_size=(800, 400))
        print(f"wrote {args.out / 'asteroid.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
