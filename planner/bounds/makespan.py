"""Lower bounds on the deployment makespan (docs/model.md §8): at rest on the slots (the one
reported), or merely arriving there, from rest or a moving state.

- :func:`rest_makespan` / :func:`rest_makespan_for` -- the **rest-to-rest** bound: the least
  time after which every UAV can hover at rest on a distinct slot, the bottleneck assignment
  of the per-pair closed forms :func:`planner.bounds.rest.rest_to_rest_steps`. This is what a
  plan and an execution report (``makespan_min_s``), since a barrier is up only once every UAV
  hovers on its slot;

Choosing ``v* = w`` realises any next velocity ``w`` with ``|w - v_k| <= a_max dt`` and
``|w| <= v_max`` unchanged, and nothing else is reachable, so the velocity sequences of the
executor (:mod:`planner.bounds.rest`) are *exactly* the convex set
``{|v_{k+1} - v_k| <= a_max dt, |v_k| <= v_max}``: the second-order cone program below is
exact (not only a relaxation), and the position reachable at step ``K`` is a convex set.

- :func:`min_distance_socp` -- minimum distance to the slot at horizon ``K`` as an SOCP
  (cvxpy + Clarabel);
- :func:`min_arrival_steps_socp` -- scanned over ``K`` from a cheap analytic screen;
- :func:`makespan_min` -- bottleneck assignment of the per-pair minimum *arrival* steps
  (within ``arrive_tol`` at any speed; weaker, but it also starts from moving states, for
  re-planning).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import lru_cache

import cvxpy as cp
import numpy as np

from planner.assign import bottleneck_assignment
from planner.bounds.rest import (TIE_TOLERANCE_M, _check_dynamics, _check_speed,
                                 _steps_from_rest, _vec3, rest_to_rest_steps)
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
    "rest_makespan_path",
    "SPARSE_MAX_WORK",
]

#: Clarabel settings for the reachability SOCP, passed per call (Clarabel's defaults, made
#: explicit). The optimal distance is then accurate to ~1e-8 relative; near the decision
#: value ``arrive_tol`` that is ~2e-8 m (measured), far below :data:`TIE_TOLERANCE_M`.
#: Tighter tolerances (1e-9, 1e-10) were tried and occasionally end "almost solved".
_CLARABEL_SETTINGS = {"tol_gap_abs": 1e-8, "tol_gap_rel": 1e-8, "tol_feas": 1e-8}


# ------------------------------------------------------------ deployment: moving start
@dataclass(frozen=True)
class ReachResult:
    """Minimum distance to a slot reachable at a fixed horizon (:func:`min_distance_socp`).

    Attributes
    ----------
    steps : int
        Horizon ``K``.
    distance_m : float
        ``min |x_K - slot|`` over all executor runs [m].
    velocities : (K, 3) ndarray, m/s
        An optimal velocity sequence ``v_1..v_K`` (feed ``v* = v_k`` to the executor).
    positions : (K, 3) ndarray, m
        The positions ``x_1..x_K`` it produces.
    status : str
        cvxpy status (always ``"optimal"``; anything else raised).
    solve_time_s : float
        Wall time of the solve [s].
    solver : str
    """

    steps: int
    distance_m: float
    velocities: np.ndarray
    positions: np.ndarray
    status: str
    solve_time_s: float
    solver: str = "CLARABEL"


@dataclass(frozen=True)
class _HorizonProblem:
    problem: cp.Problem
    offset: cp.Parameter  # d0 = p0 - slot, (3,) m
    step0: cp.Parameter  # u0 = dt v0, (3,) m
    step_change_max: cp.Parameter  # a_max dt^2, m
    step_max: cp.Parameter  # v_max dt, m
    steps: cp.Variable  # u_k = dt v_k, (K, 3) m
    distance: cp.Variable


@lru_cache(maxsize=128)
def _horizon_problem(K: int) -> _HorizonProblem:
    """The DPP-compliant SOCP for horizon ``K``, built once and re-solved with new
    parameter values (cvxpy caches the canonicalisation). Not thread-safe."""
    offset = cp.Parameter(3, name="offset")
    step0 = cp.Parameter(3, name="step0")
    dmax = cp.Parameter(nonneg=True, name="step_change_max")
    umax = cp.Parameter(nonneg=True, name="step_max")
    u = cp.Variable((K, 3), name="u")
    t = cp.Variable(name="distance")
    first = cp.reshape(step0, (1, 3), order="C")
    prev = cp.vstack([first, u[:-1]]) if K > 1 else first
    constraints = [
        cp.norm(u - prev, 2, axis=1) <= dmax,  # |v_{k+1} - v_k| <= a_max dt
        cp.norm(u, 2, axis=1) <= umax,  # |v_k| <= v_max
        cp.norm(offset + cp.sum(u, axis=0), 2) <= t,  # |x_K - slot| <= t
    ]
    problem = cp.Problem(cp.Minimize(t), constraints)
    if not problem.is_dpp():  # pragma: no cover - construction guarantees it
        raise RuntimeError("reachability SOCP is not DPP")
    return _HorizonProblem(problem, offset, step0, dmax, umax, u, t)


def min_distance_socp(p0, v0, slot, steps: int, *, dt: float, v_max: float,
                      a_max: float) -> ReachResult:
    """Minimum distance to ``slot`` the executor can reach at step ``steps``, by SOCP.

    With per-step displacements ``u_k = dt v_k`` (``u_0 = dt v0``)::

        minimise    t
        subject to  |u_{k+1} - u_k| <= a_max dt^2      k = 0..K-1
                    |u_k|           <= v_max dt        k = 1..K
                    |p0 + sum_k u_k - slot| <= t

    which is exact for the executor (module docstring). Solved with Clarabel; the problem
    for each ``K`` is built once (cvxpy ``Parameter`` s, DPP) and re-solved.

    Parameters
    ----------
    p0, v0, slot : (3,) array_like of float
        Start position [m], start velocity [m/s] (``|v0| <= v_max``), slot [m].
    steps : int, >= 0
        Horizon ``K``.
    dt, v_max, a_max : float, > 0
        s, m/s, m/s^2.

    Returns
    -------
    ReachResult

    Raises
    ------
    RuntimeError
        If Clarabel returns any status but optimal (the problem is always feasible).
    """
    _check_dynamics(dt, v_max, a_max)
    p0, v0, slot = _vec3("p0", p0), _vec3("v0", v0), _vec3("slot", slot)
    _check_speed("v0", v0, v_max)
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 0:
        raise ValueError(f"steps must be an integer >= 0, got {steps!r}")
    return _solve_horizon(p0 - slot, dt * v0, int(steps), dt, v_max, a_max, slot)


def _solve_horizon(offset: np.ndarray, step0: np.ndarray, K: int, dt: float, v_max: float,
                   a_max: float, slot: np.ndarray) -> ReachResult:
    if K == 0:
        return ReachResult(0, float(np.linalg.norm(offset)), np.zeros((0, 3)),
                           np.zeros((0, 3)), "optimal", 0.0, "none")
    hp = _horizon_problem(K)
    hp.offset.value = offset
    hp.step0.value = step0
    hp.step_change_max.value = a_max * dt * dt
    hp.step_max.value = v_max * dt
    t0 = time.perf_counter()
    hp.problem.solve(solver=cp.CLARABEL, **_CLARABEL_SETTINGS)
    elapsed = time.perf_counter() - t0
    if hp.problem.status != cp.OPTIMAL:
        raise RuntimeError(f"reachability SOCP (K = {K}) returned status "
                           f"{hp.problem.status!r}; no bound is reported on a failed solve")
    u = np.array(hp.steps.value, dtype=float)
    positions = slot + offset + np.cumsum(u, axis=0)
    return ReachResult(K, float(hp.distance.value), u / dt, positions, hp.problem.status,
                       elapsed)


def _screen_grid(offset: np.ndarray, step0: np.ndarray, kmax: int, dt: float, v_max: float,
                 a_max: float, arrive_tol: float) -> np.ndarray:
    """Necessary conditions for arrival at step ``K``, for ``K = 0..kmax``; ``(P, kmax+1)``.

    ``offset`` (P, 3) = p0 - slot [m], ``step0`` (P, 3) = dt v0 [m]. Two relaxations, each
    an exact reachability test of a larger set of runs, so failing either proves that no
    executor run arrives at step ``K``:

    - *no speed clamp:* ``x_K - p0 - K dt v0 = dt sum_i (K - i + 1) dv_i`` with
      ``|dv_i| <= a_max dt`` fills the ball of radius ``a_max dt^2 K (K+1) / 2``;
    - *along the slot direction* ``e``: ``w_k = v_k . e`` obeys ``|w_k - w_{k-1}| <= a_max dt``
      and ``w_k <= v_max``, so ``(x_K - p0) . e <= dt sum_{j<=K} min(w_0 + j a_max dt, v_max)``,
      and arrival needs ``(x_K - p0) . e > |p0 - slot| - arrive_tol``.
    """
    reach = arrive_tol + TIE_TOLERANCE_M
    K = np.arange(kmax + 1, dtype=float)
    dist = np.linalg.norm(offset, axis=1)
    # no speed clamp: |offset + K u0| < reach + a dt^2 K (K+1) / 2
    drift_sq = (np.sum(offset**2, axis=1)[:, None]
                + 2.0 * K[None, :] * np.sum(offset * step0, axis=1)[:, None]
                + K[None, :] ** 2 * np.sum(step0**2, axis=1)[:, None])  # |offset + K u0|^2
    drift = np.sqrt(np.maximum(drift_sq, 0.0))
    ok_ball = drift < reach + 0.5 * a_max * dt * dt * K * (K + 1.0)
    # along the direction to the slot
    with np.errstate(invalid="ignore", divide="ignore"):
        e = np.where(dist[:, None] > 0, -offset / np.where(dist > 0, dist, 1.0)[:, None], 0.0)
    w0 = np.sum(step0 * e, axis=1) / dt  # m/s
    j = np.arange(1, kmax + 1, dtype=float)
    w = np.minimum(w0[:, None] + j[None, :] * a_max * dt, v_max)
    along = np.concatenate([np.zeros((len(dist), 1)), dt * np.cumsum(w, axis=1)], axis=1)
    ok_line = along > dist[:, None] - reach
    return ok_ball & ok_line


def _stop_then_go_steps(offset: np.ndarray, step0: np.ndarray, dt: float, v_max: float,
                        a_max: float, arrive_tol: float) -> np.ndarray:
    """Steps of a constructive run (brake at full rate, then the from-rest optimum); an
    upper bound on the minimum arrival step, ``(P,)`` int."""
    speed = np.linalg.norm(step0, axis=1) / dt
    dv = a_max * dt
    n_stop = np.ceil(speed / dv).astype(np.int64)  # the last braking step ends at v = 0
    m = np.maximum(n_stop - 1, 0).astype(float)  # steps with positive speed while braking
    brake = dt * (m * speed - dv * m * (m + 1.0) / 2.0)  # m
    with np.errstate(invalid="ignore", divide="ignore"):
        direction = np.where(speed[:, None] > 0, step0 / np.where(speed > 0, speed * dt,
                                                                  1.0)[:, None], 0.0)
    rest = np.linalg.norm(offset + brake[:, None] * direction, axis=1)
    # + 1 step of slack against rounding in the braking phase
    return n_stop + _steps_from_rest(rest + 1e-9, dt, v_max, a_max, arrive_tol) + 1


def arrival_steps_screen(p0, v0, slot, *, dt: float, v_max: float, a_max: float,
                         arrive_tol: float):
    """Cheap analytic lower bound on the minimum arrival step from a moving state.

    The first ``K`` that passes both necessary conditions of the screen (no-clamp ball and
    along-line reach; see the source of ``_screen_grid``). Exact from rest (it reduces to
    :func:`min_arrival_steps_from_rest`) and usually exact or close when ``v0`` points at
    the slot. Vectorised: ``p0``, ``v0``, ``slot`` broadcast over ``(..., 3)``.

    Returns
    -------
    int or ndarray of int64 (the broadcast batch shape)
    """
    _check_dynamics(dt, v_max, a_max, arrive_tol)
    p0 = checks.finite_array("p0", p0, (3,))
    v0 = checks.finite_array("v0", v0, (3,))
    slot = checks.finite_array("slot", slot, (3,))
    _check_speed("v0", v0, v_max)
    p0, v0, slot = np.broadcast_arrays(p0, v0, slot)
    shape = p0.shape[:-1]
    offset = (p0 - slot).reshape(-1, 3)
    step0 = (dt * v0).reshape(-1, 3)
    k = _screen_first(offset, step0, dt, v_max, a_max, arrive_tol)[0]
    return int(k[0]) if shape == () else k.reshape(shape)


def _screen_first(offset, step0, dt, v_max, a_max, arrive_tol):
    """(first K passing the screen, constructive upper bound), both ``(P,)`` int."""
    upper = _stop_then_go_steps(offset, step0, dt, v_max, a_max, arrive_tol)
    ok = _screen_grid(offset, step0, int(upper.max()), dt, v_max, a_max, arrive_tol)
    K = np.arange(ok.shape[1])
    ok &= K[None, :] <= upper[:, None]
    ok[np.arange(len(upper)), upper] = True  # the constructive run arrives at `upper`
    return np.argmax(ok, axis=1).astype(np.int64), upper


def min_arrival_steps_socp(p0, v0, slot, *, dt: float, v_max: float, a_max: float,
                           arrive_tol: float) -> int:
    """Minimum number of executor steps to arrive at ``slot`` from position ``p0`` moving
    with velocity ``v0``, by SOCP over the horizon.

    The UAV arrives at the first ``K`` with ``min_distance_socp(K) < arrive_tol`` (ties
    within :data:`TIE_TOLERANCE_M` count as arrived). Reachability at a fixed ``K`` is *not*
    monotone in ``K`` from a moving state (a fast UAV may reach the slot ball at ``K`` and
    be unable to be in it at ``K + 1``), so bisection on ``K`` could skip the first arrival
    and overstate the bound. Instead ``K`` is scanned upward from the analytic screen
    (:func:`arrival_steps_screen`), solving the SOCP only where both necessary conditions
    hold; the scan ends at the latest at a constructive brake-then-go run. At rest the
    screen is exact and one SOCP confirms it, so the result equals
    :func:`min_arrival_steps_from_rest`.

    Parameters
    ----------
    p0, v0, slot : (3,) array_like of float
        m, m/s (``|v0| <= v_max``), m.
    dt, v_max, a_max, arrive_tol : float, > 0
        s, m/s, m/s^2, m.

    Returns
    -------
    int
        Steps; times ``dt`` gives seconds.

    Raises
    ------
    RuntimeError
        On any non-optimal solver status, or if no horizon up to the constructive run is
        found reachable (inconsistent numerics).
    """
    _check_dynamics(dt, v_max, a_max, arrive_tol)
    p0, v0, slot = _vec3("p0", p0), _vec3("v0", v0), _vec3("slot", slot)
    _check_speed("v0", v0, v_max)
    return _arrival_socp(p0 - slot, dt * v0, slot, dt, v_max, a_max, arrive_tol)


def _arrival_socp(offset, step0, slot, dt, v_max, a_max, arrive_tol) -> int:
    first, upper = _screen_first(offset[None], step0[None], dt, v_max, a_max, arrive_tol)
    first, upper = int(first[0]), int(upper[0])
    if first == 0:
        return 0
    ok = _screen_grid(offset[None], step0[None], upper, dt, v_max, a_max, arrive_tol)[0]
    for K in range(first, upper + 1):
        if not ok[K]:
            continue
        res = _solve_horizon(offset, step0, K, dt, v_max, a_max, slot)
        if res.distance_m < arrive_tol + TIE_TOLERANCE_M:
            return K
    raise RuntimeError(f"no horizon up to the constructive {upper} steps is reachable: "
                       "inconsistent solver output")


# -------------------------------------------------------------------------- makespan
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
        UAVs at rest; for moving UAVs each entry is a valid lower bound (analytic screen) and those used by
        ``assignment`` are exact (SOCP).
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
    _check_dynamics(dt, v_max, a_max, arrive_tol)
    p = checks.finite_array("starts", starts, (3,))
    q = checks.finite_array("slots", slots, (3,))
    if p.ndim != 2 or p.shape[0] == 0:
        raise ValueError(f"starts must be a non-empty (n, 3) array, got shape {p.shape}")
    if q.ndim != 2 or q.shape[0] < p.shape[0]:
        raise ValueError(f"slots must be an (m, 3) array with m >= n = {p.shape[0]}, got "
                         f"shape {q.shape}")
    n, m = p.shape[0], q.shape[0]
    offset = p[:, None, :] - q[None, :, :]  # (n, m, 3)
    steps = _steps_from_rest(np.linalg.norm(offset, axis=2), dt, v_max, a_max, arrive_tol)
    if velocities is not None:
        v = checks.finite_array("velocities", velocities, (3,))
        if v.shape != p.shape:
            raise ValueError(f"velocities must have shape {p.shape}, got {v.shape}")
        _check_speed("velocities", v, v_max)
        moving = np.any(v != 0.0, axis=1)
        exact = np.repeat(~moving[:, None], m, axis=1)
        if np.any(moving):
            rows = np.flatnonzero(moving)
            step0 = np.repeat(dt * v[rows][:, None, :], m, axis=1).reshape(-1, 3)
            first, _ = _screen_first(offset[rows].reshape(-1, 3), step0, dt, v_max, a_max,
                                     arrive_tol)
            steps[rows] = first.reshape(len(rows), m)
        rows_n = np.arange(n)
        while True:
            assignment, value = bottleneck_assignment(steps)
            used = ~exact[rows_n, assignment]
            if not np.any(used):
                break
            for i, j in zip(rows_n[used], assignment[used]):  # one SOCP scan per pair
                steps[i, j] = _arrival_socp(offset[i, j], dt * v[i], q[j], dt, v_max, a_max,
                                            arrive_tol)
                exact[i, j] = True
    assignment, value = bottleneck_assignment(steps)
    per_uav = steps[np.arange(n), assignment]
    return MakespanBound(time_s=float(value) * dt, steps=int(value),
                         assignment=assignment, times_s=per_uav.astype(float) * dt,
                         pair_steps=steps.astype(np.int64))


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
    from planner.assign.common import use_sparse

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
    from planner.assign import LevelGraph, WorkBudgetExceeded, bottleneck_distance_lower_bound

    _check_dynamics(dt, v_max, a_max, arrive_tol)
    p = _points("starts", starts)
    q = _points("slots", slots, rows=p.shape[0])
    if max_work is not None and (isinstance(max_work, (bool, np.bool_))
                                 or not isinstance(max_work, (int, float, np.integer,
                                                              np.floating))
                                 or not np.isfinite(max_work) or int(max_work) != max_work
                                 or max_work < 0):
        raise ValueError(f"max_work must be an integer >= 0 or None, got {max_work!r}")
    if rest_makespan_path(p.shape[0], q.shape[0], method) == "sparse":
        def cost(d):
            return np.asarray(rest_to_rest_steps(d, dt=dt, v_max=v_max, a_max=a_max,
                                                 arrive_tol=arrive_tol), dtype=np.int64)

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
    dist = np.linalg.norm(p[:, None, :] - q[None, :, :], axis=2)
    steps = np.asarray(rest_to_rest_steps(dist, dt=dt, v_max=v_max, a_max=a_max,
                                          arrive_tol=arrive_tol), dtype=np.int64)
    assignment, value = bottleneck_assignment(steps)
    per_uav = steps[np.arange(p.shape[0]), assignment]
    return MakespanBound(time_s=float(value) * dt, steps=int(value), assignment=assignment,
                         times_s=per_uav.astype(float) * dt, pair_steps=steps, kind="rest")


def rest_makespan_for(scenario, starts, slots, *, method: str = "auto",
                      max_work: int | None = SPARSE_MAX_WORK) -> MakespanBound:
    """:func:`rest_makespan` with the limits of a :class:`planner.model.scenario.Scenario`
    (``dt``, ``v_max``, ``a_max``, ``arrive_tolerance``)."""
    return rest_makespan(starts, slots, dt=scenario.dt, v_max=scenario.v_max,
                         a_max=scenario.a_max, arrive_tol=scenario.arrive_tolerance,
                         method=method, max_work=max_work)
