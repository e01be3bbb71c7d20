"""Georeferencing: the scenario's local frame placed on WGS-84 (docs/model.md §11).

The local frame is **x east, y north, z up** (an East-North-Up tangent frame) with its origin
on the ground at ``--origin LAT,LON,ALT``: the scenario's ground ``z = 0`` is the tangent plane
through the origin, at the origin's altitude. The conversion is pymap3d's exact ENU <->
geodetic transformation on the WGS-84 ellipsoid (:func:`pymap3d.enu2geodetic`,
:func:`pymap3d.geodetic2enu`), not a flat-earth approximation: 1.7 km from the origin the
tangent plane is 0.23 m above the ellipsoid, and the exported altitudes include that.

Altitudes are in the datum of ``ALT`` (give AMSL, as MAVLink's ``MAV_FRAME_GLOBAL`` and
QGroundControl's absolute altitude mode expect): pymap3d treats the origin's height as
ellipsoidal, so the geoid undulation (about 48 m at Zurich) is taken as constant over the
scenario. Over a few kilometres it varies by centimetres, and the horizontal effect of the
offset is ``undulation / R_earth`` of the distance (7 mm at 1 km for 48 m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Origin", "parse_origin", "enu_to_geodetic", "geodetic_to_enu", "ALT_MIN_M",
           "ALT_MAX_M"]

#: [m] the range of an origin's altitude: the deepest ocean trench to the Karman line
ALT_MIN_M, ALT_MAX_M = -11000.0, 100000.0


@dataclass(frozen=True)
class Origin:
    """Where the local frame's origin ``(0, 0, 0)`` lies: ``lat`` and ``lon`` in degrees
    (WGS-84), ``alt`` in metres (the datum of every exported altitude)."""

    lat: float
    lon: float
    alt: float

    def __post_init__(self) -> None:
        for name in ("lat", "lon", "alt"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating,
                                                                   np.integer)):
                raise ValueError(f"origin {name} must be a number, got {value!r}")
            if not math.isfinite(float(value)):
                raise ValueError(f"origin {name} must be finite, got {value!r}")
            object.__setattr__(self, name, float(value))
        if not -90.0 <= self.lat <= 90.0:
            raise ValueError(f"origin latitude must be in [-90, 90] deg, got {self.lat:g}")
        if not -180.0 <= self.lon <= 180.0:
            raise ValueError(f"origin longitude must be in [-180, 180] deg, got {self.lon:g}")
        if not ALT_MIN_M <= self.alt <= ALT_MAX_M:  # the deepest trench to the Karman line
            raise ValueError(f"origin altitude must be in [{ALT_MIN_M:g}, {ALT_MAX_M:g}] m, "
                             f"got {self.alt:g}")

    def to_dict(self) -> dict:
        return {"lat_deg": self.lat, "lon_deg": self.lon, "alt_m": self.alt,
                "frame": "local x east, y north, z up (ENU) from this point, WGS-84"}


def parse_origin(text: str) -> Origin:
    """``"LAT,LON,ALT"`` (degrees, degrees, metres) -> :class:`Origin`; a ``ValueError``
    saying what is wrong otherwise."""
    if not isinstance(text, str):
        raise ValueError(f"origin must be 'LAT,LON,ALT', got {text!r}")
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 3 or not all(parts):
        raise ValueError(f"origin must be three comma-separated numbers LAT,LON,ALT "
                         f"(degrees, degrees, metres), got {text!r}")
    values = []
    for name, part in zip(("latitude", "longitude", "altitude"), parts):
        try:
            v = float(part)
        except ValueError:
            raise ValueError(f"origin {name} must be a number, got {part!r}") from None
        if not math.isfinite(v):
            raise ValueError(f"origin {name} must be finite, got {part!r}")
        values.append(v)
    lat, lon, alt = values
    if not -90.0 <= lat <= 90.0:
        raise ValueError(f"origin latitude must be in [-90, 90] deg, got {parts[0]}")
    if not -180.0 <= lon <= 180.0:
        raise ValueError(f"origin longitude must be in [-180, 180] deg, got {parts[1]}")
    return Origin(lat, lon, alt)


def _wgs84():
    import pymap3d

    return pymap3d.Ellipsoid.from_name("wgs84")


def _checked_origin(origin) -> Origin:
    if not isinstance(origin, Origin):
        raise ValueError(f"origin must be an Origin (parse_origin), got "
                         f"{type(origin).__name__}")
    return origin


def enu_to_geodetic(origin: Origin, xyz) -> np.ndarray:
    """Local points ``(..., 3)`` [m] (x east, y north, z up) -> ``(..., 3)`` of latitude
    [deg], longitude [deg], altitude [m] (WGS-84, exact: :func:`pymap3d.enu2geodetic`)."""
    import pymap3d

    origin = _checked_origin(origin)
    p = np.asarray(xyz, dtype=float)
    if p.shape[-1:] != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"xyz must be finite (..., 3) local points, got shape {p.shape}")
    lat, lon, alt = pymap3d.enu2geodetic(p[..., 0], p[..., 1], p[..., 2], origin.lat,
                                         origin.lon, origin.alt, ell=_wgs84(), deg=True)
    return np.stack(np.broadcast_arrays(lat, lon, alt), axis=-1)


def geodetic_to_enu(origin: Origin, lla) -> np.ndarray:
    """Inverse of :func:`enu_to_geodetic`: ``(..., 3)`` of latitude [deg], longitude [deg],
    altitude [m] -> local ``(..., 3)`` [m] (:func:`pymap3d.geodetic2enu`)."""
    import pymap3d

    origin = _checked_origin(origin)
    g = np.asarray(lla, dtype=float)
    if g.shape[-1:] != (3,) or not np.all(np.isfinite(g)):
        raise ValueError(f"lla must be finite (..., 3) geodetic points, got shape {g.shape}")
    e, n, u = pymap3d.geodetic2enu(g[..., 0], g[..., 1], g[..., 2], origin.lat, origin.lon,
                                   origin.alt, ell=_wgs84(), deg=True)
    return np.stack(np.broadcast_arrays(e, n, u), axis=-1)
