"""The deployment stages in the compiled kernel: :func:`planner.executor.deployment.advance` for
one trial, stage by stage.

===================  ==============================================
stage here           numpy counterpart (``planner.executor.deployment``)
===================  ==============================================
:func:`trigger`      ``trigger``
:func:`arrivals`     ``arrivals``
:func:`ready_queue`  ``ready_queue``
:func:`advance`      ``advance``
===================  ==============================================

Each stage takes the trial's state before the step's move (``trial``, changed in place: the
phase, targets, slots, steps and candidate clearances; its positions are the previous ones)
and the move (``new_pos``, ``new_vel``; ``count`` the step count at its end).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from planner.executor.compiled.kinematics import norm
from planner.executor.compiled.layout import (ASSEMBLING, ASSIGNED, DT, HOLDING, HOVERING,
                                              LANDED, NX, NY, NZ, PLANE_TOL, QUEUED, SAFE2,
                                              T1X, T1Y, T1Z, TRIGGER)

__all__ = ["advance"]


@njit(cache=True, error_model="numpy", inline="always")
def claim(clear2, cands, x, y, z):
    """``clear2`` <- the candidates' squared clearance from a new slot ``(x, y, z)``
    (``deployment._sq_dist``)."""
    for m in range(cands.shape[0]):
        ex = x - cands[m, 0]
        ey = y - cands[m, 1]
        ez = z - cands[m, 2]
        clear2[m] = min(clear2[m], ex * ex + ey * ey + ez * ez)


@njit(cache=True, error_model="numpy", inline="always")
def trigger(trial, new_pos, cands, fp, count, counts):
    """The first assembling UAV of an untriggered trial to reach the plane hovers (at the
    crossing point if it crossed during the step); the rest queue. The earliest crossing
    wins, then the lowest index (``deployment.trigger``)."""
    pos, status, target, slot = trial.pos, trial.status, trial.target, trial.slot
    t1x, t1y, t1z, nx, ny, nz = fp[T1X], fp[T1Y], fp[T1Z], fp[NX], fp[NY], fp[NZ]
    plane_tol = fp[PLANE_TOL]
    n = pos.shape[0]
    best, who = np.inf, -1
    for i in range(n):
        if status[i] != ASSEMBLING:
            continue
        off0 = (pos[i, 0] - t1x) * nx + (pos[i, 1] - t1y) * ny + (pos[i, 2] - t1z) * nz
        off1 = ((new_pos[i, 0] - t1x) * nx + (new_pos[i, 1] - t1y) * ny
                + (new_pos[i, 2] - t1z) * nz)
        crossed = off0 * off1 < 0 and abs(off0) >= plane_tol
        if crossed or abs(off1) < plane_tol:
            frac = off0 / (off0 - off1) if crossed else 1.0
            if frac < best:
                best, who = frac, i
    if who < 0:
        return
    for i in range(n):
        if status[i] == ASSEMBLING:
            status[i] = QUEUED
    status[who] = ASSIGNED
    for a in range(3):
        h = pos[who, a] + best * (new_pos[who, a] - pos[who, a])
        target[who, a] = h
        slot[who, a] = h
    trial.assign_step[who] = count
    counts[TRIGGER] = count
    claim(trial.clear2, cands, target[who, 0], target[who, 1], target[who, 2])


@njit(cache=True, error_model="numpy", inline="always")
def arrivals(status, target, hover_step, new_pos, new_vel, fp, count):
    """An assigned UAV at rest on its slot hovers: within ``LANDED_M`` of it and moving less
    than that in the step just flown (``deployment.arrivals``)."""
    dt, landed = fp[DT], fp[LANDED]
    for i in range(status.shape[0]):
        if (status[i] == ASSIGNED
                and norm(new_pos[i, 0] - target[i, 0], new_pos[i, 1] - target[i, 1],
                         new_pos[i, 2] - target[i, 2]) <= landed
                and norm(new_vel[i, 0], new_vel[i, 1], new_vel[i, 2]) * dt <= landed):
            status[i] = HOVERING
            hover_step[i] = count


@njit(cache=True, error_model="numpy", inline="always")
def ready_queue(status, target, slot, assign_step, clear2, new_pos, cands, fp, count):
    """One assignment: the head of the queue (queued UAV nearest ``T1``) gets the first safe
    candidate; with no safe candidate left the queue goes on ``HOLDING``
    (``deployment.ready_queue``)."""
    t1x, t1y, t1z = fp[T1X], fp[T1Y], fp[T1Z]
    n = status.shape[0]
    any_queued = False
    head, head_d = -1, np.inf
    for i in range(n):
        if status[i] == QUEUED:
            any_queued = True
            dq = norm(new_pos[i, 0] - t1x, new_pos[i, 1] - t1y, new_pos[i, 2] - t1z)
            if dq < head_d:
                head, head_d = i, dq
    if not any_queued:
        return
    idx = -1
    for m in range(cands.shape[0]):
        if clear2[m] >= fp[SAFE2]:
            idx = m
            break
    if idx >= 0:
        for a in range(3):
            target[head, a] = cands[idx, a]
            slot[head, a] = cands[idx, a]
        claim(clear2, cands, cands[idx, 0], cands[idx, 1], cands[idx, 2])
        status[head] = ASSIGNED
        assign_step[head] = count
    else:
        for i in range(n):
            if status[i] == QUEUED:
                status[i] = HOLDING
                for a in range(3):
                    target[i, a] = new_pos[i, a]


@njit(cache=True, error_model="numpy", inline="always")
def advance(trial, new_pos, new_vel, cands, fp, count, counts):
    """The deployment stages in order (``deployment.advance``); the trigger only until it fired."""
    status, target = trial.status, trial.target
    if counts[TRIGGER] < 0:
        trigger(trial, new_pos, cands, fp, count, counts)
    arrivals(status, target, trial.hover_step, new_pos, new_vel, fp, count)
    ready_queue(status, target, trial.slot, trial.assign_step, trial.clear2, new_pos, cands, fp,
                count)
