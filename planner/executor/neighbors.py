"""Sparse neighbours: pair lists kept across steps (a Verlet list; docs/model.md §2–§3).

Every pair interaction of the executor has finite support: the repulsion acts within
``R_sense`` (or the tracking law's ``repulsion_range``), the braking guard only where a UAV's
approach speed exceeds what it can brake from, the safety filter within the braking horizons
of both UAVs, the continuous-time tally within the distance two UAVs can close in one step.
The sparse path of :func:`planner.executor.engine.run` computes each of them on the list of
pairs within that support, with sums over pairs as ``np.bincount``. No ``(n, n)`` array is
built; the dense path (:class:`planner.executor.fields.PairGeometry`) stays the reference,
and both agree whenever the cutoff covers the support (``tests/test_sparse.py``).

Verlet list (:class:`PairCache`). A run keeps, per trial, one *candidate* list: the pairs
within ``R = cutoff + margin`` of the positions ``x0`` of the trial's last build (a
``scipy.spatial.cKDTree`` query). A pair now at distance ``d`` was at most ``d + 2 delta``
apart at the build, ``delta`` the trial's largest displacement since, so the list holds every
pair within ``R - 2 delta`` now; a trial is rebuilt when that *covered* radius falls below
the cutoff (``delta > margin / 2``), or at once when a stage asks for a radius beyond it
(the list is then built to that radius plus the margin). Each step's
:class:`Neighbourhood` computes the candidates' distances once and every stage keeps those
within its own radius: a vectorised mask, no tree query. The one exception is the braking
guard's ball of a UAV that reaches beyond the covered radius (fast UAVs: the ball is
``|v*|^2 / a_b`` long); it is queried from the trial's last tree, its radius grown by
``delta``, and cut exactly to the ball at the current positions.

The lists are exact supersets of each stage's support, and every stage's pairs are cut from
them by a test on the *current* positions and come in the canonical ``(b, i, j)`` order
(trial, receiver, source ascending), so a step's result does not depend on the margin nor
on when the trials were last built (``tests/test_neighbors.py``).

Static UAVs. UAVs that hover at a build (``static``) hold still while they hover, and no
stage needs a pair of two of them: the repulsion and the braking guard act on UAVs that
move, a pair of points at rest can neither conflict in the safety filter nor start a
violation or lower the least distance in the tally (its distance is constant and the tally
already holds it). So the candidate lists leave out pairs of two static UAVs and the
directed pairs whose receiver is static; a trial is rebuilt if a UAV static at its build no
longer is.

Pairs are *directed*: ``(b, i, j)`` with the receiving UAV ``i`` and the source ``j``, as the
rows and columns of the dense ``(batch, n, n)`` arrays.
"""

from __future__ import annotations

from itertools import chain

import numpy as np

from planner.executor.sparse_geometry import SparseGeometry
from planner.model import checks

__all__ = ["PairCache", "Neighbourhood", "SparseGeometry", "VERLET_MARGIN_STEPS",
           "verlet_margin"]

#: relative and absolute slack on every query radius (a pair at exactly the support's edge
#: is always in the list; a pair beyond the support contributes exactly 0)
_SLACK_REL, _SLACK_ABS = 1e-9, 1e-9
#: [m] rounding allowance of the covered radius (the triangle inequality in floating point)
_EPS = 1e-6
#: The default margin of :class:`PairCache` on the sparse path of the engine: twice this many
#: steps at ``v_max`` (so a trial is rebuilt at most every this many steps); chosen by
#: measurement (docs/model.md §2, README "Speed").
VERLET_MARGIN_STEPS = 2.0


def verlet_margin(scenario, steps: float = VERLET_MARGIN_STEPS) -> float:
    """[m] The margin ``2 steps v_max dt`` of a :class:`PairCache` (``v_max`` the profile's
    ``speed_bound``): a trial flying at that speed is rebuilt every ``steps`` steps."""
    steps = checks.positive("steps", steps, allow_zero=True)
    return 2.0 * steps * scenario.profile.speed_bound * scenario.dt


def _radius(r):
    return np.asarray(r, dtype=float) * (1 + _SLACK_REL) + _SLACK_ABS


