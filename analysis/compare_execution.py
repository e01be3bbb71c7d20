"""The execution tables of :mod:`analysis.compare` (docs/model.md §6, §8): deployments flown.

- :func:`execution_table` — the paper's online hybrid against planned flight of each layout:
  achieved coverage at ``t_arrive``, deployed count, time of the last hover against the
  makespan lower bound.
- :func:`coverage_time_table` — coverage over time of each executor against the
  coverage-over-time bound (:mod:`planner.bounds.coverage_time`) for the same starts and
  slots; drawn by ``python -m analysis.figures.coverage_time``.

Both are importable from :mod:`analysis.compare` as well.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from planner.bounds import geometry as bounds
from planner.model.geometry import voronoi_reference
from planner.model.scenario import Scenario

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["execution_table", "coverage_time_table", "EXECUTION_PLANS",
           "COVERAGE_TIME_ALGORITHMS"]

#: Executors of the coverage-over-time comparison: the two-phase hybrid with and without the
#: safety filter, planned flight of the hex and compact layouts, and the cheapest baseline.
COVERAGE_TIME_ALGORITHMS = ("hybrid", "hybrid-unfiltered", "planned-hex", "planned-compact",
                            "pure-apf")


#: The layouts :func:`execution_table` flies by default (beside the online hybrid).
EXECUTION_PLANS = ("hex", "compact", "capture")


def _nanmean(values) -> float:
    """Mean of the finite entries (NaN when there are none), without numpy's warning."""
    v = np.asarray(values, float)
    ok = np.isfinite(v)
    return float(v[ok].mean()) if ok.any() else np.nan


def execution_table(layouts: dict, sizes, *, trials: int = 10, seed: int = 0,
                    plans=EXECUTION_PLANS, scenario: Scenario | None = None,
                    progress: bool = False, scheduler=None) -> pd.DataFrame:
    """The online hybrid and planned flight of each layout in ``plans``, for each ``N``.

    One row per (n, plan): means over ``trials`` of achieved coverage at ``t_arrive``,
    deployed count, last-hover time and the makespan lower bound (planned rows; for the online
    hybrid the bound to the slots it ended up using, where every UAV got one), collisions;
    the time to the full barrier (mean over the ``full_barrier_trials`` trials where every UAV
    deployed, NaN if none), the deployed count and coverage at the threat's arrival.
    With ``scheduler`` every row is one job on that Dask cluster.
    """
    from analysis.execution import execute_plan

    sc = scenario or Scenario()
    r = sc.safety_radius
    rows = []
    jobs = [(n, None) for n in sizes] + [(n, p) for n in sizes for p in plans
                                         if (n, p) in layouts]
    if scheduler is not None:
        from analysis.experiment.runner import map_chunks

        done = map_chunks(_execute_one, [(sc, layouts[(n, p)] if p else None, n, trials, seed)
                                         for n, p in jobs],
                          scheduler=scheduler, progress=progress, desc="execution")
    elif progress:
        from tqdm import tqdm

        jobs = tqdm(jobs, desc="execution", unit="plan")
    for i, (n, p) in enumerate(jobs):
        ex = (done[i] if scheduler is not None else
              execute_plan(sc, layouts[(n, p)] if p else None, n, trials=trials, seed=seed))
        t = ex.last_hover_s
        b = ex.makespan_bound_s
        ok = np.isfinite(b) & np.isfinite(t)
        rows.append({
            "n": n, "plan": "online hybrid" if p is None else f"planned {p}",
            "trials": trials,
            "coverage_pct": float(np.mean(ex.coverage_pct)),
            "coverage_bound_pct": 100 * bounds.union_area_max(n, r) / voronoi_reference(n, r),
            "deployed": float(np.mean(ex.deployed)),
            "last_hover_s": float(np.nanmean(t)) if np.isfinite(t).any() else np.nan,
            "makespan_bound_s": float(np.mean(b[ok])) if ok.any() else np.nan,
            "time_over_bound": float(np.mean(t[ok] / b[ok])) if ok.any() else np.nan,
            "collisions": float(np.mean(ex.collisions)),
            "time_to_full_barrier_s": _nanmean(ex.time_to_full_barrier_s),
            "full_barrier_trials": int(np.isfinite(ex.time_to_full_barrier_s).sum()),
            "deployed_at_arrival": float(np.mean(ex.deployed_at_arrival)),
            "coverage_at_arrival_pct": float(np.mean(ex.coverage_at_arrival_pct)),
        })
    import pandas as pd

    df = pd.DataFrame(rows)
    gap = df["coverage_bound_pct"] - df["coverage_pct"]
    df["coverage_gap_pct"] = gap.where(gap.abs() > 1e-9, 0.0)  # no "-0.00" from rounding
    return df.sort_values(["n", "plan"]).reset_index(drop=True)


