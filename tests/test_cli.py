"""The one CLI convention, scenario files, saved plans and the one seeding scheme, across
every entry point."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import numpy as np
import pytest

from analysis import bench, compare, table1
from planner import simulate, solve
from planner.model.rng import trial_rngs
from planner.model.scenario import Scenario

CLIS = {"planner.solve": solve, "planner.simulate": simulate, "analysis.table1": table1,
        "analysis.compare": compare, "analysis.bench": bench}
HEAVY = ("casadi", "cvxpy", "pandas", "matplotlib", "scipy.stats")


@pytest.mark.parametrize("module", list(CLIS))
def test_help_loads_no_heavy_module(module):
    """``--help`` answers before CasADi, cvxpy, pandas or matplotlib are imported (what makes
    it slow), and exits 0."""
    code = (f"import sys, io, contextlib, {module} as m\n"
            "with contextlib.redirect_stdout(io.StringIO()) as out:\n"
            "    rc = m.main(['--help'])\n"
            f"print(rc, [k for k in {HEAVY!r} if k in sys.modules], len(out.getvalue()))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split(maxsplit=1)
    rc, rest = int(out[0]), out[1]
    assert rc == 0
    assert rest.startswith("[]"), f"{module} --help imported {rest}"
    assert int(rest.rsplit(maxsplit=1)[1]) > 200  # the help text was printed


@pytest.mark.parametrize("module,argv,option", [
    ("planner.solve", ["--n", "x"], "--n"),
    ("planner.solve", ["--sigma", "inf"], "--sigma"),
    ("planner.solve", ["--seed", "-1"], "--seed"),
    ("planner.solve", ["--bogus"], "--bogus"),
    ("planner.simulate", ["--trials", "1.5"], "--trials"),
    ("planner.simulate", ["--seed", "-1"], "--seed"),
    ("analysis.table1", ["--sizes", "5,5"], "--sizes"),
    ("analysis.table1", ["--algorithms", "hybrid,nope"], "--algorithms"),
    ("analysis.compare", ["--sigmas", "one"], "--sigmas"),
    ("analysis.compare", ["--capture-sizes", "0"], "--capture-sizes"),
    ("analysis.compare", ["--seed", "-1"], "--seed"),
    ("analysis.bench", ["--repeat", "0"], "--repeat"),
    ("analysis.bench", ["--max-n", "10"], "--max-n"),
    ("analysis.bench", ["--max-n", "ten"], "--max-n"),
])
def test_usage_error_is_one_line_naming_the_option(module, argv, option, capsys):
    assert CLIS[module].main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("error:") and option in err[0]


@pytest.fixture
def toml(tmp_path):
    def write(text: str):
        path = tmp_path / "scenario.toml"
        path.write_text(text)
        return str(path)
    return write


@pytest.mark.parametrize("module", list(CLIS))
def test_unknown_scenario_key_is_one_line(module, toml, capsys):
    path = toml("sensing_radius = 5.0\nbogus_key = 1\n")
    assert CLIS[module].main(["--scenario", path]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bogus_key" in err[0] and path in err[0]


def test_bad_scenario_value_names_the_key(toml, capsys):
    assert simulate.main(["--scenario", toml("v_max = 'fast'\n")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "v_max" in err[0]
    assert simulate.main(["--scenario", "/nonexistent/sc.toml"]) == 2
    assert "cannot read scenario file" in capsys.readouterr().err


def _sim(argv, capsys):
    assert simulate.main(argv + ["--json", "-"]) == 0
    return json.loads(capsys.readouterr().out)


def test_sensing_radius_from_scenario_changes_a_hybrid_run(toml, capsys):
    base = ["--n", "8", "--trials", "2", "--seed", "3", "--horizon", "20"]
    ref = _sim(base, capsys)
    short = _sim(base + ["--scenario", toml("sensing_radius = 5.0\n")], capsys)
    assert short["scenario"]["sensing_radius"] == 5.0
    assert ref["scenario"]["sensing_radius"] == 50.0
    a = ref["metrics"]["min_pair_distance_m"]["values"]
    b = short["metrics"]["min_pair_distance_m"]["values"]
    assert a != b


def test_a_max_from_scenario_changes_executor_and_makespan_bound(toml, capsys):
    slow = toml("a_max = 3.0\n")
    base = ["--n", "6", "--trials", "2", "--seed", "1"]
    ref, low = _sim(base, capsys), _sim(base + ["--scenario", slow], capsys)
    assert ref["metrics"]["last_hover_s"]["values"] != low["metrics"]["last_hover_s"]["values"]
    args = ["--n", "7", "--method", "hex", "--json", "-"]
    assert solve.main(args) == 0
    fast = json.loads(capsys.readouterr().out)["bounds"]["makespan_min_s"]["hex"]
    assert solve.main(args + ["--scenario", slow]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["scenario"]["a_max"] == 3.0
    # a lower acceleration limit can only lengthen the fastest possible deployment
    assert doc["bounds"]["makespan_min_s"]["hex"] > fast


def test_saved_plan_reloads_and_flies(tmp_path, capsys):
    from planner.plans import Plan

    path = tmp_path / "plan.json"
    assert solve.main(["--n", "7", "--method", "hex", "--seed", "4", "--save-plan",
                       str(path)]) == 0
    capsys.readouterr()
    plan = Plan.load(path)
    assert plan.n == 7 and plan.seed == 4 and plan.layout.method.value == "hex"
    again = Plan.from_dict(json.loads(path.read_text()))
    np.testing.assert_array_equal(again.layout.slots_plane, plan.layout.slots_plane)
    np.testing.assert_array_equal(again.assignment, plan.assignment)
    # the plan's starts are trial 0 of its seed, and the saved assignment is a permutation
    # that no other assignment beats on the sum of squared distances
    starts = Scenario().sample_starts(7, trial_rngs(4, 7, 1)[0])
    np.testing.assert_array_equal(plan.starts, starts)
    cost = np.sum((starts - plan.layout.slots_world[plan.assignment]) ** 2)
    rng = np.random.default_rng(0)
    for _ in range(200):
        perm = rng.permutation(7)
        assert cost <= np.sum((starts - plan.layout.slots_world[perm]) ** 2) + 1e-9
    doc = _sim(["--plan", str(path), "--trials", "2"], capsys)
    assert doc["n"] == 7 and doc["seed"] == 4
    assert doc["metrics"]["deployed"]["values"] == [7.0, 7.0]
    assert doc["metrics"]["collisions"]["values"] == [0.0, 0.0]


def test_bad_plan_files_are_one_line(tmp_path, capsys):
    from planner.plans import Plan

    path = tmp_path / "plan.json"
    assert solve.main(["--n", "4", "--method", "hex", "--save-plan", str(path)]) == 0
    capsys.readouterr()
    doc = json.loads(path.read_text())
    doc["layout"]["slots_plane"][1] = doc["layout"]["slots_plane"][0]  # two slots coincide
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="infeasible layout"):
        Plan.load(bad)
    assert simulate.main(["--plan", str(bad)]) == 2
    assert simulate.main(["--plan", str(path), "--n", "5"]) == 2
    bad.write_text("{not json")
    assert simulate.main(["--plan", str(bad)]) == 2
    errs = capsys.readouterr().err.strip().splitlines()
    assert len(errs) == 3 and all(e.startswith("error:") for e in errs)


def test_one_seeding_scheme_across_entry_points(tmp_path, capsys):
    """Trial k of seed s starts from the same positions in simulate, the experiment runner
    (Table 1) and the plan execution of solve --simulate."""
    from analysis.execution import execute_plan
    from analysis.experiment.runner import simulate_chunk

    n, seed = 6, 2
    expected = np.stack([Scenario().sample_starts(n, g) for g in trial_rngs(seed, n, 3)])
    chunk = simulate_chunk("hybrid", Scenario(), n, seed, 1, 3).result
    np.testing.assert_array_equal(chunk.start, expected[1:])
    doc = _sim(["--n", str(n), "--trials", "3", "--seed", str(seed)], capsys)
    online = execute_plan(Scenario(), None, n, trials=3, seed=seed)
    np.testing.assert_array_equal(doc["metrics"]["deployed"]["values"], online.deployed)
    np.testing.assert_array_equal(doc["metrics"]["coverage_pct"]["values"],
                                  online.coverage_pct)


@pytest.mark.parametrize("module,argv", [
    ("planner.solve", ["--json", "/nonexistent/dir/out.json"]),
    ("planner.solve", ["--plot", "."]),
    ("planner.solve", ["--save-plan", ""]),
    ("planner.simulate", ["--json", "/nonexistent/dir/out.json"]),
    ("analysis.table1", ["--out", "/proc/version"]),
])
def test_output_paths_checked_before_work(module, argv, capsys):
    assert CLIS[module].main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:")


@pytest.mark.parametrize("argv", [["--save-trajectory", "/nonexistent/dir/t.npz"],
                                  ["--save-trajectory", "."], ["--save-trajectory", ""]])
def test_save_trajectory_path_checked_before_work(argv, capsys):
    assert simulate.main(["--trials", "1", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and "--save-trajectory" in err[0]


def test_saved_trajectory_reloads_with_the_run(tmp_path, capsys):
    path = tmp_path / "t.npz"
    assert simulate.main(["--n", "4", "--trials", "2", "--save-trajectory", str(path),
                          "--json", str(tmp_path / "r.json")]) == 0
    capsys.readouterr()
    from analysis.experiment.runner import simulate_chunk

    result = simulate_chunk("hybrid", Scenario(), 4, 0, 0, 2, record=True).result
    with np.load(path) as z:
        np.testing.assert_array_equal(z["positions"], result.trajectory)
        assert float(z["dt"]) == Scenario().dt
        np.testing.assert_array_equal(z["hover_step"], result.hover_step)
    doc = json.loads((tmp_path / "r.json").read_text())
    assert doc["metrics"]["max_threat_speed_mps"]["defined"] <= 2


def test_ctrl_c_is_one_line_and_status_130(capsys):
    from planner.cli import Parser, run_main

    def body(args):
        raise KeyboardInterrupt

    assert run_main(Parser(prog="x"), body, []) == 130
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("interrupted") and "Traceback" not in err


HELP_CLIS = ("planner.solve", "planner.simulate", "analysis.table1", "analysis.compare",
             "analysis.bench", "analysis.safety_study", "analysis.faults_study",
             "analysis.sensitivity", "analysis.records_check", "analysis.nlp_scale",
             "analysis.figures.coverage_time", "analysis.report.cli")


def _help_entries(text: str) -> list[str]:
    """The options block of a ``--help`` text, one whitespace-normalised entry per option."""
    body = text.split("\noptions:\n", 1)[1]
    return [" ".join(e.split()) for e in re.split(r"\n  (?=-)", "\n" + body) if e.strip()]


@pytest.mark.parametrize("module", HELP_CLIS)
def test_help_states_each_default_once(module, capsys):
    """Every option's default is said at most once, never as ``(default: None)`` or an on/off
    flag's ``(default: False)``, and not appended where the help already says it."""
    import importlib

    assert importlib.import_module(module).main(["--help"]) == 0
    entries = _help_entries(capsys.readouterr().out)
    assert len(entries) > 3
    for entry in entries:
        assert "(default: None)" not in entry and "(default: False)" not in entry, entry
        assert entry.lower().count("default") <= 1, entry


