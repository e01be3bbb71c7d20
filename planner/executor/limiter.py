"""The vehicle limits and the certified safety filter: the last word on every law's velocity
(docs/model.md §3, §6).

A motion law proposes a desired velocity ``v*``; whatever the law, the executor then applies,
in this order::

    v*  <- 0                                  a hovering UAV holds still
    v*  <- v* min(1, P(|goal - x|) / |v*|)    arrival guard: a UAV bound for its own slot
                                              never flies faster than it can stop there
    v*  <- (goal - x) / dt                    landing: within arrive_tolerance, slower than
                                              arrive_speed_tolerance, when that step and the
                                              stop after it are both within the limits
    c   =  clamp(v_t, v*)                     the vehicle limits (below)
    v_{t+1} = c     if c's braking corridor clears the ground and (filter on) every other
                    UAV's corridors by d_safe
            = f     otherwise, f = (|v_t| - b dt)^+ v_t / |v_t|       (brake in line)
    x_{t+1} = x_t + v_{t+1} dt

The limits are the scenario's :class:`~planner.model.vehicle.VehicleProfile`
(``Scenario.profile``). Isotropic (the point mass of ``v_max``, ``a_max``, the default):
``clamp = clip_norm(v_t + clip_norm(v* - v_t, a_max dt), v_max)`` and every brake rate is
``b = a_max``. Per-axis: ``clamp`` projects the change onto the acceleration cylinder and
the result onto the speed cylinder, and ``b = b(v/|v|)`` is the largest rate of braking in
line along the direction (:mod:`planner.executor.axes`). Both ``c`` and ``f`` keep every
limit of the profile; no later stage changes a velocity, so these are the limits of every
step, arrival steps included.

Braking corridor. With braking at ``b`` the speed sequence ``s, s - b dt, ...`` covers
``L_b(s) = dt sum_{k=1..m} (s - k b dt)``, ``m = floor(s / (b dt))``. The corridor of a UAV at
``x`` with velocity ``v`` is the segment ``[x, x + v/|v| L_b(|v|)]``, ``b = b(v/|v|)`` (a
point at rest); the corridor of a candidate ``c`` is ``[x, x + c/|c| (|c| dt + L_b(|c|))]``,
``b = b(c/|c|)``: this step's motion followed by braking. Braking in line (``f``) keeps the
direction, hence the rate: it keeps a UAV inside its corridor, and its next corridor is the
tail of the current one.

Certificate (docs/model.md §3.3). If every two corridors are at least ``d_safe`` apart and every
corridor lies above ``ground_clearance`` at the start of a step, then so they are at the start
of the next, and no two UAVs come within ``d_safe`` of each other, nor any UAV below the
clearance, at any instant of the step: UAV ``i`` keeps ``c_i`` only if its candidate corridor
clears both the candidate and the current corridor of every ``j``, whatever ``j`` then does.
At ``t = 0`` the UAVs are at rest (corridors are points), so starts ``d_safe`` apart above the
clearance suffice. Pairs that start closer are exempt while they are (they are reported).
"""

from __future__ import annotations

import numpy as np

from planner.executor.axes import brake_floor, brake_rate, clamp_per_axis, within_per_axis
from planner.model.scenario import Scenario
from planner.model.vehicle import VehicleProfile

__all__ = ["clamp_velocity", "braking_length", "stop_speed", "arrival_guard", "landing",
           "segment_distance_pairs", "limit_velocity", "filter_cutoff", "FILTER_MARGIN_M",
           "ARRIVE_BRAKE_FRACTION"]

#: [m] a candidate corridor must clear others by d_safe plus this (floating-point slack)
FILTER_MARGIN_M = 1e-6
#: [-] the arrival guard plans its stop with this fraction of the brake rate (the rest is
#: room for the steering that keeps a UAV on the line to its slot)
ARRIVE_BRAKE_FRACTION = 0.9


