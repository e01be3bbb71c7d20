"""Bad input an audit found past the bad-input table (tests/test_bad_input.py): each is one
``error:`` line naming the option, exit status 2, before any work.

- a horizon, a seed range or a simulator step whose derived step count overflows or is 0
  (sensitivity --horizon, records_check --seeds, verify --sim-dt: tracebacks before);
- planner.verify's options without a range (--init-sigma, --wind, --feedforward-window,
  --seed) and its trials against memory (--trials 1000000000 ended in "out of memory");
- a job over a day of work at the fastest measured rate, --force or not
  (planner.resources.DAY_PAIR_STEPS: sensitivity, compare, safety_study, faults_study and
  simulate ran it with --force);
- the memory guards name the largest size that fits (sensitivity --n, --samples).
"""

from __future__ import annotations

import importlib
import importlib.util
import os

import pytest

from planner import resources
from planner.model.scenario import Scenario


def _one_error_line(err: str, name: str) -> str:
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert "Traceback" not in err, err
    assert len(lines) == 1 and lines[0].startswith("error:"), err
    assert name in lines[0], f"{name!r} not named in {lines[0]!r}"
    return lines[0]


CASES = [
    ("analysis.records_check", ["--seeds", "0:" + "1" + "0" * 30], "--seeds"),
    ("analysis.sensitivity", ["--horizon", "1e308"], "--horizon"),
    ("analysis.sensitivity", ["--horizon", "1e-320"], "--horizon"),
    ("analysis.sensitivity", ["--horizon", "2e6"], "--horizon"),
    ("analysis.sensitivity", ["--n", "1000000"], "at most --n "),
    ("analysis.sensitivity", ["--samples", "1073741824"], "at most --samples "),
    ("analysis.sensitivity", ["--method", "morris", "--samples", "1073741824"],
     "at most --samples "),
    ("analysis.sensitivity", ["--samples", "2097152", "--force"], "over a day"),
    ("analysis.compare", ["--trials", "40000", "--force"], "over a day"),
    ("analysis.safety_study", ["--trials", "90000", "--force"], "over a day"),
    ("analysis.faults_study", ["--trials", "200000", "--force"], "over a day"),
    ("planner.simulate", ["--n", "5000", "--trials", "1", "--horizon", "100000", "--force"],
     "over a day"),
    ("planner.simulate", ["--n", "50", "--trials", "100", "--horizon", "1e6", "--force"],
     "over a day"),
    ("planner.simulate", ["--horizon", "1e-320"], "--horizon"),
    # an empty item was dropped: "5,,6" ran sizes 5 and 6, "hybrid," the one algorithm
    ("analysis.compare", ["--sizes", "5,,6"], "--sizes"),
    ("analysis.compare", ["--capture-sizes", "5,"], "--capture-sizes"),
    ("analysis.compare", ["--sigmas", "1,,2"], "--sigmas"),
    ("analysis.table1", ["--sizes", "5,,6"], "--sizes"),
    ("analysis.table1", ["--algorithms", "hybrid,"], "--algorithms"),
    ("analysis.safety_study", ["--sizes", "5,,6"], "--sizes"),
    ("analysis.faults_study", ["--lost", "1,,2"], "--lost"),
    ("analysis.nlp_scale", ["--compact-n", "5,,6"], "--compact-n"),
    ("analysis.sensitivity", ["--ranges", "RANGES:start_box_scale = [1.0, 1e308]"],
     "start_box_scale"),  # a RuntimeWarning (overflow in the scaled box) before its error
    ("planner.verify.cli", ["--plan", "x.json", "--init-sigma", "1e308"], "--init-sigma"),
    ("planner.verify.cli", ["--plan", "x.json", "--seed", "-1"], "--seed"),
    ("planner.verify.cli", ["--plan", "x.json", "--wind", "constant:1e308,0,0"], "--wind"),
    ("planner.verify.cli", ["--plan", "x.json", "--wind", "dryden:0,0,0,1e308,0,0"], "--wind"),
]


@pytest.mark.filterwarnings("error::RuntimeWarning")  # a warning line is not one line
@pytest.mark.parametrize("module,argv,name", CASES,
                         ids=[f"{m}:{' '.join(a)}" for m, a, _ in CASES])
