"""The limiter and the safety filter's certificate under per-axis vehicle limits
(planner/executor/axes.py, docs/model.md §3.3), tried against what could break it.

Each piece is checked against an independent computation (the braking rate by bisection on
the limits, the braking distance by stepping). The certificate's induction step is tried
directly from adversarial random states (moving UAVs whose corridors are just d_safe apart,
near the ground) with random desired velocities and goals. Then random per-axis profiles, strongly
anisotropic ones among them (descent much slower than horizontal flight, weak downward
acceleration; vertical faster than horizontal), fly dense random starts: the hybrid law
(compiled kernel), planned flight from a dense field of ground pads to random slots (numpy,
tracking law) and an adversarial law diving through the swarm's centre. From the recorded
positions alone: no pair ever closer than ``d_safe`` in continuous time (the closest point
of each pair's straight relative motion over each step, computed here), no step outside
any per-axis speed or acceleration limit, nobody below the ground clearance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from planner.executor.axes import brake_floor, brake_rate, clamp_per_axis
from planner.executor.engine import run
from planner.executor.laws import BoundLaw
from planner.executor.limiter import braking_length, limit_velocity, segment_distance_pairs
from planner.executor.reference import straight_line_reference
from planner.executor.state import Status
from planner.executor.tracking import TrackingLaw
from planner.flight import fly_plan
from planner.model.rng import trial_rngs
from planner.model.scenario import Scenario
from planner.model.vehicle import VehicleProfile

DT = 0.1
TOL = 1 + 1e-9


def _profile(name, v_xy, v_up, v_down, a_xy, a_up, a_down):
    return VehicleProfile(name, v_xy=v_xy, v_up=v_up, v_down=v_down, a_xy=a_xy, a_up=a_up,
                          a_down=a_down)


def _random_profile(rng, name):
    lo = np.array([3.0, 0.3, 0.2, 1.0, 0.3, 0.2])
    hi = np.array([15.0, 6.0, 4.0, 10.0, 6.0, 4.0])
    return _profile(name, *np.exp(rng.uniform(np.log(lo), np.log(hi))))


PROFILES = [
    _profile("flat", 15.0, 0.8, 0.3, 9.0, 0.6, 0.25),  # v_down << v_xy, a_down small
    _profile("tall", 2.0, 8.0, 6.0, 1.0, 8.0, 6.0),  # vertical faster than horizontal
    _profile("sink", 12.0, 3.0, 1.0, 5.0, 0.4, 3.0),  # weak upward: braking a descent is slow
    _profile("cylinder", 6.0, 6.0, 6.0, 4.0, 4.0, 4.0),  # equal bounds, per-axis norms
] + [_random_profile(np.random.default_rng(100 + k), f"random-{k}") for k in range(2)]
IDS = [p.name for p in PROFILES]
#: the slow tier's sweep: more random profiles through every flight below
SWEEP = [_random_profile(np.random.default_rng(200 + k), f"sweep-{k}") for k in range(12)]


def _in_cylinder(x, radius, low, high, tol=TOL):
    return ((np.hypot(x[..., 0], x[..., 1]) <= radius * tol)
            & (x[..., 2] <= high * tol) & (x[..., 2] >= low * tol))


# ------------------------------------------------------------------ the pieces
@pytest.mark.parametrize("prof", PROFILES, ids=IDS)
def test_clamp_keeps_every_limit_and_leaves_a_feasible_velocity_alone(prof):
    rng = np.random.default_rng(1)
    m = 4000
    # current velocities inside the speed cylinder, desired velocities anywhere
    ang = rng.uniform(0, 2 * np.pi, m)
    r = prof.v_xy * np.sqrt(rng.uniform(0, 1, m))
    v = np.stack([r * np.cos(ang), r * np.sin(ang), rng.uniform(-prof.v_down, prof.v_up, m)], 1)
    v[:50, :2] *= prof.v_xy / np.hypot(v[:50, 0], v[:50, 1])[:, None]  # on the rim
    v_star = v + rng.normal(size=(m, 3)) * rng.choice([0.05, 1.0, 30.0], (m, 1))
    c = clamp_per_axis(v, v_star, prof, DT)
    assert np.all(_in_cylinder(c, prof.v_xy, -prof.v_down, prof.v_up))
    assert np.all(_in_cylinder(c - v, prof.a_xy * DT, -prof.a_down * DT, prof.a_up * DT))
    ok = (_in_cylinder(v_star, prof.v_xy, -prof.v_down, prof.v_up)
          & _in_cylinder(v_star - v, prof.a_xy * DT, -prof.a_down * DT, prof.a_up * DT))
    assert ok.sum() > 100
    np.testing.assert_allclose(c[ok], v_star[ok], rtol=0, atol=1e-12)


def _largest_rate(e, prof):
    """Bisection: the largest b with -b dt e inside the acceleration limits times dt."""
    lo, hi = 0.0, 1e3
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        dv = -mid * DT * e
        ok = _in_cylinder(dv, prof.a_xy * DT, -prof.a_down * DT, prof.a_up * DT, tol=1.0)
        lo, hi = (mid, hi) if ok else (lo, mid)
    return lo


@pytest.mark.parametrize("prof", PROFILES, ids=IDS)
def test_brake_rate_is_the_largest_in_line_deceleration(prof):
    rng = np.random.default_rng(2)
    e = rng.normal(size=(60, 3))
    e[:3] = [[0, 0, 1], [0, 0, -1], [1, 0, 0]]  # straight up, down, level
    e /= np.linalg.norm(e, axis=1, keepdims=True)
    b = brake_rate(3.7 * e, prof)
    ref = np.array([_largest_rate(x, prof) for x in e])
    np.testing.assert_allclose(b, ref, rtol=1e-9)
    assert np.all(b >= brake_floor(prof) * (1 - 1e-12))
    assert b[0] == pytest.approx(prof.a_down) and b[1] == pytest.approx(prof.a_up)
    assert brake_rate(np.zeros(3), prof) == brake_floor(prof)


@pytest.mark.parametrize("prof", PROFILES, ids=IDS)
def test_braking_in_line_stays_in_the_corridor_within_the_limits(prof):
    """Step the brake f = (|v| - b dt)^+ v/|v| to rest: every step is within the limits, the
    path stays on the corridor and its length is L_b(|v|)."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        v = clamp_per_axis(np.zeros(3), rng.normal(size=3) * 40, prof, 1e3)  # in V
        e, s = v / np.linalg.norm(v), float(np.linalg.norm(v))
        length = float(braking_length(s, brake=float(brake_rate(v, prof)), dt=DT))
        x, vel = np.zeros(3), v
        while np.linalg.norm(vel) > 0:
            b = float(brake_rate(vel, prof))
            sp = np.linalg.norm(vel)
            new = vel * max(sp - b * DT, 0.0) / sp
            assert _in_cylinder(new - vel, prof.a_xy * DT, -prof.a_down * DT, prof.a_up * DT)
            assert _in_cylinder(new, prof.v_xy, -prof.v_down, prof.v_up)
            x, vel = x + new * DT, new
            assert np.linalg.norm(np.cross(x, e)) <= 1e-9 and x @ e <= length + 1e-9
        assert np.linalg.norm(x) == pytest.approx(length, abs=1e-9)


