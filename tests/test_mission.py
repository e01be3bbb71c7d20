"""Ground-to-ground missions (planner.mission): launch pads refused or accepted, and the flown
mission checked from its trajectory alone -- separation in continuous time by an independent
computation, pads at both ends, vertical layered climbs, the vehicle's limits, contiguous
phases, the barrier against the threat's arrival."""

from __future__ import annotations

import json

import numpy as np
import pytest

from planner.layouts.base import Method
from planner.layouts.build import build_layout
from planner.mission import (PHASES, Mission, fly_mission, launch_pads, make_mission,
                             parse_launch)
from planner.mission.pads import check_pads, grid_pads, pad_layers, read_pads_csv
from planner.model.scenario import Scenario
from planner.plans import make_plan


def within_profile(tr: np.ndarray, dt: float, profile) -> bool:
    """Every step velocity and velocity change of a trajectory that starts and ends at rest
    within ``profile``, recomputed here (3-D norms for the point mass; horizontal norm and
    vertical interval per axis)."""
    zero = np.zeros((1,) + tr.shape[1:])
    v = np.concatenate([zero, np.diff(tr, axis=0) / dt, zero])
    a = np.diff(v, axis=0) / dt

    def ok(value, limit):
        return float(np.max(value, initial=0.0)) <= limit * (1 + 1e-9) + 1e-12

    if profile.isotropic:
        return ok(np.linalg.norm(v, axis=-1), profile.v_xy) and ok(
            np.linalg.norm(a, axis=-1), profile.a_xy)
    return (ok(np.linalg.norm(v[..., :2], axis=-1), profile.v_xy)
            and ok(v[..., 2], profile.v_up) and ok(-v[..., 2], profile.v_down)
            and ok(np.linalg.norm(a[..., :2], axis=-1), profile.a_xy)
            and ok(a[..., 2], profile.a_up) and ok(-a[..., 2], profile.a_down))


def _mission(sc: Scenario, n: int, launch: str = "grid", hold_s: float = 3.0) -> Mission:
    plan = make_plan(sc, build_layout(sc, Method.HEX, n, sigma=5.0, seed=0), sigma=5.0, seed=0)
    pads, spacing = launch_pads(parse_launch(launch), sc, n)
    return make_mission(plan, pads, hold_s=hold_s, pad_spacing_m=spacing, launch=launch)


@pytest.fixture(scope="module")
def flown():
    mission = _mission(Scenario(), 30)
    return mission, fly_mission(mission)


def continuous_min_distance(tr: np.ndarray, chunk: int = 64) -> float:
    """Least pair distance of a trajectory ``(K + 1, n, 3)`` in continuous time, every UAV
    moving on a straight line at constant speed within each step (so a pair's offset is
    ``r0 + s dr``, ``s in [0, 1]``) -- written here, not taken from the executor."""
    n = tr.shape[1]
    i, j = np.triu_indices(n, 1)
    best = np.inf
    for k0 in range(0, len(tr) - 1, chunk):
        seg = tr[k0:k0 + chunk + 1]
        r = seg[:, i] - seg[:, j]  # (steps + 1, P, 3)
        r0, dr = r[:-1], np.diff(r, axis=0)
        dd = np.einsum("spk,spk->sp", dr, dr)
        s = np.clip(-np.einsum("spk,spk->sp", r0, dr) / np.where(dd > 0, dd, 1.0), 0, 1)
        s = np.where(dd > 0, s, 0.0)
        best = min(best, float(np.linalg.norm(r0 + s[..., None] * dr, axis=-1).min()))
    return best


# ---------------------------------------------------------------------------- pads


@pytest.mark.parametrize("text, message", [
    ("grid:abc", "needs a number"), ("grid:-1", "> 0"), ("grid:nan", "> 0"),
    ("pads.txt", ".csv"), ("", "or FILE.csv")])
def test_bad_launch_spec_is_refused(text, message):
    with pytest.raises(ValueError, match=message):
        parse_launch(text)