def clamp_velocity(v: np.ndarray, v_desired: np.ndarray, *, a_max: float, v_max: float,
                   dt: float) -> np.ndarray:
    """Clip the velocity change to ``a_max dt`` and then the speed to ``v_max``.

    The speed clip is the projection onto the ``v_max`` ball, so the result also satisfies
    ``|v_new - v| <= a_max dt`` whenever ``|v| <= v_max`` (both balls are convex and the
    projection onto one does not leave the other's intersection with the segment).
    """
    dv = v_desired - v
    dv_norm = np.linalg.norm(dv, axis=-1, keepdims=True)
    dv = dv * np.minimum(1.0, a_max * dt / np.maximum(dv_norm, 1e-300))
    v_new = v + dv
    speed = np.linalg.norm(v_new, axis=-1, keepdims=True)
    return v_new * np.minimum(1.0, v_max / np.maximum(speed, 1e-300))


def braking_length(speed, *, brake: float, dt: float) -> np.ndarray:
    """``L(s)`` [m]: distance covered while braking from speed ``s`` at ``brake`` per step
    (speeds ``s - k brake dt``, ``k = 1..m``, each held for ``dt``)."""
    s = np.asarray(speed, dtype=float)
    q = brake * dt
    m = np.floor(s / q * (1 + 1e-12))
    return dt * (m * s - q * m * (m + 1) / 2)


def stop_speed(distance, *, brake: float, dt: float) -> np.ndarray:
    """Largest speed [m/s] from which one step at that speed and then braking in line at
    ``brake`` (:func:`braking_length`) stay within ``distance`` [m]; ``distance / dt`` below
    one braking step, so the last step lands on the point exactly.

    The covered distance ``g(v) = dt v + L(v)`` is increasing and piecewise linear: on
    ``m q <= v < (m + 1) q`` (``q = brake dt``) it is ``dt ((m + 1) v - q m (m + 1) / 2)``,
    and ``g(m q) = dt q m (m + 1) / 2``. So ``m`` is the largest integer with
    ``g(m q) <= d`` and ``v = (d / dt + q m (m + 1) / 2) / (m + 1)`` (the discrete
    counterpart of ``sqrt(2 brake d)``)."""
    d = np.maximum(np.asarray(distance, dtype=float), 0.0)
    q = brake * dt
    m = np.floor(np.sqrt(0.25 + 2.0 * d / (q * dt)) - 0.5)
    m = np.where(dt * q * m * (m + 1) / 2 > d, m - 1, m)  # guard the floor against rounding
    return (d / dt + q * m * (m + 1) / 2) / (m + 1)


def arrival_guard(pos: np.ndarray, v: np.ndarray, goal: np.ndarray, active: np.ndarray, *,
                  brake: float, dt: float) -> np.ndarray:
    """Cap the speed of the ``active`` UAVs at :func:`stop_speed` of their distance to
    ``goal``: they can always come to rest on it and, once close, land on it exactly."""
    if not np.any(active):
        return v
    cap = stop_speed(np.linalg.norm(goal - pos, axis=-1), brake=brake, dt=dt)
    speed = np.linalg.norm(v, axis=-1)
    scale = np.where(active & (speed > cap), cap / np.maximum(speed, 1e-300), 1.0)
    return v * scale[..., None]


