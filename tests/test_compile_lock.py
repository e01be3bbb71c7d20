"""The kernel's compile lock: a second process waits for the holder, and a missing lock folder
only drops the lock (planner.executor.compiled.compile_lock)."""

import subprocess
import sys
import time

from planner.executor.compiled import compile_lock as cl

_CHILD = """
import sys
from planner.executor.compiled.compile_lock import compile_lock
with compile_lock(sys.argv[1]):
    open(sys.argv[2], "w").write("in")
"""


def test_a_second_process_waits_until_the_holder_releases(tmp_path):
    digest = f"test-{tmp_path.name}"
    marker = tmp_path / "child_inside"
    with cl.compile_lock(digest):
        child = subprocess.Popen([sys.executable, "-c", _CHILD, digest, str(marker)])
        # however long the child runs, it cannot get in while the lock is held here
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline and child.poll() is None:
            assert not marker.exists()
            time.sleep(0.05)
        assert not marker.exists()
    assert child.wait() == 0
    assert marker.read_text() == "in"


def test_no_lock_folder_still_runs_the_body(tmp_path, monkeypatch):
    monkeypatch.setattr(cl.tempfile, "gettempdir", lambda: str(tmp_path / "missing"))
    ran = []
    with cl.compile_lock("whatever"):
        ran.append(True)
    assert ran == [True]
