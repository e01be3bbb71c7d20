"""planner.verify's pure-numpy measurements against hand cases and brute force: the
continuous-time least distance of moving pairs, the k-d tree blocks against every pair on a
dense time grid, tracking errors, arrival times, ground clearance, --wind, the airframe's
limits, and the one-line refusal without RotorPy."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from planner.verify.airframe import Airframe, airframe_limits
from planner.verify.metrics import (arrival_times, ground_clearance, segment_min_distance,
                                    separation, tracking_errors)
from planner.verify.wind import parse_wind


def test_crossing_segments_meet_between_samples():
    # a goes (-1,0,0) -> (1,0,0); b goes (0,-1,0) -> (0,1,0): both at the origin at s = 1/2
    d = segment_min_distance([-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0])
    assert d == pytest.approx(0.0, abs=1e-12)
    # parallel offset by 3 in z: 3 everywhere; head-on passing at 0.5 lateral offset
    assert segment_min_distance([0, 0, 0], [1, 0, 0], [0, 0, 3], [1, 0, 3]) == pytest.approx(3)
    assert segment_min_distance([-2, 0, 0], [2, 0, 0], [2, 0.5, 0], [-2, 0.5, 0]) \
        == pytest.approx(0.5)
    # closest approach after the interval: the end point counts, not the line's minimum
    assert segment_min_distance([0, 0, 0], [1, 0, 0], [5, 1, 0], [4, 1, 0]) \
        == pytest.approx(np.hypot(3, 1))


def _dense_min(traj, sub=200):
    """Every pair on a fine grid inside each step (independent of the k-d tree)."""
    s = np.linspace(0, 1, sub + 1)
    best = np.inf
    for k in range(len(traj) - 1):
        p = traj[k][None] + s[:, None, None] * (traj[k + 1] - traj[k])[None]
        for i, j in itertools.combinations(range(traj.shape[1]), 2):
            best = min(best, float(np.linalg.norm(p[:, i] - p[:, j], axis=-1).min()))
    return best


@pytest.mark.parametrize("seed", range(4))
def test_block_separation_equals_brute_force(seed):
    rng = np.random.default_rng(seed)
    n, k = 12, 37
    traj = np.cumsum(rng.normal(0, 0.6, size=(k + 1, n, 3)), axis=0) + rng.uniform(
        0, 15, size=(1, n, 3))
    res = separation(traj, d_safe=2.0, block=8)
    assert res["min_m"] == pytest.approx(_dense_min(traj), abs=2e-3)
    # per step: the least of every pair, computed pair by pair here
    for step in (0, k // 2, k - 1):
        want = min(float(segment_min_distance(traj[step, i], traj[step + 1, i],
                                              traj[step, j], traj[step + 1, j]))
                   for i, j in itertools.combinations(range(n), 2))
        assert res["per_step"][step] == pytest.approx(want, rel=1e-12)
    # the pairs below d_safe are exactly those whose continuous minimum is below it
    close = {(i, j) for i, j in itertools.combinations(range(n), 2)
             if min(float(segment_min_distance(traj[s, i], traj[s + 1, i], traj[s, j],
                                               traj[s + 1, j])) for s in range(k)) < 2.0}
    assert {tuple(p) for p in res["close_pairs"]} == close


def test_far_apart_swarm_has_no_close_pair_and_exact_minimum():
    pads = np.stack(np.meshgrid(np.arange(5) * 4.0, np.arange(4) * 4.0), -1).reshape(-1, 2)
    traj = np.zeros((30, 20, 3))
    traj[..., :2] = pads[None]
    traj[..., 2] = np.linspace(0, 5, 30)[:, None]
    res = separation(traj, d_safe=2.0)
    assert res["min_m"] == pytest.approx(4.0)
    assert len(res["close_pairs"]) == 0


def test_tracking_errors_hand_case():
    ref = np.zeros((101, 2, 3))
    flown = ref.copy()
    flown[:, 0, 0] = 0.3  # UAV 0 off by 0.3 m east all the time
    flown[50, 1, 2] = -0.2  # UAV 1 sinks 0.2 m at one sample
    flown[:, 1, 1] = np.linspace(0, 0.4, 101)
    e = tracking_errors(flown, ref)
    assert e["horizontal"]["max"] == pytest.approx([0.3, 0.4])
    assert e["vertical"]["max"] == pytest.approx([0.0, 0.2])
    assert e["horizontal"]["p99"][1] == pytest.approx(np.percentile(np.linspace(0, 0.4, 101), 99))
    assert e["vertical"]["p99"][1] < 0.2  # one sample in 101 is above the 99th percentile
    with pytest.raises(ValueError, match="flown"):
        tracking_errors(flown[:-1], ref)


def test_arrival_is_the_time_from_which_it_stays():
    t = np.arange(11) * 1.0
    goal = np.array([[10.0, 0, 0]])
    x = np.zeros((11, 1, 3))
    x[:, 0, 0] = [0, 2, 4, 6, 8, 9.9, 10.5, 9.95, 10, 10, 10]  # in, out, in again at t=7
    assert arrival_times(x, t, goal, 0.25, (0, 10))[0] == 7.0
    assert np.isinf(arrival_times(x, t, goal, 0.25, (0, 4))[0])


def test_ground_clearance_counts_airborne_samples_only():
    ref = np.zeros((5, 2, 3))
    ref[1:4, :, 2] = 3.0
    flown = ref.copy()
    flown[0, 0, 2] = -0.05  # below the pad before the climb
    flown[2, 1, 2] = 2.4
    g = ground_clearance(flown, ref)
    assert g["min_airborne_altitude_m"] == pytest.approx(2.4)
    assert (g["at_step"], g["uav"]) == (2, 1)
    assert g["min_altitude_m"] == pytest.approx(-0.05)
    assert g["max_below_reference_m"] == pytest.approx(0.6)


@pytest.mark.parametrize("text, message", [("breeze", "use none"), ("constant:1,2", "3 finite"),
                                           ("dryden:1,2,3,1,1", "6 finite"),
                                           ("constant:1,nan,0", "finite"),
                                           ("dryden:0,0,0,1,-1,1", ">= 0")])
def test_bad_wind_is_refused(text, message):
    with pytest.raises(ValueError, match=message):
        parse_wind(text)


def test_wind_specs():
    w = parse_wind("dryden:3,4,0,1,2,2")
    assert w.kind == "dryden" and w.mean == (3, 4, 0) and w.speed_bound == pytest.approx(14)
    assert parse_wind("constant:4.5,0,0").label == "constant:4.5,0,0"
    assert parse_wind("none").speed_bound == 0


def test_airframe_limits_from_thrust_hand_case():
    params = {"num_rotors": 4, "k_eta": 5e-6, "rotor_speed_max": 1000.0, "mass": 1.0,
              "c_Dx": 1e-2, "c_Dy": 1e-2}
    lim = airframe_limits(Airframe("x", params), wind_mps=3.0, v_xy=7.0)
    assert lim["max_thrust_n"] == pytest.approx(20.0)
    assert lim["a_up"] == pytest.approx(0.8 * 20 - 9.81)
    assert lim["a_xy"] == pytest.approx(np.sqrt(16 ** 2 - 9.81 ** 2) - 0.01 * 100)


def test_verify_without_rotorpy_says_how_to_install(monkeypatch, tmp_path, capsys):
    import importlib.util

    from planner.verify.cli import main

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name in ("rotorpy", "torch") else real(name, *a))
    assert main(["--plan", str(tmp_path / "m.json"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install" in err[0] and "[dynamics]" in err[0]


def test_reference_of_a_mission_and_its_flat_outputs(tmp_path):
    from planner.layouts.base import Method
    from planner.layouts.build import build_layout
    from planner.mission import launch_pads, make_mission, parse_launch
    from planner.model.scenario import Scenario
    from planner.model.vehicle import BUILTIN
    from planner.plans import make_plan
    from planner.verify.engine import reference_at
    from planner.verify.reference import load_reference

    sc = Scenario(vehicle=BUILTIN["px4-multicopter"])
    plan = make_plan(sc, build_layout(sc, Method.HEX, 3, sigma=5.0, seed=0), sigma=5.0, seed=0)
    pads, spacing = launch_pads(parse_launch("grid"), sc, 3)
    mission = make_mission(plan, pads, hold_s=1.0, pad_spacing_m=spacing, launch="grid")
    mission.save(tmp_path / "m.json")
    ref = load_reference(str(tmp_path / "m.json"), reference="planned")
    tr = mission.timed_reference()
    np.testing.assert_array_equal(ref.positions, tr.positions)
    assert ref.windows["transit"][1] == ref.windows["hold"][0]  # contiguous phases
    np.testing.assert_allclose(ref.slots, mission.slots)
    # the flat outputs on a finer clock: the samples themselves, at rest at both ends
    times = np.arange(int(round(ref.t[-1] / 0.02)) + 1) * 0.02
    p, v, a = reference_at(ref, times)
    np.testing.assert_allclose(p[::5], ref.positions, atol=1e-9)
    assert np.abs(v[0]).max() == 0 and np.abs(v[-1]).max() == 0
    # velocity feed-forward: the central difference of the samples
    k = ref.windows["transit"][0] + 20
    np.testing.assert_allclose(v[5 * k], (ref.positions[k + 1] - ref.positions[k - 1])
                               / (2 * ref.dt), atol=1e-9)
    with pytest.raises(ValueError, match="--plan .*not a saved mission"):
        plan.save(tmp_path / "plain.json")
        load_reference(str(tmp_path / "plain.json"))


def _synthetic_reference(k_transit: int = 40, cut: int | None = None):
    from planner.model.vehicle import BUILTIN
    from planner.verify.reference import Reference

    dt, n = 0.1, 3
    pads = np.array([[0.0, 0, 0], [4, 0, 0], [8, 0, 0]])
    slots = pads + [0, 20, 5]
    beta = np.concatenate([np.linspace(0, 1, k_transit + 1), np.ones(20)])
    pos = pads[None] + beta[:, None, None] * (slots - pads)[None]
    phase = np.r_[np.zeros(k_transit, int), np.ones(21, int)]
    windows = {"transit": (0, k_transit), "hold": (k_transit, k_transit + 20)}
    t = np.arange(len(pos)) * dt
    if cut is not None:
        pos, phase, t = pos[:cut + 1], phase[:cut + 1], t[:cut + 1]
        windows = {"transit": (0, min(cut, k_transit))}
    return Reference(t, pos, phase, ("transit", "hold"), windows, slots, k_transit * dt,
                     50.0, 2.0, dt, BUILTIN["px4-multicopter"], "synthetic", 0.1), n


def test_measure_trial_on_a_shifted_flight():
    import warnings

    from planner.verify.measure import measure_trial

    ref, n = _synthetic_reference()
    t = np.arange(int(round(ref.t[-1] / 0.05)) + 1) * 0.05
    flown = ref.at(t) + np.array([0.03, -0.04, 0.02])  # every UAV off by 5 cm across, 2 up
    doc, series, per_step = measure_trial(ref, t, flown, ref.margin_m)
    assert doc["tracking"]["horizontal_max_m"] == pytest.approx(0.05)
    assert doc["tracking"]["vertical_max_m"] == pytest.approx(0.02)
    assert doc["tracking"]["within_margin"]  # 0.054 m of 3-D error within E = 0.1 m
    assert doc["separation"]["min_m"] == pytest.approx(4.0)  # a rigid shift keeps distances
    assert doc["separation"]["pairs_below_d_safe"] == 0
    arr = doc["arrival"]
    assert arr["not_arrived"] == 0 and arr["barrier_before_threat"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cut, _ = _synthetic_reference(cut=20)  # cut short in transit: nobody arrived
        tc = np.arange(int(round(cut.t[-1] / 0.05)) + 1) * 0.05
        doc, _, _ = measure_trial(cut, tc, cut.at(tc), None)
    assert doc["arrival"]["not_arrived"] == n and doc["arrival"]["arrival_late_s"] is None
