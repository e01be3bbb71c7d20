"""Flying a mission through the executor, phase by phase (docs/model.md §12).

Each phase of :data:`planner.mission.mission.PHASES` is one planned run of
:func:`planner.executor.engine.run` behind the certified safety filter, with its
continuous-time pair tally and kinematic audit: the tracking law
(:class:`planner.executor.tracking.TrackingLaw`) on the straight-line reference from where
the UAVs are to the phase's goals, ``slot_separation = d_safe`` (takeoff points and pads are
waypoints, not barrier slots). A phase starts where and when the previous one ended (its
final positions and velocities), so the phases are contiguous in time and the flown
trajectory is one piece. A moving phase ends when every UAV is at rest on its goal. The
safety filter guarantees separation, not progress: where it holds a pair that fell out of
step with the reference (both waiting on each other), the run stops :data:`SETTLE_MARGIN_S`
after its reference and the phase is flown again from there on a fresh synchronised
reference, up to :data:`MAX_RETRIES` times (counted in ``PhaseReport.retries``; a phase
still short of its goals is reported unsettled). The hold runs until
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

__all__ = ["fly_mission", "mission_law", "phase_scenario", "SETTLE_MARGIN_S", "MAX_RETRIES"]

#: [s] a moving run may last this long past its reference before it is flown again
SETTLE_MARGIN_S = 15.0
#: times a moving phase is flown again from where UAVs were left short of their goals,
#: before it is reported unsettled
MAX_RETRIES = 3


def mission_law(mission: Mission):
    """The tracking law a mission is flown with (module docstring)."""
    from planner.executor.tracking import TrackingLaw

    return TrackingLaw(repulsion_range=min(TrackingLaw().repulsion_range,
                                           mission.pad_spacing_m))


def _fly_phase(mission: Mission, pos, vel, goals, *, hold_steps: int | None, law, rng,
               sc=None):
    """One phase from ``pos`` (velocities ``vel``, ``None``: at rest) to ``goals``: a hold
    of ``hold_steps`` steps, or (``None``) a move that stops once every UAV is at rest on its
    goal, at most :data:`SETTLE_MARGIN_S` after its reference ends; flown under ``sc``
    (default the mission's scenario; :func:`phase_scenario`)."""
    from planner.executor.engine import run
    from planner.executor.reference import straight_line_reference

    sc = mission.scenario if sc is None else sc
    ref = straight_line_reference(sc, pos, goals)
    steps = hold_steps
    if steps is None:
        steps = max(1, int(ref.steps[0]) + 1 + int(np.ceil(SETTLE_MARGIN_S / sc.dt)))
    moving = vel is not None and np.any(vel)
    return run(sc, mission.n, [rng], law=law, starts=pos[None], slots=goals[None],
               reference=ref, record=True, horizon_s=steps * sc.dt,
               stop_when_settled=hold_steps is None, slot_separation=sc.separation,
               velocities=vel[None] if moving else None)


def _flown(runs) -> np.ndarray:
    """The trajectory ``(K + 1, n, 3)`` of consecutive runs (batch 1)."""
    return np.concatenate([runs[0].trajectory[:1, 0]] + [r.trajectory[1:, 0] for r in runs])


def _executor_audit(runs) -> dict:
    """The executor's own kinematic audit of a phase (:mod:`planner.executor.audit`): the
    largest speed and step acceleration and, where it kept them, the per-axis extremes, each
    the largest over the phase's runs."""
    out = {"max_speed_mps": max(float(r.max_speed_mps[0]) for r in runs),
           "max_accel_mps2": max(float(r.max_accel_mps2[0]) for r in runs)}
    tallies = [getattr(r, "axis_audit", None) for r in runs]
    if all(t is not None for t in tallies):
        for key in tallies[0].to_dict():
            out[key] = max(float(np.asarray(getattr(t, key))[0]) for t in tallies)
    return out


def _report(name: str, start: int, runs, mission: Mission) -> PhaseReport:
    """The report of a phase flown as ``runs`` (the first and its retries)."""
    audit = axis_audit(_flown(runs), mission.scenario.dt)

    def total(key):
        return int(sum(int(getattr(r, key)[0]) for r in runs))

    return PhaseReport(
        name=name, start_step=start, end_step=start + sum(int(r.steps) for r in runs),
        dt=mission.scenario.dt, settled=bool(np.all(runs[-1].hover_step[0] >= 0)),
        min_separation_m=min(float(r.min_pair_distance[0]) for r in runs),
        violations=total("violations"), collisions=total("collisions"),
        filter_brakes=total("filter_brakes"), ground_contacts=total("ground_contacts"),
        min_altitude_m=min(float(r.min_altitude_m[0]) for r in runs), audit=audit,
        exceeded=limit_excess(audit, mission.scenario.profile), retries=len(runs) - 1,
        filtered=all(bool(r.safety) for r in runs), executor_audit=_executor_audit(runs))


def phase_scenario(mission: Mission, name: str):
    """The scenario phase ``name`` is flown under: the mission's, except that takeoff and
    landing, which leave and meet the ground on purpose, keep the tracking margin's pair
    separation but not its ground clearance
    (:func:`planner.model.margin.pad_contact_scenario`, docs/model.md §3.7)."""
    from planner.model.margin import pad_contact_scenario

    sc = mission.scenario
    return pad_contact_scenario(sc) if name in ("takeoff", "landing") else sc


def _fly_moving(mission: Mission, pos, vel, goals, *, law, rng, sc=None) -> list:
    """A moving phase: one run, and while UAVs are left short of their goals (the safety
    filter holds a pair that fell out of step with the reference), up to
    :data:`MAX_RETRIES` more from where the last stopped, each on a fresh synchronised
    reference from there (the pair then moves in step again)."""
    runs = []
    for _ in range(1 + MAX_RETRIES):
        res = _fly_phase(mission, pos, vel, goals, hold_steps=None, law=law, rng=rng, sc=sc)
        runs.append(res)
        if np.all(res.hover_step[0] >= 0):
            break
        pos, vel = res.final_pos[0].copy(), res.final_vel[0].copy()
    return runs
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
        if hold is None:
            runs = _fly_moving(mission, pos, vel, goals, law=law, rng=rngs[k],
                               sc=phase_scenario(mission, name))
        else:
            runs = [_fly_phase(mission, pos, vel, goals, hold_steps=hold, law=law,
                               rng=rngs[k], sc=phase_scenario(mission, name))]
        report = _report(name, step, runs, mission)
        if name == "transit" and report.settled:
            last = runs[-1]
            barrier = (report.end_step - int(last.steps) + int(last.hover_step[0].max())) \
                * sc.dt
        reports.append(report)
        pieces.append(_flown(runs)[1:])
        pos, vel = runs[-1].final_pos[0].copy(), runs[-1].final_vel[0].copy()
        step = report.end_step
    return MissionResult(mission, tuple(reports), np.concatenate(pieces), barrier)
