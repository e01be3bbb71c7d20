"""Safety: the braking guard of the hybrid law and continuous-time pair accounting
(docs/model.md §3, §6).

Braking guard. For the pair ``(i, j)``, ``u_ij = hat(p_j - p_i)``, UAV ``i``'s approach speed
``v_i . u_ij`` is capped at ``f sqrt(2 a_b (d_ij - d_stop))`` so that, decelerating at ``a_b``,
it stops before it is within ``d_stop`` of ``j``'s current position; ``f = sqrt(1/2)`` (the
braking distance split) when ``j`` approaches too, else 1. ``a_b`` is a fraction of the
scenario's ``a_max`` (see :class:`planner.executor.laws.HybridLaw`).

Pair accounting. Along a step the UAVs move on straight segments ``p0 -> p1``; for a pair,
``r(s) = r0 + s dr``, ``s in [0, 1]``, is closest at ``s* = clip(-r0.dr / |dr|^2, 0, 1)``.
A violation (collision) is the onset of a pair closer than ``d_safe`` (``d_collide``): counted
when the segment minimum is below the threshold and the distance at the start of the step is
not (a pair closer than the threshold at ``t = 0`` counts once then).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from planner.executor import fields
from planner.model.scenario import Scenario

__all__ = ["braking_guard", "SafetyTally", "start_tally", "tally_step", "start_tally_sparse",
           "tally_step_sparse", "tally_cutoff", "close_pairs"]


def braking_guard(v_star: np.ndarray, geom: fields.PairGeometry, hovering: np.ndarray, *,
                  a_brake: float, stop_distance: float, iterations: int = 2) -> np.ndarray:
    """Limit each UAV's speed toward every neighbour to what it can still brake from.

    A neighbour flying away may still stop at once (UAVs hover with ``v = 0`` on arrival), so
    it is never credited with its speed. The excess is removed from the approach component of
    ``v_i``; all pairs are corrected at once (``iterations`` Jacobi sweeps).

    Parameters
    ----------
    v_star : (batch, n, 3) float, m/s — desired velocities
    geom : PairGeometry
    hovering : (batch, n) bool
    a_brake : float, m/s^2 — deceleration budget (at most the vehicle's ``a_max``)
    stop_distance : float, m
    """
    v = np.where(hovering[..., None], 0.0, v_star)
    if not isinstance(geom, fields.PairGeometry):
        return _braking_guard_sparse(v, geom, a_brake=a_brake, stop_distance=stop_distance,
                                     iterations=iterations)
    full = np.sqrt(2.0 * a_brake * np.maximum(0.0, geom.distance - stop_distance))
    for _ in range(iterations):
        on_receiver, theirs = geom.projections(v)
        own = -on_receiver  # v_i . hat(p_j - p_i): i's approach speed toward j
        # theirs = v_j . hat(p_i - p_j): j's approach speed toward i
        vlim = np.where(theirs > 0, full * np.sqrt(0.5), full)
        excess = np.maximum(0.0, own - vlim)
        if not np.any(excess):
            break
        v = v + geom.weighted_sum(excess)  # remove excess along hat(p_j - p_i)
    return v


def _guard_balls(v, pos, a_brake, stop_distance):
    """Per UAV, a ball holding every neighbour the guard can act on at velocity ``v``.

    The excess toward ``j`` is positive only if ``v_i . u > sqrt(a_b (d - d_stop))``, the
    smaller of the two limits, with ``u = hat(p_j - p_i)``; so ``j`` lies at
    ``r < d_stop + A cos(theta)``, ``A = |v_i|^2 / a_b``, ``theta`` the angle between ``v_i``
    and ``u``: inside the ball of radius ``A/2 + d_stop`` centred ``A/2`` ahead of ``p_i``
    along ``v_i`` (``r^2 - A r cos(theta) <= d_stop (A + d_stop)``). Returns the centres
    ``(batch, n, 3)``, the radii ``(batch, n)`` and the moving UAVs (``v_i != 0``)."""
    speed2 = np.einsum("bik,bik->bi", v, v)
    half = 0.5 * speed2 / a_brake
    speed = np.sqrt(speed2)
    centre = pos + v * (half / np.maximum(speed, 1e-300))[..., None]
    return centre, half + stop_distance, speed > 0


def _braking_guard_sparse(v, geom, *, a_brake, stop_distance, iterations):
    """:func:`braking_guard` on the pairs of each moving UAV's :func:`_guard_balls`, queried
    from the pair lists of ``geom.hood`` with room to spare (5 % and 0.5 m); before a sweep,
    the UAVs whose balls left the queried ones are queried again (only those): the same
    result as the dense guard (a pair outside a ball adds exactly 0, and the pairs stay in
    the ``(b, i, j)`` order whichever were queried when)."""
    hood = geom.hood
    n = geom.pos.shape[1]
    pg = None
    for _ in range(iterations):
        centre, radius, moving = _guard_balls(v, geom.pos, a_brake, stop_distance)
        pairs = None
        if pg is None:
            q_centre, q_radius, q_moving = centre, 1.05 * radius + 0.5, moving
            pairs = hood.ball_pairs(q_centre, q_radius, q_moving)
        else:
            # a ball inside the queried one: |c - c_q| + r <= r_q
            gap = np.linalg.norm(centre - q_centre, axis=-1) + radius - q_radius
            redo = moving & ((gap > 0) | ~q_moving)
            if np.any(redo):
                q_centre = np.where(redo[..., None], centre, q_centre)
                q_radius = np.where(redo, 1.05 * radius + 0.5, q_radius)
                q_moving = q_moving | redo
                new = hood.ball_pairs(q_centre, q_radius, redo)
                old = ~redo[pg.b, pg.i]
                b, i, j = (np.concatenate([x[old], y]) for x, y in zip((pg.b, pg.i, pg.j), new))
                order = np.argsort((b * n + i) * n + j, kind="stable")
                pairs = b[order], i[order], j[order]
        if pairs is not None:
            pg = geom.with_pairs(pairs, cutoff=np.inf)
            full = np.sqrt(2.0 * a_brake * np.maximum(0.0, pg.distance - stop_distance))
        own = -pg.project(v)  # v_i . hat(p_j - p_i)
        theirs = pg.project_source(v)  # v_j . hat(p_i - p_j)
        vlim = np.where(theirs > 0, full * np.sqrt(0.5), full)
        excess = np.maximum(0.0, own - vlim)
        if not np.any(excess):
            break
        v = v + pg.weighted_sum(excess)
    return v


def _segment_min_distance(p0: np.ndarray, p1: np.ndarray, d0: np.ndarray):
    """Minimum pair distance along straight segments ``p0 -> p1`` ``(batch, n, 3)``.

    Every dot product of ``r0``, ``dr`` is a Gram-matrix entry, so no ``(batch, n, n, 3)``
    array is built.

    Parameters
    ----------
    p0, p1 : (batch, n, 3) float, m
    d0 : (batch, n, n) float, m — pair distances at ``p0``

    Returns
    -------
    seg_min, d1 : (batch, n, n) float, m — minimum along the segment, distance at ``p1``
    """
    p = p0 - p0.mean(axis=1, keepdims=True)
    q = p1 - p0
    pq = p @ q.transpose(0, 2, 1)  # p_i . q_j
    qq = q @ q.transpose(0, 2, 1)
    dq = np.diagonal(qq, axis1=1, axis2=2)
    dpq = np.diagonal(pq, axis1=1, axis2=2)
    r0r0 = d0 * d0
    r0d = dpq[:, :, None] + dpq[:, None, :] - pq - pq.transpose(0, 2, 1)
    dd = dq[:, :, None] + dq[:, None, :] - 2 * qq
    s = np.clip(-r0d / np.maximum(dd, 1e-300), 0.0, 1.0)
    seg = np.sqrt(np.maximum(r0r0 + s * (2 * r0d + s * dd), 0.0))
    d1 = np.sqrt(np.maximum(r0r0 + 2 * r0d + dd, 0.0))
    return seg, d1


@lru_cache(maxsize=8)
def _upper(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Index arrays of the pairs ``i < j`` of ``n`` UAVs (computed once per ``n``)."""
    return np.triu_indices(n, 1)


@dataclass(frozen=True)
class SafetyTally:
    """Running safety account of a batch.

    Attributes
    ----------
    distance : (batch, n, n) float, m — pair distances at the current positions (the fields
        reuse them); None on the sparse path
    violations, collisions : (batch,) int — onsets so far
    min_pair : (batch,) float, m — smallest pair distance so far (``inf`` for one UAV)
    """

    distance: np.ndarray
    violations: np.ndarray
    collisions: np.ndarray
    min_pair: np.ndarray


def start_tally(pos: np.ndarray, scenario: Scenario) -> SafetyTally:
    """The account at ``t = 0`` for positions ``pos`` ``(batch, n, 3)``."""
    batch, n = pos.shape[:2]
    iu = _upper(n)
    dist = fields.pair_distance(pos)
    d0 = dist[:, iu[0], iu[1]]
    return SafetyTally(
        distance=dist,
        violations=np.sum(d0 < scenario.separation, axis=1),
        collisions=np.sum(d0 < scenario.collide_distance, axis=1),
        min_pair=d0.min(axis=1) if n > 1 else np.full(batch, np.inf))


def tally_step(tally: SafetyTally, p0: np.ndarray, p1: np.ndarray,
               scenario: Scenario) -> SafetyTally:
    """The account after the step ``p0 -> p1`` ``(batch, n, 3)``."""
    n = p0.shape[1]
    if n < 2:
        return tally
    iu = _upper(n)
    seg_full, dist_new = _segment_min_distance(p0, p1, tally.distance)
    seg = seg_full[:, iu[0], iu[1]]
    start_d = tally.distance[:, iu[0], iu[1]]
    return SafetyTally(
        distance=dist_new,
        violations=tally.violations + np.sum((seg < scenario.separation)
                                             & (start_d >= scenario.separation), axis=1),
        collisions=tally.collisions + np.sum((seg < scenario.collide_distance)
                                             & (start_d >= scenario.collide_distance), axis=1),
        min_pair=np.minimum(tally.min_pair, seg.min(axis=1)))


def start_tally_sparse(pos: np.ndarray, scenario: Scenario, hood) -> SafetyTally:
    """:func:`start_tally` from the pair lists ``hood`` (:class:`planner.executor.neighbors.
    Neighbourhood` of ``pos``): the least pair distance is each UAV's nearest neighbour's;
    no pair distance array is kept (``distance`` is None)."""
    batch, n = pos.shape[:2]
    return SafetyTally(
        distance=None,
        violations=_count_closer(pos, hood, scenario.separation),
        collisions=_count_closer(pos, hood, scenario.collide_distance),
        min_pair=hood.nearest_distance().min(axis=1) if n > 1 else np.full(batch, np.inf))


def _count_closer(pos, hood, distance):
    b, i, j = hood.unique_pairs(distance)
    d = np.linalg.norm(pos[b, i] - pos[b, j], axis=-1)
    return np.bincount(b[d < distance], minlength=pos.shape[0]).astype(np.int64)


def tally_step_sparse(tally: SafetyTally, p0: np.ndarray, p1: np.ndarray,
                      scenario: Scenario, hood) -> SafetyTally:
    """:func:`tally_step` on the pairs that can matter, from the pair lists ``hood`` of ``p0``
    (:class:`planner.executor.neighbors.Neighbourhood`; pairs of two hovering UAVs, at a
    constant distance the account already holds, are left out).

    A pair's distance changes by at most ``|dx_i| + |dx_j| <= 2 m_b`` along the step (``m_b``
    the largest displacement of trial ``b``), so only pairs closer than
    ``max(d_safe, d_collide, min_pair) + 2 m_b`` at ``p0`` can start a violation or a
    collision or lower the minimum: those are the pairs tallied, the same counts and
    minimum as the dense tally."""
    if p0.shape[1] < 2:
        return tally
    sc = scenario
    step = np.linalg.norm(p1 - p0, axis=-1).max(axis=1)
    reach = np.maximum(np.maximum(sc.separation, sc.collide_distance), tally.min_pair)
    b, i, j = hood.unique_pairs(reach + 2.0 * step)
    r0 = p0[b, i] - p0[b, j]
    dr = (p1[b, i] - p1[b, j]) - r0
    r0r0 = np.einsum("pk,pk->p", r0, r0)
    r0d = np.einsum("pk,pk->p", r0, dr)
    dd = np.einsum("pk,pk->p", dr, dr)
    s = np.clip(-r0d / np.maximum(dd, 1e-300), 0.0, 1.0)
    seg = np.sqrt(np.maximum(r0r0 + s * (2 * r0d + s * dd), 0.0))
    start_d = np.sqrt(r0r0)
    batch = p0.shape[0]

    def onsets(threshold):
        hit = (seg < threshold) & (start_d >= threshold)
        return np.bincount(b[hit], minlength=batch).astype(np.int64)

    low = np.full(batch, np.inf)
    np.minimum.at(low, b, seg)
    return SafetyTally(distance=None,
                       violations=tally.violations + onsets(sc.separation),
                       collisions=tally.collisions + onsets(sc.collide_distance),
                       min_pair=np.minimum(tally.min_pair, low))


def tally_cutoff(scenario: Scenario) -> float:
    """[m] The radius :func:`tally_step_sparse` asks for while the least distance so far is
    within ``max(d_safe, d_collide)``: that plus twice a step at the profile's
    ``speed_bound`` (``v_max`` for the point mass)."""
    sc = scenario
    return float(max(sc.separation, sc.collide_distance)
                 + 2.0 * sc.profile.speed_bound * sc.dt)


def close_pairs(pos: np.ndarray, distance: float, hood=None) -> np.ndarray:
    """Number of pairs closer than ``distance`` in each trial of ``pos`` ``(batch, n, 3)``
    (from the pair lists ``hood`` of ``pos`` if given, else dense)."""
    n = pos.shape[1]
    if n < 2 or distance <= 0:
        return np.zeros(pos.shape[0], dtype=np.int64)
    if hood is not None:
        return _count_closer(pos, hood, distance)
    iu = _upper(n)
    return np.sum(fields.pair_distance(pos)[:, iu[0], iu[1]] < distance, axis=1)
