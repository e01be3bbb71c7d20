"""Swarm-show trajectory files of an export (show.skyc, crazyswarm2/), read back from the
files alone by readers written here from the formats' own players (Skybrush's show-format
trajectory player: a point's time is its segment's end, relative to takeoffTime; no control
point = straight line, two = cubic Bézier; Crazyswarm2's uav_trajectory: Horner on
1, s, ..., s^7 per piece) and matched against the reference CSVs at every sample, with the
continuity of position and velocity at every piece boundary."""

from __future__ import annotations

import csv
import io
import json
import math
import zipfile

import numpy as np
import pytest

ORIGIN_TEXT = "47.397742,8.545594,488"
CS_HEADER = ["Duration"] + [f"{a}^{k}" for a in ("x", "y", "z", "yaw") for k in range(8)]
MM = 1e-3


# --- readers -----------------------------------------------------------------------------

def read_reference(path) -> np.ndarray:
    """(K + 1, 4): t, x, y, z of a reference CSV."""
    with open(path) as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:4] == ["t", "x", "y", "z"]
    return np.array([[float(v) for v in r[:4]] for r in rows[1:]])


def read_skyc(path) -> dict:
    with zipfile.ZipFile(path) as z:
        assert "show.json" in z.namelist()
        doc = json.loads(z.read("show.json"))
    assert doc["version"] == 1
    assert doc["environment"]["type"] in ("outdoor", "indoor")
    drones = doc["swarm"]["drones"]
    assert drones
    for d in drones:
        assert d["type"] == "generic"
        tr = d["settings"]["trajectory"]
        assert tr["version"] == 1 and tr["points"] and tr["points"][0][2] == []
        assert isinstance(tr["takeoffTime"], (int, float))
        assert isinstance(tr["landingTime"], (int, float))
    return doc


def skyc_segments(traj) -> list:
    """[(t_start, t_end, control points (m, 3) incl. both ends)] on the show clock."""
    off = traj["takeoffTime"]
    pts = traj["points"]
    segs = []
    for (t0, p0, _), (t1, p1, ctrl) in zip(pts[:-1], pts[1:]):
        assert len(ctrl) in (0, 2), "only lines and cubic curves are written"
        assert t1 > t0
        segs.append((off + t0, off + t1, np.array([p0, *ctrl, p1], dtype=float)))
    return segs


def bezier(points: np.ndarray, u: np.ndarray) -> tuple:
    """Position and d/du of the Bézier curve (degree len(points) - 1) at u (m,)."""
    n = len(points) - 1
    u = u[:, None]
    pos = sum(math.comb(n, k) * u ** k * (1 - u) ** (n - k) * points[k] for k in range(n + 1))
    d = points[1:] - points[:-1]
    der = n * sum(math.comb(n - 1, k) * u ** k * (1 - u) ** (n - 1 - k) * d[k]
                  for k in range(n))
    return pos, der


def skyc_position(traj, t: np.ndarray) -> np.ndarray:
    """Position at show times t: the first point before takeoff, the last after the end."""
    pts = traj["points"]
    out = np.empty((len(t), 3))
    out[:] = pts[0][1]
    out[t >= traj["takeoffTime"] + pts[-1][0]] = pts[-1][1]
    for t0, t1, cp in skyc_segments(traj):
        m = (t >= t0) & (t <= t1)
        if m.any():
            out[m] = bezier(cp, (t[m] - t0) / (t1 - t0))[0]
    return out


def skyc_joints(traj) -> tuple:
    """Velocities at the end of each segment and at the start of the next: two (S - 1, 3),
    plus the velocities at the first start and the last end."""
    ends, starts = [], []
    for t0, t1, cp in skyc_segments(traj):
        _, der = bezier(cp, np.array([0.0, 1.0]))
        starts.append(der[0] / (t1 - t0))
        ends.append(der[1] / (t1 - t0))
    if not starts:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(3), np.zeros(3)
    return np.array(ends[:-1]), np.array(starts[1:]), starts[0], ends[-1]


