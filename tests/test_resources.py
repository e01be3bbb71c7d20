"""Resource guards (planner.resources): the memory model bounds the executor's measured peak,
a refusal says what would fit, and splitting a run over trials changes no number (so a run
that does not fit can be chunked exactly)."""

from __future__ import annotations

import math
import tracemalloc

import numpy as np
import pytest

from planner import resources
from planner.executor.engine import run
from planner.model.rng import trial_rngs
from planner.model.scenario import Scenario
from planner.plans import fly_plan

SC = Scenario()
PER_TRIAL = ("start", "final_pos", "final_vel", "status", "slot", "assign_step", "hover_step",
             "trigger_step", "violations", "collisions", "min_pair_distance", "max_speed_mps",
             "max_accel_mps2", "min_altitude_m", "ground_contacts", "filter_brakes",
             "start_conflicts")


@pytest.mark.parametrize("batch,n,law", [(2, 120, None), (1, 200, None)])
def test_memory_model_bounds_the_measured_peak(batch, n, law):
    sc = Scenario(start_separation=0.0)
    tracemalloc.start()
    try:
        # the model is the numpy path's (the compiled kernel holds far less: one trial's
        # 6 n^2 floats), and tracemalloc would also count numba's first import here
        run(sc, n, trial_rngs(0, n, batch), horizon_s=20 * sc.dt, stop_when_settled=False,
            kernel="numpy")
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    model = resources.run_cost(batch, n, 20).peak_bytes - resources.BASE_BYTES
    assert peak <= model, (peak, model)
    assert peak >= 0.4 * model  # and the model is not wildly pessimistic


def test_memory_refusal_says_what_fits():
    free = 23e9
    with pytest.raises(ValueError) as info:
        resources.check_run(50, 2000, 504, free=free, trials_option="--trials",
                            n_option="--n")
    msg = str(info.value)
    assert msg.startswith("--trials 50 at --n 2000 needs ~") and "GB" in msg
    fit = resources.max_trials(2000, 504, free)
    assert f"at most --trials {fit}" in msg
    assert resources.run_cost(fit, 2000, 504).peak_bytes <= free
    assert resources.run_cost(fit + 1, 2000, 504).peak_bytes > free
    resources.check_run(fit, 2000, 504, free=free, force=True)  # what it says fits, fits


def test_work_cap_is_lifted_by_force_but_memory_is_not():
    with pytest.raises(ValueError, match="UAV-pair-steps"):
        resources.check_run(10000, 100, 504, free=1e15)
    resources.check_run(10000, 100, 504, free=1e15, force=True)
    with pytest.raises(ValueError, match="steps, over the cap"):
        resources.check_run(1, 1, 10**7, free=1e15)
    with pytest.raises(ValueError, match="needs"):
        resources.check_run(1, 10**6, 10, free=1e12, force=True)


def test_available_memory_is_positive():
    free = resources.available_bytes()
    assert free > 0 and (math.isinf(free) or free < 1e16)


def test_default_runs_pass_the_guards():
    """Every default entry point's run is under both caps (valid behaviour is unchanged)."""
    for batch, n in ((50, 15), (50, 25), (200, 100), (10, 50)):
        resources.check_run(batch, n, SC.arrive_steps, free=24e9)
    resources.check_layout_size(50, ["grid", "hex", "compact", "capture"])


def _assert_concatenation(whole, parts):
    for name in PER_TRIAL:
        got = np.concatenate([getattr(p, name) for p in parts])
        np.testing.assert_array_equal(getattr(whole, name), got, err_msg=name)


@pytest.mark.parametrize("algorithm", ["hybrid", "pure-apf"])
def test_trials_chunk_exactly(algorithm):
    """Trial k's results do not depend on the other trials of its batch: a batch equals the
    concatenation of its sub-batches with the same generators."""
    from baselines.registry import make_law

    n, seed = 6, 3
    law = make_law(algorithm)
    whole = run(SC, n, trial_rngs(seed, n, 4), law=law)
    parts = [run(SC, n, trial_rngs(seed, n, 2, start=s), law=law) for s in (0, 2)]
    _assert_concatenation(whole, parts)


def test_planned_trials_chunk_exactly():
    from planner.layouts.lattice import hex_layout

    n, seed = 5, 1
    slots = hex_layout(SC, n).slots_world
    whole, _ = fly_plan(SC, slots, trial_rngs(seed, n, 3))
    parts = [fly_plan(SC, slots, trial_rngs(seed, n, k, start=s))[0] for s, k in ((0, 1), (1, 2))]
    _assert_concatenation(whole, parts)
