"""Lower bounds on the deployment makespan (docs/model.md §8): at rest on the slots (the one
reported), or merely arriving there, from rest or a moving state.

- :func:`rest_makespan` / :func:`rest_makespan_for` -- the **rest-to-rest** bound: the least
  time after which every UAV can hover at rest on a distinct slot, the bottleneck assignment
  of the per-pair closed forms :func:`planner.bounds.rest.rest_to_rest_steps`. This is what a
  plan and an execution report (``makespan_min_s``), since a barrier is up only once every UAV
  hovers on its slot; under a per-axis vehicle profile :func:`rest_makespan_profile` (pair
  costs of :mod:`planner.bounds.per_axis`);
- :func:`makespan_min` -- bottleneck assignment of the per-pair minimum *arrival* steps
  (within ``arrive_tol`` at any speed; weaker, but it also starts from moving states, for
  re-planning), on the reachability bounds of :mod:`planner.bounds.reach` (the exact SOCP
  :func:`min_distance_socp`, scanned over ``K`` from a cheap analytic screen by
  :func:`min_arrival_steps_socp`; re-exported here).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.assign import (LevelGraph, WorkBudgetExceeded, bottleneck_assignment,
                            bottleneck_distance_lower_bound)
from planner.assign.common import use_sparse
from planner.bounds.reach import (ReachResult, arrival_steps_screen, min_arrival_steps_socp,
                                  min_distance_socp, screen_first_steps, socp_arrival_steps)
from planner.bounds.rest import check_dynamics, check_speed, min_arrival_steps_unchecked
from planner.bounds.rest import rest_to_rest_steps
from planner.model import checks

__all__ = [
    "ReachResult",
    "min_distance_socp",
    "arrival_steps_screen",
    "min_arrival_steps_socp",
    "MakespanBound",
    "makespan_min",
    "makespan_min_for",
    "rest_makespan",
    "rest_makespan_for",
    "rest_makespan_profile",
    "rest_makespan_path",
    "SPARSE_MAX_WORK",
]


@dataclass(frozen=True)
class MakespanBound:
    """Lower bound on the deployment makespan (:func:`makespan_min`).

    Attributes
    ----------
    time_s : float
        ``steps * dt`` [s]: no executor with these limits puts every UAV in a distinct slot
        sooner.
    steps : int
        The bottleneck value in executor steps.
    assignment : (n,) ndarray of int
        A bottleneck-optimal assignment (least total steps among them): UAV ``i`` -> slot
        ``assignment[i]``.
    times_s : (n,) ndarray of float
        Each UAV's minimum arrival time under ``assignment`` [s]; ``max == time_s``.
    pair_steps : (n, m) ndarray of int, or None
        Minimum steps per UAV/slot pair (``None`` when the sparse path of
        :func:`rest_makespan` ran: no ``(n, m)`` matrix is formed). Exact (closed form) for
        UAVs at rest; for moving UAVs each entry is a valid lower bound (analytic screen)
        and those used by ``assignment`` are exact (SOCP).
    kind : str
        ``"rest"`` (at rest on the slots, :func:`rest_makespan`) or ``"arrival"`` (within
        ``arrive_tol`` at any speed, :func:`makespan_min`).
    exact : bool
        ``True``: ``steps`` is the bottleneck value itself. ``False``: ``steps`` is a
        *certified lower bound* on it (still a valid makespan bound, possibly below the
        bottleneck): the sparse path of :func:`rest_makespan` when its work budget did not
        suffice to settle the exact value. Then ``assignment`` is ``None`` and ``times_s``
        holds each UAV's time to its nearest slot (a per-UAV lower bound; its maximum may be
        below ``time_s``).
    method : str
        How the value was obtained: ``"dense"`` (the ``(n, m)`` matrix), ``"sparse"`` (exact,
        k-d tree candidate graph), ``"lower bound"`` (nearest-slot and half-space Hall
        bounds only).
    """

    time_s: float
    steps: int
    assignment: np.ndarray | None
    times_s: np.ndarray
    pair_steps: np.ndarray
    kind: str = "arrival"
    exact: bool = True
    method: str = "dense"

    def __post_init__(self) -> None:
        for name in ("assignment", "times_s", "pair_steps"):
            if getattr(self, name) is not None:
                getattr(self, name).setflags(write=False)

    def to_dict(self) -> dict:
        """JSON-ready (the pair matrix omitted: it is ``n x m``)."""
        return {"time_s": self.time_s, "steps": self.steps, "kind": self.kind,
                "exact": self.exact, "method": self.method,
                "assignment": None if self.assignment is None else self.assignment.tolist(),
                "times_s": self.times_s.tolist()}


def makespan_min(starts, slots, *, dt: float, v_max: float, a_max: float, arrive_tol: float,
                 velocities=None) -> MakespanBound:
    """Lower bound on the time for ``n`` UAVs to reach ``n`` distinct slots of ``m >= n``.

    Proof sketch: any executor run that puts every UAV in a distinct slot realises some
    assignment ``a``; UAV ``i`` cannot arrive before its minimum ``T[i, a(i)]`` (closed form
    :func:`min_arrival_steps_from_rest` when it starts at rest, SOCP
    :func:`min_arrival_steps_socp` otherwise; both ignore the other UAVs, which can only
    delay it), so the makespan is ``>= max_i T[i, a(i)] >= min_a max_i T[i, a(i)]``, the
    bottleneck value (:func:`planner.assign.bottleneck_assignment`).

    From moving states the SOCP entries are computed lazily. The matrix ``L`` starts from
    the analytic screen (:func:`arrival_steps_screen`, valid lower bounds ``L <= T``); the
    bottleneck assignment ``a`` of ``L`` is solved, the entries it uses that are not yet
    exact are replaced by their SOCP values, and this repeats until ``a`` uses exact entries
    only. Then ``a`` is optimal for the full matrix ``T`` as well: ``min max T >= min max L
    = max_i T[i, a(i)]``, and for any ``b`` with ``max T(b) <= max T(a)``,
    ``sum T(a) = sum L(a) <= sum L(b) <= sum T(b)`` (least total among bottleneck optima).

    Parameters
    ----------
    starts : (n, 3) array_like of float, m
    slots : (m, 3) array_like of float, m, ``m >= n``
    dt, v_max, a_max, arrive_tol : float, > 0
        s, m/s, m/s^2, m -- the executor's limits (docs/model.md §3, §4).
    velocities : (n, 3) array_like of float, m/s, optional
        Start velocities (``|v| <= v_max``); ``None`` means all at rest.

    Returns
    -------
    MakespanBound
    """
    check_dynamics(dt, v_max, a_max, arrive_tol)
    p = checks.finite_array("starts", starts, (3,))
    q = checks.finite_array("slots", slots, (3,))
    if p.ndim != 2 or p.shape[0] == 0:
        raise ValueError(f"starts must be a non-empty (n, 3) array, got shape {p.shape}")
    if q.ndim != 2 or q.shape[0] < p.shape[0]:
        raise ValueError(f"slots must be an (m, 3) array with m >= n = {p.shape[0]}, got "
                         f"shape {q.shape}")
    n = p.shape[0]
    offset = p[:, None, :] - q[None, :, :]  # (n, m, 3)
    steps = min_arrival_steps_unchecked(np.linalg.norm(offset, axis=2), dt, v_max, a_max,
                                        arrive_tol)
    if velocities is not None:
        v = checks.finite_array("velocities", velocities, (3,))
        if v.shape != p.shape:
            raise ValueError(f"velocities must have shape {p.shape}, got {v.shape}")
        check_speed("velocities", v, v_max)
        _exact_where_used(steps, offset, v, q, dt, v_max, a_max, arrive_tol)
    assignment, value = bottleneck_assignment(steps)
    per_uav = steps[np.arange(n), assignment]
    return MakespanBound(time_s=float(value) * dt, steps=int(value),
                         assignment=assignment, times_s=per_uav.astype(float) * dt,
                         pair_steps=steps.astype(np.int64))


def _exact_where_used(steps: np.ndarray, offset: np.ndarray, v: np.ndarray, q: np.ndarray,
                      dt: float, v_max: float, a_max: float, arrive_tol: float) -> None:
    """The moving UAVs' rows of ``steps`` ``(n, m)``, in place: the screen's lower bounds
    first, then the SOCP value of every entry the bottleneck assignment uses, until it uses
    exact entries only (the lazy scheme of :func:`makespan_min`)."""
    n, m = steps.shape
    moving = np.any(v != 0.0, axis=1)
    exact = np.repeat(~moving[:, None], m, axis=1)
    if np.any(moving):
        rows = np.flatnonzero(moving)
        step0 = np.repeat(dt * v[rows][:, None, :], m, axis=1).reshape(-1, 3)
        first, _ = screen_first_steps(offset[rows].reshape(-1, 3), step0, dt, v_max, a_max,
                                      arrive_tol)
        steps[rows] = first.reshape(len(rows), m)
    rows_n = np.arange(n)
    while True:
        assignment, _ = bottleneck_assignment(steps)
        used = ~exact[rows_n, assignment]
        if not np.any(used):
            return
        for i, j in zip(rows_n[used], assignment[used]):  # one SOCP scan per pair
            steps[i, j] = socp_arrival_steps(offset[i, j], dt * v[i], q[j], dt, v_max, a_max,
                                             arrive_tol)
            exact[i, j] = True


def makespan_min_for(scenario, starts, slots, velocities=None) -> MakespanBound:
    """:func:`makespan_min` with the limits of a :class:`planner.model.scenario.Scenario`
    (``dt``, ``v_max``, ``a_max``, ``arrive_tolerance``)."""
    return makespan_min(starts, slots, dt=scenario.dt, v_max=scenario.v_max,
                        a_max=scenario.a_max, arrive_tol=scenario.arrive_tolerance,
                        velocities=velocities)


# ------------------------------------------------------------------ rest-to-rest makespan
def _points(name: str, value, rows: int | None = None) -> np.ndarray:
    arr = checks.finite_array(name, value, (3,))
    if arr.ndim != 2 or arr.shape[0] == 0:
        raise ValueError(f"{name} must be a non-empty (n, 3) array, got shape {arr.shape}")
    if rows is not None and arr.shape[0] < rows:
        raise ValueError(f"{name} must be an (m, 3) array with m >= n = {rows}, got shape "
                         f"{arr.shape}")
    return arr


#: Work budget of the exact sparse bottleneck of :func:`rest_makespan`: UAV-slot pairs handed
#: to Hopcroft--Karp, summed over its runs (a count, so the result never depends on the
#: machine's speed). Above it the certified lower bound is returned (``exact=False``).
SPARSE_MAX_WORK = 1_000_000
#: Half-space directions (per sign) of the sparse path's lower bound.
LOWER_BOUND_DIRECTIONS = 64


def rest_makespan_path(n: int, m: int, method: str = "auto") -> str:
    """The path :func:`rest_makespan` takes for ``n`` UAVs and ``m`` slots: ``"dense"`` (the
    ``(n, m)`` matrix; always the exact bottleneck, ``exact=True``) or ``"sparse"`` (exact
    unless its work budget stops it, then ``exact=False``)."""
    return "sparse" if use_sparse(method, int(n), int(m)) else "dense"


def rest_makespan(starts, slots, *, dt: float, v_max: float, a_max: float,
                  arrive_tol: float, method: str = "auto",
                  max_work: int | None = SPARSE_MAX_WORK,
                  directions: int = LOWER_BOUND_DIRECTIONS) -> MakespanBound:
    """Lower bound on the time until ``n`` UAVs, at rest at ``starts``, all hover at rest on
    distinct slots of ``m >= n`` (the full barrier).

    Proof. A UAV hovers at the end of step ``k`` only within ``arrive_tol`` of its slot and
    no faster than ``arrive_speed_tolerance <= a_max dt`` (docs/model.md §4), so it has flown
    a rest-to-rest run of ``k`` steps to within ``arrive_tol``:
    ``k >= rest_to_rest_steps(|s_i - g|)`` (:func:`planner.bounds.rest.rest_to_rest_steps`;
    other UAVs, the guards and the safety filter only remove velocities, so they can only
    delay it). Any run that fills the barrier realises some assignment ``a``, so its time is
    ``>= max_i T[i, a(i)] >= min_a max_i T[i, a(i)]``: the bottleneck value of the matrix of
    per-pair minima (:func:`planner.assign.bottleneck_assignment`, least total among its
    optima).

    **Sparse path** (``method="sparse"``, or ``"auto"`` above
    :data:`planner.assign.DENSE_MAX_PAIRS` pairs): the same bound, exactly, without the
    ``(n, m)`` matrix. A valid bound must consider every pair, but the threshold search
    only asks, per level ``L``, whether the pairs with ``T <= L`` admit a matching covering
    every UAV; ``T`` is nondecreasing in the distance, so those pairs are the slots within a
    radius of each UAV, which k-nearest queries of a k-d tree list in order.
    :class:`planner.assign.LevelGraph` lists each UAV's nearest slots, grows only the rows
    an alternating search reaches, and certifies each answer (Berge: no augmenting path in
    the full graph), so every test, hence the bottleneck value, equals the dense one. Among
    the bottleneck-optimal assignments it returns one of least total steps over the listed
    pairs (the dense path: over all pairs), and ``pair_steps`` is ``None``.

    The search starts at a **certified lower bound**: the steps of the distance bound of
    :func:`planner.assign.bottleneck_distance_lower_bound` (each UAV's nearest slot, each
    slot's nearest UAV when ``m == n``, Hall's condition on half-spaces), valid because the
    steps are nondecreasing in the distance (``min_a max_i f(d) = f(min_a max_i d)``). When
    that level already has a full matching on the listed pairs, the bound *is* the value
    and little work is needed. When the work (pairs handed to Hopcroft--Karp, summed) would
    pass ``max_work``, the result is that lower bound, labelled ``exact=False``,
    ``method="lower bound"``, ``assignment=None``: still a valid makespan bound, possibly
    below the bottleneck. ``max_work=None`` always computes the exact value.

    Parameters
    ----------
    starts : (n, 3) array_like of float, m
    slots : (m, 3) array_like of float, m, ``m >= n``
    dt, v_max, a_max, arrive_tol : float, > 0 -- s, m/s, m/s^2, m
    method : ``"auto"`` (default), ``"dense"`` or ``"sparse"``
    max_work : int >= 0 or None -- work budget of the sparse path (:data:`SPARSE_MAX_WORK`)
    directions : int >= 0 -- half-space directions of the sparse path's lower bound

    Returns
    -------
    MakespanBound with ``kind = "rest"``; ``exact`` says whether ``steps`` is the
    bottleneck value or a certified lower bound on it
    """
    check_dynamics(dt, v_max, a_max, arrive_tol)
    p = _points("starts", starts)
    q = _points("slots", slots, rows=p.shape[0])
    _check_max_work(max_work)
    cost = _rest_steps(dt, v_max, a_max, arrive_tol)
    if rest_makespan_path(p.shape[0], q.shape[0], method) == "sparse":
        return _sparse_rest_makespan(p, q, cost, dt, max_work, directions)
    return _dense_rest_makespan(p, q, cost, dt)


def _check_max_work(max_work) -> None:
    if max_work is not None and (isinstance(max_work, (bool, np.bool_))
                                 or not isinstance(max_work, (int, float, np.integer,
                                                              np.floating))
                                 or not np.isfinite(max_work) or int(max_work) != max_work
                                 or max_work < 0):
        raise ValueError(f"max_work must be an integer >= 0 or None, got {max_work!r}")


def _rest_steps(dt: float, v_max: float, a_max: float, arrive_tol: float):
    """The pair cost of :func:`rest_makespan`: distances [m] to rest-to-rest steps (int64)."""
    def cost(d):
        return np.asarray(rest_to_rest_steps(d, dt=dt, v_max=v_max, a_max=a_max,
                                             arrive_tol=arrive_tol), dtype=np.int64)

    return cost


def _dense_rest_makespan(p: np.ndarray, q: np.ndarray, cost, dt: float) -> MakespanBound:
    """The dense path of :func:`rest_makespan`: the bottleneck of the ``(n, m)`` matrix."""
    steps = cost(np.linalg.norm(p[:, None, :] - q[None, :, :], axis=2))
    assignment, value = bottleneck_assignment(steps)
    per_uav = steps[np.arange(p.shape[0]), assignment]
    return MakespanBound(time_s=float(value) * dt, steps=int(value), assignment=assignment,
                         times_s=per_uav.astype(float) * dt, pair_steps=steps, kind="rest")


def _sparse_rest_makespan(p: np.ndarray, q: np.ndarray, cost, dt: float,
                          max_work: int | None, directions: int) -> MakespanBound:
    """The sparse path of :func:`rest_makespan`: the certified distance bound, then the
    exact bottleneck of :class:`planner.assign.LevelGraph` from it, or that bound when the
    work budget stops the search."""
    reach, nearest = bottleneck_distance_lower_bound(p, q, directions=directions)
    lower = int(cost(np.array([reach]))[0])
    try:
        assignment, value = LevelGraph(p, q, cost, max_work=max_work).bottleneck(lower)
    except WorkBudgetExceeded:
        return MakespanBound(time_s=float(lower) * dt, steps=lower, assignment=None,
                             times_s=cost(nearest).astype(float) * dt, pair_steps=None,
                             kind="rest", exact=False, method="lower bound")
    per_uav = cost(np.linalg.norm(p - q[assignment], axis=1))
    if int(per_uav.max()) != value:  # pragma: no cover - the graph holds only exact steps
        raise RuntimeError(f"sparse bottleneck inconsistent: {per_uav.max()} != {value}")
    return MakespanBound(time_s=float(value) * dt, steps=int(value),
                         assignment=assignment, times_s=per_uav.astype(float) * dt,
                         pair_steps=None, kind="rest", method="sparse")


def rest_makespan_for(scenario, starts, slots, *, method: str = "auto",
                      max_work: int | None = SPARSE_MAX_WORK) -> MakespanBound:
    """:func:`rest_makespan` with the limits of a :class:`planner.model.scenario.Scenario`
    (``dt``, ``v_max``, ``a_max``, ``arrive_tolerance``); under a per-axis
    ``scenario.profile``, :func:`rest_makespan_profile`."""
    if not scenario.profile.isotropic:
        return rest_makespan_profile(starts, slots, dt=scenario.dt, profile=scenario.profile,
                                     arrive_tol=scenario.arrive_tolerance, method=method,
                                     max_work=max_work)
    return rest_makespan(starts, slots, dt=scenario.dt, v_max=scenario.v_max,
                         a_max=scenario.a_max, arrive_tol=scenario.arrive_tolerance,
                         method=method, max_work=max_work)


def rest_makespan_profile(starts, slots, *, dt: float, profile, arrive_tol: float,
                          method: str = "auto",
                          max_work: int | None = SPARSE_MAX_WORK) -> MakespanBound:
    """:func:`rest_makespan` under a :class:`planner.model.vehicle.VehicleProfile`.

    Isotropic: :func:`rest_makespan` of ``v_xy``, ``a_xy`` (the same numbers). Per-axis, the
    pair cost is :func:`planner.bounds.per_axis.rest_to_rest_steps_profile` (the larger of
    the horizontal and the vertical group's rest-to-rest steps, each a lower bound), and the
    proof of :func:`rest_makespan` carries over: any run that fills the barrier realises an
    assignment and no UAV is at rest on its slot before its own pair minimum. The dense path
    is the exact bottleneck of that matrix. The pair cost is not a function of the distance,
    so the sparse path's k-d tree search does not apply; above
    :data:`planner.assign.DENSE_MAX_PAIRS` pairs the value is the bottleneck of the isotropic
    relaxation ``|v| <= profile.speed_bound``, ``|dv| <= profile.accel_bound dt`` (every
    per-axis run obeys it), labelled ``exact=False``, ``method="isotropic relaxation"``,
    ``assignment=None``, ``times_s`` each UAV's relaxed time to its nearest slot.
    """
    from planner.bounds.per_axis import rest_steps_matrix_profile

    if profile.isotropic:
        return rest_makespan(starts, slots, dt=dt, v_max=profile.v_xy, a_max=profile.a_xy,
                             arrive_tol=arrive_tol, method=method, max_work=max_work)
    check_dynamics(dt, profile.v_xy, profile.a_xy, arrive_tol)
    p = _points("starts", starts)
    q = _points("slots", slots, rows=p.shape[0])
    _check_max_work(max_work)
    if rest_makespan_path(p.shape[0], q.shape[0], method) == "dense":
        steps = rest_steps_matrix_profile(p, q, dt=dt, profile=profile, arrive_tol=arrive_tol)
        assignment, value = bottleneck_assignment(steps)
        per_uav = steps[np.arange(p.shape[0]), assignment]
        return MakespanBound(time_s=float(value) * dt, steps=int(value),
                             assignment=assignment, times_s=per_uav.astype(float) * dt,
                             pair_steps=steps, kind="rest")
    from scipy.spatial import cKDTree

    cost = _rest_steps(dt, profile.speed_bound, profile.accel_bound, arrive_tol)
    relaxed = _sparse_rest_makespan(p, q, cost, dt, max_work, LOWER_BOUND_DIRECTIONS)
    nearest = cost(cKDTree(q).query(p)[0]).astype(float) * dt
    return MakespanBound(time_s=relaxed.time_s, steps=relaxed.steps, assignment=None,
                         times_s=nearest, pair_steps=None, kind="rest", exact=False,
                         method="isotropic relaxation")
