"""Curl-displaced blob: an icosphere moved by divergence-free curl noise, so it swirls without bunching up.

    python examples/curl_blob.py [--subdivisions 6] [--out DIR] [--device cpu] [--no-render]

Writes ``curl_blob.obj`` (positions and normals) and ``curl_blob.png``
(sphere | blob coloured by the displacement along the sphere's normal). Each
vertex moves by ``A curl(psi)``, ``psi`` three noise channels; the normals are
``cof(I + A J) n`` with ``J`` the curl's exact Jacobian (the channels'
Hessians), so they stay right where the surface shears sideways.
"""

import argparse
import sys
from pathlib import Path

import numpy as np
import trimesh

import perlin_warp as pw


def curl_blob(subdivisions: int, device=None) -> tuple:
    """``(sphere, blob)``: a unit icosphere and the curl-displaced Trimesh (analytic normals)."""
    base = trimesh.creation.icosphere(subdivisions=subdivisions)
    sphere = trimesh.Trimesh(base.vertices, base.faces, vertex_normals=base.vertices, process=False)
    # Swirls wider than the radius. |curl| is a few units: 0.08 moves vertices by up to 0.28 and
    # keeps det(I + A J) >= 0.55 here, so the surface shears and bulges but never folds.
    swirls = pw.Noise(frequency=0.7, octaves=2, seed=2)
    return sphere, pw.displace(sphere, swirls, amplitude=0.08, direction="curl", device=device)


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

    sphere, blob = curl_blob(args.subdivisions, args.device)
    blob.export(args.out / "curl_blob.obj", include_normals=True)
    print(f"wrote {args.out / 'curl_blob.obj'}: {len(blob.vertices)} vertices")
    if not args.no_render:
        from PIL import Image

        from perlin_warp.preview import preview

        image = preview(sphere, blob, screenshot=args.out / "curl_blob.png", window_size=(800, 400), cmap="coolwarm")
        # 256 colours: a small file for the README.
        Image.fromarray(np.asarray(image)[..., :3]).quantize(colors=256, dither=Image.Dither.NONE).save(args.out / "curl_blob.png", optimize=True)
        print(f"wrote {args.out / 'curl_blob.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
