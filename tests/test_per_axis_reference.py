"""References and the rest-to-rest makespan bound under a per-axis vehicle profile
(planner/executor/scaling.py, planner/executor/reference.py, planner/bounds/per_axis.py,
planner/bounds/makespan.py: rest_makespan_profile)."""

import numpy as np
import pytest
from scipy.optimize import linprog

from planner.assign import min_sum_squares_assignment
from planner.bounds.makespan import rest_makespan, rest_makespan_for, rest_makespan_profile
from planner.bounds.per_axis import (rest_to_rest_steps_profile, stroke_distance,
                                     stroke_steps)
from planner.bounds.rest import rest_to_rest_distance, rest_to_rest_steps, rest_to_rest_time
from planner.executor.reference import (ACCEL_FRACTION, SPEED_FRACTION,
                                        straight_line_reference)
from planner.executor.scaling import s_curve
from planner.model.scenario import Scenario
from planner.model.vehicle import VehicleProfile, point_mass

DT = 0.1


def _profile(rng, jerk=False):
    v_xy, v_up, v_down = rng.uniform(3, 15), rng.uniform(1, 6), rng.uniform(0.5, 4)
    a_xy, a_up, a_down = rng.uniform(1, 8), rng.uniform(1, 6), rng.uniform(0.5, 5)
    return VehicleProfile("random", v_xy, v_up, v_down, a_xy, a_up, a_down,
                          jerk=float(rng.uniform(1, 20)) if jerk else None)


def _lines(rng, batch, n, spread=60.0):
    starts = rng.uniform(-spread, spread, (batch, n, 3)) + [0, 0, spread + 5]
    goals = rng.uniform(-spread, spread, (batch, n, 3)) + [0, 0, spread + 5]
    for b in range(batch):  # CAPT goals: the minimum-sum-of-squares assignment
        goals[b] = goals[b][min_sum_squares_assignment(starts[b], goals[b])]
    return starts, goals


def _differences(ref, extra=3):
    """Velocity, acceleration and jerk ``(batch, K + extra + 3, n, 3)`` by finite differences
    of the sampled positions only, at rest before the start (two samples of it)."""
    ks = range(int(ref.steps.max()) + extra + 1)
    pos = np.stack([ref.state(k * ref.dt)[0] for k in ks], axis=1)
    pos = np.concatenate([pos[:, :1], pos[:, :1], pos], axis=1)
    vel = np.diff(pos, axis=1) / ref.dt
    acc = np.diff(vel, axis=1) / ref.dt
    return vel, acc, np.diff(acc, axis=1) / ref.dt


def _assert_within(profile, vel, acc, jerk=None, speed=1.0, accel=1.0, rel=1e-9):
    xy = np.hypot(vel[..., 0], vel[..., 1])
    assert xy.max() <= speed * profile.v_xy * (1 + rel)
    assert vel[..., 2].max() <= speed * profile.v_up * (1 + rel)
    assert -vel[..., 2].min() <= speed * profile.v_down * (1 + rel)
    assert np.hypot(acc[..., 0], acc[..., 1]).max() <= accel * profile.a_xy * (1 + rel)
    assert acc[..., 2].max() <= accel * profile.a_up * (1 + rel)
    assert -acc[..., 2].min() <= accel * profile.a_down * (1 + rel)
    if jerk is not None:
        assert np.linalg.norm(jerk, axis=-1).max() <= profile.jerk * (1 + 1e-6)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("with_jerk", [False, True])
