"""The checks of the inputs of :func:`planner.executor.engine.run`: every argument before any
work, the start positions and velocities as the batch starts (``ValueError`` naming the
parameter)."""

from __future__ import annotations

import numpy as np

from planner.executor.axes import within_per_axis
from planner.executor.state import SwarmState
from planner.layouts.lattice import PolarGrid
from planner.model import checks
from planner.model.scenario import Scenario

__all__ = ["checked_inputs", "start_positions", "start_velocities"]


def checked_inputs(scenario, n, rngs, *, slots, grid, record, stop_when_settled,
                    safety_filter, slot_separation=None):
    """Every argument of :func:`planner.executor.engine.run` checked before any work
    (``ValueError`` naming it); returns ``(n, rngs, slots)`` as the run uses them."""
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    n = checks.count("n", n)
    if isinstance(rngs, np.random.Generator) or not isinstance(rngs, (list, tuple)):
        raise ValueError("rngs must be a list of numpy.random.Generator, one per trial "
                         f"(planner.model.rng.trial_rngs), got {type(rngs).__name__}")
    if len(rngs) == 0:
        raise ValueError("rngs must hold one generator per trial (got none)")
    rngs = [checks.generator(f"rngs[{k}]", g) for k, g in enumerate(rngs)]
    if slot_separation is not None:
        checks.positive("slot_separation", slot_separation)
    if grid is not None and not isinstance(grid, PolarGrid):
        raise ValueError(f"grid must be a PolarGrid or None, got {type(grid).__name__}")
    checks.flag("record", record)
    checks.flag("stop_when_settled", stop_when_settled)
    if safety_filter is not None:
        checks.flag("safety_filter", safety_filter)
    if slots is not None:
        arr = checks.finite_array("slots", slots, (3,))
        if arr.shape != (len(rngs), n, 3) and not (len(rngs) == 1 and arr.shape == (n, 3)):
            raise ValueError(f"slots must have shape ({len(rngs)}, {n}, 3) (one slot per UAV "
                             f"of each of the {len(rngs)} trials), got {arr.shape}")
        per_trial = arr.reshape(-1, n, 3)
        if np.any(per_trial[..., 2] < scenario.clearance):
            raise ValueError(f"slots: a slot lies below ground_clearance{_plus_e(scenario)} "
                             f"({scenario.clearance} m; lowest z "
                             f"{float(per_trial[..., 2].min()):.6g} m)")
        sep = 2 * scenario.safety_radius if slot_separation is None else checks.positive(
            "slot_separation", slot_separation)
        for b, trial in enumerate(per_trial):
            if b and np.array_equal(trial, per_trial[b - 1]):
                continue
            checks.separated_points(f"slots[{b}]" if len(per_trial) > 1 else "slots", trial,
                                    sep)
        slots = np.asarray(slots) if isinstance(slots, np.ndarray) else arr
    return n, rngs, slots


def start_positions(scenario: Scenario, n: int, rngs, starts) -> np.ndarray:
    """``(batch, n, 3)``: ``starts`` checked, or sampled in the start box."""
    batch = len(rngs)
    if starts is None:
        return np.stack([scenario.sample_starts(n, g) for g in rngs])
    pos = checks.finite_array("starts", starts, (n, 3))
    if pos.size != batch * n * 3:
        raise ValueError(f"starts must have shape ({batch}, {n}, 3) (one start per UAV of "
                         f"each of the {batch} trials), got {pos.shape}")
    pos = pos.reshape(batch, n, 3).copy()
    if np.any(pos[..., 2] < scenario.clearance):
        raise ValueError(f"starts: a UAV starts below ground_clearance{_plus_e(scenario)} "
                         f"({scenario.clearance} m; lowest z "
                         f"{float(pos[..., 2].min()):.6g} m)")
    return pos


def _plus_e(scenario: Scenario) -> str:
    """`` + tracking_margin`` in a message when the scenario has one."""
    return " + tracking_margin" if scenario.effective_margin > 0 else ""


def start_velocities(state: SwarmState, velocities, scenario: Scenario) -> SwarmState:
    """``state`` with the start ``velocities`` (checked: shape, ``v_max``), if given."""
    if velocities is None:
        return state
    batch, n = state.batch, state.n
    vel = checks.finite_array("velocities", velocities, (n, 3))
    if vel.size != batch * n * 3:
        raise ValueError(f"velocities must have shape ({batch}, {n}, 3) (one per UAV of "
                         f"each of the {batch} trials), got {vel.shape}")
    vel = vel.reshape(batch, n, 3).astype(float)
    prof = scenario.profile
    if prof.isotropic:
        fastest = float(np.linalg.norm(vel, axis=-1).max())
        if fastest > prof.v_xy * (1 + 1e-12):
            raise ValueError(f"velocities: a start speed of {fastest:.6g} m/s is over v_max "
                             f"= {prof.v_xy:g} m/s")
    elif not np.all(within_per_axis(vel, radius=prof.v_xy, low=-prof.v_down,
                                    high=prof.v_up)):
        raise ValueError(f"velocities: a start velocity is outside the vehicle's limits "
                         f"(horizontal {prof.v_xy:g}, climb {prof.v_up:g}, descent "
                         f"{prof.v_down:g} m/s)")
    return state.replace(vel=vel)
