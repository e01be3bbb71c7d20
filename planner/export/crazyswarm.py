"""Crazyswarm2 piecewise-polynomial trajectories of a timeline (docs/flight-stack.md,
"Swarm-show trajectory files").

One CSV per UAV in the format ``crazyflie_py.uav_trajectory.Trajectory.loadcsv`` reads
(IMRCLab/crazyswarm2): a header row, then one row per piece: ``Duration`` [s] and, for x,
y, z [m] and yaw [rad], the 8 coefficients of ``1, s, ..., s^7`` with ``s`` the time since
the piece's start (:data:`HEADER`; its ``Polynomial.eval`` is Horner's rule on them). The
pieces are :func:`planner.export.spline.fit_pieces`' cubics (the coefficients of ``s^4`` to
``s^7`` are 0) over the whole mission clock from ``t = 0`` (a UAV that waits on its pad
before its takeoff, or after its landing, has a constant piece there); yaw is 0.

``scale`` (``--show-scale S``, for an indoor volume) maps a position ``p`` to
``S (p - c)``, ``c`` the horizontal centre of the whole mission's bounding box on the
ground (``z`` stays the height above the floor), and a time ``t`` to ``sqrt(S) t``: the
accelerations are the plan's (within the profile it was planned for), speeds scale by
``sqrt(S)``, distances — the separation ``d_safe`` among them — by ``S``. (Crazyswarm2's
``startTrajectory(timescale=...)`` stretches the time further at run time.)
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["HEADER", "Scaling", "scaling", "scaled", "trajectory_csv"]

HEADER = ("Duration", *(f"{a}^{k}" for a in ("x", "y", "z", "yaw") for k in range(8)))


class Scaling:
    """Positions ``S (p - centre)``, times ``sqrt(S) t`` (module docstring)."""

    def __init__(self, scale: float, centre):
        self.scale = float(scale)
        self.time = math.sqrt(self.scale)
        self.centre = np.asarray(centre, dtype=float)

    def position(self, p) -> np.ndarray:
        return self.scale * (np.asarray(p, dtype=float) - self.centre)

    def to_dict(self) -> dict:
        return {"position_scale": self.scale, "time_scale": self.time,
                "centre_m": [float(v) for v in self.centre]}


def scaling(xyz: np.ndarray, scale: float = 1.0) -> Scaling:
    """The :class:`Scaling` of ``scale`` for the positions ``xyz`` (..., 3): about the
    horizontal centre of their bounding box (no shift at ``scale`` 1)."""
    from planner.model import checks

    checks.positive("show_scale", scale)
    if scale == 1.0:
        return Scaling(1.0, np.zeros(3))
    flat = np.asarray(xyz, dtype=float).reshape(-1, 3)
    centre = 0.5 * (flat.min(axis=0) + flat.max(axis=0))
    centre[2] = 0.0
    return Scaling(scale, centre)


def scaled(pieces, sc: Scaling):
    """``pieces`` with positions and times scaled by ``sc``: ``q(τ) = S (p(τ / τs) - c)``."""
    from planner.export.spline import Pieces

    k = np.arange(4)
    coef = pieces.coef * (sc.scale / sc.time ** k)
    coef[..., 0] -= sc.scale * sc.centre
    return Pieces(pieces.t0 * sc.time, pieces.duration * sc.time, coef)


def trajectory_csv(pieces) -> str:
    """The Crazyswarm2 CSV text of ``pieces`` (module docstring): numbers to 10 significant
    digits, zeros as ``0``."""
    rows = np.zeros((len(pieces), 33))
    rows[:, 0] = pieces.duration
    for a in range(3):
        rows[:, 1 + 8 * a: 5 + 8 * a] = pieces.coef[:, a, :]
    text = np.char.mod("%.10g", rows)
    text[rows == 0.0] = "0"
    return "\n".join([",".join(HEADER), *(",".join(r) for r in text.tolist())]) + "\n"
