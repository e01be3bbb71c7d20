"""The timed reference of one UAV as a C1 piecewise cubic that passes through every sample
(docs/flight-stack.md, "Swarm-show trajectory files").

A reference sampled every ``dt`` (positions ``p_k`` at ``t_k = k dt``) is given velocities at
the samples and each step is the cubic Hermite polynomial through its two end samples and
their velocities, so the curve passes through every sample exactly and its position and
velocity are continuous at every piece boundary. The velocities (:func:`sample_velocities`)
are zero at the first and the last sample (the UAV is at rest on its home at both ends) and
inside, per axis, the central difference ``(p_{k+1} - p_{k-1}) / (2 dt)`` limited as in
Fritsch and Carlson's monotone interpolation (SIAM J. Numer. Anal. 17(2), 1980): zero where
the two neighbouring steps move in opposite directions or one of them not at all, and at most
three times the slower neighbouring step's speed. Each step's cubic is then monotone in every
axis: it stays inside the axis-aligned box of its two samples (never below the ground, never
above the higher sample, no overshoot where a UAV starts or stops). Where the samples are a
polynomial of degree <= 2 in time (a hold, a cruise at constant velocity, an acceleration at
a constant rate), the central differences are that polynomial's velocities, the consecutive
cubics are one polynomial, and they are merged into one piece (:func:`fit_pieces`).

Between two samples the curve differs from the straight segment the executor integrates
(``x += v dt``) by at most ``4/27 dt |Δv|`` per axis, ``Δv`` the change of the step velocity
there (:func:`max_deviation_from_steps` measures it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Pieces", "sample_velocities", "fit_pieces", "evaluate", "max_deviation_from_steps",
           "POSITION_TOL_M"]

#: [m] a merged piece reproduces every sample it covers to this (and the velocities to this
#: per second)
POSITION_TOL_M = 1e-6


@dataclass(frozen=True)
class Pieces:
    """A piecewise cubic in time.

    Attributes
    ----------
    t0 : (P,) float, s — start time of each piece; ``t0[0]`` the start of the reference
    duration : (P,) float, s
    coef : (P, 3, 4) float — per piece and axis the coefficients of ``1, s, s^2, s^3`` with
        ``s`` the time since the piece's start
    """

    t0: np.ndarray
    duration: np.ndarray
    coef: np.ndarray

    @property
    def end(self) -> float:
        return float(self.t0[-1] + self.duration[-1])

    def __len__(self) -> int:
        return len(self.t0)


def sample_velocities(p: np.ndarray, dt: float) -> np.ndarray:
    """``(K + 1, 3)`` velocities at the samples ``p`` (module docstring)."""
    v = np.zeros_like(p)
    if len(p) > 2:
        d = np.diff(p, axis=0) / dt  # step velocities
        before, after = d[:-1], d[1:]
        mean = 0.5 * (before + after)
        cap = 3.0 * np.minimum(np.abs(before), np.abs(after))
        v[1:-1] = np.where(before * after > 0.0, np.sign(mean) * np.minimum(np.abs(mean), cap),
                           0.0)
    return v


def _hermite(p0, v0, p1, v1, h) -> np.ndarray:
    """``(..., 3, 4)`` coefficients of the cubic from ``(p0, v0)`` to ``(p1, v1)`` in ``h``."""
    h = np.asarray(h, dtype=float)[..., None]
    c2 = (3.0 * (p1 - p0) / h - 2.0 * v0 - v1) / h
    c3 = (2.0 * (p0 - p1) / h + v0 + v1) / (h * h)
    return np.stack([p0, v0, c2, c3], axis=-1)


def _polyval(coef: np.ndarray, s: np.ndarray) -> tuple:
    """Position and velocity of ``coef`` (3, 4) at local times ``s`` (m,): two (m, 3)."""
    c = coef
    pos = c[:, 0] + s[:, None] * (c[:, 1] + s[:, None] * (c[:, 2] + s[:, None] * c[:, 3]))
    vel = c[:, 1] + s[:, None] * (2.0 * c[:, 2] + 3.0 * s[:, None] * c[:, 3])
    return pos, vel


def _runs(coef: np.ndarray, h: float) -> list:
    """Maximal runs ``[s, e)`` of steps whose cubics continue each other: the same second
    and third derivative across the boundary (positions and velocities agree by
    construction)."""
    acc_end = 2.0 * coef[:-1, :, 2] + 6.0 * coef[:-1, :, 3] * h
    acc_start = 2.0 * coef[1:, :, 2]
    jerk_a, jerk_b = 6.0 * coef[:-1, :, 3], 6.0 * coef[1:, :, 3]
    scale = 1e-9 * (1.0 + np.abs(acc_start))
    same = np.all((np.abs(acc_end - acc_start) <= scale)
                  & (np.abs(jerk_a - jerk_b) <= 1e-9 * (1.0 + np.abs(jerk_b)) / h), axis=1)
    cuts = np.flatnonzero(~same) + 1
    edges = np.concatenate([[0], cuts, [len(coef)]])
    return list(zip(edges[:-1].tolist(), edges[1:].tolist()))


def _checked(p, v, h, s: int, e: int, out: list) -> None:
    """Append the Hermite cubic over samples ``s..e`` if it reproduces every sample inside
    (positions to :data:`POSITION_TOL_M`, velocities to that per second); else split."""
    c = _hermite(p[s], v[s], p[e], v[e], (e - s) * h)
    if e - s > 1:
        local = (np.arange(s + 1, e) - s) * h
        pos, vel = _polyval(c, local)
        if (np.abs(pos - p[s + 1:e]).max() > POSITION_TOL_M
                or np.abs(vel - v[s + 1:e]).max() > POSITION_TOL_M):
            mid = (s + e) // 2
            _checked(p, v, h, s, mid, out)
            _checked(p, v, h, mid, e, out)
            return
    out.append((s, e, c))


def fit_pieces(p, dt: float) -> Pieces:
    """The C1 piecewise cubic through the samples ``p`` ((K + 1, 3), every ``dt`` from
    ``t = 0``), consecutive steps that are one polynomial merged (module docstring)."""
    p = np.asarray(p, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) < 2 or not np.all(np.isfinite(p)):
        raise ValueError(f"reference positions must be finite (K + 1 >= 2, 3), got {p.shape}")
    h = float(dt)
    v = sample_velocities(p, h)
    steps = _hermite(p[:-1], v[:-1], p[1:], v[1:], np.full(len(p) - 1, h))
    out: list = []
    for s, e in _runs(steps, h):
        if e - s == 1:
            out.append((s, e, steps[s]))
        else:
            _checked(p, v, h, s, e, out)
    s_idx = np.array([o[0] for o in out])
    e_idx = np.array([o[1] for o in out])
    return Pieces(s_idx * h, (e_idx - s_idx) * h, np.stack([o[2] for o in out]))


def evaluate(pieces: Pieces, t) -> tuple:
    """Position and velocity ``(m, 3)`` of ``pieces`` at times ``t`` (m,) (clamped to the
    pieces' span)."""
    t = np.asarray(t, dtype=float)
    idx = np.clip(np.searchsorted(pieces.t0, t, side="right") - 1, 0, len(pieces) - 1)
    s = np.clip(t - pieces.t0[idx], 0.0, pieces.duration[idx])
    c = pieces.coef[idx]  # (m, 3, 4)
    pos = c[..., 0] + s[:, None] * (c[..., 1] + s[:, None] * (c[..., 2] + s[:, None]
                                                               * c[..., 3]))
    vel = c[..., 1] + s[:, None] * (2.0 * c[..., 2] + 3.0 * s[:, None] * c[..., 3])
    return pos, vel


def max_deviation_from_steps(pieces: Pieces, p, dt: float, per_step: int = 8) -> float:
    """[m] Largest distance between ``pieces`` and the straight segments between the samples
    ``p`` (the executor's motion), at ``per_step`` points inside every step."""
    p = np.asarray(p, dtype=float)
    frac = (np.arange(1, per_step) / per_step)
    k = np.repeat(np.arange(len(p) - 1), len(frac))
    f = np.tile(frac, len(p) - 1)
    lin = p[k] + f[:, None] * (p[k + 1] - p[k])
    pos, _ = evaluate(pieces, (k + f) * dt)
    return float(np.linalg.norm(pos - lin, axis=1).max()) if len(k) else 0.0
