"""The vehicle limits, audited from a saved trajectory alone (``planner.simulate
--save-trajectory``): speeds and step accelerations from ``np.diff(positions) / dt``, the
altitude floor, and every deployed UAV at rest on its slot at the end."""

from __future__ import annotations

import numpy as np
import pytest

from planner import simulate
from planner.model.scenario import Scenario

N = 15
TRIALS = 3
REL = 1e-9  # relative float slack on the limits


@pytest.fixture(scope="module", params=["hybrid", "planned-hex"])
def saved(request, tmp_path_factory):
    path = tmp_path_factory.mktemp("traj") / f"{request.param}.npz"
    rc = simulate.main(["--n", str(N), "--trials", str(TRIALS), "--algorithm", request.param,
                        "--save-trajectory", str(path), "--json", str(path.with_suffix(".json"))])
    assert rc == 0
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    return request.param, data


def test_file_holds_the_documented_arrays(saved):
    _, d = saved
    assert set(simulate.TRAJECTORY_KEYS) <= set(d)
    pos = d["positions"]
    assert pos.ndim == 4 and pos.shape[1:] == (TRIALS, N, 3) and pos.shape[0] >= 2
    assert float(d["dt"]) == Scenario().dt
    assert d["slot"].shape == (TRIALS, N, 3) and d["hover_step"].shape == (TRIALS, N)
    assert np.all(d["hover_step"] <= pos.shape[0] - 1)


def test_speed_and_step_acceleration_within_limits(saved):
    alg, d = saved
    dt, v_max, a_max = float(d["dt"]), float(d["v_max"]), float(d["a_max"])
    vel = np.diff(d["positions"], axis=0) / dt  # (steps, batch, n, 3)
    speed = np.linalg.norm(vel, axis=-1)
    assert speed.max() <= v_max * (1 + REL), f"{alg}: speed {speed.max()} > {v_max}"
    vel0 = np.concatenate([np.zeros_like(vel[:1]), vel])  # every UAV starts at rest
    accel = np.linalg.norm(np.diff(vel0, axis=0), axis=-1) / dt
    worst = np.unravel_index(np.argmax(accel), accel.shape)
    assert accel.max() <= a_max * (1 + REL), \
        f"{alg}: step acceleration {accel.max()} > {a_max} at (step, trial, uav) {worst}"


def test_altitude_never_below_ground_clearance(saved):
    alg, d = saved
    z = d["positions"][..., 2]
    assert z.min() >= float(d["ground_clearance"]) - 1e-9, f"{alg}: z = {z.min()}"


def test_deployed_uavs_end_at_rest_on_their_slots(saved):
    alg, d = saved
    pos, slot, hover = d["positions"], d["slot"], d["hover_step"]
    deployed = hover >= 0
    assert deployed.sum() >= TRIALS  # something to check in every run
    end = pos[-1][deployed]
    assert np.all(np.linalg.norm(end - slot[deployed], axis=-1)
                  < float(d["arrive_tolerance"])), alg
    last = np.linalg.norm(pos[-1] - pos[-2], axis=-1)[deployed]
    assert last.max() <= 1e-9, f"{alg}: a deployed UAV still moved {last.max()} m last step"
    # and it stays put from the step after its hover event on (that step stops it)
    steps = np.arange(pos.shape[0] - 1)[:, None, None]
    moved = np.linalg.norm(np.diff(pos, axis=0), axis=-1)
    after = deployed[None] & (steps >= hover[None])  # index k: step k + 1
    assert moved[after].max(initial=0.0) <= 1e-9, alg


def test_save_trajectory_refuses_stdout(capsys):
    assert simulate.main(["--n", "3", "--trials", "1", "--save-trajectory", "-"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--save-trajectory" in err[0]
