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
    "LevelGraph",
    "WorkBudgetExceeded",
    "assignment_costs",
    "bottleneck_assignment",
    "bottleneck_distance_lower_bound",
    "check_assignment",
    "min_sum_squares_assignment",
    "min_sum_squares_assignment_multiscale",
    "min_sum_squares_assignment_sparse",
    "swap_violation",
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


def min_sum_squares_assignment(starts, slots, *, method: str = "dense") -> np.ndarray:
    """Assignment minimising the sum of squared start-to-slot distances.

    Parameters
    ----------
    starts : (n, d) array_like of float, m
        UAV positions.
    slots : (m, d) array_like of float, m, with ``m >= n``
        Slot positions; ``m - n`` slots stay empty.
    method : ``"dense"`` (default), ``"sparse"``, ``"multiscale"`` or ``"auto"``
        ``"dense"``: ``linear_sum_assignment`` on the ``(n, m)`` matrix. ``"sparse"``:
        :func:`min_sum_squares_assignment_sparse` (certified optimal to within
        :data:`SPARSE_GAP_REL` of the cost, else the dense solver). ``"multiscale"``:
        :func:`min_sum_squares_assignment_multiscale` (the same certificate; coarse-to-fine
        prices). ``"auto"``: multiscale when ``n == m >=`` :data:`MULTISCALE_FROM_N`, else
        sparse above :data:`DENSE_MAX_PAIRS` pairs ``n m``, else dense. Measured on the
        scaled engagement (hex slots, starts of seed 0, one core): dense 8 s and multiscale
        0.7 s at n = 3000; dense about 300 s and multiscale about 5 s at n = 10 000 (no
        ``(n, m)`` matrix). The plain sparse solver is not faster than dense there (85 s
        against 16 s at n = 3000 once measured: its k-nearest graph needs ``k = 512``).

    Returns
    -------
    (n,) ndarray of int
        UAV ``i`` goes to slot ``assignment[i]``.
    """
    p, q, n, m = _starts_and_slots(starts, slots)
    if method == "multiscale" or (method == "auto" and n == m >= MULTISCALE_FROM_N):
        return min_sum_squares_assignment_multiscale(p, q)
    if _use_sparse(method, n, m):
        return min_sum_squares_assignment_sparse(p, q)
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
#: sum-of-squares solver (:func:`min_sum_squares_assignment_sparse`) is called explicitly,
#: and ``"auto"`` of :func:`min_sum_squares_assignment` prefers the multiscale one
#: (:data:`MULTISCALE_FROM_N`).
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


def _auction_py(indptr, indices, cost, price, assign, owner, eps, eps_final, factor,
                max_bids, scale):  # pragma: no cover - compiled by numba (_auction_kernel)
    """Forward auction with epsilon scaling (Bertsekas 1988), Gauss--Seidel, on a CSR
    candidate graph (row ``i``: slots ``indices[indptr[i]:indptr[i+1]]``, costs ``cost``).
    An unassigned UAV bids for its best slot ``j1`` (least ``c + price``), raising the price
    by its margin over the second best plus ``eps``, and takes the slot from its owner.
    ``price`` (warm start) is updated in place; each phase ends with every UAV assigned and
    ``eps``-complementary slackness (``c_ia(i) + p_a(i) <= min_j (c_ij + p_j) + eps`` on the
    graph), then ``eps /= factor`` until ``eps_final``. Returns the number of bids, or -1
    once ``max_bids`` are spent (a graph without a full matching bids forever)."""
    n = len(indptr) - 1
    queue = np.empty(n, np.int64)
    bids = 0
    while True:
        for j in range(len(owner)):
            owner[j] = -1
        for i in range(n):
            assign[i] = -1
            queue[i] = i
        head = 0
        tail = 0
        count = n
        while count > 0:
            i = queue[head]
            head = head + 1 if head + 1 < n else 0
            count -= 1
            best = np.inf
            second = np.inf
            jb = -1
            for e in range(indptr[i], indptr[i + 1]):
                v = cost[e] + price[indices[e]]
                if v < best:
                    second = best
                    best = v
                    jb = indices[e]
                elif v < second:
                    second = v
            if second == np.inf:
                second = best + scale
            price[jb] += second - best + eps
            prev = owner[jb]
            owner[jb] = i
            assign[i] = jb
            if prev >= 0:
                assign[prev] = -1
                queue[tail] = prev
                tail = tail + 1 if tail + 1 < n else 0
                count += 1
            bids += 1
            if bids > max_bids:
                return -1
        if eps <= eps_final:
            return bids
        eps = max(eps / factor, eps_final)


