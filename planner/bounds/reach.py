"""Reachability from a moving state (docs/model.md §8): the least distance to a slot at a
given step, and the least arrival step, for the executor's discrete dynamics.

Choosing ``v* = w`` realises any next velocity ``w`` with ``|w - v_k| <= a_max dt`` and
``|w| <= v_max`` unchanged, and nothing else is reachable, so the velocity sequences of the
executor (:mod:`planner.bounds.rest`) are *exactly* the convex set
``{|v_{k+1} - v_k| <= a_max dt, |v_k| <= v_max}``: the second-order cone program below is
exact (not only a relaxation), and the position reachable at step ``K`` is a convex set.

- :func:`min_distance_socp` -- minimum distance to the slot at horizon ``K`` as an SOCP
  (cvxpy + Clarabel);
- :func:`arrival_steps_screen` -- a cheap analytic lower bound on the arrival step;
- :func:`min_arrival_steps_socp` -- scanned over ``K`` from that screen.

The arrival makespan bound built on them is :func:`planner.bounds.makespan.makespan_min`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from planner.bounds.rest import (TIE_TOLERANCE_M, check_dynamics, check_speed,
                                 min_arrival_steps_unchecked, vector3)
from planner.model import checks

__all__ = ["ReachResult", "arrival_steps_screen", "min_arrival_steps_socp",
           "min_distance_socp", "screen_first_steps", "socp_arrival_steps"]

#: Clarabel settings for the reachability SOCP, passed per call (Clarabel's defaults, made
#: explicit). The optimal distance is then accurate to ~1e-8 relative; near the decision
#: value ``arrive_tol`` that is ~2e-8 m (measured), far below :data:`TIE_TOLERANCE_M`.
#: Tighter tolerances (1e-9, 1e-10) were tried and occasionally end "almost solved".
_CLARABEL_SETTINGS = {"tol_gap_abs": 1e-8, "tol_gap_rel": 1e-8, "tol_feas": 1e-8}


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
    import cvxpy as cp  # here: a bound that needs no SOCP never loads cvxpy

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
    check_dynamics(dt, v_max, a_max)
    p0, v0, slot = vector3("p0", p0), vector3("v0", v0), vector3("slot", slot)
    check_speed("v0", v0, v_max)
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 0:
        raise ValueError(f"steps must be an integer >= 0, got {steps!r}")
    return _solve_horizon(p0 - slot, dt * v0, int(steps), dt, v_max, a_max, slot)


def _solve_horizon(offset: np.ndarray, step0: np.ndarray, K: int, dt: float, v_max: float,
                   a_max: float, slot: np.ndarray) -> ReachResult:
    if K == 0:
        return ReachResult(0, float(np.linalg.norm(offset)), np.zeros((0, 3)),
                           np.zeros((0, 3)), "optimal", 0.0, "none")
    import cvxpy as cp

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
    return n_stop + min_arrival_steps_unchecked(rest + 1e-9, dt, v_max, a_max, arrive_tol) + 1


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
    check_dynamics(dt, v_max, a_max, arrive_tol)
    p0 = checks.finite_array("p0", p0, (3,))
    v0 = checks.finite_array("v0", v0, (3,))
    slot = checks.finite_array("slot", slot, (3,))
    check_speed("v0", v0, v_max)
    p0, v0, slot = np.broadcast_arrays(p0, v0, slot)
    shape = p0.shape[:-1]
    offset = (p0 - slot).reshape(-1, 3)
    step0 = (dt * v0).reshape(-1, 3)
    k = screen_first_steps(offset, step0, dt, v_max, a_max, arrive_tol)[0]
    return int(k[0]) if shape == () else k.reshape(shape)


def screen_first_steps(offset, step0, dt, v_max, a_max, arrive_tol):
    """``(first, upper)``, both ``(P,)`` int: the first ``K`` passing the screen
    (:func:`arrival_steps_screen`, a lower bound on the arrival step) and the steps of the
    constructive brake-then-go run (an upper bound), for ``offset`` (P, 3) = p0 - slot [m]
    and ``step0`` (P, 3) = dt v0 [m]; the inputs are taken as checked."""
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
    check_dynamics(dt, v_max, a_max, arrive_tol)
    p0, v0, slot = vector3("p0", p0), vector3("v0", v0), vector3("slot", slot)
    check_speed("v0", v0, v_max)
    return socp_arrival_steps(p0 - slot, dt * v0, slot, dt, v_max, a_max, arrive_tol)


def socp_arrival_steps(offset, step0, slot, dt, v_max, a_max, arrive_tol) -> int:
    """:func:`min_arrival_steps_socp` of one pair given as ``offset`` (3,) = p0 - slot [m]
    and ``step0`` (3,) = dt v0 [m], the inputs taken as checked."""
    first, upper = screen_first_steps(offset[None], step0[None], dt, v_max, a_max, arrive_tol)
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

