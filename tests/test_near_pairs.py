"""Near-pair layout NLPs (docs/model.md §8.5): pair sets against
brute force, the sparse relaxation against the dense one, every trust-region round feasible
over all pairs, the result a KKT point of the all-pairs NLP (checked by an independent
non-negative least-squares fit of the multipliers), the records, and the size cap."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import nnls
from scipy.spatial.distance import pdist, squareform

from planner.layouts import problems, search, seeds
from planner.layouts.base import altitude_halfplane
from planner.layouts.lattice import hex_layout, hex_unit
from planner.layouts.nlp import SearchBudget, solve_capture, solve_compact
from planner.layouts.records import RECORDS
from planner.model.geometry import capture_prob
from planner.model.rng import layout_rng
from planner.model.scenario import Scenario
from planner.resources import MAX_NLP_N, check_layout_size

R_S = 2.0  # [m]
GROUND = (np.array([0.0, 1.0]), -6.0)  # [m] ground constraint y >= -6 m
QUICK = SearchBudget(starts=1, hops=2, patience=1)


def _brute_pairs(pts: np.ndarray, cutoff: float) -> set[tuple[int, int]]:
    d = squareform(pdist(pts))
    i, j = np.nonzero(np.triu(d < cutoff, 1))
    return set(zip(i.tolist(), j.tolist()))


def test_near_pairs_equal_brute_force_and_are_sorted():
    pts = np.random.default_rng(3).uniform(-20, 20, (400, 2))
    pairs = problems.near_pairs(pts)
    assert pairs.dtype == np.int64 and pairs.shape[1] == 2
    assert set(map(tuple, pairs.tolist())) == _brute_pairs(pts, problems.NEAR_CUTOFF)
    assert np.all(pairs[:, 0] < pairs[:, 1])
    keys = pairs[:, 0] * 400 + pairs[:, 1]
    assert np.all(np.diff(keys) > 0)


def test_cutoff_keeps_left_out_pairs_apart_after_a_trust_step():
    # two centres just outside the cutoff, each moved by the largest trust step towards the
    # other (TRUST_STEP in both coordinates): still more than 2 apart
    step = problems.TRUST_STEP
    a = np.zeros(2)
    b = np.array([problems.NEAR_CUTOFF, 0.0]) / math.sqrt(2.0) * np.array([1.0, 1.0])
    moved = np.linalg.norm((b - step) - (a + step))
    assert moved > 2.0


@pytest.mark.parametrize("n", [201, 500])
def test_sparse_overlap_energy_equals_the_dense_one(n, monkeypatch):
    rng = np.random.default_rng(n)
    x = rng.uniform(-14, 14, (n, 2)).ravel()
    hp = (np.array([0.6, 0.8]), -4.0)
    sparse = seeds.overlap_energy(x, n, 11.0, hp)
    monkeypatch.setattr(seeds, "NEAR_PAIRS_FROM_N", 10 ** 9)
    dense = seeds.overlap_energy(x, n, 11.0, hp)
    assert sparse[0] == pytest.approx(dense[0], rel=1e-12)
    assert np.allclose(sparse[1], dense[1], rtol=0, atol=1e-10)
    # and against an independent pair sum
    d = pdist(x.reshape(n, 2))
    overlap = np.maximum(2.0 - d, 0.0)
    norm = np.linalg.norm(x.reshape(n, 2), axis=1)
    below = np.maximum(0.0, hp[1] - x.reshape(n, 2) @ hp[0])
    expected = overlap @ overlap + np.sum(np.maximum(norm - 11.0, 0) ** 2) + below @ below
    assert sparse[0] == pytest.approx(expected, rel=1e-12)


def test_default_switches_to_near_pairs_above_the_old_cap():
    assert not problems.use_near_pairs(200, None)
    assert problems.use_near_pairs(problems.NEAR_PAIRS_FROM_N, None)
    assert problems.use_near_pairs(10, True) and not problems.use_near_pairs(500, False)


def _rounds(n: int, hp, seed: int = 0):
    """A squeezed hex start and the log of one near-pair compact solve from it (r = 1)."""
    start = seeds.squeeze(seeds.shift_into(seeds.hex_nearest(n, np.zeros(2), 0.4), hp), hp, 4)
    best, log = search.Best(), []
    lbx, ubx = np.r_[np.full(2 * n, -np.inf), 0.0], np.full(2 * n + 1, np.inf)
    params = np.r_[hp[0], hp[1]] if hp is not None else np.zeros(0)

    def build(pairs):
        return problems.compact_nlp_pairs(n, hp is not None, 200, pairs)

    pts, status = search.run_ipopt_near(build, np.r_[start.ravel(), seeds.enclosing(start) ** 2],
                                        params, best, n, hp, lbx, ubx, log=log)
    return start, pts, status, log, best


@pytest.fixture(scope="module")
def near_solve():
    hp = (np.array([0.0, 1.0]), -3.0)
    return (hp, *_rounds(220, hp))


def test_every_round_is_feasible_over_all_pairs(near_solve):
    hp, start, pts, status, log, best = near_solve
    assert status in problems.CONVERGED
    assert len(log) >= 1 and best.starts == len(log) and best.feasible == 1
    for pairs, iterations, round_status, layout in log:
        assert pdist(layout).min() >= 2.0 - 1e-7  # left-out pairs included
        assert np.all(layout @ hp[0] >= hp[1] - 1e-7)
    assert seeds.enclosing(pts) <= seeds.enclosing(start) + 1e-9


def test_near_pair_nlp_has_far_fewer_constraints_than_all_pairs(near_solve):
    hp, start, pts, status, log, best = near_solve
    n = len(pts)
    for pairs, *_ in log:
        assert pairs < n * (n - 1) / 2 / 10
        assert pairs / n < 12  # ~ pi 4.83^2 / (2 sqrt 3) / 2 neighbours per disk


def _kkt_residual(pts: np.ndarray, hp, tol: float = 1e-4) -> float:
    """Relative residual of the compact NLP's first-order conditions at ``pts`` (r = 1):
    ``grad t = sum mu_i grad(t - |s_i|^2) + sum lam_ij grad(|s_i - s_j|^2 - 4)
    + sum nu_i grad(g . s_i - h)`` with multipliers >= 0 over the active constraints of
    *all* pairs, fitted by non-negative least squares."""
    n = len(pts)
    t = float(np.max(np.sum(pts ** 2, axis=1)))
    columns = []
    for i in np.flatnonzero(np.sum(pts ** 2, axis=1) >= t * (1 - tol)):
        c = np.zeros(2 * n + 1)
        c[2 * i:2 * i + 2] = -2.0 * pts[i]
        c[-1] = 1.0
        columns.append(c)
    d = squareform(pdist(pts))
    for i, j in zip(*np.nonzero(np.triu(d <= 2.0 * (1 + tol), 1))):
        c = np.zeros(2 * n + 1)
        c[2 * i:2 * i + 2] = 2.0 * (pts[i] - pts[j])
        c[2 * j:2 * j + 2] = -2.0 * (pts[i] - pts[j])
        columns.append(c)
    if hp is not None:
        for i in np.flatnonzero(pts @ hp[0] <= hp[1] + tol * max(1.0, abs(hp[1]))):
            c = np.zeros(2 * n + 1)
            c[2 * i:2 * i + 2] = hp[0]
            columns.append(c)
    target = np.zeros(2 * n + 1)
    target[-1] = 1.0
    _, residual = nnls(np.array(columns).T, target, maxiter=50 * len(columns))
    return residual


def test_near_pair_solution_is_a_kkt_point_of_the_all_pairs_nlp(near_solve):
    hp, start, pts, status, log, best = near_solve
    assert _kkt_residual(pts, hp) < 1e-8
    # the checker itself: a layout that is not a local optimum fails it
    assert _kkt_residual(start, hp) > 0.5


def test_near_pairs_reach_the_records_where_they_are_known():
    # the circles-in-a-circle records (planner.layouts.records), near pairs forced on and a
    # short search (one chain of 8 hops)
    for n in (13, 19, 31, 37):
        res = solve_compact(n, R_S, rng=layout_rng(0, n), near_pairs=True,
                            budget=SearchBudget(starts=1, hops=8))
        ratio = res.objective / R_S
        assert pdist(res.slots).min() >= 2 * R_S - 1e-9
        assert RECORDS[n] * (1 - 1e-9) <= ratio <= RECORDS[n] * (1 + 1e-8)


def test_default_search_above_the_switch_is_feasible_and_deterministic():
    n = 230
    a = solve_compact(n, R_S, rng=layout_rng(0, n), halfplane=GROUND, budget=QUICK)
    b = solve_compact(n, R_S, rng=layout_rng(0, n), halfplane=GROUND, budget=QUICK)
    assert np.array_equal(a.slots, b.slots)
    assert pdist(a.slots).min() >= 2 * R_S - 1e-9
    assert np.all(a.slots @ GROUND[0] >= GROUND[1] - 1e-9)
    # no packing beats the hexagonal density pi / sqrt(12)
    assert a.objective / R_S >= math.sqrt(n * math.sqrt(12.0) / math.pi)
    # and the search never returns worse than the hex layout it seeds from
    hp_unit = (GROUND[0], GROUND[1] / R_S)
    hex_pts = hex_unit(n, hp_unit)
    assert len(hex_pts) == n and pdist(hex_pts).min() >= 2.0 - 1e-9
    assert np.all(hex_pts @ GROUND[0] >= hp_unit[1] - 1e-9)
    assert a.objective <= R_S * (1.0 + np.max(np.linalg.norm(hex_pts, axis=1))) + 1e-9
    assert a.success


def test_hex_seed_is_the_hex_layout_in_units_of_the_radius():
    sc = Scenario()
    n = 260
    slots = hex_layout(sc, n).slots_plane / sc.safety_radius
    g, h = altitude_halfplane(sc)
    norm = float(np.linalg.norm(g))
    seed = hex_unit(n, (g / norm, h / (norm * sc.safety_radius)))
    key = lambda p: sorted(map(tuple, np.round(p, 9).tolist()))  # noqa: E731
    assert key(seed) == key(slots)


def test_capture_on_near_pairs_is_feasible_and_not_below_its_seeds():
    n, sigma = 40, 6.0
    res = solve_capture(n, R_S, sigma, rng=layout_rng(0, n), budget=QUICK, near_pairs=True)
    assert pdist(res.slots).min() >= 2 * R_S - 1e-9
    assert res.objective == pytest.approx(capture_prob(res.slots, R_S, sigma), abs=1e-12)
    compact = solve_compact(n, R_S, rng=layout_rng(0, n), budget=QUICK, near_pairs=True)
    assert res.objective >= capture_prob(compact.slots, R_S, sigma) - 1e-12


@pytest.mark.parametrize("method", ["compact", "capture"])
def test_size_caps_are_per_method_and_above_the_switch(method):
    cap = MAX_NLP_N[method]
    assert cap >= problems.NEAR_PAIRS_FROM_N  # near-pair NLPs are reachable without --force
    check_layout_size(cap, [method, "hex"])  # allowed
    with pytest.raises(ValueError, match=rf"--n {cap + 1}: .*{method} at n = {cap}"):
        check_layout_size(cap + 1, [method, "hex"])
    check_layout_size(cap + 1, [method], force=True)  # --force lifts it


def test_nlp_scale_study_writes_files_that_reload(tmp_path, capsys):
    import json

    import pandas as pd

    from analysis.nlp_scale import main

    out = tmp_path / "o"
    assert main(["--compact-n", "205", "--capture-n", "", "--out", str(out),
                 "--no-progress"]) == 0
    df = pd.read_csv(out / "nlp_scale.csv")
    rows = json.loads((out / "nlp_scale.json").read_text())["rows"]
    assert len(df) == len(rows) == 1 and bool(df["near_pairs"].iloc[0])
    row = df.iloc[0]
    assert row["closest_over_2r"] >= 1.0 - 1e-12  # pdist of the written layout
    assert row["density_bound"] == pytest.approx(math.sqrt(205 * math.sqrt(12) / math.pi))
    assert row["density_bound"] <= row["ratio"] <= row["hex_ratio"] + 1e-9
    assert (out / "nlp_scale.png").stat().st_size > 10_000


@pytest.mark.parametrize("argv, option", [
    (["--compact-n", "1"], "--compact-n"),
    (["--compact-n", "300,300"], "--compact-n"),
    (["--compact-n", "5000", "--capture-n", ""], "--compact-n"),
    (["--compact-n", "", "--capture-n", "2000"], "--capture-n"),
    (["--compact-n", "", "--capture-n", ""], "--compact-n"),
    (["--sigma", "0"], "--sigma"),
])
def test_nlp_scale_bad_input_is_one_line(argv, option, capsys, tmp_path):
    from analysis.nlp_scale import main

    assert main(argv + ["--out", str(tmp_path / "o"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and option in err[0]


def test_nlp_scale_defaults_need_no_force():
    from analysis.nlp_scale import _parser

    args = _parser().parse_args([])
    assert max(args.compact_n) <= MAX_NLP_N["compact"]
    assert max(args.capture_n) <= MAX_NLP_N["capture"]
    assert min(args.compact_n + args.capture_n) >= problems.NEAR_PAIRS_FROM_N
