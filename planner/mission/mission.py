"""Missions: a plan flown from launch pads to the barrier and back (docs/model.md §12).

A :class:`Mission` is a :class:`~planner.plans.Plan` with its launch site: UAV ``i`` takes off
from ``pads[i]``, flies to slot ``assignment[i]`` of the plan's layout, holds it, returns
and lands on ``pads[i]``. Its five phases (:data:`PHASES`), each a straight-line reference
(:func:`planner.executor.reference.straight_line_reference`, one synchronised time scaling
for the whole swarm) from rest to rest:

1. ``takeoff`` — vertical climbs, all at once, from the pads to the takeoff points
   ``pads + (0, 0, h + layer_i dh)``, ``h = takeoff_altitude_m >=
   profile.min_takeoff_altitude``: layered, pads closer than ``2 R_s`` in different layers
   (:func:`planner.mission.pads.pad_layers`), ``dh = 2 R_s``, so the takeoff points are at
   least ``2 R_s`` apart, as the slots are;
2. ``transit`` — takeoff points to the slots, the minimum-sum-of-squares (CAPT) assignment;
3. ``hold`` — on the slots until ``t_arrive + hold_s`` (at least until the barrier is up);
4. ``return`` — slots back over the pads, the inverse of the transit assignment, to the
   return points: the takeoff points, raised with a tracking margin ``E > 0`` where another
   UAV's return line would pass too close (:mod:`planner.mission.approach`);
5. ``landing`` — vertical descents, all at once, from the return points onto the pads.

Separation (docs/model.md §12). Climbs and descents are vertical over pads at least ``s >=
d_safe`` apart, so every pair stays ``>= s`` apart whatever the timing. Transit and return
are CAPT legs between point sets at least ``A = 2 R_s`` (takeoff points) and ``B = 2 R_s``
(slots) apart: along the reference no pair comes closer than ``A B / sqrt(A^2 + B^2) =
sqrt 2 R_s`` (2.83 m by default, over ``d_safe``); with raised return points the return's
reference loses that bound (:mod:`planner.mission.approach`). The executor's safety filter certifies
``d_safe`` in every phase in any case; the layering is what keeps it from having to brake
UAVs converging on a dense pad grid.

The return is optimal: the sum of squares is symmetric, so the inverse of an optimal
assignment of takeoff points to slots is an optimal assignment of slots to takeoff points,
and every UAV lands on the pad it took off from (its home).

:meth:`Mission.schedule` is the planned timeline: a moving phase lasts its reference's
``K`` steps plus :data:`STOP_STEPS`: the executor's landing step, which puts a UAV on its
goal and marks it hovering, and the step that sheds what is left of its velocity (below
``LANDED_M / dt``), after which the run is settled; so phase ``k + 1`` starts where and when
phase ``k``'s UAVs are at rest. (A flown phase that tracks its reference ends after ``K + 1``
steps where rounding leaves no velocity to shed, and later where the safety filter made a UAV
brake; the flight, :class:`planner.mission.result.MissionResult`, has its own times.)
:meth:`Mission.timed_reference` is every UAV's reference position on that timeline, every
``dt`` from the pads to the pads. :func:`planner.mission.fly.fly_mission`
flies it through the executor.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from planner.model import checks
from planner.plans import Plan

__all__ = ["Mission", "Phase", "TimedReference", "make_mission", "MISSION_FORMAT", "PHASES",
           "LOWEST_TAKEOFF_M", "STOP_STEPS", "check_hold"]

#: Identifies a mission file (and its version) in its ``format`` key.
MISSION_FORMAT = "swarmbarrier-mission/1"
#: The phases, in flight order.
PHASES = ("takeoff", "transit", "hold", "return", "landing")
#: [m] the lowest takeoff altitude a mission uses (PX4's default ``MIS_TAKEOFF_ALT``,
#: docs/model.md §12), raised to the profile's ``min_takeoff_altitude`` where that is higher
LOWEST_TAKEOFF_M = 2.5
#: Steps a moving phase lasts beyond its reference (module docstring)
STOP_STEPS = 2


@dataclass(frozen=True)
class Phase:
    """One phase of the planned timeline: ``name``, steps ``[start_step, end_step]`` of
    ``dt`` (times ``start_s``, ``end_s``), UAV ``i`` from ``starts[i]`` to ``goals[i]``
    ``(n, 3)`` [m], at rest at both ends; ``reference_steps``: the straight-line reference's
    ``K`` (0 for the hold)."""

    name: str
    start_step: int
    end_step: int
    starts: np.ndarray
    goals: np.ndarray
    reference_steps: int
    dt: float

    @property
    def start_s(self) -> float:
        return self.start_step * self.dt

    @property
    def end_s(self) -> float:
        return self.end_step * self.dt


@dataclass(frozen=True)
class TimedReference:
    """Every UAV's planned position over the whole mission: ``t`` ``(K + 1,)`` [s] (``k dt``),
    ``positions`` ``(K + 1, n, 3)`` [m], ``phase`` ``(K + 1,)`` int — index into
    :data:`PHASES` of the phase a sample belongs to (a boundary sample to the phase that
    starts there; the last to ``landing``)."""

    t: np.ndarray
    positions: np.ndarray
    phase: np.ndarray


@dataclass(frozen=True)
class Mission:
    """A plan with its launch site (module docstring).

    Attributes
    ----------
    plan : Plan — scenario, layout, seed (its mid-air ``starts`` are not flown)
    pads : (n, 3) float, m — UAV ``i``'s pad, on the ground (``z = 0``)
    pad_spacing_m : float, m — the least distance the pads were checked for
    launch : str — where the pads came from (``grid:3`` or the CSV file's path)
    takeoff_altitude_m : float, m — ``h`` above the pads (the lowest layer)
    layers : (n,) int — UAV ``i`` takes off to ``h + layers[i] layer_step_m``
    layer_step_m : float, m — ``dh``
    assignment : (n,) int — UAV ``i`` flies to slot ``assignment[i]`` of ``plan.layout``
    hold_s : float, s — hold on the slots this long after the threat's arrival
    makespan_bound_s : float, s — no executor has every UAV at rest on a slot sooner from
        rest on the pads (:func:`planner.bounds.makespan.rest_makespan_for`, pads to slots)
    makespan_exact, makespan_method — that bound's labels (as :class:`Plan`'s)
    return_lift_m : (n,) float, m — UAV ``i``'s return point is its takeoff point raised by
        this (:func:`planner.mission.approach.return_lift`; ``None``: all 0)
    """

    plan: Plan
    pads: np.ndarray
    pad_spacing_m: float
    launch: str
    takeoff_altitude_m: float
    layers: np.ndarray
    layer_step_m: float
    assignment: np.ndarray
    hold_s: float
    makespan_bound_s: float
    makespan_exact: bool | None = None
    makespan_method: str | None = None
    return_lift_m: np.ndarray | None = None

    @property
    def n(self) -> int:
        return self.plan.n

    @property
    def scenario(self):
        return self.plan.scenario

    @property
    def takeoff_points(self) -> np.ndarray:
        """``(n, 3)`` [m]: ``pads + (0, 0, h + layers dh)``."""
        top = self.pads.copy()
        top[:, 2] += self.takeoff_altitude_m + self.layers * self.layer_step_m
        return top

    @property
    def return_points(self) -> np.ndarray:
        """``(n, 3)`` [m]: where the return ends, over the pads: the takeoff points raised
        by ``return_lift_m``."""
        top = self.takeoff_points
        if self.return_lift_m is not None:
            top[:, 2] += self.return_lift_m
        return top

    @property
    def slots(self) -> np.ndarray:
        """``(n, 3)`` [m]: UAV ``i``'s slot (world frame)."""
        return self.plan.layout.slots_world[self.assignment]

    def legs(self) -> list[tuple[str, np.ndarray, np.ndarray]]:
        """``(name, starts, goals)`` of each phase of :data:`PHASES`."""
        pads, top, slots, back = self.pads, self.takeoff_points, self.slots, self.return_points
        return [("takeoff", pads, top), ("transit", top, slots), ("hold", slots, slots),
                ("return", slots, back), ("landing", back, pads)]

    def reference(self, starts, goals):
        """The straight-line reference of one leg (batch 1)."""
        from planner.executor.reference import straight_line_reference

        return straight_line_reference(self.scenario, starts, goals)

    def hold_until_step(self, barrier_step: int) -> int:
        """The step the hold ends: ``t_arrive + hold_s`` rounded up to the step grid, not
        before the barrier is up (``barrier_step``)."""
        dt = self.scenario.dt
        return max(int(barrier_step),
                   int(math.ceil((self.scenario.t_arrive + self.hold_s) / dt - 1e-9)))

    def schedule(self) -> tuple[Phase, ...]:
        """The planned timeline (module docstring)."""
        dt = self.scenario.dt
        out, step = [], 0
        for name, s, g in self.legs():
            if name == "hold":
                k, end = 0, self.hold_until_step(step)
            else:
                k = int(self.reference(s, g).steps[0])
                end = step + k + STOP_STEPS
            out.append(Phase(name, step, end, s, g, k, dt))
            step = end
        return tuple(out)

    @property
    def barrier_s(self) -> float:
        """[s] when the planned barrier is up (every UAV at rest on its slot)."""
        return self.schedule()[1].end_s

    def timed_reference(self) -> TimedReference:
        """Every UAV's reference position every ``dt`` from the pads to the pads."""
        phases = self.schedule()
        total = phases[-1].end_step
        pos = np.empty((total + 1, self.n, 3))
        tag = np.empty(total + 1, dtype=np.int64)
        for idx, ph in enumerate(phases):
            span = ph.end_step - ph.start_step
            beta = np.ones(span + 1)
            if ph.reference_steps:
                prog = self.reference(ph.starts, ph.goals).progress[0]
                beta[:len(prog)] = prog
            pos[ph.start_step:ph.end_step + 1] = (ph.starts[None] + beta[:, None, None]
                                                  * (ph.goals - ph.starts)[None])
            tag[ph.start_step:ph.end_step + 1] = idx
        return TimedReference(np.arange(total + 1) * self.scenario.dt, pos, tag)

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict:
        """JSON-ready document (:data:`MISSION_FORMAT`); the plan in full under ``plan``."""
        doc = {"format": MISSION_FORMAT, "plan": self.plan.to_dict(),
               "pads": self.pads.tolist(), "pad_spacing_m": self.pad_spacing_m,
               "launch": self.launch, "takeoff_altitude_m": self.takeoff_altitude_m,
               "layers": self.layers.tolist(), "layer_step_m": self.layer_step_m,
               "assignment": self.assignment.tolist(), "hold_s": self.hold_s,
               "bounds": {"makespan_from_ground_s": self.makespan_bound_s}}
        for key, v in (("makespan_exact", self.makespan_exact),
                       ("makespan_method", self.makespan_method)):
            if v is not None:
                doc["bounds"][key] = v
        if self.return_lift_m is not None and np.any(self.return_lift_m):
            doc["return_lift_m"] = self.return_lift_m.tolist()
        doc["schedule"] = [{"phase": p.name, "start_s": p.start_s, "end_s": p.end_s}
                           for p in self.schedule()]
        return doc

    @classmethod
    def from_dict(cls, doc: dict, *, source: str = "mission") -> "Mission":
        """Inverse of :meth:`to_dict`; every part is validated (``ValueError`` naming it);
        the saved ``schedule`` is recomputed, not read."""
        from planner.mission.pads import check_pads

        if not isinstance(doc, dict) or doc.get("format") != MISSION_FORMAT:
            raise ValueError(f"{source} is not a swarmbarrier mission (format "
                             f"{MISSION_FORMAT!r})")
        plan = Plan.from_dict(doc.get("plan") or {}, source=f"{source} plan")
        n = plan.n
        spacing = checks.positive(f"{source}: pad_spacing_m", doc.get("pad_spacing_m"))
        pads = check_pads(doc.get("pads"), n, spacing, source=f"{source} pads",
                          t1=plan.scenario.t1)
        if len(doc.get("pads") or []) != n:
            raise ValueError(f"{source}: pads must hold {n} pads, one per UAV")
        assignment = np.asarray(doc.get("assignment"))
        if assignment.shape != (n,) or sorted(assignment.tolist()) != list(range(n)):
            raise ValueError(f"{source}: assignment must be a permutation of 0..{n - 1}")
        launch = doc.get("launch")
        if not isinstance(launch, str):
            raise ValueError(f"{source}: launch must be a string, got {launch!r}")
        layers = np.asarray(doc.get("layers"))
        if layers.shape != (n,) or layers.dtype.kind not in "iu" or np.any(layers < 0):
            raise ValueError(f"{source}: layers must be {n} integers >= 0")
        saved = doc.get("bounds") or {}
        mission = cls(plan, pads, spacing, launch,
                      _takeoff_altitude(plan.scenario, doc.get("takeoff_altitude_m"), source),
                      layers.astype(np.int64),
                      checks.positive(f"{source}: layer_step_m", doc.get("layer_step_m")),
                      assignment.astype(np.int64),
                      check_hold(plan.scenario, doc.get("hold_s"), f"{source}: hold_s"),
                      checks.positive(f"{source}: makespan_from_ground_s",
                                      saved.get("makespan_from_ground_s"), allow_zero=True),
                      saved.get("makespan_exact"), saved.get("makespan_method"))
        _check_derived(mission, source)
        lift = doc.get("return_lift_m")
        if lift is None:  # not saved: all 0, or a file from before return points
            lift = _return_lift(mission)
        else:
            lift = checks.finite_array(f"{source}: return_lift_m", lift)
            if lift.shape != (n,) or np.any(lift < 0):
                raise ValueError(f"{source}: return_lift_m must be {n} lifts >= 0 m")
        return dataclasses.replace(mission, return_lift_m=lift)

    def save(self, path) -> None:
        """Write the mission as JSON (atomically)."""
        from planner.io import write_json

        write_json(path, self.to_dict())

    @classmethod
    def load(cls, path) -> "Mission":
        """Read a mission written by :meth:`save`."""
        from planner.io import read_json

        return cls.from_dict(read_json(path, what="mission file"), source=str(path))


