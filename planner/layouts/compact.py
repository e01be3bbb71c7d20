"""The ``compact`` layout: minimum enclosing radius, i.e. equal circles in a circle
(docs/model.md §8.3).

``min rho  s.t.  |s_i| <= rho, |s_i - s_j| >= 2 r, g . s_i >= h`` (the NLP is in
:mod:`planner.layouts.problems`). The enclosing radius is ``R = rho + r``; ``R / r`` is the
ratio of the "circles in a circle" tables (E. Specht, Packomania; the best-known values are
in :mod:`planner.layouts.records`).

Search (docs/model.md §8.3, §8.5): relaxation-screened basin hopping in ``starts`` chains
(the driver is :mod:`planner.layouts.search`).

1. Seeds -- hexagonal patches, concentric rings and shells (:mod:`planner.layouts.seeds`)
   -- are relaxed by the penalty method in a container of the density guess and ranked by
   their radius once made feasible; chain ``k`` starts with an IPOPT solve from the
   ``k``-th best (further chains from fresh random shells). Then ``refine`` chains (two
   above 45 disks by default) each start from the best layout of all chains so far: above
   45 the chains from the seeds often all stall in a basin a few 1e-5 above the record.
2. Each basin hop perturbs a layout -- moves one or two outermost disks into the largest
   holes, moves one to three disks anywhere, or jitters every disk by up to
   ``0.1 .. 0.8 r``, with equal odds -- and relaxes it in a container just inside the
   chain's record radius (a log-uniform ``1e-5 .. 3e-3`` relative shrink). A relaxed
   layout that, made feasible, beats the record goes to IPOPT (a feasible layout of the
   record's own basin can never beat it, so IPOPT is spent on new basins only). Half the
   hops start from the record itself, each with its own shrink. The other half work in
   *episodes*: one container, and a current layout that a hop's result replaces when its
   overlap energy is lower -- the energy says how far a layout is from fitting, which
   guides the search between basins where the radius alone gives no signal. An episode
   ends at a new record or after ``_EPISODE_PATIENCE`` hops without a lower energy; a chain
   after ``hops`` hops, or ``patience`` hops without a new record.

This is the monotonic basin hopping of Grosso, Jamali, Locatelli & Schoen (J. Global Optim.
47, 2010) screened as in the quasi-physical (penalty) methods for circle packing (e.g. Huang
& Ye, "Quasi-physical global optimization method for solving the equal circle packing
problem", Sci. China Inf. Sci. 54, 2011), whose vacancy moves inspired the hole moves.

Slots come nearest ``T1`` first, ties by angle in ``[0, 2 pi)`` (``layouts.queue_order``).
"""

from __future__ import annotations

import copy
import math
from collections import OrderedDict

import numpy as np

from planner.layouts import search
from planner.layouts.problems import (NEAR_PAIRS_FROM_N, compact_nlp, compact_nlp_pairs,
                                      use_near_pairs)
from planner.layouts.search import Best, Clock, Counts, NlpResult, SearchBudget
from planner.layouts.lattice import hex_unit
from planner.layouts.seeds import (density_radius, disk_uniform, enclosing, hex_nearest,
                                   largest_holes, overlap_energy, polish, reflect_into,
                                   relax, ring_seed, shell_seed, shift_into, squeeze)

__all__ = ["solve_compact", "compact_search", "recall_compact_search", "forget"]

_RELAX_GAP = (1e-5, 3e-3)  # [-] range of the log-uniform container shrink rho_t / rho_best
_JITTER = (0.1, 0.8)  # [r] range of the half-width of the uniform jitter of a hop
_EPISODE_PATIENCE = 30  # [-] hops without lower overlap energy that end a container episode
_RECORD_SHARE = 0.5  # [-] share of hops from the chain's record (the rest from its episode)
_SQUEEZE_STEPS = 6  # [-] container bisections that tighten a near-pair chain's start
_HEX_CENTRES = (np.zeros(2), np.array([1.0, 1.0 / math.sqrt(3.0)]), np.array([1.0, 0.0]))


