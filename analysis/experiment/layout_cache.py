"""Layouts of the planned algorithms, solved once: kept for the life of the process and,
with a cache folder, stored beside the parts (:func:`analysis.experiment.store.save_layout`)
so that a resumed experiment does not solve them again.

A layout solved in a worker process or on a Dask worker comes back as plain data
(:func:`solve_layout_job`): the slots, or a :class:`LayoutFailed`; the main process stores it
(:func:`remember_layout`), as workers write no file.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from analysis.experiment import store
from baselines.registry import Algorithm, parse_algorithm
from planner.model.scenario import Scenario

__all__ = ["layout_slots", "remember_layout", "layout_failures", "LayoutFailed",
           "solve_layout_job"]

_LAYOUT_MEMO: dict[tuple[str, int, str], tuple[np.ndarray, float]] = {}  # in-process cache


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


def remember_layout(algorithm: Algorithm, n: int, scenario: Scenario, seed: int,
                    slots: np.ndarray, solve_s: float,
                    cache_dir: Path | None = None) -> None:
    """Keep a layout solved elsewhere (a worker) as :func:`layout_slots` keeps its own: for
    the life of the process and, with ``cache_dir``, in the store. ``slots`` is made
    read-only."""
    slots.setflags(write=False)
    key = store.digest(algorithm, scenario, seed)
    _LAYOUT_MEMO[(algorithm.value, n, key)] = (slots, solve_s)
    if cache_dir is not None:
        store.save_layout(cache_dir, algorithm, n, key, slots, solve_s)


def layout_failures() -> tuple[type[BaseException], ...]:
    """The exceptions of a layout that cannot be solved (``LayoutInfeasible``,
    ``NlpFailure``)."""
    from planner.layouts.base import LayoutInfeasible
    from planner.layouts.nlp import NlpFailure

    return LayoutInfeasible, NlpFailure


@dataclass(frozen=True)
class LayoutFailed:
    """A layout solve that failed in a worker, sent back as plain data (the failure types
    need not survive pickling)."""

    kind: str
    message: str
    status: str | None

    @classmethod
    def of(cls, exc: BaseException) -> "LayoutFailed":
        return cls(type(exc).__name__, str(exc), getattr(exc, "status", None))

    def reason(self) -> str:
        return f"{self.kind}: {self.message}"

    def exception(self) -> BaseException:
        infeasible, nlp = layout_failures()
        if self.kind == nlp.__name__:
            exc = nlp.__new__(nlp)
            exc.args, exc.status = (self.message,), self.status
            return exc
        return infeasible(self.message)


def solve_layout_job(algorithm: Algorithm, n: int, scenario: Scenario,
                     seed: int) -> tuple[np.ndarray, float] | LayoutFailed:
    """Solve a layout in a worker; the main process stores it (workers write no file)."""
    try:
        slots, solve_s = layout_slots(algorithm, scenario, n, seed)
    except layout_failures() as exc:
        return LayoutFailed.of(exc)
    return np.array(slots), solve_s
