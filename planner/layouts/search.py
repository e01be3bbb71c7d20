"""The search shared by the compact and capture layouts (docs/model.md §8.5): its budget,
the IPOPT call, the record of the best layout and the basin-hopping driver.

Both NLPs (:mod:`planner.layouts.problems`) are nonconvex, so a local solve only finds the
optimum of its own basin. The search is multi-start IPOPT from seed layouts followed by
monotonic basin hopping (Grosso, Jamali, Locatelli & Schoen, "Solving the problem of
packing equal and unequal circles in a circular container", J. Global Optim. 47, 2010):
perturb the best layout, solve locally, keep the result only if it is better.

Determinism. The search ends on counts held in one frozen :class:`SearchBudget` -- IPOPT
starts, basin hops, idle hops (patience) and IPOPT iterations -- and draws every random
number from the caller's generator, so the same seed gives bit-identical slots on any
machine at any load. A wall-clock cap is an explicit opt-in (``time_cap_s``) and is the
only place where the clock steers the search; otherwise time is only reported.

Every layout a solve returns is polished to exact feasibility (``seeds.polish``) and
ranked by its exact objective, whatever IPOPT's status said; a solve whose result violates
a constraint by more than ``FEAS_TOL`` is dropped. Internally ``r = 1``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from planner.interrupt import propagated
from planner.layouts.base import queue_order
from planner.layouts.problems import (CONVERGED, NEAR_PAIRS_FROM_N, TRUST_STEP, Nlp,
                                      near_pairs)
from planner.layouts.seeds import polish, shift_into, violation
from planner.model import checks

__all__ = ["SEARCH_VERSION", "SearchBudget", "Counts", "NlpResult", "NlpFailure", "Clock",
           "Best", "run_ipopt", "run_ipopt_near", "basin_hopping", "common_inputs", "result",
           "trivial", "TRUST_ROUNDS", "ROUNDS_EXCEEDED"]

#: Bump when the search or its default budget changes: the same seed and ``SearchBudget``
#: then give other slots, so layouts cached under the old version must be recomputed.
SEARCH_VERSION = 3  # 3: near-pair NLPs from n = 201 (n <= 200 unchanged)
FEAS_TOL = 1e-6  # [r] largest violation of an IPOPT solution that is still polished and kept
IMPROVE_REL = 1e-7  # [-] relative gain that counts as an improvement (IPOPT is good to ~1e-9)
LARGE_HOPS = 4  # [-] default hops from NEAR_PAIRS_FROM_N on (compact: per chain)
LARGE_PATIENCE = 2  # [-] default patience from NEAR_PAIRS_FROM_N on
LARGE_CAPTURE_HOPS = 2  # [-] default capture hops from NEAR_PAIRS_FROM_N on
TRUST_ROUNDS = 40  # [-] trust-region rounds of one near-pair solve (run_ipopt_near)
#: Status of a near-pair solve whose rounds ran out with a coordinate still on its trust
#: bound: the layout is feasible but not certified a local optimum.
ROUNDS_EXCEEDED = "Trust_Rounds_Exceeded"


def _compact_default(n: int) -> tuple[int, int, int, int]:
    """Default ``(starts, hops, patience, refine)`` of the compact search: chains, hops per
    chain, idle hops that end a chain and chains from the best layout after them, growing
    with ``n`` (the number of basins does) so that every ``n <= 50`` reaches its best-known
    packing at seeds 0-4 (``python -m analysis.records_check``; docs/model.md §8.5).

    Above 45 the chains from the seeds often all end in a basin a few 1e-5 above the
    record (n = 49: 4e-5); chains that go on from the best of them reach it.

    From ``NEAR_PAIRS_FROM_N`` on (near-pair NLPs) one chain of ``LARGE_HOPS`` hops and
    ``LARGE_PATIENCE`` patience, so that one search stays within about a minute."""
    if n >= NEAR_PAIRS_FROM_N:
        return 1, LARGE_HOPS, LARGE_PATIENCE, 0
    patience = 20 + 2 * n if n <= 45 else 3 * n
    starts = 1 if n < 12 else 2 if n <= 30 else 3 if n <= 40 else 4 if n <= 45 else 8
    return starts, 3 * patience, patience, 0 if n <= 45 else 2


def _capture_default(n: int) -> tuple[int, int, int, int]:
    """Default ``(starts, hops, patience, refine)`` of the capture search (a hop is an
    IPOPT solve, ``refine`` is unused); its compact seed uses the compact defaults.
    From ``NEAR_PAIRS_FROM_N`` on: ``(2, LARGE_CAPTURE_HOPS, LARGE_PATIENCE, 0)``."""
    if n >= NEAR_PAIRS_FROM_N:
        return 2, LARGE_CAPTURE_HOPS, LARGE_PATIENCE, 0
    return 4, 10 + n // 2, 8, 0


@dataclass(frozen=True)
class Counts:
    """A :class:`SearchBudget` resolved for one method and size (internal)."""

    starts: int  # [-] IPOPT starts from seed layouts (compact: chains)
    hops: int  # [-] basin hops (compact: per chain)
    patience: int | None  # [-] idle hops in a row that end a chain, None: never
    max_ipopt_iter: int  # [-] iterations of one IPOPT solve
    refine: int = 0  # [-] compact: chains from the best layout, after the ``starts`` chains


@dataclass(frozen=True)
class SearchBudget:
    """How much search a compact or capture layout gets: counts, never wall time.

    ``None`` means the method's default for the size ``n`` (:meth:`resolve`):

    - compact: ``patience = 20 + 2 n`` (``3 n`` above 45), ``hops = 3 patience`` per chain,
      ``starts`` (chains) 1 for ``n < 12``, 2 up to 30, 3 up to 40, 4 up to 45, then 8;
      ``refine`` (chains that go on from the best layout of all chains before them, each
      of the same ``hops`` and ``patience``) 0 up to 45, then 2;
    - capture: ``starts = 4``, ``hops = 10 + n // 2``, ``patience = 8``.

    The capture search first runs the whole compact search with the same budget: its
    compact seed is the compact layout of the same seed.
    """

    starts: int | None = None  # [-] IPOPT starts from seed layouts (compact: one chain each)
    hops: int | None = None  # [-] basin hops (compact: per chain)
    patience: int | None = None  # [-] hops in a row without a new record that end a chain
    max_ipopt_iter: int = 200  # [-] iterations of one IPOPT solve
    time_cap_s: float | None = None  # [s] opt-in wall-clock cap; None: none. Load-dependent!
    refine: int | None = None  # [-] compact: chains from the best layout after ``starts``

    def __post_init__(self) -> None:
        for name in ("starts", "hops", "refine"):
            if getattr(self, name) is not None:
                checks.count(name, getattr(self, name), minimum=0)
        if self.patience is not None:
            checks.count("patience", self.patience)
        checks.count("max_ipopt_iter", self.max_ipopt_iter)
        if self.time_cap_s is not None:
            checks.positive("time_cap_s", self.time_cap_s)

    def resolve(self, method: str, n: int) -> Counts:
        """The counts for ``method`` (``"compact"`` or ``"capture"``) and ``n`` slots."""
        starts, hops, patience, refine = (_compact_default if method == "compact"
                                          else _capture_default)(n)
        return Counts(starts if self.starts is None else self.starts,
                      hops if self.hops is None else self.hops,
                      patience if self.patience is None else self.patience,
                      self.max_ipopt_iter,
                      refine if self.refine is None else self.refine)


@dataclass(frozen=True)
class NlpResult:
    """Best layout of a multi-start IPOPT search.

    Attributes
    ----------
    slots : (n, 2) float ndarray, m
        Plane coordinates around ``T1``, nearest first (ties by angle in ``[0, 2 pi)``);
        pairwise ``>= 2 r`` apart and on the admissible side of the ground constraint.
    objective : float
        ``compact``: enclosing radius ``R = r + max_i |s_i|`` [m] of ``slots``.
        ``capture``: exact capture probability of ``slots`` (noncentral chi-square).
    status : str
        IPOPT ``return_status`` of the solve that produced ``slots``; ``"trivial"`` for
        ``n = 1`` (no solve needed); ``"seed:<kind>"`` when no capture solve improved on
        the best seed layout (``compact``, ``hex``, ``ring``), which is then returned, or
        (near pairs, ``n >= 201``) no compact solve on the squeezed hex seed;
        ``ROUNDS_EXCEEDED`` when a near-pair solve ran out of trust-region rounds.
    success : bool
        ``status`` is ``Solve_Succeeded``, ``Solved_To_Acceptable_Level`` or ``trivial``.
    iterations : int
        IPOPT iterations summed over all solves.
    solve_s : float, s
        Wall time of the whole search, solver construction included (reported only).
    starts : int
        Number of IPOPT solves (for ``capture`` including those of its compact seed).
    hops : int
        Basin hops made (for ``capture`` including those of its compact seed).
    solver : str
        ``"ipopt"``.
    """

    slots: np.ndarray
    objective: float
    status: str
    success: bool
    iterations: int
    solve_s: float
    starts: int
    hops: int = 0
    solver: str = "ipopt"


class NlpFailure(RuntimeError):
    """No IPOPT solve produced a feasible layout; ``status`` is the last solve's status."""

    def __init__(self, message: str, status: str) -> None:
        super().__init__(f"{message} (last IPOPT status: {status})")
        self.status = status


