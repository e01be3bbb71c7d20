"""The final limiter in the compiled kernel: :func:`planner.executor.limiter.limit_velocity` for
one trial, stage by stage.

=========================  =====================================================
stage here                 numpy counterpart (``planner.executor.limiter``)
=========================  =====================================================
:func:`land_ok`            ``landing``'s limits test
:func:`arrival_landing`    ``arrival_guard``, ``landing``
:func:`clamp_one`          ``_clamp`` (``clamp_velocity`` or ``axes.clamp_per_axis``)
:func:`candidates`         ``limit_velocity``: hover hold, ``_clamp``, ``_brake``,
                           ``_candidate_corridor``, ``_clears_ground``, in-line brake
:func:`current_corridors`  ``limit_velocity``: ``w``, and ``_reach``
:func:`near_pairs`         ``_near_pairs``, ``_conflicts``
:func:`slide_retry`        ``_slide`` and the second try of ``limit_velocity``
:func:`safety_filter`      the ``filtered`` branch of ``limit_velocity``
:func:`limit_velocity`     ``limit_velocity``
=========================  =====================================================

The vehicle profile's kind (``ip[ISOTROPIC]``) selects the point mass's arithmetic or the
per-axis one in each stage, as the numpy stages branch on ``profile.isotropic``.

The safety filter visits each unordered pair once: the candidate corridors' distance is
symmetric, and a triangle-inequality bound skips the pairs whose corridors are too far apart
to conflict.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from planner.executor.compiled.kinematics import (brake_of, braking_length,
                                                  candidate_corridor, clamp, clamp_axes,
                                                  conflict, norm, segment_distance,
                                                  stop_speed, within_axes)
from planner.executor.compiled.layout import (A_BOUND, A_DOWN, A_MAX, A_UP, ARRIVE_BRAKE,
                                              ARRIVE_FRACTION, ARRIVE_SPEED, ARRIVE_TOL,
                                              B_FLOOR, D_SAFE, DT, FILTERED, ISOTROPIC, NEED,
                                              V_BOUND, V_DOWN, V_MAX, V_UP, Z_LOW)

__all__ = ["LimitWork", "limit_work", "limit_velocity"]

#: The candidates: c (velocity), u (its corridor), f (the in-line brake) (n, 3); u_len,
#: speed, brake (the rate of braking in line from v_t) (n,) float; accept (n,) bool.
Candidates = namedtuple("Candidates", "c u f u_len speed brake accept")
#: The safety filter per UAV: w (current corridor, n, 3), w_len, reach (n,) float; bad,
#: first, retry (n,) bool.
Filter = namedtuple("Filter", "w w_len reach bad first retry")
#: The near pairs: pair_i, pair_j (P,) int64; hit_ij, hit_ji (P,) bool.
NearPairs = namedtuple("NearPairs", "pair_i pair_j hit_ij hit_ji")
#: The second try: c2, u2, v2, u_other (n, 3); ok2 (n,) bool.
SecondTry = namedtuple("SecondTry", "c2 u2 v2 u_other ok2")
#: The limiter's per-step arrays of one trial, and new_vel (n, 3), its result.
LimitWork = namedtuple("LimitWork", "cand filt near second new_vel")


@njit(cache=True, error_model="numpy", inline="always")
def limit_work(n):
    """The :class:`LimitWork` arrays of ``n`` UAVs."""
    p = max(n * (n - 1) // 2, 1)
    cand = Candidates(np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty(n),
                      np.empty(n), np.empty(n), np.zeros(n, np.bool_))
    filt = Filter(np.empty((n, 3)), np.empty(n), np.empty(n), np.zeros(n, np.bool_),
                  np.zeros(n, np.bool_), np.zeros(n, np.bool_))
    near = NearPairs(np.empty(p, np.int64), np.empty(p, np.int64), np.zeros(p, np.bool_),
                     np.zeros(p, np.bool_))
    second = SecondTry(np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)),
                       np.zeros(n, np.bool_))
    return LimitWork(cand, filt, near, second, np.empty((n, 3)))


@njit(cache=True, error_model="numpy", inline="always")
def land_ok(ux, uy, uz, ox, oy, oz, fp, iso):
    """The landing step ``u`` from the velocity ``o`` and the stop after it are within the
    limits: ``|u - o|``, ``|u| <= a_max dt`` if ``iso``, else ``u - o`` and ``-u`` within the
    acceleration limits times ``dt`` and ``u`` within the speed limits
    (``limiter.landing``)."""
    dt, a_xy = fp[DT], fp[A_MAX]
    if iso:
        land_step = a_xy * dt * (1 + 1e-12)
        return norm(ux - ox, uy - oy, uz - oz) <= land_step and norm(ux, uy, uz) <= land_step
    r, low, high = a_xy * dt, -fp[A_DOWN] * dt, fp[A_UP] * dt
    return (within_axes(ux - ox, uy - oy, uz - oz, r, low, high)
            and within_axes(-ux, -uy, -uz, r, low, high)
            and within_axes(ux, uy, uz, fp[V_MAX], -fp[V_DOWN], fp[V_UP]))


@njit(cache=True, error_model="numpy", inline="always")
def arrival_landing(gx, gy, gz, vx, vy, vz, ox, oy, oz, fp, iso):
    """A UAV flying to its own slot ``g`` away (``v`` its desired velocity, ``o`` its
    velocity): cap ``v`` at the speed it can stop from before the slot (braking at the
    arrival fraction of its rate), and land (``v`` the step onto it) when closer than the
    arrival tolerance, slower than the capture speed and :func:`land_ok`; returns
    ``(land, vx, vy, vz)`` (``limiter.arrival_guard``, ``limiter.landing``)."""
    dt = fp[DT]
    gd = norm(gx, gy, gz)
    if iso:
        brake = fp[ARRIVE_BRAKE]
    else:
        brake = fp[ARRIVE_FRACTION] * brake_of(vx, vy, vz, iso, fp[A_MAX], fp[A_UP],
                                               fp[A_DOWN])
    cap = stop_speed(gd, brake, dt)
    s = norm(vx, vy, vz)
    if s > cap:
        kc = cap / max(s, 1e-300)
        vx, vy, vz = vx * kc, vy * kc, vz * kc
    ux, uy, uz = gx / dt, gy / dt, gz / dt
    if (gd < fp[ARRIVE_TOL] and norm(ox, oy, oz) <= fp[ARRIVE_SPEED]
            and land_ok(ux, uy, uz, ox, oy, oz, fp, iso)):
        return True, ux, uy, uz
    return False, vx, vy, vz


@njit(cache=True, error_model="numpy", inline="always")
def clamp_one(vel, i, wx, wy, wz, fp, iso):
    """The vehicle limits on ``vel[i]`` toward ``w``: the a_max / v_max clamp if ``iso``,
    else the per-axis clamp (``limiter._clamp``)."""
    if iso:
        return clamp(vel[i, 0], vel[i, 1], vel[i, 2], wx, wy, wz, fp[A_MAX], fp[V_MAX], fp[DT])
    return clamp_axes(vel[i, 0], vel[i, 1], vel[i, 2], wx, wy, wz, fp[A_MAX], fp[A_UP],
                      fp[A_DOWN], fp[V_MAX], fp[V_UP], fp[V_DOWN], fp[DT])


@njit(cache=True, error_model="numpy", inline="always")
def candidates(pos, vel, target, v, hov, own, fp, iso, cd):
    """Per UAV: hover hold, arrival guard, landing, the vehicle limits (``cd.c``), its
    corridor (``cd.u``), the ground check (``cd.accept``), the rate of braking in line from
    now (``cd.brake``) and the in-line brake (``cd.f``) (``limiter.limit_velocity``)."""
    dt, a_max, a_up, a_down, z_low = fp[DT], fp[A_MAX], fp[A_UP], fp[A_DOWN], fp[Z_LOW]
    c, u, f, u_len, speed, brake, accept = cd
    for i in range(pos.shape[0]):
        land = False
        if hov[i]:
            v[i, 0], v[i, 1], v[i, 2] = 0.0, 0.0, 0.0
        elif own[i]:
            land, v[i, 0], v[i, 1], v[i, 2] = arrival_landing(
                target[i, 0] - pos[i, 0], target[i, 1] - pos[i, 1], target[i, 2] - pos[i, 2],
                v[i, 0], v[i, 1], v[i, 2], vel[i, 0], vel[i, 1], vel[i, 2], fp, iso)
        floor = land and target[i, 2] == z_low  # onto a pad on the ground (limiter._onto_floor)
        if land:
            c[i, 0], c[i, 1], c[i, 2] = v[i, 0], v[i, 1], v[i, 2]
            for _ in range(8 if floor else 0):
                if pos[i, 2] + c[i, 2] * dt >= z_low:
                    break
                c[i, 2] = np.nextafter(c[i, 2], np.inf)
        else:
            c[i, 0], c[i, 1], c[i, 2] = clamp_one(vel, i, v[i, 0], v[i, 1], v[i, 2], fp, iso)
        b_c = brake_of(c[i, 0], c[i, 1], c[i, 2], iso, a_max, a_up, a_down)
        u_len[i] = candidate_corridor(c, u, i, b_c, dt)
        accept[i] = (pos[i, 2] + min(u[i, 2], 0.0) >= z_low
                     or (floor and pos[i, 2] + c[i, 2] * dt >= z_low))
        s = norm(vel[i, 0], vel[i, 1], vel[i, 2])
        speed[i] = s
        b = brake_of(vel[i, 0], vel[i, 1], vel[i, 2], iso, a_max, a_up, a_down)
        brake[i] = b
        kf = max(s - b * dt, 0.0) / max(s, 1e-300)
        f[i, 0], f[i, 1], f[i, 2] = vel[i, 0] * kf, vel[i, 1] * kf, vel[i, 2] * kf


@njit(cache=True, error_model="numpy", inline="always")
def current_corridors(vel, speed, brake, fp, w, w_len, reach, bad):
    """Per UAV: the current corridor (``w``, braking in line at ``brake`` from now) and the
    reach of any of its corridors this step (``reach``) (``limiter.limit_velocity``'s ``w``,
    ``limiter._reach``)."""
    dt, v_bound, a_bound, b_floor = fp[DT], fp[V_BOUND], fp[A_BOUND], fp[B_FLOOR]
    for i in range(vel.shape[0]):
        s = speed[i]
        w_len[i] = braking_length(s, brake[i], dt)
        kw = w_len[i] / max(s, 1e-300)
        w[i, 0], w[i, 1], w[i, 2] = vel[i, 0] * kw, vel[i, 1] * kw, vel[i, 2] * kw
        top = min(v_bound, s + a_bound * dt)
        reach[i] = top * dt + braking_length(top, b_floor, dt)
        bad[i] = False


@njit(cache=True, error_model="numpy", inline="always")
def near_pairs(pos, dist, u, u_len, fp, w, w_len, reach, bad, near):
    """The near pairs, each unordered pair once, with their conflicts (``near``; ``bad``);
    returns how many (``limiter._near_pairs``, ``limiter._conflicts``)."""
    d_safe, need = fp[D_SAFE], fp[NEED]
    # a segment-distance lower bound this far above ``need`` cannot be below it after rounding
    prune = need + 1e-9
    pair_i, pair_j, hit_ij, hit_ji = near
    n_pairs = 0
    for i in range(pos.shape[0]):
        for j in range(i + 1, pos.shape[0]):
            d = dist[i, j]
            if d >= reach[i] + reach[j] + need or d < d_safe:
                continue
            both = (d - u_len[i] - u_len[j] <= prune
                    and segment_distance(pos, i, u, pos, j, u) < need)
            h_ij = both or (d - u_len[i] - w_len[j] <= prune
                            and segment_distance(pos, i, u, pos, j, w) < need)
            h_ji = both or (d - u_len[j] - w_len[i] <= prune
                            and segment_distance(pos, j, u, pos, i, w) < need)
            pair_i[n_pairs], pair_j[n_pairs] = i, j
            hit_ij[n_pairs], hit_ji[n_pairs] = h_ij, h_ji
            n_pairs += 1
            if h_ij:
                bad[i] = True
            if h_ji:
                bad[j] = True
    return n_pairs


@njit(cache=True, error_model="numpy", inline="always")
def slide(pos, v, near, n_pairs, v2):
    """``v2`` <- ``v`` less each UAV's approach speed toward every neighbour it conflicts
    with (in ascending neighbour order, as numpy's ``add.at``) (``limiter._slide``)."""
    pair_i, pair_j, hit_ij, hit_ji = near
    for i in range(pos.shape[0]):
        v2[i, 0], v2[i, 1], v2[i, 2] = v[i, 0], v[i, 1], v[i, 2]
    for p in range(n_pairs):
        for side in range(2):
            if (hit_ij[p] if side == 0 else hit_ji[p]):
                i, j = (pair_i[p], pair_j[p]) if side == 0 else (pair_j[p], pair_i[p])
                dx = pos[j, 0] - pos[i, 0]
                dy = pos[j, 1] - pos[i, 1]
                dz = pos[j, 2] - pos[i, 2]
                rel = v[i, 0] * dx + v[i, 1] * dy + v[i, 2] * dz
                if rel > 0:
                    coef = rel / max(dx * dx + dy * dy + dz * dz, 1e-12)
                    v2[i, 0] -= coef * dx
                    v2[i, 1] -= coef * dy
                    v2[i, 2] -= coef * dz


@njit(cache=True, error_model="numpy", inline="always")
def slide_retry(pos, vel, v, fp, iso, c, u, ft, near, second, n_pairs):
    """The second try of the UAVs refused: slide, then check against the others' choices
    (accepted: their candidate ``c``, ``u``; refused: their slide or a brake inside ``w``); a
    UAV whose slide passes takes it (``limiter._slide`` and the second try of
    ``limiter.limit_velocity``)."""
    dt, a_max, a_up, a_down = fp[DT], fp[A_MAX], fp[A_UP], fp[A_DOWN]
    z_low, need = fp[Z_LOW], fp[NEED]
    c2, u2, v2, u_other, ok2 = second
    w, first, retry = ft.w, ft.first, ft.retry
    pair_i, pair_j = near.pair_i, near.pair_j
    slide(pos, v, near, n_pairs, v2)
    for i in range(pos.shape[0]):
        if retry[i]:
            c2[i, 0], c2[i, 1], c2[i, 2] = clamp_one(vel, i, v2[i, 0], v2[i, 1], v2[i, 2],
                                                     fp, iso)
            candidate_corridor(c2, u2, i, brake_of(c2[i, 0], c2[i, 1], c2[i, 2], iso, a_max,
                                                   a_up, a_down), dt)
            u_other[i, 0], u_other[i, 1], u_other[i, 2] = u2[i, 0], u2[i, 1], u2[i, 2]
        else:
            u_other[i, 0], u_other[i, 1], u_other[i, 2] = u[i, 0], u[i, 1], u[i, 2]
    for i in range(pos.shape[0]):
        ok2[i] = retry[i]
    for p in range(n_pairs):
        i, j = pair_i[p], pair_j[p]
        if ok2[i] and conflict(pos, i, u2, j, u_other, w, need):
            ok2[i] = False
        if ok2[j] and conflict(pos, j, u2, i, u_other, w, need):
            ok2[j] = False
    for i in range(pos.shape[0]):
        if ok2[i] and pos[i, 2] + min(u2[i, 2], 0.0) >= z_low:
            c[i, 0], c[i, 1], c[i, 2] = c2[i, 0], c2[i, 1], c2[i, 2]
            first[i] = True


@njit(cache=True, error_model="numpy", inline="always")
def safety_filter(pos, vel, dist, v, fp, iso, cd, ft, near, second):
    """The certified safety filter on the candidates ``cd``; ``cd.accept`` ends as the UAVs
    that fly their candidate (the others brake in line); returns how many the filter made
    brake (``limiter.limit_velocity``, ``filtered``)."""
    n = pos.shape[0]
    c, u, f, u_len, speed, brake, accept = cd
    w, w_len, reach, bad, first, retry = ft
    current_corridors(vel, speed, brake, fp, w, w_len, reach, bad)
    n_pairs = near_pairs(pos, dist, u, u_len, fp, w, w_len, reach, bad, near)
    any_retry = False
    for i in range(n):
        first[i] = not bad[i]
        retry[i] = accept[i] and bad[i]
        any_retry = any_retry or retry[i]
    if any_retry:
        slide_retry(pos, vel, v, fp, iso, c, u, ft, near, second, n_pairs)
    braked = 0
    for i in range(n):
        if accept[i] and not first[i] and (c[i, 0] != f[i, 0] or c[i, 1] != f[i, 1]
                                           or c[i, 2] != f[i, 2]):
            braked += 1
        accept[i] = accept[i] and first[i]
    return braked


@njit(cache=True, error_model="numpy", inline="always")
def limit_velocity(trial, lw, fp, ip, mw):
    """``mw.new_vel`` <- the velocity of the next step from the law's ``lw.v``; returns how
    many UAVs the safety filter made brake (``limiter.limit_velocity``)."""
    pos, vel, v, cd = trial.pos, trial.vel, lw.v, mw.cand
    n, iso = pos.shape[0], ip[ISOTROPIC] != 0
    candidates(pos, vel, trial.target, v, lw.fields.hov, lw.fields.own, fp, iso, cd)
    braked = 0
    if ip[FILTERED] != 0 and n > 1:
        braked = safety_filter(pos, vel, trial.dist, v, fp, iso, cd, mw.filt, mw.near,
                               mw.second)
    new_vel, c, f, accept = mw.new_vel, cd.c, cd.f, cd.accept
    for i in range(n):
        for a in range(3):
            new_vel[i, a] = c[i, a] if accept[i] else f[i, a]
    return braked
