"""Deployment stages of the executor (paper §2.4, docs/model.md §4).

Each stage is a pure function ``stage(state, move, rules) -> SwarmState`` applied, in the order
of :data:`STAGES`, after the UAVs have moved by one step (``state.pos`` is the end of the step,
``move.prev_pos`` its start). A stage acts on every trial of the batch at once through masks and
index arrays (no Python loop over UAVs or pairs) and returns its input when nothing happens.

Two-phase mode (the paper's online heuristic):

1. *Assembly* — every UAV's target is ``T1``.
2. :func:`trigger` — the first UAV to reach the plane, ``|(p - T1) . n| < delta_plane`` at the
   end of the step or a sign change of that offset during it, takes the point where it
   reached it (``p0 + s (p1 - p0)``, ``s = off0 / (off0 - off1)``) as its slot and brakes back
   to it; every other assembling UAV of its trial joins the ready queue.
3. :func:`arrivals` — a UAV at rest on its slot hovers (the limiter flies the last step onto
   it once the UAV is within ``arrive_tolerance`` and slower than ``arrive_speed_tolerance``,
   and the step after stops it there); it no longer moves, so deployed UAVs are exactly
   ``>= 2 R_s`` apart, as their slots are.
4. :func:`ready_queue` — each step, in every trial with a queue, the queued UAV nearest ``T1``
   (the head) gets the first polar-grid candidate at least ``2 R_s`` from every occupied point
   (trigger point or slot handed out): the rule of the static ``grid`` layout
   (:func:`planner.layouts.grid_layout`), with each candidate's squared clearance kept up to
   date, ``c_m <- min(c_m, |q_m - s|^2)``, as a point ``s`` is occupied. When no candidate is
   safe the whole queue holds position (``HOLDING``).

Planned mode: every UAV starts ``ASSIGNED`` to its own slot; only :func:`arrivals` acts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.executor.state import Status, SwarmState
from planner.layouts.lattice import PolarGrid
from planner.model import checks
from planner.model.scenario import Scenario

__all__ = ["DeployRules", "Move", "initial_state", "trigger", "arrivals", "ready_queue",
           "STAGES", "advance"]


#: [m] a UAV this close to its slot, moving less than this per step, is at rest on it
#: (floating-point rounding of the landing step ``x + (slot - x)``, far below any physical
#: tolerance)
LANDED_M = 1e-9


@dataclass(frozen=True)
class DeployRules:
    """The constants the stages read: plane, tolerances and candidate slots.

    Attributes
    ----------
    t1, normal : (3,) float — anchor point [m] and unit normal of the intercept plane
    plane_tolerance : float, m — ``delta_plane``
    dt : float, s — the step (a UAV at rest moves less than ``LANDED_M`` in one)
    candidates : (M, 3) float, m — polar-grid candidate slots in choice order, world frame
    separation : float, m — ``2 R_s``, the least distance between occupied points
    """

    t1: np.ndarray
    normal: np.ndarray
    plane_tolerance: float
    dt: float
    candidates: np.ndarray
    separation: float

    @classmethod
    def of(cls, scenario: Scenario, grid: PolarGrid | None = None) -> "DeployRules":
        """The rules of ``scenario`` with the candidates of ``grid`` (default grid if None)."""
        grid = grid or PolarGrid()
        return cls(t1=scenario.t1, normal=scenario.normal,
                   plane_tolerance=scenario.plane_tolerance, dt=scenario.dt,
                   candidates=scenario.to_world(grid.candidates()),
                   separation=2 * scenario.safety_radius)

    @property
    def safe2(self) -> float:
        """Squared separation a candidate needs, less a relative ``1e-12`` for rounding."""
        return self.separation**2 * (1 - 1e-12)


@dataclass(frozen=True)
class Move:
    """The step just taken: ``prev_pos`` ``(batch, n, 3)`` [m] its start, ``count`` the number
    of steps done once it ends (what the event counters record)."""

    prev_pos: np.ndarray
    count: int


def initial_state(starts: np.ndarray, rules: DeployRules,
                  slots: np.ndarray | None = None) -> SwarmState:
    """State at ``t = 0``: at rest at ``starts`` ``(batch, n, 3)``; assembling toward ``T1``, or,
    with ``slots`` ``(batch, n, 3)``, assigned to them (planned mode)."""
    batch, n = starts.shape[:2]
    if slots is None:
        status = np.full((batch, n), Status.ASSEMBLING, dtype=np.int8)
        target = np.broadcast_to(rules.t1, (batch, n, 3)).copy()
        slot = np.full((batch, n, 3), np.nan)
    else:
        status = np.full((batch, n), Status.ASSIGNED, dtype=np.int8)
        slot = checks.finite_array("slots", slots, (n, 3)).reshape(batch, n, 3).copy()
        target = slot.copy()
    return SwarmState(
        pos=starts, vel=np.zeros((batch, n, 3)), status=status, target=target, slot=slot,
        assign_step=np.where(status == Status.ASSIGNED, 0, -1).astype(np.int64),
        hover_step=np.full((batch, n), -1, dtype=np.int64),
        trigger_step=np.full(batch, -1, dtype=np.int64),
        clearance2=np.full((batch, len(rules.candidates)), np.inf))


def _sq_dist(candidates: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``|c_m - p_k|^2`` for candidates ``(M, 3)`` and one point per trial ``(k, 3)``;
    ``(k, M)``."""
    return np.sum((points[:, None, :] - candidates[None, :, :]) ** 2, axis=-1)


