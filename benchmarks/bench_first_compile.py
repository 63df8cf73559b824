"""Processes that compile: Warp's CPU precompiled header kept between them (perlin_warp._pch_store) or not.

    python benchmarks/bench_first_compile.py [--repeat 2] [--variants ridged,simplex,turbulence]

Each row is a whole ``perlin-warp displace data/WusonOBJ.obj`` process on
the CPU, timed with the PCH kept (``PERLIN_WARP_KEEP_PCH=1``, the default)
and not kept (``=0``), side by side, in alternating order:

* a first run: an empty kernel cache, every module the command needs is built;
* a new variant (``--fractal ridged`` ...) on a cache that holds everything
  else, the default command's modules and, for the kept side, the PCH its
  first run kept: one displacement module is built, as when a user first
  tries another kind of noise.

Every run gets a fresh copy of its cache, so each one compiles.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
MESH = os.path.join(ROOT, "data", "WusonOBJ.obj")
ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"} | {"PYTHONPATH": ROOT}


def run(cache: str, keep: bool, options: list, out: str) -> float:
    argv = [sys.executable, "-m", "perlin_warp", "displace", MESH, out, "--device", "cpu", "-q", "--force", *options]
    env = ENV | {"WARP_CACHE_PATH": cache, "PERLIN_WARP_KEEP_PCH": "1" if keep else "0"}
    start = time.perf_counter()
    done = subprocess.run(argv, capture_output=True, text=True, env=env)
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"{argv} failed: {done.stderr[-2000:]}")
    return seconds


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--variants", default="ridged,turbulence,erosion")
    args = parser.parse_args(argv)
    folder = tempfile.mkdtemp(prefix="bench_first_compile_")
    out = os.path.join(folder, "out.obj")
    try:
        # The warm caches the variant rows start from: the default command's modules (and, kept, its PCH).
        warm = {keep: os.path.join(folder, f"warm_{int(keep)}") for keep in (False, True)}
        for keep, cache in warm.items():
            run(cache, keep, [], out)
        rows = [("first run: empty kernel cache", None, [])]
        rows += [(f"new variant: --fractal {v}", "warm", ["--fractal", v]) for v in args.variants.split(",")]
        samples = {(label, keep): [] for label, _, _ in rows for keep in (False, True)}
        for r in range(args.repeat):
            for label, start, options in rows:
                for keep in ((False, True) if r % 2 == 0 else (True, False)):
                    cache = os.path.join(folder, "run")
                    shutil.rmtree(cache, ignore_errors=True)
                    if start == "warm":
                        shutil.copytree(warm[keep], cache)
                    samples[(label, keep)].append(run(cache, keep, options, out))
        print(f"# Processes that compile, {time.strftime('%Y-%m-%d %H:%M')}, {os.cpu_count()} cores, "
              f"medians of {args.repeat}\n")
        print(f"| {'perlin-warp displace data/WusonOBJ.obj ...':<44} | {'PCH not kept s':>14} | {'kept s':>7} | "
              f"{'kept / not':>10} |")
        print(f"|{'-' * 46}|{'-' * 15}:|{'-' * 8}:|{'-' * 11}:|")
        for label, _, _ in rows:
            off = statistics.median(samples[(label, False)])
            on = statistics.median(samples[(label, True)])
            print(f"| {label:<44} | {off:>14.2f} | {on:>7.2f} | {on / off:>10.2f} |")
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
