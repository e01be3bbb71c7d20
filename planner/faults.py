"""UAV loss and re-planning for a planned flight (docs/model.md §10).

The fault model: at time ``t_loss`` a set of UAVs is lost — named ones, ``k`` drawn at random
per trial, or each UAV independently with probability ``rate`` — and drops out of the
simulation (a lost UAV is no longer an obstacle: it is assumed to fall or to leave the
airspace below the swarm). The survivors then

1. **stop**: each brakes in line at ``a_max`` (what the safety filter's certificate keeps
   admissible for every UAV at every step; :func:`brake_to_rest`), so the re-plan starts
   from rest;
2. **re-plan**: a barrier of ``m = n - lost`` slots is chosen between two candidates — a fresh
   layout of the same method for ``m`` slots, and the ``m`` slots of the current layout
   nearest ``T1`` (the current barrier with its outer slots given up) — whichever has the
   smaller enclosing radius about ``T1`` (ties: the subset, which moves fewer UAVs);
3. **re-assign**: lexicographically, first the fewest UAVs that must move (a UAV already at
   rest on a slot of the new barrier may stay), then the least sum of squared distances —
   one ``linear_sum_assignment`` on ``|p_i - q_j|^2 + M [|p_i - q_j| > tol]`` with ``M``
   above any possible sum of squares;
4. **fly** the new CAPT reference from rest behind the safety filter, until every survivor
   hovers at rest on its slot (or a horizon).

The lexicographic assignment is not the minimum-sum-of-squares one, so CAPT's separation
argument does not cover the second flight; the safety filter's certificate does (no pair
closer than ``d_safe`` at any instant), and the results count collisions and violations.

:func:`fly_with_loss` is the Python API; ``python -m planner.simulate --lose K@T`` the CLI.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.model import checks
from planner.model.scenario import Scenario
from planner.replan import (DETOUR_OFFSET, LEG_HORIZON_S, STAY_TOLERANCE, BrakeResult,
                            brake_to_rest, detour_legs, reassign_survivors, replan_slots,
                            stay_assignment)

__all__ = ["LossModel", "parse_loss", "choose_lost", "loss_stream", "replan_slots",
           "stay_assignment", "reassign_survivors", "detour_legs", "BrakeResult",
           "brake_to_rest", "FaultResult", "fly_with_loss", "STAY_TOLERANCE", "LEG_HORIZON_S",
           "DETOUR_OFFSET"]


@dataclass(frozen=True)
class LossModel:
    """Which UAVs are lost, and when.

    Exactly one of ``count``, ``uavs`` and ``rate`` is set.

    Attributes
    ----------
    time_s : float, s — when the loss happens (>= 0)
    count : int, optional — ``k`` UAVs drawn at random per trial
    uavs : tuple of int, optional — these UAV indices, in every trial
    rate : float in [0, 1), optional — each UAV lost independently with this probability
    """

    time_s: float
    count: int | None = None
    uavs: tuple[int, ...] | None = None
    rate: float | None = None

    def __post_init__(self) -> None:
        checks.positive("loss time", self.time_s, allow_zero=True)
        given = [x is not None for x in (self.count, self.uavs, self.rate)]
        if sum(given) != 1:
            raise ValueError("a loss names exactly one of: a count of random UAVs, a list "
                             "of UAV indices, or a loss rate")
        if self.count is not None:
            object.__setattr__(self, "count", checks.count("loss count", self.count))
        if self.uavs is not None:
            uavs = tuple(checks.count("lost UAV index", u, minimum=0) for u in self.uavs)
            if not uavs:
                raise ValueError("lost UAVs: the list is empty")
            if len(set(uavs)) != len(uavs):
                raise ValueError(f"lost UAVs: {list(uavs)} names a UAV twice")
            object.__setattr__(self, "uavs", uavs)
        if self.rate is not None:
            checks.in_range("loss rate", self.rate, 0.0, 1.0, high_open=True)

    def check_against(self, n: int) -> None:
        """``ValueError`` unless at least one of ``n`` UAVs can survive this loss."""
        if self.count is not None and self.count >= n:
            raise ValueError(f"loss count {self.count} must be below n = {n} (at least one "
                             "UAV must survive)")
        if self.uavs is not None:
            bad = [u for u in self.uavs if u >= n]
            if bad:
                raise ValueError(f"lost UAVs: index {bad[0]} is not one of the n = {n} UAVs "
                                 f"(0..{n - 1})")
            if len(self.uavs) >= n:
                raise ValueError(f"lost UAVs: all {n} UAVs named (at least one must "
                                 "survive)")


def parse_loss(text: str) -> LossModel:
    """``K@T`` (``K`` random UAVs at ``T`` s), ``i,j,k@T`` given as ``#i,j,k@T`` (those UAV
    indices) or ``P%@T`` (each UAV with probability ``P`` %), e.g. ``4@22``, ``#0,3@10``,
    ``10%@5``."""
    if not isinstance(text, str) or text.count("@") != 1:
        raise ValueError(f"--lose: expected K@T, #i,j@T or P%@T (e.g. 4@22), got {text!r}")
    what, when = (part.strip() for part in text.split("@"))
    try:
        t = float(when)
    except ValueError:
        raise ValueError(f"--lose: the time after '@' must be a number of seconds, got "
                         f"{when!r}") from None
    if not np.isfinite(t) or t < 0:
        raise ValueError(f"--lose: the loss time must be finite and >= 0 s, got {when!r}")
    try:
        if what.startswith("#"):
            return LossModel(t, uavs=tuple(int(u) for u in what[1:].split(",")))
        if what.endswith("%"):
            return LossModel(t, rate=float(what[:-1]) / 100.0)
        k = float(what)
        if not abs(k) < 2**31:  # inf, 1e400 (inf too), 1e308: no count of UAVs
            raise ValueError(f"the loss count {what!r} is not a number of UAVs")
        if k != int(k):
            raise ValueError
        return LossModel(t, count=int(k))
    except ValueError as exc:
        detail = str(exc) or f"{what!r} is not a count, #indices or a percentage"
        raise ValueError(f"--lose: {detail}") from None


def choose_lost(loss: LossModel, n: int, trials: int, rng: np.random.Generator) -> np.ndarray:
    """``(trials, n)`` bool: the UAVs lost in each trial (``rng`` draws the random ones, trial
    by trial in order). A rate that would lose every UAV of a trial spares the UAV with the
    largest draw, so at least one survives."""
    rng = checks.generator("rng", rng)
    loss.check_against(n)
    lost = np.zeros((trials, n), bool)
    if loss.uavs is not None:
        lost[:, list(loss.uavs)] = True
    elif loss.count is not None:
        for b in range(trials):
            lost[b, rng.choice(n, size=loss.count, replace=False)] = True
    else:
        u = rng.random((trials, n))
        lost = u < loss.rate
        everyone = lost.all(axis=1)
        lost[everyone, np.argmax(u[everyone], axis=1)] = False
    return lost


@dataclass(frozen=True)
class FaultResult:
    """A planned flight with a loss and its re-plan.

    Attributes
    ----------
    before : RunResult — the flight of all ``n`` UAVs up to the loss
    stop : BrakeResult or None — the survivors braking to rest (None: they were at rest)
    legs : tuple of three RunResult — the survivors' re-planned flight from rest, around the
        barrier (:func:`planner.replan.detour_legs`): off the plane, across, onto the new
        slots; each leg starts where and when the previous one settled
    lost : (trials, n) bool
    survivors : (trials, m) int — the survivors' indices among the ``n``
    replan : list of str — ``"subset"`` or ``"fresh"`` per trial
    moved : (trials,) int — survivors that had to fly to a different slot
    replan_s : (trials,) float, s — wall time of each trial's re-plan (the barrier, computed
        once, plus the trial's assignment): a timing, never used by the simulation and kept
        out of :meth:`metrics`
    t_loss : float, s
    goals : (trials, m, 3) float, m — each survivor's slot in the new barrier
    """

    before: object
    stop: object
    legs: tuple
    lost: np.ndarray
    survivors: np.ndarray
    replan: list
    moved: np.ndarray
    replan_s: np.ndarray
    t_loss: float
    goals: np.ndarray

    @property
    def after(self):
        """The last leg: the survivors on their new slots."""
        return self.legs[-1]

    def leg_start_s(self) -> list[float]:
        """[s] when each leg starts (after the braking and the legs before it)."""
        dt = self.before.scenario.dt
        t = self.t_loss + (0 if self.stop is None else self.stop.steps) * dt
        out = []
        for leg in self.legs:
            out.append(t)
            t += leg.steps * dt
        return out

    def deployed_at(self, time_s: float) -> np.ndarray:
        """``(trials, m)`` bool: survivors at rest on their new slot at ``time_s`` [s]
        (``time_s >= t_loss``). A survivor that stayed is on it from the loss on; a mover
        from its hover step in the last leg."""
        from planner.executor.state import Status

        if time_s < self.t_loss:
            raise ValueError(f"time_s {time_s:g} s is before the loss at {self.t_loss:g} s")
        last = self.legs[-1]
        t0 = self.leg_start_s()[-1]
        before = np.take_along_axis(self.before.status, self.survivors, axis=1)
        stayed = np.linalg.norm(self.legs[0].start - self.goals, axis=-1) <= STAY_TOLERANCE
        stayed &= before == Status.HOVERING
        hovered = (last.status == Status.HOVERING) & (last.hover_step >= 0)
        arrived = hovered & (t0 + last.hover_step * last.scenario.dt <= time_s + 1e-9)
        return stayed | arrived

    def at_arrival(self, sigma: float) -> dict:
        """Per trial at the threat's arrival ``t_arrive``, against the bounds for the ``m``
        survivors: ``deployed``, ``coverage_pct`` (of the Voronoi reference of ``m``; the
        deployed disks are disjoint, so their union is ``deployed pi R_s^2``),
        ``capture`` (probability the crossing point ``~ N(0, sigma^2 I)`` falls in a
        deployed disk), and the bounds ``coverage_bound_pct``, ``capture_bound``. A loss
        after ``t_arrive`` leaves the barrier at arrival as the full swarm's, which is
        reported for the survivors' slots only if they are the same; here it is NaN."""
        from planner.bounds.geometry import capture_max, union_area_max
        from planner.model.geometry import capture_prob, voronoi_reference

        sc = self.before.scenario
        m = self.survivors.shape[1]
        r = sc.safety_radius
        trials = len(self.survivors)
        nan = np.full(trials, np.nan)
        out = {"deployed": nan.copy(), "coverage_pct": nan.copy(), "capture": nan.copy(),
               "coverage_bound_pct": 100 * union_area_max(m, r) / voronoi_reference(m, r),
               "capture_bound": capture_max(m, r, sigma)}
        if sc.t_arrive < self.t_loss:
            return out
        dep = self.deployed_at(sc.t_arrive)
        plane = sc.to_plane(self.goals)
        for b in range(trials):
            out["capture"][b] = capture_prob(plane[b][dep[b]], r, sigma) if dep[b].any() \
                else 0.0
        out["deployed"] = dep.sum(axis=1).astype(float)
        out["coverage_pct"] = 100 * out["deployed"] * np.pi * r ** 2 / voronoi_reference(m, r)
        return out

    def metrics(self, sigma: float) -> dict:
        """Per-trial arrays of what a loss is judged by (:meth:`at_arrival` at ``sigma``,
        when the re-formed barrier was complete, who moved, the re-plan's wall time, and the
        safety and kinematic accounts over the whole flight: before the loss, braking and
        the three legs)."""
        arr = self.at_arrival(sigma)
        runs = [self.before] + ([self.stop] if self.stop is not None else []) + list(self.legs)
        m = self.survivors.shape[1]
        trials = len(self.survivors)
        return {  # replan_s, a wall time, is kept apart (FaultResult.replan_s)
            "survivors": np.full(trials, float(m)),
            "deployed_at_arrival": arr["deployed"],
            "coverage_at_arrival_pct": arr["coverage_pct"],
            "coverage_bound_pct": np.full(trials, arr["coverage_bound_pct"]),
            "capture_at_arrival": arr["capture"],
            "capture_bound": np.full(trials, arr["capture_bound"]),
            "reformed_s": self.settled_s(),
            "moved": self.moved.astype(float),
            "collisions": sum(r.collisions for r in runs).astype(float),
            "violations": sum(r.violations for r in runs).astype(float),
            "min_pair_distance_m": np.min([r.min_pair_distance for r in runs], axis=0),
            "max_speed_mps": np.max([r.max_speed_mps for r in runs], axis=0),
            "max_accel_mps2": np.max([r.max_accel_mps2 for r in runs], axis=0),
            "min_altitude_m": np.min([r.min_altitude_m for r in runs], axis=0),
        }

    def settled_s(self) -> np.ndarray:
        """[s] per trial, when the last survivor hovered on its new slot (NaN if one never
        did within the last leg's horizon)."""
        from planner.executor.state import Status

        last = self.legs[-1]
        start = self.leg_start_s()[-1]
        ok = (last.status == Status.HOVERING).all(axis=1)
        t = start + np.where(last.hover_step >= 0, last.hover_step, 0).max(axis=1) * \
            last.scenario.dt
        return np.where(ok, t, np.nan)


