"""Coverage-over-time bound: how many UAVs can be at rest on distinct slots by time ``t``
(docs/model.md §3, §4, §8).

For starts ``p_i`` (UAVs at rest at ``t = 0``) and slots ``s_m``, let
``K_im = rest_to_rest_steps(|p_i - s_m|)`` (:func:`planner.bounds.rest.rest_to_rest_steps`
with the scenario's ``dt``, ``v_max``, ``a_max`` and ``arrive_tolerance``): the fewest executor
steps after which UAV ``i`` can be within ``arrive_tolerance`` of ``s_m`` with a speed it can
shed in one step. The bound at time ``t`` is the size of a maximum matching of the bipartite
graph ``G_t = {(i, m) : K_im dt <= t}``::

    c(t) = max |M|,  M a matching of G_t,            A(t) = c(t) pi R_s^2.

**Proof that no executor beats it.** The executor hovers a UAV at step ``k`` only if it is
within ``arrive_tolerance`` of its slot with ``|v_k| <= arrive_speed_tolerance``, and the
scenario enforces ``arrive_speed_tolerance <= a_max dt``; so a UAV hovering on slot ``m`` by
step ``k`` has ``k >= K_im`` whatever the motion law (every law is flown through the same
``v_max``/``a_max`` clamps, and other UAVs can only delay it). Hovering UAVs hold distinct
slots (planned: each its own; two-phase: the trigger point and grid slots handed out once),
so the UAVs hovering at ``t`` form a matching of ``G_t``, of size at most ``c(t)``. Their
union area is at most ``c(t) pi R_s^2`` by subadditivity. The bound applies to a given set of
slots: for a planned flight, the layout's; for the two-phase heuristic, whose slots are only
known after the run, the slots it ended up using (:attr:`RunResult.slot`).

**Computation.** ``G_t`` only grows with ``t``, so ``c`` is a nondecreasing step function that
can change only at the distinct values of ``K``. :func:`coverage_time_bound` evaluates the
matching (Hopcroft–Karp, ``scipy.sparse.csgraph.maximum_bipartite_matching``) by bisection
over those values, splitting only intervals whose ends differ: ``O(c_max log |K|)``
matchings instead of one per distinct value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.bounds.rest import rest_to_rest_steps
from planner.model import checks
from planner.model.scenario import Scenario

__all__ = ["CoverageTimeBound", "coverage_time_bound", "rest_steps_matrix", "matching_size"]


@dataclass(frozen=True)
class CoverageTimeBound:
    """The step curve ``c(t)``: ``c(t) = counts[j]`` for ``times_s[j] <= t < times_s[j + 1]``
    and 0 before ``times_s[0]``.

    Attributes
    ----------
    steps : (k,) int — executor step counts at which ``c`` increases (strictly increasing)
    times_s : (k,) float, s — ``steps * dt``
    counts : (k,) int — ``c`` from that step on (strictly increasing, at most ``min(n, m)``)
    area_m2 : (k,) float, m^2 — ``counts * pi R_s^2``
    dt : float, s
    disk_area_m2 : float, m^2 — ``pi R_s^2``
    """

    steps: np.ndarray
    times_s: np.ndarray
    counts: np.ndarray
    area_m2: np.ndarray
    dt: float
    disk_area_m2: float

    def count_at(self, t):
        """``c(t)`` at times ``t`` [s] (scalar or array; a time within 1e-9 s of a step
        counts as that step)."""
        t = np.asarray(t, dtype=float)
        step = np.floor(t / self.dt + 1e-9).astype(np.int64)
        j = np.searchsorted(self.steps, step, side="right")
        out = np.concatenate([[0], self.counts])[j]
        return int(out) if out.ndim == 0 else out

    def area_at(self, t):
        """``A(t) = c(t) pi R_s^2`` [m^2] at times ``t`` [s]."""
        return self.count_at(t) * self.disk_area_m2

    @property
    def full_time_s(self) -> float:
        """Earliest time at which every slot-holding UAV can be at rest on distinct slots
        (``c = min(n, m)``), the bottleneck rest-to-rest makespan; NaN if no edge exists."""
        return float(self.times_s[-1]) if len(self.times_s) else math.nan

    def to_dict(self) -> dict:
        return {"steps": self.steps.tolist(), "times_s": self.times_s.tolist(),
                "counts": self.counts.tolist(), "area_m2": self.area_m2.tolist(),
                "dt": self.dt, "disk_area_m2": self.disk_area_m2}


def _points(name: str, value) -> np.ndarray:
    arr = checks.finite_array(name, value, (3,))
    if arr.ndim != 2 or len(arr) == 0:
        raise ValueError(f"{name} must have shape (k, 3) with k >= 1, got {arr.shape}")
    return arr


def rest_steps_matrix(scenario: Scenario, starts, slots) -> np.ndarray:
    """``K`` ``(n, m)`` int: fewest steps from rest at ``starts[i]`` to at rest on
    ``slots[m]`` under the scenario's limits (:func:`rest_to_rest_steps`)."""
    p = _points("starts", starts)
    s = _points("slots", slots)
    d = np.linalg.norm(p[:, None, :] - s[None, :, :], axis=-1)
    return np.asarray(rest_to_rest_steps(d, dt=scenario.dt, v_max=scenario.v_max,
                                         a_max=scenario.a_max,
                                         arrive_tol=scenario.arrive_tolerance), dtype=np.int64)


