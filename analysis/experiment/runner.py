"""Monte-Carlo experiment of paper §3.1.1–3.1.2 (docs/model.md §7): every algorithm, every
swarm size, many independent trials, one tidy row per trial.

Algorithms come from the one registry, :class:`baselines.registry.Algorithm`: the paper's four
motion laws in its two-phase deployment, plus two *planned* executions in which every UAV is
given a slot of a layout up front (``hex`` lattice or ``compact`` NLP packing), assigned by
minimum sum of squared distances and flown by tracking the straight-line CAPT reference of
that assignment (:class:`planner.executor.tracking.TrackingLaw` behind the safety filter, via
:func:`planner.plan.fly_plan`). Planned chunks are deterministic for a seed too: the law draws
no random numbers and the reference depends only on the starts and the layout.

Randomness follows the one seeding scheme (:func:`planner.model.rng.trial_rngs`): trial ``k``
of swarm size ``n`` depends on ``(seed, n, k)`` only, whatever the algorithm, the chunking or
the number of trials, so every algorithm sees the same start positions (a paired comparison)
and a resumed or chunked run gives the numbers of an uninterrupted one. The layout of a
planned algorithm comes from :func:`planner.layouts.build.build_layout` with the same seed,
a deterministic search, so it too is the same on every machine.

Trials of one ``(algorithm, n)`` cell are simulated as vectorised batches of at most
``chunk_trials``, spread over worker processes; with ``out_dir`` every finished chunk is stored
as its own Parquet part (:mod:`analysis.experiment.store`), and a rerun computes only the
missing chunks.

Robustness of a long run:

- *Nothing untrusted is used*: a stored part is loaded only if its header, schema, checksum
  and value ranges check out (:func:`analysis.experiment.store.load_part`); anything else is
  recomputed with a warning naming the file and the reason. So is a bad layout cache.
- *Runners share an out_dir*: a runner locks every chunk it computes
  (:func:`analysis.experiment.store.lock_chunk`, released by the kernel if the runner dies);
  chunks another runner holds are waited for and loaded once stored, or taken over if that
  runner ended without storing them. Each chunk is computed once; every runner returns the
  same rows.
- *Workers end with their parent* (:func:`worker_pool`: ``PR_SET_PDEATHSIG`` on Linux, a
  watchdog thread elsewhere) and ignore Ctrl-C; only the main process writes files.
- *Ctrl-C* stops the workers at once and raises :class:`Interrupted` (a
  ``KeyboardInterrupt``) counting the chunks stored; every part is written atomically and
  counted in the same step, so the store is whole and the count exact.
- A planned cell whose layout cannot be solved is raised, or with ``on_failure="record"``
  left out of the rows and listed in ``attrs["failed"]``.

On a Dask cluster (``scheduler="local"`` or ``"tcp://HOST:PORT"``,
:class:`analysis.experiment.scheduler.Scheduler`) the chunks are submitted as futures and
collected as they complete; this process still plans, locks, stores and counts every chunk
exactly as above, so a Dask run gives the rows of a single-process run, is resumable the
same way, and can share an ``out_dir`` with runners of either kind. The compact NLP layouts
that are not cached are solved on the cluster too (beside the simulations, as in the process
pool); hex layouts are cheap and solved here. Other studies submit their own jobs through
:func:`map_chunks`.
"""

from __future__ import annotations

import logging
import os
import signal
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from analysis.experiment import store
from analysis.experiment.scheduler import Scheduler
from analysis.metrics import run_metrics
from baselines.registry import Algorithm, make_law, parse_algorithm
from planner.executor.engine import RunResult, run
from planner.model import checks
from planner.model.rng import trial_rngs
from planner.model.scenario import Scenario
from planner.plan import fly_plan

__all__ = ["TIMING_COLUMNS", "KEY_COLUMNS", "ChunkRun", "Interrupted", "layout_slots",
           "simulate_chunk", "run_experiment", "cell_means", "default_workers", "worker_pool",
           "Scheduler", "map_chunks"]

log = logging.getLogger(__name__)

#: Columns identifying a row.
KEY_COLUMNS = ("algorithm", "n", "trial", "seed")
#: Columns that measure the machine, not the algorithm (differ between reruns).
TIMING_COLUMNS = ("wall_s", "cpu_s", "layout_s", "assign_s")

