"""The tracking margin E of the certificate (planner.model.margin, docs/model.md §3.7).

With E > 0 the simulated flight keeps d_safe + 2E between every pair in continuous time and
ground_clearance + E above the ground (recomputed here from the trajectories, not read from
the executor); every trajectory moved by any offsets of norm <= E (the worst one, and random
ones) still keeps d_safe; E = 0 is the unmargined flight exactly; a bad E is refused naming
the parameter; the CLI options reach the scenario, the plan and the mission.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from planner.executor.engine import run
from planner.flight import fly_plan
from planner.layouts.base import Method
from planner.layouts.build import build_layout
from planner.mission import fly_mission, launch_pads, make_mission, parse_launch
from planner.mission.fly import phase_scenario
from planner.mission.pads import least_spacing
from planner.model.margin import SLOT_SLACK_M, pad_contact_scenario
from planner.model.rng import trial_rngs
from planner.model.scenario import Scenario
from planner.model.vehicle import BUILTIN, VehicleProfile, profile_from_dict
from planner.plans import make_plan

#: a small start box just behind the barrier: UAVs converge and meet (the filter works)
BOX = dict(start_low=(-10.0, -10.0, 2.0), start_high=(10.0, 10.0, 12.0))
E = 0.9  # [m] the largest margin the default slots (2 R_s = 4 m, d_safe = 2 m) leave, less 0.1


def closest_points(tr: np.ndarray):
    """Per step and pair of a trajectory ``(K + 1, n, 3)`` (straight lines at constant speed
    within a step): the least distance and the offset ``r = p_i - p_j`` where it is reached,
    ``(K, P)`` and ``(K, P, 3)``; and the pair indices."""
    n = tr.shape[1]
    i, j = np.triu_indices(n, 1)
    r0 = tr[:-1, i] - tr[:-1, j]
    dr = (tr[1:, i] - tr[1:, j]) - r0
    dd = np.einsum("tpk,tpk->tp", dr, dr)
    s = np.where(dd > 0, np.clip(-np.einsum("tpk,tpk->tp", r0, dr)
                                 / np.where(dd > 0, dd, 1.0), 0.0, 1.0), 0.0)
    r = r0 + s[..., None] * dr
    return np.linalg.norm(r, axis=-1), r, (i, j)


def continuous_min(tr: np.ndarray) -> float:
    return float(closest_points(tr)[0].min())


def adversarial_min(tr: np.ndarray, e: float) -> float:
    """The least pair distance of the trajectory when every UAV may stray from it by any
    offset of norm <= ``e`` at every instant: at each pair's closest instant of each step the
    adversary pushes the two toward each other along their offset, ``e`` each (no offsets of
    norm <= e bring them closer: |r + e_i - e_j| >= |r| - 2e)."""
    d, r, _ = closest_points(tr)
    u = r / np.maximum(d, 1e-300)[..., None]
    pushed = r - 2.0 * e * u  # (p_i - e u) - (p_j + e u)
    return float(np.linalg.norm(pushed, axis=-1).min())


def random_offsets_min(tr: np.ndarray, e: float, rng: np.random.Generator,
                       substeps: int = 4) -> float:
    """The least pair distance over a fine time grid (``substeps`` per step) when every UAV
    is moved by its own random offset of norm <= ``e`` at every grid time (half of them on
    the sphere of radius ``e``)."""
    s = np.linspace(0.0, 1.0, substeps, endpoint=False)
    fine = (tr[:-1, None] + s[None, :, None, None] * np.diff(tr, axis=0)[:, None])
    fine = np.concatenate([fine.reshape(-1, *tr.shape[1:]), tr[-1:]])
    off = rng.standard_normal(fine.shape)
    off /= np.linalg.norm(off, axis=-1, keepdims=True)
    radius = np.where(rng.random(fine.shape[:2]) < 0.5, 1.0, rng.random(fine.shape[:2]))
    moved = fine + e * radius[..., None] * off
    i, j = np.triu_indices(tr.shape[1], 1)
    return float(np.linalg.norm(moved[:, i] - moved[:, j], axis=-1).min())


def _planned(e, seed=3):
    sc = Scenario(**BOX, tracking_margin=e)
    layout = build_layout(sc, "hex", 12)
    res, _ = fly_plan(sc, layout.slots_world, trial_rngs(seed, 12, 2), record=True)
    return sc, res


@pytest.fixture(scope="module")
def planned():
    return {e: _planned(e) for e in (0.0, E)}


@pytest.fixture(scope="module")
def hybrid():
    """The hybrid law in the two-phase mode, numpy stages and compiled kernel."""
    out = {}
    for e in (0.0, E):
        sc = Scenario(**BOX, tracking_margin=e)
        out[e] = {k: run(sc, 12, trial_rngs(5, 12, 2), record=True, horizon_s=25.0,
                         kernel=k, safety_filter=True) for k in ("numpy", "numba")}
    return out


# ------------------------------------------------------------- the certificate with E > 0
def test_planned_flight_keeps_d_safe_plus_2e_in_continuous_time(planned):
    sc, res = planned[E]
    assert sc.separation == pytest.approx(2.0 + 2 * E)
    for b in range(2):
        tr = res.trajectory[:, b]
        assert continuous_min(tr) >= sc.separation
        assert tr[..., 2].min() >= sc.clearance
    assert np.all(res.hover_step[0] >= 0)  # the barrier is still built
    assert np.all(res.violations == 0)
    # the margin is what keeps it: without it the same flight comes closer than 2 + 2E
    _, bare = planned[0.0]
    assert min(continuous_min(bare.trajectory[:, b]) for b in range(2)) < sc.separation
    assert np.all(res.filter_brakes > 0)


@pytest.mark.parametrize("kernel", ["numpy", "numba"])
def test_hybrid_flight_keeps_the_margins_on_both_kernels(hybrid, kernel):
    sc = Scenario(**BOX, tracking_margin=E)
    res = hybrid[E][kernel]
    for b in range(2):
        tr = res.trajectory[:, b]
        assert continuous_min(tr) >= sc.separation
        assert tr[..., 2].min() >= sc.clearance  # ground_clearance + E
    assert np.all(res.violations == 0) and np.all(res.ground_contacts == 0)
    bare = hybrid[0.0][kernel]
    assert min(continuous_min(bare.trajectory[:, b]) for b in range(2)) < sc.separation
    assert bare.trajectory[..., 2].min() < E  # the unmargined flight dives below E


def test_any_offset_within_e_keeps_d_safe(planned, hybrid):
    rng = np.random.default_rng(21)
    flights = [planned[E][1].trajectory, hybrid[E]["numpy"].trajectory,
               hybrid[E]["numba"].trajectory]
    for traj in flights:
        for b in range(traj.shape[1]):
            tr = traj[:, b]
            assert adversarial_min(tr, E) >= 2.0 - 1e-9
            assert random_offsets_min(tr, E, rng) >= 2.0 - 1e-9
            assert tr[..., 2].min() - E >= 0.0  # and no offset within E reaches the ground
    # the test can fail: the unmargined flight, moved by the same offsets, breaks d_safe
    bare = planned[0.0][1].trajectory
    assert min(adversarial_min(bare[:, b], E) for b in range(2)) < 2.0


# ------------------------------------------------------------------------------ E = 0
def test_zero_margin_is_the_unmargined_flight_bit_for_bit():
    base = Scenario(**BOX)
    assert base.separation == base.safe_distance and base.clearance == base.ground_clearance
    zero = Scenario(**BOX, tracking_margin=0.0)
    prof = profile_from_dict({"name": "px4-multicopter", "tracking_margin": 0.0})
    assert prof == BUILTIN["px4-multicopter"]  # its default reads back unmodified
    runs = [run(sc, 10, trial_rngs(7, 10, 2), record=True, horizon_s=15.0, kernel=k,
                safety_filter=True) for sc in (base, zero) for k in ("numpy", "numba")]
    for a, b in ((runs[0], runs[2]), (runs[1], runs[3])):
        assert np.array_equal(a.trajectory, b.trajectory)
        assert np.array_equal(a.min_pair_distance, b.min_pair_distance)
        assert np.array_equal(a.filter_brakes, b.filter_brakes)
    # the default scenario's documents do not grow a key
    assert "tracking_margin" not in Scenario().fields_dict()
    assert "tracking_margin" not in Scenario().to_dict()
    assert Scenario().start_box()[0].tolist() == list(Scenario().start_low)


def test_the_profile_default_is_the_margin_and_the_scenario_overrides_it():
    prof = VehicleProfile("mine", 10, 2, 1, 3, 2, 2, tracking_margin=0.4)
    sc = Scenario(vehicle=prof)
    assert sc.effective_margin == 0.4 and sc.separation == pytest.approx(2.8)
    assert sc.start_separation == pytest.approx(2.8)  # sampled starts are d_safe + 2E apart
    over = sc.replace(tracking_margin=0.1)
    assert over.effective_margin == 0.1 and over.start_separation == pytest.approx(2.2)
    assert Scenario.from_dict(json.loads(json.dumps(over.to_dict()))) == over
    assert Scenario.from_dict(json.loads(json.dumps(sc.to_dict()))).effective_margin == 0.4
    # a start separation given explicitly stays what it was
    assert Scenario(start_separation=0.0).replace(tracking_margin=0.5).start_separation == 0.0
    # every built-in defaults to E = 0 (docs/model.md §3.7: no measured margin is yet one the
    # vehicle keeps flying the plan made with it)
    assert all(p.tracking_margin == 0.0 for p in BUILTIN.values())
    # a [vehicle] table sets it: a built-in with a measured margin reads back as modified
    px4 = profile_from_dict({"name": "px4-multicopter", "tracking_margin": 0.3})
    assert px4.name == "px4-multicopter (modified)" and px4.tracking_margin == 0.3
    assert profile_from_dict(json.loads(json.dumps(px4.to_dict()))) == px4
    assert Scenario(vehicle=px4).separation == pytest.approx(2.6)


# ---------------------------------------------------------------------------- refused
@pytest.mark.parametrize("bad", [-0.1, math.nan, math.inf, "0.5", True])
def test_bad_margin_is_refused_naming_the_parameter(bad):
    with pytest.raises(ValueError, match="tracking_margin"):
        Scenario(tracking_margin=bad)
    with pytest.raises(ValueError, match="vehicle.tracking_margin"):
        VehicleProfile("mine", 10, 2, 1, 3, 2, 2, tracking_margin=bad)


def test_a_margin_the_slots_cannot_hold_is_refused():
    most = (4.0 - 2.0 - SLOT_SLACK_M) / 2
    Scenario(tracking_margin=most)  # fits
    with pytest.raises(ValueError, match=r"tracking_margin E = 1 m.*2 R_s = 4 m"):
        Scenario(tracking_margin=1.0)
    Scenario(tracking_margin=1.5, safety_radius=2.6, min_altitude=2.0)  # larger disks: room
    with pytest.raises(ValueError, match="tracking_margin.*min_altitude"):
        Scenario(tracking_margin=0.5, min_altitude=0.2)
    with pytest.raises(ValueError, match="tracking_margin.*start_high"):
        Scenario(tracking_margin=0.5, start_high=(50.0, 50.0, 0.3), min_altitude=0.6)
    prof = VehicleProfile("wide", 10, 2, 1, 3, 2, 2, tracking_margin=1.2)
    with pytest.raises(ValueError, match="tracking_margin \\(vehicle 'wide'"):
        Scenario(vehicle=prof)


# ---------------------------------------------------------------------------- missions
def test_mission_keeps_d_safe_plus_2e_and_lands_on_its_pads():
    sc = Scenario(vehicle=BUILTIN["px4-multicopter"], tracking_margin=0.45)
    plan = make_plan(sc, build_layout(sc, Method.HEX, 9, sigma=5.0, seed=0), sigma=5.0, seed=0)
    pads, spacing = launch_pads(parse_launch("grid"), sc, 9)
    assert least_spacing(sc) == pytest.approx(2.9 + 2e-6)
    mission = make_mission(plan, pads, hold_s=0.0, pad_spacing_m=spacing, launch="grid")
    result = fly_mission(mission)
    tr = result.trajectory
    assert continuous_min(tr) >= sc.separation
    assert adversarial_min(tr, 0.45) >= 2.0 - 1e-9
    assert all(p.settled and p.violations == 0 for p in result.phases)
    np.testing.assert_allclose(tr[-1], pads, atol=1e-9)
    # off the ground (transit, hold, return) the flight keeps ground_clearance + E
    for p in result.phases:
        if p.name in ("transit", "hold", "return"):
            assert tr[p.start_step:p.end_step + 1, :, 2].min() >= sc.clearance
    # takeoff and landing leave and meet the ground on purpose: the pair margin, no ground one
    ground = phase_scenario(mission, "takeoff")
    assert ground.separation == sc.separation and ground.clearance == 0.0
    assert phase_scenario(mission, "transit") is sc
    assert pad_contact_scenario(Scenario()) == Scenario()
    with pytest.raises(ValueError, match="d_safe \\+ 2E = 2.9"):
        launch_pads(parse_launch("grid:2.5"), sc, 9)


# --------------------------------------------------------------------------------- CLI
def test_cli_flags(tmp_path, capsys):
    from planner import simulate, solve

    out = tmp_path / "sim.json"
    assert simulate.main(["--n", "6", "--trials", "1", "--horizon", "5",
                          "--tracking-margin", "0.5", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["scenario"]["tracking_margin"] == 0.5
    assert doc["tracking_margin_m"] == 0.5 and doc["separation_m"] == 3.0
    plan = tmp_path / "plan.json"
    assert solve.main(["--n", "7", "--method", "hex", "--tracking-margin", "0.3",
                       "--save-plan", str(plan)]) == 0
    assert json.loads(plan.read_text())["scenario"]["tracking_margin"] == 0.3
    # a plan flown with another margin
    out2 = tmp_path / "plan_sim.json"
    assert simulate.main(["--plan", str(plan), "--trials", "1", "--horizon", "5",
                          "--tracking-margin", "0.6", "--json", str(out2)]) == 0
    assert json.loads(out2.read_text())["scenario"]["tracking_margin"] == 0.6
    capsys.readouterr()
    for argv, what in ((["--tracking-margin", "-1"], "--tracking-margin"),
                       (["--tracking-margin", "nan"], "--tracking-margin"),
                       (["--tracking-margin", "1.5"], "--tracking-margin: tracking_margin E")):
        for main in (simulate.main, solve.main):
            assert main(["--n", "5"] + argv) == 2
            err = capsys.readouterr().err.strip().splitlines()
            assert len(err) == 1 and err[0].startswith("error:") and what in err[0], err


def test_validation_report_checks_the_flight_against_the_margined_distances(planned):
    from planner.export.report import validate_flight

    sc, res = planned[E]
    lim = validate_flight(res).limits
    assert lim["d_safe_m"] == sc.separation and lim["ground_clearance_m"] == sc.clearance
    assert lim["tracking_margin_m"] == E
    assert validate_flight(res).min_separation >= lim["d_safe_m"]
    bare = validate_flight(planned[0.0][1]).limits
    assert bare["d_safe_m"] == 2.0 and "tracking_margin_m" not in bare


def test_mission_cli_carries_the_margin_into_the_flight_and_the_export(tmp_path, capsys):
    from planner import simulate, solve
    from planner.export.timeline import mission_timeline
    from planner.mission.mission import Mission

    path = tmp_path / "mission.json"
    assert solve.main(["--n", "9", "--method", "hex", "--vehicle", "px4-multicopter",
                       "--launch", "grid", "--tracking-margin", "0.45",
                       "--save-plan", str(path)]) == 0
    mission = Mission.load(path)
    assert mission.scenario.separation == pytest.approx(2.9)
    out = tmp_path / "flown.json"
    assert simulate.main(["--plan", str(path), "--json", str(out)]) == 0
    flown = json.loads(out.read_text())["mission"]["flown"]
    assert flown["min_separation_m"] >= 2.9 and flown["violations"] == 0
    # the export checks its timeline against the margined distance
    assert mission_timeline(fly_mission(mission)).d_safe == mission.scenario.separation
    capsys.readouterr()
    assert simulate.main(["--plan", str(path), "--tracking-margin", "0.2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--tracking-margin" in err[0]


@pytest.mark.parametrize("kernel", ["numpy", "numba"])
def test_plain_python_loop_reference_flies_the_margin_as_the_engine(kernel):
    """The bench's loop reference (analysis.loop_reference) reads the same margined
    distances: with E = 0.9 m it follows the engine through the filter's brakes."""
    from analysis.loop_reference import run_loop

    sc = Scenario(start_low=(168.0, 58.0, 5.0), start_high=(178.0, 68.0, 13.0),
                  tracking_margin=E)
    eng = run(sc, 8, trial_rngs(0, 8, 1), horizon_s=200 * sc.dt, stop_when_settled=False,
              safety_filter=True, kernel=kernel)
    loop = run_loop(sc, 8, trial_rngs(0, 8, 1)[0], steps=200, safety_filter=True)
    np.testing.assert_allclose(loop.final_pos, eng.final_pos[0], rtol=0, atol=1e-9)
    assert loop.filter_brakes == eng.filter_brakes[0] > 0
    assert (loop.violations, loop.ground_contacts) == (eng.violations[0],
                                                       eng.ground_contacts[0])
    assert loop.min_pair_distance == pytest.approx(eng.min_pair_distance[0], abs=1e-9)
    assert eng.min_pair_distance[0] >= sc.separation


def test_sparse_pairs_fly_the_margin_as_the_dense_ones():
    """The k-d-tree pair path (its filter and tally radii follow d_safe + 2E) gives the
    dense path's flight."""
    sc = Scenario(**BOX, tracking_margin=E)
    runs = [run(sc, 12, trial_rngs(5, 12, 1), record=True, horizon_s=15.0, kernel="numpy",
                safety_filter=True, pairs=p) for p in ("dense", "sparse")]
    # the two sum in different orders; the hybrid's interactions then amplify the last bits
    # (1e-14 to 1e-4 over 150 steps), so the flights agree closely early, and the decisions
    # (the filter's brakes) and the certificate agree throughout
    np.testing.assert_allclose(runs[1].trajectory[:40], runs[0].trajectory[:40], rtol=0,
                               atol=1e-9)
    assert runs[1].filter_brakes[0] == runs[0].filter_brakes[0] > 0
    for r in runs:
        assert continuous_min(r.trajectory[:, 0]) >= sc.separation
