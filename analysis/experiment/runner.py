"""Monte-Carlo experiment of paper §3.1.1–3.1.2 (docs/model.md §7): every algorithm, every
swarm size, many independent trials, one tidy row per trial.

Algorithms come from the one registry, :class:`baselines.registry.Algorithm`: the paper's four
motion laws in its two-phase deployment, plus two *planned* executions in which every UAV is
given a slot of a layout up front (``hex`` lattice or ``compact`` NLP packing), assigned by
minimum sum of squared distances and flown by tracking the straight-line CAPT reference of
that assignment (:class:`planner.executor.tracking.TrackingLaw` behind the safety filter, via
:func:`planner.plans.fly_plan`). Planned chunks are deterministic for a seed too: the law draws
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
  same rows (:mod:`analysis.experiment.claims`).
- *Workers end with their parent* (:func:`analysis.experiment.processes.worker_pool`:
  ``PR_SET_PDEATHSIG`` on Linux, a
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

This module is the top of the runner; the parts live beside it and their public names are
re-exported here: :mod:`~analysis.experiment.chunks` (simulating and tabulating a chunk),
:mod:`~analysis.experiment.layout_cache` (layouts solved once),
:mod:`~analysis.experiment.claims` (locking and claiming chunks),
:mod:`~analysis.experiment.execution` (computing the claimed chunks),
:mod:`~analysis.experiment.processes` (worker processes and Ctrl-C) and
:mod:`~analysis.experiment.dask_jobs` (jobs on a Dask cluster).
"""

from __future__ import annotations

import os
from concurrent.futures import FIRST_COMPLETED, wait
from pathlib import Path
from typing import Iterable, Sequence

import pandas as pd
from tqdm.auto import tqdm

from analysis.experiment import store
from analysis.experiment.chunks import (KEY_COLUMNS, TIMING_COLUMNS, ChunkRun, ChunkTask,
                                        run_chunk, simulate_chunk)
from analysis.experiment.claims import Plan, plan_chunks, wait_for_held
from analysis.experiment.dask_jobs import map_dask
from analysis.experiment.execution import Settings, execute
from analysis.experiment.layout_cache import layout_slots
from analysis.experiment.processes import default_workers, sigint_blocked, worker_pool
from analysis.experiment.scheduler import Scheduler
from baselines.registry import Algorithm, parse_algorithm
from planner.model import checks
from planner.model.scenario import Scenario

__all__ = ["TIMING_COLUMNS", "KEY_COLUMNS", "ChunkRun", "ChunkTask", "Interrupted",
           "layout_slots", "simulate_chunk", "run_experiment", "cell_means",
           "default_workers", "worker_pool", "Scheduler", "map_chunks"]

#: The chunk function the workers run, looked up here on every run (tests replace it).
_run_chunk = run_chunk


class Interrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`run_experiment`: every finished chunk is stored, none half."""

    def __init__(self, stored: int, total: int) -> None:
        super().__init__(stored, total)
        self.stored, self.total = stored, total

    def __str__(self) -> str:
        return (f"interrupted: {self.stored} of {self.total} chunks stored; rerun the same "
                "command to resume")


def _placement(scheduler, workers: int | None) -> tuple[Scheduler | None, int]:
    """The Dask scheduler to use (None: worker processes of this machine) and the number
    of worker processes, from a started or process :class:`Scheduler` (or None)."""
    if scheduler is not None and not isinstance(scheduler, Scheduler):
        raise ValueError(f"scheduler must be None, a Scheduler, 'local' or tcp://HOST:PORT, "
                         f"got {scheduler!r}")
    sched = scheduler if scheduler is not None and scheduler.is_dask else None
    if scheduler is not None and sched is None and workers is None:
        workers = scheduler.workers
    return sched, default_workers() if workers is None else checks.count("workers", workers)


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
    sched, workers = _placement(scheduler, workers)
    results: list = [None] * len(tasks)
    bar = tqdm(total=len(tasks), desc=desc, unit="chunk", disable=not progress)

    def done(i: int, value) -> None:
        results[i] = value
        if on_result is not None:
            on_result(i, value)
        bar.update(1)

    try:
        if sched is not None:
            map_dask(fn, tasks, sched.client, done)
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
    if scenario is not None and not isinstance(scenario, Scenario):
        raise ValueError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    if isinstance(scheduler, str):
        with Scheduler(scheduler, workers) as sched:
            return run_experiment(algorithms, sizes, trials, seed, out_dir, progress,
                                  scenario=scenario, chunk_trials=chunk_trials,
                                  on_failure=on_failure, scheduler=sched)
    sched, workers = _placement(scheduler, workers)
    out = Path(out_dir) if out_dir is not None else None
    cfg = Settings(scenario or Scenario(), seed, out / "parts" if out is not None else None,
                   workers, on_failure, progress, sched, _run_chunk)
    ranges = [(k, min(k + chunk_trials, trials)) for k in range(0, trials, chunk_trials)]
    plan = _run_plan(algorithms, sizes, ranges, cfg)
    frames = [plan.done[(a, n, start)] for a in algorithms for n in sizes
              for start, _ in ranges if (a, n) not in plan.failed]
    result = pd.concat(frames, ignore_index=True) if frames else _empty_frame()
    result.attrs.update(chunks_loaded=plan.loaded, chunks_computed=plan.computed,
                        failed=[(a.value, n, why) for (a, n), why in plan.failed.items()])
    if out is not None:
        _write_results(result, out, cfg.scenario, seed, trials)
    return result


def _run_plan(algorithms: list, sizes: list, ranges: list, cfg: Settings) -> Plan:
    """Claim every chunk and compute those this runner holds, then wait for (or take over)
    those another runner holds. Ctrl-C releases every lock and raises :class:`Interrupted`."""
    total = len(algorithms) * len(sizes) * len(ranges)
    plan = None
    try:
        plan = plan_chunks(algorithms, sizes, ranges, cfg.seed, cfg.scenario, cfg.parts_dir)
        execute(plan, cfg)
        while plan.held:
            wait_for_held(plan, cfg.scenario, cfg.seed, cfg.parts_dir)
            execute(plan, cfg)
    except KeyboardInterrupt:
        with sigint_blocked():
            if plan is not None:
                plan.release_all()
        raise Interrupted(plan.stored if plan is not None else 0, total) from None
    finally:
        if plan is not None:
            with sigint_blocked():
                plan.release_all()
    return plan


def _write_results(result: pd.DataFrame, out: Path, scenario: Scenario, seed: int,
                   trials: int) -> None:
    from planner.io import atomic_write, write_json

    store.write_parquet(result, out / "results.parquet")
    atomic_write(out / "results.csv", lambda p: result.to_csv(p, index=False),
                 suffix=".csv")
    write_json(out / "scenario.json", {"scenario": scenario.to_dict(), "seed": seed,
                                       "trials": trials})


def cell_means(df: pd.DataFrame, columns: Sequence[str] | None = None) -> pd.DataFrame:
    """Mean of every numeric column per ``(algorithm, n)`` (NaN-aware), in row order."""
    num = [c for c in (columns or df.columns) if c not in KEY_COLUMNS
           and pd.api.types.is_numeric_dtype(df[c])]
    return df.groupby(["algorithm", "n"], sort=False)[num].mean().reset_index()