def loss_stream(seed: int, n: int) -> np.random.Generator:
    """The generator that draws which UAVs are lost, for root ``seed`` and ``n`` UAVs: the
    one stream of every entry point (``simulate --lose``, :mod:`analysis.faults_study`), so
    the same loss loses the same UAVs in both."""
    seed = checks.seed("seed", seed)
    return np.random.default_rng([seed, checks.count("n", n), 1729])


def fly_with_loss(scenario: Scenario, layout, rngs: list[np.random.Generator], loss: LossModel,
                  *, loss_rng: np.random.Generator, budget=None, seed: int = 0,
                  record: bool = False) -> FaultResult:
    """Planned flight of ``layout`` with the loss ``loss`` and the survivors' re-plan
    (module docstring). Every trial must lose the same number of UAVs (a count or named
    UAVs; a rate runs one trial at a time).

    Parameters
    ----------
    layout : Layout — the barrier the full swarm flies to
    rngs : list of numpy.random.Generator — one per trial (starts, tie-breaks)
    loss : LossModel
    loss_rng : numpy.random.Generator — draws which UAVs are lost (:func:`loss_stream`)
    budget, seed : the layout search's budget and seed for a fresh barrier

    Each leg of the survivors' flight stops once every survivor hovers, and after at most
    :data:`LEG_HORIZON_S`.
    """
    lost, m = _lost_uavs(scenario, layout, rngs, loss, loss_rng)
    t_loss = float(loss.time_s)
    before, survivors, pos, vel = _at_loss(scenario, layout, rngs, lost, t_loss, record)
    stop = None
    if np.any(vel != 0):  # brake in line to rest (module docstring, step 1)
        stop = brake_to_rest(scenario, pos, vel)
        pos = stop.final_pos
    goals, moved, replan_s, how = reassign_survivors(scenario, layout, pos, m,
                                                     budget=budget, seed=seed)
    legs = _fly_legs(scenario, m, rngs, pos, goals, record)
    return FaultResult(before, stop, legs, lost, survivors, how, moved, replan_s, t_loss,
                       goals)


