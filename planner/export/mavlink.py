"""MAVLink and QGroundControl numbers the export writes, and the per-firmware rules it follows
(docs/flight-stack.md says which loader each rule was checked against).

Values are MAVLink's common message set (https://mavlink.io/en/messages/common.html) and
QGroundControl's ``QGroundControlQmlGlobal::AltMode``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["MissionItem", "FIRMWARES", "ALTITUDE_FRAMES", "AUTOPILOT", "ITEM_FRAME",
           "QGC_ALTITUDE_MODE", "checked_firmware", "checked_frame", "speed_cap", "min_takeoff_altitude", "MAV_CMD_NAV_WAYPOINT",
           "MAV_CMD_NAV_LOITER_UNLIM", "MAV_CMD_NAV_RETURN_TO_LAUNCH", "MAV_CMD_NAV_LAND",
           "MAV_CMD_NAV_TAKEOFF", "MAV_CMD_NAV_DELAY", "MAV_CMD_DO_CHANGE_SPEED",
           "MAV_CMD_DO_SET_HOME", "MAV_FRAME_GLOBAL", "MAV_FRAME_MISSION",
           "MAV_FRAME_GLOBAL_RELATIVE_ALT", "MAV_AUTOPILOT_PX4", "MAV_AUTOPILOT_ARDUPILOTMEGA",
           "MAV_TYPE_QUADROTOR", "PX4_XY_VEL_MAX", "ARDUPILOT_WPNAV_SPEED_MAX",
           "MISSION_ITEMS_MAX", "mission_item_limit"]

MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_LOITER_UNLIM = 17
MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_NAV_DELAY = 93
MAV_CMD_DO_CHANGE_SPEED = 178
MAV_CMD_DO_SET_HOME = 179
MAV_FRAME_GLOBAL = 0  # WGS-84 latitude, longitude, altitude AMSL
MAV_FRAME_MISSION = 2  # a command item without a position
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3  # WGS-84 latitude, longitude, altitude above home
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12
MAV_TYPE_QUADROTOR = 2

#: ``--firmware`` values
FIRMWARES = ("px4", "ardupilot")
#: ``--altitude-frame`` values
ALTITUDE_FRAMES = ("relative", "amsl")
#: ``firmwareType`` of a ``.plan`` (MAV_AUTOPILOT) by firmware
AUTOPILOT = {"px4": MAV_AUTOPILOT_PX4, "ardupilot": MAV_AUTOPILOT_ARDUPILOTMEGA}
#: MAV_FRAME of the positioned items by altitude frame
ITEM_FRAME = {"relative": MAV_FRAME_GLOBAL_RELATIVE_ALT, "amsl": MAV_FRAME_GLOBAL}
#: QGroundControl ``AltitudeMode`` / ``globalPlanAltitudeMode``: 1 AltitudeModeRelative,
#: 2 AltitudeModeAbsolute
QGC_ALTITUDE_MODE = {"relative": 1, "amsl": 2}

#: [m/s] PX4's ``MPC_XY_VEL_MAX`` default: the multicopter's horizontal speed limit in every
#: mode, a higher commanded speed is truncated to it (docs/model.md, vehicle profiles)
PX4_XY_VEL_MAX = 12.0
#: [m/s] the top of ArduPilot's ``WPNAV_SPEED`` range (20 .. 2000 cm/s)
ARDUPILOT_WPNAV_SPEED_MAX = 20.0
_FIRMWARE_CAP = {"px4": PX4_XY_VEL_MAX, "ardupilot": ARDUPILOT_WPNAV_SPEED_MAX}
#: mission items one vehicle stores (docs/flight-stack.md, "How many items a mission holds"):
#: PX4 on a flight controller ``NUM_MISSIONS_SUPPORTED`` (500, src/modules/navigator/
#: navigation.h; an upload of more is refused with ``MAV_MISSION_NO_SPACE``), ArduPilot Copter
#: on a board with 16 KB of storage ``AP_Mission::num_commands_max`` (650 items of 15 bytes,
#: the home item 0 included; more only with ``BRD_SD_MISSION`` on a microSD card). Counted
#: against every row of a ``.waypoints`` file, row 0 included.
MISSION_ITEMS_MAX = {"px4": 500, "ardupilot": 650}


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


def checked_firmware(firmware: str) -> str:
    if firmware not in FIRMWARES:
        raise ValueError(f"firmware must be one of {', '.join(FIRMWARES)}, got {firmware!r}")
    return firmware


def checked_frame(frame: str) -> str:
    if frame not in ALTITUDE_FRAMES:
        raise ValueError(f"altitude_frame must be one of {', '.join(ALTITUDE_FRAMES)}, "
                         f"got {frame!r}")
    return frame


def speed_cap(profile, firmware: str) -> float:
    """[m/s] the highest horizontal speed a ``DO_CHANGE_SPEED`` may command: the profile's
    ``v_xy`` and never above the firmware's own limit (:data:`PX4_XY_VEL_MAX`)."""
    return min(float(profile.v_xy), _FIRMWARE_CAP[checked_firmware(firmware)])


def mission_item_limit(firmware: str) -> int:
    """The most mission items ``firmware`` stores (:data:`MISSION_ITEMS_MAX`)."""
    return MISSION_ITEMS_MAX[checked_firmware(firmware)]


def min_takeoff_altitude(profile, firmware: str) -> float:
    """[m] above home: the profile's ``min_takeoff_altitude`` and, for PX4, its mission
    feasibility rule ``takeoff altitude - 1 m >= acceptance radius``
    (FeasibilityChecker::checkTakeoff, with ``NAV_ACC_RAD`` the profile's
    ``acceptance_radius``)."""
    low = float(profile.min_takeoff_altitude)
    if checked_firmware(firmware) == "px4":
        low = max(low, float(profile.acceptance_radius) + 1.0)
    return low
