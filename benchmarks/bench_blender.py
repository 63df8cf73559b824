"""Against Blender's Displace modifier (Clouds texture: improved Perlin noise), in one run.

    python benchmarks/bench_blender.py --blender-python /path/to/venv-with-bpy/bin/python [--repeat 5] [--rounds 3]

Blender: ``pip install "bpy==4.5.*"`` in a Python 3.11 virtual environment
gives it headless (about 400 MB). Its side: a 655,362-vertex icosphere
(``primitive_ico_sphere_add(subdivisions=9)``) with a Displace modifier
along the normals, Clouds texture with ``noise_basis="IMPROVED_PERLIN"`` and
``noise_depth`` = octaves - 1; each evaluation reads the positions and
vertex normals out (``to_mesh`` + ``foreach_get``). "first" is the first
evaluation of a fresh object (its modifier stack built), "warm" a
re-evaluation after the texture changed.

Ours, in this interpreter, on the same icosphere (trimesh's, the same
vertex count): ``displace((vertices, faces), noise)`` mesh in -> mesh out
(numpy in, numpy positions + normals out), the same from a trimesh.Trimesh,
the numpy call doing Blender's work only (``normals="geometric", weld=False``:
the displaced triangles' normals, nothing welded; ours by default welds
coincident vertices and gives the exact normals of the curvature fit), and
``displace(prepared, noise)`` on a mesh prepared once. Each of the first
three is timed twice: "first call" with nothing kept from an earlier call
(what a new mesh costs; compare with Blender's first evaluation), and "again"
on the same arrays with new noise each run, whose preparation
:mod:`perlin_warp.prepare_cache` kept (what Blender's warm re-evaluation is).
Warp's CPU device, 1 and 6 octaves; medians of --repeat runs after a warm-up.

Rounds: the VM's speed drifts (up to 2x within an hour), so Blender's and
our measurements alternate, --rounds times (Blender first in odd rounds,
ours first in even ones), and each ratio pairs a row with Blender's warm
re-evaluation of the same round. The table gives each row's median over the
rounds and the range of its per-round ratios.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import numpy as np

BLENDER = r"""
import json, statistics, sys, time
import numpy as np
import bpy

repeat = int(sys.argv[1])
out = {}
for octaves in (1, 6):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=9, radius=1.0)
    obj = bpy.context.active_object
    tex = bpy.data.textures.new("clouds", type="CLOUDS")
    tex.noise_basis = "IMPROVED_PERLIN"
    tex.noise_depth = octaves - 1
    tex.noise_scale = 0.25
    mod = obj.modifiers.new("displace", type="DISPLACE")
    mod.texture = tex
    mod.direction = "NORMAL"
    mod.strength = 0.05
    n = len(obj.data.vertices)

    def evaluate():
        dg = bpy.context.evaluated_depsgraph_get()
        ev = obj.evaluated_get(dg)
        m = ev.to_mesh()
        co = np.empty(3 * len(m.vertices), np.float32)
        m.vertices.foreach_get("co", co)
        nrm = np.empty(3 * len(m.vertices), np.float32)
        m.vertex_normals.foreach_get("vector", nrm)
        ev.to_mesh_clear()
        return co

    t = time.perf_counter(); evaluate(); out[f"first {octaves}"] = time.perf_counter() - t
    times = []
    for i in range(repeat):
        tex.noise_scale = 0.25 + 0.001 * (i + 1)  # a change, so the modifier runs again
        t = time.perf_counter(); evaluate(); times.append(time.perf_counter() - t)
    out[f"warm {octaves}"] = statistics.median(times)