@pytest.mark.parametrize("fractions", [(SPEED_FRACTION, ACCEL_FRACTION), (1.0, 1.0)])
def test_reference_within_every_per_axis_limit(seed, with_jerk, fractions):
    rng = np.random.default_rng(seed)
    prof = _profile(rng, with_jerk)
    starts, goals = _lines(rng, 3, 12)
    ref = straight_line_reference(Scenario(vehicle=prof), starts, goals,
                                  speed_fraction=fractions[0], accel_fraction=fractions[1])
    vel, acc, jerk = _differences(ref)
    _assert_within(prof, vel, acc, jerk if with_jerk else None, *fractions)
    # the executor's integrator: each step moves by its velocity (the reference's own)
    for k in (1, 5, int(ref.steps.min())):
        p1, v1 = ref.state(k * DT)
        p0, _ = ref.state((k - 1) * DT)
        np.testing.assert_allclose(p1 - p0, v1 * DT, atol=1e-9)
    # the binding limit is used: some line of each trial comes near its speed or acceleration
    ratio = np.maximum.reduce([
        np.hypot(vel[..., 0], vel[..., 1]) / prof.v_xy, vel[..., 2] / prof.v_up,
        -vel[..., 2] / prof.v_down]).max(axis=(1, 2)) / fractions[0]
    aratio = np.maximum.reduce([
        np.hypot(acc[..., 0], acc[..., 1]) / prof.a_xy, acc[..., 2] / prof.a_up,
        -acc[..., 2] / prof.a_down]).max(axis=(1, 2)) / fractions[1]
    assert np.all(np.maximum(ratio, aratio) > 0.9)


@pytest.mark.parametrize("with_jerk", [False, True])
def test_reference_synchronised_arrival_and_shared_scaling(with_jerk):
    rng = np.random.default_rng(11)
    prof = _profile(rng, with_jerk)
    starts, goals = _lines(rng, 4, 9)
    ref = straight_line_reference(Scenario(vehicle=prof), starts, goals)
    lines = goals - starts
    for b in range(ref.batch):
        K = int(ref.steps[b])
        for k in range(K + 3):
            p, _ = ref.state(k * DT)
            # every UAV is the same fraction of the way along its own straight line
            frac = np.sum((p[b] - starts[b]) * lines[b], axis=1) / np.sum(lines[b]**2, axis=1)
            np.testing.assert_allclose(p[b], starts[b] + frac[:, None] * lines[b], atol=1e-9)
            assert np.ptp(frac) < 1e-12
            assert (frac[0] == 1.0) == (k >= K)  # all arrive together, at step K
        _, v_end = ref.state(K * DT)
        assert np.all(v_end[b] == 0) or k > K  # velocity of step K is its last move
        p_late, v_late = ref.state((K + 1) * DT)
        np.testing.assert_allclose(p_late[b], goals[b], atol=1e-9)
        assert not np.any(v_late[b])


def _stroke_lp(k, v_pos, v_neg, a_acc, a_brk, dt=DT):
    """Largest ``dt sum w_j`` of a 1-D run from rest to rest (``w_0 = w_{k+1} = 0``) with
    ``-v_neg <= w <= v_pos`` and ``-a_brk dt <= w_j - w_{j-1} <= a_acc dt``, by LP."""
    if k == 0:
        return 0.0
    rows, rhs = [], []
    for j in range(k + 1):  # the change into step j + 1 (w_{k+1} = 0)
        row = np.zeros(k)
        if j < k:
            row[j] = 1.0
        if j > 0:
            row[j - 1] = -1.0
        rows += [row, -row]
        rhs += [a_acc * dt, a_brk * dt]
    res = linprog(-dt * np.ones(k), A_ub=np.array(rows), b_ub=np.array(rhs),
                  bounds=[(-v_neg, v_pos)] * k, method="highs")
    assert res.status == 0
    return -res.fun


def test_stroke_distance_is_the_lp_optimum():
    rng = np.random.default_rng(3)
    for _ in range(25):
        v, vn, qa, qb = rng.uniform(0.3, 6, 4)
        k = int(rng.integers(0, 60))
        lp = _stroke_lp(k, v, vn, qa, qb)
        assert stroke_distance(np.int64(k), dt=DT, v_max=v, a_accel=qa,
                               a_brake=qb) == pytest.approx(lp, rel=1e-7, abs=1e-9)
    # symmetric: the isotropic rest-to-rest distance
    k = np.arange(80)
    np.testing.assert_allclose(stroke_distance(k, dt=DT, v_max=7.0, a_accel=2.5, a_brake=2.5),
                               rest_to_rest_distance(k, dt=DT, v_max=7.0, a_max=2.5),
                               rtol=1e-12, atol=1e-12)


