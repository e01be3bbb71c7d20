"""Vehicle profiles: the limits a UAV flies under (docs/model.md §3).

A :class:`VehicleProfile` is either *isotropic* (the paper's point mass: one bound on the
norm of the velocity and one on the norm of its change) or *per-axis* (a multicopter's
autopilot: a horizontal speed and acceleration bound on the norm of the ``x, y`` part, and
separate climb / descent speed and upward / downward acceleration bounds on ``z``).

Contract used by the limiter, the safety filter, the references and the bounds:

- ``v_xy, v_up, v_down`` [m/s]: ``|v_xy| <= v_xy``, ``-v_down <= v_z <= v_up``;
- ``a_xy, a_up, a_down`` [m/s^2]: ``|dv_xy| <= a_xy dt``, ``-a_down dt <= dv_z <= a_up dt``;
- ``isotropic``: the limits are ``|v| <= v_xy`` and ``|dv| <= a_xy dt`` on the 3-D norm
  (then ``v_up == v_down == v_xy`` and ``a_up == a_down == a_xy``);
- ``jerk`` [m/s^3] or ``None``: the autopilot's jerk limit for references, where it has one;
- ``min_takeoff_altitude`` [m]: the lowest takeoff altitude above home the autopilot accepts;
- ``acceptance_radius`` [m]: the autopilot's waypoint acceptance radius.

This module is the interface; the built-in profiles and their citations are in
:data:`BUILTIN` (see docs/model.md for the parameter names and firmware versions).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from planner.model import checks

__all__ = ["VehicleProfile", "point_mass"]


@dataclass(frozen=True)
class VehicleProfile:
    """The kinematic limits of one kind of vehicle (see the module docstring)."""

    name: str
    v_xy: float  # [m/s] horizontal speed bound (3-D speed bound when isotropic)
    v_up: float  # [m/s] climb speed bound
    v_down: float  # [m/s] descent speed bound (a positive number)
    a_xy: float  # [m/s^2] horizontal acceleration bound (3-D when isotropic)
    a_up: float  # [m/s^2] upward acceleration bound
    a_down: float  # [m/s^2] downward acceleration bound (a positive number)
    jerk: float | None = None  # [m/s^3] jerk bound of references, None: none
    min_takeoff_altitude: float = 0.0  # [m] above home
    acceptance_radius: float = 0.1  # [m]
    isotropic: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"vehicle name must be a non-empty string, got {self.name!r}")
        for field in ("v_xy", "v_up", "v_down", "a_xy", "a_up", "a_down", "acceptance_radius"):
            object.__setattr__(self, field, checks.positive(f"vehicle.{field}",
                                                            getattr(self, field)))
        object.__setattr__(self, "min_takeoff_altitude",
                           checks.positive("vehicle.min_takeoff_altitude",
                                           self.min_takeoff_altitude, allow_zero=True))
        if self.jerk is not None:
            object.__setattr__(self, "jerk", checks.positive("vehicle.jerk", self.jerk))
        object.__setattr__(self, "isotropic", checks.flag("vehicle.isotropic", self.isotropic))
        if self.isotropic and not (self.v_up == self.v_down == self.v_xy
                                   and self.a_up == self.a_down == self.a_xy):
            raise ValueError("an isotropic vehicle has one speed and one acceleration bound: "
                             "v_up = v_down = v_xy and a_up = a_down = a_xy")

    @property
    def speed_bound(self) -> float:
        """An upper bound of ``|v|`` [m/s] under the profile (the 3-D norm)."""
        if self.isotropic:
            return self.v_xy
        return math.hypot(self.v_xy, max(self.v_up, self.v_down))

    @property
    def accel_bound(self) -> float:
        """An upper bound of ``|dv| / dt`` [m/s^2] under the profile (the 3-D norm)."""
        if self.isotropic:
            return self.a_xy
        return math.hypot(self.a_xy, max(self.a_up, self.a_down))


def point_mass(v_max: float = 15.0, a_max: float = 10.0) -> VehicleProfile:
    """The paper's isotropic point mass (docs/model.md §3): ``|v| <= v_max``,
    ``|dv| <= a_max dt``."""
    return VehicleProfile("point-mass", v_max, v_max, v_max, a_max, a_max, a_max,
                          isotropic=True)
