"""Numbers too large or too small for their derived quantities (planner.model.admissible):
refused with one line naming the key and where it was set, before any work and without a
RuntimeWarning; derived scenario keys refused as not settable; the accepted range checked
against an independent computation of the derived step counts."""

from __future__ import annotations

import importlib
import json
import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.model import admissible
from planner.model.scenario import Scenario, load_scenario
from planner.model.vehicle import BUILTIN, VehicleProfile


def _one_error(err: str, *names: str) -> str:
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), err
    assert "Traceback" not in err and "Warning" not in err, err
    for name in names:
        assert name in lines[0], (name, lines[0])
    return lines[0]


def _main(module: str, argv: list[str], capsys) -> tuple[int, str]:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a RuntimeWarning on the way is a failure here
        rc = importlib.import_module(module).main(argv)
    return rc, capsys.readouterr().err


# ------------------------------------------------------------------ the API
@pytest.mark.parametrize("changes,name", [
    (dict(a_max=10**400), "a_max"),
    (dict(v_max=-10**400), "v_max"),
    (dict(p_start=(10**400, 0, 100)), "p_start"),
    (dict(dt=1e-320), "dt"),
    (dict(threat_speed=1e-320), "threat_speed"),
    (dict(threat_speed=1e300), "threat_speed"),
    (dict(start_low=(-1e308, -1e308, 0.0), start_high=(1e308, 1e308, 50.0)), "start_low"),
    (dict(start_high=(50.0, 50.0, 1e308)), "start_high"),
    (dict(safety_radius=1e308), "safety_radius"),
    (dict(safety_radius=1e-300), "safety_radius"),
    (dict(sensing_radius=1e308), "sensing_radius"),
    (dict(p_start=(1e308, 1e308, 100.0)), "p_start"),
    (dict(p_end=(0.0, 0.0, 1e300)), "p_end"),
    (dict(min_altitude=1e300), "min_altitude"),
    (dict(ground_clearance=1e300), "ground_clearance"),
    (dict(start_separation=1e300), "start_separation"),
    (dict(tracking_margin=1e308), "tracking_margin"),
    (dict(arrive_speed_tolerance=1e300), "arrive_speed_tolerance"),
    (dict(plane_tolerance=1e-320), "plane_tolerance"),
    (dict(a_max=1e300), "a_max"),
    (dict(v_max=1e-300), "v_max"),
    # in range each, but a derived step count is not
    (dict(dt=1e-6), "dt"),
    (dict(threat_speed=1e-5), "threat_speed"),
    (dict(a_max=1e-6), "a_max"),
    (dict(v_max=1e-4), "v_max"),
    (dict(start_low=(-9e5, -9e5, 0.0), start_high=(9e5, 9e5, 50.0), v_max=0.1), "start_low"),
])
def test_scenario_refuses_a_value_or_derived_quantity_out_of_range(changes, name):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValueError) as info:
            Scenario(**changes)
    message = str(info.value)
    assert name in message and "\n" not in message and len(message) < 400, message


def test_a_vehicle_outside_the_ranges_is_refused_by_the_scenario_naming_its_field():
    fast = VehicleProfile("fast", 1e300, 3.0, 1.5, 3.0, 4.0, 3.0)
    with pytest.raises(ValueError, match="vehicle.v_xy"):
        Scenario(vehicle=fast)
    crawl = VehicleProfile("crawl", 12.0, 3.0, 1e-5, 3.0, 4.0, 3.0)  # descends 0.01 mm/s
    with pytest.raises(ValueError, match="vehicle speeds"):
        Scenario(vehicle=crawl)


def test_the_builtin_and_shipped_scenarios_are_inside_every_range():
    for profile in BUILTIN.values():
        Scenario(vehicle=profile)
    for name in ("scaled_1000.toml", "scaled_10000.toml"):
        load_scenario(f"scenarios/{name}")


def _steps(sc_kw: dict) -> tuple[float, float, float]:
    """The three derived step counts, computed here from the fields alone."""
    sc = {f: Scenario.__dataclass_fields__[f].default for f in Scenario.__dataclass_fields__}
    sc.update(sc_kw)
    p0, p1 = np.array(sc["p_start"], float), np.array(sc["p_end"], float)
    length = math.dist(p0, p1)
    t1 = p1 + sc["intercept_distance"] * (p0 - p1) / length
    lo, hi = sc["start_low"], sc["start_high"]
    far = max(math.dist((x, y, z), t1) for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
              for z in (lo[2], hi[2]))
    return ((length - sc["intercept_distance"]) / sc["threat_speed"] / sc["dt"],
            sc["v_max"] / sc["a_max"] / sc["dt"], far / sc["v_max"] / sc["dt"])


_log = st.floats(-9.0, 9.0, allow_nan=False).map(lambda e: 10.0 ** e)


@settings(max_examples=200, deadline=None)
@given(a=_log, v=_log, dt=st.floats(-7.0, 0.0).map(lambda e: 10.0 ** e))
def test_limits_are_accepted_iff_in_range_and_every_step_count_fits(a, v, dt):
    kw = dict(a_max=a, v_max=v, dt=dt)
    expect = (admissible.ACCEL_MIN <= a <= admissible.ACCEL_MAX
              and admissible.SPEED_MIN <= v <= admissible.SPEED_MAX
              and dt >= admissible.DT_MIN
              and all(s <= admissible.STEPS_MAX for s in _steps(kw)))
    try:
        sc = Scenario(**kw)
    except ValueError as exc:
        assert not expect or dt >= Scenario().t_arrive, (kw, exc)  # dt < t_arrive is its own rule
        return
    assert expect, kw
    assert 0 < sc.arrive_steps <= admissible.STEPS_MAX


