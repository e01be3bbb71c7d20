"""Rest-to-rest steps under a per-axis vehicle profile (docs/model.md §8.7).

A per-axis :class:`planner.model.vehicle.VehicleProfile` bounds the horizontal part of the
velocity by its norm (``|v_xy| <= v_xy``, ``|dv_xy| <= a_xy dt``) and the vertical part by
an interval (``-v_down <= v_z <= v_up``, ``-a_down dt <= dv_z <= a_up dt``). A run from rest
to rest projects onto each group as a run of its own:

- horizontally, a 2-D run under the isotropic limits ``v_xy``, ``a_xy``: it covers at most
  the rest-to-rest distance ``R_k`` of :func:`planner.bounds.rest.rest_to_rest_distance`;
- vertically, a 1-D run whose speed may grow by ``a_up dt`` and shrink by ``a_down dt`` per
  step. Climbing, ``w_j <= j a_up dt`` (it starts at rest) and ``w_j <= (k + 1 - j) a_down
  dt`` (it must be at rest after step ``k + 1``), so a climb of ``k`` steps covers at most
  the *stroke* ``dt sum_j min(j a_up dt, (k + 1 - j) a_down dt, v_up)``
  (:func:`stroke_distance`); a descent swaps ``a_up`` and ``a_down`` and uses ``v_down``.

A UAV at rest on its slot after ``k`` steps is within ``arrive_tol`` of it in each group, so
``k`` is at least the steps of each group (:func:`rest_to_rest_steps_profile`, the maximum of
the two); this is the pair cost of the per-axis makespan bound
(:func:`planner.bounds.makespan.rest_makespan_profile`). The isotropic profile keeps the
3-D formula of :func:`planner.bounds.rest.rest_to_rest_steps` unchanged.
"""

from __future__ import annotations

import numpy as np

from planner.bounds.rest import TIE_TOLERANCE_M, check_dynamics, rest_to_rest_steps
from planner.model import checks

__all__ = ["stroke_sum", "stroke_distance", "stroke_steps", "rest_to_rest_steps_profile",
           "rest_steps_matrix_profile", "group_displacements"]