def _seed_layouts(n: int, guess: float, hp, rng: np.random.Generator) -> list[np.ndarray]:
    """Hexagonal patches about a lattice point, a triangle centre and an edge midpoint,
    ring seeds with inner cores of 0 .. 5 disks, and shells whose outer ring, on the
    container of radius ``guess``, holds 70 .. 100 % of the disks that fit on it.
    From ``NEAR_PAIRS_FROM_N`` on the hexagonal patches and the ``hex`` layout itself
    (:func:`planner.layouts.lattice.hex_unit`), no rings or shells: their relaxation takes
    seconds at a thousand disks."""
    seeds = [hex_nearest(n, c, rng.uniform(0, 2 * math.pi)) for c in _HEX_CENTRES]
    if n >= NEAR_PAIRS_FROM_N:
        return [shift_into(s, hp) for s in seeds] + [hex_unit(n, hp)]
    seeds += [ring_seed(n, inner, rng) for inner in range(min(n, 5) + 1)]
    seeds += [shell_seed(n, outer, guess, rng) for outer in _shell_sizes(n, guess)]
    return [shift_into(s, hp) for s in seeds]


def _shell_sizes(n: int, guess: float) -> range:
    """Outer-ring sizes of the shell seeds (none below 10 disks: rings cover those)."""
    if n < 10:
        return range(0)
    capacity = min(n - 1, int(math.pi / math.asin(1.0 / guess)))
    return range(max(3, int(0.7 * capacity)), capacity + 1)


def compact_search(n: int, hp, rng: np.random.Generator, counts: Counts,
                   clock: Clock, near: bool | None = None) -> Best:
    """Relaxation-screened basin hopping for the compact NLP (module docstring), ``r = 1``:
    ``counts.starts`` chains, each from the next-best relaxed seed layout (then fresh
    shells), then ``counts.refine`` chains, each from the best layout of all chains before
    it; each chain of at most ``counts.hops`` hops and ended by ``counts.patience`` idle
    hops. The returned record is the best of all chains and counts all their work.
    ``near``: near-pair NLPs (``None``: from ``NEAR_PAIRS_FROM_N`` on)."""
    near = use_near_pairs(n, near)
    best = Best()
    # the container of the density guess, moved out past the ground line when it cuts it
    guess = density_radius(n)
    if hp is not None:
        guess = max(guess, hp[1] + 2.0 * guess)
    relaxed = [polish(relax(s, guess, hp), hp) for s in _seed_layouts(n, guess, hp, rng)]
    large = n >= NEAR_PAIRS_FROM_N  # every seed is a hexagonal one (_seed_layouts)
    if large:
        relaxed.append(polish(hex_unit(n, hp), hp))  # the hex layout as it is
    order = np.argsort([enclosing(p) for p in relaxed], kind="stable")
    if large:  # start close: a near-pair round moves a disk at most TRUST_STEP
        relaxed = [squeeze(p, hp, _SQUEEZE_STEPS) if k in order[:counts.starts] else p
                   for k, p in enumerate(relaxed)]
        first = relaxed[order[0]]  # the result is never worse than the best seed
        best.offer(first, enclosing(first), "seed:hex")
    for chain in range(counts.starts):
        if chain > 0 and clock.expired():
            break
        if chain < len(order):
            start = relaxed[order[chain]]
        else:
            outer = rng.choice(_shell_sizes(n, guess) or range(3, 4))
            start = polish(relax(shift_into(shell_seed(n, min(outer, n - 1), guess, rng), hp),
                                 guess, hp), hp)
        _chain(n, hp, start, guess, best, counts, clock, rng, near)
    for _ in range(counts.refine):  # go on from the best of all chains so far
        if best.pts is None or clock.expired():
            break
        _chain(n, hp, best.pts, guess, best, counts, clock, rng, near)
    return best


