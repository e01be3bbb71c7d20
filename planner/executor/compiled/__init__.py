"""Compiled executor kernels (issue 11 item 3): the hybrid law in the two-phase mode with numba.

:func:`planner.executor.engine.run` with ``kernel="numba"`` (or ``"auto"`` where supported)
flies each trial of the batch through ONE call of the compiled kernel
(:func:`planner.executor.compiled.hybrid.advance`) for the whole horizon, instead of stepping
the batch through the numpy stages. Same model, same order of operations, same random
streams: the kernel starts from the state, tally and audit the engine set up, and the law's
``U(0, 1)`` draws are taken from each trial's generator here exactly as the engine takes them
(``(_CHUNK, n, k)`` blocks; one draw of several blocks is the same stream), so a numba run
equals the numpy run to rounding (``tests/test_kernels.py``). Single-threaded: a batch is a
loop over its trials; spread trials over processes.

Supported: the hybrid law (:class:`~planner.executor.laws.HybridLaw`, any gains, any
:class:`~planner.executor.laws.Reachability`, braking guard and safety filter on or off) in
the two-phase mode (no ``slots``, no ``reference``) on dense pairs. :func:`unsupported` names
what else a run asks for.

numba is imported only when a kernel runs (the first call of :func:`fly_hybrid` or
:func:`step_hybrid`); the machine code is cached on disk (``cache=True``), so only the first
process on a machine compiles.
"""

from __future__ import annotations

import numpy as np

from planner.executor.audit import KinematicTally
from planner.executor.safety import SafetyTally
from planner.executor.state import SwarmState

__all__ = ["KERNELS", "fly_hybrid", "step_hybrid", "unsupported", "warm_up"]

#: The values of ``run(kernel=...)``.
KERNELS = ("auto", "numpy", "numba")


_warm = False


def warm_up() -> None:
    """Import numba and load (or, the first time on a machine, compile) the kernel once per
    process, on a two-UAV one-step run, so that no run's ``wall_s`` includes it."""
    global _warm
    if _warm:
        return
    _warm = True
    from planner.executor.engine import run
    from planner.model.scenario import Scenario

    sc = Scenario()
    run(sc, 2, [np.random.default_rng(0)], horizon_s=sc.dt, kernel="numba")


def unsupported(bound, *, slots, reference, sparse: bool) -> str | None:
    """Why the compiled kernel cannot fly this run (``None``: it can).

    Parameters
    ----------
    bound : BoundLaw — the run's bound law
    slots, reference : the run's ``slots`` and ``reference`` (planned mode when given)
    sparse : bool — whether the run takes the sparse pair path
    """
    from planner.executor.laws import BoundHybrid

    why = []
    if type(bound) is not BoundHybrid:
        why.append(f"the law is {bound.name!r} (the kernel flies the hybrid law only)")
    elif bound.n_uniforms < 3:
        why.append(f"the hybrid law draws {bound.n_uniforms} uniforms per step (needs 3)")
    if slots is not None:
        why.append("slots are given (planned mode; the kernel flies the two-phase mode)")
    if reference is not None:
        why.append("a reference is given (the kernel flies no planned reference)")
    if sparse:
        why.append("the run takes the sparse pair path (the kernel uses dense pairs; "
                   "pass pairs='dense')")
    return "; ".join(why) or None


