"""Registers per thread of the library's CUDA kernels, compiled here without a GPU.

    pip install "nvidia-cuda-nvcc>=13"          # ptxas; or set PTXAS=/path/to/ptxas
    python benchmarks/cuda_registers.py [--arch 90]

Warp generates each kernel module's PTX with NVRTC on any machine
(``wp.compile_aot_module``); ``ptxas -v`` then reports what the CUDA
compiler allocates per thread for that architecture: the figure that sets
how many warps an SM can keep in flight to hide the permutation lookups.
Covers the sampling and displacement kernels of every fractal type and
hash, and the generic kernels (type and hash read at run time) they
replaced. The same counts came back from ``cuobjdump`` on the H100 for the
generic kernels (benchmarks/gpu/cuda_resources.txt).
"""

from __future__ import annotations

import argparse
import glob
import os
import re
import subprocess
import sys
import tempfile

import warp as wp

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from perlin_warp._displace_kernels import displace_kernels  # noqa: E402
from perlin_warp.fractal import FBM, RIDGED, TURBULENCE  # noqa: E402
from perlin_warp.sample import sample_kernels  # noqa: E402

_ENTRY = re.compile(r"Compiling entry function '(?:[A-Za-z0-9_]*__locals__)?([a-z_]+?)_[0-9a-f]{8}_cuda_kernel_forward'")
_USED = re.compile(r"Used (\d+) registers")
_SPILL = re.compile(r"(\d+) bytes spill stores")


def find_ptxas() -> str:
    if os.environ.get("PTXAS"):
        return os.environ["PTXAS"]
    try:
        import nvidia  # the pip CUDA packages
    except ImportError:
        raise SystemExit("ptxas not found: pip install 'nvidia-cuda-nvcc>=13' or set PTXAS") from None
    for root in nvidia.__path__:
        found = sorted(glob.glob(os.path.join(root, "cu1*", "bin", "ptxas")), reverse=True)
        if found:
            return found[0]
    raise SystemExit("ptxas not found: pip install 'nvidia-cuda-nvcc>=13' or set PTXAS")


def registers(ptx_path: str, ptxas: str, arch: int) -> dict:
    with open(ptx_path, "rb") as f:
        text = f.read().rstrip(b"\0")  # NVRTC's terminating NUL stops ptxas
    with tempfile.NamedTemporaryFile(suffix=".ptx") as clean:
        clean.write(text)
        clean.flush()
        report = subprocess.run([ptxas, f"-arch=sm_{arch}", "-v", "-o", os.devnull, clean.name], capture_output=True, text=True)
    if report.returncode != 0:
        raise SystemExit(f"ptxas failed on {ptx_path}: {report.stderr.strip()}")
    counts, name = {}, None
    for line in report.stderr.splitlines():
        entry = _ENTRY.search(line)
        if entry:
            name = entry.group(1)
        elif name and _USED.search(line):
            counts[name] = (int(_USED.search(line).group(1)), counts.get(name, (0, 0))[1])
        elif name and _SPILL.search(line):
            counts[name] = (counts.get(name, (0, 0))[0], int(_SPILL.search(line).group(1)))
    return counts


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arch", type=int, default=90)
    args = parser.parse_args(argv)
    wp.config.log_level = wp.LOG_WARNING
    wp.init()
    ptxas = find_ptxas()
    kinds = [(None, None, "generic (run time)")] + [
        (int(kind), seeded, f"{name}, {'seeded' if seeded else 'reference'}")
        for kind, name in ((FBM, "fbm"), (RIDGED, "ridged"), (TURBULENCE, "turbulence"))
        for seeded in (0, 1)
    ]
    version = subprocess.run([ptxas, "--version"], capture_output=True, text=True).stdout.strip().splitlines()[-1]
    print(f"# registers per thread, sm_{args.arch}, warp {wp.__version__}, PTX from NVRTC, {version}; (spill bytes)\n")
    columns = ["sample_values", "sample_values_gradients", "displace_along_normals", "displace_along_direction", "displace_vector"]
    headers = ["value", "value+grad", "along normals", "along direction", "vector"]
    print(f"| {'fractal, hash':<22} | " + " | ".join(f"{h:>15}" for h in headers) + " |")
    print(f"|{'-' * 24}|" + "|".join(f"{'-' * 16}:" for _ in headers) + "|")
    with tempfile.TemporaryDirectory() as folder:
        for kind, seeded, label in kinds:
            counts = {}
            modules = {sample_kernels(kind, seeded)[0].module, displace_kernels(kind, seeded, True)[0].module}
            for module in modules:
                for ptx in wp.compile_aot_module(module, arch=args.arch, module_dir=folder, use_ptx=True):
                    counts.update(registers(str(ptx), ptxas, args.arch))
            cells = []
            for column in columns:
                used, spill = counts.get(column, (None, 0))
                cells.append("-" if used is None else f"{used}" + (f" ({spill})" if spill else ""))
            print(f"| {label:<22} | " + " | ".join(f"{c:>15}" for c in cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
