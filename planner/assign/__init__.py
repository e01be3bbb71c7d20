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

The modules, by job:

- :mod:`planner.assign.sum_squares` -- :func:`min_sum_squares_assignment`, the choice among
  the sum-of-squares solvers;
- :mod:`planner.assign.dense` -- the dense solver, per-UAV costs, the CAPT swap condition;
- :mod:`planner.assign.sparse` and :mod:`planner.assign.multiscale` -- the certified
  solvers without an ``(n, m)`` matrix, on the compiled auction of
  :mod:`planner.assign.auction`;
- :mod:`planner.assign.bottleneck` -- the bottleneck assignment, dense and on a k-d tree
  (:class:`LevelGraph`);
- :mod:`planner.assign.common` -- input checks and the dense-or-sparse choice of the bounds
  (:data:`DENSE_MAX_PAIRS`).
"""

from __future__ import annotations

from planner.assign.auction import SPARSE_GAP_REL
from planner.assign.bottleneck import (LevelGraph, WorkBudgetExceeded, bottleneck_assignment,
                                       bottleneck_distance_lower_bound)
from planner.assign.common import DENSE_MAX_PAIRS, SPARSE_K, check_assignment, use_sparse
from planner.assign.dense import (assignment_costs, min_sum_squares_assignment_dense,
                                  swap_violation)
from planner.assign.multiscale import (MULTISCALE_COARSEST, MULTISCALE_EPS0, MULTISCALE_FROM_N,
                                       MULTISCALE_K, MULTISCALE_RATIO,
                                       min_sum_squares_assignment_multiscale)
from planner.assign.sparse import min_sum_squares_assignment_sparse
from planner.assign.sum_squares import min_sum_squares_assignment

__all__ = [
    "LevelGraph",
    "WorkBudgetExceeded",
    "assignment_costs",
    "bottleneck_assignment",
    "bottleneck_distance_lower_bound",
    "check_assignment",
    "min_sum_squares_assignment",
    "min_sum_squares_assignment_dense",
    "min_sum_squares_assignment_multiscale",
    "min_sum_squares_assignment_sparse",
    "swap_violation",
]
