"""Work that would not fit in memory or not finish in a day is refused up front, with one
line naming the option and the largest size that would (sensitivity, records_check)."""

from __future__ import annotations

import importlib

import pytest


@pytest.mark.parametrize("argv,name", [
    (["--n", "1000000"], "--n"),
    (["--trials-per-sample", "1000000000"], "at most --trials-per-sample"),
    (["--samples", "1073741824"], "--samples"),
    (["--samples", "65536"], "--force"),
])
def test_sensitivity_refuses_a_study_that_cannot_run(argv, name, tmp_path, capsys):
    out = tmp_path / "out"
    rc = importlib.import_module("analysis.sensitivity.cli").main(
        argv + ["--out", str(out), "--no-progress"])
    assert rc == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and name in lines[0], lines
    assert not out.exists()


def test_sensitivity_keeps_the_documented_study_within_the_cap():
    from analysis.sensitivity import cli

    args = cli._parser().parse_args(["--samples", "512"])  # docs/studies.md's command
    cli._check_resources(cli._config(args), force=False)


def test_records_check_refuses_more_than_a_day_of_searches(capsys):
    from analysis import records_check

    assert records_check.main(["--seeds", "0:1000000000"]) == 2
    line = capsys.readouterr().err.strip()
    assert line.startswith("error: --seeds") and f"at most {records_check.MAX_SOLVES // 50} " \
        "seeds" in line, line
    # the largest it names is accepted by the guard (one more is not)
    most = records_check.MAX_SOLVES // 50
    assert 50 * most <= records_check.MAX_SOLVES < 50 * (most + 1)


def test_table1_refuses_more_than_a_day_even_with_force(tmp_path, capsys):
    from analysis import table1

    from planner.resources import DAY_PAIR_STEPS

    out = tmp_path / "t1"
    assert table1.main(["--trials", "1000000000", "--force", "--out", str(out)]) == 2
    line = capsys.readouterr().err.strip()
    assert line.startswith("error: --trials") and "at most --trials" in line, line
    assert not out.exists()  # no chunk claimed, no lock file
    # the largest it names, recomputed here: algorithms x 504 steps x sum of n^2 per trial
    per_trial = len(table1.DEFAULT_ALGORITHMS) * 504 * sum(n * n for n in (5, 10, 15, 20, 25))
    most = int(line.rsplit("at most --trials ", 1)[1].split()[0])
    assert most * per_trial <= DAY_PAIR_STEPS < (most + 1) * per_trial