def _ramp_sum(n: np.ndarray, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``sum_{j=1..n} min(j q, v)`` (closed form), elementwise."""
    m = np.minimum(n, np.floor(v / q))
    return q * m * (m + 1.0) / 2.0 + (n - m) * v


def stroke_sum(k, q_accel, q_brake, v):
    """``sum_{j=1..k} min(j q_accel, (k + 1 - j) q_brake, v)`` elementwise (broadcast), the
    step speeds of the fastest ``k``-step run from rest to rest whose speed grows by at most
    ``q_accel`` and shrinks by at most ``q_brake`` per step (no input checks).

    The first ``J0 = floor((k + 1) q_brake / (q_accel + q_brake))`` steps are limited by the
    ramp up (``j q_accel <= (k + 1 - j) q_brake`` exactly there), the other ``k - J0`` by the
    ramp down, so the sum is two one-sided ramps."""
    k = np.asarray(k, dtype=float)
    qa, qb = np.asarray(q_accel, dtype=float), np.asarray(q_brake, dtype=float)
    j0 = np.minimum(np.floor((k + 1.0) * qb / (qa + qb)), k)
    return _ramp_sum(j0, qa, v) + _ramp_sum(k - j0, qb, v)


def _check_limits(**limits) -> None:
    for name, value in limits.items():
        arr = checks.finite_array(name, value)
        if np.any(arr <= 0):
            raise ValueError(f"{name} must be > 0, got {value!r}")


def stroke_distance(steps, *, dt: float, v_max, a_accel, a_brake):
    """Largest distance [m] a 1-D run covers in ``steps`` steps from rest and is at rest one
    step later, when its speed is at most ``v_max`` and grows by at most ``a_accel dt`` and
    shrinks by at most ``a_brake dt`` per step::

        R_k = dt sum_{j=1..k} min(j a_accel dt, (k + 1 - j) a_brake dt, v_max)

    With ``a_accel == a_brake`` it is :func:`planner.bounds.rest.rest_to_rest_distance`.
    Parameters broadcast (arrays of steps and of limits)."""
    check_dynamics(dt, 1.0, 1.0)
    k = np.asarray(steps)
    if not np.issubdtype(k.dtype, np.integer) or np.any(k < 0):
        raise ValueError("steps must be integers >= 0")
    _check_limits(v_max=v_max, a_accel=a_accel, a_brake=a_brake)
    r = dt * stroke_sum(k, np.asarray(a_accel, float) * dt, np.asarray(a_brake, float) * dt,
                        np.asarray(v_max, float))
    return float(r) if np.ndim(r) == 0 else r


def stroke_steps(distance, *, dt: float, v_max, a_accel, a_brake, arrive_tol=0.0):
    """Least ``k`` with ``stroke_distance(k) >= distance - arrive_tol`` (ties within
    :data:`planner.bounds.rest.TIE_TOLERANCE_M` count as reached), elementwise; int64 of the
    broadcast shape. ``stroke_distance`` is nondecreasing in ``k`` (every cap of ``k + 1``
    steps is at least the one of ``k``), so a bisection over ``k`` is exact."""
    checks.positive("dt", dt)
    checks.positive("arrive_tol", arrive_tol, allow_zero=True)
    d = checks.finite_array("distance", distance)
    if np.any(d < 0):
        raise ValueError("distance must be >= 0")
    _check_limits(v_max=v_max, a_accel=a_accel, a_brake=a_brake)
    v = np.asarray(v_max, dtype=float)
    qa, qb = np.asarray(a_accel, dtype=float) * dt, np.asarray(a_brake, dtype=float) * dt
    need = np.maximum(d - arrive_tol - TIE_TOLERANCE_M, 0.0)
    need, v, qa, qb = np.broadcast_arrays(need, v, qa, qb)
    # accelerate, cruise, brake: this many steps always suffice
    hi = np.ceil(need / (v * dt)) + np.ceil(v / qa) + np.ceil(v / qb) + 2.0
    lo = np.zeros_like(hi)  # invariant: R(lo - 1) < need <= R(hi), R(0) = 0
    while np.any(hi > lo):
        mid = np.floor((lo + hi) / 2.0)
        ok = dt * stroke_sum(mid, qa, qb, v) >= need
        hi = np.where(ok, mid, hi)
        lo = np.where(ok, lo, mid + 1.0)
    k = hi.astype(np.int64)
    return int(k) if k.ndim == 0 else k


def group_displacements(displacement) -> tuple[np.ndarray, np.ndarray]:
    """``(|d_xy|, d_z)`` of displacements ``(..., 3)``."""
    d = np.asarray(displacement, dtype=float)
    return np.hypot(d[..., 0], d[..., 1]), d[..., 2]


def rest_to_rest_steps_profile(displacement, *, dt: float, profile, arrive_tol: float = 0.0):
    """Fewest steps after which a UAV at rest can be at rest within ``arrive_tol`` of a point
    ``displacement`` ``(..., 3)`` [m] away under ``profile`` (module docstring): for an
    isotropic profile :func:`planner.bounds.rest.rest_to_rest_steps` of ``|displacement|``
    (unchanged), else the maximum of the horizontal and the vertical group's steps. A lower
    bound on any executor run under the profile; int64 of shape ``(...)``."""
    checks.positive("dt", dt)
    checks.positive("arrive_tol", arrive_tol, allow_zero=True)
    d = checks.finite_array("displacement", displacement, (3,))
    if profile.isotropic:
        return np.asarray(rest_to_rest_steps(np.linalg.norm(d, axis=-1), dt=dt,
                                             v_max=profile.v_xy, a_max=profile.a_xy,
                                             arrive_tol=arrive_tol), dtype=np.int64)
    horizontal, vertical = group_displacements(d)
    k_xy = np.asarray(rest_to_rest_steps(horizontal, dt=dt, v_max=profile.v_xy,
                                         a_max=profile.a_xy, arrive_tol=arrive_tol),
                      dtype=np.int64)
    up = vertical >= 0.0
    k_z = stroke_steps(np.abs(vertical), dt=dt,
                       v_max=np.where(up, profile.v_up, profile.v_down),
                       a_accel=np.where(up, profile.a_up, profile.a_down),
                       a_brake=np.where(up, profile.a_down, profile.a_up),
                       arrive_tol=arrive_tol)
    return np.maximum(k_xy, k_z).astype(np.int64)


def rest_steps_matrix_profile(starts: np.ndarray, slots: np.ndarray, *, dt: float, profile,
                              arrive_tol: float) -> np.ndarray:
    """``(n, m)`` int64: :func:`rest_to_rest_steps_profile` from each start to each slot."""
    return np.asarray(rest_to_rest_steps_profile(slots[None, :, :] - starts[:, None, :],
                                                 dt=dt, profile=profile,
                                                 arrive_tol=arrive_tol), dtype=np.int64)
