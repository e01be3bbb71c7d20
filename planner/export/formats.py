"""The files of one UAV's mission (docs/flight-stack.md says which loader each was checked
against):

- QGroundControl ``.plan`` (JSON): ``fileType`` "Plan", ``version`` 1, ``groundStation``,
  ``mission`` (``version`` 2, ``firmwareType`` the MAV_AUTOPILOT of the firmware,
  ``vehicleType``, ``cruiseSpeed``, ``hoverSpeed``, ``globalPlanAltitudeMode``,
  ``plannedHomePosition`` [lat, lon, alt AMSL], ``items`` of ``SimpleItem``), ``geoFence``
  and ``rallyPoints`` (empty, version 2), as in QGroundControl's "Plan File Format"
  (https://docs.qgroundcontrol.com/master/en/qgc-dev-guide/file_formats/plan.html). NaN
  params are ``null``. ``cruiseSpeed`` and ``hoverSpeed`` are whole m/s where they are at
  least 1 (Mission Planner's ``.plan`` reader declares them integers).
- MAVLink plain-text mission ``QGC WPL 110`` (``.waypoints``, https://mavlink.io/en/
  file_formats/): tab-separated ``INDEX CURRENT FRAME COMMAND P1..P7 AUTOCONTINUE``, NaN
  spelled ``NaN``. Row 0 is the home, the items follow from index 1 (so an item's index is
  its ``doJumpId``):

  - ArduPilot: row 0 is ``MAV_CMD_NAV_WAYPOINT`` at the home (``MAV_FRAME_GLOBAL``), as
    Mission Planner writes it; ArduPilot keeps mission item 0 as its home.
  - PX4 keeps no home in its mission, so a home waypoint uploaded as item 0 would be flown
    (and fail "takeoff not first waypoint item"). Row 0 is ``MAV_CMD_DO_SET_HOME`` with
    param 1 = 1 ("use the current location", i.e. the pad it stands on) in
    ``MAV_FRAME_MISSION``: uploaded as is, PX4 accepts it and does not count it as a
    position item (the takeoff stays first); QGroundControl and Mission Planner read row 0
    of a ``QGC WPL 110`` file as the planned home, whatever its command, and do not send it.
- The timed reference as CSV (:data:`CSV_COLUMNS`).
"""

from __future__ import annotations

import csv
import io
import math

from planner.export.mavlink import (AUTOPILOT, MAV_CMD_DO_SET_HOME, MAV_CMD_NAV_WAYPOINT,
                                    MAV_FRAME_GLOBAL, MAV_FRAME_MISSION, MAV_TYPE_QUADROTOR,
                                    QGC_ALTITUDE_MODE)

__all__ = ["plan_document", "waypoints_text", "reference_csv", "home_row", "CSV_COLUMNS",
           "NAN_TEXT"]

#: Header of a reference CSV: time [s], local x east, y north, z up [m], latitude and
#: longitude [deg], altitude [m] (datum of the origin's ALT)
CSV_COLUMNS = ("t", "x", "y", "z", "lat", "lon", "alt")
#: How a NaN is written in a ``.waypoints`` file: read as NaN by pymavlink (Python
#: ``float``), QGroundControl (Qt's ``QString::toDouble`` lowers the letters and accepts
#: "nan") and Mission Planner (.NET ``double.Parse``, whose NaN symbol is "NaN" and, on .NET
#: Framework, case-sensitive)
NAN_TEXT = "NaN"


def _speed(v: float):
    return int(math.floor(v)) if v >= 1.0 else float(v)


def plan_document(mission, *, cruise_speed: float, hover_speed: float,
                  vehicle_type: int = MAV_TYPE_QUADROTOR) -> dict:
    """The QGroundControl ``.plan`` document of ``mission`` (module docstring)."""
    mode = QGC_ALTITUDE_MODE[mission.altitude_frame]
    items = []
    for seq, it in enumerate(mission.items, start=1):
        doc = {"type": "SimpleItem", "command": it.command, "frame": it.frame,
               "params": list(it.params), "doJumpId": seq, "autoContinue": it.autocontinue}
        if it.frame != MAV_FRAME_MISSION:
            doc.update({"AltitudeMode": mode, "Altitude": it.params[6],
                        "AMSLAltAboveTerrain": None})
        items.append(doc)
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "QGroundControl",
        "mission": {
            "version": 2,
            "firmwareType": AUTOPILOT[mission.firmware],
            "vehicleType": int(vehicle_type),
            "cruiseSpeed": _speed(cruise_speed),
            "hoverSpeed": _speed(hover_speed),
            "globalPlanAltitudeMode": mode,
            "plannedHomePosition": list(mission.home),
            "items": items,
        },
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "rallyPoints": {"points": [], "version": 2},
    }


def _num(v: float) -> str:
    v = float(v)
    if math.isnan(v):
        return NAN_TEXT
    if v == int(v) and abs(v) < 1e15:
        return str(int(v))
    text = repr(v)
    return f"{v:.20f}".rstrip("0") if "e" in text else text


def home_row(mission) -> tuple:
    """``(frame, command, params)`` of row 0 of the ``.waypoints`` file (module docstring)."""
    lat, lon, alt = mission.home
    if mission.firmware == "ardupilot":
        return MAV_FRAME_GLOBAL, MAV_CMD_NAV_WAYPOINT, (0.0, 0.0, 0.0, 0.0, lat, lon, alt)
    return MAV_FRAME_MISSION, MAV_CMD_DO_SET_HOME, (1.0, 0.0, 0.0, 0.0, lat, lon, alt)


def waypoints_text(mission) -> str:
    """The ``QGC WPL 110`` text of ``mission``: row 0 the home (:func:`home_row`), the items
    from 1."""
    frame, command, params = home_row(mission)
    rows = [(0, 1, frame, command, params, True)]
    rows += [(seq, 0, it.frame, it.command, it.params, it.autocontinue)
             for seq, it in enumerate(mission.items, start=1)]
    lines = ["QGC WPL 110"]
    for seq, current, frame, command, params, auto in rows:
        lines.append("\t".join([str(seq), str(current), str(frame), str(command),
                                *(_num(p) for p in params), str(int(auto))]))
    return "\n".join(lines) + "\n"


def reference_csv(mission) -> str:
    """The timed reference of ``mission`` as CSV (:data:`CSV_COLUMNS`)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for t, p, g in zip(mission.t, mission.xyz, mission.lla):
        w.writerow([f"{t:.3f}", f"{p[0]:.6f}", f"{p[1]:.6f}", f"{p[2]:.6f}", f"{g[0]:.10f}",
                    f"{g[1]:.10f}", f"{g[2]:.6f}"])
    return buf.getvalue()
