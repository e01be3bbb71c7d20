"""Tests of the compact (circle packing) and capture NLP layouts (docs/model.md §8.3-§8.5):
records, determinism under load, capture never below hex, failures and bad input."""

from __future__ import annotations

import dataclasses
import math
import multiprocessing as mp

import casadi as ca
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial.distance import pdist

from planner.layouts import compact, nlp, problems, search, series
from planner.layouts.base import altitude_halfplane
from planner.layouts.build import build_layout
from planner.layouts.lattice import hex_points
from planner.layouts.nlp import NlpFailure, NlpResult, SearchBudget, solve_capture, solve_compact
from planner.layouts.records import RADIUS, RECORDS
from planner.model.geometry import capture_prob, disk_capture_prob, enclosing_radius
from planner.model.rng import layout_rng
from planner.model.scenario import Scenario

R_S = 2.0  # [m] safety radius of the tests (the scenario default)
#: sizes whose record the default budget must reach in this file (analysis.records_check
#: covers every n <= 50 at seeds 0-4)
RECORD_NS = [2, 3, 4, 5, 6, 7, 8, 10, 12, 13, 15, 19, 20, 31]
SMALL = SearchBudget(starts=1, hops=8)  # a quick search where the test is not about quality


def _check_layout(res: NlpResult, n: int, r: float, halfplane=None) -> None:
    """Independent feasibility check (scipy pdist, not the solver's own helpers)."""
    assert isinstance(res, NlpResult)
    assert res.slots.shape == (n, 2) and res.slots.dtype == np.float64
    assert np.all(np.isfinite(res.slots))
    if n >= 2:
        assert pdist(res.slots).min() >= 2 * r - 1e-9  # polished: exactly feasible
    if halfplane is not None:
        g, h = np.asarray(halfplane[0], float), float(halfplane[1])
        assert np.all(res.slots @ g >= h - 1e-9)
    d = np.linalg.norm(res.slots, axis=1)
    assert np.all(np.diff(d) >= -1e-9), "slots must come nearest T1 first"
    assert res.solver == "ipopt" and res.solve_s >= 0.0
    assert res.starts >= (0 if n == 1 else 1)


# ----------------------------------------------------------------------------- records
def test_records_table_matches_closed_forms():
    assert set(range(1, 51)) <= set(RECORDS)
    assert RECORDS[7] == pytest.approx(3.0, rel=1e-15)
    assert RECORDS[13] == pytest.approx(2 + math.sqrt(5), rel=1e-15)
    assert RECORDS[19] == pytest.approx(1 + math.sqrt(2) + math.sqrt(6), rel=1e-15)
    assert RECORDS[4] == pytest.approx(1 + math.sqrt(2), rel=1e-15)
    assert all(RECORDS[n] == 1.0 / RADIUS[n] for n in RECORDS)
    # more circles never fit a smaller container
    ns = sorted(RECORDS)
    assert all(RECORDS[a] <= RECORDS[b] for a, b in zip(ns, ns[1:]))


@pytest.mark.parametrize("n", RECORD_NS)
def test_compact_reaches_packing_record_with_default_budget(n):
    res = solve_compact(n, R_S, rng=layout_rng(0, n))
    _check_layout(res, n, R_S)
    ratio = res.objective / R_S
    assert ratio == pytest.approx(RECORDS[n], rel=1e-4)
    assert ratio >= RECORDS[n] * (1 - 1e-9)  # feasible layouts cannot beat the record
    assert res.objective == pytest.approx(enclosing_radius(res.slots, R_S), rel=1e-12)
    assert res.success


def test_compact_single_slot_is_trivial():
    res = solve_compact(1, R_S, rng=np.random.default_rng(0))
    np.testing.assert_array_equal(res.slots, np.zeros((1, 2)))
    assert res.objective == R_S and res.starts == 0 and res.success


# ----------------------------------------------------------------------------- determinism
def _spin(stop) -> None:  # pragma: no cover - runs in a child process
    x = 0
    while not stop.is_set():
        x = (x * 1103515245 + 12345) % 2147483648


class _CpuLoad:
    """Two busy-loop processes (one per core of the test machine) while the block runs."""

    def __enter__(self):
        ctx = mp.get_context("spawn")
        self.stop = ctx.Event()
        self.procs = [ctx.Process(target=_spin, args=(self.stop,), daemon=True)
                      for _ in range(2)]
        for p in self.procs:
            p.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        for p in self.procs:
            p.join(timeout=10)
            if p.is_alive():
                p.terminate()


