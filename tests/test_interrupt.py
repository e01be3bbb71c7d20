"""Ctrl-C inside IPOPT: CasADi catches the KeyboardInterrupt and returns early; the run must
still stop with exit status 130 and write no result (planner.interrupt)."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap

import pytest

from planner.interrupt import propagated


@pytest.fixture(autouse=True)
def foreground_sigint():
    """SIGINT as a process started from a terminal has it (Python's default handler): a test
    run started in the background inherits SIGINT ignored, which Python then leaves alone."""
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, before)


def test_an_interrupt_swallowed_inside_the_block_is_raised_on_leaving():
    reached = []
    with pytest.raises(KeyboardInterrupt):
        with propagated():
            try:  # what CasADi does with it
                signal.raise_signal(signal.SIGINT)
            except KeyboardInterrupt:
                reached.append("swallowed")
            reached.append("solver returned")
    assert reached == ["swallowed", "solver returned"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_without_an_interrupt_the_block_runs_as_before():
    with propagated():
        value = 1 + 1
    assert value == 2 and signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_caller_with_its_own_handler_keeps_it():
    mine = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with propagated():
            signal.raise_signal(signal.SIGINT)  # ignored, as the caller asked
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, mine)


_CHILD = textwrap.dedent("""
    import os, signal, sys, threading
    signal.signal(signal.SIGINT, signal.default_int_handler)  # as if started from a terminal
    import planner.layouts.search as search
    solve_once = search._solve
    def timed(*args, **kwargs):  # SIGINT 0.3 s into the first IPOPT solve
        threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT)).start()
        search._solve = solve_once
        return solve_once(*args, **kwargs)
    search._solve = timed
    from planner import solve
    sys.exit(solve.main(sys.argv[1:]))
""")


def test_ctrl_c_inside_ipopt_exits_130_and_writes_nothing(tmp_path):
    out = tmp_path / "result.json"
    run = subprocess.run([sys.executable, "-c", _CHILD, "--n", "300", "--method", "compact",
                          "--json", str(out)], capture_output=True, text=True, timeout=600)
    assert run.returncode == 130, (run.returncode, run.stderr[-2000:])
    assert "KeyboardInterruptException" in run.stdout + run.stderr  # it was inside IPOPT
    assert "interrupted" in run.stderr and "Traceback" not in run.stderr
    assert not out.exists() and list(tmp_path.iterdir()) == []
