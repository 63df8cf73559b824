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
import sys as _sys
import types as _types

if _os.environ.get("PERLIN_WARP_BATCH_WORKER") == "1":
    # A worker process of a local batch cluster (perlin_warp._batch_task.WORKER_VARIABLE), spawned from
    # the driver's main module, which imports this first: it shares the terminal, and Ctrl-C is the
    # driver's to handle (a worker still starting printed dozens of traceback lines). Only in a spawned
    # process: Dask also leaves the variable in the driver's own environment while the cluster runs,
    # where a program the caller starts must keep its Ctrl-C. A spawned process imports this while
    # multiprocessing prepares it (runs the driver's main module): then current_process()._inheriting is
    # set (multiprocessing's own marker of that phase); parent_process() is set only later, after Dask's
    # import, which left a Ctrl-C window of a second or two on 2 cores (tracebacks, "Nanny failed to start").
    # Left: the worker's start before this import (the interpreter's, then multiprocessing's imports: tens
    # of ms), where a Ctrl-C still kills it with a traceback of those; the driver then stops as
    # interrupted all the same (perlin_warp.batching._engine).
    import multiprocessing as _multiprocessing
    import signal as _signal
    import threading as _threading

    _spawned = (getattr(_multiprocessing.current_process(), "_inheriting", False)
                or _multiprocessing.parent_process() is not None)
    if _spawned and _threading.current_thread() is _threading.main_thread():
        _signal.signal(_signal.SIGINT, _signal.SIG_IGN)
        # SIGTERM too: `timeout`, SLURM and systemd send it to the whole group, and a worker dying on it
        # lost the result of an output it had just put in place (left without a record). The driver
        # stops the workers itself (Dask's nanny kills one that does not stop).
        _signal.signal(_signal.SIGTERM, _signal.SIG_IGN)

__version__ = "0.1.0"

# Public name -> the module that defines it, imported on first use (PEP 562). `import perlin_warp`
# then loads neither Warp nor numpy: the command line imports its package first, and a Ctrl-C during
# Warp's import (half a second) must reach its handler, not print a traceback; --help stays quick.
_PUBLIC = {
    "warp_params": "._noise_struct",
    "curl": ".curl",
    "CoarseMeshWarning": ".displace",
    "bump": ".displace",
    "displace": ".displace",
    "octave_weights": ".displace",
    "relative_noise": ".displace",
    "DisplacedMesh": ".meshes",
    "HeightRenamedWarning": ".results",
    "SubdivisionWarning": ".results",
    "vertex_normals": ".normals",
    "prepare_cache": ".prepare_cache",
    "release_pooled_memory": ".prepare_cache",
    "Noise": ".params",
    "normal_disagreement": ".resolution",
    "resolution_summary": ".resolution",
    "sample": ".sample",
    "PrecisionWarning": ".surface",
    "PolygonWarning": ".polygons",
    "PreparedMesh": ".surface",
    "prepare": ".surface",
    "batch": ".batching",  # with Dask: only on first use
}
_ATTRIBUTE = {"release_pooled_memory": "release_memory", "prepare_cache": None}


class _Package(_types.ModuleType):
    """This package's module type: public names stay bound to their functions.

    The import system binds each submodule, once loaded, as an attribute of its
    package; where a public function has its module's name (``displace``,
    ``curl``, ``sample``), the first internal import of that module would put
    the module where the function was.
    """

    def __reduce__(self):
        # By name, as pickle and cloudpickle treat a plain module: cloudpickle ships functions that refer
        # to ``pw`` (Dask, joblib, Ray) and cannot pickle a module of another type.
        import importlib

        return importlib.import_module, (self.__name__,)

    def __setattr__(self, name, value):
        if (isinstance(value, _types.ModuleType) and _PUBLIC.get(name) == "." + name
                and _ATTRIBUTE.get(name, name) == name and value.__name__ == f"{__name__}.{name}"):
            value = getattr(value, name)
        super().__setattr__(name, value)


def __getattr__(name):
    module_name = _PUBLIC.get(name)
    if module_name is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    module = importlib.import_module(module_name, __name__)
    attribute = _ATTRIBUTE.get(name, name)
    value = module if attribute is None else getattr(module, attribute)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__():
    return sorted(set(globals()) | set(_PUBLIC))


_sys.modules[__name__].__class__ = _Package


__all__ = [
    "CoarseMeshWarning",
    "DisplacedMesh",
    "Noise",
    "PrecisionWarning",
    "PolygonWarning",
    "HeightRenamedWarning",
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
