"""The executor: stages on hand-built states, the one source of the vehicle limits, and runs."""

import json
import math

import numpy as np
import pytest

from analysis.metrics import run_metrics
from baselines.registry import make_law
from planner.executor import deployment, safety
from planner.executor.deployment import DeployRules, Move
from planner.executor.engine import Mode, RunResult, Status, run
from planner.executor.fields import pair_distance, pair_geometry
from planner.executor.laws import (
    BoundHybrid,
    FieldParams,
    HybridLaw,
    Reachability,
    StepContext,
    bind_law,
)
from planner.executor.limiter import clamp_velocity
from planner.executor.safety import _segment_min_distance
from planner.executor.state import SwarmState
from planner.model.rng import trial_rngs
from planner.model.scenario import Scenario

SC = Scenario()
A, Q, S, H, L = (Status.ASSEMBLING, Status.QUEUED, Status.ASSIGNED, Status.HOVERING,
                 Status.HOLDING)
_RESULT_ARRAYS = ("start", "final_pos", "final_vel", "status", "slot", "hover_step",
                  "assign_step", "trigger_step", "violations", "collisions",
                  "min_pair_distance")


def _assert_same(a, b, k_a=slice(None), k_b=slice(None)):
    for name in _RESULT_ARRAYS:
        assert np.array_equal(getattr(a, name)[k_a], getattr(b, name)[k_b], equal_nan=True), name


# ------------------------------------------------------------------ stages on hand-built states
RULES = DeployRules(t1=np.zeros(3), normal=np.array([1.0, 0, 0]), plane_tolerance=0.1,
                    dt=0.1,
                    candidates=np.array([[0.0, 0, 0], [0, 1, 0], [0, 5, 0], [0, 0, 6]]),
                    separation=4.0)


def _state(pos, status, *, target=None, vel=None, trigger_step=None, clearance2=None):
    pos = np.asarray(pos, float)
    b, n = pos.shape[:2]
    return SwarmState(
        pos=pos, vel=np.ones((b, n, 3)) if vel is None else np.asarray(vel, float),
        status=np.asarray(status, np.int8),
        target=np.zeros((b, n, 3)) if target is None else np.asarray(target, float),
        slot=np.full((b, n, 3), np.nan), assign_step=np.full((b, n), -1),
        hover_step=np.full((b, n), -1),
        trigger_step=np.full(b, -1) if trigger_step is None else np.asarray(trigger_step),
        clearance2=(np.full((b, len(RULES.candidates)), np.inf) if clearance2 is None
                    else np.asarray(clearance2, float)))


def _snapshot(state):
    return {k: v.copy() for k, v in vars(state).items()}


def _unchanged(state, snap):
    return all(np.array_equal(getattr(state, k), v, equal_nan=True) for k, v in snap.items())


def x(*xs):
    """Points on the x axis."""
    return [[xi, 0.0, 0.0] for xi in xs]


def test_trigger_stage():
    prev = np.array([
        [[-0.5, 0, 0], [-1.0, 2, 0], [-3, 0, 0]],  # 0 ends in tolerance, 1 crosses earlier
        x(-0.5, -0.3, -5),  # both end within tolerance without crossing: lowest index wins
        x(-5, -6, -7),  # nobody near the plane
        x(-0.5, -0.3, -5),  # already triggered
    ])
    new = np.array([[[-0.05, 0, 0], [1.0, 4, 0], [-2, 0, 0]], x(-0.05, -0.02, -4),
                    x(-4, -5, -6), x(0.0, 0.0, 0.0)])
    status = [[A, A, A], [A, A, A], [A, A, A], [H, Q, S]]
    state = _state(new, status, trigger_step=[-1, -1, -1, 2])
    snap = _snapshot(state)
    out = deployment.trigger(state, Move(prev_pos=prev, count=7), RULES)
    assert _unchanged(state, snap)  # pure

    hit = np.array([0.0, 3, 0])  # crossing at s = 1/2 of (-1, 2, 0) -> (1, 4, 0)
    # the trigger UAV takes the crossing point as its slot and must brake back to it:
    # nothing is moved or stopped here (no instant stop)
    assert np.array_equal(out.pos, new) and np.array_equal(out.vel, state.vel)
    assert np.allclose(out.slot[0, 1], hit) and np.allclose(out.target[0, 1], hit)
    assert np.allclose(out.slot[1, 0], new[1, 0])
    assert out.status.tolist() == [[Q, S, Q], [S, Q, Q], [A, A, A], [H, Q, S]]
    assert out.trigger_step.tolist() == [7, 7, -1, 2]
    assert out.assign_step[0, 1] == 7 and out.assign_step[1, 0] == 7
    assert np.array_equal(out.hover_step, state.hover_step)
    # clearance of candidates (0,0,0), (0,1,0), (0,5,0), (0,0,6) to the trigger points
    assert np.allclose(out.clearance2[0], [9, 4, 4, 45])
    assert np.allclose(out.clearance2[1], [0.05**2, 0.05**2 + 1, 0.05**2 + 25, 0.05**2 + 36])
    assert np.all(out.clearance2[2:] == np.inf)


