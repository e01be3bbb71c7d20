"""Sweeps on dask.distributed (analysis.experiment.scheduler, runner.map_chunks, the
``--scheduler`` option): a 2-worker LocalCluster gives the rows of the single-process run,
a rerun computes only the missing chunks, Ctrl-C leaves a resumable store, and bad
addresses are one-line usage errors. One cluster serves the whole module."""

from __future__ import annotations

import io
import logging
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from analysis import compare, table1
from analysis.experiment import scheduler as scheduling
from analysis.experiment import store
from analysis.experiment.runner import TIMING_COLUMNS, map_chunks, run_experiment
from analysis.experiment.scheduler import Scheduler, parse_scheduler

ROOT = Path(__file__).resolve().parents[1]
SAFETY_S = 120  # [s] upper bound on any subprocess of this module (never reached)

ALGS = ["hybrid", "pure-apf", "planned-hex", "planned-compact"]
SIZES = [4, 5]
TRIALS, SEED, CHUNK = 3, 11, 2  # 2 chunks per cell: trials 0-1 and 2
TOTAL = len(ALGS) * len(SIZES) * 2


def _untimed(df: pd.DataFrame) -> pd.DataFrame:
    return df.drop(columns=list(TIMING_COLUMNS)).reset_index(drop=True)


@pytest.fixture(scope="module")
def cluster():
    """A started 2-worker LocalCluster (processes, one thread each), quiet."""
    for name in ("distributed", "tornado", "asyncio"):
        logging.getLogger(name).setLevel(logging.ERROR)
    with Scheduler("local", workers=2) as sched:
        yield sched


@pytest.fixture(scope="module")
def reference():
    """The single-process, in-process rows of the module's experiment."""
    return run_experiment(ALGS, SIZES, TRIALS, SEED, progress=False, workers=1,
                          chunk_trials=CHUNK)


def test_the_cluster_is_two_single_threaded_worker_processes(cluster):
    info = cluster.client.scheduler_info()["workers"]
    assert len(info) == 2 and cluster.workers == 2
    assert all(w["nthreads"] == 1 for w in info.values())
    pids = set(cluster.client.run(os.getpid).values())
    assert len(pids) == 2 and os.getpid() not in pids  # separate processes, not threads
    # a pool worker's speed: no stack sampling, glibc's dynamic mmap threshold left on
    import dask

    settings = cluster.client.run(lambda: (dask.config.get("distributed.worker.profile.enabled"),
                                           os.environ.get("MALLOC_TRIM_THRESHOLD_")))
    assert set(settings.values()) == {(False, None)}


def test_dask_rows_equal_the_single_process_rows(cluster, reference, tmp_path):
    got = run_experiment(ALGS, SIZES, TRIALS, SEED, out_dir=tmp_path / "out", progress=False,
                         chunk_trials=CHUNK, scheduler=cluster)
    assert got.attrs["chunks_computed"] == TOTAL and got.attrs["chunks_loaded"] == 0
    pd.testing.assert_frame_equal(_untimed(got), _untimed(reference))  # exact
    stored = pd.read_parquet(tmp_path / "out" / "results.parquet")
    pd.testing.assert_frame_equal(_untimed(stored), _untimed(reference))
    # every chunk is a valid part written by this (the client) process
    assert len(list((tmp_path / "out" / "parts").glob("*.parquet"))) == TOTAL


def test_rerun_on_the_cluster_computes_only_the_missing_chunks(cluster, reference, tmp_path,
                                                                monkeypatch):
    out = tmp_path / "out"
    kwargs = dict(out_dir=out, progress=False, chunk_trials=CHUNK, scheduler=cluster)
    run_experiment(ALGS, SIZES, TRIALS, SEED, **kwargs)
    parts = sorted((out / "parts").glob("*.parquet"))
    assert len(parts) == TOTAL
    gone = [parts[0], parts[3], parts[-1]]  # a killed run: some chunks never stored
    for p in gone:
        p.unlink()
    kept = {p: p.stat().st_mtime_ns for p in parts if p not in gone}

    written = []
    real = store.write_part

    def counting(df, path, *args, **kw):
        written.append(Path(path))
        return real(df, path, *args, **kw)

    monkeypatch.setattr(store, "write_part", counting)
    again = run_experiment(ALGS, SIZES, TRIALS, SEED, **kwargs)
    assert sorted(written) == sorted(gone)  # computed and stored: exactly the missing ones
    assert again.attrs["chunks_computed"] == len(gone)
    assert again.attrs["chunks_loaded"] == TOTAL - len(gone)
    assert all(p.stat().st_mtime_ns == t for p, t in kept.items())  # the rest not rewritten
    pd.testing.assert_frame_equal(_untimed(again), _untimed(reference))