out["vertices"] = n
out["version"] = bpy.app.version_string
print("RESULT " + json.dumps(out))
"""


def blender_times(python: str, repeat: int) -> dict:
    done = subprocess.run([python, "-c", BLENDER, str(repeat)], capture_output=True, text=True, timeout=1800)
    if done.returncode != 0:
        raise SystemExit(f"Blender run failed: {done.stderr[-2000:]}")
    line = next(x for x in done.stdout.splitlines() if x.startswith("RESULT "))
    return json.loads(line[len("RESULT "):])


def median(fn, repeat: int, before=None) -> float:
    """Median seconds of ``fn(i)`` over ``repeat`` runs after a warm-up; ``before()`` runs untimed ahead of each."""
    if before is not None:
        before()
    fn(0)
    times = []
    for i in range(repeat):
        if before is not None:
            before()
        t = time.perf_counter()
        fn(i + 1)
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def ours(repeat: int) -> dict:
    import trimesh
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING
    wp.init()
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
    import perlin_warp as pw
    from perlin_warp import prepare_cache

    sphere = trimesh.creation.icosphere(subdivisions=8)
    vertices, faces = np.asarray(sphere.vertices), np.asarray(sphere.faces)
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    out = {"vertices": len(vertices)}
    for octaves in (1, 6):
        kwargs = dict(amplitude=0.05, device="cpu")

        def noise(i):
            # A new field each run, as Blender's warm runs change the texture.
            return pw.Noise(frequency=4.0 + 0.001 * i, octaves=octaves, seed=1)

        def tuple_in_out(i):
            r = pw.displace((vertices, faces), noise(i), **kwargs)
            return r.vertices, r.normals

        def blenders_work(i):
            r = pw.displace((vertices, faces), noise(i), normals="geometric", weld=False, **kwargs)
            return r.vertices, r.normals

        def trimesh_in_out(i):
            r = pw.displace(mesh, noise(i), **kwargs)
            return np.asarray(r.vertices), np.asarray(r.vertex_normals)

        prepared = pw.prepare((vertices, faces), device="cpu")
        _ = prepared.shape

        def prepared_in_out(i):
            r = pw.displace(prepared, noise(i), amplitude=0.05)
            return r.vertices, r.normals

        # "first": nothing kept from an earlier call (as for a new mesh); "again": the same arrays
        # once more, their preparation kept (perlin_warp.prepare_cache).
        first = prepare_cache.clear
        out[f"tuple {octaves}"] = median(tuple_in_out, repeat, before=first)
        out[f"tuple again {octaves}"] = median(tuple_in_out, repeat)
        out[f"blenders {octaves}"] = median(blenders_work, repeat, before=first)
        out[f"blenders again {octaves}"] = median(blenders_work, repeat)
        out[f"trimesh {octaves}"] = median(trimesh_in_out, repeat, before=first)
        out[f"trimesh again {octaves}"] = median(trimesh_in_out, repeat)
        out[f"prepared {octaves}"] = median(prepared_in_out, repeat)
    return out


ROWS = [
    ("Blender: first evaluation of a fresh object", "first", "blender"),
    ("Blender: warm re-evaluation (texture changed)", "warm", "blender"),
    ("perlin_warp: numpy mesh in -> mesh out, first call", "tuple", "ours"),
    ("  the same arrays again, new noise (preparation kept)", "tuple again", "ours"),
    ("perlin_warp: Blender's work (geometric, no weld), first", "blenders", "ours"),
    ("  the same arrays again, new noise", "blenders again", "ours"),
    ("perlin_warp: trimesh in -> trimesh out, first call", "trimesh", "ours"),
    ("  the same trimesh again, new noise", "trimesh again", "ours"),
    ("perlin_warp: prepare()d mesh, displaced again", "prepared", "ours"),
]


def _ratios(rounds, key: str, source: str, octaves: int) -> str:
    values = sorted(r[source][f"{key} {octaves}"] / r["blender"][f"warm {octaves}"] for r in rounds)
    return f"{values[0]:.2f}" if values[0] == values[-1] else f"{values[0]:.2f}-{values[-1]:.2f}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--blender-python", required=True, help="a Python with bpy 4.5 installed")
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--rounds", type=int, default=3, help="Blender and ours measured in turn this many times")
    args = parser.parse_args(argv)
    rounds = []
    for k in range(max(1, args.rounds)):
        if k % 2 == 0:
            b = blender_times(args.blender_python, args.repeat)
            w = ours(args.repeat)
        else:
            w = ours(args.repeat)
            b = blender_times(args.blender_python, args.repeat)
        rounds.append({"blender": b, "ours": w})
    b, w = rounds[0]["blender"], rounds[0]["ours"]
    print(f"# vs Blender {b['version']} Displace (Clouds, improved Perlin), {time.strftime('%Y-%m-%d %H:%M')}, "
          f"{os.cpu_count()} cores; Blender {b['vertices']:,} vertices, ours {w['vertices']:,}; "
          f"{len(rounds)} rounds of medians of {args.repeat}\n")
    print(f"| {'what':<58} | {'1 octave ms':>11} | {'6 octaves ms':>12} | {'/ Blender warm, per round':>25} |")
    print(f"|{'-' * 60}|{'-' * 12}:|{'-' * 13}:|{'-' * 26}:|")
    for label, key, source in ROWS:
        one, six = (statistics.median(r[source][f"{key} {o}"] for r in rounds) for o in (1, 6))
        ratio = f"{_ratios(rounds, key, source, 1)} / {_ratios(rounds, key, source, 6)}"
        print(f"| {label:<58} | {one * 1e3:>11.1f} | {six * 1e3:>12.1f} | {ratio:>25} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
