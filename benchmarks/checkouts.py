"""Running a benchmark's worker script against one checkout of this repository (this one or an older one)."""

from __future__ import annotations

import json
import os
import subprocess
import sys


def run_in_checkout(worker: str, checkout: str, *args: str) -> dict:
    """``python -c worker *args`` with ``checkout``'s perlin_warp; the JSON the worker printed after ``RESULT``.

    The worker prints ``MODULE <perlin_warp.__file__>`` and ``RESULT <json>``
    lines; a worker that imported perlin_warp from anywhere but ``checkout``
    stops the benchmark (an editable install elsewhere would otherwise be
    measured on both sides).
    """
    checkout = os.path.abspath(checkout)
    env = dict(os.environ, PYTHONPATH=checkout)
    # cwd: ``python -c`` puts the working directory first on sys.path, ahead of PYTHONPATH.
    done = subprocess.run([sys.executable, "-c", worker, *args],
                          capture_output=True, text=True, env=env, timeout=1800, cwd=checkout)
    if done.returncode != 0:
        raise SystemExit(f"{checkout}: {done.stderr[-2000:]}")
    lines = done.stdout.splitlines()
    module = next(x for x in lines if x.startswith("MODULE "))[len("MODULE "):]
    if not os.path.abspath(module).startswith(checkout + os.sep):
        raise SystemExit(f"{checkout}: the worker imported perlin_warp from {module}")
    return json.loads(next(x for x in lines if x.startswith("RESULT "))[len("RESULT "):])
