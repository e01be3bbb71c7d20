"""Time scalings of straight-line references under a vehicle profile (docs/model.md §4).

Every UAV of a trial flies ``p_i(t) = s_i + beta(t) L_i`` (``L_i = g_i - s_i``) with one
scalar ``beta`` per trial (:mod:`planner.executor.reference`), so its velocity is
``beta' L_i``, its acceleration ``beta'' L_i`` and its jerk ``beta''' L_i``. A limit on each
of them becomes a limit on ``beta``'s derivatives, the tightest over the trial's lines; as
*time constants* (the reciprocal, so a zero line costs nothing):

- speed ``beta' <= 1 / tau_v`` with ``tau_v = max_i max(|L_xy| / v_xy, L_z^+ / v_up,
  L_z^- / v_down)`` (``beta' >= 0``, so a climbing line climbs and a descending one
  descends);
- acceleration ``-1 / tau_brake <= beta'' <= 1 / tau_accel``. While ``beta`` speeds up
  (``beta'' > 0``) a climbing line accelerates upward (bound ``a_up``) and a descending one
  downward (``a_down``); while it slows down, the other way round::

      tau_accel = max_i max(|L_xy| / a_xy, L_z^+ / a_up,   L_z^- / a_down)
      tau_brake = max_i max(|L_xy| / a_xy, L_z^+ / a_down, L_z^- / a_up)

- jerk ``|beta'''| <= 1 / tau_jerk``, ``tau_jerk = max_i |L_i| / jerk`` (the bound on the 3-D
  norm of the jerk, so on every axis as well).

An isotropic profile uses the norms: ``tau_v = max_i |L_i| / v_xy``, ``tau_accel = tau_brake
= max_i |L_i| / a_xy``.

Two scalings of ``beta`` from 0 to 1, both with synchronised arrival (one ``beta`` per trial):

- :func:`trapezoid_progress` (no jerk limit): the discrete trapezoid of the isotropic
  reference with a ramp up of ``q_accel`` and a ramp down of ``q_brake`` per step,
  ``c_j = min(j q_accel, (K + 1 - j) q_brake, c_max)``; each step changes ``c`` by at most
  ``q_accel`` up and ``q_brake`` down (a minimum of such sequences is one);
- :func:`jerk_progress`: the time-optimal rest-to-rest S-curve (constant jerk, constant
  acceleration, constant speed segments) in continuous time, stretched to a whole number of
  steps and sampled on the grid. Stretching by ``s >= 1`` divides the speed by ``s``, the
  acceleration by ``s^2`` and the jerk by ``s^3``. On the grid each step's velocity is the
  mean of ``beta'`` over the step, the change between two steps the mean of ``beta''`` over
  a window of two steps, and so on, so each finite difference of the samples lies in the same
  interval as the continuous derivative (extended by rest before 0 and after the end).
"""

from __future__ import annotations

import numpy as np

__all__ = ["stroke_sum", "time_constants", "trapezoid_progress", "jerk_progress", "s_curve"]

_BISECTIONS = 80  # halvings of the peak speed: far below rounding (2^-80)


def _ramp_sum(n, q, v):
    """``sum_{j=1..n} min(j q, v)`` (closed form), elementwise."""
    m = np.minimum(n, np.floor(v / q))
    return q * m * (m + 1.0) / 2.0 + (n - m) * v


def stroke_sum(k, q_accel, q_brake, v):
    """``sum_{j=1..k} min(j q_accel, (k + 1 - j) q_brake, v)`` elementwise: the first
    ``floor((k + 1) q_brake / (q_accel + q_brake))`` steps are on the ramp up, the others on
    the ramp down (the same sum as :func:`planner.bounds.per_axis.stroke_sum`, which the
    executor may not import)."""
    j0 = np.minimum(np.floor((k + 1.0) * q_brake / (q_accel + q_brake)), k)
    return _ramp_sum(j0, q_accel, v) + _ramp_sum(k - j0, q_brake, v)