def test_compact_is_bit_identical_under_cpu_load():
    a = solve_compact(10, R_S, rng=layout_rng(3, 10))  # the default budget
    with _CpuLoad():
        b = solve_compact(10, R_S, rng=layout_rng(3, 10))
    assert np.array_equal(a.slots, b.slots)
    assert (a.objective, a.starts, a.hops, a.iterations) == \
        (b.objective, b.starts, b.hops, b.iterations)


def test_capture_is_bit_identical_under_cpu_load():
    budget = SearchBudget(hops=12)
    compact.forget()  # compute the compact seed afresh each time
    a = solve_capture(9, R_S, 3.0, rng=layout_rng(4, 9), budget=budget)
    compact.forget()
    with _CpuLoad():
        b = solve_capture(9, R_S, 3.0, rng=layout_rng(4, 9), budget=budget)
    c = solve_capture(9, R_S, 3.0, rng=layout_rng(4, 9), budget=budget)  # remembered seed
    for other in (b, c):
        assert np.array_equal(a.slots, other.slots)
        assert (a.objective, a.starts, a.hops, a.iterations) == \
            (other.objective, other.starts, other.hops, other.iterations)


def test_different_seeds_explore_differently():
    a = solve_compact(9, R_S, rng=layout_rng(0, 9))  # the default budget reaches the record
    b = solve_compact(9, R_S, rng=layout_rng(1, 9))
    assert not np.array_equal(a.slots, b.slots)  # same record, other rotation
    assert a.objective == pytest.approx(b.objective, rel=1e-6)


def test_search_ends_on_counts():
    res = solve_compact(12, R_S, rng=layout_rng(0, 12), budget=SearchBudget(starts=1, hops=7))
    assert res.hops == 7
    res = solve_compact(12, R_S, rng=layout_rng(0, 12), budget=SearchBudget(hops=7))
    assert res.hops == 2 * 7  # two chains by default at n = 12
    res = solve_compact(12, R_S, rng=layout_rng(0, 12), budget=SearchBudget(patience=3))
    assert 2 * 3 <= res.hops < 2 * SearchBudget().resolve("compact", 12).patience
    res = solve_compact(12, R_S, rng=layout_rng(0, 12), budget=SearchBudget(starts=1, hops=0))
    assert res.hops == 0 and res.starts == 1


def test_refine_chains_go_on_from_the_best():
    budget = SearchBudget(starts=1, hops=6)
    plain = solve_compact(12, R_S, rng=layout_rng(0, 12), budget=budget)
    more = solve_compact(12, R_S, rng=layout_rng(0, 12),
                         budget=dataclasses.replace(budget, refine=2))
    assert more.hops == 3 * 6 and more.starts >= plain.starts + 2  # one solve from the best
    assert more.objective <= plain.objective  # the first chain is the same, then only gains


def test_time_cap_is_an_explicit_opt_in():
    assert SearchBudget().time_cap_s is None
    # a cap that has passed before the first hop ends the search after one start
    res = solve_compact(12, R_S, rng=layout_rng(0, 12), budget=SearchBudget(time_cap_s=1e-9))
    assert res.hops == 0 and res.starts == 1
    _check_layout(res, 12, R_S)


# ----------------------------------------------------------------------------- capture
def _hex_capture(n: int, sigma: float, scenario: Scenario) -> float:
    g, h = altitude_halfplane(scenario)
    pts = hex_points(n, 2 * scenario.safety_radius, keep=lambda p: p @ g >= h - 1e-9)
    return capture_prob(pts, scenario.safety_radius, sigma)


def test_capture_not_below_hex_at_n20_sigma2():
    """Regression: with a wall-clock budget IPOPT stopped at Maximum_Iterations_Exceeded and
    capture reported 0.8062 against hex 0.9072."""
    sc = Scenario()
    lay = build_layout(sc, "capture", 20, sigma=2.0, seed=0, budget=SMALL)
    hex_lay = build_layout(sc, "hex", 20)
    hex_value = capture_prob(hex_lay.slots_plane, sc.safety_radius, 2.0)
    assert hex_value == pytest.approx(0.9072, abs=1e-4)
    assert capture_prob(lay.slots_plane, sc.safety_radius, 2.0) >= hex_value - 1e-12


