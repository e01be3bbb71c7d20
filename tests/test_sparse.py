"""The sparse pair path (planner/executor/neighbors.py) against the dense reference.

The sparse path keeps one Verlet list per run (rebuilt every few steps); every comparison
below runs on lists built steps earlier, as a sparse run does.

Full runs of the non-chaotic laws (planned tracking flight, Pure APF, PSO, IPSO) agree to
1e-9 m with identical events. The hybrid with its braking guard is chaotic: the dense path
itself turns a 1e-13 m change of the starts into metres (test_hybrid_is_chaotic...), so two
arithmetics cannot agree over a whole run; for it every step of a dense run is replayed
through the sparse step from the same state, and each step's outcome must agree.
"""

from __future__ import annotations

import numpy as np
import pytest

from baselines.pure_apf import PureAPF
from baselines.pure_pso import IPSO, PurePSO
from planner.executor import deployment, engine, safety
from planner.executor.deployment import DeployRules
from planner.executor.draws import Uniforms as _Uniforms
from planner.executor.engine import _step, run
from planner.executor.laws import HybridLaw, bind_law
from planner.executor.neighbors import Neighbourhood, PairCache, verlet_margin
from planner.executor.reference import straight_line_reference
from planner.executor.tracking import TrackingLaw
from planner.layouts.lattice import hex_layout
from planner.model.rng import trial_rngs
from planner.model.scenario import Scenario

SC = Scenario()
BOX = SC.replace(start_low=(-15.0, -15.0, 0.0), start_high=(15.0, 15.0, 15.0))  # dense start


