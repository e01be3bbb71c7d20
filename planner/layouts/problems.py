"""The compact and capture layouts as CasADi NLPs for IPOPT (docs/model.md §8).

Slots ``s_i = (a_i, b_i)`` live in plane coordinates around the anchor ``T1`` (the
origin), in units of the disk radius (``r = 1``, so disks are disjoint when
``|s_i - s_j|^2 >= 4``). An optional ground constraint ``g . s_i >= h`` (a minimum
altitude, see ``planner.layouts.base.altitude_halfplane``) holds for every slot; ``h > 0``
(the origin itself below the ground) is allowed.

compact
    Equal circles in a circle, with ``t = rho^2``::

        min t   s.t.  |s_i|^2 <= t,   |s_i - s_j|^2 >= 4,   g . s_i >= h.

    Variables ``[a_1, b_1, ..., a_n, b_n, t]``; parameters ``[g_x, g_y, h]`` with ground.
capture
    ``max sum_i p(s_i)  s.t.  |s_i - s_j|^2 >= 4, g . s_i >= h`` with the disk mass ``p``
    of :mod:`planner.layouts.series`. Variables ``[a_1, b_1, ..., a_n, b_n]``; parameters
    ``[c_0 .. c_{K-1}, r^2 / (2 sigma^2) (, g_x, g_y, h)]``. The objective is divided by
    ``n c_0`` (the mass of ``n`` centred disks) so that it is of order one for every sigma.

Each NLP is built once per problem shape (``n``, ground constraint present, series length,
IPOPT iteration limit) and cached; bounds and parameters change per solve.

Near pairs (``n >= NEAR_PAIRS_FROM_N``, or on request): the separation constraints are
only those of a given pair set, and the search solves such an NLP in trust-region rounds
(:func:`planner.layouts.search.run_ipopt_near`): each round constrains the pairs closer
than ``NEAR_CUTOFF`` at its start and lets every coordinate move at most ``TRUST_STEP``, so
a pair left out, which two moves of at most ``sqrt(2) TRUST_STEP`` each bring at most
``2 sqrt(2) TRUST_STEP`` closer, stays more than 2 apart: every round's layout is feasible
for all pairs. A round that converges with no coordinate on its trust bound is a local
optimum (a KKT point) of the all-pairs NLP, since the pairs left out are inactive there.
Near-pair NLPs are built per pair set (:func:`compact_nlp_pairs`, :func:`capture_nlp_pairs`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.spatial import cKDTree

from planner.layouts.seeds import NEAR_PAIRS_FROM_N
from planner.layouts.series import disk_mass

__all__ = ["Nlp", "CONVERGED", "compact_nlp", "capture_nlp", "NEAR_PAIRS_FROM_N",
           "TRUST_STEP", "NEAR_CUTOFF", "use_near_pairs", "near_pairs", "compact_nlp_pairs",
           "capture_nlp_pairs"]

#: [r] largest move of one coordinate in one trust-region round of a near-pair solve.
TRUST_STEP = 1.0
#: [r] centre distance below which a pair is a constraint of a round (module docstring):
#: ``2 + 2 sqrt(2) TRUST_STEP`` and a margin, so that a pair left out stays > 2 apart.
NEAR_CUTOFF = 2.0 + 2.0 * math.sqrt(2.0) * TRUST_STEP + 1e-6

#: IPOPT statuses that count as a converged local solve.
CONVERGED = frozenset({"Solve_Succeeded", "Solved_To_Acceptable_Level"})
#: Options of every IPOPT solve: quiet, objective accurate to ~1e-9 relative.
_IPOPT_OPTIONS = {
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "print_time": False,
    "ipopt.tol": 1e-8,
    "ipopt.acceptable_tol": 1e-6,
    "ipopt.constr_viol_tol": 1e-9,
}
#: The capture objective is flat near its optimum: a tighter tolerance keeps the exact
#: capture probability within ~1e-12 of the local optimum.
_CAPTURE_IPOPT_OPTIONS = {"ipopt.tol": 1e-11, "ipopt.acceptable_tol": 1e-8,
                          "ipopt.mu_init": 1e-5, "ipopt.bound_push": 1e-8,
                          "ipopt.bound_frac": 1e-8}


@dataclass(frozen=True)
class Nlp:
    """A built IPOPT solver and the constant bounds of its variables and constraints."""

    solver: ca.Function
    lbg: np.ndarray
    ubg: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray


def use_near_pairs(n: int, near: bool | None) -> bool:
    """Whether a solve of ``n`` disks constrains near pairs only (``near=None``: the
    default, from ``NEAR_PAIRS_FROM_N`` on)."""
    return n >= NEAR_PAIRS_FROM_N if near is None else bool(near)


def near_pairs(pts: np.ndarray, cutoff: float = NEAR_CUTOFF) -> np.ndarray:
    """The pairs ``(i, j)``, ``i < j``, of centres closer than ``cutoff``: ``(m, 2)`` int64,
    sorted by ``(i, j)`` (a k-d tree query, never an ``(n, n)`` array)."""
    pairs = cKDTree(np.asarray(pts, dtype=float)).query_pairs(cutoff, output_type="ndarray")
    pairs = np.sort(pairs.astype(np.int64).reshape(-1, 2), axis=1)
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]


def _separation_and_ground(x: ca.SX, n: int, ground_p: ca.SX | None,
                           pairs: np.ndarray | None = None):
    """``a, b, |s_i - s_j|^2`` for all pairs (or those of ``pairs``) and ``g . s_i - h``
    (empty without ground)."""
    a, b = x[0:2 * n:2], x[1:2 * n:2]
    if pairs is None:
        i, j = (idx.tolist() for idx in np.triu_indices(n, 1))
    else:
        i, j = pairs[:, 0].tolist(), pairs[:, 1].tolist()
    separation = (a[i] - a[j]) ** 2 + (b[i] - b[j]) ** 2
    ground = ground_p[0] * a + ground_p[1] * b - ground_p[2] if ground_p is not None \
        else ca.SX(0, 1)
    return a, b, separation, ground


@functools.lru_cache(maxsize=64)
def compact_nlp(n: int, with_ground: bool, max_iter: int) -> Nlp:
    """The compact NLP for ``n`` unit disks (module docstring)."""
    return _compact_nlp(n, with_ground, max_iter, None)


def compact_nlp_pairs(n: int, with_ground: bool, max_iter: int, pairs: np.ndarray) -> Nlp:
    """The compact NLP with separation constraints for ``pairs`` only (module docstring);
    built anew each time (rounds and hops rarely repeat a pair set)."""
    return _compact_nlp(n, with_ground, max_iter, _pair_array(pairs))


def capture_nlp_pairs(n: int, with_ground: bool, terms: int, max_iter: int,
                      pairs: np.ndarray) -> Nlp:
    """The capture NLP with separation constraints for ``pairs`` only (module docstring)."""
    return _capture_nlp(n, with_ground, terms, max_iter, _pair_array(pairs))


def _pair_array(pairs: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(pairs, dtype=np.int64).reshape(-1, 2)


def _compact_nlp(n: int, with_ground: bool, max_iter: int, pairs) -> Nlp:
    x = ca.SX.sym("x", 2 * n + 1)
    p = ca.SX.sym("p", 3 if with_ground else 0)
    a, b, separation, ground = _separation_and_ground(x, n, p if with_ground else None, pairs)
    t = x[2 * n]
    g = ca.vertcat(separation, a ** 2 + b ** 2 - t, ground)
    solver = ca.nlpsol(f"compact_{n}", "ipopt", {"x": x, "f": t, "g": g, "p": p},
                       {**_IPOPT_OPTIONS, "ipopt.max_iter": max_iter})
    m, k = separation.shape[0], ground.shape[0]
    lbg = np.concatenate([np.full(m, 4.0), np.full(n, -np.inf), np.zeros(k)])
    ubg = np.concatenate([np.full(m, np.inf), np.zeros(n), np.full(k, np.inf)])
    lbx = np.concatenate([np.full(2 * n, -np.inf), [0.0]])
    return Nlp(solver, lbg, ubg, lbx, np.full(2 * n + 1, np.inf))


@functools.lru_cache(maxsize=64)
def capture_nlp(n: int, with_ground: bool, terms: int, max_iter: int) -> Nlp:
    """The capture NLP for ``n`` unit disks and a series of ``terms`` terms (module
    docstring). The variable bounds are infinite; the search sets its trust box."""
    return _capture_nlp(n, with_ground, terms, max_iter, None)


def _capture_nlp(n: int, with_ground: bool, terms: int, max_iter: int, pairs) -> Nlp:
    x = ca.SX.sym("x", 2 * n)
    c = ca.SX.sym("c", terms)
    inv_2s2 = ca.SX.sym("inv_2s2")
    ground_p = ca.SX.sym("ground", 3) if with_ground else None
    a, b, separation, ground = _separation_and_ground(x, n, ground_p, pairs)
    mass = disk_mass(a ** 2 + b ** 2, c, inv_2s2, xp=ca)
    params = ca.vertcat(c, inv_2s2, ground_p) if with_ground else ca.vertcat(c, inv_2s2)
    objective = -ca.sum1(mass) / (n * c[0])
    solver = ca.nlpsol(f"capture_{n}_{terms}", "ipopt",
                       {"x": x, "f": objective, "g": ca.vertcat(separation, ground),
                        "p": params},
                       {**_IPOPT_OPTIONS, **_CAPTURE_IPOPT_OPTIONS, "ipopt.max_iter": max_iter})
    m, k = separation.shape[0], ground.shape[0]
    lbg = np.concatenate([np.full(m, 4.0), np.zeros(k)])
    return Nlp(solver, lbg, np.full(m + k, np.inf), np.full(2 * n, -np.inf),
               np.full(2 * n, np.inf))