# ------------------------------------------------------------------ the induction step itself
def _rates(v, prof):
    """Vectorised bisection: the largest in-line braking rate of each velocity's direction
    (``(m, 3)`` -> ``(m,)``), from the limits alone; ``brake_floor`` at rest."""
    speed = np.linalg.norm(v, axis=1)
    e = v / np.maximum(speed, 1e-300)[:, None]
    lo, hi = np.zeros(len(v)), np.full(len(v), 1e3)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        ok = _in_cylinder(-mid[:, None] * DT * e, prof.a_xy * DT, -prof.a_down * DT,
                          prof.a_up * DT, tol=1.0)
        lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
    return np.where(speed > 0, lo, min(prof.a_xy, prof.a_up, prof.a_down))


def _corridors(v, prof):
    """Braking corridor vectors ``(m, 3)``: step the in-line brake at :func:`_rates` to rest
    and add up the distance."""
    speed = np.linalg.norm(v, axis=1)
    b, s, length = _rates(v, prof), speed.copy(), np.zeros(len(v))
    while np.any(s > 0):
        s = np.maximum(s - b * DT, 0.0)
        length += s * DT
    return v * (length / np.maximum(speed, 1e-300))[:, None]


def _corridor_gaps(pos, w):
    """Least distance between the corridors of every pair ``(pairs,)`` of one state."""
    i, j = np.triu_indices(len(pos), 1)
    return segment_distance_pairs(pos[i], w[i], pos[j], w[j])