@settings(max_examples=100, deadline=None)
@given(e=st.floats(2.0, 6.0), r=st.floats(0.0, 1.0))
def test_every_derived_quantity_of_an_accepted_box_is_finite(e, r):
    """Boxes up to 10^6 m: accepted ones have a finite volume, finite squared corner
    distances and draw finite starts (a uniform draw over the box does not overflow)."""
    half = 10.0 ** e * r
    kw = dict(start_low=(-half, -half, 0.0), start_high=(half, half, 50.0), start_separation=0.0)
    try:
        sc = Scenario(**kw)
    except ValueError as exc:
        assert any(s > admissible.STEPS_MAX for s in _steps(kw)), exc
        return
    lo, hi = sc.start_box()
    assert math.isfinite(float(np.prod(hi - lo))) and math.isfinite(float(np.sum(hi ** 2)))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        starts = sc.sample_starts(4, np.random.default_rng(0))
    assert np.all(np.isfinite(starts)) and np.all((starts >= lo) & (starts <= hi))


# ------------------------------------------------------------------ scenario files
@pytest.mark.parametrize("text,key", [
    ("a_max = 1e400\n", "a_max"),
    ("a_max = 1e300\n", "a_max"),
    ("dt = 1e-320\n", "dt"),
    ("threat_speed = 1e-320\n", "threat_speed"),
    ("start_low = [-1e308, -1e308, 0.0]\nstart_high = [1e308, 1e308, 50.0]\n", "start_low"),
    ("safety_radius = 1e308\n", "safety_radius"),
    ("p_start = [1e308, 1e308, 100.0]\n", "p_start"),
    ("[vehicle]\nname = 'x'\nv_xy = 1e300\nv_up = 3.0\nv_down = 1.5\na_xy = 3.0\n"
     "a_up = 4.0\na_down = 3.0\n", "vehicle.v_xy"),
])
@pytest.mark.parametrize("module", ["planner.solve", "planner.simulate"])
def test_a_scenario_file_out_of_range_is_one_line_naming_key_and_file(module, text, key,
                                                                       tmp_path, capsys):
    path = tmp_path / "sc.toml"
    path.write_text(text)
    rc, err = _main(module, ["--scenario", str(path), "--n", "3"], capsys)
    assert rc == 2
    line = _one_error(err, key, str(path))
    assert "--sigma" not in line  # the sigma default is not what is wrong here


def test_solve_names_the_safety_radius_when_the_default_sigma_does_not_fit(tmp_path, capsys):
    path = tmp_path / "sc.toml"
    path.write_text("safety_radius = 1000.0\nmin_altitude = 0.0\n")
    rc, err = _main("planner.solve", ["--scenario", str(path), "--n", "3"], capsys)
    assert rc == 2
    _one_error(err, "safety_radius 1000 m", "when not given")


@pytest.mark.parametrize("text,key", [
    ("t_arrive = 5.0\n", "t_arrive"),
    ('arrive_steps = "x"\n', "arrive_steps"),
    ("normal = [1.0, 0.0, 0.0]\n", "normal"),
    ("[scenario]\nu_x = [1.0, 0.0, 0.0]\n", "u_x"),
])
def test_a_scenario_file_refuses_derived_keys_listing_the_settable_ones(text, key, tmp_path,
                                                                        capsys):
    path = tmp_path / "sc.toml"
    path.write_text(text)
    rc, err = _main("planner.solve", ["--scenario", str(path), "--n", "3"], capsys)
    assert rc == 2
    _one_error(err, key, "derived, not settable", "settable keys: p_start", str(path))


def test_a_saved_scenario_reads_back_its_derived_keys_only_as_they_are(tmp_path):
    sc = Scenario(a_max=3.0, threat_speed=40.0)
    doc = json.loads(json.dumps(sc.to_dict()))
    assert Scenario.from_dict(doc) == sc
    path = tmp_path / "saved.json"
    path.write_text(json.dumps({"scenario": doc}))
    assert load_scenario(path) == sc
    for key, value in [("t_arrive", 5.0), ("arrive_steps", "x"), ("arrive_steps", 7),
                       ("arrive_steps", float(sc.arrive_steps)), ("normal", [1, 0, 0]),
                       ("t1", "x"), ("u_y", [0, 0])]:
        path.write_text(json.dumps({"scenario": {**doc, key: value}}))
        with pytest.raises(ValueError, match=f"{key} = .*derived, not settable") as info:
            load_scenario(path)
        assert str(path) in str(info.value)


def test_from_dict_without_derived_refuses_them():
    with pytest.raises(ValueError, match="'t_arrive' is derived, not settable"):
        Scenario.from_dict({"t_arrive": Scenario().t_arrive}, derived=False)


# CLI options out of range: rows of tests/test_bad_input.py's CLI_CASES


@pytest.mark.parametrize("text,key", [
    ("threat_speed = [1e-320, 30.0]\n", "threat_speed"),
    ("v_max = [1e-300, 15.0]\n", "v_max"),
    ("a_max = [4.0, 1e300]\n", "a_max"),
    ("sensing_radius = [20.0, 1e300]\n", "sensing_radius"),
])
def test_a_sensitivity_range_whose_end_is_refused_is_one_line_up_front(text, key, tmp_path,
                                                                        capsys):
    """Refused at its end, not only when a sample happens to fall near it."""
    path = tmp_path / "r.toml"
    path.write_text(text)
    out = tmp_path / "out"
    rc, err = _main("analysis.sensitivity", ["--quick", "--ranges", str(path), "--out",
                                             str(out), "--no-progress"], capsys)
    assert rc == 2
    _one_error(err, "--ranges", str(path), key, "end is refused")
    assert not out.exists()