def test_help_formatter_appends_a_real_default_only():
    from planner.cli import Parser

    p = Parser(prog="x")
    p.add_argument("--a", type=int, default=3, help="count")
    p.add_argument("--b", default=None, help="path")
    p.add_argument("--c", type=int, default=7, help="size (default 7, or the plan's)")
    p.add_argument("--d", action="store_true", help="flag")
    entries = dict(e.split(" ", 1) for e in _help_entries(p.format_help()))
    assert entries["--a"] == "A count (default: 3)"
    assert entries["--b"] == "B path"
    assert entries["--c"] == "C size (default 7, or the plan's)"
    assert entries["--d"] == "flag"


SAFETY_ARGV = ["--sizes", "3", "--trials", "4", "--chunk", "2", "--boxes", "paper",
               "--algorithms", "hybrid"]


def test_safety_study_progress_bar_can_be_turned_off(capsys):
    from analysis import safety_study

    assert safety_study.main(SAFETY_ARGV) == 0
    assert "trial" in capsys.readouterr().err  # the bar, on stderr
    assert safety_study.main(SAFETY_ARGV + ["--no-progress"]) == 0
    captured = capsys.readouterr()
    assert captured.err == "" and "| paper | hybrid | 3 |" in captured.out


def test_safety_study_ctrl_c_line_is_not_on_the_bar_line(monkeypatch, capsys):
    from analysis import safety_study
    from analysis.experiment import runner

    real, calls = runner.simulate_chunk, []

    def interrupted_second_chunk(*args, **kwargs):
        calls.append(1)
        if len(calls) > 1:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(runner, "simulate_chunk", interrupted_second_chunk)
    assert safety_study.main(SAFETY_ARGV) == 130
    lines = capsys.readouterr().err.rstrip("\n").split("\n")
    assert "trial" in lines[-2]  # the bar's own line, ended
    assert lines[-1].startswith("interrupted"), lines
