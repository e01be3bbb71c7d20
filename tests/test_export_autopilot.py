"""Autopilot export of ground missions, checked from the written files alone: the .plan JSON
and .waypoints text (strict parsers written here after the loaders of QGroundControl and
Mission Planner, and pymavlink's mavwp), and the timed reference CSVs (every pair in
continuous time, every speed against the vehicle profile)."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pymap3d
import pytest

ORIGIN_TEXT = "47.397742,8.545594,488"
PX4_XY_VEL_MAX = 12.0  # PX4's MPC_XY_VEL_MAX default [m/s]
POSITIONED = (16, 21, 22)  # NAV_WAYPOINT, NAV_LAND, NAV_TAKEOFF


def _solve_export(tmp_path_factory, n: int, vehicle: str, firmware: str, frame: str):
    from planner.solve import main

    out = tmp_path_factory.mktemp(f"{firmware}_{frame}_{n}")
    argv = ["--n", str(n), "--method", "hex", "--launch", "grid", "--vehicle", vehicle,
            "--export", str(out / "x"), "--origin", ORIGIN_TEXT, "--firmware", firmware]
    if frame != "relative":
        argv += ["--altitude-frame", frame]
    assert main(argv) == 0
    return out / "x"


# --- readers: the files, nothing else --------------------------------------------------

def read_waypoints(path) -> list:
    """Rows of a QGC WPL 110 file as QGroundControl reads them (tab-separated, exactly 12
    fields) with the numbers as Mission Planner splits them (tab, space or comma): both must
    agree. Each row: dict(seq, current, frame, command, params (7 floats), auto, text)."""
    lines = path.read_text().splitlines()
    assert lines[0] == "QGC WPL 110"
    rows = []
    for line in lines[1:]:
        fields = line.split("\t")
        assert len(fields) == 12, line
        assert fields == [f for f in line.replace(",", " ").split() if f], line
        for f in fields[4:11]:
            assert f == "NaN" or "nan" not in f.lower(), f"NaN spelled {f!r}"
        rows.append({"seq": int(fields[0]), "current": int(fields[1]),
                     "frame": int(fields[2]), "command": int(fields[3]),
                     "params": [float(f) for f in fields[4:11]],
                     "auto": int(fields[11]), "text": fields})
    return rows


def read_csv(path) -> np.ndarray:
    with open(path) as fh:
        reader = csv.reader(fh)
        assert next(reader) == ["t", "x", "y", "z", "lat", "lon", "alt"]
        return np.array([[float(v) for v in row] for row in reader])


def read_export(folder) -> dict:
    man = json.loads((folder / "export.json").read_text())
    n = man["n"]
    stems = sorted(p.stem for p in folder.glob("*.plan"))
    assert len(stems) == n
    plans = [json.loads((folder / f"{s}.plan").read_text()) for s in stems]
    wps = [read_waypoints(folder / f"{s}.waypoints") for s in stems]
    refs = [read_csv(folder / f"{s}_reference.csv") for s in stems]
    assert len({len(r) for r in refs}) == 1  # one clock
    return {"man": man, "plans": plans, "wps": wps, "refs": refs,
            "t": refs[0][:, 0], "xyz": np.stack([r[:, 1:4] for r in refs], axis=1)}


def _to_local(lat, lon, alt):
    lat0, lon0, alt0 = (float(v) for v in ORIGIN_TEXT.split(","))
    e, n, u = pymap3d.geodetic2enu(lat, lon, alt, lat0, lon0, alt0,
                                   ell=pymap3d.Ellipsoid.from_name("wgs84"), deg=True)
    return np.stack([e, n, u], axis=-1)


def min_separation_continuous(xyz: np.ndarray) -> float:
    """Least pair distance of piecewise-linear motion between samples: per step, the
    relative motion r(s) = r0 + s dr, s in [0, 1], is closest at the projection of the
    origin on that segment (computed here per pair, chunked)."""
    n = xyz.shape[1]
    i, j = np.triu_indices(n, 1)
    best = math.inf
    for c in range(0, len(i), 4000):
        ii, jj = i[c:c + 4000], j[c:c + 4000]
        r = xyz[:, ii] - xyz[:, jj]  # (K + 1, P, 3)
        r0, dr = r[:-1], np.diff(r, axis=0)
        dd = (dr ** 2).sum(-1)
        s = np.where(dd > 0, np.clip(-(r0 * dr).sum(-1) / np.where(dd > 0, dd, 1), 0, 1), 0)
        best = min(best, float(np.sqrt(((r0 + s[..., None] * dr) ** 2).sum(-1)).min()),
                   float(np.sqrt((r[-1] ** 2).sum(-1)).min()))
    return best


def _profile(name):
    from planner.model.vehicle import BUILTIN

    return BUILTIN[name]


# --- the exports -------------------------------------------------------------------------

@pytest.fixture(scope="module")
def px4(tmp_path_factory):
    return read_export(_solve_export(tmp_path_factory, 16, "px4-multicopter", "px4",
                                     "relative"))


@pytest.fixture(scope="module")
def ardupilot(tmp_path_factory):
    return read_export(_solve_export(tmp_path_factory, 16, "ardupilot-copter", "ardupilot",
                                     "relative"))


@pytest.fixture(scope="module")
def px4_amsl(tmp_path_factory):
    return read_export(_solve_export(tmp_path_factory, 6, "px4-multicopter", "px4", "amsl"))


CASES = [("px4", "px4-multicopter", 12, 1), ("ardupilot", "ardupilot-copter", 3, 1),
         ("px4_amsl", "px4-multicopter", 12, 2)]


@pytest.fixture
def case(request):
    name, vehicle, firmware_type, mode = request.param
    return request.getfixturevalue(name), _profile(vehicle), firmware_type, mode, name


def _check_files(ex, profile, firmware_type, mode, firmware):
    """Every property of the Done-when list, from the files of one export."""
    frame = 3 if mode == 1 else 0
    for plan, rows, ref in zip(ex["plans"], ex["wps"], ex["refs"]):
        m = plan["mission"]
        assert m["firmwareType"] == firmware_type and m["globalPlanAltitudeMode"] == mode
        home = m["plannedHomePosition"]
        items = m["items"]
        for it in items:
            if it["command"] in POSITIONED:
                assert it["frame"] == frame and it["AltitudeMode"] == mode
            else:
                assert it["frame"] == 2 and "AltitudeMode" not in it
        # row 0 per firmware, then the .plan's items in order
        r0 = rows[0]
        if firmware == "ardupilot":
            assert (r0["command"], r0["frame"], r0["current"]) == (16, 0, 1)
        else:
            assert (r0["command"], r0["frame"], r0["params"][0]) == (179, 2, 1.0)
            first = next(r for r in rows if r["command"] in POSITIONED)
            assert first["command"] == 22  # PX4: takeoff is the first position item
        assert r0["params"][4:7] == home
        assert len(rows) == len(items) + 1
        for row, it in zip(rows[1:], items):
            assert (row["command"], row["frame"]) == (it["command"], it["frame"])
            want = [math.nan if p is None else p for p in it["params"]]
            np.testing.assert_array_equal(row["params"], want)
        # home == takeoff == landing, exactly (the same text in the .waypoints too)
        takeoff = next(it for it in items if it["command"] == 22)
        land = items[-1]
        assert land["command"] == 21 and items[-2]["command"] == 16
        assert takeoff["params"][4:6] == home[:2] == land["params"][4:6]
        assert items[-2]["params"][4:6] == home[:2]  # the last waypoint is above the pad
        texts = [r["text"][8:10] for r in rows if r["command"] in (22, 21)] + \
            [rows[0]["text"][8:10]]
        assert all(t == texts[0] for t in texts)
        # takeoff altitude, commanded speeds
        above = takeoff["params"][6] - (0.0 if mode == 1 else home[2])
        assert above >= profile.min_takeoff_altitude - 1e-9
        if firmware == "px4":  # FeasibilityChecker::checkTakeoff: alt - 1 m >= NAV_ACC_RAD
            assert above - 1.0 >= profile.acceptance_radius - 1e-9
        speeds = [it["params"][1] for it in items if it["command"] == 178]
        assert speeds and min(speeds) > 0
        assert max(speeds) <= profile.v_xy + 1e-9
        if firmware == "px4":
            assert max(speeds) <= PX4_XY_VEL_MAX
        for s in (m["cruiseSpeed"], m["hoverSpeed"]):
            assert 0 < s <= profile.v_xy
        # the timed reference goes from the pad to the pad
        pad = _to_local(*home)
        assert abs(pad[2]) < 1e-3
        np.testing.assert_allclose(ref[0, 1:4], [pad[0], pad[1], 0.0], atol=1e-3)
        np.testing.assert_allclose(ref[-1, 1:4], [pad[0], pad[1], 0.0], atol=1e-3)
        # every waypoint is a point of the timed reference
        nav = [it for it in items if it["command"] == 16]
        alts = [it["params"][6] + (home[2] if mode == 1 else 0.0) for it in nav]
        pts = _to_local(np.array([it["params"][4] for it in nav]),
                        np.array([it["params"][5] for it in nav]), np.array(alts))
        gap = np.linalg.norm(pts[:, None] - ref[None, :, 1:4], axis=-1).min(axis=1)
        assert gap.max() < 0.01


@pytest.mark.parametrize("case", CASES, indirect=True, ids=[c[0] for c in CASES])
def test_mission_files_follow_the_firmware_and_the_profile(case):
    ex, profile, firmware_type, mode, name = case
    _check_files(ex, profile, firmware_type, mode, name.split("_")[0])


def _check_reference(ex, profile, d_safe: float):
    """From the CSVs alone: every pair >= d_safe in continuous time, pads >= 3 m apart,
    every speed within the profile."""
    xyz, t = ex["xyz"], ex["t"]
    dt = float(np.median(np.diff(t)))
    assert min_separation_continuous(xyz) >= d_safe - 1e-5  # 6-decimal CSV rounding
    pads = xyz[0]
    assert np.all(pads[:, 2] == 0) and np.all(xyz[-1, :, 2] == 0)
    i, j = np.triu_indices(len(pads), 1)
    assert np.linalg.norm(pads[i, :2] - pads[j, :2], axis=1).min() >= 3.0 - 1e-6
    v = np.diff(xyz, axis=0) / dt
    slack = 2e-6 / dt + 1e-9  # the rounding of two 6-decimal positions
    assert np.linalg.norm(v[..., :2], axis=-1).max() <= profile.v_xy + slack
    assert v[..., 2].max() <= profile.v_up + slack
    assert (-v[..., 2]).max() <= profile.v_down + slack


@pytest.mark.parametrize("name, vehicle", [("px4", "px4-multicopter"),
                                           ("ardupilot", "ardupilot-copter")])
def test_timed_references_keep_every_pair_apart_within_the_profile(request, name, vehicle):
    ex = request.getfixturevalue(name)
    _check_reference(ex, _profile(vehicle), ex["man"]["d_safe_m"])
    assert ex["man"]["ground"] is True


def test_min_separation_checker_sees_a_crossing_between_samples():
    """The CSV checker is continuous in time: two UAVs that swap places between two samples
    pass through each other although both samples are far apart."""
    xyz = np.array([[[0.0, 0, 5], [10.0, 0, 5]], [[10.0, 0, 5], [0.0, 0, 5]]])
    assert min_separation_continuous(xyz) == pytest.approx(0.0, abs=1e-12)
    offset = xyz + np.array([0.0, 0.0, 0.0])
    offset[:, 1, 1] = 3.0
    assert min_separation_continuous(offset) == pytest.approx(3.0)


def test_pymavlink_reads_every_row_with_nan_as_nan(px4, ardupilot, tmp_path):
    from pymavlink import mavwp

    for ex in (px4, ardupilot):
        rows = ex["wps"][0]
        path = tmp_path / "m.waypoints"
        path.write_text("QGC WPL 110\n" + "\n".join("\t".join(r["text"]) for r in rows)
                        + "\n")
        loader = mavwp.MAVWPLoader()
        assert loader.load(str(path)) == len(rows)
        for k, r in enumerate(rows):
            w = loader.wp(k)
            assert (w.command, w.frame) == (r["command"], r["frame"])
            got = [w.param1, w.param2, w.param3, w.param4, w.x, w.y, w.z]
            np.testing.assert_array_equal(got, r["params"])
        assert any(math.isnan(p) for r in rows for p in r["params"])  # yaw fields


def test_report_and_manifest_cover_the_whole_mission(px4):
    man = px4["man"]
    c = man["mission_checks"]
    names = [p["name"] for p in man["phases"]]
    assert names == ["takeoff", "transit", "hold", "return", "landing"]
    assert man["phases"][0]["t_start_s"] == 0.0
    assert man["phases"][-1]["t_end_s"] == pytest.approx(px4["t"][-1], abs=1e-6)
    assert c["min_separation_m"] == pytest.approx(min_separation_continuous(px4["xyz"]),
                                                  abs=1e-5)
    assert c["separation_ok"] and c["pad_spacing_ok"] and c["lands_on_home_ok"]
    assert c["v_xy_max"] <= c["v_xy_limit"] * (1 + 1e-9)
    assert (man["firmware"], man["altitude_frame"]) == ("px4", "relative")


@pytest.mark.parametrize("argv, word", [
    (["--firmware", "px4"], "--firmware"), (["--altitude-frame", "amsl"], "--altitude-frame"),
    (["--ceiling", "120"], "--ceiling")])
def test_export_settings_need_export(argv, word, capsys):
    from planner.solve import main

    assert main(["--n", "4", "--method", "hex", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and word in err[0]


def test_bad_firmware_is_one_line(capsys, tmp_path):
    from planner.solve import main

    assert main(["--n", "4", "--method", "hex", "--export", str(tmp_path / "o"), "--origin",
                 ORIGIN_TEXT, "--firmware", "inav"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--firmware" in err[0]


def test_plan_export_for_px4_keeps_takeoff_first_and_flags_mid_air_starts(tmp_path, capsys):
    """Without --launch (mid-air starts), the PX4 row 0 is still DO_SET_HOME, the takeoff is
    the first position item and lifts at least NAV_ACC_RAD + 1 m, and the report says the
    climbs from the ground are outside the certificate."""
    from planner.solve import main

    out = tmp_path / "plan"
    assert main(["--n", "6", "--method", "hex", "--export", str(out), "--origin",
                 ORIGIN_TEXT]) == 0
    ex = read_export(out)
    for rows in ex["wps"]:
        assert rows[0]["command"] == 179
        assert next(r for r in rows if r["command"] in POSITIONED)["command"] == 22
        takeoff = next(r for r in rows if r["command"] == 22)
        assert takeoff["params"][6] >= 0.1 + 1.0 - 1e-9  # point mass: acceptance 0.1 m
    assert ex["man"]["ground"] is False
    assert "Mid-air starts" in (out / "report.md").read_text()


# --- the Done-when commands (slow: n = 50 and 200 through the CLI) ----------------------

@pytest.mark.slow
@pytest.mark.parametrize("n, vehicle, firmware", [(50, "px4-multicopter", "px4"),
                                                  (200, "px4-multicopter", "px4"),
                                                  (50, "ardupilot-copter", "ardupilot")])
def test_done_when_commands(tmp_path_factory, n, vehicle, firmware):
    ex = read_export(_solve_export(tmp_path_factory, n, vehicle, firmware, "relative"))
    profile = _profile(vehicle)
    _check_files(ex, profile, 12 if firmware == "px4" else 3, 1, firmware)
    _check_reference(ex, profile, ex["man"]["d_safe_m"])


def test_plan_return_is_the_outbound_flight_run_backwards(tmp_path):
    """Mid-air starts: the CSVs' return is the outbound flight backwards, so its closest
    pair (continuous time) is the outbound one's; the ceiling and the pad check see the
    files' numbers."""
    from planner.export.bundle import export_plan, fly_for_export
    from planner.model.scenario import Scenario
    from planner.plans import study_layouts

    plan = study_layouts(Scenario(), 5, ["hex"], sigma=5.0, seed=2).plan("hex")
    result = fly_for_export(plan)
    man = export_plan(plan, _origin(), tmp_path / "o", result=result, ceiling=1.0)
    ex = read_export(tmp_path / "o")
    k = len(result.trajectory) - 1
    out, back = ex["xyz"][:k + 1], ex["xyz"][-(k + 1):]
    np.testing.assert_allclose(back[::-1], out, atol=0)
    assert min_separation_continuous(back) == min_separation_continuous(out)
    c = man["mission_checks"]
    assert c["altitude_max_m"] == pytest.approx(ex["xyz"][..., 2].max(), abs=1e-5)
    assert c["ceiling_ok"] is False and c["ceiling_m"] == 1.0
    i, j = np.triu_indices(plan.n, 1)
    pads = plan.starts[:, :2]
    assert c["pad_spacing_min_m"] == pytest.approx(
        np.linalg.norm(pads[i] - pads[j], axis=1).min(), rel=1e-12)
    assert "**NO**" in (tmp_path / "o" / "report.md").read_text()


