"""Pairwise geometry on a list of directed pairs (:class:`SparseGeometry`): the sparse path's
counterpart of :class:`planner.executor.fields.PairGeometry`, built on the pair lists of
:class:`planner.executor.neighbors.Neighbourhood` (docs/model.md §2)."""

from __future__ import annotations

import numpy as np

__all__ = ["SparseGeometry"]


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

    def __init__(self, hood: "Neighbourhood", pairs, *, cutoff: float, d_floor: float = 1e-3,
                 tiebreak: np.ndarray | None = None, diff: np.ndarray | None = None,
                 raw: np.ndarray | None = None):
        self.hood, self.pos, self.cutoff = hood, hood.pos, cutoff
        self.d_floor, self.tiebreak = d_floor, tiebreak
        self.b, self.i, self.j = pairs
        batch, n = self.pos.shape[:2]
        self._row = self.b * n + self.i  # indices into (batch * n,) per-UAV arrays
        self._col = self.b * n + self.j
        self._size = batch * n
        if diff is None:  # else the pairs' p_i - p_j and |p_i - p_j|, as computed here
            flat = self.pos.reshape(-1, 3)
            diff = np.take(flat, self._row, axis=0) - np.take(flat, self._col, axis=0)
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
        return np.take(x.reshape(-1), self._row)

    def source(self, x: np.ndarray) -> np.ndarray:
        """The per-UAV ``x`` ``(batch, n)`` of each pair's source, ``(P,)``."""
        return np.take(x.reshape(-1), self._col)

    def sum_rows(self, values: np.ndarray) -> np.ndarray:
        """``sum_j values_ij`` ``(batch, n)`` for per-pair ``values`` ``(P,)``."""
        batch, n = self.pos.shape[:2]
        return np.bincount(self._row, values, minlength=self._size).reshape(batch, n)

    def weighted_sum(self, weight: np.ndarray) -> np.ndarray:
        """``sum_j weight_ij hat(p_i - p_j)`` ``(batch, n, 3)`` for ``weight`` ``(P,)``."""
        batch, n = self.pos.shape[:2]
        wu = self.unit.T * np.asarray(weight)  # (3, P): contiguous rows for bincount
        out = np.empty((batch * n, 3))
        for k in range(3):
            out[:, k] = np.bincount(self._row, wu[k], minlength=self._size)
        return out.reshape(batch, n, 3)

    def project(self, vec: np.ndarray) -> np.ndarray:
        """``vec_i . hat(p_i - p_j)`` ``(P,)``."""
        return np.einsum("pk,pk->p", np.take(vec.reshape(-1, 3), self._row, axis=0),
                         self.unit)

    def project_source(self, vec: np.ndarray) -> np.ndarray:
        """``vec_j . hat(p_i - p_j)`` ``(P,)``."""
        return np.einsum("pk,pk->p", np.take(vec.reshape(-1, 3), self._col, axis=0),
                         self.unit)

    def projections(self, vec: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.project(vec), self.project_source(vec)

    def nearest(self) -> np.ndarray:
        """Index of each UAV's nearest neighbour ``(batch, n)`` (from the trees: exact, not
        limited to the cutoff)."""
        return self.hood.nearest()

    def with_pairs(self, pairs, cutoff: float) -> SparseGeometry:
        """The geometry of other pairs of the same positions."""
        return SparseGeometry(self.hood, pairs, cutoff=cutoff, d_floor=self.d_floor,
                              tiebreak=self.tiebreak)
