"""The outcome of an executor run (docs/model.md §4, §6)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.executor.audit import AxisTally
from planner.executor.state import Mode, Status
from planner.model.scenario import Scenario

__all__ = ["RunResult"]


def _jsonable(a: np.ndarray) -> list:
    """``a`` as nested lists; NaN and inf become ``None`` (strict JSON)."""
    a = np.asarray(a)
    if a.dtype.kind == "f":
        return np.where(np.isfinite(a), a, None).tolist()
    return a.tolist()


@dataclass(frozen=True)
class RunResult:
    """Outcome of a batch of trials. Arrays are ``(batch, n, ...)`` unless stated.

    Attributes
    ----------
    scenario : Scenario
    law : str — motion-law name
    mode : Mode
    start : (batch, n, 3) float, m
    final_pos, final_vel : (batch, n, 3) float, m and m/s — state at the end of the run
    status : (batch, n) int — :class:`Status` at the end
    slot : (batch, n, 3) float, m — assigned slot, NaN where none was assigned
    assign_step, hover_step : (batch, n) int — step index of assignment / hover, -1 if never
    trigger_step : (batch,) int — step at which the plane was first reached, -1 if never
    violations, collisions : (batch,) int — onsets (continuous time)
    min_pair_distance : (batch,) float, m — smallest pair distance during the run
    steps : int — steps simulated (the run stops early once every UAV hovers)
    horizon_steps : int — steps requested
    wall_s, cpu_s : float, s — for the whole batch
    max_speed_mps, max_accel_mps2 : (batch,) float — largest speed and step acceleration
        ``|v_{t+1} - v_t| / dt`` of any UAV (:mod:`planner.executor.audit`)
    min_altitude_m : (batch,) float, m — lowest altitude of any UAV
    ground_contacts : (batch,) int — onsets of a UAV below ``ground_clearance``
    safety : bool — flown behind the safety filter
    filter_brakes : (batch,) int — UAV-steps on which the safety filter overrode the law
    start_conflicts : (batch,) int — pairs of starts closer than ``start_separation``
        (only a caller's starts can have them; the filter's guarantee needs none)
    trajectory : (steps + 1, batch, n, 3) float or None
    axis_audit : AxisTally or None — per-axis speed and acceleration extremes per trial, with
        a vehicle profile (:mod:`planner.executor.audit`; ``None`` without one, or where the
        flight path does not keep them)
    """

    scenario: Scenario
    law: str
    mode: Mode
    start: np.ndarray
    final_pos: np.ndarray
    final_vel: np.ndarray
    status: np.ndarray
    slot: np.ndarray
    assign_step: np.ndarray
    hover_step: np.ndarray
    trigger_step: np.ndarray
    violations: np.ndarray
    collisions: np.ndarray
    min_pair_distance: np.ndarray
    steps: int
    horizon_steps: int
    wall_s: float
    cpu_s: float
    max_speed_mps: np.ndarray
    max_accel_mps2: np.ndarray
    min_altitude_m: np.ndarray
    ground_contacts: np.ndarray
    safety: bool
    filter_brakes: np.ndarray
    start_conflicts: np.ndarray
    trajectory: np.ndarray | None = None
    axis_audit: AxisTally | None = None

    @property
    def batch(self) -> int:
        return self.start.shape[0]

    @property
    def n(self) -> int:
        return self.start.shape[1]

    def to_dict(self, *, trajectory: bool = False) -> dict:
        """JSON-ready: the scenario via :meth:`Scenario.to_dict`, arrays as nested lists (NaN
        and inf as ``None``), ``status`` as :class:`Status` names; the trajectory only when
        asked (and recorded)."""
        doc = {
            "scenario": self.scenario.to_dict(),
            "law": self.law,
            "mode": self.mode.value,
            "batch": self.batch,
            "n": self.n,
            "steps": int(self.steps),
            "horizon_steps": int(self.horizon_steps),
            "wall_s": float(self.wall_s),
            "cpu_s": float(self.cpu_s),
            "status": [[Status(int(s)).name for s in row] for row in self.status],
            "safety": bool(self.safety),
        }
        for name in ("start", "final_pos", "final_vel", "slot", "assign_step", "hover_step",
                     "trigger_step", "violations", "collisions", "min_pair_distance",
                     "max_speed_mps", "max_accel_mps2", "min_altitude_m", "ground_contacts",
                     "filter_brakes", "start_conflicts"):
            doc[name] = _jsonable(getattr(self, name))
        if self.axis_audit is not None:
            doc["axis_audit"] = self.axis_audit.to_dict()
        if trajectory and self.trajectory is not None:
            doc["trajectory"] = _jsonable(self.trajectory)
        return doc
