"""The flight an export reproduces, on one clock for every UAV (docs/model.md §11).

A :class:`Timeline` holds, for every UAV, the certified positions at every step ``dt`` from
the start of the mission to its end, the UAV's home (the ground point it takes off from and
lands on), the mission's phases and the threat's arrival. The mission items, the timed CSVs
and the report are all made from it, so they describe one flight.

Sources:

- :func:`plan_timeline` — a :class:`~planner.plans.Plan` (mid-air starts, no launch site):
  the executor's recorded flight of trial 0 (behind the safety filter: the certified one)
  from the starts to the slots, the hold on the slots until the threat has arrived plus
  ``hold_s``, and the return to the starts as the same flight run backwards. Running a flight
  backwards keeps every pair distance (the same positions at mirrored times), every speed and
  every acceleration magnitude, so the return is certified by the outbound flight. The homes
  are the ground points below the starts; the climbs from them to the starts and the descents
  back are not part of the timeline (nor of any certificate): a ground mission needs a launch
  site.
- :func:`mission_timeline` — a ground mission flown end to end
  (:func:`planner.mission.fly_mission`): the pads are the homes, the positions the flown
  phases from the pads to the landings on them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Timeline", "plan_timeline", "mission_timeline"]


@dataclass(frozen=True)
class Timeline:
    """Positions of every UAV over one mission.

    Attributes
    ----------
    dt : float, s — the step
    xyz : (K + 1, n, 3) float, m — positions (x east, y north, z up) at ``t = k dt``
    homes : (n, 3) float, m — each UAV's home on the ground (``z = 0``): its pad
    slots : (n,) int — the layout slot each UAV holds
    phases : tuple of (name, k_start, k_end) — consecutive step ranges covering ``0..K``
    t_arrive : float, s — when the threat reaches the intercept plane (mission clock)
    barrier_s : float, s — when the last UAV reached its slot (NaN: one never did)
    ground : bool — the positions start and end on the homes (a ground-to-ground mission)
    d_safe : float, m — the separation the flight is certified to keep (``d_safe + 2E``
        with a tracking margin ``E``, :mod:`planner.model.margin`)
    profile : planner.model.vehicle.VehicleProfile — the limits it flew under
    source : str — what the positions are, for the report
    """

    dt: float
    xyz: np.ndarray
    homes: np.ndarray
    slots: np.ndarray
    phases: tuple
    t_arrive: float
    barrier_s: float
    ground: bool
    d_safe: float
    profile: object
    source: str

    def __post_init__(self) -> None:
        xyz = np.asarray(self.xyz, dtype=float)
        if xyz.ndim != 3 or xyz.shape[2] != 3 or len(xyz) < 1 or not np.all(np.isfinite(xyz)):
            raise ValueError(f"timeline xyz must be finite (K + 1, n, 3), got {xyz.shape}")
        homes = np.asarray(self.homes, dtype=float)
        if homes.shape != (xyz.shape[1], 3):
            raise ValueError(f"timeline homes must be ({xyz.shape[1]}, 3), got {homes.shape}")
        object.__setattr__(self, "xyz", xyz)
        object.__setattr__(self, "homes", homes)
        object.__setattr__(self, "slots", np.asarray(self.slots, dtype=int))

    @property
    def n(self) -> int:
        return self.xyz.shape[1]

    @property
    def t(self) -> np.ndarray:
        """``(K + 1,)`` times [s]."""
        return np.arange(len(self.xyz)) * self.dt


def plan_timeline(plan, result, *, hold_s: float = 0.0) -> Timeline:
    """The :class:`Timeline` of ``plan`` from ``result``, trial 0 of its seed flown with
    ``record=True`` (:func:`planner.export.bundle.fly_for_export`): outbound, hold until
    ``t_arrive + hold_s``, the outbound run backwards (module docstring)."""
    from planner.model import checks

    checks.positive("hold_s", hold_s, allow_zero=True)
    if result.trajectory is None or not np.array_equal(result.start[0], plan.starts):
        raise ValueError("result must be trial 0 of the plan flown with record=True "
                         "(fly_for_export)")
    sc = plan.scenario
    out = np.asarray(result.trajectory[:, 0], dtype=float)  # (K + 1, n, 3)
    hover = np.asarray(result.hover_step[0])
    reached = bool(np.all(hover >= 0))
    k_on = int(hover.max()) if reached else len(out) - 1
    end = max(len(out) - 1, int(math.ceil(sc.t_arrive / sc.dt - 1e-9)))
    hold = end - (len(out) - 1) + int(round(hold_s / sc.dt))
    xyz = np.concatenate([out, np.repeat(out[-1:], hold, axis=0), out[-2::-1]])
    k_out, k_back = len(out) - 1, len(out) - 1 + hold
    phases = (("transit", 0, k_on),
              ("hold", k_on, k_back + (k_out - k_on)),
              ("return", k_back + (k_out - k_on), len(xyz) - 1))
    homes = np.column_stack([plan.starts[:, :2], np.zeros(plan.n)])
    return Timeline(sc.dt, xyz, homes, plan.assignment, phases, sc.t_arrive,
                    k_on * sc.dt if reached else math.nan, False, sc.separation,
                    sc.profile, "executor flight of trial 0 (outbound), hold, the outbound "
                    "flight run backwards (return); mid-air starts")


def mission_timeline(result) -> Timeline:
    """The :class:`Timeline` of a ground mission flown end to end (a
    :class:`planner.mission.MissionResult`): the flown trajectory of every phase behind the
    safety filter (the certified one), from the pads to the landings on them."""
    from planner.mission import MissionResult

    if not isinstance(result, MissionResult):
        raise ValueError(f"result must be a MissionResult (fly_mission), got "
                         f"{type(result).__name__}")
    m = result.mission
    sc = m.scenario
    phases = tuple((p.name, int(p.start_step), int(p.end_step)) for p in result.phases)
    barrier = float(result.barrier_s) if math.isfinite(result.barrier_s) else math.nan
    return Timeline(sc.dt, np.asarray(result.trajectory, dtype=float), m.pads, m.assignment,
                    phases, float(result.t_arrive_s), barrier, True, sc.separation,
                    sc.profile, f"executor flight of every phase (pads {m.launch}, "
                    f"layered takeoff from {m.takeoff_altitude_m:g} m)")
