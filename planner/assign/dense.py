"""The dense sum-of-squares assignment (``scipy.optimize.linear_sum_assignment`` on the
``(n, m)`` matrix of squared distances), the per-UAV costs of an assignment and the CAPT
swap condition (:mod:`planner.assign`)."""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial.distance import cdist

from planner.assign.common import check_assignment, cost_matrix, point_array, starts_and_slots

__all__ = ["assignment_costs", "min_sum_squares_assignment_dense", "swap_violation"]


def min_sum_squares_assignment_dense(starts, slots) -> np.ndarray:
    """The assignment of least sum of squared start-to-slot distances, by
    ``linear_sum_assignment`` on the ``(n, m)`` matrix (``m >= n``): UAV ``i`` goes to slot
    ``assignment[i]``."""
    p, q, _, _ = starts_and_slots(starts, slots)
    rows, cols = linear_sum_assignment(cdist(p, q, "sqeuclidean"))
    out = np.empty(p.shape[0], dtype=np.int64)
    out[rows] = cols
    return out


def assignment_costs(cost, assignment) -> np.ndarray:
    """Per-UAV cost ``cost[i, assignment[i]]`` of an assignment.

    Parameters
    ----------
    cost : (n, m) array_like of float
    assignment : (n,) array_like of int, injective into ``range(m)``

    Returns
    -------
    (n,) ndarray of float
        Its maximum is the bottleneck value, its sum the total cost.
    """
    c = cost_matrix("cost", cost)
    a = check_assignment(assignment, *c.shape)
    return c[np.arange(c.shape[0]), a]


def swap_violation(starts, goals, *, chunk: int = 1024) -> float:
    """``max(0, -min_{i<j} (s_i - s_j) . (g_i - g_j))`` [m^2] over all pairs, in chunks of
    ``chunk`` rows (no ``(n, n)`` array): 0 when no swap of two goals lowers the sum of
    squares, the CAPT separation condition (module docstring)."""
    s = point_array("starts", starts)
    g = point_array("goals", goals)
    if s.shape != g.shape:
        raise ValueError(f"goals must have the shape of starts {s.shape}, got {g.shape}")
    chunk = int(chunk)
    if chunk < 1:
        raise ValueError(f"chunk must be >= 1, got {chunk}")
    worst = 0.0
    n = len(s)
    for lo in range(0, n, chunk):
        hi = min(lo + chunk, n)
        ds = s[lo:hi, None, :] - s[None, :, :]
        dg = g[lo:hi, None, :] - g[None, :, :]
        worst = max(worst, -float(np.min(np.einsum("abk,abk->ab", ds, dg))))
    return worst
