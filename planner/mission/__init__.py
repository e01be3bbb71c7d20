"""Ground-to-ground missions: launch pads, phases, and their flight (docs/model.md §12).

API (what the export and the CLIs code against):

- :func:`launch_pads` ``(LaunchSpec, scenario, n, origin=None) -> (pads (n, 3), spacing)``
  and :func:`parse_launch` (``--launch grid[:SPACING] | FILE.csv``), in :mod:`.pads`;
- :class:`Mission` (:mod:`.mission`), made by :func:`make_mission` ``(plan, pads, *, hold_s,
  pad_spacing_m, launch)``, saved / loaded as JSON (``save``, ``load``, ``to_dict``,
  ``from_dict``; format :data:`MISSION_FORMAT`). It holds ``plan`` (scenario, layout, seed),
  ``pads`` ``(n, 3)`` (z = 0; UAV ``i`` takes off from and lands on ``pads[i]``: its home),
  ``takeoff_altitude_m``, ``takeoff_points`` ``(n, 3)``, ``return_points`` ``(n, 3)`` (where
  the return ends, over the pads: the takeoff points raised by ``return_lift_m`` with a
  tracking margin, :mod:`.approach`), ``assignment`` ``(n,)`` and
  ``slots`` ``(n, 3)`` (UAV order), ``hold_s``, ``makespan_bound_s`` (rest-to-rest from the
  pads);
  ``schedule()`` -> the planned :class:`Phase` tuple (``name``, ``start_s``, ``end_s``,
  ``starts``, ``goals``), in the order of :data:`PHASES`;
  ``timed_reference()`` -> :class:`TimedReference` (``t`` ``(K + 1,)`` s, ``positions``
  ``(K + 1, n, 3)`` m, ``phase`` ``(K + 1,)`` index into :data:`PHASES`): every UAV's
  reference every ``dt`` from pad to pad;
- :func:`fly_mission` ``(mission) -> MissionResult`` (:mod:`.fly`, :mod:`.result`):
  ``trajectory`` ``(K + 1, n, 3)`` flown every ``dt``, ``t``, ``phases`` (one
  :class:`PhaseReport` each: ``start_s``, ``end_s``, ``min_separation_m``, ``violations``,
  ``audit``, ``exceeded``), ``barrier_s``, ``t_arrive_s``, ``late_s``, ``to_dict()``,
  ``run_result()`` (a batch-1 ``RunResult`` of the whole flight).
"""

from planner.mission.fly import fly_mission
from planner.mission.mission import (MISSION_FORMAT, PHASES, Mission, Phase, TimedReference,
                                     make_mission)
from planner.mission.pads import LaunchSpec, launch_pads, parse_launch
from planner.mission.result import MissionResult, PhaseReport

__all__ = ["fly_mission", "Mission", "Phase", "TimedReference", "make_mission",
           "MISSION_FORMAT", "PHASES", "LaunchSpec", "launch_pads", "parse_launch",
           "MissionResult", "PhaseReport"]
