"""The motion-law stages of :func:`analysis.loop_reference.run_loop` in plain Python.

One function per stage of :meth:`planner.executor.laws.BoundHybrid.desired_velocity`, written
with ``math`` on Python floats and lists, one UAV or one pair at a time, with the same
equations in the same order as the batched numpy code; each names its counterpart:

- :func:`pair_geometry` — :func:`planner.executor.fields.pair_geometry`
- :func:`attraction` — :func:`planner.executor.fields.attraction_improved`
- :func:`source_ranges`, :func:`receiver_gain` —
  :meth:`planner.executor.laws.FieldParams.pair_gain_and_range`
- :func:`add_repulsion` — :func:`planner.executor.fields.repulsion_improved`
- :func:`stall_count` — the stall count of ``BoundHybrid.desired_velocity``
- :func:`add_escape` — :func:`planner.executor.fields.escape_force` (with
  :func:`planner.executor.laws.unit_vectors_from_uniforms` and ``PairGeometry.nearest``)
- :func:`braking_guard` — :func:`planner.executor.safety.braking_guard`
- :func:`desired_velocity` — :meth:`planner.executor.laws.BoundHybrid.desired_velocity`

Vectors are lists of three floats; pair tables are lists of ``n`` rows of ``n``.
"""

from __future__ import annotations

import math

from planner.executor.laws import HybridLaw, Reachability

__all__ = ["norm", "dot", "pair_geometry", "attraction", "source_ranges", "receiver_gain",
           "add_repulsion", "stall_count", "add_escape", "braking_guard", "desired_velocity"]


def norm(a) -> float:
    """``|a|`` of a 3-vector."""
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


