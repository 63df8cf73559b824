"""perlin_warp: bumpy meshes the right way.

3D Perlin and simplex noise with exact analytic gradients and Hessians
(:func:`sample`; fbm, ridged, turbulence, erosion, domain warp), curl noise
with its Jacobian (:func:`curl`), mesh
displacement and bump mapping with correct normals (:func:`displace`,
:func:`bump`), geometric vertex normals (:func:`vertex_normals`), all in NVIDIA
Warp kernels on CUDA or the CPU. The pyvista preview lives in
:mod:`perlin_warp.preview` (imported on demand: ``import perlin_warp`` loads no VTK).
"""

import os as _os

if _os.environ.get("PERLIN_WARP_BATCH_WORKER") == "1":
    # A worker process of a local batch cluster (perlin_warp._batch_task.WORKER_VARIABLE), spawned from
    # the driver's main module, which imports this first: it shares the terminal, and Ctrl-C is the
    # driver's to handle (a worker still starting printed dozens of traceback lines). Only in a spawned
    # process: Dask also leaves the variable in the driver's own environment while the cluster runs,
    # where a program the caller starts must keep its Ctrl-C.
    import multiprocessing as _multiprocessing
    import signal as _signal
    import threading as _threading

    if _multiprocessing.parent_process() is not None and _threading.current_thread() is _threading.main_thread():
        _signal.signal(_signal.SIGINT, _signal.SIG_IGN)

from ._noise_struct import warp_params
from .curl import curl
from .displace import CoarseMeshWarning, bump, displace, octave_weights, relative_noise
from .meshes import DisplacedMesh, SubdivisionWarning
from .normals import vertex_normals
from . import prepare_cache
from .prepare_cache import release_memory as release_pooled_memory
from .params import Noise
from .resolution import normal_disagreement, resolution_summary
from .sample import sample
from .surface import PrecisionWarning, PreparedMesh, prepare

__version__ = "0.1.0"


def __getattr__(name):
    # batch() lives with Dask in perlin_warp.batching, imported on first use: `import perlin_warp` stays light.
    if name == "batch":
        from .batching import batch

        return batch
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "CoarseMeshWarning",
    "DisplacedMesh",
    "Noise",
    "PrecisionWarning",
    "SubdivisionWarning",
    "PreparedMesh",
    "batch",
    "bump",
    "curl",
    "displace",
    "octave_weights",
    "normal_disagreement",
    "prepare",
    "prepare_cache",
    "relative_noise",
    "release_pooled_memory",
    "resolution_summary",
    "sample",
    "vertex_normals",
    "warp_params",
    "__version__",
]