def _same_run(a, b, *, pos_tol=1e-9, min_tol=1e-9):
    assert a.steps == b.steps
    assert np.abs(a.final_pos - b.final_pos).max() <= pos_tol
    for name in ("status", "hover_step", "assign_step", "trigger_step", "violations",
                 "collisions", "filter_brakes", "start_conflicts"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert np.allclose(a.min_pair_distance, b.min_pair_distance, rtol=0, atol=min_tol)


@pytest.mark.parametrize("law,sc,n", [(PureAPF(), SC, 200), (PureAPF(), BOX, 30),
                                      (IPSO(), SC, 200), (PurePSO(), BOX, 30),
                                      (HybridLaw(braking=False), SC, 40)])
def test_full_runs_agree(law, sc, n):
    rngs = lambda: trial_rngs(5, n, 2)  # noqa: E731
    horizon = 20.0 if n >= 200 else None
    a = run(sc, n, rngs(), law=law, pairs="dense", horizon_s=horizon)
    b = run(sc, n, rngs(), law=law, pairs="sparse", horizon_s=horizon)
    # PSO collides: at a pair distance near 0 the dense Gram form is good to ~1e-6 m only
    _same_run(a, b, min_tol=1e-5 if isinstance(law, PurePSO) else 1e-9)


@pytest.mark.parametrize("n,trials", [(5, 3), (200, 1)])
def test_planned_flight_agrees(n, trials):
    slots = SC.to_world(hex_layout(SC, n).slots_plane)
    rngs = trial_rngs(2, n, trials)
    starts = np.stack([SC.sample_starts(n, g) for g in rngs])
    goals = np.broadcast_to(slots, starts.shape)
    ref = straight_line_reference(SC, starts, goals)
    out = [run(SC, n, trial_rngs(2, n, trials), law=TrackingLaw(), slots=goals.copy(),
               starts=starts, reference=ref, pairs=mode) for mode in ("dense", "sparse")]
    assert out[0].steps > 50
    _same_run(*out)


def _replay(sc, n, trials, law, steps, *, seed=1, slots=None):
    """Step a dense run; from each of its states also take the sparse step (on one Verlet
    list kept across the steps, as a sparse run keeps it); compare."""
    bound = bind_law(law, sc)
    rngs = trial_rngs(seed, n, trials)
    rules = DeployRules.of(sc, None)
    pos = np.stack([sc.sample_starts(n, g) for g in rngs])
    tiebreak = np.stack([g.standard_normal((n, 3)) for g in rngs])
    state = deployment.initial_state(pos, rules, slots=slots)
    law_state = bound.init_state(state.pos, state.target)
    dense_t = safety.start_tally(state.pos, sc)
    sparse_t = safety.start_tally_sparse(state.pos, sc, Neighbourhood(state.pos))
    assert np.allclose(dense_t.min_pair, sparse_t.min_pair, atol=1e-9)
    from planner.executor import audit

    kin = audit.start_audit(state.pos, sc)
    draws = _Uniforms(rngs, n, bound.n_uniforms)
    cache = PairCache(trials, n, cutoff=engine._sparse_cutoff(bound, True),
                      margin=verlet_margin(sc))
    worst, brakes = 0.0, 0
    for k in range(steps):
        kw = dict(bound=bound, rules=rules, tiebreak=tiebreak, uniforms=draws.at(k),
                  reference=None, filtered=True)
        d = _step(state, law_state, dense_t, kin, k + 1, sparse=False, **kw)
        bare = safety.SafetyTally(None, dense_t.violations, dense_t.collisions,
                                  dense_t.min_pair)
        s = _step(state, law_state, bare, kin, k + 1, sparse=cache, **kw)
        worst = max(worst, float(np.abs(d[0].pos - s[0].pos).max()))
        assert np.abs(d[0].vel - s[0].vel).max() <= 1e-9, k
        for name in ("status", "hover_step", "assign_step", "trigger_step"):
            assert np.array_equal(getattr(d[0], name), getattr(s[0], name)), (k, name)
        assert np.array_equal(d[4], s[4]), k  # filter brakes
        assert np.array_equal(d[2].violations, s[2].violations), k
        assert np.array_equal(d[2].collisions, s[2].collisions), k
        assert np.allclose(d[2].min_pair, s[2].min_pair, rtol=0, atol=1e-9), k
        if hasattr(d[1], "stall_count"):
            assert np.array_equal(d[1].stall_count, s[1].stall_count), k
        brakes += int(d[4].sum())
        state, law_state, dense_t, kin = d[0], d[1], d[2], d[3]
        if state.settled:
            break
    assert worst <= 1e-9
    assert cache.builds.max() < max(2, 0.6 * cache.updates)  # the lists were reused
    return state, brakes


@pytest.mark.parametrize("sc,n,trials,steps", [(SC, 200, 1, 120), (SC, 12, 3, 504),
                                               (BOX, 30, 2, 300)])
def test_hybrid_every_step_agrees(sc, n, trials, steps):
    state, _ = _replay(sc, n, trials, HybridLaw(), steps)
    assert np.any(state.status != deployment.Status.ASSEMBLING)  # reached the deployment


def test_hybrid_short_sensing_and_hover_range():
    sc = SC.replace(sensing_radius=12.0)
    law = HybridLaw().with_fields(reachability="hover-short-range")
    _replay(sc, 40, 2, law, 300)


def test_hybrid_is_chaotic_so_full_runs_cannot_agree():
    """Why the hybrid is compared step by step: the dense path against itself, starts moved
    by 1e-13 m, ends metres apart (a full sparse run differs from the dense one likewise)."""
    a = run(SC, 20, trial_rngs(3, 20, 1))
    b = run(SC, 20, trial_rngs(3, 20, 1), starts=a.start + 1e-13)
    assert np.abs(a.final_pos - b.final_pos).max() > 1e-6


def test_sparse_hybrid_is_safe_in_a_dense_box():
    res = run(BOX, 60, trial_rngs(0, 60, 2), pairs="sparse")
    assert res.collisions.sum() == 0 and res.violations.sum() == 0
    assert res.min_pair_distance.min() >= BOX.safe_distance


def test_pairs_option():
    assert engine._sparse_mode("auto", engine.SPARSE_AUTO_N, bind_law(HybridLaw(), SC))
    assert not engine._sparse_mode("auto", 15, bind_law(HybridLaw(), SC))
    with pytest.raises(ValueError, match="pairs must be"):
        run(SC, 3, trial_rngs(0, 3, 1), pairs="fast")


def test_no_dense_pair_array_on_the_sparse_path(monkeypatch):
    from planner.executor import fields

    def boom(*a, **k):
        raise AssertionError("dense pair array built")

    monkeypatch.setattr(fields, "pair_distance", boom)
    monkeypatch.setattr(engine, "pair_geometry", boom)
    monkeypatch.setattr(safety, "_segment_min_distance", boom)
    for law in (HybridLaw(), PureAPF(), IPSO()):
        run(SC, 30, trial_rngs(0, 30, 1), law=law, pairs="sparse", horizon_s=3.0)
