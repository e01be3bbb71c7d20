"""The executor's step for ONE trial as plain Python loops over UAVs and pairs.

This is the "same work in plain Python" reference of ``python -m analysis.bench`` (issue 11):
the hybrid law of :class:`planner.executor.laws.HybridLaw` flown in the paper's two-phase
deployment, written with ``math`` on Python floats and lists, one UAV or one pair at a time,
with the same equations and in the same order as the batched numpy code:

- pair geometry (:func:`planner.executor.fields.pair_geometry`): distances clamped at
  ``d_floor``, coincident pairs pushed along the tie-break direction; each unordered pair's
  distance is computed once per step and reused (the tally's end-of-step distances are the
  next step's, as in the engine);
- the improved attraction and repulsion (:mod:`planner.executor.fields`) with the law's
  reachability rule (goal fade, hover short range or literal), the escape force on stalled
  UAVs (nearest-neighbour axis, the law's ``U(0, 1)`` draws), ``v* = omega v + eta F`` and the
  braking guard (:func:`planner.executor.safety.braking_guard`, Jacobi sweeps);
- the final limiter (:func:`planner.executor.limiter.limit_velocity`): hover hold, arrival
  guard, landing step, ``a_max`` / ``v_max`` clamp, ground corridor, and (``safety_filter``)
  the pair safety filter with its near-pair list, corridor conflicts and the slide retry;
- the deployment stages (:mod:`planner.executor.deployment`): trigger, arrivals, ready queue
  over the polar-grid candidates with their clearances;
- the continuous-time pair tally (:mod:`planner.executor.safety`) and the kinematic audit
  (:mod:`planner.executor.audit`).

Random numbers are drawn from the trial's generator exactly as
:func:`planner.executor.engine.run` draws them (starts, tie-break vectors, then the law's
draws ``64`` steps at a time), so for the same generator the result equals the engine's to
rounding (``tests/test_bench.py``: positions to 1e-9 m).

The same loops, compiled with numba on numpy arrays (each unique pair once per pass), are the
engine's kernel for this case: :mod:`planner.executor.compiled` (``run(kernel="numba")``).

Left out: the planned mode (``slots``, ``reference``) and the other motion laws — the bench
times the hybrid law in the two-phase mode only. Generating the random numbers and sampling
the starts use numpy (as the engine does); they are not part of the step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.executor.laws import HybridLaw, Reachability
from planner.executor.limiter import ARRIVE_BRAKE_FRACTION, FILTER_MARGIN_M
from planner.executor.state import Status
from planner.layouts.lattice import PolarGrid
from planner.model.scenario import Scenario

__all__ = ["LoopResult", "run_loop"]

_CHUNK = 64  # as planner.executor.engine._CHUNK
_LANDED_M = 1e-9  # as planner.executor.deployment.LANDED_M
ASSEMBLING, QUEUED, ASSIGNED, HOVERING, HOLDING = (int(s) for s in Status)


@dataclass(frozen=True)
class LoopResult:
    """What :func:`run_loop` ends with (arrays ``(n, ...)`` of one trial)."""

    final_pos: np.ndarray
    final_vel: np.ndarray
    status: np.ndarray
    assign_step: np.ndarray
    hover_step: np.ndarray
    trigger_step: int
    violations: int
    collisions: int
    min_pair_distance: float
    filter_brakes: int
    max_speed: float
    max_accel: float
    min_altitude: float
    ground_contacts: int
    steps: int


# ------------------------------------------------------------------ small vector helpers
def _norm(a) -> float:
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


def _dot(a, b) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _braking_length(s: float, brake: float, dt: float) -> float:
    q = brake * dt
    m = math.floor(s / q * (1 + 1e-12))
    return dt * (m * s - q * m * (m + 1) / 2)


def _stop_speed(d: float, brake: float, dt: float) -> float:
    d = max(d, 0.0)
    q = brake * dt
    m = math.floor(math.sqrt(0.25 + 2.0 * d / (q * dt)) - 0.5)
    if dt * q * m * (m + 1) / 2 > d:
        m -= 1
    return (d / dt + q * m * (m + 1) / 2) / (m + 1)


def _clamp(v, want, a_max: float, v_max: float, dt: float):
    dv = [want[0] - v[0], want[1] - v[1], want[2] - v[2]]
    k = min(1.0, a_max * dt / max(_norm(dv), 1e-300))
    out = [v[0] + dv[0] * k, v[1] + dv[1] * k, v[2] + dv[2] * k]
    k = min(1.0, v_max / max(_norm(out), 1e-300))
    return [out[0] * k, out[1] * k, out[2] * k]


def _corridor(v, length: float):
    k = length / max(_norm(v), 1e-300)
    return [v[0] * k, v[1] * k, v[2] * k]


def _segment_distance(p, u, q, w) -> float:
    """Least distance between segments ``p + s u`` and ``q + t w`` (as
    :func:`planner.executor.limiter.segment_distance_pairs`)."""
    r = [p[0] - q[0], p[1] - q[1], p[2] - q[2]]
    a, e, b = _dot(u, u), _dot(w, w), _dot(u, w)
    c, f = _dot(u, r), _dot(w, r)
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
    return _norm([r[0] + s * u[0] - t * w[0], r[1] + s * u[1] - t * w[1],
                  r[2] + s * u[2] - t * w[2]])


# ------------------------------------------------------------------ the run
def run_loop(scenario: Scenario, n: int, rng: np.random.Generator, *, steps: int,
             law: HybridLaw | None = None, grid: PolarGrid | None = None,
             safety_filter: bool | None = None, starts: np.ndarray | None = None,
             stop_when_settled: bool = False) -> LoopResult:
    """Fly one trial of ``n`` UAVs for ``steps`` steps with plain Python loops.

    ``rng`` is the trial's generator (``planner.model.rng.trial_rngs(seed, n, 1)[0]``); the
    draws follow :func:`planner.executor.engine.run` so both give the same flight.
    """
    sc = scenario
    law = law or HybridLaw()
    fp = law.fields
    filtered = law.safety_filter if safety_filter is None else bool(safety_filter)
    dt, a_max, v_max, R = sc.dt, sc.a_max, sc.v_max, sc.sensing_radius
    d_floor, k_att, k_rep = fp.d_floor, fp.k_att, fp.k_rep
    a_brake = law.brake_fraction * a_max
    d_safe, d_coll, z_low = sc.safe_distance, sc.collide_distance, sc.ground_clearance
    need = d_safe + FILTER_MARGIN_M
    t1 = [float(x) for x in sc.t1]
    normal = [float(x) for x in sc.normal]
    cands = [list(map(float, c)) for c in sc.to_world((grid or PolarGrid()).candidates())]
    separation = 2 * sc.safety_radius
    safe2 = separation**2 * (1 - 1e-12)
    half = math.sqrt(0.5)

    start = sc.sample_starts(n, rng) if starts is None else np.asarray(starts, float)
    tiebreak = rng.standard_normal((n, 3)).tolist()
    pos = start.tolist()
    vel = [[0.0, 0.0, 0.0] for _ in range(n)]
    status = [ASSEMBLING] * n
    target = [list(t1) for _ in range(n)]
    assign_step, hover_step = [-1] * n, [-1] * n
    trigger_step = -1
    clear2 = [math.inf] * len(cands)
    stall = [0] * n

    def raw_distance(p):
        d = [[0.0] * n for _ in range(n)]
        for i in range(n):
            pi = p[i]
            for j in range(i + 1, n):
                pj = p[j]
                d[i][j] = d[j][i] = math.sqrt((pi[0] - pj[0]) ** 2 + (pi[1] - pj[1]) ** 2
                                              + (pi[2] - pj[2]) ** 2)
        return d

    dist = raw_distance(pos)  # the tally's distances at the current positions
    violations = collisions = 0
    min_pair = math.inf
    for i in range(n):
        for j in range(i + 1, n):
            violations += dist[i][j] < d_safe
            collisions += dist[i][j] < d_coll
            min_pair = min(min_pair, dist[i][j])
    max_speed = max_accel = 0.0
    min_alt = min(p[2] for p in pos)
    ground_contacts = sum(p[2] < z_low for p in pos)
    brakes = 0
    block = None
    done = steps
    for k in range(steps):
        if stop_when_settled and all(s == HOVERING for s in status) \
                and not any(any(v) for v in vel):
            done = k
            break
        if k % _CHUNK == 0:
            block = rng.random((_CHUNK, n, law.n_uniforms)).tolist()
        uni = block[k % _CHUNK]
        count = k + 1
        hovering = [s == HOVERING for s in status]
        own_goal = [s == ASSIGNED for s in status]

        # ---- pair geometry: clamped distance and unit direction hat(p_i - p_j), i != j
        dcl = [[math.inf] * n for _ in range(n)]
        hat = [[None] * n for _ in range(n)]
        for i in range(n):
            pi = pos[i]
            for j in range(i + 1, n):
                pj = pos[j]
                raw = dist[i][j]
                if raw < d_floor:
                    td = [tiebreak[i][c] - tiebreak[j][c] for c in range(3)]
                    tn = _norm(td)
                    h = [x / tn for x in td] if tn > 0 else [0.0, 0.0, 0.0]
                    d = d_floor
                else:
                    d = raw
                    h = [(pi[0] - pj[0]) / d, (pi[1] - pj[1]) / d, (pi[2] - pj[2]) / d]
                dcl[i][j] = dcl[j][i] = d
                hat[i][j] = h
                hat[j][i] = [-h[0], -h[1], -h[2]]

        # ---- hybrid law: attraction + repulsion + escape, inertia, braking guard
        v_star = []
        new_stall = []
        for i in range(n):
            pi, ti, vi = pos[i], target[i], vel[i]
            diff = [ti[0] - pi[0], ti[1] - pi[1], ti[2] - pi[2]]
            to_goal = _norm(diff)
            sc_att = 1.0 if to_goal <= R else R / max(to_goal, 1e-300)
            force = [k_att * diff[c] * sc_att for c in range(3)]
            gain = 1.0
            if fp.reachability is Reachability.GOAL_FADE and own_goal[i]:
                gain = min(1.0, to_goal / fp.goal_fade_radius)
            for j in range(n):
                if j == i:
                    continue
                rng_j = R
                if fp.reachability is Reachability.HOVER_SHORT_RANGE and hovering[j]:
                    rng_j = min(fp.hover_range, R)
                d = dcl[i][j]
                if d < rng_j:
                    mag = k_rep * (1.0 / d - 1.0 / rng_j) * (1.0 + 5.0 * math.exp(-d / rng_j))
                    mag *= gain
                    h = hat[i][j]
                    force[0] += mag * h[0]
                    force[1] += mag * h[1]
                    force[2] += mag * h[2]
            stalled = (_norm(vi) < law.v_stall and to_goal > law.target_tolerance
                       and not hovering[i])
            cnt = stall[i] + 1 if stalled else 0
            new_stall.append(cnt)
            if cnt >= law.stall_steps:
                u0, u1, u2 = uni[i]
                j = min(range(n), key=lambda m: dcl[i][m]) if n > 1 else i
                z = 2.0 * u1 - 1.0
                phi = 2.0 * math.pi * u2
                rho = math.sqrt(max(0.0, 1.0 - z * z))
                nr = [rho * math.cos(phi), rho * math.sin(phi), z]
                a = [pi[c] - pos[j][c] for c in range(3)]
                cr = [a[1] * nr[2] - a[2] * nr[1], a[2] * nr[0] - a[0] * nr[2],
                      a[0] * nr[1] - a[1] * nr[0]]
                cn = _norm(cr)
                beta = law.beta_max * u0
                if cn > 1e-12:
                    for c in range(3):
                        force[c] += beta * cr[c] / cn
            v_star.append([law.omega * vi[c] + law.eta * force[c] for c in range(3)])
        stall = new_stall
        v = [[0.0, 0.0, 0.0] if hovering[i] else v_star[i] for i in range(n)]
        if law.braking:
            full = [[math.sqrt(2.0 * a_brake * max(0.0, dcl[i][j] - law.brake_stop_distance))
                     if j != i else math.inf for j in range(n)] for i in range(n)]
            for _ in range(2):
                new_v = [list(x) for x in v]
                any_excess = False
                for i in range(n):
                    for j in range(n):
                        if j == i:
                            continue
                        h = hat[i][j]
                        own = -_dot(v[i], h)  # i's approach speed toward j
                        theirs = _dot(v[j], h)  # j's approach speed toward i
                        vlim = full[i][j] * half if theirs > 0 else full[i][j]
                        excess = own - vlim
                        if excess > 0:
                            any_excess = True
                            for c in range(3):
                                new_v[i][c] += excess * h[c]
                if not any_excess:
                    break
                v = new_v

        # ---- limiter: hover hold, arrival guard, landing, clamp, ground, safety filter
        land = [False] * n
        for i in range(n):
            if hovering[i]:
                v[i] = [0.0, 0.0, 0.0]
            elif own_goal[i]:
                g = [target[i][c] - pos[i][c] for c in range(3)]
                gd = _norm(g)
                cap = _stop_speed(gd, ARRIVE_BRAKE_FRACTION * a_max, dt)
                s = _norm(v[i])
                if s > cap:
                    v[i] = [x * (cap / max(s, 1e-300)) for x in v[i]]
                u = [x / dt for x in g]
                step = a_max * dt * (1 + 1e-12)
                if (gd < sc.arrive_tolerance and _norm(vel[i]) <= sc.arrive_speed_tolerance
                        and _norm([u[c] - vel[i][c] for c in range(3)]) <= step
                        and _norm(u) <= step):
                    land[i] = True
                    v[i] = u
        cand = [v[i] if land[i] else _clamp(vel[i], v[i], a_max, v_max, dt)
                for i in range(n)]
        ucor, accept, brake_v, speed = [], [], [], []
        for i in range(n):
            cl = _norm(cand[i])
            ucor.append(_corridor(cand[i], cl * dt + _braking_length(cl, a_max, dt)))
            accept.append(pos[i][2] + min(ucor[i][2], 0.0) >= z_low)
            s = _norm(vel[i])
            speed.append(s)
            kf = max(s - a_max * dt, 0.0) / max(s, 1e-300)
            brake_v.append([x * kf for x in vel[i]])
        if filtered and n > 1:
            wcor = [_corridor(vel[i], _braking_length(speed[i], a_max, dt)) for i in range(n)]
            reach = []
            for i in range(n):
                top = min(v_max, speed[i] + a_max * dt)
                reach.append(top * dt + _braking_length(top, a_max, dt))
            pairs = [(i, j) for i in range(n) for j in range(n)
                     if dist[i][j] < reach[i] + reach[j] + need and dist[i][j] >= d_safe
                     and i != j]

            def conflict(i, j, u_i, u_other_j):
                return (_segment_distance(pos[i], u_i, pos[j], u_other_j) < need
                        or _segment_distance(pos[i], u_i, pos[j], wcor[j]) < need)

            bad = [False] * n
            for i, j in pairs:
                if not bad[i] and conflict(i, j, ucor[i], ucor[j]):
                    bad[i] = True
            first = [not b for b in bad]
            if any(accept[i] and bad[i] for i in range(n)):
                v2 = [list(x) for x in v]
                for i, j in pairs:  # slide: drop the approach toward each conflicting j
                    if bad[i] and conflict(i, j, ucor[i], ucor[j]):
                        d = [pos[j][c] - pos[i][c] for c in range(3)]
                        rel = _dot(v[i], d)
                        if rel > 0:
                            coef = rel / max(_dot(d, d), 1e-12)
                            for c in range(3):
                                v2[i][c] -= coef * d[c]
                c2, u2 = [], []
                for i in range(n):
                    ci = _clamp(vel[i], v2[i], a_max, v_max, dt)
                    cl = _norm(ci)
                    c2.append(ci)
                    u2.append(_corridor(ci, cl * dt + _braking_length(cl, a_max, dt)))
                retry = [accept[i] and bad[i] for i in range(n)]
                u_other = [u2[i] if retry[i] else ucor[i] for i in range(n)]
                hit2 = [False] * n
                for i, j in pairs:
                    if retry[i] and not hit2[i] and conflict(i, j, u2[i], u_other[j]):
                        hit2[i] = True
                for i in range(n):
                    if retry[i] and not hit2[i] and pos[i][2] + min(u2[i][2], 0.0) >= z_low:
                        cand[i] = c2[i]
                        first[i] = True
            for i in range(n):
                if accept[i] and not first[i] and cand[i] != brake_v[i]:
                    brakes += 1
                accept[i] = accept[i] and first[i]
        new_vel = [cand[i] if accept[i] else brake_v[i] for i in range(n)]
        new_pos = [[pos[i][c] + new_vel[i][c] * dt for c in range(3)] for i in range(n)]

        # ---- deployment stages: trigger, arrivals, ready queue
        if trigger_step < 0 and any(s == ASSEMBLING for s in status):
            best, who, hit = math.inf, -1, None
            for i in range(n):
                if status[i] != ASSEMBLING:
                    continue
                off0 = _dot([pos[i][c] - t1[c] for c in range(3)], normal)
                off1 = _dot([new_pos[i][c] - t1[c] for c in range(3)], normal)
                crossed = off0 * off1 < 0 and abs(off0) >= sc.plane_tolerance
                if crossed or abs(off1) < sc.plane_tolerance:
                    frac = off0 / (off0 - off1) if crossed else 1.0
                    if frac < best:
                        best, who = frac, i
            if who >= 0:
                hit = [pos[who][c] + best * (new_pos[who][c] - pos[who][c]) for c in range(3)]
                status = [QUEUED if s == ASSEMBLING else s for s in status]
                status[who] = ASSIGNED
                target[who] = hit
                assign_step[who] = count
                trigger_step = count
                for m, q in enumerate(cands):
                    clear2[m] = min(clear2[m], sum((hit[c] - q[c]) ** 2 for c in range(3)))
        for i in range(n):
            if (status[i] == ASSIGNED
                    and _norm([new_pos[i][c] - target[i][c] for c in range(3)]) <= _LANDED_M
                    and _norm(new_vel[i]) * dt <= _LANDED_M):
                status[i] = HOVERING
                hover_step[i] = count
        if any(s == QUEUED for s in status):
            head = min((i for i in range(n) if status[i] == QUEUED),
                       key=lambda i: _norm([new_pos[i][c] - t1[c] for c in range(3)]))
            idx = next((m for m, c2v in enumerate(clear2) if c2v >= safe2), None)
            if idx is not None:
                chosen = cands[idx]
                target[head] = list(chosen)
                for m, q in enumerate(cands):
                    clear2[m] = min(clear2[m], sum((q[c] - chosen[c]) ** 2 for c in range(3)))
                status[head] = ASSIGNED
                assign_step[head] = count
            else:
                for i in range(n):
                    if status[i] == QUEUED:
                        status[i] = HOLDING
                        target[i] = list(new_pos[i])

        # ---- continuous-time pair tally and kinematic audit
        new_dist = [[0.0] * n for _ in range(n)]
        for i in range(n):
            for j in range(i + 1, n):
                r0 = [pos[i][c] - pos[j][c] for c in range(3)]
                dr = [(new_pos[i][c] - pos[i][c]) - (new_pos[j][c] - pos[j][c])
                      for c in range(3)]
                dd = _dot(dr, dr)
                s = min(max(-_dot(r0, dr) / max(dd, 1e-300), 0.0), 1.0)
                seg = _norm([r0[c] + s * dr[c] for c in range(3)])
                d0 = dist[i][j]
                violations += seg < d_safe and d0 >= d_safe
                collisions += seg < d_coll and d0 >= d_coll
                min_pair = min(min_pair, seg)
                new_dist[i][j] = new_dist[j][i] = _norm([r0[c] + dr[c] for c in range(3)])
        for i in range(n):
            max_speed = max(max_speed, _norm(new_vel[i]))
            max_accel = max(max_accel,
                            _norm([new_vel[i][c] - vel[i][c] for c in range(3)]) / dt)
            z0, z1 = pos[i][2], new_pos[i][2]
            min_alt = min(min_alt, z1)
            ground_contacts += min(z0, z1) < z_low and z0 >= z_low
        pos, vel, dist = new_pos, new_vel, new_dist

    return LoopResult(
        final_pos=np.array(pos), final_vel=np.array(vel), status=np.array(status, np.int8),
        assign_step=np.array(assign_step), hover_step=np.array(hover_step),
        trigger_step=trigger_step, violations=int(violations), collisions=int(collisions),
        min_pair_distance=min_pair, filter_brakes=brakes, max_speed=max_speed,
        max_accel=max_accel, min_altitude=min_alt, ground_contacts=int(ground_contacts),
        steps=done)
