"""The results store cannot be poisoned, runners share an ``--out`` without duplicating work,
workers end with their parent, and Ctrl-C leaves a clean, resumable store.

Every test compares final results exactly (timing columns aside, which measure the machine)
against an uninterrupted run; subprocess tests synchronise on files and log lines, never on
wall-clock durations (timeouts are only safety nets).
"""

from __future__ import annotations

import json
import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import analysis.experiment.runner as runner
from analysis.experiment import store
from analysis.experiment.runner import TIMING_COLUMNS, run_experiment
from baselines.registry import Algorithm
from planner.model.scenario import Scenario

ROOT = Path(__file__).resolve().parents[1]
ALGS, SIZES, TRIALS, SEED = ["hybrid", "planned-hex"], [5], 4, 3
KW = dict(progress=False, workers=1, chunk_trials=2)
SAFETY_S = 180  # generous safety net for subprocesses; never a measured quantity


def _untimed(df: pd.DataFrame) -> pd.DataFrame:
    return df.drop(columns=list(TIMING_COLUMNS)).reset_index(drop=True)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted run, stored, and its results."""
    out = tmp_path_factory.mktemp("reference") / "out"
    return out, run_experiment(ALGS, SIZES, TRIALS, SEED, out_dir=out, **KW)


def _copy_store(src: Path, dst: Path) -> Path:
    import shutil

    shutil.copytree(src, dst)
    return dst


def _part(out: Path, algorithm="hybrid", start=0, stop=2, seed=SEED) -> Path:
    a = Algorithm(algorithm)
    return store.part_path(out / "parts", a, 5, start, stop, store.digest(a, Scenario(), seed))


def _forge(path: Path, df: pd.DataFrame, *, algorithm="hybrid", start=0, stop=2) -> None:
    """Rewrite ``path`` with ``df`` and a header that matches ``df`` (a forger who knows the
    format: only the schema and value checks can catch it)."""
    a = Algorithm(algorithm)
    store.write_frame(df, path, store.part_header(a, 5, start, stop, SEED,
                                                  store.digest(a, Scenario(), SEED)))


def _keep_header(path: Path, df: pd.DataFrame) -> None:
    """Rewrite ``path`` with ``df`` but the original header (its checksum now stale)."""
    meta = pq.read_metadata(path).metadata
    table = pa.Table.from_pandas(df, preserve_index=False).replace_schema_metadata(meta)
    pq.write_table(table, path)


def _poison(kind: str, path: Path, out: Path) -> str:
    """Damage ``path`` in the way ``kind`` names; returns the expected reason."""
    df = pd.read_parquet(path)
    if kind == "coverage 999, stale checksum":
        _keep_header(path, df.assign(coverage_pct=999.0))
        return "checksum mismatch"
    if kind == "coverage 999, forged checksum":
        _forge(path, df.assign(coverage_pct=999.0))
        return "coverage_pct = 999.0 outside [0, 100] %"
    if kind == "missing column":
        _forge(path, df.drop(columns="collisions"))
        return "missing column(s) collisions"
    if kind == "wrong dtype":
        _forge(path, df.assign(n=df["n"].astype(float)))
        return "wrong dtype: n is float64, expected int64"
    if kind == "negative count":
        _forge(path, df.assign(collisions=-1.0))
        return "collisions = -1.0 < 0"
    if kind == "fractional count":
        _forge(path, df.assign(violations=0.5))
        return "violations is not a whole count"
    if kind == "deployed above n":
        _forge(path, df.assign(deployed=6.0))
        return "deployed = 6.0 exceeds n = 5"
    if kind == "infinite time":
        _forge(path, df.assign(wall_s=np.inf))
        return "wall_s holds an infinite value"
    if kind == "wrong trials":
        _forge(path, df.assign(trial=df["trial"] + 1))
        return "trial indices are not 0..1"
    if kind == "truncated":
        data = path.read_bytes()
        path.write_bytes(data[: len(data) // 2])
        return "unreadable"
    if kind == "empty file":
        path.write_bytes(b"")
        return "unreadable"
    if kind == "rewritten by pandas":
        df.to_parquet(path, index=False)
        return "no swarmbarrier header"
    if kind == "foreign config":
        other = run_experiment(["hybrid"], [5], 2, SEED + 1, out_dir=out.parent / "other",
                               **KW)
        assert len(other) == 2
        path.write_bytes(_part(out.parent / "other", seed=SEED + 1).read_bytes())
        return "config digest"
    if kind == "another chunk":
        path.write_bytes(_part(out, start=2, stop=4).read_bytes())
        return "header start is 2, expected 0"
    raise AssertionError(kind)


KINDS = ["coverage 999, stale checksum", "coverage 999, forged checksum", "missing column",
         "wrong dtype", "negative count", "fractional count", "deployed above n",
         "infinite time", "wrong trials", "truncated", "empty file", "rewritten by pandas",
         "foreign config", "another chunk"]


@pytest.mark.parametrize("kind", KINDS)
def test_bad_part_is_recomputed_with_a_warning(kind, reference, tmp_path, caplog):
    ref_out, ref = reference
    out = _copy_store(ref_out, tmp_path / "out")
    path = _part(out)
    reason = _poison(kind, path, out)
    with caplog.at_level(logging.WARNING, logger="analysis.experiment.store"):
        again = run_experiment(ALGS, SIZES, TRIALS, SEED, out_dir=out, **KW)
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 1, warnings
    assert str(path) in warnings[0] and reason in warnings[0], warnings[0]
    assert again.attrs["chunks_computed"] == 1
    assert again.attrs["chunks_loaded"] == 3
    pd.testing.assert_frame_equal(_untimed(again), _untimed(ref))
    # the part was rewritten soundly: the next run loads everything, silently
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="analysis.experiment.store"):
        third = run_experiment(ALGS, SIZES, TRIALS, SEED, out_dir=out, **KW)
    assert third.attrs["chunks_computed"] == 0 and not caplog.records
    pd.testing.assert_frame_equal(third, again)


def test_a_poisoned_part_never_reaches_table1(reference, tmp_path, capsys):
    """The issue's case: a part with coverage_pct = 999 used to show as 999.0 % in Table 1."""
    from analysis import table1

    out = tmp_path / "t1"
    args = ["--trials", "2", "--sizes", "5", "--algorithms", "hybrid", "--out", str(out),
            "--no-progress"]
    assert table1.main(args) == 0
    part = next((out / "parts").glob("hybrid_*.parquet"))
    df = pd.read_parquet(part)
    _keep_header(part, df.assign(coverage_pct=999.0))
    capsys.readouterr()
    assert table1.main(args) == 0
    captured = capsys.readouterr()
    assert "999.0" not in captured.out
    assert "999" not in (out / "table1.md").read_text(encoding="utf-8")
    assert pd.read_parquet(out / "results.parquet")["coverage_pct"].max() <= 100