def trigger(state: SwarmState, move: Move, rules: DeployRules) -> SwarmState:
    """The first assembling UAV of an untriggered trial to reach the plane hovers (at the
    crossing point if it crossed during the step); the rest of its trial queues. Among several
    the earliest crossing wins, then the lowest index."""
    pending = (state.status == Status.ASSEMBLING) & (state.trigger_step < 0)[:, None]
    if not np.any(pending):
        return state
    p0, p1 = move.prev_pos, state.pos
    off0 = (p0 - rules.t1) @ rules.normal
    off1 = (p1 - rules.t1) @ rules.normal
    crossed = (off0 * off1 < 0) & (np.abs(off0) >= rules.plane_tolerance)
    cand = (crossed | (np.abs(off1) < rules.plane_tolerance)) & pending
    fire = cand.any(axis=1)
    if not np.any(fire):
        return state
    frac = np.where(crossed, off0 / np.where(crossed, off0 - off1, 1.0), 1.0)
    who = np.argmin(np.where(cand, frac, np.inf), axis=1)[fire]
    tb = np.flatnonzero(fire)
    f = frac[tb, who]
    hit = p0[tb, who] + f[:, None] * (p1[tb, who] - p0[tb, who])

    status, target, slot = state.status.copy(), state.target.copy(), state.slot.copy()
    assign_step, trigger_step = state.assign_step.copy(), state.trigger_step.copy()
    clearance2 = state.clearance2.copy()
    status[tb] = np.where(status[tb] == Status.ASSEMBLING, Status.QUEUED, status[tb])
    status[tb, who] = Status.ASSIGNED
    target[tb, who] = hit
    slot[tb, who] = hit
    assign_step[tb, who] = move.count
    trigger_step[tb] = move.count
    clearance2[tb] = np.minimum(clearance2[tb], _sq_dist(rules.candidates, hit))
    return state.replace(status=status, target=target, slot=slot, assign_step=assign_step,
                         trigger_step=trigger_step, clearance2=clearance2)


def arrivals(state: SwarmState, move: Move, rules: DeployRules) -> SwarmState:
    """An assigned UAV at rest on its slot hovers: within :data:`LANDED_M` of it and moving
    less than that in the step just flown. The limiter's landing step puts it on the slot
    (:func:`planner.executor.limiter.landing`) and its next step, within ``a_max``, stops it
    there; so ``hover_step`` is the first step a UAV is at rest on its slot. Nothing is moved
    here."""
    arrived = ((state.status == Status.ASSIGNED)
               & (np.linalg.norm(state.pos - state.target, axis=-1) <= LANDED_M)
               & (np.linalg.norm(state.vel, axis=-1) * rules.dt <= LANDED_M))
    if not np.any(arrived):
        return state
    return state.replace(status=np.where(arrived, np.int8(Status.HOVERING), state.status),
                         hover_step=np.where(arrived, move.count, state.hover_step))


def ready_queue(state: SwarmState, move: Move, rules: DeployRules) -> SwarmState:
    """One assignment per trial with a queue: the head (queued UAV nearest ``T1``) gets the
    first safe candidate; a trial with no safe candidate left puts its queue on ``HOLDING``."""
    queued = state.status == Status.QUEUED
    need = queued.any(axis=1)
    if not np.any(need):
        return state
    tb = np.flatnonzero(need)
    dist_t1 = np.linalg.norm(state.pos[tb] - rules.t1, axis=-1)
    head = np.argmin(np.where(queued[tb], dist_t1, np.inf), axis=1)
    safe = state.clearance2[tb] >= rules.safe2
    idx, found = np.argmax(safe, axis=1), safe.any(axis=1)

    status, target, slot = state.status.copy(), state.target.copy(), state.slot.copy()
    assign_step, clearance2 = state.assign_step.copy(), state.clearance2.copy()
    ok_b, ok_h = tb[found], head[found]
    chosen = rules.candidates[idx[found]]
    target[ok_b, ok_h] = chosen
    slot[ok_b, ok_h] = chosen
    clearance2[ok_b] = np.minimum(clearance2[ok_b], _sq_dist(rules.candidates, chosen))
    status[ok_b, ok_h] = Status.ASSIGNED
    assign_step[ok_b, ok_h] = move.count
    full = tb[~found]
    if len(full):
        hold = status[full] == Status.QUEUED
        status[full] = np.where(hold, Status.HOLDING, status[full])
        target[full] = np.where(hold[..., None], state.pos[full], target[full])
    return state.replace(status=status, target=target, slot=slot, assign_step=assign_step,
                         clearance2=clearance2)


#: The stages in the order a step applies them.
STAGES = (trigger, arrivals, ready_queue)


def advance(state: SwarmState, move: Move, rules: DeployRules) -> SwarmState:
    """Apply every stage of :data:`STAGES` in order."""
    for stage in STAGES:
        state = stage(state, move, rules)
    return state