def time_constants(lines: np.ndarray, profile) -> tuple[np.ndarray, ...]:
    """``(tau_v, tau_accel, tau_brake, tau_jerk)``, each ``(batch,)`` [s, s^2, s^2, s^3], of
    lines ``(batch, n, 3)`` under ``profile`` (module docstring); ``tau_jerk`` is 0 without
    a jerk limit."""
    norm = np.linalg.norm(lines, axis=-1)
    if profile.isotropic:
        longest = norm.max(axis=1, initial=0.0)
        tv, ta = longest / profile.v_xy, longest / profile.a_xy
        tb = ta
    else:
        xy = np.hypot(lines[..., 0], lines[..., 1])
        up, down = np.maximum(lines[..., 2], 0.0), np.maximum(-lines[..., 2], 0.0)
        tv = np.maximum.reduce([xy / profile.v_xy, up / profile.v_up,
                                down / profile.v_down]).max(axis=1, initial=0.0)
        ta = np.maximum.reduce([xy / profile.a_xy, up / profile.a_up,
                                down / profile.a_down]).max(axis=1, initial=0.0)
        tb = np.maximum.reduce([xy / profile.a_xy, up / profile.a_down,
                                down / profile.a_up]).max(axis=1, initial=0.0)
    tj = (norm.max(axis=1, initial=0.0) / profile.jerk if profile.jerk is not None
          else np.zeros(len(lines)))
    return tv, ta, tb, tj


def trapezoid_progress(tau_v, tau_accel, tau_brake, *, dt: float, speed_fraction: float,
                       accel_fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """``(progress (batch, K + 1), steps (batch,))`` of the discrete asymmetric trapezoid:
    ``beta`` rate up to ``speed_fraction / tau_v``, change per step up to ``accel_fraction
    dt / tau_accel`` (speeding up) and ``accel_fraction dt / tau_brake`` (slowing down);
    ``K`` is the least number of steps whose run covers ``beta = 1``, and the step speeds are
    scaled by ``1 / (dt sum_j c_j) <= 1`` to end on it exactly."""
    tau_v, tau_accel, tau_brake = (np.asarray(x, dtype=float) for x in
                                   (tau_v, tau_accel, tau_brake))
    moving = tau_v > 0  # a trial of zero lines: no steps, beta = 1 at once
    c_max = speed_fraction / np.where(moving, tau_v, 1.0)
    qa = accel_fraction * dt / np.where(moving, tau_accel, 1.0)
    qb = accel_fraction * dt / np.where(moving, tau_brake, 1.0)
    need = np.where(moving, 1.0 - 1e-12, 0.0)
    hi = np.ceil(need / (c_max * dt)) + np.ceil(c_max / qa) + np.ceil(c_max / qb) + 2.0
    hi = np.where(moving, hi, 0.0)
    lo = np.zeros_like(hi)
    while np.any(hi > lo):  # least K with dt S(K) >= 1 (S nondecreasing in K)
        mid = np.floor((lo + hi) / 2.0)
        ok = dt * stroke_sum(mid, qa, qb, c_max) >= need
        hi, lo = np.where(ok, mid, hi), np.where(ok, lo, mid + 1.0)
    steps = hi.astype(np.int64)
    kmax = int(steps.max(initial=0))
    j = np.arange(1, kmax + 1, dtype=float)[None, :]
    k = steps[:, None].astype(float)
    caps = np.minimum(np.minimum(j * qa[:, None], (k + 1 - j) * qb[:, None]), c_max[:, None])
    caps = np.maximum(caps, 0.0)  # 0 beyond each trial's K
    total = caps.sum(axis=1, keepdims=True)
    cum = np.concatenate([np.zeros((len(steps), 1)), np.cumsum(caps, axis=1)], axis=1)
    progress = np.minimum(np.where(total > 0, cum / np.where(total > 0, total, 1.0), 1.0), 1.0)
    progress = np.where(np.arange(kmax + 1)[None, :] >= steps[:, None], 1.0, progress)
    return progress, steps


def _phase(v, accel, jerk):
    """``(t1, a_peak, duration, distance)`` of the fastest rise from rest to speed ``v`` with
    acceleration ``<= accel`` and jerk ``<= jerk`` (a jerk ramp of ``t1``, constant
    ``a_peak``, a jerk ramp down); the speed rises point-symmetrically about the middle, so
    the distance is ``v duration / 2``."""
    t1 = np.minimum(accel / jerk, np.sqrt(v / jerk))
    a_peak = jerk * t1
    duration = np.where(v > 0, v / np.where(a_peak > 0, a_peak, 1.0) + t1, 0.0)
    return t1, a_peak, duration, 0.5 * v * duration


def _rise(t, v, jerk, t1, a_peak, duration):
    """Distance covered ``t`` into a rise of :func:`_phase` (``0 <= t <= duration``)."""
    def first_half(u):
        u1 = np.minimum(u, t1)
        u2 = np.maximum(u - t1, 0.0)
        return jerk * u1**3 / 6.0 + 0.5 * jerk * t1**2 * u2 + 0.5 * a_peak * u2**2

    half = 0.5 * duration
    rest = np.maximum(duration - t, 0.0)  # x(t) = d - v (T - t) + x(T - t) past the middle
    return np.where(t <= half, first_half(np.minimum(t, half)),
                    0.5 * v * duration - v * rest + first_half(np.minimum(rest, half)))


def s_curve(v_max, a_accel, a_brake, jerk):
    """The time-optimal rest-to-rest S-curve over distance 1 (elementwise over ``(batch,)``
    limits): ``(duration, position)`` where ``position(t)`` maps times ``(batch, k)`` to
    ``beta``. The peak speed is ``v_max`` if the two rises fit in the distance, else the one
    at which they exactly fill it (bisection: the rises' distance grows with the speed)."""
    v_max, a_accel, a_brake, jerk = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in
                                                          (v_max, a_accel, a_brake, jerk)))

    def rises(v):
        return _phase(v, a_accel, jerk)[3] + _phase(v, a_brake, jerk)[3]

    lo, hi = np.zeros_like(v_max), v_max.copy()
    fits = rises(v_max) <= 1.0
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        ok = rises(mid) <= 1.0
        lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
    v = np.where(fits, v_max, lo)
    up, down = _phase(v, a_accel, jerk), _phase(v, a_brake, jerk)
    cruise = np.maximum(1.0 - up[3] - down[3], 0.0) / v
    duration = up[2] + cruise + down[2]

    def position(t):
        t = np.clip(t, 0.0, duration[:, None])
        col = (lambda x: x[:, None])
        t_up, t_end_cruise = col(up[2]), col(up[2] + cruise)
        rise_up = _rise(np.minimum(t, t_up), col(v), col(jerk), col(up[0]), col(up[1]), t_up)
        t_left = np.maximum(col(duration) - t, 0.0)
        rise_down = _rise(np.minimum(t_left, col(down[2])), col(v), col(jerk), col(down[0]),
                          col(down[1]), col(down[2]))
        along = np.where(t <= t_up, rise_up, col(up[3]) + col(v) * (t - t_up))
        return np.clip(np.where(t <= t_end_cruise, along, 1.0 - rise_down), 0.0, 1.0)

    return duration, position


