"""The compiled kernel (planner/executor/compiled) against the numpy reference path.

Full runs agree to 1e-9 m with identical events over horizons short enough for that: the
hybrid with its braking guard is chaotic (tests/test_sparse.py
``test_hybrid_is_chaotic_so_full_runs_cannot_agree``), so over long runs every step of a numpy
run is replayed through the kernel from the same state instead, and each step must agree.
Numba runs keep the vehicle limits on every step and, behind the filter, every pair apart.
The first test to fly the kernel compiles it (about 15 s once per machine: ``cache=True``).
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from baselines.pure_apf import PureAPF
from planner.executor import audit, compiled, deployment, engine, safety
from planner.executor.deployment import DeployRules
from planner.executor.draws import Uniforms
from planner.executor.engine import _step, run
from planner.executor.laws import HybridLaw, bind_law
from planner.executor.reference import straight_line_reference
from planner.executor.state import Status
from planner.executor.tracking import TrackingLaw
from planner.model.rng import trial_rngs
from planner.model.scenario import Scenario

SC = Scenario()
#: starts 11-20 m short of the plane: trigger, ready queue, landings and filter brakes early
NEAR = SC.replace(start_low=(170.0, 60.0, 5.0), start_high=(176.0, 66.0, 11.0))
#: a dense start box (tests/test_sparse.py): the safety filter works hard
BOX = SC.replace(start_low=(-15.0, -15.0, 0.0), start_high=(15.0, 15.0, 15.0))
EVENTS = ("status", "assign_step", "hover_step", "trigger_step", "violations", "collisions",
          "filter_brakes", "ground_contacts", "start_conflicts")


def _pair(sc, n, trials, seed, **kw):
    return [run(sc, n, trial_rngs(seed, n, trials), kernel=k, **kw) for k in ("numpy", "numba")]


def _same_run(a, b):
    assert (a.steps, a.horizon_steps, a.safety, a.law) == (b.steps, b.horizon_steps, b.safety,
                                                           b.law)
    np.testing.assert_array_equal(a.start, b.start)
    np.testing.assert_allclose(b.final_pos, a.final_pos, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.final_vel, a.final_vel, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.slot, a.slot, rtol=0, atol=1e-9)  # NaN where none, both
    for name in EVENTS:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    for name in ("min_pair_distance", "max_speed_mps", "min_altitude_m"):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.max_accel_mps2, a.max_accel_mps2, rtol=0, atol=1e-7)


# ------------------------------------------------------------------ (a) full runs agree
@pytest.mark.parametrize("safety_filter", [True, False])
def test_paper_scenario_short_runs_agree(safety_filter):
    a, b = _pair(SC, 15, 3, 4, horizon_s=6.0, safety_filter=safety_filter)
    _same_run(a, b)
    assert np.abs(a.final_pos - a.start).max() > 10.0  # they did fly


def test_runs_through_the_deployment_agree():
    """Trigger, ready queue, landings, filter brakes and the early stop once all hover."""
    a, b = _pair(NEAR, 8, 3, 0, horizon_s=40.0)
    _same_run(a, b)
    assert a.steps < a.horizon_steps  # stopped when settled, at the same step
    assert np.all(a.status == Status.HOVERING) and np.all(a.trigger_step > 0)
    assert a.filter_brakes.sum() > 0


@pytest.mark.parametrize("law", [
    HybridLaw().with_fields(reachability="literal"),
    HybridLaw().with_fields(reachability="hover-short-range", hover_range=3.0),
    HybridLaw(braking=False),
    HybridLaw(omega=0.5, eta=0.3, stall_steps=2, v_stall=0.5, beta_max=4.0),
], ids=["literal", "hover-short-range", "no-braking", "other-gains"])
def test_law_options_agree(law):
    a, b = _pair(NEAR, 10, 2, 3, law=law, horizon_s=5.0)
    _same_run(a, b)
    assert np.any(a.status != Status.ASSEMBLING)


def test_dense_box_with_escape_forces_agrees():
    """30 UAVs packed in a 30 m box: close pairs, the braking guard, the filter's slide
    (rounding grows about 1.6x a step here: 25 steps keep it near 1e-11 m)."""
    a, b = _pair(BOX, 30, 2, 3, horizon_s=2.5)
    _same_run(a, b)
    assert a.filter_brakes.sum() > 0


@pytest.mark.parametrize("n", [1, 2])
def test_tiny_swarms_agree(n):
    a, b = _pair(NEAR, n, 2, 5, horizon_s=20.0)
    _same_run(a, b)


def test_given_starts_and_coincident_pair_agree():
    """Caller's starts with a coincident pair (the tie-break direction, a start conflict)."""
    rng = np.random.default_rng(7)
    starts = NEAR.sample_starts(6, rng)
    starts[1] = starts[0]
    a, b = (run(NEAR, 6, trial_rngs(2, 6, 1), starts=starts, horizon_s=3.0, kernel=k)
            for k in ("numpy", "numba"))
    _same_run(a, b)
    assert a.start_conflicts[0] == 1


