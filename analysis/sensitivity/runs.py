"""Evaluating the design: the flights of a sample, their outputs, and one chunk of rows.

Rows whose flight inputs (:func:`analysis.sensitivity.params.flight_inputs`) are equal share
one simulated flight; the ``T`` trials of a flight are one vectorised run on the streams
``trial_rngs(seed, n, T)`` (common random numbers: every sample flies the same trials).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from analysis.sensitivity.design import StudyConfig
from analysis.sensitivity.params import LAWS, NEVER_COLUMN, OUTPUTS, apply_sample, flight_inputs
from planner.model.scenario import Scenario

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["fly", "FlightOutputs", "flight_outputs", "evaluate_rows", "ChunkTask",
           "evaluate_task", "rows_frame", "output_columns"]

_TIME_SLACK_S = 1e-9  # as analysis.metrics: a hover step this close to t_arrive counts


def fly(law: str, sc: Scenario, hybrid, cfg: StudyConfig, horizon_s: float):
    """One flight of ``cfg.trials`` trials (one vectorised run)."""
    from planner.model.rng import trial_rngs

    rngs = trial_rngs(cfg.seed, cfg.n, cfg.trials)
    if law == "hybrid":
        from planner.executor.engine import run

        return run(sc, cfg.n, rngs, law=hybrid, horizon_s=horizon_s)
    from planner.layouts.base import Method
    from planner.layouts.build import build_layout
    from planner.plans import fly_plan

    layout = build_layout(sc, Method.HEX, cfg.n, seed=cfg.seed)
    return fly_plan(sc, layout.slots_world, rngs, horizon_s=horizon_s, n=cfg.n)[0]


class FlightOutputs:
    """The outputs of one flight for any ``t_arrive`` and ``sigma`` (the rows that share it):
    what depends on the flight alone is computed once, the disks deployed by each
    ``t_arrive`` once per arrival time. The barrier quantities follow :mod:`analysis.metrics`
    (``time_to_full_barrier_s``, ``coverage_at_arrival_pct``; a test checks they agree)."""

    def __init__(self, result, horizon_s: float) -> None:
        from analysis.metrics import deployed_mask

        sc = result.scenario
        self.r, self.n = sc.safety_radius, result.n
        hovered = result.hover_step >= 0
        self.hover_t = result.hover_step * sc.dt
        full = np.where(hovered.all(axis=1),
                        np.max(np.where(hovered, self.hover_t, -np.inf), axis=1), np.nan)
        never = ~(full <= horizon_s + _TIME_SLACK_S)
        self.fixed = {"time_to_full_barrier_s": float(np.where(never, horizon_s, full).mean()),
                      "violations": float(np.mean(result.violations)),
                      "min_pair_distance_m": float(np.mean(result.min_pair_distance)),
                      NEVER_COLUMN: float(never.mean())}
        self.deployed = deployed_mask(result)
        self.plane = sc.to_plane(result.final_pos)
        self._by_arrival: dict[float, tuple[float, list]] = {}

    def _arrival(self, t_arrive: float) -> tuple[float, list]:
        """Mean coverage at ``t_arrive`` and each trial's centres of the disks deployed by
        then (checked disjoint for the capture probability)."""
        if t_arrive not in self._by_arrival:
            from planner.model.geometry import coverage_pct, union_area

            early = self.deployed & (self.hover_t <= t_arrive + _TIME_SLACK_S)
            area = np.asarray(union_area(np.where(early[..., None], self.plane, np.nan),
                                         self.r), float).reshape(len(early))
            cover = float(np.asarray(coverage_pct(area, self.n, self.r), float).mean())
            centres = [_disjoint(p[e], self.r) for p, e in zip(self.plane, early)]
            self._by_arrival[t_arrive] = cover, centres
        return self._by_arrival[t_arrive]

    def at(self, t_arrive: float, sigma: float) -> dict:
        """The outputs (means over the trials) for one sample's ``t_arrive`` and ``sigma``."""
        from planner.model.geometry import disk_capture_prob

        cover, centres = self._arrival(float(t_arrive))
        capture = [float(np.sum(disk_capture_prob(c, self.r, sigma))) if len(c) else 0.0
                   for c in centres]
        return {"coverage_at_arrival_pct": cover, **self.fixed,
                "capture_prob": float(np.mean(capture))}


