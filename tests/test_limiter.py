"""The final limiter and the braking-corridor safety filter (docs/model.md §3, §6): each
piece against an independent computation, and the certificate against adversarial laws."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from baselines.registry import make_law
from planner.executor.engine import run
from planner.executor.laws import BoundLaw
from planner.executor.limiter import (braking_length, limit_velocity, segment_distance_pairs,
                                      stop_speed)
from planner.model.rng import trial_rngs
from planner.model.scenario import Scenario

SC = Scenario()


def _brute_segment_distance(p, u, q, w, samples=2001):
    s = np.linspace(0.0, 1.0, samples)[:, None]
    a, b = p + s * u, q + s * w
    # distance from every point of one to the other segment (exact point-segment)
    def point_seg(x, q0, w0):
        ww = w0 @ w0
        t = np.clip(((x - q0) @ w0) / ww, 0, 1) if ww > 0 else np.zeros(len(x))
        return np.linalg.norm(x - (q0 + t[:, None] * w0), axis=1)
    return min(point_seg(a, q, w).min(), point_seg(b, p, u).min())


def test_segment_distance_matches_brute_force():
    rng = np.random.default_rng(7)
    batch, n = 2, 7
    p, u, q, w = (rng.normal(size=(batch, n, 3)) * 3 for _ in range(4))
    u[0, 0] = 0.0  # a point against segments
    w[1, 2] = 0.0
    u[1, 3] = w[1, 3] = 0.0  # point-point
    w[0, 4] = 2.5 * u[0, 4]  # parallel
    q[0, 5] = p[0, 5] + 0.3 * u[0, 5]  # collinear overlap
    w[0, 5] = u[0, 5]
    bi, ii, jj = np.meshgrid(np.arange(batch), np.arange(n), np.arange(n), indexing="ij")
    d = segment_distance_pairs(p[bi, ii].reshape(-1, 3), u[bi, ii].reshape(-1, 3),
                               q[bi, jj].reshape(-1, 3), w[bi, jj].reshape(-1, 3))
    d = d.reshape(batch, n, n)
    for b in range(batch):
        for i in range(n):
            for j in range(n):
                ref = _brute_segment_distance(p[b, i], u[b, i], q[b, j], w[b, j])
                assert ref - 2e-5 <= d[b, i, j] <= ref + 1e-7  # sampling is an upper bound


def _braking_run(speed, brake, dt):
    covered, s = 0.0, speed
    while s > 0:
        s = max(s - brake * dt, 0.0)
        covered += s * dt
    return covered


@pytest.mark.parametrize("speed", [0.0, 0.4, 1.0, 2.7, 9.99, 15.0])
def test_braking_length_is_the_distance_of_braking_in_line(speed):
    assert braking_length(speed, brake=10.0, dt=0.1) == pytest.approx(
        _braking_run(speed, 10.0, 0.1), abs=1e-12)


@pytest.mark.parametrize("d", [0.03, 0.1, 0.5, 3.0, 11.0, 40.0])
def test_stop_speed_stops_within_the_distance_and_is_tight(d):
    brake, dt = 9.0, 0.1
    v = float(stop_speed(d, brake=brake, dt=dt))
    # fly one step at v, then brake in line: never beyond d
    assert v * dt + _braking_run(v, brake, dt) <= d + 1e-9
    if d > brake * dt * dt:  # above one step, a faster start would overshoot
        faster = 1.05 * v
        assert faster * dt + _braking_run(faster, brake, dt) > d - 1e-9


@pytest.mark.parametrize("filtered", [False, True])
def test_limit_velocity_respects_the_vehicle_limits(filtered):
    rng = np.random.default_rng(3)
    batch, n = 4, 12
    pos = rng.uniform([-10, -10, 0], [10, 10, 8], size=(batch, n, 3))
    vel = rng.normal(size=(batch, n, 3))
    vel *= (rng.uniform(0, SC.v_max, (batch, n)) / np.linalg.norm(vel, axis=-1))[..., None]
    v_star = rng.normal(size=(batch, n, 3)) * 40
    goal = pos + rng.normal(size=(batch, n, 3))
    own = rng.random((batch, n)) < 0.5
    hov = rng.random((batch, n)) < 0.2
    out, braked = limit_velocity(pos, vel, v_star, hov, SC, goal=goal, own_goal=own,
                                 filtered=filtered)
    assert np.all(np.linalg.norm(out - vel, axis=-1) <= SC.a_max * SC.dt * (1 + 1e-12))
    assert np.all(np.linalg.norm(out, axis=-1) <= SC.v_max * (1 + 1e-12))
    assert braked.shape == (batch,) and np.all(braked >= 0)


@dataclass(frozen=True)
class Rush:
    """Adversarial law: every UAV flies at full speed through the swarm's centre, downward."""

    dive: float = 0.0
    safety_filter: bool = True
    name: str = "rush"
    n_uniforms: int = 0

    def bind(self, scenario):
        return _BoundRush(self, scenario)