def test_trajectory_and_random_streams_agree():
    """Recorded trajectories agree (a trial that settled first stays at rest in it), and each
    generator ends where the numpy path leaves it, also after an early stop."""
    out = []
    for k in ("numpy", "numba"):
        rngs = trial_rngs(1, 6, 3)
        res = run(NEAR, 6, rngs, record=True, horizon_s=40.0, kernel=k)
        out.append((res, [g.random(4) for g in rngs]))
    (a, next_a), (b, next_b) = out
    _same_run(a, b)
    assert a.steps < a.horizon_steps
    assert b.trajectory.shape == a.trajectory.shape == (a.steps + 1, 3, 6, 3)
    np.testing.assert_allclose(b.trajectory, a.trajectory, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(np.array(next_a), np.array(next_b))


def test_one_draw_of_several_blocks_is_the_blocks_stream():
    """What fly_hybrid relies on: one draw of m blocks equals m consecutive block draws."""
    g1, g2 = trial_rngs(3, 7, 2)[0], trial_rngs(3, 7, 2)[0]
    big = g1.random((3 * 64, 7, 3))
    blocks = np.concatenate([g2.random((64, 7, 3)) for _ in range(3)])
    np.testing.assert_array_equal(big, blocks)


# ------------------------------------------------------------------ (b) every step agrees
def _replay(sc, n, trials, steps, *, law=None, seed=1, filtered=True):
    """Step a numpy run; from each of its states also take the kernel's step; compare."""
    bound = bind_law(law or HybridLaw(), sc)
    rngs = trial_rngs(seed, n, trials)
    rules = DeployRules.of(sc, None)
    pos = np.stack([sc.sample_starts(n, g) for g in rngs])
    tiebreak = np.stack([g.standard_normal((n, 3)) for g in rngs])
    state = deployment.initial_state(pos, rules)
    law_state = bound.init_state(state.pos, state.target)
    tally = safety.start_tally(state.pos, sc)
    kin = audit.start_audit(state.pos, sc)
    draws = Uniforms(rngs, n, bound.n_uniforms)
    brakes, fired = 0, 0
    for k in range(steps):
        uni = draws.at(k)
        d = _step(state, law_state, tally, kin, k + 1, bound=bound, rules=rules,
                  tiebreak=tiebreak, uniforms=uni, reference=None, filtered=filtered)
        c = compiled.step_hybrid(state, law_state, tally, kin, k + 1, bound=bound,
                                 rules=rules, tiebreak=tiebreak, uniforms=uni,
                                 filtered=filtered)
        assert np.abs(d[0].pos - c[0].pos).max() <= 1e-9, k
        assert np.abs(d[0].vel - c[0].vel).max() <= 1e-9, k
        for name in ("status", "hover_step", "assign_step", "trigger_step"):
            assert np.array_equal(getattr(d[0], name), getattr(c[0], name)), (k, name)
        np.testing.assert_allclose(c[0].target, d[0].target, rtol=0, atol=1e-9)
        np.testing.assert_allclose(c[0].clearance2, d[0].clearance2, rtol=1e-12, atol=1e-9)
        assert np.array_equal(d[1].stall_count, c[1].stall_count), k
        assert np.array_equal(d[2].violations, c[2].violations), k
        assert np.array_equal(d[2].collisions, c[2].collisions), k
        assert np.allclose(d[2].min_pair, c[2].min_pair, rtol=0, atol=1e-9), k
        assert np.allclose(d[2].distance, c[2].distance, rtol=0, atol=1e-9), k
        assert np.array_equal(d[3].ground_contacts, c[3].ground_contacts), k
        assert np.allclose(d[3].max_speed, c[3].max_speed, rtol=0, atol=1e-9), k
        assert np.allclose(d[3].max_accel, c[3].max_accel, rtol=0, atol=1e-7), k
        assert np.allclose(d[3].min_altitude, c[3].min_altitude, rtol=0, atol=1e-9), k
        assert np.array_equal(d[4], c[4]), k  # filter brakes
        brakes += int(d[4].sum())
        fired += int((d[1].stall_count >= bound.law.stall_steps).sum())
        state, law_state, tally, kin = d[0], d[1], d[2], d[3]
        if state.settled:
            break
    return state, brakes, fired


def test_every_step_of_a_paper_run_agrees():
    """The whole horizon of three paper-scenario trials, N = 12, step by step."""
    state, _, _ = _replay(SC, 12, 3, 504)
    assert np.all(state.status == Status.HOVERING)


def test_every_step_in_a_dense_box_agrees():
    """Filter brakes and escape forces happen, and every step still agrees."""
    _, brakes, fired = _replay(BOX, 30, 2, 150, seed=2)
    assert brakes > 0 and fired > 0


def test_every_step_agrees_without_filter_and_with_hover_range():
    law = HybridLaw().with_fields(reachability="hover-short-range")
    _replay(NEAR, 10, 2, 250, law=law, filtered=False)


# ------------------------------------------------------------------ (c) invariants
@pytest.mark.parametrize("sc,n", [(SC, 15), (BOX, 40)], ids=["paper", "dense-box"])
def test_numba_runs_keep_the_limits_and_the_separation(sc, n):
    res = run(sc, n, trial_rngs(11, n, 4), record=True, kernel="numba")
    traj = res.trajectory
    vel = np.diff(traj, axis=0) / sc.dt  # x_{t+1} = x_t + v_{t+1} dt
    speed = np.linalg.norm(vel, axis=-1)
    dv = np.linalg.norm(np.diff(np.concatenate([np.zeros_like(vel[:1]), vel]), axis=0),
                        axis=-1)
    assert speed.max() <= sc.v_max * (1 + 1e-9)
    assert dv.max() <= sc.a_max * sc.dt * (1 + 1e-9)
    assert np.all(res.max_speed_mps <= sc.v_max * (1 + 1e-12))
    assert np.all(res.max_accel_mps2 <= sc.a_max * (1 + 1e-9))
    assert np.all(traj[..., 2] >= sc.ground_clearance) and res.ground_contacts.sum() == 0
    # behind the filter no pair comes within d_safe: the tally, and the recorded positions
    assert res.safety and res.violations.sum() == 0 and res.collisions.sum() == 0
    assert res.min_pair_distance.min() >= sc.safe_distance
    iu = np.triu_indices(n, 1)
    gaps = np.linalg.norm(traj[:, :, :, None] - traj[:, :, None, :], axis=-1)[..., iu[0], iu[1]]
    assert gaps.min() >= sc.safe_distance
    if sc is SC:
        assert np.all(res.status == Status.HOVERING)


def test_without_the_filter_the_dense_box_has_violations():
    """The separation check above can fail: unfiltered, the same box has close passes."""
    res = run(BOX, 40, trial_rngs(11, 40, 4), safety_filter=False, kernel="numba")
    assert res.violations.sum() > 0


# ------------------------------------------------------------------ (d, e) dispatch
def test_unsupported_cases_raise_for_numba_and_fall_back_for_auto():
    n = 5
    starts = np.stack([SC.sample_starts(n, g) for g in trial_rngs(0, n, 1)])
    slots = np.broadcast_to(SC.to_world(np.array([[4.0 * i, 0.0] for i in range(n)])),
                            starts.shape).copy()
    ref = straight_line_reference(SC, starts, slots)
    cases = {
        "the law is 'pure-apf'": {"law": PureAPF()},
        "slots are given": {"slots": slots, "starts": starts},
        "a reference is given": {"law": TrackingLaw(), "slots": slots, "starts": starts,
                                 "reference": ref},
        "sparse pair path": {"pairs": "sparse"},
    }
    for why, kw in cases.items():
        with pytest.raises(ValueError, match=f"kernel='numba'.*{why}"):
            run(SC, n, trial_rngs(0, n, 1), horizon_s=1.0, kernel="numba", **kw)
        auto = run(SC, n, trial_rngs(0, n, 1), horizon_s=1.0, kernel="auto", **kw)
        ref_run = run(SC, n, trial_rngs(0, n, 1), horizon_s=1.0, kernel="numpy", **kw)
        np.testing.assert_array_equal(auto.final_pos, ref_run.final_pos)  # numpy, bit for bit


def test_auto_is_numba_for_the_default_hybrid():
    auto = run(SC, 15, trial_rngs(0, 15, 2), horizon_s=8.0)
    numba = run(SC, 15, trial_rngs(0, 15, 2), horizon_s=8.0, kernel="numba")
    np.testing.assert_array_equal(auto.final_pos, numba.final_pos)
    assert not compiled.unsupported(bind_law(HybridLaw(), SC), slots=None, reference=None,
                                    sparse=engine.uses_sparse(None, SC, 15))
    # the compiled kernel keeps the hybrid dense up to its own threshold; numpy laws and the
    # numpy kernel go sparse from SPARSE_AUTO_N
    n_mid = engine.SPARSE_AUTO_N
    assert engine.SPARSE_AUTO_N < engine.SPARSE_AUTO_N_COMPILED
    assert not engine.uses_sparse(None, SC, n_mid)
    assert engine.uses_compiled(None, SC, n_mid)
    assert engine.uses_sparse(None, SC, n_mid, kernel="numpy")
    assert engine.uses_sparse(None, SC, n_mid, planned=True)
    assert engine.uses_sparse(None, SC, engine.SPARSE_AUTO_N_COMPILED)  # sparse, numpy
    assert not engine.uses_compiled(None, SC, engine.SPARSE_AUTO_N_COMPILED)


@pytest.mark.parametrize("kernel", ["fast", "NUMBA", None, 1])
def test_kernel_option_is_checked(kernel):
    with pytest.raises(ValueError, match="kernel must be 'auto', 'numpy' or 'numba'"):
        run(SC, 3, trial_rngs(0, 3, 1), kernel=kernel)


def test_importing_the_engine_does_not_import_numba():
    code = ("import sys, planner.executor.engine, planner.executor.compiled; "
            "print('numba' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"


def test_warm_up_loads_the_signature_a_run_uses():
    """compiled.warm_up calls the kernel on arrays of the types every run passes, so a run
    after it compiles nothing more (one signature)."""
    from planner.executor.compiled import hybrid

    compiled.warm_up()
    run(NEAR, 4, trial_rngs(0, 4, 2), horizon_s=1.0, kernel="numba", record=True)
    assert len(hybrid.advance.signatures) == 1


def test_kernel_cache_key_follows_every_kernel_source():
    """numba's cache notices a change of the entry's own file only: the digest of every
    source of the compiled package (and the UAV phases) is a closure variable of the kernel,
    which numba hashes into its cache key."""
    from planner.executor.compiled import hybrid
    from planner.provenance import source_files

    cells = [c.cell_contents for c in hybrid.advance.py_func.__closure__]
    assert hybrid.SOURCE_DIGEST in cells
    files = source_files("planner.executor.compiled", "planner.executor.state")
    for name in ("law", "limiter", "deployment", "tally", "kinematics", "layout"):
        assert f"planner/executor/compiled/{name}.py" in files