@pytest.mark.parametrize("n, sigma", [(5, 1.0), (12, 1.5), (16, 4.0), (24, 2.5), (30, 8.0)])
def test_capture_not_below_hex_or_compact(n, sigma):
    sc = Scenario()
    hp = altitude_halfplane(sc)
    comp = solve_compact(n, R_S, rng=layout_rng(0, n), halfplane=hp, budget=SMALL)
    cap = solve_capture(n, R_S, sigma, rng=layout_rng(0, n), halfplane=hp, budget=SMALL)
    _check_layout(cap, n, R_S, hp)
    assert cap.objective == capture_prob(cap.slots, R_S, sigma)
    assert cap.objective >= _hex_capture(n, sigma, sc) - 1e-12
    # the compact seed of the capture search is the compact layout of the same seed
    assert cap.objective >= capture_prob(comp.slots, R_S, sigma) - 1e-12
    assert cap.objective <= 1 - math.exp(-n * R_S**2 / (2 * sigma**2)) + 1e-12


def test_capture_improves_on_compact_where_they_differ():
    comp = solve_compact(12, R_S, rng=layout_rng(0, 12), budget=SMALL)
    cap = solve_capture(12, R_S, 5.0, rng=layout_rng(0, 12), budget=SMALL)
    assert cap.objective > capture_prob(comp.slots, R_S, 5.0) + 1e-4
    assert cap.success


def test_series_disk_mass_matches_noncentral_chi_square():
    rng = np.random.default_rng(3)
    for sigma in (0.3, 1.0, 2.0, 7.0, 100.0):
        centres = rng.normal(scale=3 * sigma + 4.0, size=(50, 2))
        centres[0] = 0.0
        np.testing.assert_allclose(series.disk_mass_series(centres, R_S, sigma),
                                   disk_capture_prob(centres, R_S, sigma),
                                   rtol=1e-10, atol=1e-13)


@pytest.mark.parametrize("sigma", [0.5, 2.0, 9.0])
def test_casadi_series_and_capture_nlp_objective_match_exact_mass(sigma):
    """The CasADi expression inside the NLP, not a numpy twin: the series as an SX function,
    and the capture NLP's objective at its start (IPOPT with no iteration)."""
    n, r = 6, R_S
    c = series.series_coefficients(sigma / r)
    centres = np.random.default_rng(5).normal(scale=2 * sigma + 3.0, size=(n, 2))
    exact = disk_capture_prob(centres, r, sigma)
    sq = ca.SX.sym("sq", n)
    fn = ca.Function("mass", [sq], [series.disk_mass(sq, c, 0.5 * (r / sigma) ** 2, xp=ca)])
    got = np.asarray(fn(np.sum((centres / r) ** 2, axis=1))).ravel()
    np.testing.assert_allclose(got, exact, rtol=1e-10, atol=1e-13)
    prob = problems.capture_nlp(n, False, len(c), 0)
    sol = prob.solver(x0=(centres / r).ravel(), p=np.r_[c, 0.5 * (r / sigma) ** 2],
                      lbg=prob.lbg, ubg=prob.ubg, lbx=prob.lbx, ubx=prob.ubx)
    assert -float(sol["f"]) * n * c[0] == pytest.approx(exact.sum(), rel=1e-10, abs=1e-13)


def test_capture_stays_near_t1_when_the_ground_binds():
    """Regression: with the ground constraint binding (n = 45), the interior-point barrier
    once pushed the whole capture layout into the flat far field (capture ~ 0)."""
    hp = altitude_halfplane(Scenario())
    budget = SearchBudget(starts=1, hops=2)
    comp = solve_compact(45, R_S, rng=layout_rng(0, 45), halfplane=hp, budget=budget)
    cap = solve_capture(45, R_S, 5.0, rng=layout_rng(0, 45), halfplane=hp, budget=budget)
    _check_layout(cap, 45, R_S, hp)
    assert cap.objective >= capture_prob(comp.slots, R_S, 5.0)
    assert np.linalg.norm(cap.slots, axis=1).max() < 2 * np.linalg.norm(comp.slots, axis=1).max()


# ----------------------------------------------------------------------------- feasibility
@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(2, 12), seed=st.integers(0, 2**16), radius=st.sampled_from([0.5, 2.0]))
def test_compact_layout_is_feasible(n, seed, radius):
    res = solve_compact(n, radius, rng=np.random.default_rng(seed), budget=SMALL)
    _check_layout(res, n, radius)
    assert res.objective == pytest.approx(radius + np.max(np.linalg.norm(res.slots, axis=1)))
    assert res.objective / radius >= RECORDS[n] * (1 - 1e-9)


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(2, 8), seed=st.integers(0, 2**16),
       angle=st.floats(0.0, 2 * math.pi), h=st.floats(-8.0, 4.0), scale=st.floats(0.5, 3.0))
