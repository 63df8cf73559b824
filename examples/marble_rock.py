"""Warped marble rock: an icosphere displaced along its normals by domain-warped simplex turbulence.

    python examples/marble_rock.py [--subdivisions 6] [--out DIR] [--device cpu] [--no-render]

Writes ``marble_rock.obj`` (positions and normals) and ``marble_rock.png``
(sphere | rock coloured by the displacement). The warp looks the noise up at
``x + W / frequency * q(x)`` with ``q`` three more noise fields, so the
turbulence's creases swirl into veins; the normals are exact through the warp
(``(I + W/f J_q)^T grad f``), with no finite differences.
"""

import argparse
import sys
from pathlib import Path

import numpy as np
import trimesh

import perlin_warp as pw


def marble_rock(subdivisions: int, device=None) -> tuple:
    """``(sphere, rock)``: a unit icosphere and the displaced Trimesh (analytic normals)."""
    base = trimesh.creation.icosphere(subdivisions=subdivisions)
    sphere = trimesh.Trimesh(base.vertices, base.faces, vertex_normals=base.vertices, process=False)
    # Features about the radius across, twisted by two feature sizes with a smooth 2-octave warp;
    # turbulence's creases (|n| = 0) become the veins.
    veins = pw.Noise(frequency=0.6, octaves=3, fractal="turbulence", basis="simplex", seed=7, warp=2.0, warp_octaves=2)
    return sphere, pw.displace(sphere, veins, amplitude=0.1, midlevel=0.5, device=device)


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

    sphere, rock = marble_rock(args.subdivisions, args.device)
    rock.export(args.out / "marble_rock.obj", include_normals=True)
    print(f"wrote {args.out / 'marble_rock.obj'}: {len(rock.vertices)} vertices")
    if not args.no_render:
        from PIL import Image

        from perlin_warp.preview import preview

        image = preview(sphere, rock, screenshot=args.out / "marble_rock.png", window_size=(800, 400), cmap="pink")
        # 256 colours: a small file for the README.
        Image.fromarray(np.asarray(image)[..., :3]).quantize(colors=256, dither=Image.Dither.NONE).save(args.out / "marble_rock.png", optimize=True)
        print(f"wrote {args.out / 'marble_rock.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