_LAYOUT_MEMO: dict[tuple[str, int, str], tuple[np.ndarray, float]] = {}  # in-process cache


# --------------------------------------------------------------------------------- layouts
def layout_slots(algorithm: Algorithm | str, scenario: Scenario, n: int, seed: int, *,
                 cache_dir: str | os.PathLike | None = None) -> tuple[np.ndarray, float]:
    """Slots of a planned algorithm's layout for ``n`` UAVs.

    The layout does not depend on the trial: it is solved once per ``(algorithm, scenario,
    n, seed)`` and kept for the life of the process; with ``cache_dir`` it is also stored
    there, so a resumed experiment does not solve it again.

    Returns
    -------
    slots : (n, 3) float, m — world coordinates, read-only
    solve_s : float, s — wall time of the solve (of the original solve when cached)
    """
    from planner.layouts.build import build_layout

    algorithm = parse_algorithm(algorithm)
    if not algorithm.planned:
        raise ValueError(f"{algorithm.value} is not a planned algorithm")
    key = store.digest(algorithm, scenario, seed)
    memo_key = (algorithm.value, int(n), key)
    if memo_key in _LAYOUT_MEMO:
        return _LAYOUT_MEMO[memo_key]
    found = store.load_layout(Path(cache_dir), algorithm, n, key) if cache_dir else None
    if found is None:
        t0 = time.perf_counter()
        layout = build_layout(scenario, algorithm.layout_method, n, seed=seed)
        found = np.array(layout.slots_world, dtype=float), time.perf_counter() - t0
        if cache_dir is not None:
            store.save_layout(Path(cache_dir), algorithm, n, key, *found)
    found[0].setflags(write=False)
    _LAYOUT_MEMO[memo_key] = found
    return found


# ------------------------------------------------------------------------------ simulation
@dataclass(frozen=True)
class ChunkRun:
    """A simulated chunk: the executor's result and the per-trial planning time."""

    result: RunResult
    assign_s: np.ndarray  # (batch,) float, s — assignment time per trial (0 when online)


def simulate_chunk(algorithm: Algorithm | str, scenario: Scenario, n: int, seed: int,
                   start: int, stop: int, *, slots: np.ndarray | None = None,
                   record: bool = False, horizon_s: float | None = None) -> ChunkRun:
    """Simulate trials ``start .. stop - 1`` of one ``(algorithm, n)`` cell as one batch.

    Parameters
    ----------
    algorithm : Algorithm or its name
    scenario : Scenario
    n : int — UAVs per trial
    seed : int — experiment seed (see :func:`planner.model.rng.trial_rngs`)
    start, stop : int — trial range, ``0 <= start < stop``
    slots : (n, 3) float, m — layout of a planned algorithm (solved when omitted)
    record : bool — keep the trajectories (figures)
    horizon_s : float, s, optional — simulated time; default ``scenario.t_arrive``
    """
    algorithm = parse_algorithm(algorithm)
    start = checks.count("start", start, minimum=0)
    stop = checks.count("stop", stop, minimum=start + 1)
    rngs = trial_rngs(seed, n, stop - start, start=start)
    law = make_law(algorithm)
    if not algorithm.planned:
        return ChunkRun(run(scenario, n, rngs, law=law, record=record, horizon_s=horizon_s),
                        np.zeros(len(rngs)))
    if slots is None:
        slots, _ = layout_slots(algorithm, scenario, n, seed)
    result, assign_s = fly_plan(scenario, slots, rngs, law=law, record=record, n=n,
                                horizon_s=horizon_s)
    return ChunkRun(result, assign_s)


def _rows(algorithm: Algorithm, n: int, seed: int, start: int, stop: int, chunk: ChunkRun,
          layout_s: float) -> pd.DataFrame:
    trials = np.arange(start, stop)
    df = pd.DataFrame({
        "algorithm": algorithm.value,
        "n": np.full(len(trials), n, dtype=np.int64),
        "trial": trials.astype(np.int64),
        "seed": [f"{seed}:{n}:{k}" for k in trials],
    })
    for name, values in run_metrics(chunk.result).as_dict().items():
        df[name] = np.asarray(values, dtype=float)
    df["layout_s"] = float(layout_s)
    df["assign_s"] = chunk.assign_s.astype(float)
    return df


