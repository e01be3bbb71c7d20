"""The multiscale sum-of-squares solver (:func:`min_sum_squares_assignment_multiscale`):
coarse-to-fine certified auctions on nested subsamples, certified again on the original
points, the dense solver when the certificate fails."""

from __future__ import annotations

import numpy as np

from planner.assign.auction import (SPARSE_GAP_REL, certified_auction, complete_matching,
                                    lifted_min)
from planner.assign.common import check_whole, starts_and_slots
from planner.assign.dense import min_sum_squares_assignment_dense
from planner.assign.sparse import min_sum_squares_assignment_sparse

__all__ = ["MULTISCALE_COARSEST", "MULTISCALE_EPS0", "MULTISCALE_FROM_N", "MULTISCALE_K",
           "MULTISCALE_RATIO", "min_sum_squares_assignment_multiscale"]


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
#: ``method="auto"`` of :func:`planner.assign.min_sum_squares_assignment` runs the multiscale
#: solver from this many UAVs (with as many slots); below it the dense solver, so every
#: existing result below it is bit-identical.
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


def min_sum_squares_assignment_multiscale(starts, slots, *, k: int = MULTISCALE_K,
                                          coarsest: int = MULTISCALE_COARSEST,
                                          info: dict | None = None) -> np.ndarray:
    """:func:`planner.assign.min_sum_squares_assignment` for ``n == m`` by a coarse-to-fine
    auction, with the certificate of :func:`min_sum_squares_assignment_sparse` (optimal to
    within :data:`SPARSE_GAP_REL` of the cost, else the dense solver runs).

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
    p, q, n, m = starts_and_slots(starts, slots)
    check_whole("k", k, 1)
    check_whole("coarsest", coarsest, 1)
    info = {} if info is None else info
    info.update(fallback=False, rounds=0, gap=0.0, bids=0, levels=0)
    if m != n:  # spare slots: the prices of empty ones must stay least; not handled here
        return min_sum_squares_assignment_sparse(p, q, info=info)
    out = _sos_multiscale(p, q, int(k), int(coarsest), info)
    if isinstance(out, str):
        info.update(fallback=out, edges=n * m)
        return min_sum_squares_assignment_dense(p, q)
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
            out = certified_auction(ps, qs, rows, cols, np.zeros(s), None, info)
        else:
            u = lifted_min(qc, wc, ps, 1)[0][:, 0]
            top = float(u.max())
            v, _ = lifted_min(ps, top - u, qs, 1)
            w = top - v[:, 0]
            w -= w.min()
            kk = min(k, s)
            _, j = lifted_min(qs, w, ps, kk)
            _, i = lifted_min(ps, float(u.max()) - u, qs, kk)
            rows = np.concatenate([np.repeat(np.arange(s), kk), i.ravel()])
            cols = np.concatenate([j.ravel(), np.repeat(np.arange(s), kk)])
            extra_r, extra_c = complete_matching(rows, cols, ps, qs)
            info["completed"] = info.get("completed", 0) + len(extra_r)
            rows, cols = np.concatenate([rows, extra_r]), np.concatenate([cols, extra_c])
            best = np.sum((ps - qs[j[:, 0]]) ** 2, axis=1)  # each UAV's best pair's cost
            eps0 = MULTISCALE_EPS0 * float(np.mean(best)) / s
            out = certified_auction(ps, qs, rows, cols, w, eps0, info)
        if isinstance(out, str):
            return out
        qc, wc = qs, out[1]
    assignment, w = out
    sigma = np.empty(n, dtype=np.int64)
    sigma[perm_p] = perm_q[assignment]
    wfull = np.empty(n)
    wfull[perm_q] = w
    # certificate on the original points
    u = lifted_min(q, wfull, p, min(4, n))[0][:, 0]
    primal = float(np.sum((p - q[sigma]) ** 2))
    dual = float(np.sum(u) - np.sum(wfull))
    gap = primal - dual
    info.update(gap=max(gap, 0.0), cost=primal, dual=dual)
    if gap > SPARSE_GAP_REL * max(primal, 1e-300):
        return f"duality gap {gap:.3g} m^2 too large on the original points"
    return sigma