def test_stroke_steps_is_the_least_covering_count():
    rng = np.random.default_rng(4)
    d = rng.uniform(0, 200, 300)
    v, qa, qb = rng.uniform(0.5, 6, (3, 300))
    k = stroke_steps(d, dt=DT, v_max=v, a_accel=qa, a_brake=qb, arrive_tol=0.1)
    need = d - 0.1 - 1e-6
    reach = stroke_distance(k, dt=DT, v_max=v, a_accel=qa, a_brake=qb)
    before = stroke_distance(np.maximum(k - 1, 0), dt=DT, v_max=v, a_accel=qa, a_brake=qb)
    assert np.all(reach >= need)
    assert np.all((k == 0) | (before < need))


@pytest.mark.parametrize("seed", range(5))
def test_pair_bound_below_every_single_line_reference(seed):
    """A single UAV's reference at the full limits is an admissible rest-to-rest run (checked
    by finite differences), so its steps can never be below the pair bound; on a vertical or
    a horizontal line the two are equal (the bound is tight there)."""
    rng = np.random.default_rng(100 + seed)
    prof = _profile(rng)
    sc = Scenario(vehicle=prof)
    d = rng.uniform(-80, 80, (40, 3))
    d[:10, :2] = 0.0  # vertical
    d[10:20, 2] = 0.0  # horizontal
    starts = np.zeros((40, 1, 3)) + [0, 0, 90]
    ref = straight_line_reference(sc, starts, starts + d[:, None], speed_fraction=1.0,
                                  accel_fraction=1.0)
    vel, acc, _ = _differences(ref)
    _assert_within(prof, vel, acc)
    bound = rest_to_rest_steps_profile(d, dt=DT, profile=prof)
    assert np.all(ref.steps >= bound)
    assert np.all(ref.steps[:20] - bound[:20] <= 1)  # the 1e-6 m tie rule: one step at most
    assert np.mean(ref.steps[:20] == bound[:20]) > 0.9


@pytest.mark.parametrize("seed", range(6))
def test_makespan_bound_below_the_planned_flight(seed):
    """The CAPT reference of the assignment is a flight under the profile (every UAV rests
    at its start and at its goal): no UAV's pair bound, hence not the bottleneck, exceeds
    its step count, at the full limits or the reference's fractions."""
    rng = np.random.default_rng(200 + seed)
    prof = _profile(rng, jerk=bool(seed % 2))
    sc = Scenario(vehicle=prof)
    starts, goals = _lines(rng, 1, 15, spread=float(rng.uniform(5, 80)))
    slots = np.concatenate([goals[0], rng.uniform(-80, 80, (4, 3)) + [0, 0, 100]])
    bound = rest_makespan_for(sc, starts[0], slots)
    assert bound.kind == "rest" and bound.exact
    for fractions in ((1.0, 1.0), (SPEED_FRACTION, ACCEL_FRACTION)):
        ref = straight_line_reference(sc, starts, goals, speed_fraction=fractions[0],
                                      accel_fraction=fractions[1])
        assert bound.steps <= int(ref.steps[0])
        own = rest_to_rest_steps_profile(goals[0] - starts[0], dt=DT, profile=prof,
                                         arrive_tol=sc.arrive_tolerance)
        assert np.all(own <= ref.steps[0])
    # the bottleneck is over every assignment: below the CAPT assignment's own pair maximum
    assert bound.steps <= int(own.max())
    # the per-axis bound is at least the isotropic relaxation's
    relaxed = rest_makespan(starts[0], slots, dt=DT, v_max=prof.speed_bound,
                            a_max=prof.accel_bound, arrive_tol=sc.arrive_tolerance)
    assert relaxed.steps <= bound.steps


