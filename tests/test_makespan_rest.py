"""The rest-to-rest makespan bound (planner/bounds/makespan.py: rest_makespan)."""

import itertools

import numpy as np
import pytest

from planner.bounds.makespan import makespan_min_for, rest_makespan, rest_makespan_for
from planner.layouts.lattice import hex_layout
from planner.model.rng import trial_rngs
from planner.model.scenario import Scenario
from planner.plans import fly_plan, make_plan

SC = Scenario()
DYN = dict(dt=SC.dt, v_max=SC.v_max, a_max=SC.a_max, arrive_tol=SC.arrive_tolerance)


def _rest_steps_by_hand(d, *, dt, v_max, a_max, arrive_tol):
    """Least k whose best rest-to-rest run (speeds min(j, k + 1 - j) a_max dt, v_max) covers
    d - arrive_tol, by summing the run step by step."""
    need = d - arrive_tol - 1e-6
    k = 0
    while True:
        cover = sum(min(j * a_max * dt, (k + 1 - j) * a_max * dt, v_max) * dt
                    for j in range(1, k + 1))
        if cover >= need:
            return k
        k += 1


def _brute(steps):
    n, m = steps.shape
    return min(max(steps[i, j] for i, j in enumerate(p))
               for p in itertools.permutations(range(m), n))


@pytest.mark.parametrize("n,m,seed", [(3, 3, 0), (4, 6, 1), (5, 5, 2), (6, 7, 3)])
def test_rest_makespan_matches_brute_force(n, m, seed):
    rng = np.random.default_rng(seed)
    starts = rng.uniform(-40, 40, size=(n, 3)) + [0, 0, 40]
    slots = rng.uniform(-30, 30, size=(m, 3)) + [0, 0, 30]
    mb = rest_makespan(starts, slots, **DYN)
    d = np.linalg.norm(starts[:, None] - slots[None], axis=2)
    by_hand = np.array([[_rest_steps_by_hand(d[i, j], **DYN) for j in range(m)]
                        for i in range(n)])
    np.testing.assert_array_equal(mb.pair_steps, by_hand)
    assert mb.steps == _brute(by_hand)
    assert mb.kind == "rest"
    assert mb.time_s == pytest.approx(mb.steps * SC.dt)
    assert mb.times_s.max() == pytest.approx(mb.time_s)
    assert len(np.unique(mb.assignment)) == n
    # arriving is easier than arriving at rest: the arrival bound is never larger
    arrival = makespan_min_for(SC, starts, slots)
    assert arrival.kind == "arrival"
    assert arrival.steps <= mb.steps


@pytest.mark.parametrize("n,seed", [(4, 0), (9, 1), (16, 2)])
def test_rest_makespan_below_planned_flight(n, seed):
    """No run has every UAV hovering at rest on its slot before the bound."""
    lay = hex_layout(SC, n)
    res, _ = fly_plan(SC, lay.slots_world, trial_rngs(seed, n, 4))
    assert np.all(res.hover_step >= 0)
    for k in range(4):
        b = rest_makespan_for(SC, res.start[k], lay.slots_world)
        assert b.time_s <= res.hover_step[k].max() * SC.dt + 1e-9


def test_plan_reports_the_rest_bound():
    lay = hex_layout(SC, 7)
    plan = make_plan(SC, lay, sigma=5.0, seed=0)
    assert plan.makespan_bound_s == pytest.approx(
        rest_makespan_for(SC, plan.starts, lay.slots_world).time_s)
    assert plan.to_dict()["bounds"]["makespan_min_s"] == plan.makespan_bound_s


def test_rest_makespan_validates():
    with pytest.raises(ValueError, match="slots"):
        rest_makespan(np.zeros((2, 3)), np.zeros((1, 3)), **DYN)
    with pytest.raises(ValueError, match="starts"):
        rest_makespan([[np.nan, 0, 0]], np.zeros((1, 3)), **DYN)
    with pytest.raises(ValueError, match="a_max"):
        rest_makespan(np.zeros((1, 3)), np.ones((1, 3)), **{**DYN, "a_max": 0.0})
