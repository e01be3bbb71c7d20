"""The exported waypoint paths are certified from the files alone: every UAV flown along the
straight legs of its written .waypoints, in step with its timed reference CSV (at each sample
the point of its current leg nearest the CSV position, straight between samples), keeps every
pair >= d_safe in continuous time, and each mission fits in the firmware's mission storage.
Everything here is recomputed from export.json, the .waypoints and the CSVs."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pymap3d
import pytest

ORIGIN = (47.397742, 8.545594, 488.0)
ORIGIN_TEXT = "47.397742,8.545594,488"
#: mission items PX4 stores on a flight controller (NUM_MISSIONS_SUPPORTED) and ArduPilot
#: Copter on a 16 KB-storage board (AP_Mission::num_commands_max); docs/flight-stack.md
ROWS_MAX = {"px4": 500, "ardupilot": 650}
POSITIONED = (16, 22)  # NAV_WAYPOINT, NAV_TAKEOFF (the landing is on the home)


def _export(folder, n: int, vehicle: str, firmware: str):
    from planner.solve import main

    assert main(["--n", str(n), "--method", "hex", "--launch", "grid", "--vehicle", vehicle,
                 "--export", str(folder), "--origin", ORIGIN_TEXT, "--firmware",
                 firmware]) == 0
    return folder


def _local(lat, lon, alt) -> np.ndarray:
    e, n, u = pymap3d.geodetic2enu(lat, lon, alt, *ORIGIN,
                                   ell=pymap3d.Ellipsoid.from_name("wgs84"), deg=True)
    return np.stack([np.asarray(e), np.asarray(n), np.asarray(u)], axis=-1)


def _rows(path) -> list:
    lines = path.read_text().splitlines()
    assert lines[0] == "QGC WPL 110"
    return [[float(f) for f in line.split("\t")] for line in lines[1:]]


def _reference(path) -> np.ndarray:
    with open(path) as fh:
        reader = csv.reader(fh)
        assert next(reader)[:4] == ["t", "x", "y", "z"]
        return np.array([[float(v) for v in row[:4]] for row in reader])


def corners_of(rows) -> np.ndarray:
    """Local positions of the pad, the takeoff top, every waypoint and the pad again, from
    one .waypoints file (row 0 is the home in either firmware's convention; frame 3 is
    above the home, frame 0 absolute)."""
    home = rows[0][8:11]
    pts = []
    for r in rows[1:]:
        if int(r[3]) in POSITIONED:
            alt = r[10] + (home[2] if int(r[2]) == 3 else 0.0)
            pts.append((r[8], r[9], alt))
    lla = np.array([home, *pts, home])
    return _local(lla[:, 0], lla[:, 1], lla[:, 2])


def flown_along(corners: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """``(K + 1, 3)``: the UAV on the legs between ``corners`` in step with ``ref`` (its CSV
    positions): each corner is matched, in order, to the first sample that sits on it;
    between two matched samples every sample is projected on that leg."""
    idx, k = [0], 0
    for c in corners[1:-1]:
        d = np.linalg.norm(ref[k:] - c, axis=1)
        # a descent's top is written at its pad's latitude and longitude (vertical for the
        # autopilot), off the local vertical by height x distance from the origin / R_earth
        on = np.flatnonzero(d < 1e-4 + abs(c[2]) * np.hypot(c[0], c[1]) / 6.3e6)
        assert len(on), f"waypoint {c} is on no later sample (closest {d.min():.2e} m)"
        k += int(on[0])
        idx.append(k)
    idx.append(len(ref) - 1)
    out = ref.copy()
    for (a, b), p0, p1 in zip(zip(idx[:-1], idx[1:]), corners[:-1], corners[1:]):
        seg, q = p1 - p0, ref[a:b + 1] - p0
        ll = float(seg @ seg)
        s = np.clip(q @ seg / ll, 0.0, 1.0) if ll > 0 else np.zeros(len(q))
        out[a:b + 1] = p0 + s[:, None] * seg
    return out


def least_distance(xyz: np.ndarray) -> float:
    """Least pair distance of piecewise-linear motion between samples ``(K + 1, n, 3)``:
    per step and pair the relative motion is a segment, closest at the clipped projection
    of the origin (all pairs, chunked)."""
    i, j = np.triu_indices(xyz.shape[1], 1)
    best = math.inf
    for c in range(0, len(i), 3000):
        r = xyz[:, i[c:c + 3000]] - xyz[:, j[c:c + 3000]]
        r0, dr = r[:-1], np.diff(r, axis=0)
        dd = (dr ** 2).sum(-1)
        s = np.where(dd > 0, np.clip(-(r0 * dr).sum(-1) / np.where(dd > 0, dd, 1.0), 0, 1), 0)
        best = min(best, float(np.sqrt(((r0 + s[..., None] * dr) ** 2).sum(-1)).min()),
                   float(np.sqrt((r[-1] ** 2).sum(-1)).min()))
    return best


def read_paths(folder) -> dict:
    man = json.loads((folder / "export.json").read_text())
    stems = sorted(p.stem for p in folder.glob("*.waypoints"))
    assert len(stems) == man["n"]
    rows = [_rows(folder / f"{s}.waypoints") for s in stems]
    refs = [_reference(folder / f"{s}_reference.csv") for s in stems]
    assert len({len(r) for r in refs}) == 1  # one clock
    np.testing.assert_allclose(np.diff(refs[0][:, 0]), man["dt_s"], atol=1e-3)
    paths = np.stack([flown_along(corners_of(w), r[:, 1:4]) for w, r in zip(rows, refs)],
                     axis=1)
    return {"man": man, "rows": rows, "paths": paths, "report": (folder / "report.md")
            .read_text(), "xyz": np.stack([r[:, 1:4] for r in refs], axis=1)}


def _path_row(report: str) -> str:
    return next(line for line in report.splitlines()
                if line.startswith("| waypoint paths flown in step"))


@pytest.fixture(scope="module")
def px4_16(tmp_path_factory):
    return read_paths(_export(tmp_path_factory.mktemp("wp16") / "x", 16, "px4-multicopter",
                              "px4"))


def test_waypoint_paths_keep_d_safe_from_the_files(px4_16):
    man, paths = px4_16["man"], px4_16["paths"]
    sep = least_distance(paths)
    assert sep >= man["d_safe_m"]
    assert man["mission_checks"]["path_separation_min_m"] == pytest.approx(sep, abs=1e-4)
    assert man["mission_checks"]["path_ok"] is True
    assert _path_row(px4_16["report"]).endswith("| yes |")
    # every UAV stays within the written tolerance of its reference (the path is the legs)
    assert np.abs(paths - px4_16["xyz"]).max() <= man["path_tolerance_m"] + 1e-4
    assert max(len(r) for r in px4_16["rows"]) <= ROWS_MAX["px4"]
    assert man["mission_checks"]["mission_items_max"] == max(len(r) for r in px4_16["rows"])


def test_the_path_check_sees_a_waypoint_moved_into_a_neighbour(px4_16):
    """The same check fails once one waypoint of one UAV is moved onto another UAV's path
    at the same time: it can fail, and it looks between the samples."""
    paths = px4_16["paths"].copy()
    d_safe = px4_16["man"]["d_safe_m"]
    k = len(paths) // 3  # mid-transit
    gap = np.linalg.norm(paths[k, 0] - paths[k, 1:], axis=1)
    other = 1 + int(np.argmin(gap))
    paths[k, 0] = paths[k, other] + np.array([0.5 * d_safe, 0.0, 0.0])
    assert least_distance(paths) < d_safe
    assert least_distance(px4_16["paths"]) >= d_safe


@pytest.mark.slow
def test_n200_waypoint_paths_are_certified_from_the_files(tmp_path):
    """The Done-when n = 200 PX4 export: its waypoint paths keep d_safe flown in step
    (although the path tolerance, 0.01 m, is above half the margin the flight leaves:
    the bound alone would not certify them), every mission fits in PX4's 500 items, and
    the report says yes."""
    got = read_paths(_export(tmp_path / "x", 200, "px4-multicopter", "px4"))
    man = got["man"]
    sep = least_distance(got["paths"])
    assert sep >= man["d_safe_m"]
    assert man["mission_checks"]["path_separation_min_m"] == pytest.approx(sep, abs=1e-4)
    assert _path_row(got["report"]).endswith("| yes |")
    rows = max(len(r) for r in got["rows"])
    assert rows <= ROWS_MAX["px4"] and man["mission_checks"]["mission_items_ok"] is True
    assert "**NO**" not in "\n".join(line for line in got["report"].splitlines()
                                      if "waypoint" in line or "largest mission" in line)