# ===================================================================== inputs
def _check_halfplane(halfplane, radius: float) -> tuple[np.ndarray, float] | None:
    """Validate ``(g, h)``; return it for ``r = 1``: unit ``g`` and ``h / (|g| r)``.

    ``None`` for no constraint (``g = 0`` with ``h <= 0`` is vacuous, so also ``None``).
    """
    if halfplane is None:
        return None
    try:
        g, h = halfplane
    except (TypeError, ValueError):
        raise ValueError(f"halfplane must be a pair (g, h) with g a 2-vector and h a float, "
                         f"got {halfplane!r}") from None
    g = checks.finite_array("halfplane normal g", g)
    h = checks.real("halfplane offset h", h)
    if g.shape != (2,):
        raise ValueError(f"halfplane normal g must be a 2-vector, got shape {g.shape}")
    norm = float(np.linalg.norm(g))
    if norm == 0.0:
        if h <= 0.0:
            return None
        raise ValueError(f"halfplane has g = 0 and h = {h} > 0: no slot is admissible")
    return g / norm, h / (norm * radius)


def common_inputs(n, safety_radius, halfplane, budget, rng):
    """Validated ``(n, r, hp, budget, rng)`` of a layout solve (``hp`` for ``r = 1``)."""
    n = checks.count("n", n)
    r = checks.positive("safety_radius", safety_radius)
    hp = _check_halfplane(halfplane, r)
    if budget is None:
        budget = SearchBudget()
    elif not isinstance(budget, SearchBudget):
        raise ValueError(f"budget must be a SearchBudget or None, got {type(budget).__name__}")
    return n, r, hp, budget, checks.generator("rng", rng)


