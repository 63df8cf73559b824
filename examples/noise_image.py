"""Sample fractal noise and its analytic gradient on a grid; write value | gradient-magnitude as a PNG.

    python examples/noise_image.py --out noise.png [--size 512] [--octaves 6] [--device cpu]
"""

import argparse
import sys

import numpy as np
from PIL import Image

import perlin_warp as pw


def render(size: int, noise: pw.Noise, device=None) -> np.ndarray:
    """An ``(size, 2*size)`` uint8 image: noise value (left), gradient magnitude (right)."""
    axis = (np.arange(size) + 0.5) / size * 8.0
    x, y = np.meshgrid(axis, axis, indexing="xy")
    points = np.stack([x, y, np.full_like(x, 0.5)], axis=-1)
    values, gradients = pw.sample(points, noise, device=device)
    slope = np.linalg.norm(gradients[..., :2], axis=-1)
    left = (values - values.min()) / max(np.ptp(values), 1e-12)
    right = slope / max(slope.max(), 1e-12)
    return (np.concatenate([left, right], axis=1) * 255).round().astype(np.uint8)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="noise.png", help="PNG to write (default: noise.png)")
    parser.add_argument("--size", type=int, default=512, help="image height in pixels (default: 512)")
    parser.add_argument("--octaves", type=int, default=6)
    parser.add_argument("--fractal", default="fbm", choices=["fbm", "ridged", "turbulence"])
    parser.add_argument("--seed", type=int, default=None)
    parser.add_argument("--device", default=None, help="Warp device, e.g. cpu or cuda:0 (default: auto)")
    args = parser.parse_args(argv)
    noise = pw.Noise(frequency=0.5, octaves=args.octaves, fractal=args.fractal, seed=args.seed)
    Image.fromarray(render(args.size, noise, args.device), mode="L").save(args.out)
    print(f"wrote {args.out}: value (left) and analytic gradient magnitude (right), {noise}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
