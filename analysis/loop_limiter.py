"""The final limiter of :func:`analysis.loop_reference.run_loop` in plain Python.

One function per stage of :func:`planner.executor.limiter.limit_velocity`, written with
``math`` on Python floats and lists, one UAV or one pair at a time, with the same equations
in the same order as the batched numpy code; each names its counterpart in
:mod:`planner.executor.limiter`:

- :func:`braking_length`, :func:`stop_speed`, :func:`clamp_velocity`, :func:`arrival_guard`,
  :func:`landing`, :func:`segment_distance` (``segment_distance_pairs``): the same names
  there;
- :func:`corridor`, :func:`candidate_corridor`, :func:`clears_ground`, :func:`stop_step`:
  ``_corridor``, ``_candidate_corridor``, ``_clears_ground`` and the brake ``f``;
- :func:`near_pairs`, :func:`pair_conflict`, :func:`conflicts`, :func:`slide`:
  ``_near_pairs``, ``_pair_conflicts``, ``_conflicts``, ``_slide``;
- :func:`safety_filter`: the ``filtered`` branch of ``limit_velocity`` (first try, slide
  retry);
- :func:`limit_velocity`: ``limit_velocity`` itself.
"""

from __future__ import annotations

import math

from analysis.loop_law import dot, norm
from planner.executor.limiter import ARRIVE_BRAKE_FRACTION, FILTER_MARGIN_M

__all__ = ["braking_length", "stop_speed", "clamp_velocity", "corridor", "candidate_corridor",
           "clears_ground", "stop_step", "segment_distance", "arrival_guard", "landing",
           "near_pairs", "pair_conflict", "conflicts", "slide", "safety_filter",
           "limit_velocity"]


def braking_length(s: float, brake: float, dt: float) -> float:
    """[m] Distance flown braking in line from speed ``s`` at ``brake`` in steps of ``dt``.
    Counterpart: :func:`planner.executor.limiter.braking_length`."""
    q = brake * dt
    m = math.floor(s / q * (1 + 1e-12))
    return dt * (m * s - q * m * (m + 1) / 2)


def stop_speed(d: float, brake: float, dt: float) -> float:
    """[m/s] The largest speed that can still stop within ``d``. Counterpart:
    :func:`planner.executor.limiter.stop_speed`."""
    d = max(d, 0.0)
    q = brake * dt
    m = math.floor(math.sqrt(0.25 + 2.0 * d / (q * dt)) - 0.5)
    if dt * q * m * (m + 1) / 2 > d:
        m -= 1
    return (d / dt + q * m * (m + 1) / 2) / (m + 1)


def clamp_velocity(v, want, a_max: float, v_max: float, dt: float):
    """``want`` reached from ``v`` within ``a_max dt``, then capped at ``v_max``.
    Counterpart: :func:`planner.executor.limiter.clamp_velocity`."""
    dv = [want[0] - v[0], want[1] - v[1], want[2] - v[2]]
    k = min(1.0, a_max * dt / max(norm(dv), 1e-300))
    out = [v[0] + dv[0] * k, v[1] + dv[1] * k, v[2] + dv[2] * k]
    k = min(1.0, v_max / max(norm(out), 1e-300))
    return [out[0] * k, out[1] * k, out[2] * k]


def corridor(v, length: float):
    """``v / |v| * length`` (0 at rest). Counterpart: ``limiter._corridor``."""
    k = length / max(norm(v), 1e-300)
    return [v[0] * k, v[1] * k, v[2] * k]


def candidate_corridor(c, a_max: float, dt: float):
    """The corridor of a candidate velocity: one step, then braking in line at ``a_max``.
    Counterpart: ``limiter._candidate_corridor``."""
    cl = norm(c)
    return corridor(c, cl * dt + braking_length(cl, a_max, dt))