# ===================================================================== bookkeeping
class Clock:
    """Wall time of a search: always reported, and it ends the search only when the
    budget opted in to a cap (``time_cap_s``)."""

    def __init__(self, cap_s: float | None) -> None:
        self.t0 = time.perf_counter()
        self.cap_s = cap_s

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def expired(self) -> bool:
        return self.cap_s is not None and self.elapsed() >= self.cap_s


@dataclass
class Best:
    """Mutable record of a search (internal): best polished layout (``r = 1``) and counts.

    Layouts are ranked by their exact score (minimised); the kept score never increases.
    """

    pts: np.ndarray | None = None
    score: float = math.inf
    status: str = ""
    converged: bool = False
    last_status: str = "not solved"
    iterations: int = 0
    starts: int = 0
    feasible: int = 0
    hops: int = 0

    def offer(self, pts: np.ndarray, score: float, status: str) -> bool:
        """Keep ``pts`` if its exact score is lower; True if that is an improvement (a
        relative gain above ``IMPROVE_REL``).

        A converged solve that ends within ``IMPROVE_REL`` of the kept score, but not below
        it, certifies the kept layout: its status is taken over, its points are not.
        """
        converged = status in CONVERGED
        if self.pts is None:
            self.pts, self.score, self.status, self.converged = pts, score, status, converged
            return True
        tol = IMPROVE_REL * max(1.0, abs(self.score))
        if score < self.score:
            improved = score < self.score - tol
            certified = self.converged and not converged and not improved
            self.pts, self.score = pts, score
            if not certified:
                self.status, self.converged = status, converged
            return improved
        if converged and not self.converged and score <= self.score + tol:
            self.status, self.converged = status, True
        return False


def run_ipopt(nlp: Nlp, x0: np.ndarray, params: np.ndarray, best: Best, n: int,
              hp) -> tuple[np.ndarray | None, str]:
    """One IPOPT solve from ``x0``; the polished layout (or ``None`` if infeasible) and
    the IPOPT status. Counts the solve and its iterations in ``best``."""
    x, status = _solve(nlp, x0, params, nlp.lbx, nlp.ubx, best)
    return _kept(x, n, hp, best), status


