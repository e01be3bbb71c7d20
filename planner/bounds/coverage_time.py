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

**Work budget.** Each matching costs about the pairs it examines, and the number of matchings
grows with the distinct step values, so the exact curve grows fast with N (hex layout, scaled
starts, measured here: 0.3 s at N = 300, 3.3 s at 1000, 18.5 s at 2000; at 10 000, sparse, not
done after 15 min sharing two cores). ``max_work`` (default :data:`COVERAGE_MAX_WORK`) caps the
work of the matchings, summed: ``n m`` per matching of the dense path; on the sparse path each
pair :class:`planner.assign.LevelGraph` hands to Hopcroft–Karp or re-lists when its candidate
graph grows, counted :data:`SPARSE_PAIR_WORK` times (such a pair costs that much more). It is a
count, so the result never depends on the machine's speed. When the next matching would pass
it, the result is a cheaper curve
``u(t) >= c(t)`` -- still an upper bound on the UAVs any executor has at rest on slots by ``t``
-- labelled ``exact=False``, ``method="upper bound"``::

    u(t) = min( #{i : min_m K_im dt <= t},  #{m : min_i K_im dt <= t},  c(L(t)) )

A matching holds at most one pair per UAV and per slot, and a UAV (slot) with no edge in
``G_t`` is in none (König: each side is a vertex cover); ``L(t)`` is the least level ``>= t``
at which the exact matching was computed before the budget ran out (``c`` is nondecreasing;
the term is absent above the largest). The bisection visits intervals breadth-first, so
those levels spread over the whole range; breadth-first or depth-first, it computes the same
matchings, so within the budget the curve is the one without a budget.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from planner.bounds.rest import rest_to_rest_steps
from planner.model import checks
from planner.model.scenario import Scenario

__all__ = ["CoverageTimeBound", "coverage_time_bound", "rest_steps_matrix", "matching_size",
           "COVERAGE_MAX_WORK", "SPARSE_PAIR_WORK"]

#: Work budget of :func:`coverage_time_bound`, in dense pair examinations summed over its
#: maximum matchings (module docstring). The exact dense curve needs ~1.6e7 at N = 300,
#: ~2.7e8 at N = 1000 and ~1.3e9 at N = 2000 (hex layout, scaled starts); with this default,
#: N = 2000 stops after 6.3 s and N = 10 000 after 9.7 s (measured here) with the certified
#: upper bound of the module docstring (``exact=False``).
COVERAGE_MAX_WORK = 500_000_000
#: Work units one pair costs on the sparse path (handed to Hopcroft–Karp, or re-listed when
#: the candidate graph grows): measured ~140-160 ns per such pair at N = 300-1000 and
#: ~700-1000 ns at N = 10 000, against ~12-19 ns per dense pair examination.
SPARSE_PAIR_WORK = 32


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
    exact : bool — ``True``: ``counts`` is ``c`` itself. ``False``: the work budget stopped
        the exact computation and ``counts`` is the cheaper curve ``u >= c`` of the module
        docstring (still an upper bound on any executor; its last count is still
        ``min(n, m)``, reached no later than ``c``)
    method : str — ``"dense"`` (the ``(n, m)`` matrix), ``"sparse"`` (exact, k-d tree
        candidate graph) or ``"upper bound"`` (``exact=False``)
    work : int — work units spent by the matchings (module docstring; what ``max_work``
        caps, never above it)
    """

    steps: np.ndarray
    times_s: np.ndarray
    counts: np.ndarray
    area_m2: np.ndarray
    dt: float
    disk_area_m2: float
    exact: bool = True
    method: str = "dense"
    work: int = 0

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
        (``c = min(n, m)``), the bottleneck rest-to-rest makespan; NaN if no edge exists.
        With ``exact=False``, a lower bound on it."""
        return float(self.times_s[-1]) if len(self.times_s) else math.nan

    def to_dict(self) -> dict:
        return {"steps": self.steps.tolist(), "times_s": self.times_s.tolist(),
                "counts": self.counts.tolist(), "area_m2": self.area_m2.tolist(),
                "dt": self.dt, "disk_area_m2": self.disk_area_m2, "exact": self.exact,
                "method": self.method, "work": self.work}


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


class _BudgetSpent(Exception):
    """The next matching would pass ``max_work``."""


def _check_max_work(value) -> int | None:
    if value is None:
        return None
    if (isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer))
            or value < 1):
        raise ValueError(f"max_work must be an integer >= 1 or None, got {value!r}")
    return int(value)


