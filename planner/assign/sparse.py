"""The sparse sum-of-squares solver (:func:`min_sum_squares_assignment_sparse`): a k-nearest
candidate graph around a Gaussian optimal-transport guess, the certified auction on it
(:mod:`planner.assign.auction`), the dense solver when the certificate fails."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from planner.assign.auction import certified_auction, complete_matching
from planner.assign.common import SPARSE_K, check_whole, nearest_k, starts_and_slots
from planner.assign.dense import min_sum_squares_assignment_dense

__all__ = ["min_sum_squares_assignment_sparse"]


def min_sum_squares_assignment_sparse(starts, slots, *, k: int = SPARSE_K,
                                      info: dict | None = None) -> np.ndarray:
    """:func:`planner.assign.min_sum_squares_assignment` without an ``(n, m)`` matrix, with a
    certificate of optimality from LP duality (the gap is computed, not assumed).

    1. Candidate graph: the ``k`` nearest slots of each UAV's image under the Gaussian
       optimal-transport map (:func:`_gaussian_map`) and each slot's ``k`` nearest UAVs;
       pairs added where it has no matching covering every UAV
       (:func:`planner.assign.auction.complete_matching`; at ``k >= n`` the dense solver
       runs instead).
    2. A forward auction with epsilon scaling (:mod:`planner.assign.auction`, compiled by numba)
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
    CAPT condition, when the gap is 0; :func:`planner.assign.swap_violation` measures it).

    ``info`` (a dict), if given, receives ``k``, ``edges``, ``rounds`` (auction restarts),
    ``bids``, ``gap`` (``P - D`` [m^2], the certified suboptimality bound), ``cost`` (``P``),
    ``levels`` (solves, the warm-start subsamples included) and ``fallback`` (``False`` or
    why the dense solver ran).
    """
    p, q, n, m = starts_and_slots(starts, slots)
    check_whole("k", k, 1)
    info = {} if info is None else info
    info.update(fallback=False, rounds=0, gap=0.0, bids=0, levels=0)
    out = _sos_sparse(p, q, int(k), info)
    if isinstance(out, str):
        info.update(fallback=out, edges=n * m)
        return min_sum_squares_assignment_dense(p, q)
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
    _, j = nearest_k(tree, src, k, m)
    _, i = nearest_k(tree_p, q, k, n)
    rows = np.concatenate([np.repeat(np.arange(n), k), i.ravel()])
    cols = np.concatenate([j.ravel(), np.repeat(np.arange(m), k)])
    extra_r, extra_c = complete_matching(rows, cols, src, q)
    rows, cols = np.concatenate([rows, extra_r]), np.concatenate([cols, extra_c])
    info["k"] = k
    return certified_auction(p, q, rows, cols, np.zeros(m), None, info)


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