@pytest.mark.parametrize("seed", range(3))
def test_makespan_bound_below_the_executed_flight(seed):
    """Flown through the executor under random per-axis profiles, no trial has every UAV at
    rest on its slot before the bound."""
    from planner.flight import fly_plan
    from planner.layouts.lattice import hex_layout
    from planner.model.rng import trial_rngs

    rng = np.random.default_rng(300 + seed)
    sc = Scenario(vehicle=_profile(rng, jerk=seed == 2))
    lay = hex_layout(sc, 7)
    res, _ = fly_plan(sc, lay.slots_world, trial_rngs(seed, 7, 2))
    assert np.all(res.hover_step >= 0)
    for k in range(2):
        bound = rest_makespan_for(sc, res.start[k], lay.slots_world)
        assert bound.steps <= res.hover_step[k].max()


def test_sparse_per_axis_bound_is_a_labelled_lower_bound():
    rng = np.random.default_rng(7)
    prof = _profile(rng)
    starts, goals = _lines(rng, 1, 30)
    dense = rest_makespan_profile(starts[0], goals[0], dt=DT, profile=prof, arrive_tol=0.1,
                                  method="dense")
    sparse = rest_makespan_profile(starts[0], goals[0], dt=DT, profile=prof, arrive_tol=0.1,
                                   method="sparse")
    assert dense.exact and not sparse.exact and sparse.assignment is None
    assert sparse.steps <= dense.steps
    assert np.all(sparse.times_s <= dense.times_s.max() + 1e-12)


# ------------------------------------------------------------- the isotropic path unchanged
def test_isotropic_reference_is_the_closed_form_trapezoid():
    """The point mass: ``K`` is the least count whose discrete trapezoid (summed here step by
    step) covers the longest line, and ``K dt`` is within a step of the continuous trapezoid
    time (a run of ``K`` step speeds covers what the continuous one covers in ``K + 1``
    steps, ramps sampled at their midpoints)."""
    rng = np.random.default_rng(9)
    sc = Scenario()
    starts, goals = _lines(rng, 5, 8, spread=100.0)
    ref = straight_line_reference(sc, starts, goals)
    v, a = SPEED_FRACTION * sc.v_max, ACCEL_FRACTION * sc.a_max
    longest = np.linalg.norm(goals - starts, axis=-1).max(axis=1)
    for b in range(5):
        K = int(ref.steps[b])
        cover = [DT * sum(min(j * a * DT, (k + 1 - j) * a * DT, v) for j in range(1, k + 1))
                 for k in (K - 1, K)]
        assert cover[0] < longest[b] <= cover[1] * (1 + 1e-9)
        t = rest_to_rest_time(longest[b], v_max=v, a_max=a)
        assert t - DT <= K * DT < t + DT
        # the progress is the running sum of those step speeds, normalised
        caps = [min(j * a * DT, (K + 1 - j) * a * DT, v) for j in range(1, K + 1)]
        np.testing.assert_allclose(ref.progress[b, :K + 1],
                                   np.concatenate([[0.0], np.cumsum(caps)]) / sum(caps),
                                   rtol=1e-12, atol=1e-15)
        # per UAV: the same scaling on its own line, as before
        p, _ = ref.state(0.5 * K * DT)
        frac = np.linalg.norm(p[b] - starts[b], axis=1) / np.linalg.norm(goals[b] - starts[b],
                                                                          axis=1)
        assert np.ptp(frac) < 1e-9


def test_isotropic_bound_is_the_3d_formula():
    rng = np.random.default_rng(10)
    d = rng.uniform(-100, 100, (50, 3))
    pm = point_mass()
    np.testing.assert_array_equal(
        rest_to_rest_steps_profile(d, dt=DT, profile=pm, arrive_tol=0.1),
        rest_to_rest_steps(np.linalg.norm(d, axis=1), dt=DT, v_max=15.0, a_max=10.0,
                           arrive_tol=0.1))
    starts, slots = rng.uniform(0, 60, (10, 3)), rng.uniform(0, 60, (12, 3))
    a = rest_makespan_for(Scenario(), starts, slots)
    b = rest_makespan(starts, slots, dt=DT, v_max=15.0, a_max=10.0, arrive_tol=0.1)
    c = rest_makespan_profile(starts, slots, dt=DT, profile=pm, arrive_tol=0.1)
    for x in (a, c):
        assert x.time_s == b.time_s and np.array_equal(x.assignment, b.assignment)
        np.testing.assert_array_equal(x.pair_steps, b.pair_steps)