def test_store_refuses_to_write_a_bad_chunk(tmp_path, reference):
    _, ref = reference
    rows = ref[ref["algorithm"] == "hybrid"].iloc[:2].reset_index(drop=True)
    a = Algorithm.HYBRID
    key = store.digest(a, Scenario(), SEED)
    path = tmp_path / "p.parquet"
    with pytest.raises(store.BadPart, match="coverage_pct"):
        store.write_part(rows.assign(coverage_pct=999.0), path, a, 5, 0, 2, SEED, key)
    assert not path.exists() and not list(tmp_path.iterdir())
    store.write_part(rows, path, a, 5, 0, 2, SEED, key)
    pd.testing.assert_frame_equal(store.load_part(path, a, 5, 0, 2, SEED, key), rows)


@pytest.mark.parametrize("damage", ["truncated", "garbage", "foreign", "wrong shape"])
def test_corrupted_layout_cache_is_recomputed(damage, reference, tmp_path, caplog,
                                              monkeypatch):
    ref_out, ref = reference
    out = _copy_store(ref_out, tmp_path / "out")
    a = Algorithm.PLANNED_HEX
    key = store.digest(a, Scenario(), SEED)
    cache = out / "parts" / f"layout_{a.value}_n5_{key}.npz"
    assert cache.is_file()
    sound = store.load_layout(out / "parts", a, 5, key)
    if damage == "truncated":
        cache.write_bytes(cache.read_bytes()[:100])
        reason = "BadZipFile"
    elif damage == "garbage":
        cache.write_bytes(b"not a zip at all")
        reason = "unreadable"
    elif damage == "foreign":
        store.save_layout(out / "parts", a, 5, "0123456789ab", *sound)
        (out / "parts" / f"layout_{a.value}_n5_0123456789ab.npz").replace(cache)
        reason = "another configuration"
    else:
        np.savez(cache, slots=np.zeros((4, 3)), solve_s=0.0,
                 meta=np.array(json.dumps({"format_version": store.FORMAT_VERSION,
                                           "digest": key, "algorithm": a.value, "n": 5})))
        reason = "shape (4, 3)"
    _part(out, "planned-hex").unlink()  # a chunk to compute, so the layout is needed
    monkeypatch.setattr("analysis.experiment.layout_cache._LAYOUT_MEMO", {})  # a fresh process
    with caplog.at_level(logging.WARNING, logger="analysis.experiment.store"):
        again = run_experiment(ALGS, SIZES, TRIALS, SEED, out_dir=out, **KW)
    warnings = [r.getMessage() for r in caplog.records]
    assert any(str(cache) in w and reason in w for w in warnings), warnings
    assert again.attrs["chunks_computed"] == 1
    pd.testing.assert_frame_equal(_untimed(again), _untimed(ref))
    repaired = store.load_layout(out / "parts", a, 5, key)  # rewritten, sound again
    assert repaired is not None
    np.testing.assert_array_equal(repaired[0], sound[0])


