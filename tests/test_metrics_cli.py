"""The barrier metrics in the CLI outputs: planner.solve --simulate, planner.simulate, and the
coverage-over-time comparison and its figure entry point."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from analysis.compare import coverage_time_table
from analysis.figures import coverage_time as figure
from planner import simulate, solve
from planner.model.scenario import Scenario

NEW = ("time_to_full_barrier_s", "deployed_at_arrival", "coverage_at_arrival_pct",
       "max_threat_speed_mps", "max_speed_mps", "max_accel_mps2", "min_altitude_m",
       "filter_brakes")


def test_solve_simulate_reports_the_barrier_metrics(capsys):
    rc = solve.main(["--n", "5", "--method", "hex", "--simulate", "--trials", "2",
                     "--json", "-"])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    sc = Scenario()
    for label, run in doc["simulation"]["runs"].items():
        assert set(NEW) <= set(run), label
        full, speed = run["time_to_full_barrier_s"], run["max_threat_speed_mps"]
        for t, v in zip(full["values"], speed["values"]):
            assert (t is None) == (v is None)
            if t is not None:
                assert v * t == pytest.approx(sc.track_length - sc.intercept_distance)
                # the bound is a lower bound on the full barrier of the same trial
        bounds = run["makespan_bound_s"]["values"]
        for t, b in zip(full["values"], bounds):
            if t is not None and b is not None:
                assert b <= t + 1e-9, label
        assert run["max_speed_mps"]["mean"] <= sc.v_max * (1 + 1e-9)


def test_solve_report_has_the_new_columns(capsys):
    assert solve.main(["--n", "5", "--method", "hex", "--simulate", "--trials", "1"]) == 0
    out = capsys.readouterr().out
    assert "v_threat max" in out and "cov@arr" in out


def test_simulate_json_has_the_new_metrics(capsys):
    assert simulate.main(["--n", "5", "--trials", "2", "--algorithm", "hybrid-unfiltered",
                          "--json", "-"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(NEW) <= set(doc["metrics"])
    assert doc["metrics"]["safety_filter"]["mean"] == 0.0


@pytest.fixture(scope="module")
def table():
    return coverage_time_table(6, trials=2, algorithms=("hybrid", "planned-hex"))


def test_coverage_time_table_never_above_the_bound(table):
    assert set(table["algorithm"]) == {"hybrid", "planned-hex"}
    assert (table["deployed"] <= table["bound_count"]).all()
    assert (table["coverage_pct"] <= table["bound_coverage_pct"] + 1e-9).all()
    for _, g in table.groupby(["algorithm", "trial"]):
        g = g.sort_values("t_s")
        assert (np.diff(g["deployed"]) >= 0).all() and (np.diff(g["bound_count"]) >= 0).all()
        assert g["deployed"].iloc[-1] > 0
    assert table.attrs["t_arrive"] == pytest.approx(Scenario().t_arrive)


def test_coverage_time_figure_is_written(table, tmp_path):
    path = figure.plot_coverage_time(table, tmp_path / "ct.png")
    assert path.is_file() and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_coverage_time_cli(tmp_path, capsys):
    out, csv = tmp_path / "ct.png", tmp_path / "ct.csv"
    assert figure.main(["--n", "4", "--trials", "2", "--algorithms", "hybrid,pure-apf",
                        "--out", str(out), "--csv", str(csv)]) == 0
    assert out.is_file() and csv.is_file()
    assert "hybrid" in capsys.readouterr().out
    assert figure.main(["--algorithms", "warp", "--out", str(out)]) == 2
    assert figure.main(["--out", "/nonexistent/dir/x.png"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(e.startswith("error:") for e in err)
    assert "--algorithms" in err[0] and "--out" in err[1]


def test_coverage_time_help_loads_no_heavy_module():
    code = ("import sys, io, contextlib, analysis.figures.coverage_time as m\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    rc = m.main(['--help'])\n"
            "print(rc, [k for k in ('matplotlib', 'pandas', 'cvxpy', 'casadi') "
            "if k in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "0 []"
