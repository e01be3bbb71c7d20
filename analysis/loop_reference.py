"""The executor's step for ONE trial as plain Python loops over UAVs and pairs.

This is the "same work in plain Python" reference of ``python -m analysis.bench``:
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

The step is split into stage functions that mirror the numpy executor's stages one to one,
each naming its counterpart: the law's in :mod:`analysis.loop_law`, the limiter's in
:mod:`analysis.loop_limiter`, and here :func:`step` (``engine._step``), the deployment stages
:func:`initial_state`, :func:`trigger`, :func:`arrivals`, :func:`ready_queue`,
:func:`advance`, the tally :func:`start_tally`, :func:`tally_step` and the audit
:func:`start_audit`, :func:`audit_step`.

Random numbers are drawn from the trial's generator exactly as
:func:`planner.executor.engine.run` draws them (starts, tie-break vectors, then the law's
draws :data:`planner.executor.draws.CHUNK` steps at a time), so for the same generator the
result equals the engine's to rounding (``tests/test_bench.py``: positions to 1e-9 m).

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

from analysis.loop_law import desired_velocity, dot, norm, pair_geometry
from analysis.loop_limiter import limit_velocity
from planner.executor.deployment import LANDED_M, DeployRules
from planner.executor.draws import CHUNK
from planner.executor.laws import HybridLaw
from planner.executor.state import Status
from planner.layouts.lattice import PolarGrid
from planner.model.scenario import Scenario

__all__ = ["LoopResult", "run_loop", "LoopRules", "LoopSwarm", "LoopTally", "LoopAudit",
           "initial_state", "trigger", "arrivals", "ready_queue", "advance", "start_tally",
           "tally_step", "start_audit", "audit_step", "step"]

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


@dataclass(frozen=True)
class LoopRules:
    """The deployment constants as Python floats and lists. Counterpart:
    :class:`planner.executor.deployment.DeployRules`."""

    t1: list
    normal: list
    plane_tolerance: float
    dt: float
    candidates: list
    safe2: float

    @classmethod
    def of(cls, scenario: Scenario, grid: PolarGrid | None = None) -> "LoopRules":
        rules = DeployRules.of(scenario, grid)
        return cls(t1=[float(x) for x in rules.t1], normal=[float(x) for x in rules.normal],
                   plane_tolerance=rules.plane_tolerance, dt=rules.dt,
                   candidates=[list(map(float, c)) for c in rules.candidates],
                   safe2=rules.safe2)


@dataclass
class LoopSwarm:
    """One trial's state, lists of ``n`` (updated in place by the stages). Counterpart:
    :class:`planner.executor.state.SwarmState`."""

    pos: list
    vel: list
    status: list
    target: list
    assign_step: list
    hover_step: list
    trigger_step: int
    clearance2: list

    def settled(self) -> bool:
        """Every UAV hovers at rest. Counterpart: ``SwarmState.settled``."""
        return all(s == HOVERING for s in self.status) and not any(any(v) for v in self.vel)


@dataclass
class LoopTally:
    """The running pair account. Counterpart: :class:`planner.executor.safety.SafetyTally`."""

    distance: list
    violations: int
    collisions: int
    min_pair: float


@dataclass
class LoopAudit:
    """The running kinematic extremes. Counterpart:
    :class:`planner.executor.audit.KinematicTally`."""

    max_speed: float
    max_accel: float
    min_altitude: float
    ground_contacts: int


# ------------------------------------------------------------------ deployment stages
def initial_state(starts, rules: LoopRules) -> LoopSwarm:
    """Every UAV at rest, assembling toward ``T1``. Counterpart:
    :func:`planner.executor.deployment.initial_state` (two-phase mode)."""
    n = len(starts)
    return LoopSwarm(pos=starts, vel=[[0.0, 0.0, 0.0] for _ in range(n)],
                     status=[ASSEMBLING] * n, target=[list(rules.t1) for _ in range(n)],
                     assign_step=[-1] * n, hover_step=[-1] * n, trigger_step=-1,
                     clearance2=[math.inf] * len(rules.candidates))


def _occupy(sw: LoopSwarm, rules: LoopRules, point) -> None:
    """Each candidate's squared clearance after ``point`` is occupied."""
    for m, q in enumerate(rules.candidates):
        sw.clearance2[m] = min(sw.clearance2[m], sum((point[c] - q[c]) ** 2 for c in range(3)))


