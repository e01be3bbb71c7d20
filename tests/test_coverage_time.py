"""The coverage-over-time bound (planner/bounds/coverage_time.py): brute force on tiny
instances, its shape, and no executor above it."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from analysis.metrics import deployed_curve
from planner.assign import bottleneck_assignment
from planner.bounds.coverage_time import coverage_time_bound, matching_size, rest_steps_matrix
from planner.bounds.makespan import rest_makespan_for
from planner.bounds.rest import rest_to_rest_steps
from planner.executor.engine import run
from planner.layouts.build import build_layout
from planner.model.rng import trial_rngs
from planner.model.scenario import Scenario
from planner.plans import fly_plan

SC = Scenario()


def _brute_matching(allowed: np.ndarray) -> int:
    """Largest k such that some k rows go to k distinct allowed columns (enumeration)."""
    n, m = allowed.shape
    for k in range(min(n, m), 0, -1):
        for rows in itertools.combinations(range(n), k):
            for cols in itertools.permutations(range(m), k):
                if all(allowed[r, c] for r, c in zip(rows, cols)):
                    return k
    return 0


def _tiny(seed: int):
    rng = np.random.default_rng(seed)
    n, m = rng.integers(1, 5, size=2)
    starts = SC.t1 + rng.uniform(-40, 40, size=(n, 3))
    slots = SC.t1 + rng.uniform(-40, 40, size=(m, 3))
    return starts, slots


@pytest.mark.parametrize("seed", range(12))
def test_matches_brute_force_at_every_step(seed):
    starts, slots = _tiny(seed)
    b = coverage_time_bound(SC, starts, slots)
    d = np.linalg.norm(starts[:, None] - slots[None], axis=-1)
    K = rest_to_rest_steps(d, dt=SC.dt, v_max=SC.v_max, a_max=SC.a_max,
                           arrive_tol=SC.arrive_tolerance)
    for k in range(0, int(K.max()) + 2):
        want = _brute_matching(K <= k)
        assert b.count_at(k * SC.dt) == want, (seed, k)
        assert b.area_at(k * SC.dt) == pytest.approx(want * math.pi * SC.safety_radius**2)


@pytest.mark.parametrize("seed", range(4))
def test_step_curve_is_monotone_and_ends_at_the_bottleneck(seed):
    rng = np.random.default_rng(100 + seed)
    n, m = 12, 12 + seed
    starts = SC.sample_starts(n, rng)
    slots = SC.t1 + rng.normal(scale=8.0, size=(m, 3))
    b = coverage_time_bound(SC, starts, slots)
    assert np.all(np.diff(b.steps) > 0) and np.all(np.diff(b.counts) > 0)
    assert b.counts[-1] == min(n, m)
    grid = np.arange(0, b.steps[-1] + 3) * SC.dt
    assert np.all(np.diff(b.count_at(grid)) >= 0)
    # every UAV at rest on a distinct slot first at the bottleneck rest-to-rest makespan
    _, kstar = bottleneck_assignment(rest_steps_matrix(SC, starts, slots).astype(float))
    assert b.steps[-1] == int(kstar)
    assert b.full_time_s == pytest.approx(kstar * SC.dt)
    if n <= m:  # the project's rest-to-rest makespan bound is the same number
        assert b.full_time_s == pytest.approx(rest_makespan_for(SC, starts, slots).time_s)


def test_matching_size_agrees_with_brute_force_on_random_graphs():
    rng = np.random.default_rng(7)
    for _ in range(30):
        a = rng.random(tuple(rng.integers(1, 6, size=2))) < 0.4
        assert matching_size(a) == _brute_matching(a)


@pytest.mark.parametrize("bad, name", [
    (dict(starts=np.zeros((0, 3))), "starts"),
    (dict(starts=np.zeros((2, 2))), "starts"),
    (dict(slots=np.full((2, 3), np.nan)), "slots"),
    (dict(slots=np.zeros(3)), "slots"),
])
def test_bad_inputs_name_the_parameter(bad, name):
    kw = dict(starts=np.zeros((2, 3)), slots=np.ones((2, 3)))
    kw.update(bad)
    with pytest.raises(ValueError, match=name):
        coverage_time_bound(SC, **kw)


def _achieved_never_above(result, slots_of_trial):
    times = np.arange(result.steps + 1) * SC.dt
    curve = deployed_curve(result, times)
    hovered = result.hover_step >= 0
    for k in range(result.batch):
        b = coverage_time_bound(SC, result.start[k], slots_of_trial(k))
        achieved = np.array([np.sum(hovered[k] & (result.hover_step[k] <= j))
                             for j in range(result.steps + 1)])
        assert np.all(achieved <= b.count_at(times)), k
        assert np.all(curve.area_m2[k] <= b.area_at(times) * (1 + 1e-12)), k
        assert achieved[-1] > 0  # the comparison is not vacuous


def test_planned_flight_never_beats_the_bound():
    n, trials = 10, 3
    slots = build_layout(SC, "hex", n, seed=0).slots_world
    result, _ = fly_plan(SC, slots, trial_rngs(0, n, trials))
    _achieved_never_above(result, lambda k: slots)


def test_two_phase_hybrid_never_beats_the_bound_over_its_own_slots():
    n, trials = 10, 3
    result = run(SC, n, trial_rngs(1, n, trials), record=False)

    def used(k):
        s = result.slot[k]
        return s[np.all(np.isfinite(s), axis=1)]

    _achieved_never_above(result, used)