def _check_derived(mission: Mission, source: str) -> None:
    """What :func:`make_mission` derives from the plan and the pads is what a saved mission
    holds: the least pad spacing, the layer step ``2 R_s``, the pads' layers and the
    rest-to-rest bound from the ground (recomputed; ``ValueError`` naming the key)."""
    from planner.bounds.makespan import rest_makespan_for
    from planner.mission.pads import least_spacing, pad_layers

    sc = mission.scenario
    if mission.pad_spacing_m < least_spacing(sc):
        raise ValueError(f"{source}: pad_spacing_m {mission.pad_spacing_m:g} m is below the "
                         f"least spacing {least_spacing(sc):g} m of the plan's scenario")
    step = 2 * sc.safety_radius
    if mission.layer_step_m != step:
        raise ValueError(f"{source}: layer_step_m {mission.layer_step_m:g} m is not 2 R_s = "
                         f"{step:g} m of the plan's scenario (derived, not settable)")
    if not np.array_equal(mission.layers, pad_layers(mission.pads, step)):
        raise ValueError(f"{source}: layers are not the pads' layers (derived, not settable)")
    b = rest_makespan_for(sc, mission.pads, mission.plan.layout.slots_world)
    time_s = mission.makespan_bound_s
    if abs(time_s - b.time_s) > 1e-9 * (1.0 + b.time_s) \
            or mission.makespan_exact not in (None, bool(b.exact)) \
            or mission.makespan_method not in (None, b.method):
        raise ValueError(f"{source}: bounds.makespan_from_ground_s = {time_s:g} s (exact "
                         f"{mission.makespan_exact!r}, {mission.makespan_method!r}) is not the "
                         f"rest-to-rest bound from the mission's pads ({b.time_s:g} s, exact "
                         f"{bool(b.exact)}, {b.method!r}); was the mission edited?")