def matching_size(allowed: np.ndarray) -> int:
    """Size of a maximum matching of the bipartite graph with biadjacency ``allowed``
    ``(n, m)`` bool (Hopcroft–Karp)."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import maximum_bipartite_matching

    allowed = np.asarray(allowed, dtype=bool)
    if not allowed.any():
        return 0
    match = maximum_bipartite_matching(csr_matrix(allowed), perm_type="column")
    return int(np.sum(match >= 0))


def coverage_time_bound(scenario: Scenario, starts, slots, *,
                        method: str = "auto") -> CoverageTimeBound:
    """The coverage-over-time bound for UAVs at rest at ``starts`` ``(n, 3)`` [m] and the
    slots ``slots`` ``(m, 3)`` [m] (module docstring: definition and proof).

    ``method="sparse"`` (or ``"auto"`` above :data:`planner.assign.DENSE_MAX_PAIRS` pairs)
    computes the same curve, exactly, without the ``(n, m)`` matrix: ``c`` can only change
    at integer steps, so the bisection runs over the integers from the cheapest pair to the
    level where every UAV is matched, and each ``c(L)`` is the certified maximum matching of
    :class:`planner.assign.LevelGraph` (k-d tree lists of the nearest slots, grown only where
    an alternating search needs them; Berge's theorem makes it maximum over all pairs). The
    jump levels are then values of ``K``, as in the dense path, and the counts agree.

    Returns
    -------
    CoverageTimeBound — the step curve; its last count is the maximum matching of the
    complete graph, ``min(n, m)``
    """
    from planner.assign import LevelGraph, _use_sparse

    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    p, s = _points("starts", starts), _points("slots", slots)
    cache: dict[int, int] = {}
    if _use_sparse(method, len(p), len(s)) and len(p) <= len(s):
        def cost(d):
            return rest_to_rest_steps(d, dt=scenario.dt, v_max=scenario.v_max,
                                      a_max=scenario.a_max,
                                      arrive_tol=scenario.arrive_tolerance)

        graph = LevelGraph(p, s, cost)
        first = int(graph.nearest.min())
        _, top = graph.bottleneck()
        levels = np.arange(first, top + 1)

        def size(j: int) -> int:
            if j < 0:
                return 0
            if j not in cache:
                cache[j] = graph.matching_size(int(levels[j]))
            return cache[j]
    else:
        K = rest_steps_matrix(scenario, p, s)
        levels = np.unique(K)

        def size(j: int) -> int:  # matching size with the edges K <= levels[j]; j = -1: none
            if j < 0:
                return 0
            if j not in cache:
                cache[j] = matching_size(K <= levels[j])
            return cache[j]

    jumps: list[tuple[int, int]] = []  # (index into levels, size from there on)
    stack = [(-1, len(levels) - 1)]
    while stack:  # bisection, splitting only intervals whose end sizes differ
        lo, hi = stack.pop()
        if size(lo) == size(hi):
            continue
        if hi == lo + 1:
            jumps.append((hi, size(hi)))
            continue
        mid = (lo + hi) // 2
        stack += [(lo, mid), (mid, hi)]
    jumps.sort()
    steps = np.array([levels[j] for j, _ in jumps], dtype=np.int64)
    counts = np.array([c for _, c in jumps], dtype=np.int64)
    disk = math.pi * scenario.safety_radius**2
    return CoverageTimeBound(steps=steps, times_s=steps * scenario.dt, counts=counts,
                             area_m2=counts * disk, dt=float(scenario.dt), disk_area_m2=disk)