def test_kill_and_resume_is_identical_to_an_uninterrupted_run(reference, tmp_path):
    """An interrupted run (a subset of the chunks stored, then some deleted or damaged)
    resumed by the full command gives exactly the numbers of an uninterrupted run; the
    chunks it loads are byte-for-byte the stored ones."""
    _, ref = reference
    out = tmp_path / "out"
    first = run_experiment(["hybrid"], SIZES, 2, SEED, out_dir=out, **KW)  # 1 of 4 chunks
    full = run_experiment(ALGS, SIZES, TRIALS, SEED, out_dir=out, **KW)
    assert (full.attrs["chunks_loaded"], full.attrs["chunks_computed"]) == (1, 3)
    pd.testing.assert_frame_equal(full.iloc[:2].reset_index(drop=True), first)  # untouched
    pd.testing.assert_frame_equal(_untimed(full), _untimed(ref))
    _part(out, start=2, stop=4).unlink()
    _poison("truncated", _part(out, "planned-hex"), out)
    again = run_experiment(ALGS, SIZES, TRIALS, SEED, out_dir=out, **KW)
    assert (again.attrs["chunks_loaded"], again.attrs["chunks_computed"]) == (2, 2)
    pd.testing.assert_frame_equal(_untimed(again), _untimed(ref))
    pd.testing.assert_frame_equal(_untimed(pd.read_parquet(out / "results.parquet")),
                                  _untimed(ref))
    assert not [p for p in out.rglob("*") if p.name.startswith(".") or p.suffix == ".lock"]


