"""Kinematic audit of a run: what the vehicles actually did, step by step (docs/model.md §3).

The executor integrates ``x_{t+1} = x_t + v_{t+1} dt`` exactly, so the velocity of a step is
its displacement over ``dt`` and its acceleration is ``(v_{t+1} - v_t) / dt``; the audit reads
those and the altitudes, every UAV and every step, and keeps per-trial extremes. Nothing here
feeds back into the flight: it is the record a reviewer checks the limits against.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.model.scenario import Scenario

__all__ = ["KinematicTally", "start_audit", "audit_step"]


@dataclass(frozen=True)
class KinematicTally:
    """Per-trial extremes so far, ``(batch,)`` each.

    Attributes
    ----------
    max_speed : float, m/s — largest ``|v_{t+1}|``
    max_accel : float, m/s^2 — largest ``|v_{t+1} - v_t| / dt``
    min_altitude : float, m — lowest ``z`` at the end of any step (or at the start)
    ground_contacts : int — onsets of a UAV below ``ground_clearance`` (continuous time: a
        straight step whose lower end is below it and whose start is not)
    """

    max_speed: np.ndarray
    max_accel: np.ndarray
    min_altitude: np.ndarray
    ground_contacts: np.ndarray


def start_audit(pos: np.ndarray, scenario: Scenario) -> KinematicTally:
    """The audit at ``t = 0`` for UAVs at rest at ``pos`` ``(batch, n, 3)``."""
    batch = pos.shape[0]
    z = pos[..., 2]
    return KinematicTally(
        max_speed=np.zeros(batch), max_accel=np.zeros(batch), min_altitude=z.min(axis=1),
        ground_contacts=np.sum(z < scenario.ground_clearance, axis=1))


def audit_step(tally: KinematicTally, p0: np.ndarray, p1: np.ndarray, v0: np.ndarray,
               v1: np.ndarray, scenario: Scenario) -> KinematicTally:
    """The audit after the step ``(p0, v0) -> (p1, v1)`` ``(batch, n, 3)``."""
    speed = np.linalg.norm(v1, axis=-1).max(axis=1)
    accel = np.linalg.norm(v1 - v0, axis=-1).max(axis=1) / scenario.dt
    z0, z1 = p0[..., 2], p1[..., 2]
    low = scenario.ground_clearance
    onset = (np.minimum(z0, z1) < low) & (z0 >= low)
    return KinematicTally(
        max_speed=np.maximum(tally.max_speed, speed),
        max_accel=np.maximum(tally.max_accel, accel),
        min_altitude=np.minimum(tally.min_altitude, z1.min(axis=1)),
        ground_contacts=tally.ground_contacts + onset.sum(axis=1))