def read_crazyswarm(path) -> np.ndarray:
    """(P, 33): Duration and the x, y, z, yaw coefficients of every piece."""
    text = path.read_text()
    lines = text.splitlines()
    assert lines[0].split(",") == CS_HEADER
    data = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1, ndmin=2)
    assert data.shape[1] == 33 and np.all(data[:, 0] > 0)
    return data


def horner(c: np.ndarray, s: np.ndarray) -> np.ndarray:
    out = np.zeros_like(s)
    for k in range(c.shape[-1] - 1, -1, -1):
        out = out * s + c[..., k]
    return out


def cs_eval(data: np.ndarray, t: np.ndarray, derivative: bool = False) -> np.ndarray:
    """Position (or velocity) of a Crazyswarm2 trajectory at times t from its start."""
    start = np.concatenate([[0.0], np.cumsum(data[:, 0])[:-1]])
    i = np.clip(np.searchsorted(start, t, side="right") - 1, 0, len(data) - 1)
    s = t - start[i]
    out = []
    for a in range(3):
        c = data[i, 1 + 8 * a: 9 + 8 * a]
        if derivative:
            c = c[:, 1:] * np.arange(1, 8)
        out.append(horner(c, s))
    return np.stack(out, axis=1)


# --- the export --------------------------------------------------------------------------

def _export(folder, n: int, extra=(), launch=("--launch", "grid")) -> None:
    from planner.solve import main

    argv = ["--n", str(n), "--method", "hex", *launch, "--vehicle",
            "px4-multicopter", "--export", str(folder), "--origin", ORIGIN_TEXT, *extra]
    assert main(argv) == 0


def _read(folder) -> dict:
    man = json.loads((folder / "export.json").read_text())
    n = man["n"]
    refs = [read_reference(folder / f"uav_{i:02d}_reference.csv") for i in range(n)]
    cs = [read_crazyswarm(folder / "crazyswarm2" / f"uav_{i:02d}.csv") for i in range(n)]
    return {"man": man, "refs": refs, "skyc": read_skyc(folder / "show.skyc"), "cs": cs,
            "folder": folder}


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    folder = tmp_path_factory.mktemp("show") / "x"
    _export(folder, 6)
    return _read(folder)


def _check_skyc(ex, ground: bool = True) -> None:
    drones = ex["skyc"]["swarm"]["drones"]
    assert len(drones) == ex["man"]["n"]
    for ref, d in zip(ex["refs"], drones):
        st = d["settings"]
        traj = st["trajectory"]
        t, xyz = ref[:, 0], ref[:, 1:4]
        assert np.abs(skyc_position(traj, t) - xyz).max() <= MM
        # home and landing: the pad, on the ground, where the reference starts and ends
        assert st["home"][2] == 0.0
        if ground:
            assert np.abs(np.array(st["home"]) - xyz[0]).max() <= MM
        else:  # mid-air starts: the home is the ground point below the start
            assert np.abs(np.array(st["home"][:2]) - xyz[0, :2]).max() <= MM
        assert np.abs(np.array(st["landAt"]) - xyz[-1]).max() <= MM
        assert traj["takeoffTime"] < traj["landingTime"] <= t[-1] + 1e-9
        before = t <= traj["takeoffTime"] + 1e-9
        after = t >= traj["landingTime"] - 1e-9
        assert np.abs(xyz[before] - xyz[0]).max() <= MM
        assert np.abs(xyz[after] - xyz[-1]).max() <= MM
        assert abs(traj["takeoffTime"] + traj["points"][-1][0] - traj["landingTime"]) < 1e-6
        # velocity continuous at every joint, at rest at takeoff and landing
        ends, starts, first, last = skyc_joints(traj)
        assert np.abs(ends - starts).max(initial=0.0) <= 1e-3
        assert np.abs(first).max() <= 1e-3 and np.abs(last).max() <= 1e-3
        # never below the ground between the samples
        dense = np.linspace(t[0], t[-1], 8 * (len(t) - 1) + 1)
        assert skyc_position(traj, dense)[:, 2].min() >= -1e-6