def _origin():
    from planner.export.geo import parse_origin

    return parse_origin(ORIGIN_TEXT)


# PX4's mission upload and feasibility rules, restated from its sources
# (mavlink_mission.cpp parse_mavlink_mission_item; FeasibilityChecker.cpp checkTakeoff):
_PX4_POSITION_FRAMES = {0, 3}
_PX4_POSITIONED = {16, 17, 19, 21, 22, 31, 84, 85}  # accepted with a global frame
_PX4_MISSION_FRAME = {93, 177, 178, 179, 189, 206, 20}  # accepted in MAV_FRAME_MISSION
_PX4_NOT_POSITION = {93, 177, 178, 179, 189, 206}  # do not count as a position item


def px4_rejects(rows, acceptance_radius: float) -> list:
    """Why PX4 would refuse ``rows`` uploaded verbatim as seq 0.. (empty: accepted)."""
    why, found_position = [], False
    for r in rows:
        cmd, frame = r["command"], r["frame"]
        if frame in _PX4_POSITION_FRAMES:
            if cmd not in _PX4_POSITIONED:
                why.append(f"seq {r['seq']}: command {cmd} unsupported in frame {frame}")
        elif frame == 2:
            if cmd not in _PX4_MISSION_FRAME:
                why.append(f"seq {r['seq']}: command {cmd} unsupported in frame 2")
        else:
            why.append(f"seq {r['seq']}: frame {frame} unsupported")
        if cmd == 22:
            home_alt = rows[0]["params"][6]  # the vehicle's home: the pad it stands on
            above = r["params"][6] - (0.0 if frame == 3 else home_alt)
            if above - 1.0 < acceptance_radius:
                why.append("Takeoff altitude too low!")
            if found_position:
                why.append("takeoff not first waypoint item")
        found_position |= cmd not in _PX4_NOT_POSITION
    return why


