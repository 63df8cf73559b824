"""perlin_warp: 3D Perlin noise with exact analytic gradients in NVIDIA Warp."""

from .params import Noise
from .sample import sample

__version__ = "0.1.0"

__all__ = ["Noise", "sample", "__version__"]