def trigger(sw: LoopSwarm, prev, count: int, rules: LoopRules) -> None:
    """The first assembling UAV to reach the plane takes its crossing point; the rest queue.
    Counterpart: :func:`planner.executor.deployment.trigger`."""
    if sw.trigger_step >= 0 or not any(s == ASSEMBLING for s in sw.status):
        return
    t1, normal, tol = rules.t1, rules.normal, rules.plane_tolerance
    best, who = math.inf, -1
    for i in range(len(sw.pos)):
        if sw.status[i] != ASSEMBLING:
            continue
        off0 = dot([prev[i][c] - t1[c] for c in range(3)], normal)
        off1 = dot([sw.pos[i][c] - t1[c] for c in range(3)], normal)
        crossed = off0 * off1 < 0 and abs(off0) >= tol
        if crossed or abs(off1) < tol:
            frac = off0 / (off0 - off1) if crossed else 1.0
            if frac < best:
                best, who = frac, i
    if who < 0:
        return
    hit = [prev[who][c] + best * (sw.pos[who][c] - prev[who][c]) for c in range(3)]
    sw.status = [QUEUED if s == ASSEMBLING else s for s in sw.status]
    sw.status[who] = ASSIGNED
    sw.target[who] = hit
    sw.assign_step[who] = count
    sw.trigger_step = count
    _occupy(sw, rules, hit)


def arrivals(sw: LoopSwarm, count: int, rules: LoopRules) -> None:
    """An assigned UAV at rest on its slot hovers. Counterpart:
    :func:`planner.executor.deployment.arrivals`."""
    for i in range(len(sw.pos)):
        if (sw.status[i] == ASSIGNED
                and norm([sw.pos[i][c] - sw.target[i][c] for c in range(3)]) <= LANDED_M
                and norm(sw.vel[i]) * rules.dt <= LANDED_M):
            sw.status[i] = HOVERING
            sw.hover_step[i] = count


def ready_queue(sw: LoopSwarm, count: int, rules: LoopRules) -> None:
    """The queued UAV nearest ``T1`` gets the first safe candidate, or the queue holds.
    Counterpart: :func:`planner.executor.deployment.ready_queue`."""
    n = len(sw.pos)
    if not any(s == QUEUED for s in sw.status):
        return
    t1 = rules.t1
    head = min((i for i in range(n) if sw.status[i] == QUEUED),
               key=lambda i: norm([sw.pos[i][c] - t1[c] for c in range(3)]))
    idx = next((m for m, c2 in enumerate(sw.clearance2) if c2 >= rules.safe2), None)
    if idx is not None:
        chosen = rules.candidates[idx]
        sw.target[head] = list(chosen)
        _occupy(sw, rules, chosen)
        sw.status[head] = ASSIGNED
        sw.assign_step[head] = count
    else:
        for i in range(n):
            if sw.status[i] == QUEUED:
                sw.status[i] = HOLDING
                sw.target[i] = list(sw.pos[i])


def advance(sw: LoopSwarm, prev, count: int, rules: LoopRules) -> None:
    """The deployment stages in order. Counterpart:
    :func:`planner.executor.deployment.advance`."""
    trigger(sw, prev, count, rules)
    arrivals(sw, count, rules)
    ready_queue(sw, count, rules)


# ------------------------------------------------------------------ tally and audit
def start_tally(pos, scenario: Scenario) -> LoopTally:
    """The pair account at ``t = 0``. Counterpart: :func:`planner.executor.safety.start_tally`."""
    n = len(pos)
    d = [[0.0] * n for _ in range(n)]
    violations = collisions = 0
    min_pair = math.inf
    for i in range(n):
        pi = pos[i]
        for j in range(i + 1, n):
            pj = pos[j]
            d[i][j] = d[j][i] = math.sqrt((pi[0] - pj[0]) ** 2 + (pi[1] - pj[1]) ** 2
                                          + (pi[2] - pj[2]) ** 2)
    for i in range(n):
        for j in range(i + 1, n):
            violations += d[i][j] < scenario.separation
            collisions += d[i][j] < scenario.collide_distance
            min_pair = min(min_pair, d[i][j])
    return LoopTally(distance=d, violations=violations, collisions=collisions,
                     min_pair=min_pair)


def tally_step(tally: LoopTally, p0, p1, scenario: Scenario) -> None:
    """Onsets of pairs closer than ``d_safe`` / ``d_coll`` during the straight step
    ``p0 -> p1``, and the next step's distances. Counterpart:
    :func:`planner.executor.safety.tally_step`."""
    n = len(p0)
    d_safe, d_coll = scenario.separation, scenario.collide_distance
    new_dist = [[0.0] * n for _ in range(n)]
    for i in range(n):
        for j in range(i + 1, n):
            r0 = [p0[i][c] - p0[j][c] for c in range(3)]
            dr = [(p1[i][c] - p0[i][c]) - (p1[j][c] - p0[j][c]) for c in range(3)]
            dd = dot(dr, dr)
            s = min(max(-dot(r0, dr) / max(dd, 1e-300), 0.0), 1.0)
            seg = norm([r0[c] + s * dr[c] for c in range(3)])
            d0 = tally.distance[i][j]
            tally.violations += seg < d_safe and d0 >= d_safe
            tally.collisions += seg < d_coll and d0 >= d_coll
            tally.min_pair = min(tally.min_pair, seg)
            new_dist[i][j] = new_dist[j][i] = norm([r0[c] + dr[c] for c in range(3)])
    tally.distance = new_dist


