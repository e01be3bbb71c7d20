"""The numba kernel: one trial of the hybrid law in the two-phase mode, many steps per call.

:func:`advance` is the step of :func:`planner.executor.engine.run` (``_step``: the law of
:class:`~planner.executor.laws.HybridLaw`, the final limiter of
:mod:`planner.executor.limiter` with its safety filter, the deployment stages of
:mod:`planner.executor.deployment`, the pair tally of :mod:`planner.executor.safety` and the
audit of :mod:`planner.executor.audit`) written as loops over the UAVs and the unique pairs of
ONE trial, compiled with ``@njit(cache=True)`` (single-threaded; a second process loads the
machine code from the cache instead of compiling) and numpy's floating-point error model (no
division here can be by zero: every divisor is clamped or checked, as in the numpy code).
Same equations in the same order as the
numpy code, on direct coordinate differences instead of Gram-matrix products, so the two
agree to rounding (``tests/test_kernels.py``).

Each unordered pair is visited once per pass: its clamped distance, unit direction and braking
limit are computed once per step and reused by the repulsion, the braking guard and the escape
axis; the tally's end-of-step distances (``dist``, updated in place) are the next step's.

Everything the kernel changes is an array argument, changed in place; scalars travel in the
small arrays ``counts`` and ``extremes`` (indices below), so :func:`advance` can be called for
one step from any state (the step-by-step tests) or for a whole horizon (the engine).
This module imports numba: only :mod:`planner.executor.compiled` imports it, when a kernel
runs.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from planner.executor.state import Status

__all__ = ["N_COUNTS", "N_EXTREMES", "N_FLOAT", "N_INT", "advance"]

ASSEMBLING, QUEUED, ASSIGNED, HOVERING, HOLDING = (int(s) for s in Status)

# ---- fp: float parameters (indices)
(DT, A_MAX, V_MAX, R_SENSE, D_FLOOR, K_ATT, K_REP, FADE_RADIUS, HOVER_RANGE, OMEGA, ETA,
 V_STALL, BETA_MAX, TARGET_TOL, A_BRAKE, BRAKE_STOP, D_SAFE, D_COLLIDE, Z_LOW, NEED,
 ARRIVE_TOL, ARRIVE_SPEED, ARRIVE_BRAKE, PLANE_TOL, SAFE2, LANDED, T1X, T1Y, T1Z, NX, NY,
 NZ) = range(32)
N_FLOAT = 32
# ---- ip: integer parameters; REACH is 0 literal, 1 goal fade, 2 hover short range
STALL_STEPS, REACH, BRAKING, FILTERED, STOP_SETTLED = range(5)
N_INT = 5
REACH_LITERAL, REACH_GOAL_FADE, REACH_HOVER_SHORT = 0, 1, 2
# ---- counts (int64, in/out) and extremes (float64, in/out)
TRIGGER, VIOLATIONS, COLLISIONS, CONTACTS, BRAKES = range(5)
N_COUNTS = 5
MIN_PAIR, MAX_SPEED, MAX_ACCEL, MIN_ALT = range(4)
N_EXTREMES = 4

_HALF = math.sqrt(0.5)


@njit(cache=True, error_model="numpy")
def _norm(x, y, z):
    return math.sqrt(x * x + y * y + z * z)


@njit(cache=True, error_model="numpy")
def _braking_length(s, brake, dt):
    """:func:`planner.executor.limiter.braking_length`."""
    q = brake * dt
    m = math.floor(s / q * (1 + 1e-12))
    return dt * (m * s - q * m * (m + 1) / 2)


@njit(cache=True, error_model="numpy")
def _stop_speed(d, brake, dt):
    """:func:`planner.executor.limiter.stop_speed`."""
    d = max(d, 0.0)
    q = brake * dt
    m = math.floor(math.sqrt(0.25 + 2.0 * d / (q * dt)) - 0.5)
    if dt * q * m * (m + 1) / 2 > d:
        m -= 1
    return (d / dt + q * m * (m + 1) / 2) / (m + 1)


@njit(cache=True, error_model="numpy")
def _clamp(vx, vy, vz, wx, wy, wz, a_max, v_max, dt):
    """:func:`planner.executor.limiter.clamp_velocity` of ``v`` toward ``w``."""
    dx, dy, dz = wx - vx, wy - vy, wz - vz
    k = min(1.0, a_max * dt / max(_norm(dx, dy, dz), 1e-300))
    ox, oy, oz = vx + dx * k, vy + dy * k, vz + dz * k
    k = min(1.0, v_max / max(_norm(ox, oy, oz), 1e-300))
    return ox * k, oy * k, oz * k


@njit(cache=True, error_model="numpy")
def _candidate_corridor(c, u, i, a_max, dt):
    """``u[i]`` <- the corridor vector of candidate ``c[i]`` (one step, then braking); returns
    its length."""
    cl = _norm(c[i, 0], c[i, 1], c[i, 2])
    length = cl * dt + _braking_length(cl, a_max, dt)
    k = length / max(cl, 1e-300)
    u[i, 0], u[i, 1], u[i, 2] = c[i, 0] * k, c[i, 1] * k, c[i, 2] * k
    return length


@njit(cache=True, error_model="numpy")
def _segment_distance(p, i, u, q, j, w):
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
    return _norm(rx + s * ux - t * wx, ry + s * uy - t * wy, rz + s * uz - t * wz)


@njit(cache=True, error_model="numpy")
def _conflict(pos, i, ui, j, u_other, w, need):
    """Corridor ``ui[i]`` comes within ``need`` of ``j``'s chosen corridor ``u_other[j]`` or
    its current one ``w[j]``."""
    return (_segment_distance(pos, i, ui, pos, j, u_other) < need
            or _segment_distance(pos, i, ui, pos, j, w) < need)


@njit(cache=True, error_model="numpy")
def _settled(status, vel):
    for i in range(status.shape[0]):
        if status[i] != HOVERING:
            return False
        if vel[i, 0] != 0.0 or vel[i, 1] != 0.0 or vel[i, 2] != 0.0:
            return False
    return True


@njit(cache=True, error_model="numpy")
def advance(pos, vel, status, target, slot, assign_step, hover_step, stall, clear2, dist,
            tiebreak, cands, uniforms, fp, ip, counts, extremes, first_count, n_steps,
            record):
    """Fly one trial ``n_steps`` steps from its state, in place; return the steps flown.

    Parameters
    ----------
    pos, vel, target, slot : (n, 3) float64 — state (``SwarmState`` of one trial)
    status : (n,) int8; assign_step, hover_step, stall : (n,) int64 — state, stall counters
    clear2 : (M,) float64 — squared clearance of each candidate slot
    dist : (n, n) float64 — pair distances at ``pos`` (the tally's)
    tiebreak : (n, 3) float64; cands : (M, 3) float64 — tie-break vectors, candidate slots
    uniforms : (>= n_steps, n, >= 3) float64 — the law's draws, row ``k`` for step ``k``
    fp : (N_FLOAT,) float64; ip : (N_INT,) int64 — parameters (indices above)
    counts : (N_COUNTS,) int64; extremes : (N_EXTREMES,) float64 — tally, audit (in/out)
    first_count : int — step count at the end of the first step flown (``k + 1``)
    n_steps : int — most steps to fly (fewer once settled when ``ip[STOP_SETTLED]``)
    record : (n_steps + 1, n, 3) float64 or (0, n, 3) — trajectory: row ``k + 1`` gets the
        positions after step ``k`` (row 0 is the caller's)
    """
    n = pos.shape[0]
    n_cand = cands.shape[0]
    dt, a_max, v_max, R = fp[DT], fp[A_MAX], fp[V_MAX], fp[R_SENSE]
    d_floor, k_att, k_rep = fp[D_FLOOR], fp[K_ATT], fp[K_REP]
    fade_r, hover_r = fp[FADE_RADIUS], min(fp[HOVER_RANGE], fp[R_SENSE])
    omega, eta, v_stall, beta_max = fp[OMEGA], fp[ETA], fp[V_STALL], fp[BETA_MAX]
    target_tol, a_brake, brake_stop = fp[TARGET_TOL], fp[A_BRAKE], fp[BRAKE_STOP]
    d_safe, d_coll, z_low, need = fp[D_SAFE], fp[D_COLLIDE], fp[Z_LOW], fp[NEED]
    arr_tol, arr_speed, arr_brake = fp[ARRIVE_TOL], fp[ARRIVE_SPEED], fp[ARRIVE_BRAKE]
    plane_tol, safe2, landed = fp[PLANE_TOL], fp[SAFE2], fp[LANDED]
    t1x, t1y, t1z, nx, ny, nz = fp[T1X], fp[T1Y], fp[T1Z], fp[NX], fp[NY], fp[NZ]
    stall_steps, reach_rule = ip[STALL_STEPS], ip[REACH]
    braking, filtered, stop_settled = ip[BRAKING] != 0, ip[FILTERED] != 0, ip[STOP_SETTLED] != 0
    keep = record.shape[0] > 0
    land_step = a_max * dt * (1 + 1e-12)
    # a segment-distance lower bound this far above ``need`` cannot be below it after rounding
    prune = need + 1e-9

    # per unordered pair i < j (upper triangle): hat(p_i - p_j) (or the tie-break direction
    # of a close pair), the distance clamped at d_floor, the braking guard's squared limit
    hat = np.zeros((n, n, 3))
    dcl = np.empty((n, n))
    lim2 = np.empty((n, n))
    hov = np.zeros(n, np.bool_)
    own = np.zeros(n, np.bool_)
    to_goal, gain, src_range, inv_range = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    nearest, near_d = np.empty(n, np.int64), np.empty(n)
    force, v, v_new = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    c, u, w, f = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    c2, u2, v2, u_other = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    speed, reach, u_len, w_len = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    accept, land = np.zeros(n, np.bool_), np.zeros(n, np.bool_)
    bad, first, retry = np.zeros(n, np.bool_), np.zeros(n, np.bool_), np.zeros(n, np.bool_)
    npairs_max = max(n * (n - 1) // 2, 1)
    pair_i, pair_j = np.empty(npairs_max, np.int64), np.empty(npairs_max, np.int64)
    hit_ij, hit_ji = np.zeros(npairs_max, np.bool_), np.zeros(npairs_max, np.bool_)
    new_pos, new_vel = np.empty((n, 3)), np.empty((n, 3))

    for k in range(n_steps):
        if stop_settled and _settled(status, vel):
            return k
        count = first_count + k

        # ---- hybrid law (laws.BoundHybrid.desired_velocity); per UAV: attraction, the
        # reachability rule's receiver gain and source range
        for i in range(n):
            hov[i] = status[i] == HOVERING
            own[i] = status[i] == ASSIGNED
            dx = target[i, 0] - pos[i, 0]
            dy = target[i, 1] - pos[i, 1]
            dz = target[i, 2] - pos[i, 2]
            tg = _norm(dx, dy, dz)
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

        # per unordered pair: geometry (fields.pair_geometry), repulsion, nearest neighbour
        # (partners come in ascending index, so ties go to the lowest as with argmin)
        for i in range(n):
            for j in range(i + 1, n):
                raw = dist[i, j]
                if raw < d_floor:
                    tx = tiebreak[i, 0] - tiebreak[j, 0]
                    ty = tiebreak[i, 1] - tiebreak[j, 1]
                    tz = tiebreak[i, 2] - tiebreak[j, 2]
                    tn = _norm(tx, ty, tz)
                    if tn > 0:
                        hx, hy, hz = tx / tn, ty / tn, tz / tn
                    else:
                        hx, hy, hz = 0.0, 0.0, 0.0
                    d = d_floor
                    inv = 1.0 / d
                else:
                    d = raw
                    inv = 1.0 / d
                    hx = (pos[i, 0] - pos[j, 0]) * inv
                    hy = (pos[i, 1] - pos[j, 1]) * inv
                    hz = (pos[i, 2] - pos[j, 2]) * inv
                dcl[i, j] = d
                hat[i, j, 0], hat[i, j, 1], hat[i, j, 2] = hx, hy, hz
                if d < near_d[i]:
                    nearest[i], near_d[i] = j, d
                if d < near_d[j]:
                    nearest[j], near_d[j] = i, d
                if braking:
                    lim2[i, j] = 2.0 * a_brake * max(0.0, d - brake_stop)
                r_j, r_i = src_range[j], src_range[i]  # range of the source j (on i), of i
                mag_i = 0.0
                if d < r_j:
                    mag_i = k_rep * (inv - inv_range[j]) * (1.0 + 5.0 * math.exp(-d / r_j))
                if r_i == r_j:
                    mag_j = mag_i
                else:
                    mag_j = 0.0
                    if d < r_i:
                        mag_j = k_rep * (inv - inv_range[i]) * (1.0 + 5.0 * math.exp(-d / r_i))
                if mag_i != 0.0 or mag_j != 0.0:
                    wi, wj = mag_i * gain[i], mag_j * gain[j]
                    force[i, 0] += wi * hx
                    force[i, 1] += wi * hy
                    force[i, 2] += wi * hz
                    force[j, 0] -= wj * hx
                    force[j, 1] -= wj * hy
                    force[j, 2] -= wj * hz

        # escape force on stalled UAVs (nearest-neighbour axis), then v* = omega v + eta F
        for i in range(n):
            sp = _norm(vel[i, 0], vel[i, 1], vel[i, 2])
            if sp < v_stall and to_goal[i] > target_tol and not hov[i]:
                stall[i] += 1
            else:
                stall[i] = 0
            if stall[i] >= stall_steps:
                jn = nearest[i]
                z = 2.0 * uniforms[k, i, 1] - 1.0
                phi = 2.0 * np.pi * uniforms[k, i, 2]
                rho = math.sqrt(max(0.0, 1.0 - z * z))
                rx, ry, rz = rho * math.cos(phi), rho * math.sin(phi), z
                ax = pos[i, 0] - pos[jn, 0]
                ay = pos[i, 1] - pos[jn, 1]
                az = pos[i, 2] - pos[jn, 2]
                cx, cy, cz = ay * rz - az * ry, az * rx - ax * rz, ax * ry - ay * rx
                cn = _norm(cx, cy, cz)
                if cn > 1e-12:
                    beta = beta_max * uniforms[k, i, 0]
                    force[i, 0] += beta * (cx / cn)
                    force[i, 1] += beta * (cy / cn)
                    force[i, 2] += beta * (cz / cn)
            for a in range(3):
                v[i, a] = 0.0 if hov[i] else omega * vel[i, a] + eta * force[i, a]

        # braking guard (safety.braking_guard): Jacobi sweeps over the unique pairs. The
        # approach limit is sqrt(lim2) (times sqrt(1/2) when the other approaches too); its
        # square root is taken only for an approach that may exceed it
        if braking:
            for _sweep in range(2):
                any_excess = False
                for i in range(n):
                    for a in range(3):
                        v_new[i, a] = v[i, a]
                for i in range(n):
                    for j in range(i + 1, n):
                        hx, hy, hz = hat[i, j, 0], hat[i, j, 1], hat[i, j, 2]
                        # approach speeds of i toward j and of j toward i (each is the
                        # other's "theirs", which halves the braking budget when positive)
                        own_i = -(v[i, 0] * hx + v[i, 1] * hy + v[i, 2] * hz)
                        own_j = v[j, 0] * hx + v[j, 1] * hy + v[j, 2] * hz
                        if own_i <= 0 and own_j <= 0:
                            continue
                        g = lim2[i, j]
                        g_i = (0.5 * g if own_j > 0 else g) * (1 - 1e-12)  # i's limit, squared
                        g_j = (0.5 * g if own_i > 0 else g) * (1 - 1e-12)
                        if own_i > 0 and own_i * own_i > g_i:
                            ex = own_i - (math.sqrt(g) * _HALF if own_j > 0 else math.sqrt(g))
                            if ex > 0:
                                any_excess = True
                                v_new[i, 0] += ex * hx
                                v_new[i, 1] += ex * hy
                                v_new[i, 2] += ex * hz
                        if own_j > 0 and own_j * own_j > g_j:
                            ex = own_j - (math.sqrt(g) * _HALF if own_i > 0 else math.sqrt(g))
                            if ex > 0:
                                any_excess = True
                                v_new[j, 0] -= ex * hx
                                v_new[j, 1] -= ex * hy
                                v_new[j, 2] -= ex * hz
                if not any_excess:
                    break
                for i in range(n):
                    for a in range(3):
                        v[i, a] = v_new[i, a]

        # ---- final limiter (limiter.limit_velocity): hover hold, arrival guard, landing,
        # a_max / v_max clamp, ground corridor, in-line brake
        for i in range(n):
            land[i] = False
            if hov[i]:
                v[i, 0], v[i, 1], v[i, 2] = 0.0, 0.0, 0.0
            elif own[i]:
                gx = target[i, 0] - pos[i, 0]
                gy = target[i, 1] - pos[i, 1]
                gz = target[i, 2] - pos[i, 2]
                gd = _norm(gx, gy, gz)
                cap = _stop_speed(gd, arr_brake, dt)
                s = _norm(v[i, 0], v[i, 1], v[i, 2])
                if s > cap:
                    kc = cap / max(s, 1e-300)
                    v[i, 0], v[i, 1], v[i, 2] = v[i, 0] * kc, v[i, 1] * kc, v[i, 2] * kc
                ux, uy, uz = gx / dt, gy / dt, gz / dt
                if (gd < arr_tol and _norm(vel[i, 0], vel[i, 1], vel[i, 2]) <= arr_speed
                        and _norm(ux - vel[i, 0], uy - vel[i, 1], uz - vel[i, 2]) <= land_step
                        and _norm(ux, uy, uz) <= land_step):
                    land[i] = True
                    v[i, 0], v[i, 1], v[i, 2] = ux, uy, uz
            if land[i]:
                c[i, 0], c[i, 1], c[i, 2] = v[i, 0], v[i, 1], v[i, 2]
            else:
                c[i, 0], c[i, 1], c[i, 2] = _clamp(vel[i, 0], vel[i, 1], vel[i, 2], v[i, 0],
                                                   v[i, 1], v[i, 2], a_max, v_max, dt)
            u_len[i] = _candidate_corridor(c, u, i, a_max, dt)
            accept[i] = pos[i, 2] + min(u[i, 2], 0.0) >= z_low
            s = _norm(vel[i, 0], vel[i, 1], vel[i, 2])
            speed[i] = s
            kf = max(s - a_max * dt, 0.0) / max(s, 1e-300)
            f[i, 0], f[i, 1], f[i, 2] = vel[i, 0] * kf, vel[i, 1] * kf, vel[i, 2] * kf

        braked = 0
        if filtered and n > 1:
            for i in range(n):
                s = speed[i]
                w_len[i] = _braking_length(s, a_max, dt)
                kw = w_len[i] / max(s, 1e-300)
                w[i, 0], w[i, 1], w[i, 2] = vel[i, 0] * kw, vel[i, 1] * kw, vel[i, 2] * kw
                top = min(v_max, s + a_max * dt)
                reach[i] = top * dt + _braking_length(top, a_max, dt)
                bad[i] = False
            # near pairs (limiter._near_pairs), each unordered pair once: the candidate
            # corridors' distance is symmetric; a triangle-inequality bound skips the pairs
            # whose corridors are too far apart to conflict
            n_pairs = 0
            for i in range(n):
                for j in range(i + 1, n):
                    d = dist[i, j]
                    if d >= reach[i] + reach[j] + need or d < d_safe:
                        continue
                    both = (d - u_len[i] - u_len[j] <= prune
                            and _segment_distance(pos, i, u, pos, j, u) < need)
                    h_ij = both or (d - u_len[i] - w_len[j] <= prune
                                    and _segment_distance(pos, i, u, pos, j, w) < need)
                    h_ji = both or (d - u_len[j] - w_len[i] <= prune
                                    and _segment_distance(pos, j, u, pos, i, w) < need)
                    pair_i[n_pairs], pair_j[n_pairs] = i, j
                    hit_ij[n_pairs], hit_ji[n_pairs] = h_ij, h_ji
                    n_pairs += 1
                    if h_ij:
                        bad[i] = True
                    if h_ji:
                        bad[j] = True
            any_retry = False
            for i in range(n):
                first[i] = not bad[i]
                retry[i] = accept[i] and bad[i]
                any_retry = any_retry or retry[i]
            if any_retry:
                # slide: drop the approach toward every conflicting neighbour (in ascending
                # neighbour order, as numpy's add.at), retry once against the others' choices
                for i in range(n):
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
                for i in range(n):
                    if retry[i]:
                        c2[i, 0], c2[i, 1], c2[i, 2] = _clamp(
                            vel[i, 0], vel[i, 1], vel[i, 2], v2[i, 0], v2[i, 1], v2[i, 2],
                            a_max, v_max, dt)
                        _candidate_corridor(c2, u2, i, a_max, dt)
                        u_other[i, 0], u_other[i, 1], u_other[i, 2] = u2[i, 0], u2[i, 1], u2[i, 2]
                    else:
                        u_other[i, 0], u_other[i, 1], u_other[i, 2] = u[i, 0], u[i, 1], u[i, 2]
                ok2 = retry.copy()
                for p in range(n_pairs):
                    i, j = pair_i[p], pair_j[p]
                    if ok2[i] and _conflict(pos, i, u2, j, u_other, w, need):
                        ok2[i] = False
                    if ok2[j] and _conflict(pos, j, u2, i, u_other, w, need):
                        ok2[j] = False
                for i in range(n):
                    if ok2[i] and pos[i, 2] + min(u2[i, 2], 0.0) >= z_low:
                        c[i, 0], c[i, 1], c[i, 2] = c2[i, 0], c2[i, 1], c2[i, 2]
                        first[i] = True
            for i in range(n):
                if accept[i] and not first[i] and (c[i, 0] != f[i, 0] or c[i, 1] != f[i, 1]
                                                   or c[i, 2] != f[i, 2]):
                    braked += 1
                accept[i] = accept[i] and first[i]
        counts[BRAKES] += braked
        for i in range(n):
            for a in range(3):
                new_vel[i, a] = c[i, a] if accept[i] else f[i, a]
                new_pos[i, a] = pos[i, a] + new_vel[i, a] * dt

        # ---- deployment stages (deployment.advance): trigger, arrivals, ready queue
        if counts[TRIGGER] < 0:
            best, who = np.inf, -1
            for i in range(n):
                if status[i] != ASSEMBLING:
                    continue
                off0 = (pos[i, 0] - t1x) * nx + (pos[i, 1] - t1y) * ny + (pos[i, 2] - t1z) * nz
                off1 = ((new_pos[i, 0] - t1x) * nx + (new_pos[i, 1] - t1y) * ny
                        + (new_pos[i, 2] - t1z) * nz)
                crossed = off0 * off1 < 0 and abs(off0) >= plane_tol
                if crossed or abs(off1) < plane_tol:
                    frac = off0 / (off0 - off1) if crossed else 1.0
                    if frac < best:
                        best, who = frac, i
            if who >= 0:
                for i in range(n):
                    if status[i] == ASSEMBLING:
                        status[i] = QUEUED
                status[who] = ASSIGNED
                for a in range(3):
                    h = pos[who, a] + best * (new_pos[who, a] - pos[who, a])
                    target[who, a] = h
                    slot[who, a] = h
                assign_step[who] = count
                counts[TRIGGER] = count
                for m in range(n_cand):
                    ex = target[who, 0] - cands[m, 0]
                    ey = target[who, 1] - cands[m, 1]
                    ez = target[who, 2] - cands[m, 2]
                    clear2[m] = min(clear2[m], ex * ex + ey * ey + ez * ez)
        any_queued = False
        head, head_d = -1, np.inf
        for i in range(n):
            if (status[i] == ASSIGNED
                    and _norm(new_pos[i, 0] - target[i, 0], new_pos[i, 1] - target[i, 1],
                              new_pos[i, 2] - target[i, 2]) <= landed
                    and _norm(new_vel[i, 0], new_vel[i, 1], new_vel[i, 2]) * dt <= landed):
                status[i] = HOVERING
                hover_step[i] = count
        for i in range(n):
            if status[i] == QUEUED:
                any_queued = True
                dq = _norm(new_pos[i, 0] - t1x, new_pos[i, 1] - t1y, new_pos[i, 2] - t1z)
                if dq < head_d:
                    head, head_d = i, dq
        if any_queued:
            idx = -1
            for m in range(n_cand):
                if clear2[m] >= safe2:
                    idx = m
                    break
            if idx >= 0:
                for a in range(3):
                    target[head, a] = cands[idx, a]
                    slot[head, a] = cands[idx, a]
                for m in range(n_cand):
                    ex = cands[idx, 0] - cands[m, 0]
                    ey = cands[idx, 1] - cands[m, 1]
                    ez = cands[idx, 2] - cands[m, 2]
                    clear2[m] = min(clear2[m], ex * ex + ey * ey + ez * ez)
                status[head] = ASSIGNED
                assign_step[head] = count
            else:
                for i in range(n):
                    if status[i] == QUEUED:
                        status[i] = HOLDING
                        for a in range(3):
                            target[i, a] = new_pos[i, a]

        # ---- continuous-time pair tally (safety.tally_step) and kinematic audit
        for i in range(n):
            for j in range(i + 1, n):
                r0x = pos[i, 0] - pos[j, 0]
                r0y = pos[i, 1] - pos[j, 1]
                r0z = pos[i, 2] - pos[j, 2]
                drx = (new_pos[i, 0] - pos[i, 0]) - (new_pos[j, 0] - pos[j, 0])
                dry = (new_pos[i, 1] - pos[i, 1]) - (new_pos[j, 1] - pos[j, 1])
                drz = (new_pos[i, 2] - pos[i, 2]) - (new_pos[j, 2] - pos[j, 2])
                dd = drx * drx + dry * dry + drz * drz
                d0 = dist[i, j]
                d1 = _norm(r0x + drx, r0y + dry, r0z + drz)
                closing = -(r0x * drx + r0y * dry + r0z * drz)
                if closing <= 0.0:  # closest at the start (s = 0)
                    seg = d0
                elif closing >= dd:  # closest at the end (s = 1)
                    seg = d1
                else:
                    s = closing / dd
                    seg = _norm(r0x + s * drx, r0y + s * dry, r0z + s * drz)
                if seg < d_safe and d0 >= d_safe:
                    counts[VIOLATIONS] += 1
                if seg < d_coll and d0 >= d_coll:
                    counts[COLLISIONS] += 1
                extremes[MIN_PAIR] = min(extremes[MIN_PAIR], seg)
                dist[i, j] = d1
                dist[j, i] = d1
        top_speed, top_dv = 0.0, 0.0
        for i in range(n):
            top_speed = max(top_speed, _norm(new_vel[i, 0], new_vel[i, 1], new_vel[i, 2]))
            top_dv = max(top_dv, _norm(new_vel[i, 0] - vel[i, 0], new_vel[i, 1] - vel[i, 1],
                                       new_vel[i, 2] - vel[i, 2]))
            z0, z1 = pos[i, 2], new_pos[i, 2]
            extremes[MIN_ALT] = min(extremes[MIN_ALT], z1)
            if min(z0, z1) < z_low and z0 >= z_low:
                counts[CONTACTS] += 1
        extremes[MAX_SPEED] = max(extremes[MAX_SPEED], top_speed)
        extremes[MAX_ACCEL] = max(extremes[MAX_ACCEL], top_dv / dt)

        for i in range(n):
            for a in range(3):
                pos[i, a] = new_pos[i, a]
                vel[i, a] = new_vel[i, a]
        if keep:
            record[k + 1] = pos
    return n_steps