def check_hold(scenario, value, name: str) -> float:
    """A hold [s] >= 0 whose end, ``t_arrive + hold``, is at most ``STEPS_MAX`` steps."""
    from planner.model.admissible import STEPS_MAX

    hold = checks.positive(name, value, allow_zero=True)
    if (scenario.t_arrive + hold) / scenario.dt > STEPS_MAX:
        raise ValueError(f"{name} {hold:g} s: the mission until t_arrive + hold would be "
                         f"over {STEPS_MAX:g} control steps of dt = {scenario.dt:g} s")
    return hold


def _takeoff_altitude(scenario, value, source: str) -> float:
    from planner.model.admissible import COORD_MAX_M

    h = checks.bounded(f"{source}: takeoff_altitude_m", value, COORD_MAX_M)
    lowest = scenario.profile.min_takeoff_altitude
    if h < lowest:
        raise ValueError(f"{source}: takeoff_altitude_m {h:g} m is below the vehicle's "
                         f"min_takeoff_altitude {lowest:g} m")
    return h


def _return_lift(mission: Mission) -> np.ndarray:
    """The return points' lifts of a mission (module docstring): computed with a tracking
    margin ``E > 0``; with ``E = 0`` none (the return ends on the takeoff points)."""
    from planner.mission.approach import approach_clearance, return_lift

    sc = mission.scenario
    if sc.effective_margin <= 0:
        return np.zeros(mission.n)
    return return_lift(mission.slots, mission.takeoff_points, approach_clearance(sc))


