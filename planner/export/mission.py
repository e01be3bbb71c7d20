"""Per-UAV autopilot missions from a :class:`~planner.export.timeline.Timeline`
(docs/model.md §11, docs/flight-stack.md).

Each UAV's mission reproduces its part of the timeline, in order:

1. ``MAV_CMD_NAV_DELAY`` (93), only when the UAV waits on its pad before it lifts off (the
   whole swarm starts its missions at ``t = 0``);
2. ``MAV_CMD_NAV_TAKEOFF`` (22) at the home's latitude and longitude (the very same numbers as
   the planned home) to the top of the timeline's vertical climb, raised to the least takeoff
   altitude the vehicle and firmware accept (:func:`planner.export.mavlink.min_takeoff_altitude`)
   where the climb is lower (the report counts those);
3. ``MAV_CMD_NAV_WAYPOINT`` (16) every ``waypoint_interval_s`` of the timeline and at the end
   of every leg; where the timeline holds a position (the slot until the threat has arrived,
   a rest between phases) the waypoint's param 1 is the hold time; each leg is preceded by a
   ``MAV_CMD_DO_CHANGE_SPEED`` (178) to its mean horizontal ground speed where that changes
   (by more than :data:`SPEED_STEP`), never above :func:`planner.export.mavlink.speed_cap`
   (the profile's ``v_xy``, and PX4's ``MPC_XY_VEL_MAX``); legs with no horizontal motion
   (climbs, descents) keep the last speed: the autopilot's own vertical speed flies them;
4. the last waypoint is directly above the home (again its exact latitude and longitude), and
   ``MAV_CMD_NAV_LAND`` (21) lands there.

The mission returns along the certified return path and lands, rather than ending in
``MAV_CMD_NAV_RETURN_TO_LAUNCH`` (20): RTL makes the autopilot climb to its own return altitude
(PX4 ``RTL_RETURN_ALT``, ArduPilot ``RTL_ALT``) and fly a straight line home, every UAV at
the same altitude, which no certificate covers.

Frames. ``altitude_frame="relative"`` (the default) writes every altitude above the UAV's own
home (``MAV_FRAME_GLOBAL_RELATIVE_ALT``, 3), so an error of the GPS altitude shifts the whole
mission with the home instead of eating ground clearance; ``"amsl"`` writes absolute
altitudes in the datum of ``--origin`` ALT (``MAV_FRAME_GLOBAL``, 0). Command items without a
position are in ``MAV_FRAME_MISSION`` (2). Yaw parameters are NaN ("keep the current heading";
``null`` in JSON, ``NaN`` in text), acceptance radii 0 (the vehicle's default), speeds are
ground speeds (param 1 = 1).

The per-UAV timed reference (t, x, y, z, lat, lon, alt every ``dt``) is the timeline itself:
the autopilot follows the path and the speeds, the CSV carries the exact timing for offboard
tracking and for checking a replay.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.export.formats import CSV_COLUMNS, plan_document, reference_csv, waypoints_text
from planner.export.geo import Origin, enu_to_geodetic
from planner.export.mavlink import (ITEM_FRAME, MAV_CMD_DO_CHANGE_SPEED,
                                    MAV_CMD_DO_SET_HOME, MAV_CMD_NAV_DELAY, MAV_CMD_NAV_LAND,
                                    MAV_CMD_NAV_LOITER_UNLIM, MAV_CMD_NAV_TAKEOFF,
                                    MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL,
                                    MAV_FRAME_GLOBAL_RELATIVE_ALT, MAV_FRAME_MISSION,
                                    MissionItem, checked_firmware, checked_frame,
                                    min_takeoff_altitude, speed_cap)

__all__ = ["MissionItem", "UavMission", "uav_missions", "plan_document", "waypoints_text",
           "reference_csv", "MAV_CMD_NAV_WAYPOINT", "MAV_CMD_NAV_LOITER_UNLIM",
           "MAV_CMD_NAV_TAKEOFF", "MAV_CMD_NAV_LAND", "MAV_CMD_NAV_DELAY",
           "MAV_CMD_DO_CHANGE_SPEED", "MAV_CMD_DO_SET_HOME", "MAV_FRAME_GLOBAL",
           "MAV_FRAME_GLOBAL_RELATIVE_ALT", "MAV_FRAME_MISSION", "SPEED_STEP", "MIN_SPEED",
           "CSV_COLUMNS"]

#: [m/s] a leg's speed differing from the last commanded one by more than this gets a
#: DO_CHANGE_SPEED item
SPEED_STEP = 0.01
#: [m/s] least speed commanded (a near-zero leg still gets a positive speed)
MIN_SPEED = 0.1
_SPEED_GROUND = 1  # DO_CHANGE_SPEED param 1: ground speed
_ABOVE_M = 1e-6  # [m] horizontally this close to its home, a UAV is above it
_STILL_M = 1e-9  # [m] a UAV moving less in a step is at rest
_LEG_M = 1e-3  # [m] a leg with less horizontal motion commands no speed
_CLIP_REL = 1e-5  # a leg's mean speed this close above the cap is a cruise at the cap


@dataclass(frozen=True)
class UavMission:
    """The mission of one UAV.

    Attributes
    ----------
    uav, slot : int — the UAV's index and the layout slot it holds
    home : (3,) tuple of float — planned home: latitude, longitude [deg], altitude [m, the
        datum of the origin] of its pad; the takeoff and landing items carry the same numbers
    items : tuple of MissionItem — in order (module docstring)
    t : (K + 1,) float, s; xyz : (K + 1, 3) float, m; lla : (K + 1, 3) — its timed reference
    firmware, altitude_frame : str
    takeoff_altitude : float, m — of the takeoff item, above home
    takeoff_raised : float, m — how much higher than the timeline's climb (0: not raised)
    speeds_clipped : int — legs whose mean speed was above the speed cap
    speed_cap : float, m/s
    path_steps : tuple of int — the steps of the path's corners: the start, the top of the
        climb, every waypoint, the end (the autopilot flies straight between them)
    """

    uav: int
    slot: int
    home: tuple
    items: tuple
    t: np.ndarray
    xyz: np.ndarray
    lla: np.ndarray
    firmware: str
    altitude_frame: str
    takeoff_altitude: float
    takeoff_raised: float
    speeds_clipped: int
    speed_cap: float
    path_steps: tuple = ()

    @property
    def commanded_speeds(self) -> list:
        return [it.params[1] for it in self.items if it.command == MAV_CMD_DO_CHANGE_SPEED]


def uav_missions(timeline, origin: Origin, *, firmware: str = "px4",
                 altitude_frame: str = "relative", waypoint_interval_s: float = 1.0,
                 path_tolerance_m: float | None = None) -> list:
    """The :class:`UavMission` of every UAV of ``timeline``, placed at ``origin``.

    Parameters
    ----------
    timeline : planner.export.timeline.Timeline
    origin : Origin — where the local frame's origin lies
    firmware : "px4" or "ardupilot"
    altitude_frame : "relative" (above each UAV's home) or "amsl"
    waypoint_interval_s : float, s — timeline time between two waypoints (rounded to a
        whole number of steps, at least one)
    path_tolerance_m : float, m, optional — add waypoints (at the farthest point, until none
        is farther) wherever the timeline strays farther than this from the straight
        segment between two waypoints
    """
    from planner.export.timeline import Timeline
    from planner.model import checks

    if not isinstance(timeline, Timeline):
        raise ValueError(f"timeline must be a Timeline, got {type(timeline).__name__}")
    if not isinstance(origin, Origin):
        raise ValueError(f"origin must be an Origin, got {type(origin).__name__}")
    checked_firmware(firmware)
    checked_frame(altitude_frame)
    checks.positive("waypoint_interval_s", waypoint_interval_s)
    if path_tolerance_m is not None:
        checks.positive("path_tolerance_m", path_tolerance_m)
    every = max(1, int(round(waypoint_interval_s / timeline.dt)))
    return [_uav_mission(timeline, origin, i, firmware, altitude_frame, every,
                         path_tolerance_m) for i in range(timeline.n)]


@dataclass(frozen=True)
class _Geo:
    """One UAV's positions, geodetic, with its home as the single source of its latitude and
    longitude wherever it is above the home."""

    xyz: np.ndarray
    lla: np.ndarray
    home: tuple
    above: np.ndarray
    relative: bool

    def alt(self, k: int) -> float:
        """Altitude written for step ``k`` (above home when relative)."""
        return float(self.lla[k, 2]) - (self.home[2] if self.relative else 0.0)

    def position(self, k: int) -> tuple:
        lat, lon = (self.home[0], self.home[1]) if self.above[k] else \
            (float(self.lla[k, 0]), float(self.lla[k, 1]))
        return lat, lon, self.alt(k)


def _uav_mission(timeline, origin, i: int, firmware: str, frame_name: str, every: int,
                 tol: float | None):
    p = timeline.xyz[:, i]
    h = timeline.homes[i]
    home = tuple(float(v) for v in enu_to_geodetic(origin, h))  # computed once
    lla = enu_to_geodetic(origin, p)
    above = np.linalg.norm(p[:, :2] - h[:2], axis=1) <= _ABOVE_M
    if not above[0] or not above[-1]:
        where = "start" if not above[0] else "end"
        raise ValueError(f"UAV {i} does not {where} above its home: its position at the "
                         f"timeline's {where} is {np.round(p[0 if where == 'start' else -1], 3)}"
                         f", its home {np.round(h, 3)} (a mission that does not bring every "
                         "UAV back to its pad cannot be exported)")
    geo = _Geo(p, lla, home, above, frame_name == "relative")
    k_top, k_desc = _climb_and_descent(p, above)
    frame = ITEM_FRAME[frame_name]
    items, z_takeoff, raised = _takeoff(geo, timeline, k_top, frame, firmware)
    cap = speed_cap(timeline.profile, firmware)
    marks = _marks(p, k_top, k_desc, every, timeline.dt)
    if tol is not None:
        marks = _refined(p, k_top, marks, tol)
    body, clipped = _body(geo, marks, k_top, timeline.dt, frame, cap)
    corners = sorted({0, k_top, *(k for k, _ in marks), len(p) - 1})
    land_alt = 0.0 if geo.relative else home[2]
    items += body + [MissionItem(MAV_CMD_NAV_LAND, frame,
                                 (0.0, 0.0, 0.0, math.nan, home[0], home[1], land_alt),
                                 tuple(map(float, h)))]
    return UavMission(i, int(timeline.slots[i]), home, tuple(items), timeline.t, p, lla,
                      firmware, frame_name, z_takeoff, raised, clipped, cap, tuple(corners))


def _climb_and_descent(p: np.ndarray, above: np.ndarray) -> tuple:
    """Steps of the top of the first vertical climb and of the start of the last vertical
    descent (both above the home)."""
    k_top = int(np.argmin(above)) - 1 if not above.all() else len(p) - 1
    k_desc = len(p) - int(np.argmin(above[::-1])) if not above.all() else 0
    if k_desc <= k_top:  # never leaves the vertical of its home: up, (hover,) down
        top = np.flatnonzero(p[:, 2] >= p[:, 2].max() - _STILL_M)
        k_top, k_desc = int(top[0]), int(top[-1])
    return k_top, k_desc


def _takeoff(geo: _Geo, timeline, k_top: int, frame: int, firmware: str) -> tuple:
    """NAV_DELAY (while waiting on the pad) and NAV_TAKEOFF; the takeoff altitude above home
    and how much it was raised."""
    p, dt = geo.xyz, timeline.dt
    items = []
    lifted = np.flatnonzero(p[:k_top + 1, 2] > _ABOVE_M)
    wait = int(lifted[0]) - 1 if len(lifted) else 0  # steps on the pad before the climb
    if wait > 0:
        items.append(MissionItem(MAV_CMD_NAV_DELAY, MAV_FRAME_MISSION,
                                 (wait * dt, -1.0, -1.0, -1.0, 0.0, 0.0, 0.0)))
    above_home = geo.lla[k_top, 2] - geo.home[2]
    need = min_takeoff_altitude(timeline.profile, firmware)
    raised = max(0.0, need - above_home)
    z = above_home + raised
    alt = z if geo.relative else geo.home[2] + z
    items.append(MissionItem(MAV_CMD_NAV_TAKEOFF, frame,
                             (0.0, 0.0, 0.0, math.nan, geo.home[0], geo.home[1], float(alt)),
                             (float(p[k_top, 0]), float(p[k_top, 1]),
                              float(p[k_top, 2] + raised))))
    return items, float(z), float(raised)


def _marks(p: np.ndarray, k_top: int, k_desc: int, every: int, dt: float) -> list:
    """``(step, hold_s)`` of every waypoint between the climb and the descent: one every
    ``every`` steps of motion, one at the end of every moving run, and where a position is
    held the hold time on the waypoint that starts the hold."""
    marks: dict = {}
    still = np.linalg.norm(np.diff(p[k_top:k_desc + 1], axis=0), axis=1) <= _STILL_M
    a = 0
    while a < len(still):
        b = a
        while b < len(still) and still[b] == still[a]:
            b += 1
        s0, s1 = k_top + a, k_top + b  # the run covers steps s0 -> s1
        if still[a]:
            marks[s0] = marks.get(s0, 0.0) + (s1 - s0) * dt
        else:
            for k in list(range(s0 + every, s1, every)) + [s1]:
                marks.setdefault(k, 0.0)
        a = b
    if not marks or max(marks) < k_desc:
        marks.setdefault(k_desc, 0.0)
    return sorted(marks.items())


def _refined(p: np.ndarray, k_top: int, marks: list, tol: float) -> list:
    """``marks`` with a waypoint added at the farthest step from the straight segment
    between two waypoints, until every step is within ``tol`` of its segment
    (Douglas-Peucker on the step sequence)."""
    holds = dict(marks)
    steps = sorted({k_top, *holds})
    out = [k_top] if k_top in holds else []
    stack = list(zip(steps[:-1], steps[1:]))[::-1]
    while stack:
        a, b = stack.pop()
        seg, pts = p[b] - p[a], p[a + 1:b] - p[a]
        ll = float(seg @ seg)
        if len(pts):
            s = np.clip(pts @ seg / ll, 0.0, 1.0) if ll > 0 else np.zeros(len(pts))
            off = np.linalg.norm(pts - s[:, None] * seg, axis=1)
            if off.max() > tol:
                m = a + 1 + int(np.argmax(off))
                stack += [(m, b), (a, m)]
                continue
        out.append(b)
    return [(k, holds.get(k, 0.0)) for k in out]


def _body(geo: _Geo, marks: list, k_top: int, dt: float, frame: int, cap: float) -> tuple:
    """Waypoints (with hold times) and speed changes along ``marks``; the number of legs
    whose mean horizontal speed was above ``cap``."""
    items, commanded, clipped = [], None, 0
    prev, hold_prev = k_top, 0.0
    for k, hold in marks:
        moving = (k - prev) * dt - hold_prev
        length = float(np.linalg.norm(geo.xyz[k, :2] - geo.xyz[prev, :2]))
        if k > prev and length > _LEG_M and moving > 0:
            speed = max(MIN_SPEED, length / moving)
            if speed > cap:
                clipped += speed > cap * (1 + _CLIP_REL)  # not the rounding of a cruise at it
                speed = cap
            if commanded is None or abs(speed - commanded) > SPEED_STEP:
                items.append(MissionItem(MAV_CMD_DO_CHANGE_SPEED, MAV_FRAME_MISSION,
                                         (float(_SPEED_GROUND), float(speed), -1.0, 0.0, 0.0,
                                          0.0, 0.0)))
                commanded = speed
        lat, lon, alt = geo.position(k)
        items.append(MissionItem(MAV_CMD_NAV_WAYPOINT, frame,
                                 (float(hold), 0.0, 0.0, math.nan, lat, lon, alt),
                                 tuple(map(float, geo.xyz[k]))))
        prev, hold_prev = k, hold
    return items, clipped