def _random_states(prof, rng, states, n, sc):
    """``states`` random swarms of ``n`` moving UAVs whose corridors are ``d_safe`` apart and
    above the ground (random sequential addition from a pool of random positions and random
    velocities within the speed limits)."""
    pool = states * n * 30
    pos = rng.uniform([-10.0, -10.0, 0.2], [10.0, 10.0, 9.0], (pool, 3))
    vel = clamp_per_axis(np.zeros((pool, 3)), rng.normal(size=(pool, 3)) * 40, prof, 1e3)
    vel *= rng.uniform(0.0, 1.0, (pool, 1)) ** 0.5
    w = _corridors(vel, prof)
    fine = pos[:, 2] + np.minimum(w[:, 2], 0.0) >= sc.ground_clearance + 1e-3
    out, k = [], 0
    for _ in range(states):
        kept = []
        while len(kept) < n and k < pool:
            if fine[k] and (not kept or segment_distance_pairs(
                    pos[kept], w[kept], np.repeat(pos[k:k + 1], len(kept), 0),
                    np.repeat(w[k:k + 1], len(kept), 0)).min() >= sc.safe_distance + 1e-3):
                kept.append(k)
            k += 1
        assert len(kept) == n, "the pool ran out"
        out.append(kept)
    idx = np.array(out)
    return pos[idx], vel[idx]


@pytest.mark.parametrize("prof", PROFILES, ids=IDS)
def test_corridors_apart_stay_apart_step_after_step(prof):
    """The certificate's induction step, from adversarial random states (fast UAVs in
    random directions, close to each other and to the ground) and random desired velocities
    and goals, five steps in a row: every step within the limits, no pair within d_safe at
    any instant, the next corridors (recomputed here from the limits) d_safe apart and above
    the ground."""
    sc = BOX.replace(vehicle=prof)
    rng = np.random.default_rng(11)
    states, n = 30, 10
    pos, vel = _random_states(prof, rng, states, n, sc)
    hov = np.zeros((states, n), dtype=bool)
    brakes = 0
    for _ in range(5):
        v_star = rng.normal(size=pos.shape) * rng.choice([1.0, 10.0, 40.0], (states, n, 1))
        goal = pos + rng.normal(size=pos.shape) * rng.choice([0.05, 1.0, 5.0], (states, n, 1))
        own = rng.random((states, n)) < 0.5
        new, braked = limit_velocity(pos, vel, v_star, hov, sc, goal=goal, own_goal=own,
                                     filtered=True)
        brakes += int(braked.sum())
        assert np.all(_in_cylinder(new, prof.v_xy, -prof.v_down, prof.v_up))
        assert np.all(_in_cylinder(new - vel, prof.a_xy * sc.dt, -prof.a_down * sc.dt,
                                   prof.a_up * sc.dt))
        moved = pos + new * sc.dt
        assert _pair_gaps(np.stack([pos, moved])).min() >= sc.safe_distance
        pos, vel = moved, new
        w = _corridors(vel.reshape(-1, 3), prof).reshape(vel.shape)
        assert np.all(pos[..., 2] + np.minimum(w[..., 2], 0.0) >= sc.ground_clearance - 1e-9)
        for b in range(states):
            assert _corridor_gaps(pos[b], w[b]).min() >= sc.safe_distance
    assert brakes > 0  # the filter refused some candidates


def test_the_induction_check_catches_an_unfiltered_step():
    """The same states and draws without the filter: the next corridors do meet."""
    prof = PROFILES[2]
    sc = BOX.replace(vehicle=prof)
    rng = np.random.default_rng(11)
    pos, vel = _random_states(prof, rng, 30, 10, sc)
    v_star = rng.normal(size=pos.shape) * rng.choice([1.0, 10.0, 40.0], (30, 10, 1))
    new, _ = limit_velocity(pos, vel, v_star, np.zeros((30, 10), dtype=bool), sc)
    pos = pos + new * sc.dt
    w = _corridors(new.reshape(-1, 3), prof).reshape(new.shape)
    assert min(_corridor_gaps(pos[b], w[b]).min() for b in range(30)) < sc.safe_distance