def test_refused_in_one_line_before_any_work(module, argv, name, tmp_path, monkeypatch,
                                             capsys):
    monkeypatch.chdir(tmp_path)
    for i, a in enumerate(argv):
        if a.startswith("RANGES:"):  # a ranges file of that text
            (tmp_path / "ranges.toml").write_text(a.removeprefix("RANGES:") + "\n")
            argv = argv[:i] + [str(tmp_path / "ranges.toml")] + argv[i + 1:]
    out = [] if module in ("analysis.records_check", "planner.simulate") else [
        "--out", str(tmp_path / "out")]
    if module == "planner.verify.cli" and importlib.util.find_spec("rotorpy") is None:
        pytest.skip("planner.verify needs RotorPy to get past its install check")
    assert importlib.import_module(module).main(argv + out) == 2
    _one_error_line(capsys.readouterr().err, name)
    assert not (tmp_path / "out" / "parts").exists()


@pytest.fixture(scope="module")
def mission(tmp_path_factory):
    from planner import solve

    path = tmp_path_factory.mktemp("mission") / "mission.json"
    assert solve.main(["--n", "3", "--method", "hex", "--launch", "grid", "--vehicle",
                       "px4-multicopter", "--save-plan", str(path)]) == 0
    return str(path)


@pytest.mark.parametrize("argv,name", [
    (["--trials", "1000000000"], "at most --trials "),
    (["--sim-dt", "1e-320"], "--sim-dt"),
    (["--sim-dt", "1e-6"], "--sim-dt"),
    (["--feedforward-window", "1000000001"], "--feedforward-window"),
])
def test_verify_flight_options_against_the_mission(argv, name, mission, tmp_path, capsys):
    if importlib.util.find_spec("rotorpy") is None or importlib.util.find_spec("torch") is None:
        pytest.skip("planner.verify needs RotorPy (the [dynamics] extra)")
    from planner.verify import cli as verify

    out = tmp_path / "v"
    assert verify.main(["--plan", mission, "--out", str(out)] + argv) == 2
    _one_error_line(capsys.readouterr().err, name)
    assert not out.exists() or not list(out.iterdir())


def test_max_n_is_the_largest_n_that_fits():
    for batch, steps, free, sparse in [(8, 504, 23e9, False), (1, 504, 1e9, True),
                                       (50, 10, 5e8, False)]:
        k = resources.max_n(batch, steps, free, sparse=sparse)
        assert k >= 1
        assert resources.run_cost(batch, k, steps, sparse=sparse).peak_bytes <= free
        assert resources.run_cost(batch, k + 1, steps, sparse=sparse).peak_bytes > free
    assert resources.max_n(1, 10, resources.BASE_BYTES) == 0


def test_check_run_names_the_largest_n_when_not_one_trial_fits():
    with pytest.raises(ValueError) as info:
        resources.check_run(8, 10**6, 504, free=23e9, n_option="--n",
                            trials_option="--trials")
    k = resources.max_n(8, 504, 23e9)
    assert f"at most --n {k} at --trials 8" in str(info.value)


