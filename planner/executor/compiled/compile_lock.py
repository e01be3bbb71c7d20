"""One compile per machine: processes that load the kernel at the same time (the workers of a
study, a test run on several cores) wait for the first one's compile and then load its
machine code from numba's disk cache, instead of each compiling the same kernel.

The lock is an advisory ``flock`` on a file named after the kernel's source digest in the
system's temporary folder; the operating system releases it when its holder exits, however
it exits. Without ``fcntl`` (Windows) or a writable temporary folder there is no lock and
every process compiles, as before. A process waits at most :data:`WAIT_S` for another's
compile (numba may be unable to cache, and then every process compiles anyway); what is
waited for never changes a result, only which process compiles.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import time

__all__ = ["compile_lock", "WAIT_S"]

#: [s] the longest a process waits for another process's compile before compiling itself
WAIT_S = 300.0
_POLL_S = 0.05


def _acquire(fd: int, fcntl) -> None:
    deadline = time.monotonic() + WAIT_S
    while True:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return
        except OSError:
            if time.monotonic() > deadline:
                return
            time.sleep(_POLL_S)


@contextlib.contextmanager
def compile_lock(digest: str):
    """Hold the machine-wide compile lock of the kernel whose sources hash to ``digest``."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    path = os.path.join(tempfile.gettempdir(), f"swarmbarrier-kernel-{digest[:16]}.lock")
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError:
        yield
        return
    try:
        _acquire(fd, fcntl)
        yield
    finally:
        os.close(fd)  # closing the file releases the lock
