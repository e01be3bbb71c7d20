"""The certified auction of the sparse sum-of-squares solvers (:mod:`planner.assign.sparse`,
:mod:`planner.assign.multiscale`): a forward auction with epsilon scaling compiled by numba
(imported on first use), its duality certificate over *all* pairs by one lifted k-d tree query
(:func:`lifted_min`), and the pairs that complete a candidate graph's matching."""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import maximum_bipartite_matching
from scipy.spatial import cKDTree

from planner.assign.common import nearest_k

__all__ = ["SPARSE_GAP_REL", "certified_auction", "complete_matching", "lifted_min"]

#: Accepted certified gap, relative to the cost (below it the result counts as optimal).
SPARSE_GAP_REL = 1e-9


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


def certified_auction(p: np.ndarray, q: np.ndarray, rows: np.ndarray, cols: np.ndarray,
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
        vals, jj = lifted_min(q, w, p, extra)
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


def lifted_min(a: np.ndarray, lift: np.ndarray, b: np.ndarray, k: int):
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
    _, i = nearest_k(tree, np.column_stack([tb, np.zeros(len(b))]), k, n)
    vals = np.sum((a[i] - b[:, None, :]) ** 2, axis=2) + lift[i]
    order = np.argsort(vals, axis=1, kind="stable")
    return np.take_along_axis(vals, order, 1), np.take_along_axis(i, order, 1)


def complete_matching(rows, cols, src: np.ndarray, q: np.ndarray):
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