def test_a_tcp_address_connects_to_the_running_cluster(cluster, tmp_path):
    address = cluster.client.scheduler.address  # the module's cluster, as a remote one
    assert address.startswith("tcp://")
    got = run_experiment(["hybrid", "planned-hex"], [4], 3, SEED, out_dir=tmp_path / "out",
                         progress=False, chunk_trials=CHUNK, scheduler=address)
    one = run_experiment(["hybrid", "planned-hex"], [4], 3, SEED, progress=False, workers=1,
                         chunk_trials=CHUNK)
    assert got.attrs["chunks_computed"] == 4
    pd.testing.assert_frame_equal(_untimed(got), _untimed(one))
    with Scheduler(address) as remote:
        assert remote.workers == 2
        assert remote.describe() == f"Dask cluster {address}, 2 worker process(es)"
    assert cluster.client.submit(math.factorial, 4).result() == 24  # still up: not closed


def test_workers_of_another_project_version_are_refused(cluster, monkeypatch):
    from planner import provenance

    address = cluster.client.scheduler.address
    monkeypatch.setattr(provenance, "source_digest", lambda *modules: "0" * 16)  # here only
    with pytest.raises(scheduling.SchedulerError, match="another version of this project"):
        Scheduler(address).start()


def test_map_chunks_keeps_task_order_and_reports_each_result(cluster):
    tasks = [7, 0, 5, 3, 10]
    seen = {}
    got = map_chunks(math.factorial, tasks, scheduler=cluster,
                     on_result=lambda i, r: seen.setdefault(i, r))
    assert got == [5040, 1, 120, 6, 3628800]
    assert seen == dict(enumerate(got))
    assert map_chunks(math.factorial, tasks, workers=1) == got  # no scheduler: in-process
    with pytest.raises(ValueError, match="factorial"):  # a worker's error, raised here
        map_chunks(math.factorial, [3, -1], scheduler=cluster)


def test_table1_with_scheduler_local_reproduces_the_single_process_rows(tmp_path, capsys):
    out = tmp_path / "dask"
    assert table1.main(["--trials", "2", "--sizes", "5,6", "--algorithms", "hybrid,planned-hex",
                        "--no-progress", "--seed", "4", "--out", str(out),
                        "--scheduler", "local", "--dask-workers", "2"]) == 0
    assert "Traceback" not in capsys.readouterr().err
    one = run_experiment(["hybrid", "planned-hex"], [5, 6], 2, 4, progress=False, workers=1)
    dask = pd.read_parquet(out / "results.parquet")
    pd.testing.assert_frame_equal(_untimed(dask), _untimed(one))
    # the table is the single-process table (its timing columns aside)
    comp = table1.compare(one)
    cols = [c for c in comp.columns if c not in ("ours_time_s", "ours_cpu_s", "ours_layout_s")]
    pd.testing.assert_frame_equal(pd.read_csv(out / "table1.csv")[cols],
                                  pd.read_csv(io.StringIO(
                                      comp.to_csv(index=False)))[cols])
    assert "Dask LocalCluster, 2 worker process(es)" in (out / "table1.md").read_text(
        encoding="utf-8")