@pytest.mark.parametrize("spacing", ["1.5", "2"])
def test_grid_spacing_not_above_d_safe_is_refused(spacing):
    with pytest.raises(ValueError, match="more than d_safe"):
        launch_pads(parse_launch(f"grid:{spacing}"), Scenario(), 10)


@pytest.mark.parametrize("rows, message", [
    ("x,y\n0,0\n2,0\n10,0\n", "pads 0 and 1 are 2 m apart, closer than the spacing 3 m"),
    ("x,y,z\n0,0,0\n5,0,1\n10,0,0\n", "pad 1 is off the ground"),
    ("x,y\n0,0\n5,0\n", "2 pads for n = 3"),
    ("x,y\n0,0\n5,nan\n10,0\n", "row 3: y must be a finite number"),
    ("x,y\n0,0\n5,\n10,0\n", "row 3: y must be a finite number"),
    ("a,b\n0,0\n", "header row"),
    ("lat,lon\n47.1,8.5\n", "--origin"),
    ("", "empty")])
def test_bad_pad_file_is_refused(tmp_path, rows, message):
    path = tmp_path / "pads.csv"
    path.write_text(rows)
    with pytest.raises(ValueError, match=message):
        launch_pads(parse_launch(str(path)), Scenario(), 3)


def test_pads_from_latlon_file_land_where_they_were_written(tmp_path):
    from planner.export.geo import enu_to_geodetic, parse_origin

    origin = parse_origin("47.397742,8.545594,488")
    sc = Scenario()
    local = grid_pads(sc, 9, 4.0)
    lla = enu_to_geodetic(origin, local)
    path = tmp_path / "pads.csv"
    path.write_text("lat,lon\n" + "".join(f"{a:.12f},{b:.12f}\n" for a, b, _ in lla))
    pads, spacing = launch_pads(parse_launch(str(path)), sc, 9, origin)
    assert spacing == 3.0
    assert np.all(pads[:, 2] == 0.0)
    np.testing.assert_allclose(pads[:, :2], local[:, :2], atol=1e-4)


def test_more_pads_than_uavs_gives_the_first_rows(tmp_path):
    path = tmp_path / "pads.csv"
    path.write_text("x,y\n" + "".join(f"{3 * k},0\n" for k in range(6)))
    pads = read_pads_csv(str(path))
    assert np.array_equal(check_pads(pads, 4, 3.0), [[3.0 * k, 0, 0] for k in range(4)])


def test_grid_pads_are_spaced_centred_and_on_the_ground():
    sc = Scenario()
    for n in (1, 7, 50):
        pads = grid_pads(sc, n, 3.0)
        assert pads.shape == (n, 3) and np.all(pads[:, 2] == 0)
        if n > 1:
            d = np.linalg.norm(pads[:, None] - pads[None], axis=-1)
            assert d[np.triu_indices(n, 1)].min() == pytest.approx(3.0)
    centre = 0.5 * (np.asarray(sc.start_low) + np.asarray(sc.start_high))
    np.testing.assert_allclose(grid_pads(sc, 49, 3.0)[:, :2].mean(axis=0), centre[:2])


def test_layers_separate_every_close_pair():
    rng = np.random.default_rng(3)
    pads = np.c_[rng.uniform(0, 30, (80, 2)), np.zeros(80)]
    layer = pad_layers(pads, 4.0)
    d = np.linalg.norm(pads[:, None, :2] - pads[None, :, :2], axis=-1)
    close = (d < 4.0) & ~np.eye(80, dtype=bool)
    assert not np.any(close & (layer[:, None] == layer[None, :]))
    assert set(pad_layers(grid_pads(Scenario(), 49, 3.0), 4.0).tolist()) == {0, 1}


# ------------------------------------------------------------------------- mission


def test_every_pair_keeps_d_safe_in_continuous_time(flown):
    mission, result = flown
    d = continuous_min_distance(result.trajectory)
    assert d >= mission.scenario.safe_distance
    assert d == pytest.approx(result.min_separation_m, abs=1e-9)  # the executor's tally
    assert result.violations == 0


