"""Per-axis vehicle limits in the limiter (docs/model.md §3.2-3.3): the clamp onto a
:class:`~planner.model.vehicle.VehicleProfile`'s limits and the braking rate of a direction.

A per-axis profile bounds the horizontal part and the vertical part of a velocity and of its
change separately::

    V = { v : |v_xy| <= v_xy,        -v_down <= v_z <= v_up }            speeds
    A = { a : |a_xy| <= a_xy,        -a_down <= a_z <= a_up }            accelerations

both cylinders (convex, holding 0). The limiter's step must keep ``v_{t+1} in V`` and
``v_{t+1} - v_t in A dt``.

Clamp (:func:`clamp_per_axis`): the Euclidean projection of ``v* - v_t`` onto ``A dt``, then
of ``v_t + dv`` onto ``V``. Both projections act on the horizontal part (radial scaling onto a
disk) and the vertical part (clipping to an interval) separately. If ``v_t in V`` the second
projection keeps the first's bound: horizontally the projection onto a disk is
non-expansive and fixes ``v_t,xy``, so the change shrinks in norm; vertically the clip moves
``v_z`` toward ``v_t,z``, so the change keeps its sign and shrinks, staying in an interval
that holds 0.

Braking rate (:func:`brake_rate`): braking in line along a unit direction ``e`` at rate
``b`` changes the velocity by ``-b dt e`` per step, horizontally ``b dt |e_xy|`` and
vertically ``-b dt e_z``; braking a climb (``e_z > 0``) needs downward acceleration, a
descent upward. The largest ``b`` the limits admit is
``b(e) = min(a_xy / |e_xy|, a_opp / |e_z|)`` (``a_opp = a_down`` if ``e_z > 0``, else
``a_up``; a term with a zero denominator drops out). ``b(e) >= min(a_xy, a_up, a_down)``
(:func:`brake_floor`), the rate used for ``v = 0``.
"""

from __future__ import annotations

import numpy as np

from planner.model.vehicle import VehicleProfile

__all__ = ["brake_rate", "brake_floor", "clamp_per_axis", "within_per_axis"]


def brake_floor(profile: VehicleProfile) -> float:
    """[m/s^2] The least braking rate of any direction: ``min(a_xy, a_up, a_down)``."""
    return float(min(profile.a_xy, profile.a_up, profile.a_down))


def brake_rate(v: np.ndarray, profile: VehicleProfile) -> np.ndarray:
    """``b(v/|v|)`` [m/s^2] ``(...)`` of velocities ``v`` ``(..., 3)``: the largest rate of
    braking in line along ``v`` within the profile's acceleration limits (module docstring);
    :func:`brake_floor` where ``v = 0``."""
    speed = np.linalg.norm(v, axis=-1)
    h = np.hypot(v[..., 0], v[..., 1])
    vz = v[..., 2]
    a_opp = np.where(vz > 0, profile.a_down, profile.a_up)
    with np.errstate(divide="ignore", invalid="ignore"):
        b_xy = np.where(h > 0, profile.a_xy * speed / np.where(h > 0, h, 1.0), np.inf)
        b_z = np.where(vz != 0, a_opp * speed / np.where(vz != 0, np.abs(vz), 1.0), np.inf)
    b = np.minimum(b_xy, b_z)
    return np.where(speed > 0, b, brake_floor(profile))


def _project_disk_interval(x: np.ndarray, radius: float, low: float, high: float):
    """``x`` ``(..., 3)`` projected onto the cylinder ``|x_xy| <= radius``,
    ``low <= x_z <= high``."""
    h = np.hypot(x[..., 0], x[..., 1])
    k = np.minimum(1.0, radius / np.maximum(h, 1e-300))
    return np.stack([x[..., 0] * k, x[..., 1] * k, np.clip(x[..., 2], low, high)], axis=-1)


def clamp_per_axis(v: np.ndarray, v_desired: np.ndarray, profile: VehicleProfile,
                   dt: float) -> np.ndarray:
    """Clamp the velocity change ``v_desired - v`` onto ``A dt`` and then the velocity onto
    ``V`` (module docstring: both bounds hold when ``v in V``)."""
    p = profile
    dv = _project_disk_interval(v_desired - v, p.a_xy * dt, -p.a_down * dt, p.a_up * dt)
    return _project_disk_interval(v + dv, p.v_xy, -p.v_down, p.v_up)


def within_per_axis(x: np.ndarray, *, radius: float, low: float, high: float,
                    slack: float = 1e-12) -> np.ndarray:
    """``(...)`` bool: ``x`` ``(..., 3)`` lies in the cylinder ``|x_xy| <= radius``,
    ``low <= x_z <= high``, each bound widened by the relative ``slack``."""
    h = np.hypot(x[..., 0], x[..., 1])
    up = 1 + slack
    return (h <= radius * up) & (x[..., 2] <= high * up) & (x[..., 2] >= low * up)