def _check_crazyswarm(ex) -> None:
    for ref, data in zip(ex["refs"], ex["cs"]):
        t, xyz = ref[:, 0], ref[:, 1:4]
        assert abs(data[:, 0].sum() - t[-1]) < 1e-6  # the whole mission clock
        assert np.all(data[:, 25:] == 0)  # yaw 0
        for a in range(3):
            assert np.all(data[:, 5 + 8 * a: 9 + 8 * a] == 0)  # cubic pieces
        assert np.abs(cs_eval(data, t) - xyz).max() <= MM
        joints = np.cumsum(data[:, 0])[:-1]
        eps = 1e-9
        for derivative, tol in ((False, 1e-6), (True, 1e-4)):
            left = cs_eval(data[:-1], joints - eps, derivative)
            # the piece on the right, evaluated at its own start
            right = np.stack([data[1:, 1 + 8 * a] if not derivative else data[1:, 2 + 8 * a]
                              for a in range(3)], axis=1)
            assert np.abs(left - right).max(initial=0.0) <= tol + 1e-6
        assert np.abs(cs_eval(data, np.array([0.0, t[-1]]), True)).max() <= 1e-4


def test_skyc_reproduces_the_reference_csvs(small):
    _check_skyc(small)


def test_crazyswarm2_reproduces_the_reference_csvs(small):
    _check_crazyswarm(small)


def test_manifest_lists_the_show_files_and_they_are_small(small):
    man, folder = small["man"], small["folder"]
    n = man["n"]
    for f in ["show.skyc", "crazyswarm2/initial_positions.csv",
              *(f"crazyswarm2/uav_{i:02d}.csv" for i in range(n))]:
        assert f in man["files"] and (folder / f).is_file()
    steps = len(small["refs"][0]) - 1
    pieces = [len(d) for d in small["cs"]]
    assert man["show_formats"]["pieces_total"] == sum(pieces)
    assert man["show_formats"]["skyc_segments_whole_ms"] is True  # dt = 0.1 s
    assert max(pieces) < 0.75 * steps  # holds, cruises and constant-rate changes are merged
    for ref, d in zip(small["refs"], small["skyc"]["swarm"]["drones"]):
        assert len(d["settings"]["trajectory"]["points"]) <= max(pieces) + 1
    rows = (folder / "crazyswarm2" / "initial_positions.csv").read_text().splitlines()
    assert rows[0] == "uav,x,y,z" and len(rows) == n + 1
    homes = np.array([[float(v) for v in r.split(",")] for r in rows[1:]])
    assert np.array_equal(homes[:, 0], np.arange(n))
    assert np.abs(homes[:, 1:] - np.array([r[0, 1:4] for r in small["refs"]])).max() <= MM


def test_mid_air_plan_export_writes_the_same_curves(tmp_path):
    """Without --launch the curves start and end at the mid-air starts, as the reference
    CSVs do, and still reproduce them."""
    folder = tmp_path / "x"
    _export(folder, 4, launch=())
    ex = _read(folder)
    _check_skyc(ex, ground=False)
    _check_crazyswarm(ex)


def _dense_separation(ex, per_step: int = 8) -> float:
    """Least pair distance of the skyc curves sampled ``per_step`` times a step."""
    t = ex["refs"][0][:, 0]
    dense = np.linspace(t[0], t[-1], per_step * (len(t) - 1) + 1)
    pos = np.stack([skyc_position(d["settings"]["trajectory"], dense)
                    for d in ex["skyc"]["swarm"]["drones"]], axis=1)
    i, j = np.triu_indices(pos.shape[1], 1)
    return min(float(np.linalg.norm(pos[:, i[c:c + 200]] - pos[:, j[c:c + 200]],
                                    axis=-1).min()) for c in range(0, len(i), 200))