@pytest.mark.parametrize("name", ["px4", "px4_amsl"])
def test_px4_accepts_the_waypoints_file_uploaded_verbatim(request, name):
    """pymavlink/MAVProxy upload every row, row 0 included: PX4 accepts it (row 0 is a
    DO_SET_HOME in the mission frame, not a position item) and the takeoff is first; the
    same file with a home waypoint in row 0 (the ArduPilot convention) is refused."""
    profile = _profile("px4-multicopter")
    for rows in request.getfixturevalue(name)["wps"]:
        assert px4_rejects(rows, profile.acceptance_radius) == []
        ardupilot_style = [dict(rows[0], command=16, frame=0)] + rows[1:]
        assert "takeoff not first waypoint item" in px4_rejects(ardupilot_style,
                                                                  profile.acceptance_radius)


def _waypoint_path_deviation(plan_doc, ref) -> float:
    """From one UAV's files: the farthest sample of its timed reference from the straight
    segment between the waypoints around it (pad, takeoff top, waypoints, pad). Each
    waypoint is matched to the sample it sits on, in order."""
    m = plan_doc["mission"]
    home = m["plannedHomePosition"]
    relative = m["globalPlanAltitudeMode"] == 1
    pts = [it["params"][4:7] for it in m["items"] if it["command"] in (22, 16)]
    lla = np.array([[p[0], p[1], p[2] + (home[2] if relative else 0.0)] for p in pts])
    corners = np.vstack([_to_local(*home), _to_local(*lla.T), _to_local(*home)])
    xyz = ref[:, 1:4]
    idx, k = [0], 0
    for c in corners[1:-1]:
        d = np.linalg.norm(xyz[k:] - c, axis=1)
        k += int(np.argmin(d))
        assert d.min() < 0.01
        idx.append(k)
    idx.append(len(xyz) - 1)
    worst = 0.0
    for (a, b), (p0, p1) in zip(zip(idx[:-1], idx[1:]), zip(corners[:-1], corners[1:])):
        seg, q = p1 - p0, xyz[a:b + 1] - p0
        ll = seg @ seg
        s = np.clip(q @ seg / ll, 0, 1) if ll > 0 else np.zeros(len(q))
        worst = max(worst, float(np.linalg.norm(q - s[:, None] * seg, axis=1).max()))
    return worst


