"""The swarm-show trajectory files of an export (docs/flight-stack.md, "Swarm-show trajectory
files"): ``show.skyc`` (Skybrush, :mod:`planner.export.skyc`) and ``crazyswarm2/uav_ii.csv``
(Crazyswarm2, :mod:`planner.export.crazyswarm`) with ``crazyswarm2/initial_positions.csv``
(each UAV's home in the same, possibly scaled, frame: its ``initial_position`` in
Crazyswarm2's ``crazyflies.yaml``).

Both hold, per UAV, the same C1 piecewise cubic (:func:`planner.export.spline.fit_pieces`)
through every sample of its timed reference (the timeline the reference CSVs hold), from its
takeoff from its home to its landing on it.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

__all__ = ["SKYC_FILE", "CRAZYSWARM_DIR", "CRAZYFLIE_POLY4D_PIECES", "uav_pieces",
           "write_show_files"]

SKYC_FILE = "show.skyc"
CRAZYSWARM_DIR = "crazyswarm2"
#: pieces of the uncompressed poly4d format the Crazyflie's 4 KiB trajectory memory holds
#: (bitcraze/crazyflie-firmware, src/modules/src/crazyflie_high_level_commander.c)
CRAZYFLIE_POLY4D_PIECES = 31
_OWN = re.compile(rf"{CRAZYSWARM_DIR}/(uav_\d+|initial_positions)\.csv")


def uav_pieces(p: np.ndarray, dt: float) -> tuple:
    """``(pieces, k_off, k_land)``: the fitted flight of one UAV (samples ``p``) from the
    start of the step in which it leaves its first sample (``k_off``) to the end of the step
    after which it stays on its last (``k_land``; :func:`planner.export.skyc.active_span`)."""
    from planner.export.skyc import active_span
    from planner.export.spline import Pieces, fit_pieces

    k_off, k_land = active_span(p)
    k_land = max(k_land, k_off + 1)
    pc = fit_pieces(p[k_off:k_land + 1], dt)
    return Pieces(pc.t0 + k_off * dt, pc.duration, pc.coef), k_off, k_land


def _whole_clock(pieces, p: np.ndarray, k_off: int, k_land: int, dt: float):
    """``pieces`` with constant pieces on the first sample before ``k_off`` and on the last
    after ``k_land``: the whole mission clock from 0."""
    from planner.export.spline import Pieces

    t0, dur, coef = [pieces.t0], [pieces.duration], [pieces.coef]
    for k0, k1, at, where in ((0, k_off, p[0], 0), (k_land, len(p) - 1, p[-1], None)):
        if k1 > k0:
            c = np.zeros((1, 3, 4))
            c[0, :, 0] = at
            pos = 0 if where == 0 else len(t0)
            t0.insert(pos, np.array([k0 * dt]))
            dur.insert(pos, np.array([(k1 - k0) * dt]))
            coef.insert(pos, c)
    return Pieces(np.concatenate(t0), np.concatenate(dur), np.concatenate(coef))


def _remove_stale(folder: Path, manifest: Path | None, written: set) -> None:
    """Delete the Crazyswarm2 files the earlier export's ``manifest`` in ``folder`` listed
    and this export does not write again."""
    from planner.io import read_json

    if manifest is None or not Path(manifest).is_file():
        return
    try:
        doc = read_json(manifest, what="export manifest")
    except ValueError:
        return
    files = doc.get("files") if isinstance(doc, dict) else None
    for f in files if isinstance(files, list) else ():
        if isinstance(f, str) and _OWN.fullmatch(f) and f not in written:
            (folder / f).unlink(missing_ok=True)


def write_show_files(folder: Path, timeline, *, title: str, show_scale: float = 1.0,
                     manifest: Path | None = None) -> dict:
    """Write ``show.skyc`` and ``crazyswarm2/`` of ``timeline`` into ``folder`` (removing
    the Crazyswarm2 files of the earlier export whose ``manifest`` is given that this one
    does not write); the manifest's ``show_formats`` section, with ``files`` the paths
    written (relative)."""
    from planner.export.crazyswarm import scaled, scaling, trajectory_csv
    from planner.export.skyc import COORDINATE_SYSTEM, drone_document, show_document, skyc_bytes
    from planner.export.spline import evaluate, max_deviation_from_steps
    from planner.io import atomic_write, write_text

    xyz, dt = timeline.xyz, timeline.dt
    sc = scaling(xyz, show_scale)
    width = max(2, len(str(timeline.n - 1)))
    drones, csvs, counts, deviation, jump = [], {}, [], 0.0, 0.0
    for i in range(timeline.n):
        p = xyz[:, i]
        pieces, k_off, k_land = uav_pieces(p, dt)
        name = f"uav_{i:0{width}d}"
        drones.append(drone_document(name, timeline.homes[i], pieces, k_land * dt))
        whole = _whole_clock(pieces, p, k_off, k_land, dt)
        csvs[f"{CRAZYSWARM_DIR}/{name}.csv"] = trajectory_csv(scaled(whole, sc))
        counts.append(len(whole))
        deviation = max(deviation, max_deviation_from_steps(whole, p, dt))
        ends = whole.t0[1:]
        left = evaluate(type(whole)(whole.t0[:-1], whole.duration[:-1], whole.coef[:-1]), ends)
        right = evaluate(whole, ends)
        if len(ends):
            jump = max(jump, float(np.abs(left[0] - right[0]).max()),
                       float(np.abs(left[1] - right[1]).max()))
    doc = show_document(drones, title=title, profile=timeline.profile, d_safe=timeline.d_safe,
                        max_altitude=float(xyz[..., 2].max()))
    data = skyc_bytes(doc)

    def put(path: str) -> None:
        with open(path, "wb") as fh:
            fh.write(data)

    atomic_write(folder / SKYC_FILE, put)
    (folder / CRAZYSWARM_DIR).mkdir(exist_ok=True)
    homes = sc.position(timeline.homes)
    rows = ["uav,x,y,z"] + [f"{i},{h[0]:.6f},{h[1]:.6f},{h[2]:.6f}" for i, h in enumerate(homes)]
    csvs[f"{CRAZYSWARM_DIR}/initial_positions.csv"] = "\n".join(rows) + "\n"
    _remove_stale(folder, manifest, set(csvs))
    for rel, text in csvs.items():
        write_text(folder / rel, text)
    return {"files": [SKYC_FILE, *csvs],
            "skyc_coordinate_system": dict(COORDINATE_SYSTEM, origin="the export's origin"),
            "crazyswarm2_scaling": sc.to_dict(),
            "crazyswarm2_d_safe_m": sc.scale * timeline.d_safe,
            "pieces_per_uav_max": int(max(counts)), "pieces_total": int(sum(counts)),
            "crazyflie_poly4d_pieces": CRAZYFLIE_POLY4D_PIECES,
            # skybrush-server rounds every segment's duration to 1 ms
            "skyc_segments_whole_ms": bool(abs(dt * 1000 - round(dt * 1000)) < 1e-6),
            "max_deviation_from_steps_m": deviation,
            "max_jump_at_piece_boundaries": jump}