def test_written_curves_keep_d_safe_between_the_samples(small):
    """Densely sampled, the skyc curves keep every pair d_safe apart (the reference's margin
    is larger than twice the curves' deviation from its straight steps)."""
    assert _dense_separation(small) >= small["man"]["d_safe_m"]
    assert small["man"]["show_formats"]["max_deviation_from_steps_m"] < 0.05


def test_show_scale_scales_positions_and_times(small, tmp_path):
    """--show-scale S: positions S (p - c) about the horizontal centre of the mission's
    bounding box, times sqrt(S) t; recomputed here from the reference CSVs."""
    from planner.export.show import write_show_files
    from planner.export.timeline import Timeline
    from planner.model.vehicle import BUILTIN

    refs = small["refs"]
    xyz = np.stack([r[:, 1:4] for r in refs], axis=1)
    dt = float(refs[0][1, 0] - refs[0][0, 0])
    tl = Timeline(dt, xyz, xyz[0], np.arange(len(refs)), (("all", 0, len(xyz) - 1),), 1.0,
                  1.0, True, 2.0, BUILTIN["px4-multicopter"], "test")
    S = 0.04
    sec = write_show_files(tmp_path, tl, title="t", show_scale=S)
    flat = xyz.reshape(-1, 3)
    c = 0.5 * (flat.min(0) + flat.max(0))
    c[2] = 0.0
    assert np.allclose(sec["crazyswarm2_scaling"]["centre_m"], c)
    for i, ref in enumerate(refs):
        data = read_crazyswarm(tmp_path / "crazyswarm2" / f"uav_{i:02d}.csv")
        got = cs_eval(data, ref[:, 0] * math.sqrt(S))
        assert np.abs(got / S + c - ref[:, 1:4]).max() <= MM
    write_show_files(tmp_path / "full", tl, title="t")
    acc = [np.abs(d[:, [3, 11, 19]]).max() * 2 for d in
           (read_crazyswarm(tmp_path / "crazyswarm2" / "uav_00.csv"),
            read_crazyswarm(tmp_path / "full" / "crazyswarm2" / "uav_00.csv"))]
    assert acc[0] == pytest.approx(acc[1], rel=1e-6)  # accelerations kept
    # the full-size skyc is not scaled
    doc = read_skyc(tmp_path / "show.skyc")
    assert np.abs(skyc_position(doc["swarm"]["drones"][0]["settings"]["trajectory"],
                                refs[0][:, 0]) - refs[0][:, 1:4]).max() <= MM


def test_stale_crazyswarm_files_of_a_larger_export_are_removed(small, tmp_path):
    from planner.export.show import write_show_files
    from planner.export.timeline import Timeline
    from planner.model.vehicle import BUILTIN

    refs = small["refs"][:2]
    xyz = np.stack([r[:, 1:4] for r in refs], axis=1)
    (tmp_path / "crazyswarm2").mkdir()
    for name in ("uav_00.csv", "uav_07.csv", "notes.txt"):
        (tmp_path / "crazyswarm2" / name).write_text("old\n")
    (tmp_path / "export.json").write_text(json.dumps(
        {"format": "swarmbarrier-export/1",
         "files": ["crazyswarm2/uav_00.csv", "crazyswarm2/uav_07.csv"]}))
    tl = Timeline(0.1, xyz, xyz[0], np.arange(2), (("all", 0, len(xyz) - 1),), 1.0, 1.0,
                  True, 2.0, BUILTIN["px4-multicopter"], "test")
    write_show_files(tmp_path, tl, title="t", manifest=tmp_path / "export.json")
    assert not (tmp_path / "crazyswarm2" / "uav_07.csv").exists()
    assert (tmp_path / "crazyswarm2" / "notes.txt").read_text() == "old\n"  # not ours
    assert (tmp_path / "crazyswarm2" / "uav_00.csv").read_text().startswith("Duration,")


# --- the fitter on executor-like motion ----------------------------------------------------