def _params(bound, rules, *, filtered: bool, stop_when_settled: bool):
    """The kernel's ``fp`` (float64) and ``ip`` (int64) parameter arrays."""
    from planner.executor import deployment
    from planner.executor.compiled import hybrid as h
    from planner.executor.laws import Reachability
    from planner.executor.limiter import ARRIVE_BRAKE_FRACTION, FILTER_MARGIN_M

    sc, law = bound.scenario, bound.law
    fl = law.fields
    fp = np.empty(h.N_FLOAT)
    fp[h.DT], fp[h.A_MAX], fp[h.V_MAX], fp[h.R_SENSE] = sc.dt, sc.a_max, sc.v_max, \
        sc.sensing_radius
    fp[h.D_FLOOR], fp[h.K_ATT], fp[h.K_REP] = fl.d_floor, fl.k_att, fl.k_rep
    fp[h.FADE_RADIUS], fp[h.HOVER_RANGE] = fl.goal_fade_radius, fl.hover_range
    fp[h.OMEGA], fp[h.ETA], fp[h.V_STALL], fp[h.BETA_MAX] = law.omega, law.eta, law.v_stall, \
        law.beta_max
    fp[h.TARGET_TOL], fp[h.A_BRAKE], fp[h.BRAKE_STOP] = law.target_tolerance, bound.a_brake, \
        law.brake_stop_distance
    fp[h.D_SAFE], fp[h.D_COLLIDE], fp[h.Z_LOW] = sc.safe_distance, sc.collide_distance, \
        sc.ground_clearance
    fp[h.NEED] = sc.safe_distance + FILTER_MARGIN_M
    fp[h.ARRIVE_TOL], fp[h.ARRIVE_SPEED] = sc.arrive_tolerance, sc.arrive_speed_tolerance
    fp[h.ARRIVE_BRAKE] = ARRIVE_BRAKE_FRACTION * sc.a_max
    fp[h.PLANE_TOL], fp[h.SAFE2], fp[h.LANDED] = rules.plane_tolerance, rules.safe2, \
        deployment.LANDED_M
    fp[h.T1X:h.T1Z + 1] = rules.t1
    fp[h.NX:h.NZ + 1] = rules.normal
    reach = {Reachability.LITERAL: h.REACH_LITERAL, Reachability.GOAL_FADE: h.REACH_GOAL_FADE,
             Reachability.HOVER_SHORT_RANGE: h.REACH_HOVER_SHORT}[fl.reachability]
    ip = np.empty(h.N_INT, dtype=np.int64)
    ip[h.STALL_STEPS], ip[h.REACH], ip[h.BRAKING] = law.stall_steps, reach, law.braking
    ip[h.FILTERED], ip[h.STOP_SETTLED] = filtered, stop_when_settled
    return fp, ip


class _Trials:
    """The batch's state as the kernel's per-trial arrays (copies; the kernel writes them)."""

    def __init__(self, state: SwarmState, law_state, tally: SafetyTally, kin: KinematicTally):
        from planner.executor.compiled import hybrid as h

        c = np.ascontiguousarray
        self.pos, self.vel = c(state.pos, float).copy(), c(state.vel, float).copy()
        self.status = c(state.status, np.int8).copy()
        self.target, self.slot = c(state.target, float).copy(), c(state.slot, float).copy()
        self.assign_step = c(state.assign_step, np.int64).copy()
        self.hover_step = c(state.hover_step, np.int64).copy()
        self.stall = c(law_state.stall_count, np.int64).copy()
        self.clear2 = c(state.clearance2, float).copy()
        self.dist = c(tally.distance, float).copy()
        batch = self.pos.shape[0]
        self.counts = np.zeros((batch, h.N_COUNTS), dtype=np.int64)
        self.counts[:, h.TRIGGER] = state.trigger_step
        self.counts[:, h.VIOLATIONS] = tally.violations
        self.counts[:, h.COLLISIONS] = tally.collisions
        self.counts[:, h.CONTACTS] = kin.ground_contacts
        self.extremes = np.empty((batch, h.N_EXTREMES))
        self.extremes[:, h.MIN_PAIR] = tally.min_pair
        self.extremes[:, h.MAX_SPEED] = kin.max_speed
        self.extremes[:, h.MAX_ACCEL] = kin.max_accel
        self.extremes[:, h.MIN_ALT] = kin.min_altitude

    def advance(self, b: int, *, tiebreak, cands, uniforms, fp, ip, first_count: int,
                n_steps: int, record) -> int:
        from planner.executor.compiled import hybrid as h

        return int(h.advance(self.pos[b], self.vel[b], self.status[b], self.target[b],
                             self.slot[b], self.assign_step[b], self.hover_step[b],
                             self.stall[b], self.clear2[b], self.dist[b], tiebreak, cands,
                             uniforms, fp, ip, self.counts[b], self.extremes[b], first_count,
                             n_steps, record))

    def results(self):
        """``(state, law_state, tally, kin, brakes)`` as the numpy path has them."""
        from planner.executor.compiled import hybrid as h
        from planner.executor.laws import HybridState

        cnt, ext = self.counts, self.extremes
        state = SwarmState(pos=self.pos, vel=self.vel, status=self.status, target=self.target,
                           slot=self.slot, assign_step=self.assign_step,
                           hover_step=self.hover_step, trigger_step=cnt[:, h.TRIGGER].copy(),
                           clearance2=self.clear2)
        tally = SafetyTally(distance=self.dist, violations=cnt[:, h.VIOLATIONS].copy(),
                            collisions=cnt[:, h.COLLISIONS].copy(),
                            min_pair=ext[:, h.MIN_PAIR].copy())
        kin = KinematicTally(max_speed=ext[:, h.MAX_SPEED].copy(),
                             max_accel=ext[:, h.MAX_ACCEL].copy(),
                             min_altitude=ext[:, h.MIN_ALT].copy(),
                             ground_contacts=cnt[:, h.CONTACTS].copy())
        return state, HybridState(stall_count=self.stall), tally, kin, cnt[:, h.BRAKES].copy()


