"""Bottleneck assignment (least largest cost): on an ``(n, m)`` cost matrix
(:func:`bottleneck_assignment`), and without one (:class:`LevelGraph`, integer costs of the
distance from a k-d tree, and the certified distance bound
:func:`bottleneck_distance_lower_bound` its search starts from)."""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import maximum_bipartite_matching
from scipy.spatial import cKDTree

from planner.assign.common import SPARSE_K, check_whole, cost_matrix, nearest_k, starts_and_slots

__all__ = ["LevelGraph", "WorkBudgetExceeded", "bottleneck_assignment",
           "bottleneck_distance_lower_bound"]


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
    c = cost_matrix("cost", cost)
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


class WorkBudgetExceeded(RuntimeError):
    """A sparse computation would pass its work budget (a count of listed pairs, never a
    wall-clock time); the caller reports what it has proven so far."""


def _directions(count: int) -> np.ndarray:
    """``count`` unit vectors spread over a hemisphere (Fibonacci lattice), ``(count, 3)``;
    with their negatives they cover the sphere. Deterministic."""
    k = np.arange(count) + 0.5
    z = k / count  # (0, 1): upper hemisphere
    phi = np.pi * (3.0 - np.sqrt(5.0)) * k
    r = np.sqrt(1.0 - z * z)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def bottleneck_distance_lower_bound(starts, slots, *, directions: int = 256,
                                    chunk: int = 32) -> tuple[float, np.ndarray]:
    """Certified lower bound on the Euclidean bottleneck ``r* = min_a max_i |p_i -
    q_a(i)|`` (distinct slots, ``m >= n``) without an ``(n, m)`` matrix.

    The largest of three Hall-type bounds, each true of *every* assignment:

    - **nearest slot:** UAV ``i`` flies at least to its nearest slot, ``r* >= max_i min_j
      |p_i - q_j|`` (k-d tree);
    - **nearest UAV** (``m == n`` only, every slot filled): ``r* >= max_j min_i |p_i -
      q_j|``;
    - **half-spaces:** for a unit vector ``e`` let ``a_1 >= a_2 >= ...`` be the UAVs'
      projections ``e . p`` and ``b_1 >= b_2 >= ...`` the slots'. The ``k`` UAVs of largest
      projection need ``k`` distinct slots, and a slot within ``r`` of a UAV projecting to
      ``>= a_k`` projects to ``>= a_k - r`` (projection is 1-Lipschitz), so at least ``k``
      slots project there: ``b_k >= a_k - r*``, i.e. ``r* >= max_k (a_k - b_k)``. This is
      Hall's condition on the UAVs of one half-space; it is checked for ``directions``
      vectors of a Fibonacci hemisphere and their negatives.

    Parameters
    ----------
    starts : (n, d) array_like of float, m
    slots : (m, d) array_like of float, m, ``m >= n``
    directions : int, >= 0 -- half-space directions per sign (3-D only; ``0``: none)
    chunk : int, >= 1 -- directions projected at once (memory ``~ 16 (n + m) chunk`` bytes)

    Returns
    -------
    bound : float, m
        ``<= r*`` (lowered by ``1e-9`` of the coordinates' scale against rounding).
    nearest : (n,) ndarray of float, m
        Each UAV's distance to its nearest slot.
    """
    p, q, n, m = starts_and_slots(starts, slots)
    check_whole("directions", directions, 0)
    chunk = int(chunk)
    if chunk < 1:
        raise ValueError(f"chunk must be >= 1, got {chunk}")
    nearest = cKDTree(q).query(p, k=1)[0].reshape(n)
    bound = float(nearest.max())
    if m == n:
        bound = max(bound, float(cKDTree(p).query(q, k=1)[0].max()))
    if directions and p.shape[1] == 3:
        e = _directions(int(directions))
        for lo in range(0, len(e), chunk):
            block = e[lo:lo + chunk].T
            a = np.sort(p @ block, axis=0)  # ascending, (n, c)
            b = np.sort(q @ block, axis=0)  # (m, c)
            bound = max(bound, float(np.max(a[::-1] - b[::-1][:n])),  # top k of +e
                        float(np.max(b[:n] - a)))  # top k of -e
    scale = max(float(np.abs(p).max()), float(np.abs(q).max()), 1.0)
    return max(bound - 1e-9 * scale, 0.0), nearest