def test_a_day_of_work_is_refused_even_with_force():
    day = resources.DAY_PAIR_STEPS
    resources.check_work(day, force=True, what="w", advice="a")  # a day: allowed
    with pytest.raises(ValueError, match="over a day"):
        resources.check_work(day * 1.01, force=True, what="w", advice="a")
    n, steps = 100, 1000
    fit = int(day // (n * n * steps))
    resources.check_run(fit, n, steps, force=True, free=1e15)
    with pytest.raises(ValueError, match=f"at most trials {fit} here"):
        resources.check_run(fit + 1, n, steps, force=True, free=1e15)


@pytest.mark.parametrize("argv,name", [
    (["planner.solve", "--n", "3", "--method", "hex", "--scenario", "/dev/zero"], "/dev/zero"),
    (["planner.solve", "--n", "3", "--method", "hex", "--vehicle", "FIFO.toml"], "FIFO.toml"),
    (["planner.solve", "--n", "3", "--method", "hex", "--scenario", "FIFO.json"], "FIFO.json"),
    (["planner.simulate", "--plan", "/dev/zero"], "/dev/zero"),
    (["analysis.sensitivity", "--ranges", "/dev/urandom", "--out", "OUT"], "/dev/urandom"),
    (["planner.verify", "--plan", "FIFO.json", "--out", "OUT"], "FIFO.json"),
])
def test_a_device_or_fifo_as_input_is_refused_not_read_for_ever(argv, name, tmp_path):
    """Reading /dev/zero, /dev/urandom or a FIFO nobody writes to never ends (the process
    hung, its memory growing): every input file must be a regular file."""
    import os
    import subprocess
    import sys

    if not os.path.exists("/dev/zero"):
        pytest.skip("no /dev/zero")
    for fifo in ("FIFO.toml", "FIFO.json"):
        os.mkfifo(tmp_path / fifo)
    argv = [str(tmp_path / a) if a in ("FIFO.toml", "FIFO.json", "OUT") else a for a in argv]
    proc = subprocess.run([sys.executable, "-m", *argv], capture_output=True, text=True,
                          timeout=60, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    _one_error_line(proc.stderr, name)


@pytest.mark.parametrize("kwargs,name", [
    (dict(distance=1e308, dt=0.1, v_max=15.0, a_max=10.0), "distance"),
    (dict(distance=1.0, dt=1e-320, v_max=15.0, a_max=10.0), "dt"),
    (dict(distance=1.0, dt=0.1, v_max=1e308, a_max=10.0), "v_max"),
    (dict(distance=1.0, dt=0.1, v_max=15.0, a_max=1e-320), "a_max"),
])
def test_rest_to_rest_steps_refuses_what_overflows(kwargs, name):
    """Before: 'Maximum allowed size exceeded' from numpy, or an OverflowError and a
    RuntimeWarning."""
    import warnings

    from planner.bounds.rest import rest_to_rest_steps

    distance = kwargs.pop("distance")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValueError, match=name):
            rest_to_rest_steps(distance, **kwargs)


@pytest.mark.parametrize("k", [2049, 5000, 77777, 123456])
@pytest.mark.parametrize("dt,v_max,a_max", [(0.1, 15.0, 10.0), (0.05, 8.0, 3.0),
                                            (0.1, 100.0, 0.5)])
def test_long_runs_use_a_closed_form_equal_to_the_sum(k, dt, v_max, a_max):
    """R_k past the step-by-step table: the closed form against the defining sum
    dt * sum_j min(j a dt, (k + 1 - j) a dt, v_max), summed here for that k alone."""
    import numpy as np

    from planner.bounds.rest import TABLE_STEPS_MAX, rest_to_rest_distance

    assert k > TABLE_STEPS_MAX
    j = np.arange(1, k + 1, dtype=float)
    direct = dt * np.sum(np.minimum(np.minimum(j, k + 1 - j) * a_max * dt, v_max))
    assert rest_to_rest_distance(np.array([k]), dt=dt, v_max=v_max, a_max=a_max)[0] \
        == pytest.approx(direct, rel=1e-12)


def test_a_start_box_far_from_t1_is_planned_without_the_step_table(tmp_path, capsys,
                                                                     monkeypatch):
    """A start box 70 km from T1 (inside the 1000 km frame) made the makespan bound sum a
    47 000 x 47 000 table: minutes and most of the memory. It takes the closed form now (no
    table over TABLE_STEPS_MAX steps is built), and the bound it gives is at least the
    straight flight at v_max from the nearest corner."""
    import math

    import numpy as np

    from planner import solve
    from planner.bounds import rest
    from planner.model.scenario import Scenario

    longest, closed = [0], [0]
    table, closed_form = rest._rest_to_rest, rest._rest_to_rest_closed

    def spy_table(k, *a):
        longest[0] = max(longest[0], int(np.max(k, initial=0)))
        return table(k, *a)

    def spy_closed(k, *a):
        closed[0] += 1
        return closed_form(k, *a)

    monkeypatch.setattr(rest, "_rest_to_rest", spy_table)
    monkeypatch.setattr(rest, "_rest_to_rest_closed", spy_closed)
    toml = tmp_path / "far.toml"
    toml.write_text("start_low = [-50000.0, -50000.0, 0.0]\n"
                    "start_high = [-49900.0, -49900.0, 50.0]\n")
    assert solve.main(["--n", "3", "--method", "hex", "--scenario", str(toml)]) == 0
    assert longest[0] > rest.TABLE_STEPS_MAX and closed[0] >= 1  # long runs: closed form
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if "deployment makespan >=" in ln)
    bound = float(line.split(":")[1].split()[0])
    sc = Scenario()
    nearest = math.dist((-49900.0, -49900.0, sc.t1[2]), sc.t1) - 10.0  # slots within 10 m
    assert bound >= nearest / sc.v_max


