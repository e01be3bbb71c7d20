"""Sparse neighbours: pair lists from per-trial k-d trees (issue 11, docs/model.md §2–§3).

Every pair interaction of the executor has finite support: the repulsion acts within
``R_sense`` (or the tracking law's ``repulsion_range``), the braking guard only where a UAV's
approach speed exceeds what it can brake from, the safety filter within the braking horizons
of both UAVs, the continuous-time tally within the distance two UAVs can close in one step.
The sparse path of :func:`planner.executor.engine.run` computes each of them on the list of
pairs within that support, taken from a ``scipy.spatial.cKDTree`` of each trial's positions
(rebuilt every step; one tree per trial, a loop over trials only), with sums over pairs as
``np.bincount``. No ``(n, n)`` array is built; the dense path
(:class:`planner.executor.fields.PairGeometry`) stays the reference, and both agree whenever
the cutoff covers the support (``tests/test_sparse.py``).

Pairs are *directed*: ``(b, i, j)`` with the receiving UAV ``i`` and the source ``j``, as the
rows and columns of the dense ``(batch, n, n)`` arrays.
"""

from __future__ import annotations

from itertools import chain

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["Neighbourhood", "SparseGeometry"]

#: relative and absolute slack on every query radius (a pair at exactly the support's edge
#: is always in the list; a pair beyond the support contributes exactly 0)
_SLACK_REL, _SLACK_ABS = 1e-9, 1e-9


def _radius(r: float) -> float:
    return float(r) * (1 + _SLACK_REL) + _SLACK_ABS


class Neighbourhood:
    """The k-d trees of one position array ``pos`` ``(batch, n, 3)`` [m], one per trial,
    and the pair queries every sparse computation of a step shares."""

    def __init__(self, pos: np.ndarray):
        self.pos = pos
        self.batch, self.n = pos.shape[:2]
        self.trees = [cKDTree(p) for p in pos]
        self._nearest = None

    def _stack(self, per_trial) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        bs, is_, js = [], [], []
        for b, ij in enumerate(per_trial):
            if len(ij):
                bs.append(np.full(len(ij), b, dtype=np.int64))
                is_.append(ij[:, 0])
                js.append(ij[:, 1])
        if not bs:
            e = np.zeros(0, dtype=np.int64)
            return e, e, e
        return np.concatenate(bs), np.concatenate(is_).astype(np.int64), \
            np.concatenate(js).astype(np.int64)

    def unique_pairs(self, radius) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(b, i, j)``, ``i < j``, of the pairs at most ``radius`` apart (a float or one
        per trial) in each trial, plus slack."""
        radius = np.broadcast_to(np.asarray(radius, dtype=float), (self.batch,))
        return self._stack(
            t.query_pairs(_radius(r), output_type="ndarray") if self.n > 1 and r > 0
            else np.zeros((0, 2), dtype=np.int64) for t, r in zip(self.trees, radius))

    def directed_pairs(self, radius, receivers: np.ndarray | None = None):
        """``(b, i, j)`` of both orientations of :meth:`unique_pairs`; with ``receivers``
        ``(batch, n)`` bool only the pairs whose receiver ``i`` is one of them."""
        b, i, j = self.unique_pairs(radius)
        b, i, j = np.concatenate([b, b]), np.concatenate([i, j]), np.concatenate([j, i])
        if receivers is not None:
            keep = receivers[b, i]
            b, i, j = b[keep], i[keep], j[keep]
        return b, i, j

    def ball_pairs(self, centres: np.ndarray, radii: np.ndarray, receivers: np.ndarray):
        """``(b, i, j)``, ``j != i``, of the UAVs ``j`` within ``radii[b, i]`` (plus slack) of
        ``centres[b, i]`` ``(batch, n, 3)``, for the ``receivers`` ``(batch, n)`` bool."""
        bs, is_, js = [], [], []
        for b, tree in enumerate(self.trees):
            idx = np.flatnonzero(receivers[b])
            if not len(idx) or self.n < 2:
                continue
            r = radii[b, idx] * (1 + _SLACK_REL) + _SLACK_ABS
            counts = tree.query_ball_point(centres[b, idx], r, return_length=True)
            if not counts.sum():
                continue
            hits = tree.query_ball_point(centres[b, idx], r, return_sorted=False)
            j = np.fromiter(chain.from_iterable(hits), dtype=np.int64, count=int(counts.sum()))
            i = np.repeat(idx, counts)
            keep = i != j
            bs.append(np.full(int(keep.sum()), b, dtype=np.int64))
            is_.append(i[keep])
            js.append(j[keep])
        if not bs:
            e = np.zeros(0, dtype=np.int64)
            return e, e, e
        return np.concatenate(bs), np.concatenate(is_), np.concatenate(js)

    def nearest(self) -> np.ndarray:
        """Index of each UAV's nearest neighbour ``(batch, n)`` int (itself when alone)."""
        if self._nearest is None:
            out = np.tile(np.arange(self.n), (self.batch, 1))
            if self.n > 1:
                for b, t in enumerate(self.trees):
                    _, k = t.query(self.pos[b], k=2)
                    # a UAV's own index comes first unless another UAV coincides with it
                    own = k[:, 0] == np.arange(self.n)
                    out[b] = np.where(own, k[:, 1], k[:, 0])
            self._nearest = out
        return self._nearest

    def nearest_distance(self) -> np.ndarray:
        """Distance from each UAV to its nearest neighbour ``(batch, n)`` [m] (inf alone)."""
        if self.n < 2:
            return np.full((self.batch, self.n), np.inf)
        nb = self.nearest()
        pj = np.take_along_axis(self.pos, nb[..., None], axis=1)
        return np.linalg.norm(self.pos - pj, axis=-1)

    def geometry(self, radius: float, *, receivers: np.ndarray | None = None,
                 d_floor: float = 1e-3, tiebreak: np.ndarray | None = None) -> "SparseGeometry":
        """The :class:`SparseGeometry` of the pairs within ``radius``."""
        return SparseGeometry(self, self.directed_pairs(radius, receivers), cutoff=radius,
                              d_floor=d_floor, tiebreak=tiebreak)