def _executor_like(rng, steps: int = 400, dt: float = 0.1) -> np.ndarray:
    """Samples of x += v dt with v changing at most a dt per step, random rests."""
    v = np.zeros(3)
    p = [np.array([0.0, 0.0, 0.0])]
    goal = rng.uniform(-5, 5, 3)
    for k in range(steps):
        if k % 60 == 0:
            goal = rng.uniform(-5, 5, 3) * (rng.random() > 0.3)
        v = v + np.clip(goal - v, -3 * dt, 3 * dt)
        p.append(p[-1] + v * dt)
    p = np.array(p)
    p[:, 2] = np.abs(p[:, 2])  # above the ground
    return np.concatenate([np.zeros((5, 3)), p, np.repeat(p[-1:], 5, axis=0)])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fit_passes_every_sample_is_c1_and_stays_in_each_steps_box(seed):
    from planner.export.spline import evaluate, fit_pieces

    rng = np.random.default_rng(seed)
    p = _executor_like(rng)
    dt = 0.1
    pc = fit_pieces(p, dt)
    t = np.arange(len(p)) * dt
    pos, vel = evaluate(pc, t)
    assert np.abs(pos - p).max() <= 1e-6
    assert np.abs(vel[[0, -1]]).max() == 0.0
    ends = pc.t0[1:]
    c = pc.coef[:-1]
    s = pc.duration[:-1][:, None]
    left_p = c[..., 0] + s * (c[..., 1] + s * (c[..., 2] + s * c[..., 3]))
    left_v = c[..., 1] + s * (2 * c[..., 2] + 3 * s * c[..., 3])
    assert np.abs(left_p - pc.coef[1:, :, 0]).max() <= 1e-9
    assert np.abs(left_v - pc.coef[1:, :, 1]).max() <= 1e-9
    assert np.allclose(ends, pc.t0[:-1] + pc.duration[:-1])
    f = np.linspace(0, 1, 11)[1:-1]
    k = np.repeat(np.arange(len(p) - 1), len(f))
    inner, _ = evaluate(pc, (k + np.tile(f, len(p) - 1)) * dt)
    lo = np.minimum(p[k], p[k + 1]) - 1e-9
    hi = np.maximum(p[k], p[k + 1]) + 1e-9
    assert np.all((inner >= lo) & (inner <= hi))  # no overshoot, never below the ground
    assert len(pc) < 0.6 * (len(p) - 1)  # the constant-rate stretches merge


def test_fit_of_one_polynomial_is_one_piece_and_a_kink_is_not():
    from planner.export.spline import fit_pieces

    dt = 0.1
    t = np.arange(50) * dt
    quad = np.stack([1 + 2 * t + 0.75 * t ** 2, -t, 0 * t + 3], axis=1)
    quad = np.concatenate([quad[:1], quad])  # at rest for one step first
    pc = fit_pieces(quad, dt)
    assert len(pc) <= 4  # rest, the start, the quadratic, the stop
    assert any(d >= 40 * dt - 1e-9 for d in pc.duration)
    with pytest.raises(ValueError, match="reference positions"):
        fit_pieces(np.zeros((1, 3)), dt)


@pytest.mark.parametrize("extra", [[], ["--export", "E", "--origin", ORIGIN_TEXT]])
def test_show_scale_needs_export_and_a_positive_value(extra, capsys, tmp_path):
    from planner.solve import main

    value = "0.1" if not extra else "0"
    argv = ["--n", "4", "--method", "hex", "--show-scale", value,
            *[str(tmp_path / "e") if a == "E" else a for a in extra]]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and "--show-scale" in err[0]
    assert not (tmp_path / "e").exists()


@pytest.mark.slow
def test_fifty_uav_px4_mission_round_trips(tmp_path):
    """The n = 50 ground mission with the px4 defaults: both formats to 1 mm of every
    reference sample, C1 at every joint (minutes: the mission is planned and flown)."""
    folder = tmp_path / "x"
    _export(folder, 50)
    ex = _read(folder)
    _check_skyc(ex)
    _check_crazyswarm(ex)
    assert _dense_separation(ex) >= ex["man"]["d_safe_m"]