def fly_hybrid(state: SwarmState, law_state, tally: SafetyTally, kin: KinematicTally, *,
               bound, rules, tiebreak: np.ndarray, rngs, steps_total: int, filtered: bool,
               stop_when_settled: bool, record: bool):
    """Fly every trial of the batch from its start, one kernel call per trial.

    Takes what :func:`planner.executor.engine.run` sets up before its step loop (the state,
    the law's state, the tally and the audit at ``t = 0``, the tie-break vectors and the
    generators, whose next draws are the law's) and returns what its loop ends with:
    ``(state, law_state, tally, kin, brakes, steps, trajectory)``; ``steps`` is the batch's
    (the step at which every trial has settled, or ``steps_total``) and the trajectory
    ``(steps + 1, batch, n, 3)`` (or None) holds a trial that settled earlier at rest. Each
    generator ends where the engine leaves it.
    """
    from planner.executor.engine import _CHUNK

    batch, n = state.pos.shape[:2]
    k_u = bound.n_uniforms
    fp, ip = _params(bound, rules, filtered=filtered, stop_when_settled=stop_when_settled)
    trials = _Trials(state, law_state, tally, kin)
    tiebreak = np.ascontiguousarray(tiebreak, dtype=float)
    cands = np.ascontiguousarray(rules.candidates, dtype=float)
    rec = np.empty((batch, steps_total + 1 if record else 0, n, 3))
    if record:
        rec[:, 0] = state.pos
    blocks = -(-steps_total // _CHUNK)
    saved = [g.bit_generator.state for g in rngs]
    done = np.empty(batch, dtype=np.int64)
    for b, g in enumerate(rngs):
        uniforms = g.random((blocks * _CHUNK, n, k_u))
        done[b] = trials.advance(b, tiebreak=tiebreak[b], cands=cands, uniforms=uniforms,
                                 fp=fp, ip=ip, first_count=1, n_steps=steps_total,
                                 record=rec[b])
    steps = int(done.max())
    used = -(-steps // _CHUNK)
    if used < blocks:  # the engine draws a block only for the steps it flies
        for g, st in zip(rngs, saved):
            g.bit_generator.state = st
            g.random((used * _CHUNK, n, k_u))
    traj = None
    if record:
        for b in range(batch):  # a trial that settled earlier stays at rest
            rec[b, done[b] + 1:steps + 1] = rec[b, done[b]]
        traj = np.ascontiguousarray(rec[:, :steps + 1].transpose(1, 0, 2, 3))
    state, law_state, tally, kin, brakes = trials.results()
    return state, law_state, tally, kin, brakes, steps, traj


def step_hybrid(state: SwarmState, law_state, tally: SafetyTally, kin: KinematicTally,
                count: int, *, bound, rules, tiebreak: np.ndarray, uniforms: np.ndarray,
                filtered: bool):
    """One step of every trial through the kernel, as ``planner.executor.engine._step`` takes
    it (``uniforms`` ``(batch, n, k)`` this step's draws, ``count`` the step count at its end);
    returns ``(state, law_state, tally, kin, braked)`` with ``braked`` ``(batch,)``."""
    fp, ip = _params(bound, rules, filtered=filtered, stop_when_settled=False)
    trials = _Trials(state, law_state, tally, kin)
    tiebreak = np.ascontiguousarray(tiebreak, dtype=float)
    cands = np.ascontiguousarray(rules.candidates, dtype=float)
    uniforms = np.ascontiguousarray(uniforms, dtype=float)
    none = np.empty((0, state.n, 3))
    for b in range(state.batch):
        trials.advance(b, tiebreak=tiebreak[b], cands=cands, uniforms=uniforms[b:b + 1],
                       fp=fp, ip=ip, first_count=count, n_steps=1, record=none)
    return trials.results()