def jerk_progress(tau_v, tau_accel, tau_brake, tau_jerk, *, dt: float, speed_fraction: float,
                  accel_fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """``(progress (batch, K + 1), steps (batch,))`` of the jerk-limited scaling: the
    :func:`s_curve` under ``speed_fraction / tau_v``, ``accel_fraction / tau_accel``,
    ``accel_fraction / tau_brake`` and the jerk ``1 / tau_jerk``, stretched to
    ``K = ceil(T / dt)`` steps and sampled at ``k dt`` (module docstring)."""
    tau_v, tau_accel, tau_brake, tau_jerk = (np.asarray(x, dtype=float) for x in
                                             (tau_v, tau_accel, tau_brake, tau_jerk))
    moving = tau_v > 0
    one = (lambda x: np.where(moving, x, 1.0))
    duration, position = s_curve(speed_fraction / one(tau_v), accel_fraction / one(tau_accel),
                                 accel_fraction / one(tau_brake), 1.0 / one(tau_jerk))
    steps = np.where(moving, np.ceil(duration / dt), 0).astype(np.int64)  # stretch s >= 1
    steps = np.where(moving, np.maximum(steps, 1), 0)
    kmax = int(steps.max(initial=0))
    k = np.arange(kmax + 1, dtype=float)[None, :]
    t = k / np.maximum(steps[:, None], 1) * duration[:, None]  # the stretched grid
    progress = np.maximum.accumulate(position(t), axis=1)  # monotone against rounding
    progress = np.where(k >= steps[:, None], 1.0, progress)
    progress[:, 0] = np.where(steps > 0, 0.0, 1.0)
    return progress, steps
