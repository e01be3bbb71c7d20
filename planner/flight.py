"""Planned flight of one layout (docs/model.md §8): each trial's UAVs assigned to the slots
by minimum sum of squared distances (CAPT) and flown by the executor on the straight-line
reference of that assignment. :mod:`planner.plans` re-exports both functions.
"""

from __future__ import annotations

import time

import numpy as np

from planner.assign import min_sum_squares_assignment
from planner.model import checks
from planner.model.scenario import Scenario

__all__ = ["assign_slots", "fly_plan"]


def assign_slots(starts: np.ndarray, slots_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each trial's goals by minimum sum of squared distances (CAPT).

    ``method="auto"`` of :func:`planner.assign.min_sum_squares_assignment`: the dense solver
    below :data:`planner.assign.MULTISCALE_FROM_N` UAVs (bit-identical to before), the
    certified multiscale solver from there (N = 10 000 in seconds, not minutes).

    Parameters
    ----------
    starts : (trials, n, 3) float, m
    slots_world : (m, 3) float, m, ``m >= n``

    Returns
    -------
    goals : (trials, n, 3) float, m — UAV ``i``'s slot in trial ``b`` is ``goals[b, i]``
    assign_s : (trials,) float, s — wall time of each trial's assignment
    """
    goals = np.empty(starts.shape)
    assign_s = np.empty(len(starts))
    for b, p in enumerate(starts):  # one assignment problem per trial
        t0 = time.perf_counter()
        goals[b] = slots_world[min_sum_squares_assignment(p, slots_world, method="auto")]
        assign_s[b] = time.perf_counter() - t0
    return goals, assign_s


def fly_plan(scenario: Scenario, slots_world: np.ndarray, rngs: list[np.random.Generator], *,
             law=None, record: bool = False, horizon_s: float | None = None,
             n: int | None = None):
    """Planned flight of one layout over ``len(rngs)`` trials.

    Each trial draws its start positions from its own generator (as
    :func:`planner.executor.engine.run` would), its UAVs are assigned to the slots by minimum
    sum of squared distances (CAPT), and the executor flies them in planned mode with the
    same generators, handing the law the straight-line CAPT reference of the assignment
    (:func:`planner.executor.reference.straight_line_reference`, one synchronised time
    scaling per trial). The default law tracks it
    (:class:`planner.executor.tracking.TrackingLaw`, behind the safety filter); a law that
    does not read the reference (e.g. the hybrid) ignores it.

    Parameters
    ----------
    slots_world : (n, 3) float, m
    rngs : list of numpy.random.Generator — one per trial
    law : motion law, default ``TrackingLaw()``
    n : int, optional — UAVs per trial the caller expects; ``slots_world`` must then hold
        exactly ``n`` slots

    Every input is checked before any start is drawn (``ValueError`` naming it): the slots
    are finite, at least ``2 R_s`` apart and not below ``ground_clearance``.

    Returns
    -------
    result : RunResult
    assign_s : (trials,) float, s — wall time of each trial's assignment
    """
    from planner.executor.engine import run
    from planner.executor.reference import straight_line_reference
    from planner.executor.tracking import TrackingLaw

    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    slots_world = checks.finite_array("slots_world", slots_world, (3,))
    if slots_world.ndim != 2 or len(slots_world) == 0:
        raise ValueError(f"slots_world must be a non-empty (n, 3) array, got "
                         f"{slots_world.shape}")
    if n is not None and checks.count("n", n) != len(slots_world):
        raise ValueError(f"slots_world holds {len(slots_world)} slots for n = {n} UAVs "
                         "(one slot per UAV)")
    n = len(slots_world)
    if np.any(slots_world[:, 2] < scenario.ground_clearance):
        raise ValueError(f"slots_world: a slot lies below ground_clearance "
                         f"({scenario.ground_clearance} m; lowest z "
                         f"{float(slots_world[:, 2].min()):.6g} m)")
    checks.separated_points("slots_world", slots_world, 2 * scenario.safety_radius)
    if isinstance(rngs, np.random.Generator) or not isinstance(rngs, (list, tuple)) \
            or len(rngs) == 0:
        raise ValueError("rngs must be a non-empty list of numpy.random.Generator, one per "
                         "trial (planner.model.rng.trial_rngs)")
    rngs = [checks.generator(f"rngs[{k}]", g) for k, g in enumerate(rngs)]
    if law is not None and not callable(getattr(law, "bind", None)) \
            and not hasattr(law, "desired_velocity"):
        raise ValueError(f"law must be a motion law with bind(scenario), got {law!r}")
    checks.flag("record", record)
    if horizon_s is not None:
        checks.positive("horizon_s", horizon_s)
    from planner.resources import check_run

    check_run(len(rngs), n, scenario.arrive_steps if horizon_s is None
              else int(np.ceil(min(horizon_s / scenario.dt, 1e12))), record=record,
              force=True, trials_option="len(rngs) =", n_option="n =")
    starts = np.stack([scenario.sample_starts(n, g) for g in rngs])
    goals, assign_s = assign_slots(starts, slots_world)
    reference = straight_line_reference(scenario, starts, goals)
    result = run(scenario, n, rngs, law=TrackingLaw() if law is None else law, starts=starts,
                 slots=goals, record=record, horizon_s=horizon_s, reference=reference)
    return result, assign_s