def landing(pos: np.ndarray, vel: np.ndarray, v: np.ndarray, goal: np.ndarray,
            active: np.ndarray, *, capture_radius: float, capture_speed: float, a_max: float,
            dt: float, profile: VehicleProfile | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The landing step: an ``active`` UAV closer than ``capture_radius`` to its goal and no
    faster than ``capture_speed`` flies ``u = (goal - x) / dt`` when ``|u - v_t|`` and
    ``|u|`` are both at most ``a_max dt`` (this step and the stop after it are within the
    limit). With a per-axis ``profile`` instead: ``u - v_t`` and ``-u`` within its
    acceleration limits times ``dt`` and ``u`` within its speed limits. Returns the
    velocities and the ``(batch, n)`` mask of landing UAVs."""
    u = (goal - pos) / dt
    land = (active & (np.linalg.norm(goal - pos, axis=-1) < capture_radius)
            & (np.linalg.norm(vel, axis=-1) <= capture_speed))
    if profile is None or profile.isotropic:
        step = a_max * dt * (1 + 1e-12)
        land &= (np.linalg.norm(u - vel, axis=-1) <= step) & (np.linalg.norm(u, axis=-1) <= step)
    else:
        p = profile
        acc = dict(radius=p.a_xy * dt, low=-p.a_down * dt, high=p.a_up * dt)
        land &= (within_per_axis(u - vel, **acc) & within_per_axis(-u, **acc)
                 & within_per_axis(u, radius=p.v_xy, low=-p.v_down, high=p.v_up))
    if not np.any(land):
        return v, land
    return np.where(land[..., None], u, v), land


def _corridor(v: np.ndarray, length: np.ndarray) -> np.ndarray:
    """Corridor vectors ``v/|v| * length`` ``(batch, n, 3)`` (0 at rest)."""
    speed = np.linalg.norm(v, axis=-1)
    return v * (length / np.maximum(speed, 1e-300))[..., None]


def _sweep(speed, brake, dt: float):
    """``g(s) = s dt + L(s)`` [m]: one step at speed ``s``, then braking in line at
    ``brake`` — the length of a candidate's corridor."""
    return speed * dt + braking_length(speed, brake=brake, dt=dt)


def _brake(v: np.ndarray, prof: VehicleProfile):
    """The rate [m/s^2] of braking in line from velocities ``v`` ``(batch, n, 3)``:
    ``a_max`` (a float) for an isotropic profile, else :func:`planner.executor.axes.
    brake_rate` of each direction ``(batch, n)``."""
    return prof.a_xy if prof.isotropic else brake_rate(v, prof)


def _clamp(vel: np.ndarray, v: np.ndarray, prof: VehicleProfile, dt: float) -> np.ndarray:
    """The vehicle limits: :func:`clamp_velocity` (isotropic) or
    :func:`planner.executor.axes.clamp_per_axis`."""
    if prof.isotropic:
        return clamp_velocity(vel, v, a_max=prof.a_xy, v_max=prof.v_xy, dt=dt)
    return clamp_per_axis(vel, v, prof, dt)


def _candidate_corridor(c: np.ndarray, prof: VehicleProfile, dt: float) -> np.ndarray:
    """The corridor vector of candidate velocities ``c`` ``(batch, n, 3)``."""
    return _corridor(c, _sweep(np.linalg.norm(c, axis=-1), _brake(c, prof), dt))


def _reach(speed, prof: VehicleProfile, dt: float):
    """The longest corridor [m] a UAV at ``speed`` can have this step: a candidate is no
    faster than ``min(speed_bound, |v| + accel_bound dt)`` and no direction brakes slower
    than :func:`planner.executor.axes.brake_floor` (``L`` grows with the speed and shrinks
    with the rate)."""
    top = np.minimum(prof.speed_bound, speed + prof.accel_bound * dt)
    return _sweep(top, brake_floor(prof), dt)


def _onto_floor(pos, c, goal, land, clearance: float, dt: float):
    """``(c, floor)``: the landing steps onto a goal exactly at the clearance (a pad on the
    ground), ``floor``, with ``c_z`` raised by ulps until ``z + c_z dt`` is not below it.
    Such a step ends on its goal and stops there, so its corridor is ``[x, goal]``, which
    the ground check's ``z + u_z`` could refuse for a rounding (the UAV then waited a few
    centimetres over its pad for ever). Goals above the clearance are not touched."""
    floor = land & (goal[..., 2] == clearance)
    if not np.any(floor):
        return c, None
    c = c.copy()
    for _ in range(8):
        low = floor & (pos[..., 2] + c[..., 2] * dt < clearance)
        if not np.any(low):
            break
        c[..., 2] = np.where(low, np.nextafter(c[..., 2], np.inf), c[..., 2])
    return c, floor & (pos[..., 2] + c[..., 2] * dt >= clearance)


def _clears_ground(pos: np.ndarray, u: np.ndarray, sc: Scenario) -> np.ndarray:
    """``(batch, n)`` bool: the corridors ``pos -> pos + u`` stay at or above the clearance."""
    return pos[..., 2] + np.minimum(u[..., 2], 0.0) >= sc.clearance


def limit_velocity(pos: np.ndarray, vel: np.ndarray, v_star: np.ndarray, hovering: np.ndarray,
                   scenario: Scenario, *, goal: np.ndarray | None = None,
                   own_goal: np.ndarray | None = None, filtered: bool = False,
                   distance: np.ndarray | None = None,
                   hood=None) -> tuple[np.ndarray, np.ndarray]:
    """The velocity of the next step ``(batch, n, 3)`` [m/s] and, per trial, the number of
    UAVs the safety filter made brake ``(batch,)``.

    Parameters
    ----------
    pos, vel, v_star : (batch, n, 3) float — positions, velocities, the law's desired velocity
    hovering : (batch, n) bool — UAVs holding their slot (v* = 0)
    scenario : Scenario — ``profile`` (the limits), ``dt``, ``safe_distance``,
        ``ground_clearance``
    goal, own_goal : (batch, n, 3), (batch, n) bool, optional — the arrival guard's slots and
        the UAVs it applies to
    filtered : bool — apply the pair safety filter (the ground is always a constraint)
    distance : (batch, n, n) float, optional — current pair distances (exempts pairs that are
        already closer than ``d_safe``)
    hood : planner.executor.neighbors.Neighbourhood, optional — the pair lists of ``pos``:
        the filter's near pairs come from them (the sparse path; no ``(n, n)`` array)
    """
    sc, prof = scenario, scenario.profile
    dt = sc.dt
    v = np.where(hovering[..., None], 0.0, v_star)
    land = None
    if goal is not None and own_goal is not None:
        active = own_goal & ~hovering
        v = arrival_guard(pos, v, goal, active, brake=ARRIVE_BRAKE_FRACTION * _brake(v, prof),
                          dt=dt)
        v, land = landing(pos, vel, v, goal, active, capture_radius=sc.arrive_tolerance,
                          capture_speed=sc.arrive_speed_tolerance, a_max=prof.a_xy, dt=dt,
                          profile=prof)
    c = _clamp(vel, v, prof, dt)
    floor = None
    if land is not None and np.any(land):
        c = np.where(land[..., None], v, c)  # exact: within both limits by construction
        c, floor = _onto_floor(pos, c, goal, land, sc.clearance, dt)
    u = _candidate_corridor(c, prof, dt)
    accept = _clears_ground(pos, u, sc)
    if floor is not None:
        accept |= floor
    speed = np.linalg.norm(vel, axis=-1)
    b_vel = _brake(vel, prof)  # braking in line from v_t: f and the current corridor w
    f = vel * (np.maximum(speed - b_vel * dt, 0.0) / np.maximum(speed, 1e-300))[..., None]
    braked = np.zeros(pos.shape[0], dtype=np.int64)
    if filtered and pos.shape[1] > 1:
        w = _corridor(vel, braking_length(speed, brake=b_vel, dt=dt))
        need = sc.separation + FILTER_MARGIN_M
        pairs = _near_pairs(pos, speed, sc, need, distance, hood)
        bad, hits = _conflicts(pos, u, w, u, need, pairs)
        first = ~bad
        if np.any(accept & bad):
            # second try for the UAVs refused: slide, i.e. drop the approach toward every
            # neighbour it conflicts with; checked against the others' final choices
            # (accepted: their candidate; refused: their slide or a brake inside w)
            c2 = _clamp(vel, _slide(pos, v, hits), prof, dt)
            u2 = _candidate_corridor(c2, prof, dt)
            retry = accept & bad
            u_other = np.where(retry[..., None], u2, u)
            ok2 = ~_conflicts(pos, u2, w, u_other, need, pairs)[0] & _clears_ground(pos, u2, sc)
            ok2 &= retry
            c = np.where(ok2[..., None], c2, c)
            first |= ok2
        braked = np.sum(accept & ~first & np.any(c != f, axis=-1), axis=1)
        accept &= first
    return np.where(accept[..., None], c, f), braked


def _near_pairs(pos, speed, sc, need, distance, hood=None):
    """Index arrays ``(b, i, j)``, ``i != j``, of the pairs whose corridors can come within
    ``need`` this step: any corridor of UAV ``i`` (its current one or a candidate) is no
    longer than its :func:`_reach` ``g_i``, so pairs farther apart than ``g_i + g_j + need``
    cannot conflict. Pairs already closer than ``d_safe`` are exempt (docs/model.md §3.3)."""
    reach = _reach(speed, sc.profile, sc.dt)
    if hood is not None:
        # every near pair is within twice the trial's largest reach plus need; the hood's
        # pairs come in the dense (b, i, j) order and leave out receivers that stand still
        # (hovering: c = f = 0 whatever their conflicts, and a pair's conflict for the
        # other UAV is its own row)
        b, i, j, d = hood.directed_pairs_with_distance(2.0 * reach.max(axis=1) + need)
        keep = (d < reach[b, i] + reach[b, j] + need) & (d >= sc.separation)
        return b[keep], i[keep], j[keep]
    if distance is None:
        from planner.executor.fields import pair_distance

        distance = pair_distance(pos)
    near = distance < reach[:, :, None] + reach[:, None, :] + need
    near &= distance >= sc.separation  # also drops i == j
    return np.nonzero(near)


def filter_cutoff(scenario: Scenario) -> float:
    """[m] The farthest pair the safety filter can look at in any step: twice the longest
    corridor (at the profile's ``speed_bound``, braking at its least rate) plus ``d_safe``
    (the radius of the sparse path's near pairs)."""
    prof = scenario.profile
    return float(2.0 * _sweep(prof.speed_bound, brake_floor(prof), scenario.dt)
                 + scenario.separation + FILTER_MARGIN_M)


def segment_distance_pairs(p, u, q, w) -> np.ndarray:
    """Least distance ``(P,)`` between segments ``p_k + s u_k`` and ``q_k + t w_k``,
    ``s, t in [0, 1]``, rows of ``(P, 3)`` arrays (closest points of two segments, clamped,
    as in Ericson, *Real-Time Collision Detection*, 2005, §5.1.9)."""
    r = p - q
    a = np.einsum("ij,ij->i", u, u)
    e = np.einsum("ij,ij->i", w, w)
    b = np.einsum("ij,ij->i", u, w)
    c = np.einsum("ij,ij->i", u, r)
    f = np.einsum("ij,ij->i", w, r)
    tiny = 1e-18
    a_ok, e_ok = a > tiny, e > tiny
    a_s, e_s = np.where(a_ok, a, 1.0), np.where(e_ok, e, 1.0)
    denom = a * e - b * b
    s = np.where(denom > 1e-12 * a * e + tiny,
                 np.clip((b * f - c * e) / np.where(denom > 0, denom, 1.0), 0.0, 1.0), 0.0)
    t = (b * s + f) / e_s
    s = np.where(t < 0.0, np.clip(-c / a_s, 0.0, 1.0),
                 np.where(t > 1.0, np.clip((b - c) / a_s, 0.0, 1.0), s))
    t = np.clip(t, 0.0, 1.0)
    s = np.where(a_ok, s, 0.0)
    t = np.where(a_ok, np.where(e_ok, t, 0.0), np.where(e_ok, np.clip(f / e_s, 0.0, 1.0), 0.0))
    s = np.where(a_ok & ~e_ok, np.clip(-c / a_s, 0.0, 1.0), s)
    return np.linalg.norm(r + s[:, None] * u - t[:, None] * w, axis=1)


def _pair_conflicts(pos, u, w, u_other, need, pairs):
    """``(P,)`` bool over the pairs ``(b, i, j)``: corridor ``u_i`` comes within ``need`` of
    ``j``'s current corridor ``w_j`` or its chosen corridor ``u_other_j``."""
    b, i, j = pairs
    pi, ui, pj = pos[b, i], u[b, i], pos[b, j]
    return ((segment_distance_pairs(pi, ui, pj, u_other[b, j]) < need)
            | (segment_distance_pairs(pi, ui, pj, w[b, j]) < need))


def _conflicts(pos, u, w, u_other, need, pairs):
    """``(batch, n)`` bool: UAV ``i``'s corridor ``u_i`` conflicts with some neighbour; and
    the conflicting pairs ``(b, i, j)`` themselves."""
    out = np.zeros(pos.shape[:2], dtype=bool)
    b, i, j = pairs
    if len(b):
        hit = _pair_conflicts(pos, u, w, u_other, need, pairs)
        b, i, j = b[hit], i[hit], j[hit]
        out[b, i] = True
    return out, (b, i, j)


def _slide(pos, v, hits):
    """``v_i`` less its approach speed toward each neighbour ``j`` of the conflicting pairs
    ``hits``."""
    b, i, j = hits
    d = pos[b, j] - pos[b, i]
    rel = np.einsum("ij,ij->i", v[b, i], d)
    coef = np.where(rel > 0, rel / np.maximum(np.einsum("ij,ij->i", d, d), 1e-12), 0.0)
    out = v.copy()
    np.add.at(out, (b, i), -coef[:, None] * d)
    return out