@dataclass(frozen=True)
class _BoundRush(BoundLaw):
    def desired_velocity(self, ctx, state):
        centre = ctx.pos.mean(axis=1, keepdims=True) - [0.0, 0.0, self.law.dive]
        d = centre - ctx.pos
        d = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-9)
        return self.scenario.v_max * d, state


BOX = SC.replace(start_low=(-10, -10, 0), start_high=(10, 10, 10))


def test_filter_certifies_separation_against_an_adversarial_law():
    n = 30
    filt = run(BOX, n, trial_rngs(11, n, 6), law=Rush(dive=30.0), horizon_s=8.0)
    assert np.all(filt.start_conflicts == 0)
    assert np.all(filt.violations == 0) and np.all(filt.collisions == 0)
    assert filt.min_pair_distance.min() >= BOX.safe_distance
    assert np.all(filt.ground_contacts == 0) and filt.min_altitude_m.min() >= 0
    assert filt.max_accel_mps2.max() <= BOX.a_max * (1 + 1e-9)
    assert filt.filter_brakes.sum() > 0  # the filter had work to do
    # the same law unfiltered: the pairs do come together (the test can fail)
    raw = run(BOX, n, trial_rngs(11, n, 6), law=Rush(dive=30.0), horizon_s=8.0,
              safety_filter=False)
    assert raw.collisions.sum() > 0
    assert np.all(raw.ground_contacts == 0)  # the ground holds for every law


def test_ground_clearance_is_a_constraint_for_every_law():
    sc = BOX.replace(ground_clearance=1.5, start_low=(-10, -10, 1.5))
    for filtered in (False, True):
        res = run(sc, 8, trial_rngs(2, 8, 3), law=Rush(dive=200.0), horizon_s=6.0,
                  record=True, safety_filter=filtered)
        assert res.trajectory[..., 2].min() >= sc.ground_clearance - 1e-12
        assert np.all(res.ground_contacts == 0)
        assert res.max_accel_mps2.max() <= sc.a_max * (1 + 1e-9)


def test_callers_starts_that_are_too_close_are_reported_and_exempt():
    starts = np.array([[[0, 0, 5.0], [1.0, 0, 5.0], [20, 0, 5.0]]])
    res = run(BOX, 3, trial_rngs(0, 3, 1), law=Rush(), starts=starts, horizon_s=3.0)
    assert res.start_conflicts.tolist() == [1]
    assert res.violations.tolist() == [1]  # the pair that starts within d_safe, once


def test_sampled_starts_keep_the_start_separation():
    rng = np.random.default_rng(5)
    pts = BOX.sample_starts(200, rng)
    d = np.linalg.norm(pts[:, None] - pts[None], axis=-1)[np.triu_indices(200, 1)]
    assert d.min() >= BOX.start_separation
    assert np.all((pts >= BOX.start_low) & (pts <= BOX.start_high))
    with pytest.raises(ValueError, match="start_separation"):
        BOX.replace(start_separation=9.0).sample_starts(200, rng)


@pytest.mark.parametrize("algorithm, default", [("hybrid", True), ("hybrid-unfiltered", False),
                                                ("pure-apf", False), ("pure-pso", False)])
def test_filter_default_per_law_and_override(algorithm, default):
    res = run(SC, 4, trial_rngs(0, 4, 1), law=make_law(algorithm), horizon_s=0.5)
    assert res.safety is default
    res = run(SC, 4, trial_rngs(0, 4, 1), law=make_law(algorithm), horizon_s=0.5,
              safety_filter=not default)
    assert res.safety is (not default)


@pytest.mark.parametrize("algorithm", ["hybrid", "planned-hex"])
def test_dense_swarm_flies_without_collision_or_ground_contact(algorithm):
    """Beyond the paper's sizes, in a 20 x 20 x 10 m start box (the full table over N = 5..100
    and 200 trials per cell is `python -m analysis.safety_study`)."""
    from analysis.experiment.runner import simulate_chunk

    n = 60
    res = simulate_chunk(algorithm, BOX, n, 0, 0, 2, horizon_s=25.0).result
    assert res.safety and np.all(res.start_conflicts == 0)
    assert np.all(res.collisions == 0) and np.all(res.violations == 0)
    assert res.min_pair_distance.min() >= BOX.safe_distance
    assert np.all(res.ground_contacts == 0)
    assert res.max_accel_mps2.max() <= BOX.a_max * (1 + 1e-9)
