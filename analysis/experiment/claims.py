"""Which chunks this runner computes, when several runners share one ``out_dir``.

A runner locks every chunk it computes (:func:`analysis.experiment.store.lock_chunk`,
released by the kernel if the runner dies); a chunk already stored and sound is loaded
instead; chunks another runner holds are set aside, waited for and loaded once stored, or
taken over if that runner ended without storing them. Each chunk is computed once; every
runner returns the same rows.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from analysis.experiment import store
from analysis.experiment.chunks import ChunkTask
from planner.model.scenario import Scenario

__all__ = ["Plan", "plan_chunks", "wait_for_held", "fail_cell"]

log = logging.getLogger(__name__)


@dataclass
class Plan:
    """The chunks of an experiment: loaded from the store, to compute (locked by this
    runner), held by another runner, and cells whose layout failed."""

    done: dict  # (algorithm, n, start) -> DataFrame
    waiting: dict  # (algorithm, n) -> [ChunkTask]
    loaded: int
    locks: dict = field(default_factory=dict)  # (algorithm, n, start) -> store.ChunkLock
    held: list = field(default_factory=list)  # [ChunkTask] locked by another runner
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


def _load(task: ChunkTask, key: str) -> pd.DataFrame | None:
    return store.load_part(task.path, task.algorithm, task.n, task.start, task.stop,
                           task.seed, key)


def _claim(plan: Plan, task: ChunkTask, key: str, *, wait: bool) -> None:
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


def plan_chunks(algorithms, sizes, ranges, seed: int, scenario: Scenario,
                parts_dir: Path | None) -> Plan:
    """Every chunk of the experiment, claimed: loaded, queued (and locked) or held."""
    plan = Plan({}, {}, 0)
    try:
        for a in algorithms:
            key = store.digest(a, scenario, seed)
            for n in sizes:
                plan.waiting[(a, n)] = []
                for start, stop in ranges:
                    task = ChunkTask(a, n, start, stop, seed, scenario, None, 0.0,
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


def wait_for_held(plan: Plan, scenario: Scenario, seed: int, parts_dir: Path) -> None:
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


def fail_cell(plan: Plan, cell, reason: str) -> None:
    """Record a cell whose layout failed and release its chunks (they will not run)."""
    log.warning("cell %s N=%d failed: %s", cell[0].value, cell[1], reason)
    plan.failed[cell] = reason
    for task in plan.waiting.get(cell, []):
        plan.release((*cell, task.start))
    plan.waiting[cell] = []
