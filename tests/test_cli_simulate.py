import json

import numpy as np
import pytest

from planner import simulate


def test_json_stdout_has_documented_keys(capsys):
    assert simulate.main(["--n", "5", "--trials", "3", "--seed", "1", "--json", "-"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert {"algorithm", "n", "trials", "seed", "scenario", "metrics",
            "wall_s_per_trial"} <= set(doc)
    for key in ("defense_area_m2", "coverage_pct", "violations", "collisions", "deployed",
                "min_pair_distance_m", "deployment_time_s"):
        assert {"mean", "std", "values"} <= set(doc["metrics"][key])
        assert len(doc["metrics"][key]["values"]) == 3
    # the mean is the mean of the values, independently recomputed
    vals = doc["metrics"]["defense_area_m2"]["values"]
    assert doc["metrics"]["defense_area_m2"]["mean"] == pytest.approx(np.mean(vals))
    assert doc["scenario"]["t_arrive"] == pytest.approx(50.39, abs=0.01)


def test_json_file_and_plot(tmp_path):
    out, fig = tmp_path / "r.json", tmp_path / "f.png"
    assert simulate.main(["--n", "4", "--trials", "2", "--json", str(out),
                          "--plot", str(fig)]) == 0
    doc = json.loads(out.read_text())
    assert doc["n"] == 4 and doc["trials"] == 2
    assert fig.stat().st_size > 10_000


@pytest.mark.parametrize("argv", [["--n", "0"], ["--n", "-2"], ["--trials", "0"],
                                  ["--horizon", "-1"], ["--horizon", "nan"]])
def test_bad_arguments_exit_2_with_one_line(argv, capsys):
    assert simulate.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:")


def test_unknown_algorithm_exits_2(capsys):
    assert simulate.main(["--algorithm", "nope"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--algorithm" in err[0]


def test_a_plan_is_labelled_by_its_own_method(tmp_path, capsys):
    from planner import solve

    path = tmp_path / "grid.json"
    assert solve.main(["--n", "5", "--method", "grid", "--save-plan", str(path)]) == 0
    capsys.readouterr()
    assert simulate.main(["--plan", str(path), "--trials", "1", "--json", "-"]) == 0
    assert json.loads(capsys.readouterr().out)["algorithm"] == "planned-grid (from plan)"
    assert simulate.main(["--plan", str(path), "--trials", "1", "--algorithm", "hybrid",
                          "--json", "-"]) == 0
    assert json.loads(capsys.readouterr().out)["algorithm"] == "hybrid (from plan)"


def test_start_up_is_reported_once_apart_from_the_trials(monkeypatch, capsys):
    """The kernel is loaded before the trials are timed, once, and the report states the
    start-up and the per-trial time on their own lines; the trials are unchanged by it."""
    from planner.executor import compiled
    from planner.model.scenario import Scenario

    calls = []
    monkeypatch.setattr(compiled, "warm_up", lambda: calls.append(1))
    assert simulate.start_up(Scenario(), "hybrid", 4, planned=False) >= 0 and calls == [1]
    assert simulate.start_up(Scenario(), None, 4, planned=True) >= 0 and calls == [1]
    monkeypatch.undo()
    argv = ["--n", "4", "--trials", "2", "--seed", "3"]
    assert simulate.main(argv + ["--json", "-"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["startup_s"] >= 0 and doc["wall_s_per_trial"] >= 0
    _, metrics = simulate.simulate(Scenario(), "hybrid", 4, 2, 3)
    assert doc["metrics"]["coverage_pct"]["values"] == \
        metrics.to_dict()["coverage_pct"]["values"]
    assert simulate.main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[-2].startswith("start-up, once") and lines[-1].startswith("wall time per trial")