_AUCTION = []


def _auction_kernel():
    """:func:`_auction_py` compiled by numba (imported on first use; ``cache=True``, so a
    second process loads it from disk)."""
    if not _AUCTION:
        from numba import njit

        _AUCTION.append(njit(cache=True, nogil=True)(_auction_py))
    return _AUCTION[0]


#: Accepted certified gap, relative to the cost (below it the result counts as optimal).
SPARSE_GAP_REL = 1e-9


def _starts_and_slots(starts, slots) -> tuple[np.ndarray, np.ndarray, int, int]:
    """The checked inputs of the sparse solvers and bounds: ``(p, q, n, m)`` with ``n <= m``
    UAVs and slots of one dimension."""
    p = _points("starts", starts)
    q = _points("slots", slots)
    if p.shape[1] != q.shape[1]:
        raise ValueError(f"starts and slots must have the same dimension, got {p.shape[1]} "
                         f"and {q.shape[1]}")
    n, m = len(p), len(q)
    if m < n:
        raise ValueError(f"slots ({m}) must number at least the UAVs ({n})")
    return p, q, n, m


def _whole(name: str, value, minimum: int) -> None:
    """Refuse ``value`` unless it is a whole number ``>= minimum`` (bools refused)."""
    if isinstance(value, bool) or int(value) != value or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")


def min_sum_squares_assignment_sparse(starts, slots, *, k: int = SPARSE_K,
                                      info: dict | None = None) -> np.ndarray:
    """:func:`min_sum_squares_assignment` without an ``(n, m)`` matrix, with a certificate
    of optimality from LP duality (the gap is computed, not assumed).

    1. Candidate graph: the ``k`` nearest slots of each UAV's image under the Gaussian
       optimal-transport map (:func:`_gaussian_map`) and each slot's ``k`` nearest UAVs;
       ``k`` doubles while it has no matching covering every UAV (at ``k >= n`` the dense
       solver runs instead).
    2. A forward auction with epsilon scaling (:func:`_auction_py`, compiled by numba)
       assigns on the graph; its prices ``w >= 0`` are the slot potentials. Every pair
       is then checked at once: ``c_ij + w_j = |(p_i, 0) - (q_j, sqrt w_j)|^2`` is a squared
       distance one dimension up, so one k-d tree query over the lifted slots gives ``u_i =
       min_j (c_ij + w_j)`` over *all* slots exactly. ``(u, w)`` (empty slots' ``w`` set to
       0) is feasible for the dual of the assignment LP (``u_i - w_j <= c_ij``, ``w >= 0``),
       so by weak duality every assignment costs at least ``D = sum u - sum w``; the result
       costs ``P``, so it is optimal to within the computed gap ``P - D = sum_i r_i``
       (``r_i = c_ia(i) + w_a(i) - u_i >= 0``). A UAV whose lifted nearest slots are off its
       list gets them added, and the auction resumes from its prices (the graph only grows).
    3. Accepted when ``P - D <=`` :data:`SPARSE_GAP_REL` ``P``; otherwise the dense solver
       runs.

    **What the result guarantees (CAPT).** Swapping the goals of UAVs ``i`` and ``j``
    changes the cost by ``2 (s_i - s_j) . (g_i - g_j)``, and by duality by at least ``-(r_i
    + r_j)``; so ``(s_i - s_j) . (g_i - g_j) >= -gap / 2`` for every pair (``>= 0``, the
    CAPT condition, when the gap is 0; :func:`swap_violation` measures it).

    ``info`` (a dict), if given, receives ``k``, ``edges``, ``rounds`` (auction restarts),
    ``bids``, ``gap`` (``P - D`` [m^2], the certified suboptimality bound), ``cost`` (``P``),
    ``levels`` (solves, the warm-start subsamples included) and ``fallback`` (``False`` or
    why the dense solver ran).
    """
    p, q, n, m = _starts_and_slots(starts, slots)
    _whole("k", k, 1)
    info = {} if info is None else info
    info.update(fallback=False, rounds=0, gap=0.0, bids=0, levels=0)
    out = _sos_sparse(p, q, int(k), info)
    if isinstance(out, str):
        info.update(fallback=out, edges=n * m)
        return min_sum_squares_assignment(p, q, method="dense")
    return out[0]