def coverage_time_bound(scenario: Scenario, starts, slots, *, method: str = "auto",
                        max_work: int | None = COVERAGE_MAX_WORK) -> CoverageTimeBound:
    """The coverage-over-time bound for UAVs at rest at ``starts`` ``(n, 3)`` [m] and the
    slots ``slots`` ``(m, 3)`` [m] (module docstring: definition and proof).

    ``method="sparse"`` (or ``"auto"`` above :data:`planner.assign.DENSE_MAX_PAIRS` pairs)
    computes the same curve, exactly, without the ``(n, m)`` matrix: ``c`` can only change
    at integer steps, so the bisection runs over the integers from the cheapest pair to the
    level where every UAV is matched, and each ``c(L)`` is the certified maximum matching of
    :class:`planner.assign.LevelGraph` (k-d tree lists of the nearest slots, grown only where
    an alternating search needs them; Berge's theorem makes it maximum over all pairs). The
    jump levels are then values of ``K``, as in the dense path, and the counts agree.

    ``max_work`` (int >= 1, default :data:`COVERAGE_MAX_WORK`; ``None``: no budget) caps the
    pairs examined by the matchings (module docstring); past it the result is the certified
    upper bound ``u >= c``, labelled ``exact=False``, ``method="upper bound"``.

    Returns
    -------
    CoverageTimeBound — the step curve; its last count is the maximum matching of the
    complete graph, ``min(n, m)``
    """
    from planner.assign.common import use_sparse

    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    p, s = _points("starts", starts), _points("slots", slots)
    max_work = _check_max_work(max_work)
    sparse = use_sparse(method, len(p), len(s)) and len(p) <= len(s)
    search = (_SparseLevels if sparse else _DenseLevels)(scenario, p, s, max_work)
    try:
        search.start()
        jumps = _jumps(search.size, len(search.levels))
    except _BudgetSpent:
        return _upper_bound(scenario, *search.row_col_min(), search.known, search.work(),
                            search.values)
    steps = np.array([search.levels[j] for j, _ in jumps], dtype=np.int64)
    counts = np.array([c for _, c in jumps], dtype=np.int64)
    return _curve(scenario, steps, counts, method=search.method, work=int(search.work()))


def _jumps(size, count: int) -> list[tuple[int, int]]:
    """``(index into the levels, c from there on)`` at every level where ``c`` rises, in
    order: bisection over the ``count`` level indices (``size(j)``: ``c`` at level ``j``,
    ``size(-1) = 0``), breadth-first, splitting only intervals whose end sizes differ."""
    jumps: list[tuple[int, int]] = []
    queue = deque([(-1, count - 1)])
    while queue:
        lo, hi = queue.popleft()
        if size(lo) == size(hi):
            continue
        if hi == lo + 1:
            jumps.append((hi, size(hi)))
            continue
        mid = (lo + hi) // 2
        queue += [(lo, mid), (mid, hi)]
    jumps.sort()
    return jumps


def _curve(scenario: Scenario, steps: np.ndarray, counts: np.ndarray, **labels):
    disk = math.pi * scenario.safety_radius**2
    return CoverageTimeBound(steps=steps, times_s=steps * scenario.dt, counts=counts,
                             area_m2=counts * disk, dt=float(scenario.dt), disk_area_m2=disk,
                             **labels)


class _DenseLevels:
    """``c`` at the levels of the dense path: the distinct values of the ``(n, m)`` matrix
    ``K``, each matching costing ``n m`` work units (:func:`coverage_time_bound`)."""

    method = "dense"

    def __init__(self, scenario: Scenario, p: np.ndarray, s: np.ndarray, max_work):
        self.K = rest_steps_matrix(scenario, p, s)
        self.levels = np.unique(self.K)
        self.values = self.levels  # where c can change, for the fallback curve
        self.max_work = max_work
        self.known, self.cache = {}, {}  # exact c by step level (for the fallback), by index
        self.spent = 0

    def start(self) -> None:
        pass

    def work(self) -> int:
        return self.spent

    def row_col_min(self):
        return self.K.min(axis=1), self.K.min(axis=0)

    def size(self, j: int) -> int:
        """Matching size with the edges ``K <= levels[j]``; ``j = -1``: none."""
        if j < 0:
            return 0
        if j not in self.cache:
            if self.max_work is not None and self.spent + self.K.size > self.max_work:
                raise _BudgetSpent
            self.spent += self.K.size
            self.cache[j] = matching_size(self.K <= self.levels[j])
            self.known[int(self.levels[j])] = self.cache[j]
        return self.cache[j]