def test_compare_tables_on_the_cluster_equal_the_default_ones(cluster):
    from planner.layouts.base import Method

    kw = dict(sigma=5.0, seed=2, methods=(Method.HEX,))
    lay_one, layouts_one = compare.layout_table([4, 5], **kw)
    lay_dask, layouts_dask = compare.layout_table([4, 5], scheduler=cluster, **kw)
    pd.testing.assert_frame_equal(lay_dask.drop(columns="solve_s"),
                                  lay_one.drop(columns="solve_s"))
    ex_one = compare.execution_table(layouts_one, [4, 5], trials=2, seed=2,
                                     plans=("hex",))
    ex_dask = compare.execution_table(layouts_dask, [4, 5], trials=2, seed=2,
                                      plans=("hex",), scheduler=cluster)
    pd.testing.assert_frame_equal(ex_dask, ex_one)


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("cli", [table1, compare], ids=["table1", "compare"])
@pytest.mark.parametrize("argv,option", [
    (["--scheduler", "bogus"], "--scheduler"),
    (["--scheduler", ""], "--scheduler"),
    (["--scheduler", "tcp://host"], "--scheduler"),
    (["--scheduler", "tcp://host:0"], "--scheduler"),
    (["--scheduler", "tcp://host:65536"], "--scheduler"),
    (["--scheduler", "http://host:8786"], "--scheduler"),
    (["--scheduler", "tcp://:8786"], "--scheduler"),
    (["--dask-workers", "0", "--scheduler", "local"], "--dask-workers"),
    (["--dask-workers", "2"], "--dask-workers"),
    (["--dask-workers", "2", "--scheduler", "tcp://127.0.0.1:8786"], "--dask-workers"),
], ids=lambda v: " ".join(v) if isinstance(v, list) else v)
def test_bad_scheduler_options_are_one_line_usage_errors(cli, argv, option, tmp_path, capsys):
    out = tmp_path / "out"
    assert cli.main([*argv, "--out", str(out), "--no-progress"]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("error:") and option in lines[0]
    assert not out.exists()  # refused before any work


def test_parse_scheduler_accepts_local_and_tcp_addresses():
    for text in ("local", "tcp://127.0.0.1:8786", "tcp://node-3.cluster:1", "tcp://[::1]:65535"):
        assert parse_scheduler(text) == text
    with pytest.raises(ValueError, match="scheduler"):
        parse_scheduler("tcp://127.0.0.1")
    with pytest.raises(ValueError, match="workers"):
        Scheduler("tcp://127.0.0.1:8786", workers=2)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_unreachable_cluster_is_one_line_after_the_connect_timeout(tmp_path, capsys,
                                                                   monkeypatch):
    monkeypatch.setattr(scheduling, "CONNECT_TIMEOUT_S", 1.0)
    address = f"tcp://127.0.0.1:{_free_port()}"  # nobody listens there
    out = tmp_path / "out"
    rc = table1.main(["--trials", "1", "--sizes", "5", "--algorithms", "hybrid",
                      "--out", str(out), "--no-progress", "--scheduler", address])
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert rc == 2 and len(lines) == 1, captured.err
    assert lines[0].startswith(f"error: --scheduler {address}: no Dask scheduler answered")
    assert not list(out.rglob("*.parquet"))


def test_missing_dask_is_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed fails
    rc = table1.main(["--trials", "1", "--sizes", "5", "--algorithms", "hybrid",
                      "--out", str(tmp_path / "out"), "--no-progress", "--scheduler", "local"])
    lines = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(lines) == 1
    assert "--scheduler needs dask.distributed" in lines[0]


def test_no_scheduler_never_imports_dask():
    code = ("import sys, io, contextlib\n"
            "import analysis.table1 as t, analysis.compare as c\n"
            "from analysis.experiment.runner import run_experiment\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    t.main(['--help']); c.main(['--help'])\n"
            "run_experiment(['hybrid'], [3], 1, 0, progress=False, workers=1)\n"
            "print(sorted(m for m in ('dask', 'distributed') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, check=True, timeout=SAFETY_S).stdout.strip()
    assert out == "[]"


# ------------------------------------------------------------------------------ Ctrl-C
#: ``sitecustomize`` of an interrupted run, put on its PYTHONPATH: it runs in every process of
#: the run (the client, the nannies and the Dask workers inherit the environment). It wraps
#: the chunk function as its module is imported, so that the chunk named by
#: SWARMBARRIER_TEST_GATED_CHUNK (``algorithm:n:start``) touches ``GATE.started`` and then
#: waits until the file SWARMBARRIER_TEST_GATE exists; the test never creates it, so the
#: signal always comes while that chunk runs and every other chunk is stored.
_GATE_HOOK = """
import os

GATE = os.environ.get("SWARMBARRIER_TEST_GATE")
if GATE:
    import functools
    import sys
    import time

    MODULE = "analysis.experiment.chunks"
    CHUNK = os.environ["SWARMBARRIER_TEST_GATED_CHUNK"]

    def gated(real):
        @functools.wraps(real)  # the same name: pickled by reference, gated where unpickled
        def run_chunk(task):
            if f"{task.algorithm.value}:{task.n}:{task.start}" == CHUNK:
                open(GATE + ".started", "w").close()
                while not os.path.exists(GATE):
                    time.sleep(0.05)
            return real(task)
        return run_chunk

    class GateFinder:
        def find_spec(self, name, path=None, target=None):
            if name != MODULE:
                return None
            for finder in sys.meta_path:
                spec = (finder.find_spec(name, path, target)
                        if finder is not self and hasattr(finder, "find_spec") else None)
                if spec is not None:
                    break
            else:
                return None
            exec_module = spec.loader.exec_module

            def exec_and_gate(module):
                exec_module(module)
                module.run_chunk = gated(module.run_chunk)

            spec.loader.exec_module = exec_and_gate
            return spec

    sys.meta_path.insert(0, GateFinder())
"""


def _group_alive(pgid: int) -> list[int]:
    alive = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except (FileNotFoundError, ProcessLookupError, IndexError):
            continue
        if int(fields[2]) == pgid and fields[0] not in ("Z", "X"):
            alive.append(int(stat.parent.name))
    return alive


def _stored(parts: Path) -> list[Path]:
    return [p for p in parts.glob("*.parquet") if not p.name.startswith(".")]


def _terminal_sigint():
    """In the child before it starts: SIGINT as a terminal's foreground process has it (a test
    run started in the background hands its children SIGINT ignored, which Python keeps)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="uses /proc")
@pytest.mark.parametrize("how", ["ctrl-c", "kill"])
def test_an_interrupted_dask_run_resumes_with_only_the_missing_chunks(cluster, tmp_path, how):
    """Ctrl-C (SIGINT to the process group, as a terminal sends it): exit 130 and the one
    line; kill -9 of the submitting process: its local cluster's workers end with it. Either
    way every stored part is whole and a rerun computes only the others.

    The signal comes when every chunk but one is stored and that one is running: it waits
    for a gate that never opens (:data:`_GATE_HOOK`). It is the smallest chunk, submitted
    last with the lowest priority, so no other chunk queues behind it on its worker."""
    out, gate, hook = tmp_path / "out", tmp_path / "gate", tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(_GATE_HOOK, encoding="utf-8")
    algs, sizes, trials = ["hybrid", "pure-apf"], [4, 5, 6], 2
    args = [sys.executable, "-m", "analysis.table1", "--trials", str(trials), "--sizes",
            ",".join(map(str, sizes)), "--algorithms", ",".join(algs), "--out", str(out),
            "--no-progress", "--scheduler", "local", "--dask-workers", "2"]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(hook), str(ROOT)]),
           "SWARMBARRIER_TEST_GATE": str(gate), "SWARMBARRIER_TEST_GATED_CHUNK": "pure-apf:4:0"}
    proc = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env, start_new_session=True,
                            preexec_fn=_terminal_sigint)
    total = len(algs) * len(sizes)
    deadline = time.monotonic() + SAFETY_S
    while len(_stored(out / "parts")) < total - 1 or not Path(f"{gate}.started").exists():
        assert proc.poll() is None, proc.communicate()[1]
        assert time.monotonic() < deadline, "the other chunks were not stored"
        time.sleep(0.02)
    assert not [p for p in _stored(out / "parts") if p.name.startswith("pure-apf_n4_")]
    if how == "ctrl-c":
        os.killpg(proc.pid, signal.SIGINT)  # as the terminal does: the whole process group
        _, err = proc.communicate(timeout=SAFETY_S)
        assert proc.returncode == 130, err
        lines = err.strip().splitlines()
        assert len(lines) == 1, err  # no traceback from the client or a Dask worker
        assert lines[0] == (f"interrupted: {total - 1} of {total} chunks stored; rerun the "
                            "same command to resume")
        assert not [p for p in out.rglob("*") if p.name.startswith(".") or p.suffix == ".lock"]
    else:
        proc.send_signal(signal.SIGKILL)  # the client only: no cleanup of any kind
        proc.communicate(timeout=SAFETY_S)
        assert proc.returncode == -signal.SIGKILL
    assert len(_stored(out / "parts")) == total - 1
    assert not gate.exists()  # the gated chunk never finished
    while _group_alive(proc.pid):  # the local cluster's workers end with the run
        assert time.monotonic() < deadline, f"left running: {_group_alive(proc.pid)}"
        time.sleep(0.1)

    resumed = run_experiment(algs, sizes, trials, 0, out_dir=out, progress=False,
                             scheduler=cluster)
    assert resumed.attrs["chunks_loaded"] == total - 1
    assert resumed.attrs["chunks_computed"] == 1
    expected = run_experiment(algs, sizes, trials, 0, progress=False, workers=1)
    pd.testing.assert_frame_equal(_untimed(resumed), _untimed(expected))
