"""The hybrid law in the compiled kernel:
:meth:`planner.executor.laws.BoundHybrid.desired_velocity` for one trial, stage by stage.

=====================  =========================================================
stage here             numpy counterpart
=====================  =========================================================
:func:`attraction`     ``fields.attraction_improved``, ``FieldParams.pair_gain_and_range``
:func:`repulsion`      ``fields.pair_geometry``, ``fields.repulsion_improved``,
                       ``PairGeometry.nearest``
:func:`escape`         ``BoundHybrid.desired_velocity`` (stall count), ``fields.escape_force``
                       and ``v* = omega v + eta F``
:func:`braking_guard`  ``safety.braking_guard``
=====================  =========================================================

Each unordered pair ``i < j`` is visited once per pass: its clamped distance and unit
direction (``Pairs.dcl``, ``Pairs.hat``, upper triangle) and the braking guard's squared
limit (``Pairs.lim2``) are computed once per step and reused by the repulsion, the braking
guard and the escape axis. The stages take the arrays they use (numba inlines them; a record
passed to an inlined function costs a reference count per array in it).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from planner.executor.compiled.kinematics import norm
from planner.executor.compiled.layout import (A_BRAKE, ASSIGNED, BETA_MAX, BRAKE_STOP,
                                              BRAKING, D_FLOOR, ETA, FADE_RADIUS, HOVER_RANGE,
                                              HOVERING, K_ATT, K_REP, OMEGA, R_SENSE, REACH,
                                              REACH_GOAL_FADE, REACH_HOVER_SHORT, STALL_STEPS,
                                              TARGET_TOL, V_STALL)

__all__ = ["Fields", "Pairs", "LawWork", "law_work", "desired_velocity"]

_HALF = math.sqrt(0.5)

#: Per UAV: hov, own (n,) bool (hovering, flying to its own slot); to_goal, gain,
#: src_range, inv_range, near_d (n,) float; nearest (n,) int64; force (n, 3).
Fields = namedtuple("Fields", "hov own to_goal gain src_range inv_range nearest near_d force")
#: Per pair i < j (upper triangle): hat (n, n, 3), dcl, lim2 (n, n).
Pairs = namedtuple("Pairs", "hat dcl lim2")
#: The law's per-step arrays of one trial: fields, pairs, v (the desired velocity v*) and
#: v_new (the braking guard's sweep) (n, 3).
LawWork = namedtuple("LawWork", "fields pairs v v_new")


@njit(cache=True, error_model="numpy", inline="always")
def law_work(n):
    """The :class:`LawWork` arrays of ``n`` UAVs."""
    fields = Fields(np.zeros(n, np.bool_), np.zeros(n, np.bool_), np.empty(n), np.empty(n),
                    np.empty(n), np.empty(n), np.empty(n, np.int64), np.empty(n),
                    np.empty((n, 3)))
    pairs = Pairs(np.zeros((n, n, 3)), np.empty((n, n)), np.empty((n, n)))
    return LawWork(fields, pairs, np.empty((n, 3)), np.empty((n, 3)))


@njit(cache=True, error_model="numpy", inline="always")
def attraction(pos, target, status, fp, ip, fl):
    """``fl.force`` <- the improved attraction; the reachability rule's receiver gain and
    source range of each UAV (``fields.attraction_improved``,
    ``FieldParams.pair_gain_and_range``)."""
    hov, own, to_goal, gain, src_range, inv_range, nearest, near_d, force = fl
    R, k_att, fade_r = fp[R_SENSE], fp[K_ATT], fp[FADE_RADIUS]
    hover_r, reach_rule = min(fp[HOVER_RANGE], fp[R_SENSE]), ip[REACH]
    for i in range(pos.shape[0]):
        hov[i] = status[i] == HOVERING
        own[i] = status[i] == ASSIGNED
        dx = target[i, 0] - pos[i, 0]
        dy = target[i, 1] - pos[i, 1]
        dz = target[i, 2] - pos[i, 2]
        tg = norm(dx, dy, dz)
        to_goal[i] = tg
        scale = 1.0 if tg <= R else R / max(tg, 1e-300)
        force[i, 0] = k_att * dx * scale
        force[i, 1] = k_att * dy * scale
        force[i, 2] = k_att * dz * scale
        gain[i] = 1.0
        if reach_rule == REACH_GOAL_FADE and own[i]:
            gain[i] = min(1.0, tg / fade_r)
        src_range[i] = hover_r if (reach_rule == REACH_HOVER_SHORT and hov[i]) else R
        inv_range[i] = 1.0 / src_range[i]
        nearest[i], near_d[i] = i, np.inf


@njit(cache=True, error_model="numpy")
def pair_geometry(raw, dx, dy, dz, tx, ty, tz, d_floor):
    """A pair's clamped distance ``d``, ``1 / d`` and unit direction from its distance ``raw``
    and difference ``(dx, dy, dz)``, or the direction of the tie-break difference ``(tx, ty,
    tz)`` when closer than ``d_floor`` (``fields.pair_geometry``)."""
    if raw < d_floor:
        tn = norm(tx, ty, tz)
        if tn > 0:
            hx, hy, hz = tx / tn, ty / tn, tz / tn
        else:
            hx, hy, hz = 0.0, 0.0, 0.0
        d = d_floor
        inv = 1.0 / d
    else:
        d = raw
        inv = 1.0 / d
        hx, hy, hz = dx * inv, dy * inv, dz * inv
    return d, inv, hx, hy, hz


@njit(cache=True, error_model="numpy")
def repulsion_magnitude(d, inv, r, inv_r, k_rep):
    """The improved repulsion's magnitude at ``d`` from a source of range ``r``
    (``fields.repulsion_improved``)."""
    if d < r:
        return k_rep * (inv - inv_r) * (1.0 + 5.0 * math.exp(-d / r))
    return 0.0


@njit(cache=True, error_model="numpy", inline="always")
def repulsion(pos, dist, tiebreak, fp, ip, fl, pr):
    """Per unordered pair: geometry, nearest neighbour (partners come in ascending index, so
    ties go to the lowest as with argmin), the braking guard's squared limit, and the
    repulsion added to ``fl.force`` (``fields.pair_geometry``, ``PairGeometry.nearest``,
    ``fields.repulsion_improved``)."""
    n = pos.shape[0]
    d_floor, k_rep, braking = fp[D_FLOOR], fp[K_REP], ip[BRAKING] != 0
    a_brake, brake_stop = fp[A_BRAKE], fp[BRAKE_STOP]
    _, _, _, gain, src_range, inv_range, nearest, near_d, force = fl
    hat, dcl, lim2 = pr
    for i in range(n):
        for j in range(i + 1, n):
            d, inv, hx, hy, hz = pair_geometry(
                dist[i, j], pos[i, 0] - pos[j, 0], pos[i, 1] - pos[j, 1], pos[i, 2] - pos[j, 2],
                tiebreak[i, 0] - tiebreak[j, 0], tiebreak[i, 1] - tiebreak[j, 1],
                tiebreak[i, 2] - tiebreak[j, 2], d_floor)
            dcl[i, j] = d
            hat[i, j, 0], hat[i, j, 1], hat[i, j, 2] = hx, hy, hz
            if d < near_d[i]:
                nearest[i], near_d[i] = j, d
            if d < near_d[j]:
                nearest[j], near_d[j] = i, d
            if braking:
                lim2[i, j] = 2.0 * a_brake * max(0.0, d - brake_stop)
            r_j, r_i = src_range[j], src_range[i]  # range of the source j (on i), of i
            mag_i = repulsion_magnitude(d, inv, r_j, inv_range[j], k_rep)
            if r_i == r_j:
                mag_j = mag_i
            else:
                mag_j = repulsion_magnitude(d, inv, r_i, inv_range[i], k_rep)
            if mag_i != 0.0 or mag_j != 0.0:
                wi, wj = mag_i * gain[i], mag_j * gain[j]
                force[i, 0] += wi * hx
                force[i, 1] += wi * hy
                force[i, 2] += wi * hz
                force[j, 0] -= wj * hx
                force[j, 1] -= wj * hy
                force[j, 2] -= wj * hz


@njit(cache=True, error_model="numpy", inline="always")
def escape(pos, vel, stall, uniforms, fp, ip, fl, v):
    """Stall counts, the escape force on stalled UAVs (nearest-neighbour axis, draws
    ``uniforms`` ``(n, 3)`` of this step), then ``v`` <- ``v* = omega v + eta F``
    (``BoundHybrid.desired_velocity``, ``fields.escape_force``)."""
    hov, _, to_goal, _, _, _, nearest, _, force = fl
    omega, eta, v_stall, beta_max = fp[OMEGA], fp[ETA], fp[V_STALL], fp[BETA_MAX]
    target_tol, stall_steps = fp[TARGET_TOL], ip[STALL_STEPS]
    for i in range(pos.shape[0]):
        sp = norm(vel[i, 0], vel[i, 1], vel[i, 2])
        if sp < v_stall and to_goal[i] > target_tol and not hov[i]:
            stall[i] += 1
        else:
            stall[i] = 0
        if stall[i] >= stall_steps:
            jn = nearest[i]
            z = 2.0 * uniforms[i, 1] - 1.0
            phi = 2.0 * np.pi * uniforms[i, 2]
            rho = math.sqrt(max(0.0, 1.0 - z * z))
            rx, ry, rz = rho * math.cos(phi), rho * math.sin(phi), z
            ax = pos[i, 0] - pos[jn, 0]
            ay = pos[i, 1] - pos[jn, 1]
            az = pos[i, 2] - pos[jn, 2]
            cx, cy, cz = ay * rz - az * ry, az * rx - ax * rz, ax * ry - ay * rx
            cn = norm(cx, cy, cz)
            if cn > 1e-12:
                beta = beta_max * uniforms[i, 0]
                force[i, 0] += beta * (cx / cn)
                force[i, 1] += beta * (cy / cn)
                force[i, 2] += beta * (cz / cn)
        for a in range(3):
            v[i, a] = 0.0 if hov[i] else omega * vel[i, a] + eta * force[i, a]


@njit(cache=True, error_model="numpy", inline="always")
def guard_excess(own_i, own_j, g):
    """The excess approach speeds ``(ex_i, ex_j)`` (0: none) of a pair whose UAVs approach
    each other at ``own_i``, ``own_j`` (each is the other's "theirs", which halves the braking
    budget when positive); ``g`` the squared limit: each UAV's limit is ``sqrt(g)``, times
    ``sqrt(1/2)`` when the other approaches too, and the root is taken only for an approach
    that may exceed it."""
    ex_i, ex_j = 0.0, 0.0
    g_i = (0.5 * g if own_j > 0 else g) * (1 - 1e-12)  # i's limit, squared
    g_j = (0.5 * g if own_i > 0 else g) * (1 - 1e-12)
    if own_i > 0 and own_i * own_i > g_i:
        ex_i = own_i - (math.sqrt(g) * _HALF if own_j > 0 else math.sqrt(g))
    if own_j > 0 and own_j * own_j > g_j:
        ex_j = own_j - (math.sqrt(g) * _HALF if own_i > 0 else math.sqrt(g))
    return ex_i, ex_j


@njit(cache=True, error_model="numpy", inline="always")
def braking_guard(v, v_new, hat, lim2):
    """``v`` through the braking guard: Jacobi sweeps over the unique pairs
    (``safety.braking_guard``)."""
    n = v.shape[0]
    for _sweep in range(2):
        any_excess = False
        for i in range(n):
            for a in range(3):
                v_new[i, a] = v[i, a]
        for i in range(n):
            for j in range(i + 1, n):
                hx, hy, hz = hat[i, j, 0], hat[i, j, 1], hat[i, j, 2]
                # approach speeds of i toward j and of j toward i
                own_i = -(v[i, 0] * hx + v[i, 1] * hy + v[i, 2] * hz)
                own_j = v[j, 0] * hx + v[j, 1] * hy + v[j, 2] * hz
                if own_i <= 0 and own_j <= 0:
                    continue
                ex_i, ex_j = guard_excess(own_i, own_j, lim2[i, j])
                if ex_i > 0:
                    any_excess = True
                    v_new[i, 0] += ex_i * hx
                    v_new[i, 1] += ex_i * hy
                    v_new[i, 2] += ex_i * hz
                if ex_j > 0:
                    any_excess = True
                    v_new[j, 0] -= ex_j * hx
                    v_new[j, 1] -= ex_j * hy
                    v_new[j, 2] -= ex_j * hz
        if not any_excess:
            break
        for i in range(n):
            for a in range(3):
                v[i, a] = v_new[i, a]


@njit(cache=True, error_model="numpy", inline="always")
def desired_velocity(trial, tiebreak, uniforms, fp, ip, lw):
    """``lw.v`` <- the hybrid law's ``v*`` of this step (``BoundHybrid.desired_velocity``)."""
    pos, fl, pr, v = trial.pos, lw.fields, lw.pairs, lw.v
    attraction(pos, trial.target, trial.status, fp, ip, fl)
    repulsion(pos, trial.dist, tiebreak, fp, ip, fl, pr)
    escape(pos, trial.vel, trial.stall, uniforms, fp, ip, fl, v)
    if ip[BRAKING] != 0:
        braking_guard(v, lw.v_new, pr.hat, pr.lim2)
