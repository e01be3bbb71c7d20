"""The scaled engagement, hex layouts for any N, and the sparse
(k-d tree) assignment and bounds, which must equal the dense computation."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.distance import cdist

from planner.assign import (LevelGraph, bottleneck_assignment, min_sum_squares_assignment,
                            min_sum_squares_assignment_sparse)
from planner.bounds.coverage_time import coverage_time_bound
from planner.bounds.makespan import rest_makespan_for
from planner.bounds.rest import rest_to_rest_steps
from planner.layouts.lattice import hex_layout
from planner.model.geometry import enclosing_radius
from planner.model.scenario import Scenario, load_scenario
from planner.plans import sample_starts

ROOT = Path(__file__).resolve().parents[1]
PAPER_DENSITY = 25 / (100.0 * 100.0 * 50.0)


# ------------------------------------------------------------------ scaled engagement
@pytest.mark.parametrize("n", [5, 25, 100, 1000, 10_000])
def test_scaled_box_has_the_papers_density(n):
    sc = Scenario.scaled(n)
    edge = np.subtract(sc.start_high, sc.start_low)
    assert n / float(np.prod(edge)) == pytest.approx(PAPER_DENSITY, rel=1e-12)
    assert sc.start_low[0] == -sc.start_high[0] and sc.start_low[1] == -sc.start_high[1]
    assert sc.start_low[2] == 0.0
    base = Scenario()
    for name in ("p_start", "p_end", "threat_speed", "intercept_distance", "safety_radius",
                 "sensing_radius", "min_altitude"):
        assert getattr(sc, name) == getattr(base, name)


def test_scaled_25_is_the_paper_and_changes_apply():
    assert Scenario.scaled(25) == Scenario()
    assert Scenario.scaled(10_000, sensing_radius=20.0).sensing_radius == 20.0
    with pytest.raises(ValueError, match="n"):
        Scenario.scaled(0)


@pytest.mark.parametrize("name,expected", [
    ("scaled_1000.toml", lambda: Scenario.scaled(1000)),
    ("scaled_10000.toml", lambda: Scenario.scaled(10_000, sensing_radius=20.0)),
])
def test_scenario_files_equal_the_constructor(name, expected):
    assert load_scenario(ROOT / "scenarios" / name) == expected()


# ------------------------------------------------------------------------- hex layouts
def _plain_hex(sc, n):
    return hex_layout(sc, n, offsets=1, rotations=1)


def _searched_hex(sc, n):
    from planner.layouts.lattice import HEX_OFFSETS, HEX_ROTATIONS

    return hex_layout(sc, n, offsets=HEX_OFFSETS, rotations=HEX_ROTATIONS)


def test_hex_default_searches_from_the_threshold_only():
    from planner.layouts.lattice import HEX_SEARCH_FROM_N

    sc = Scenario()
    for n in (20, HEX_SEARCH_FROM_N - 1):
        np.testing.assert_array_equal(hex_layout(sc, n).slots_plane, _plain_hex(sc, n).slots_plane)
    for n in (HEX_SEARCH_FROM_N, 100):
        np.testing.assert_array_equal(hex_layout(sc, n).slots_plane,
                                      _searched_hex(sc, n).slots_plane)


def test_hex_never_worse_than_the_plain_lattice_and_feasible():
    sc = Scenario()
    sep = 2 * sc.safety_radius
    improved = 0
    for n in list(range(1, 61)) + [97, 200, 333]:
        plain, best = _plain_hex(sc, n), _searched_hex(sc, n)
        assert best.n == n
        r_plain = enclosing_radius(plain.slots_plane, sc.safety_radius)
        r_best = enclosing_radius(best.slots_plane, sc.safety_radius)
        assert r_best <= r_plain + 1e-12
        if r_best >= r_plain - 1e-9:  # not strictly better: the plain lattice is kept
            np.testing.assert_array_equal(best.slots_plane, plain.slots_plane)
        else:
            improved += 1
        if n >= 2:
            assert cdist(best.slots_plane, best.slots_plane)[np.triu_indices(n, 1)].min() \
                >= sep * (1 - 1e-12)
        assert sc.altitude(best.slots_plane).min() >= sc.min_altitude - 1e-9
    assert improved >= 30  # e.g. n = 20: 12.58 -> 11.10 m


def test_hex_seven_keeps_the_centre_and_hexagon():
    sc = Scenario()
    np.testing.assert_array_equal(_searched_hex(sc, 7).slots_plane,
                                  _plain_hex(sc, 7).slots_plane)


def test_hex_at_ten_thousand_is_feasible_and_no_worse_than_the_plain_lattice():
    sc = Scenario.scaled(10_000)
    lay = hex_layout(sc, 10_000)
    from scipy.spatial import cKDTree

    assert len(cKDTree(lay.slots_plane).query_pairs(4.0 * (1 - 1e-9))) == 0
    assert sc.altitude(lay.slots_plane).min() >= sc.min_altitude - 1e-9
    assert enclosing_radius(lay.slots_plane, 2.0) <= enclosing_radius(
        _plain_hex(sc, 10_000).slots_plane, 2.0) + 1e-12


# -------------------------------------------------------------------- sparse assignment
def _sos(p, q, a):
    return float(np.sum((p - q[a]) ** 2))


@pytest.mark.parametrize("seed", range(4))
def test_sparse_sum_of_squares_equals_dense_at_200(seed):
    rng = np.random.default_rng(seed)
    p = rng.uniform(-100, 100, (200, 3))
    q = rng.uniform(0, 40, (200, 3))
    info = {}
    a = min_sum_squares_assignment_sparse(p, q, info=info)
    b = min_sum_squares_assignment(p, q)
    assert sorted(a.tolist()) == list(range(200))
    assert _sos(p, q, a) == pytest.approx(_sos(p, q, b), rel=1e-12, abs=1e-9)
    assert info["fallback"] is False and info["gap"] <= 1e-9 * _sos(p, q, a)


def test_sparse_sum_of_squares_on_the_scaled_engagement():
    n = 300
    sc = Scenario.scaled(n)
    p = sample_starts(sc, n, 0, 1)[0]
    q = hex_layout(sc, n).slots_world
    info = {}
    a = min_sum_squares_assignment_sparse(p, q, info=info)
    np.testing.assert_array_equal(a, min_sum_squares_assignment(p, q))
    assert info["fallback"] is False


def test_sparse_sum_of_squares_completes_the_graph_and_falls_back():
    # every UAV far on one side: its nearest slots are the same few, so the k = 1 graph has
    # no full matching; the completion pairs make one, the certificate the optimum
    q = np.column_stack([np.arange(8) * 4.0, np.zeros(8), np.zeros(8)])
    p = np.column_stack([np.full(8, -500.0), np.arange(8) * 0.5, np.zeros(8)])
    info = {}
    a = min_sum_squares_assignment_sparse(p, q, k=1, info=info)
    assert _sos(p, q, a) == pytest.approx(_sos(p, q, min_sum_squares_assignment(p, q)),
                                          rel=1e-12)
    assert info["fallback"] is False and info["gap"] <= 1e-9 * info["cost"]
    info = {}
    a = min_sum_squares_assignment_sparse(p[:3], q[:3], k=4, info=info)  # k >= n: dense
    assert info["fallback"] == "k reached n"
    np.testing.assert_array_equal(a, min_sum_squares_assignment(p[:3], q[:3]))


# ------------------------------------------------------------ sparse bottleneck and bounds
def _steps_fn(sc):
    return lambda d: rest_to_rest_steps(d, dt=sc.dt, v_max=sc.v_max, a_max=sc.a_max,
                                        arrive_tol=sc.arrive_tolerance)


@pytest.mark.parametrize("n,seed", [(200, 0), (200, 1), (300, 2)])
def test_sparse_bottleneck_equals_dense(n, seed):
    sc = Scenario.scaled(n)
    p = sample_starts(sc, n, seed, 1)[0]
    q = hex_layout(sc, n).slots_world
    f = _steps_fn(sc)
    dense = f(cdist(p, q))
    a, value = LevelGraph(p, q, f, k=4).bottleneck()
    _, dense_value = bottleneck_assignment(dense)
    assert value == dense_value
    assert sorted(a.tolist()) == list(range(n))
    assert dense[np.arange(n), a].max() == value
    for level in (value - 30, value - 5, value - 1, value):  # certified matchings
        g = LevelGraph(p, q, f, k=2)
        from planner.bounds.coverage_time import matching_size

        assert g.matching_size(level) == matching_size(dense <= level)


def test_rest_makespan_sparse_equals_dense_at_300():
    n = 300
    sc = Scenario.scaled(n)
    p = sample_starts(sc, n, 0, 1)[0]
    q = hex_layout(sc, n).slots_world
    sparse = rest_makespan_for(sc, p, q, method="sparse")
    dense = rest_makespan_for(sc, p, q, method="dense")
    assert sparse.steps == dense.steps and sparse.time_s == dense.time_s
    assert sparse.pair_steps is None
    assert np.max(sparse.times_s) == sparse.time_s
    assert sorted(sparse.assignment.tolist()) == list(range(n))
    assert rest_makespan_for(sc, p, q).pair_steps is not None  # auto: dense at this size


def test_coverage_time_sparse_equals_dense_at_300():
    n = 300
    sc = Scenario.scaled(n)
    p = sample_starts(sc, n, 1, 1)[0]
    q = hex_layout(sc, n).slots_world
    a = coverage_time_bound(sc, p, q, method="sparse")
    b = coverage_time_bound(sc, p, q, method="dense")
    np.testing.assert_array_equal(a.steps, b.steps)
    np.testing.assert_array_equal(a.counts, b.counts)
    assert a.full_time_s == b.full_time_s == rest_makespan_for(sc, p, q).time_s


def test_method_is_checked():
    sc = Scenario()
    p = sample_starts(sc, 5, 0, 1)[0]
    with pytest.raises(ValueError, match="method"):
        rest_makespan_for(sc, p, hex_layout(sc, 5).slots_world, method="fast")
    assert math.isfinite(rest_makespan_for(sc, p, hex_layout(sc, 5).slots_world).time_s)


# ------------------------------------- certified lower bound, budgets, swap optimality
def _dense_bottleneck_distance(p, q):
    _, value = bottleneck_assignment(cdist(p, q))
    return value


@pytest.mark.parametrize("n,m,seed", [(6, 6, 0), (7, 9, 1), (40, 40, 2), (60, 75, 3)])
def test_distance_lower_bound_never_exceeds_the_bottleneck(n, m, seed):
    from planner.assign import bottleneck_distance_lower_bound

    rng = np.random.default_rng(seed)
    p = rng.uniform(-50, 50, (n, 3)) * [3.0, 1.0, 1.0]  # a box wider than the slots
    q = rng.uniform(0, 20, (m, 3)) + [60.0, 0.0, 0.0]
    exact = _dense_bottleneck_distance(p, q)
    bound, nearest = bottleneck_distance_lower_bound(p, q, directions=128)
    assert bound <= exact
    np.testing.assert_allclose(nearest, cdist(p, q).min(axis=1), rtol=1e-12)
    assert bound >= nearest.max() - 1e-6  # at least the nearest-slot bound
    if m == n:
        assert bound >= cdist(p, q).min(axis=0).max() - 1e-6  # every slot is filled


def test_half_space_bound_is_hall_on_a_line():
    from planner.assign import bottleneck_distance_lower_bound

    # three UAVs at 0, one slot near them and two far along +x: each UAV's nearest slot is
    # 1 m away, but two of the three must go 10 m or more (Hall on a half-space)
    p = np.array([[0.0, 0, 0], [0, 0.5, 0], [0, -0.5, 0]])
    q = np.array([[1.0, 0, 0], [10.0, 0, 0], [11.0, 0, 0]])
    exact = _dense_bottleneck_distance(p, q)
    bound, nearest = bottleneck_distance_lower_bound(p, q, directions=256)
    assert nearest.max() < 1.2
    assert 9.0 < bound <= exact


def _rest_dyn(sc):
    return {"dt": sc.dt, "v_max": sc.v_max, "a_max": sc.a_max, "arrive_tol": sc.arrive_tolerance}


@pytest.mark.parametrize("n,seed", [(120, 0), (200, 1)])
def test_sparse_makespan_budget_gives_a_labelled_lower_bound(n, seed):
    from planner.bounds.makespan import rest_makespan

    sc = Scenario.scaled(n)
    p = sample_starts(sc, n, seed, 1)[0]
    q = hex_layout(sc, n).slots_world
    dense = rest_makespan(p, q, method="dense", **_rest_dyn(sc))
    assert dense.exact and dense.method == "dense"
    lower = rest_makespan(p, q, method="sparse", max_work=0, **_rest_dyn(sc))
    assert not lower.exact and lower.method == "lower bound" and lower.assignment is None
    assert lower.steps <= dense.steps
    f = _steps_fn(sc)
    np.testing.assert_array_equal(np.round(lower.times_s / sc.dt).astype(int),
                                  f(cdist(p, q).min(axis=1)))
    assert lower.to_dict()["exact"] is False and lower.to_dict()["assignment"] is None
    full = rest_makespan(p, q, method="sparse", max_work=None, **_rest_dyn(sc))
    assert full.exact and full.method == "sparse" and full.steps == dense.steps


def test_makespan_max_work_is_checked():
    from planner.bounds.makespan import rest_makespan

    sc = Scenario()
    p = sample_starts(sc, 5, 0, 1)[0]
    with pytest.raises(ValueError, match="max_work"):
        rest_makespan(p, hex_layout(sc, 5).slots_world, max_work=-1, **_rest_dyn(sc))


def test_swap_violation_against_a_loop():
    from planner.assign import swap_violation

    rng = np.random.default_rng(5)
    s = rng.uniform(-30, 30, (40, 3))
    g = rng.uniform(0, 10, (40, 3))
    by_loop = max([0.0] + [-float(np.dot(s[i] - s[j], g[i] - g[j]))
                           for i in range(40) for j in range(40)])
    assert swap_violation(s, g, chunk=7) == pytest.approx(by_loop, rel=1e-12)
    assert by_loop > 0  # random goals: some swap helps
    a = min_sum_squares_assignment(s, g)
    assert swap_violation(s, g[a]) <= 1e-9  # the optimum: CAPT's condition


@pytest.mark.parametrize("seed", range(3))
def test_sparse_sum_of_squares_certified_at_400(seed):
    from planner.assign import swap_violation

    rng = np.random.default_rng(10 + seed)
    p = rng.uniform(-200, 200, (400, 3))
    q = rng.uniform(0, 60, (400, 3))
    info = {}
    a = min_sum_squares_assignment_sparse(p, q, info=info)
    b = min_sum_squares_assignment(p, q, method="dense")
    assert info["fallback"] is False
    assert 0.0 <= info["gap"] <= 1e-9 * info["cost"]
    assert _sos(p, q, a) == pytest.approx(_sos(p, q, b), rel=1e-11)
    assert _sos(p, q, a) - _sos(p, q, b) <= info["gap"] + 1e-6  # the certificate holds
    assert swap_violation(p, q[a]) <= info["gap"] / 2 + 1e-6
    np.testing.assert_array_equal(min_sum_squares_assignment(p, q, method="sparse"), a)


def test_sparse_sum_of_squares_with_spare_slots_equals_dense():
    # m > n: certified or, when the auction gives up, the dense fallback; optimal either way
    rng = np.random.default_rng(21)
    p = rng.uniform(-200, 200, (300, 3))
    q = rng.uniform(0, 60, (330, 3))
    info = {}
    a = min_sum_squares_assignment_sparse(p, q, info=info)
    assert len(np.unique(a)) == 300 and a.max() < 330
    assert _sos(p, q, a) == pytest.approx(_sos(p, q, min_sum_squares_assignment(p, q)),
                                          rel=1e-11)
    assert info["fallback"] is False or isinstance(info["fallback"], str)


# ------------------------------------------------------ multiscale sum-of-squares (N = 10 000)
def _multiscale(p, q, **kw):
    from planner.assign import min_sum_squares_assignment_multiscale

    info = {}
    return min_sum_squares_assignment_multiscale(p, q, info=info, **kw), info


@pytest.mark.parametrize("n,seed,planar", [(200, 0, False), (500, 1, False), (1000, 2, False),
                                           (300, 3, True), (800, 4, True)])
def test_multiscale_sum_of_squares_equals_dense(n, seed, planar):
    from planner.assign import swap_violation

    rng = np.random.default_rng(seed)
    p = rng.uniform(-200, 200, (n, 3))
    q = rng.uniform(0, 60, (n, 3))
    if planar:  # slots on a tilted plane: the search runs on the in-plane projections
        q[:, 2] = 0.3 * q[:, 0] - 0.2 * q[:, 1] + 5.0
    a, info = _multiscale(p, q, coarsest=40)  # several levels even at these n
    b = min_sum_squares_assignment(p, q)
    assert len(info["sizes"]) >= 2 and info["sizes"][-1] == n
    assert info["fallback"] is False
    assert sorted(a.tolist()) == list(range(n))
    assert _sos(p, q, a) == pytest.approx(_sos(p, q, b), rel=1e-9)
    assert info["cost"] - info["dual"] >= -1e-9 * info["cost"]  # weak duality, to rounding
    assert 0.0 <= info["gap"] <= 1e-9 * info["cost"]
    assert info["dual"] <= _sos(p, q, b) * (1 + 1e-12)  # D bounds the true optimum
    np.testing.assert_array_equal(a, b)  # continuous random data: the optimum is unique
    assert swap_violation(p, q[a]) <= info["gap"] / 2 + 1e-6


def test_multiscale_sum_of_squares_on_the_scaled_engagement_at_2000():
    n = 2000
    sc = Scenario.scaled(n)
    p = sample_starts(sc, n, 0, 1)[0]
    q = hex_layout(sc, n).slots_world
    a, info = _multiscale(p, q)
    assert info["fallback"] is False and len(info["sizes"]) >= 2
    assert 0.0 <= info["gap"] <= 1e-9 * info["cost"]
    np.testing.assert_array_equal(a, min_sum_squares_assignment(p, q))
    # "auto" picks it from MULTISCALE_FROM_N UAVs (as many slots)
    np.testing.assert_array_equal(min_sum_squares_assignment(p, q, method="auto"), a)


def test_multiscale_falls_back_to_dense_when_the_certificate_fails(monkeypatch):
    import planner.assign.multiscale as assign

    rng = np.random.default_rng(7)
    p = rng.uniform(-200, 200, (300, 3))
    q = rng.uniform(0, 60, (300, 3))
    # a wrong reduction (mirrored, flattened starts): the search solves another problem,
    # and the certificate on the original points must catch it
    monkeypatch.setattr(assign, "_coplanar_coords",
                        lambda p, q: (p[:, :2] * np.array([1.0, -1.0]), q[:, :2]))
    a, info = _multiscale(p, q, coarsest=50)
    assert isinstance(info["fallback"], str) and "original points" in info["fallback"]
    np.testing.assert_array_equal(a, min_sum_squares_assignment(p, q))


def test_multiscale_small_and_spare_slot_cases():
    rng = np.random.default_rng(8)
    p = rng.uniform(-50, 50, (1, 3))
    a, info = _multiscale(p, rng.uniform(0, 5, (1, 3)))
    assert a.tolist() == [0] and info["fallback"] is False
    p = rng.uniform(-50, 50, (40, 2))  # 2-D points, slots collinear
    q = np.column_stack([np.arange(40.0), np.zeros(40)])
    a, info = _multiscale(p, q, coarsest=10)
    assert info["fallback"] is False
    assert _sos(p, q, a) == pytest.approx(_sos(p, q, min_sum_squares_assignment(p, q)),
                                          rel=1e-9)
    p = rng.uniform(-200, 200, (100, 3))
    q = rng.uniform(0, 60, (120, 3))  # spare slots: the sparse solver
    a, info = _multiscale(p, q)
    assert _sos(p, q, a) == pytest.approx(_sos(p, q, min_sum_squares_assignment(p, q)),
                                          rel=1e-9)
    with pytest.raises(ValueError, match="coarsest"):
        _multiscale(p, q, coarsest=0)
    with pytest.raises(ValueError, match="method"):
        min_sum_squares_assignment(p, q, method="fast")


def test_lifted_min_equals_brute_force():
    from planner.assign.auction import lifted_min as _lifted_min

    rng = np.random.default_rng(9)
    for d in (2, 3):
        a = rng.normal(size=(600, d)) * 100
        b = rng.normal(size=(250, d)) * 300
        lift = 3.0 * np.sum(a ** 2, axis=1) + 0.5 * a[:, 0] * a[:, 1]  # psd quadratic,
        lift = lift - lift.min() + rng.uniform(0, 100, 600)  # the case the fit flattens
        for lf in (lift, np.zeros(600)):
            vals, idx = _lifted_min(a, lf, b, 3)
            full = cdist(b, a, "sqeuclidean") + lf[None, :]
            np.testing.assert_allclose(vals, np.sort(full, axis=1)[:, :3], rtol=1e-12)
            np.testing.assert_array_equal(idx[:, 0], np.argmin(full, axis=1))


def test_auto_stays_dense_below_the_threshold_and_assign_slots_uses_it(monkeypatch):
    import planner.assign.sum_squares as assign
    from planner.plans import assign_slots

    calls = []
    real = assign.min_sum_squares_assignment_multiscale
    monkeypatch.setattr(assign, "min_sum_squares_assignment_multiscale",
                        lambda *a, **kw: calls.append(len(a[0])) or real(*a, **kw))
    rng = np.random.default_rng(11)
    p = rng.uniform(-100, 100, (300, 3))
    q = rng.uniform(0, 40, (300, 3))
    np.testing.assert_array_equal(assign.min_sum_squares_assignment(p, q, method="auto"),
                                  assign.min_sum_squares_assignment(p, q))
    assert calls == []
    monkeypatch.setattr(assign, "MULTISCALE_FROM_N", 300)
    goals, _ = assign_slots(p[None], q)
    assert calls == [300]
    np.testing.assert_array_equal(goals[0], q[assign.min_sum_squares_assignment(p, q)])
