"""UAV loss and re-planning (planner/faults.py, docs/model.md §10)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from planner.faults import (LossModel, choose_lost, parse_loss, replan_slots,
                            stay_assignment)
from planner.layouts.lattice import hex_layout
from planner.model.geometry import min_pair_distance
from planner.model.scenario import Scenario


@pytest.mark.parametrize("text, expected", [
    ("4@22", LossModel(22.0, count=4)),
    (" 1 @ 0 ", LossModel(0.0, count=1)),
    ("#0,3@10.5", LossModel(10.5, uavs=(0, 3))),
    ("10%@5", LossModel(5.0, rate=0.1)),
])
def test_parse_loss(text, expected):
    assert parse_loss(text) == expected


@pytest.mark.parametrize("text", ["4", "4@", "@3", "x@3", "4@-1", "4@nan", "1.5@3", "0@3",
                                  "#@3", "#1,1@3", "#-1@3", "150%@2", "4@3@5", "-2@3"])
def test_bad_loss_names_the_option(text):
    with pytest.raises(ValueError, match="--lose"):
        parse_loss(text)


def test_loss_must_leave_a_survivor():
    with pytest.raises(ValueError, match="below n = 5"):
        LossModel(1.0, count=5).check_against(5)
    with pytest.raises(ValueError, match="index 7"):
        LossModel(1.0, uavs=(7,)).check_against(5)


def test_choose_lost_counts_and_determinism():
    loss = LossModel(3.0, count=4)
    a = choose_lost(loss, 20, 50, np.random.default_rng(1))
    b = choose_lost(loss, 20, 50, np.random.default_rng(1))
    assert np.array_equal(a, b)
    assert (a.sum(axis=1) == 4).all()
    assert len({tuple(np.flatnonzero(r)) for r in a}) > 40  # draws differ between trials
    named = choose_lost(LossModel(3.0, uavs=(2, 5)), 8, 3, np.random.default_rng(0))
    assert (named.sum(axis=1) == 2).all() and named[:, [2, 5]].all()


def test_rate_loss_is_a_bernoulli_draw_and_spares_one():
    lost = choose_lost(LossModel(0.0, rate=0.3), 40, 500, np.random.default_rng(2))
    assert abs(lost.mean() - 0.3) < 0.01  # 20000 draws: 4.5 standard errors is 0.0146
    everyone = choose_lost(LossModel(0.0, rate=0.999), 3, 200, np.random.default_rng(3))
    assert (everyone.sum(axis=1) <= 2).all()


def test_stay_assignment_moves_the_fewest_then_the_least():
    """Against brute force over every permutation: the fewest survivors off a slot, then the
    least sum of squares among those assignments."""
    rng = np.random.default_rng(4)
    for _ in range(30):
        q = rng.uniform(-10, 10, (6, 3))
        p = q[rng.permutation(6)].copy()
        moved = rng.random(6) < 0.5
        p[moved] += rng.normal(0, 3, (int(moved.sum()), 3))
        got = stay_assignment(p, q)
        def key(perm):
            d = np.linalg.norm(p - q[list(perm)], axis=1)
            return (int((d > 1e-6).sum()), float((d ** 2).sum()))
        best = min(itertools.permutations(range(6)), key=key)
        assert key(tuple(got)) == pytest.approx(key(best))


def test_replan_gives_a_disjoint_barrier_of_the_survivors():
    sc = Scenario()
    lay = hex_layout(sc, 20)
    for m in (19, 16, 10, 1):
        slots, how = replan_slots(sc, lay, m)
        assert len(slots) == m and how in ("subset", "fresh")
        if m > 1:
            assert min_pair_distance(slots) >= 2 * sc.safety_radius * (1 - 1e-9)
        # on the plane through T1
        assert np.allclose(sc.plane_offset(slots), 0.0, atol=1e-9)
    with pytest.raises(ValueError, match="survivors"):
        replan_slots(sc, lay, 21)


def _check_reformed(res, sc, m):
    from planner.executor.state import Status

    last = res.after
    assert res.goals.shape[1] == m
    # every survivor ends at rest, exactly on its slot, hovering
    assert (last.status == Status.HOVERING).all()
    assert np.abs(last.final_vel).max() == 0.0
    assert np.linalg.norm(last.final_pos - res.goals, axis=-1).max() < 1e-9
    # the slots form an m-disk barrier: disjoint disks on the plane through T1
    for g in res.goals:
        assert len(g) == m
        assert min_pair_distance(g) >= 2 * sc.safety_radius * (1 - 1e-9)
        assert np.abs(sc.plane_offset(g)).max() < 1e-9
    runs = [res.before] + ([res.stop] if res.stop is not None else []) + list(res.legs)
    for r in runs:  # no collision, no violation, within the limits, on every leg
        assert r.collisions.sum() == 0 and r.violations.sum() == 0
        assert r.max_speed_mps.max() <= sc.v_max * (1 + 1e-9)
        assert r.max_accel_mps2.max() <= sc.a_max * (1 + 1e-9)
        assert r.min_altitude_m.min() >= sc.ground_clearance - 1e-9


@pytest.mark.parametrize("when", [22.0, 50.0])
def test_four_of_twenty_lost_reform_a_sixteen_disk_barrier(when):
    """The reference case: 4 of 20 lost at t = 22 s (all hover by then) and just before the
    threat arrives (t_arrive = 50.4 s), 50 trials."""
    from planner.faults import fly_with_loss
    from planner.model.rng import trial_rngs

    sc = Scenario()
    assert when < sc.t_arrive
    res = fly_with_loss(sc, hex_layout(sc, 20), trial_rngs(0, 20, 50),
                        LossModel(when, count=4), loss_rng=np.random.default_rng(12))
    _check_reformed(res, sc, 16)
    assert (res.lost.sum(axis=1) == 4).all()
    assert (res.moved <= 4).all()  # the 16 inner slots keep their UAVs; at most 4 move
    arrival = res.at_arrival(5.0)
    assert (arrival["coverage_pct"] <= arrival["coverage_bound_pct"] + 1e-9).all()
    assert (arrival["capture"] <= arrival["capture_bound"] + 1e-12).all()


@pytest.mark.parametrize("when, lost", [(5.0, 4), (12.0, 8)])
def test_loss_in_transit_brakes_then_reforms(when, lost):
    """Lost while the swarm still flies: the survivors brake to rest within a_max (simulated
    and audited), then re-form; the braking takes ceil(v / (a_max dt)) steps."""
    from planner.faults import fly_with_loss
    from planner.model.rng import trial_rngs

    sc = Scenario()
    res = fly_with_loss(sc, hex_layout(sc, 20), trial_rngs(1, 20, 12),
                        LossModel(when, count=lost), loss_rng=np.random.default_rng(5))
    assert res.stop is not None
    speeds = np.linalg.norm(np.take_along_axis(res.before.final_vel, res.survivors[..., None],
                                               axis=1), axis=-1)
    assert res.stop.steps == int(np.ceil(speeds.max() / (sc.a_max * sc.dt) - 1e-12))
    assert np.abs(res.stop.final_vel).max() == 0.0
    _check_reformed(res, sc, 20 - lost)
    assert np.isfinite(res.settled_s()).all()


def test_brake_to_rest_is_in_line_at_a_max():
    from planner.faults import brake_to_rest

    sc = Scenario()
    pos = np.array([[[0.0, 0.0, 30.0], [50.0, 0.0, 30.0]]])
    vel = np.array([[[15.0, 0.0, 0.0], [0.0, -3.0, 4.0]]])
    res = brake_to_rest(sc, pos, vel)
    # in line: each UAV stops on its own velocity's line, after the discrete braking distance
    # dt * sum_k max(|v| - k a dt, 0)
    for i, v in enumerate(vel[0]):
        s = np.linalg.norm(v)
        k = np.arange(1, int(np.ceil(s / (sc.a_max * sc.dt))) + 1)
        dist = sc.dt * np.maximum(s - k * sc.a_max * sc.dt, 0).sum()
        assert np.allclose(res.final_pos[0, i], pos[0, i] + dist * v / s, atol=1e-12)
    assert res.max_accel_mps2.max() <= sc.a_max * (1 + 1e-12)
    assert res.collisions.sum() == 0


def test_simulate_lose_cli(capsys):
    """`planner.simulate --lose`: the survivors' barrier at arrival, as JSON; every survivor
    deployed for a loss at 22 s, coverage at its bound, no collision."""
    import json

    from planner.simulate import main

    assert main(["--lose", "4@22", "--algorithm", "planned-hex", "--n", "20", "--trials", "4",
                 "--json", "-"]) == 0
    doc = json.loads(capsys.readouterr().out)
    m = doc["metrics"]
    assert m["survivors"]["mean"] == 16 and m["deployed_at_arrival"]["mean"] == 16
    assert m["coverage_at_arrival_pct"]["mean"] == pytest.approx(m["coverage_bound_pct"]["mean"])
    assert m["collisions"]["mean"] == 0 and m["violations"]["mean"] == 0


@pytest.mark.parametrize("argv, needle", [
    (["--lose", "4@22", "--algorithm", "hybrid"], "--lose re-plans a planned flight"),
    (["--lose", "20@3", "--algorithm", "planned-hex", "--n", "20"], "--lose"),
    (["--lose", "2@3", "--algorithm", "planned-hex", "--plot", "x.png"], "--plot"),
    (["--lose", "nonsense"], "--lose"),
    (["--lose", "2@51", "--algorithm", "planned-hex"], "--lose"),
    (["--sigma", "3"], "--sigma"),
])
def test_simulate_lose_bad_input(argv, needle, capsys, tmp_path, monkeypatch):
    from planner.simulate import main

    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]


@pytest.mark.parametrize("argv, option", [
    (["--lost", "20", "--n", "20"], "--lost"),
    (["--lost", "0"], "--lost"),
    (["--times", "-1"], "--times"),
    (["--times", "nan"], "--times"),
    (["--times", "10,60"], "--times"),
    (["--trials", "0"], "--trials"),
    (["--sigma", "0"], "--sigma"),
])
def test_faults_study_bad_input(argv, option, capsys, tmp_path):
    from analysis.faults_study import main

    assert main(argv + ["--out", str(tmp_path / "o"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and option in err[0]


def test_faults_study_agrees_with_simulate_lose(capsys):
    """One cell through both entry points (the same loss stream, so the same UAVs lost):
    the same numbers; and coverage is the deployed disks' area over the survivors' Voronoi
    reference, m 2 sqrt(3) R_s^2 (computed here, not by the code under test)."""
    import json

    from analysis.faults_study import study
    from planner.simulate import main

    sc = Scenario()
    row = study(sc, 12, [3], [25.0, 47.0], trials=3, seed=4).iloc[1]
    assert main(["--lose", "3@47", "--algorithm", "planned-hex", "--n", "12", "--trials", "3",
                 "--seed", "4", "--json", "-"]) == 0
    m = json.loads(capsys.readouterr().out)["metrics"]
    assert row["coverage_at_arrival_pct"] == pytest.approx(m["coverage_at_arrival_pct"]["mean"])
    assert row["capture_at_arrival"] == pytest.approx(m["capture_at_arrival"]["mean"])
    assert row["moved"] == pytest.approx(m["moved"]["mean"])
    r = sc.safety_radius
    expected = 100 * row["deployed_at_arrival"] * np.pi * r**2 / (9 * 2 * np.sqrt(3) * r**2)
    assert row["coverage_at_arrival_pct"] == pytest.approx(expected)
    assert row["deployed_at_arrival"] < 9  # lost at 47 s: not all re-formed by 50.4 s
