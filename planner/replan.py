"""The survivors' re-plan after a UAV loss (docs/model.md §10, steps 1-3 of
:mod:`planner.faults`): braking in line to rest, the new barrier of ``m`` slots, the
lexicographic assignment (fewest moved, then least sum of squares) and the waypoints of the
three legs that take the movers around the barrier.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from planner.model import checks
from planner.model.scenario import Scenario

__all__ = ["STAY_TOLERANCE", "LEG_HORIZON_S", "DETOUR_OFFSET", "detour_legs",
           "replan_slots", "stay_assignment", "reassign_survivors", "BrakeResult",
           "brake_to_rest"]

#: [m] a survivor this close to a slot of the new barrier counts as already on it
STAY_TOLERANCE = 1e-6
#: [s] most time one leg of the re-planned flight may take (it stops once all hover)
LEG_HORIZON_S = 120.0
#: detour plane's distance from the barrier plane, in units of ``d_safe + 2E`` (the
#: certificate's separation, :mod:`planner.model.margin`)
DETOUR_OFFSET = 2.0


def detour_legs(scenario: Scenario, pos: np.ndarray, goals: np.ndarray):
    """The waypoints of the three legs that take the movers around the barrier.

    Hovering neighbours on the barrier are ``2 R_s`` apart (4 m by default), so a straight
    in-plane line between two of them passes at most ``R_s`` from each: with the default
    ``R_s = d_safe`` no margin is left, and the safety filter (which keeps ``d_safe`` plus
    1e-6 m) stops the mover there. So a survivor that must move and is on the barrier plane
    leaves it first: (1) along the normal to the *detour plane*, ``DETOUR_OFFSET d_safe`` on
    the asset's side of the barrier (where the swarm came from); every mover then flies (2)
    to the point of the detour plane opposite its new slot, and (3) along the normal onto
    the slot. Movers off the plane (still in transit at the loss) hold still in leg 1.
    Survivors that stay have zero-length legs and hover throughout. Yields ``(trials, m, 3)``
    waypoints per leg.

    Leg 2 keeps the assignment's sum-of-squares optimality among the movers: its starts and
    ends are the movers' positions and slots shifted along the normal, and the slots all lie
    on one plane, so every assignment's cost changes by the same amount.
    """
    nrm = np.asarray(scenario.normal, float)
    h = DETOUR_OFFSET * scenario.separation
    stays = np.linalg.norm(goals - pos, axis=-1) <= STAY_TOLERANCE
    off = scenario.plane_offset(pos)
    on_plane = np.abs(off) <= scenario.plane_tolerance
    entry = np.where(on_plane[..., None], pos + (h - off)[..., None] * nrm, pos)
    above = goals + h * nrm
    for waypoints in (entry, above, goals):
        yield np.where(stays[..., None], goals, waypoints)


def _enclosing_radius(plane_points: np.ndarray, r: float) -> float:
    """[m] radius about ``T1`` (the plane origin) of the disks of radius ``r`` at
    ``plane_points``."""
    return float(np.linalg.norm(plane_points, axis=1).max() + r)


def replan_slots(scenario: Scenario, layout, m: int, *, budget=None, seed: int = 0):
    """The barrier of ``m`` slots for the survivors of ``layout`` (:mod:`planner.faults`,
    step 2).

    Returns ``(slots_world (m, 3), how)`` with ``how`` ``"subset"`` or ``"fresh"``."""
    from planner.layouts.build import build_layout

    m = checks.count("survivors", m)
    if m > layout.n:
        raise ValueError(f"survivors ({m}) cannot exceed the layout's {layout.n} slots")
    r = scenario.safety_radius
    keep = np.argsort(np.linalg.norm(layout.slots_plane, axis=1), kind="stable")[:m]
    subset_plane = layout.slots_plane[keep]
    fresh = build_layout(scenario, layout.method, m, seed=seed, budget=budget)
    if _enclosing_radius(fresh.slots_plane, r) < _enclosing_radius(subset_plane, r) - 1e-9:
        return fresh.slots_world, "fresh"
    return layout.slots_world[keep], "subset"


def stay_assignment(positions: np.ndarray, slots_world: np.ndarray) -> np.ndarray:
    """Lexicographic assignment (:mod:`planner.faults`, step 3): ``(m,)`` slot index per survivor,
    fewest moved first, then least sum of squared distances."""
    from scipy.optimize import linear_sum_assignment
    from scipy.spatial.distance import cdist

    p = checks.finite_array("positions", positions, (3,))
    q = checks.finite_array("slots_world", slots_world, (3,))
    d2 = cdist(p, q, "sqeuclidean")
    big = 1.0 + float(d2.sum())  # above any assignment's sum of squares
    cost = d2 + big * (d2 > STAY_TOLERANCE ** 2)
    rows, cols = linear_sum_assignment(cost)
    out = np.empty(len(p), dtype=np.int64)
    out[rows] = cols
    return out


def reassign_survivors(scenario, layout, pos: np.ndarray, m: int, *, budget, seed: int):
    """The new barrier and each trial's assignment to it (:mod:`planner.faults`, steps 2-3):
    ``(goals (trials, m, 3), moved (trials,), replan_s (trials,), how)``."""
    trials = len(pos)
    goals = np.empty_like(pos)
    moved, replan_s = np.zeros(trials, np.int64), np.zeros(trials)
    t0 = time.perf_counter()
    slots, kind = replan_slots(scenario, layout, m, budget=budget, seed=seed)  # same for all
    layout_s = time.perf_counter() - t0
    for b in range(trials):  # each trial's survivors are assigned to the new barrier
        t0 = time.perf_counter()
        assign = stay_assignment(pos[b], slots)
        replan_s[b] = layout_s + time.perf_counter() - t0
        goals[b] = slots[assign]
        moved[b] = int((np.linalg.norm(goals[b] - pos[b], axis=1) > STAY_TOLERANCE).sum())
    return goals, moved, replan_s, [kind] * trials


@dataclass(frozen=True)
class BrakeResult:
    """The survivors braking in line to rest, with the executor's safety and kinematic
    accounts of it (the same attributes as a :class:`~planner.executor.result.RunResult`'s).
    """

    scenario: Scenario
    steps: int
    final_pos: np.ndarray
    final_vel: np.ndarray
    collisions: np.ndarray
    violations: np.ndarray
    min_pair_distance: np.ndarray
    max_speed_mps: np.ndarray
    max_accel_mps2: np.ndarray
    min_altitude_m: np.ndarray
    ground_contacts: np.ndarray


def brake_to_rest(scenario: Scenario, pos: np.ndarray, vel: np.ndarray) -> BrakeResult:
    """Every UAV brakes in line at ``a_max`` until it is at rest: ``v <- v - min(|v|,
    a_max dt) v/|v|``, ``x <- x + v dt``, the move of the executor's step (under a per-axis
    vehicle profile at the rate of each UAV's direction instead,
    :func:`planner.executor.axes.brake_rate`). It is the safety
    filter's own fallback, so for a swarm that flew behind the filter the braking corridors
    are clear of each other and of the ground (docs/model.md §3.3); the continuous-time pair
    account and the kinematic audit of the executor check it here, step by step (a few
    steps of ``(batch, n, 3)`` arrays)."""
    from planner.executor import audit, safety

    p = checks.finite_array("positions", pos, (3,)).reshape(-1, pos.shape[-2], 3).copy()
    v = checks.finite_array("velocities", vel, (3,)).reshape(p.shape).copy()
    dt, prof = scenario.dt, scenario.profile
    speed = np.linalg.norm(v, axis=-1)
    unit = np.divide(v, speed[..., None], out=np.zeros_like(v), where=speed[..., None] > 0)
    if prof.isotropic:
        dec = prof.a_xy * dt
        steps = int(np.ceil(float(speed.max(initial=0.0)) / dec - 1e-12))
    else:
        from planner.executor.axes import brake_rate

        dec = brake_rate(v, prof) * dt
        steps = int(np.ceil(float((speed / dec).max(initial=0.0)) - 1e-12))
    tally = safety.start_tally(p, scenario)
    kin = audit.start_audit(p, scenario)
    for _ in range(steps):  # over steps, not UAVs
        speed = np.maximum(speed - dec, 0.0)
        v_new = unit * speed[..., None]
        p_new = p + v_new * dt
        tally = safety.tally_step(tally, p, p_new, scenario)
        kin = audit.audit_step(kin, p, p_new, v, v_new, scenario)
        p, v = p_new, v_new
    return BrakeResult(scenario, steps, p, v, tally.collisions, tally.violations,
                       tally.min_pair, kin.max_speed, kin.max_accel, kin.min_altitude,
                       kin.ground_contacts)
