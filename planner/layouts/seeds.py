"""Seed layouts, feasibility repair and the penalty relaxation of the layout search
(docs/model.md §8).

Everything here works in units of the disk radius (``r = 1``): disks are disjoint when
their centres are ``>= 2`` apart, and the optional ground constraint is ``g . s >= h`` with
a unit normal ``g`` (``hp = (g, h)``, or ``None`` for no constraint).

Seeds
    Hexagonal-lattice patches (the ``n`` lattice points nearest a centre, at a random
    angle), concentric rings (an inner core of ``0 .. 5`` disks, then rings 2 apart filled
    to capacity), and "shell" layouts (a hexagonal core inside one ring of evenly spaced
    disks on the container, the shape of many best-known packings of 30 to 50 circles).
    None of them needs to be feasible: the relaxation irons out the overlaps.
Penalty relaxation
    ``E(s) = sum_pairs max(0, 2 - |s_i - s_j|)^2 + sum_i max(0, |s_i| - rho)^2
    (+ sum_i max(0, h - g . s_i)^2)`` -- distances, not their squares, so that the push
    apart of two nearly coincident centres does not vanish -- is minimised by a small
    limited-memory BFGS written out here (a handful of 2n-vectors per step, no BLAS
    threads, bit-reproducible). ``E = 0`` iff the layout fits, disjoint, in the container
    of radius ``rho``. Holes: the largest empty circles among the disks, for the moves that
    refill them.
Polish
    An exactly feasible copy of a layout: scaled about ``T1`` until the closest pair is 2
    apart, then shifted along ``g`` if the scaling crossed the ground.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.distance import pdist

__all__ = ["hex_nearest", "ring_seed", "shell_seed", "disk_uniform", "largest_holes",
           "density_radius",
           "reflect_into", "shift_into", "violation", "polish", "enclosing", "overlap_energy",
           "relax", "squeeze", "NEAR_PAIRS_FROM_N"]

#: Smallest ``n`` whose layout search works on near pairs only: the NLPs constrain the pairs
#: within reach of a trust region (:mod:`planner.layouts.problems`) and the relaxation finds
#: overlaps with a k-d tree. Strictly above the all-pairs NLPs' old size cap (200), so
#: every layout of ``n <= 200`` is computed exactly as before.
NEAR_PAIRS_FROM_N = 201

RELAX_MAXITER = 300  # [-] L-BFGS iterations of one penalty relaxation
_LBFGS_MEMORY = 8  # [-] correction pairs kept by the L-BFGS of the relaxation
_RELAX_GTOL = 1e-10  # [r] gradient max-norm that ends a relaxation
_RELAX_FTOL = 1e-10  # [-] relative energy decrease of one step that ends a relaxation
_MAX_STEP = 0.5  # [r] largest move of one coordinate in one relaxation step
_SQUEEZE_FIT = 1e-6  # [r^2] overlap energy below which a squeeze radius counts as fitting
_HOLE_SAMPLES = 400  # [-] uniform points searched for the largest holes


# ===================================================================== seed geometry
def _rotation(angle: float) -> np.ndarray:
    return np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])


def hex_nearest(n: int, centre: np.ndarray, angle: float) -> np.ndarray:
    """The ``n`` points of the hexagonal lattice of spacing 2 nearest ``centre``, translated
    so that ``centre`` is the origin and rotated by ``angle`` [rad], ``(n, 2)``."""
    m = int(math.ceil(math.sqrt(n))) + 3
    i, j = np.meshgrid(np.arange(-m, m + 1), np.arange(-m, m + 1), indexing="ij")
    pts = np.stack([2.0 * (i + 0.5 * j), math.sqrt(3.0) * j], axis=-1).reshape(-1, 2) - centre
    pts = pts[np.argsort(np.linalg.norm(pts, axis=1), kind="stable")[:n]]
    return pts @ _rotation(angle).T


def unit_circle(k: int, phase: float) -> np.ndarray:
    """``k`` evenly spaced points on the unit circle from angle ``phase`` [rad], ``(k, 2)``."""
    th = 2 * math.pi * np.arange(k) / k + phase
    return np.stack([np.cos(th), np.sin(th)], axis=1)


def ring_seed(n: int, inner: int, rng: np.random.Generator) -> np.ndarray:
    """Concentric rings of unit disks, ``(n, 2)``: ``inner`` disks in the middle (one at the
    origin, or a ring of touching disks; ``inner = 0`` starts with three crowded at radius
    1), then rings 2 apart filled to capacity, the outermost spread evenly; every ring at a
    random phase."""
    rings = []
    if inner == 1:
        rings.append(np.zeros((1, 2)))
    radius = 1.0 / math.sin(math.pi / inner) if inner >= 2 else (0.0 if inner == 1 else -1.0)
    if inner >= 2:
        rings.append(radius * unit_circle(inner, rng.uniform(0, 2 * math.pi)))
    placed = min(inner, n)
    while placed < n:
        radius = 1.0 if radius < 0 else radius + 2.0
        capacity = int(math.pi / math.asin(1.0 / radius)) if radius > 1.0 else 3
        k = min(capacity, n - placed)
        rings.append(radius * unit_circle(k, rng.uniform(0, 2 * math.pi)))
        placed += k
    return np.concatenate(rings)[:n]


def shell_seed(n: int, outer: int, radius: float, rng: np.random.Generator) -> np.ndarray:
    """A hexagonal core of ``n - outer`` disks inside a ring of ``outer`` evenly spaced
    disks at ``radius``, ``(n, 2)``; the core patch is centred at a random point of the
    lattice cell and turned by a random angle, the ring at a random phase."""
    ring = radius * unit_circle(outer, rng.uniform(0, 2 * math.pi))
    core = hex_nearest(n - outer, rng.uniform(-1.0, 1.0, 2), rng.uniform(0, 2 * math.pi))
    return np.concatenate([core, ring])


def disk_uniform(m: int, radius: float, rng: np.random.Generator) -> np.ndarray:
    """``m`` points uniform in the disk of ``radius`` about the origin, ``(m, 2)``."""
    rad = radius * np.sqrt(rng.random(m))
    th = 2 * math.pi * rng.random(m)
    return np.stack([rad * np.cos(th), rad * np.sin(th)], axis=1)


def largest_holes(pts: np.ndarray, radius: float, m: int,
                  rng: np.random.Generator) -> np.ndarray:
    """``m`` centres of large empty circles among ``pts`` in the disk of ``radius`` about
    the origin, ``(m, 2)``: of ``_HOLE_SAMPLES`` uniform points, greedily the one farthest
    from every point (and the container wall, one disk radius further out), then the next
    also from those chosen."""
    cand = disk_uniform(_HOLE_SAMPLES, radius, rng) @ np.array([1.0, 1j])
    z = pts @ np.array([1.0, 1j])
    room = radius + 1.0 - np.abs(cand)
    if len(z):
        room = np.minimum(room, np.min(np.abs(cand[:, None] - z[None, :]), axis=1))
    out = []
    for _ in range(m):
        k = int(np.argmax(room))
        out.append((cand[k].real, cand[k].imag))
        room = np.minimum(room, np.abs(cand - cand[k]))
    return np.array(out).reshape(m, 2)


def density_radius(n: int) -> float:
    """Centre radius of a packing of density 0.8, a (slightly optimistic) guess."""
    return max(1.0, math.sqrt(n / 0.8) - 1.0)


# ===================================================================== feasibility
def reflect_into(pts: np.ndarray, hp: tuple[np.ndarray, float] | None) -> np.ndarray:
    """Mirror the points on the wrong side of the ground line onto the admissible side."""
    if hp is None:
        return pts
    g, h = hp
    deficit = np.maximum(0.0, h - pts @ g)
    return pts + 2.0 * deficit[:, None] * g


def shift_into(pts: np.ndarray, hp: tuple[np.ndarray, float] | None,
               margin: float = 0.0) -> np.ndarray:
    """Translate along the unit normal until every point has ``g . s >= h + margin``."""
    if hp is None:
        return pts
    g, h = hp
    deficit = h + margin - float(np.min(pts @ g))
    return pts + deficit * g if deficit > 0.0 else pts


def violation(pts: np.ndarray, hp: tuple[np.ndarray, float] | None) -> float:
    """Largest violation of separation (distance) and ground constraint, ``r = 1``."""
    worst = 2.0 - float(pdist(pts).min()) if len(pts) >= 2 else 0.0
    if hp is not None:
        worst = max(worst, hp[1] - float(np.min(pts @ hp[0])))
    return worst


def polish(pts: np.ndarray, hp: tuple[np.ndarray, float] | None) -> np.ndarray:
    """An exactly feasible copy of a layout (``r = 1``): scaled about the origin until the
    closest pair is 2 apart, then shifted along the ground normal if needed."""
    pts = np.array(pts, dtype=float)
    if len(pts) >= 2:
        closest = float(pdist(pts).min())
        if closest < 2.0:
            pts *= (2.0 / closest) * (1.0 + 1e-13)
    if hp is not None:
        pts = shift_into(pts, hp, margin=1e-13 * max(1.0, abs(hp[1])))
    return pts


def enclosing(pts: np.ndarray) -> float:
    """Largest centre distance ``max_i |s_i|`` to ``T1``."""
    return float(np.max(np.linalg.norm(pts, axis=1)))


# ===================================================================== penalty relaxation
def overlap_energy(x: np.ndarray, n: int, rho: float, hp) -> tuple[float, np.ndarray]:
    """Penalty ``E`` (module docstring) and its gradient; ``x`` is the flat ``(n, 2)``
    layout, ``rho`` the container radius. ``E = 0`` iff feasible.

    Points are complex numbers. Below ``NEAR_PAIRS_FROM_N`` all pairs are one dense
    ``(n, n)`` array: a few large numpy operations are faster than many small ones there.
    The diagonal (``d_ii = 0``, overlap 2) adds ``4 n`` to the double sum and nothing to
    the gradient (its direction ``z_i - z_i`` is 0). From ``NEAR_PAIRS_FROM_N`` on only the
    overlapping pairs (centres closer than 2, from a k-d tree) enter.
    """
    z = x.view(np.complex128)
    if n >= NEAR_PAIRS_FROM_N:
        energy, grad = _overlap_sparse(x, z, n)
    else:
        dz = z[:, None] - z
        d = np.abs(dz)
        overlap = np.maximum(2.0 - d, 0.0)  # symmetric: every pair twice
        energy = 0.5 * (float(np.vdot(overlap, overlap)) - 4.0 * n)
        d += 1e-300
        grad = (overlap / d * dz).sum(axis=1)
        grad *= -2.0
    norm = np.abs(z)
    excess = norm - rho
    if excess.max() > 0.0:
        np.maximum(excess, 0.0, out=excess)
        energy += float(excess @ excess)
        grad += (2.0 * excess / (norm + 1e-300)) * z
    if hp is not None:
        below = np.maximum(0.0, hp[1] - x.reshape(n, 2) @ hp[0])
        energy += float(below @ below)
        grad -= (2.0 * below) * complex(hp[0][0], hp[0][1])
    return energy, grad.view(np.float64)


def _overlap_sparse(x: np.ndarray, z: np.ndarray, n: int) -> tuple[float, np.ndarray]:
    """The pair part of ``overlap_energy`` over the overlapping pairs only."""
    pairs = cKDTree(x.reshape(n, 2)).query_pairs(2.0, output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    dz = z[i] - z[j]
    d = np.abs(dz)
    overlap = 2.0 - d
    push = (-2.0 * overlap / (d + 1e-300)) * dz  # gradient of overlap^2 in z_i
    grad = np.bincount(i, push.real, n) - np.bincount(j, push.real, n)
    grad = grad + 1j * (np.bincount(i, push.imag, n) - np.bincount(j, push.imag, n))
    return float(overlap @ overlap), grad


def squeeze(pts: np.ndarray, hp, steps: int) -> np.ndarray:
    """A tighter feasible layout than ``pts`` (a start close to a compact optimum): bisect
    the container radius between ``enclosing(pts)`` and the density bound
    ``sqrt(n / 0.9069) - 1`` (no packing is denser than the hexagonal lattice's
    ``pi / sqrt(12)``), ``steps`` relaxations from the best layout so far; a radius whose
    relaxation fits is the new upper end. Returns the best polished layout (``pts`` if none
    is better)."""
    n = len(pts)
    best = polish(pts, hp)
    lo, hi = max(0.0, math.sqrt(n * math.sqrt(12.0) / math.pi) - 1.0), enclosing(best)
    for _ in range(steps):
        rho = 0.5 * (lo + hi)
        y = relax(best, rho, hp)
        candidate = polish(y, hp)
        if enclosing(candidate) < enclosing(best):
            best = candidate
        if overlap_energy(y.ravel(), n, rho, hp)[0] < _SQUEEZE_FIT:
            hi = rho
        else:
            lo = rho
    return best


def relax(pts: np.ndarray, rho: float, hp, maxiter: int = RELAX_MAXITER) -> np.ndarray:
    """Minimise the overlap energy in container radius ``rho``, ``(n, 2)``.

    Limited-memory BFGS (two-loop recursion, ``_LBFGS_MEMORY`` pairs) with a backtracking
    Armijo line search and steps of at most ``_MAX_STEP`` per coordinate; stops at
    ``E = 0`` (feasible), a gradient below ``_RELAX_GTOL``, a relative decrease below
    ``_RELAX_FTOL``, a failed line search or ``maxiter`` steps. Pure numpy on vectors:
    deterministic, and no BLAS thread pool to slow it down on a busy machine.
    """
    n = len(pts)
    args = (n, rho, hp)
    x = np.array(pts, dtype=float).ravel()  # a fresh C-contiguous copy
    f, g = overlap_energy(x, *args)
    steps: list[tuple[np.ndarray, np.ndarray, float]] = []
    for _ in range(maxiter):
        if f == 0.0 or float(np.max(np.abs(g))) < _RELAX_GTOL:
            break
        d = _lbfgs_direction(g, steps)
        slope = float(g @ d)
        if slope >= 0.0:  # not a descent direction: restart from steepest descent
            steps.clear()
            d = _lbfgs_direction(g, steps)
            slope = float(g @ d)
        d *= min(1.0, _MAX_STEP / float(np.max(np.abs(d))))
        slope = float(g @ d)
        t = 1.0
        while True:
            x_new = x + t * d
            f_new, g_new = overlap_energy(x_new, *args)
            if f_new <= f + 1e-4 * t * slope:
                break
            t *= 0.5
            if t < 1e-10:
                return x.reshape(n, 2)
        s, y = x_new - x, g_new - g
        sy = float(s @ y)
        if sy > 1e-16:
            steps.append((s, y, 1.0 / sy))
            if len(steps) > _LBFGS_MEMORY:
                steps.pop(0)
        stalled = f - f_new <= _RELAX_FTOL * f
        x, f, g = x_new, f_new, g_new
        if stalled:
            break
    return x.reshape(n, 2)


def _lbfgs_direction(g: np.ndarray, steps) -> np.ndarray:
    """``-H g`` by the L-BFGS two-loop recursion over ``steps = [(s, y, 1 / s.y), ...]``;
    steepest descent when there is no history yet."""
    if not steps:
        return -g
    q = g.copy()
    alphas = []
    for s, y, inv in reversed(steps):
        a = inv * float(s @ q)
        q -= a * y
        alphas.append(a)
    s, y, inv = steps[-1]
    q *= 1.0 / (inv * float(y @ y))  # gamma = s.y / y.y
    for (s, y, inv), a in zip(steps, reversed(alphas)):
        q += (a - inv * float(y @ q)) * s
    return -q