def _chain(n: int, hp, start: np.ndarray, guess: float, best: Best, counts: Counts,
           clock: Clock, rng: np.random.Generator, near: bool = False) -> None:
    """One chain of basin hopping from ``start`` (module docstring); every IPOPT solve is
    offered to ``best``, which also counts the work. ``near``: near-pair NLPs."""
    params = np.r_[hp[0], hp[1]] if hp is not None else np.zeros(0)
    local = Best()  # the chain's own record
    episode = _Episode()
    if near:
        lbx, ubx = np.r_[np.full(2 * n, -np.inf), 0.0], np.full(2 * n + 1, np.inf)

        def build(pairs):
            return compact_nlp_pairs(n, hp is not None, counts.max_ipopt_iter, pairs)

        def ipopt(x0):
            return search.run_ipopt_near(build, x0, params, best, n, hp, lbx, ubx)
    else:
        nlp = compact_nlp(n, hp is not None, counts.max_ipopt_iter)

        def ipopt(x0):
            return search.run_ipopt(nlp, x0, params, best, n, hp)

    def solve(x: np.ndarray) -> bool:
        pts, status = ipopt(np.r_[x.ravel(), enclosing(x) ** 2])
        if pts is None:
            return False
        best.offer(pts, enclosing(pts), status)
        return local.offer(pts, enclosing(pts), status)

    solve(start)

    def hop() -> bool:
        if local.pts is None:  # no feasible layout yet: fresh random starts
            x = relax(reflect_into(disk_uniform(n, guess, rng), hp), guess, hp)
            return solve(polish(x, hp))
        from_record = rng.random() < _RECORD_SHARE
        if from_record:
            rho, x = local.score * (1.0 - _shrink(rng)), local.pts
        else:
            if episode.x is None or episode.idle >= _EPISODE_PATIENCE:
                episode.begin(local.pts, local.score * (1.0 - _shrink(rng)), hp)
            rho, x = episode.rho, episode.x
        y = relax(_perturb(x, rho, hp, rng), rho, hp)
        candidate = polish(y, hp)
        if enclosing(candidate) < local.score * (1.0 - search.IMPROVE_REL) and solve(candidate):
            episode.x = None  # a new record: a new container
            return True
        if not from_record:
            episode.offer(y, hp)
        return False

    search.basin_hopping(best, counts, clock, hop)


def _shrink(rng: np.random.Generator) -> float:
    """Relative container shrink of a hop or an episode, log-uniform in ``_RELAX_GAP``."""
    return math.exp(rng.uniform(*np.log(_RELAX_GAP)))


class _Episode:
    """The descent of one container (module docstring): the current relaxed layout ``x``
    in radius ``rho``, its overlap energy and the idle hops since it last went down."""

    x: np.ndarray | None = None

    def begin(self, pts: np.ndarray, rho: float, hp) -> None:
        self.rho = rho
        self.x = relax(pts, rho, hp)
        self.energy = overlap_energy(self.x.ravel(), len(pts), self.rho, hp)[0]
        self.idle = 0

    def offer(self, y: np.ndarray, hp) -> None:
        energy = overlap_energy(y.ravel(), len(y), self.rho, hp)[0]
        if energy < self.energy:
            self.x, self.energy, self.idle = y, energy, 0
        else:
            self.idle += 1


def _perturb(pts: np.ndarray, rho: float, hp, rng: np.random.Generator) -> np.ndarray:
    """A basin hop from ``pts`` in the container of radius ``rho`` (module docstring): move
    one or two outermost disks into the largest holes, move one to three disks anywhere,
    or jitter every disk, with equal odds."""
    n = len(pts)
    start = pts.copy()
    u = rng.random()
    if u < 1.0 / 3.0:
        radius = np.linalg.norm(pts, axis=1)
        outer = np.flatnonzero(radius > radius.max() - 0.05)
        moved = rng.choice(outer, min(int(rng.integers(1, 3)), len(outer)), replace=False)
        start[moved] = largest_holes(np.delete(pts, moved, axis=0), rho, len(moved), rng)
    elif u < 2.0 / 3.0:
        moved = rng.choice(n, int(rng.integers(1, min(3, n) + 1)), replace=False)
        start[moved] = disk_uniform(len(moved), rho, rng)
    else:
        width = rng.uniform(*_JITTER)
        start += rng.uniform(-width, width, (n, 2))
    return reflect_into(start, hp)