def test_trial_rngs_refuses_a_batch_it_cannot_make_and_starts_anywhere_at_once():
    """trial_rngs(0, 3, 10**12) and start=10**12 spawned every child up to the last (a
    hang, memory growing); the generators it makes are still child k of SeedSequence([s, n])
    exactly as SeedSequence.spawn makes them."""

    import numpy as np

    from planner.model.rng import TRIALS_MAX, trial_rngs

    with pytest.raises(ValueError, match="trials"):
        trial_rngs(0, 3, TRIALS_MAX + 1)
    far = trial_rngs(0, 3, 2, start=10**12)  # made directly, not after 10^12 others
    root = np.random.SeedSequence([0, 3])
    assert [g.bit_generator.seed_seq.spawn_key for g in far] == \
        [root.spawn_key + (10**12,), root.spawn_key + (10**12 + 1,)]
    for seed, n, trials, start in [(0, 3, 5, 0), (7, 50, 4, 13), (123, 1, 3, 1000)]:
        spawned = np.random.SeedSequence([seed, n]).spawn(start + trials)[start:]
        for mine, ref in zip(trial_rngs(seed, n, trials, start=start), spawned):
            assert np.array_equal(mine.random(8), np.random.default_rng(ref).random(8))


def test_sample_starts_refuses_more_starts_than_the_box_can_hold_at_once():
    """sample_starts(10**9) ran its sequential addition for ever; n balls of diameter
    start_separation around the starts are disjoint and lie in the box grown by half of it,
    so more than that volume holds is refused before any draw."""
    import math

    import numpy as np

    sc = Scenario()
    sep = sc.start_separation
    grown = np.prod(np.subtract(sc.start_high, sc.start_low) + sep)
    most = int(grown / (math.pi / 6 * sep ** 3))
    for n in (most + 1, 10**9):
        rng = np.random.default_rng(0)
        before = rng.bit_generator.state
        with pytest.raises(ValueError, match="start_separation"):
            sc.sample_starts(n, rng)
        assert rng.bit_generator.state == before  # refused before any draw
    assert sc.sample_starts(100, np.random.default_rng(0)).shape == (100, 3)


@pytest.mark.parametrize("module,option,name,text", [
    ("planner.solve", "--scenario", "deep.json", "[" * 100000 + "]" * 100000),
    ("planner.solve", "--scenario", "deep.toml", "a = " + "[" * 100000 + "]" * 100000 + "\n"),
    ("planner.solve", "--vehicle", "deep.toml", "a = " + "[" * 100000 + "]" * 100000 + "\n"),
    ("planner.simulate", "--plan", "deep.json",
     '{"format": "swarmbarrier-plan/1", "scenario": ' + "[" * 100000 + "]" * 100000 + "}"),
    ("analysis.sensitivity", "--ranges", "deep.toml",
     "a = " + "[" * 100000 + "]" * 100000 + "\n"),
])
def test_a_file_nested_too_deep_is_one_line(module, option, name, text, tmp_path, capsys):
    """JSON or TOML nested deeper than the parser's recursion: a RecursionError traceback."""
    path = tmp_path / name
    path.write_text(text)
    argv = [option, str(path)] + (["--out", str(tmp_path / "o")]
                                  if module == "analysis.sensitivity" else [])
    assert importlib.import_module(module).main(argv) == 2
    _one_error_line(capsys.readouterr().err, name)


@pytest.mark.parametrize("kwargs,name", [
    (dict(dr=1e-320), "dr"), (dict(dr=1e308), "dr"), (dict(k_max=10**9), "k_max"),
    (dict(l_max=10**9), "l_max"), (dict(dr=1e5), "k_max"), (dict(dtheta_deg=1e-320), "dtheta"),
    (dict(dtheta_deg=1e308), "dtheta"),
])
def test_polar_grid_within_the_frame(kwargs, name):
    """PolarGrid(dr=1e308) flew with NaN candidates (a RuntimeWarning from the plane's
    matmul); k_max = 1e9 would ask for a 1e9-point grid."""
    from planner.layouts.lattice import PolarGrid

    with pytest.raises(ValueError, match=name):
        PolarGrid(**kwargs)
    assert len(PolarGrid().candidates()) == 20 * 36 + 1  # the paper's grid is unchanged