def clears_ground(p, u, z_low: float) -> bool:
    """The corridor ``p -> p + u`` stays at or above ``z_low``. Counterpart:
    ``limiter._clears_ground``."""
    return p[2] + min(u[2], 0.0) >= z_low


def stop_step(v, speed: float, a_max: float, dt: float):
    """The velocity one full brake step after ``v`` (the fallback ``f`` of
    :func:`planner.executor.limiter.limit_velocity`)."""
    kf = max(speed - a_max * dt, 0.0) / max(speed, 1e-300)
    return [x * kf for x in v]


def segment_distance(p, u, q, w) -> float:
    """Least distance between segments ``p + s u`` and ``q + t w``, ``s, t in [0, 1]``.
    Counterpart: :func:`planner.executor.limiter.segment_distance_pairs`."""
    r = [p[0] - q[0], p[1] - q[1], p[2] - q[2]]
    a, e, b = dot(u, u), dot(w, w), dot(u, w)
    c, f = dot(u, r), dot(w, r)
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
    return norm([r[0] + s * u[0] - t * w[0], r[1] + s * u[1] - t * w[1],
                 r[2] + s * u[2] - t * w[2]])


def arrival_guard(p, v, goal, brake: float, dt: float):
    """``v`` capped at :func:`stop_speed` of the distance to ``goal``. Counterpart:
    :func:`planner.executor.limiter.arrival_guard`."""
    cap = stop_speed(norm([goal[c] - p[c] for c in range(3)]), brake, dt)
    s = norm(v)
    return [x * (cap / max(s, 1e-300)) for x in v] if s > cap else v


def landing(p, vel, v, goal, scenario):
    """The landing step ``u = (goal - p) / dt`` of a UAV close to ``goal`` and slow enough
    (``|u - v_t|`` and ``|u|`` within ``a_max dt``); returns the velocity and whether it lands.
    Counterpart: :func:`planner.executor.limiter.landing`."""
    sc = scenario
    g = [goal[c] - p[c] for c in range(3)]
    u = [x / sc.dt for x in g]
    step = sc.a_max * sc.dt * (1 + 1e-12)
    if (norm(g) < sc.arrive_tolerance and norm(vel) <= sc.arrive_speed_tolerance
            and norm([u[c] - vel[c] for c in range(3)]) <= step and norm(u) <= step):
        return u, True
    return v, False


def near_pairs(dist, speed, scenario, need: float):
    """The ordered pairs ``(i, j)``, ``i != j``, whose corridors can come within ``need`` this
    step, less those already closer than ``d_safe``. Counterpart: ``limiter._near_pairs``."""
    sc = scenario
    n = len(dist)
    reach = []
    for i in range(n):
        top = min(sc.v_max, speed[i] + sc.a_max * sc.dt)
        reach.append(top * sc.dt + braking_length(top, sc.a_max, sc.dt))
    return [(i, j) for i in range(n) for j in range(n)
            if dist[i][j] < reach[i] + reach[j] + need and dist[i][j] >= sc.separation
            and i != j]


def pair_conflict(pos, i: int, j: int, u_i, u_other_j, w_j, need: float) -> bool:
    """Corridor ``u_i`` of ``i`` comes within ``need`` of ``j``'s chosen corridor
    ``u_other_j`` or its current one ``w_j``. Counterpart: ``limiter._pair_conflicts``."""
    return (segment_distance(pos[i], u_i, pos[j], u_other_j) < need
            or segment_distance(pos[i], u_i, pos[j], w_j) < need)


def conflicts(pos, u, w, u_other, need: float, pairs, among=None) -> list[bool]:
    """Per UAV (of ``among``, default all): its corridor ``u_i`` conflicts with some
    neighbour of ``pairs``. Counterpart: ``limiter._conflicts``."""
    out = [False] * len(pos)
    for i, j in pairs:
        if (among is None or among[i]) and not out[i] \
                and pair_conflict(pos, i, j, u[i], u_other[j], w[j], need):
            out[i] = True
    return out


