"""The choice among the sum-of-squares solvers (:func:`min_sum_squares_assignment`): dense,
sparse or multiscale."""

from __future__ import annotations

import numpy as np

from planner.assign.common import starts_and_slots, use_sparse
from planner.assign.dense import min_sum_squares_assignment_dense
from planner.assign.multiscale import (MULTISCALE_FROM_N,
                                       min_sum_squares_assignment_multiscale)
from planner.assign.sparse import min_sum_squares_assignment_sparse

__all__ = ["min_sum_squares_assignment"]


def min_sum_squares_assignment(starts, slots, *, method: str = "dense") -> np.ndarray:
    """Assignment minimising the sum of squared start-to-slot distances.

    Parameters
    ----------
    starts : (n, d) array_like of float, m
        UAV positions.
    slots : (m, d) array_like of float, m, with ``m >= n``
        Slot positions; ``m - n`` slots stay empty.
    method : ``"dense"`` (default), ``"sparse"``, ``"multiscale"`` or ``"auto"``
        ``"dense"``: :func:`min_sum_squares_assignment_dense` (``linear_sum_assignment``
        on the ``(n, m)`` matrix). ``"sparse"``: :func:`min_sum_squares_assignment_sparse`
        (certified optimal to within :data:`planner.assign.SPARSE_GAP_REL` of the cost,
        else the dense solver). ``"multiscale"``:
        :func:`min_sum_squares_assignment_multiscale` (the same certificate; coarse-to-fine
        prices). ``"auto"``: multiscale when ``n == m >=`` :data:`MULTISCALE_FROM_N`, else
        sparse above :data:`planner.assign.DENSE_MAX_PAIRS` pairs ``n m``, else dense.
        Measured on the scaled engagement (hex slots, starts of seed 0, one core): dense 8 s
        and multiscale 0.7 s at n = 3000; dense about 300 s and multiscale about 5 s at
        n = 10 000 (no ``(n, m)`` matrix). The plain sparse solver is not faster than dense
        there (85 s against 16 s at n = 3000 once measured: its k-nearest graph needs
        ``k = 512``).

    Returns
    -------
    (n,) ndarray of int
        UAV ``i`` goes to slot ``assignment[i]``.
    """
    p, q, n, m = starts_and_slots(starts, slots)
    if method == "multiscale" or (method == "auto" and n == m >= MULTISCALE_FROM_N):
        return min_sum_squares_assignment_multiscale(p, q)
    if use_sparse(method, n, m):
        return min_sum_squares_assignment_sparse(p, q)
    return min_sum_squares_assignment_dense(p, q)
