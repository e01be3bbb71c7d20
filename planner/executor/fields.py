"""Artificial potential fields (paper §2.2, docs/model.md §2) as pure functions over batched
arrays.

Shapes: positions ``(batch, n, 3)`` float [m]; pair arrays ``(batch, n, n)`` with the
receiving UAV ``i`` on axis 1 and the source ``j`` on axis 2 (:class:`PairGeometry`, the dense
reference), or ``(P,)`` over a list of directed pairs
(:class:`planner.executor.neighbors.SparseGeometry`); the field functions below take either.

Classical (Khatib 1986) fields, used by the Pure APF baseline::

    F_att = k_a (p_t - p_i)
    F_rep(i, j) = k_r (1/d - 1/R) (p_i - p_j) / d^3            for d <= R, else 0

Improved fields, used by the hybrid (paper eqs. for U_att, U_rep)::

    F_att = k_a (p_t - p_i)                 if |p_t - p_i| <= R
          = k_a R hat(p_t - p_i)            otherwise          (bounded, continuous at R)
    F_rep(i, j) = k_r (1/d - 1/R) hat(p_i - p_j) (1 + 5 exp(-d / R))   for d < R, else 0

``R`` is the sensing radius ``R_sense``; the bound motion laws pass the scenario's
``sensing_radius`` (:mod:`planner.executor.laws`).

Escape force against symmetric deadlock: ``F_avoid = beta hat((p_i - p_j) x n_rand)``.

Distances are clamped below at ``d_floor``; coincident points take their direction from
per-UAV random unit vectors (``tiebreak``), so the result is finite and deterministic by seed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "PairGeometry",
    "pair_geometry",
    "pair_distance",
    "attraction_classical",
    "attraction_improved",
    "potential_attraction_classical",
    "potential_attraction_improved",
    "repulsion_classical",
    "repulsion_improved",
    "potential_repulsion_classical",
    "escape_force",
]


@dataclass(frozen=True)
class PairGeometry:
    """Pairwise geometry of a batch of swarms, in Gram-matrix form.

    Sums over pairs are matrix products, so nothing of shape ``(batch, n, n, 3)`` is built:
    ``sum_j w_ij (p_i - p_j) = p_i sum_j w_ij - (w @ p)_i``.

    Attributes
    ----------
    pos : (batch, n, 3) float, m — positions, centred per trial (translation-invariant)
    distance : (batch, n, n) float, m — ``|p_i - p_j|`` clamped below at ``d_floor``;
        ``inf`` on the diagonal
    inv_distance : (batch, n, n) float, 1/m — ``1 / distance`` (0 on the diagonal), computed once
    close : (batch, n, n) bool — off-diagonal pairs closer than ``d_floor``
    tiebreak_dir : (k, 3) float — for the ``k`` close pairs (``np.nonzero(close)`` order),
        the unit direction used instead of ``hat(p_i - p_j)``
    """

    pos: np.ndarray
    distance: np.ndarray
    inv_distance: np.ndarray
    close: np.ndarray
    tiebreak_dir: np.ndarray

    def weighted_sum(self, weight: np.ndarray) -> np.ndarray:
        """``sum_j weight_ij hat(p_i - p_j)`` for ``weight`` ``(batch, n, n)``; ``(batch, n, 3)``."""
        q = weight * self.inv_distance
        out = self.pos * q.sum(axis=-1, keepdims=True) - q @ self.pos
        if len(self.tiebreak_dir):
            b, i, j = np.nonzero(self.close)
            raw = (self.pos[b, i] - self.pos[b, j]) / self.distance[b, i, j][:, None]
            np.add.at(out, (b, i), weight[b, i, j][:, None] * (self.tiebreak_dir - raw))
        return out

    def project(self, vec: np.ndarray) -> np.ndarray:
        """``vec_i . hat(p_i - p_j)`` for ``vec`` ``(batch, n, 3)``; ``(batch, n, n)``."""
        return self.projections(vec)[0]

    def project_source(self, vec: np.ndarray) -> np.ndarray:
        """``vec_j . hat(p_i - p_j)`` for ``vec`` ``(batch, n, 3)``; ``(batch, n, n)``."""
        return self.projections(vec)[1]

    def projections(self, vec: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Both :meth:`project` and :meth:`project_source` from one matrix product."""
        vp = vec @ self.pos.transpose(0, 2, 1)  # vec_i . p_j
        own = np.einsum("bii->bi", vp)  # vec_i . p_i
        on_receiver = (own[:, :, None] - vp) * self.inv_distance
        on_source = (vp.transpose(0, 2, 1) - own[:, None, :]) * self.inv_distance
        return (self._fix_close(on_receiver, vec, source=False),
                self._fix_close(on_source, vec, source=True))

    def _fix_close(self, out, vec, *, source: bool):
        if len(self.tiebreak_dir):
            b, i, j = np.nonzero(self.close)
            v = vec[b, j] if source else vec[b, i]
            out[b, i, j] = np.einsum("kc,kc->k", v, self.tiebreak_dir)
        return out

    def nearest(self) -> np.ndarray:
        """Index of each UAV's nearest neighbour, ``(batch, n)`` int (itself when alone)."""
        return np.argmin(self.distance, axis=-1)

    def receiver(self, x: np.ndarray) -> np.ndarray:
        """The per-UAV ``x`` ``(batch, n)`` of each pair's receiver ``i``, ``(batch, n, n)``
        (the sparse geometry of :mod:`planner.executor.neighbors` gives ``(P,)``)."""
        return np.broadcast_to(x[:, :, None], self.distance.shape)

    def source(self, x: np.ndarray) -> np.ndarray:
        """The per-UAV ``x`` ``(batch, n)`` of each pair's source ``j``, ``(batch, n, n)``."""
        return np.broadcast_to(x[:, None, :], self.distance.shape)