# The capture search starts from the compact layout of the same seed and budget, which a
# caller has often just computed (``planner.solve`` asks for both): the last few compact
# searches are remembered by their exact inputs (the generator state included) together
# with the generator state after them, so a repeat is bit-identical to a recomputation.
_MEMO: OrderedDict = OrderedDict()
_MEMO_SIZE = 8  # [-] compact searches remembered


def _memo_key(n: int, hp, rng: np.random.Generator, counts: Counts, near: bool = False):
    ground = None if hp is None else (float(hp[0][0]), float(hp[0][1]), float(hp[1]))
    return n, ground, repr(rng.bit_generator.state), counts, near


def _remember(key, best: Best, rng: np.random.Generator) -> None:
    _MEMO[key] = (copy.deepcopy(best), rng.bit_generator.state)
    while len(_MEMO) > _MEMO_SIZE:
        _MEMO.popitem(last=False)


def recall_compact_search(n: int, hp, rng: np.random.Generator, counts: Counts,
                          clock: Clock, near: bool | None = None) -> Best:
    """``compact_search``, or its remembered result for the same inputs (the generator is
    then advanced exactly as the search would have). With a time cap it always searches."""
    near = use_near_pairs(n, near)
    if clock.cap_s is not None:
        return compact_search(n, hp, rng, counts, clock, near)
    key = _memo_key(n, hp, rng, counts, near)
    if key in _MEMO:
        best, state = _MEMO[key]
        rng.bit_generator.state = state
        return copy.deepcopy(best)
    best = compact_search(n, hp, rng, counts, clock, near)
    _remember(key, best, rng)
    return best


def forget() -> None:
    """Drop the remembered compact searches."""
    _MEMO.clear()


def solve_compact(n: int, safety_radius: float = 2.0, *, rng: np.random.Generator,
                  halfplane: tuple[np.ndarray, float] | None = None,
                  budget: SearchBudget | None = None,
                  near_pairs: bool | None = None) -> NlpResult:
    """Minimum-enclosing-radius layout: equal-circle packing in a circle about ``T1``.

    ``min rho  s.t.  |s_i| <= rho, |s_i - s_j| >= 2 r, g . s_i >= h`` (module docstring),
    by relaxation-screened basin hopping with IPOPT.

    Parameters
    ----------
    n : int
        Number of slots, ``>= 1``.
    safety_radius : float, m
        Coverage-disk radius ``r`` (``R_s``); slots end up ``>= 2 r`` apart.
    rng : numpy.random.Generator
        Source of every random seed and perturbation: the same generator state gives
        bit-identical slots (unless ``budget.time_cap_s`` is set).
    halfplane : (g, h) or None
        Ground constraint ``g . s_i >= h``: ``g`` a (2,) float vector, ``h`` [m] (scaled
        with ``g``). ``None``: no constraint.
    budget : SearchBudget or None
        Counts that end the search; ``None``: ``SearchBudget()``, the defaults for ``n``.
    near_pairs : bool or None
        Separation constraints for near pairs only, solved in trust-region rounds
        (:mod:`planner.layouts.problems`); ``None``: from ``NEAR_PAIRS_FROM_N`` on.

    Returns
    -------
    NlpResult
        ``objective``: enclosing radius ``R = r + max |s_i|`` [m] of the polished layout;
        ``R / r`` compares with the circles-in-a-circle records.

    Raises
    ------
    ValueError
        Bad ``n``, ``safety_radius``, ``halfplane``, ``budget``, ``rng``.
    NlpFailure
        No IPOPT solve produced a feasible layout.
    """
    n, r, hp, budget, rng = search.common_inputs(n, safety_radius, halfplane, budget, rng)
    clock = Clock(budget.time_cap_s)

    def objective(slots: np.ndarray) -> float:
        return r + enclosing(slots)

    if n == 1:
        return search.trivial(hp, r, clock, objective)
    counts = budget.resolve("compact", n)
    near = use_near_pairs(n, near_pairs)
    key = _memo_key(n, hp, rng, counts, near)
    best = compact_search(n, hp, rng, counts, clock, near)
    if clock.cap_s is None:
        _remember(key, best, rng)
    return search.result(best, r, clock, objective, "compact")