class PairCache:
    """Candidate pair lists of ``batch`` trials of ``n`` UAVs kept across steps.

    Parameters
    ----------
    batch, n : int
    cutoff : float, m — the largest radius a stage of a step asks for in the ordinary case
        (a larger one rebuilds the trial at once)
    margin : float, m — the list holds the pairs within ``cutoff + margin`` at its build; a
        trial is rebuilt once a UAV moved more than ``margin / 2`` since (``0``: every step)

    Attributes
    ----------
    builds : (batch,) int — list builds of each trial so far (k-d trees built)
    updates : int — steps seen (:meth:`at` calls)
    """

    def __init__(self, batch: int, n: int, *, cutoff: float, margin: float):
        self.batch = checks.count("batch", batch)
        self.n = checks.count("n", n)
        self.cutoff = checks.positive("cutoff", cutoff, allow_zero=True)
        self.margin = checks.positive("margin", margin, allow_zero=True)
        self.builds = np.zeros(self.batch, dtype=np.int64)
        self.updates = 0
        self._ref = None  # (batch, n, 3) positions of each trial's last build
        self._static = np.zeros((self.batch, self.n), dtype=bool)
        self._list_radius = np.zeros(self.batch)
        self._trees = [None] * self.batch
        self._trial = [None] * self.batch  # per trial: (receiver, source, canonical)
        self._flat = None

    @property
    def rebuild_rate(self) -> float:
        """Builds per trial-step so far."""
        return float(self.builds.sum()) / max(1, self.updates * self.batch)

    def at(self, pos: np.ndarray, static: np.ndarray | None = None) -> Neighbourhood:
        """The step's :class:`Neighbourhood` of ``pos`` ``(batch, n, 3)`` [m]; ``static``
        ``(batch, n)`` bool: UAVs that hold still this step (hovering), see the module
        docstring. Rebuilds the trials whose covered radius fell below the cutoff."""
        if pos.shape != (self.batch, self.n, 3):
            raise ValueError(f"pos must have shape ({self.batch}, {self.n}, 3), "
                             f"got {pos.shape}")
        static = (np.zeros((self.batch, self.n), dtype=bool) if static is None
                  else np.asarray(static, dtype=bool))
        self.updates += 1
        hood = Neighbourhood(pos, cache=self, static=static)
        if self._ref is None:
            stale = np.ones(self.batch, dtype=bool)
        else:
            stale = (hood.covered < _radius(self.cutoff)) | np.any(self._static & ~static,
                                                                    axis=1)
        if np.any(stale):
            self._build(pos, static, np.flatnonzero(stale), self.cutoff)
            hood._refresh()
        return hood

    def _build(self, pos, static, trials, radius) -> None:
        """Rebuild ``trials`` at ``pos`` with lists of ``max(radius_b, cutoff) + margin``."""
        if self._ref is None:
            self._ref = pos.copy()
        from scipy.spatial import cKDTree  # here: the dense path never loads scipy.spatial

        radius = np.broadcast_to(np.asarray(radius, dtype=float), (self.batch,))
        n = self.n
        for b in trials:
            r = float(_radius(max(radius[b], self.cutoff))) + self.margin + _EPS
            self._ref[b] = pos[b]
            self._static[b] = static[b]
            self._list_radius[b] = r
            self.builds[b] += 1
            tree = self._trees[b] = cKDTree(pos[b])
            if n < 2:
                self._trial[b] = (np.zeros(0, np.int64),) * 2 + (np.zeros(0, bool),)
                continue
            ij = tree.query_pairs(r, output_type="ndarray").astype(np.int64)
            i, j = ij[:, 0], ij[:, 1]
            si, sj = static[b, i], static[b, j]
            keep = ~(si & sj)
            i, j, si, sj = i[keep], j[keep], si[keep], sj[keep]
            fwd, bwd = ~si, ~sj  # the orientations whose receiver moves
            recv = np.concatenate([i[fwd], j[bwd]])
            src = np.concatenate([j[fwd], i[bwd]])
            # one entry per unordered pair for the tally: (i, j) when listed, else (j, i)
            canon = np.concatenate([np.ones(int(fwd.sum()), bool), si[bwd]])
            order = np.argsort(recv * n + src, kind="stable")
            self._trial[b] = (recv[order], src[order], canon[order])
        self._flat = None

    def _arrays(self):
        """Concatenated ``(b, i, j, canonical, row_i, row_j)`` over trials, in ``(b, i, j)``
        order (``row = b n + i``: the index into ``pos.reshape(-1, 3)``)."""
        if self._flat is None:
            parts = [(np.full(len(t[0]), b, np.int64),) + t for b, t in enumerate(self._trial)]
            b, i, j, canon = (np.concatenate([p[k] for p in parts]) for k in range(4))
            self._flat = (b, i, j, canon, b * self.n + i, b * self.n + j)
        return self._flat


