"""``python -m analysis.compare`` as a new user meets it: the printed table says "—" where a
value is undefined, a bad ``--sizes`` range says what is wrong with it, and an output path
through a file says the file is not a folder (the shared check of :mod:`planner.cli`)."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from analysis import compare
from planner import solve


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:"), err
    return err[0]


def test_printed_execution_table_shows_a_dash_for_undefined_values():
    row = {"n": 5, "plan": "online hybrid", "coverage_pct": 41.234,
           "coverage_bound_pct": 90.69, "coverage_gap_pct": 49.456, "deployed": 3.0,
           "last_hover_s": math.nan, "makespan_bound_s": math.nan,
           "time_over_bound": math.nan, "collisions": 0.0}
    text = compare.format_execution(pd.DataFrame([row, dict(row, n=10, last_hover_s=12.347)]))
    assert "NaN" not in text and "nan" not in text
    lines = text.splitlines()
    assert lines[1].count("—") == 3 and lines[2].count("—") == 2
    assert "41.23" in lines[1] and "12.35" in lines[2]  # two decimals as before


@pytest.mark.parametrize("text,says", [
    ("20:5:5", "start 20 is above stop 5"),
    ("9:3", "start 9 is above stop 3"),
    ("5:50:0", "step must be a positive integer"),
    (",", "at least one size"),
    ("0,5", "positive integers"),
])
def test_sizes_say_what_is_wrong(text, says):
    with pytest.raises(ValueError, match=says):
        compare.parse_sizes(text)


@pytest.mark.parametrize("option", ["--sizes", "--capture-sizes"])
def test_empty_size_range_is_one_error_line_naming_the_option(option, capsys):
    assert compare.main([option, "20:5:5"]) == 2
    line = _one_error_line(capsys)
    assert option in line and "start 20 is above stop 5" in line
    assert "must be positive integers" not in line


def test_sizes_that_parse_are_unchanged():
    assert compare.parse_sizes("5:50:5") == list(range(5, 51, 5))
    assert compare.parse_sizes("5:5") == [5]
    assert compare.parse_sizes("20,5,10") == [5, 10, 20]
    with pytest.raises(ValueError, match="must not repeat"):  # as table1 refuses 5,5
        compare.parse_sizes("20,5,10,5")


def test_figure_path_through_a_file_says_it_is_a_file(tmp_path, capsys):
    (tmp_path / "p.json").write_text("{}")
    for rel in ("p.json/x.png", "p.json/deeper/x.png"):
        assert solve.main(["--n", "3", "--plot", str(tmp_path / rel)]) == 2
        line = _one_error_line(capsys)
        assert "--plot" in line and "is a file, not a folder" in line
        assert "does not exist" not in line
    assert solve.main(["--n", "3", "--plot", str(tmp_path / "nowhere" / "x.png")]) == 2
    assert "folder" in _one_error_line(capsys)  # a missing folder is still called missing


def test_out_folder_through_a_file_says_it_is_a_file(tmp_path, capsys):
    (tmp_path / "p.json").write_text("{}")
    for value in (tmp_path / "p.json", tmp_path / "p.json" / "sub"):
        assert compare.main(["--out", str(value)]) == 2
        line = _one_error_line(capsys)
        assert "--out" in line and "is a file, not a folder" in line
