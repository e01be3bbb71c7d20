"""Global sensitivity study (analysis.sensitivity): the SALib wiring against known Sobol
indices, determinism and resumption of the study, bad ranges, and the premises it relies on."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd
import pytest

from analysis import sensitivity as sens
from analysis.sensitivity.study import part_path
from planner.model.scenario import Scenario

# ----------------------------------------------------------------- index pipeline (analytic)
A_ISH, B_ISH = 7.0, 0.1


def _ishigami(X):
    return (np.sin(X[:, 0]) + A_ISH * np.sin(X[:, 1]) ** 2
            + B_ISH * X[:, 2] ** 4 * np.sin(X[:, 0]))


def _ishigami_exact():
    """Analytic indices of the Ishigami function on [-pi, pi]^3 (Ishigami & Homma 1990;
    Sobol' & Levitan 1999; Saltelli et al., *Global Sensitivity Analysis: The Primer*, 2008,
    §4.7): S = (0.3139, 0.4424, 0), ST = (0.5576, 0.4424, 0.2437) for a = 7, b = 0.1."""
    a, b, pi4 = A_ISH, B_ISH, math.pi ** 4
    v1 = 0.5 * (1 + b * pi4 / 5) ** 2
    v2 = a ** 2 / 8
    v13 = b ** 2 * math.pi ** 8 * (1 / 18 - 1 / 50)
    v = v1 + v2 + v13
    return np.array([v1, v2, 0.0]) / v, np.array([v1 + v13, v2, v13]) / v


def test_ishigami_closed_form_matches_the_literature():
    s1, st = _ishigami_exact()
    np.testing.assert_allclose(s1, [0.314, 0.442, 0.0], atol=6e-4)
    np.testing.assert_allclose(st, [0.558, 0.442, 0.244], atol=6e-4)


def test_sobol_pipeline_reproduces_the_ishigami_indices_within_their_intervals():
    problem = {"num_vars": 3, "names": ["x1", "x2", "x3"], "bounds": [[-math.pi, math.pi]] * 3}
    X = sens.sample_design(problem, 1024, seed=3)
    assert X.shape == (1024 * 5, 3)
    si = sens.sobol_indices(problem, _ishigami(X), seed=3)
    s1, st = _ishigami_exact()
    assert np.all(np.abs(si["S1"] - s1) <= si["S1_conf"])
    assert np.all(np.abs(si["ST"] - st) <= si["ST_conf"])
    assert np.all(si["ST_conf"] < 0.1)  # the intervals are informative, not just wide


def test_a_parameter_without_effect_gets_zero_total_index_within_its_interval():
    problem = {"num_vars": 3, "names": ["a", "b", "dummy"], "bounds": [[0, 1], [0, 2], [0, 1]]}
    X = sens.sample_design(problem, 256, seed=1)
    Y = np.sin(3 * X[:, 0]) + 0.5 * X[:, 1] ** 2  # "dummy" cannot enter
    si = sens.sobol_indices(problem, Y, seed=1)
    assert abs(si["ST"][2]) <= si["ST_conf"][2] + 1e-12
    assert np.all(si["ST"][:2] > si["ST_conf"][:2])  # the others are detected
    Xm = sens.sample_design(problem, 40, method="morris", seed=1)
    Ym = np.sin(3 * Xm[:, 0]) + 0.5 * Xm[:, 1] ** 2
    mo = sens.morris_indices(problem, Xm, Ym, seed=1)
    assert mo["mu_star"][2] == 0.0 and np.all(mo["mu_star"][:2] > 0)


def test_a_constant_output_has_no_indices():
    problem = {"num_vars": 2, "names": ["a", "b"], "bounds": [[0, 1], [0, 1]]}
    X = sens.sample_design(problem, 8, seed=0)
    si = sens.sobol_indices(problem, np.zeros(len(X)))
    assert np.isnan(si["ST"]).all() and np.isnan(si["S1_conf"]).all()
    # varying in one cross-sample row only: the base samples A, B carry no variance, which
    # the estimators divide by, so there are no indices either
    Y = np.zeros(len(X))
    Y[1] = 1.0  # block 0, row AB_1
    assert np.isnan(sens.sobol_indices(problem, Y)["ST"]).all()


# ------------------------------------------------------------------------------ ranges
@pytest.mark.parametrize("ranges,words", [
    ({"k_att": [3.0, 3.0]}, ["k_att", "low"]),
    ({"v_max": [20.0, 10.0]}, ["v_max", "low"]),
    ({"bogus": [0.0, 1.0]}, ["bogus", "unknown"]),
    ({"k_a": [1.0, 2.0], "k_att": [1.0, 2.0]}, ["k_att", "twice"]),
    ({"eta": [0.1]}, ["eta", "[low, high]"]),
    ({"a_max": ["x", 2.0]}, ["a_max", "numbers"]),
    ({"sigma": [1.0, float("inf")]}, ["sigma", "finite"]),
    ({}, ["no parameter"]),
])
def test_bad_ranges_are_one_line_naming_the_parameter(ranges, words):
    with pytest.raises(ValueError) as info:
        sens.check_ranges(ranges)
    msg = str(info.value)
    assert "\n" not in msg and all(w in msg for w in words), msg


def test_ranges_file_and_cli_errors_are_one_line(tmp_path, capsys):
    bad = tmp_path / "ranges.toml"
    bad.write_text("k_rep = [4.0, 1.0]  # reversed\n")
    assert sens.main(["--ranges", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: --ranges") and "k_rep" in err[0]
    assert sens.main(["--samples", "12", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--samples" in err[0] and "power of two" in err[0]
    assert sens.main(["--scheduler", "udp://x", "--out", str(tmp_path / "o")]) == 2
    assert "--scheduler" in capsys.readouterr().err


def test_default_ranges_file_covers_the_issue_parameters():
    ranges = sens.load_ranges()
    assert {"k_att", "k_rep", "omega", "eta", "sensing_radius", "v_max", "a_max",
            "threat_speed", "start_box_scale", "sigma"} <= set(ranges)
    text = sens.DEFAULT_RANGES.read_text()
    for name in ranges:  # every range says why
        line = next(ln for ln in text.splitlines() if ln.startswith(name + " "))
        assert "#" in line and len(line.split("#", 1)[1].strip()) > 10


@pytest.mark.parametrize("ranges,param", [
    ({"omega": [0.5, 1.3]}, "omega"),  # omega < 1 is required by the law
    ({"sigma": [0.01, 0.05]}, "sigma"),  # below 0.04 R_s = 0.08 m
    ({"v_max": [5.0, 10.0], "threat_speed": [2e4, 3e4]}, "threat_speed"),  # t_arrive < dt
])
def test_a_sample_the_model_refuses_is_reported_with_its_parameter(ranges, param):
    cfg = sens.StudyConfig(ranges=ranges, samples=2, n=3, trials=1)
    with pytest.raises(ValueError) as info:
        sens.run_study(cfg, progress=False)
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith("sample ") and f"{param} = " in msg, msg


# ------------------------------------------------------------------ premises of the study
def test_flights_do_not_read_the_parameters_they_share():
    """The evaluation shares one flight between rows that differ only in parameters the
    flight does not read (flight_inputs): check that premise on real flights."""
    cfg = sens.StudyConfig(ranges={"v_max": [10.0, 20.0]}, n=4, trials=2)
    base = {"v_max": 12.0, "k_att": 3.0, "sensing_radius": 50.0, "threat_speed": 30.0,
            "sigma": 5.0}
    varied = {"hybrid": {"threat_speed": 42.0, "sigma": 9.0},
              "planned-hex": {"threat_speed": 42.0, "sigma": 9.0, "k_att": 5.5,
                              "sensing_radius": 21.0, "omega": 0.7, "eta": 0.18}}
    for law, change in varied.items():
        assert set(change).isdisjoint(sens.flight_inputs(law, sens.PARAMETERS))
        a = sens.fly(law, *sens.apply_sample(base)[:2], cfg, 40.0)
        b = sens.fly(law, *sens.apply_sample({**base, **change})[:2], cfg, 40.0)
        for attr in ("final_pos", "hover_step", "violations", "min_pair_distance"):
            np.testing.assert_array_equal(getattr(a, attr), getattr(b, attr))
    assert "k_att" in sens.flight_inputs("hybrid", ["k_att", "sigma"])


def test_outputs_agree_with_the_run_metrics():
    from analysis.metrics import run_metrics

    cfg = sens.StudyConfig(ranges={"v_max": [10.0, 20.0]}, n=5, trials=3)
    sc = Scenario()
    for law in sens.LAWS:
        res = sens.fly(law, sc, None, cfg, sc.t_arrive)
        m = run_metrics(res)
        got = sens.flight_outputs(res, sc.t_arrive, 5.0, horizon_s=sc.t_arrive)
        assert got["coverage_at_arrival_pct"] == pytest.approx(
            m.coverage_at_arrival_pct.mean(), rel=1e-9)
        full = np.where(np.isfinite(m.time_to_full_barrier_s), m.time_to_full_barrier_s,
                        sc.t_arrive)
        assert got["time_to_full_barrier_s"] == pytest.approx(full.mean(), rel=1e-9)
        assert got["never_full"] == pytest.approx(np.mean(~np.isfinite(
            m.time_to_full_barrier_s)))
        assert got["violations"] == m.violations.mean()
        assert 0.0 <= got["capture_prob"] <= 1.0


# ------------------------------------------------------------------ the study: determinism
def _tiny(**kw):
    """Two base samples of three parameters, three UAVs, a threat arriving after 15 s."""
    return sens.StudyConfig(ranges={"k_att": [2.0, 4.0], "v_max": [10.0, 20.0],
                                    "sigma": [3.0, 6.0]},
                            samples=2, n=3, trials=2, chunk=1, horizon_s=15.0,
                            scenario=Scenario(threat_speed=100.0), **kw)


def test_study_is_deterministic_and_resumes_only_the_missing_chunk(tmp_path):
    cfg = _tiny()
    first = sens.run_study(cfg, tmp_path / "a", progress=False)
    sens.run_study(cfg, tmp_path / "b", progress=False, figure=False)
    a = pd.read_parquet(tmp_path / "a" / "samples.parquet")
    b = pd.read_parquet(tmp_path / "b" / "samples.parquet")
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    assert first.chunks_computed == 2 and len(a) == cfg.evaluations == 2 * 5
    # censoring: no time beyond H, and a flagged trial counts as H
    for law in sens.LAWS:
        t = a[f"{law}.time_to_full_barrier_s"]
        assert (t <= 15.0 + 1e-9).all() and a[f"{law}.never_full"].between(0, 1).all()
        assert (t[a[f"{law}.never_full"] == 1] == 15.0).all()
    parts = sorted((tmp_path / "a" / "parts").glob("*.parquet"))
    assert len(parts) == 2
    kept = parts[1].stat().st_mtime_ns
    parts[0].unlink()
    resumed = sens.run_study(cfg, tmp_path / "a", progress=False, figure=False)
    assert (resumed.chunks_loaded, resumed.chunks_computed) == (1, 1)
    assert parts[1].stat().st_mtime_ns == kept
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "a" / "samples.parquet"), b,
                                  check_exact=True)
    tidy = pd.read_csv(tmp_path / "a" / "indices.csv")
    assert list(tidy.columns) == ["law", "output", "parameter", "index", "value", "conf"]
    assert set(tidy["index"]) == {"S1", "ST"}
    # planned flight reads no hybrid gain: its total index for k_att is exactly 0
    st = tidy[(tidy["law"] == "planned-hex") & (tidy["index"] == "ST")
              & (tidy["parameter"] == "k_att")].dropna(subset=["value"])
    assert (st["value"].abs() < 1e-12).all()
    assert (tmp_path / "a" / "sensitivity.png").stat().st_size > 0


def test_morris_study_screens_out_what_the_flight_cannot_read(tmp_path):
    cfg = _tiny(method="morris")
    study = sens.run_study(cfg, tmp_path, progress=False, figure=False)
    assert len(study.samples) == cfg.evaluations == 2 * (3 + 1)
    tidy = study.indices
    assert set(tidy["index"]) == {"mu_star", "sigma", "mu"}
    mu = tidy[(tidy["index"] == "mu_star") & tidy["value"].notna()].set_index(
        ["law", "output", "parameter"])["value"]
    # planned flight reads no hybrid gain; no flight reads sigma, only the capture does
    assert (mu.xs("k_att", level="parameter").xs("planned-hex", level="law") == 0).all()
    assert (mu.xs("sigma", level="parameter").drop("capture_prob", level="output") == 0).all()


def test_a_tampered_part_is_recomputed(tmp_path, caplog):
    import pyarrow.parquet as pq

    cfg = _tiny()
    sens.run_study(cfg, tmp_path, progress=False, figure=False)
    part = sorted((tmp_path / "parts").glob("*.parquet"))[0]
    table = pq.read_table(part)
    df = table.to_pandas()
    df.loc[0, "hybrid.coverage_at_arrival_pct"] += 1.0
    import pyarrow as pa

    pq.write_table(pa.Table.from_pandas(df, preserve_index=False)
                   .replace_schema_metadata(table.schema.metadata), part)
    again = sens.run_study(cfg, tmp_path, progress=False, figure=False)
    assert again.chunks_computed == 1 and "checksum" in caplog.text


def test_help_loads_no_heavy_module():
    import subprocess
    import sys

    code = ("import sys, io, contextlib, analysis.sensitivity as m\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    rc = m.main(['--help'])\n"
            "print(rc, [k for k in ('pandas', 'matplotlib', 'SALib', 'scipy.stats') "
            "if k in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "0 []"


def test_one_uav_is_refused_before_any_work(tmp_path, capsys):
    """The closest-pair output needs a pair: --n 1 is a one-line error naming --n, and
    nothing is computed or stored."""
    assert sens.main(["--n", "1", "--samples", "2", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--n" in err[0]
    assert not (tmp_path / "o" / "parts").exists()


# ------------------------------------------------------------------ scheduler and store
def test_a_scheduler_address_without_port_is_refused(tmp_path, capsys):
    """The one scheduler parser of the sweeps: tcp://HOST without a port is a usage error."""
    assert sens.main(["--scheduler", "tcp://x", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and "--scheduler" in err[0], err
    assert "tcp://x" in err[0] and not (tmp_path / "o").exists()
    with pytest.raises(ValueError, match="scheduler"):
        sens.run_study(_tiny(), scheduler="tcp://x", progress=False)


def test_study_key_follows_the_source_not_version_numbers(monkeypatch):
    from planner import provenance
    from planner.executor import engine

    cfg = _tiny()
    key = cfg.digest()
    monkeypatch.setattr(engine, "EXECUTOR_VERSION", engine.EXECUTOR_VERSION + 100)
    assert cfg.digest() == key
    assert dataclasses.replace(cfg, smoke=True).digest() == key  # no number changes
    assert provenance.source_digest(*sens.STUDY_SOURCES) != provenance.source_digest()
    monkeypatch.setattr(provenance, "source_digest", lambda *modules: "0123456789abcdef")
    assert cfg.digest() != key


def test_a_part_stored_under_another_source_digest_is_not_reused(tmp_path, monkeypatch,
                                                                caplog):
    from planner import provenance

    cfg = _tiny()
    first = sens.run_study(cfg, tmp_path, progress=False, figure=False)
    old = sorted((tmp_path / "parts").glob("*.parquet"))
    monkeypatch.setattr(provenance, "source_digest", lambda *modules: "0123456789abcdef")
    key = cfg.digest()
    assert all(key not in p.name for p in old)
    renamed = part_path(tmp_path / "parts", 0, cfg.block, key)
    renamed.write_bytes(old[0].read_bytes())  # an old part under the new name
    again = sens.run_study(cfg, tmp_path, progress=False, figure=False)
    assert (again.chunks_loaded, again.chunks_computed) == (0, 2)
    assert str(renamed) in caplog.text and "config digest" in caplog.text
    pd.testing.assert_frame_equal(again.samples, first.samples, check_exact=True)


@pytest.mark.parametrize("damage,reason", [("truncated", "unreadable"),
                                           ("foreign", "no swarmbarrier header")])
def test_a_truncated_or_foreign_part_is_recomputed(damage, reason, tmp_path, caplog):
    cfg = _tiny()
    first = sens.run_study(cfg, tmp_path, progress=False, figure=False)
    part = sorted((tmp_path / "parts").glob("*.parquet"))[1]
    if damage == "truncated":
        part.write_bytes(part.read_bytes()[:200])
    else:
        pd.read_parquet(part).to_parquet(part, index=False)
    again = sens.run_study(cfg, tmp_path, progress=False, figure=False)
    assert (again.chunks_loaded, again.chunks_computed) == (1, 1)
    assert str(part) in caplog.text and reason in caplog.text
    pd.testing.assert_frame_equal(again.samples, first.samples, check_exact=True)


# -------------------------------------------------------------------------- smoke test
def test_an_interval_wider_than_its_index_reads_not_resolved():
    indices = pd.DataFrame(
        [{"law": law, "output": out, "parameter": p, "index": idx, "value": v, "conf": c}
         for law in sens.LAWS for out in sens.OUTPUTS
         for p, v, c in (("k_att", 1.706, 117.246), ("v_max", 0.5, 0.1))
         for idx in ("S1", "ST")])
    top = sens.top_parameters(indices)
    assert list(top["resolved"][:2]) == [False, True]
    text = sens.top_text(indices)
    assert "k_att ST = n/r (1.706 ± 117.246)" in text
    assert "v_max ST = 0.500 ± 0.100" in text
    assert text.splitlines()[-1].startswith("n/r: not resolved")
    assert "n/r" not in sens.top_text(indices[indices["parameter"] == "v_max"])


def test_quick_run_says_it_is_a_smoke_test(tmp_path, capsys):
    import json

    ranges = tmp_path / "ranges.toml"
    ranges.write_text("k_att = [2.0, 4.0]\nthreat_speed = [90.0, 110.0]\n")
    out = tmp_path / "q"
    assert sens.main(["--quick", "--ranges", str(ranges), "--out", str(out),
                      "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert printed.startswith(sens.SMOKE_NOTE) and "NOT meaningful" in printed
    assert "SMOKE TEST" in sens.SMOKE_NOTE and "mean" in sens.SMOKE_NOTE
    doc = json.loads((out / "indices.json").read_text())
    assert doc["smoke_test"] is True and doc["note"] == sens.SMOKE_NOTE
    assert doc["config"]["smoke_test"] is True
    assert all("resolved" in r for r in doc["top3"])
    assert (out / "sensitivity.png").stat().st_size > 0
    # the figure's title says it too; a full study's does not
    cfg = sens.StudyConfig(ranges={"k_att": [2.0, 4.0]}, **sens.QUICK)
    study = sens.Study(cfg, None, None, 15.0, 0, 0, 0.0)
    assert study.title().startswith(sens.SMOKE_NOTE + "\n")
    full = sens.Study(dataclasses.replace(cfg, smoke=False), None, None, 15.0, 0, 0, 0.0)
    assert "SMOKE" not in full.title()