class Neighbourhood:
    """The pairs of one position array ``pos`` ``(batch, n, 3)`` [m] that every sparse
    computation of a step shares, cut from the candidate lists of a :class:`PairCache`.

    ``Neighbourhood(pos)`` alone makes a one-off cache (built for the radii asked for);
    the engine's steps use :meth:`PairCache.at` instead.
    """

    #: pairs of every method come in the canonical ``(b, i, j)`` order
    sorted_pairs = True

    def __init__(self, pos: np.ndarray, *, cache: PairCache | None = None,
                 static: np.ndarray | None = None):
        self.pos = pos
        self.batch, self.n = pos.shape[:2]
        self.static = (np.zeros((self.batch, self.n), dtype=bool) if static is None
                       else static)
        self.cache = PairCache(self.batch, self.n, cutoff=0.0, margin=0.0) if cache is None \
            else cache
        self._refresh()

    # -- the candidates at the current positions -------------------------------------------
    def _refresh(self) -> None:
        c = self.cache
        if c._ref is None:
            self.covered = np.full(self.batch, -np.inf)
        else:
            delta = np.linalg.norm(self.pos - c._ref, axis=-1).max(axis=1) if self.n else 0.0
            self.covered = c._list_radius - 2.0 * delta - _EPS
            self.delta = delta
        self._cand = None
        self._nearest = None

    def _candidates(self):
        """``(b, i, j, canonical, diff, d, row_i)`` of every listed pair at the current
        positions."""
        if self.cache._ref is None:  # a one-off neighbourhood asked first for these
            self._ensure(0.0)
        if self._cand is None:
            b, i, j, canon, ri, rj = self.cache._arrays()
            flat = self.pos.reshape(-1, 3)
            diff = np.take(flat, ri, axis=0) - np.take(flat, rj, axis=0)
            d = np.sqrt(np.einsum("pk,pk->p", diff, diff))
            self._cand = (b, i, j, canon, diff, d, ri)
        return self._cand

    def _ensure(self, radius) -> np.ndarray:
        """Rebuild the trials whose covered radius is below ``radius`` (float or one per
        trial, slack included); returns the radius per trial."""
        radius = np.broadcast_to(np.asarray(radius, dtype=float), (self.batch,))
        short = np.flatnonzero(radius > self.covered)
        if len(short):
            self.cache._build(self.pos, self.static, short, radius)
            self._refresh()
        return radius

    def _within(self, radius, receivers=None, *, canonical=False) -> np.ndarray:
        """Indices into the candidates of the pairs within ``radius`` (plus slack)."""
        r = self._ensure(_radius(radius))
        b, _, _, canon, _, d, ri = self._candidates()
        keep = d <= (r[b] if np.ptp(r) else r[0])
        if receivers is not None:
            keep &= np.take(receivers.reshape(-1), ri)
        if canonical:
            keep &= canon
        return np.flatnonzero(keep)

    # -- the queries of the stages ----------------------------------------------------------
    def unique_pairs(self, radius) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(b, i, j)``, one per unordered pair, of the pairs at most ``radius`` apart (a
        float or one per trial) in each trial, plus slack (static pairs left out)."""
        k = self._within(radius, canonical=True)
        b, i, j = self._candidates()[:3]
        return b[k], i[k], j[k]

    def directed_pairs(self, radius, receivers: np.ndarray | None = None):
        """``(b, i, j)`` of the directed pairs within ``radius`` whose receiver does not
        stand still; with ``receivers`` ``(batch, n)`` bool only those whose receiver ``i``
        is one of them."""
        return self.directed_pairs_with_distance(radius, receivers)[:3]

    def directed_pairs_with_distance(self, radius, receivers=None):
        """:meth:`directed_pairs` and their distances ``(P,)`` [m]."""
        k = self._within(radius, receivers)
        b, i, j, _, _, d, _ = self._candidates()
        return b[k], i[k], j[k], d[k]

    def ball_pairs(self, centres: np.ndarray, radii: np.ndarray, receivers: np.ndarray):
        """``(b, i, j)``, ``j != i``, of the UAVs ``j`` within ``radii[b, i]`` (plus slack) of
        ``centres[b, i]`` ``(batch, n, 3)``, for the ``receivers`` ``(batch, n)`` bool: from
        the lists where the ball lies within the covered radius, else from the trial's last
        tree, then cut to the ball at the current positions."""
        if self.cache._ref is None:  # a one-off neighbourhood: build its trees
            self._ensure(0.0)
        rq = _radius(radii)
        far = np.linalg.norm(centres - self.pos, axis=-1) + rq  # reach from p_i
        inside = receivers & ~self.static & (far <= self.covered[:, None])
        out = []
        if np.any(inside):
            b, i, j, _, _, d, ri = self._candidates()
            k = np.flatnonzero(np.take(inside.reshape(-1), ri)
                               & (d <= np.take(far.reshape(-1), ri)))
            out.append((b[k], i[k], j[k]))
        outside = receivers & ~inside
        if np.any(outside) and self.n > 1:
            out.append(self._tree_balls(centres, rq, outside))
        if not out:
            e = np.zeros(0, dtype=np.int64)
            return e, e, e
        b, i, j = (np.concatenate([o[k] for o in out]) for k in range(3))
        row = b * self.n + i
        dc = np.take(self.pos.reshape(-1, 3), b * self.n + j, axis=0) - np.take(
            centres.reshape(-1, 3), row, axis=0)
        keep = (np.einsum("pk,pk->p", dc, dc) <= np.take(rq.reshape(-1), row) ** 2) & (i != j)
        b, i, j = b[keep], i[keep], j[keep]
        if len(out) > 1:
            order = np.argsort((b * self.n + i) * self.n + j, kind="stable")
            b, i, j = b[order], i[order], j[order]
        return b, i, j

    def _tree_balls(self, centres, rq, who):
        """Candidates of the balls of ``who`` from each trial's last tree (radius grown by
        the trial's displacement since), in ``(b, i, j)`` order."""
        bs, is_, js = [], [], []
        for b in np.flatnonzero(np.any(who, axis=1)):
            idx = np.flatnonzero(who[b])
            grow = float(self.delta[b]) + _EPS
            hits = self.cache._trees[b].query_ball_point(centres[b, idx], rq[b, idx] + grow,
                                                         return_sorted=True)
            counts = np.fromiter(map(len, hits), dtype=np.int64, count=len(idx))
            js.append(np.fromiter(chain.from_iterable(hits), dtype=np.int64,
                                  count=int(counts.sum())))
            is_.append(np.repeat(idx, counts))
            bs.append(np.full(int(counts.sum()), b, dtype=np.int64))
        return np.concatenate(bs), np.concatenate(is_), np.concatenate(js)

    def nearest(self) -> np.ndarray:
        """Index of each UAV's nearest neighbour ``(batch, n)`` int (itself when alone, and
        for a static UAV, whose pairs with other static ones are not listed); exact, not
        limited to any cutoff: a UAV with no listed pair within the covered radius is
        looked up in a tree of the current positions."""
        if self._nearest is None:
            out = np.tile(np.arange(self.n), (self.batch, 1))
            best = np.full((self.batch, self.n), np.inf)
            if self.n > 1:
                b, i, j, _, _, d, row = self._candidates()
                k = np.zeros(0, dtype=np.int64)
                if len(row):
                    start = np.flatnonzero(np.r_[True, row[1:] != row[:-1]])
                    low = np.repeat(np.minimum.reduceat(d, start),
                                    np.diff(np.r_[start, len(row)]))
                    k = np.flatnonzero(d == low)
                    first = np.ones(len(k), dtype=bool)
                    first[1:] = row[k[1:]] != row[k[:-1]]  # the lowest j of the row's minimum
                    k = k[first]
                out[b[k], i[k]] = j[k]
                best[b[k], i[k]] = d[k]
                lost = ~self.static & ~(best <= self.covered[:, None])
                lost_trials = np.flatnonzero(np.any(lost, axis=1))
                if len(lost_trials):
                    from scipy.spatial import cKDTree
                for tb in lost_trials:
                    idx = np.flatnonzero(lost[tb])
                    _, nb = cKDTree(self.pos[tb]).query(self.pos[tb, idx], k=2)
                    own = nb[:, 0] == idx  # its own index first unless another coincides
                    out[tb, idx] = np.where(own, nb[:, 1], nb[:, 0])
            self._nearest = out
        return self._nearest

    def nearest_distance(self) -> np.ndarray:
        """Distance from each UAV to its :meth:`nearest` neighbour ``(batch, n)`` [m] (inf
        alone)."""
        if self.n < 2:
            return np.full((self.batch, self.n), np.inf)
        nb = self.nearest()
        pj = np.take_along_axis(self.pos, nb[..., None], axis=1)
        d = np.linalg.norm(self.pos - pj, axis=-1)
        return np.where(nb == np.arange(self.n), np.inf, d)

    def geometry(self, radius: float, *, receivers: np.ndarray | None = None,
                 d_floor: float = 1e-3, tiebreak: np.ndarray | None = None) -> SparseGeometry:
        """The :class:`SparseGeometry` of the pairs within ``radius``."""
        k = self._within(radius, receivers)
        b, i, j, _, diff, d, _ = self._candidates()
        return SparseGeometry(self, (b[k], i[k], j[k]), cutoff=radius, d_floor=d_floor,
                              tiebreak=tiebreak, diff=np.take(diff, k, axis=0), raw=d[k])

