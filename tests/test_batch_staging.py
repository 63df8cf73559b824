"""The staging folder of a batch run: removed at the end; folders of dead runs swept, those of live runs kept."""

import subprocess
import sys

import pytest

from perlin_warp._batch_staging import StagingArea

fcntl = pytest.importorskip("fcntl")

# Another batch run, alive: it holds its lock until its stdin closes.
HOLD_LOCK = ("import fcntl, os, sys; fd = os.open(sys.argv[1], os.O_RDWR | os.O_CREAT); "
             "fcntl.flock(fd, fcntl.LOCK_EX); print('locked', flush=True); sys.stdin.read()")


def test_dead_runs_are_swept_and_live_ones_kept(tmp_path):
    root = tmp_path / "out" / ".perlin-warp-staging"
    dead, orphan, live = root / "dead", root / "orphan", root / "live"
    for folder in (dead, live):
        (folder / "task").mkdir(parents=True)
        (folder / "task" / ".a.obj.123.tmp").write_text("half a mesh")
    (root / "dead.lock").write_text("")  # nobody holds it: its run was killed
    orphan.with_suffix(".lock").write_text("")  # a lock file whose run got as far as removing its folder
    holder = subprocess.Popen([sys.executable, "-c", HOLD_LOCK, str(root / "live.lock")], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        with StagingArea(str(root / "mine")) as area:
            assert (root / "mine").is_dir()
            (root / "mine" / "t").mkdir()
            (root / "mine" / "t" / "x.tmp").write_text("being written")
            assert sorted(p.name for p in root.iterdir()) == ["live", "live.lock", "mine", "mine.lock"]
        assert area.folder == str(root / "mine")
        assert sorted(p.name for p in root.iterdir()) == ["live", "live.lock"]
        assert (live / "task" / ".a.obj.123.tmp").read_text() == "half a mesh"
    finally:
        holder.stdin.close()
        holder.wait(timeout=30)
    with StagingArea(str(root / "next")):
        pass
    assert not root.exists()  # the last run out removes the staging root
