"""The compiled kernel keeps a vehicle's per-axis kinematic maxima (planner/executor/compiled):
per trial the largest horizontal speed, climb, descent, horizontal, upward and downward
acceleration, from the flown states. They must equal the numpy engine's for the same run, an
independent recomputation from the recorded trajectory, and reach the CLI's printed audit;
without a vehicle the kernel keeps none and flies exactly as before."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from planner.executor import audit
from planner.executor.engine import run, uses_compiled
from planner.model.rng import trial_rngs
from planner.model.scenario import Scenario
from planner.model.vehicle import BUILTIN

FIELDS = [f for f, *_ in audit.AXES]


def _custom_profile(seed: int):
    """A per-axis profile with random limits (the kernel's flag must not depend on a name)."""
    g = np.random.default_rng(seed)
    v_xy, v_up, v_down = g.uniform(4, 14), g.uniform(1, 5), g.uniform(0.8, 4)
    a_xy, a_up, a_down = g.uniform(1.5, 8), g.uniform(1, 6), g.uniform(1, 6)
    return dataclasses.replace(BUILTIN["px4-multicopter"], name=f"random-{seed}", v_xy=v_xy,
                               v_up=v_up, v_down=v_down, a_xy=a_xy, a_up=a_up, a_down=a_down,
                               tracking_margin=0.0)  # random limits, not px4's measured E


def _recompute(traj: np.ndarray, dt: float) -> dict:
    """Per-trial maxima of a trajectory ``(steps + 1, batch, n, 3)`` flown from rest, by loops
    over the steps here (not the audit module): the step's velocity is its displacement over
    ``dt``, its acceleration the change of that over ``dt``."""
    out = {f: np.zeros(traj.shape[1]) for f in FIELDS}
    prev = np.zeros(traj.shape[1:])
    for k in range(traj.shape[0] - 1):
        v = (traj[k + 1] - traj[k]) / dt
        a = (v - prev) / dt
        prev = v
        for f, x in (("speed_xy", np.sqrt(v[..., 0] ** 2 + v[..., 1] ** 2)),
                     ("climb", v[..., 2]), ("descent", -v[..., 2]),
                     ("accel_xy", np.sqrt(a[..., 0] ** 2 + a[..., 1] ** 2)),
                     ("accel_up", a[..., 2]), ("accel_down", -a[..., 2])):
            out[f] = np.maximum(out[f], x.max(axis=1))
    return out


VEHICLES = [BUILTIN["px4-multicopter"], BUILTIN["ardupilot-copter"], _custom_profile(7),
            BUILTIN["point-mass"]]


@pytest.mark.parametrize("vehicle", VEHICLES, ids=lambda p: p.name)
@pytest.mark.parametrize("safety_filter", [True, False])
def test_kernel_maxima_equal_the_numpy_engines_for_the_same_run(vehicle, safety_filter):
    """Whole runs, kernel="numba" against kernel="numpy". The two flights agree to rounding
    only for a while (rounding grows over a long horizon, per-axis or not), so the horizon is
    the first 3 s, while the UAVs speed up from rest (no maximum is at a limit yet); the
    full horizon is compared step by step below."""
    sc = Scenario(vehicle=vehicle)
    n, trials = 15, 3
    assert uses_compiled(None, sc, n, kernel="numba")
    kw = dict(horizon_s=3.0, safety_filter=safety_filter)
    fast = run(sc, n, trial_rngs(4, n, trials), kernel="numba", record=True, **kw)
    ref = run(sc, n, trial_rngs(4, n, trials), kernel="numpy", record=True, **kw)
    bare = run(sc, n, trial_rngs(4, n, trials), kernel="numba", **kw)
    assert fast.trajectory.shape == ref.trajectory.shape
    assert np.abs(fast.trajectory - ref.trajectory).max() <= 1e-9  # the same flight
    assert bare.axis_audit is not None  # kept by the kernel, not taken from a record
    for f in FIELDS:
        k, r = getattr(fast.axis_audit, f), getattr(ref.axis_audit, f)
        assert k.shape == (trials,)
        np.testing.assert_allclose(k, r, rtol=0, atol=1e-9, err_msg=f)
        assert np.array_equal(getattr(bare.axis_audit, f), k), f
    # not trivially zero: the swarm speeds up sideways and vertically
    for f in ("speed_xy", "accel_xy"):
        assert np.all(getattr(fast.axis_audit, f) > 0.1), f
    assert np.all(fast.axis_audit.climb + fast.axis_audit.descent > 0)
    assert np.all(fast.axis_audit.accel_up + fast.axis_audit.accel_down > 0)


@pytest.mark.parametrize("vehicle", VEHICLES, ids=lambda p: p.name)
def test_kernel_maxima_equal_a_recomputation_from_its_trajectory(vehicle):
    """Over the whole horizon: the kernel's maxima are those of the flight it recorded."""
    sc = Scenario(vehicle=vehicle)
    n, trials = 15, 3
    fast = run(sc, n, trial_rngs(5, n, trials), kernel="numba", record=True)
    bare = run(sc, n, trial_rngs(5, n, trials), kernel="numba")
    again = _recompute(fast.trajectory, sc.dt)
    for f in FIELDS:
        k = getattr(fast.axis_audit, f)
        np.testing.assert_allclose(k, again[f], rtol=1e-9, atol=1e-9, err_msg=f)
        assert np.array_equal(getattr(bare.axis_audit, f), k), f
    # the per-axis maxima sit inside the 3-D ones the kernel kept beside them
    assert np.all(fast.axis_audit.speed_xy <= fast.max_speed_mps * (1 + 1e-12))
    assert np.all(fast.axis_audit.accel_xy <= fast.max_accel_mps2 * (1 + 1e-12))
    if not vehicle.isotropic:  # behind the per-axis limiter every maximum is within its limit
        rows = audit.axis_rows(fast.axis_audit, sc.profile)
        assert all(r["within"] for r in rows), rows


def _replay(sc, n, trials, *, seed, filtered):
    """Step a numpy run over its whole horizon; from each of its states also take the
    kernel's step (compiled.step_hybrid); the per-axis maxima after the step must agree."""
    from planner.executor import compiled, deployment, safety
    from planner.executor.deployment import DeployRules
    from planner.executor.draws import Uniforms
    from planner.executor.engine import _step, horizon_steps
    from planner.executor.laws import HybridLaw, bind_law

    bound = bind_law(HybridLaw(), sc)
    rngs = trial_rngs(seed, n, trials)
    rules = DeployRules.of(sc, None)
    pos = np.stack([sc.sample_starts(n, g) for g in rngs])
    tiebreak = np.stack([g.standard_normal((n, 3)) for g in rngs])
    state = deployment.initial_state(pos, rules)
    law_state = bound.init_state(state.pos, state.target)
    tally, kin = safety.start_tally(state.pos, sc), audit.start_audit(state.pos, sc)
    draws = Uniforms(rngs, n, bound.n_uniforms)
    changed = 0
    for k in range(horizon_steps(sc, None)):
        uni = draws.at(k)
        d = _step(state, law_state, tally, kin, k + 1, bound=bound, rules=rules,
                  tiebreak=tiebreak, uniforms=uni, reference=None, filtered=filtered)
        c = compiled.step_hybrid(state, law_state, tally, kin, k + 1, bound=bound,
                                 rules=rules, tiebreak=tiebreak, uniforms=uni,
                                 filtered=filtered)
        assert np.abs(d[0].vel - c[0].vel).max() <= 1e-9, k
        for f in FIELDS:
            np.testing.assert_allclose(getattr(c[3].axes, f), getattr(d[3].axes, f), rtol=0,
                                       atol=1e-9, err_msg=f"{f} at step {k}")
        changed += sum(not np.array_equal(getattr(d[3].axes, f), getattr(kin.axes, f))
                       for f in FIELDS)
        state, law_state, tally, kin = d[0], d[1], d[2], d[3]
        if state.settled:
            break
    return changed


@pytest.mark.parametrize("vehicle", [BUILTIN["px4-multicopter"], _custom_profile(11)],
                         ids=lambda p: p.name)
def test_every_step_of_a_whole_run_keeps_the_numpy_maxima(vehicle):
    assert _replay(Scenario(vehicle=vehicle), 12, 2, seed=1, filtered=True) > 12


def test_point_mass_given_explicitly_flies_the_kernel_bit_identical_to_the_default():
    n = 15
    a = run(Scenario(), n, trial_rngs(2, n, 3), record=True, kernel="numba")
    b = run(Scenario(vehicle=BUILTIN["point-mass"]), n, trial_rngs(2, n, 3), record=True,
            kernel="numba")
    assert a.axis_audit is None and b.axis_audit is not None
    for key in ("trajectory", "final_pos", "final_vel", "status", "hover_step",
                "min_pair_distance", "max_speed_mps", "max_accel_mps2", "min_altitude_m",
                "filter_brakes", "violations"):
        assert np.array_equal(getattr(a, key), getattr(b, key)), key
    # an isotropic vehicle's horizontal and vertical maxima bound its 3-D ones
    ax = b.axis_audit
    top = np.maximum(ax.speed_xy, np.maximum(ax.climb, ax.descent))
    assert np.all(top <= a.max_speed_mps * (1 + 1e-12))
    assert np.all(a.max_speed_mps <= np.hypot(ax.speed_xy, np.maximum(ax.climb, ax.descent))
                  * (1 + 1e-12))


def test_simulate_cli_prints_the_compiled_runs_per_axis_audit(capsys):
    from planner.simulate import main

    sc = Scenario(vehicle=BUILTIN["px4-multicopter"])
    assert uses_compiled(None, sc, 15)
    assert main(["--n", "15", "--trials", "20", "--vehicle", "px4-multicopter"]) == 0
    out = capsys.readouterr().out
    assert "not available" not in out
    ref = run(sc, 15, trial_rngs(0, 15, 20), kernel="numpy")
    printed = {}
    for what, value, limit in re.findall(r"^\s+([a-z ]+?)\s+(\d+\.\d{4}) <= (\S+) ", out, re.M):
        printed[what] = (float(value), float(limit))
    for field, what, _unit, limit in audit.AXES:
        value, bound = printed[what]
        assert bound == getattr(sc.profile, limit)
        assert value == pytest.approx(float(np.max(getattr(ref.axis_audit, field))), abs=6e-5)
