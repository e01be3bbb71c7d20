"""``table1`` reports a cell whose layout cannot be solved as a failed row, with its reason,
instead of ending in a traceback; it exits 1 only when no cell succeeded."""

from __future__ import annotations

import pandas as pd
import pytest

import analysis.experiment.runner as runner
from analysis import table1
from planner.layouts.nlp import NlpFailure


@pytest.fixture
def compact_fails(monkeypatch):
    """The compact NLP fails for every N (in this process and its forked workers)."""
    import planner.layouts.build as build

    real = build.build_layout

    def failing(scenario, method, n, **kw):
        if str(getattr(method, "value", method)) == "compact":
            raise NlpFailure(f"no feasible compact layout for n={n}", "Infeasible_Problem_Detected")
        return real(scenario, method, n, **kw)

    monkeypatch.setattr(build, "build_layout", failing)
    monkeypatch.setattr("analysis.experiment.layout_cache._LAYOUT_MEMO", {})  # none solved yet


def _run(capsys, out, algorithms):
    capsys.readouterr()
    rc = table1.main(["--trials", "1", "--sizes", "5", "--algorithms", algorithms,
                      "--out", str(out), "--no-progress"])
    return rc, capsys.readouterr()


def test_a_failed_layout_is_a_failed_row(compact_fails, tmp_path, capsys):
    out = tmp_path / "out"
    rc, cap = _run(capsys, out, "hybrid,planned-compact")
    assert rc == 0, cap.err
    assert "Traceback" not in cap.err
    assert "failed" in cap.out and "Infeasible_Problem_Detected" in cap.out
    comp = pd.read_csv(out / "table1.csv")
    status = dict(zip(comp["algorithm"], comp["status"]))
    assert status["hybrid"] == "ok"
    assert status["planned-compact"].startswith("failed: NlpFailure: no feasible compact")
    assert comp.loc[comp["algorithm"] == "planned-compact", "ours_coverage_pct"].isna().all()
    md = (out / "table1.md").read_text(encoding="utf-8")
    assert "Failed cells" in md and "Infeasible_Problem_Detected" in md
    results = pd.read_parquet(out / "results.parquet")
    assert set(results["algorithm"]) == {"hybrid"}
    assert (out / "figure9.png").is_file() and (out / "figure10.png").is_file()


def test_nothing_succeeded_exits_1(compact_fails, tmp_path, capsys):
    out = tmp_path / "out"
    rc, cap = _run(capsys, out, "planned-compact")
    assert rc == 1
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: no cell succeeded"), cap.err
    comp = pd.read_csv(out / "table1.csv")
    assert list(comp["status"].str.startswith("failed")) == [True]
    assert "failed" in cap.out


def test_compare_lists_failed_cells_in_paper_order():
    df = runner.run_experiment(["hybrid"], [5], 1, 0, progress=False, workers=1)
    comp = table1.compare(df, failed=[("planned-compact", 5, "NlpFailure: x"),
                                      ("pure-apf", 5, "LayoutInfeasible: y")])
    assert list(comp["algorithm"]) == ["pure-apf", "hybrid", "planned-compact"]
    assert list(comp["status"]) == ["failed: LayoutInfeasible: y", "ok", "failed: NlpFailure: x"]
    assert comp.loc[0, "paper_area_m2"] == 12.56  # the paper's value stays beside a failure
    assert "failed" in table1.format_table(comp) and "failed" in table1.format_barrier(comp)


@pytest.mark.parametrize("workers", [1, 2])
def test_runner_raises_or_records_a_layout_failure(compact_fails, workers):
    kw = dict(progress=False, workers=workers)
    with pytest.raises(NlpFailure) as info:  # the default: the failure is raised
        runner.run_experiment(["hybrid", "planned-compact"], [5], 1, 0, **kw)
    assert info.value.status == "Infeasible_Problem_Detected"
    df = runner.run_experiment(["hybrid", "planned-compact"], [5], 1, 0, on_failure="record",
                               **kw)
    assert set(df["algorithm"]) == {"hybrid"}
    (name, n, reason), = df.attrs["failed"]
    assert (name, n) == ("planned-compact", 5) and reason.startswith("NlpFailure: ")


def test_ctrl_c_while_the_report_is_written_names_the_stored_chunks(tmp_path, capsys,
                                                                    monkeypatch):
    from analysis import table1

    def interrupted_report(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(table1, "_report", interrupted_report)
    argv = ["--trials", "2", "--sizes", "5", "--algorithms", "hybrid", "--no-progress",
            "--out", str(tmp_path / "t1")]
    assert table1.main(argv) == 130
    err = capsys.readouterr().err
    assert err.strip() == ("interrupted: 1 of 1 chunks stored; rerun the same command to "
                           "resume")
