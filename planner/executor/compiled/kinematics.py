"""Kinematics of the compiled kernel: the scalar helpers of :mod:`planner.executor.limiter` and
:mod:`planner.executor.axes` for one UAV or one pair (braking length, stop speed, the
a_max / v_max clamp and the per-axis clamp, the braking rate of a direction, corridors and
the least distance of two segments), called by the stages of
:mod:`planner.executor.compiled.law` and :mod:`planner.executor.compiled.limiter`. The ones
that take arrays are inlined into their callers by numba; the purely scalar ones are left to
LLVM (see :mod:`planner.executor.compiled.hybrid`).
"""

from __future__ import annotations

import math

from numba import njit

__all__ = ["norm", "braking_length", "stop_speed", "clamp", "clamp_axes", "within_axes",
           "brake_rate", "brake_of", "candidate_corridor", "segment_distance", "conflict"]


@njit(cache=True, error_model="numpy")
def norm(x, y, z):
    return math.sqrt(x * x + y * y + z * z)


@njit(cache=True, error_model="numpy")
def braking_length(s, brake, dt):
    """:func:`planner.executor.limiter.braking_length`."""
    q = brake * dt
    m = math.floor(s / q * (1 + 1e-12))
    return dt * (m * s - q * m * (m + 1) / 2)


@njit(cache=True, error_model="numpy")
def stop_speed(d, brake, dt):
    """:func:`planner.executor.limiter.stop_speed`."""
    d = max(d, 0.0)
    q = brake * dt
    m = math.floor(math.sqrt(0.25 + 2.0 * d / (q * dt)) - 0.5)
    if dt * q * m * (m + 1) / 2 > d:
        m -= 1
    return (d / dt + q * m * (m + 1) / 2) / (m + 1)


@njit(cache=True, error_model="numpy")
def clamp(vx, vy, vz, wx, wy, wz, a_max, v_max, dt):
    """:func:`planner.executor.limiter.clamp_velocity` of ``v`` toward ``w``."""
    dx, dy, dz = wx - vx, wy - vy, wz - vz
    k = min(1.0, a_max * dt / max(norm(dx, dy, dz), 1e-300))
    ox, oy, oz = vx + dx * k, vy + dy * k, vz + dz * k
    k = min(1.0, v_max / max(norm(ox, oy, oz), 1e-300))
    return ox * k, oy * k, oz * k


@njit(cache=True, error_model="numpy")
def clamp_axes(vx, vy, vz, wx, wy, wz, a_xy, a_up, a_down, v_xy, v_up, v_down, dt):
    """:func:`planner.executor.axes.clamp_per_axis` of ``v`` toward ``w``."""
    dx, dy, dz = wx - vx, wy - vy, wz - vz
    k = min(1.0, a_xy * dt / max(math.hypot(dx, dy), 1e-300))
    dz = min(max(dz, -a_down * dt), a_up * dt)
    ox, oy, oz = vx + dx * k, vy + dy * k, vz + dz
    k = min(1.0, v_xy / max(math.hypot(ox, oy), 1e-300))
    return ox * k, oy * k, min(max(oz, -v_down), v_up)


@njit(cache=True, error_model="numpy", inline="always")
def within_axes(x, y, z, radius, low, high):
    """:func:`planner.executor.axes.within_per_axis` (relative slack 1e-12)."""
    up = 1 + 1e-12
    return math.hypot(x, y) <= radius * up and z <= high * up and z >= low * up


@njit(cache=True, error_model="numpy")
def brake_rate(vx, vy, vz, a_xy, a_up, a_down):
    """:func:`planner.executor.axes.brake_rate` of the velocity ``v``."""
    s = norm(vx, vy, vz)
    if not s > 0:
        return min(a_xy, min(a_up, a_down))
    h = math.hypot(vx, vy)
    b = math.inf
    if h > 0:
        b = a_xy * s / h
    if vz != 0:
        a_opp = a_down if vz > 0 else a_up
        b = min(b, a_opp * s / abs(vz))
    return b


@njit(cache=True, error_model="numpy")
def brake_of(vx, vy, vz, iso, a_max, a_up, a_down):
    """The rate of braking in line from ``v``: ``a_max`` if ``iso``, else :func:`brake_rate`
    (:func:`planner.executor.limiter._brake`)."""
    if iso:
        return a_max
    return brake_rate(vx, vy, vz, a_max, a_up, a_down)


@njit(cache=True, error_model="numpy", inline="always")
def candidate_corridor(c, u, i, brake, dt):
    """``u[i]`` <- the corridor vector of candidate ``c[i]`` (one step, then braking at
    ``brake``); returns its length (:func:`planner.executor.limiter._candidate_corridor`)."""
    cl = norm(c[i, 0], c[i, 1], c[i, 2])
    length = cl * dt + braking_length(cl, brake, dt)
    k = length / max(cl, 1e-300)
    u[i, 0], u[i, 1], u[i, 2] = c[i, 0] * k, c[i, 1] * k, c[i, 2] * k
    return length


@njit(cache=True, error_model="numpy", inline="always")
def segment_distance(p, i, u, q, j, w):
    """Least distance between segments ``p[i] + s u[i]`` and ``q[j] + t w[j]``
    (:func:`planner.executor.limiter.segment_distance_pairs`)."""
    rx, ry, rz = p[i, 0] - q[j, 0], p[i, 1] - q[j, 1], p[i, 2] - q[j, 2]
    ux, uy, uz = u[i, 0], u[i, 1], u[i, 2]
    wx, wy, wz = w[j, 0], w[j, 1], w[j, 2]
    a = ux * ux + uy * uy + uz * uz
    e = wx * wx + wy * wy + wz * wz
    b = ux * wx + uy * wy + uz * wz
    c = ux * rx + uy * ry + uz * rz
    f = wx * rx + wy * ry + wz * rz
    tiny = 1e-18
    a_ok, e_ok = a > tiny, e > tiny
    a_s = a if a_ok else 1.0
    e_s = e if e_ok else 1.0
    denom = a * e - b * b
    if denom > 1e-12 * a * e + tiny:
        s = min(max((b * f - c * e) / (denom if denom > 0 else 1.0), 0.0), 1.0)
    else:
        s = 0.0
    t = (b * s + f) / e_s
    if t < 0.0:
        s = min(max(-c / a_s, 0.0), 1.0)
    elif t > 1.0:
        s = min(max((b - c) / a_s, 0.0), 1.0)
    t = min(max(t, 0.0), 1.0)
    if not a_ok:
        s = 0.0
        t = min(max(f / e_s, 0.0), 1.0) if e_ok else 0.0
    elif not e_ok:
        t = 0.0
        s = min(max(-c / a_s, 0.0), 1.0)
    return norm(rx + s * ux - t * wx, ry + s * uy - t * wy, rz + s * uz - t * wz)


@njit(cache=True, error_model="numpy", inline="always")
def conflict(pos, i, ui, j, u_other, w, need):
    """Corridor ``ui[i]`` comes within ``need`` of ``j``'s chosen corridor ``u_other[j]`` or
    its current one ``w[j]`` (:func:`planner.executor.limiter._pair_conflicts`)."""
    return (segment_distance(pos, i, ui, pos, j, u_other) < need
            or segment_distance(pos, i, ui, pos, j, w) < need)
