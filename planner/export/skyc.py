"""Skybrush compiled show (``show.skyc``) of a timeline (docs/flight-stack.md, "Swarm-show
trajectory files").

A ``.skyc`` file is a ZIP archive whose ``show.json`` is the show specification, version 1
(skybrush-io/skybrush.js ``packages/show-format``: ``loadCompiledShow`` reads ``show.json``
from the ZIP; ``validateShowSpecification`` wants ``version`` 1, a non-empty
``swarm.drones``, each with ``settings.trajectory`` of ``version`` 1 and non-empty
``points``). Per drone (``type`` "generic") it holds ``name``, ``home`` and ``landAt``
``[x, y, z]`` [m] and the ``trajectory``: ``takeoffTime`` and ``landingTime`` [s] on the
show clock and ``points``, each ``[t, [x, y, z], [control points]]`` with ``t`` the time of
the segment's *end* point relative to ``takeoffTime``; the first point has no control
points; a segment with none is a straight line at constant speed, one with two is a cubic
Bézier curve from the previous point through the two to this one, traversed uniformly in
time (``createSegmentFunctions`` of ``trajectory.ts``; skybrush-server's
``TrajectorySpecification.iter_segments`` reads the same triples). Before ``takeoffTime``
the player holds the first point, after the last point that point.

Here the show clock is the mission clock; a drone's ``takeoffTime`` is the start of the step
in which it first leaves its home, its ``landingTime`` the end of the step after which it
stays on it, and its points are the pieces of :func:`planner.export.spline.fit_pieces` in
between (a cubic piece of duration ``T`` from ``p0`` with velocity ``v0`` to ``p1`` with
``v1`` is the Bézier curve ``p0, p0 + v0 T / 3, p1 - v1 T / 3, p1``). Coordinates are the
local frame (x east, y north, z up, m): in Skybrush's flat-Earth coordinate systems that is
type ``"nwu"`` with the X axis at orientation 90° (flockwave-gps
``FlatEarthToGPSCoordinateTransformation``), its origin the export's ``--origin``.
"""

from __future__ import annotations

import io
import json
import zipfile

import numpy as np

__all__ = ["SKYC_VERSION", "drone_document", "show_document", "skyc_bytes", "active_span",
           "COORDINATE_SYSTEM"]

SKYC_VERSION = 1
#: Skybrush's flat-Earth coordinate system in which the local frame (x east, y north, z up)
#: is expressed as is (origin: the export's --origin)
COORDINATE_SYSTEM = {"type": "nwu", "orientation": 90.0}
#: coordinates [m] are written rounded to this many decimals
_DIGITS = 6
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)


def active_span(p: np.ndarray, tol: float = 1e-9) -> tuple:
    """``(k_off, k_land)``: the UAV is on its first sample up to step ``k_off`` and on its
    last from step ``k_land`` (``k_off = k_land = 0`` for a UAV that never moves)."""
    off = np.flatnonzero(np.abs(p - p[0]).max(axis=1) > tol)
    on = np.flatnonzero(np.abs(p - p[-1]).max(axis=1) > tol)
    if len(off) == 0:
        return 0, 0
    return int(off[0]) - 1, int(on[-1]) + 1


def _r(v) -> list:
    return [round(float(x), _DIGITS) for x in v]


def _points(pieces, t_off: float, tol: float = 1e-12) -> list:
    """The ``points`` of ``pieces`` (which start at ``t_off``), times relative to it."""
    c = pieces.coef  # (P, 3, 4)
    T = pieces.duration[:, None]
    end = c[..., 0] + T * (c[..., 1] + T * (c[..., 2] + T * c[..., 3]))
    v1 = c[..., 1] + T * (2.0 * c[..., 2] + 3.0 * T * c[..., 3])
    bend = np.maximum(np.abs(c[..., 2]) * T * T, np.abs(c[..., 3]) * T ** 3)
    straight = np.all(bend <= tol * (1.0 + np.abs(end)), axis=1)
    t_end = np.round(pieces.t0 + pieces.duration - t_off, 9).tolist()
    ends = np.round(end, _DIGITS).tolist()
    via1 = np.round(c[..., 0] + c[..., 1] * T / 3.0, _DIGITS).tolist()
    via2 = np.round(end - v1 * T / 3.0, _DIGITS).tolist()
    points = [[0.0, _r(c[0][:, 0]), []]]
    for i in range(len(pieces)):  # a straight line at constant speed, or a cubic curve
        points.append([t_end[i], ends[i], [] if straight[i] else [via1[i], via2[i]]])
    return points


def drone_document(name: str, home, pieces, landing_time: float) -> dict:
    """The ``swarm.drones`` entry of one UAV: ``pieces`` its flight from its takeoff (their
    start) to ``landing_time`` (their end; :func:`active_span`)."""
    t_off = float(pieces.t0[0])
    last = pieces.coef[-1]
    T = float(pieces.duration[-1])
    land_at = last[:, 0] + T * (last[:, 1] + T * (last[:, 2] + T * last[:, 3]))
    traj = {"version": 1, "points": _points(pieces, t_off),
            "takeoffTime": round(t_off, 9), "landingTime": round(float(landing_time), 9)}
    return {"type": "generic",
            "settings": {"name": name, "home": _r(home), "landAt": _r(land_at),
                         "trajectory": traj}}


def show_document(drones: list, *, title: str, profile, d_safe: float,
                  max_altitude: float) -> dict:
    """The ``show.json`` document: the drones, the outdoor environment, the title and the
    validation limits (the vehicle profile's speeds, the certified separation)."""
    validation = {"maxAltitude": float(max_altitude), "maxVelocityXY": float(profile.v_xy),
                  "maxVelocityZ": float(profile.v_down),
                  "maxVelocityZUp": float(profile.v_up), "minDistance": float(d_safe)}
    return {"version": SKYC_VERSION, "environment": {"type": "outdoor"},
            "meta": {"title": title}, "settings": {"validation": validation},
            "swarm": {"drones": drones}}


def skyc_bytes(doc: dict) -> bytes:
    """The ``.skyc`` ZIP holding ``doc`` as ``show.json``."""
    buf = io.BytesIO()
    info = zipfile.ZipInfo("show.json", date_time=_ZIP_TIME)  # no wall clock in the file
    info.compress_type = zipfile.ZIP_DEFLATED
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr(info, json.dumps(doc, separators=(",", ":")))
    return buf.getvalue()
