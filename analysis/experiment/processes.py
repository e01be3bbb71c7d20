"""Worker processes of this machine and Ctrl-C: a process pool whose workers end with their
parent and leave SIGINT to it, and the critical sections of the main process.

- *Workers end with their parent* (:func:`worker_pool`: ``PR_SET_PDEATHSIG`` on Linux, a
  watchdog thread elsewhere) and ignore Ctrl-C; only the main process writes files.
- :func:`sigint_blocked` holds SIGINT back (forking workers, cleanup after an interrupt);
  :func:`sigint_held` makes a block of the main thread atomic with respect to Ctrl-C (a part
  written and counted, or neither), raising the interrupt at its end.

This module imports only the standard library.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager

__all__ = ["default_workers", "worker_pool", "sigint_blocked", "sigint_held"]

_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def default_workers() -> int:
    """CPUs available to this process."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def _parent_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # pragma: no cover - alive, another user's
        return True
    return True


def _watch_parent(parent: int, period_s: float = 0.5) -> None:
    ppid = os.getppid()
    while True:
        time.sleep(period_s)
        if os.getppid() != ppid or not _parent_alive(parent):
            os._exit(1)


def _worker_init(parent: int) -> None:
    """Initializer of every worker process: end with the parent, leave Ctrl-C to it.

    On Linux the kernel kills the worker when its parent dies (``prctl(PR_SET_PDEATHSIG,
    SIGKILL)``, which also covers ``SIGKILL`` of the parent); elsewhere a daemon thread
    checks every 0.5 s that the parent is alive. ``SIGINT`` is ignored: the terminal sends it
    to the whole process group, and the parent alone decides what an interrupt does (the
    workers write no file, so stopping them loses nothing but running work).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    armed = False
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            armed = libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
        except (OSError, AttributeError):  # pragma: no cover
            armed = False
    if not _parent_alive(parent):  # the parent died before the death signal was armed
        os._exit(1)
    if not armed:  # pragma: no cover - not Linux
        threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()


def _noop() -> None:
    return None


@contextmanager
def sigint_blocked():
    """Hold back SIGINT (delivered at the end) — around forking workers, so none starts
    before its initializer ignores it, and around cleanup after an interrupt."""
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


@contextmanager
def sigint_held():
    """Hold back SIGINT until the block ends, then raise it (a critical section of the main
    thread: a part written and counted, or neither).

    The mask of :func:`sigint_blocked` is not enough in a process with other threads that
    do not block SIGINT (a Dask client's event loop, tqdm's monitor): the kernel then
    delivers it to one of them, and Python runs the handler in the main thread all the same.
    So the handler itself is replaced for the block; an interrupt that came meanwhile is
    raised at its end."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    came = []
    old = signal.signal(signal.SIGINT, lambda *_: came.append(True))
    try:
        with sigint_blocked():
            yield
    finally:
        signal.signal(signal.SIGINT, old)
    if came and old is signal.default_int_handler:
        raise KeyboardInterrupt
    if came and callable(old):
        old(signal.SIGINT, None)


def _terminate(pool: ProcessPoolExecutor) -> None:
    """Stop a pool now: cancel what is queued and end the workers (they hold no file)."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(timeout=30)
        if p.is_alive():  # pragma: no cover
            p.kill()
            p.join(timeout=30)
    pool.shutdown(wait=True)


@contextmanager
def worker_pool(max_workers: int):
    """A ``ProcessPoolExecutor`` whose workers end with this process and ignore Ctrl-C
    (:func:`_worker_init`); on any exception, KeyboardInterrupt included, queued work is
    cancelled and the workers are ended at once instead of being waited for."""
    pool = ProcessPoolExecutor(max_workers=max_workers, initializer=_worker_init,
                               initargs=(os.getpid(),))
    try:
        with sigint_blocked():
            pool.submit(_noop)  # forks the workers with SIGINT held back
        yield pool
    except BaseException:
        with sigint_blocked():
            _terminate(pool)
        raise
    pool.shutdown(wait=True)
