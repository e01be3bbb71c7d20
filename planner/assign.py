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
from scipy.spatial import cKDTree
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


# ------------------------------------------------------------ sparse candidate graphs (N >> 1000)
#: Above this many UAV-slot pairs (``n * m``, n = 5000) the ``"auto"`` method of the makespan
#: and coverage-time bounds uses the sparse candidate graph (:class:`LevelGraph`), where the
#: dense path's ``(n, m)`` float and int matrices pass 400 MB. At or below it the dense path
#: runs, unchanged, so results for every existing N are bit-identical. Measured on the
#: scaled engagement (hex slots, one loaded core): rest makespan dense 0.51 s / sparse 0.45 s
#: at n = 1000, sparse 46 s at n = 3000 (the certificate then lists ~1e6 pairs), so the
#: sparse path is the memory-safe one, not yet the fast one. Dense ``linear_sum_assignment``
#: takes 0.36 s at n = 1000, 16 s at 3000, 239 s at 10 000 (0.9 GB); the sparse
#: sum-of-squares solver (:func:`min_sum_squares_assignment_sparse`) is called explicitly.
DENSE_MAX_PAIRS = 25_000_000
#: Nearest slots per UAV in the first candidate graph (doubled while it has no full matching).
SPARSE_K = 16


def _method(method: str) -> str:
    if method not in ("auto", "dense", "sparse"):
        raise ValueError(f"method must be 'auto', 'dense' or 'sparse', got {method!r}")
    return method


def _use_sparse(method: str, n: int, m: int) -> bool:
    return _method(method) == "sparse" or (method == "auto" and n * m > DENSE_MAX_PAIRS)