def test_trigger_stage_without_candidates_returns_its_input():
    state = _state([[[-5.0, 0, 0]]], [[A]])
    assert deployment.trigger(state, Move(state.pos - 1.0, 3), RULES) is state


def test_arrivals_stage():
    target = np.zeros((1, 5, 3))
    # at rest on the slot / within 1e-9 m and creeping 1e-9 m per step / on the slot but
    # still moving (the landing step; it stops next step) / 0.05 m off / queued at the point
    pos = np.array([[[0, 0, 0], [1e-10, 0, 0], [0, 0, 0], [0.05, 0, 0], [0, 0, 0]]])
    state = _state(pos, [[S, S, S, S, Q]], target=target)
    state = state.replace(vel=np.array([[[0, 0, 0], [0, 1e-8, 0], [0.9, 0, 0], [0, 0, 0],
                                         [0, 0, 0]]]))
    snap = _snapshot(state)
    out = deployment.arrivals(state, Move(pos, 12), RULES)
    assert _unchanged(state, snap)
    assert out.status.tolist() == [[H, H, S, S, Q]]
    assert out.hover_step.tolist() == [[12, 12, -1, -1, -1]]
    assert np.array_equal(out.pos, pos) and np.array_equal(out.vel, state.vel)  # moves nothing
    nobody = _state(pos[:, 2:], [[S, S, Q]], target=target[:, 2:])
    assert deployment.arrivals(nobody, Move(pos, 1), RULES) is nobody


def test_ready_queue_stage():
    pos = np.array([
        [[0.0, 3, 0], [-5, 0, 0], [-3, 0, 0]],  # trigger UAV hovers at (0, 3, 0)
        [[0.0, 0, 0], [-5, 1, 0], [-3, 2, 0]],  # no safe candidate left
        [[1.0, 0, 0], [2, 0, 0], [3, 0, 0]],  # no queue
    ])
    target = np.zeros((3, 3, 3))
    clearance2 = [[9, 4, 4, 45], [0, 1, 1, 1], [0, 0, 0, 0]]
    state = _state(pos, [[H, Q, Q], [H, Q, Q], [S, S, S]], target=target,
                   clearance2=clearance2)
    snap = _snapshot(state)
    out = deployment.ready_queue(state, Move(pos, 4), RULES)
    assert _unchanged(state, snap)
    # trial 0: the head is UAV 2 (3 m from T1 against 5 m); the first candidate with
    # clearance >= (2 R_s)^2 = 16 is (0, 0, 6); one assignment per step
    assert out.status.tolist() == [[H, Q, S], [H, L, L], [S, S, S]]
    assert np.array_equal(out.slot[0, 2], [0, 0, 6]) and np.array_equal(out.target[0, 2], [0, 0, 6])
    assert np.all(np.isnan(out.slot[0, :2])) and np.all(np.isnan(out.slot[1:]))
    assert out.assign_step.tolist() == [[-1, -1, 4], [-1] * 3, [-1] * 3]
    assert np.allclose(out.clearance2[0], [9, 4, 4, 0])  # (0,0,6) now occupied
    # trial 1: the queue holds where it is; the hovering UAV keeps its target
    assert np.array_equal(out.target[1, 1:], pos[1, 1:])
    assert np.array_equal(out.target[1, 0], [0, 0, 0])
    assert np.array_equal(out.clearance2[1:], state.clearance2[1:])
    assert np.array_equal(out.pos, pos) and np.array_equal(out.vel, state.vel)


