"""The executor's state: one frozen record of a batch of swarms (docs/model.md §4).

A step of :func:`planner.executor.engine.run` maps one :class:`SwarmState` to the next through
pure functions (the motion law, the limiter, the deployment stages of
:mod:`planner.executor.deployment`); nothing is changed in place. Arrays are ``(batch, n, ...)``
unless stated; a stage that changes nothing returns its input unchanged.
"""

from __future__ import annotations

import dataclasses
import enum
from dataclasses import dataclass

import numpy as np

__all__ = ["Status", "Mode", "SwarmState"]


class Status(enum.IntEnum):
    """Per-UAV state of the deployment state machine."""

    ASSEMBLING = 0  # flying to the shared target T1
    QUEUED = 1  # in the ready queue, waiting for a slot
    ASSIGNED = 2  # flying to its own slot
    HOVERING = 3  # holding its slot (or the trigger point), v = 0
    HOLDING = 4  # no safe grid slot was left: holds its position


class Mode(enum.Enum):
    """How slots are handed out."""

    TWO_PHASE = "two-phase"  # the paper's assembly + ready-queue deployment
    PLANNED = "planned"  # every UAV given its slot up front


@dataclass(frozen=True)
class SwarmState:
    """Kinematic and deployment state of ``batch`` independent trials of ``n`` UAVs.

    Attributes
    ----------
    pos, vel : (batch, n, 3) float, m and m/s
    status : (batch, n) int8 — :class:`Status`
    target : (batch, n, 3) float, m — current attraction target (``T1``, the own slot, or the
        holding position)
    slot : (batch, n, 3) float, m — assigned slot, NaN where none was assigned
    assign_step, hover_step : (batch, n) int64 — step count at assignment / hover, -1 if never
    trigger_step : (batch,) int64 — step count at which the plane was first reached, -1 if never
    clearance2 : (batch, M) float, m^2 — squared distance from each of the ``M`` candidate
        slots to the nearest occupied point (trigger point or handed-out slot)
    """

    pos: np.ndarray
    vel: np.ndarray
    status: np.ndarray
    target: np.ndarray
    slot: np.ndarray
    assign_step: np.ndarray
    hover_step: np.ndarray
    trigger_step: np.ndarray
    clearance2: np.ndarray

    @property
    def batch(self) -> int:
        return self.pos.shape[0]

    @property
    def n(self) -> int:
        return self.pos.shape[1]

    @property
    def hovering(self) -> np.ndarray:
        """``(batch, n)`` bool: UAVs that hold their slot and no longer move."""
        return self.status == Status.HOVERING

    @property
    def settled(self) -> bool:
        """Every UAV of every trial hovers at rest: no later step can change anything."""
        return bool(np.all(self.status == Status.HOVERING)) and not np.any(self.vel)

    def replace(self, **changes) -> "SwarmState":
        """A copy with ``changes`` (the arrays not named are shared, never written)."""
        return dataclasses.replace(self, **changes)