@dataclass(frozen=True)
class _Task:
    algorithm: Algorithm
    n: int
    start: int
    stop: int
    seed: int
    scenario: Scenario
    slots: np.ndarray | None
    layout_s: float
    path: Path | None


def _run_chunk(task: _Task) -> pd.DataFrame:
    """Simulate one chunk and return its rows (runs in a worker process)."""
    chunk = simulate_chunk(task.algorithm, task.scenario, task.n, task.seed, task.start,
                           task.stop, slots=task.slots)
    return _rows(task.algorithm, task.n, task.seed, task.start, task.stop, chunk,
                 task.layout_s)


def default_workers() -> int:
    """CPUs available to this process."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


# ------------------------------------------------------------------------ layout failures
def _layout_failures() -> tuple[type[BaseException], ...]:
    from planner.layouts.base import LayoutInfeasible
    from planner.layouts.nlp import NlpFailure

    return LayoutInfeasible, NlpFailure


@dataclass(frozen=True)
class _LayoutFailed:
    """A layout solve that failed in a worker, sent back as plain data (the failure types
    need not survive pickling)."""

    kind: str
    message: str
    status: str | None

    @classmethod
    def of(cls, exc: BaseException) -> "_LayoutFailed":
        return cls(type(exc).__name__, str(exc), getattr(exc, "status", None))

    def reason(self) -> str:
        return f"{self.kind}: {self.message}"

    def exception(self) -> BaseException:
        infeasible, nlp = _layout_failures()
        if self.kind == nlp.__name__:
            exc = nlp.__new__(nlp)
            exc.args, exc.status = (self.message,), self.status
            return exc
        return infeasible(self.message)


def _solve_layout_job(algorithm: Algorithm, n: int, scenario: Scenario,
                      seed: int) -> tuple[np.ndarray, float] | _LayoutFailed:
    """Solve a layout in a worker; the main process stores it (workers write no file)."""
    try:
        slots, solve_s = layout_slots(algorithm, scenario, n, seed)
    except _layout_failures() as exc:
        return _LayoutFailed.of(exc)
    return np.array(slots), solve_s


# ------------------------------------------------------------------------ worker processes
_PR_SET_PDEATHSIG = 1  # linux/prctl.h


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
def _sigint_blocked():
    """Hold back SIGINT (delivered at the end) — around forking workers, so none starts
    before its initializer ignores it, and around cleanup after an interrupt."""
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


@contextmanager
def _sigint_held():
    """Hold back SIGINT until the block ends, then raise it (a critical section of the main
    thread: a part written and counted, or neither).

    The mask of :func:`_sigint_blocked` is not enough in a process with other threads that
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
        with _sigint_blocked():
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
        with _sigint_blocked():
            pool.submit(_noop)  # forks the workers with SIGINT held back
        yield pool
    except BaseException:
        with _sigint_blocked():
            _terminate(pool)
        raise
    pool.shutdown(wait=True)


