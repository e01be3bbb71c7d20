"""Headless smoke runs of ``python -m analysis.table1`` (STYLE §10)."""

from __future__ import annotations

from pathlib import Path

import pytest

from analysis import table1
from analysis.paper import table1 as paper_table1

FILES = ("table1.md", "table1.csv", "results.parquet", "results.csv", "figure10.png",
         "figure9.png")


def _snapshot(folder: Path) -> dict:
    return {p.relative_to(folder): (p.stat().st_mtime_ns, p.read_bytes())
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("table1") / "out"
    import io
    from contextlib import redirect_stdout

    buf = io.StringIO()
    with redirect_stdout(buf):
        rc = table1.main(["--trials", "2", "--sizes", "5", "--algorithms",
                          "hybrid,hybrid-unfiltered,pure-apf", "--out", str(out), "--no-progress"])
    return rc, out, buf.getvalue()


def test_tiny_run_writes_everything(tiny_run):
    rc, out, stdout = tiny_run
    assert rc == 0
    for name in FILES:
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    # the paper's values sit beside ours: Hybrid N=5 area and Pure APF N=5 area
    assert "51.82" in stdout and "12.56" in stdout
    assert "| 51.82" in (out / "table1.md").read_text(encoding="utf-8")


def test_default_rows_include_the_unfiltered_hybrid():
    from baselines.registry import Algorithm

    names = table1._parser().parse_args([]).algorithms
    assert Algorithm.HYBRID in names and Algorithm.HYBRID_UNFILTERED in names
    assert set(table1.DEFAULT_ALGORITHMS) == {a.value for a in Algorithm}


def test_barrier_metrics_in_every_output(tiny_run):
    import pandas as pd

    from planner.model.scenario import Scenario

    rc, out, stdout = tiny_run
    assert rc == 0
    assert "Max threat speed (m/s)" in stdout and "Hybrid APF–PSO (no filter)" in stdout
    md = (out / "table1.md").read_text(encoding="utf-8")
    assert "Max threat speed (m/s)" in md and "Hybrid APF–PSO (no filter)" in md
    comp = pd.read_csv(out / "table1.csv")
    assert {"hybrid", "hybrid-unfiltered", "pure-apf"} == set(comp["algorithm"])
    # the unfiltered hybrid has no paper row: its paper columns are empty
    assert comp.loc[comp["algorithm"] == "hybrid-unfiltered", "paper_area_m2"].isna().all()
    trials = pd.read_parquet(out / "results.parquet")
    sc = Scenario()
    full = trials["time_to_full_barrier_s"]
    ok = full.notna()
    assert ok.any()
    assert (trials.loc[ok, "max_threat_speed_mps"] * full[ok]).round(6).eq(
        round(sc.track_length - sc.intercept_distance, 6)).all()
    assert (trials["deployed_at_arrival"] <= trials["n"]).all()
    assert (trials["max_speed_mps"] <= sc.v_max * (1 + 1e-9)).all()
    for _, r in comp.iterrows():  # the cell mean is the mean over trials that completed it
        cell = trials[(trials["algorithm"] == r["algorithm"]) & (trials["n"] == r["n"])]
        assert r["ours_full_barrier_pct"] == pytest.approx(100 * cell[
            "time_to_full_barrier_s"].notna().mean())
        if cell["max_threat_speed_mps"].notna().any():
            assert r["ours_max_threat_speed_mps"] == pytest.approx(
                cell["max_threat_speed_mps"].mean())


def test_paper_table_is_complete():
    df = paper_table1()
    assert len(df) == 20
    assert set(df["algorithm"]) == {"hybrid", "pure-apf", "pure-pso", "ipso"}
    row = df[(df["algorithm"] == "hybrid") & (df["n"] == 15)].iloc[0]
    assert (row["area_m2"], row["coverage_pct"], row["violations"]) == (150.78, 72.5, 9.0)


@pytest.mark.parametrize("args", [
    ["--algorithms", "hybrid,warp-drive"],
    ["--sizes", "5,0"],
    ["--sizes", "-5"],
    ["--sizes", "five"],
    ["--trials", "0"],
    ["--trials", "-3"],
    ["--seed", "-1"],
    ["--bogus"],
], ids=lambda a: " ".join(a))
def test_bad_arguments_exit_2_and_keep_results(tiny_run, capsys, args):
    _, out, _ = tiny_run
    before = _snapshot(out)
    capsys.readouterr()
    rc = table1.main([*args, "--out", str(out), "--no-progress"])
    captured = capsys.readouterr()
    assert rc == 2
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ")
    assert captured.out == ""
    assert _snapshot(out) == before


def test_out_under_a_regular_file_is_refused(tiny_run, capsys, tmp_path):
    _, out, _ = tiny_run
    blocker = out / "table1.md"  # a regular file of the earlier results
    before = _snapshot(out)
    capsys.readouterr()
    rc = table1.main(["--trials", "1", "--sizes", "5", "--algorithms", "hybrid",
                      "--out", str(blocker / "sub"), "--no-progress"])
    captured = capsys.readouterr()
    assert rc == 2
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ")
    assert _snapshot(out) == before
    rc = table1.main(["--out", str(blocker), "--no-progress"])
    assert rc == 2
    assert _snapshot(out) == before