def flight_outputs(result, t_arrive: float, sigma: float, horizon_s: float) -> dict:
    """The outputs of ``result`` for one ``t_arrive`` and ``sigma`` (:class:`FlightOutputs`)."""
    return FlightOutputs(result, horizon_s).at(t_arrive, sigma)


#: [m] deployed disks may overlap by this much: the hybrid's first UAV deploys at its
#: trigger point, a few cm from T1, so its neighbours' slots can be ~1 mm closer than 2 R_s
_OVERLAP_TOL_M = 1e-2


def _disjoint(centres: np.ndarray, r: float) -> np.ndarray:
    """``centres`` ``(k, 2)`` of disks whose capture probability is the sum of their exact
    masses (docs/model.md §8.4). Disks overlapping by up to :data:`_OVERLAP_TOL_M` count as
    disjoint: the lens two such disks share has area < 1.9e-3 m^2 (R_s = 2 m), so its mass,
    counted twice, is below ``1.9e-3 / (2 pi sigma^2)`` (7.5e-5 at sigma = 2 m); a larger
    overlap is an error."""
    from planner.model.geometry import min_pair_distance

    if len(centres) >= 2:
        closest = min_pair_distance(centres)
        if closest < 2 * r - _OVERLAP_TOL_M:
            raise ValueError(f"deployed disks overlap by more than {_OVERLAP_TOL_M} m "
                             f"(closest pair {closest:.6g} m apart, 2 R_s = {2 * r:g} m): "
                             "capture probability is exact only for disjoint disks")
    return centres


def evaluate_rows(X: np.ndarray, cfg: StudyConfig, horizon_s: float) -> dict[str, np.ndarray]:
    """Outputs of the rows ``X`` ``(m, D)`` for every law: ``{"<law>.<output>": (m,)}``.

    Rows whose flight inputs (:func:`flight_inputs`) are equal share one flight; it runs to
    ``max(horizon_s, latest t_arrive of its rows)``."""
    names = cfg.names
    X = np.asarray(X, dtype=float)
    out = {f"{law}.{o}": np.full(len(X), np.nan) for law in LAWS
           for o in (*OUTPUTS, NEVER_COLUMN)}
    setups = [apply_sample(dict(zip(names, x)), cfg.scenario) for x in X]
    arrive = np.array([sc.t_arrive for sc, _, _ in setups])
    for law in LAWS:
        cols = [names.index(k) for k in flight_inputs(law, names)]
        groups: dict[tuple, list[int]] = {}
        for i, x in enumerate(X):
            groups.setdefault(tuple(x[cols]), []).append(i)
        for rows in groups.values():
            sc, hybrid, _ = setups[rows[0]]
            res = fly(law, sc, hybrid, cfg, max(horizon_s, float(arrive[rows].max())))
            flight = FlightOutputs(res, horizon_s)
            for i in rows:
                got = flight.at(float(arrive[i]), setups[i][2])
                for k, v in got.items():
                    out[f"{law}.{k}"][i] = v
    return out


@dataclass(frozen=True)
class ChunkTask:
    """Rows ``start .. stop-1`` of the design (``X``, their values) to evaluate."""

    start: int
    stop: int
    X: np.ndarray
    cfg: StudyConfig
    horizon_s: float


def evaluate_task(task: ChunkTask) -> "pd.DataFrame":
    """One chunk's rows (runs in a worker process)."""
    return rows_frame(task.start, task.X, task.cfg.names,
                      evaluate_rows(task.X, task.cfg, task.horizon_s))


def rows_frame(start: int, X: np.ndarray, names, outputs: dict) -> "pd.DataFrame":
    """The stored frame of a chunk: ``sample`` (row index), the inputs, the outputs."""
    import pandas as pd

    df = pd.DataFrame({"sample": np.arange(start, start + len(X), dtype=np.int64)})
    for j, name in enumerate(names):
        df[name] = np.asarray(X[:, j], dtype=float)
    for k, v in outputs.items():
        df[k] = np.asarray(v, dtype=float)
    return df


def output_columns() -> list[str]:
    """The output columns of a chunk's frame, ``"<law>.<output>"`` and the never-full flag."""
    return [f"{law}.{o}" for law in LAWS for o in (*OUTPUTS, NEVER_COLUMN)]