def test_initial_state_two_phase_and_planned():
    starts = np.arange(12.0).reshape(2, 2, 3)
    two = deployment.initial_state(starts, RULES)
    assert np.all(two.status == A) and np.all(two.target == 0) and np.all(np.isnan(two.slot))
    assert np.all(two.assign_step == -1) and np.all(two.vel == 0)
    slots = starts + 100.0
    planned = deployment.initial_state(starts, RULES, slots=slots)
    assert np.all(planned.status == S) and np.all(planned.assign_step == 0)
    assert np.array_equal(planned.target, slots) and np.array_equal(planned.slot, slots)
    assert planned.clearance2.shape == (2, 4) and not planned.settled
    assert deployment.STAGES == (deployment.trigger, deployment.arrivals, deployment.ready_queue)


def test_safety_tally_counts_onsets_in_continuous_time():
    """Trial 0 closes to 1.5 m (a violation onset), stays, backs off, then passes 0.3 m from
    its neighbour between two samples (a violation and a collision onset). Trial 1 starts
    1 m apart and stays: one violation, at t = 0."""
    p = [[[0.0, 0, 0], [3, 0, 0]], [[0.0, 0, 0], [1.5, 0, 0]], [[0.0, 0, 0], [1.5, 0, 0]],
         [[0.0, 0, 0], [3, 0.3, 0]], [[0.0, 0, 0], [-3, 0.3, 0]]]
    still = np.array([[0.0, 0, 0], [1, 0, 0]])
    path = [np.stack([np.array(q), still]) for q in p]
    tally = safety.start_tally(path[0], SC)
    assert tally.violations.tolist() == [0, 1] and tally.collisions.tolist() == [0, 0]
    seen = []
    for p0, p1 in zip(path, path[1:]):
        tally = safety.tally_step(tally, p0, p1, SC)
        seen.append((tally.violations.tolist(), tally.collisions.tolist()))
    assert seen == [([1, 1], [0, 0]), ([1, 1], [0, 0]), ([1, 1], [0, 0]), ([2, 1], [1, 0])]
    assert np.allclose(tally.min_pair, [0.3, 1.0])
    assert np.allclose(tally.distance[:, 0, 1], [math.sqrt(9.09), 1.0])


# ------------------------------------------------------------------ one source of truth
def test_laws_hold_no_copy_of_the_limits():
    limits = {"a_max", "v_max", "sensing_radius", "dt", "R_sense"}
    for law in [make_law(name) for name in ("hybrid", "pure-apf", "pure-pso", "ipso")]:
        names = set(vars(law))
        if hasattr(law, "fields"):
            names |= set(vars(law.fields))
        assert not names & limits, type(law).__name__
    with pytest.raises(TypeError):
        FieldParams(sensing_radius=5.0)
    with pytest.raises(TypeError):
        HybridLaw(a_max=3.0)


def test_bound_law_reads_the_scenario():
    sc = Scenario(a_max=3.0, sensing_radius=7.0)
    bound = HybridLaw().bind(sc)
    assert isinstance(bound, BoundHybrid) and bound.scenario is sc
    assert bound.a_brake == pytest.approx(0.4 * 3.0)
    assert bind_law(bound, Scenario(a_max=3.0, sensing_radius=7.0)) is bound
    with pytest.raises(ValueError, match="different scenario"):
        bind_law(bound, SC)
    with pytest.raises(ValueError, match="law"):
        run(SC, 3, trial_rngs(0, 3, 1), law="hybrid")


def _ctx(pos, vel, target, hovering, n_uniforms=3):
    pos = np.asarray(pos, float)[None]
    n = pos.shape[1]
    return StepContext(pos=pos, vel=np.asarray(vel, float)[None],
                       target=np.asarray(target, float)[None],
                       hovering=np.asarray(hovering, bool)[None], own_goal=np.zeros((1, n), bool),
                       geom=pair_geometry(pos), uniforms=np.zeros((1, n, n_uniforms)))


