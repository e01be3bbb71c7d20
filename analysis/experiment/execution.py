"""Computing the waiting chunks of a :class:`~analysis.experiment.claims.Plan`: in this
process, in a pool of worker processes (:func:`analysis.experiment.processes.worker_pool`)
or on a Dask cluster (:func:`analysis.experiment.dask_jobs.run_dask`).

Layouts come first: a planned cell's chunks are queued once its layout is known (cached,
solved here, or, for the compact NLP layouts that are not cached, solved in the pool or on
the cluster beside the simulations). Every chunk is stored by this process as it finishes,
written and counted in one step that Ctrl-C does not cut
(:func:`analysis.experiment.processes.sigint_held`).
"""

from __future__ import annotations

from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable

import pandas as pd
from tqdm.auto import tqdm

from analysis.experiment import store
from analysis.experiment.chunks import ChunkTask, run_chunk
from analysis.experiment.claims import Plan, fail_cell
from analysis.experiment.dask_jobs import run_dask
from analysis.experiment.layout_cache import (LayoutFailed, layout_failures, layout_slots,
                                              remember_layout, solve_layout_job)
from analysis.experiment.processes import sigint_held, worker_pool
from baselines.registry import Algorithm
from planner.model.scenario import Scenario

__all__ = ["Settings", "execute"]


@dataclass(frozen=True)
class Settings:
    """How an experiment computes its chunks.

    ``sched`` is a started Dask :class:`~analysis.experiment.scheduler.Scheduler` or None
    (worker processes of this machine); ``run_chunk`` is the chunk function the workers
    call (:func:`analysis.experiment.chunks.run_chunk`)."""

    scenario: Scenario
    seed: int
    parts_dir: Path | None
    workers: int
    on_failure: str = "raise"
    progress: bool = False
    sched: Any = None
    run_chunk: Callable[[ChunkTask], pd.DataFrame] = run_chunk


class Round:
    """One pass over the waiting chunks of a plan: stores and counts each chunk as it
    finishes, ticks the bar (per cell, or per chunk on a cluster), records failed cells."""

    def __init__(self, plan: Plan, cfg: Settings) -> None:
        self.plan, self.cfg = plan, cfg
        self.left = {cell: len(tasks) for cell, tasks in plan.waiting.items()}
        if cfg.sched is None:  # one tick per cell
            self.bar = tqdm(total=len(self.left), desc="cells", unit="cell",
                            disable=not cfg.progress)
            self.bar.update(sum(1 for c in self.left.values() if c == 0))
        else:  # one tick per chunk, as its future completes
            self.bar = tqdm(total=sum(self.left.values()), desc="chunks", unit="chunk",
                            disable=not cfg.progress)

    def finish(self, task: ChunkTask, df: pd.DataFrame) -> None:
        """A chunk's rows came back: store them (written and counted, or neither)."""
        plan, cfg, cell = self.plan, self.cfg, (task.algorithm, task.n)
        key = (*cell, task.start)
        if task.path is not None:
            with sigint_held():  # stored and counted, or neither (the count is exact)
                store.write_part(df, task.path, task.algorithm, task.n, task.start,
                                 task.stop, task.seed,
                                 store.digest(task.algorithm, cfg.scenario, cfg.seed))
                plan.stored += 1
        plan.release(key)
        plan.done[key] = df
        plan.computed += 1
        self.left[cell] -= 1
        if cfg.sched is not None or self.left[cell] == 0:
            self.bar.update(1)

    def fail(self, cell, reason: str) -> None:
        """Leave out a cell whose layout failed (its chunks will not run)."""
        fail_cell(self.plan, cell, reason)
        self.bar.update(1 if self.cfg.sched is None else self.left[cell])

    def with_layout(self, cell, slots, layout_s: float) -> list[ChunkTask]:
        return [replace(t, slots=slots, layout_s=layout_s) for t in self.plan.waiting[cell]]

    def solve_here(self, cell) -> list[ChunkTask]:
        """Solve a planned cell's layout in this process (or load it from the cache); its
        chunks, or none if it failed and failures are recorded."""
        cfg = self.cfg
        try:
            found = layout_slots(cell[0], cfg.scenario, cell[1], cfg.seed,
                                 cache_dir=cfg.parts_dir)
        except layout_failures() as exc:
            if cfg.on_failure == "raise":
                raise
            self.fail(cell, LayoutFailed.of(exc).reason())
            return []
        return self.with_layout(cell, *found)

    def layout_done(self, cell, got) -> list[ChunkTask]:
        """A layout solved in a worker came back: keep and store it and return the cell's
        chunks, or record (or raise) its failure and return none."""
        cfg = self.cfg
        if isinstance(got, LayoutFailed):
            if cfg.on_failure == "raise":
                raise got.exception()
            self.fail(cell, got.reason())
            return []
        slots, solve_s = got
        remember_layout(cell[0], cell[1], cfg.scenario, cfg.seed, slots, solve_s,
                        cfg.parts_dir)
        return self.with_layout(cell, slots, solve_s)

    def close(self) -> None:
        self.bar.close()