# ------------------------------------------------------------------------------ experiment
class Interrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`run_experiment`: every finished chunk is stored, none half."""

    def __init__(self, stored: int, total: int) -> None:
        super().__init__(stored, total)
        self.stored, self.total = stored, total

    def __str__(self) -> str:
        return (f"interrupted: {self.stored} of {self.total} chunks stored; rerun the same "
                "command to resume")


@dataclass
class _Plan:
    """The chunks of an experiment: loaded from the store, to compute (locked by this
    runner), held by another runner, and cells whose layout failed."""

    done: dict  # (algorithm, n, start) -> DataFrame
    waiting: dict  # (algorithm, n) -> [_Task]
    loaded: int
    locks: dict = field(default_factory=dict)  # (algorithm, n, start) -> store.ChunkLock
    held: list = field(default_factory=list)  # [_Task] locked by another runner
    failed: dict = field(default_factory=dict)  # (algorithm, n) -> reason
    computed: int = 0
    stored: int = 0

    def release(self, key) -> None:
        lock = self.locks.pop(key, None)
        if lock is not None:
            lock.release()

    def release_all(self) -> None:
        for key in list(self.locks):
            self.release(key)


def _load(task: _Task, key: str) -> pd.DataFrame | None:
    return store.load_part(task.path, task.algorithm, task.n, task.start, task.stop,
                           task.seed, key)


def _claim(plan: _Plan, task: _Task, key: str, *, wait: bool) -> None:
    """Lock the chunk for this runner, then load it if stored and sound or queue it for
    computing (keeping the lock); when another runner holds it and ``wait`` is False, set it
    aside (``plan.held``). With ``wait``, block until the holder is done."""
    cell = (task.algorithm, task.n)
    try:
        lock = store.lock_chunk(task.path, wait=wait)
    except OSError as exc:  # e.g. a read-only store: use it as it is
        log.warning("cannot lock %s (%s); going on without a lock", task.path, exc)
        lock = store.ChunkLock(task.path, None)
    if lock is None:
        plan.held.append(task)
        return
    df = _load(task, key)
    if df is not None:
        lock.release()
        plan.done[(*cell, task.start)] = df
        plan.loaded += 1
        plan.stored += 1
        return
    if lock.fd is not None:
        store.remove_leftovers(task.path)
    plan.locks[(*cell, task.start)] = lock
    plan.waiting.setdefault(cell, []).append(task)


def _plan_chunks(algorithms, sizes, ranges, seed, scenario, parts_dir) -> _Plan:
    plan = _Plan({}, {}, 0)
    try:
        for a in algorithms:
            key = store.digest(a, scenario, seed)
            for n in sizes:
                plan.waiting[(a, n)] = []
                for start, stop in ranges:
                    task = _Task(a, n, start, stop, seed, scenario, None, 0.0,
                                 store.part_path(parts_dir, a, n, start, stop, key)
                                 if parts_dir else None)
                    if task.path is None:
                        plan.waiting[(a, n)].append(task)
                    else:
                        _claim(plan, task, key, wait=False)
    except BaseException:
        plan.release_all()
        raise
    return plan


def _wait_for_held(plan: _Plan, scenario: Scenario, seed: int, parts_dir: Path) -> None:
    """Wait for the chunks another runner holds: load each once it is stored, or take it
    over (queue it) when that runner ended without storing it.

    This runner blocks only while it holds no lock: once it has taken a chunk over, the
    others are only tried (the caller computes what it took and comes back), so two waiting
    runners cannot wait for each other."""
    held = [t for t in plan.held if (t.algorithm, t.n) not in plan.failed]
    plan.held = []
    plan.waiting = {}
    if not held:
        return
    log.warning("waiting for %d chunk(s) held by another runner on %s", len(held),
                parts_dir.parent)
    for task in held:
        _claim(plan, task, store.digest(task.algorithm, scenario, seed),
               wait=not any(plan.waiting.values()))


def _layout_for(plan: _Plan, cell, scenario, seed, parts_dir, on_failure):
    """``(slots, solve_s)`` of a planned cell (solved in this process), or None if it
    failed and failures are recorded."""
    try:
        return layout_slots(cell[0], scenario, cell[1], seed, cache_dir=parts_dir)
    except _layout_failures() as exc:
        if on_failure == "raise":
            raise
        _fail(plan, cell, _LayoutFailed.of(exc).reason())
        return None


def _fail(plan: _Plan, cell, reason: str) -> None:
    log.warning("cell %s N=%d failed: %s", cell[0].value, cell[1], reason)
    plan.failed[cell] = reason
    for task in plan.waiting.get(cell, []):
        plan.release((*cell, task.start))
    plan.waiting[cell] = []


def _execute(plan: _Plan, workers: int, scenario: Scenario, seed: int,
             parts_dir: Path | None, progress: bool, on_failure: str,
             sched: Scheduler | None = None) -> None:
    """Compute every waiting chunk (layouts first), storing each as it finishes: in this
    process, in a process pool, or on the Dask cluster of ``sched``."""
    left = {cell: len(tasks) for cell, tasks in plan.waiting.items()}
    if sched is None:  # one tick per cell
        bar = tqdm(total=len(left), desc="cells", unit="cell", disable=not progress)
        bar.update(sum(1 for c in left.values() if c == 0))
    else:  # one tick per chunk, as its future completes
        bar = tqdm(total=sum(left.values()), desc="chunks", unit="chunk",
                   disable=not progress)

    def finish(task: _Task, df: pd.DataFrame) -> None:
        key = (task.algorithm, task.n, task.start)
        if task.path is not None:
            with _sigint_held():  # stored and counted, or neither (the count is exact)
                store.write_part(df, task.path, task.algorithm, task.n, task.start,
                                 task.stop, task.seed,
                                 store.digest(task.algorithm, scenario, seed))
                plan.stored += 1
        plan.release(key)
        plan.done[key] = df
        plan.computed += 1
        left[(task.algorithm, task.n)] -= 1
        if sched is not None or left[(task.algorithm, task.n)] == 0:
            bar.update(1)

    def failed(cell) -> None:  # after _fail: the cell's chunks will not run
        bar.update(1 if sched is None else left[cell])

    def with_layout(cell, slots, layout_s) -> list[_Task]:
        return [replace(t, slots=slots, layout_s=layout_s) for t in plan.waiting[cell]]

    ready, unsolved = [], []
    for cell, tasks in plan.waiting.items():
        if not tasks:
            continue
        if not cell[0].planned:
            ready += tasks
            continue
        cached = (store.load_layout(parts_dir, cell[0], cell[1],
                                    store.digest(cell[0], scenario, seed))
                  if parts_dir is not None else None)
        if cached is None and cell[0] is Algorithm.PLANNED_COMPACT and (
                workers > 1 or sched is not None):
            unsolved.append(cell)  # the NLP runs in the pool beside the simulations
            continue
        found = _layout_for(plan, cell, scenario, seed, parts_dir, on_failure)
        if found is not None:
            ready += with_layout(cell, *found)
        else:
            failed(cell)
    ready.sort(key=lambda t: -t.n * (t.stop - t.start))  # longest chunks first
    try:
        if sched is not None:
            if ready or unsolved:
                _run_dask(plan, ready, unsolved, sched, scenario, seed, parts_dir,
                          with_layout, finish, on_failure, failed)
        elif workers == 1 or len(ready) + len(unsolved) <= 1:
            for cell in unsolved:
                found = _layout_for(plan, cell, scenario, seed, parts_dir, on_failure)
                if found is not None:
                    ready += with_layout(cell, *found)
                else:
                    failed(cell)
            for task in ready:
                finish(task, _run_chunk(task))
        else:
            _run_pool(plan, ready, unsolved, workers, scenario, seed, parts_dir, with_layout,
                      finish, on_failure, failed)
    finally:
        bar.close()


def _layout_done(plan, cell, got, scenario, seed, parts_dir, with_layout, on_failure,
                 failed) -> list[_Task]:
    """A layout solved in a worker came back: keep and store it and return the cell's
    chunks, or record (or raise) its failure and return none."""
    if isinstance(got, _LayoutFailed):
        if on_failure == "raise":
            raise got.exception()
        _fail(plan, cell, got.reason())
        failed(cell)
        return []
    slots, solve_s = got
    slots.setflags(write=False)
    a, n = cell
    key = store.digest(a, scenario, seed)
    _LAYOUT_MEMO[(a.value, n, key)] = (slots, solve_s)
    if parts_dir is not None:
        store.save_layout(parts_dir, a, n, key, slots, solve_s)
    return with_layout(cell, slots, solve_s)


def _run_pool(plan, ready, unsolved, workers, scenario, seed, parts_dir, with_layout, finish,
              on_failure, failed) -> None:
    """Layout solves and chunks in one pool; a cell's chunks are queued once its layout is
    known. Results are handled (written) in the main process as they complete."""
    with worker_pool(min(workers, len(ready) + len(unsolved))) as pool:
        futures = {pool.submit(_solve_layout_job, a, n, scenario, seed): (a, n)
                   for a, n in unsolved}
        futures.update({pool.submit(_run_chunk, task): task for task in ready})
        while futures:
            finished, _ = wait(futures, return_when=FIRST_COMPLETED)
            for fut in finished:
                what = futures.pop(fut)
                if isinstance(what, _Task):
                    finish(what, fut.result())
                    continue
                for task in _layout_done(plan, what, fut.result(), scenario, seed, parts_dir,
                                         with_layout, on_failure, failed):
                    futures[pool.submit(_run_chunk, task)] = task


def _dask_key(*parts) -> str:
    import uuid

    return "-".join(["swarmbarrier", *map(str, parts), uuid.uuid4().hex[:12]])


def _run_dask(plan, ready, unsolved, sched: Scheduler, scenario, seed, parts_dir, with_layout,
              finish, on_failure, failed) -> None:
    """:func:`_run_pool` on a Dask cluster: layout solves and chunks are futures, collected
    with ``as_completed`` (a cell's chunks are added once its layout is back) and stored here
    as they complete. On any exception (Ctrl-C included) the futures left are cancelled."""
    from distributed import as_completed

    client = sched.client
    futures: dict = {}

    def submit(fn, *args, what, key, priority):
        fut = client.submit(fn, *args, key=key, pure=False, priority=priority)
        futures[fut] = what
        return fut

    def submit_chunk(task: _Task):
        # the worker needs no store path; longest chunks first, as in the pool
        return submit(_run_chunk, replace(task, path=None), what=task,
                      key=_dask_key("chunk", task.algorithm.value, task.n, task.start),
                      priority=task.n * (task.stop - task.start))

    try:
        for a, n in unsolved:  # the NLPs first: their chunks wait for them
            submit(_solve_layout_job, a, n, scenario, seed, what=(a, n),
                   key=_dask_key("layout", a.value, n), priority=1 << 40)
        for task in ready:
            submit_chunk(task)
        done = as_completed(list(futures), loop=client.loop)
        for fut in done:
            what = futures.pop(fut)
            got = fut.result()
            if isinstance(what, _Task):
                finish(what, got)
                continue
            for task in _layout_done(plan, what, got, scenario, seed, parts_dir, with_layout,
                                     on_failure, failed):
                done.add(submit_chunk(task))
    except BaseException:
        _cancel_all(client, futures)
        raise


def _cancel_all(client, futures: dict) -> None:
    """Cancel every Dask future still pending (Ctrl-C held back while it runs)."""
    with _sigint_blocked():
        if futures:
            client.cancel(list(futures), force=True)
        futures.clear()


def map_chunks(fn, tasks: Iterable, *, scheduler: Scheduler | str | None = None,
               workers: int | None = None, on_result=None, progress: bool = False,
               desc: str = "chunks") -> list:
    """``[fn(task) for task in tasks]``, the calls spread over worker processes or a Dask
    cluster — the building block of a sweep other than :func:`run_experiment` (e.g. a
    sensitivity study).

    Parameters
    ----------
    fn : callable — a module-level function (it is pickled by reference: the workers of a
        remote cluster must be able to import it); it should be deterministic in its task
        (seed the task, not the process), so that where it runs does not matter
    tasks : iterable of picklable objects
    scheduler : None, a :class:`~analysis.experiment.scheduler.Scheduler`, ``"local"`` or
        ``"tcp://HOST:PORT"`` — None: a process pool of this machine (in-process for one
        worker or one task); a string starts (and afterwards closes) that scheduler; pass a
        started ``Scheduler`` to reuse one cluster over several calls
    workers : int, optional — processes of the pool (no scheduler) or of a ``"local"``
        cluster started here; default the CPUs available
    on_result : callable ``(index, result)``, optional — called in this process as each task
        completes (in completion order), e.g. to store it; an exception it raises stops the
        map (running work is cancelled)
    progress : bool — a tqdm bar ticked per completed task
    desc : str — the bar's label

    Returns
    -------
    list — the results in the order of ``tasks``

    Raises
    ------
    KeyboardInterrupt
        on Ctrl-C, after cancelling what is left (``on_result`` has seen every result
        returned so far); whatever ``fn`` raised in a worker, re-raised here.
    """
    tasks = list(tasks)
    if isinstance(scheduler, str):
        with Scheduler(scheduler, workers) as sched:
            return map_chunks(fn, tasks, scheduler=sched, on_result=on_result,
                              progress=progress, desc=desc)
    if scheduler is not None and not isinstance(scheduler, Scheduler):
        raise ValueError(f"scheduler must be None, a Scheduler, 'local' or tcp://HOST:PORT, "
                         f"got {scheduler!r}")
    if scheduler is not None and not scheduler.is_dask:
        workers = workers or scheduler.workers
        scheduler = None
    workers = default_workers() if workers is None else checks.count("workers", workers)
    results: list = [None] * len(tasks)
    bar = tqdm(total=len(tasks), desc=desc, unit="chunk", disable=not progress)

    def done(i: int, value) -> None:
        results[i] = value
        if on_result is not None:
            on_result(i, value)
        bar.update(1)

    try:
        if scheduler is not None:
            _map_dask(fn, tasks, scheduler, done)
        elif workers == 1 or len(tasks) <= 1:
            for i, task in enumerate(tasks):
                done(i, fn(task))
        else:
            with worker_pool(min(workers, len(tasks))) as pool:
                futures = {pool.submit(fn, task): i for i, task in enumerate(tasks)}
                while futures:
                    finished, _ = wait(futures, return_when=FIRST_COMPLETED)
                    for fut in finished:
                        done(futures.pop(fut), fut.result())
    finally:
        bar.close()
    return results


def _map_dask(fn, tasks: list, sched: Scheduler, done) -> None:
    from distributed import as_completed

    client = sched.client
    name = getattr(fn, "__name__", "job")
    futures = {client.submit(fn, task, key=_dask_key(name, i), pure=False): i
               for i, task in enumerate(tasks)}
    try:
        for fut in as_completed(list(futures), loop=client.loop):
            i = futures.pop(fut)
            done(i, fut.result())
    except BaseException:
        _cancel_all(client, futures)
        raise


def _distinct(name: str, values: list) -> list:
    if not values:
        raise ValueError(f"{name} must hold at least one entry")
    if len(set(values)) != len(values):
        raise ValueError(f"{name} must not repeat")
    return values


def _empty_frame() -> pd.DataFrame:
    cols = store.expected_columns()
    return pd.DataFrame({c: pd.Series([], dtype="str" if k == "string" else k)
                         for c, k in cols.items()})


def run_experiment(algorithms: Iterable[Algorithm | str], sizes: Iterable[int], trials: int,
                   seed: int, out_dir: str | os.PathLike | None = None, progress: bool = True,
                   *, scenario: Scenario | None = None, chunk_trials: int = 50,
                   workers: int | None = None, on_failure: str = "raise",
                   scheduler: Scheduler | str | None = None) -> pd.DataFrame:
    """Run every ``(algorithm, n)`` cell for ``trials`` trials.

    Parameters
    ----------
    algorithms : iterable of Algorithm or names — e.g. ``["hybrid", "planned-hex"]``
    sizes : iterable of int — swarm sizes ``N``
    trials : int — trials per cell
    seed : int >= 0 — experiment seed
    out_dir : path, optional — resumable storage: parts under ``out_dir/parts/`` (validated
        on load, :mod:`analysis.experiment.store`), final ``results.parquet`` and
        ``results.csv``. Several runners may share one ``out_dir``: a chunk is computed by
        one of them and loaded by the others.
    progress : bool — tqdm bar over cells
    scenario : Scenario, default ``Scenario()``
    chunk_trials : int — trials simulated per batch (and per stored part)
    workers : int, default the CPUs available — worker processes; 1 runs in-process (with
        ``scheduler="local"``: the local cluster's workers)
    on_failure : ``"raise"`` or ``"record"`` — when a planned cell's layout cannot be
        solved (``LayoutInfeasible``, ``NlpFailure``): raise it, or leave the cell out of
        the rows and list it in ``attrs["failed"]`` as ``(algorithm, n, reason)``.
    scheduler : None, ``"local"``, ``"tcp://HOST:PORT"`` or a
        :class:`~analysis.experiment.scheduler.Scheduler` — None: worker processes of this
        machine (today's run); otherwise the chunks run on that Dask cluster (a string is
        started here and closed on return) while this process stores them. The rows are
        the same either way.

    Returns
    -------
    pandas.DataFrame
        One row per trial, ordered by algorithm (as given), ``n`` (as given), trial; columns
        :data:`KEY_COLUMNS` (``seed`` is the trial's stream id ``"seed:n:k"``), every
        :class:`~analysis.metrics.RunMetrics` field (``wall_s`` and ``cpu_s`` per trial of
        the simulation), ``layout_s`` (one-off layout solve of the cell, 0 online) and
        ``assign_s`` (assignment per trial, 0 online). ``attrs``: ``chunks_loaded``,
        ``chunks_computed`` (by this call), ``failed``.

    Raises
    ------
    Interrupted
        (a ``KeyboardInterrupt``) on Ctrl-C: the workers are stopped (on a cluster: the
        futures are cancelled), every chunk finished so far is stored and no part is
        half-written; its message counts them.
    SchedulerError
        (a ``ValueError``) when the Dask scheduler cannot be used (dask missing, the
        cluster unreachable or without workers).
    """
    algorithms = _distinct("algorithms", [parse_algorithm(a) for a in algorithms])
    sizes = _distinct("sizes", [checks.count("size", s) for s in sizes])
    trials = checks.count("trials", trials)
    seed = checks.seed("seed", seed)
    chunk_trials = checks.count("chunk_trials", chunk_trials)
    if on_failure not in ("raise", "record"):
        raise ValueError(f"on_failure must be 'raise' or 'record', got {on_failure!r}")
    if isinstance(scheduler, str):
        with Scheduler(scheduler, workers) as sched:
            return run_experiment(algorithms, sizes, trials, seed, out_dir, progress,
                                  scenario=scenario, chunk_trials=chunk_trials,
                                  on_failure=on_failure, scheduler=sched)
    if scheduler is not None and not isinstance(scheduler, Scheduler):
        raise ValueError(f"scheduler must be None, a Scheduler, 'local' or tcp://HOST:PORT, "
                         f"got {scheduler!r}")
    sched = scheduler if scheduler is not None and scheduler.is_dask else None
    if scheduler is not None and sched is None and workers is None:
        workers = scheduler.workers
    workers = default_workers() if workers is None else checks.count("workers", workers)
    scenario = scenario or Scenario()
    out = Path(out_dir) if out_dir is not None else None
    parts_dir = out / "parts" if out is not None else None

    ranges = [(k, min(k + chunk_trials, trials)) for k in range(0, trials, chunk_trials)]
    total = len(algorithms) * len(sizes) * len(ranges)
    plan = None
    try:
        plan = _plan_chunks(algorithms, sizes, ranges, seed, scenario, parts_dir)
        _execute(plan, workers, scenario, seed, parts_dir, progress, on_failure, sched)
        while plan.held:
            _wait_for_held(plan, scenario, seed, parts_dir)
            _execute(plan, workers, scenario, seed, parts_dir, progress, on_failure, sched)
    except KeyboardInterrupt:
        with _sigint_blocked():
            if plan is not None:
                plan.release_all()
        raise Interrupted(plan.stored if plan is not None else 0, total) from None
    finally:
        if plan is not None:
            with _sigint_blocked():
                plan.release_all()

    frames = [plan.done[(a, n, start)] for a in algorithms for n in sizes
              for start, _ in ranges if (a, n) not in plan.failed]
    result = pd.concat(frames, ignore_index=True) if frames else _empty_frame()
    result.attrs.update(chunks_loaded=plan.loaded, chunks_computed=plan.computed,
                        failed=[(a.value, n, why) for (a, n), why in plan.failed.items()])
    if out is not None:
        store.write_parquet(result, out / "results.parquet")
        from planner.io import atomic_write, write_json

        atomic_write(out / "results.csv", lambda p: result.to_csv(p, index=False),
                     suffix=".csv")
        write_json(out / "scenario.json", {"scenario": scenario.to_dict(), "seed": seed,
                                           "trials": trials})
    return result


def cell_means(df: pd.DataFrame, columns: Sequence[str] | None = None) -> pd.DataFrame:
    """Mean of every numeric column per ``(algorithm, n)`` (NaN-aware), in row order."""
    num = [c for c in (columns or df.columns) if c not in KEY_COLUMNS
           and pd.api.types.is_numeric_dtype(df[c])]
    return df.groupby(["algorithm", "n"], sort=False)[num].mean().reset_index()