def test_a_horizon_under_one_step_is_refused_not_run_for_no_step():
    """run(horizon_s=1e-320) simulated 0 steps and returned metrics of no flight."""
    from planner.executor.engine import horizon_steps, run
    from planner.model.rng import trial_rngs

    sc = Scenario()
    with pytest.raises(ValueError, match="horizon_s"):
        run(sc, 3, trial_rngs(0, 3, 1), horizon_s=1e-320, kernel="numpy")
    assert horizon_steps(sc, sc.dt / 2) == 1 and horizon_steps(sc, sc.dt) == 1


@pytest.mark.parametrize("method", ["compact", "capture", "hex"])
def test_build_layout_refuses_a_size_that_does_not_fit_in_memory(method):
    """build_layout(sc, 'compact', 10**6) searched for ever; 'capture' at 10**5 ended in
    numpy's MemoryError for its 5e9 pairs. The CLIs' caps stay theirs; memory is checked."""
    from planner.layouts.build import build_layout

    with pytest.raises(ValueError, match="at most n "):
        build_layout(Scenario(), method, 10**6)


def test_a_figure_that_cannot_be_written_names_the_figure(tmp_path):
    """A figure's write failing (here the file-size limit: 'File too large') said 'cannot
    write: File too large', naming no file: matplotlib writes it, and Python's OSError from
    a write names none. Figures are written atomically now, like every other output."""
    import resource
    import subprocess
    import sys

    figure = tmp_path / "layout.png"

    def small_files():
        resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))

    # No bytecode from this process: under the limit Python writes a .pyc cut at 4096 bytes
    # (importlib ignores a short write) and renames it into the checkout's __pycache__,
    # where every later import of that module fails with 'marshal data too short'
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}
    proc = subprocess.run([sys.executable, "-m", "planner.solve", "--n", "3", "--method", "hex",
                           "--plot", str(figure)], capture_output=True, text=True, timeout=120,
                          cwd=tmp_path, preexec_fn=small_files, env=env)
    assert proc.returncode == 1, proc.stderr
    line = _one_error_line(proc.stderr, str(figure))
    assert "File too large" in line
    assert list(tmp_path.iterdir()) == []  # no half figure, no temporary file left


@pytest.mark.parametrize("module,option,name", [
    ("planner.solve", "--json", "a" * 300 + ".json"),  # Path.exists raised ENAMETOOLONG: exit 1
    ("planner.solve", "--json", "a" * 245 + ".json"),  # fits, its temporary file does not
    ("planner.simulate", "--save-trajectory", "a" * 245 + ".npz"),
    ("analysis.compare", "--out", "b" * 300),
])
def test_a_name_too_long_is_refused_before_the_work(module, option, name, tmp_path, capsys,
                                                    monkeypatch):
    """A name over the file system's limit, or one the temporary file beside it would take
    over (atomic_write writes '.NAME.XXXXXXXX.suffix' first), failed only after the work."""
    monkeypatch.chdir(tmp_path)
    argv = [option, str(tmp_path / name)] + (["--n", "3", "--method", "hex"]
                                             if module == "planner.solve" else [])
    assert importlib.import_module(module).main(argv) == 2
    _one_error_line(capsys.readouterr().err, option)
    assert list(tmp_path.iterdir()) == []


def test_the_longest_name_that_fits_is_written(tmp_path, capsys):
    import os

    from planner import solve

    limit = os.pathconf(tmp_path, "PC_NAME_MAX")
    name = "a" * (limit - 20) + ".json"  # + ".", ".", 8 random characters, ".json": the limit
    assert solve.main(["--n", "3", "--method", "hex", "--json", str(tmp_path / name)]) == 0
    assert [p.name for p in tmp_path.iterdir()] == [name]


