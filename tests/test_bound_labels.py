"""Labels and work budgets of the bounds: the solve report says whether its makespan bound is
the exact bottleneck or the capped search's certified lower bound, and the coverage-over-time
bound stops on a work budget with a certified upper bound labelled ``exact=False``."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from planner import solve
from planner.assign import bottleneck_assignment
from planner.bounds import makespan as makespan_mod
from planner.bounds.coverage_time import (COVERAGE_MAX_WORK, SPARSE_PAIR_WORK,
                                          coverage_time_bound, matching_size)
from planner.bounds.makespan import rest_makespan, rest_makespan_for
from planner.bounds.rest import rest_to_rest_steps
from planner.layouts.lattice import hex_layout
from planner.model.scenario import Scenario
from planner.plans import sample_starts

SC = Scenario()


def _steps(sc, p, q) -> np.ndarray:
    """Rest-to-rest steps of every pair, straight from the closed form."""
    d = np.linalg.norm(p[:, None, :] - q[None, :, :], axis=-1)
    return np.asarray(rest_to_rest_steps(d, dt=sc.dt, v_max=sc.v_max, a_max=sc.a_max,
                                         arrive_tol=sc.arrive_tolerance), dtype=np.int64)


def _dyn(sc) -> dict:
    return dict(dt=sc.dt, v_max=sc.v_max, a_max=sc.a_max, arrive_tol=sc.arrive_tolerance)


# ---------------------------------------------------------------- the makespan label
def test_small_report_says_exact_and_matches_an_independent_bottleneck(capsys):
    n = 7
    assert solve.main(["--n", str(n), "--method", "hex", "--json", "-"]) == 0
    doc = json.loads(capsys.readouterr().out)
    b = doc["bounds"]
    assert b["makespan_exact"] == {"hex": True} and b["makespan_method"] == {"hex": "dense"}
    # the value is the bottleneck of the pair-step matrix of trial 0's starts
    p = sample_starts(SC, n, 0, 1)[0]
    _, value = bottleneck_assignment(_steps(SC, p, hex_layout(SC, n).slots_world))
    assert b["makespan_min_s"]["hex"] == pytest.approx(value * SC.dt)
    assert solve.main(["--n", str(n), "--method", "hex"]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if "makespan >=" in x)
    assert solve.EXACT_LABEL in line and "lower bound" not in line


@pytest.mark.parametrize("n,seed", [(30, 0), (60, 1)])
def test_capped_search_is_labelled_lower_bound_and_is_below_the_exact_value(n, seed):
    sc = Scenario.scaled(n)
    p = sample_starts(sc, n, seed, 1)[0]
    q = hex_layout(sc, n).slots_world
    low = rest_makespan(p, q, method="sparse", max_work=0, **_dyn(sc))
    full = rest_makespan(p, q, method="sparse", max_work=None, **_dyn(sc))
    _, value = bottleneck_assignment(_steps(sc, p, q))  # independent, dense
    assert full.exact and full.steps == value
    assert not low.exact and low.method == "lower bound" and low.assignment is None
    assert low.time_s <= full.time_s
    # the report line names each kind for what it is
    bounds = {"makespan_min_s": {"capped": low.time_s, "exact": full.time_s},
              "makespan_exact": {"capped": low.exact, "exact": full.exact}}
    line = solve._makespan_line(bounds, seed)
    capped, exact = line.split("exact: ")
    assert solve.LOWER_LABEL in capped and solve.EXACT_LABEL not in capped
    assert solve.EXACT_LABEL in exact and solve.LOWER_LABEL not in exact


def _force_capped_makespan(monkeypatch):
    """Every rest-to-rest makespan bound through the sparse path with no work allowed."""
    import planner.assign.common

    original = makespan_mod.rest_makespan_for
    monkeypatch.setattr(planner.assign.common, "DENSE_MAX_PAIRS", 0)
    monkeypatch.setattr(makespan_mod, "rest_makespan_for",
                        lambda sc, starts, slots, **kw: original(sc, starts, slots, max_work=0))


def test_report_and_json_say_lower_bound_when_the_cap_stops_the_search(monkeypatch, capsys):
    argv = ["--n", "7", "--method", "hex", "--json", "-"]
    assert solve.main(argv) == 0
    exact = json.loads(capsys.readouterr().out)["bounds"]
    _force_capped_makespan(monkeypatch)
    assert solve.main(argv) == 0
    capped = json.loads(capsys.readouterr().out)["bounds"]
    assert capped["makespan_exact"] == {"hex": False}
    assert capped["makespan_method"] == {"hex": "lower bound"}
    assert capped["makespan_min_s"]["hex"] <= exact["makespan_min_s"]["hex"]
    assert solve.main(argv[:-2]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if "makespan >=" in x)
    assert solve.LOWER_LABEL in line and solve.EXACT_LABEL not in line


def test_simulation_bound_column_says_how_many_trials_are_capped(monkeypatch, capsys):
    argv = ["--n", "5", "--method", "hex", "--simulate", "--trials", "2"]
    assert solve.main(argv + ["--json", "-"]) == 0
    runs = json.loads(capsys.readouterr().out)["simulation"]["runs"]
    assert all(r["makespan_bound_exact_trials"] == r["makespan_bound_trials"] == 2
               for r in runs.values())
    _force_capped_makespan(monkeypatch)
    assert solve.main(argv + ["--json", "-"]) == 0
    capped = json.loads(capsys.readouterr().out)["simulation"]["runs"]
    assert capped["planned hex"]["makespan_bound_exact_trials"] == 0
    assert capped["planned hex"]["makespan_bound_s"]["mean"] <= \
        runs["planned hex"]["makespan_bound_s"]["mean"] + 1e-12
    assert solve.main(argv) == 0
    note = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("bound s:"))
    assert f"planned hex: {solve.LOWER_LABEL} in 2 of 2 trials" in note


# ------------------------------------------ the label kept by study_layouts and the plan
def _saved_plan(tmp_path, argv):
    """Run solve with --save-plan; the JSON bounds and the reloaded plan."""
    from planner.plans import Plan

    path = tmp_path / "plan.json"
    assert solve.main(argv + ["--json", "-", "--save-plan", str(path)]) == 0
    return json.loads(path.read_text()), Plan.load(path)


@pytest.mark.parametrize("capped", [False, True])
def test_saved_plan_carries_the_label_computed_by_makespan(capped, monkeypatch, tmp_path,
                                                            capsys):
    n, seed = 7, 3
    p = sample_starts(SC, n, seed, 1)[0]
    q = hex_layout(SC, n).slots_world
    if capped:
        _force_capped_makespan(monkeypatch)
    direct = makespan_mod.rest_makespan_for(SC, p, q)  # the label makespan.py gives
    assert direct.exact is (not capped)
    assert direct.method == ("lower bound" if capped else "dense")
    doc, plan = _saved_plan(tmp_path, ["--n", str(n), "--method", "hex", "--seed", str(seed)])
    report = json.loads(capsys.readouterr().out)["bounds"]
    assert doc["bounds"]["makespan_exact"] is direct.exact
    assert doc["bounds"]["makespan_method"] == direct.method
    assert plan.makespan_exact is direct.exact and plan.makespan_method == direct.method
    assert plan.makespan_bound_s == direct.time_s == report["makespan_min_s"]["hex"]
    assert report["makespan_exact"] == {"hex": direct.exact}
    assert report["makespan_method"] == {"hex": direct.method}
    # and it survives another save and load
    plan.save(tmp_path / "again.json")
    again = type(plan).load(tmp_path / "again.json")
    assert (again.makespan_exact, again.makespan_method) == (direct.exact, direct.method)


def test_old_plan_without_the_label_loads_as_unknown(tmp_path, capsys):
    from planner.plans import Plan

    doc, _ = _saved_plan(tmp_path, ["--n", "4", "--method", "hex"])
    capsys.readouterr()
    del doc["bounds"]["makespan_exact"], doc["bounds"]["makespan_method"]
    old = Plan.from_dict(doc)
    assert old.makespan_exact is None and old.makespan_method is None
    assert old.makespan_bound_s == doc["bounds"]["makespan_min_s"]
    # written again, it still says nothing about exactness rather than guess
    bounds = old.to_dict()["bounds"]
    assert "makespan_exact" not in bounds and "makespan_method" not in bounds
    # a report whose label is unknown (missing or None) names no kind of bound
    for flags in ({}, {"hex": None}):
        line = solve._makespan_line({"makespan_min_s": {"hex": 1.0}, "makespan_exact": flags},
                                    0)
        assert solve.EXACT_LABEL not in line and "lower bound" not in line


@pytest.mark.parametrize("exact,method", [(1, "dense"), ("yes", None), (None, "guess"),
                                          (True, "lower bound"), (False, "sparse")])
def test_bad_plan_label_is_refused_by_name(exact, method, tmp_path, capsys):
    from planner.plans import Plan

    doc, _ = _saved_plan(tmp_path, ["--n", "4", "--method", "hex"])
    capsys.readouterr()
    doc["bounds"].update(makespan_exact=exact, makespan_method=method)
    with pytest.raises(ValueError, match="makespan_(exact|method)"):
        Plan.from_dict(doc)


@pytest.mark.parametrize("capped", [False, True])
def test_solve_computes_each_makespan_bound_once(capped, monkeypatch, tmp_path, capsys):
    if capped:  # the sparse path, which solve used to recompute
        _force_capped_makespan(monkeypatch)
    inner, calls = makespan_mod.rest_makespan_for, []

    def counted(*args, **kw):
        calls.append(1)
        return inner(*args, **kw)

    monkeypatch.setattr(makespan_mod, "rest_makespan_for", counted)
    methods = ["grid", "hex"]
    argv = ["--n", "7", "--json", "-", "--save-plan", str(tmp_path / "plan.json")]
    for m in methods:
        argv += ["--method", m]
    assert solve.main(argv) == 0
    b = json.loads(capsys.readouterr().out)["bounds"]
    assert set(b["makespan_min_s"]) == set(methods)
    assert len(calls) == len(methods)  # study_layouts once per layout; not again for the
    assert b["makespan_exact"] == {m: not capped for m in methods}  # label or the saved plan


@pytest.mark.parametrize("bad", [-1, 1.5, math.nan, math.inf, True, "many"])
def test_makespan_max_work_is_checked_by_name(bad):
    p = sample_starts(SC, 5, 0, 1)[0]
    with pytest.raises(ValueError, match="max_work"):
        rest_makespan_for(SC, p, hex_layout(SC, 5).slots_world, max_work=bad)


# ---------------------------------------------------- the coverage-over-time budget
def _exact_counts(K: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """Maximum matching of {K <= k} at every k of ``steps``, one Hopcroft-Karp each (no
    bisection)."""
    return np.array([matching_size(K <= k) for k in steps])


def _instances():
    rng = np.random.default_rng(5)
    out = []
    for n, m in [(4, 4), (6, 9), (9, 6), (12, 12), (10, 15)]:
        starts = SC.sample_starts(n, rng)
        slots = SC.t1 + rng.normal(scale=8.0, size=(m, 3))
        out.append((starts, slots))
    return out


@pytest.mark.parametrize("n,seed", [(20, 0), (20, 1), (100, 2), (300, 3)])
@pytest.mark.parametrize("method", ["dense", "sparse"])
def test_default_budget_gives_the_unbudgeted_curve(n, seed, method):
    sc = Scenario.scaled(n)
    p = sample_starts(sc, n, seed, 1)[0]
    q = hex_layout(sc, n).slots_world
    a = coverage_time_bound(sc, p, q, method=method)
    b = coverage_time_bound(sc, p, q, method=method, max_work=None)
    assert a.exact and b.exact and a.method == b.method == method
    assert a.work <= COVERAGE_MAX_WORK
    np.testing.assert_array_equal(a.steps, b.steps)
    np.testing.assert_array_equal(a.counts, b.counts)
    np.testing.assert_array_equal(a.times_s, b.times_s)
    assert a.full_time_s == rest_makespan_for(sc, p, q).time_s
    if n <= 100:  # and it is the maximum matching at every step
        K = _steps(sc, p, q)
        grid = np.arange(int(K.max()) + 2)
        np.testing.assert_array_equal(a.count_at(grid * sc.dt), _exact_counts(K, grid))


@pytest.mark.parametrize("k", range(5))
def test_fallback_is_above_the_exact_curve_at_every_step(k):
    starts, slots = _instances()[k]
    K = _steps(SC, starts, slots)
    grid = np.arange(int(K.max()) + 3)
    want = _exact_counts(K, grid)
    exact = coverage_time_bound(SC, starts, slots, max_work=None)
    np.testing.assert_array_equal(exact.count_at(grid * SC.dt), want)
    budgets = sorted({1, K.size, 2 * K.size, exact.work // 2, exact.work - 1} - {0})
    for w in [w for w in budgets if w < exact.work]:
        u = coverage_time_bound(SC, starts, slots, max_work=w)
        assert not u.exact and u.method == "upper bound" and u.work <= w
        got = u.count_at(grid * SC.dt)
        assert np.all(got >= want), w
        assert np.all(np.diff(u.steps) > 0) and np.all(np.diff(u.counts) > 0)
        assert u.counts[-1] == min(K.shape)
        assert u.full_time_s <= exact.full_time_s
        assert u.to_dict()["exact"] is False


@pytest.mark.parametrize("k", range(5))
def test_fallback_without_a_matching_is_the_vertex_count_bound(k):
    starts, slots = _instances()[k]
    K = _steps(SC, starts, slots)
    grid = np.arange(int(K.max()) + 3)
    u = coverage_time_bound(SC, starts, slots, max_work=1)  # no matching fits
    assert u.work == 0 and not u.exact
    rows = np.sum(K.min(axis=1)[None, :] <= grid[:, None], axis=1)
    cols = np.sum(K.min(axis=0)[None, :] <= grid[:, None], axis=1)
    np.testing.assert_array_equal(u.count_at(grid * SC.dt), np.minimum(rows, cols))
    # a budget that lets some matchings run is no looser
    some = coverage_time_bound(SC, starts, slots, max_work=4 * K.size)
    assert np.all(some.count_at(grid * SC.dt) <= u.count_at(grid * SC.dt))


@pytest.mark.parametrize("seed", range(2))
def test_sparse_fallback_is_above_the_exact_curve(seed):
    n = 60
    sc = Scenario.scaled(n)
    p = sample_starts(sc, n, seed, 1)[0]
    q = hex_layout(sc, n).slots_world
    K = _steps(sc, p, q)
    grid = np.arange(int(K.max()) + 3)
    want = _exact_counts(K, grid)
    full = coverage_time_bound(sc, p, q, method="sparse", max_work=None)
    np.testing.assert_array_equal(full.count_at(grid * sc.dt), want)
    for w in (1, SPARSE_PAIR_WORK, full.work // 8, full.work // 2, full.work - 1):
        u = coverage_time_bound(sc, p, q, method="sparse", max_work=w)
        assert not u.exact and u.method == "upper bound" and u.work <= w
        assert np.all(u.count_at(grid * sc.dt) >= want), w
        assert u.counts[-1] == n


@pytest.mark.parametrize("bad", [0, -1, -10**9, math.nan, math.inf, 2.5, True, "1000"])
def test_coverage_max_work_is_checked_by_name(bad):
    starts, slots = _instances()[0]
    with pytest.raises(ValueError, match="max_work"):
        coverage_time_bound(SC, starts, slots, max_work=bad)
