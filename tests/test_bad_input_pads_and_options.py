"""Launch pads and options at the ends of their ranges: pads 1e308 m apart or far from T1,
a FIFO given as the pads file, a grid of a billion pads, -0.0, and records_check's
tolerance and hop count. Each is refused with one line naming the option, before any work."""

import pytest


@pytest.mark.parametrize("row,what", [("1e308,0", "span"), ("4e3,-9.9e3", "from T1")])
def test_launch_pads_from_a_file_far_away_are_refused(row, what, tmp_path, capsys):
    from planner.solve import main

    pads = tmp_path / "pads.csv"
    pads.write_text(f"x,y\n0,0\n3,0\n{row}\n")
    code = main(["--n", "3", "--method", "hex", "--launch", str(pads),
                 "--save-plan", str(tmp_path / "plan.json")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2, err
    assert len(err) == 1 and err[0].startswith("error: --launch"), err
    assert what in err[0], err
    assert not (tmp_path / "plan.json").exists()


def test_a_fifo_of_pads_is_refused_not_read_for_ever(tmp_path, capsys):
    import os

    from planner.solve import main

    fifo = tmp_path / "pads.csv"
    os.mkfifo(fifo)  # nobody writes to it: reading it would never end
    code = main(["--n", "3", "--method", "hex", "--launch", str(fifo)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "not a regular file" in err[0], err


def test_a_grid_of_a_billion_pads_is_refused_before_it_is_laid():
    from planner.mission.pads import grid_pads
    from planner.model.scenario import Scenario

    with pytest.raises(ValueError, match="span over"):
        grid_pads(Scenario(), 10**9)  # 31 623 columns of 3 m: 95 km


def test_minus_zero_is_read_as_zero():
    from planner.model import checks

    assert str(checks.positive("hold_s", -0.0, allow_zero=True)) == "0.0"


@pytest.mark.parametrize("tol", ["1e308", "2", "0"])
def test_records_check_tolerance_is_a_relative_gap(tol, capsys):
    from analysis.records_check import main

    assert main(["--tol", tol, "--max-n", "2"]) == 2
    assert "--tol" in capsys.readouterr().err


@pytest.mark.parametrize("over", [10**30, 1])
def test_records_check_hops_are_capped_at_a_day(over, capsys):
    from analysis.records_check import MAX_HOPS, SOLVE_S_MIN, main

    assert MAX_HOPS * SOLVE_S_MIN <= 86400  # a day of the quickest solves at most
    assert main(["--hops", str(MAX_HOPS + over), "--max-n", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--hops" in err[0], err