def execute(plan: Plan, cfg: Settings) -> None:
    """Compute every waiting chunk of ``plan`` (layouts first), storing each as it
    finishes: in this process, in a process pool, or on the Dask cluster of ``cfg``."""
    batch = Round(plan, cfg)
    try:
        ready, unsolved = _sort_cells(batch)
        if cfg.sched is not None:
            if ready or unsolved:
                run_dask(batch, ready, unsolved, cfg.sched.client)
        elif cfg.workers == 1 or len(ready) + len(unsolved) <= 1:
            for cell in unsolved:
                ready += batch.solve_here(cell)
            for task in ready:
                batch.finish(task, cfg.run_chunk(task))
        else:
            _run_pool(batch, ready, unsolved)
    finally:
        batch.close()


def _sort_cells(batch: Round) -> tuple[list[ChunkTask], list]:
    """The chunks ready to run (longest first) and the planned cells whose compact NLP
    layout is to be solved by the workers; other layouts are loaded or solved here."""
    plan, cfg = batch.plan, batch.cfg
    ready, unsolved = [], []
    for cell, tasks in plan.waiting.items():
        if not tasks:
            continue
        if not cell[0].planned:
            ready += tasks
            continue
        cached = (store.load_layout(cfg.parts_dir, cell[0], cell[1],
                                    store.digest(cell[0], cfg.scenario, cfg.seed))
                  if cfg.parts_dir is not None else None)
        if cached is None and cell[0] is Algorithm.PLANNED_COMPACT and (
                cfg.workers > 1 or cfg.sched is not None):
            unsolved.append(cell)  # the NLP runs in the pool beside the simulations
            continue
        ready += batch.solve_here(cell)
    ready.sort(key=lambda t: -t.n * (t.stop - t.start))  # longest chunks first
    return ready, unsolved


def _run_pool(batch: Round, ready: list[ChunkTask], unsolved: list) -> None:
    """Layout solves and chunks in one pool; a cell's chunks are queued once its layout is
    known. Results are handled (written) in the main process as they complete."""
    cfg = batch.cfg
    with worker_pool(min(cfg.workers, len(ready) + len(unsolved))) as pool:
        futures = {pool.submit(solve_layout_job, a, n, cfg.scenario, cfg.seed): (a, n)
                   for a, n in unsolved}
        futures.update({pool.submit(cfg.run_chunk, task): task for task in ready})
        while futures:
            finished, _ = wait(futures, return_when=FIRST_COMPLETED)
            for fut in finished:
                what = futures.pop(fut)
                if isinstance(what, ChunkTask):
                    batch.finish(what, fut.result())
                    continue
                for task in batch.layout_done(what, fut.result()):
                    futures[pool.submit(cfg.run_chunk, task)] = task
