"""Flying a mission through the executor, phase by phase (docs/model.md §12).

Each phase of :data:`planner.mission.mission.PHASES` is one planned run of
:func:`planner.executor.engine.run` behind the certified safety filter, with its
continuous-time pair tally and kinematic audit: the tracking law
(:class:`planner.executor.tracking.TrackingLaw`) on the straight-line reference from where
the UAVs are to the phase's goals, ``slot_separation = d_safe`` (takeoff points and pads are
waypoints, not barrier slots). A phase starts where and when the previous one ended (its
final positions and velocities), so the phases are contiguous in time and the flown
trajectory is one piece. A moving phase ends when every UAV is at rest on its goal (or after
:data:`SETTLE_MARGIN_S` beyond its reference, then reported unsettled); the hold runs until
``t_arrive + hold_s`` (:meth:`Mission.hold_until_step`, counted from the flown barrier).

The tracking law's repulsion range is ``min(3 m, pad spacing)``, so UAVs at rest on
neighbouring pads or takeoff points never push each other (a push there would keep a UAV
off the goal it must land on). Phase ``k``'s tie-break draws come from child ``k`` of the
seeding scheme (:func:`planner.model.rng.trial_rngs` of the plan's seed).
"""

from __future__ import annotations

import numpy as np

from planner.mission.mission import PHASES, Mission
from planner.mission.result import MissionResult, PhaseReport, axis_audit, limit_excess

__all__ = ["fly_mission", "mission_law", "SETTLE_MARGIN_S"]

#: [s] a moving phase may run this long past its reference before it is reported unsettled
SETTLE_MARGIN_S = 30.0


def mission_law(mission: Mission):
    """The tracking law a mission is flown with (module docstring)."""
    from planner.executor.tracking import TrackingLaw

    return TrackingLaw(repulsion_range=min(TrackingLaw().repulsion_range,
                                           mission.pad_spacing_m))


def _fly_phase(mission: Mission, pos, vel, goals, *, hold_steps: int | None, law, rng):
    """One phase from ``pos`` (velocities ``vel``, ``None``: at rest) to ``goals``: a hold
    of ``hold_steps`` steps, or (``None``) a move that stops once every UAV is at rest on its
    goal, at most :data:`SETTLE_MARGIN_S` after its reference ends."""
    from planner.executor.engine import run
    from planner.executor.reference import straight_line_reference

    sc = mission.scenario
    ref = straight_line_reference(sc, pos, goals)
    steps = hold_steps
    if steps is None:
        steps = int(ref.steps[0]) + 1 + int(np.ceil(SETTLE_MARGIN_S / sc.dt))
    moving = vel is not None and np.any(vel)
    return run(sc, mission.n, [rng], law=law, starts=pos[None], slots=goals[None],
               reference=ref, record=True, horizon_s=steps * sc.dt,
               stop_when_settled=hold_steps is None, slot_separation=sc.safe_distance,
               velocities=vel[None] if moving else None)


def _report(name: str, start: int, res, traj: np.ndarray, mission: Mission) -> PhaseReport:
    audit = axis_audit(traj, mission.scenario.dt)
    settled = bool(np.all(res.hover_step[0] >= 0))
    return PhaseReport(
        name=name, start_step=start, end_step=start + int(res.steps), dt=mission.scenario.dt,
        settled=settled, min_separation_m=float(res.min_pair_distance[0]),
        violations=int(res.violations[0]), collisions=int(res.collisions[0]),
        filter_brakes=int(res.filter_brakes[0]), ground_contacts=int(res.ground_contacts[0]),
        min_altitude_m=float(res.min_altitude_m[0]), audit=audit,
        exceeded=limit_excess(audit, mission.scenario.profile))


def _still(name: str, step: int, pos: np.ndarray, mission: Mission) -> PhaseReport:
    """A phase of no steps (a hold that ends as it starts): the UAVs at rest at ``pos``."""
    from planner.model.geometry import min_pair_distance

    traj = pos[None]
    audit = axis_audit(traj, mission.scenario.dt)
    return PhaseReport(name, step, step, mission.scenario.dt, True,
                       float(min_pair_distance(pos)) if mission.n > 1 else float("inf"),
                       0, 0, 0, 0, float(pos[:, 2].min()), audit, {})


def fly_mission(mission: Mission, *, law=None) -> MissionResult:
    """Fly every phase of ``mission`` (module docstring); ``law`` default
    :func:`mission_law`."""
    from planner.model.rng import trial_rngs

    if not isinstance(mission, Mission):
        raise ValueError(f"mission must be a Mission, got {type(mission).__name__}")
    sc = mission.scenario
    law = mission_law(mission) if law is None else law
    rngs = trial_rngs(mission.plan.seed, mission.n, len(PHASES))
    pos, vel, step = mission.pads.copy(), None, 0
    pieces, reports, barrier = [pos[None]], [], float("inf")
    for k, (name, _, goals) in enumerate(mission.legs()):
        hold = mission.hold_until_step(step) - step if name == "hold" else None
        if hold == 0:
            reports.append(_still(name, step, pos, mission))
            continue
        res = _fly_phase(mission, pos, vel, goals, hold_steps=hold, law=law, rng=rngs[k])
        traj = res.trajectory[:, 0]
        report = _report(name, step, res, traj, mission)
        if name == "transit" and report.settled:
            barrier = (step + int(res.hover_step[0].max())) * sc.dt
        reports.append(report)
        pieces.append(traj[1:])
        pos, vel = res.final_pos[0].copy(), res.final_vel[0].copy()
        step = report.end_step
    return MissionResult(mission, tuple(reports), np.concatenate(pieces), barrier)
