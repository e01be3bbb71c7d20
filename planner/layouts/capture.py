"""The ``capture`` layout: disjoint disks holding the most Gaussian mass (docs/model.md §8.4).

The threat crosses the plane at ``X ~ Normal(0, sigma^2 I_2)``; maximise
``P(X in union of disks) = sum_i p(s_i)`` (the disks are disjoint) subject to
``|s_i - s_j| >= 2 r`` and ``g . s_i >= h``. Inside the NLP (:mod:`planner.layouts.problems`)
``p`` is the Poisson series of :mod:`planner.layouts.series`; the reported objective is
always the exact ``planner.model.geometry.capture_prob`` of the returned slots.

Search (docs/model.md §8.5; the driver is :mod:`planner.layouts.search`):

1. Candidates: the compact layout (the whole compact search, with the same generator and
   budget, so it is the compact layout of the same seed; remembered if ``solve_compact``
   has just computed it, see ``compact.recall_compact_search``), the hexagonal lattice
   nearest ``T1`` (``planner.layouts.lattice.hex_points``, admissible points only) and
   concentric ring layouts, all exactly feasible. The best of them by exact capture probability is
   the starting record, so the result is never below any of them -- in particular never
   below the ``hex`` layout.
2. IPOPT from the ``starts`` best candidates, then basin hopping (perturb the best: move
   one or two disks anywhere, jitter every disk by up to ``0.5 r``, or start from a fresh
   jittered hexagonal patch), an IPOPT solve per hop, until ``hops`` hops or ``patience``
   hops without improvement. Only improvements are kept; a converged solve that ends
   within ``search.IMPROVE_REL`` of the record (not below it) certifies the record, whose
   status then is that solve's. When no solve improved on the best candidate, the status
   is ``"seed:<kind>"``.

Trust box: a disk far out carries ~no mass, so the objective is flat there and the
interior-point barrier would push such disks away without bound. Slots are confined to
``|a|, |b| <= (compact radius + 2 sigma + 2 r)``; the optimum, with every disk as close to
``T1`` as its neighbours allow, lies well inside.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from planner.layouts import search
from planner.layouts.compact import recall_compact_search
from planner.layouts.lattice import hex_points
from planner.layouts.problems import capture_nlp, capture_nlp_pairs, use_near_pairs
from planner.layouts.search import Best, Clock, NlpResult, SearchBudget
from planner.layouts.seeds import (density_radius, disk_uniform, enclosing, hex_nearest,
                                   polish, reflect_into, relax, ring_seed, shift_into)
from planner.layouts.series import series_coefficients
from planner.model import checks
from planner.model.geometry import capture_prob

__all__ = ["solve_capture"]

_JITTER = 0.5  # [r] half-width of the uniform jitter of a basin hop


def _candidates(n: int, hp, compact: np.ndarray | None,
                rng: np.random.Generator) -> list[tuple[str, np.ndarray]]:
    """The exactly feasible starting layouts of the capture search (module docstring)."""
    out = [("compact", compact)] if compact is not None else []
    if hp is None:
        lattice = hex_points(n, 2.0)
    else:
        g, h = hp
        lattice = hex_points(n, 2.0, keep=lambda p: p @ g >= h - 1e-12)
    out.append(("hex", polish(lattice, hp)))
    for inner in range(min(n, 3) + 1):
        ring = shift_into(ring_seed(n, inner, rng), hp)
        out.append(("ring", polish(relax(ring, enclosing(ring), hp), hp)))
    return out


def solve_capture(n: int, safety_radius: float, sigma: float, *, rng: np.random.Generator,
                  halfplane: tuple[np.ndarray, float] | None = None,
                  budget: SearchBudget | None = None,
                  near_pairs: bool | None = None) -> NlpResult:
    """Maximum-capture layout: disjoint disks holding the most Gaussian mass.

    ``max P(X in union_i D(s_i, r)), X ~ Normal(0, sigma^2 I_2)``, ``s.t.
    |s_i - s_j| >= 2 r, g . s_i >= h``, from the best of the compact, hex and ring layouts
    by multi-start IPOPT and basin hopping (module docstring).

    Parameters
    ----------
    n : int
        Number of slots, ``>= 1``.
    safety_radius : float, m
        Coverage-disk radius ``r``.
    sigma : float, m
        Standard deviation of the crossing point per plane axis; ``sigma >= ~0.04 r``.
    rng : numpy.random.Generator
        Source of every random seed and perturbation (the same state, the same slots).
    halfplane : (g, h) or None
        Ground constraint ``g . s_i >= h`` as in ``solve_compact``.
    budget : SearchBudget or None
        Counts that end the search (its compact seed search included); ``None``: the
        defaults for ``n``.
    near_pairs : bool or None
        Near-pair NLPs as in ``solve_compact`` (its compact seed too); ``None``: from
        ``planner.layouts.problems.NEAR_PAIRS_FROM_N`` on.

    Returns
    -------
    NlpResult
        ``objective``: exact capture probability, ``planner.model.geometry.capture_prob`` of
        ``slots``; never below that of the hex, compact or ring layouts.

    Raises
    ------
    ValueError
        Bad ``n``, ``safety_radius``, ``sigma``, ``halfplane``, ``budget``, ``rng``.
    NlpFailure
        No capture IPOPT solve produced a feasible layout.
    """
    n, r, hp, budget, rng = search.common_inputs(n, safety_radius, halfplane, budget, rng)
    sigma = checks.positive("sigma", sigma)
    coefficients = series_coefficients(sigma / r)
    clock = Clock(budget.time_cap_s)

    def objective(slots: np.ndarray) -> float:
        return capture_prob(slots, r, sigma)

    if n == 1:
        return search.trivial(hp, r, clock, objective)
    near = use_near_pairs(n, near_pairs)
    compact = recall_compact_search(n, hp, rng, budget.resolve("compact", n), clock, near)
    best = _capture_search(n, r, sigma, hp, coefficients, compact, rng, budget, clock, near)
    if best.feasible == 0:
        raise search.NlpFailure(f"no feasible capture layout in {best.starts - compact.starts}"
                                f" IPOPT solves", best.last_status)
    return search.result(best, r, clock, objective, "capture")


def _capture_search(n: int, r: float, sigma: float, hp, coefficients: np.ndarray,
                    compact: Best, rng: np.random.Generator, budget: SearchBudget,
                    clock: Clock, near: bool = False) -> Best:
    """Candidates, IPOPT from the best of them, then basin hopping (module docstring)."""
    counts = budget.resolve("capture", n)
    params = np.r_[coefficients, 0.5 * (r / sigma) ** 2]
    if hp is not None:
        params = np.r_[params, hp[0], hp[1]]
    reach = density_radius(n) if compact.pts is None else enclosing(compact.pts)
    box = reach + 2.0 * sigma / r + 2.0
    lbx, ubx = np.full(2 * n, -box), np.full(2 * n, box)
    if near:
        def build(pairs):  # run_ipopt_near sets the variable bounds of every round
            return capture_nlp_pairs(n, hp is not None, len(coefficients),
                                     counts.max_ipopt_iter, pairs)

        def ipopt(x0):
            return search.run_ipopt_near(build, x0, params, best, n, hp, lbx, ubx)
    else:
        nlp = replace(capture_nlp(n, hp is not None, len(coefficients), counts.max_ipopt_iter),
                      lbx=lbx, ubx=ubx)

        def ipopt(x0):
            return search.run_ipopt(nlp, x0, params, best, n, hp)
    best = Best(starts=compact.starts, iterations=compact.iterations, hops=compact.hops)

    def score(pts: np.ndarray) -> float:
        return -capture_prob(pts * r, r, sigma)

    def solve(start: np.ndarray) -> bool:
        """IPOPT from ``start``; True if the exact capture improved."""
        pts, status = ipopt(start.ravel())
        return pts is not None and best.offer(pts, score(pts), status)

    candidates = _candidates(n, hp, compact.pts, rng)
    scores = [score(pts) for _, pts in candidates]
    order = np.argsort(scores, kind="stable")
    best.offer(candidates[order[0]][1], scores[order[0]], f"seed:{candidates[order[0]][0]}")
    for k in order[:counts.starts]:
        if clock.expired():
            break
        solve(candidates[k][1])

    def hop() -> bool:
        return solve(_hop_start(n, best.pts, hp, rng))

    search.basin_hopping(best, counts, clock, hop)
    return best


def _hop_start(n: int, pts: np.ndarray, hp, rng: np.random.Generator) -> np.ndarray:
    """The start of one capture basin hop (module docstring)."""
    u = rng.random()
    if u < 0.25:
        start = hex_nearest(n, rng.uniform(-1.0, 1.0, 2), rng.uniform(0, 2 * math.pi))
        return shift_into(start + rng.uniform(-0.2, 0.2, (n, 2)), hp)
    if u < 0.625:
        start = pts.copy()
        moved = rng.choice(n, int(rng.integers(1, min(2, n) + 1)), replace=False)
        start[moved] = disk_uniform(len(moved), enclosing(pts), rng)
        return reflect_into(start, hp)
    return reflect_into(pts + rng.uniform(-_JITTER, _JITTER, (n, 2)), hp)