def _sos_sparse(p: np.ndarray, q: np.ndarray, k: int, info: dict):
    """``(assignment, prices)`` certified within :data:`SPARSE_GAP_REL`, or the reason
    (str) to fall back to the dense solver."""
    n, m = len(p), len(q)
    info["levels"] += 1
    tree_p, tree = cKDTree(p), cKDTree(q)
    src = _gaussian_map(p, q)
    if k >= n:
        return "k reached n"
    _, j = _knn(tree, src, k, m)
    _, i = _knn(tree_p, q, k, n)
    rows = np.concatenate([np.repeat(np.arange(n), k), i.ravel()])
    cols = np.concatenate([j.ravel(), np.repeat(np.arange(m), k)])
    extra_r, extra_c = _complete_matching(rows, cols, src, q)
    rows, cols = np.concatenate([rows, extra_r]), np.concatenate([cols, extra_c])
    info["k"] = k
    return _certified_auction(p, q, rows, cols, np.zeros(m), None, info)


def _certified_auction(p: np.ndarray, q: np.ndarray, rows: np.ndarray, cols: np.ndarray,
                       price: np.ndarray, eps: float | None, info: dict):
    """The auction on the candidate pairs ``(rows, cols)`` from the slot prices ``price``
    (updated in place) and, when given, the first ``eps``, then the duality certificate,
    growing the graph until it certifies or fails: ``(assignment, prices)`` or the reason
    (str) to fall back to the dense solver (:func:`min_sum_squares_assignment_sparse`)."""
    n, m = len(p), len(q)
    auction = _auction_kernel()
    extra = min(4, m)
    while True:
        info["rounds"] += 1
        key = np.unique(rows * m + cols)
        rows, cols = key // m, key % m
        indptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=n))])
        cost = np.sum((p[rows] - q[cols]) ** 2, axis=1)
        scale = max(float(cost.max() - cost.min()), 1e-300)
        eps_final = SPARSE_GAP_REL * 0.01 * max(float(np.mean(cost)), 1e-300)
        if eps is None:
            eps = scale / 4.0
        assignment = np.empty(n, dtype=np.int64)
        owner = np.empty(m, dtype=np.int64)
        bids = auction(indptr, cols, cost, price, assignment, owner, eps, eps_final, 8.0,
                       20_000 * n + 1_000_000, scale)
        if bids < 0:
            return "auction bids exhausted"
        info["bids"] += bids
        w = price - price.min() if m == n else price.copy()
        empty = np.ones(m, bool)
        empty[assignment] = False
        w[empty] = 0.0  # an empty slot's price only lowers the dual bound; u is recomputed
        vals, jj = _lifted_min(q, w, p, extra)
        u = vals[:, 0]
        mine = np.sum((p - q[assignment]) ** 2, axis=1)
        primal = float(np.sum(mine))
        reduced = mine + w[assignment] - u
        gap = float(np.sum(reduced))
        bad_rows = np.flatnonzero(reduced > 2 * eps_final)
        add = np.empty(0, dtype=np.int64)
        if len(bad_rows):
            new = (bad_rows[:, None] * m + jj[bad_rows]).ravel()
            add = np.setdiff1d(new, key)
        if len(add) == 0:
            info.update(edges=len(rows), gap=max(gap, 0.0), cost=primal)
            if gap <= SPARSE_GAP_REL * max(primal, 1e-300):
                return assignment, w
            return f"duality gap {gap:.3g} m^2 too large"
        rows = np.concatenate([rows, add // m])
        cols = np.concatenate([cols, add % m])
        # resume from the prices, scaling from the largest violation the new pairs fix
        eps = max(float(reduced[bad_rows].max()) / 4.0, eps_final)


#: Multiscale solver (:func:`min_sum_squares_assignment_multiscale`): UAVs per level at most
#: this at the coarsest level (solved on the complete graph), each level ``MULTISCALE_RATIO``
#: times the next coarser one, and candidate slots per UAV (and UAVs per slot) by reduced cost.
MULTISCALE_COARSEST = 400
MULTISCALE_RATIO = 4
MULTISCALE_K = 8
#: First ``eps`` of each finer level's auction, in units of the mean cost of each UAV's best
#: pair over the level's size (measured on the scaled engagement at n = 10 000: 30, 100 and
#: 1000 give 17, 11 and 12 million bids; 100 is the fastest).
MULTISCALE_EPS0 = 100.0
#: ``method="auto"`` of :func:`min_sum_squares_assignment` runs the multiscale solver from
#: this many UAVs (with as many slots); below it the dense solver, so every existing result
#: below it is bit-identical.
MULTISCALE_FROM_N = 2000


def _coplanar_coords(p: np.ndarray, q: np.ndarray):
    """In-plane coordinates ``(p', q')`` when the slots lie on one hyperplane (to ``1e-9``
    of the coordinates' scale), else ``(p, q)``: ``|p - q|^2 = |p_perp|^2 + |p' - q'|^2``
    then, so the assignment is that of the projections (the final certificate is computed on
    the original points, so the projection only speeds the search)."""
    d = q.shape[1]
    if d < 2 or len(q) <= d:
        return p, q
    c = q.mean(axis=0)
    _, _, vt = np.linalg.svd(q - c, full_matrices=False)
    scale = max(float(np.abs(p).max()), float(np.abs(q).max()), 1.0)
    if float(np.max(np.abs((q - c) @ vt[-1]))) > 1e-9 * scale:
        return p, q
    basis = vt[:-1].T
    return (p - c) @ basis, (q - c) @ basis


def _lifted_min(a: np.ndarray, lift: np.ndarray, b: np.ndarray, k: int):
    """``(values, idx)`` ``(len(b), k)``: for each point of ``b`` the ``k`` least ``|a_i -
    b|^2 + lift_i`` (``lift >= 0``), ascending, and their ``i``, by one k-d tree query one
    dimension up.

    ``|a_i - b|^2 + lift_i = |b|^2 - 2 a_i . b + psi_i`` with ``psi_i = |a_i|^2 + lift_i``.
    When a quadratic ``psi ~ a^T H a + g . a`` with ``H = B^T B`` positive definite fits,
    that is ``|b|^2 - |r|^2 + |B a_i - r|^2 + (psi_i - a_i^T H a_i - g . a_i)`` with ``r =
    B^-T (b - g / 2)``: the same order over ``i`` for each ``b``, and a nearly flat lift,
    where the k-d tree prunes well (a lift that grows like ``|a|^2`` makes every query far
    from the lifted points). The ``k`` values are then recomputed from the definition."""
    n, d = a.shape
    k = min(int(k), n)
    lift = np.maximum(lift, 0.0)
    ta, tb, tl = a, b, lift
    if n > 4 * (d + 1) ** 2:
        psi = np.sum(a * a, axis=1) + lift
        c0 = a.mean(axis=0)
        x = a - c0
        iu = np.triu_indices(d)
        feats = np.column_stack([(x[:, :, None] * x[:, None, :])[:, iu[0], iu[1]], x,
                                 np.ones(n)])
        coef = np.linalg.lstsq(feats, psi, rcond=None)[0]
        h = np.zeros((d, d))
        h[iu] = coef[:len(iu[0])]
        h = (h + h.T) / 2.0  # off-diagonal coefficients counted once, diagonal twice
        g = coef[len(iu[0]):len(iu[0]) + d]
        lam = np.linalg.eigvalsh(h)
        if lam.min() > 1e-6 * max(lam.max(), 1e-300):
            bm = np.linalg.cholesky(h).T  # h = bm^T bm
            rest = psi - np.einsum("ni,ij,nj->n", x, h, x) - x @ g
            tl = rest - rest.min()
            ta = x @ bm.T
            tb = np.linalg.solve(bm.T, (b - g / 2.0).T).T
    tree = cKDTree(np.column_stack([ta, np.sqrt(tl)]))
    _, i = _knn(tree, np.column_stack([tb, np.zeros(len(b))]), k, n)
    vals = np.sum((a[i] - b[:, None, :]) ** 2, axis=2) + lift[i]
    order = np.argsort(vals, axis=1, kind="stable")
    return np.take_along_axis(vals, order, 1), np.take_along_axis(i, order, 1)


def min_sum_squares_assignment_multiscale(starts, slots, *, k: int = MULTISCALE_K,
                                          coarsest: int = MULTISCALE_COARSEST,
                                          info: dict | None = None) -> np.ndarray:
    """:func:`min_sum_squares_assignment` for ``n == m`` by a coarse-to-fine auction, with
    the certificate of :func:`min_sum_squares_assignment_sparse` (optimal to within
    :data:`SPARSE_GAP_REL` of the cost, else the dense solver runs).

    1. Nested random subsamples of the UAVs and of the slots (prefixes of one seeded
       permutation each), sizes ``n, n / r, n / r^2, ...`` down to
       ``coarsest`` (``r`` = :data:`MULTISCALE_RATIO`); when the slots are
       coplanar the search runs on the in-plane projections (:func:`_coplanar_coords`).
    2. The coarsest level is solved on its complete graph by the certified auction. Each finer
       level starts from the coarser level's slot prices ``w_c`` through two c-transforms
       (each one lifted k-d tree query): ``u_i = min_j (c_ij + w_c,j)`` over the coarse
       slots, then ``w_j = max_i (u_i - c_ij)`` over the level's UAVs -- a feasible dual of
       the level, tight at every UAV's and every slot's best pair. Its candidate graph is
       each UAV's ``k`` slots of least reduced cost ``c_ij + w_j - u_i`` and each slot's ``k``
       UAVs of least reduced cost; the auction resumes from ``w`` with a small first
       ``eps``, and the certificate grows the graph where pairs are missing.
    3. The finest level's prices are certified again on the original points (every pair,
       one lifted k-d tree query); accepted when the gap is within :data:`SPARSE_GAP_REL`.

    ``info`` receives what :func:`min_sum_squares_assignment_sparse` reports plus
    ``sizes`` (UAVs per level), ``completed`` (pairs added for a full matching) and ``dual``
    (the certified lower bound ``D`` on every assignment's cost, m^2). Spare slots (``m >
    n``) go to :func:`min_sum_squares_assignment_sparse`.
    """
    p, q, n, m = _starts_and_slots(starts, slots)
    _whole("k", k, 1)
    if isinstance(coarsest, bool) or int(coarsest) != coarsest or coarsest < 1:
        raise ValueError(f"coarsest must be an integer >= 1, got {coarsest!r}")
    info = {} if info is None else info
    info.update(fallback=False, rounds=0, gap=0.0, bids=0, levels=0)
    if m != n:  # spare slots: the prices of empty ones must stay least; not handled here
        return min_sum_squares_assignment_sparse(p, q, info=info)
    out = _sos_multiscale(p, q, int(k), int(coarsest), info)
    if isinstance(out, str):
        info.update(fallback=out, edges=n * m)
        return min_sum_squares_assignment(p, q, method="dense")
    return out


def _sos_multiscale(p: np.ndarray, q: np.ndarray, k: int, coarsest: int, info: dict):
    """The assignment (``n == m``) certified on the original points, or the reason (str) to
    fall back to the dense solver (:func:`min_sum_squares_assignment_multiscale`)."""
    n = len(p)
    p2, q2 = _coplanar_coords(p, q)
    rng = np.random.default_rng(20261215)
    perm_p, perm_q = rng.permutation(n), rng.permutation(n)
    sizes = [n]
    while sizes[-1] > coarsest:
        sizes.append(max(sizes[-1] // MULTISCALE_RATIO, 1))
    sizes.reverse()
    info["sizes"] = sizes
    qc = wc = None
    out = None
    for s in sizes:
        info["levels"] += 1
        ps, qs = p2[perm_p[:s]], q2[perm_q[:s]]
        if wc is None:
            rows = np.repeat(np.arange(s), s)
            cols = np.tile(np.arange(s), s)
            out = _certified_auction(ps, qs, rows, cols, np.zeros(s), None, info)
        else:
            u = _lifted_min(qc, wc, ps, 1)[0][:, 0]
            top = float(u.max())
            v, _ = _lifted_min(ps, top - u, qs, 1)
            w = top - v[:, 0]
            w -= w.min()
            kk = min(k, s)
            _, j = _lifted_min(qs, w, ps, kk)
            _, i = _lifted_min(ps, float(u.max()) - u, qs, kk)
            rows = np.concatenate([np.repeat(np.arange(s), kk), i.ravel()])
            cols = np.concatenate([j.ravel(), np.repeat(np.arange(s), kk)])
            extra_r, extra_c = _complete_matching(rows, cols, ps, qs)
            info["completed"] = info.get("completed", 0) + len(extra_r)
            rows, cols = np.concatenate([rows, extra_r]), np.concatenate([cols, extra_c])
            best = np.sum((ps - qs[j[:, 0]]) ** 2, axis=1)  # each UAV's best pair's cost
            eps0 = MULTISCALE_EPS0 * float(np.mean(best)) / s
            out = _certified_auction(ps, qs, rows, cols, w, eps0, info)
        if isinstance(out, str):
            return out
        qc, wc = qs, out[1]
    assignment, w = out
    sigma = np.empty(n, dtype=np.int64)
    sigma[perm_p] = perm_q[assignment]
    wfull = np.empty(n)
    wfull[perm_q] = w
    # certificate on the original points
    u = _lifted_min(q, wfull, p, min(4, n))[0][:, 0]
    primal = float(np.sum((p - q[sigma]) ** 2))
    dual = float(np.sum(u) - np.sum(wfull))
    gap = primal - dual
    info.update(gap=max(gap, 0.0), cost=primal, dual=dual)
    if gap > SPARSE_GAP_REL * max(primal, 1e-300):
        return f"duality gap {gap:.3g} m^2 too large on the original points"
    return sigma


def swap_violation(starts, goals, *, chunk: int = 1024) -> float:
    """``max(0, -min_{i<j} (s_i - s_j) . (g_i - g_j))`` [m^2] over all pairs, in chunks of
    ``chunk`` rows (no ``(n, n)`` array): 0 when no swap of two goals lowers the sum of
    squares, the CAPT separation condition (module docstring)."""
    s = _points("starts", starts)
    g = _points("goals", goals)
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
    p, q, n, m = _starts_and_slots(starts, slots)
    _whole("directions", directions, 0)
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


def _complete_matching(rows, cols, src: np.ndarray, q: np.ndarray):
    """Pairs that make the graph ``(rows, cols)`` have a matching covering every UAV: a
    maximum matching of the graph (Hopcroft--Karp), its unmatched UAVs paired with free
    slots in the order of their projections on the slots' principal axis (so the added
    pairs are short-ish; the auction and the certificate decide the result)."""
    n, m = len(src), len(q)
    g = csr_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(n, m))
    match = maximum_bipartite_matching(g, perm_type="column")
    free_r = np.flatnonzero(match < 0)
    if len(free_r) == 0:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    used = np.zeros(m, bool)
    used[match[match >= 0]] = True
    free_c = np.flatnonzero(~used)
    axis = np.linalg.svd(q - q.mean(axis=0), full_matrices=False)[2][0]
    r_order = free_r[np.argsort(src[free_r] @ axis, kind="stable")]
    c_order = free_c[np.argsort(q[free_c] @ axis, kind="stable")]
    c_pick = c_order[np.round(np.linspace(0, len(c_order) - 1, len(r_order))).astype(np.int64)]
    return r_order.astype(np.int64), c_pick.astype(np.int64)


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

    def __init__(self, starts, slots, cost, *, k: int = SPARSE_K,
                 max_work: int | None = None):

        self.max_work = None if max_work is None else int(max_work)
        self.work = 0  # pairs handed to Hopcroft--Karp, summed over its runs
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
            d, j = _knn(cKDTree(self.q[outside]), self.p[reach], kk, len(outside))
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