class SparseGeometry:
    """Pairwise geometry on a list of directed pairs; the interface of
    :class:`planner.executor.fields.PairGeometry` with per-pair ``(P,)`` arrays in place of
    ``(batch, n, n)`` ones.

    Attributes
    ----------
    pos : (batch, n, 3) float, m
    b, i, j : (P,) int — trial, receiver, source of each pair
    distance : (P,) float, m — ``|p_i - p_j|`` clamped below at ``d_floor``
    inv_distance : (P,) float, 1/m
    unit : (P, 3) float — ``hat(p_i - p_j)``, or the tie-break direction of a pair closer than
        ``d_floor`` (as the dense geometry)
    close : (P,) bool — pairs closer than ``d_floor``
    cutoff : float, m — every pair within it is listed (for the receivers given)
    hood : Neighbourhood — the trees, for further queries (braking guard, nearest neighbour)
    """

    def __init__(self, hood: Neighbourhood, pairs, *, cutoff: float, d_floor: float = 1e-3,
                 tiebreak: np.ndarray | None = None):
        self.hood, self.pos, self.cutoff = hood, hood.pos, cutoff
        self.d_floor, self.tiebreak = d_floor, tiebreak
        self.b, self.i, self.j = pairs
        batch, n = self.pos.shape[:2]
        self._row = self.b * n + self.i
        self._size = batch * n
        diff = self.pos[self.b, self.i] - self.pos[self.b, self.j]
        raw = np.sqrt(np.einsum("pk,pk->p", diff, diff))
        self.close = raw < d_floor
        self.distance = np.maximum(raw, d_floor)
        self.inv_distance = 1.0 / self.distance
        unit = diff * self.inv_distance[:, None]
        if np.any(self.close):
            if tiebreak is None:
                tiebreak = np.zeros_like(self.pos)
                tiebreak[..., 2] = np.arange(n, dtype=float)
            k = np.flatnonzero(self.close)
            td = tiebreak[self.b[k], self.i[k]] - tiebreak[self.b[k], self.j[k]]
            norm = np.linalg.norm(td, axis=-1, keepdims=True)
            unit[k] = np.divide(td, norm, out=np.zeros_like(td), where=norm > 0)
        self.unit = unit

    def receiver(self, x: np.ndarray) -> np.ndarray:
        """The per-UAV ``x`` ``(batch, n)`` of each pair's receiver, ``(P,)``."""
        return x[self.b, self.i]

    def source(self, x: np.ndarray) -> np.ndarray:
        """The per-UAV ``x`` ``(batch, n)`` of each pair's source, ``(P,)``."""
        return x[self.b, self.j]

    def sum_rows(self, values: np.ndarray) -> np.ndarray:
        """``sum_j values_ij`` ``(batch, n)`` for per-pair ``values`` ``(P,)``."""
        batch, n = self.pos.shape[:2]
        return np.bincount(self._row, values, minlength=self._size).reshape(batch, n)

    def weighted_sum(self, weight: np.ndarray) -> np.ndarray:
        """``sum_j weight_ij hat(p_i - p_j)`` ``(batch, n, 3)`` for ``weight`` ``(P,)``."""
        batch, n = self.pos.shape[:2]
        wu = self.unit * np.asarray(weight)[:, None]
        out = np.empty((batch * n, 3))
        for k in range(3):
            out[:, k] = np.bincount(self._row, wu[:, k], minlength=self._size)
        return out.reshape(batch, n, 3)

    def project(self, vec: np.ndarray) -> np.ndarray:
        """``vec_i . hat(p_i - p_j)`` ``(P,)``."""
        return np.einsum("pk,pk->p", vec[self.b, self.i], self.unit)

    def project_source(self, vec: np.ndarray) -> np.ndarray:
        """``vec_j . hat(p_i - p_j)`` ``(P,)``."""
        return np.einsum("pk,pk->p", vec[self.b, self.j], self.unit)

    def projections(self, vec: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.project(vec), self.project_source(vec)

    def nearest(self) -> np.ndarray:
        """Index of each UAV's nearest neighbour ``(batch, n)`` (from the trees: exact, not
        limited to the cutoff)."""
        return self.hood.nearest()

    def with_pairs(self, pairs, cutoff: float) -> "SparseGeometry":
        """The geometry of other pairs of the same positions."""
        return SparseGeometry(self.hood, pairs, cutoff=cutoff, d_floor=self.d_floor,
                              tiebreak=self.tiebreak)