def make_mission(plan: Plan, pads, *, hold_s: float = 0.0, pad_spacing_m: float,
                 launch: str = "pads", takeoff_altitude_m: float | None = None) -> Mission:
    """The mission of ``plan`` from ``pads`` ``(n, 3)`` (checked: :func:`check_pads`):
    takeoff altitude ``max(LOWEST_TAKEOFF_M, profile.min_takeoff_altitude)`` unless given,
    the CAPT assignment of the takeoff points to the slots, and the bound from the ground."""
    from planner.assign import min_sum_squares_assignment
    from planner.bounds.makespan import rest_makespan_for
    from planner.mission.pads import check_pads, least_spacing, pad_layers

    if not isinstance(plan, Plan):
        raise ValueError(f"plan must be a Plan, got {type(plan).__name__}")
    sc = plan.scenario
    spacing = checks.positive("pad_spacing_m", pad_spacing_m)
    if spacing < least_spacing(sc):
        raise ValueError(f"pad_spacing_m {spacing:g} m: pads must be more than d_safe + 2E = "
                         f"{sc.separation:g} m apart (planner.mission.pads.least_spacing)")
    pads = check_pads(pads, plan.n, spacing, t1=sc.t1)
    if takeoff_altitude_m is None:
        takeoff_altitude_m = max(LOWEST_TAKEOFF_M, sc.profile.min_takeoff_altitude)
    h = _takeoff_altitude(sc, takeoff_altitude_m, "takeoff_altitude_m")
    hold_s = check_hold(sc, hold_s, "hold_s")
    slots = plan.layout.slots_world
    step = 2 * sc.safety_radius
    layers = pad_layers(pads, step)
    top = pads.copy()
    top[:, 2] += h + layers * step
    assignment = min_sum_squares_assignment(top, slots, method="auto").astype(np.int64)
    b = rest_makespan_for(sc, pads, slots)
    mission = Mission(plan, pads, spacing, str(launch), h, layers, step, assignment, hold_s,
                      b.time_s, bool(b.exact), b.method)
    return dataclasses.replace(mission, return_lift_m=_return_lift(mission))
