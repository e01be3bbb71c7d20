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
- ``acceptance_radius`` [m]: the autopilot's waypoint acceptance radius;
- ``tracking_margin`` [m]: ``E``, the default bound on how far the real vehicle strays from
  its reference; the certificate then keeps ``d_safe + 2E`` between references
  (:mod:`planner.model.margin`, docs/model.md §3.7). 0 for every built-in: no margin is yet
  one that the vehicle, flying the plan made with it, keeps (docs/verification.md); give one
  with ``--tracking-margin``.

The built-in profiles are :data:`BUILTIN` (the autopilots' documented defaults; docs/model.md
§3.6 cites every parameter, its value, unit conversion, source file and commit).
:func:`vehicle_profile` resolves a built-in name or a ``FILE.toml``; :func:`profile_from_dict`
reads a ``[vehicle]`` table or a saved profile (:meth:`VehicleProfile.to_dict`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from planner.model import checks

__all__ = ["VehicleProfile", "point_mass", "BUILTIN", "LIMITS", "vehicle_profile",
           "profile_from_dict", "load_vehicle", "scalar_bounds"]

#: The six kinematic limits a custom profile must give (the other fields have defaults).
LIMITS = ("v_xy", "v_up", "v_down", "a_xy", "a_up", "a_down")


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
    tracking_margin: float = 0.0  # [m] E, default tracking margin (planner.model.margin)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"vehicle name must be a non-empty string, got {self.name!r}")
        for field in ("v_xy", "v_up", "v_down", "a_xy", "a_up", "a_down", "acceptance_radius"):
            object.__setattr__(self, field, checks.positive(f"vehicle.{field}",
                                                            getattr(self, field)))
        object.__setattr__(self, "tracking_margin",
                           checks.positive("vehicle.tracking_margin", self.tracking_margin,
                                           allow_zero=True))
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

    def to_dict(self) -> dict:
        """The fields, JSON-ready (``jerk`` ``None`` when the profile has none); read back by
        :func:`profile_from_dict`."""
        return dataclasses.asdict(self)


def point_mass(v_max: float = 15.0, a_max: float = 10.0) -> VehicleProfile:
    """The paper's isotropic point mass (docs/model.md §3): ``|v| <= v_max``,
    ``|dv| <= a_max dt``."""
    return VehicleProfile("point-mass", v_max, v_max, v_max, a_max, a_max, a_max,
                          isotropic=True)


#: The built-in profiles by name. ``px4-multicopter`` and ``ardupilot-copter`` hold the
#: autopilots' defaults, converted to SI (ArduPilot's cm/s, cm/s^2 and cm divided by 100);
#: docs/model.md §3.6 cites each parameter's source file and commit.
BUILTIN: dict[str, VehicleProfile] = {
    "point-mass": point_mass(),
    "px4-multicopter": VehicleProfile(
        "px4-multicopter",
        v_xy=12.0,  # MPC_XY_VEL_MAX [m/s]
        v_up=3.0,  # MPC_Z_VEL_MAX_UP [m/s]
        v_down=1.5,  # MPC_Z_VEL_MAX_DN [m/s]
        a_xy=3.0,  # MPC_ACC_HOR [m/s^2]
        a_up=4.0,  # MPC_ACC_UP_MAX [m/s^2]
        a_down=3.0,  # MPC_ACC_DOWN_MAX [m/s^2]
        jerk=4.0,  # MPC_JERK_AUTO [m/s^3]
        # MIS_TAKEOFF_ALT 2.5 m; earlier mission checks refuse a takeoff below NAV_ACC_RAD + 1 m
        min_takeoff_altitude=max(2.5, 2.0 + 1.0),
        acceptance_radius=2.0),  # NAV_ACC_RAD, a multicopter's (rc.mc_defaults) [m]
    "ardupilot-copter": VehicleProfile(
        "ardupilot-copter",
        v_xy=1000 / 100,  # WPNAV_SPEED 1000 cm/s
        v_up=250 / 100,  # WPNAV_SPEED_UP 250 cm/s
        v_down=150 / 100,  # WPNAV_SPEED_DN 150 cm/s
        a_xy=250 / 100,  # WPNAV_ACCEL 250 cm/s^2
        a_up=100 / 100,  # WPNAV_ACCEL_Z 100 cm/s^2 (one bound, up and down)
        a_down=100 / 100,  # WPNAV_ACCEL_Z
        jerk=1.0,  # WPNAV_JERK 1 m/s^3
        min_takeoff_altitude=100 / 100,  # NAV_TAKEOFF from the ground: >= 100 cm up
        acceptance_radius=200 / 100),  # WPNAV_RADIUS 200 cm
}

_FIELDS = tuple(f.name for f in dataclasses.fields(VehicleProfile))


def _choices() -> str:
    return ", ".join(BUILTIN)


def profile_from_dict(d, *, source: str = "vehicle") -> VehicleProfile:
    """A profile from a ``[vehicle]`` table or :meth:`VehicleProfile.to_dict`.

    - ``name`` of a built-in, optionally with fields to override: that built-in with them
      (named ``"<name> (modified)"`` when a value changes, so a saved copy reads back as the
      custom profile it is);
    - any other ``name``: a custom profile, which must give every one of :data:`LIMITS`;
    - a string: the built-in of that name.

    Raises ``ValueError`` naming ``source`` and the key: an unknown key, a missing limit, a bad
    value.
    """
    if isinstance(d, str):
        if d not in BUILTIN:
            raise ValueError(f"{source}: unknown vehicle {d!r} (built-ins: {_choices()})")
        return BUILTIN[d]
    if not isinstance(d, dict):
        raise ValueError(f"{source}: a vehicle is a table of VehicleProfile fields or a "
                         f"built-in name ({_choices()}), got {type(d).__name__}")
    unknown = sorted(set(d) - set(_FIELDS))
    if unknown:
        raise ValueError(f"{source}: unknown vehicle key {unknown[0]!r} (keys: "
                         f"{', '.join(_FIELDS)})")
    if "name" not in d:
        raise ValueError(f"{source}: a vehicle needs a name (a built-in: {_choices()}, or "
                         f"your own with every limit: {', '.join(LIMITS)})")
    name = d["name"]
    try:
        if isinstance(name, str) and name in BUILTIN:
            base = BUILTIN[name]
            out = dataclasses.replace(base, **{k: v for k, v in d.items() if k != "name"})
            return out if out == base else dataclasses.replace(out, name=f"{name} (modified)")
        missing = [k for k in LIMITS if k not in d]
        if missing:
            raise ValueError(f"vehicle {name!r} is not a built-in ({_choices()}): a custom "
                             f"profile gives every limit; missing {missing[0]!r}")
        return VehicleProfile(**d)
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None


def load_vehicle(path) -> VehicleProfile:
    """The profile of a TOML file: its ``[vehicle]`` table (other keys of the file, e.g. a
    scenario's, are not read), or the file's top-level keys when it has no such table."""
    from planner.model.files import read_document

    path, doc = read_document(path, "vehicle file")
    if not isinstance(doc, dict):
        raise ValueError(f"{path}: a vehicle file holds key = value pairs")
    if "vehicle" in doc:
        return profile_from_dict(doc["vehicle"], source=f"{path} [vehicle]")
    return profile_from_dict(doc, source=str(path))


def vehicle_profile(spec) -> VehicleProfile:
    """``spec`` as a profile: a :class:`VehicleProfile` as it is, a built-in name
    (:data:`BUILTIN`), or the path of a ``.toml`` file (:func:`load_vehicle`)."""
    if isinstance(spec, VehicleProfile):
        return spec
    if not isinstance(spec, str) or not spec:
        raise ValueError(f"vehicle must be a built-in name ({_choices()}) or a .toml file, "
                         f"got {spec!r}")
    if spec in BUILTIN:
        return BUILTIN[spec]
    if spec.lower().endswith(".toml"):
        return load_vehicle(spec)
    raise ValueError(f"unknown vehicle {spec!r}: give a built-in ({_choices()}) or a "
                     "FILE.toml with a [vehicle] table")


def scalar_bounds(vehicle, v_max: float, a_max: float, *,
                  defaults: tuple[float, float]) -> tuple[float, float]:
    """The scenario's ``(v_max, a_max)`` under ``vehicle``: its ``speed_bound`` and
    ``accel_bound``. A value at its default (``defaults``) is replaced by the bound, a value
    equal to the bound kept; any other is refused (the profile is the one source of the
    limits). ``vehicle`` must be a :class:`VehicleProfile`."""
    if not isinstance(vehicle, VehicleProfile):
        raise ValueError(f"vehicle must be a VehicleProfile or None, got "
                         f"{type(vehicle).__name__} (a built-in or a file: "
                         "planner.model.vehicle.vehicle_profile)")
    out = []
    for name, value, bound, default in (("v_max", v_max, vehicle.speed_bound, defaults[0]),
                                        ("a_max", a_max, vehicle.accel_bound, defaults[1])):
        if value != default and not math.isclose(value, bound, rel_tol=1e-12):
            raise ValueError(
                f"{name} = {value:g} conflicts with vehicle {vehicle.name!r}, whose limits "
                f"give {name} = {bound:.6g}: with a vehicle the profile is the one source of "
                f"the limits (leave {name} at its default {default:g} or change the vehicle)")
        out.append(bound)
    return out[0], out[1]
