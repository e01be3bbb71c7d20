"""Bounds of planner.bounds against brute force, simulation, the SOCP and published records."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from planner.bounds import reach as bounds
from planner.assign import min_sum_squares_assignment
from planner.bounds.geometry import (capture_max, enclosing_radius_min, oler_max_points,
                                     union_area_max)
from planner.bounds.makespan import (arrival_steps_screen, makespan_min, makespan_min_for,
                                     min_arrival_steps_socp, min_distance_socp)
from planner.bounds.rest import (TIE_TOLERANCE_M, covered_distance_from_rest,
                                 min_arrival_steps_from_rest, min_arrival_time_from_rest,
                                 rest_to_rest_time)
# best-known container radius / circle radius for n equal circles in a circle (n = 1 .. 50,
# 61, 91, 100; E. Specht's Packomania, cited and cross-checked in planner.layouts.records)
from planner.layouts.records import RECORDS
from planner.model.geometry import capture_prob, enclosing_radius, union_area
from planner.model.scenario import Scenario

DYN = dict(dt=0.1, v_max=15.0, a_max=10.0)  # the scenario defaults (docs/model.md §3)
TOL = 0.1  # [m] arrive_tol (docs/model.md §4)
ODD = dict(dt=0.05, v_max=7.3, a_max=3.1)  # v_max / (a_max dt) not an integer


# ------------------------------------------------------------------------------ helpers
def _executor_step(x, v, v_star, *, dt, v_max, a_max):
    """One step of the docs/model.md §3 executor: clip the velocity change, clamp the speed."""
    dv = v_star - v
    norm = np.linalg.norm(dv)
    if norm > a_max * dt:
        dv = dv * (a_max * dt / norm)
    v = v + dv
    speed = np.linalg.norm(v)
    if speed > v_max:
        v = v * (v_max / speed)
    return x + dt * v, v


def _brute_steps_from_rest(distance, *, dt, v_max, a_max, arrive_tol, direction):
    """Accelerate straight at the slot with the executor rule (v* = v_max towards it) and
    return the first k whose covered distance reaches the arrival ball. Since the
    positions reachable at step k form the ball of that radius, this is the minimum."""
    x, v = np.zeros(3), np.zeros(3)
    reach = distance - arrive_tol - TIE_TOLERANCE_M
    k = 0
    while not np.linalg.norm(x) > reach:
        x, v = _executor_step(x, v, v_max * direction, dt=dt, v_max=v_max, a_max=a_max)
        k += 1
    return k


def _braking_run(p0, v0, slot, *, dt, v_max, a_max, arrive_tol, cap=5000):
    """Arrival step of a simple feasible motion law (head for the slot with a braking
    speed profile) under the executor; ``None`` if it never arrives within ``cap``."""
    x, v, slot = np.array(p0, float), np.array(v0, float), np.asarray(slot, float)
    for k in range(cap + 1):
        r = slot - x
        d = np.linalg.norm(r)
        if d < arrive_tol:
            return k
        speed = min(v_max, d / dt, math.sqrt(2 * a_max * d))
        x, v = _executor_step(x, v, r / d * speed, dt=dt, v_max=v_max, a_max=a_max)
    return None


def _replay(p0, v0, velocities, *, dt, v_max, a_max):
    """Positions x_0..x_K of the executor fed v* = velocities[k] (an SOCP solution)."""
    x, v = np.array(p0, float), np.array(v0, float)
    out = [x]
    for w in velocities:
        x, v = _executor_step(x, v, w, dt=dt, v_max=v_max, a_max=a_max)
        out.append(x)
    return np.array(out)


def _disjoint_layout(rng, n, radius, spread):
    """Random centres (n, 2) at least 2 radius apart (rejection sampling in a disk)."""
    pts = []
    while len(pts) < n:
        p = rng.uniform(-spread, spread, 2)
        if all(np.linalg.norm(p - q) >= 2 * radius for q in pts):
            pts.append(p)
    return np.array(pts)


def _hex_layout(n, radius):
    """The n points of the triangular lattice of spacing 2 radius nearest the origin."""
    k = int(math.ceil(math.sqrt(n))) + 3
    i, j = np.meshgrid(np.arange(-k, k + 1), np.arange(-k, k + 1))
    pts = 2 * radius * np.stack([i + 0.5 * j, (math.sqrt(3) / 2) * j], axis=-1).reshape(-1, 2)
    order = np.lexsort((np.arctan2(pts[:, 1], pts[:, 0]), np.linalg.norm(pts, axis=1)))
    return pts[order[:n]]


# ----------------------------------------------------------------------------- geometry
def test_union_area_max_bounds_random_layouts():
    rng = np.random.default_rng(0)
    assert union_area_max(5, 2.0) == pytest.approx(20 * math.pi)
    for n in (1, 3, 8, 15):
        bound = union_area_max(n, 2.0)
        for spread in (3.0, 30.0):  # overlapping and well separated
            pts = rng.uniform(-spread, spread, size=(n, 2))
            assert union_area(pts, 2.0) <= bound * (1 + 1e-9)
        # disjoint disks attain it (up to shapely's 1e-4 polygon resolution)
        assert union_area(_hex_layout(n, 2.0), 2.0) == pytest.approx(bound, rel=1e-4)


def test_capture_max_is_exact_for_one_centred_disk():
    for sigma in (0.5, 2.0, 7.0):
        assert capture_max(1, 2.0, sigma) == pytest.approx(
            capture_prob(np.zeros((1, 2)), 2.0, sigma), rel=1e-12)


def test_capture_max_bounds_disjoint_layouts():
    rng = np.random.default_rng(1)
    r = 2.0
    for n in (2, 5, 12, 25):
        for sigma in (1.0, 5.0, 20.0):
            bound = capture_max(n, r, sigma)
            layouts = [_hex_layout(n, r)] + [
                _disjoint_layout(rng, n, r, spread) for spread in (2.5 * r * math.sqrt(n),
                                                                     6 * r * math.sqrt(n))]
            for pts in layouts:
                assert capture_prob(pts, r, sigma) <= bound + 1e-12
    assert capture_max(10, r, 5.0) < capture_max(11, r, 5.0) < 1.0


def test_oler_inequality_on_lattice_patches():
    """Oler's bound is tight on triangles of the unit triangular lattice and holds for the
    lattice points inside disks (the extremal structure of the inequality)."""
    for k in range(1, 12):  # triangle of side k - 1 holds k (k + 1) / 2 lattice points
        side = k - 1
        count = oler_max_points(math.sqrt(3) / 4 * side**2, 3 * side)
        assert count == pytest.approx(k * (k + 1) / 2, abs=1e-9)
    rng = np.random.default_rng(2)
    i, j = np.meshgrid(np.arange(-30, 31), np.arange(-30, 31))
    lattice = np.stack([i + 0.5 * j, (math.sqrt(3) / 2) * j], axis=-1).reshape(-1, 2)
    for _ in range(200):
        t = rng.uniform(0.0, 12.0)
        centre = rng.uniform(-1.0, 1.0, 2)
        inside = np.sum(np.linalg.norm(lattice - centre, axis=1) <= t)
        assert inside <= oler_max_points(math.pi * t * t, 2 * math.pi * t) + 1e-9


def test_enclosing_radius_min_below_records_above_area_bound():
    for n, ratio in RECORDS.items():
        for r in (1.0, 2.0):
            lb = enclosing_radius_min(n, r)
            assert lb <= ratio * r * (1 + 1e-12), n
            assert lb >= r * math.sqrt(n) * (1 - 1e-15)
    assert enclosing_radius_min(1, 2.0) == 2.0  # tight: one disk
    assert enclosing_radius_min(2, 2.0) == 4.0  # tight: two touching disks
    # Oler beats the area bound from n = 3 on
    assert all(enclosing_radius_min(n, 1.0) > math.sqrt(n) + 0.05 for n in range(3, 200))


def test_enclosing_radius_min_below_hex_layouts():
    for n in range(1, 60):
        assert enclosing_radius_min(n, 2.0) <= enclosing_radius(_hex_layout(n, 2.0), 2.0) + 1e-9


# ------------------------------------------------------------------ closed form at rest
@pytest.mark.parametrize("dyn", [DYN, ODD])
def test_covered_distance_matches_executor_simulation(dyn):
    x, v = np.zeros(3), np.zeros(3)
    e = np.array([2.0, -1.0, 0.5]) / np.linalg.norm([2.0, -1.0, 0.5])
    sims = [0.0]
    for _ in range(300):
        x, v = _executor_step(x, v, dyn["v_max"] * e, **dyn)
        sims.append(np.linalg.norm(x))
    closed = covered_distance_from_rest(np.arange(301), **dyn)
    np.testing.assert_allclose(closed, sims, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("dyn, tol, far", [(DYN, TOL, 300.0), (ODD, 0.25, 150.0),
                                           (dict(dt=0.1, v_max=0.5, a_max=10.0), 0.1, 20.0)])
def test_closed_form_matches_brute_force_simulation(dyn, tol, far):
    rng = np.random.default_rng(3)
    S = covered_distance_from_rest(np.arange(120), **dyn)
    distances = np.concatenate([
        rng.uniform(0.0, far, 150), rng.uniform(0.0, 3.0, 50),
        [0.0, tol / 2, tol, tol + 1e-3],
        S[1:60] + tol,  # exact ties: count as arrived
        S[1:60] + tol + 1e-4, S[1:60] + tol - 1e-4,  # just outside / inside
    ])
    e = rng.normal(size=3)
    e /= np.linalg.norm(e)
    closed = min_arrival_steps_from_rest(distances, arrive_tol=tol, **dyn)
    brute = [_brute_steps_from_rest(d, arrive_tol=tol, direction=e, **dyn) for d in distances]
    np.testing.assert_array_equal(closed, brute)
    assert closed.dtype == np.int64 and closed.shape == distances.shape
    # scalar in, int out; the tie rule at the boundaries
    k = 12
    assert min_arrival_steps_from_rest(float(S[k] + tol), arrive_tol=tol, **dyn) == k
    assert min_arrival_steps_from_rest(float(S[k] + tol + 1e-4), arrive_tol=tol, **dyn) == k + 1
    assert min_arrival_steps_from_rest(tol, arrive_tol=tol, **dyn) == 0
    assert isinstance(min_arrival_steps_from_rest(5.0, arrive_tol=tol, **dyn), int)


def test_closed_form_known_values_and_time():
    # a_max dt^2 = 0.1 m: S_k = 0.05 k (k+1) up to k = 15 (v_max reached), then 1.5 m/step
    assert min_arrival_steps_from_rest(5.0, arrive_tol=TOL, **DYN) == 10  # S_9 = 4.5 < 4.9
    assert min_arrival_steps_from_rest(12.2, arrive_tol=TOL, **DYN) == 16  # S_15 = 12.0
    assert min_arrival_steps_from_rest(100.0, arrive_tol=TOL, **DYN) == 74  # 12 + 59*1.5 > 99.9
    t = min_arrival_time_from_rest(np.array([5.0, 100.0]), arrive_tol=TOL, **DYN)
    np.testing.assert_allclose(t, [1.0, 7.4])


def test_rest_to_rest_formula_is_not_a_bound_for_the_executor():
    assert rest_to_rest_time(4.0, v_max=15.0, a_max=10.0) == pytest.approx(2 * math.sqrt(0.4))
    assert rest_to_rest_time(100.0, v_max=15.0, a_max=10.0) == pytest.approx(100 / 15 + 1.5)
    d = np.array([1.0, 22.5, 100.0])
    np.testing.assert_allclose(rest_to_rest_time(d, v_max=15.0, a_max=10.0),
                               [2 * math.sqrt(0.1), 3.0, 100 / 15 + 1.5])
    # the executor need not stop, so it arrives sooner than rest-to-rest
    assert min_arrival_time_from_rest(100.0, arrive_tol=TOL, **DYN) < rest_to_rest_time(
        100.0, v_max=15.0, a_max=10.0)


# --------------------------------------------------------------------------------- SOCP
def test_socp_min_distance_matches_closed_form_at_rest():
    """The SOCP's optimal distance is max(D - S_K, 0) from rest, and its optimal velocity
    sequence, fed to the executor as v*, arrives at exactly the closed-form step."""
    rng = np.random.default_rng(4)
    for D in (0.45, 3.0, 11.7, 22.5, 40.0, 160.0):  # below and above v_max^2 / a_max
        e = rng.normal(size=3)
        e /= np.linalg.norm(e)
        p0 = rng.uniform(-50, 50, 3)
        slot = p0 + D * e
        k = min_arrival_steps_from_rest(D, arrive_tol=TOL, **DYN)
        before = min_distance_socp(p0, np.zeros(3), slot, k - 1, **DYN)
        at = min_distance_socp(p0, np.zeros(3), slot, k, **DYN)
        for res in (before, at):
            S = covered_distance_from_rest(res.steps, **DYN)
            assert res.distance_m == pytest.approx(max(D - S, 0.0), abs=1e-7)
        assert before.distance_m >= TOL + TIE_TOLERANCE_M
        assert at.distance_m < TOL
        xs = _replay(p0, np.zeros(3), at.velocities, **DYN)
        np.testing.assert_allclose(xs[1:], at.positions, atol=1e-6)
        dist = np.linalg.norm(xs - slot, axis=1)
        assert dist[k] < TOL and np.all(dist[:k] >= TOL)


def test_socp_arrival_equals_closed_form_at_rest():
    S = covered_distance_from_rest(np.arange(40), **DYN)
    distances = [0.05, 0.35, 2.0, 9.9, 22.5, 31.0, 75.0, 210.0,
                 S[7] + TOL, S[7] + TOL + 1e-3, S[20] + TOL, S[20] + TOL - 1e-3]
    rng = np.random.default_rng(5)
    for D in distances:
        e = rng.normal(size=3)
        e /= np.linalg.norm(e)
        slot = rng.uniform(-10, 10, 3)
        k = min_arrival_steps_socp(slot - D * e, np.zeros(3), slot, arrive_tol=TOL, **DYN)
        assert k == min_arrival_steps_from_rest(D, arrive_tol=TOL, **DYN), D


def test_socp_from_moving_state_away_toward():
    p0, slot = np.array([0.0, 0.0, 10.0]), np.array([60.0, 0.0, 10.0])
    rest = min_arrival_steps_socp(p0, np.zeros(3), slot, arrive_tol=TOL, **DYN)
    assert rest == min_arrival_steps_from_rest(60.0, arrive_tol=TOL, **DYN)
    away = min_arrival_steps_socp(p0, [-8.0, 0.0, 0.0], slot, arrive_tol=TOL, **DYN)
    toward = min_arrival_steps_socp(p0, [8.0, 0.0, 0.0], slot, arrive_tol=TOL, **DYN)
    sideways = min_arrival_steps_socp(p0, [0.0, 8.0, 0.0], slot, arrive_tol=TOL, **DYN)
    assert toward <= rest < sideways < away
    # the optimal runs are executable and arrive exactly then
    for v0, k in (([-8.0, 0.0, 0.0], away), ([0.0, 8.0, 0.0], sideways)):
        res = min_distance_socp(p0, v0, slot, k, **DYN)
        dist = np.linalg.norm(_replay(p0, v0, res.velocities, **DYN) - slot, axis=1)
        assert dist[k] < TOL + 1e-6 and np.all(dist[:k] >= TOL - 1e-6)
        assert min_distance_socp(p0, v0, slot, k - 1, **DYN).distance_m >= TOL


def test_socp_reachability_is_not_monotone_in_horizon():
    """Why the horizon is scanned, not bisected: a fast UAV 1.5 m short of its slot is
    there after one step and cannot be there after two."""
    p0, v0, slot = np.zeros(3), np.array([15.0, 0.0, 0.0]), np.array([1.5, 0.0, 0.0])
    assert min_distance_socp(p0, v0, slot, 1, **DYN).distance_m < TOL
    assert min_distance_socp(p0, v0, slot, 2, **DYN).distance_m > 1.0
    assert min_arrival_steps_socp(p0, v0, slot, arrive_tol=TOL, **DYN) == 1
    # ... and 4.4 m short: not reachable at 2, reachable at 3, not at 4, 5
    slot = np.array([4.4, 0.0, 0.0])
    d = [min_distance_socp(p0, v0, slot, k, **DYN).distance_m for k in (2, 3, 4, 5)]
    assert d[0] > TOL and d[1] < TOL and d[2] > TOL and d[3] > TOL
    assert min_arrival_steps_socp(p0, v0, slot, arrive_tol=TOL, **DYN) == 3


def test_socp_bounds_a_feasible_motion_law_and_screen_bounds_socp():
    rng = np.random.default_rng(6)
    for _ in range(6):
        p0 = rng.uniform(-50, 50, 3)
        slot = rng.uniform(-10, 10, 3) + [0.0, 0.0, 40.0]
        v0 = rng.normal(size=3)
        v0 *= rng.uniform(0, 15) / np.linalg.norm(v0)
        k = min_arrival_steps_socp(p0, v0, slot, arrive_tol=TOL, **DYN)
        screen = arrival_steps_screen(p0, v0, slot, arrive_tol=TOL, **DYN)
        run = _braking_run(p0, v0, slot, arrive_tol=TOL, **DYN)
        assert run is not None and screen <= k <= run


def test_socp_failure_status_raises(monkeypatch):
    class _Fake:
        status = "infeasible_inaccurate"

        def solve(self, **kwargs):
            return None

    real = bounds._horizon_problem(3)
    fake = bounds._HorizonProblem(_Fake(), real.offset, real.step0, real.step_change_max,
                                  real.step_max, real.steps, real.distance)
    monkeypatch.setattr(bounds, "_horizon_problem", lambda K: fake)
    with pytest.raises(RuntimeError, match="infeasible_inaccurate"):
        min_distance_socp(np.zeros(3), np.zeros(3), [5.0, 0.0, 0.0], 3, **DYN)
    with pytest.raises(RuntimeError, match="status"):
        min_arrival_steps_socp(np.zeros(3), np.zeros(3), [5.0, 0.0, 0.0], arrive_tol=TOL,
                               **DYN)


# ----------------------------------------------------------------------------- makespan
def _brute_bottleneck(steps):
    n, m = steps.shape
    return min(max(steps[i, j] for i, j in enumerate(p))
               for p in itertools.permutations(range(m), n))


def test_makespan_from_rest_bounds_simulated_runs():
    scen = Scenario()
    rng = np.random.default_rng(7)
    for n, m in ((5, 5), (6, 8), (12, 12)):
        starts = scen.sample_starts(n, rng)
        slots = scen.to_world(rng.uniform(-10, 10, size=(m, 2)))
        mb = makespan_min_for(scen, starts, slots)
        if n <= 6:
            assert mb.steps == _brute_bottleneck(mb.pair_steps)
        assert mb.time_s == pytest.approx(mb.steps * scen.dt)
        assert mb.times_s.max() == pytest.approx(mb.time_s)
        assert len(np.unique(mb.assignment)) == n
        d = np.linalg.norm(starts[:, None] - slots[None], axis=2)
        np.testing.assert_array_equal(
            mb.pair_steps, min_arrival_steps_from_rest(d, arrive_tol=TOL, **DYN))
        # any executor run under any assignment is slower: here the braking law under
        # the min-sum-of-squares and the bound's own assignment
        for assignment in (min_sum_squares_assignment(starts, slots), mb.assignment):
            runs = [_braking_run(starts[i], np.zeros(3), slots[assignment[i]],
                                 arrive_tol=TOL, **DYN) for i in range(n)]
            assert max(runs) * scen.dt >= mb.time_s
        with pytest.raises(ValueError):
            mb.assignment[0] = 0  # read-only arrays in a frozen result


def test_makespan_zero_velocities_equal_rest():
    rng = np.random.default_rng(8)
    starts = rng.uniform(-50, 50, size=(4, 3))
    slots = rng.uniform(-10, 10, size=(4, 3)) + [0, 0, 30]
    a = makespan_min(starts, slots, arrive_tol=TOL, **DYN)
    b = makespan_min(starts, slots, arrive_tol=TOL, velocities=np.zeros((4, 3)), **DYN)
    assert a.steps == b.steps and np.array_equal(a.assignment, b.assignment)


def test_makespan_moving_equals_full_socp_matrix():
    rng = np.random.default_rng(9)
    n, m = 4, 5
    starts = rng.uniform(-15, 15, size=(n, 3))
    slots = rng.uniform(-5, 5, size=(m, 3)) + [0, 0, 10]
    vel = rng.normal(size=(n, 3))
    vel *= (rng.uniform(3, 15, n) / np.linalg.norm(vel, axis=1))[:, None]
    vel[1] = 0.0  # one UAV at rest: closed form row
    full = np.array([[min_arrival_steps_socp(starts[i], vel[i], slots[j], arrive_tol=TOL,
                                             **DYN) for j in range(m)] for i in range(n)])
    mb = makespan_min(starts, slots, arrive_tol=TOL, velocities=vel, **DYN)
    assert mb.steps == _brute_bottleneck(full)
    used = (np.arange(n), mb.assignment)
    np.testing.assert_array_equal(mb.pair_steps[used], full[used])  # exact where used
    assert np.all(mb.pair_steps <= full)  # the rest are screen lower bounds
    # least total among the bottleneck-optimal assignments of the full matrix
    best_sum = min(sum(full[i, j] for i, j in enumerate(p))
                   for p in itertools.permutations(range(m), n)
                   if max(full[i, j] for i, j in enumerate(p)) == mb.steps)
    assert full[used].sum() == best_sum
    np.testing.assert_allclose(mb.times_s, full[np.arange(n), mb.assignment] * DYN["dt"])
    runs = [_braking_run(starts[i], vel[i], slots[mb.assignment[i]], arrive_tol=TOL, **DYN)
            for i in range(n)]
    assert max(runs) >= mb.steps


# ---------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("call, name", [
    (lambda: union_area_max(0, 2.0), "n"),
    (lambda: union_area_max(2.5, 2.0), "n"),
    (lambda: union_area_max(3, 0.0), "safety_radius"),
    (lambda: capture_max(3, 2.0, 0.0), "sigma"),
    (lambda: capture_max(3, -1.0, 1.0), "safety_radius"),
    (lambda: capture_max(-1, 2.0, 1.0), "n"),
    (lambda: enclosing_radius_min(0, 2.0), "n"),
    (lambda: enclosing_radius_min(3, float("nan")), "safety_radius"),
    (lambda: oler_max_points(-1.0, 1.0), "area"),
    (lambda: min_arrival_steps_from_rest(float("nan"), arrive_tol=TOL, **DYN), "distance"),
    (lambda: min_arrival_steps_from_rest(-1.0, arrive_tol=TOL, **DYN), "distance"),
    (lambda: min_arrival_steps_from_rest(1.0, arrive_tol=0.0, **DYN), "arrive_tol"),
    (lambda: min_arrival_steps_from_rest(1.0, dt=0.0, v_max=15.0, a_max=10.0,
                                         arrive_tol=TOL), "dt"),
    (lambda: min_arrival_steps_from_rest(1.0, dt=0.1, v_max=-1.0, a_max=10.0,
                                         arrive_tol=TOL), "v_max"),
    (lambda: min_arrival_steps_from_rest(1.0, dt=0.1, v_max=15.0, a_max=float("nan"),
                                         arrive_tol=TOL), "a_max"),
    (lambda: covered_distance_from_rest(1.5, **DYN), "steps"),
    (lambda: rest_to_rest_time(-2.0, v_max=15.0, a_max=10.0), "distance"),
    (lambda: min_arrival_steps_socp([np.nan, 0, 0], np.zeros(3), np.ones(3),
                                    arrive_tol=TOL, **DYN), "p0"),
    (lambda: min_arrival_steps_socp(np.zeros(3), [20.0, 0, 0], np.ones(3),
                                    arrive_tol=TOL, **DYN), "v0"),
    (lambda: min_arrival_steps_socp(np.zeros(3), np.zeros(3), np.ones(2),
                                    arrive_tol=TOL, **DYN), "slot"),
    (lambda: min_distance_socp(np.zeros(3), np.zeros(3), np.ones(3), -1, **DYN), "steps"),
    (lambda: makespan_min([[np.nan, 0, 0]], np.zeros((1, 3)), arrive_tol=TOL, **DYN),
     "starts"),
    (lambda: makespan_min(np.zeros((2, 3)), np.zeros((1, 3)), arrive_tol=TOL, **DYN),
     "slots"),
    (lambda: makespan_min(np.zeros((2, 3)), [[0, 0, np.inf]] * 2, arrive_tol=TOL, **DYN),
     "slots"),
    (lambda: makespan_min(np.zeros((2, 3)), np.ones((2, 3)), arrive_tol=TOL,
                          velocities=np.zeros((3, 3)), **DYN), "velocities"),
    (lambda: makespan_min(np.zeros((2, 3)), np.ones((2, 3)), arrive_tol=-1.0, **DYN),
     "arrive_tol"),
])
def test_bad_input_names_the_parameter(call, name):
    with pytest.raises(ValueError, match=rf"\b{name}\b"):
        call()


def test_socp_problem_is_cached_and_dpp():
    assert bounds._horizon_problem(17) is bounds._horizon_problem(17)
    assert bounds._horizon_problem(17).problem.is_dpp()
    p0, slot = np.zeros(3), np.array([30.0, 4.0, -2.0])
    r1 = min_distance_socp(p0, [3.0, 0.0, 0.0], slot, 17, **DYN)
    r2 = min_distance_socp(p0, [3.0, 0.0, 0.0], slot, 17, **DYN)  # re-solve, same answer
    assert r1.status == "optimal" and r1.distance_m == pytest.approx(r2.distance_m, abs=1e-9)


def test_makespan_is_deterministic():
    rng = np.random.default_rng(10)
    starts = rng.uniform(-20, 20, size=(3, 3))
    slots = rng.uniform(-5, 5, size=(4, 3))
    vel = rng.uniform(-5, 5, size=(3, 3))
    runs = [makespan_min(starts, slots, arrive_tol=TOL, velocities=vel, **DYN) for _ in range(2)]
    assert runs[0].steps == runs[1].steps
    np.testing.assert_array_equal(runs[0].assignment, runs[1].assignment)
    np.testing.assert_array_equal(runs[0].pair_steps, runs[1].pair_steps)