@pytest.mark.parametrize("a_max", [3.0, 10.0])
def test_braking_guard_decelerates_with_the_scenarios_a_max(a_max):
    """UAV 0 flies at 10 m/s at a hovering UAV 5.5 m ahead: its approach speed is capped at
    sqrt(2 (0.4 a_max) (5.5 - 1.5)); the other components are untouched."""
    sc = Scenario(a_max=a_max)
    ctx = _ctx([[0, 0, 0], [5.5, 0, 0]], [[10, 1, 0], [0, 0, 0]], [[100, 0, 0], [5.5, 0, 0]],
               [False, True])
    v = {}
    for braking in (False, True):
        law = HybridLaw(braking=braking).bind(sc)
        v[braking], _ = law.desired_velocity(ctx, law.init_state(ctx.pos, ctx.target))
    free, braked = v[False], v[True]
    cap = math.sqrt(2 * 0.4 * a_max * (5.5 - 1.5))
    assert free[0, 0, 0] > cap  # the guard acts
    assert braked[0, 0, 0] == pytest.approx(cap, rel=1e-12)
    assert np.allclose(braked[0, 0, 1:], free[0, 0, 1:])
    assert np.array_equal(braked[0, 1], [0, 0, 0])


def test_sensing_radius_changes_a_hybrid_run():
    ref = run(SC, 10, trial_rngs(5, 10, 2))
    near = run(Scenario(sensing_radius=5.0), 10, trial_rngs(5, 10, 2))
    assert np.array_equal(ref.start, near.start)
    assert not np.array_equal(ref.final_pos, near.final_pos)
    again = run(Scenario(sensing_radius=50.0), 10, trial_rngs(5, 10, 2))
    _assert_same(ref, again)  # the default is R_sense = 50 m


def test_a_max_changes_the_run_and_bounds_every_step():
    """With a_max = 3 every step's velocity change (from the recorded positions) is at most
    a_max dt, except where a UAV settles on its slot or the ground guard raises v_z; the
    default a_max = 10 run has larger changes."""
    slow = Scenario(a_max=3.0)
    res = run(slow, 10, trial_rngs(3, 10, 2), record=True)
    ref = run(Scenario(), 10, trial_rngs(3, 10, 2), record=True)
    assert not np.array_equal(res.final_pos, ref.final_pos)
    dv, dv_ref = _velocity_changes(res), _velocity_changes(ref)
    assert len(dv) > 1000 and len(dv_ref) > 1000
    assert np.all(dv <= 3.0 * slow.dt * (1 + 1e-9))
    assert dv.max() > 0.99 * 3.0 * slow.dt  # the limit is reached
    assert dv_ref.max() > 1.5 * 3.0 * slow.dt


def _velocity_changes(res):
    """``|v_{k+1} - v_k|`` [m/s] of every UAV and every step, from the recorded positions
    alone (no exception: arrival, landing and ground steps included)."""
    sc, traj = res.scenario, res.trajectory
    v = np.diff(traj, axis=0) / sc.dt  # v[k]: velocity of step k + 1
    v_prev = np.concatenate([np.zeros_like(v[:1]), v[:-1]])  # from rest
    return np.linalg.norm(v - v_prev, axis=-1).ravel()


# ------------------------------------------------------------------ whole runs
def test_same_seed_same_result():
    a = run(SC, 8, trial_rngs(7, 8, 3))
    b = run(SC, 8, trial_rngs(7, 8, 3))
    _assert_same(a, b)
    c = run(SC, 8, trial_rngs(8, 8, 3))
    assert not np.array_equal(a.start, c.start)


def test_batch_equals_single_trials():
    batch = run(SC, 6, trial_rngs(11, 6, 4))
    for k in range(4):
        single = run(SC, 6, trial_rngs(11, 6, 1, start=k))
        _assert_same(batch, single, k, 0)


@pytest.mark.parametrize("n", [5, 15, 25])
def test_paper_scenario_hybrid_invariants(n):
    res = run(SC, n, trial_rngs(0, n, 30))
    m = run_metrics(res)
    assert np.all(res.collisions == 0)
    assert np.all(m.coverage_pct <= 100 * math.pi / (2 * math.sqrt(3)) + 1e-9)
    dep = (res.status == Status.HOVERING) & (np.abs(SC.plane_offset(res.final_pos)) < 0.1)
    d = pair_distance(res.final_pos)
    both = dep[:, :, None] & dep[:, None, :] & ~np.eye(n, dtype=bool)
    assert np.all(d[both] >= 2 * SC.safety_radius - 1e-9)
    s = res.slot  # every assigned slot is >= 2 R_s from every other
    has = np.all(np.isfinite(s), axis=-1)
    ds = np.linalg.norm(s[:, :, None] - s[:, None], axis=-1)
    pairs = has[:, :, None] & has[:, None, :] & ~np.eye(n, dtype=bool)
    assert np.all(ds[pairs] >= 2 * SC.safety_radius - 1e-9)
    # deployed UAVs are the trigger UAV plus UAVs that reached an assigned slot
    assert np.all(m.deployed <= has.sum(axis=1) + 1)
    if n <= 15:
        assert np.all(m.deployed == n)
    else:  # the paper's 10 m grid runs out of slots: the rest of the queue holds position
        # (a few may still be braking onto their slots at t_arrive)
        assert np.all(np.isin(res.status, [Status.HOVERING, Status.HOLDING, Status.ASSIGNED]))
        assert np.all(m.holding >= 1)


