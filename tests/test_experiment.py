"""The Monte-Carlo experiment (analysis.experiment): safety of the hybrid and planned
algorithms, the Voronoi reference of docs/model.md §6, paired streams, and resumability."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

import analysis.experiment.runner as experiment
from analysis.experiment.runner import TIMING_COLUMNS, run_experiment, simulate_chunk
from baselines.registry import Algorithm
from planner.model.rng import trial_rngs
from planner.model.scenario import Scenario

PAPER_VORONOI = {5: 69.28, 10: 138.56, 15: 207.85, 20: 277.13, 25: 346.41}  # [m^2] docs/model.md §6


def _untimed(df: pd.DataFrame) -> pd.DataFrame:
    return df.drop(columns=list(TIMING_COLUMNS)).reset_index(drop=True)


def test_hybrid_and_planned_do_not_collide():
    df = run_experiment(["hybrid", "planned-hex", "planned-compact"], [5, 15], 4, seed=0,
                        progress=False, workers=1)
    assert len(df) == 3 * 2 * 4
    assert df["collisions"].sum() == 0
    planned = df[df["algorithm"].str.startswith("planned")]
    assert (planned["deployed"] == planned["n"]).all()


def test_pure_pso_collides_in_a_dense_start():
    dense = Scenario(start_low=(-3.0, -3.0, 0.0), start_high=(3.0, 3.0, 3.0))
    df = run_experiment(["pure-pso"], [10], 2, seed=0, progress=False, workers=1,
                        scenario=dense)
    assert (df["collisions"] > 0).all()


def test_voronoi_reference_matches_spec():
    df = run_experiment(["planned-hex"], list(PAPER_VORONOI), 1, seed=0, progress=False,
                        workers=1)
    r_s = Scenario().safety_radius
    for n, literal in PAPER_VORONOI.items():
        expected = n * 2 * math.sqrt(3) * r_s**2
        assert expected == pytest.approx(literal, abs=1e-2)
        got = df.loc[df["n"] == n, "voronoi_reference_m2"]
        np.testing.assert_allclose(got, expected, rtol=1e-12)
        np.testing.assert_allclose(got, literal, atol=1e-2)


def test_every_algorithm_sees_the_same_starts():
    sc = Scenario()
    starts = [simulate_chunk(v, sc, 5, 0, 0, 2, horizon_s=0.5).result.start for v in Algorithm]
    for s in starts[1:]:
        np.testing.assert_array_equal(s, starts[0])
    # trial k's stream does not depend on the batch it is simulated in
    a = trial_rngs(3, 6, 4)[3].random(5)
    b = trial_rngs(3, 6, 1, start=3)[0].random(5)
    np.testing.assert_array_equal(a, b)


def test_chunking_and_workers_do_not_change_numbers():
    algs, sizes = ["hybrid", "planned-compact"], [5]
    one = run_experiment(algs, sizes, 3, seed=1, progress=False, workers=1, chunk_trials=3)
    two = run_experiment(algs, sizes, 3, seed=1, progress=False, workers=2, chunk_trials=2)
    pd.testing.assert_frame_equal(_untimed(one), _untimed(two))


def test_resume_after_interruption(tmp_path, monkeypatch):
    algs, sizes, trials = ["hybrid", "pure-apf", "planned-hex"], [5, 6], 5
    kwargs = dict(progress=False, workers=1, chunk_trials=2)
    reference = run_experiment(algs, sizes, trials, 7, out_dir=tmp_path / "straight", **kwargs)

    real = experiment._run_chunk
    calls = {"n": 0}

    def flaky(task):
        if calls["n"] == 4:
            raise KeyboardInterrupt("simulated interruption")
        calls["n"] += 1
        return real(task)

    monkeypatch.setattr(experiment, "_run_chunk", flaky)
    out = tmp_path / "resumed"
    with pytest.raises(KeyboardInterrupt):
        run_experiment(algs, sizes, trials, 7, out_dir=out, **kwargs)
    assert len(list((out / "parts").glob("*.parquet"))) == 4
    assert not (out / "results.parquet").exists()
    assert not list(out.rglob(".*"))  # no temporary files left behind

    monkeypatch.setattr(experiment, "_run_chunk", real)
    resumed = run_experiment(algs, sizes, trials, 7, out_dir=out, **kwargs)
    chunks = len(algs) * len(sizes) * 3
    assert resumed.attrs["chunks_loaded"] == 4
    assert resumed.attrs["chunks_computed"] == chunks - 4

    assert not resumed.duplicated(["algorithm", "n", "trial"]).any()
    assert len(resumed) == len(algs) * len(sizes) * trials
    pd.testing.assert_frame_equal(_untimed(resumed), _untimed(reference))
    stored = pd.read_parquet(out / "results.parquet")
    pd.testing.assert_frame_equal(_untimed(stored), _untimed(reference))
    assert len(pd.read_csv(out / "results.csv")) == len(reference)

    # a rerun with everything stored computes nothing
    again = run_experiment(algs, sizes, trials, 7, out_dir=out, **kwargs)
    assert again.attrs["chunks_computed"] == 0
    pd.testing.assert_frame_equal(again, resumed)


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="algorithm must be one of"):
        run_experiment(["hybrid", "nope"], [5], 1, 0, progress=False)
    with pytest.raises(ValueError, match="size"):
        run_experiment(["hybrid"], [0], 1, 0, progress=False)
    with pytest.raises(ValueError, match="trials"):
        run_experiment(["hybrid"], [5], 0, 0, progress=False)


# ------------------------------------------------------------------------------ store keys
def test_store_key_follows_the_source_not_version_numbers(monkeypatch):
    """The part and layout key is built from the source digest of the code that computes a
    chunk: a change there gives a new key; the hand-raised version constants do not enter."""
    from analysis.experiment import store
    from planner import provenance
    from planner.executor import engine
    from planner.layouts import search

    sc = Scenario()
    keys = {a: store.digest(a, sc, 0) for a in Algorithm}
    monkeypatch.setattr(engine, "EXECUTOR_VERSION", engine.EXECUTOR_VERSION + 100)
    monkeypatch.setattr(search, "SEARCH_VERSION", search.SEARCH_VERSION + 100)
    assert {a: store.digest(a, sc, 0) for a in Algorithm} == keys
    real = provenance.source_digest
    assert real(*store.STORE_SOURCES) != real()  # the store's own package is in it
    monkeypatch.setattr(provenance, "source_digest", lambda *modules: "0123456789abcdef")
    changed = {a: store.digest(a, sc, 0) for a in Algorithm}
    assert all(changed[a] != keys[a] for a in Algorithm)


def test_a_part_stored_under_another_source_digest_is_not_reused(tmp_path, monkeypatch,
                                                                caplog):
    import logging

    from analysis.experiment import store
    from planner import provenance

    kw = dict(out_dir=tmp_path, progress=False, workers=1, chunk_trials=2)
    first = run_experiment(["hybrid"], [5], 2, 0, **kw)
    assert first.attrs["chunks_computed"] == 1
    (old,) = (tmp_path / "parts").glob("hybrid_*.parquet")
    monkeypatch.setattr(provenance, "source_digest", lambda *modules: "0123456789abcdef")
    key = store.digest(Algorithm.HYBRID, Scenario(), 0)
    new = store.part_path(tmp_path / "parts", Algorithm.HYBRID, 5, 0, 2, key)
    assert new != old
    new.write_bytes(old.read_bytes())  # the old part under the new name: its header says no
    with caplog.at_level(logging.WARNING, logger="analysis.experiment.store"):
        again = run_experiment(["hybrid"], [5], 2, 0, **kw)
    assert (again.attrs["chunks_loaded"], again.attrs["chunks_computed"]) == (0, 1)
    assert any(str(new) in r.getMessage() and "config digest" in r.getMessage()
               for r in caplog.records)
    pd.testing.assert_frame_equal(_untimed(again), _untimed(first))
