"""planner.verify through RotorPy (slow tier; needs the [dynamics] extra, which CI installs):
a small px4-multicopter ground mission flown in wind, its outputs recomputed from the
written trajectories (separation pair by pair, tracking error against the mission's own
reference, back on the pads), the batched engine against RotorPy's numpy one, seeded gusts,
and the point mass refused in one line."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

pytest.importorskip("rotorpy")
pytest.importorskip("torch")

from planner.layouts.base import Method  # noqa: E402
from planner.layouts.build import build_layout  # noqa: E402
from planner.mission import Mission, launch_pads, make_mission, parse_launch  # noqa: E402
from planner.model.scenario import Scenario  # noqa: E402
from planner.model.vehicle import BUILTIN  # noqa: E402
from planner.plans import make_plan  # noqa: E402
from planner.verify.cli import main  # noqa: E402
from planner.verify.metrics import segment_min_distance  # noqa: E402

pytestmark = pytest.mark.slow


def _mission_file(tmp_path, vehicle: str, n: int = 4) -> str:
    sc = Scenario(vehicle=BUILTIN[vehicle])
    plan = make_plan(sc, build_layout(sc, Method.HEX, n, sigma=5.0, seed=0), sigma=5.0, seed=0)
    pads, spacing = launch_pads(parse_launch("grid"), sc, n)
    path = tmp_path / f"{vehicle}.json"
    make_mission(plan, pads, hold_s=1.0, pad_spacing_m=spacing, launch="grid").save(path)
    return str(path)


@pytest.fixture(scope="module")
def windy(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("verify")
    plan = _mission_file(tmp, "px4-multicopter")
    out = tmp / "out"
    code = main(["--plan", plan, "--out", str(out), "--wind", "constant:4.5,0,0",
                 "--sim-dt", "0.02"])
    return plan, out, code


def test_windy_flight_keeps_d_safe_recomputed_pair_by_pair(windy):
    plan, out, code = windy
    doc = json.loads((out / "verify.json").read_text())
    data = np.load(out / "trajectories.npz")
    pos, t = data["positions"], data["t"]
    assert pos.ndim == 3 and pos.shape[1:] == (4, 3) and len(t) == len(pos)
    least = min(float(segment_min_distance(pos[:-1, i], pos[1:, i], pos[:-1, j],
                                           pos[1:, j]).min())
                for i, j in itertools.combinations(range(4), 2))
    assert least == pytest.approx(doc["worst"]["min_separation_m"], rel=1e-9)
    assert (least >= doc["d_safe_m"]) == (code == 0)
    assert code == 0  # a small mission in 4.5 m/s keeps d_safe


def test_tracking_error_is_against_the_missions_own_reference(windy):
    plan, out, _ = windy
    from planner.export.timeline import mission_timeline
    from planner.mission import fly_mission

    mission = Mission.load(plan)
    # the certified flight, as the export writes it (verify --plan flies it)
    ref = mission_timeline(fly_mission(mission)).xyz
    data = np.load(out / "trajectories.npz")
    pos, t = data["positions"], data["t"]
    every = int(round(mission.scenario.dt / (t[1] - t[0])))
    assert len(pos[::every]) == len(ref)
    err = np.linalg.norm(pos[::every, :, :2] - ref[:, :, :2], axis=-1)
    doc = json.loads((out / "verify.json").read_text())
    assert err.max() <= doc["worst"]["horizontal_max_m"] + 1e-12
    assert doc["worst"]["horizontal_max_m"] < 1.0  # a flown mission, not a blow-up
    assert err.max() > 1e-3  # the wind does push the vehicles
    # back on the pads at the end, near rest
    assert np.linalg.norm(pos[-1] - mission.pads, axis=-1).max() < 0.3


def test_batched_engine_flies_like_rotorpys_numpy_engine(tmp_path):
    plan = _mission_file(tmp_path, "px4-multicopter", n=2)
    runs = {}
    for engine in ("batched", "serial"):
        out = tmp_path / engine
        assert main(["--plan", plan, "--out", str(out), "--engine", engine, "--duration",
                     "4", "--wind", "constant:2,1,0", "--init-sigma", "0.1"]) == 0
        runs[engine] = np.load(out / "trajectories.npz")["positions"]
    gap = np.abs(runs["batched"] - runs["serial"]).max()
    assert gap < 0.02  # RK4 vs scipy's RK45, same model and controller


def test_seeded_gusts_repeat_and_differ(tmp_path):
    plan = _mission_file(tmp_path, "px4-multicopter", n=2)

    def fly(seed, name):
        out = tmp_path / name
        main(["--plan", plan, "--out", str(out), "--duration", "3", "--trials", "2",
              "--wind", "dryden:1,0,0,1,1,0.5", "--seed", str(seed)])
        return np.load(out / "trajectories.npz")["positions_all"]

    a, b, c = fly(1, "a"), fly(1, "b"), fly(2, "c")
    assert a.shape[1] == 2
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 1e-4
    assert np.abs(a[:, 0] - a[:, 1]).max() > 1e-4  # each trial its own draw


def test_point_mass_profile_is_refused_in_one_line(tmp_path, capsys):
    plan = _mission_file(tmp_path, "point-mass", n=2)
    assert main(["--plan", plan, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no RotorPy airframe covers" in err[0] and "a_down" in err[0]


def test_export_folder_is_verified_from_its_csvs(tmp_path):
    from planner.export.bundle import export_mission
    from planner.export.geo import parse_origin
    from planner.mission import fly_mission

    plan = _mission_file(tmp_path, "px4-multicopter", n=3)
    result = fly_mission(Mission.load(plan))
    export_mission(result, parse_origin("47.0,8.0,400"), tmp_path / "export")
    out = tmp_path / "out"
    assert main(["--export-dir", str(tmp_path / "export"), "--out", str(out),
                 "--sim-dt", "0.02", "--init-sigma", "0"]) == 0
    data = np.load(out / "trajectories.npz")
    doc = json.loads((out / "verify.json").read_text())
    assert doc["n"] == 3 and data["positions"].shape[1] == 3
    every = int(round(result.dt / (data["t"][1] - data["t"][0])))
    # the reference flown is the export's timeline: the executor's flight, to the CSV's 1e-6 m
    k = min(len(result.trajectory), len(data["reference"][::every]))
    np.testing.assert_allclose(data["reference"][::every][:k], result.trajectory[:k], atol=2e-6)
    assert doc["worst"]["min_separation_m"] >= doc["d_safe_m"]
    assert {p["phase"] for p in doc["trials_detail"][0]["tracking"]["per_phase"]} >= {
        "takeoff", "transit", "landing"}
