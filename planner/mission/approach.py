"""Return points: where each UAV ends its return, over its own pad (docs/model.md §12).

The return flies from the slots to one point over every pad and the landing descends
vertically from there. A UAV that has reached its point waits there, at rest, until every
other UAV has reached its own; the safety filter never lets another UAV pass it closer than
``d_safe + 2E``. So if the straight line of some UAV ``i`` (from its slot to its point)
passes within that distance of another UAV's point, and that UAV is already there, ``i`` is
held short of its own point for ever: the filter guarantees separation, not progress.

The points are therefore chosen so that no UAV's return line passes closer than
:func:`approach_clearance` to any other UAV's point: every point starts at its takeoff point
(``pads + (0, 0, h + layer dh)``), and while some line ``i`` passes too close to a point
``j``, the UAV whose lift resolves it is raised by :data:`LIFT_STEP_M`: ``i`` when the line
comes closest in its half nearer its own point (raising that end lifts the line over ``j``:
the UAV approaches its pad over the neighbour from above), else ``j``; where two lines each
pass too close to the other's point, only the UAV with the longer horizontal return (then
the higher index) is raised. The result is the
lift of every point above its takeoff point, ``0`` where the takeoff point is already clear
(then the return is the one of the takeoff points, unchanged). With these points a UAV at
rest on its point is never in another's way; the landings from them are vertical over pads
more than ``d_safe + 2E`` apart, so they are safe whatever their timing.
"""

from __future__ import annotations

import numpy as np

__all__ = ["return_lift", "approach_clearance", "segment_point_distances", "LIFT_STEP_M",
           "MAX_LIFT_ROUNDS"]

#: [m] a return point is raised by this much at a time
LIFT_STEP_M = 0.5
#: rounds of raising before a launch site is refused (each round raises every UAV with a
#: conflict once)
MAX_LIFT_ROUNDS = 200


def approach_clearance(scenario) -> float:
    """[m] The least distance from a UAV's return line to another UAV's return point:
    ``d_safe + 2E`` (the pair distance the filter keeps) plus twice the filter's margin, the
    same clearance as two pads' (:func:`planner.mission.pads.least_spacing`)."""
    from planner.mission.pads import least_spacing

    return least_spacing(scenario)


def segment_point_distances(starts, ends, points) -> tuple[np.ndarray, np.ndarray]:
    """``(d, lam)`` ``(n, m)``: the distance from segment ``i`` (``starts[i]`` to
    ``ends[i]``) to ``points[j]``, and where on the segment it is closest (``0`` at its
    start, ``1`` at its end)."""
    a = np.asarray(starts, dtype=float)[:, None, :]
    u = np.asarray(ends, dtype=float)[:, None, :] - a
    w = np.asarray(points, dtype=float)[None, :, :] - a
    uu = np.sum(u * u, axis=-1)
    lam = np.where(uu > 0, np.sum(w * u, axis=-1) / np.where(uu > 0, uu, 1.0), 0.0)
    lam = np.clip(lam, 0.0, 1.0)
    d = np.linalg.norm(w - lam[..., None] * u, axis=-1)
    return d, lam


def return_lift(slots, takeoff_points, clearance: float) -> np.ndarray:
    """``(n,)`` [m] the lift of every UAV's return point above its takeoff point (module
    docstring): after it, segment ``slots[i] -> point[i]`` keeps ``>= clearance`` from every
    ``point[j]``, ``j != i``. ``ValueError`` naming the launch pads if raising does not
    resolve every conflict within :data:`MAX_LIFT_ROUNDS` rounds."""
    slots = np.asarray(slots, dtype=float)
    top = np.asarray(takeoff_points, dtype=float)
    n = len(top)
    lift = np.zeros(n)
    if n < 2:
        return lift
    reach = np.linalg.norm(top[:, :2] - slots[:, :2], axis=1)
    index = np.arange(n)
    for _ in range(MAX_LIFT_ROUNDS):
        points = top.copy()
        points[:, 2] += lift
        d, lam = segment_point_distances(slots, points, points)
        np.fill_diagonal(d, np.inf)
        bad = d < clearance
        if not bad.any():
            return lift
        near = bad & (lam >= 0.5)  # closest in the half nearer the line's own point
        both = near & near.T  # each line near the other's point: only the longer rises
        near &= ~both | (reach[:, None] > reach[None, :]) | (
            (reach[:, None] == reach[None, :]) & (index[:, None] > index[None, :]))
        raise_i = np.any(near, axis=1)
        raise_j = np.any(bad & (lam < 0.5), axis=0)
        lift[raise_i | raise_j] += LIFT_STEP_M
    raise ValueError(f"--launch: the pads leave no return approach clear of the others' "
                     f"return points by {clearance:g} m (d_safe + 2E) after "
                     f"{MAX_LIFT_ROUNDS} raises of {LIFT_STEP_M:g} m: lay the pads wider")