class LevelGraph:
    """UAV-slot pairs with integer costs ``cost(|p_i - q_j|)`` (nondecreasing in the
    distance) generated lazily from a k-d tree: the exact maximum matching of ``{cost <=
    level}`` and the exact bottleneck assignment without an ``(n, m)`` matrix.

    Every UAV starts with its ``k`` nearest slots; pairs are added only where the certificate
    below finds them missing.

    **Certified maximum matching** (:meth:`matching`). Hopcroft--Karp on the listed pairs with
    ``cost <= level`` gives a maximum matching ``M`` of that subgraph. Let ``S`` be the UAVs
    reachable from the unmatched ones by alternating paths and ``T`` the slots reached
    (all matched, to UAVs of ``S``, else ``M`` had an augmenting path). One k-d tree query
    over the slots *outside* ``T`` gives each UAV of ``S`` its nearest outside slots: if
    none costs ``<= level``, ``M`` is maximum over all pairs -- an augmenting path of the
    full graph starts in ``S`` and can leave ``S + T`` only along a pair from ``S`` to a
    slot outside ``T`` (a slot of ``T`` leads back into ``S`` along ``M``), and there is none
    (Berge); when ``M`` does not cover every UAV, ``S`` is then a Hall violator
    (``|N(S)| = |T| < |S|``). Otherwise those pairs are added and Hopcroft--Karp runs
    again; the graph only grows, so this ends.
    """

    def __init__(self, starts, slots, cost, *, k: int = SPARSE_K,
                 max_work: int | None = None):

        self.max_work = None if max_work is None else int(max_work)
        self.work = 0  # pairs handed to Hopcroft--Karp, summed over its runs
        self.p, self.q = np.asarray(starts, float), np.asarray(slots, float)
        self.n, self.m = len(self.p), len(self.q)
        self.cost_fn = cost
        self.tree = cKDTree(self.q)
        kk = max(1, min(int(k), self.m))
        d, j = nearest_k(self.tree, self.p, kk, self.m)
        self.nearest = np.asarray(cost(d[:, 0]), dtype=np.int64)  # cheapest slot per UAV
        self.rows = np.repeat(np.arange(self.n), kk)
        self.cols = j.ravel()
        self.cost = np.asarray(cost(d.ravel()), dtype=np.int64)
        self.completions = 0  # pairs added by the certificate

    def _add(self, rows: np.ndarray, cols: np.ndarray) -> None:
        key = np.unique(np.concatenate([self.rows * self.m + self.cols, rows * self.m + cols]))
        self.rows, self.cols = key // self.m, key % self.m
        dist = np.linalg.norm(self.p[self.rows] - self.q[self.cols], axis=1)
        self.cost = np.asarray(self.cost_fn(dist), dtype=np.int64)
        self.completions += len(rows)

    def _graph(self, level: int):
        keep = self.cost <= level
        return csr_matrix((np.ones(int(keep.sum()), dtype=np.int8),
                           (self.rows[keep], self.cols[keep])), shape=(self.n, self.m))

    def matching(self, level: int) -> np.ndarray:
        """A maximum matching of ``{(i, j) : cost_ij <= level}`` over *all* pairs:
        ``match[i]`` = slot or -1 (class docstring: the certificate)."""
        while True:
            self.work += len(self.rows)
            if self.max_work is not None and self.work > self.max_work:
                raise WorkBudgetExceeded(f"more than {self.max_work} pairs handed to "
                                         "Hopcroft--Karp")
            g = self._graph(level)
            match = maximum_bipartite_matching(g, perm_type="column")
            free = np.flatnonzero(match < 0)
            if len(free) == 0:
                return match
            owner = np.full(self.m, -1, dtype=np.int64)
            owner[match[match >= 0]] = np.flatnonzero(match >= 0)
            seen_r = np.zeros(self.n, bool)
            seen_c = np.zeros(self.m, bool)
            seen_r[free] = True
            frontier = free
            while len(frontier):
                cols = np.unique(g[frontier].indices)
                cols = cols[~seen_c[cols]]
                seen_c[cols] = True
                nxt = owner[cols]
                nxt = nxt[nxt >= 0]
                nxt = nxt[~seen_r[nxt]]
                seen_r[nxt] = True
                frontier = nxt
            reach = np.flatnonzero(seen_r)
            outside = np.flatnonzero(~seen_c)
            if len(outside) == 0:
                return match
            kk = min(64, len(outside))
            d, j = nearest_k(cKDTree(self.q[outside]), self.p[reach], kk, len(outside))
            leave = np.asarray(self.cost_fn(d.ravel()), dtype=np.int64).reshape(d.shape) <= level
            if not np.any(leave):
                return match
            r_add = np.repeat(reach, kk).reshape(d.shape)[leave]
            self._add(r_add, outside[j[leave]])

    def matching_size(self, level: int) -> int:
        """Size of a maximum matching of ``{cost <= level}`` over all pairs (exact)."""
        return int(np.sum(self.matching(level) >= 0))

    def bottleneck(self, lower: int | None = None) -> tuple[np.ndarray, int]:
        """The bottleneck assignment: the least ``level`` whose graph has a matching
        covering every UAV (binary search over the integers from ``max_i`` of each UAV's
        cheapest slot, or from ``lower`` if larger -- a proven lower bound on the value,
        e.g. :func:`bottleneck_distance_lower_bound` -- each test :meth:`matching`, so
        exact), and among the assignments on the listed pairs within it one of least total
        cost (``min_weight_full_bipartite_matching``). Raises :class:`WorkBudgetExceeded`
        once the pairs handed to Hopcroft--Karp, summed over its runs, pass ``max_work``
        (a count of work, never a wall-clock time)."""
        from scipy.sparse.csgraph import min_weight_full_bipartite_matching

        base = max(int(self.nearest.max()), -1 if lower is None else int(lower))
        lo = hi = base
        while self.matching_size(hi) < self.n:  # gallop up to a feasible level
            lo = hi + 1
            hi = lo + 2 * (hi - base) + 1
        while lo < hi:
            mid = (lo + hi) // 2
            if self.matching_size(mid) == self.n:
                hi = mid
            else:
                lo = mid + 1
        keep = self.cost <= lo
        g = csr_matrix(((self.cost[keep] + 1).astype(float),
                        (self.rows[keep], self.cols[keep])), shape=(self.n, self.m))
        r_ind, c_ind = min_weight_full_bipartite_matching(g)
        assignment = np.empty(self.n, dtype=np.int64)
        assignment[r_ind] = c_ind
        return assignment, lo
