"""``records_check --floor``: the compact search on the planner's own problem, every centre at
or above a line below T1, compared with the certified bound above the floor and with the
circles-in-a-circle record (which is for disks anywhere and can only be lower).

Independent facts used: the records for n <= 13 are proven optimal (F. Fodor, "The densest
packing of 13 congruent circles in a circle", Beitr. Algebra Geom. 44, 2003, closing the
proofs for smaller n), so no constrained layout beats them; and the 7-disk optimum (ratio 3, a hexagon
round a centre disk) is unique, and in every rotation its lowest outer centre sits
2 cos(30 deg) = 1.732 r below T1, so a floor 1.5 r below T1 forces a larger radius."""

import json
import math

import pytest

from analysis import records_check


def _run(argv, capsys):
    code = records_check.main(argv + ["--json", "-", "--no-progress"])
    return code, json.loads(capsys.readouterr().out)


def test_above_a_floor_no_layout_beats_its_bound_or_the_proven_optimum(capsys):
    code, doc = _run(["--floor", "1.5", "--min-n", "2", "--max-n", "7", "--seeds", "0:1"],
                     capsys)
    assert code == 0 and doc["floor"] == 1.5
    for row in doc["rows"]:
        assert row["floor_r"] == 1.5
        assert row["ratio"] >= row["bound"]  # the certified bound above the floor
        assert row["ratio"] >= row["record"] * (1 - 1e-8)  # proven optimal for n <= 13
        assert row["gap_to_bound"] == pytest.approx(row["ratio"] / row["bound"] - 1)
    seven = next(r for r in doc["rows"] if r["n"] == 7)
    assert 2 * math.cos(math.pi / 6) > 1.5  # the unique optimum does not fit above the line
    assert seven["ratio"] > 3.0 + 1e-3


def test_the_default_floor_is_out_of_reach_of_small_layouts(capsys):
    """The default scenario's line lies 5.4 r below T1: layouts of up to 5 disks (radius
    2.7 r) never reach it, so the search finds the unconstrained optimum."""
    code, doc = _run(["--floor", "default", "--max-n", "5", "--seeds", "0:1"], capsys)
    assert code == 0 and doc["floor"] == "default"
    assert all(r["floor_r"] > 5.0 for r in doc["rows"])
    for row in doc["rows"]:
        assert row["ratio"] == pytest.approx(row["record"], rel=1e-8)


def test_a_layout_below_its_bound_fails_the_run(capsys, monkeypatch):
    import planner.bounds.floor as floor

    monkeypatch.setattr(floor, "enclosing_radius_min_floor", lambda n, r, d: 1e9)
    code = records_check.main(["--floor", "1.5", "--max-n", "3", "--seeds", "0:1",
                               "--no-progress"])
    assert code == 1 and "BEATS THE BOUND" in capsys.readouterr().out


@pytest.mark.parametrize("value", ["-1", "x", "nan", "1e400"])
def test_a_bad_floor_is_one_error_line(value, capsys):
    assert records_check.main(["--floor", value, "--max-n", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and "--floor" in err[0], err
