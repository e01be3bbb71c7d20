"""Ctrl-C inside native solvers that swallow it.

CasADi runs IPOPT in C++ and checks for Python signals between iterations; a
``KeyboardInterrupt`` raised there is caught by CasADi itself, which prints
``WARNING("KeyboardInterruptException")``, ends the solve early (status
``NonIpopt_Exception_Thrown``) and returns as if nothing happened, so the run went on and
wrote numbers from an interrupted search. :func:`propagated` remembers the interrupt and raises
it again once the solver has returned, so the command line's Ctrl-C rule holds (one line,
exit status 130, no result written; :func:`planner.cli.run_main`).
"""

from __future__ import annotations

import contextlib
import signal
import threading

__all__ = ["propagated"]


@contextlib.contextmanager
def propagated():
    """Run the block with a SIGINT handler that records the interrupt (and raises it, so the
    native solver stops at its next check); on leaving, a recorded interrupt is raised
    again as ``KeyboardInterrupt``, whether or not the solver swallowed it.

    Only in the main thread and only where SIGINT has Python's default handler (a worker
    process that ignores SIGINT, or a caller with its own handler, is left as it is)."""
    if threading.current_thread() is not threading.main_thread() \
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield
        return
    hit: list[int] = []

    def handler(signum, frame):
        hit.append(signum)
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if hit:
        raise KeyboardInterrupt
