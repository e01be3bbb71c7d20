"""Assignment of UAVs to barrier slots (docs/model.md §8, "assignment").

Two rules, both on an ``(n, m)`` cost matrix with ``n <= m`` (every UAV gets a distinct slot;
extra slots stay empty):

- **min sum of squares** -- ``scipy.optimize.linear_sum_assignment`` on squared distances.
  With straight-line paths this is the CAPT assignment (Turpin, Michael & Kumar, "CAPT:
  Concurrent assignment and planning of trajectories for multiple robots", IJRR 2014), whose
  paths keep a separation condition when starts and goals are well spaced: optimality
  against swapping two goals gives ``(s_i - s_j) . (g_i - g_j) >= 0``, so on synchronised
  lines ``p_i = s_i + beta (g_i - s_i)`` a pair stays at least ``A B / sqrt(A^2 + B^2) >=
  min(A, B) / sqrt 2`` apart (``A``, ``B`` its start and goal distances;
  :mod:`planner.executor.reference` flies such lines).
- **bottleneck** -- minimise the largest cost (e.g. the deployment makespan): binary search
  over the sorted distinct cost values for the smallest threshold ``c`` whose bipartite graph
  ``{(i, j) : cost[i, j] <= c}`` has a matching saturating every row
  (``scipy.sparse.csgraph.maximum_bipartite_matching``, Hopcroft--Karp). Among the
  bottleneck-optimal assignments the one of least total cost is returned (a second
  ``linear_sum_assignment`` with the entries above ``c`` forbidden).

An assignment is an ``(n,)`` int array: UAV ``i`` flies to slot ``assignment[i]``.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import maximum_bipartite_matching
from scipy.spatial.distance import cdist

__all__ = [
    "min_sum_squares_assignment",
    "bottleneck_assignment",
    "assignment_costs",
    "check_assignment",
]


def _cost_matrix(name: str, cost) -> np.ndarray:
    """Validate an ``(n, m)`` finite cost matrix with ``1 <= n <= m``."""
    try:
        c = np.asarray(cost, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a numeric (n, m) array") from None
    if c.ndim != 2:
        raise ValueError(f"{name} must be a 2-D (n, m) array, got shape {c.shape}")
    n, m = c.shape
    if n == 0:
        raise ValueError(f"{name} must have at least one row (UAV), got shape {c.shape}")
    if n > m:
        raise ValueError(f"{name} has more rows (UAVs, {n}) than columns (slots, {m}): "
                         "every UAV needs a distinct slot")
    if not np.all(np.isfinite(c)):
        raise ValueError(f"{name} contains NaN or inf")
    return c


def _points(name: str, value) -> np.ndarray:
    try:
        p = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a numeric (n, d) array") from None
    if p.ndim != 2 or p.shape[0] == 0:
        raise ValueError(f"{name} must be a non-empty (n, d) array, got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{name} contains NaN or inf")
    return p


def check_assignment(assignment, n: int, m: int) -> np.ndarray:
    """Return ``assignment`` as an ``(n,)`` int array after checking it is injective into
    ``range(m)``; ``ValueError`` naming ``assignment`` otherwise."""
    a = np.asarray(assignment)
    if a.shape != (n,) or not np.issubdtype(a.dtype, np.integer):
        raise ValueError(f"assignment must be an ({n},) int array, got {a.dtype} {a.shape}")
    if np.any(a < 0) or np.any(a >= m):
        raise ValueError(f"assignment entries must lie in [0, {m})")
    if len(np.unique(a)) != n:
        raise ValueError("assignment must give every UAV a distinct slot")
    return a.astype(np.int64)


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
    c = _cost_matrix("cost", cost)
    a = check_assignment(assignment, *c.shape)
    return c[np.arange(c.shape[0]), a]


def min_sum_squares_assignment(starts, slots) -> np.ndarray:
    """Assignment minimising the sum of squared start-to-slot distances.

    Parameters
    ----------
    starts : (n, d) array_like of float, m
        UAV positions.
    slots : (m, d) array_like of float, m, with ``m >= n``
        Slot positions; ``m - n`` slots stay empty.

    Returns
    -------
    (n,) ndarray of int
        UAV ``i`` goes to slot ``assignment[i]``.
    """
    p = _points("starts", starts)
    q = _points("slots", slots)
    if p.shape[1] != q.shape[1]:
        raise ValueError(f"starts and slots must have the same dimension, got {p.shape[1]} "
                         f"and {q.shape[1]}")
    if q.shape[0] < p.shape[0]:
        raise ValueError(f"slots ({q.shape[0]}) must number at least the UAVs ({p.shape[0]})")
    rows, cols = linear_sum_assignment(cdist(p, q, "sqeuclidean"))
    out = np.empty(p.shape[0], dtype=np.int64)
    out[rows] = cols
    return out


def _saturating_matching(mask: np.ndarray) -> np.ndarray | None:
    """A matching of ``mask`` (n, m) covering every row, or ``None`` if none exists."""
    match = maximum_bipartite_matching(csr_matrix(mask), perm_type="column")
    return match if np.all(match >= 0) else None


def bottleneck_assignment(cost) -> tuple[np.ndarray, float]:
    """Assignment minimising the largest cost, ties broken by least total cost.

    Binary search over the sorted distinct entries of ``cost`` for the smallest threshold
    ``c*`` such that the graph ``cost <= c*`` has a matching saturating every row
    (feasibility is monotone in the threshold; Hopcroft--Karp via
    ``scipy.sparse.csgraph.maximum_bipartite_matching``). ``c*`` is the bottleneck value
    ``min_assignments max_i cost[i, a(i)]``. Then ``linear_sum_assignment`` on ``cost`` with
    every entry above ``c*`` forbidden returns, among the bottleneck-optimal assignments,
    one of least ``sum_i cost[i, a(i)]``.

    Parameters
    ----------
    cost : (n, m) array_like of float, ``n <= m``, finite
        ``cost[i, j]`` of sending UAV ``i`` to slot ``j`` (e.g. minimum arrival time, s).

    Returns
    -------
    assignment : (n,) ndarray of int
        UAV ``i`` goes to slot ``assignment[i]`` (distinct slots).
    value : float
        The bottleneck value ``c*``, an entry of ``cost`` (so compared exactly).
    """
    c = _cost_matrix("cost", cost)
    values = np.unique(c)
    lo, hi = 0, len(values) - 1  # the largest value always admits a matching (n <= m)
    while lo < hi:
        mid = (lo + hi) // 2
        if _saturating_matching(c <= values[mid]) is not None:
            hi = mid
        else:
            lo = mid + 1
    threshold = float(values[lo])
    restricted = np.where(c <= threshold, c, np.inf)
    rows, cols = linear_sum_assignment(restricted)
    assignment = np.empty(c.shape[0], dtype=np.int64)
    assignment[rows] = cols
    achieved = float(np.max(c[np.arange(c.shape[0]), assignment]))
    if achieved != threshold:  # cannot happen: every allowed entry is <= threshold, one equals it
        raise RuntimeError(f"bottleneck assignment inconsistent: {achieved} != {threshold}")
    return assignment, threshold