@pytest.mark.parametrize("mutate,name", [
    (lambda d: d.update(takeoff_altitude_m=1e308), "takeoff_altitude_m"),  # RuntimeWarnings, flown
    (lambda d: d.update(pad_spacing_m=1e-320), "pad_spacing_m"),  # flown, overflow warning
    (lambda d: d.update(layer_step_m=1e308), "layer_step_m"),  # 21 warning lines
    (lambda d: d.update(layers=[99] * len(d["layers"])), "layers"),  # 100 layers flown
    (lambda d: d["bounds"].update(makespan_from_ground_s=1.0), "makespan_from_ground_s"),
    (lambda d: d["bounds"].update(makespan_exact="yes"), "makespan_from_ground_s"),
])
def test_a_mission_that_lies_is_refused_on_load(mutate, name, mission, tmp_path, capsys):
    """A saved mission's derived parts (spacing floor, layer step 2 R_s, the pads' layers,
    the bound from the ground) are recomputed from its plan and pads on load: edited, they
    were flown (or printed: 'makespan from the ground >= 1.00 s')."""
    import json
    from pathlib import Path

    from planner import simulate

    doc = json.loads(Path(mission).read_text())
    mutate(doc)
    bad = tmp_path / "mission.json"
    bad.write_text(json.dumps(doc))
    assert simulate.main(["--plan", str(bad)]) == 2
    _one_error_line(capsys.readouterr().err, name)


def test_an_untouched_mission_still_loads(mission):
    from planner.mission.mission import Mission

    m = Mission.load(mission)
    assert m.n == 3 and m.layer_step_m == 2 * m.scenario.safety_radius


@pytest.fixture(scope="module")
def export_dir(tmp_path_factory):
    from planner import solve

    folder = tmp_path_factory.mktemp("export") / "x"
    assert solve.main(["--n", "3", "--method", "hex", "--launch", "grid", "--vehicle",
                       "px4-multicopter", "--export", str(folder), "--origin", "47,8,0"]) == 0
    return folder


@pytest.mark.parametrize("edit,name", [
    (lambda d: d.update(d_safe_m=1e308), "d_safe_m"),  # flown, then matplotlib's NaN axis
    (lambda d: d.update(dt_s=1e-320), "dt_s"),  # OverflowError traceback
    (lambda d: d.update(dt_s="x"), "dt_s"),  # "could not convert string to float: 'x'"
    (lambda d: d.update(dt_s=0.2), "dt_s"),  # not the CSVs' step
    (lambda d: d.update(n="x"), "export.json n"),
    (lambda d: d.update(phases=[{"name": "x"}]), "phases"),
    (lambda d: d["phases"][0].update(t_end_s=1e308), "phases"),
    (lambda d: d["validation"].update(t_arrive_s="x"), "t_arrive_s"),
    (lambda d: d.update(tracking_margin_m=1e308), "tracking_margin_m"),
    ("csv nan", "uav_01_reference.csv"),
    ("csv text", "uav_01_reference.csv"),
])
def test_an_export_folder_that_lies_is_refused_before_the_flight(edit, name, export_dir,
                                                                  tmp_path):
    import json
    import shutil

    from planner.verify.reference import load_reference

    folder = tmp_path / "x"
    shutil.copytree(export_dir, folder)
    if edit == "csv nan":
        rows = (folder / "uav_01_reference.csv").read_text().splitlines()
        rows[2] = "0.100,nan,-1.5,0.0,0,0,0"
        (folder / "uav_01_reference.csv").write_text("\n".join(rows) + "\n")
    elif edit == "csv text":
        with open(folder / "uav_01_reference.csv", "a") as fh:
            fh.write("garbage\n")
    else:
        doc = json.loads((folder / "export.json").read_text())
        edit(doc)
        (folder / "export.json").write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=name) as info:
        load_reference(export_dir=str(folder))
    assert "\n" not in str(info.value)


def test_an_untouched_export_folder_reads(export_dir):
    from planner.verify.reference import load_reference

    ref = load_reference(export_dir=str(export_dir))
    assert ref.n == 3 and ref.dt == pytest.approx(0.1)


def test_ctrl_c_before_a_study_starts_does_not_say_start_again(tmp_path, capsys, monkeypatch):
    """Ctrl-C while table1 was still checking its arguments, its --out holding every chunk
    of an earlier run, said 'nothing was written; rerun the same command to start again':
    the rerun resumes from those chunks. The line says what is true of this run only."""
    from analysis import table1

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(table1, "_check_resources", interrupted)
    assert table1.main(["--trials", "1", "--sizes", "5", "--out", str(tmp_path / "t1")]) == 130
    line = _one_error_line("error: " + capsys.readouterr().err, "this run wrote nothing")
    assert "start again" not in line and "resumes" in line