# ------------------------------------------------------------------ concurrent runners
_RUNNER = r"""
import json, logging, os, sys, time
logging.basicConfig(level=logging.WARNING, format="%(name)s: %(message)s", stream=sys.stderr)
import analysis.experiment.runner as r

out, gate, dump, workers = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
if gate != "-":
    real = r._run_chunk

    def gated(task):
        # announce (with this process's pid) that a chunk is running, then wait for the go
        open(f"{gate}.started.{os.getpid()}", "w").close()
        while not os.path.exists(gate + ".go"):
            time.sleep(0.01)
        return real(task)

    r._run_chunk = gated
df = r.run_experiment(["hybrid", "pure-apf"], [5], 4, 3, out_dir=out, progress=False,
                      workers=workers, chunk_trials=2)
df.drop(columns=list(r.TIMING_COLUMNS)).to_parquet(dump)
print(json.dumps({"computed": df.attrs["chunks_computed"], "loaded": df.attrs["chunks_loaded"]}))
"""


def _start(script: Path, out: Path, gate: str, dump: Path, workers: int = 1):
    return subprocess.Popen([sys.executable, str(script), str(out), gate, str(dump),
                             str(workers)], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": str(ROOT)})


def _wait_for(predicate, what: str, procs=()) -> None:
    deadline = time.monotonic() + SAFETY_S
    while not predicate():
        for p in procs:
            if p.poll() is not None:
                raise AssertionError(f"{what}: process ended early\n{p.stderr.read()}")
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.01)


def _wait_for_line(proc, needle: str) -> str:
    lines = []
    for line in proc.stderr:  # blocks until the line comes (or the process ends)
        lines.append(line)
        if needle in line:
            return line
    raise AssertionError(f"no {needle!r} in stderr:\n{''.join(lines)}")


@pytest.fixture
def runner_script(tmp_path):
    path = tmp_path / "runner.py"
    path.write_text(_RUNNER, encoding="utf-8")
    return path


def _reference_small():
    return _untimed(run_experiment(["hybrid", "pure-apf"], [5], 4, 3, **KW))


def test_two_runners_on_one_out_do_not_duplicate_work(runner_script, tmp_path):
    out, gate = tmp_path / "out", str(tmp_path / "gate")
    first = _start(runner_script, out, gate, tmp_path / "a.parquet")
    _wait_for(lambda: list(tmp_path.glob("gate.started.*")), "the first runner", [first])
    # the first runner holds all 4 chunks and is computing one: a second one must wait
    second = _start(runner_script, out, "-", tmp_path / "b.parquet")
    line = _wait_for_line(second, "waiting for")
    assert "4 chunk(s) held by another runner" in line
    Path(gate + ".go").touch()
    a_out, a_err = first.communicate(timeout=SAFETY_S)
    b_out, b_err = second.communicate(timeout=SAFETY_S)
    assert first.returncode == 0, a_err
    assert second.returncode == 0, b_err
    a, b = json.loads(a_out), json.loads(b_out)
    assert a == {"computed": 4, "loaded": 0}
    assert b == {"computed": 0, "loaded": 4}  # every chunk computed exactly once
    ra, rb = pd.read_parquet(tmp_path / "a.parquet"), pd.read_parquet(tmp_path / "b.parquet")
    pd.testing.assert_frame_equal(ra, rb)
    pd.testing.assert_frame_equal(ra, _reference_small())
    assert len(list((out / "parts").glob("*.parquet"))) == 4
    assert not list((out / "parts").glob("*.lock"))


def test_a_killed_runner_leaves_no_stale_lock(runner_script, tmp_path):
    """SIGKILL of the runner holding the chunks: the kernel frees its locks, and a waiting
    runner takes the chunks over and computes each once."""
    out, gate = tmp_path / "out", str(tmp_path / "gate")
    first = _start(runner_script, out, gate, tmp_path / "a.parquet")
    _wait_for(lambda: list(tmp_path.glob("gate.started.*")), "the first runner", [first])
    assert len(list((out / "parts").glob("*.lock"))) == 4
    second = _start(runner_script, out, "-", tmp_path / "b.parquet")
    _wait_for_line(second, "waiting for")
    first.kill()
    first.communicate(timeout=SAFETY_S)
    b_out, b_err = second.communicate(timeout=SAFETY_S)
    assert second.returncode == 0, b_err
    assert json.loads(b_out) == {"computed": 4, "loaded": 0}
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "b.parquet"), _reference_small())
    assert not list((out / "parts").glob("*.lock"))