def pair_distance(pos: np.ndarray) -> np.ndarray:
    """``|p_i - p_j|`` of ``pos`` ``(batch, n, 3)`` [m] as ``(batch, n, n)`` (Gram form, on
    per-trial centred positions to limit cancellation)."""
    p = pos - pos.mean(axis=1, keepdims=True)
    sq = np.einsum("bik,bik->bi", p, p)
    d2 = sq[:, :, None] + sq[:, None, :] - 2.0 * (p @ p.transpose(0, 2, 1))
    return np.sqrt(np.maximum(d2, 0.0))


def pair_geometry(pos: np.ndarray, *, d_floor: float = 1e-3,
                  tiebreak: np.ndarray | None = None,
                  distance: np.ndarray | None = None) -> PairGeometry:
    """Pairwise geometry of ``pos`` ``(batch, n, 3)`` [m].

    Parameters
    ----------
    pos : (batch, n, 3) float, m
    d_floor : float, m
        Distances below this are clamped up to it.
    tiebreak : (batch, n, 3) float, optional
        Per-UAV random vectors; a pair closer than ``d_floor`` pushes along
        ``hat(t_i - t_j)`` (antisymmetric, so the pair still separates). Default: ``e_z``
        times the index (the higher index goes up).
    distance : (batch, n, n) float, m, optional
        ``|p_i - p_j|`` if the caller has it already (see :func:`pair_distance`).
    """
    pos = pos - pos.mean(axis=1, keepdims=True)
    raw = pair_distance(pos) if distance is None else distance
    n = pos.shape[1]
    eye = np.eye(n, dtype=bool)
    close = (raw < d_floor) & ~eye
    dist = np.maximum(raw, d_floor)
    dist[:, eye] = np.inf
    inv = 1.0 / dist
    tdir = np.zeros((0, 3))
    if np.any(close):
        if tiebreak is None:
            tiebreak = np.zeros_like(pos)
            tiebreak[..., 2] = np.arange(n, dtype=float)
        b, i, j = np.nonzero(close)
        td = tiebreak[b, i] - tiebreak[b, j]
        norm = np.linalg.norm(td, axis=-1, keepdims=True)
        tdir = np.divide(td, norm, out=np.zeros_like(td), where=norm > 0)
    return PairGeometry(pos=pos, distance=dist, inv_distance=inv, close=close, tiebreak_dir=tdir)


