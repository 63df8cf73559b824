"""The batch's progress on stderr when it is not a terminal: whole lines, no carriage returns, few of them."""

import io

from perlin_warp import _batch_progress
from perlin_warp._batch_progress import BatchProgress


def ok(vertices=100):
    return {"status": "ok", "vertices": vertices}


def test_a_log_gets_whole_lines_at_most_one_per_interval(monkeypatch):
    clock = [1000.0]
    monkeypatch.setattr(_batch_progress.time, "perf_counter", lambda: clock[0])
    log = io.StringIO()
    bar = BatchProgress(5, stream=log)
    bar.stage("starting 2 local workers")
    bar.started()
    for step in (1.0, 1.0, 20.0):  # two within the interval, then one past it
        clock[0] += step
        bar.done(ok())
    bar.say("perlin-warp: failed: x.obj: broken")
    clock[0] += 1.0
    bar.done({"status": "failed", "vertices": None})
    bar.close()  # interrupted after 4 of 5: the last count is said once
    text = log.getvalue()
    assert "\r" not in text and text.endswith("\n")
    assert text.splitlines() == [
        "perlin-warp batch: starting 2 local workers",
        "perlin-warp batch: 3/5 files, 13.6 vertices/s, 0 failed",
        "perlin-warp: failed: x.obj: broken",
        "perlin-warp batch: 4/5 files, 13 vertices/s, 1 failed",
    ]


def test_the_last_file_is_always_said_and_quiet_says_only_failures():
    log = io.StringIO()
    bar = BatchProgress(2, stream=log)
    bar.started()
    bar.done(ok())
    bar.done(ok())
    bar.close()
    assert log.getvalue().splitlines()[-1].startswith("perlin-warp batch: 2/2 files")
    quiet = io.StringIO()
    bar = BatchProgress(2, quiet=True, stream=quiet)
    bar.stage("compiling kernels")
    bar.started()
    bar.done(ok())
    bar.say("perlin-warp: failed: y.obj: broken")
    bar.close()
    assert quiet.getvalue() == "perlin-warp: failed: y.obj: broken\n"