def dot(a, b) -> float:
    """``a . b`` of two 3-vectors."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def pair_geometry(pos, dist, tiebreak, d_floor: float):
    """Clamped distances ``dcl[i][j]`` (``inf`` on the diagonal) and unit directions
    ``hat[i][j] = hat(p_i - p_j)`` from the pair distances ``dist`` of ``pos``; a pair closer
    than ``d_floor`` is clamped to it and pushed along ``hat(t_i - t_j)`` of the tie-break
    vectors. Counterpart: :func:`planner.executor.fields.pair_geometry`."""
    n = len(pos)
    dcl = [[math.inf] * n for _ in range(n)]
    hat = [[None] * n for _ in range(n)]
    for i in range(n):
        pi = pos[i]
        for j in range(i + 1, n):
            pj = pos[j]
            raw = dist[i][j]
            if raw < d_floor:
                td = [tiebreak[i][c] - tiebreak[j][c] for c in range(3)]
                tn = norm(td)
                h = [x / tn for x in td] if tn > 0 else [0.0, 0.0, 0.0]
                d = d_floor
            else:
                d = raw
                h = [(pi[0] - pj[0]) / d, (pi[1] - pj[1]) / d, (pi[2] - pj[2]) / d]
            dcl[i][j] = dcl[j][i] = d
            hat[i][j] = h
            hat[j][i] = [-h[0], -h[1], -h[2]]
    return dcl, hat


def attraction(pi, ti, k_att: float, sensing_radius: float):
    """The improved attraction on a UAV at ``pi`` toward ``ti`` (capped at
    ``k_a R_sense``) and its distance to ``ti``. Counterpart:
    :func:`planner.executor.fields.attraction_improved`."""
    diff = [ti[0] - pi[0], ti[1] - pi[1], ti[2] - pi[2]]
    to_goal = norm(diff)
    sc_att = 1.0 if to_goal <= sensing_radius else sensing_radius / max(to_goal, 1e-300)
    return [k_att * diff[c] * sc_att for c in range(3)], to_goal


def source_ranges(fp, sensing_radius: float, hovering) -> list[float]:
    """The repulsion range of each source UAV (the range part of
    :meth:`planner.executor.laws.FieldParams.pair_gain_and_range`)."""
    if fp.reachability is Reachability.HOVER_SHORT_RANGE:
        short = min(fp.hover_range, sensing_radius)
        return [short if h else sensing_radius for h in hovering]
    return [sensing_radius] * len(hovering)


def receiver_gain(fp, own_goal: bool, to_goal: float) -> float:
    """The repulsion gain of a receiving UAV (the gain part of
    :meth:`planner.executor.laws.FieldParams.pair_gain_and_range`)."""
    if fp.reachability is Reachability.GOAL_FADE and own_goal:
        return min(1.0, to_goal / fp.goal_fade_radius)
    return 1.0


def add_repulsion(force, i: int, dcl_i, hat_i, ranges, gain: float, k_rep: float) -> None:
    """Add to ``force`` the improved repulsion of every source ``j != i`` within its range on
    UAV ``i`` (row ``i`` of the pair tables). Counterpart:
    :func:`planner.executor.fields.repulsion_improved`."""
    for j in range(len(dcl_i)):
        if j == i:
            continue
        rng_j = ranges[j]
        d = dcl_i[j]
        if d < rng_j:
            mag = k_rep * (1.0 / d - 1.0 / rng_j) * (1.0 + 5.0 * math.exp(-d / rng_j))
            mag *= gain
            h = hat_i[j]
            force[0] += mag * h[0]
            force[1] += mag * h[1]
            force[2] += mag * h[2]


def stall_count(law: HybridLaw, vi, to_goal: float, hovering: bool, before: int) -> int:
    """Steps a UAV has been stalled (slow, away from its target, not hovering), 0 once it is
    not. Counterpart: the stall count of
    :meth:`planner.executor.laws.BoundHybrid.desired_velocity`."""
    stalled = norm(vi) < law.v_stall and to_goal > law.target_tolerance and not hovering
    return before + 1 if stalled else 0


def add_escape(force, i: int, pos, dcl_i, uniforms_i, beta_max: float) -> None:
    """Add to ``force`` the escape force ``beta hat((p_i - p_j) x n_rand)`` of UAV ``i``:
    ``j`` its nearest neighbour, ``n_rand`` and ``beta = beta_max u0`` from its draws
    ``(u0, u1, u2)``. Counterpart: :func:`planner.executor.fields.escape_force`, with
    :func:`planner.executor.laws.unit_vectors_from_uniforms` and ``PairGeometry.nearest``."""
    n = len(pos)
    pi = pos[i]
    u0, u1, u2 = uniforms_i
    j = min(range(n), key=lambda m: dcl_i[m]) if n > 1 else i
    z = 2.0 * u1 - 1.0
    phi = 2.0 * math.pi * u2
    rho = math.sqrt(max(0.0, 1.0 - z * z))
    nr = [rho * math.cos(phi), rho * math.sin(phi), z]
    a = [pi[c] - pos[j][c] for c in range(3)]
    cr = [a[1] * nr[2] - a[2] * nr[1], a[2] * nr[0] - a[0] * nr[2],
          a[0] * nr[1] - a[1] * nr[0]]
    cn = norm(cr)
    beta = beta_max * u0
    if cn > 1e-12:
        for c in range(3):
            force[c] += beta * cr[c] / cn


def braking_guard(v_star, dcl, hat, hovering, *, a_brake: float,
                  stop_distance: float, iterations: int = 2):
    """Cap each UAV's approach speed toward every neighbour at what it can still brake from
    (``iterations`` Jacobi sweeps; a neighbour flying away is not credited with its speed).
    Counterpart: :func:`planner.executor.safety.braking_guard`."""
    n = len(v_star)
    half = math.sqrt(0.5)
    v = [[0.0, 0.0, 0.0] if hovering[i] else v_star[i] for i in range(n)]
    full = [[math.sqrt(2.0 * a_brake * max(0.0, dcl[i][j] - stop_distance))
             if j != i else math.inf for j in range(n)] for i in range(n)]
    for _ in range(iterations):
        new_v = [list(x) for x in v]
        any_excess = False
        for i in range(n):
            for j in range(n):
                if j == i:
                    continue
                h = hat[i][j]
                own = -dot(v[i], h)  # i's approach speed toward j
                theirs = dot(v[j], h)  # j's approach speed toward i
                vlim = full[i][j] * half if theirs > 0 else full[i][j]
                excess = own - vlim
                if excess > 0:
                    any_excess = True
                    for c in range(3):
                        new_v[i][c] += excess * h[c]
        if not any_excess:
            break
        v = new_v
    return v


def desired_velocity(law: HybridLaw, scenario, swarm, geom, hovering, own_goal, uniforms,
                     stall):
    """``v* = omega v + eta F`` of every UAV (attraction, repulsion, escape on the stalled),
    behind the braking guard; and the new stall counts. ``geom`` is ``(dcl, hat)`` of
    :func:`pair_geometry`, ``swarm`` has ``pos``, ``vel`` and ``target``. Counterpart:
    :meth:`planner.executor.laws.BoundHybrid.desired_velocity`."""
    fp = law.fields
    R = scenario.sensing_radius
    dcl, hat = geom
    pos, vel, target = swarm.pos, swarm.vel, swarm.target
    ranges = source_ranges(fp, R, hovering)
    v_star, new_stall = [], []
    for i in range(len(pos)):
        vi = vel[i]
        force, to_goal = attraction(pos[i], target[i], fp.k_att, R)
        add_repulsion(force, i, dcl[i], hat[i], ranges,
                      receiver_gain(fp, own_goal[i], to_goal), fp.k_rep)
        cnt = stall_count(law, vi, to_goal, hovering[i], stall[i])
        new_stall.append(cnt)
        if cnt >= law.stall_steps:
            add_escape(force, i, pos, dcl[i], uniforms[i], law.beta_max)
        v_star.append([law.omega * vi[c] + law.eta * force[c] for c in range(3)])
    if law.braking:
        v_star = braking_guard(v_star, dcl, hat, hovering,
                               a_brake=law.brake_fraction * scenario.a_max,
                               stop_distance=law.brake_stop_distance)
    return v_star, new_stall