@pytest.mark.parametrize("algorithm", ["hybrid", "hybrid-unfiltered", "pure-apf", "pure-pso",
                                       "ipso"])
def test_vehicle_limits_hold_along_trajectory(algorithm):
    res = run(SC, 10, trial_rngs(3, 10, 2), law=make_law(algorithm), record=True)
    speed = np.linalg.norm(np.diff(res.trajectory, axis=0), axis=-1) / SC.dt
    assert np.all(speed <= SC.v_max * (1 + 1e-12))  # every step, no exception
    assert np.all(_velocity_changes(res) <= SC.a_max * SC.dt * (1 + 1e-9))
    assert res.max_speed_mps.max() <= SC.v_max * (1 + 1e-12)
    assert res.max_accel_mps2.max() <= SC.a_max * (1 + 1e-9)
    assert np.all(res.trajectory[..., 2] >= SC.ground_clearance)
    # a hovering UAV sits on its slot, and from the step after it lands it never moves
    k = np.arange(len(speed))[:, None, None]
    after = (k >= res.hover_step[None]) & (res.hover_step[None] >= 0)
    assert np.all(speed[after] == 0)
    hov = res.status == Status.HOVERING
    assert np.all(np.linalg.norm(res.final_pos - res.slot, axis=-1)[hov] <= 1e-9)


def test_clamp_velocity_limits():
    rng = np.random.default_rng(0)
    v = rng.normal(size=(50, 3)) * 5
    vs = rng.normal(size=(50, 3)) * 40
    out = clamp_velocity(v, vs, a_max=10, v_max=15, dt=0.1)
    assert np.all(np.linalg.norm(out, axis=-1) <= 15 + 1e-12)
    assert np.all(np.linalg.norm(out - v, axis=-1) <= 1.0 + 1e-12)
    assert np.any(np.linalg.norm(out - v, axis=-1) > 0.999)


def test_segment_distance_against_sampling():
    rng = np.random.default_rng(4)
    p0 = rng.uniform(-3, 3, size=(2, 5, 3))
    p1 = p0 + rng.uniform(-2, 2, size=(2, 5, 3))
    seg, d1 = _segment_min_distance(p0, p1, pair_distance(p0))
    s = np.linspace(0, 1, 20001)[:, None, None, None]
    path = p0 + s * (p1 - p0)
    dd = np.linalg.norm(path[:, :, :, None] - path[:, :, None], axis=-1).min(axis=0)
    off = ~np.eye(5, dtype=bool)
    assert np.allclose(seg[:, off], dd[:, off], atol=1e-6)
    assert np.allclose(d1[:, off], pair_distance(p1)[:, off], atol=1e-9)


def test_pass_through_between_samples_counts_as_collision():
    """Two UAVs swapping places at 15 m/s cross between samples; the segment check sees it."""
    sc = Scenario(a_max=1e6)
    starts = np.array([[[0.0, -0.75, 20.0], [0.0, 0.75, 20.0]]])
    slots = np.array([[[0.0, 30.0, 20.0], [0.0, -30.0, 20.0]]])
    res = run(sc, 2, trial_rngs(0, 2, 1), law=make_law("pure-pso"), starts=starts, slots=slots,
              horizon_s=0.1)
    # after one step of at most 1.5 m each they have passed through each other
    assert res.collisions[0] == 1
    assert res.min_pair_distance[0] < 0.5
    assert np.all(pair_distance(res.final_pos)[0][~np.eye(2, dtype=bool)] > 0.5)