def _solve(nlp: Nlp, x0: np.ndarray, params: np.ndarray, lbx: np.ndarray, ubx: np.ndarray,
           best: Best) -> tuple[np.ndarray, str]:
    """One IPOPT solve within ``lbx``/``ubx``, counted in ``best``: the solution vector and
    the IPOPT status."""
    with propagated():  # a Ctrl-C that CasADi catches inside IPOPT is raised again here
        sol = nlp.solver(x0=x0, p=params, lbg=nlp.lbg, ubg=nlp.ubg, lbx=lbx, ubx=ubx)
    stats = nlp.solver.stats()
    best.starts += 1
    best.iterations += int(stats["iter_count"])
    best.last_status = status = str(stats["return_status"])
    return np.asarray(sol["x"], dtype=float).ravel(), status


def _kept(x: np.ndarray, n: int, hp, best: Best) -> np.ndarray | None:
    """The polished layout of solution vector ``x`` (counted feasible in ``best``), or
    ``None`` if it is not finite or violates a constraint by more than ``FEAS_TOL``."""
    pts = x[:2 * n].reshape(n, 2)
    if not np.all(np.isfinite(pts)) or violation(pts, hp) > FEAS_TOL:
        return None
    best.feasible += 1
    return polish(pts, hp)


def run_ipopt_near(build, x0: np.ndarray, params: np.ndarray, best: Best, n: int, hp,
                   lbx: np.ndarray, ubx: np.ndarray, rounds: int = TRUST_ROUNDS,
                   log: list | None = None) -> tuple[np.ndarray | None, str]:
    """``run_ipopt`` on near pairs only, in trust-region rounds
    (:mod:`planner.layouts.problems`): ``build(pairs)`` gives the NLP of a pair set. Each
    round constrains the pairs within ``NEAR_CUTOFF`` of its start and bounds the slot
    coordinates to ``TRUST_STEP`` about it (inside ``lbx``/``ubx``, the bounds of every
    variable); the rounds end when one converges with no coordinate on a trust bound (a
    local optimum of the all-pairs NLP) or after ``rounds`` rounds (status
    ``ROUNDS_EXCEEDED``). Every round is counted in ``best`` as a solve; ``log`` (if given)
    gets ``(pairs, iterations, status, layout)`` of each round. Feasibility is checked over
    all pairs."""
    x = np.clip(np.asarray(x0, dtype=float).ravel(), lbx, ubx)
    status = "not solved"
    for _ in range(rounds):
        pairs = near_pairs(x[:2 * n].reshape(n, 2))
        lo, hi = lbx.copy(), ubx.copy()
        lo[:2 * n] = np.maximum(lbx[:2 * n], x[:2 * n] - TRUST_STEP)
        hi[:2 * n] = np.minimum(ubx[:2 * n], x[:2 * n] + TRUST_STEP)
        iterations = best.iterations
        new, status = _solve(build(pairs), x, params, lo, hi, best)
        if log is not None:
            log.append((len(pairs), best.iterations - iterations, status,
                        new[:2 * n].reshape(n, 2).copy()))
        if not np.all(np.isfinite(new)):
            return None, status
        tol = 1e-7 * TRUST_STEP
        on_bound = ((new <= lo + tol) & (lo > lbx)) | ((new >= hi - tol) & (hi < ubx))
        x = new
        if status in CONVERGED and not on_bound[:2 * n].any():
            break
    else:
        best.last_status = status = ROUNDS_EXCEEDED
    return _kept(x, n, hp, best), status


def basin_hopping(best: Best, counts: Counts, clock: Clock, hop) -> None:
    """Up to ``counts.hops`` calls of ``hop()`` (one basin hop; True if it improved the
    best), ending early after ``counts.patience`` idle hops in a row or at the opt-in time
    cap (checked before each hop, so one hop may overrun it)."""
    stall = 0
    for _ in range(counts.hops):
        if clock.expired() or (counts.patience is not None and stall >= counts.patience):
            break
        best.hops += 1
        stall = 0 if hop() else stall + 1


def result(best: Best, r: float, clock: Clock, objective_of, what: str) -> NlpResult:
    """The :class:`NlpResult` of a finished search, slots in metres and queue order."""
    if best.pts is None:
        raise NlpFailure(f"no feasible {what} layout in {best.starts} IPOPT solves",
                         best.last_status)
    slots = best.pts * r
    slots = slots[queue_order(slots)]
    return NlpResult(slots, float(objective_of(slots)), best.status, best.status in CONVERGED,
                     best.iterations, clock.elapsed(), best.starts, best.hops)


def trivial(hp, r: float, clock: Clock, objective_of) -> NlpResult:
    """``n = 1``: the admissible point nearest ``T1`` is optimal for both objectives."""
    slot = shift_into(np.zeros((1, 2)), hp) * r
    return NlpResult(slot, float(objective_of(slot)), "trivial", True, 0, clock.elapsed(),
                     0, 0)