def _execute_one(job):
    """One execution row's flights (a job of :func:`execution_table` on a scheduler)."""
    from analysis.execution import execute_plan

    sc, layout, n, trials, seed = job
    return execute_plan(sc, layout, n, trials=trials, seed=seed)


def coverage_time_table(n: int, *, trials: int = 20, seed: int = 0,
                        algorithms=COVERAGE_TIME_ALGORITHMS, scenario: Scenario | None = None,
                        times_s=None) -> pd.DataFrame:
    """Coverage over time of each executor and the coverage-over-time bound for its trials.

    Every algorithm flies the same ``trials`` trials (same starts, seed ``seed``). Achieved:
    UAVs hovering on the plane by ``t`` (from their hover steps) and the union area of their
    disks (:func:`analysis.metrics.deployed_curve`). Bound: the largest number of UAVs that
    can be at rest on distinct slots by ``t`` from the trial's starts
    (:func:`planner.bounds.coverage_time.coverage_time_bound`), over the layout's slots for a
    planned algorithm and over the slots the run ended up using for a two-phase one (which
    only learns its slots in flight).

    Returns
    -------
    DataFrame, one row per (algorithm, trial, time): ``algorithm``, ``trial``, ``t_s``,
    ``deployed``, ``coverage_pct``, ``bound_count``, ``bound_coverage_pct`` (coverage in % of
    the Voronoi reference ``N 2 sqrt(3) R_s^2``); ``attrs["t_arrive"]`` holds the threat's
    arrival time.
    """
    import pandas as pd

    from analysis.experiment.runner import simulate_chunk
    from analysis.metrics import deployed_curve
    from baselines.registry import parse_algorithm
    from planner.bounds.coverage_time import coverage_time_bound
    from planner.model import checks

    n = checks.count("n", n)
    trials = checks.count("trials", trials)
    seed = checks.seed("seed", seed)
    algorithms = [parse_algorithm(a) for a in algorithms]
    if not algorithms:
        raise ValueError("algorithms must name at least one algorithm")
    sc = scenario or Scenario()
    if times_s is None:
        times_s = np.arange(sc.arrive_steps + 1) * sc.dt
    t = np.asarray(times_s, dtype=float)
    ref = voronoi_reference(n, sc.safety_radius)
    frames = []
    for alg in algorithms:
        res = simulate_chunk(alg, sc, n, seed, 0, trials).result
        curve = deployed_curve(res, t)
        for k in range(trials):
            if alg.planned:
                slots = res.slot[k]  # the layout's slots (each UAV's own)
            else:
                slots = res.slot[k][np.all(np.isfinite(res.slot[k]), axis=1)]
            if len(slots):
                b = coverage_time_bound(sc, res.start[k], slots)
                count = b.count_at(t)
                area = b.area_at(t)
            else:
                count, area = np.zeros(len(t), int), np.zeros(len(t))
            frames.append(pd.DataFrame({
                "algorithm": alg.value, "trial": k, "t_s": t,
                "deployed": curve.deployed[k], "coverage_pct": curve.coverage_pct[k],
                "bound_count": count, "bound_coverage_pct": 100 * area / ref}))
    df = pd.concat(frames, ignore_index=True)
    df.attrs["t_arrive"] = sc.t_arrive
    df.attrs["n"] = n
    return df