def test_a_stale_lock_file_is_taken_over(tmp_path):
    """A lock file left on disk by a dead process (no process holds it) does not block."""
    part = tmp_path / "x.parquet"
    Path(str(part) + ".lock").write_text("999999\n")
    lock = store.lock_chunk(part)
    assert lock is not None
    assert store.lock_chunk(part) is not None  # same process: record locks do not nest
    lock.release()
    assert not Path(str(part) + ".lock").exists()


def _dead(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return True
    return state in ("Z", "X")  # a zombie has ended; only its exit status is left


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="uses /proc")
def test_workers_end_when_their_parent_is_killed(runner_script, tmp_path):
    out, gate = tmp_path / "out", str(tmp_path / "gate")
    main = _start(runner_script, out, gate, tmp_path / "a.parquet", workers=2)
    _wait_for(lambda: len(list(tmp_path.glob("gate.started.*"))) == 2, "two workers", [main])
    pids = [int(p.name.rsplit(".", 1)[1]) for p in tmp_path.glob("gate.started.*")]
    assert main.pid not in pids and all(not _dead(p) for p in pids)
    main.send_signal(signal.SIGKILL)
    main.communicate(timeout=SAFETY_S)
    _wait_for(lambda: all(_dead(p) for p in pids), "the workers to end")
    assert not list((out / "parts").glob("*.parquet"))  # nothing half-written either
    assert not [p for p in (out / "parts").iterdir() if p.name.startswith(".")]


# ---------------------------------------------------------------------------- Ctrl-C
def _terminal_sigint():
    """In the child before it starts: SIGINT as a terminal's foreground process has it (a test
    run started in the background hands its children SIGINT ignored, which Python keeps)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_ctrl_c_in_table1_leaves_a_clean_resumable_store(tmp_path):
    out = tmp_path / "out"
    args = [sys.executable, "-m", "analysis.table1", "--trials", "2", "--sizes", "5,6,7,8",
            "--algorithms", "hybrid,pure-apf,ipso", "--out", str(out), "--no-progress"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env, start_new_session=True,
                            preexec_fn=_terminal_sigint)
    _wait_for(lambda: list((out / "parts").glob("*.parquet")), "a first part", [proc])
    os.killpg(proc.pid, signal.SIGINT)  # as the terminal does: the whole process group
    _, err = proc.communicate(timeout=SAFETY_S)
    assert proc.returncode == 130, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    stored = len(list((out / "parts").glob("*.parquet")))
    assert lines[0] == (f"interrupted: {stored} of 12 chunks stored; rerun the same command "
                        "to resume")
    assert not [p for p in out.rglob("*") if p.name.startswith(".") or p.suffix == ".lock"]

    done = subprocess.run(args, cwd=ROOT, capture_output=True, text=True, env=env,
                          timeout=SAFETY_S)
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr
    expected = run_experiment(["hybrid", "pure-apf", "ipso"], [5, 6, 7, 8], 2, 0,
                              progress=False, workers=1)
    pd.testing.assert_frame_equal(_untimed(pd.read_parquet(out / "results.parquet")),
                                  _untimed(expected))


def test_interrupted_runner_reports_its_counts(tmp_path, monkeypatch):
    real = runner._run_chunk
    calls = {"n": 0}

    def flaky(task):
        if calls["n"] == 2:
            raise KeyboardInterrupt
        calls["n"] += 1
        return real(task)

    monkeypatch.setattr(runner, "_run_chunk", flaky)
    with pytest.raises(runner.Interrupted) as info:
        run_experiment(ALGS, SIZES, TRIALS, SEED, out_dir=tmp_path / "out", **KW)
    assert (info.value.stored, info.value.total) == (2, 4)
    assert str(info.value) == ("interrupted: 2 of 4 chunks stored; rerun the same command "
                               "to resume")
    assert not list((tmp_path / "out" / "parts").glob("*.lock"))
