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
"""

from __future__ import annotations

import logging
import os
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from analysis.experiment import store
from analysis.metrics import run_metrics
from baselines.registry import Algorithm, make_law, parse_algorithm
from planner.executor.engine import RunResult, run
from planner.model import checks
from planner.model.rng import trial_rngs
from planner.model.scenario import Scenario
from planner.plan import fly_plan

__all__ = ["TIMING_COLUMNS", "KEY_COLUMNS", "ChunkRun", "layout_slots", "simulate_chunk",
           "run_experiment", "cell_means", "default_workers"]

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
    result, assign_s = fly_plan(scenario, slots, rngs, law=law, record=record,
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


def _solve_layout_job(algorithm: Algorithm, n: int, scenario: Scenario, seed: int,
                      cache_dir: Path | None) -> tuple[np.ndarray, float]:
    slots, solve_s = layout_slots(algorithm, scenario, n, seed, cache_dir=cache_dir)
    return np.array(slots), solve_s


# ------------------------------------------------------------------------------ experiment
@dataclass
class _Plan:
    """The chunks of an experiment: those loaded from the store and those to compute."""

    done: dict  # (algorithm, n, start) -> DataFrame
    waiting: dict  # (algorithm, n) -> [_Task]
    loaded: int


def _plan_chunks(algorithms, sizes, ranges, seed, scenario, parts_dir) -> _Plan:
    done, waiting = {}, {}
    for a in algorithms:
        key = store.digest(a, scenario, seed)
        for n in sizes:
            waiting[(a, n)] = []
            for start, stop in ranges:
                path = store.part_path(parts_dir, a, n, start, stop, key) if parts_dir else None
                df = (store.load_part(path, a, n, start, stop)
                      if path is not None and path.exists() else None)
                if df is not None:
                    done[(a, n, start)] = df
                else:
                    waiting[(a, n)].append(_Task(a, n, start, stop, seed, scenario, None, 0.0,
                                                 path))
    return _Plan(done, waiting, len(done))


def _execute(plan: _Plan, workers: int, scenario: Scenario, seed: int,
             parts_dir: Path | None, progress: bool) -> None:
    """Compute every waiting chunk (layouts first), storing each as it finishes."""
    left = {cell: len(tasks) for cell, tasks in plan.waiting.items()}
    bar = tqdm(total=len(left), desc="cells", unit="cell", disable=not progress)
    bar.update(sum(1 for c in left.values() if c == 0))

    def finish(task: _Task, df: pd.DataFrame) -> None:
        if task.path is not None:
            store.write_parquet(df, task.path)
        plan.done[(task.algorithm, task.n, task.start)] = df
        left[(task.algorithm, task.n)] -= 1
        if left[(task.algorithm, task.n)] == 0:
            bar.update(1)

    def with_layout(cell, slots, layout_s) -> list[_Task]:
        return [replace(t, slots=slots, layout_s=layout_s) for t in plan.waiting[cell]]

    ready, unsolved = [], []
    for cell, tasks in plan.waiting.items():
        if not tasks:
            continue
        if not cell[0].planned:
            ready += tasks
        elif cell[0] is Algorithm.PLANNED_COMPACT and workers > 1:
            unsolved.append(cell)  # the NLP runs in the pool beside the simulations
        else:
            ready += with_layout(cell, *layout_slots(cell[0], scenario, cell[1], seed,
                                                     cache_dir=parts_dir))
    ready.sort(key=lambda t: -t.n * (t.stop - t.start))  # longest chunks first
    try:
        if workers == 1 or len(ready) + len(unsolved) <= 1:
            for cell in unsolved:
                ready += with_layout(cell, *layout_slots(cell[0], scenario, cell[1], seed,
                                                         cache_dir=parts_dir))
            for task in ready:
                finish(task, _run_chunk(task))
        else:
            _run_pool(ready, unsolved, workers, scenario, seed, parts_dir, with_layout, finish)
    finally:
        bar.close()


def _run_pool(ready, unsolved, workers, scenario, seed, parts_dir, with_layout,
              finish) -> None:
    """Layout solves and chunks in one pool; a cell's chunks are queued once its layout is
    known. Results are handled (written) in the main process as they complete."""
    with ProcessPoolExecutor(max_workers=min(workers, len(ready) + len(unsolved))) as pool:
        futures = {pool.submit(_solve_layout_job, a, n, scenario, seed, parts_dir): (a, n)
                   for a, n in unsolved}
        futures.update({pool.submit(_run_chunk, task): task for task in ready})
        try:
            while futures:
                finished, _ = wait(futures, return_when=FIRST_COMPLETED)
                for fut in finished:
                    what = futures.pop(fut)
                    if isinstance(what, _Task):
                        finish(what, fut.result())
                        continue
                    slots, solve_s = fut.result()
                    slots.setflags(write=False)
                    a, n = what
                    _LAYOUT_MEMO[(a.value, n, store.digest(a, scenario, seed))] = (slots,
                                                                                  solve_s)
                    for task in with_layout(what, slots, solve_s):
                        futures[pool.submit(_run_chunk, task)] = task
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise


def _distinct(name: str, values: list) -> list:
    if not values:
        raise ValueError(f"{name} must hold at least one entry")
    if len(set(values)) != len(values):
        raise ValueError(f"{name} must not repeat")
    return values


def run_experiment(algorithms: Iterable[Algorithm | str], sizes: Iterable[int], trials: int,
                   seed: int, out_dir: str | os.PathLike | None = None, progress: bool = True,
                   *, scenario: Scenario | None = None, chunk_trials: int = 50,
                   workers: int | None = None) -> pd.DataFrame:
    """Run every ``(algorithm, n)`` cell for ``trials`` trials.

    Parameters
    ----------
    algorithms : iterable of Algorithm or names — e.g. ``["hybrid", "planned-hex"]``
    sizes : iterable of int — swarm sizes ``N``
    trials : int — trials per cell
    seed : int >= 0 — experiment seed
    out_dir : path, optional — resumable storage: parts under ``out_dir/parts/``, final
        ``results.parquet`` and ``results.csv``
    progress : bool — tqdm bar over cells
    scenario : Scenario, default ``Scenario()``
    chunk_trials : int — trials simulated per batch (and per stored part)
    workers : int, default the CPUs available — worker processes; 1 runs in-process

    Returns
    -------
    pandas.DataFrame
        One row per trial, ordered by algorithm (as given), ``n`` (as given), trial; columns
        :data:`KEY_COLUMNS` (``seed`` is the trial's stream id ``"seed:n:k"``), every
        :class:`~analysis.metrics.RunMetrics` field (``wall_s`` and ``cpu_s`` per trial of
        the simulation), ``layout_s`` (one-off layout solve of the cell, 0 online) and
        ``assign_s`` (assignment per trial, 0 online).
    """
    algorithms = _distinct("algorithms", [parse_algorithm(a) for a in algorithms])
    sizes = _distinct("sizes", [checks.count("size", s) for s in sizes])
    trials = checks.count("trials", trials)
    seed = checks.seed("seed", seed)
    chunk_trials = checks.count("chunk_trials", chunk_trials)
    workers = default_workers() if workers is None else checks.count("workers", workers)
    scenario = scenario or Scenario()
    out = Path(out_dir) if out_dir is not None else None
    parts_dir = out / "parts" if out is not None else None

    ranges = [(k, min(k + chunk_trials, trials)) for k in range(0, trials, chunk_trials)]
    plan = _plan_chunks(algorithms, sizes, ranges, seed, scenario, parts_dir)
    _execute(plan, workers, scenario, seed, parts_dir, progress)

    frames = [plan.done[(a, n, start)] for a in algorithms for n in sizes for start, _ in ranges]
    result = pd.concat(frames, ignore_index=True)
    result.attrs.update(chunks_loaded=plan.loaded, chunks_computed=len(plan.done) - plan.loaded)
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
