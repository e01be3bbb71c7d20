"""Execution of plans against the paper's online heuristic, with the rest-to-rest makespan
bound (docs/model.md §8): what ``planner.solve --simulate`` and :mod:`analysis.compare`
report. A plan is flown by :func:`planner.plans.fly_plan` (tracking its CAPT reference)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from analysis.metrics import run_metrics, trial_stats
from planner.bounds.makespan import rest_makespan_for
from planner.executor.engine import run
from planner.model.rng import trial_rngs
from planner.layouts.base import Layout
from planner.plans import fly_plan
from planner.model.scenario import Scenario

__all__ = ["PlanExecution", "execute_plan"]


@dataclass(frozen=True)
class PlanExecution:
    """Per-trial outcome of flying a layout (or the online heuristic), ``(trials,)`` arrays."""

    label: str
    coverage_pct: np.ndarray
    deployed: np.ndarray
    last_hover_s: np.ndarray
    makespan_bound_s: np.ndarray
    collisions: np.ndarray
    violations: np.ndarray
    filter_brakes: np.ndarray  # UAV-steps the safety filter made brake, per trial
    time_to_full_barrier_s: np.ndarray  # NaN where the barrier was never complete
    deployed_at_arrival: np.ndarray
    coverage_at_arrival_pct: np.ndarray

    def to_dict(self) -> dict:
        """Per metric ``{"mean", "std", "defined", "values"}``, JSON-ready."""
        return {name: trial_stats(getattr(self, name))
                for name in ("coverage_pct", "deployed", "last_hover_s", "makespan_bound_s",
                             "collisions", "violations", "filter_brakes",
                             "time_to_full_barrier_s", "deployed_at_arrival",
                             "coverage_at_arrival_pct")}


def execute_plan(scenario: Scenario, layout: Layout | None, n: int, *, trials: int,
                 seed: int) -> PlanExecution:
    """Fly ``layout`` (planned mode) or, for ``None``, the paper's online hybrid, over
    ``trials`` trials whose start positions depend on ``seed`` only (the same for every
    layout). The makespan bound of a trial is the bottleneck assignment of per-UAV minimum
    rest-to-rest times from its starts to the layout's slots: no executor has them all
    hovering at rest on the slots sooner. For the heuristic it is taken to the slots it
    ended up using, which is valid only for those slots and is reported for reference."""
    if layout is None:
        res = run(scenario, n, trial_rngs(seed, n, trials))
        label = "online hybrid"
    else:
        res, _ = fly_plan(scenario, layout.slots_world, trial_rngs(seed, n, trials))
        label = f"planned {layout.method.value}"
    starts = res.start
    m = run_metrics(res)
    bound = np.full(trials, np.nan)
    for k in range(trials):
        used = res.slot[k]
        ok = np.all(np.isfinite(used), axis=1)
        if layout is not None:
            bound[k] = rest_makespan_for(scenario, starts[k], layout.slots_world).time_s
        elif ok.sum() == n:
            bound[k] = rest_makespan_for(scenario, starts[k], used).time_s
    return PlanExecution(label, m.coverage_pct, m.deployed, m.last_hover_s, bound,
                         m.collisions, m.violations, res.filter_brakes.astype(float),
                         m.time_to_full_barrier_s, m.deployed_at_arrival,
                         m.coverage_at_arrival_pct)