def test_compact_layout_respects_random_halfplane(n, seed, angle, h, scale):
    g = scale * np.array([math.cos(angle), math.sin(angle)])
    res = solve_compact(n, R_S, rng=np.random.default_rng(seed), halfplane=(g, h),
                        budget=SMALL)
    _check_layout(res, n, R_S, (g, h))


@settings(max_examples=5, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(2, 9), seed=st.integers(0, 2**16), sigma=st.sampled_from([1.0, 3.0, 8.0]),
       h=st.sampled_from([None, -3.0, 1.0]))
def test_capture_layout_is_feasible(n, seed, sigma, h):
    hp = None if h is None else ((0.0, 1.0), h)
    res = solve_capture(n, R_S, sigma, rng=np.random.default_rng(seed), halfplane=hp,
                        budget=SMALL)
    _check_layout(res, n, R_S, hp)
    assert res.objective == pytest.approx(capture_prob(res.slots, R_S, sigma), rel=1e-12)


def test_compact_halfplane_pushes_slots_up():
    halfplane = (np.array([0.0, 1.0]), -6.0)
    res = solve_compact(20, R_S, rng=layout_rng(1, 20), halfplane=halfplane, budget=SMALL)
    _check_layout(res, 20, R_S, halfplane)
    assert np.isclose(np.min(res.slots[:, 1]), -6.0, atol=1e-6)  # the ground binds
    assert res.objective / R_S > RECORDS[20]


def test_compact_halfplane_excluding_the_origin_shifts_the_layout():
    g, h = np.array([0.0, 2.0]), 6.0  # b >= 3 m: T1 itself is below the ground
    res = solve_compact(6, R_S, rng=layout_rng(2, 6), halfplane=(g, h), budget=SMALL)
    _check_layout(res, 6, R_S, (g, h))
    assert np.min(res.slots[:, 1]) >= 3.0 - 1e-9


def test_single_slot_with_halfplane_is_nearest_admissible_point():
    g, h = np.array([3.0, 4.0]), 10.0  # |g| = 5: the line is 2 m from T1 along (0.6, 0.8)
    for res in (solve_compact(1, R_S, rng=np.random.default_rng(0), halfplane=(g, h)),
                solve_capture(1, R_S, 3.0, rng=np.random.default_rng(0), halfplane=(g, h))):
        np.testing.assert_allclose(res.slots, [[1.2, 1.6]], atol=1e-9)
    res = solve_compact(1, R_S, rng=np.random.default_rng(0), halfplane=(g, -1.0))
    np.testing.assert_array_equal(res.slots, np.zeros((1, 2)))


def test_vacuous_zero_halfplane_is_no_constraint():
    res = solve_compact(3, R_S, rng=np.random.default_rng(0), halfplane=((0.0, 0.0), -1.0),
                        budget=SMALL)
    assert res.objective / R_S == pytest.approx(RECORDS[3], rel=1e-6)


# ----------------------------------------------------------------------------- results
def test_result_is_frozen_and_counts_the_work():
    res = solve_compact(3, R_S, rng=np.random.default_rng(0), budget=SMALL)  # one chain
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.objective = 0.0  # type: ignore[misc]
    assert res.status == "Solve_Succeeded" and res.iterations > 0 and res.hops == 8


def test_build_layout_takes_a_budget():
    sc = Scenario()
    a = build_layout(sc, "compact", 10, seed=2, budget=SMALL)
    b = build_layout(sc, "compact", 10, seed=2, budget=SMALL)
    assert np.array_equal(a.slots_plane, b.slots_plane)
    with pytest.raises(TypeError):
        build_layout(sc, "compact", 10, seed=2, time_budget_s=1.0)  # the old wall budget
    with pytest.raises(ValueError, match=r"^budget\b"):
        build_layout(sc, "compact", 10, budget={"hops": 3})


def test_failure_raises_with_last_status(monkeypatch):
    def infeasible(nlp_, x0, params, best, n, hp):
        best.starts += 1
        best.last_status = "Infeasible_Problem_Detected"
        return None, best.last_status

    monkeypatch.setattr(search, "run_ipopt", infeasible)
    for solve in (lambda: solve_compact(5, R_S, rng=np.random.default_rng(0), budget=SMALL),
                  lambda: solve_capture(5, R_S, 3.0, rng=np.random.default_rng(0),
                                        budget=SMALL)):
        with pytest.raises(NlpFailure, match="Infeasible_Problem_Detected") as info:
            solve()
        assert info.value.status == "Infeasible_Problem_Detected"
        assert isinstance(info.value, RuntimeError)
    with pytest.raises(NlpFailure):
        build_layout(Scenario(), "compact", 5, budget=SMALL)