def test_waypoint_paths_stay_within_the_separation_margin(px4):
    """The straight paths between the waypoints stay within the export's path tolerance of
    the timed reference, and that tolerance fits in half the separation margin: flown in
    step along those paths, no pair comes closer than d_safe either."""
    man = px4["man"]
    worst = max(_waypoint_path_deviation(p, r) for p, r in zip(px4["plans"], px4["refs"]))
    assert worst <= man["path_tolerance_m"] + 2e-3  # the takeoff top is written from home
    margin = (min_separation_continuous(px4["xyz"]) - man["d_safe_m"]) / 2
    assert worst <= margin
    assert man["mission_checks"]["path_deviation_max_m"] == pytest.approx(worst, abs=2e-3)


def _random_timeline(rng, profile):
    """A synthetic ground timeline: UAVs on pads 3 m apart, each climbing, flying a few
    random piecewise-linear legs with holds (speeds within the profile), back over its pad
    and down; not a safe flight, only a shape for the item builder."""
    from planner.export.timeline import Timeline

    n, dt = int(rng.integers(1, 4)), 0.1
    pads = np.column_stack([np.arange(n) * 3.0 + rng.uniform(-40, 40), np.full(n, 5.0),
                            np.zeros(n)])
    tracks = []
    for i in range(n):
        pts = [pads[i], pads[i] + [0, 0, rng.uniform(3.0, 20.0)]]
        for _ in range(int(rng.integers(0, 4))):
            pts.append(pts[-1] + np.append(rng.uniform(-30, 30, 2), rng.uniform(-2, 5)))
            pts[-1][2] = max(pts[-1][2], 3.0)
        pts += [np.append(pads[i][:2], pts[-1][2]), pads[i]]
        track = [pts[0]] * int(rng.integers(1, 5))  # waits on the pad
        for a, b in zip(pts[:-1], pts[1:]):
            d = b - a
            t = max(np.linalg.norm(d[:2]) / (0.8 * profile.v_xy),
                    d[2] / (0.8 * profile.v_up), -d[2] / (0.8 * profile.v_down), dt)
            k = int(np.ceil(t / dt))
            track += [a + d * s for s in np.linspace(0, 1, k + 1)[1:]]
            track += [b] * int(rng.integers(0, 30))  # holds
        tracks.append(np.array(track))
    K = max(len(t) for t in tracks)
    xyz = np.stack([np.vstack([t, np.repeat(t[-1:], K - len(t), axis=0)]) for t in tracks],
                   axis=1)
    return Timeline(dt, xyz, pads, np.arange(n), (("all", 0, K - 1),), 10.0, 5.0, True,
                    2.0, profile, "synthetic")