def test_separation_per_step_is_the_continuous_minimum(flown):
    _, result = flown
    gap = result.separation_per_step()
    tr = result.trajectory
    assert gap.shape == (len(tr) - 1,)
    assert gap.min() == pytest.approx(continuous_min_distance(tr), abs=1e-12)
    for k in (0, len(gap) // 3, len(gap) - 1):  # single steps, independently
        assert gap[k] == pytest.approx(continuous_min_distance(tr[k:k + 2]), abs=1e-12)


def test_every_uav_starts_and_ends_at_rest_on_its_own_pad(flown):
    mission, result = flown
    tr = result.trajectory
    assert np.array_equal(tr[0], mission.pads)
    np.testing.assert_allclose(tr[-1], mission.pads, atol=1e-9)
    np.testing.assert_allclose(tr[-2], mission.pads, atol=1e-9)  # at rest at the end
    assert np.all(tr[..., 2] >= 0.0)


def test_takeoff_is_vertical_layered_and_high_enough(flown):
    mission, result = flown
    sc, tr = mission.scenario, result.trajectory
    up = result.phase("takeoff")
    climb = tr[up.start_step:up.end_step + 1]
    assert np.abs(climb[..., :2] - mission.pads[None, :, :2]).max() < 1e-9
    top = climb[-1]
    assert top[:, 2].min() >= max(sc.profile.min_takeoff_altitude, 2.5) - 1e-9
    d = np.linalg.norm(top[:, None] - top[None], axis=-1)
    assert d[np.triu_indices(mission.n, 1)].min() >= 2 * sc.safety_radius - 1e-9
    down = result.phase("landing")
    descent = tr[down.start_step:down.end_step + 1]
    assert np.abs(descent[..., :2] - mission.pads[None, :, :2]).max() < 1e-9


def test_no_limit_is_exceeded_across_the_whole_flight(flown):
    mission, result = flown
    sc = mission.scenario
    tr = result.trajectory
    v = np.diff(tr, axis=0) / sc.dt
    v = np.concatenate([np.zeros((1, mission.n, 3)), v, np.zeros((1, mission.n, 3))])
    assert np.linalg.norm(v, axis=-1).max() <= sc.v_max * (1 + 1e-9)
    assert np.linalg.norm(np.diff(v, axis=0), axis=-1).max() / sc.dt <= sc.a_max * (1 + 1e-9)
    assert within_profile(tr, sc.dt, sc.profile) and result.within_limits


def test_phases_are_contiguous_and_in_order(flown):
    mission, result = flown
    ph = result.phases
    assert tuple(p.name for p in ph) == PHASES
    assert ph[0].start_step == 0 and ph[-1].end_step == len(result.trajectory) - 1
    assert all(a.end_step == b.start_step for a, b in zip(ph, ph[1:]))
    assert all(p.settled and p.filtered and p.retries == 0 for p in ph)
    sc = mission.scenario
    hold_end = max(round(result.barrier_s / sc.dt),
                   int(np.ceil((sc.t_arrive + mission.hold_s) / sc.dt - 1e-9)))
    assert result.phase("hold").end_step == hold_end
    k = mission.schedule()[0].reference_steps  # the climb flies as planned: its reference,
    assert ph[0].end_step in (k + 1, k + 2)  # the landing step, maybe a last rounding stop


def _barrier_step(tr: np.ndarray, slots: np.ndarray) -> int:
    """First step ``k`` at which every UAV has been on its slot (within 1e-9 m) since step
    ``k - 1``: at rest there for a whole step (the executor's ``hover_step`` convention)."""
    on = np.all(np.linalg.norm(tr - slots, axis=-1) <= 1e-9, axis=1)
    stay = on[:-1] & on[1:]
    return int(np.argmax(stay)) + 1


def test_barrier_completion_against_the_threats_arrival(flown):
    mission, result = flown
    k = _barrier_step(result.trajectory, mission.slots)
    assert result.barrier_s == pytest.approx(k * mission.scenario.dt)
    assert result.phase("transit").start_s < result.barrier_s <= result.phase("hold").start_s
    assert result.late_s == max(0.0, result.barrier_s - result.t_arrive_s) == 0.0
    assert mission.makespan_bound_s <= result.barrier_s


def test_a_late_barrier_says_by_how_much():
    sc = Scenario(threat_speed=200.0)  # arrives in about 7.6 s, before any barrier is up
    mission = _mission(sc, 12, hold_s=0.0)
    result = fly_mission(mission)
    assert result.late_s > 0
    assert result.late_s == pytest.approx(result.barrier_s - sc.t_arrive)
    hold = result.phase("hold")
    assert hold.start_step == hold.end_step  # nothing left to hold: the return starts
    assert result.to_dict()["in_time"] is False
    assert continuous_min_distance(result.trajectory) >= sc.safe_distance


def test_pads_just_over_d_safe_apart_climb_side_by_side():
    sc = Scenario()
    mission = _mission(sc, 16, launch="grid:2.05")
    assert mission.layers.max() + 1 == 4  # every pad within 2 R_s of another is a layer apart
    result = fly_mission(mission)
    up = result.phase("takeoff")
    assert up.settled and up.retries == 0 and up.filter_brakes == 0
    assert continuous_min_distance(result.trajectory) >= sc.safe_distance
    assert all(p.settled for p in result.phases)


def test_mission_file_round_trip_and_refusals(tmp_path, flown):
    mission, _ = flown
    path = tmp_path / "mission.json"
    mission.save(path)
    again = Mission.load(path)
    assert again.to_dict() == mission.to_dict()
    assert np.array_equal(again.timed_reference().positions,
                          mission.timed_reference().positions)
    doc = json.loads(path.read_text())
    for change, message in ((("format", "x"), "not a swarmbarrier mission"),
                            (("assignment", [0] * mission.n), "permutation"),
                            (("layers", [0.5] * mission.n), "layers"),
                            (("takeoff_altitude_m", -1), "takeoff_altitude_m"),
                            (("pads", doc["pads"][:-1]), "pads")):
        with pytest.raises(ValueError, match=message):
            Mission.from_dict({**doc, change[0]: change[1]})


def test_timed_reference_runs_pad_to_pad_on_the_schedule(flown):
    mission, _ = flown
    ref = mission.timed_reference()
    sched = mission.schedule()
    assert len(ref.t) == sched[-1].end_step + 1
    assert np.array_equal(ref.positions[0], mission.pads)
    np.testing.assert_allclose(ref.positions[-1], mission.pads, atol=1e-12)
    assert list(np.unique(ref.phase)) == list(range(len(PHASES)))
    assert continuous_min_distance(ref.positions) >= mission.scenario.safe_distance


# ----------------------------------------------------------------------------- CLIs


def test_solve_refuses_bad_pads_in_one_line_before_any_work(tmp_path, capsys):
    from planner.solve import main

    path = tmp_path / "pads.csv"
    path.write_text("x,y\n0,0\n1,0\n")
    assert main(["--n", "2", "--method", "hex", "--launch", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "closer than the spacing" in err[0]
    assert main(["--n", "2", "--method", "hex", "--hold", "3"]) == 2
    assert "--launch" in capsys.readouterr().err


def test_solve_saves_a_mission_that_simulate_flies(tmp_path, capsys):
    from planner.simulate import main as simulate
    from planner.solve import main as solve

    mission_path, traj, out = tmp_path / "m.json", tmp_path / "t.npz", tmp_path / "r.json"
    assert solve(["--n", "12", "--method", "hex", "--launch", "grid", "--hold", "2",
                  "--save-plan", str(mission_path), "--json", str(tmp_path / "s.json")]) == 0
    doc = json.loads((tmp_path / "s.json").read_text())
    assert [p["phase"] for p in doc["mission"]["schedule"]] == list(PHASES)
    assert "flown" not in doc["mission"]
    assert simulate(["--plan", str(mission_path), "--save-trajectory", str(traj),
                     "--json", str(out)]) == 0
    mission = Mission.load(mission_path)
    with np.load(traj) as f:
        positions = f["positions"][:, 0]
    assert np.array_equal(positions[0], mission.pads)
    np.testing.assert_allclose(positions[-1], mission.pads, atol=1e-9)
    assert continuous_min_distance(positions) >= mission.scenario.safe_distance
    flown = json.loads(out.read_text())["mission"]["flown"]
    assert [p["phase"] for p in flown["phases"]] == list(PHASES)
    assert simulate(["--plan", str(mission_path), "--n", "3"]) == 2
    page, figure = tmp_path / "m.html", tmp_path / "m.png"
    assert simulate(["--plan", str(mission_path), "--html", str(page), "--plot",
                     str(figure)]) == 0
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = page.read_text(encoding="utf-8")
    assert "mission, N = 12" in text and "landing" in text


def test_solve_places_latlon_pads_with_origin_alone(tmp_path):
    from planner.export.geo import enu_to_geodetic, parse_origin
    from planner.solve import main

    origin = "47.397742,8.545594,488"
    lla = enu_to_geodetic(parse_origin(origin), grid_pads(Scenario(), 6, 5.0))
    pads = tmp_path / "pads.csv"
    pads.write_text("lat,lon\n" + "".join(f"{a:.10f},{b:.10f}\n" for a, b, _ in lla))
    path = tmp_path / "m.json"
    assert main(["--n", "6", "--method", "hex", "--launch", str(pads), "--origin", origin,
                 "--save-plan", str(path)]) == 0
    np.testing.assert_allclose(Mission.load(path).pads, grid_pads(Scenario(), 6, 5.0),
                               atol=1e-4)
    assert main(["--n", "6", "--method", "hex", "--launch", "grid", "--origin", origin]) == 2


def test_solve_without_launch_has_no_mission(tmp_path):
    from planner.solve import main

    assert main(["--n", "6", "--method", "hex", "--json", str(tmp_path / "s.json")]) == 0
    assert "mission" not in json.loads((tmp_path / "s.json").read_text())


def _audits_agree(result) -> None:
    """The per-axis audit read off the trajectory equals the executor's own audit."""
    pairs = {"max_speed_mps": "max_speed_mps", "max_accel_mps2": "max_accel_mps2",
             "max_horizontal_speed_mps": "speed_xy", "max_climb_mps": "climb",
             "max_descent_mps": "descent", "max_horizontal_accel_mps2": "accel_xy",
             "max_up_accel_mps2": "accel_up", "max_down_accel_mps2": "accel_down"}
    for p in result.phases:
        for ours, theirs in pairs.items():
            if theirs in p.executor_audit:
                assert p.audit[ours] == pytest.approx(p.executor_audit[theirs], rel=1e-9,
                                                      abs=1e-9), (p.name, ours)


def test_the_trajectory_audit_is_the_executors(flown):
    _audits_agree(flown[1])


def _check_ground_to_ground(sc: Scenario, n: int) -> None:
    mission = _mission(sc, n, hold_s=0.0)
    result = fly_mission(mission)
    _audits_agree(result)
    tr = result.trajectory
    assert all(p.settled for p in result.phases)
    assert continuous_min_distance(tr, chunk=16) >= sc.safe_distance
    assert np.array_equal(tr[0], mission.pads)
    np.testing.assert_allclose(tr[-1], mission.pads, atol=1e-9)
    assert within_profile(tr, sc.dt, sc.profile) and result.within_limits
    top = tr[result.phase("takeoff").end_step]
    assert top[:, 2].min() >= sc.profile.min_takeoff_altitude - 1e-9
    assert np.all(tr[..., 2] >= 0.0)


@pytest.mark.parametrize("vehicle", ["px4-multicopter", "ardupilot-copter"])
def test_per_axis_vehicles_fly_ground_to_ground_within_their_limits(vehicle):
    from planner.model.vehicle import vehicle_profile

    _check_ground_to_ground(Scenario(vehicle=vehicle_profile(vehicle)), 30)


@pytest.mark.slow
@pytest.mark.parametrize("vehicle", [None, "px4-multicopter", "ardupilot-copter"])
def test_two_hundred_uavs_fly_ground_to_ground_safely(vehicle):
    from planner.model.vehicle import vehicle_profile

    _check_ground_to_ground(Scenario(vehicle=None if vehicle is None
                                     else vehicle_profile(vehicle)), 200)


def _random_pads(rng: np.random.Generator, n: int, spacing: float) -> np.ndarray:
    """``n`` pads at least ``spacing`` apart, by random sequential addition in a square just
    big enough (dense: about half the area a square grid of that spacing would need)."""
    side = spacing * np.sqrt(2.0 * n)
    kept: list = []
    while len(kept) < n:
        p = rng.uniform(-side / 2, side / 2, 2)
        if all(np.hypot(*(p - q)) >= spacing for q in kept):
            kept.append(p)
    return np.c_[np.asarray(kept), np.zeros(n)]


@pytest.mark.parametrize("case", range(3))
def test_random_pads_profiles_and_layouts_keep_every_guarantee(case):
    """Try to break the mission: random dense pads (as a file gives them, >= 3 m apart), each
    vehicle, a random swarm size, seed and hold; every guarantee checked on the trajectory."""
    from planner.model.vehicle import vehicle_profile

    rng = np.random.default_rng([20, case])
    vehicle = ("point-mass", "px4-multicopter", "ardupilot-copter")[case]
    sc = Scenario(vehicle=vehicle_profile(vehicle))
    n = int(rng.integers(8, 25))
    seed = int(rng.integers(1000))
    plan = make_plan(sc, build_layout(sc, Method.HEX, n, sigma=5.0, seed=seed), sigma=5.0,
                     seed=seed)
    from planner.mission.pads import default_spacing

    spacing = default_spacing(sc)  # 3 m, wider where the profile's margin needs it (px4)
    pads = _random_pads(rng, n, spacing)
    mission = make_mission(plan, pads, hold_s=float(rng.uniform(0, 10)), pad_spacing_m=spacing)
    result = fly_mission(mission)
    tr = result.trajectory
    assert all(p.settled for p in result.phases)
    assert continuous_min_distance(tr) >= sc.safe_distance
    assert np.array_equal(tr[0], pads)
    np.testing.assert_allclose(tr[-1], pads, atol=1e-9)
    assert within_profile(tr, sc.dt, sc.profile)
    assert tr[result.phase("takeoff").end_step][:, 2].min() >= max(
        2.5, sc.profile.min_takeoff_altitude) - 1e-9


@pytest.mark.parametrize("margin", [-0.3, -1.0])
def test_phases_cut_short_are_flown_again_and_reported(monkeypatch, margin):
    """Runs cut before their UAVs can be at rest (a negative settle margin) take the retry
    path: each retry starts from where and how fast the last run left the UAVs, so the
    flight stays one piece within the limits and d_safe; a phase still short of its goals
    after the last retry says so, and then so does the barrier."""
    import planner.mission.fly as fly

    monkeypatch.setattr(fly, "SETTLE_MARGIN_S", margin)
    sc = Scenario()
    mission = _mission(sc, 12)
    result = fly.fly_mission(mission)
    tr = result.trajectory
    assert any(p.retries for p in result.phases)
    assert all(p.retries <= fly.MAX_RETRIES for p in result.phases)
    assert all(a.end_step == b.start_step for a, b in zip(result.phases, result.phases[1:]))
    assert continuous_min_distance(tr) >= sc.safe_distance
    v = np.concatenate([np.zeros((1, mission.n, 3)), np.diff(tr, axis=0) / sc.dt])
    assert np.linalg.norm(v, axis=-1).max() <= sc.v_max * (1 + 1e-9)  # no jump between runs
    kick = np.linalg.norm(np.diff(v, axis=0), axis=-1).max()  # nor a kick: each run
    assert kick <= sc.a_max * sc.dt * (1 + 1e-9)  # starts from the last one's velocities
    for p, (_, _, goals) in zip(result.phases, mission.legs()):
        at_rest_on_goal = (np.linalg.norm(tr[p.end_step] - goals, axis=-1).max() <= 1e-9
                           and np.linalg.norm(tr[p.end_step] - tr[p.end_step - 1],
                                              axis=-1).max() <= 1e-9)
        assert p.settled == at_rest_on_goal, p.name
    transit = result.phase("transit")
    assert np.isfinite(result.barrier_s) == transit.settled
    if not transit.settled:
        assert result.late_s == np.inf and result.to_dict()["in_time"] is False
