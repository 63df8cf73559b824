"""Running a benchmark's worker script against one checkout of this repository (this one or an older one)."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time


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


def fastest_of_rounds(worker: str, before: str, now: str, rounds: int, *args: str) -> tuple[dict, dict]:
    """``({row: seconds} of ``before``, the same of ``now``)``: each row's fastest of ``rounds`` alternating runs.

    A shared machine's load drifts over a minute: alternating the two
    checkouts and keeping each row's fastest round favours neither.
    """
    best = ({}, {})
    for _ in range(rounds):
        for checkout, rows in zip((before, now), best):
            for key, seconds in run_in_checkout(worker, checkout, *args).items():
                rows[key] = min(seconds, rows.get(key, float("inf")))
    return best


def print_before_now(before: dict, now: dict, width: int) -> None:
    """A markdown table of ``now``'s rows beside ``before``'s, and their ratio ``before / now``."""
    print(f"| {'what':<{width}} | {'before ms':>9} | {'now ms':>8} | {'before / now':>12} |")
    print(f"|{'-' * (width + 2)}|{'-' * 10}:|{'-' * 9}:|{'-' * 13}:|")
    for key, seconds in now.items():
        old = before.get(key, float("nan"))
        print(f"| {key:<{width}} | {old * 1e3:>9.1f} | {seconds * 1e3:>8.1f} | {old / seconds:>12.2f} |")


def before_now_main(worker: str, description: str, title: str, width: int, argv=None, *worker_args: str) -> int:
    """The command line of a benchmark comparing this checkout with ``--before``: the table of ``worker``'s rows.

    ``--repeat`` (passed to the worker first, then ``worker_args``) and
    ``--rounds`` (:func:`fastest_of_rounds`); ``title`` heads the table.
    """
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--before", required=True, help="an older checkout of this repository")
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--rounds", type=int, default=3, help="alternating runs of both checkouts; the fastest is kept")
    args = parser.parse_args(argv)
    now = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
    before, after = fastest_of_rounds(worker, args.before, now, args.rounds, str(args.repeat), *worker_args)
    print(f"# {title}, CPU, {time.strftime('%Y-%m-%d %H:%M')}, {os.cpu_count()} cores\n")
    print_before_now(before, after, width)
    return 0