def test_iteration_limit_reaches_ipopt():
    """max_ipopt_iter = 1 leaves every solve unconverged; the layout is still feasible
    (polished) when kept, and the status says what happened."""
    try:
        res = solve_compact(8, R_S, rng=layout_rng(0, 8),
                            budget=SearchBudget(hops=3, max_ipopt_iter=1))
    except NlpFailure as exc:
        assert exc.status == "Maximum_Iterations_Exceeded"
    else:
        _check_layout(res, 8, R_S)
        assert res.status == "Maximum_Iterations_Exceeded" and not res.success
        assert res.iterations <= res.starts


# ----------------------------------------------------------------------------- bad input
RNG = np.random.default_rng(0)


@pytest.mark.parametrize("kwargs, name", [
    (dict(n=0), "n"), (dict(n=-3), "n"), (dict(n=2.5), "n"), (dict(n=3.0), "n"),
    (dict(n=True), "n"), (dict(n="4"), "n"),
    (dict(safety_radius=0.0), "safety_radius"), (dict(safety_radius=-1.0), "safety_radius"),
    (dict(safety_radius=math.nan), "safety_radius"),
    (dict(safety_radius=math.inf), "safety_radius"),
    (dict(halfplane=((0.0, 0.0), 1.0)), "halfplane"),
    (dict(halfplane=((1.0,), 0.0)), "halfplane"),
    (dict(halfplane=((math.nan, 1.0), 0.0)), "halfplane"),
    (dict(halfplane=((0.0, 1.0), math.inf)), "halfplane"),
    (dict(halfplane=(0.0, 1.0, 2.0)), "halfplane"),
    (dict(halfplane="ground"), "halfplane"),
    (dict(budget=5.0), "budget"), (dict(budget={"hops": 3}), "budget"),
    (dict(rng=0), "rng"), (dict(rng=None), "rng"),
])
def test_bad_input_raises_value_error_naming_parameter(kwargs, name):
    base = dict(n=4, safety_radius=R_S, rng=RNG)
    for solve, extra in ((solve_compact, {}), (solve_capture, {"sigma": 3.0})):
        args = {**base, **extra, **kwargs}
        with pytest.raises(ValueError, match=rf"^{name}\b"):
            solve(**args)


@pytest.mark.parametrize("kwargs, name", [
    (dict(starts=-1), "starts"), (dict(starts=1.5), "starts"), (dict(hops=-2), "hops"),
    (dict(hops=True), "hops"), (dict(patience=0), "patience"), (dict(patience=2.0), "patience"),
    (dict(refine=-1), "refine"), (dict(refine=0.5), "refine"),
    (dict(max_ipopt_iter=0), "max_ipopt_iter"), (dict(max_ipopt_iter="9"), "max_ipopt_iter"),
    (dict(time_cap_s=0.0), "time_cap_s"), (dict(time_cap_s=-1.0), "time_cap_s"),
    (dict(time_cap_s=math.nan), "time_cap_s"), (dict(time_cap_s="5"), "time_cap_s"),
])
def test_bad_budget_raises_value_error_naming_field(kwargs, name):
    with pytest.raises(ValueError, match=rf"^{name}\b"):
        SearchBudget(**kwargs)


def test_budget_is_frozen_and_resolves_per_size():
    b = SearchBudget()
    with pytest.raises(dataclasses.FrozenInstanceError):
        b.hops = 3  # type: ignore[misc]
    small, large = b.resolve("compact", 10), b.resolve("compact", 40)
    assert large.hops > small.hops and small.patience is not None
    assert SearchBudget(hops=5, patience=2).resolve("capture", 40).hops == 5
    # above 45 disks: more chains, more patience, and chains from the best
    assert (b.resolve("compact", 45).refine, b.resolve("compact", 46).refine) == (0, 2)
    assert b.resolve("compact", 46).starts > b.resolve("compact", 45).starts
    assert SearchBudget(refine=0).resolve("compact", 49).refine == 0


@pytest.mark.parametrize("sigma", [0.0, -1.0, math.nan, math.inf, "wide"])
def test_bad_sigma_raises_value_error(sigma):
    with pytest.raises(ValueError, match=r"^sigma\b"):
        solve_capture(4, R_S, sigma, rng=RNG)


def test_tiny_sigma_is_rejected_by_name():
    with pytest.raises(ValueError, match=r"^sigma\b"):
        solve_capture(4, R_S, 0.01, rng=RNG)


def test_facade_reexports():
    assert nlp.solve_compact is solve_compact and nlp.NlpFailure is search.NlpFailure
