"""Per-UAV missions from a plan's time-parametrised reference (docs/model.md §11).

Each UAV of trial 0 of a :class:`~planner.plans.Plan` flies its straight CAPT line
(:func:`planner.executor.reference.straight_line_reference`). Its mission is, in order:

1. ``MAV_CMD_NAV_TAKEOFF`` (22) at the UAV's start (it arms on the ground below it, the
   planned home position, and climbs to the start's altitude);
2. along the reference, a ``MAV_CMD_NAV_WAYPOINT`` (16) every ``waypoint_interval_s`` of
   reference time (and one on the slot at the reference's end), each preceded by a
   ``MAV_CMD_DO_CHANGE_SPEED`` (178) to the mean reference ground speed of the leg it ends,
   emitted only where that speed changes (by more than :data:`SPEED_STEP`): the speed ramp of
   the reference's trapezoid and its cruise;
3. ``MAV_CMD_NAV_LOITER_UNLIM`` (17) on the slot: hold the barrier.

Frames. Every navigation item is in ``MAV_FRAME_GLOBAL`` (frame 0): latitude, longitude and
an absolute altitude in the datum of ``--origin`` ALT (AMSL), exact on WGS-84
(:mod:`planner.export.geo`), so no item depends on where a vehicle sets its home.
``DO_CHANGE_SPEED`` carries no position and is in ``MAV_FRAME_MISSION`` (frame 2), as
QGroundControl writes it. Yaw parameters are NaN ("keep the current heading"; ``null`` in
JSON), acceptance radii 0 (the vehicle's default), speeds are ground speeds (param 1 = 1).

A flight stack flying the mission follows the path and the speeds, not the exact timing;
the per-UAV reference CSV (t, x, y, z, lat, lon, alt every ``dt``) is the timed reference
for offboard tracking and for checking a replay.

Formats written:

- QGroundControl ``.plan`` (JSON): ``fileType`` "Plan", ``version`` 1, ``groundStation``,
  ``mission`` (``version`` 2, ``firmwareType`` a MAV_AUTOPILOT value, ``vehicleType`` a
  MAV_TYPE value, ``cruiseSpeed``, ``hoverSpeed``, ``globalPlanAltitudeMode``,
  ``plannedHomePosition`` [lat, lon, alt], ``items`` of ``SimpleItem`` with ``command``,
  ``frame``, ``params`` (7), ``doJumpId``, ``autoContinue``), ``geoFence`` and
  ``rallyPoints`` (empty, version 2), as documented in QGroundControl's developer guide,
  "Plan File Format",
  https://docs.qgroundcontrol.com/master/en/qgc-dev-guide/file_formats/plan.html.
  ``globalPlanAltitudeMode`` and each item's ``AltitudeMode`` are 2, QGroundControl's
  ``AltitudeModeAbsolute`` (``MAV_FRAME_GLOBAL``, QGroundControlQmlGlobal::AltMode).
- MAVLink plain-text mission ``QGC WPL 110`` (``.waypoints``), https://mavlink.io/en/
  file_formats/: tab-separated ``INDEX CURRENT FRAME COMMAND P1..P7 AUTOCONTINUE``; line 0
  is the home position (QGroundControl's convention), items follow from index 1, so an
  item's index equals its ``doJumpId``. pymavlink's ``mavwp.MAVWPLoader`` reads it.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass

import numpy as np

from planner.export.geo import Origin, enu_to_geodetic

__all__ = ["MissionItem", "UavMission", "uav_missions", "plan_document", "waypoints_text",
           "reference_csv", "MAV_CMD_NAV_WAYPOINT", "MAV_CMD_NAV_LOITER_UNLIM",
           "MAV_CMD_NAV_TAKEOFF", "MAV_CMD_DO_CHANGE_SPEED", "MAV_FRAME_GLOBAL",
           "MAV_FRAME_MISSION", "SPEED_STEP", "MIN_SPEED", "CSV_COLUMNS"]

MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_LOITER_UNLIM = 17
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_DO_CHANGE_SPEED = 178
MAV_FRAME_GLOBAL = 0  # WGS-84 latitude, longitude, altitude AMSL
MAV_FRAME_MISSION = 2  # a command item without a position
MAV_AUTOPILOT_PX4 = 12
MAV_TYPE_QUADROTOR = 2
QGC_ALTITUDE_MODE_ABSOLUTE = 2  # QGroundControlQmlGlobal::AltitudeModeAbsolute
_SPEED_GROUND = 1  # DO_CHANGE_SPEED param 1: ground speed

#: [m/s] a leg's speed differing from the last commanded one by more than this gets a
#: DO_CHANGE_SPEED item
SPEED_STEP = 0.01
#: [m/s] least speed commanded (a near-zero leg still gets a positive speed)
MIN_SPEED = 0.1
#: Header of a reference CSV: time [s], local x east, y north, z up [m], latitude and
#: longitude [deg], altitude [m] (datum of the origin's ALT)
CSV_COLUMNS = ("t", "x", "y", "z", "lat", "lon", "alt")


@dataclass(frozen=True)
class MissionItem:
    """One MAVLink mission item: ``command`` (MAV_CMD), ``frame`` (MAV_FRAME), ``params``
    (7 floats; NaN = unset), ``autocontinue``. ``xyz`` is its local position [m] (NaN for a
    command without a position), kept for checks."""

    command: int
    frame: int
    params: tuple
    xyz: tuple = (math.nan, math.nan, math.nan)
    autocontinue: bool = True


@dataclass(frozen=True)
class UavMission:
    """The mission of one UAV.

    Attributes
    ----------
    uav : int — index of the UAV among the plan's starts
    slot : int — the layout slot it holds
    home : (3,) float — planned home: latitude, longitude [deg], altitude [m] of the ground
        below its start
    items : tuple of MissionItem — takeoff, speed changes and waypoints, loiter
    t : (K + 1,) float, s — reference times
    xyz : (K + 1, 3) float, m — reference positions (x east, y north, z up)
    lla : (K + 1, 3) float — the same as latitude, longitude [deg], altitude [m]
    """

    uav: int
    slot: int
    home: np.ndarray
    items: tuple
    t: np.ndarray
    xyz: np.ndarray
    lla: np.ndarray


def uav_missions(plan, origin: Origin, *, waypoint_interval_s: float = 1.0) -> list:
    """The :class:`UavMission` of every UAV of ``plan`` (trial 0 of its seed), placed at
    ``origin``.

    Parameters
    ----------
    plan : planner.plans.Plan
    origin : Origin — where the local frame's origin lies
    waypoint_interval_s : float, s — reference time between two waypoints (rounded to a
        whole number of steps, at least one)
    """
    from planner.executor.reference import straight_line_reference
    from planner.model import checks
    from planner.plans import Plan

    if not isinstance(plan, Plan):
        raise ValueError(f"plan must be a Plan, got {type(plan).__name__}")
    if not isinstance(origin, Origin):
        raise ValueError(f"origin must be an Origin, got {type(origin).__name__}")
    checks.positive("waypoint_interval_s", waypoint_interval_s)
    sc = plan.scenario
    goals = plan.layout.slots_world[plan.assignment]
    ref = straight_line_reference(sc, plan.starts, goals)
    steps = int(ref.steps[0])
    beta = ref.progress[0, :steps + 1]
    t = np.arange(steps + 1) * sc.dt
    every = max(1, int(round(waypoint_interval_s / sc.dt)))
    marks = list(range(every, steps, every)) + [steps] if steps > 0 else [0]
    missions = []
    for i in range(plan.n):
        xyz = plan.starts[i] + beta[:, None] * (goals[i] - plan.starts[i])
        lla = enu_to_geodetic(origin, xyz)
        home = enu_to_geodetic(origin, [plan.starts[i, 0], plan.starts[i, 1], 0.0])
        missions.append(UavMission(i, int(plan.assignment[i]), home,
                                   _items(xyz, lla, marks, sc.dt), t, xyz, lla))
    return missions


def _items(xyz, lla, marks, dt) -> tuple:
    nan = math.nan
    items = [MissionItem(MAV_CMD_NAV_TAKEOFF, MAV_FRAME_GLOBAL,
                         (0.0, 0.0, 0.0, nan, *map(float, lla[0])), tuple(map(float, xyz[0])))]
    commanded, prev = None, 0
    for k in marks:
        length = float(np.linalg.norm(xyz[k] - xyz[prev]))
        speed = max(MIN_SPEED, length / (max(k - prev, 1) * dt))
        if commanded is None or abs(speed - commanded) > SPEED_STEP:
            items.append(MissionItem(MAV_CMD_DO_CHANGE_SPEED, MAV_FRAME_MISSION,
                                     (float(_SPEED_GROUND), speed, -1.0, 0.0, 0.0, 0.0, 0.0)))
            commanded = speed
        items.append(MissionItem(MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL,
                                 (0.0, 0.0, 0.0, nan, *map(float, lla[k])),
                                 tuple(map(float, xyz[k]))))
        prev = k
    items.append(MissionItem(MAV_CMD_NAV_LOITER_UNLIM, MAV_FRAME_GLOBAL,
                             (0.0, 0.0, 0.0, nan, *map(float, lla[-1])),
                             tuple(map(float, xyz[-1]))))
    return tuple(items)


def plan_document(mission: UavMission, *, cruise_speed: float, hover_speed: float,
                  firmware_type: int = MAV_AUTOPILOT_PX4,
                  vehicle_type: int = MAV_TYPE_QUADROTOR) -> dict:
    """The QGroundControl ``.plan`` document of ``mission`` (module docstring); NaN params
    are written as ``null`` by :func:`planner.io.write_json`."""
    items = []
    for seq, it in enumerate(mission.items, start=1):
        doc = {"type": "SimpleItem", "command": it.command, "frame": it.frame,
               "params": list(it.params), "doJumpId": seq, "autoContinue": it.autocontinue}
        if it.frame == MAV_FRAME_GLOBAL:
            doc.update({"AltitudeMode": QGC_ALTITUDE_MODE_ABSOLUTE, "Altitude": it.params[6],
                        "AMSLAltAboveTerrain": None})
        items.append(doc)
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "QGroundControl",
        "mission": {
            "version": 2,
            "firmwareType": int(firmware_type),
            "vehicleType": int(vehicle_type),
            "cruiseSpeed": float(cruise_speed),
            "hoverSpeed": float(hover_speed),
            "globalPlanAltitudeMode": QGC_ALTITUDE_MODE_ABSOLUTE,
            "plannedHomePosition": [float(v) for v in mission.home],
            "items": items,
        },
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "rallyPoints": {"points": [], "version": 2},
    }


def _num(v: float) -> str:
    return "nan" if math.isnan(v) else repr(float(v))


def waypoints_text(mission: UavMission) -> str:
    """The ``QGC WPL 110`` text of ``mission``: home at index 0, the items from 1."""
    lines = ["QGC WPL 110"]
    home = (0.0, 0.0, 0.0, 0.0, *map(float, mission.home))
    rows = [(0, 1, MAV_FRAME_GLOBAL, MAV_CMD_NAV_WAYPOINT, home, True)]
    rows += [(seq, 0, it.frame, it.command, it.params, it.autocontinue)
             for seq, it in enumerate(mission.items, start=1)]
    for seq, current, frame, command, params, auto in rows:
        lines.append("\t".join([str(seq), str(current), str(frame), str(command),
                                *(_num(p) for p in params), str(int(auto))]))
    return "\n".join(lines) + "\n"


def reference_csv(mission: UavMission) -> str:
    """The time-parametrised reference of ``mission`` as CSV (:data:`CSV_COLUMNS`)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for t, p, g in zip(mission.t, mission.xyz, mission.lla):
        w.writerow([f"{t:.3f}", f"{p[0]:.6f}", f"{p[1]:.6f}", f"{p[2]:.6f}", f"{g[0]:.10f}",
                    f"{g[1]:.10f}", f"{g[2]:.6f}"])
    return buf.getvalue()