def start_audit(pos, scenario: Scenario) -> LoopAudit:
    """The audit at ``t = 0``. Counterpart: :func:`planner.executor.audit.start_audit`."""
    z_low = scenario.clearance
    return LoopAudit(max_speed=0.0, max_accel=0.0, min_altitude=min(p[2] for p in pos),
                     ground_contacts=sum(p[2] < z_low for p in pos))


def audit_step(kin: LoopAudit, p0, p1, v0, v1, scenario: Scenario) -> None:
    """The audit after the step ``(p0, v0) -> (p1, v1)``. Counterpart:
    :func:`planner.executor.audit.audit_step`."""
    z_low = scenario.clearance
    for i in range(len(p0)):
        kin.max_speed = max(kin.max_speed, norm(v1[i]))
        kin.max_accel = max(kin.max_accel,
                            norm([v1[i][c] - v0[i][c] for c in range(3)]) / scenario.dt)
        z0, z1 = p0[i][2], p1[i][2]
        kin.min_altitude = min(kin.min_altitude, z1)
        kin.ground_contacts += min(z0, z1) < z_low and z0 >= z_low


# ------------------------------------------------------------------ the run
def step(sw: LoopSwarm, stall, tally: LoopTally, kin: LoopAudit, count: int, *,
         law: HybridLaw, scenario: Scenario, rules: LoopRules, tiebreak, uniforms,
         filtered: bool):
    """One step: law, limiter, move, deployment stages, safety account and audit (``sw``,
    ``tally`` and ``kin`` in place); returns the new stall counts and the filter's brakes.
    Counterpart: ``planner.executor.engine._step``."""
    sc = scenario
    hovering = [s == HOVERING for s in sw.status]
    own_goal = [s == ASSIGNED for s in sw.status]
    geom = pair_geometry(sw.pos, tally.distance, tiebreak, law.fields.d_floor)
    v_star, stall = desired_velocity(law, sc, sw, geom, hovering, own_goal, uniforms, stall)
    vel, braked = limit_velocity(sw.pos, sw.vel, v_star, hovering, sc, goal=sw.target,
                                 own_goal=own_goal, filtered=filtered, distance=tally.distance)
    prev_pos, prev_vel = sw.pos, sw.vel
    sw.pos = [[prev_pos[i][c] + vel[i][c] * sc.dt for c in range(3)] for i in range(len(vel))]
    sw.vel = vel
    advance(sw, prev_pos, count, rules)
    tally_step(tally, prev_pos, sw.pos, sc)
    audit_step(kin, prev_pos, sw.pos, prev_vel, sw.vel, sc)
    return stall, braked


def run_loop(scenario: Scenario, n: int, rng: np.random.Generator, *, steps: int,
             law: HybridLaw | None = None, grid: PolarGrid | None = None,
             safety_filter: bool | None = None, starts: np.ndarray | None = None,
             stop_when_settled: bool = False) -> LoopResult:
    """Fly one trial of ``n`` UAVs for ``steps`` steps with plain Python loops.

    ``rng`` is the trial's generator (``planner.model.rng.trial_rngs(seed, n, 1)[0]``); the
    draws follow :func:`planner.executor.engine.run` so both give the same flight. The
    point mass only: a scenario with per-axis vehicle limits is refused (``ValueError``).
    """
    sc = scenario
    if not sc.profile.isotropic:
        raise ValueError(f"scenario: the plain-Python loop reference flies the point mass "
                         f"only, not the per-axis vehicle {sc.profile.name!r}")
    law = law or HybridLaw()
    filtered = law.safety_filter if safety_filter is None else bool(safety_filter)
    rules = LoopRules.of(sc, grid)
    start = sc.sample_starts(n, rng) if starts is None else np.asarray(starts, float)
    tiebreak = rng.standard_normal((n, 3)).tolist()
    sw = initial_state(start.tolist(), rules)
    stall = [0] * n  # the law's state (HybridState.stall_count)
    tally, kin = start_tally(sw.pos, sc), start_audit(sw.pos, sc)
    brakes = 0
    block = None
    done = steps
    for k in range(steps):
        if stop_when_settled and sw.settled():
            done = k
            break
        if k % CHUNK == 0:
            block = rng.random((CHUNK, n, law.n_uniforms)).tolist()
        stall, braked = step(sw, stall, tally, kin, k + 1, law=law, scenario=sc, rules=rules,
                             tiebreak=tiebreak, uniforms=block[k % CHUNK],
                             filtered=filtered)
        brakes += braked

    return LoopResult(
        final_pos=np.array(sw.pos), final_vel=np.array(sw.vel),
        status=np.array(sw.status, np.int8), assign_step=np.array(sw.assign_step),
        hover_step=np.array(sw.hover_step), trigger_step=sw.trigger_step,
        violations=int(tally.violations), collisions=int(tally.collisions),
        min_pair_distance=tally.min_pair, filter_brakes=brakes, max_speed=kin.max_speed,
        max_accel=kin.max_accel, min_altitude=kin.min_altitude,
        ground_contacts=int(kin.ground_contacts), steps=done)