def _lost_uavs(scenario, layout, rngs, loss, loss_rng) -> tuple[np.ndarray, int]:
    """The inputs of :func:`fly_with_loss` checked, and ``(lost (trials, n) bool, m)``: the
    UAVs lost per trial and the survivors' number, the same in every trial."""
    from planner.layouts.base import Layout

    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    if not isinstance(layout, Layout):
        raise ValueError(f"layout must be a Layout, got {type(layout).__name__}")
    if not isinstance(loss, LossModel):
        raise ValueError(f"loss must be a LossModel (parse_loss('4@22')), got {loss!r}")
    n = layout.n
    loss.check_against(n)
    lost = choose_lost(loss, n, len(rngs), loss_rng)
    counts = lost.sum(axis=1)
    if len(set(counts.tolist())) != 1:
        raise ValueError("fly_with_loss: the trials lose different numbers of UAVs (a loss "
                         "rate): run them one trial at a time")
    return lost, n - int(counts[0])


def _at_loss(scenario, layout, rngs, lost, t_loss: float, record: bool):
    """The full swarm's flight up to ``t_loss``, and ``(before, survivors, pos, vel)``: the
    survivors' indices and their positions and velocities at the loss."""
    from planner.plans import fly_plan

    if t_loss > 0:
        before, _ = fly_plan(scenario, layout.slots_world, rngs, horizon_s=t_loss,
                             record=record)
    else:  # lost before take-off: the survivors start from their start positions at rest
        before, _ = fly_plan(scenario, layout.slots_world, rngs, horizon_s=scenario.dt,
                             record=record)
    survivors = np.stack([np.flatnonzero(~row) for row in lost])
    take = survivors[..., None]
    pos = np.take_along_axis(before.final_pos, take, axis=1)
    vel = np.take_along_axis(before.final_vel, take, axis=1)
    if t_loss == 0:
        pos = np.take_along_axis(before.start, take, axis=1)
        vel = np.zeros_like(pos)
    return before, survivors, pos, vel


def _fly_legs(scenario, m: int, rngs, pos: np.ndarray, goals: np.ndarray,
              record: bool) -> tuple:
    """The survivors' three legs around the barrier (module docstring, step 4), each from
    rest to rest, starting where the previous one settled."""
    from planner.executor.engine import run
    from planner.executor.reference import straight_line_reference
    from planner.executor.tracking import TrackingLaw

    legs = []
    for waypoints in detour_legs(scenario, pos, goals):  # three legs, each from rest to rest
        starts = pos
        reference = straight_line_reference(scenario, starts, waypoints)
        leg = run(scenario, m, rngs, law=TrackingLaw(), starts=starts, slots=waypoints,
                  reference=reference, horizon_s=LEG_HORIZON_S, record=record,
                  slot_separation=scenario.separation)
        legs.append(leg)
        pos = leg.final_pos
    return tuple(legs)