def test_planned_mode_reaches_given_slots():
    from planner.layouts.lattice import hex_layout

    lay = hex_layout(SC, 7)
    starts = np.stack([SC.sample_starts(7, g) for g in trial_rngs(5, 7, 3)])
    res = run(SC, 7, trial_rngs(5, 7, 3), starts=starts,
              slots=np.broadcast_to(lay.slots_world, (3, 7, 3)))
    assert res.mode is Mode.PLANNED
    assert np.all(res.status == Status.HOVERING)
    assert np.allclose(res.final_pos, lay.slots_world[None])
    assert np.all(res.trigger_step == -1)
    assert np.array_equal(res.start, starts)


def test_literal_fields_leave_slots_unreachable():
    """The paper's literal fields hold UAVs off their slots (docs/model.md §2); goal-fade
    fixes it."""
    lit = run(SC, 10, trial_rngs(2, 10, 8),
              law=HybridLaw().with_fields(reachability=Reachability.LITERAL))
    fade = run(SC, 10, trial_rngs(2, 10, 8))
    assert np.all(run_metrics(fade).deployed == 10)
    assert run_metrics(lit).deployed.mean() < 5


def test_horizon_and_early_stop():
    res = run(SC, 3, trial_rngs(1, 3, 2), horizon_s=1.0)
    assert res.horizon_steps == 10 and res.steps == 10
    res = run(SC, 4, trial_rngs(1, 4, 2))
    assert res.steps < SC.arrive_steps  # everyone hovered before t_arrive
    assert np.all(res.status == Status.HOVERING)
    # at the last hover step, or one later if a rounding residue of v was left to zero
    assert res.hover_step.max() <= res.steps <= res.hover_step.max() + 1
    assert not np.any(res.final_vel)


def test_result_to_dict_is_strict_json():
    res = run(SC, 4, trial_rngs(1, 4, 2), horizon_s=2.0, record=True)
    assert isinstance(res, RunResult)
    doc = json.loads(json.dumps(res.to_dict(), allow_nan=False))
    assert doc["scenario"] == json.loads(json.dumps(SC.to_dict()))
    assert doc["mode"] == "two-phase" and doc["law"] == "hybrid" and doc["n"] == 4
    assert doc["final_pos"] == res.final_pos.tolist()
    assert doc["status"][0] == [Status(s).name for s in res.status[0]]
    assert "trajectory" not in doc
    slot = np.array([[np.nan if x is None else x for x in row] for row in
                     np.array(doc["slot"], dtype=object).reshape(-1, 3)], float)
    assert np.array_equal(slot, res.slot.reshape(-1, 3), equal_nan=True)
    assert len(res.to_dict(trajectory=True)["trajectory"]) == res.steps + 1


@pytest.mark.parametrize("kwargs,name", [
    (dict(n=0), "n"), (dict(n=-3), "n"), (dict(n=2.5), "n"),
    (dict(horizon_s=-1.0), "horizon_s"), (dict(horizon_s=math.nan), "horizon_s"),
    (dict(starts=np.full((1, 3, 3), np.nan)), "starts"),
    (dict(starts=np.full((1, 3, 3), np.inf)), "starts"),
    (dict(slots=np.full((1, 3, 3), np.nan)), "slots"),
])
def test_bad_input_names_parameter(kwargs, name):
    args = dict(n=3)
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        run(SC, args.pop("n"), trial_rngs(0, 3, 1), **args)


@pytest.mark.parametrize("kwargs,name", [
    (dict(omega=1.0), "omega"), (dict(omega=-0.1), "omega"), (dict(eta=0), "eta"),
    (dict(stall_steps=0), "stall_steps"), (dict(stall_steps=2.5), "stall_steps"),
    (dict(brake_fraction=0.0), "brake_fraction"),
    (dict(brake_fraction=1.5), "brake_fraction"),
])
def test_bad_law_parameters(kwargs, name):
    with pytest.raises(ValueError, match=name):
        HybridLaw(**kwargs)


@pytest.mark.parametrize("algorithm", ["hybrid", "pure-apf", "pure-pso", "ipso"])
def test_no_uav_goes_below_ground(algorithm):
    res = run(SC, 12, trial_rngs(4, 12, 4), law=make_law(algorithm), record=True)
    assert res.trajectory[..., 2].min() >= -1e-12