def _knn(tree, starts: np.ndarray, k: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """``(dist, idx)`` ``(n, k)`` of the ``k`` nearest slots of every start (``k <= m``)."""
    d, j = tree.query(starts, k=k)
    return d.reshape(len(starts), k), j.reshape(len(starts), k).astype(np.int64)


def _auction(cols: np.ndarray, cost: np.ndarray, m: int, eps_final: float,
             max_rounds: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Forward auction with epsilon scaling (Bertsekas 1988) on a padded candidate graph:
    ``cols``, ``cost`` ``(n, K)`` (padding: cost ``inf``). Jacobi bidding, vectorised: each
    round every unassigned UAV bids for its best slot ``j1`` (least ``c + price``), raising
    the price by its margin over the second best plus ``eps``; each slot takes its highest
    bid. Ends with every UAV assigned and ``eps_final``-complementary slackness
    (``c_i,a(i) + p_a(i) <= min_j (c_ij + p_j) + eps``). ``None`` if ``max_rounds`` is spent
    (without a full matching on the graph the prices climb forever)."""
    n, K = cost.shape
    finite = cost[np.isfinite(cost)]
    scale = max(float(finite.max() - finite.min()) if len(finite) else 1.0, eps_final)
    price = np.zeros(m)
    eps = max(scale / 4.0, eps_final)
    rounds = 0
    while True:
        owner = np.full(m, -1, dtype=np.int64)
        assign = np.full(n, -1, dtype=np.int64)
        todo = np.arange(n)
        while len(todo):
            rounds += 1
            if rounds > max_rounds:
                return None
            vals = cost[todo] + price[cols[todo]]
            if K >= 2:
                two = np.argpartition(vals, 1, axis=1)[:, :2]
                v = np.take_along_axis(vals, two, axis=1)
                swap = v[:, 1] < v[:, 0]
                two[swap] = two[swap][:, ::-1]
                v[swap] = v[swap][:, ::-1]
                b1, v1, v2 = two[:, 0], v[:, 0], v[:, 1]
            else:
                b1, v1 = np.zeros(len(todo), dtype=np.int64), vals[:, 0]
                v2 = np.full(len(todo), np.inf)
            v2 = np.where(np.isfinite(v2), v2, v1 + scale)
            j1 = cols[todo, b1]
            bid = price[j1] + (v2 - v1) + eps
            order = np.lexsort((-bid, j1))
            j_sorted = j1[order]
            first = np.ones(len(order), bool)
            first[1:] = j_sorted[1:] != j_sorted[:-1]
            win = order[first]
            jw, iw = j1[win], todo[win]
            prev = owner[jw]
            assign[prev[prev >= 0]] = -1
            owner[jw] = iw
            assign[iw] = jw
            price[jw] = bid[win]
            todo = np.flatnonzero(assign < 0)
        if eps <= eps_final:
            return assign, price
        eps = max(eps / 8.0, eps_final)


def min_sum_squares_assignment_sparse(starts, slots, *, k: int = SPARSE_K,
                                      info: dict | None = None) -> np.ndarray:
    """:func:`min_sum_squares_assignment` without an ``(n, m)`` matrix, with a certificate
    of optimality from LP duality (the gap is computed, not assumed).

    1. Candidate graph: the ``k`` nearest slots of every UAV and the ``k`` nearest UAVs of
       every slot (``scipy.spatial.cKDTree``); ``k`` doubles while it has no matching
       covering every UAV (at ``k >= n`` the dense solver runs instead).
    2. An auction with epsilon scaling (:func:`_auction`, vectorised) assigns on the graph;
       its prices ``w >= 0`` are the slot potentials.
    3. Every pair is checked at once: ``c_ij + w_j = |(p_i, 0) - (q_j, sqrt w_j)|^2`` is a
       squared distance one dimension up, so one k-d tree query over the lifted slots gives
       ``u_i = min_j (c_ij + w_j)`` over *all* slots exactly. Then ``(u, w)`` is feasible for
       the dual of the assignment LP (``u_i - w_j <= c_ij``, ``w >= 0``), so by weak duality
       every assignment costs at least ``D = sum u - sum w``; the result costs ``P``, so it
       is optimal to within the computed gap ``P - D``. A UAV whose lifted nearest slots
       are off its list gets them added, and 2--3 repeat (the graph only grows).
    4. Accepted when ``P - D <= 1e-9 P`` (the auction's last ``eps`` is ``1e-12`` of the
       cost range, so the gap is at most about ``n eps``; on random instances the result is
       the dense optimum). Otherwise the dense solver runs.

    ``info`` (a dict), if given, receives ``k``, ``edges``, ``rounds`` (auctions), ``gap``
    (``P - D`` [m^2], the certified suboptimality bound) and ``fallback`` (``False`` or why
    the dense solver ran).
    """
    from scipy.spatial import cKDTree

    p = _points("starts", starts)
    q = _points("slots", slots)
    if p.shape[1] != q.shape[1]:
        raise ValueError(f"starts and slots must have the same dimension, got {p.shape[1]} "
                         f"and {q.shape[1]}")
    n, m = len(p), len(q)
    if m < n:
        raise ValueError(f"slots ({m}) must number at least the UAVs ({n})")
    k = int(k)
    if k < 1:
        raise ValueError(f"k must be >= 1, got {k}")
    info = {} if info is None else info
    info.update(fallback=False, rounds=0, gap=0.0)

    def dense(why: str) -> np.ndarray:
        info.update(fallback=why, edges=n * m)
        return min_sum_squares_assignment(p, q)

    img = _gaussian_map(p, q)
    tree_q, tree_p = cKDTree(q), cKDTree(img)
    while True:
        if k >= n:
            return dense("k reached n")
        _, j = _knn(tree_q, img, k, m)
        _, i = _knn(tree_p, q, k, n)
        rows = np.concatenate([np.repeat(np.arange(n), k), i.ravel()])
        cols = np.concatenate([j.ravel(), np.repeat(np.arange(m), k)])
        if _has_full_matching(rows, cols, n, m):
            break
        k *= 2
    info["k"] = k
    extra = min(4, m)
    while True:
        info["rounds"] += 1
        key = np.unique(rows * m + cols)
        rows, cols = key // m, key % m
        counts = np.bincount(rows, minlength=n)
        width = int(counts.max())
        pos = np.arange(len(rows)) - np.repeat(np.cumsum(counts) - counts, counts)
        pc = np.zeros((n, width), dtype=np.int64)
        pcost = np.full((n, width), np.inf)
        pc[rows, pos] = cols
        pcost[rows, pos] = np.sum((p[rows] - q[cols]) ** 2, axis=1)
        fin = pcost[np.isfinite(pcost)]
        eps = 1e-12 * max(float(fin.max() - fin.min()), 1e-300)
        res = _auction(pc, pcost, m, eps, max_rounds=200 * n + 10_000)
        if res is None:
            return dense("auction rounds exhausted")
        assignment, w = res
        empty = np.ones(m, bool)
        empty[assignment] = False
        w[empty] = 0.0  # an empty slot's price only lowers the dual bound; u is recomputed
        lifted = cKDTree(np.column_stack([q, np.sqrt(w)]))
        d, jj = _knn(lifted, np.column_stack([p, np.zeros(n)]), extra, m)
        u = d[:, 0] ** 2
        mine = np.sum((p - q[assignment]) ** 2, axis=1)
        primal = float(np.sum(mine))
        gap = primal - (float(np.sum(u)) - float(np.sum(w)))
        bad_rows = np.flatnonzero(u < mine + w[assignment] - 2 * eps)
        add = np.empty(0, dtype=np.int64)
        if len(bad_rows):
            new = (bad_rows[:, None] * m + jj[bad_rows]).ravel()
            add = np.setdiff1d(new, key)
        if len(add) == 0:
            info.update(edges=len(rows), gap=gap)
            if gap <= 1e-9 * max(primal, 1e-300):
                return assignment
            return dense(f"duality gap {gap:.3g} m^2 too large")
        rows = np.concatenate([rows, add // m])
        cols = np.concatenate([cols, add % m])


def _gaussian_map(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Images of ``p`` under the optimal transport map between Gaussians with the means and
    covariances of ``p`` and ``q`` (``T(x) = mu_q + A (x - mu_p)``, ``A = C_q^(1/2)
    (C_q^(1/2) C_p C_q^(1/2))^(-1/2) C_q^(1/2)``): a guess at where the sum-of-squares
    assignment sends each UAV, used only to pick candidate slots (the certificate makes the
    result exact whatever the guess)."""
    def msqrt(c, inverse=False):
        lam, vec = np.linalg.eigh(c)
        lam = np.clip(lam, 0.0, None)
        if inverse:
            keep = lam > 1e-12 * max(float(lam.max()), 1e-300)
            lam = np.where(keep, 1.0 / np.sqrt(np.where(keep, lam, 1.0)), 0.0)
        else:
            lam = np.sqrt(lam)
        return (vec * lam) @ vec.T

    if len(p) < 2 or len(q) < 2:
        return p.copy()
    cp_, cq = np.atleast_2d(np.cov(p.T)), np.atleast_2d(np.cov(q.T))
    h = msqrt(cq)
    a = h @ msqrt(h @ cp_ @ h, inverse=True) @ h
    return q.mean(axis=0) + (p - p.mean(axis=0)) @ a.T


def _has_full_matching(rows, cols, n, m) -> bool:
    g = csr_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(n, m))
    return bool(np.all(maximum_bipartite_matching(g, perm_type="column") >= 0))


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

    def __init__(self, starts, slots, cost, *, k: int = SPARSE_K):

        self.p, self.q = np.asarray(starts, float), np.asarray(slots, float)
        self.n, self.m = len(self.p), len(self.q)
        self.cost_fn = cost
        self.tree = cKDTree(self.q)
        kk = max(1, min(int(k), self.m))
        d, j = _knn(self.tree, self.p, kk, self.m)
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
            d, j = _knn(cKDTree(self.q[outside]), self.p[reach], kk, len(outside))
            leave = np.asarray(self.cost_fn(d.ravel()), dtype=np.int64).reshape(d.shape) <= level
            if not np.any(leave):
                return match
            r_add = np.repeat(reach, kk).reshape(d.shape)[leave]
            self._add(r_add, outside[j[leave]])

    def matching_size(self, level: int) -> int:
        """Size of a maximum matching of ``{cost <= level}`` over all pairs (exact)."""
        return int(np.sum(self.matching(level) >= 0))

    def bottleneck(self) -> tuple[np.ndarray, int]:
        """The bottleneck assignment: the least ``level`` whose graph has a matching
        covering every UAV (binary search over the integers from ``max_i`` of each UAV's
        cheapest slot, each test :meth:`matching`, so exact), and among the assignments on
        the listed pairs within it one of least total cost
        (``min_weight_full_bipartite_matching``)."""
        from scipy.sparse.csgraph import min_weight_full_bipartite_matching

        lo = int(self.nearest.max())
        hi = lo
        while self.matching_size(hi) < self.n:  # gallop up to a feasible level
            lo = hi + 1
            hi = lo + 2 * (hi - int(self.nearest.max())) + 1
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
