"""Time-parametrised references for a planned flight (docs/model.md §4, §8).

Straight lines with one synchronised time scaling per trial, as in CAPT (Turpin, Michael &
Kumar, "CAPT: Concurrent assignment and planning of trajectories for multiple robots", IJRR
33(1), 2014): every UAV ``i`` of a trial shares the scalar profile ``beta(t) in [0, 1]``::

    p_i(t) = s_i + beta(t) (g_i - s_i)

With the minimum-sum-of-squares assignment, ``(s_i - s_j) . (g_i - g_j) >= 0`` for every pair
(swap optimality), so ``|p_i - p_j|^2 >= (1 - beta)^2 |s_i - s_j|^2 + beta^2 |g_i - g_j|^2``
and the pair never comes closer than ``A B / sqrt(A^2 + B^2) >= min(A, B) / sqrt 2``
(``A = |s_i - s_j|``, ``B = |g_i - g_j|``): CAPT's separation property.

The profile is *discrete-time consistent*: it is a sequence of step velocities, the way the
executor moves (``x_{k+1} = x_k + v_{k+1} dt``). For the longest line ``D`` of a trial, with
``q = a_ref dt`` (``a_ref = accel_fraction a_max``) and ``v_ref = speed_fraction v_max``, the
step speeds of a ``K``-step run are the discrete trapezoid (or triangle)::

    c_j = min(j q, (K + 1 - j) q, v_ref),   j = 1..K,       c_0 = c_{K+1} = 0

``K`` is the least with ``dt sum_j c_j >= D``, and the speeds are scaled by
``D / (dt sum_j c_j) <= 1`` so the longest line ends exactly on its goal. So every step changes
a line's speed by at most ``a_ref dt`` and no line flies faster than ``v_ref``; the run starts
at rest and its last step is slow enough (``<= a_ref dt``) to be shed in one step. Other
lines of the trial are shorter and proportionally slower. ``beta_k = sum_{j<=k} c_j /
sum_j c_j``.

Headroom. The reference uses only fractions of the limits, because a tracking law must be able
to do more than the reference does — close a lag, absorb the reactive layer — without hitting
the limiter (which would turn a small error into a growing one):

- :data:`SPEED_FRACTION` = 0.9: at cruise the tracker keeps ``0.1 v_max`` (1.5 m/s by default)
  to close a lag (about 0.75 m of it at the default gain of 2 /s before it saturates);
- :data:`ACCEL_FRACTION` = 0.75: below the limiter's arrival guard, which plans its stop at
  ``0.9 a_max`` (:data:`planner.executor.limiter.ARRIVE_BRAKE_FRACTION`); a reference that
  brakes no harder than the guard's profile is never cut by it, and the remaining
  ``0.25 a_max`` per step is the tracker's authority while the reference accelerates or brakes.

Under a per-axis or jerk-limited vehicle profile (``Scenario.profile``) the lines and the shared
``beta`` stay; ``beta`` is timed by :mod:`planner.executor.scaling` against every line of the
trial (the same fractions of each per-axis bound; an asymmetric trapezoid, or a jerk-limited
S-curve). The isotropic point mass without a jerk limit takes the path above unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.model import checks
from planner.model.scenario import Scenario

__all__ = ["Reference", "straight_line_reference", "SPEED_FRACTION", "ACCEL_FRACTION",
           "profile_steps"]

#: [-] reference cruise speed as a fraction of ``v_max`` (module docstring: headroom)
SPEED_FRACTION = 0.9
#: [-] reference acceleration as a fraction of ``a_max`` (below the arrival guard's 0.9)
ACCEL_FRACTION = 0.75

_GRID_EPS = 1e-9  # [steps] a time this close to a multiple of dt is on the grid


@dataclass(frozen=True)
class Reference:
    """Straight-line references of a batch of trials, one time scaling per trial.

    Attributes
    ----------
    starts, goals : (batch, n, 3) float, m
    progress : (batch, K + 1) float — ``beta`` at step ``k`` (0 at ``k = 0``, 1 from the
        trial's last step on; ``K`` the longest trial's step count)
    steps : (batch,) int — steps of each trial's profile (``beta = 1`` from then on)
    dt : float, s — the step of the profile (the scenario's)
    """

    starts: np.ndarray
    goals: np.ndarray
    progress: np.ndarray
    steps: np.ndarray
    dt: float

    def __post_init__(self) -> None:
        for name in ("starts", "goals", "progress", "steps"):
            getattr(self, name).setflags(write=False)

    @property
    def batch(self) -> int:
        return self.starts.shape[0]

    @property
    def n(self) -> int:
        return self.starts.shape[1]

    @property
    def duration_s(self) -> np.ndarray:
        """``(batch,)`` s: when each trial's reference reaches its goals."""
        return self.steps * self.dt

    @property
    def lines(self) -> np.ndarray:
        """``(batch, n, 3)`` m: ``g_i - s_i``."""
        return self.goals - self.starts

    def scaling(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """``(beta(t), beta'(t))``, each ``(batch,)``: the progress (linear between steps)
        and its rate [1/s], that of the step ending at or after ``t`` — at ``t = k dt`` the
        executor's velocity is the one it flew during step ``k`` — and 0 at ``t = 0`` and
        after the last step."""
        t = float(t)
        if not np.isfinite(t) or t < 0:
            raise ValueError(f"t must be a finite time >= 0 s, got {t!r}")
        kf = t / self.dt
        last = self.progress.shape[1] - 1
        k_round = round(kf)
        on_grid = abs(kf - k_round) < _GRID_EPS
        k0 = int(k_round) if on_grid else int(np.floor(kf))
        frac = 0.0 if on_grid else kf - k0
        lo, hi = min(k0, last), min(k0 + 1, last)
        beta = (1.0 - frac) * self.progress[:, lo] + frac * self.progress[:, hi]
        j = k0 if on_grid else k0 + 1  # the step ending at or after t
        if j == 0 or j > last:
            rate = np.zeros(self.batch)
        else:
            rate = (self.progress[:, j] - self.progress[:, j - 1]) / self.dt
        return beta, rate

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Reference position and velocity ``(batch, n, 3)`` at time ``t`` [s]: position
        linear between steps; velocity that of the step ending at or after ``t``, 0 once the
        reference has ended."""
        beta, rate = self.scaling(t)
        lines = self.lines
        return (self.starts + beta[:, None, None] * lines, rate[:, None, None] * lines)


def _caps_table(kmax: int, q: float, v_cap: float) -> np.ndarray:
    """``caps[k, j-1] = c_j`` of a ``k``-step run (0 beyond ``k``), ``(kmax + 1, kmax)``."""
    k = np.arange(kmax + 1, dtype=float)[:, None]
    j = np.arange(1, kmax + 1, dtype=float)[None, :]
    return np.maximum(np.minimum(np.minimum(j, k + 1 - j) * q, v_cap), 0.0)


def profile_steps(distance, *, dt: float, v_ref: float, a_ref: float) -> np.ndarray:
    """Least ``K`` with ``dt sum_j c_j >= distance`` for the discrete trapezoid of the module
    docstring (speeds up to ``v_ref``, changes up to ``a_ref dt`` per step); ``(...,)`` int."""
    d = np.asarray(distance, dtype=float)
    q = a_ref * dt
    kmax = int(np.ceil(d.max(initial=0.0) / (v_ref * dt) + 2 * np.ceil(v_ref / q) + 2))
    reach = dt * _caps_table(kmax, q, v_ref).sum(axis=1)  # non-decreasing in k
    return np.searchsorted(reach, d * (1 - 1e-12), side="left").astype(np.int64)


def straight_line_reference(scenario: Scenario, starts, goals, *,
                            speed_fraction: float = SPEED_FRACTION,
                            accel_fraction: float = ACCEL_FRACTION) -> Reference:
    """The CAPT reference of each trial: straight lines ``starts -> goals``, one discrete
    trapezoidal time scaling per trial fitted to its longest line under
    ``speed_fraction v_max`` and ``accel_fraction a_max`` (module docstring); under a
    per-axis or jerk-limited ``scenario.profile``, the scaling of
    :mod:`planner.executor.scaling` fitted to every line under the same fractions of each
    bound.

    Parameters
    ----------
    scenario : Scenario — ``dt`` and ``profile`` (the point mass of ``v_max``, ``a_max``
        unless it has a vehicle)
    starts, goals : (batch, n, 3) or (n, 3) float, m — UAV ``i`` flies ``starts[:, i]`` to
        ``goals[:, i]`` (goals in assignment order)
    speed_fraction, accel_fraction : float in (0, 1]
    """
    checks.in_range("speed_fraction", speed_fraction, 0.0, 1.0, low_open=True)
    checks.in_range("accel_fraction", accel_fraction, 0.0, 1.0, low_open=True)
    s = checks.finite_array("starts", starts, (3,))
    g = checks.finite_array("goals", goals, (3,))
    if s.ndim == 2:
        s = s[None]
    if g.ndim == 2:
        g = g[None]
    if s.ndim != 3 or s.shape != g.shape:
        raise ValueError(f"starts and goals must both be (batch, n, 3), got {s.shape} and "
                         f"{g.shape}")
    dt = scenario.dt
    profile = scenario.profile
    if not profile.isotropic or profile.jerk is not None:
        return _profile_reference(s, g, dt, profile, speed_fraction, accel_fraction)
    v_ref, a_ref = speed_fraction * profile.v_xy, accel_fraction * profile.a_xy
    longest = np.linalg.norm(g - s, axis=-1).max(axis=1)  # (batch,)
    steps = profile_steps(longest, dt=dt, v_ref=v_ref, a_ref=a_ref)
    kmax = int(steps.max(initial=0))
    caps = _caps_table(kmax, a_ref * dt, v_ref)[steps]  # (batch, kmax) step speeds of each K
    total = caps.sum(axis=1, keepdims=True)
    cum = np.concatenate([np.zeros((len(steps), 1)), np.cumsum(caps, axis=1)], axis=1)
    progress = np.minimum(np.where(total > 0, cum / np.where(total > 0, total, 1.0), 1.0), 1.0)
    progress = np.where(np.arange(kmax + 1)[None, :] >= steps[:, None], 1.0, progress)
    return Reference(starts=s.copy(), goals=g.copy(), progress=progress, steps=steps, dt=dt)


def _profile_reference(s: np.ndarray, g: np.ndarray, dt: float, profile, speed_fraction: float,
                       accel_fraction: float) -> Reference:
    """:func:`straight_line_reference` under a per-axis or jerk-limited profile: the time
    scaling of :mod:`planner.executor.scaling` fitted to every line of the trial."""
    from planner.executor.scaling import jerk_progress, time_constants, trapezoid_progress

    tau_v, tau_a, tau_b, tau_j = time_constants(g - s, profile)
    fractions = dict(dt=dt, speed_fraction=speed_fraction, accel_fraction=accel_fraction)
    if profile.jerk is None:
        progress, steps = trapezoid_progress(tau_v, tau_a, tau_b, **fractions)
    else:
        progress, steps = jerk_progress(tau_v, tau_a, tau_b, tau_j, **fractions)
    return Reference(starts=s.copy(), goals=g.copy(), progress=progress, steps=steps, dt=dt)
