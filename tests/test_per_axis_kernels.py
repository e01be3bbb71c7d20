"""The compiled kernel against the numpy reference under a per-axis vehicle profile
(planner/executor/axes.py; tests/test_kernels.py does the same for the point mass).

Full runs agree to 1e-9 m with identical events over short horizons (the hybrid is chaotic:
rounding grows about 1.6x a step, so the paper scenario is compared over 2 s here); over
whole horizons each step of a numpy run is replayed through the kernel from the same state.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_kernels import _replay, _same_run

from planner.executor.engine import run
from planner.executor.laws import HybridLaw
from planner.executor.state import Status
from planner.model.rng import trial_rngs
from planner.model.scenario import Scenario
from planner.model.vehicle import VehicleProfile

#: a multicopter-like profile: slow descent, weak downward acceleration
COPTER = VehicleProfile("copter", v_xy=12.0, v_up=3.0, v_down=1.5, a_xy=5.0, a_up=4.0,
                        a_down=2.0)
#: strongly anisotropic: fast and agile horizontally, nearly stuck vertically
FLAT = VehicleProfile("flat", v_xy=15.0, v_up=0.8, v_down=0.4, a_xy=9.0, a_up=0.7,
                      a_down=0.3)
SC = Scenario(vehicle=COPTER)
NEAR = SC.replace(start_low=(170.0, 60.0, 5.0), start_high=(176.0, 66.0, 11.0))
BOX = SC.replace(start_low=(-15.0, -15.0, 2.0), start_high=(15.0, 15.0, 15.0))


def _pair(sc, n, trials, seed, **kw):
    return [run(sc, n, trial_rngs(seed, n, trials), kernel=k, **kw) for k in ("numpy", "numba")]


@pytest.mark.parametrize("safety_filter", [True, False])
def test_paper_scenario_short_runs_agree(safety_filter):
    a, b = _pair(SC, 15, 3, 4, horizon_s=2.0, safety_filter=safety_filter)
    _same_run(a, b)
    assert np.abs(a.final_pos - a.start).max() > 5.0  # they did fly


def test_runs_through_the_deployment_agree():
    """Trigger, queue, arrival guard and landing steps under per-axis limits."""
    a, b = _pair(NEAR, 8, 3, 0, horizon_s=40.0)
    _same_run(a, b)
    assert np.all(a.status == Status.HOVERING) and a.steps < a.horizon_steps


@pytest.mark.parametrize("vehicle", [COPTER, FLAT], ids=["copter", "flat"])
def test_dense_box_agrees(vehicle):
    a, b = _pair(BOX.replace(vehicle=vehicle), 30, 2, 3, horizon_s=2.5)
    _same_run(a, b)
    assert a.filter_brakes.sum() > 0


def test_every_step_of_a_paper_run_agrees():
    state, _, _ = _replay(SC, 12, 2, 504)
    assert np.any(state.status == Status.HOVERING)


def test_every_step_in_a_dense_box_agrees():
    _, brakes, _ = _replay(BOX.replace(vehicle=FLAT), 30, 2, 120, seed=2)
    assert brakes > 0


def test_every_step_agrees_without_filter_and_with_hover_range():
    law = HybridLaw().with_fields(reachability="hover-short-range")
    _replay(NEAR, 10, 2, 250, law=law, filtered=False)


@pytest.mark.parametrize("vehicle", [COPTER, FLAT], ids=["copter", "flat"])
def test_numba_runs_keep_the_per_axis_limits_and_the_separation(vehicle):
    sc = BOX.replace(vehicle=vehicle)
    res = run(sc, 40, trial_rngs(11, 40, 3), record=True, kernel="numba", horizon_s=15.0)
    traj = res.trajectory
    vel = np.diff(traj, axis=0) / sc.dt
    dv = np.diff(np.concatenate([np.zeros_like(vel[:1]), vel]), axis=0) / sc.dt
    tol = 1 + 1e-9
    p = vehicle
    assert np.hypot(vel[..., 0], vel[..., 1]).max() <= p.v_xy * tol
    assert -p.v_down * tol <= vel[..., 2].min() and vel[..., 2].max() <= p.v_up * tol
    assert np.hypot(dv[..., 0], dv[..., 1]).max() <= p.a_xy * tol
    assert -p.a_down * tol <= dv[..., 2].min() and dv[..., 2].max() <= p.a_up * tol
    assert traj[..., 2].min() >= sc.ground_clearance and res.ground_contacts.sum() == 0
    assert res.violations.sum() == 0 and res.min_pair_distance.min() >= sc.safe_distance
    # the vertical limits did bind: someone climbed or sank at the limit
    assert max(vel[..., 2].max() / p.v_up, -vel[..., 2].min() / p.v_down) > 0.99


def test_sparse_pairs_agree_with_dense_under_per_axis_limits():
    """The sparse path's radii (the filter's reach, the tally's) follow the profile: the
    same run on pair lists equals the dense numpy run."""
    sc = BOX.replace(vehicle=FLAT)
    a, b = (run(sc, 40, trial_rngs(5, 40, 2), kernel="numpy", pairs=p, horizon_s=2.5)
            for p in ("dense", "sparse"))
    _same_run(a, b)
    assert a.filter_brakes.sum() > 0
