"""Kinematic audit of a run: what the vehicles actually did, step by step (docs/model.md §3).

The executor integrates ``x_{t+1} = x_t + v_{t+1} dt`` exactly, so the velocity of a step is
its displacement over ``dt`` and its acceleration is ``(v_{t+1} - v_t) / dt``; the audit reads
those and the altitudes, every UAV and every step, and keeps per-trial extremes. Nothing here
feeds back into the flight: it is the record a reviewer checks the limits against.

With a vehicle profile (``Scenario.vehicle``) it also keeps the per-axis extremes the
profile limits (:class:`AxisTally`): horizontal speed ``|v_xy|``, climb ``max v_z``, descent
``max -v_z``, horizontal acceleration ``|dv_xy| / dt`` and upward and downward acceleration
``max(+-dv_z) / dt``; :func:`axis_rows` sets them against the limits. They are read from the
flown states, never from the limiter, and :func:`trajectory_axes` computes the same from a
recorded trajectory alone. Without a vehicle (the paper's default) nothing more is computed,
so that path costs what it did.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.model.scenario import Scenario

__all__ = ["KinematicTally", "AxisTally", "AXES", "start_audit", "audit_step", "axis_step",
           "trajectory_axes", "axis_rows", "axis_report", "axis_lines"]

#: The per-axis quantities: ``(AxisTally field, what, unit, VehicleProfile limit)``.
AXES = (("speed_xy", "horizontal speed", "m/s", "v_xy"),
        ("climb", "climb speed", "m/s", "v_up"),
        ("descent", "descent speed", "m/s", "v_down"),
        ("accel_xy", "horizontal acceleration", "m/s^2", "a_xy"),
        ("accel_up", "upward acceleration", "m/s^2", "a_up"),
        ("accel_down", "downward acceleration", "m/s^2", "a_down"))


@dataclass(frozen=True)
class AxisTally:
    """Per-trial per-axis extremes so far, ``(batch,)`` each (0 where never positive).

    Attributes
    ----------
    speed_xy : m/s — largest ``|v_xy|``
    climb, descent : m/s — largest ``v_z`` and ``-v_z``
    accel_xy : m/s^2 — largest ``|v_xy,t+1 - v_xy,t| / dt``
    accel_up, accel_down : m/s^2 — largest ``(v_z,t+1 - v_z,t) / dt`` and its negative
    """

    speed_xy: np.ndarray
    climb: np.ndarray
    descent: np.ndarray
    accel_xy: np.ndarray
    accel_up: np.ndarray
    accel_down: np.ndarray

    def to_dict(self) -> dict:
        """Per-trial extremes as lists, keyed by field."""
        return {f: np.asarray(getattr(self, f)).tolist() for f, *_ in AXES}


@dataclass(frozen=True)
class KinematicTally:
    """Per-trial extremes so far, ``(batch,)`` each.

    Attributes
    ----------
    max_speed : float, m/s — largest ``|v_{t+1}|``
    max_accel : float, m/s^2 — largest ``|v_{t+1} - v_t| / dt``
    min_altitude : float, m — lowest ``z`` at the end of any step (or at the start)
    ground_contacts : int — onsets of a UAV below ``ground_clearance`` (continuous time: a
        straight step whose lower end is below it and whose start is not)
    axes : AxisTally or None — the per-axis extremes, kept when the scenario has a vehicle
    """

    max_speed: np.ndarray
    max_accel: np.ndarray
    min_altitude: np.ndarray
    ground_contacts: np.ndarray
    axes: AxisTally | None = None


def start_audit(pos: np.ndarray, scenario: Scenario) -> KinematicTally:
    """The audit at ``t = 0`` for UAVs at rest at ``pos`` ``(batch, n, 3)``."""
    batch = pos.shape[0]
    z = pos[..., 2]
    return KinematicTally(
        max_speed=np.zeros(batch), max_accel=np.zeros(batch), min_altitude=z.min(axis=1),
        ground_contacts=np.sum(z < scenario.clearance, axis=1),
        axes=None if scenario.vehicle is None else AxisTally(*np.zeros((len(AXES), batch))))


def audit_step(tally: KinematicTally, p0: np.ndarray, p1: np.ndarray, v0: np.ndarray,
               v1: np.ndarray, scenario: Scenario) -> KinematicTally:
    """The audit after the step ``(p0, v0) -> (p1, v1)`` ``(batch, n, 3)``."""
    speed = np.linalg.norm(v1, axis=-1).max(axis=1)
    accel = np.linalg.norm(v1 - v0, axis=-1).max(axis=1) / scenario.dt
    z0, z1 = p0[..., 2], p1[..., 2]
    low = scenario.clearance
    onset = (np.minimum(z0, z1) < low) & (z0 >= low)
    return KinematicTally(
        max_speed=np.maximum(tally.max_speed, speed),
        max_accel=np.maximum(tally.max_accel, accel),
        min_altitude=np.minimum(tally.min_altitude, z1.min(axis=1)),
        ground_contacts=tally.ground_contacts + onset.sum(axis=1),
        axes=None if tally.axes is None else axis_step(tally.axes, v0, v1, scenario.dt))


def _extremes(v0: np.ndarray, v1: np.ndarray, dt: float) -> list[np.ndarray]:
    """The six per-axis maxima over the UAVs (axis -2) of steps ``v0 -> v1`` ``(..., n, 3)``,
    each ``v0.shape[:-2]``, in the order of :data:`AXES`."""
    dv = v1 - v0
    return [np.linalg.norm(v1[..., :2], axis=-1).max(axis=-1),
            np.maximum(v1[..., 2].max(axis=-1), 0.0), np.maximum(-v1[..., 2].min(axis=-1), 0.0),
            np.linalg.norm(dv[..., :2], axis=-1).max(axis=-1) / dt,
            np.maximum(dv[..., 2].max(axis=-1), 0.0) / dt,
            np.maximum(-dv[..., 2].min(axis=-1), 0.0) / dt]


def axis_step(axes: AxisTally, v0: np.ndarray, v1: np.ndarray, dt: float) -> AxisTally:
    """The per-axis extremes after the step ``v0 -> v1`` ``(batch, n, 3)`` [m/s]."""
    return AxisTally(*(np.maximum(old, new) for old, new in
                       zip((getattr(axes, f) for f, *_ in AXES), _extremes(v0, v1, dt))))


def trajectory_axes(positions, dt: float, start_velocity=None) -> AxisTally:
    """The per-axis extremes of a recorded trajectory ``(steps + 1, batch, n, 3)`` [m] alone:
    step velocities ``np.diff(positions) / dt``, accelerations their differences over ``dt``,
    the first from ``start_velocity`` ``(batch, n, 3)`` (default: at rest)."""
    pos = np.asarray(positions, dtype=float)
    vel = np.diff(pos, axis=0) / dt
    v0 = np.zeros_like(pos[0]) if start_velocity is None else np.asarray(start_velocity, float)
    before = np.concatenate([v0[None], vel[:-1]])
    return AxisTally(*(np.max(e, axis=0, initial=0.0) for e in _extremes(before, vel, dt)))


def axis_rows(axes: AxisTally, profile) -> list[dict]:
    """The audit against ``profile`` (a :class:`~planner.model.vehicle.VehicleProfile`): per
    quantity of :data:`AXES` the worst trial's maximum, the limit and whether it holds (within
    a relative 1e-9 of float slack)."""
    rows = []
    for field, what, unit, limit in AXES:
        worst, bound = float(np.max(getattr(axes, field))), float(getattr(profile, limit))
        rows.append({"quantity": what, "max": worst, "limit": bound, "unit": unit,
                     "parameter": limit, "within": worst <= bound * (1 + 1e-9)})
    return rows


def axis_report(result) -> dict | None:
    """The per-axis audit of a run (a :class:`~planner.executor.result.RunResult`) against
    its scenario's vehicle, JSON-ready: ``{"vehicle": name, "rows": axis_rows(...)}``;
    ``rows`` ``None`` (with a ``note``) where the flight kept no per-axis extremes; ``None``
    without a vehicle."""
    sc = result.scenario
    if sc.vehicle is None:
        return None
    if result.axis_audit is None:
        return {"vehicle": sc.vehicle.name, "rows": None,
                "note": "this flight path keeps no per-axis extremes"}
    return {"vehicle": sc.vehicle.name, "rows": axis_rows(result.axis_audit, sc.profile)}


def axis_lines(report: dict | None, label: str = "") -> list[str]:
    """:func:`axis_report` as text, one line per quantity (nothing without a report)."""
    if report is None:
        return []
    head = f"kinematic audit{' of ' + label if label else ''} against vehicle " \
           f"{report['vehicle']!r} (worst trial):"
    if report["rows"] is None:
        return [f"{head} not available: {report['note']}"]
    return [head] + [f"  {r['quantity']:24s} {r['max']:9.4f} {'<=' if r['within'] else '> '} "
                     f"{r['limit']:g} {r['unit']} ({r['parameter']})"
                     + ("" if r["within"] else "  ABOVE THE LIMIT") for r in report["rows"]]