def slide(pos, v, u, w, need: float, pairs, bad):
    """``v_i`` of the refused UAVs less the approach toward each neighbour it conflicts with.
    Counterpart: ``limiter._slide``."""
    v2 = [list(x) for x in v]
    for i, j in pairs:
        if bad[i] and pair_conflict(pos, i, j, u[i], u[j], w[j], need):
            d = [pos[j][c] - pos[i][c] for c in range(3)]
            rel = dot(v[i], d)
            if rel > 0:
                coef = rel / max(dot(d, d), 1e-12)
                for c in range(3):
                    v2[i][c] -= coef * d[c]
    return v2


def safety_filter(pos, vel, v, speed, cand, ucor, accept, dist, scenario) -> list[bool]:
    """The pair safety filter: which UAVs keep a candidate (first try, or the slide retry,
    whose accepted velocities replace ``cand[i]``). Counterpart: the ``filtered`` branch of
    :func:`planner.executor.limiter.limit_velocity`."""
    sc = scenario
    n = len(pos)
    dt, a_max = sc.dt, sc.a_max
    need = sc.separation + FILTER_MARGIN_M
    wcor = [corridor(vel[i], braking_length(speed[i], a_max, dt)) for i in range(n)]
    pairs = near_pairs(dist, speed, sc, need)
    bad = conflicts(pos, ucor, wcor, ucor, need, pairs)
    first = [not b for b in bad]
    if any(accept[i] and bad[i] for i in range(n)):
        v2 = slide(pos, v, ucor, wcor, need, pairs, bad)
        c2 = [clamp_velocity(vel[i], v2[i], a_max, sc.v_max, dt) for i in range(n)]
        u2 = [candidate_corridor(c, a_max, dt) for c in c2]
        retry = [accept[i] and bad[i] for i in range(n)]
        u_other = [u2[i] if retry[i] else ucor[i] for i in range(n)]
        hit2 = conflicts(pos, u2, wcor, u_other, need, pairs, among=retry)
        for i in range(n):
            if retry[i] and not hit2[i] and clears_ground(pos[i], u2[i], sc.clearance):
                cand[i] = c2[i]
                first[i] = True
    return first


def limit_velocity(pos, vel, v_star, hovering, scenario, *, goal, own_goal, filtered: bool,
                   distance):
    """The next step's velocities and the number of UAVs the safety filter made brake: hover
    hold, arrival guard, landing, ``a_max`` / ``v_max`` clamp, ground corridor and (if
    ``filtered``) the pair safety filter. Counterpart:
    :func:`planner.executor.limiter.limit_velocity`."""
    sc = scenario
    n = len(pos)
    dt, a_max = sc.dt, sc.a_max
    v = list(v_star)
    land = [False] * n
    for i in range(n):
        if hovering[i]:
            v[i] = [0.0, 0.0, 0.0]
        elif own_goal[i]:
            v[i] = arrival_guard(pos[i], v[i], goal[i], ARRIVE_BRAKE_FRACTION * a_max, dt)
            v[i], land[i] = landing(pos[i], vel[i], v[i], goal[i], sc)
    cand = [v[i] if land[i] else clamp_velocity(vel[i], v[i], a_max, sc.v_max, dt)
            for i in range(n)]
    ucor = [candidate_corridor(c, a_max, dt) for c in cand]
    accept = [clears_ground(pos[i], ucor[i], sc.clearance) for i in range(n)]
    speed = [norm(x) for x in vel]
    brake_v = [stop_step(vel[i], speed[i], a_max, dt) for i in range(n)]
    brakes = 0
    if filtered and n > 1:
        first = safety_filter(pos, vel, v, speed, cand, ucor, accept, distance, sc)
        for i in range(n):
            if accept[i] and not first[i] and cand[i] != brake_v[i]:
                brakes += 1
            accept[i] = accept[i] and first[i]
    return [cand[i] if accept[i] else brake_v[i] for i in range(n)], brakes