# ------------------------------------------------------------------ attraction
def attraction_classical(pos: np.ndarray, target: np.ndarray, k_att: float) -> np.ndarray:
    """``k_a (p_t - p_i)``; ``(batch, n, 3)`` in, ``(batch, n, 3)`` out."""
    return k_att * (target - pos)


def attraction_improved(pos: np.ndarray, target: np.ndarray, k_att: float,
                        sensing_radius: float) -> np.ndarray:
    """Quadratic-near / conic-far attraction, magnitude capped at ``k_a R``."""
    diff = target - pos
    dist = np.linalg.norm(diff, axis=-1, keepdims=True)
    scale = np.where(dist <= sensing_radius, 1.0, sensing_radius / np.maximum(dist, 1e-300))
    return k_att * diff * scale


def potential_attraction_classical(pos, target, k_att: float) -> np.ndarray:
    """``1/2 k_a |p - p_t|^2``, ``(batch, n)``."""
    return 0.5 * k_att * np.sum((pos - target) ** 2, axis=-1)


def potential_attraction_improved(pos, target, k_att: float, sensing_radius: float):
    """Quadratic within ``R``, conic ``k_a R d - 1/2 k_a R^2`` beyond; ``(batch, n)``."""
    d = np.linalg.norm(pos - target, axis=-1)
    return np.where(d <= sensing_radius, 0.5 * k_att * d**2,
                    k_att * sensing_radius * d - 0.5 * k_att * sensing_radius**2)


# ------------------------------------------------------------------ repulsion
def repulsion_classical(geom: PairGeometry, k_rep: float, sensing_radius: float,
                        pair_gain: np.ndarray | None = None) -> np.ndarray:
    """Khatib repulsion summed over sources, ``(batch, n, 3)``.

    ``pair_gain`` ``(batch, n, n)`` multiplies each pair's force (e.g. a mask of which
    sources a receiver feels).
    """
    d = geom.distance
    mag = np.where(d <= sensing_radius, k_rep * (1.0 / d - 1.0 / sensing_radius) / d**2, 0.0)
    if pair_gain is not None:
        mag = mag * pair_gain
    return geom.weighted_sum(mag)


def potential_repulsion_classical(geom: PairGeometry, k_rep: float, sensing_radius: float):
    """``1/2 k_r (1/d - 1/R)^2`` summed over sources, ``(batch, n)``."""
    d = geom.distance
    u = np.where(d <= sensing_radius, 0.5 * k_rep * (1.0 / d - 1.0 / sensing_radius) ** 2, 0.0)
    return u.sum(axis=-1)


def repulsion_improved(geom: PairGeometry, k_rep: float, sensing_radius,
                       pair_gain: np.ndarray | None = None) -> np.ndarray:
    """Improved repulsion with the exponential near-field gain, summed over sources.

    ``sensing_radius`` may be a float or a ``(batch, n, n)`` array of per-pair ranges (a
    hovering UAV can repel over a shorter range, see :mod:`planner.executor.laws`).
    """
    d = geom.distance
    mag = np.where(d < sensing_radius,
                   k_rep * (geom.inv_distance - 1.0 / sensing_radius)
                   * (1.0 + 5.0 * np.exp(-d / sensing_radius)),
                   0.0)
    if pair_gain is not None:
        mag = mag * pair_gain
    return geom.weighted_sum(mag)


# ------------------------------------------------------------------ escape
def escape_force(pos: np.ndarray, neighbour: np.ndarray, beta: np.ndarray,
                 n_rand: np.ndarray) -> np.ndarray:
    """``beta hat((p_i - p_j) x n_rand)`` with ``j = neighbour[b, i]``.

    Parameters
    ----------
    pos : (batch, n, 3) float, m
    neighbour : (batch, n) int
        Index of the neighbour defining each UAV's deadlock axis.
    beta : (batch, n) float
        Magnitudes, ``U(0, 2)`` in the paper.
    n_rand : (batch, n, 3) float
        Random unit vectors.
    """
    pj = np.take_along_axis(pos, neighbour[..., None], axis=1)
    c = np.cross(pos - pj, n_rand)
    norm = np.linalg.norm(c, axis=-1, keepdims=True)
    unit = np.divide(c, norm, out=np.zeros_like(c), where=norm > 1e-12)
    return beta[..., None] * unit
