"""verify --plan flies the flown mission (the certified flight behind the safety filter), the
same reference --export-dir reads from the export's timed CSVs; the tightest pairs it lists
against a brute-force pair-by-pair minimum."""

from __future__ import annotations

import itertools

import numpy as np
import pytest


def _mission(n: int = 3, margin: float | None = None):
    from planner.layouts.base import Method
    from planner.layouts.build import build_layout
    from planner.mission import launch_pads, make_mission, parse_launch
    from planner.model.scenario import Scenario
    from planner.model.vehicle import BUILTIN
    from planner.plans import make_plan

    sc = Scenario(vehicle=BUILTIN["px4-multicopter"], tracking_margin=margin)
    plan = make_plan(sc, build_layout(sc, Method.HEX, n, sigma=5.0, seed=0), sigma=5.0, seed=0)
    pads, spacing = launch_pads(parse_launch("grid"), sc, n)
    return make_mission(plan, pads, hold_s=1.0, pad_spacing_m=spacing, launch="grid")


@pytest.mark.parametrize("margin", [None, 0.2])
def test_plan_and_export_dir_fly_the_same_reference(tmp_path, margin):
    from planner.export.bundle import export_mission
    from planner.export.geo import parse_origin
    from planner.mission import fly_mission
    from planner.verify.reference import EXPORTED, FLOWN, load_reference

    mission = _mission(margin=margin)
    mission.save(tmp_path / "m.json")
    export_mission(fly_mission(mission), parse_origin("47.0,8.0,400"), tmp_path / "export")
    flown = load_reference(str(tmp_path / "m.json"))
    exported = load_reference(export_dir=str(tmp_path / "export"))
    assert flown.kind == FLOWN and exported.kind == EXPORTED
    assert flown.positions.shape == exported.positions.shape
    # the CSVs round positions to 1e-6 m and times to 1 ms
    np.testing.assert_allclose(exported.positions, flown.positions, rtol=0, atol=5.1e-7)
    np.testing.assert_allclose(exported.t, flown.t, rtol=0, atol=5.1e-4)
    assert flown.windows == exported.windows and flown.phase_names == exported.phase_names
    np.testing.assert_array_equal(flown.phase, exported.phase)
    # d_safe is the vehicle's, not the certified d_safe + 2E; the margin is the plan's
    assert flown.d_safe == exported.d_safe == mission.scenario.safe_distance
    assert flown.margin_m == pytest.approx(exported.margin_m) == mission.scenario.effective_margin
    assert margin is None or mission.scenario.effective_margin == margin  # None: px4's default
    assert flown.t_arrive_s == exported.t_arrive_s == mission.scenario.t_arrive
    np.testing.assert_allclose(exported.slots, flown.slots, atol=1e-3)


def test_flown_reference_is_not_the_planned_one(tmp_path):
    """The flown mission is the filter's flight (it brakes, waits and settles), not the
    planned straight legs: different lengths or positions, both from the pads to the pads."""
    from planner.verify.reference import PLANNED, load_reference

    mission = _mission()
    mission.save(tmp_path / "m.json")
    flown = load_reference(str(tmp_path / "m.json"))
    planned = load_reference(str(tmp_path / "m.json"), reference="planned")
    assert planned.kind == PLANNED
    k = min(len(flown.t), len(planned.t))
    assert len(flown.t) != len(planned.t) or np.abs(flown.positions[:k]
                                                    - planned.positions[:k]).max() > 1e-3
    for ref in (flown, planned):
        np.testing.assert_allclose(ref.positions[0], mission.pads, atol=1e-9)
        np.testing.assert_allclose(ref.positions[-1], mission.pads, atol=1e-3)
    with pytest.raises(ValueError, match="--reference"):
        load_reference(str(tmp_path / "m.json"), reference="straight")


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_tightest_pairs_equal_brute_force(seed):
    from planner.verify.metrics import TIGHT_REACH, segment_min_distance, separation

    rng = np.random.default_rng(seed)
    n, k, d_safe = 9, 120, 2.0
    start = rng.uniform(0, 9, size=(n, 3))
    traj = start[None] + np.cumsum(rng.normal(0, 0.15, size=(k + 1, n, 3)), axis=0)
    sep = separation(traj, d_safe, block=17, tight=6)
    brute = {}
    for i, j in itertools.combinations(range(n), 2):
        d = segment_min_distance(traj[:-1, i], traj[1:, i], traj[:-1, j], traj[1:, j])
        brute[(i, j)] = (float(d.min()), int(d.argmin()))
    order = sorted(brute, key=lambda q: brute[q][0])
    want = [q for q in order if brute[q][0] < TIGHT_REACH * d_safe][:6] or order[:1]
    got = sep["tightest"]
    assert [(i, j) for i, j, _, _ in got] == want
    for i, j, dist, step in got:
        assert dist == pytest.approx(brute[(i, j)][0], abs=1e-12)
        assert step == brute[(i, j)][1]
    assert got[0][2] == pytest.approx(sep["min_m"], abs=1e-12)


@pytest.mark.slow
def test_verify_plan_reports_the_flown_reference_and_where_it_was_tight(tmp_path):
    pytest.importorskip("rotorpy")
    pytest.importorskip("torch")
    import json

    from planner.verify.cli import main
    from planner.verify.metrics import segment_min_distance

    _mission(n=4).save(tmp_path / "m.json")
    out = tmp_path / "out"
    assert main(["--plan", str(tmp_path / "m.json"), "--out", str(out), "--sim-dt", "0.02",
                 "--wind", "constant:4.5,0,0", "--duration", "12"]) == 0
    doc = json.loads((out / "verify.json").read_text())
    report = (out / "report.md").read_text()
    assert doc["reference"].startswith("the flown mission") and doc["reference"] in report
    assert "## Where the margin was tight" in report
    data = np.load(out / "trajectories.npz")
    pos = data["positions"]
    tight = doc["trials_detail"][0]["separation"]["tight"]
    assert tight and tight[0]["min_m"] == pytest.approx(doc["worst"]["min_separation_m"])
    for row in tight:  # each listed distance recomputed pair by pair from the trajectories
        i, j = row["pair"]
        d = segment_min_distance(pos[:-1, i], pos[1:, i], pos[:-1, j], pos[1:, j])
        assert row["min_m"] == pytest.approx(float(d.min()), abs=1e-9)
        assert row["at_s"] == pytest.approx(float(data["t"][int(d.argmin())]))
        assert row["slack_m"] == pytest.approx(row["min_m"] - doc["d_safe_m"])
    # the reference's own least distance is the certified flight's (>= d_safe)
    assert doc["reference_separation"]["min_m"] >= doc["d_safe_m"]
    phases = doc["trials_detail"][0]["tracking"]["per_phase"]
    assert max(p["total_max_m"] for p in phases) == pytest.approx(doc["worst"]["total_max_m"])
