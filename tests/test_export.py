"""Mission export: georeferencing, QGroundControl .plan and MAVLink
.waypoints files, timed reference CSVs, the validation report, and the solve CLI."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pymap3d
import pytest

from planner.export.geo import Origin, enu_to_geodetic, geodetic_to_enu, parse_origin
from planner.model.scenario import Scenario

ORIGIN_TEXT = "47.397742,8.545594,488"
A_WGS84 = 6378137.0
F_WGS84 = 1 / 298.257223563
E2 = F_WGS84 * (2 - F_WGS84)


def _to_local(origin: Origin, lat, lon, alt):
    """Back to local metres with pymap3d directly (not through the module under test)."""
    e, n, u = pymap3d.geodetic2enu(lat, lon, alt, origin.lat, origin.lon, origin.alt,
                                   ell=pymap3d.Ellipsoid.from_name("wgs84"), deg=True)
    return np.stack([e, n, u], axis=-1)


# --- georeferencing ---------------------------------------------------------------------

def test_north_and_east_offsets_match_the_wgs84_radii_of_curvature():
    o = parse_origin(ORIGIN_TEXT)
    phi = math.radians(o.lat)
    w = 1 - E2 * math.sin(phi) ** 2
    meridian = A_WGS84 * (1 - E2) / w ** 1.5  # M, radius of curvature in the meridian
    normal = A_WGS84 / math.sqrt(w)  # N, in the prime vertical
    north, east = enu_to_geodetic(o, [[0.0, 1000.0, 0.0], [1000.0, 0.0, 0.0]])
    dlat = math.degrees(1000.0 / (meridian + o.alt))
    dlon = math.degrees(1000.0 / ((normal + o.alt) * math.cos(phi)))
    assert north[0] - o.lat == pytest.approx(dlat, abs=5e-8)  # 5e-8 deg ~ 5 mm
    assert north[0] - o.lat == pytest.approx(0.008993, abs=1e-6)
    assert north[1] == pytest.approx(o.lon, abs=1e-12)
    assert east[1] - o.lon == pytest.approx(dlon, abs=5e-8)
    # the tangent plane rises above the ellipsoid as d^2 / 2R away from the origin
    assert north[2] - o.alt == pytest.approx(1000.0 ** 2 / (2 * meridian), rel=1e-3)


def test_up_is_altitude_and_round_trip_is_exact():
    o = parse_origin(ORIGIN_TEXT)
    up = enu_to_geodetic(o, [0.0, 0.0, 100.0])
    np.testing.assert_allclose(up, [o.lat, o.lon, o.alt + 100.0], atol=1e-9)
    rng = np.random.default_rng(13)
    pts = rng.uniform([-2000, -2000, 0], [2000, 2000, 300], size=(200, 3))
    back = geodetic_to_enu(o, enu_to_geodetic(o, pts))
    np.testing.assert_allclose(back, pts, atol=1e-6)
    np.testing.assert_allclose(_to_local(o, *enu_to_geodetic(o, pts).T), pts, atol=1e-6)


@pytest.mark.parametrize("text, word", [
    ("95,8.5,488", "latitude"), ("-90.5,8.5,488", "latitude"), ("47,181,488", "longitude"),
    ("47,-180.01,0", "longitude"), ("47,8,nan", "altitude"), ("47,8,inf", "altitude"),
    ("nan,8,0", "latitude"), ("47,8", "three"), ("47,8,1,2", "three"), ("x,8,488", "latitude"),
    ("", "three"), ("47,,488", "three")])
def test_bad_origin_is_refused_naming_what_is_wrong(text, word):
    with pytest.raises(ValueError, match=word):
        parse_origin(text)


def test_origin_edges_are_accepted():
    assert parse_origin("90,180,-10") == Origin(90.0, 180.0, -10.0)
    assert parse_origin(" -90 , -180 , 0 ").lat == -90.0


# --- the export folder --------------------------------------------------------------------

N_SMALL = 6


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    from planner.export.bundle import export_plan, fly_for_export
    from planner.plans import study_layouts

    plan = study_layouts(Scenario(), N_SMALL, ["hex"], sigma=5.0, seed=3).plan("hex")
    origin = parse_origin(ORIGIN_TEXT)
    folder = tmp_path_factory.mktemp("export")
    result = fly_for_export(plan)
    # ArduPilot with absolute altitudes: row 0 of a .waypoints is the home, every altitude
    # AMSL (tests/test_export_autopilot.py covers PX4 and relative altitudes)
    manifest = export_plan(plan, origin, folder, result=result, firmware="ardupilot",
                           altitude_frame="amsl")
    return plan, origin, folder, result, manifest


def _plan_doc(folder, i):
    return json.loads((folder / f"uav_{i:02d}.plan").read_text())


def test_plan_files_have_the_fields_qgroundcontrol_documents(exported):
    from planner.export import mission as M

    plan, _, folder, _, _ = exported
    for i in range(plan.n):
        doc = _plan_doc(folder, i)
        assert doc["fileType"] == "Plan" and doc["version"] == 1
        assert isinstance(doc["groundStation"], str) and doc["groundStation"]
        m = doc["mission"]
        assert m["version"] == 2
        assert m["firmwareType"] == 3 and m["vehicleType"] == 2  # ARDUPILOTMEGA, quad
        assert 0 < m["cruiseSpeed"] <= Scenario().v_max and 0 < m["hoverSpeed"]
        assert m["globalPlanAltitudeMode"] == 2  # AltitudeModeAbsolute = MAV_FRAME_GLOBAL
        assert len(m["plannedHomePosition"]) == 3
        assert doc["geoFence"] == {"circles": [], "polygons": [], "version": 2}
        assert doc["rallyPoints"] == {"points": [], "version": 2}
        items = m["items"]
        assert [it["doJumpId"] for it in items] == list(range(1, len(items) + 1))
        for it in items:
            assert it["type"] == "SimpleItem" and isinstance(it["autoContinue"], bool)
            assert len(it["params"]) == 7
            assert all(p is None or isinstance(p, (int, float)) for p in it["params"])
            if it["command"] == M.MAV_CMD_DO_CHANGE_SPEED:
                assert it["frame"] == M.MAV_FRAME_MISSION
            else:
                assert it["frame"] == M.MAV_FRAME_GLOBAL
                assert it["Altitude"] == it["params"][6]
        commands = [it["command"] for it in items]
        assert commands[0] == M.MAV_CMD_NAV_TAKEOFF
        assert commands[-1] == M.MAV_CMD_NAV_LAND
        assert commands[-2] == M.MAV_CMD_NAV_WAYPOINT
        assert M.MAV_CMD_DO_CHANGE_SPEED in commands
        assert set(commands) == {22, 178, 16, 21}


def test_waypoints_load_in_pymavlink_with_the_plan_items(exported):
    from pymavlink import mavwp

    plan, _, folder, _, _ = exported
    for i in range(plan.n):
        items = _plan_doc(folder, i)["mission"]["items"]
        home = _plan_doc(folder, i)["mission"]["plannedHomePosition"]
        loader = mavwp.MAVWPLoader()
        assert loader.load(str(folder / f"uav_{i:02d}.waypoints")) == len(items) + 1
        w0 = loader.wp(0)
        assert (w0.command, w0.current) == (16, 1)
        np.testing.assert_allclose([w0.x, w0.y, w0.z], home, rtol=0, atol=1e-9)
        for seq, it in enumerate(items, start=1):
            w = loader.wp(seq)
            assert (w.seq, w.command, w.frame, bool(w.autocontinue)) == (
                seq, it["command"], it["frame"], it["autoContinue"])
            got = [w.param1, w.param2, w.param3, w.param4, w.x, w.y, w.z]
            want = [math.nan if p is None else p for p in it["params"]]
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-9, equal_nan=True)


def _csv(folder, i):
    with open(folder / f"uav_{i:02d}_reference.csv") as fh:
        reader = csv.reader(fh)
        header = tuple(next(reader))
        return header, np.array([[float(v) for v in row] for row in reader])


def test_waypoints_back_in_local_metres_follow_the_flight(exported):
    """Takeoff from the ground below the start to the start, waypoints on the timed
    reference (the flight out, the hold on the slot, the flight back), landing below the
    start."""
    from pymavlink import mavwp

    plan, origin, folder, _, _ = exported
    for i in range(plan.n):
        start = plan.starts[i]
        slot = plan.layout.slots_world[plan.assignment[i]]
        loader = mavwp.MAVWPLoader()
        loader.load(str(folder / f"uav_{i:02d}.waypoints"))
        wps = [loader.wp(k) for k in range(loader.count())]
        home = _to_local(origin, wps[0].x, wps[0].y, wps[0].z)
        np.testing.assert_allclose(home, [start[0], start[1], 0.0], atol=0.01)
        assert (wps[1].command, wps[-1].command) == (22, 21)
        assert (wps[1].x, wps[1].y) == (wps[0].x, wps[0].y) == (wps[-1].x, wps[-1].y)
        np.testing.assert_allclose(_to_local(origin, wps[1].x, wps[1].y, wps[1].z), start,
                                   atol=0.01)
        _, ref = _csv(folder, i)
        nav = [w for w in wps[2:-1] if w.command == 16]
        local = _to_local(origin, *np.array([[w.x, w.y, w.z] for w in nav]).T)
        gap = np.linalg.norm(local[:, None, :] - ref[None, :, 1:4], axis=-1).min(axis=1)
        assert gap.max() < 0.01  # every waypoint is a point of the timed reference
        on_slot = [w for w, p in zip(nav, local) if np.linalg.norm(p - slot) < 0.05]
        assert on_slot and max(w.param1 for w in on_slot) >= plan.scenario.t_arrive - 25.0
        np.testing.assert_allclose(local[-1], start, atol=0.01)  # back above the home


def test_reference_csv_is_the_flight_within_the_limits(exported):
    from planner.export.mission import CSV_COLUMNS

    plan, origin, folder, result, _ = exported
    sc = plan.scenario
    tr = result.trajectory[:, 0]
    for i in range(plan.n):
        header, a = _csv(folder, i)
        assert header == CSV_COLUMNS
        t, xyz, lla = a[:, 0], a[:, 1:4], a[:, 4:7]
        np.testing.assert_allclose(np.diff(t), sc.dt, atol=2e-3)
        assert t[-1] >= sc.t_arrive + (len(tr) - 1) * sc.dt - 1e-6  # hold until the threat
        np.testing.assert_allclose(xyz[:len(tr)], tr[:, i], atol=1e-5)  # the flight out
        np.testing.assert_allclose(xyz[-len(tr):], tr[::-1, i], atol=1e-5)  # run backwards
        np.testing.assert_allclose(xyz[0], plan.starts[i], atol=1e-5)
        np.testing.assert_allclose(xyz[-1], plan.starts[i], atol=1e-5)
        np.testing.assert_allclose(_to_local(origin, *lla.T), xyz, atol=1e-3)
        v = np.diff(xyz, axis=0) / sc.dt
        assert np.linalg.norm(v, axis=1).max() <= sc.v_max * (1 + 1e-5)
        dv = np.diff(np.concatenate([np.zeros((1, 3)), v, np.zeros((1, 3))]), axis=0)
        assert np.linalg.norm(dv, axis=1).max() / sc.dt <= sc.a_max * (1 + 1e-3)


def test_report_minimum_separation_equals_the_executors(exported):
    from planner.export.report import validate_flight

    plan, _, folder, result, manifest = exported
    val = validate_flight(result)
    assert val.min_separation == pytest.approx(float(result.min_pair_distance[0]), rel=1e-9)
    assert val.max_speed == pytest.approx(float(result.max_speed_mps[0]), rel=1e-9)
    assert val.max_accel == pytest.approx(float(result.max_accel_mps2[0]), rel=1e-9)
    assert val.min_altitude == pytest.approx(float(result.min_altitude_m[0]), rel=1e-12)
    sc = plan.scenario
    assert val.max_speed <= sc.v_max * (1 + 1e-12) and val.max_accel <= sc.a_max * (1 + 1e-9)
    # independent of both: sampling each step finely can only find larger distances
    tr = result.trajectory[:, 0]
    s = np.linspace(0, 1, 21)[:, None, None, None]
    fine = (tr[:-1][None] + s * (tr[1:] - tr[:-1])[None]).reshape(-1, plan.n, 3)
    i, j = np.triu_indices(plan.n, 1)
    sampled = np.linalg.norm(fine[:, i] - fine[:, j], axis=-1).min()
    assert val.min_separation <= sampled + 1e-12
    assert sampled - val.min_separation < 1e-3
    # the files say the same
    text = (folder / "report.md").read_text()
    row = next(line for line in text.splitlines() if line.startswith("| minimum separation"))
    flight, executor = (float(c) for c in row.split("|")[2:4])
    assert flight == pytest.approx(float(result.min_pair_distance[0]), abs=1e-6)
    assert executor == pytest.approx(float(result.min_pair_distance[0]), abs=1e-6)
    assert manifest["validation"]["min_separation_m"] == pytest.approx(
        float(result.min_pair_distance[0]), rel=1e-9)
    hover = result.hover_step[0]
    np.testing.assert_allclose(manifest["validation"]["arrival_s"], hover * sc.dt)
    assert (folder / "report.png").stat().st_size > 10_000


def test_report_arrival_panel_draws_and_names_each_uavs_time_to_its_slot(exported):
    """Panel (e): one bar per UAV from t = 0 to when it began hovering on its slot, labelled
    as such; a UAV that never got there is a cross at t_arrive, not a bar of height 0."""
    import dataclasses

    import matplotlib.pyplot as plt

    from planner.export.report import validate_flight, validation_figure

    _, _, _, result, _ = exported
    val = validate_flight(result)
    for arrival in (val.arrival_s, np.where(np.arange(len(val.arrival_s)) == 1, np.nan,
                                            val.arrival_s)):
        fig = validation_figure(dataclasses.replace(val, arrival_s=arrival), title="t")
        try:
            ax = fig.axes[4]
            on = np.isfinite(arrival)
            heights = [b.get_height() for b in ax.patches]
            np.testing.assert_array_equal(heights, arrival[on])
            labels = [t.get_text() for t in ax.get_legend().get_texts()]
            assert "time the UAV reached its slot (began hovering)" in labels
            assert not any("hovering on its slot" in t for t in labels)
            assert ("never reached its slot" in labels) is not on.all()
        finally:
            plt.close(fig)


# --- the solve CLI --------------------------------------------------------------------------

def _solve(argv, capsys):
    from planner.solve import main

    rc = main(argv)
    return rc, capsys.readouterr()


def test_done_when_command_writes_twelve_missions_of_each_kind(tmp_path, capsys, monkeypatch):
    from pymavlink import mavwp

    monkeypatch.chdir(tmp_path)
    rc, _ = _solve(["--n", "12", "--method", "hex", "--export", "out", "--origin",
                    ORIGIN_TEXT], capsys)
    assert rc == 0
    out = tmp_path / "out"
    assert len(list(out.glob("*.plan"))) == 12
    assert len(list(out.glob("*.waypoints"))) == 12
    assert len(list(out.glob("*_reference.csv"))) == 12
    assert (out / "report.md").is_file() and (out / "report.png").is_file()
    for f in out.glob("*.waypoints"):
        assert mavwp.MAVWPLoader().load(str(f)) > 3
    man = json.loads((out / "export.json").read_text())
    assert man["n"] == 12 and man["layout"] == "hex"
    v = man["validation"]
    assert v["min_separation_m"] == pytest.approx(v["executor"]["min_pair_distance_m"],
                                                  rel=1e-9)
    assert v["min_separation_m"] >= Scenario().safe_distance


@pytest.mark.parametrize("origin", ["95,8.5,488", "47,181,488", "47,8,nan", "47,8",
                                    "a,b,c", "47,8,inf"])
def test_bad_origin_exits_2_with_one_line_naming_it(tmp_path, capsys, origin):
    rc, cap = _solve(["--n", "4", "--method", "hex", "--export", str(tmp_path / "o"),
                      "--origin", origin], capsys)
    assert rc == 2
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and "--origin" in lines[0] and lines[0].startswith("error:")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("argv", [["--export", "{d}"], ["--origin", ORIGIN_TEXT]])
def test_export_and_origin_need_each_other(tmp_path, capsys, argv):
    argv = [a.format(d=tmp_path / "o") for a in argv]
    rc, cap = _solve(["--n", "4", "--method", "hex", *argv], capsys)
    assert rc == 2
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and "--origin" in lines[0] and "--export" in lines[0]


def test_export_folder_policy(tmp_path, capsys):
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    rc, cap = _solve(["--n", "4", "--method", "hex", "--export", str(other), "--origin",
                      ORIGIN_TEXT], capsys)
    assert rc == 2 and "--export" in cap.err and "non-empty" in cap.err
    assert sorted(p.name for p in other.iterdir()) == ["notes.txt"]
    out = tmp_path / "out"
    assert _solve(["--n", "6", "--method", "hex", "--export", str(out), "--origin",
                   ORIGIN_TEXT], capsys)[0] == 0
    (out / "keep.txt").write_text("a file the export did not write")
    assert _solve(["--n", "4", "--method", "hex", "--export", str(out), "--origin",
                   ORIGIN_TEXT], capsys)[0] == 0  # an earlier export is replaced
    assert len(list(out.glob("*.plan"))) == 4 and not (out / "uav_05.plan").exists()
    assert (out / "keep.txt").read_text() == "a file the export did not write"
    assert json.loads((out / "export.json").read_text())["n"] == 4


def test_southern_and_western_origins_parse_as_given(tmp_path, capsys):
    out = tmp_path / "south"
    rc, cap = _solve(["--n", "4", "--method", "hex", "--export", str(out), "--origin",
                      "-33.8568,-151.2153,5"], capsys)
    assert rc == 0, cap.err
    man = json.loads((out / "export.json").read_text())
    assert (man["origin"]["lat_deg"], man["origin"]["lon_deg"]) == (-33.8568, -151.2153)
    home = json.loads((out / "uav_00.plan").read_text())["mission"]["plannedHomePosition"]
    assert abs(home[0] + 33.8568) < 0.01 and abs(home[1] + 151.2153) < 0.01