# ------------------------------------------------------------------ flights that try to break it
def _pair_gaps(traj):
    """Least distance of every pair over every step ``(steps, batch, pairs)``: the closest
    point of the straight relative motion ``r0 + s dr``, ``s in [0, 1]``."""
    n = traj.shape[2]
    i, j = np.triu_indices(n, 1)
    r = traj[:, :, i] - traj[:, :, j]
    r0, dr = r[:-1], r[1:] - r[:-1]
    s = np.clip(-np.sum(r0 * dr, -1) / np.maximum(np.sum(dr * dr, -1), 1e-300), 0.0, 1.0)
    return np.linalg.norm(r0 + s[..., None] * dr, axis=-1)


def _check_flight(res, sc, prof):
    """Independent checks of a recorded run (module docstring); returns the trajectory's
    velocities."""
    traj = res.trajectory
    assert np.all(res.start_conflicts == 0)
    vel = np.diff(traj, axis=0) / sc.dt  # x_{t+1} = x_t + v_{t+1} dt, from rest
    dv = np.diff(np.concatenate([np.zeros_like(vel[:1]), vel]), axis=0)
    assert np.all(_in_cylinder(vel, prof.v_xy, -prof.v_down, prof.v_up))
    assert np.all(_in_cylinder(dv, prof.a_xy * sc.dt, -prof.a_down * sc.dt, prof.a_up * sc.dt))
    assert traj[..., 2].min() >= sc.ground_clearance - 1e-9
    assert np.all(res.ground_contacts == 0)
    assert _pair_gaps(traj).min() >= sc.safe_distance
    assert np.all(res.violations == 0) and res.min_pair_distance.min() >= sc.safe_distance
    return vel


@dataclass(frozen=True)
class Dive:
    """Adversarial law: every UAV at full speed toward a point below the swarm's centre."""

    dive: float = 30.0
    safety_filter: bool = True
    name: str = "dive"
    n_uniforms: int = 0

    def bind(self, scenario):
        return _BoundDive(self, scenario)


@dataclass(frozen=True)
class _BoundDive(BoundLaw):
    def desired_velocity(self, ctx, state):
        centre = ctx.pos.mean(axis=1, keepdims=True) - [0.0, 0.0, self.law.dive]
        d = centre - ctx.pos
        d = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-9)
        return self.scenario.profile.speed_bound * d, state


BOX = Scenario(start_low=(-9.0, -9.0, 0.5), start_high=(9.0, 9.0, 8.0))


def _hybrid_box(prof):
    sc = BOX.replace(vehicle=prof)
    res = run(sc, 40, trial_rngs(7, 40, 2), record=True, horizon_s=12.0)
    _check_flight(res, sc, prof)
    assert res.filter_brakes.sum() > 0  # the filter had work to do


def _dive(prof):
    sc = BOX.replace(vehicle=prof)
    res = run(sc, 30, trial_rngs(8, 30, 2), law=Dive(), record=True, horizon_s=8.0,
              kernel="numpy")
    vel = _check_flight(res, sc, prof)
    assert res.filter_brakes.sum() > 0
    # it did dive: at least half of what 2 s of full downward acceleration gives
    assert -vel[..., 2].min() >= 0.5 * min(prof.v_down, 2.0 * prof.a_down)


#: dense pads: starts on the ground, d_safe apart, in a 16 x 16 m field
PADS = Scenario(start_low=(-8.0, -8.0, 0.0), start_high=(8.0, 8.0, 0.0))


def _random_slots(rng, n, sc):
    """``n`` random slots ``2 R_s`` apart in a box above the pads."""
    box = sc.replace(start_low=(-14.0, -14.0, 6.0), start_high=(14.0, 14.0, 14.0),
                     start_separation=2 * sc.safety_radius)
    return box.sample_starts(n, rng)