def test_horizontal_lines_per_axis_match_the_isotropic_trapezoid():
    """On level lines only the horizontal limits bind, and the per-axis scaling is the
    isotropic trapezoid of ``v_xy``, ``a_xy`` (computed another way)."""
    rng = np.random.default_rng(12)
    starts, goals = _lines(rng, 4, 10)
    goals[..., 2] = starts[..., 2]
    prof = VehicleProfile("level", 12.0, 3.0, 1.5, 4.0, 2.0, 1.0)
    ref = straight_line_reference(Scenario(vehicle=prof), starts, goals)
    iso = straight_line_reference(Scenario(v_max=12.0, a_max=4.0), starts, goals)
    np.testing.assert_array_equal(ref.steps, iso.steps)
    np.testing.assert_allclose(ref.progress, iso.progress, atol=1e-12)


# ------------------------------------------------------------- jerk-limited S-curve
def test_s_curve_matches_ruckig():
    """The S-curve is the time-optimal jerk-limited rest-to-rest profile: ruckig's
    (time-optimal, 1 DoF, asymmetric acceleration) duration and positions agree."""
    ruckig = pytest.importorskip("ruckig")
    rng = np.random.default_rng(13)
    for _ in range(40):
        v, a1, a2, j = rng.uniform(0.05, 3, 4)
        duration, position = s_curve(np.array([v]), np.array([a1]), np.array([a2]),
                                     np.array([j]))
        inp = ruckig.InputParameter(1)
        inp.current_position, inp.target_position = [0.0], [1.0]
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a1], [j]
        inp.min_acceleration = [-a2]
        traj = ruckig.Trajectory(1)
        assert ruckig.Ruckig(1).calculate(inp, traj) == ruckig.Result.Working
        assert duration[0] == pytest.approx(traj.duration, rel=1e-9)
        ts = np.linspace(0.0, traj.duration, 25)
        theirs = np.array([traj.at_time(t)[0][0] for t in ts])
        np.testing.assert_allclose(position(ts[None, :])[0], theirs, atol=1e-9)


def test_zero_lines_rest_at_once_under_a_profile():
    prof = VehicleProfile("p", 10.0, 3.0, 2.0, 3.0, 3.0, 2.0, jerk=5.0)
    s = np.zeros((2, 3, 3)) + 10.0
    g = s.copy()
    g[1, 0] += [5.0, 0.0, -2.0]
    ref = straight_line_reference(Scenario(vehicle=prof), s, g)
    assert ref.steps[0] == 0 and ref.steps[1] > 0
    p, v = ref.state(0.0)
    np.testing.assert_array_equal(p, s)
    assert not np.any(v)


def test_per_axis_bounds_name_bad_input():
    with pytest.raises(ValueError, match="distance"):
        stroke_steps(-1.0, dt=DT, v_max=1.0, a_accel=1.0, a_brake=1.0)
    with pytest.raises(ValueError, match="a_brake"):
        stroke_steps(1.0, dt=DT, v_max=1.0, a_accel=1.0, a_brake=0.0)
    with pytest.raises(ValueError, match="displacement"):
        rest_to_rest_steps_profile([[1.0, np.nan, 0.0]], dt=DT, profile=point_mass())
    prof = VehicleProfile("p", 10.0, 3.0, 2.0, 3.0, 3.0, 2.0)
    with pytest.raises(ValueError, match="slots"):
        rest_makespan_profile(np.zeros((3, 3)), np.zeros((2, 3)), dt=DT, profile=prof,
                              arrive_tol=0.1)
