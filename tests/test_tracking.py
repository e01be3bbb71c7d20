"""The reference-tracking law of planned flights (planner/executor/tracking.py)."""

import numpy as np
import pytest

from analysis.experiment.runner import simulate_chunk
from baselines.registry import make_law
from planner.bounds.makespan import rest_makespan_for
from planner.executor.engine import run
from planner.executor.fields import pair_geometry
from planner.executor.laws import StepContext
from planner.executor.reference import straight_line_reference
from planner.executor.tracking import TrackingLaw
from planner.layouts.build import build_layout
from planner.layouts.lattice import hex_layout
from planner.model.rng import trial_rngs
from planner.model.scenario import Scenario
from planner.plans import assign_slots, fly_plan

SC = Scenario()

#: Planned flight within this factor of the rest-to-rest bound
RATIO_TARGET = 1.25


def _ctx(pos, reference, time_s=0.0):
    batch, n = pos.shape[:2]
    return StepContext(pos=pos, vel=np.zeros_like(pos), target=reference.goals,
                       hovering=np.zeros((batch, n), bool), own_goal=np.ones((batch, n), bool),
                       geom=pair_geometry(pos), uniforms=np.empty((batch, n, 0)),
                       time_s=time_s, reference=reference)


def test_on_the_reference_the_law_asks_for_the_reference_velocity():
    starts = np.array([[[0.0, 0.0, 10.0], [30.0, 0.0, 10.0]]])
    goals = starts + [120.0, 40.0, 5.0]
    ref = straight_line_reference(SC, starts, goals)
    law = TrackingLaw().bind(SC)
    for k in (0, 5, 40, int(ref.steps[0]) - 1, int(ref.steps[0]) + 3):
        p, _ = ref.state(k * SC.dt)
        v_star, _ = law.desired_velocity(_ctx(p, ref, k * SC.dt), None)
        _, v_next = ref.state((k + 1) * SC.dt)
        np.testing.assert_allclose(v_star, v_next, atol=1e-9)


def test_lag_is_corrected_toward_the_reference():
    starts = np.array([[[0.0, 0.0, 10.0]]])
    ref = straight_line_reference(SC, starts, starts + [100.0, 0.0, 0.0])
    law = TrackingLaw().bind(SC)
    t = 3.0
    p, _ = ref.state(t)
    _, v_ref = ref.state(t + SC.dt)
    v_star, _ = law.desired_velocity(_ctx(p - [1.0, 0.0, 0.0], ref, t), None)
    np.testing.assert_allclose(v_star, v_ref + [law.law.k_p * 1.0, 0.0, 0.0], atol=1e-9)


def test_repulsion_is_short_range_and_pushes_apart():
    law = TrackingLaw().bind(SC)
    far = np.array([[[0.0, 0.0, 10.0], [4.0, 0.0, 10.0]]])  # at the slot spacing: none
    near = np.array([[[0.0, 0.0, 10.0], [1.5, 0.0, 10.0]]])
    ref = straight_line_reference(SC, far, far)
    assert not np.any(law.repulsion(_ctx(far, ref)))
    push = law.repulsion(_ctx(near, ref))
    assert push[0, 0, 0] < 0 < push[0, 1, 0]
    np.testing.assert_allclose(np.abs(push[0, :, 0]), law.law.k_rep * (1 - 1.5 / 3.0))


def test_free_flight_follows_the_reference_exactly():
    """One UAV, nothing in the way: the executed trajectory is the reference and it hovers
    when the reference ends (or one step later, to shed its last speed)."""
    start = np.array([[[-20.0, 10.0, 30.0]]])
    goal = SC.t1[None, None]
    ref = straight_line_reference(SC, start, goal)
    res = run(SC, 1, trial_rngs(0, 1, 1), law=TrackingLaw(), starts=start, slots=goal,
              reference=ref, record=True)
    steps = int(ref.steps[0])
    expected = np.stack([ref.state(k * SC.dt)[0] for k in range(steps + 1)])
    np.testing.assert_allclose(res.trajectory[:steps + 1], expected, atol=1e-9)
    assert res.hover_step[0, 0] in (steps, steps + 1)
    assert res.filter_brakes.sum() == 0


def test_tracking_needs_a_reference():
    with pytest.raises(ValueError, match="reference"):
        run(SC, 2, trial_rngs(0, 2, 1), law=TrackingLaw(),
            slots=hex_layout(SC, 2).slots_world[None])


def test_gain_must_not_overshoot():
    with pytest.raises(ValueError, match="k_p dt"):
        TrackingLaw(k_p=20.0).bind(SC)
    with pytest.raises(ValueError, match="k_p"):
        TrackingLaw(k_p=0.0)


def test_planned_algorithms_fly_the_tracking_law_deterministically():
    assert isinstance(make_law("planned-hex"), TrackingLaw)
    assert isinstance(make_law("planned-compact"), TrackingLaw)
    assert make_law("planned-hex").safety_filter
    slots = hex_layout(SC, 8).slots_world
    a = simulate_chunk("planned-hex", SC, 8, 3, 0, 3, slots=slots).result
    b = simulate_chunk("planned-hex", SC, 8, 3, 0, 3, slots=slots).result
    assert a.law == "tracking" and a.safety
    np.testing.assert_array_equal(a.final_pos, b.final_pos)
    np.testing.assert_array_equal(a.hover_step, b.hover_step)
    # a chunk of the same trials gives the same numbers
    c = simulate_chunk("planned-hex", SC, 8, 3, 1, 3, slots=slots).result
    np.testing.assert_array_equal(a.hover_step[1:], c.hover_step)


@pytest.mark.parametrize("method", ["hex", "compact"])
def test_planned_flight_near_the_rest_to_rest_bound(method):
    """Time to full barrier <= 1.25 x the rest-to-rest makespan bound, no
    collisions (N = 10, 5 trials)."""
    n, trials = 10, 5
    slots = build_layout(SC, method, n, seed=0).slots_world
    res, _ = fly_plan(SC, slots, trial_rngs(0, n, trials))
    assert np.all(res.hover_step >= 0)  # every UAV hovers on its slot
    np.testing.assert_allclose(res.final_pos, assign_slots(res.start, slots)[0], atol=0.1)
    bound = np.array([rest_makespan_for(SC, res.start[k], slots).time_s
                      for k in range(trials)])
    ratio = res.hover_step.max(axis=1) * SC.dt / bound
    assert np.all(ratio >= 1.0)  # the bound is a bound
    assert ratio.mean() <= RATIO_TARGET
    assert np.all(res.collisions == 0)
    assert np.all(res.start_conflicts == 0)
