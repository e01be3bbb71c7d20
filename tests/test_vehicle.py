"""Vehicle profiles as data: the built-ins against the autopilots' cited defaults, validation,
the [vehicle] table of a scenario file, the scenario and plan JSON round trips, the default
scenario's JSON unchanged, ``--vehicle`` on the CLIs, and the per-axis kinematic audit against
an independent recomputation from a recorded trajectory."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from planner import simulate, solve
from planner.executor import audit
from planner.model.scenario import Scenario, load_scenario
from planner.model.vehicle import (BUILTIN, LIMITS, VehicleProfile, profile_from_dict,
                                   vehicle_profile)

# --------------------------------------------------------------- the cited defaults
#: docs/model.md §3.6, PX4: parameter -> (field, default, unit); PX4 states SI units.
PX4 = {"MPC_XY_VEL_MAX": ("v_xy", 12.0, "m/s"), "MPC_Z_VEL_MAX_UP": ("v_up", 3.0, "m/s"),
       "MPC_Z_VEL_MAX_DN": ("v_down", 1.5, "m/s"), "MPC_ACC_HOR": ("a_xy", 3.0, "m/s^2"),
       "MPC_ACC_UP_MAX": ("a_up", 4.0, "m/s^2"), "MPC_ACC_DOWN_MAX": ("a_down", 3.0, "m/s^2"),
       "MPC_JERK_AUTO": ("jerk", 4.0, "m/s^3"),
       "NAV_ACC_RAD (rc.mc_defaults)": ("acceptance_radius", 2.0, "m")}
#: MIS_TAKEOFF_ALT is 2.5 m; PX4's earlier mission checks refuse a takeoff below NAV_ACC_RAD + 1 m.
PX4_MIS_TAKEOFF_ALT, PX4_TAKEOFF_MARGIN = 2.5, 1.0
#: ArduCopter: parameter -> (fields, default, unit as the firmware states it).
ARDUPILOT = {"WPNAV_SPEED": (("v_xy",), 1000, "cm/s"),
             "WPNAV_SPEED_UP": (("v_up",), 250, "cm/s"),
             "WPNAV_SPEED_DN": (("v_down",), 150, "cm/s"),
             "WPNAV_ACCEL": (("a_xy",), 250, "cm/s^2"),
             "WPNAV_ACCEL_Z": (("a_up", "a_down"), 100, "cm/s^2"),
             "WPNAV_JERK": (("jerk",), 1.0, "m/s^3"),
             "WPNAV_RADIUS": (("acceptance_radius",), 200, "cm"),
             "takeoff_start +100 cm": (("min_takeoff_altitude",), 100, "cm")}
TO_SI = {"m/s": 1.0, "m/s^2": 1.0, "m/s^3": 1.0, "m": 1.0, "cm/s": 0.01, "cm/s^2": 0.01,
         "cm": 0.01}


def test_px4_builtin_is_the_cited_defaults():
    p = BUILTIN["px4-multicopter"]
    for param, (field, value, unit) in PX4.items():
        assert getattr(p, field) == pytest.approx(value * TO_SI[unit], rel=1e-15), param
    assert p.min_takeoff_altitude == max(PX4_MIS_TAKEOFF_ALT,
                                         p.acceptance_radius + PX4_TAKEOFF_MARGIN)
    assert not p.isotropic


def test_ardupilot_builtin_is_the_cited_defaults_converted_from_cm():
    p = BUILTIN["ardupilot-copter"]
    for param, (fields, value, unit) in ARDUPILOT.items():
        for field in fields:
            assert getattr(p, field) == pytest.approx(value * TO_SI[unit], rel=1e-15), param
    assert not p.isotropic


def test_point_mass_builtin_is_the_papers_default():
    p = BUILTIN["point-mass"]
    assert p.isotropic and p.v_xy == Scenario().v_max and p.a_xy == Scenario().a_max
    assert Scenario().profile == p  # the default scenario flies exactly this


def test_bounds_are_the_norms_of_the_per_axis_limits():
    for p in BUILTIN.values():
        if p.isotropic:
            continue
        assert p.speed_bound == pytest.approx(np.sqrt(p.v_xy ** 2 + max(p.v_up, p.v_down) ** 2))
        assert p.accel_bound == pytest.approx(np.sqrt(p.a_xy ** 2 + max(p.a_up, p.a_down) ** 2))


# ------------------------------------------------------------------- validation
@pytest.mark.parametrize("field, value", [("v_xy", -1.0), ("a_down", 0.0), ("jerk", float("nan")),
                                          ("min_takeoff_altitude", -0.5), ("v_up", "3")])
def test_bad_profile_value_names_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        dataclasses.replace(BUILTIN["px4-multicopter"], **{field: value})


def test_isotropic_profile_needs_one_speed_and_one_acceleration():
    with pytest.raises(ValueError, match="isotropic"):
        dataclasses.replace(BUILTIN["point-mass"], v_up=3.0)


@pytest.mark.parametrize("value", ["px4-multicopter", {"name": "px4-multicopter"}, 12.0])
def test_scenario_refuses_a_vehicle_that_is_not_a_profile(value):
    with pytest.raises(ValueError, match="vehicle"):
        Scenario(vehicle=value)


def test_scalar_limits_are_derived_from_the_vehicle():
    px4 = BUILTIN["px4-multicopter"]
    sc = Scenario(vehicle=px4)
    assert sc.v_max == px4.speed_bound and sc.a_max == px4.accel_bound and sc.profile is px4
    assert Scenario(vehicle=px4, v_max=px4.speed_bound).v_max == px4.speed_bound
    with pytest.raises(ValueError, match="v_max"):
        Scenario(vehicle=px4, v_max=20.0)
    with pytest.raises(ValueError, match="a_max"):
        Scenario(a_max=3.0).replace(vehicle=px4)
    other = sc.replace(vehicle=BUILTIN["ardupilot-copter"])  # derived again, not refused
    assert other.v_max == BUILTIN["ardupilot-copter"].speed_bound
    back = other.replace(vehicle=None)
    assert back == Scenario() and back.profile == BUILTIN["point-mass"]
    assert Scenario.scaled(100, sc).vehicle is px4


# ------------------------------------------------------------ tables and round trips
def test_table_of_a_builtin_with_overrides():
    p = profile_from_dict({"name": "px4-multicopter", "v_xy": 8})
    assert p.v_xy == 8.0 and p.v_up == 3.0 and p.name == "px4-multicopter (modified)"
    assert profile_from_dict({"name": "px4-multicopter"}) == BUILTIN["px4-multicopter"]
    assert profile_from_dict("ardupilot-copter") is BUILTIN["ardupilot-copter"]


def test_custom_table_needs_every_limit_and_known_keys():
    full = {"name": "mine", **{k: 2.0 for k in LIMITS}}
    assert profile_from_dict(full, source="f.toml").jerk is None
    for k in LIMITS:
        part = {a: b for a, b in full.items() if a != k}
        with pytest.raises(ValueError, match=f"f.toml.*missing '{k}'"):
            profile_from_dict(part, source="f.toml")
    with pytest.raises(ValueError, match="f.toml.*unknown vehicle key 'v_max'"):
        profile_from_dict({**full, "v_max": 3.0}, source="f.toml")
    with pytest.raises(ValueError, match="needs a name"):
        profile_from_dict({k: 2.0 for k in LIMITS})


@pytest.mark.parametrize("profile", [*BUILTIN.values(),
                                     profile_from_dict({"name": "px4-multicopter", "jerk": 9}),
                                     VehicleProfile("mine", 5, 2, 1, 2, 2, 1.5, jerk=None,
                                                    min_takeoff_altitude=3.0)])
def test_profile_dict_round_trip_through_json(profile):
    assert profile_from_dict(json.loads(json.dumps(profile.to_dict()))) == profile


def _toml(table: dict) -> str:
    """A flat table as TOML (strings, bools and numbers; None left out)."""
    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        return json.dumps(v) if isinstance(v, str) else repr(float(v))
    return "".join(f"{k} = {value(v)}\n" for k, v in table.items() if v is not None)


@pytest.mark.parametrize("layout", ["top", "scenario-table"])
@pytest.mark.parametrize("profile", [BUILTIN["ardupilot-copter"],
                                     VehicleProfile("mine", 5, 2, 1, 2, 2, 1.5, jerk=3.0)])
def test_scenario_toml_with_a_vehicle_table_round_trip(tmp_path, layout, profile):
    head = "sensing_radius = 20.0\n" if layout == "top" else "[scenario]\nsensing_radius = 20.0\n"
    path = tmp_path / "s.toml"
    path.write_text(head + "[vehicle]\n" + _toml(profile.to_dict()))
    sc = load_scenario(path)
    assert sc.vehicle == profile and sc.sensing_radius == 20.0
    assert sc.v_max == profile.speed_bound
    assert vehicle_profile(str(path)) == profile  # the same file works as --vehicle FILE.toml


def test_scenario_toml_refuses_unknown_vehicle_key_naming_key_and_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('[vehicle]\nname = "px4-multicopter"\nclimb = 3.0\n')
    with pytest.raises(ValueError, match=r"bad\.toml \[vehicle\]: unknown vehicle key 'climb'"):
        load_scenario(path)
    path.write_text('[scenario.vehicle]\nname = "px4-multicopter"\n'
                    '[vehicle]\nname = "px4-multicopter"\n')
    with pytest.raises(ValueError, match="twice"):
        load_scenario(path)


def test_scenario_json_round_trip_with_a_vehicle():
    for profile in (BUILTIN["px4-multicopter"], VehicleProfile("mine", 5, 2, 1, 2, 2, 1.5)):
        sc = Scenario(sensing_radius=30.0, vehicle=profile)
        d = json.loads(json.dumps(sc.to_dict()))
        assert d["vehicle"] == profile.to_dict()
        assert Scenario.from_dict(d) == sc


#: Scenario's fields before vehicle profiles: the keys a default scenario's JSON must keep.
PREVIOUS_FIELDS = ("p_start p_end threat_speed intercept_distance sensing_radius safety_radius "
                   "start_low start_high dt v_max a_max plane_tolerance arrive_tolerance "
                   "safe_distance collide_distance min_altitude arrive_speed_tolerance "
                   "ground_clearance start_separation").split()


def test_default_scenario_json_is_unchanged():
    sc = Scenario()
    assert list(sc.fields_dict()) == PREVIOUS_FIELDS
    derived = {"t1", "normal", "u_x", "u_y", "t_arrive", "arrive_steps"}
    assert set(sc.to_dict()) == set(PREVIOUS_FIELDS) | derived
    assert Scenario.from_dict(json.loads(json.dumps(sc.to_dict()))) == sc


# ------------------------------------------------------------------------ the CLIs
def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:"), err
    return err[0]


@pytest.mark.parametrize("main", [solve.main, simulate.main])
def test_unknown_vehicle_is_one_line_listing_the_builtins(main, capsys):
    assert main(["--vehicle", "dji-mavic"]) == 2
    line = _one_error_line(capsys)
    assert "--vehicle" in line and all(name in line for name in BUILTIN)


@pytest.mark.parametrize("text, says", [('[vehicle]\nname = "px4-multicopter"\nspeed = 3\n',
                                         "unknown vehicle key 'speed'"),
                                        ('[vehicle]\nname = "mine"\nv_xy = 3\n', "missing"),
                                        ("[vehicle\n", "not a valid vehicle file")])
def test_bad_vehicle_file_is_one_line(tmp_path, capsys, text, says):
    path = tmp_path / "v.toml"
    path.write_text(text)
    assert simulate.main(["--vehicle", str(path)]) == 2
    line = _one_error_line(capsys)
    assert says in line and "v.toml" in line
    assert solve.main(["--vehicle", str(tmp_path / "missing.toml")]) == 2
    assert "cannot read vehicle file" in _one_error_line(capsys)


def test_vehicle_conflicting_with_the_scenario_file_is_one_line(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text("a_max = 3.0\n")
    assert simulate.main(["--scenario", str(path), "--vehicle", "px4-multicopter"]) == 2
    assert "a_max" in _one_error_line(capsys)


def test_help_lists_the_builtins(capsys):
    for main in (solve.main, simulate.main):
        assert main(["--help"]) == 0
        out = " ".join(capsys.readouterr().out.split())
        assert "--vehicle" in out and all(name in out for name in BUILTIN)


def test_vehicle_is_saved_in_the_plan_and_flown_from_it(tmp_path, capsys):
    plan = tmp_path / "plan.json"
    assert solve.main(["--n", "6", "--method", "hex", "--vehicle", "ardupilot-copter",
                       "--save-plan", str(plan)]) == 0
    from planner.plans import Plan

    assert Plan.load(plan).scenario.vehicle == BUILTIN["ardupilot-copter"]
    capsys.readouterr()
    assert simulate.main(["--plan", str(plan), "--trials", "1", "--json", "-"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["scenario"]["vehicle"] == BUILTIN["ardupilot-copter"].to_dict()
    rows = doc["axis_audit"]["rows"]
    assert [r["parameter"] for r in rows] == list(LIMITS)
    assert simulate.main(["--plan", str(plan), "--vehicle", "px4-multicopter"]) == 2
    assert "--plan" in _one_error_line(capsys)


# ------------------------------------------------------------------ the per-axis audit
def _recompute(traj: np.ndarray, dt: float) -> dict:
    """Per-trial per-axis maxima of a trajectory ``(steps + 1, batch, n, 3)``, from rest,
    computed here without the audit module."""
    vel = (traj[1:] - traj[:-1]) / dt
    acc = np.diff(np.concatenate([np.zeros_like(vel[:1]), vel]), axis=0) / dt
    def worst(x):  # max over steps and UAVs, never below 0
        return np.maximum(x.max(axis=(0, 2)), 0.0)
    return {"speed_xy": worst(np.hypot(vel[..., 0], vel[..., 1])), "climb": worst(vel[..., 2]),
            "descent": worst(-vel[..., 2]), "accel_xy": worst(np.hypot(acc[..., 0], acc[..., 1])),
            "accel_up": worst(acc[..., 2]), "accel_down": worst(-acc[..., 2])}


def test_trajectory_axes_on_a_hand_made_trajectory():
    dt = 0.5
    # one UAV: rest, 1 m/s east, 1 m/s east + 2 m/s up, then 3 m/s down
    v = np.array([[1.0, 0, 0], [1.0, 0, 2.0], [0, 0, -3.0]])
    traj = np.concatenate([[np.zeros(3)], np.cumsum(v * dt, axis=0)])[:, None, None, :]
    t = audit.trajectory_axes(traj, dt)
    assert t.speed_xy[0] == pytest.approx(1.0) and t.climb[0] == pytest.approx(2.0)
    assert t.descent[0] == pytest.approx(3.0)
    assert t.accel_xy[0] == pytest.approx(2.0)  # 0 -> 1 m/s and 1 -> 0 m/s in 0.5 s
    assert t.accel_up[0] == pytest.approx(4.0) and t.accel_down[0] == pytest.approx(10.0)
    rows = audit.axis_rows(t, BUILTIN["px4-multicopter"])
    above = {r["parameter"] for r in rows if not r["within"]}
    assert above == {"v_down", "a_down"}  # 3 > 1.5 m/s and 10 > 3 m/s^2; 4 <= a_up = 4


@pytest.fixture(scope="module")
def flown():
    """A planned flight under the PX4 profile, recorded."""
    from planner.layouts.build import build_layout
    from planner.model.rng import trial_rngs
    from planner.plans import fly_plan

    sc = Scenario(vehicle=BUILTIN["px4-multicopter"])
    layout = build_layout(sc, "hex", 8, seed=0)
    res, _ = fly_plan(sc, layout.slots_world, trial_rngs(0, 8, 2), record=True)
    return sc, res


def test_audit_equals_an_independent_recomputation_from_the_trajectory(flown):
    sc, res = flown
    assert res.axis_audit is not None and res.trajectory is not None
    expected = _recompute(res.trajectory, sc.dt)
    from_traj = audit.trajectory_axes(res.trajectory, sc.dt)
    for field, *_ in audit.AXES:
        kept = getattr(res.axis_audit, field)
        assert kept.shape == (res.batch,)
        np.testing.assert_allclose(kept, expected[field], rtol=1e-9, atol=1e-9, err_msg=field)
        np.testing.assert_allclose(getattr(from_traj, field), expected[field], rtol=1e-12,
                                   atol=1e-12, err_msg=field)
    # the 3-D audit bounds the horizontal part
    assert np.all(res.axis_audit.speed_xy <= res.max_speed_mps * (1 + 1e-12))
    assert "axis_audit" in res.to_dict()


def test_flight_under_the_profile_stays_within_it(flown):
    sc, res = flown
    rows = audit.axis_rows(res.axis_audit, sc.profile)
    assert [r["parameter"] for r in rows] == list(LIMITS)
    assert all(r["within"] for r in rows), [r for r in rows if not r["within"]]
    text = "\n".join(audit.axis_lines(audit.axis_report(res)))
    assert "px4-multicopter" in text and "ABOVE" not in text


def test_default_scenario_keeps_no_per_axis_audit():
    from planner.model.rng import trial_rngs
    from planner.executor.engine import run

    res = run(Scenario(), 4, trial_rngs(0, 4, 1), horizon_s=1.0, kernel="numpy")
    assert res.axis_audit is None and "axis_audit" not in res.to_dict()
    assert audit.axis_report(res) is None


def test_saved_trajectory_audits_per_axis_from_the_file_alone(tmp_path):
    """``--save-trajectory`` under a vehicle: the file holds the profile's limits, and the
    per-axis maxima recomputed from its positions alone stay within them."""
    path = tmp_path / "t.npz"
    assert simulate.main(["--n", "6", "--trials", "2", "--algorithm", "planned-hex",
                          "--vehicle", "px4-multicopter", "--save-trajectory", str(path)]) == 0
    with np.load(path) as z:
        pos, dt = z["positions"], float(z["dt"])
        limits, isotropic = z["vehicle_limits"], bool(z["vehicle_isotropic"])
    px4 = BUILTIN["px4-multicopter"]
    assert list(limits) == [getattr(px4, k) for k in LIMITS] and not isotropic
    got = _recompute(pos, dt)
    for (field, *_), limit in zip(audit.AXES, limits):
        assert got[field].max() <= limit * (1 + 1e-9), (field, got[field].max(), limit)


def test_facade_plan_takes_a_vehicle():
    from planner import plan

    p = plan(5, method="hex", vehicle="ardupilot-copter")
    assert p.scenario.vehicle is BUILTIN["ardupilot-copter"]
    assert p.scenario.v_max == BUILTIN["ardupilot-copter"].speed_bound
    with pytest.raises(ValueError, match="unknown vehicle"):
        plan(5, method="hex", vehicle="nope")


def test_compiled_flight_audits_per_axis_from_its_record():
    """The compiled kernel's per-axis extremes equal those recomputed from its recorded
    trajectory, and an unrecorded flight keeps the same ones."""
    from planner.executor.engine import run
    from planner.model.rng import trial_rngs

    sc = Scenario(vehicle=BUILTIN["px4-multicopter"])
    res = run(sc, 6, trial_rngs(0, 6, 2), record=True, kernel="numba", horizon_s=5.0)
    expected = _recompute(res.trajectory, sc.dt)
    for field, *_ in audit.AXES:
        np.testing.assert_allclose(getattr(res.axis_audit, field), expected[field], rtol=1e-12,
                                   atol=1e-12, err_msg=field)
    assert all(r["within"] for r in audit.axis_rows(res.axis_audit, sc.profile))
    bare = run(sc, 6, trial_rngs(0, 6, 2), kernel="numba", horizon_s=5.0)
    report = audit.axis_report(bare)
    assert report["rows"] == audit.axis_rows(res.axis_audit, sc.profile)
    for field, *_ in audit.AXES:
        assert np.array_equal(getattr(bare.axis_audit, field), getattr(res.axis_audit, field))


def test_example_vehicle_file_loads_as_vehicle_and_as_scenario():
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scenarios" / "vehicle_example.toml"
    p = vehicle_profile(str(path))
    assert p == dataclasses.replace(BUILTIN["px4-multicopter"], v_xy=8.0, a_xy=2.0,
                                    name="px4-multicopter (modified)")
    assert load_scenario(path).vehicle == p


def test_point_mass_given_explicitly_flies_bit_identical_to_the_default():
    from planner.layouts.build import build_layout
    from planner.model.rng import trial_rngs
    from planner.plans import fly_plan

    flights = []
    for sc in (Scenario(), Scenario(vehicle=BUILTIN["point-mass"])):
        layout = build_layout(sc, "hex", 6, seed=0)
        flights.append(fly_plan(sc, layout.slots_world, trial_rngs(0, 6, 2), record=True)[0])
    a, b = flights
    assert np.array_equal(a.trajectory, b.trajectory) and np.array_equal(a.status, b.status)
    assert a.axis_audit is None and b.axis_audit is not None