@pytest.mark.parametrize("seed", range(40))
def test_item_builder_invariants_on_random_timelines(seed, tmp_path):
    """Whatever the shape: home == takeoff == landing lat/lon exactly, PX4 takeoff first and
    high enough, speeds within the cap, every waypoint a point of the timeline within the
    path tolerance, files that both strict parsers and pymavlink read the same."""
    from planner.export.audit import path_deviation
    from planner.export.formats import plan_document, waypoints_text
    from planner.export.mission import uav_missions
    from planner.io import to_jsonable

    rng = np.random.default_rng(seed)
    profile = _profile(["px4-multicopter", "ardupilot-copter"][seed % 2])
    firmware = ["px4", "ardupilot"][seed % 2]
    frame = ["relative", "amsl"][(seed // 2) % 2]
    tl = _random_timeline(rng, profile)
    missions = uav_missions(tl, _origin(), firmware=firmware, altitude_frame=frame,
                            path_tolerance_m=0.05)
    for m in missions:
        (tmp_path / "m.waypoints").write_text(waypoints_text(m))
        rows = read_waypoints(tmp_path / "m.waypoints")
        doc = json.loads(json.dumps(to_jsonable(plan_document(m, cruise_speed=5.0,
                                                              hover_speed=5.0)),
                                    allow_nan=False))
        items = doc["mission"]["items"]
        home = doc["mission"]["plannedHomePosition"]
        takeoff = next(r for r in rows if r["command"] == 22)
        assert takeoff["params"][4:6] == home[:2] == rows[-1]["params"][4:6]
        assert rows[-1]["command"] == 21 and rows[-2]["command"] == 16
        if firmware == "px4":
            assert px4_rejects(rows, profile.acceptance_radius) == []
        speeds = [r["params"][1] for r in rows if r["command"] == 178]
        assert all(0 < s <= min(profile.v_xy, PX4_XY_VEL_MAX) for s in speeds)
        assert len(items) == len(rows) - 1
        assert path_deviation(m) <= 0.05 + 1e-9
        p = tl.xyz[:, m.uav]
        for it in m.items:
            if it.command == 16:  # on a sample of the timeline, its hold a held time
                k = int(np.argmin(np.linalg.norm(p - it.xyz, axis=1)))
                assert np.array_equal(p[k], it.xyz)
                held = int(round(it.params[0] / tl.dt))
                assert np.all(p[k:k + held + 1] == p[k])


def test_per_phase_numbers_recomputed_from_the_csvs(px4):
    """The manifest's per-phase closest pair and largest speeds equal what the CSVs give
    (up to their 6-decimal rounding)."""
    xyz, t = px4["xyz"], px4["t"]
    dt = float(np.median(np.diff(t)))
    v = np.diff(xyz, axis=0) / dt
    for p in px4["man"]["phases"]:
        k0, k1 = int(round(p["t_start_s"] / dt)), int(round(p["t_end_s"] / dt))
        assert p["min_separation_m"] == pytest.approx(
            min_separation_continuous(xyz[k0:k1 + 1]), abs=1e-5)
        part = v[k0:k1]
        if len(part):
            assert p["v_xy_max"] == pytest.approx(
                np.linalg.norm(part[..., :2], axis=-1).max(), abs=1e-4)
            assert p["v_up_max"] == pytest.approx(max(0.0, part[..., 2].max()), abs=1e-4)
            assert p["v_down_max"] == pytest.approx(max(0.0, -part[..., 2].min()), abs=1e-4)


@pytest.mark.parametrize("kwargs, word", [({"firmware": "inav"}, "firmware"),
                                          ({"altitude_frame": "agl"}, "altitude_frame"),
                                          ({"ceiling": -1.0}, "ceiling"),
                                          ({"hold_s": -2.0}, "hold_s"),
                                          ({"waypoint_interval_s": 0.0}, "waypoint_interval_s")])
def test_bad_export_settings_name_the_parameter_and_write_nothing(tmp_path, kwargs, word):
    from planner.export.bundle import export_plan, fly_for_export
    from planner.model.scenario import Scenario
    from planner.plans import study_layouts

    plan = study_layouts(Scenario(), 3, ["hex"], sigma=5.0, seed=1).plan("hex")
    with pytest.raises(ValueError, match=word):
        export_plan(plan, _origin(), tmp_path / "o", result=fly_for_export(plan), **kwargs)
    assert not (tmp_path / "o").exists()