class _SparseLevels:
    """``c`` at the levels of the sparse path: every integer step from the cheapest pair to
    the bottleneck, each the certified matching of :class:`planner.assign.LevelGraph`
    (:func:`coverage_time_bound`)."""

    method = "sparse"
    values = None  # c can change at any integer step

    def __init__(self, scenario: Scenario, p: np.ndarray, s: np.ndarray, max_work):
        def cost(d):
            return rest_to_rest_steps(d, dt=scenario.dt, v_max=scenario.v_max,
                                      a_max=scenario.a_max,
                                      arrive_tol=scenario.arrive_tolerance)

        self.p, self.s, self.cost = p, s, cost
        self.known, self.cache = {}, {}  # exact c by step level (for the fallback), by index
        self.graph = _recording_graph(p, s, cost, None if max_work is None
                                      else max_work // SPARSE_PAIR_WORK, self.known)

    def start(self) -> None:
        """Find the bottleneck level (the last jump), keeping the levels it matched."""
        from planner.assign import WorkBudgetExceeded

        first = int(self.graph.nearest.min())
        try:
            _, top = self.graph.bottleneck()
        except WorkBudgetExceeded:
            raise _BudgetSpent from None
        self.levels = np.arange(first, top + 1)
        self.cache.update({lv - first: c for lv, c in self.known.items() if first <= lv <= top})

    def work(self) -> int:
        return self.graph.work * SPARSE_PAIR_WORK

    def row_col_min(self):
        from scipy.spatial import cKDTree

        col = np.asarray(self.cost(cKDTree(self.p).query(self.s, k=1)[0].reshape(len(self.s))),
                         np.int64)
        return self.graph.nearest, col

    def size(self, j: int) -> int:
        from planner.assign import WorkBudgetExceeded

        if j < 0:
            return 0
        if j not in self.cache:
            try:
                self.cache[j] = self.graph.matching_size(int(self.levels[j]))
            except WorkBudgetExceeded:
                raise _BudgetSpent from None
        return self.cache[j]


def _recording_graph(p: np.ndarray, s: np.ndarray, cost, max_work: int | None, known: dict):
    """A :class:`planner.assign.LevelGraph` that records each exact matching size in
    ``known`` and also counts the pairs it re-lists when it grows against ``max_work``."""
    from planner.assign import LevelGraph, WorkBudgetExceeded

    class _Recording(LevelGraph):
        def matching_size(self, level: int) -> int:
            size = super().matching_size(level)
            known[int(level)] = size
            return size

        stopped_in_add = False

        def _add(self, rows, cols) -> None:  # the union re-sorts and re-costs every pair
            step = len(self.rows) + len(rows)
            if self.max_work is not None and self.work + step > self.max_work:
                self.stopped_in_add = True
                raise WorkBudgetExceeded(f"more than {self.max_work} pairs listed")
            self.work += step
            super()._add(rows, cols)

        def matching(self, level: int) -> np.ndarray:
            try:
                return super().matching(level)
            except WorkBudgetExceeded:
                if not self.stopped_in_add:  # LevelGraph counted the run it refused
                    self.work -= len(self.rows)
                raise

    return _Recording(p, s, cost, max_work=max_work)


def _upper_bound(scenario: Scenario, row_min: np.ndarray, col_min: np.ndarray, known: dict,
                 work: int, values: np.ndarray | None) -> CoverageTimeBound:
    """The fallback curve ``u >= c`` (module docstring) from each UAV's and each slot's
    cheapest pair (``row_min`` ``(n,)``, ``col_min`` ``(m,)``, steps) and the exact ``c`` at
    the levels in ``known``, evaluated wherever it can change. The count terms change only
    at values of ``row_min``/``col_min``; ``c(L(t))`` only where ``c`` can rise above a known
    level: at the distinct values of ``K`` (``values``, the dense path), or, when they are
    not listed (``None``, the sparse path), at any integer step, so one step above each
    known level."""
    row = np.sort(np.asarray(row_min, dtype=np.int64))
    col = np.sort(np.asarray(col_min, dtype=np.int64))
    lv = np.array(sorted(known), dtype=np.int64)
    c = np.array([known[k] for k in lv.tolist()], dtype=np.int64)
    points = [row, col, lv, lv + 1 if values is None else np.asarray(values, np.int64)]
    P = np.unique(np.concatenate(points))
    full = min(len(row), len(col))
    u = np.minimum(np.searchsorted(row, P, side="right"), np.searchsorted(col, P, side="right"))
    u = np.minimum(u, full)
    j = np.searchsorted(lv, P, side="left")  # least known level >= P
    inside = j < len(lv)
    u[inside] = np.minimum(u[inside], c[j[inside]])
    prev = np.concatenate([[0], u[:-1]])
    if np.any(u < prev):  # pragma: no cover - min of nondecreasing terms
        raise RuntimeError("coverage upper bound is not monotone")
    keep = u > prev
    steps, counts = P[keep].astype(np.int64), u[keep].astype(np.int64)
    return _curve(scenario, steps, counts, exact=False, method="upper bound", work=int(work))
