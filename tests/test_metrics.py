"""Per-trial barrier metrics and the kinematic audit (analysis/metrics.py)."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from analysis.metrics import METRIC_UNITS, deployed_curve, run_metrics
from planner.executor.state import Status
from planner.layouts.build import build_layout
from planner.model.rng import trial_rngs
from planner.model.scenario import Scenario
from planner.plans import fly_plan

SC = Scenario()
N = 6


@pytest.fixture(scope="module")
def planned():
    slots = build_layout(SC, "hex", N, seed=0).slots_world
    result, _ = fly_plan(SC, slots, trial_rngs(0, N, 2))
    assert np.all(result.hover_step >= 0), "fixture needs every UAV deployed"
    return result


def _with_hover(result, hover_step):
    hover_step = np.asarray(hover_step, dtype=np.int64)
    status = np.where(hover_step >= 0, Status.HOVERING, Status.ASSIGNED).astype(np.int8)
    return dataclasses.replace(result, hover_step=hover_step, status=status)


def test_full_barrier_time_and_threat_speed_from_hover_steps(planned):
    m = run_metrics(planned)
    dt = SC.dt
    full = planned.hover_step.max(axis=1) * dt
    assert np.allclose(m.time_to_full_barrier_s, full)
    # distance the threat flies to the plane: from its start to T1, measured directly
    to_plane = np.linalg.norm(np.asarray(SC.p_start) - SC.t1)
    assert np.allclose(m.max_threat_speed_mps, to_plane / full)
    # a threat at that speed reaches the plane exactly when the barrier completes
    assert np.allclose(to_plane / m.max_threat_speed_mps, m.time_to_full_barrier_s)
    assert np.all(m.deployed_at_arrival == N)
    assert np.allclose(m.coverage_at_arrival_pct, 100 * math.pi / (2 * math.sqrt(3)))


def test_incomplete_barrier_has_no_time_and_no_speed(planned):
    hs = planned.hover_step.copy()
    hs[0, 2] = -1
    m = run_metrics(_with_hover(planned, hs))
    assert math.isnan(m.time_to_full_barrier_s[0]) and math.isnan(m.max_threat_speed_mps[0])
    assert np.isfinite(m.time_to_full_barrier_s[1])
    assert m.deployed_at_arrival[0] == N - 1


def test_only_uavs_hovering_by_arrival_count_at_arrival(planned):
    hs = planned.hover_step.copy()
    late = SC.arrive_steps + 5  # after t_arrive (a longer horizon could record it)
    hs[0, :2] = late
    m = run_metrics(_with_hover(planned, hs))
    assert m.deployed_at_arrival[0] == N - 2 and m.deployed_at_arrival[1] == N
    disk_pct = 100 * math.pi * SC.safety_radius**2 / (N * 2 * math.sqrt(3) * SC.safety_radius**2)
    assert m.coverage_at_arrival_pct[0] == pytest.approx((N - 2) * disk_pct)
    assert m.coverage_at_arrival_pct[0] < m.coverage_pct[0]  # end-of-run coverage has them
    # the barrier is complete only at the late step, so the threat must be slower
    assert m.max_threat_speed_mps[0] < SC.threat_speed


def test_audit_comes_from_the_run_and_respects_the_limits(planned):
    m = run_metrics(planned)
    for name in ("max_speed_mps", "max_accel_mps2", "min_altitude_m", "ground_contacts",
                 "filter_brakes", "start_conflicts"):
        assert np.array_equal(getattr(m, name), np.asarray(getattr(planned, name), float)), name
    assert np.all(m.max_speed_mps <= SC.v_max * (1 + 1e-9))
    assert np.all(m.max_accel_mps2 <= SC.a_max * (1 + 1e-9))
    assert np.all(m.min_altitude_m >= SC.ground_clearance)
    assert np.all(m.safety_filter == float(planned.safety))


def test_every_metric_has_a_unit_and_json_round_trips(planned):
    m = run_metrics(planned)
    assert set(m.names()) <= set(METRIC_UNITS)
    doc = json.loads(json.dumps(m.to_dict()))
    for name in ("time_to_full_barrier_s", "deployed_at_arrival", "coverage_at_arrival_pct",
                 "max_threat_speed_mps", "max_accel_mps2"):
        assert doc[name]["defined"] == planned.batch, name


def test_deployed_curve_rises_to_the_final_count(planned):
    times = np.arange(planned.steps + 1) * SC.dt
    c = deployed_curve(planned, times)
    assert c.deployed.shape == (planned.batch, len(times))
    assert np.all(np.diff(c.deployed, axis=1) >= 0) and np.all(np.diff(c.area_m2, axis=1) >= -1e-9)
    assert np.all(c.deployed[:, 0] == 0) and np.all(c.deployed[:, -1] == N)
    first = planned.hover_step.min(axis=1)
    for b in range(planned.batch):
        assert c.deployed[b, first[b]] == np.sum(planned.hover_step[b] == first[b])
        assert c.deployed[b, first[b] - 1] == 0
    disk = math.pi * SC.safety_radius**2
    assert np.all(c.area_m2 <= c.deployed * disk * (1 + 1e-12))
    assert np.allclose(c.coverage_pct[:, -1], run_metrics(planned).coverage_pct)
    with pytest.raises(ValueError, match="times_s"):
        deployed_curve(planned, [[0.0]])