def _planned_from_pads(prof):
    sc = PADS.replace(vehicle=prof)
    n = 30
    slots = _random_slots(np.random.default_rng(9), n, sc)
    # ample time for the slowest axis: the climb and the widest horizontal leg, twice over
    rise, across = slots[:, 2].max(), 40.0
    horizon = 10.0 + 2 * (rise / prof.v_up + across / prof.v_xy + prof.v_up / prof.a_up
                          + prof.v_up / prof.a_down + 2 * prof.v_xy / prof.a_xy)
    res, _ = fly_plan(sc, slots, trial_rngs(9, n, 2), record=True, horizon_s=horizon)
    _check_flight(res, sc, prof)
    assert np.all(res.status == Status.HOVERING)  # every UAV took off and landed on its slot
    np.testing.assert_allclose(res.final_pos, res.slot, rtol=0, atol=1e-6)


def _planned_crossing(prof):
    """Pads to slots in random order (not CAPT's): straight lines cross, the filter works."""
    sc = PADS.replace(vehicle=prof)
    n, rng = 30, np.random.default_rng(10)
    starts = np.stack([sc.sample_starts(n, rng) for _ in range(2)])
    slots = np.stack([rng.permutation(_random_slots(rng, n, sc)) for _ in range(2)])
    ref = straight_line_reference(sc, starts, slots)
    res = run(sc, n, trial_rngs(10, n, 2), law=TrackingLaw(), slots=slots, starts=starts,
              reference=ref, record=True, horizon_s=20.0)
    _check_flight(res, sc, prof)
    assert res.filter_brakes.sum() > 0


FLIGHTS = {"hybrid-box": _hybrid_box, "dive": _dive, "planned-pads": _planned_from_pads,
           "planned-crossing": _planned_crossing}


@pytest.mark.parametrize("flight", FLIGHTS)
@pytest.mark.parametrize("prof", PROFILES, ids=IDS)
def test_flights_keep_limits_separation_and_ground(prof, flight):
    FLIGHTS[flight](prof)


@pytest.mark.slow
@pytest.mark.parametrize("prof", SWEEP, ids=[p.name for p in SWEEP])
def test_sweep_of_random_profiles(prof):
    for fly in FLIGHTS.values():
        fly(prof)


# ------------------------------------------------------------------ the checks can fail
def test_the_checks_catch_an_unfiltered_dive_and_the_point_mass_clamp():
    prof = PROFILES[0]
    sc = BOX.replace(vehicle=prof)
    raw = run(sc, 30, trial_rngs(8, 30, 2), law=Dive(), record=True, horizon_s=8.0,
              safety_filter=False, kernel="numpy")
    assert _pair_gaps(raw.trajectory).min() < sc.safe_distance
    # the point mass of the profile's bounds would break its vertical limits
    iso = BOX.replace(v_max=prof.speed_bound, a_max=prof.accel_bound)
    res = run(iso, 30, trial_rngs(8, 30, 2), law=Dive(), record=True, horizon_s=8.0,
              kernel="numpy")
    vel = np.diff(res.trajectory, axis=0) / sc.dt
    assert -vel[..., 2].min() > 2 * prof.v_down


def test_brake_to_rest_brakes_each_direction_at_its_own_rate():
    """The re-plan's stop (planner/replan.py) is the filter's fallback: a pure climb of the
    'flat' profile brakes at a_down, a level flight at a_xy, each over its own distance."""
    from planner.replan import brake_to_rest

    prof = PROFILES[0]
    sc = BOX.replace(vehicle=prof)
    pos = np.array([[[0.0, 0.0, 5.0], [10.0, 0.0, 5.0]]])
    vel = np.array([[[0.0, 0.0, prof.v_up], [prof.v_xy, 0.0, 0.0]]])
    out = brake_to_rest(sc, pos, vel)
    assert out.steps == int(np.ceil(prof.v_up / (prof.a_down * sc.dt) - 1e-12))
    np.testing.assert_array_equal(out.final_vel, 0.0)
    climb = braking_length(prof.v_up, brake=prof.a_down, dt=sc.dt)
    level = braking_length(prof.v_xy, brake=prof.a_xy, dt=sc.dt)
    np.testing.assert_allclose(out.final_pos[0, 0], [0.0, 0.0, 5.0 + climb], atol=1e-9)
    np.testing.assert_allclose(out.final_pos[0, 1], [10.0 + level, 0.0, 5.0], atol=1e-9)
