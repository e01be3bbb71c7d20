"""The safety account in the compiled kernel, for one trial and one step ``pos -> new_pos``.

=====================  ===========================================
stage here             numpy counterpart
=====================  ===========================================
:func:`tally_step`     ``planner.executor.safety.tally_step``
:func:`audit_step`     ``planner.executor.audit.audit_step``
:func:`axis_step`      ``planner.executor.audit.axis_step``
=====================  ===========================================

The tally's end-of-step distances (``dist``, updated in place) are the next step's.
"""

from __future__ import annotations

import math

from numba import njit

from planner.executor.compiled.kinematics import norm
from planner.executor.compiled.layout import (ACCEL_DOWN, ACCEL_UP, ACCEL_XY, CLIMB,
                                              COLLISIONS, CONTACTS, D_COLLIDE, D_SAFE,
                                              DESCENT, DT, MAX_ACCEL, MAX_SPEED, MIN_ALT,
                                              MIN_PAIR, SPEED_XY, VIOLATIONS, Z_LOW)

__all__ = ["tally_step", "audit_step", "axis_step"]


@njit(cache=True, error_model="numpy")
def segment_min(r0x, r0y, r0z, drx, dry, drz, d0):
    """Least distance of a pair over the straight step (difference ``r0`` and distance ``d0``
    at its start, ``r0 + dr`` at its end), and its distance at the end
    (``safety._segment_min_distance``)."""
    dd = drx * drx + dry * dry + drz * drz
    d1 = norm(r0x + drx, r0y + dry, r0z + drz)
    closing = -(r0x * drx + r0y * dry + r0z * drz)
    if closing <= 0.0:  # closest at the start (s = 0)
        return d0, d1
    if closing >= dd:  # closest at the end (s = 1)
        return d1, d1
    s = closing / dd
    return norm(r0x + s * drx, r0y + s * dry, r0z + s * drz), d1


@njit(cache=True, error_model="numpy", inline="always")
def tally_step(pos, new_pos, dist, fp, tally):
    """Continuous-time pair tally: violation and collision onsets, least pair distance; and
    ``dist`` <- the pair distances at ``new_pos`` (``safety.tally_step``)."""
    counts, extremes = tally.counts, tally.extremes
    d_safe, d_coll = fp[D_SAFE], fp[D_COLLIDE]
    n = pos.shape[0]
    for i in range(n):
        for j in range(i + 1, n):
            seg, d1 = segment_min(
                pos[i, 0] - pos[j, 0], pos[i, 1] - pos[j, 1], pos[i, 2] - pos[j, 2],
                (new_pos[i, 0] - pos[i, 0]) - (new_pos[j, 0] - pos[j, 0]),
                (new_pos[i, 1] - pos[i, 1]) - (new_pos[j, 1] - pos[j, 1]),
                (new_pos[i, 2] - pos[i, 2]) - (new_pos[j, 2] - pos[j, 2]), dist[i, j])
            d0 = dist[i, j]
            if seg < d_safe and d0 >= d_safe:
                counts[VIOLATIONS] += 1
            if seg < d_coll and d0 >= d_coll:
                counts[COLLISIONS] += 1
            extremes[MIN_PAIR] = min(extremes[MIN_PAIR], seg)
            dist[i, j] = d1
            dist[j, i] = d1


@njit(cache=True, error_model="numpy", inline="always")
def audit_step(pos, new_pos, vel, new_vel, fp, tally):
    """Kinematic audit: top speed and acceleration, least altitude, ground contacts
    (``audit.audit_step``)."""
    counts, extremes = tally.counts, tally.extremes
    z_low = fp[Z_LOW]
    top_speed, top_dv = 0.0, 0.0
    for i in range(pos.shape[0]):
        top_speed = max(top_speed, norm(new_vel[i, 0], new_vel[i, 1], new_vel[i, 2]))
        top_dv = max(top_dv, norm(new_vel[i, 0] - vel[i, 0], new_vel[i, 1] - vel[i, 1],
                                  new_vel[i, 2] - vel[i, 2]))
        z0, z1 = pos[i, 2], new_pos[i, 2]
        extremes[MIN_ALT] = min(extremes[MIN_ALT], z1)
        if min(z0, z1) < z_low and z0 >= z_low:
            counts[CONTACTS] += 1
    extremes[MAX_SPEED] = max(extremes[MAX_SPEED], top_speed)
    extremes[MAX_ACCEL] = max(extremes[MAX_ACCEL], top_dv / fp[DT])


@njit(cache=True, error_model="numpy", inline="always")
def axis_step(vel, new_vel, fp, tally):
    """Per-axis extremes of the step ``vel -> new_vel``: largest ``|v_xy|``, ``v_z``,
    ``-v_z``, ``|dv_xy| / dt``, ``dv_z / dt`` and ``-dv_z / dt`` (``audit.axis_step``, in its
    order of operations: the largest over the UAVs, floored at 0, then over ``dt``)."""
    extremes = tally.extremes
    h = 0.0
    up, down = -math.inf, math.inf
    dh = 0.0
    dup, ddown = -math.inf, math.inf
    for i in range(vel.shape[0]):
        vx, vy, vz = new_vel[i, 0], new_vel[i, 1], new_vel[i, 2]
        dx, dy, dz = vx - vel[i, 0], vy - vel[i, 1], vz - vel[i, 2]
        h = max(h, math.sqrt(vx * vx + vy * vy))
        up, down = max(up, vz), min(down, vz)
        dh = max(dh, math.sqrt(dx * dx + dy * dy))
        dup, ddown = max(dup, dz), min(ddown, dz)
    dt = fp[DT]
    extremes[SPEED_XY] = max(extremes[SPEED_XY], h)
    extremes[CLIMB] = max(extremes[CLIMB], max(up, 0.0))
    extremes[DESCENT] = max(extremes[DESCENT], max(-down, 0.0))
    extremes[ACCEL_XY] = max(extremes[ACCEL_XY], dh / dt)
    extremes[ACCEL_UP] = max(extremes[ACCEL_UP], max(dup, 0.0) / dt)
    extremes[ACCEL_DOWN] = max(extremes[ACCEL_DOWN], max(-ddown, 0.0) / dt)
