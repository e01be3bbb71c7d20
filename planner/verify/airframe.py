"""Which RotorPy airframe flies a plan, and whether it can (docs/verification.md).

An airframe covers a vehicle profile when, with ``HEADROOM`` of its full thrust kept for
attitude control and gusts, it can climb at ``a_up``, sink at ``a_down`` (thrust above
``THRUST_FLOOR`` of hover, so the controller keeps authority) and accelerate horizontally at
``a_xy`` against its own parasitic drag at ``v_xy`` plus the wind's speed, at constant
altitude. The first of :data:`AIRFRAMES` that covers the profile is chosen.
"""

from __future__ import annotations

import math

__all__ = ["AIRFRAMES", "Airframe", "choose_airframe", "airframe_limits"]

G = 9.81  # RotorPy's gravity [m/s^2]
#: fraction of the full thrust the reference may use (the rest: attitude control, gusts)
HEADROOM = 0.8
#: least thrust the reference may ask while sinking, as a fraction of the hover thrust
THRUST_FLOOR = 0.2
#: RotorPy parameter modules tried in order (rotorpy.vehicles.<module>.quad_params)
AIRFRAMES = {"px4-sih-quadx": "px4_sihsim_quadx_params", "hummingbird": "hummingbird_params"}


class Airframe:
    """A RotorPy parameter set by name: ``name``, ``params`` (its ``quad_params`` dict)."""

    def __init__(self, name: str, params: dict):
        self.name = name
        self.params = params

    @property
    def max_thrust_n(self) -> float:
        p = self.params
        return p["num_rotors"] * p["k_eta"] * p["rotor_speed_max"] ** 2

    @property
    def hover_rotor_speed(self) -> float:
        p = self.params
        return math.sqrt(p["mass"] * G / (p["num_rotors"] * p["k_eta"]))


def airframe_limits(frame: Airframe, wind_mps: float, v_xy: float) -> dict:
    """The accelerations [m/s^2] ``frame`` can give within its headroom: ``a_up``,
    ``a_down``, ``a_xy`` (at ``v_xy`` + ``wind_mps`` of airspeed)."""
    p = frame.params
    m = p["mass"]
    usable = HEADROOM * frame.max_thrust_n / m
    drag = max(p.get("c_Dx", 0.0), p.get("c_Dy", 0.0)) * (v_xy + wind_mps) ** 2 / m
    a_xy = math.sqrt(max(usable ** 2 - G ** 2, 0.0)) - drag
    return {"a_up": usable - G, "a_down": (1 - THRUST_FLOOR) * G, "a_xy": a_xy,
            "max_thrust_n": frame.max_thrust_n, "mass_kg": m,
            "thrust_to_weight": frame.max_thrust_n / (m * G)}


def _shortfall(profile, limits: dict) -> list[str]:
    need = {"a_up": profile.a_up, "a_down": profile.a_down, "a_xy": profile.a_xy}
    return [f"{k} {need[k]:g} > {limits[k]:.3g}" for k in need if need[k] > limits[k]]


def choose_airframe(profile, wind_mps: float, name: str | None = None) -> tuple:
    """``(Airframe, limits)``: ``name`` (one of :data:`AIRFRAMES`) or the first that covers
    ``profile`` in a wind of ``wind_mps``; ValueError (one line) when none does."""
    import importlib

    names = [name] if name else list(AIRFRAMES)
    if name is not None and name not in AIRFRAMES:
        raise ValueError(f"--airframe {name}: not one of {', '.join(AIRFRAMES)}")
    why = []
    for key in names:
        mod = importlib.import_module(f"rotorpy.vehicles.{AIRFRAMES[key]}")
        frame = Airframe(key, dict(mod.quad_params))
        limits = airframe_limits(frame, wind_mps, profile.v_xy)
        short = _shortfall(profile, limits)
        if not short:
            return frame, limits
        why.append(f"{key}: {', '.join(short)} m/s^2")
    raise ValueError(f"vehicle {profile.name!r}: no RotorPy airframe covers its limits with "
                     f"{int(HEADROOM * 100)}% thrust headroom ({'; '.join(why)})")
